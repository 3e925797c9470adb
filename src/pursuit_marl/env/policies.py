"""Scripted policies as batched functions of observations.

Each policy maps a team's views (E, n, C, h, w) and a tensor of uniform noise
(E, n, A) to actions (E, n). The noise comes from the env's own counter-based
generator (``env.uniform``), so a scripted opponent is as reproducible as the
world itself; ``scripted_actions`` wires the two together.

- ``random``: uniform over the team's actions.
- ``flee`` (prey): move to the free neighbouring cell (or stay) that maximises the
  distance to the nearest visible predator, random tie-break; random when none
  is visible.
- ``greedy`` (predators): attack an adjacent prey (random tie-break over the
  directions that hit), otherwise move to the free cell that minimises the
  distance to the nearest visible prey, otherwise a random move.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Callable

import torch

from ..errors import ConfigError
from . import geometry
from .config import NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PursuitConfig

_INF = float("inf")


@lru_cache(maxsize=None)
def _window_geometry(radius: int, size: int, device: str):
    """Constant tables of a window: cell offsets from the body centre, body cells after each move."""
    w = 2 * radius + size
    centre = radius + (size - 1) / 2.0
    rc = torch.arange(w, dtype=torch.float32)
    cell = torch.stack(torch.meshgrid(rc, rc, indexing="ij"), -1).reshape(-1, 2)  # (w*w, 2)
    dirs = geometry.DIRECTIONS_T.to(torch.float32)  # (9, 2)
    # squared distance from the body centre after each move to every window cell: (9, w*w)
    dist2 = ((cell[None, :, :] - (centre + dirs)[:, None, :]) ** 2).sum(-1)
    body = geometry.body_offsets(size) + radius  # (K, 2) own body cells in the window
    moved = body[None] + geometry.DIRECTIONS_T[:, None, :]  # (9, K, 2)
    moved_idx = moved[..., 0] * w + moved[..., 1]  # (9, K)
    attack = geometry.attack_offsets(size) + radius  # (8, 2, 2)
    attack_idx = attack[..., 0] * w + attack[..., 1]  # (8, 2)
    dev = torch.device(device)
    return dist2.to(dev), moved_idx.to(dev), attack_idx.to(dev)


def _argmax_random(score: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
    """Argmax over the last axis with ties broken uniformly at random by the noise."""
    best = score == score.max(-1, keepdim=True).values
    return torch.where(best, noise, -1.0).argmax(-1)


def random_actions(view: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
    """Uniform over the A actions of the team (A = noise.shape[-1])."""
    return noise.argmax(-1)


def _move_targets(view: torch.Tensor, radius: int, size: int, chase_channel: int):
    """Blocked moves (E, n, 9) and squared distance from each move to the nearest cell of a channel."""
    E, n = view.shape[:2]
    dist2, moved_idx, _ = _window_geometry(radius, size, str(view.device))
    flat = view.reshape(E, n, view.shape[2], -1)
    occupied = (flat[:, :, 0] | flat[:, :, 1] | flat[:, :, 2]).bool()  # (E, n, w*w)
    blocked = occupied[:, :, moved_idx].any(-1)  # (E, n, 9)
    blocked[..., 0] = False  # staying is always possible
    target = flat[:, :, chase_channel].bool()  # (E, n, w*w)
    d = torch.where(target[:, :, None, :], dist2, _INF).amin(-1)  # (E, n, 9)
    return blocked, d, target.any(-1)


def flee_actions(view: torch.Tensor, noise: torch.Tensor, radius: int) -> torch.Tensor:
    """Prey: maximise the distance to the nearest visible predator (channel 1)."""
    blocked, d, seen = _move_targets(view, radius, 1, chase_channel=1)
    score = torch.where(blocked, -_INF, d)
    return torch.where(seen, _argmax_random(score, noise[..., :9]), random_actions(view, noise))


def greedy_actions(view: torch.Tensor, noise: torch.Tensor, radius: int, size: int) -> torch.Tensor:
    """Predators: attack adjacent prey, else chase the nearest visible prey, else a random move."""
    E, n = view.shape[:2]
    _, _, attack_idx = _window_geometry(radius, size, str(view.device))
    prey = view.reshape(E, n, view.shape[2], -1)[:, :, 2].bool()
    can_hit = prey[:, :, attack_idx].any(-1)  # (E, n, 8)
    attack = 9 + _argmax_random(can_hit.float(), noise[..., 9:17])
    blocked, d, seen = _move_targets(view, radius, size, chase_channel=2)
    chase = _argmax_random(torch.where(blocked, -_INF, -d), noise[..., :9])
    wander = noise[..., :9].argmax(-1)
    return torch.where(can_hit.any(-1), attack, torch.where(seen, chase, wander))


PREY_POLICIES = ("random", "flee")
PREDATOR_POLICIES = ("random", "greedy")
_STREAM = {"predator": 1, "prey": 2}


def make_policy(name: str, team: str, config: PursuitConfig) -> Callable[[torch.Tensor, torch.Tensor], torch.Tensor]:
    """A scripted policy ``(view, noise) -> actions`` for 'predator' or 'prey' by name."""
    allowed = PREDATOR_POLICIES if team == "predator" else PREY_POLICIES
    if name not in allowed:
        raise ConfigError(f"unknown {team} policy {name!r}; scripted {team} policies are: {', '.join(allowed)}")
    if name == "random":
        return random_actions
    if name == "flee":
        return lambda view, noise: flee_actions(view, noise, config.prey_view_radius)
    return lambda view, noise: greedy_actions(view, noise, config.predator_view_radius, config.predator_size)


def num_actions(team: str) -> int:
    return NUM_PREDATOR_ACTIONS if team == "predator" else NUM_PREY_ACTIONS


def scripted_actions(name: str, team: str, env, obs) -> torch.Tensor:
    """Actions (E, n) of a scripted team, with noise drawn from the env's generator."""
    view = obs.predator_view if team == "predator" else obs.prey_view
    noise = env.uniform(_STREAM[team], (view.shape[1], num_actions(team)))
    return make_policy(name, team, env.config)(view, noise)


def random_team_actions(team: str, env, n: int):
    """``scripted_actions("random", team, ...)`` without the views, in the env's own arrays (E, n):
    the argmax of the noise is the argmax of its keys' top 24 bits, the same action and tie-break."""
    keys = env.uniform_keys(_STREAM[team], n * num_actions(team))
    return (keys >> 8).reshape(env.num_envs, n, num_actions(team)).argmax(-1)
