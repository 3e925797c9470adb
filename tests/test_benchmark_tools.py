"""The benchmark scripts' own logic that decides what they measure (benchmarks/ is not a package)."""

import importlib.util
import json
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_final_vs_greedy_judges_the_final_checkpoint_on_paired_games(tmp_path, capsys):
    """Its verdict reads the final checkpoint only: paired with greedy on the same games, median above greedy's."""
    fvg = _load("final_vs_greedy")
    argv = ["--cpu-minutes", "5", "--episodes", "2", "--seeds", "0,1", "--games", "8", "--out", str(tmp_path / "r"),
            "--set", "height=7", "--set", "width=7", "--set", "max_steps=20", "--set", "num_envs=2",
            "--set", "updates_per_episode=2"]
    assert fvg.main(argv) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    result = json.loads(lines[-1])
    assert lines[-2] == f"paper-15x15-4v1: {result['beat_greedy']} of 2 seeds beat greedy at the final checkpoint"
    for row in result["seeds"]:
        assert row["episodes"] == 2 and row["beats_greedy"] == (row["difference_ci95"][0] > 0
                                                                and row["learned_median"] > row["greedy_median"])
        assert row["difference"] == pytest.approx(row["learned"] - row["greedy"])
    assert fvg.main(argv[:-10] + ["--prey", "trained"]) == 2
    assert "--prey-dir" in capsys.readouterr().err
