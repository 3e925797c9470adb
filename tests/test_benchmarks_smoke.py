"""Every benchmark script runs from the repository's root with its defaults, on its smallest setting (--smoke).

A moved path (the committed trained prey), a renamed option or a library function a script still calls by its
old name then breaks this test, not a user. Each script runs in a process of its own, as a user runs it;
scripts that measure optional peers (the `peers` extra: magent2, pettingzoo[sisl], supersuit) are skipped
where those are not installed. gpu_check.sh is a prepared GPU session, not a script of this kind.
"""

from __future__ import annotations

import ast
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"
#: The scripts: every file of benchmarks/ that runs as a program (its helpers without a main are left out).
SCRIPTS = sorted(p.name for p in BENCHMARKS.glob("*.py") if 'if __name__ == "__main__":' in p.read_text())
#: Modules a script cannot run without, where they come from an optional extra.
NEEDS = {"_peers.py": ("pymunk", "pygame"),  # its smoke setting measures SISL pursuit: pettingzoo[sisl]
         "sb3_throughput.py": ("supersuit", "stable_baselines3")}


def test_every_script_is_known():
    """A new script joins the smoke runs by itself; this names the ones there are, so that none is lost."""
    assert {"final_vs_greedy.py", "schedule_ab.py", "group_throughput.py", "checkpoint_cost.py",
            "paper_estimate.py", "env_throughput.py"} <= set(SCRIPTS)


def test_no_script_reaches_into_the_command_line():
    """The scripts call the library, as any user's script would: what they need of the commands lives there."""
    scripts = sorted(BENCHMARKS.glob("*.py"))
    assert len(scripts) > 5, "the scripts must be found for the test to mean anything"
    for script in scripts:
        for node in ast.walk(ast.parse(script.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            cli = [n for n in names if n == "pursuit_marl.cli" or n.startswith("pursuit_marl.cli.")]
            assert not cli, (script.name, cli)


def written() -> set[str]:
    """What a run could leave in the checkout: untracked files, and what is in the root, runs/ and results/
    (the folders the scripts' defaults write to are ignored by git)."""
    out = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=all"],
                         capture_output=True, text=True, check=True).stdout
    seen = {line[3:] for line in out.splitlines() if line.startswith("??")} | {p.name for p in ROOT.iterdir()}
    return seen | {str(p.relative_to(ROOT)) for folder in ("runs", "results") if (ROOT / folder).is_dir()
                   for p in (ROOT / folder).iterdir()}


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS)
def test_the_script_runs_on_its_smallest_setting(script):
    missing = [m for m in NEEDS.get(script, ()) if importlib.util.find_spec(m) is None]
    if missing:
        pytest.skip(f"{script} needs {', '.join(missing)} (pip install -e '.[peers]')")
    before = written()
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, str(BENCHMARKS / script), "--smoke"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"{script} --smoke failed:\n{done.stdout[-2000:]}\n{done.stderr[-4000:]}"
    assert "Traceback" not in done.stderr, done.stderr[-4000:]
    assert done.stdout.strip(), f"{script} --smoke printed nothing"
    assert written() == before, f"{script} --smoke left files behind: {sorted(written() - before)}"
