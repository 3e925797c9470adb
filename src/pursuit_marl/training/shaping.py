"""Reward shaping from what the team has seen: a training signal beyond the paper (the recipe's).

A learner whose predators see nothing values every action about the same, and its argmax settles on
standing still or attacking an empty cell (docs/benchmarks.md, "Learning per CPU-minute"). With what the
team has seen in its features (PursuitConfig.obs_team_sightings, obs_team_coverage; env/sightings.py),
two potentials make the pursuit and the search worth something before the first hit is:

- toward the prey (``shaping``): Phi = shaping * known * (1 - distance / diagonal) * freshness, from the
  predator's body centre to the nearest prey its team knows of (the first sighting block), where
  freshness = max(0, 1 - age / COVERAGE_HORIZON) fades the pull of an old sighting: the prey has moved on,
  and standing on the spot where it was seen is not worth anything;
- for the search (``search_shaping``): Phi = -search_shaping * the mean of the coverage map (how stale the
  team's picture of the grid is): a step that shows the team cells it has not seen for a while is worth
  something, one that lets its picture go stale costs a little.

A third signal is not a potential (``strike_cost``, see :func:`strike_costs`): a cost on each strike that earns
the striker nothing from the world, which changes what is best to do (a strike that captures nothing lets the
prey run while the striker stands still).

Each potential enters as r' = r + gamma * Phi(s') - Phi(s) (Phi 0 in a terminal state): shaping of this
potential-based form leaves the optimal policies of the world's own reward unchanged (Ng, Harada and
Russell, 1999). Only the learner sees r': every return that is logged or judged is the world's own.
"""

from __future__ import annotations

import math

import torch

from ..env import PursuitConfig
from ..env.config import COVERAGE_BLOCKS, COVERAGE_HORIZON, NUM_MOVE_ACTIONS, SIGHTING_FEATURES


def potential(world: PursuitConfig, features: torch.Tensor, toward_prey: float, search: float) -> torch.Tensor:
    """(E, N) float32 Phi of each predator from its (E, N, F) features (see the module docstring)."""
    F = features.shape[-1]
    coverage = COVERAGE_BLOCKS ** 2 * world.obs_team_coverage
    phi = torch.zeros(features.shape[:-1], dtype=torch.float32, device=features.device)
    if toward_prey:
        start = F - coverage - SIGHTING_FEATURES * world.num_prey  # the nearest known prey's block
        known, rows, cols, age = features[..., start:start + SIGHTING_FEATURES].unbind(-1)
        rows, cols = rows * (world.height - 1), cols * (world.width - 1)
        freshness = torch.clamp(1.0 - age * (world.max_steps / COVERAGE_HORIZON), min=0.0)
        diagonal = math.hypot(world.height - 1, world.width - 1)
        phi = phi + toward_prey * known * freshness * (1.0 - torch.sqrt(rows * rows + cols * cols) / diagonal)
    if search:
        phi = phi - search * features[..., F - coverage:].mean(-1)
    return phi


def shaped_rewards(world: PursuitConfig, rewards: torch.Tensor, features: torch.Tensor, final_features: torch.Tensor,
                   terminated: torch.Tensor, gamma: float, toward_prey: float, search: float) -> torch.Tensor:
    """(E, N) the rewards a learner sees: ``rewards`` + gamma * Phi(s') - Phi(s), s' the step's final observation
    (before any auto-reset; Phi 0 where the world terminated)."""
    after = potential(world, final_features, toward_prey, search) * (~terminated)[:, None]
    return rewards + gamma * after - potential(world, features, toward_prey, search)


def strike_costs(rewards: torch.Tensor, actions: torch.Tensor, cost: float) -> torch.Tensor:
    """(E, N) the predators' ``rewards`` less ``cost`` where a predator struck (an attack action) and the world
    paid it nothing for the step (with the sparse reward: its strike captured nothing)."""
    struck = actions.to(rewards.device) >= NUM_MOVE_ACTIONS
    return rewards - cost * (struck & (rewards <= 0)).to(rewards.dtype)
