"""The runner trains each (figure, variant)'s seeds as run groups: planning, equivalence, progress."""

from __future__ import annotations

import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import pytest

from pursuit_marl.experiments.running import local_pool, runner
from pursuit_marl.experiments.running.plan import expand, plan_groups
from pursuit_marl.experiments.running.progress import Progress
from pursuit_marl.experiments.specs.figures import BUDGETS, FIGURES, figures_for, run_config
from pursuit_marl.training.run import train

from helpers import csv_rows


def test_groups_are_one_per_variant_split_for_idle_workers_and_longest_first(tmp_path):
    smoke = BUDGETS["smoke"]
    fig4 = [(s, False) for s in expand([FIGURES["fig4"]], smoke, 5, tmp_path)]
    groups = plan_groups(fig4, workers=2)
    assert sorted(len(g.runs) for g in groups) == [5] * len(FIGURES["fig4"].variants)
    assert all(len({(s.figure, s.variant) for s in g.runs}) == 1 for g in groups)
    fig6 = [(s, False) for s in expand([FIGURES["fig6"]], smoke, 5, tmp_path)]
    assert sorted(len(g.runs) for g in plan_groups(fig6, workers=2)) == [2, 3]  # one variant, two workers
    assert [len(g.runs) for g in plan_groups(fig6, workers=1)] == [5]
    assert sorted(len(g.runs) for g in plan_groups(fig6, workers=16)) == [1] * 5
    mixed = [(s, s.seed == 1) for s, _ in fig6]  # an interrupted seed resumes in a group of its own
    assert sorted((g.resume, len(g.runs)) for g in plan_groups(mixed, workers=1)) == [(False, 4), (True, 1)]
    fig11 = [(s, False) for s in expand([FIGURES["fig11"]], smoke, 2, tmp_path)]
    assert plan_groups(fig11, workers=2)[0].runs[0].variant == "drqn"  # the costliest starts first


@pytest.mark.slow
def test_a_group_run_by_the_runner_equals_the_seed_trained_alone(tmp_path):
    fig, budget = FIGURES["fig10"], BUDGETS["smoke"]
    # one variant's group of two seeds: its second run is a member of a group all the same (three seeds of
    # both variants checked the same on three times the training)
    results = runner.reproduce("fig10", "smoke", tmp_path / "r", seeds=2, variants=["exponential"], workers=1, log=None)
    assert {r.status for r in results} == {"trained"}
    assert sorted(r.spec.label for r in results if r.spec.figure == "fig10") == [
        "fig10/exponential/seed0", "fig10/exponential/seed1"]
    alone = train(run_config(fig, fig.variant("exponential"), budget, 1, prey_root=tmp_path / "r" / "prey"),
                  tmp_path / "alone")
    grouped = tmp_path / "r" / "fig10" / "exponential" / "seed1"
    assert csv_rows(grouped / "metrics.csv") == csv_rows(alone / "metrics.csv")


def test_progress_says_runs_done_elapsed_and_eta(tmp_path, monkeypatch):
    lines = []

    def fake(cfgs, outs, resume, trainer, threads):
        for cfg, out in zip(cfgs, outs):
            Path(out).mkdir(parents=True)
            cols = "episode,team_return\n" + "".join(f"{e},0\n" for e in range(cfg["episodes"]))
            Path(out, "metrics.csv").write_text(cols)
        time.sleep(0.01)
        return 0.5, None

    monkeypatch.setattr(local_pool, "execute_safely", fake)
    runs = expand([FIGURES["fig5"]], BUDGETS["smoke"], 2, tmp_path)
    runner.run_all(runs, workers=1, log=lines.append)
    done = [line for line in lines if "runs done" in line]
    n = len(FIGURES["fig5"].variants)
    assert len(done) == n  # one line per finished group (one per variant)
    assert f"2/{2 * n} runs done" in done[0] and "elapsed" in done[0] and "ETA" in done[0]
    assert f"{2 * n}/{2 * n} runs done" in done[-1] and "seeds 0,1" in done[-1] and "ETA" not in done[-1]


def test_one_worker_prints_progress_while_its_group_trains(tmp_path, monkeypatch):
    # with one worker the group trains in the runner's own process; a long group must still say how far it got
    lines = []

    def slow(cfgs, outs, resume, trainer, threads):
        for episode in range(3):
            for cfg, out in zip(cfgs, outs):
                Path(out).mkdir(parents=True, exist_ok=True)
                Path(out, "metrics.csv").write_text("episode,team_return\n" + "".join(f"{e},0\n" for e in range(episode + 1)))
            time.sleep(0.3)
        return 0.9, None

    monkeypatch.setattr(local_pool, "execute_safely", slow)
    monkeypatch.setattr(local_pool, "ticking", partial(local_pool.ticking, poll=0.05))
    runs = expand([FIGURES["fig6"]], BUDGETS["smoke"], 2, tmp_path)
    runner.run_all(runs, workers=1, log=lines.append, progress_every=0.1)
    ticks = [line for line in lines if "training:" in line]
    assert ticks and all("0/2 runs done" in t and "fig6/distributed/seeds 0,1 at episode" in t for t in ticks)
    assert any("at episode 2/" in t or "at episode 3/" in t for t in ticks)  # later ticks read later progress
    assert any("2/2 runs done" in line for line in lines)  # and the group's end is still reported


def test_the_eta_of_runs_stopped_by_cpu_minutes_counts_their_cpu_time(tmp_path):
    # the schedule check's runs stop at 15 CPU minutes, usually before their planned episodes: the share of
    # that CPU time spent is the share done, where it is further along than the episodes
    runs = expand([figures_for("schedule")[0]], BUDGETS["smoke"], 1, tmp_path)
    assert all(r.config.cpu_minutes == 15.0 for r in runs)
    groups = plan_groups([(r, False) for r in runs], workers=1)
    progress = Progress(groups, lambda _line: None)
    for spec in runs:
        spec.out.mkdir(parents=True)
        (spec.out / "metrics.csv").write_text("episode,team_return,cpu_time\n0,0,100.0\n1,0,450.0\n")
    assert all(Progress.cpu_fraction(g) == 0.5 for g in groups)  # 450 of 900 CPU seconds
    assert progress.fraction() >= 0.5
    free = expand([FIGURES["fig6"]], BUDGETS["smoke"], 1, tmp_path / "free")
    assert Progress.cpu_fraction(plan_groups([(free[0], False)], 1)[0]) == 0.0


@pytest.mark.slow
def test_the_runner_log_is_flushed_when_piped():
    code = ("import time; from pursuit_marl.experiments.running.runner import say; say('started'); time.sleep(30)")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        t0 = time.time()
        line = proc.stdout.readline()
        assert line.strip() == "started" and time.time() - t0 < 20
    finally:
        proc.kill()
        proc.wait()


def test_seeds_default_to_the_figures_own_then_the_budgets(tmp_path, capsys):
    from pursuit_marl.cli import main
    from pursuit_marl.experiments.specs.figures import spec_for

    smoke = BUDGETS["smoke"]
    schedule = spec_for("schedule")
    assert schedule.seeds == 3
    assert {r.seed for r in expand([schedule], smoke, None, tmp_path)} == {0, 1, 2}
    assert {r.seed for r in expand([FIGURES["fig4"]], smoke, None, tmp_path)} == set(range(smoke.seeds))
    assert {r.seed for r in expand([schedule], smoke, 1, tmp_path)} == {0}  # --seeds wins
    assert all(r.config.device == "cuda" for r in expand([FIGURES["fig4"]], smoke, 1, tmp_path, "cuda"))
    if not __import__("torch").cuda.is_available():
        assert main(["reproduce", "fig4", "--budget", "smoke", "--device", "cuda", "--out", str(tmp_path / "r")]) == 2
        assert "no CUDA device" in capsys.readouterr().err and not (tmp_path / "r").exists()
