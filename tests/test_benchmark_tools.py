"""The benchmark scripts' own logic that decides what they measure (benchmarks/ is not a package)."""

import importlib.util
import json
from pathlib import Path

import pytest

from pursuit_marl.errors import ConfigError
from pursuit_marl.experiments.budgets import BUDGETS
from pursuit_marl.experiments.specs import FIGURES, run_config

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_budget_ab_arms_are_the_reproduction_runs_with_the_alternative_over_them():
    ab = _load("budget_ab")
    fig = FIGURES["fig4"]
    graded = next(v for v in fig.variants if v.name == "graded")
    budget = ab.arm_configs("fig4", "graded", [0, 3], {})
    assert budget == [run_config(fig, graded, BUDGETS["quick"], s).to_dict() for s in (0, 3)]
    alt = ab.arm_configs("fig4", "graded", [0, 3], {"num_envs": 64, "episodes": 41})
    for b, a in zip(budget, alt):
        assert a["num_envs"] == 64 and a["episodes"] == 41 and a["seed"] == b["seed"]
        # both arms play the same shared trained prey
        assert b["prey"] == "learned" and a["prey_checkpoint"] == b["prey_checkpoint"]
        assert {k: v for k, v in a.items() if k not in ("num_envs", "episodes")} == \
               {k: v for k, v in b.items() if k not in ("num_envs", "episodes")}


@pytest.mark.parametrize("figure, variant, alt, match", [
    ("fig99", "graded", {}, "unknown figure"),
    ("fig4", "nope", {}, "no variant 'nope'"),
    ("fig4", "graded", {"bogus": 1}, "bogus"),
    ("fig4", "graded", {"num_envs": 0}, "num_envs"),
])
def test_budget_ab_refuses_a_bad_arm_before_training(figure, variant, alt, match):
    with pytest.raises(ConfigError, match=match):
        _load("budget_ab").arm_configs(figure, variant, [0], alt)


def test_final_vs_greedy_judges_the_final_checkpoint_on_paired_games(tmp_path, capsys):
    """Its verdict reads the final checkpoint only: paired with greedy on the same games, median above greedy's."""
    fvg = _load("final_vs_greedy")
    argv = ["--cpu-minutes", "5", "--episodes", "2", "--seeds", "0,1", "--games", "8", "--out", str(tmp_path / "r"),
            "--set", 'env={"height":7,"width":7,"max_steps":20}', "--set", "num_envs=2",
            "--set", "updates_per_episode=2"]
    assert fvg.main(argv) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    result = json.loads(lines[-1])
    assert lines[-2] == f"paper-15x15-4v1: {result['beat_greedy']} of 2 seeds beat greedy at the final checkpoint"
    for row in result["seeds"]:
        assert row["episodes"] == 2 and row["beats_greedy"] == (row["difference_ci95"][0] > 0
                                                                and row["learned_median"] > row["greedy_median"])
        assert row["difference"] == pytest.approx(row["learned"] - row["greedy"])
    assert fvg.main(argv[:-6] + ["--prey", "trained"]) == 2
    assert "--prey-dir" in capsys.readouterr().err
