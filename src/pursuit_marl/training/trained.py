"""Learned teams of a finished (or checkpointed) run, as team policies for evaluation and rendering.

A trained team can play in another world than the one it learned in (another size,
obstacles, game length, prey speed) as long as its networks fit: the same number of
agents, body size, view radius and observation features (and, for a centralised
learner with the global map, the same grid size). :func:`check_world_fits` says
which field does not fit, and how to make it fit.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import torch

from ..devices import check_device
from ..env import PursuitConfig
from ..errors import CheckpointError, ConfigError
from .checkpoint import check_tensors_match, load_latest_checkpoint
from .config import TrainConfig
from .rundir import load_run_config  # noqa: F401 (re-exported: where the CLI reads a run's config)
from .teams import LearningTeam, ScriptedTeam, build_teams

#: World fields that shape a side's networks (its inputs and its number of agents).
_SHAPE_FIELDS = {
    "predator": ("num_predators", "predator_size", "predator_view_radius"),
    "prey": ("num_prey", "prey_view_radius"),
}
_FEATURE_FIELDS = ("obs_agent_index", "obs_last_action", "obs_last_reward", "obs_position")


def check_world_fits(config: TrainConfig, world: PursuitConfig, learned_sides: tuple[str, ...]) -> None:
    """Raise a ConfigError naming each field of ``world`` that the run's learned networks cannot play with."""
    trained = config.world()
    fields = list(_FEATURE_FIELDS)
    for side in learned_sides:
        fields += _SHAPE_FIELDS[side]
    if config.learner_config().global_state:
        fields += ["height", "width"]  # the global map is an input of the network
    bad = [f for f in dict.fromkeys(fields) if getattr(world, f) != getattr(trained, f)]
    if bad:
        raise ConfigError(
            "the trained team cannot play in this world: its networks were built for "
            + ", ".join(f"{f}={getattr(trained, f)!r} (this world: {getattr(world, f)!r})" for f in bad)
            + f". Keep those fields as they were (e.g. --set {bad[0]}={json.dumps(getattr(trained, bad[0]))}); "
            "grid size, obstacles, game length, prey speed and rewards may change"
        )


@dataclass
class TrainedTeams:
    """A run's teams ready to play: its config, the world they play in, the teams, the checkpoint read."""

    config: TrainConfig
    world: PursuitConfig
    teams: list
    checkpoint: Path

    def side(self, name: str):
        return next(t for t in self.teams if t.side == name)

    def describe(self, side: str, run_dir: str | Path) -> str:
        """'learned (runs/x, ep-000050)' or 'scripted greedy', for the lines saying who plays."""
        team = self.side(side)
        if isinstance(team, LearningTeam):
            return f"learned ({run_dir}, {self.checkpoint.name})"
        return f"scripted {team.name}"


def load_trained(run_dir: str | Path, num_envs: int, device: str = "cpu", world: PursuitConfig | None = None,
                 scripted: dict[str, str] | None = None) -> TrainedTeams:
    """A run's teams, the learned ones loaded from its newest intact checkpoint, built for ``num_envs`` worlds.

    ``world``: play in this world instead of the run's own (see :func:`check_world_fits`).
    ``scripted``: side -> scripted policy name, replacing that side's team (learned or not).
    """
    check_device(device)
    config = load_run_config(run_dir)
    world = world or config.world()
    scripted = scripted or {}
    found = load_latest_checkpoint(Path(run_dir))
    if found is None:
        raise CheckpointError(f"{run_dir} has no checkpoint yet; wait for the first one or train longer")
    ckpt, tensors, _ = found
    # a run that played trained prey keeps them: its checkpoint holds their weights as it played them
    config = config.replace(num_envs=num_envs, device=device)
    teams = build_teams(config, world, torch.device(device), num_envs=num_envs, for_play=True)
    teams = [ScriptedTeam(scripted[t.side], t.side, world) if t.side in scripted else t for t in teams]
    learned = [t for t in teams if isinstance(t, LearningTeam)]
    check_world_fits(config, world, tuple(t.side for t in learned))
    expected = {}
    for team in learned:
        expected.update(team.state_tensors())
    sides = {t.side for t in learned}
    check_tensors_match(expected, {k: v for k, v in tensors.items() if k.split(".", 1)[0] in sides}, ckpt)
    for team in learned:
        team.load_state_tensors(tensors)
        team.frozen = True  # play greedily
    return TrainedTeams(config, world, teams, ckpt)


def load_teams(run_dir: str | Path, num_envs: int, device: str = "cpu"):
    """(config, teams) of a run in its own world (see :func:`load_trained`)."""
    trained = load_trained(run_dir, num_envs, device)
    return trained.config, trained.teams


def load_team_policies(run_dir: str | Path, prey_override: str | None = None, num_envs: int = 1, device: str = "cpu",
                       world: PursuitConfig | None = None, predator_override: str | None = None):
    """(world config, predator team, prey team) of a run, learned teams playing greedily; the overrides
    swap in scripted teams."""
    scripted = {side: name for side, name in (("predator", predator_override), ("prey", prey_override)) if name}
    trained = load_trained(run_dir, num_envs, device, world=world, scripted=scripted)
    return trained.world, trained.side("predator"), trained.side("prey")
