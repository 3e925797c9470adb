"""Training the shared prey of a results tree: which prey the figures' runs need (:func:`prey_runs`), the
runner's trainer for them (:func:`train_prey_group`), and the export and check that finish each artifact.

``reproduce`` trains the prey it lacks first, as run groups on the same workers; a prey run interrupted is
resumed, a finished one is not trained again. What the shared prey are (their settings, their world, where
they live in a tree) is in specs/shared_prey.py.
"""

from __future__ import annotations

from pathlib import Path

from ...training.config import TrainConfig
from ...training.evaluation import check_prey
from ...training.prey import CHECK_GAMES, PREY_CHECK, export_artifact, is_artifact, read_check, write_check
from ...training.rundir import load_run_config
from ..specs.budgets import Budget
from ..specs.shared_prey import prey_config, prey_world

PREY_TRAINER = "pursuit_marl.experiments.running.prey_runs:train_prey_group"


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
    from ...training.run import train_group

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


__all__ = ["PREY_TRAINER", "PREY_CHECK", "finish_artifact", "train_prey_group", "prey_runs", "artifact_complete"]
