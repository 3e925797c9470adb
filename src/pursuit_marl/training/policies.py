"""Learned teams of a finished (or checkpointed) run, as team policies for evaluation and rendering."""

from __future__ import annotations

import json
from pathlib import Path

import torch

from ..errors import CheckpointError, ConfigError
from .checkpoint import check_tensors_match, latest_checkpoint, load_checkpoint
from .config import TrainConfig
from .teams import LearningTeam, ScriptedTeam, build_teams


def load_run_config(run_dir: str | Path) -> TrainConfig:
    path = Path(run_dir) / "config.json"
    if not path.exists():
        raise CheckpointError(f"{run_dir} is not a training run directory (no config.json); train one with "
                              "`pursuit-marl train --out DIR`")
    try:
        return TrainConfig.from_dict(json.loads(path.read_text()))
    except (json.JSONDecodeError, ConfigError) as err:
        raise CheckpointError(f"{path} is corrupt or from another version: {err}") from None


def load_teams(run_dir: str | Path, num_envs: int, device: str = "cpu"):
    """(config, teams) of a run with their weights from its latest checkpoint, built for ``num_envs`` worlds."""
    config = load_run_config(run_dir)
    ckpt = latest_checkpoint(Path(run_dir))
    if ckpt is None:
        raise CheckpointError(f"{run_dir} has no checkpoint yet; wait for the first one or train longer")
    tensors, _ = load_checkpoint(ckpt)
    config = config.replace(num_envs=num_envs, device=device, prey_checkpoint=None)
    teams = build_teams(config, config.world(), torch.device(device), num_envs=num_envs, for_play=True)
    expected = {}
    for team in teams:
        expected.update(team.state_tensors())
    check_tensors_match(expected, tensors, ckpt)
    for team in teams:
        team.load_state_tensors(tensors)
        if isinstance(team, LearningTeam):
            team.frozen = True  # play greedily
    return config, teams


def load_team_policies(run_dir: str | Path, prey_override: str | None = None, num_envs: int = 1, device: str = "cpu"):
    """(world config, predator team, prey team) of a run, playing greedily; ``prey_override`` swaps in
    scripted prey."""
    config, teams = load_teams(run_dir, num_envs, device)
    by = {t.side: t for t in teams}
    world = config.world()
    prey = ScriptedTeam(prey_override, "prey", world) if prey_override else by["prey"]
    return world, by["predator"], prey


def load_prey_into(prey: LearningTeam, run_dir: str | Path, run: int = 0) -> None:
    """Load a trained prey team (from a run that trained prey) into run ``run`` of a prey LearningTeam."""
    ckpt = latest_checkpoint(Path(run_dir))
    if ckpt is None:
        raise CheckpointError(f"--prey-checkpoint {run_dir} has no checkpoint")
    tensors, _ = load_checkpoint(ckpt)
    mine = {k: v for k, v in tensors.items() if k.startswith("prey.")}
    if not mine:
        raise CheckpointError(f"--prey-checkpoint {run_dir} holds no trained prey (train one with --team prey "
                              "or --prey learned)")
    expected = prey.state_tensors(run)
    strip = lambda d: {k: v for k, v in d.items() if not k.startswith("prey.replay.") and "counters." not in k}
    check_tensors_match(strip(expected), strip(mine), ckpt)
    try:
        prey.learner.load_state_dict({k[len("prey."):]: v for k, v in mine.items() if "counters.frozen" not in k
                                      and "counters.team_steps" not in k}, run)
    except (ValueError, KeyError) as err:
        raise CheckpointError(f"--prey-checkpoint {run_dir} does not fit this world's prey: {err}") from None
