"""The shared prey of a results tree: one prey team per world and seed, trained before the figures' runs.

``<out>/prey/<world>/seed<s>/`` is a prey artifact (:mod:`pursuit_marl.training.prey`): the prey
trained against the scripted greedy predators with the prey's own settings (:func:`prey_config`), frozen,
and checked, in the world the figures' runs play them in (:func:`prey_world`: the preset, and its obstacle
count). Every figure run of seed s in that world plays those prey (``prey_checkpoint``) or is evaluated
against them (``eval_prey``), whatever its algorithm, so paired comparisons are against the same
opponent. Training them is running/prey_runs.py's.
"""

from __future__ import annotations

from pathlib import Path

from ...env import PursuitConfig
from ...training.config import TrainConfig
from ...training.prey import PREY_LEARNER

PREY_FIGURE = "prey"  # <out>/prey/<world>/seed<s>: laid out as a figure's runs, so the runner runs them


def prey_config(preset: str, seed: int, episodes: int, env: dict | None = None, **overrides) -> TrainConfig:
    """The TrainConfig of the prey run of one world and prey seed: team 'prey' (against the scripted greedy
    predators) with the prey's own settings (PREY_LEARNER), ``overrides`` over them."""
    return TrainConfig.from_dict({"preset": preset, "env": dict(env or {}), "team": "prey", "episodes": episodes,
                                  "seed": seed, "progress": False, "checkpoint_every": max(1, episodes // 4),
                                  "eval_points": 0, **PREY_LEARNER, **overrides})


def prey_world(preset: str, env: dict | None = None) -> tuple[str, dict]:
    """The world a figure run's prey are trained in: (its directory name, its env overrides). The preset,
    with the run's obstacle count where it sets one: prey learn to flee among the obstacles they will meet
    (fig9's 40 obstacles trap prey trained in an open field: greedy predators score 1,029 per game against
    them there, 143 in the open;
    docs/benchmarks.md, "The figures' trained prey, and what the evaluations cost"). Rewards and game rules
    other than the obstacles are the preset's, as the prey's own reward does not depend on the predators'
    reward mode."""
    n = (env or {}).get("num_obstacles")
    if n is None or n == PursuitConfig.preset(preset).num_obstacles:
        return preset, {}
    return f"{preset}-obstacles{n}", {"num_obstacles": n}


def prey_template(root: str | Path, preset: str, env: dict | None = None) -> str:
    """The prey_checkpoint of a figure run on ``preset`` (with ``env``) whose tree's prey live under ``root``."""
    return str(Path(root) / prey_world(preset, env)[0] / "seed{seed}")
