"""Reward shaping toward the prey the team knows of: a training signal beyond the paper (the recipe's).

A learner whose predators see nothing values every action about the same, and its argmax settles on
standing still or attacking an empty cell (docs/benchmarks.md, "Learning per CPU-minute"). With the team's
sightings in its features (PursuitConfig.obs_team_sightings) a predator knows where the prey was last seen;
shaping makes closing in on it worth something before the first hit is:

    r' = r + gamma * Phi(s') - Phi(s),    Phi(s) = shaping * known * (1 - distance / diagonal)

with ``distance`` from the predator's body centre to the nearest prey its team knows of (the first sighting
block, env/sightings.py) and ``diagonal`` the grid's. Shaping of this potential-based form leaves the optimal
policies of the world's own reward unchanged (Ng, Harada and Russell, 1999); Phi is 0 in a terminal state.
Only the learner sees r': every return that is logged or judged is the world's own reward.
"""

from __future__ import annotations

import math

import torch

from ..env import PursuitConfig
from ..env.sightings import SIGHTING_FEATURES


def sighting_potential(world: PursuitConfig, features: torch.Tensor, scale: float) -> torch.Tensor:
    """(E, N) float32 Phi of each predator from its (E, N, F) features (obs_team_sightings on)."""
    first = features[..., features.shape[-1] - SIGHTING_FEATURES * world.num_prey:]  # nearest known prey first
    known, rows, cols = first[..., 0], first[..., 1] * (world.height - 1), first[..., 2] * (world.width - 1)
    diagonal = math.hypot(world.height - 1, world.width - 1)
    return scale * known * (1.0 - torch.sqrt(rows * rows + cols * cols) / diagonal)


def shaped_rewards(world: PursuitConfig, rewards: torch.Tensor, features: torch.Tensor, final_features: torch.Tensor,
                   terminated: torch.Tensor, gamma: float, scale: float) -> torch.Tensor:
    """(E, N) the rewards a learner sees: ``rewards`` + gamma * Phi(s') - Phi(s), s' the step's final observation
    (before any auto-reset; Phi 0 where the world terminated)."""
    after = sighting_potential(world, final_features, scale) * (~terminated)[:, None]
    return rewards + gamma * after - sighting_potential(world, features, scale)
