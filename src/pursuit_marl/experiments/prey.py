"""The shared prey of a results tree: one prey team per world and seed, trained before the figures' runs.

``<out>/prey/<world>/seed<s>/`` is a prey artifact (:mod:`pursuit_marl.training.prey`): the prey
trained against the scripted greedy predators with the prey's own settings, frozen, and checked, in
the world the figures' runs play them in (:func:`prey_world`: the preset, and its obstacle count).
Every figure run of seed s in that world plays those prey (``prey_checkpoint``) or is evaluated
against them (``eval_prey``), whatever its algorithm, so paired comparisons are against the same
opponent. ``reproduce`` trains the prey it lacks first, as
run groups on the same workers; a prey run interrupted is resumed, a finished one is not trained again.
"""

from __future__ import annotations

from pathlib import Path

from ..env import PursuitConfig
from ..training.config import TrainConfig
from ..training.evaluation import check_prey
from ..training.prey import (CHECK_GAMES, PREY_CHECK, PREY_LEARNER, export_artifact, is_artifact, read_check,
                             write_check)
from ..training.rundir import load_run_config
from .budgets import Budget

PREY_FIGURE = "prey"  # <out>/prey/<world>/seed<s>: laid out as a figure's runs, so the runner runs them
PREY_TRAINER = "pursuit_marl.experiments.prey:train_prey_group"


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


def artifact_complete(path: Path) -> bool:
    """Whether a prey run has been exported and checked (it needs neither again)."""
    return is_artifact(path) and read_check(path) is not None


def finish_artifact(path: str | Path, games: int = CHECK_GAMES) -> dict:
    """Export a finished prey run's network and check it in the world it trained in (check.json)."""
    path = Path(path)
    export_artifact(path)
    prey_run = load_run_config(path)
    checks = [check_prey(path, prey_run.world(), games=games)]  # in the world the prey trained in, and will play
    check = {"preset": prey_run.preset, "prey_seed": prey_run.seed, "worlds": checks,
             "worth_hunting": all(c["worth_hunting"] for c in checks)}
    write_check(path, check)
    return check


def train_prey_group(configs, outs: list[Path], resume: bool = False) -> list[Path]:
    """The runner's trainer for prey runs (``train_group``'s signature): train them as one run group, then
    finish each artifact."""
    from ..training.run import train_group

    written = train_group(configs, outs, resume=resume)
    for out in written:
        if not artifact_complete(out):
            finish_artifact(out)
    return written


def prey_runs(configs, budget: Budget, root: Path) -> list[tuple[str, int, TrainConfig, Path]]:
    """(world name, seed, prey TrainConfig, directory) of every prey the given run configs need."""
    needed: dict[tuple[str, int], tuple[str, dict]] = {}
    for c in configs:
        if c.prey_checkpoint or c.eval_prey:
            name, env = prey_world(c.preset, c.env)
            needed[(name, c.seed)] = (c.preset, env)
    out = []
    for (name, seed), (preset, env) in needed.items():
        config = prey_config(preset, seed, budget.prey_episodes, env={**budget.env, **env}, **budget.prey_overrides)
        out.append((name, seed, config, root / name / f"seed{seed}"))
    return out


__all__ = ["PREY_FIGURE", "PREY_TRAINER", "PREY_CHECK", "prey_template", "prey_world", "finish_artifact",
           "train_prey_group", "prey_runs", "artifact_complete"]
