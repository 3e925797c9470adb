"""Evaluating a predator team: K games played as K parallel worlds on fixed seeds.

Every team (learned, scripted greedy, random) plays the same K worlds (seeds
seed .. seed+K-1) against the same prey policy, so the figures are paired.
"""

from __future__ import annotations

from typing import Callable

import torch

from ..env import PursuitConfig, PursuitEnv
from .metrics import contribution_shares, cooperative_capability, mean_ci95

TeamPolicy = Callable[[PursuitEnv, object], torch.Tensor]


def play_games(config: PursuitConfig, predators: TeamPolicy, prey: TeamPolicy, games: int, seed: int,
               device: str = "cpu") -> dict[str, torch.Tensor]:
    """Play one game in each of ``games`` worlds; per-world totals of each world's first game."""
    env = PursuitEnv(config, num_envs=games, device=device, seed=seed)
    obs = env.reset()
    for team in (predators, prey):  # learned teams start from a clean (e.g. recurrent) state
        getattr(team, "start_episode", lambda: None)()
    E, N = games, config.num_predators
    returns = torch.zeros(E, N, dtype=torch.float64, device=device)
    prey_returns = torch.zeros(E, dtype=torch.float64, device=device)
    captures = torch.zeros(E, dtype=torch.int64, device=device)
    steps = torch.zeros(E, dtype=torch.int64, device=device)
    playing = torch.ones(E, dtype=torch.bool, device=device)
    for _ in range(config.max_steps):
        res = env.step(predators(env, obs), prey(env, obs))
        returns += res.predator_rewards.double() * playing[:, None]
        prey_returns += res.prey_rewards.double().sum(1) * playing
        captures += res.info.captures * playing
        steps += playing
        playing &= ~(res.terminated | res.truncated)
        obs = res.obs
        if not bool(playing.any()):
            break
    return {"returns": returns.cpu(), "prey_returns": prey_returns.cpu(), "captures": captures.cpu(), "steps": steps.cpu()}


def summarise(games: dict[str, torch.Tensor]) -> dict:
    """Team return, captures and the prey's return per game (means with 95% CIs), P, each predator's share."""
    returns = games["returns"]
    team = returns.sum(1).tolist()
    mean, lo, hi = mean_ci95(team)
    _, cap_lo, cap_hi = mean_ci95(games["captures"].double().tolist())
    cap_lo = max(0.0, cap_lo)  # a count: the interval of its mean does not reach below zero
    _, prey_lo, prey_hi = mean_ci95(games["prey_returns"].tolist())
    per_step = (returns.sum(0) / games["steps"].sum()).tolist()  # each agent's mean reward per step
    return {
        "games": len(team),
        "team_return_mean": mean,
        "team_return_ci95": [lo, hi],
        "captures_per_game": float(games["captures"].double().mean()),
        "captures_ci95": [cap_lo, cap_hi],
        "prey_return_mean": float(games["prey_returns"].mean()),
        "prey_return_ci95": [prey_lo, prey_hi],
        "cooperative_capability_P": cooperative_capability(per_step),
        "contribution_shares": contribution_shares(returns.sum(0).tolist()),
    }
