"""The experiments pipeline: specs -> runner (local and Ray) -> plots -> report, and the verdict logic.

The end-to-end tests train for real at the ``smoke`` budget (seconds); the
verdict tests use synthetic metrics whose answer is known.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from pursuit_marl.errors import ConfigError
from pursuit_marl.experiments import commands, runner
from pursuit_marl.experiments.data import load_figure, stage_slices, statistic, window
from pursuit_marl.experiments.report import (FAILS, HOLDS, INCONCLUSIVE, build_report, evaluate_figure,
                                             learning_checks, verdict)
from pursuit_marl.experiments.specs import BUDGETS, FIGURES, Budget, run_config
from pursuit_marl.experiments.specs import Test as ClaimTest
from pursuit_marl.training.metrics import metric_columns

from pursuit_marl.training.metrics import TIMING_COLUMNS as TIME_COLUMNS
VERDICT_WORDS = (HOLDS, FAILS, INCONCLUSIVE)


def cli(argv: list[str]) -> int:
    """Run one of the experiments subcommands as `pursuit-marl` would."""
    parser = argparse.ArgumentParser(prog="pursuit-marl")
    commands.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def read_rows(path: Path, drop=TIME_COLUMNS) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]


def all_metrics(results: Path) -> dict[str, list[dict]]:
    return {str(p.relative_to(results)): read_rows(p) for p in sorted(results.rglob("metrics.csv"))}


@pytest.fixture(scope="module")
def smoke_fig5(tmp_path_factory) -> Path:
    """fig5 at the smoke budget, trained once through the local process pool (2 workers)."""
    out = tmp_path_factory.mktemp("results")
    rc = cli(["reproduce", "fig5", "--budget", "smoke", "--workers", "2", "--out", str(out),
              "--report", str(out / "docs" / "reproduction.md")])
    assert rc == 0
    return out


# ---------------------------------------------------------------------------- end to end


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
            assert len(read_rows(d / "metrics.csv")) == 3
    for name in ("team_return.png", "team_return.svg", "team_return.csv"):
        assert (out / "fig5" / name).stat().st_size > 0
    with open(out / "fig5" / "team_return.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["episode", "variant", "mean", "ci_low", "ci_high", "n_seeds"]
    assert {r["variant"] for r in rows} == {"distributed", "centralised"} and len(rows) == 6
    assert all(r["n_seeds"] == "2" for r in rows)

    report = (out / "docs" / "reproduction.md").read_text()
    assert "](../fig5/team_return.png)" in report
    runs = load_figure(out, "fig5")
    for claim, results in evaluate_figure(spec, runs):
        assert claim.quote in report
        for r in results:
            assert r.verdict in VERDICT_WORDS and r.seeds == 2
            assert f"**{r.verdict}** ({r.reason})" in report
    # the verdict is computed from the logged numbers: recompute one by hand
    early = {v: [statistic(runs[v][s], "early") for s in (0, 1)] for v in ("distributed", "centralised")}
    d = np.subtract(early["distributed"], early["centralised"])
    m = 0.1 * max(abs(np.mean(early["distributed"])), abs(np.mean(early["centralised"])))
    assert evaluate_figure(spec, runs)[0][1][0].verdict == verdict("greater", d, m)[0]
    for b in BUDGETS.values():
        assert f"**{b.name}**" in report
    assert "batch_size=16" in report  # the smoke settings, from the configs


def test_rerun_skips_finished_runs(smoke_fig5):
    before = {p: p.stat().st_mtime_ns for p in smoke_fig5.rglob("metrics.csv")}
    rows = all_metrics(smoke_fig5)
    results = runner.reproduce("fig5", "smoke", smoke_fig5, workers=2, log=None)
    assert [r.status for r in results] == ["skipped"] * 4
    assert {p: p.stat().st_mtime_ns for p in smoke_fig5.rglob("metrics.csv")} == before
    assert all_metrics(smoke_fig5) == rows


def test_rerun_with_another_budget_is_refused(smoke_fig5):
    manifest = (smoke_fig5 / "fig5" / "experiment.json").read_text()
    with pytest.raises(ConfigError, match="another configuration"):
        runner.reproduce("fig5", "quick", smoke_fig5, seeds=1, log=None)
    assert (smoke_fig5 / "fig5" / "experiment.json").read_text() == manifest


def test_rerun_resumes_interrupted_run(smoke_fig5, tmp_path):
    out = tmp_path / "results"
    shutil.copytree(smoke_fig5, out)
    d = out / "fig5" / "distributed" / "seed1"
    full = read_rows(d / "metrics.csv")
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
    resumed = read_rows(d / "metrics.csv")
    assert [r["episode"] for r in resumed] == ["0", "1", "2"]
    assert resumed[:2] == full[:2]  # the episodes before the checkpoint are kept as they were
    # the lost episode is played again from the checkpoint; its rollout is the same (same weights and
    # generators), only its loss may differ while replay memories are not part of a checkpoint
    assert {k: v for k, v in resumed[2].items() if k != "loss"} == {k: v for k, v in full[2].items() if k != "loss"}


def test_runner_dispatches_new_interrupted_and_finished(tmp_path, monkeypatch):
    """Which runs are started, resumed and skipped, with a recording stand-in for train()."""
    calls = []
    monkeypatch.setattr(runner, "_execute_safely",
                        lambda cfgs, outs, resume, trainer, threads: (
                            [calls.append((Path(o), resume)) for o in outs], (0.0, None))[1])
    fig, budget = FIGURES["fig10"], BUDGETS["smoke"]
    runs = runner.expand([fig], budget, 2, tmp_path)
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

    monkeypatch.setattr(runner, "_execute_safely", fake)
    runs = runner.expand([FIGURES["fig4"], FIGURES["fig10"]], BUDGETS["smoke"], 2, tmp_path)
    results = runner.run_all(runs, workers=1, log=None)
    status = {r.spec.label: r.status for r in results}
    assert status["fig10/piecewise/seed0"] == status["fig10/piecewise/seed1"] == "copied"
    assert status["fig4/graded/seed0"] == status["fig10/exponential/seed1"] == "trained"
    assert len(calls) == 6 and tmp_path / "fig10" / "piecewise" / "seed0" not in calls
    for seed in (0, 1):
        a, b = (tmp_path / f / v / f"seed{seed}" for f, v in (("fig4", "graded"), ("fig10", "piecewise")))
        assert (b / "metrics.csv").read_text() == (a / "metrics.csv").read_text()
        assert runner.run_state(runner.expand([FIGURES["fig10"]], BUDGETS["smoke"], 2, tmp_path)[seed]) == "finished"

    # a later figure finds its twin finished and copies without training
    calls.clear()
    results = runner.run_all(runner.expand([FIGURES["fig9"]], BUDGETS["smoke"], 2, tmp_path), workers=1, log=None)
    assert {r.spec.variant: r.status for r in results} == {"no_obstacles": "copied", "obstacles40": "trained"}
    assert all("obstacles40" in p.as_posix() for p in calls)

    # a failed run fails its twins too, with a reason
    monkeypatch.setattr(runner, "_execute_safely", lambda cfgs, outs, resume, trainer, threads: (0.0, "RuntimeError: boom"))
    results = runner.run_all(runner.expand([FIGURES["fig5"]], BUDGETS["smoke"], 1, tmp_path / "f"), workers=1,
                             log=None)
    assert [r.status for r in results] == ["failed", "failed"]


def _learners_available() -> bool:
    return all(importlib.util.find_spec(f"pursuit_marl.learners.{m}") is not None for m in ("a2c", "drqn"))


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
        n_tests = sum(len(c.tests) for c in spec.claims)
        section = text.split(f"(`{name}`)")[1].split("\n## ")[0]
        assert sum(section.count(f"**{w}**") for w in VERDICT_WORDS) == n_tests
    for name in ("contribution_shares.png", "cooperative_capability.png", "cooperation.csv"):
        assert (out / "fig6" / name).exists()
    assert "![fig6: Cooperative capability by stage]" in text
    if not _learners_available():
        pytest.skip("fig11 not run: the A2C and DRQN learners are not implemented yet (the other figures passed)")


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


def test_ray_backend_matches_local(smoke_fig5, tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'pursuit-marl[ray]')")
    out = tmp_path / "ray_results"
    assert cli(["reproduce", "fig5", "--budget", "smoke", "--workers", "2", "--backend", "ray",
                "--out", str(out), "--no-plots"]) == 0
    local, remote = all_metrics(smoke_fig5), all_metrics(out)
    assert len(remote) == 4 and set(remote) == set(local)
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
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "r.md")]) == 0
    assert "No runs found" in (tmp_path / "r.md").read_text()


# ---------------------------------------------------------------------------- specs


def test_specs_cover_the_papers_figures():
    assert list(FIGURES) == ["fig4", "fig5", "fig6", "fig9", "fig10", "fig11"]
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
            # DRQN's batch counts windows of burn_in + seq_len steps, set by its variant; the rest take Table 2's 512
            batch = 32 if v.overrides.get("algo") == "drqn" else 512
            assert (cfg.episodes, cfg.updates_per_episode, cfg.num_envs) == (fig.paper_episodes, 1000, 1)
            if v.overrides.get("algo") != "a2c":  # A2C learns from its rollouts: it has no batch
                assert cfg.resolved()["batch_size"] == batch
    assert paper.seeds == 5
    smoke = run_config(FIGURES["fig4"], FIGURES["fig4"].variant("sparse"), BUDGETS["smoke"], 0)
    assert smoke.env == {"max_steps": 20, "reward_mode": "sparse"}  # budget env merged under the variant's
    assert run_config(FIGURES["fig9"], FIGURES["fig9"].variant("obstacles40"), paper, 0).world().num_obstacles == 40


def test_budget_algo_overrides_apply_to_that_algorithm_only_and_after_the_variant():
    base = BUDGETS["smoke"]
    budget = Budget(name="b", description="d", seeds=1, overrides=dict(base.overrides, updates_per_episode=6),
                    env=base.env, episodes=base.episodes,
                    algo_overrides={"drqn": {"updates_per_episode": 3, "batch_size": 5}})
    fig = FIGURES["fig11"]
    ups = {v.name: run_config(fig, v, budget, 0).updates_per_episode for v in fig.variants}
    assert ups == {"dueling_dqn": 6, "dqn": 6, "double_dqn": 6, "a2c": 6, "drqn": 3}
    assert run_config(fig, fig.variant("drqn"), budget, 0).batch_size == 5  # wins over the variant's 32
    # the default algorithm (a variant that names none) is matched too
    default = Budget(name="b", description="d", seeds=1, overrides=base.overrides, env=base.env,
                     episodes=base.episodes, algo_overrides={"dueling_dqn": {"lr": 0.5}})
    assert run_config(FIGURES["fig4"], FIGURES["fig4"].variant("graded"), default, 0).lr == 0.5
    assert budget.settings()["drqn runs"] == {"updates_per_episode": 3, "batch_size": 5}


# ---------------------------------------------------------------------------- verdicts


@pytest.mark.parametrize("kind,d,margin,expected", [
    ("greater", [1.0, 1.2, 0.9], 0.1, HOLDS),
    ("greater", [-1.0, -1.2, -0.9], 0.1, FAILS),
    ("greater", [0.01, -0.01, 0.0], 0.5, FAILS),  # the claimed difference is absent
    ("greater", [2.0, -1.0, 0.5], 0.1, INCONCLUSIVE),
    ("less", [-1.0, -1.2, -0.9], 0.1, HOLDS),
    ("less", [1.0, 1.2, 0.9], 0.1, FAILS),
    ("similar", [0.01, -0.02, 0.0], 0.5, HOLDS),
    ("similar", [3.0, 3.1, 2.9], 0.5, FAILS),
    ("similar", [0.6, -0.6, 0.2], 0.5, INCONCLUSIVE),
    ("near_zero", [0.0, 0.0, 0.0], 0.0, HOLDS),
    ("greater", [5.0], 0.1, INCONCLUSIVE),  # one seed: no CI
    ("greater", [1.0, float("nan")], 0.1, INCONCLUSIVE),
])
def test_verdict_rules(kind, d, margin, expected):
    assert verdict(kind, d, margin)[0] == expected


def _write_run(d: Path, team: np.ndarray, per_agent_share: np.ndarray | None = None, seed: int = 0,
               n_predators: int = 8, max_steps: int = 400, finished: bool = True) -> None:
    """A run directory in train()'s layout with the given team return per episode."""
    d.mkdir(parents=True)
    share = np.full(n_predators, 1 / n_predators) if per_agent_share is None else per_agent_share
    cols = metric_columns(n_predators)
    with open(d / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for ep, t in enumerate(team):
            s = share[ep] if share.ndim == 2 else share
            row = {"episode": ep, "step": (ep + 1) * max_steps, "team_return": t, "captures": 0, "epsilon": 0.1,
                   "loss": 0.0, "steps_per_second": 1.0, "wall_time": float(ep),
                   **{f"return_predator_{i}": t * s[i] for i in range(n_predators)},
                   **{f"hits_k{k}": 0 for k in range(1, 9)}}
            w.writerow([row.get(c, 0.0) for c in cols])
    (d / "config.json").write_text(json.dumps({"seed": seed, "episodes": len(team), "env": {"max_steps": max_steps}}))
    if finished:
        (d / "summary.json").write_text(json.dumps({"episodes": len(team), "wall_time": 1.0}))


def _curve(n, start, end, noise, rng):
    return np.linspace(start, end, n) + rng.normal(0, noise, n)


def _synthetic_fig5(root: Path, dist_early: float, cent_early: float, dist_final: float, cent_final: float,
                    noise: float = 1.0, seeds: int = 4) -> dict:
    rng = np.random.default_rng(0)
    n = 90
    for seed in range(seeds):
        for name, early, final in (("distributed", dist_early, dist_final), ("centralised", cent_early, cent_final)):
            # flat at `early` over the first third, then a ramp to `final` held over the last 10%
            t = np.concatenate([np.full(30, early), np.linspace(early, final, 50), np.full(10, final)])
            _write_run(root / "fig5" / name / f"seed{seed}", t + rng.normal(0, noise, n), seed=seed)
    return {c.quote: [r.verdict for r in rs] for c, rs in evaluate_figure(FIGURES["fig5"], load_figure(root, "fig5"))}


def test_fig5_claims_on_synthetic_metrics(tmp_path):
    early_q, final_q = (c.quote for c in FIGURES["fig5"].claims)
    v = _synthetic_fig5(tmp_path / "a", dist_early=50, cent_early=10, dist_final=100, cent_final=101)
    assert v == {early_q: [HOLDS], final_q: [HOLDS]}
    v = _synthetic_fig5(tmp_path / "b", dist_early=10, cent_early=50, dist_final=100, cent_final=40)
    assert v == {early_q: [FAILS], final_q: [FAILS]}
    v = _synthetic_fig5(tmp_path / "c", dist_early=30, cent_early=30, dist_final=100, cent_final=80, noise=60,
                        seeds=3)
    assert v == {early_q: [INCONCLUSIVE], final_q: [INCONCLUSIVE]}


def test_fig4_sparse_converges_to_zero_on_synthetic_metrics(tmp_path):
    rng = np.random.default_rng(1)
    for seed in range(3):
        _write_run(tmp_path / "fig4" / "sparse" / f"seed{seed}", _curve(100, -60, 0, 0.5, rng), seed=seed)
        _write_run(tmp_path / "fig4" / "graded" / f"seed{seed}", _curve(100, 5, 120, 2, rng), seed=seed)
    got = [[r.verdict for r in rs] for _, rs in evaluate_figure(FIGURES["fig4"], load_figure(tmp_path, "fig4"))]
    assert got == [[HOLDS], [HOLDS], [HOLDS, HOLDS]]


def test_learning_check_per_variant(tmp_path):
    """A rising curve is learning, also from a negative start; a flat one is not; the report says which."""
    rng = np.random.default_rng(3)
    for seed in range(3):
        _write_run(tmp_path / "fig4" / "sparse" / f"seed{seed}", _curve(60, -300, -15, 1.0, rng), seed=seed)
        _write_run(tmp_path / "fig4" / "graded" / f"seed{seed}", _curve(60, 0.5, 0.5, 0.2, rng), seed=seed)
    found = learning_checks(FIGURES["fig4"], load_figure(tmp_path, "fig4"))
    checks = {label: r.verdict for label, r, _ in found}
    rising = {label: k for label, _, k in found}
    labels = {v.name: v.label for v in FIGURES["fig4"].variants}
    assert checks[labels["sparse"]] == HOLDS
    assert checks[labels["graded"]] in (FAILS, INCONCLUSIVE)
    assert rising[labels["sparse"]] == 3 and rising[labels["graded"]] < 3
    text = build_report(tmp_path, tmp_path / "report.md")
    assert "Learning shown (final return above initial, CI of the difference above 0) by 1 of" in text
    assert f"fig4 {labels['sparse']}: yes (3 of 3 seeds rising)" in text
    assert f"fig4 {labels['graded']}: yes" not in text
    # fig4 learned in one of its two variants; the other figures were not run
    assert "Figures where some variant showed learning: 1 of 6 (fig4); where every variant did: 0 of 6 (none)." in text
    shutil.rmtree(tmp_path / "fig4" / "graded")
    for seed in range(3):  # now the graded reward rises too
        _write_run(tmp_path / "fig4" / "graded" / f"seed{seed}", _curve(60, 0.5, 30, 0.2, rng), seed=seed)
    text = build_report(tmp_path, tmp_path / "report.md")
    assert "Figures where some variant showed learning: 1 of 6 (fig4); where every variant did: 1 of 6 (fig4)." in text


def test_fig6_cooperation_on_synthetic_metrics(tmp_path):
    """Unequal shares early, equal later: P falls, the claims about P hold and the shares are computed."""
    n, N = 90, 4
    early = np.array([0.55, 0.25, 0.15, 0.05])
    shares = np.array([early + (np.full(N, 0.25) - early) * min(1.0, ep / 45) for ep in range(n)])
    rng = np.random.default_rng(2)
    for seed in range(3):
        _write_run(tmp_path / "fig6" / "distributed" / f"seed{seed}", 40 + rng.normal(0, 1, n), shares,
                   seed=seed, n_predators=N, max_steps=400)
    runs = load_figure(tmp_path, "fig6")
    r0 = runs["distributed"][0]
    assert r0.num_predators == 4 and r0.steps_per_episode == 400
    # P by hand for the later stage (episodes 61-90): all shares are 1/4 there, so P = 0
    assert statistic(r0, "p_later") == pytest.approx(0.0, abs=1e-9)
    team = r0.team_return[:30]
    by_hand = np.std((team[:, None] * shares[:30]).mean(0) / 400)
    assert statistic(r0, "p_early") == pytest.approx(by_hand, rel=1e-6)
    (share_claim, share_res), (p_claim, p_res) = evaluate_figure(FIGURES["fig6"], runs)
    assert [r.verdict for r in p_res] == [HOLDS, HOLDS]  # P and the spread of the shares both fall
    assert share_res[0].verdict == FAILS  # shares are far from equal over the whole run
    text = build_report(tmp_path, tmp_path / "report.md")
    assert "later (episodes 61-90)" in text and "early (episodes 1-30)" in text


def test_fig6_without_any_reward_is_inconclusive(tmp_path):
    """A team that never earned a reward has no shares and no meaningful P: no verdict either way."""
    for seed in range(3):
        _write_run(tmp_path / "fig6" / "distributed" / f"seed{seed}", np.zeros(30), seed=seed, n_predators=4)
    results = [r for _, rs in evaluate_figure(FIGURES["fig6"], load_figure(tmp_path, "fig6")) for r in rs]
    assert [r.verdict for r in results] == [INCONCLUSIVE] * 3
    from pursuit_marl.experiments.plots import plot_figure

    assert (tmp_path / "fig6" / "cooperative_capability.png") in plot_figure(tmp_path, "fig6")


def test_windows_and_stages():
    assert window(100, "initial") == slice(0, 10) and window(100, "final") == slice(90, 100)
    assert window(100, "early") == slice(0, 34) and window(3, "final") == slice(2, 3)
    assert stage_slices(2100) == [slice(0, 700), slice(700, 1400), slice(1400, 2100)]
    assert stage_slices(3) == [slice(0, 1), slice(1, 2), slice(2, 3)]


def test_interrupted_runs_are_reported_as_unfinished(tmp_path):
    rng = np.random.default_rng(3)
    for seed in range(2):
        _write_run(tmp_path / "fig10" / "piecewise" / f"seed{seed}", _curve(50, 0, 50, 1, rng), seed=seed)
    _write_run(tmp_path / "fig10" / "exponential" / "seed0", _curve(20, 0, 10, 1, rng), finished=False)
    text = build_report(tmp_path, tmp_path / "r.md")
    section = text.split("(`fig10`)")[1].split("\n## ")[0]
    assert "Unfinished runs" in section and "exponential/seed0 (20/20 episodes)" in section
    assert "**inconclusive** (only 1 seed(s) with a defined value)" in section


def test_test_spec_validation():
    with pytest.raises(ValueError):
        ClaimTest("bigger", "a", "final")
    with pytest.raises(ValueError):
        ClaimTest("greater", "a", "no_such_statistic")
