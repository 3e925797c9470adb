"""The committed report's files: no machine's folders named in them, every generated file under docs/ written
by ``pursuit-marl report`` from the committed data (and, slow: rebuilt byte for byte)."""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import pytest

from pursuit_marl.experiments.judging.run_statistics import RunData
from pursuit_marl.experiments.reporting.figure_runs import settings_table, shown_config
from pursuit_marl.experiments.reporting.report import figure_files, write_report
from pursuit_marl.experiments.running.plan import expand, portable
from pursuit_marl.experiments.specs.figures import BUDGETS, FIGURES

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "quick"
# the check of issue 44: a quote, backquote, space or parenthesis, then an absolute path into a results tree
ABSOLUTE = re.compile(r"[\"'` (]/[^\"'` ]+/results/")


def _tracked(*folders: str) -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-z", *folders], cwd=ROOT, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [ROOT / p for p in out.decode().split("\0") if p]


def absolute_paths(paths: list[Path], base: Path = ROOT) -> list[str]:
    """'file:line: text' of every line of the given text files (under ``base``) that names an absolute path into a
    results tree."""
    found = []
    for path in paths:
        try:
            text = path.read_text()
        except (UnicodeDecodeError, OSError):
            continue  # weights and images
        for i, line in enumerate(text.splitlines(), 1):
            if ABSOLUTE.search(line):
                found.append(f"{path.relative_to(base).as_posix()}:{i}: {line.strip()[:120]}")
    return found


def test_the_check_finds_an_absolute_path_and_passes_a_relative_one(tmp_path):
    bad, good = tmp_path / "bad.json", tmp_path / "good.json"
    bad.write_text('{"eval_prey": "/home/someone/pursuit/results/quick/prey/seed{seed}"}\n')
    good.write_text('{"eval_prey": "results/quick/prey/seed{seed}"}\n`results/quick/fig4`\n')
    (tmp_path / "weights.bin").write_bytes(b"\xff\xfe/x/results/")  # not text: not read
    found = absolute_paths([bad, good, tmp_path / "weights.bin"], tmp_path)
    assert [f.split(": ", 1)[0] for f in found] == ["bad.json:1"]


def test_no_committed_file_under_results_or_docs_names_an_absolute_path():
    found = absolute_paths(_tracked("results", "docs"))
    assert not found, f"{len(found)} line(s) name an absolute path, e.g. " + "; ".join(found[:5])


def test_reproduce_writes_prey_paths_relative_to_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runs = expand([FIGURES["fig4"]], BUDGETS["smoke"], 1, tmp_path.resolve() / "results")  # an absolute --out
    paths = [p for r in runs for p in (r.config.prey_checkpoint, r.config.eval_prey) if p]
    assert paths and all(not os.path.isabs(p) and p.startswith("results/prey/") for p in paths), paths
    assert portable("/somewhere/else/results/prey") == Path("/somewhere/else/results/prey")  # not under it: kept


def _run(root: Path, config: dict) -> RunData:
    return RunData("fig4", "sparse", 0, root / "fig4" / "sparse" / "seed0", {}, config, True)


def test_the_report_names_an_old_runs_absolute_prey_path_under_its_results_root(tmp_path):
    old = {"preset": "paper-20x20-8v2", "prey_checkpoint": "/work/x/results/quick/prey/paper-20x20-8v2/seed{seed}",
           "eval_prey": None}
    new = dict(old, prey_checkpoint="results/quick/prey/paper-20x20-8v2/seed{seed}")
    root = Path("results/quick")
    assert shown_config(_run(root, old))["prey_checkpoint"] == "results/quick/prey/paper-20x20-8v2/seed{seed}"
    runs = {"sparse": {0: _run(root, old), 1: _run(root, new)}}
    table = "\n".join(settings_table(runs, FIGURES["fig4"]))
    assert "/work/x" not in table and "`prey_checkpoint=results/quick/prey/paper-20x20-8v2/seed{seed}`" in table


def test_every_figure_under_docs_is_one_that_report_writes():
    committed = sorted(p.name for p in (ROOT / "docs" / "figures").iterdir())
    written = sorted(figure_files(RESULTS))
    assert committed == written, (f"not written by report: {sorted(set(committed) - set(written))}; "
                                  f"written but not committed: {sorted(set(written) - set(committed))}")


def test_every_sweep_summary_under_docs_has_its_runs_committed():
    for page in (ROOT / "docs" / "sweeps").glob("*.md"):
        assert (RESULTS / f"sweep_{page.stem}" / "experiment.json").is_file(), f"{page.name}: its sweep's runs are not committed"


@pytest.mark.slow
def test_report_rebuilds_docs_byte_for_byte_from_the_committed_data(tmp_path, monkeypatch):
    """The one command of the report's first line, run in a folder that holds only the committed results, writes
    docs/reproduction.md, verdicts.json, the sweep summaries and every figure exactly as committed."""
    (tmp_path / "results").symlink_to(ROOT / "results", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    write_report(Path("results/quick"), Path("docs/reproduction.md"), Path("docs/figures"))
    docs = ROOT / "docs"
    expected = ([docs / "reproduction.md", docs / "verdicts.json"] + sorted((docs / "sweeps").glob("*.md"))
                + sorted((docs / "figures").iterdir()))
    differ = [p.relative_to(docs).as_posix() for p in expected
              if (tmp_path / "docs" / p.relative_to(docs)).read_bytes() != p.read_bytes()]
    assert not differ, f"rebuilt differently: {differ}"
    assert sorted(p.name for p in (tmp_path / "docs" / "figures").iterdir()) == sorted(p.name for p in (docs / "figures").iterdir())
    assert json.loads((tmp_path / "docs" / "verdicts.json").read_text())["tests"]
