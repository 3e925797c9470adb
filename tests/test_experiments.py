"""The experiments pipeline: specs -> runner (local and Ray) -> plots -> report, end to end.

These tests train for real at the ``smoke`` budget (seconds). The statistics, verdict
rules and report sections on synthetic metrics whose answer is known are in
test_statistics.py and test_verdicts.py.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from pursuit_marl.errors import ConfigError
from pursuit_marl.cli import COMMANDS, build_parser
from pursuit_marl.experiments.running import local_pool, runner
from pursuit_marl.experiments.running.plan import expand
from pursuit_marl.experiments.judging.run_statistics import load_figure, statistic
from pursuit_marl.experiments.running.results_tree import run_state
from pursuit_marl.experiments.specs.figures import BUDGETS, EXTRA, FIGURES, SWEEPS, Budget, figures_for, run_config
from pursuit_marl.experiments.reporting.markdown import seed_ranges as _seed_ranges
from pursuit_marl.experiments.judging.verdicts import (FAILS, HOLDS, INCONCLUSIVE, NOT_TESTABLE, evaluate_figure,
                                               evaluate_robustness, verdict)

from helpers import csv_rows

VERDICT_WORDS = (HOLDS, FAILS, INCONCLUSIVE, NOT_TESTABLE)


def cli(argv: list[str]) -> int:
    """Run one of the experiments subcommands as `pursuit-marl` would, its errors raised (not printed)."""
    args = build_parser().parse_args(argv)
    return COMMANDS[args.command](args)


def all_metrics(results: Path) -> dict[str, list[dict]]:
    return {str(p.relative_to(results)): csv_rows(p) for p in sorted(results.rglob("metrics.csv"))}


@pytest.fixture(scope="module")
def smoke_fig5(tmp_path_factory) -> Path:
    """fig5 at the smoke budget, trained once through the local process pool (2 workers). The tests that use
    it are marked slow, and put in one xdist_group so that `make test` (pytest-xdist, --dist loadgroup) runs
    them on one worker, where the fixture trains once."""
    out = tmp_path_factory.mktemp("results")
    rc = cli(["reproduce", "fig5", "--budget", "smoke", "--workers", "2", "--out", str(out),
              "--report", str(out / "docs" / "reproduction.md")])
    assert rc == 0
    return out


def test_every_test_of_the_trained_fig5_runs_is_slow_and_in_their_xdist_group():
    """A test that reads smoke_fig5 without both marks would train fig5 in make test-fast, or a second time on
    the other make test worker."""
    import inspect

    users = [f for name, f in globals().items() if name.startswith("test_") and callable(f)
             and "smoke_fig5" in inspect.signature(f).parameters]
    assert len(users) >= 10, "the tests of the fixture must be found for this to mean anything"
    for f in users:
        marks = {(m.name, m.args) for m in getattr(f, "pytestmark", [])}
        assert ("slow", ()) in marks and ("xdist_group", ("smoke_fig5",)) in marks, f.__name__


# ---------------------------------------------------------------------------- end to end


@pytest.mark.slow
@pytest.mark.xdist_group("smoke_fig5")
def test_smoke_fig5_end_to_end(smoke_fig5):
    out = smoke_fig5
    spec, budget = FIGURES["fig5"], BUDGETS["smoke"]
    for v in spec.variants:
        for seed in range(budget.seeds):
            d = out / "fig5" / v.name / f"seed{seed}"
            assert (d / "summary.json").exists() and (d / "metrics.csv").exists()
            cfg = json.loads((d / "config.json").read_text())
            assert cfg["seed"] == seed and cfg["episodes"] == 3
            assert cfg["batch_size"] == 16 and cfg["updates_per_episode"] == 2 and cfg["env"]["max_steps"] == 20
            assert cfg["mode"] == v.overrides["mode"]
            # the protocol: every run plays the tree's trained prey of its seed, or (the robustness twins)
            # scripted fleeing prey, and is evaluated against those trained prey either way
            shared = str(out / "prey" / "paper-20x20-8v2" / "seed{seed}")
            if v.robustness_of:
                assert cfg["prey"] == "flee" and cfg["eval_prey"] == shared
            else:
                assert (cfg["prey"], cfg["prey_checkpoint"]) == ("learned", shared)
            assert len(csv_rows(d / "metrics.csv")) == 3
            evals = csv_rows(d / "eval.csv", drop=("cpu_time",))
            assert [(r["episode"], r["opponent"]) for r in evals] == [(str(e), o) for e in range(4)
                                                                      for o in ("trained", "flee")]
    for seed in range(budget.seeds):  # the shared prey: trained once per seed, exported and checked
        prey = out / "prey" / "paper-20x20-8v2" / f"seed{seed}"
        assert (prey / "prey.safetensors").stat().st_size > 0
        check = json.loads((prey / "check.json").read_text())
        assert {"greedy_vs_trained", "greedy_vs_random", "random_vs_flee"} <= set(check["worlds"][0]["table"])
    for name in ("team_return.png", "team_return.svg", "team_return.csv", "training_return.png"):
        assert (out / "fig5" / name).stat().st_size > 0
    with open(out / "fig5" / "team_return.csv", newline="") as f:  # the evaluations' curves
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["games", "variant", "mean", "ci_low", "ci_high", "n_seeds"]
    assert {r["variant"] for r in rows} == {v.name for v in spec.variants} and len(rows) == 4 * len(spec.variants)
    assert all(r["n_seeds"] == "2" for r in rows)
    assert [r["games"] for r in rows[:4]] == ["0", "1", "2", "3"]  # smoke plays one world per episode

    report = (out / "docs" / "reproduction.md").read_text()
    assert "](../fig5/team_return.png)" in report and "](../fig5/training_return.png)" in report
    # the shared prey's check, as a table per world: greedy and random predators against three kinds of prey
    prey = report.split("## The shared prey")[1].split("## Deviations")[0]
    assert "`paper-20x20-8v2` (0 obstacles" in prey and "prey seeds 0, 1)" in prey and "of 2** prey seeds" in prey
    assert all(f"| {h} | {p} |" in prey for h in ("greedy", "random") for p in ("flee", "random", "trained"))
    assert "Evaluations per run: 4, each of 128 fixed games per opponent" in report
    runs = load_figure(out, "fig5")
    for claim, results in evaluate_figure(spec, runs):
        assert claim.quote in report
        for r in results:
            assert r.verdict in VERDICT_WORDS and r.seeds == 2
            assert f"**{r.verdict}** ({r.reason})" in report
    # the verdict is computed from the logged numbers: recompute one by hand
    early = {v: [statistic(runs[v][s], "early") for s in (0, 1)] for v in ("distributed", "centralised")}
    d = np.subtract(early["distributed"], early["centralised"])
    m = 0.25 * max(abs(np.mean(early["distributed"])), abs(np.mean(early["centralised"])))  # "far": strong margin
    first_claim = evaluate_figure(spec, runs)[0][1]
    assert first_claim[2].test.stat_a == "early" and first_claim[2].verdict == verdict("greater", d, m, strong=True)[0]
    for claim, results in evaluate_robustness(spec, runs):  # the scripted-prey line
        for r in results:
            assert f"**{r.verdict}** ({r.reason})" in report.split("Robustness:")[1]
    for b in BUDGETS.values():
        assert f"**{b.name}**" in report
    assert "batch_size=16" in report  # the smoke settings, from the configs
    assert "## Deviations from the paper" in report and "| steps per game | 400 " in report  # smoke plays 20


@pytest.mark.slow
@pytest.mark.xdist_group("smoke_fig5")
def test_rerun_skips_finished_runs(smoke_fig5):
    before = {p: p.stat().st_mtime_ns for p in smoke_fig5.rglob("metrics.csv")}
    rows = all_metrics(smoke_fig5)
    results = runner.reproduce("fig5", "smoke", smoke_fig5, workers=2, log=None)
    assert [r.status for r in results] == ["skipped"] * 2 * len(FIGURES["fig5"].variants)
    assert {p: p.stat().st_mtime_ns for p in smoke_fig5.rglob("metrics.csv")} == before
    assert all_metrics(smoke_fig5) == rows


@pytest.mark.slow
@pytest.mark.xdist_group("smoke_fig5")
def test_rerun_with_another_budget_is_refused(smoke_fig5):
    manifest = (smoke_fig5 / "fig5" / "experiment.json").read_text()
    with pytest.raises(ConfigError, match="another configuration"):
        runner.reproduce("fig5", "quick", smoke_fig5, seeds=1, log=None)
    assert (smoke_fig5 / "fig5" / "experiment.json").read_text() == manifest


@pytest.mark.slow
@pytest.mark.xdist_group("smoke_fig5")
def test_more_seeds_of_some_variants(smoke_fig5, tmp_path):
    """--variants runs only the named variants' seeds; the manifest keeps what the others were asked for."""
    out = tmp_path / "results"
    shutil.copytree(smoke_fig5, out)
    others = {p: p.stat().st_mtime_ns for p in out.rglob("metrics.csv")}
    results = runner.reproduce("fig5", "smoke", out, seeds=3, variants=["distributed"], log=None)
    status = {r.spec.label: r.status for r in results if r.spec.figure == "fig5"}
    assert status == {"fig5/distributed/seed0": "skipped", "fig5/distributed/seed1": "skipped",
                      "fig5/distributed/seed2": "trained"}
    assert (out / "fig5" / "distributed" / "seed2" / "summary.json").exists()
    assert not (out / "fig5" / "centralised" / "seed2").exists()
    assert all(p.stat().st_mtime_ns == t for p, t in others.items())
    names = [v.name for v in FIGURES["fig5"].variants]
    manifest = json.loads((out / "fig5" / "experiment.json").read_text())
    assert manifest["seeds"] == {n: 3 if n == "distributed" else 2 for n in names}
    assert manifest["variants"] == names
    # the report reads every seed there is: the paired tests pair the seeds both variants have
    assert sorted(load_figure(out, "fig5")["distributed"]) == [0, 1, 2]

    runner.reproduce("fig5", "smoke", out, seeds=2, log=None)  # every variant asked for 2 again: one count
    assert json.loads((out / "fig5" / "experiment.json").read_text())["seeds"] == 2
    for bad, message in ((dict(figure="fig5", variants=["distributd"]), "fig5 has no variant 'distributd'"),
                         (dict(figure="fig5", variants=[]), "no variant given"),
                         (dict(figure="all", variants=["distributed"]), "one figure")):
        with pytest.raises(ConfigError, match=message):
            runner.reproduce(bad["figure"], "smoke", out, variants=bad["variants"], log=None)


@pytest.mark.slow
@pytest.mark.xdist_group("smoke_fig5")
def test_rerun_resumes_interrupted_run(smoke_fig5, tmp_path):
    out = tmp_path / "results"
    shutil.copytree(smoke_fig5, out)
    d = out / "fig5" / "distributed" / "seed1"
    full = csv_rows(d / "metrics.csv")
    # make it look killed after episode 2's checkpoint, halfway through episode 3
    (d / "summary.json").unlink()
    shutil.rmtree(d / "checkpoints" / "ep-000003")
    (d / "checkpoints" / "latest").write_text("ep-000002\n")
    lines = (d / "metrics.csv").read_text().splitlines()
    (d / "metrics.csv").write_text("\n".join(lines[:-1]) + "\n")
    untouched = out / "fig5" / "centralised" / "seed0" / "metrics.csv"
    mtime = untouched.stat().st_mtime_ns

    results = runner.reproduce("fig5", "smoke", out, workers=1, log=None)
    status = {r.spec.label: r.status for r in results}
    assert status.pop("fig5/distributed/seed1") == "resumed"
    assert set(status.values()) == {"skipped"}
    assert (d / "summary.json").exists()
    assert untouched.stat().st_mtime_ns == mtime
    resumed = csv_rows(d / "metrics.csv")
    assert [r["episode"] for r in resumed] == ["0", "1", "2"]
    assert resumed[:2] == full[:2]  # the episodes before the checkpoint are kept as they were
    # the lost episode is played again from the checkpoint; its rollout is the same (same weights and
    # generators), only its loss may differ while replay memories are not part of a checkpoint
    assert {k: v for k, v in resumed[2].items() if k != "loss"} == {k: v for k, v in full[2].items() if k != "loss"}


def test_runner_dispatches_new_interrupted_and_finished(tmp_path, monkeypatch):
    """Which runs are started, resumed and skipped, with a recording stand-in for train()."""
    calls = []
    monkeypatch.setattr(local_pool, "execute_safely",
                        lambda cfgs, outs, resume, trainer, threads: (
                            [calls.append((Path(o), resume)) for o in outs], (0.0, None))[1])
    fig, budget = FIGURES["fig10"], BUDGETS["smoke"]
    runs = expand([fig], budget, 2, tmp_path)
    assert [r.out.relative_to(tmp_path).as_posix() for r in runs] == [
        "fig10/piecewise/seed0", "fig10/piecewise/seed1", "fig10/exponential/seed0", "fig10/exponential/seed1"]
    for r, files in zip(runs, (("config.json", "summary.json"), ("config.json",), (), ())):
        r.out.mkdir(parents=True)
        for f in files:
            (r.out / f).write_text(json.dumps(r.config.to_dict()) if f == "config.json" else "{}")
    results = runner.run_all(runs, workers=1, log=None)
    assert sorted((r.spec.label, r.status) for r in results) == sorted(
        zip([r.label for r in runs], ["skipped", "resumed", "trained", "trained"]))
    assert sorted(calls) == sorted([(runs[1].out, True), (runs[2].out, False), (runs[3].out, False)])

    # a directory holding a run of another configuration is refused, not overwritten
    other = runs[1].config.replace(batch_size=32).to_dict()
    (runs[1].out / "config.json").write_text(json.dumps(other))
    with pytest.raises(ConfigError, match="another configuration.*batch_size"):
        runner.run_all(runs, workers=1, log=None)


def test_runs_of_the_same_settings_are_trained_once_and_copied(tmp_path, monkeypatch):
    """fig4's graded and fig10's piecewise variants are the same runs: train each seed once."""
    calls = []

    def fake(cfgs, outs, resume, trainer, threads):
        for cfg, out in zip(cfgs, outs):
            calls.append(Path(out))
            Path(out).mkdir(parents=True)
            Path(out, "config.json").write_text(json.dumps(cfg))
            Path(out, "metrics.csv").write_text(f"episode,team_return\n0,{cfg['seed']}\n")
            Path(out, "summary.json").write_text("{}")
        return 0.0, None

    monkeypatch.setattr(local_pool, "execute_safely", fake)
    runs = expand([FIGURES["fig4"], FIGURES["fig10"]], BUDGETS["smoke"], 2, tmp_path)
    results = runner.run_all(runs, workers=1, log=None)
    status = {r.spec.label: r.status for r in results}
    assert status["fig10/piecewise/seed0"] == status["fig10/piecewise/seed1"] == "copied"
    assert status["fig4/graded/seed0"] == status["fig10/exponential/seed1"] == "trained"
    assert len(calls) == 2 * (len(FIGURES["fig4"].variants) + 1) and tmp_path / "fig10" / "piecewise" / "seed0" not in calls
    for seed in (0, 1):
        a, b = (tmp_path / f / v / f"seed{seed}" for f, v in (("fig4", "graded"), ("fig10", "piecewise")))
        assert (b / "metrics.csv").read_text() == (a / "metrics.csv").read_text()
        assert run_state(expand([FIGURES["fig10"]], BUDGETS["smoke"], 2, tmp_path)[seed]) == "finished"

    # a later figure finds its twin finished and copies without training
    calls.clear()
    results = runner.run_all(expand([FIGURES["fig9"]], BUDGETS["smoke"], 2, tmp_path), workers=1, log=None)
    assert {r.spec.variant: r.status for r in results} == {"no_obstacles": "copied", "obstacles40": "trained"}
    assert all("obstacles40" in p.as_posix() for p in calls)

    # a failed run fails its twins too, with a reason
    monkeypatch.setattr(local_pool, "execute_safely", lambda cfgs, outs, resume, trainer, threads: (0.0, "RuntimeError: boom"))
    results = runner.run_all(expand([FIGURES["fig5"]], BUDGETS["smoke"], 1, tmp_path / "f"), workers=1,
                             log=None)
    assert [r.status for r in results] == ["failed"] * len(FIGURES["fig5"].variants)


def _learners_available() -> bool:
    return all(importlib.util.find_spec(f"pursuit_marl.learners.{m}") is not None for m in ("a2c", "drqn"))


@pytest.mark.slow
@pytest.mark.xdist_group("smoke_fig5")
def test_smoke_all_figures(smoke_fig5, tmp_path):
    """`reproduce all` end to end; while A2C and DRQN are missing, every other figure one by one."""
    out = tmp_path / "results"
    shutil.copytree(smoke_fig5, out)  # fig5's runs are finished already and skipped
    report = tmp_path / "reproduction.md"
    if _learners_available():
        names = list(FIGURES)
        assert cli(["reproduce", "all", "--budget", "smoke", "--workers", "1", "--out", str(out),
                    "--report", str(report)]) == 0
    else:
        names = [n for n in FIGURES if n not in ("fig11", "fig5")]  # fig5 runs in the module fixture
        for name in names:  # in this process (one worker): the pool is exercised by the fig5 fixture
            assert cli(["reproduce", name, "--budget", "smoke", "--workers", "1", "--out", str(out),
                        "--no-plots"]) == 0
        assert cli(["plot", str(out)]) == 0
        assert cli(["report", str(out), "--out", str(report)]) == 0
    text = report.read_text()
    for name in names:
        spec = FIGURES[name]
        assert (out / name / "team_return.png").exists()
        if spec.origin == "project":  # answered questions, not verdicts on claims
            section = text.split(f"(`{name}`)")[1].split("\n## ")[0]
            assert all(q.text in section for q in spec.questions) and "No runs found" not in section
            continue
        n_tests = sum(len(c.tests) for c in spec.claims)
        n_robust = sum(len(rs) for _, rs in evaluate_robustness(spec, load_figure(out, name)))
        section = text.split(f"(`{name}`)")[1].split("\n## ")[0]
        # every claim's test is judged on the ε=0 evaluations, and again on the training return where that decides
        # something (a test with no evidence on it has no verdict word); robustness once
        verdicts = sum(section.count(f"**{w}**") for w in VERDICT_WORDS)
        assert n_tests + n_robust <= verdicts <= 2 * n_tests + n_robust, (name, verdicts, n_tests, n_robust)
    for name in ("contribution_shares.png", "cooperative_capability.png", "cooperation.csv"):
        assert (out / "fig6" / name).exists()
    assert "![fig6: Cooperative capability by stage]" in text
    assert "No runs found" in text.split("# This project's questions")[1]  # the schedule check was not run
    if not _learners_available():
        pytest.skip("fig11 not run: the A2C and DRQN learners are not implemented yet (the other figures passed)")


@pytest.mark.slow
@pytest.mark.xdist_group("smoke_fig5")
def test_plot_and_report_commands_redraw_without_training(smoke_fig5, tmp_path, capsys):
    out = tmp_path / "results"
    shutil.copytree(smoke_fig5, out)
    for p in out.glob("fig5/team_return.*"):
        p.unlink()
    assert cli(["plot", str(out)]) == 0
    assert (out / "fig5" / "team_return.png").exists() and (out / "fig5" / "team_return.svg").exists()
    assert cli(["report", str(out), "--out", str(tmp_path / "r.md")]) == 0
    text = (tmp_path / "r.md").read_text()
    assert "fig5/team_return.png" in text and "No runs found" in text  # the other figures were not run
    assert cli(["report", str(out), "--out", str(tmp_path / "docs" / "r.md"),
                "--figures-dir", str(tmp_path / "docs" / "figures")]) == 0
    assert (tmp_path / "docs" / "figures" / "fig5-team_return.png").exists()
    assert "](figures/fig5-team_return.png)" in (tmp_path / "docs" / "r.md").read_text()
    assert cli(["plot", str(tmp_path / "empty")]) == 2


# ---------------------------------------------------------------------------- Ray


@pytest.mark.slow
@pytest.mark.xdist_group("smoke_fig5")
def test_ray_backend_matches_local(smoke_fig5, tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'pursuit-marl[ray]')")
    out = tmp_path / "ray_results"
    assert cli(["reproduce", "fig5", "--budget", "smoke", "--num-seeds", "1", "--workers", "2", "--backend", "ray",
                "--out", str(out), "--no-plots"]) == 0
    remote = {k: v for k, v in all_metrics(out).items() if k.startswith("fig5/")}
    local = {k: v for k, v in all_metrics(smoke_fig5).items() if k.startswith("fig5/") and "/seed0/" in k}
    assert all_metrics(out)["prey/paper-20x20-8v2/seed0/metrics.csv"] == \
        all_metrics(smoke_fig5)["prey/paper-20x20-8v2/seed0/metrics.csv"]  # the shared prey too
    assert len(remote) == len(FIGURES["fig5"].variants) and set(remote) == set(local)
    assert remote == local  # identical except the wall-clock columns


def test_ray_backend_without_ray_says_how_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    rc = cli(["reproduce", "fig5", "--budget", "smoke", "--backend", "ray", "--out", str(tmp_path)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--backend ray needs Ray" in err and "pip install 'pursuit-marl[ray]'" in err
    assert not list(tmp_path.rglob("metrics.csv"))


def test_cli_main_has_the_experiment_commands(tmp_path, monkeypatch, capsys):
    from pursuit_marl.cli import main

    monkeypatch.setitem(sys.modules, "ray", None)
    assert main(["reproduce", "fig4", "--budget", "smoke", "--backend", "ray", "--out", str(tmp_path)]) == 2
    assert "pip install 'pursuit-marl[ray]'" in capsys.readouterr().err
    capsys.readouterr()
    # a report of zero runs (e.g. a mistyped directory) is an error, and nothing is written
    (tmp_path / "r.md").write_text("the shipped report\n")
    assert main(["report", str(tmp_path / "resluts"), "--out", str(tmp_path / "r.md")]) == 2
    err = capsys.readouterr().err
    assert "no runs found under" in err and "resluts" in err and len(err.strip().splitlines()) == 1
    assert (tmp_path / "r.md").read_text() == "the shipped report\n"


# ---------------------------------------------------------------------------- specs


def test_specs_cover_the_papers_figures():
    assert list(FIGURES) == ["fig4", "fig5", "fig6", "fig9", "fig10", "fig11", "ctde"]
    assert [s.origin for s in FIGURES.values()] == ["paper"] * 6 + ["project"]
    assert FIGURES["fig6"].paper_episodes == 2100 and FIGURES["fig6"].stages == 3
    assert FIGURES["fig6"].preset == "paper-15x15-4v1" and FIGURES["fig11"].preset == "paper-30x30-8v2"
    assert [v.overrides["algo"] for v in FIGURES["fig11"].variants] == [
        "dueling_dqn", "dqn", "double_dqn", "a2c", "drqn"]
    paper = BUDGETS["paper"]
    for fig in FIGURES.values():
        for v in fig.variants:
            for b in BUDGETS.values():
                cfg = run_config(fig, v, b, seed=3)  # every combination is a valid TrainConfig
                assert cfg.seed == 3 and cfg.preset == fig.preset
            cfg = run_config(fig, v, paper, 0)
            # DRQN's batch counts windows of burn_in + seq_len steps (the paper budget's DRQN setting);
            # the rest take Table 2's 512
            batch = 32 if v.overrides.get("algo") == "drqn" else 512
            r = cfg.resolved()
            assert (cfg.episodes, cfg.updates_per_episode, cfg.num_envs, r["torso"]) == (
                fig.paper_episodes, 1000, 1, "conv")
            if cfg.algo in ("dueling_dqn", "dqn", "double_dqn", "drqn"):  # Table 2 is the DQN family's
                assert r["batch_size"] == batch and r["lr"] == 1e-4
    assert paper.seeds == 5 and BUDGETS["quick"].seeds == 5
    smoke = run_config(FIGURES["fig4"], FIGURES["fig4"].variant("sparse"), BUDGETS["smoke"], 0)
    assert smoke.env == {"max_steps": 20, "reward_mode": "sparse"}  # budget env merged under the variant's
    assert run_config(FIGURES["fig9"], FIGURES["fig9"].variant("obstacles40"), paper, 0).world().num_obstacles == 40


def test_every_run_plays_or_is_evaluated_against_its_world_and_seed_shared_prey(tmp_path):
    quick = BUDGETS["quick"]
    for fig in FIGURES.values():
        for v in fig.variants:
            cfg = run_config(fig, v, quick, 3, prey_root=tmp_path)
            name = fig.preset + ("-obstacles40" if cfg.world().num_obstacles == 40 else "")
            shared = str(tmp_path / name / "seed{seed}")
            assert cfg.eval_prey_path() == str(tmp_path / name / "seed3") and cfg.eval_points == 10
            if v.robustness_of is None:
                assert (cfg.prey, cfg.prey_checkpoint) == ("learned", shared)
            else:  # the twin differs from its main variant in the prey it trains against only
                assert cfg.prey == "flee" and cfg.eval_prey == shared
                main = run_config(fig, fig.variant(v.robustness_of), quick, 3, prey_root=tmp_path)
                assert main.replace(prey="flee", prey_checkpoint=None, eval_prey=shared) == cfg
    assert FIGURES["fig4"].robustness == {"sparse": "sparse_flee", "graded": "graded_flee"}
    assert FIGURES["fig5"].robustness == {"distributed": "distributed_flee", "centralised": "centralised_flee"}
    fig5 = {v.name: run_config(FIGURES["fig5"], v, quick, 0) for v in FIGURES["fig5"].variants}
    assert fig5["centralised_global"].learner_config().mode == "centralised"
    assert fig5["centralised_global"].learner_config().global_state


def test_budget_algo_overrides_apply_to_that_algorithm_only_and_under_the_variant():
    base = BUDGETS["smoke"]
    budget = Budget(name="b", description="d", seeds=1, overrides=dict(base.overrides, updates_per_episode=6),
                    env=base.env, episodes=base.episodes,
                    algo_overrides={"drqn": {"updates_per_episode": 3, "batch_size": 5}})
    fig = FIGURES["fig11"]
    ups = {v.name: run_config(fig, v, budget, 0).updates_per_episode for v in fig.variants}
    assert ups == {"dueling_dqn": 6, "dqn": 6, "double_dqn": 6, "a2c": 6, "drqn": 3}
    assert run_config(fig, fig.variant("drqn"), budget, 0).learner["batch_size"] == 5
    # the default algorithm (a variant that names none) is matched too; a variant's own value wins
    default = Budget(name="b", description="d", seeds=1, overrides=base.overrides, env=base.env,
                     episodes=base.episodes, algo_overrides={"dueling_dqn": {"lr": 0.5}})
    assert run_config(FIGURES["fig4"], FIGURES["fig4"].variant("graded"), default, 0).learner["lr"] == 0.5
    sweep = EXTRA["sweep_fig11"]
    picked = sweep.variant("dueling_dqn__lr=0.003__target_update=100")
    assert run_config(sweep, picked, default, 0).learner["lr"] == 0.003
    assert budget.settings()["drqn runs"] == {"updates_per_episode": 3, "batch_size": 5}
    # the quick budget: every algorithm runs with its own settings (TUNED_QUICK) and fig11's sweep picks
    # (SWEPT_QUICK["fig11"]), not the DQN family's
    from pursuit_marl.experiments.specs.budgets import SWEPT_QUICK, TUNED_QUICK

    quick = {v.name: run_config(fig, v, BUDGETS["quick"], 0) for v in fig.variants}
    for v in fig.variants:
        algo = quick[v.name].algo
        for key, value in {**TUNED_QUICK[algo], **SWEPT_QUICK.get("fig11", {}).get(algo, {})}.items():
            assert quick[v.name].resolved()[key] == value, (v.name, key)
    # a figure's sweep picks apply to that figure only: fig4 runs the same algorithm untouched
    picked = Budget(name="b", description="d", seeds=1, overrides=base.overrides, env=base.env,
                    episodes=base.episodes, algo_overrides={"dueling_dqn": {"lr": 0.25}},
                    figure_algo_overrides={"fig11": {"dueling_dqn": {"lr": 0.5, "target_update": 7}}})
    assert run_config(fig, fig.variant("dueling_dqn"), picked, 0).learner["lr"] == 0.5
    assert run_config(fig, fig.variant("dueling_dqn"), picked, 0).learner["target_update"] == 7
    assert run_config(fig, fig.variant("dqn"), picked, 0).learner_config().lr != 0.5
    assert run_config(FIGURES["fig4"], FIGURES["fig4"].variant("graded"), picked, 0).learner["lr"] == 0.25
    assert run_config(sweep, sweep.variant("dueling_dqn__lr=0.003__target_update=100"), picked, 0).learner["lr"] == 0.003
    assert picked.settings()["fig11 dueling_dqn runs"] == {"lr": 0.5, "target_update": 7}
    assert (quick["drqn"].learner["batch_size"], quick["drqn"].updates_per_episode) == (32, 32)


def test_strong_words_need_strong_tests():
    from pursuit_marl.experiments.specs.spec_types import check_spec as _check
    from pursuit_marl.experiments.specs.figures import CONCLUSION, Claim, FigureSpec, Test, Variant

    for fig in [*FIGURES.values(), CONCLUSION]:
        for claim in fig.claims:
            ordered = [t for t in claim.tests if t.kind in ("greater", "less")]
            assert all(t.strong == claim.strong for t in ordered), claim.quote
    assert [c.strong for c in FIGURES["fig11"].claims if c.tests] == [False, False, False, True]
    assert [c.strong for c in CONCLUSION.claims if c.tests] == [False, True]  # "much better"
    a, b = Variant("a", "A"), Variant("b", "B")
    with pytest.raises(ValueError, match="no test and no reason"):  # a claim left untested says why
        _check(FigureSpec("f", "t", "Fig. 0", "paper-15x15-4v1", (a, b), (Claim("A is better than B"),)))
    with pytest.raises(ValueError, match="strong"):  # "far" with a plain test is refused
        _check(FigureSpec("f", "t", "Fig. 0", "paper-15x15-4v1", (a, b),
                          (Claim("A is far better than B", (Test("greater", "a", "final", "b", "final"),)),)))
    with pytest.raises(ValueError, match="strong"):  # and a strong test needs the word
        _check(FigureSpec("f", "t", "Fig. 0", "paper-15x15-4v1", (a, b),
                          (Claim("A is better than B", (Test("greater", "a", "final", "b", "final", strong=True),)),)))
    with pytest.raises(ValueError):
        Test("similar", "a", "final", "b", "final", strong=True)
    with pytest.raises(ValueError):
        Test("bigger", "a", "final")
    with pytest.raises(ValueError):
        Test("greater", "a", "no_such_statistic")


def test_schedule_check_compares_the_budgets_schedules_and_fig6s_own():
    spec = EXTRA["schedule"]
    assert spec.origin == "project" and spec.x_axis == "cpu_minutes" and spec.seeds == 3
    assert spec.preset == FIGURES["fig6"].preset and "schedule" not in [f.name for f in figures_for("all")]
    paper, quick = (spec.variant(f"{n}_schedule").overrides for n in ("paper", "quick"))
    assert {k: paper[k] for k in ("num_envs", "updates_per_episode", "batch_size", "target_update", "lr")} == {
        "num_envs": 1, "updates_per_episode": 1000, "batch_size": 512, "target_update": 1000, "lr": 1e-4}
    assert (quick["num_envs"], quick["updates_per_episode"], quick["batch_size"]) == (16, 64, 256)
    # the third schedule is the one fig6's runs train with at the quick budget, whatever that is made of
    fig6_run = run_config(FIGURES["fig6"], FIGURES["fig6"].variants[0], BUDGETS["quick"], 0)
    own = spec.variant("fig6_schedule").overrides
    fig6_fields = fig6_run.resolved()
    assert {k: v for k, v in own.items() if k != "episodes"} == {k: fig6_fields[k] for k in own if k != "episodes"}
    assert own["num_envs"] != quick["num_envs"]  # fig6's world has a schedule of its own at this budget
    try:
        cfg = run_config(spec, spec.variant("paper_schedule"), BUDGETS["quick"], 0)
    except ConfigError as err:  # until TrainConfig gains cpu_minutes (runs that stop after a CPU time)
        assert "cpu_minutes" in str(err)
    else:
        assert cfg.cpu_minutes == 15 and cfg.num_envs == 1 and cfg.learner["precision"] == "bfloat16"


def test_sweep_gives_every_algorithm_a_grid_of_the_same_size():
    sweep = SWEEPS["sweep_fig11"]
    spec = EXTRA["sweep_fig11"]
    sizes = {name: len(sweep.settings(name)) for name in sweep.grids}
    assert set(sizes) == {v.name for v in FIGURES["fig11"].variants} and set(sizes.values()) == {6}
    assert len(spec.variants) == 30 and spec.origin == "sweep" and spec.seeds == 2
    cfg = run_config(spec, spec.variant("a2c__lr=0.0003__n_steps=20"), BUDGETS["quick"], 1)
    assert (cfg.algo, cfg.learner["lr"], cfg.learner["n_steps"], cfg.seed) == ("a2c", 3e-4, 20, 1001)  # sweep seeds apart from the figures'
    assert cfg.episodes == run_config(FIGURES["fig11"], FIGURES["fig11"].variant("a2c"), BUDGETS["quick"], 0).episodes == 32
    uneven = type(sweep)(name="s", figure="fig11", grids={**sweep.grids, "a2c": {"lr": (1e-3,)}}, why={})
    with pytest.raises(ValueError, match="same size"):
        uneven.spec()


@pytest.mark.slow
@pytest.mark.xdist_group("smoke_fig5")
def test_shared_prey_are_trained_once_and_an_unchecked_one_is_finished(smoke_fig5, tmp_path):
    """A rerun trains no prey again; prey whose run finished but whose export and check were lost (a kill
    between them) are exported and checked without training, and the figure's runs are skipped."""
    out = tmp_path / "results"
    shutil.copytree(smoke_fig5, out)
    prey = out / "prey" / "paper-20x20-8v2" / "seed0"
    weights = (prey / "prey.safetensors").read_bytes()
    (prey / "check.json").unlink()
    (prey / "prey.safetensors").unlink()
    lines = []
    results = runner.reproduce("fig5", "smoke", out, workers=1, log=lines.append)
    assert {r.status for r in results} == {"skipped"}
    assert (prey / "prey.safetensors").read_bytes() == weights and (prey / "check.json").is_file()
    assert any("shared prey: 1 of 2 to train" in line for line in lines)


@pytest.mark.slow
@pytest.mark.xdist_group("smoke_fig5")
def test_reference_teams_are_played_once_on_the_evaluation_games(smoke_fig5, tmp_path):
    """reproduce plays the greedy and random predators against each prey seed on the runs' evaluation games; the
    step is resumable (a second call plays nothing) and deterministic (a fresh play gives the same numbers)."""
    from pursuit_marl.env import PursuitConfig
    from pursuit_marl.experiments.running.reference_teams import REFERENCES_FILE, write_references
    from pursuit_marl.training.evaluation import scripted_references

    out = tmp_path / "results"
    shutil.copytree(smoke_fig5, out)
    for seed in range(BUDGETS["smoke"].seeds):
        prey = out / "prey" / "paper-20x20-8v2" / f"seed{seed}"
        entries = json.loads((prey / REFERENCES_FILE).read_text())["entries"]
        assert len(entries) == 1 and entries[0]["games"] == 128 and entries[0]["world"]["max_steps"] == 20
        world = PursuitConfig.from_dict(entries[0]["world"])
        assert scripted_references(prey, world, 128) == {t: entries[0][t] for t in ("greedy", "random")}
    before = {p: p.stat().st_mtime_ns for p in out.rglob(REFERENCES_FILE)}
    assert write_references(out, ["fig5"]) == [] and all(p.stat().st_mtime_ns == t for p, t in before.items())
    (out / "prey" / "paper-20x20-8v2" / "seed1" / REFERENCES_FILE).unlink()  # lost: played again, alone
    assert cli(["reproduce", "fig5", "--references-only", "--out", str(out)]) == 0
    assert sorted(before) == sorted(out.rglob(REFERENCES_FILE))
    runs = load_figure(out, "fig5")
    assert all(r.reference is not None for seeds in runs.values() for r in seeds.values())


def test_the_prey_seeds_are_listed_in_numeric_order_with_ranges():
    # read from directory names, "10" sorts before "2"; the report lists them as numbers
    assert _seed_ranges([10, 2, 0, 1, 11, 12, 1000, 1001, 7]) == "0-2, 7, 10-12, 1000, 1001"
    assert _seed_ranges([3]) == "3" and _seed_ranges([4, 5]) == "4, 5"
