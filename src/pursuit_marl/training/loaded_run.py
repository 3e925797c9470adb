"""A run read to play: its config, the world it plays in, its teams, the checkpoint they came from.

:func:`load_run` reads a run directory once (its config and its newest intact checkpoint) and
builds its teams for evaluation and rendering (``evaluate``, ``render``, the demo, the
benchmarks): a :class:`LoadedRun`. :func:`load_prey_run` does the same for trained prey met as an
opponent (a prey artifact, or a run that trained prey). Learned teams are frozen; the run's
learning team plays its recorded evaluation policy (``eval_epsilon``, 0: greedily), trained prey
met as an opponent play greedily.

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
from .prey import load_prey_into
from .rundir import load_run_config
from .capture_team import scripted as scripted_side
from .teams import LearningTeam, ScriptedTeam, Team, build_prey_team, build_teams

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


#: The world a loaded run plays in: its own (None), another one, or its own with these fields changed.
WorldToPlay = PursuitConfig | dict | None


@dataclass(frozen=True)
class LoadedRun:
    """A run (or trained prey) read once, ready to play (see the module docstring)."""

    path: Path
    config: TrainConfig  # as the run recorded it
    world: PursuitConfig  # where its teams play now
    teams: tuple[Team, ...]
    checkpoint: Path  # the checkpoint folder (or the prey artifact's weights) the learned teams were read from

    @property
    def own_world(self) -> bool:
        return self.world == self.config.world()

    def side(self, name: str) -> Team:
        return next(t for t in self.teams if t.side == name)

    @property
    def predators(self) -> Team:
        return self.side("predator")

    @property
    def prey(self) -> Team:
        return self.side("prey")

    def describe(self, side: str) -> str:
        """'learned (runs/x, ep-000050)' or 'scripted greedy', for the lines saying who plays."""
        team = self.side(side)
        if isinstance(team, LearningTeam):
            return f"learned ({self.path}, {self.checkpoint.name})"
        return f"scripted {team.name}"


def world_to_play(config: TrainConfig, world: WorldToPlay) -> PursuitConfig:
    """The world of ``world`` (see :data:`WorldToPlay`) for a run of ``config``."""
    if world is None:
        return config.world()
    if isinstance(world, PursuitConfig):
        return world
    return PursuitConfig.from_dict({**config.world().to_dict(), **world})


def load_run(run_dir: str | Path, games: int = 1, device: str = "cpu", world: WorldToPlay = None,
             scripted: dict[str, str] | None = None, epsilon: float | None = None) -> LoadedRun:
    """A run's teams, the learned ones read from its newest intact checkpoint, built for ``games`` worlds.

    ``world``: play in another world (see :data:`WorldToPlay` and :func:`check_world_fits`).
    ``scripted``: side -> scripted policy name, replacing that side's team (learned or not).
    ``epsilon``: the learning team's exploration (default: the run's recorded ``eval_epsilon``).
    """
    check_device(device)
    run_dir = Path(run_dir)
    config = load_run_config(run_dir)
    world = world_to_play(config, world)
    found = load_latest_checkpoint(run_dir)
    if found is None:
        raise CheckpointError(f"{run_dir} has no checkpoint yet; wait for the first one or train longer")
    ckpt, tensors, _ = found
    # a run that played trained prey keeps them: its checkpoint holds their weights as it played them
    playing = config.replace(num_envs=games, device=device)
    teams = build_teams(playing, world, torch.device(device), num_envs=games, for_play=True)
    teams = [scripted_side(scripted[t.side], t.side, world) if t.side in (scripted or {}) else t for t in teams]
    learned = [t for t in teams if isinstance(t, LearningTeam)]
    check_world_fits(config, world, tuple(t.side for t in learned))
    expected = {k: v for team in learned for k, v in team.state_tensors().items()}
    sides = {t.side for t in learned}
    check_tensors_match(expected, {k: v for k, v in tensors.items() if k.split(".", 1)[0] in sides}, ckpt)
    for team in learned:
        team.load_state_tensors(tensors)
        team.frozen = True
        if team.side == config.team:
            team.play_epsilon = config.eval_epsilon if epsilon is None else epsilon
    return LoadedRun(run_dir, config, world, tuple(teams), ckpt)


def load_prey_run(path: str | Path, games: int = 1, device: str = "cpu", world: WorldToPlay = None) -> LoadedRun:
    """Trained prey as an opponent: a prey artifact (e.g. results/quick/prey/paper-20x20-8v2/seed0) or a run that
    trained prey, read once; its one team the frozen prey, playing greedily in ``games`` worlds of ``world``."""
    check_device(device)
    path = Path(path)
    config = load_run_config(path)
    world = world_to_play(config, world)
    check_world_fits(config, world, ("prey",))
    team = build_prey_team(config, world, [config.seed], games, device)
    source = load_prey_into(team, path)
    team.frozen = True
    return LoadedRun(path, config, world, (team,), Path(source))
