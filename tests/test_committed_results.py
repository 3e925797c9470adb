"""The data behind the report, committed: every run's files are there, and the report is regenerated from them.

`pursuit-marl report results/quick --out docs/reproduction.md --figures-dir docs/figures` must give
the committed docs/reproduction.md byte for byte, so that a reader can check every verdict from
the data in the repository without training anything.
"""

import csv
import json
from pathlib import Path

import pytest

from pursuit_marl.experiments.judging.run_statistics import load_figure, read_evals
from pursuit_marl.experiments.reporting.report import build, build_report
from pursuit_marl.experiments.specs.figures import FIGURES
from pursuit_marl.experiments.judging.verdicts import NOT_TESTABLE

REPO = Path(__file__).resolve().parent.parent
RESULTS = Path("results/quick")  # as the report's command names it, from the repository's root


def _run_dirs():
    return sorted(p.parent for p in (REPO / RESULTS).glob("*/*/seed*/config.json") if p.parts[-4] != "prey")


def test_the_committed_report_is_regenerated_from_the_committed_data(monkeypatch):
    monkeypatch.chdir(REPO)
    assert RESULTS.is_dir(), "results/quick is the committed data behind docs/reproduction.md"
    text = build_report(RESULTS, Path("docs/reproduction.md"), Path("docs/figures"))
    assert text == Path("docs/reproduction.md").read_text(), (
        "docs/reproduction.md is not what the committed results give: regenerate it with "
        "`pursuit-marl report results/quick --out docs/reproduction.md --figures-dir docs/figures`")


def test_the_committed_verdicts_json_is_regenerated_and_decides_no_end_of_learning_without_a_plateau(monkeypatch):
    monkeypatch.chdir(REPO)
    record = build(RESULTS, Path("docs/reproduction.md"), Path("docs/figures"))[1]
    assert record == Path("docs/verdicts.json").read_text(), "regenerate docs/verdicts.json with the report"
    tests = json.loads(record)["tests"]
    assert {e["figure"] for e in tests} == {*(n for n, s in FIGURES.items() if s.origin == "paper"), "conclusion"}
    assert len({e["seeds"] for e in tests}) == 1  # every test reads the same seed count, fixed in advance
    for e in tests:
        flat = all(v["plateau"]["seeds_plateaued"] >= 0.8 * v["plateau"]["seeds"] for v in e["variants"].values())
        if e["kind"] in ("final", "convergence") and not flat:
            assert e["verdict"] == NOT_TESTABLE, e


def test_every_committed_run_has_its_reference_teams():
    """Greedy and random predators against the run's prey seed on its evaluation games (references.json)."""
    for name in FIGURES:
        for variant, seeds in load_figure(REPO / RESULTS, name).items():
            for seed, run in seeds.items():
                assert run.reference is not None, f"{name}/{variant}/seed{seed}: run `pursuit-marl reproduce all " \
                                                  f"--references-only --out results/quick`"


def test_every_committed_run_has_its_files_and_its_evaluations():
    runs = _run_dirs()
    assert runs
    for d in runs:
        for name in ("config.json", "metrics.csv", "eval.csv"):
            assert (d / name).is_file(), d / name
        config = json.loads((d / "config.json").read_text())
        evals = read_evals(d / "eval.csv")
        assert set(evals) == {"trained", "flee"}, d
        episodes = evals["trained"]["episode"]
        assert episodes[0] == 0 and len(episodes) >= 2, d  # the one before training, then during it
        if (d / "summary.json").exists():  # finished: evaluated at its last episode too
            summary = json.loads((d / "summary.json").read_text())
            assert int(episodes[-1]) == summary["episodes"], d
            assert len(episodes) == config["eval_points"] + 1 or "stopped" in summary, d
        with open(d / "metrics.csv", newline="") as f:
            assert sum(1 for _ in csv.DictReader(f)) >= int(episodes[-1]), d


def test_every_committed_prey_is_checked_and_worth_hunting():
    prey = sorted((REPO / RESULTS / "prey").glob("*/seed*"))
    assert prey
    for d in prey:
        assert (d / "prey.safetensors").stat().st_size < 1_000_000, d  # small enough to commit
        check = json.loads((d / "check.json").read_text())
        for world in check["worlds"]:
            t = world["table"]
            assert world["games"] == 1000
            assert t["greedy_vs_trained"]["team_return_mean"] <= t["greedy_vs_random"]["team_return_mean"], d
            assert world["worth_hunting"], d


@pytest.mark.parametrize("name", ["config.json", "metrics.csv", "eval.csv", "summary.json"])
def test_the_committed_data_is_small(name):
    total = sum(p.stat().st_size for p in (REPO / RESULTS).rglob(name))
    assert total < 8_000_000, f"{name}: {total} bytes under results/quick"
