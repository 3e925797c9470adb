"""Hybrid teams: a learned predator team with one behaviour swapped for the scripted greedy team's.

A hybrid does not count as a learned team (part of its play is scripted); it is judged beside
the learned team to split the gap to greedy into its parts. :class:`WalkWhenBlind` keeps the
learned action wherever a predator sees a prey and takes greedy's random move wherever it sees
none: against the learned team it shows what the learned search costs, against greedy what the
learned pursuit is worth (the only other difference). Hybrids are named in :data:`HYBRIDS`
(``evaluate --hybrid NAME``).
"""

from __future__ import annotations

import torch

from ..env import PursuitConfig
from ..errors import ConfigError
from .teams import ScriptedTeam, Team, WrappedTeam

#: Channel of a predator's view that marks the prey it sees (0: obstacles and outside, 1: predators, 3: mask).
PREY_CHANNEL = 2


def blind_predators(obs) -> torch.Tensor:
    """(E, N) bool: the predators with no prey in their view."""
    view = obs.predator_view  # (E, N, channels, w, w)
    return ~view[:, :, PREY_CHANNEL].flatten(2).bool().any(-1)  # (a uint8 any() is uint8: ~ would flip bits)


class WalkWhenBlind(WrappedTeam):
    """The learned team with greedy's search (see the module docstring)."""

    name = "walk_when_blind"

    def __init__(self, learned: Team, world: PursuitConfig):
        super().__init__(learned)
        self.walk = ScriptedTeam("greedy", "predator", world)

    def act(self, env, obs, epsilon, global_map):
        actions = self.inner.act(env, obs, epsilon, global_map)
        return torch.where(blind_predators(obs), self.walk.act(env, obs, epsilon, global_map), actions)

    def describe(self):
        return {"side": self.side, "hybrid": self.name, "learned": self.inner.describe()}


#: The hybrids by name: each a function of the learned team and the world it plays in.
HYBRIDS = {WalkWhenBlind.name: WalkWhenBlind}


def hybrid_team(name: str, learned: Team, world: PursuitConfig) -> Team:
    """The hybrid ``name`` (:data:`HYBRIDS`) of a learned predator team."""
    if name not in HYBRIDS:
        raise ConfigError(f"unknown hybrid {name!r}; choose one of {', '.join(HYBRIDS)}")
    if learned.side != "predator":
        raise ConfigError(f"the hybrid {name} is a predator team; this run's learned team plays the {learned.side}")
    return HYBRIDS[name](learned, world)
