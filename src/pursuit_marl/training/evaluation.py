"""Evaluating a predator team: K games played as K parallel worlds on fixed seeds.

Every team (learned, scripted greedy, random) plays the same K worlds (seeds
seed .. seed+K-1) against the same prey policy, so the figures are paired.
"""

from __future__ import annotations

import torch

from ..env import PursuitConfig, PursuitEnv
from .metrics import contribution_shares, cooperative_capability, mean_ci95
from .rollout import play_games as rollout_games
from .teams import Team


def play_games(config: PursuitConfig, predators: Team, prey: Team, games: int, seed: int,
               device: str = "cpu") -> dict[str, torch.Tensor]:
    """Play one game in each of ``games`` worlds (world e seeded ``seed + e``); per-world totals of
    each world's first game (learned teams play greedily: epsilon 0)."""
    env = PursuitEnv(config, num_envs=games, device=device, seed=seed)
    totals = rollout_games(env, predators, prey, [seed + e for e in range(games)], epsilon=0.0, stop_when_done=True)
    return {"returns": totals.returns, "prey_returns": totals.prey_returns, "captures": totals.captures,
            "steps": totals.steps}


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
