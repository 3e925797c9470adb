"""Judging a predator team by its captures: what a pursuit user wants the team to do, beside the return.

Under the paper's graded reward every predator that hits a prey gets +k (k the predators hitting it), so a
team that holds a prey, hitting it every step with fewer predators than a capture takes or where no capture
can happen (a corner, where 3 stand beside it and the paper's capture takes 4), earns 9 a step, about 3,600 a
game, where a capture pays 16 once and the prey reappears elsewhere. The return alone cannot tell the two
apart; these figures can. Per game, over each world's first game:

- captures, and the capture rate: the share of games with at least one capture (with a Wilson 95% interval,
  which stays inside [0, 1]);
- the steps to the first capture: the median and the mean over games, a game without a capture counted at
  ``max_steps`` (right-censored: the mean is then a lower bound, and ``first_capture_censored`` says in how
  many games; a median of ``max_steps`` means more than half the games had none);
- hits per game by k = 1..8 (prey-steps hit by exactly k predators);
- where the return comes from, as shares of the reward earned on hits (graded: k to each of k predators, k^2 a
  prey-step; sparse: ``capture_reward`` to each capturer): ``held_where_uncapturable``, earned on prey standing
  where fewer than ``capture_threshold`` predators can strike (the step's ``strike_room``), and
  ``held_below_threshold``, earned with k < ``capture_threshold`` (hits that capture nothing under the
  paper's rule).

:class:`CaptureWatch` gathers them from each step's information (``StepInfo.prey_hits``, ``strike_room``,
``captured``) while the games are played (training/evaluation.py plays them), and :func:`capture_summary`
states them.
"""

from __future__ import annotations

import math

import torch

from ..env import PursuitConfig
from .metrics import mean_ci95

MAX_K = 8


class CaptureWatch:
    """Per world, over its first game: the step of its first capture, its steps, and the reward earned on hits
    (all of it, where the prey could not be captured, and with fewer than ``capture_threshold`` strikes)."""

    def __init__(self, world: PursuitConfig, num_envs: int, device):
        self.world = world
        self.first_capture = torch.full((num_envs,), -1, dtype=torch.int64, device=device)
        self.steps = torch.zeros(num_envs, dtype=torch.int64, device=device)
        self.hit_reward, self.uncapturable, self.below_threshold = (
            torch.zeros(num_envs, dtype=torch.float64, device=device) for _ in range(3))

    def add(self, info, playing: torch.Tensor | None) -> None:
        """One step's ``StepInfo``; ``playing`` (E,) bool: the worlds still in their first game (None: all)."""
        world = self.world
        k = info.prey_hits.to(torch.float64)  # (E, M)
        if world.reward_mode == "graded":
            credit = k * k  # k predators get k each
        else:
            credit = k * world.capture_reward * info.captured.to(torch.float64)
        if playing is not None:
            credit = credit * playing[:, None]
        self.hit_reward += credit.sum(1)
        self.uncapturable += (credit * (info.strike_room < world.capture_threshold)).sum(1)
        self.below_threshold += (credit * (info.prey_hits < world.capture_threshold)).sum(1)
        live = torch.ones_like(self.steps, dtype=torch.bool) if playing is None else playing
        first = live & (self.first_capture < 0) & info.captured.any(1)
        self.first_capture = torch.where(first, self.steps + 1, self.first_capture)  # steps counted from 1
        self.steps += live

    def totals(self) -> dict[str, torch.Tensor]:
        """The per-world figures, on the CPU, for ``capture_summary`` (keys prefixed ``capture_``)."""
        return {"capture_first": self.first_capture.cpu(), "capture_hit_reward": self.hit_reward.cpu(),
                "capture_uncapturable": self.uncapturable.cpu(), "capture_below_threshold": self.below_threshold.cpu()}


def wilson_ci95(successes: int, n: int) -> tuple[float, float]:
    """The Wilson score 95% interval of a proportion: inside [0, 1], and not empty at 0 or n successes."""
    if n == 0:
        return float("nan"), float("nan")
    z = 1.959964
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    lo = 0.0 if successes == 0 else max(0.0, centre - half)  # exact at the ends, where rounding would cross p
    return lo, 1.0 if successes == n else min(1.0, centre + half)


def first_capture_steps(first: list[int], max_steps: int) -> list[int]:
    """Each game's steps to its first capture, a game without one counted at ``max_steps`` (censored)."""
    return [f if f > 0 else max_steps for f in first]


def capture_summary(games: dict[str, torch.Tensor], world: PursuitConfig) -> dict:
    """The capture figures of games played with a :class:`CaptureWatch` (see the module docstring)."""
    captures = games["captures"].tolist()
    n = len(captures)
    caught = sum(c > 0 for c in captures)
    first = games["capture_first"].tolist()
    steps = sorted(first_capture_steps(first, world.max_steps))
    hit_reward = float(games["capture_hit_reward"].sum())
    share = (lambda key: float(games[key].sum()) / hit_reward if hit_reward > 0 else 0.0)
    hits_by_k = games["hits_by_k"].double().mean(0).tolist() if n else [0.0] * MAX_K
    m, lo, hi = mean_ci95([float(c) for c in captures])
    return {
        "captures_per_game": m, "captures_ci95": [max(0.0, lo), hi],
        "capture_rate": caught / n if n else float("nan"), "capture_rate_ci95": list(wilson_ci95(caught, n)),
        "first_capture_median": float(steps[(n - 1) // 2]) if n else float("nan"),
        "first_capture_mean": sum(steps) / n if n else float("nan"),
        "first_capture_censored": n - caught, "first_capture_censored_at": world.max_steps,
        "hits_by_k_per_game": hits_by_k,
        "held_where_uncapturable": share("capture_uncapturable"),
        "held_below_threshold": share("capture_below_threshold"),
        "capture_rule": "walls count" if world.capture_counts_walls else "the paper's",
    }


def capture_line(summary: dict) -> str:
    """The capture figures in one line a person reads."""
    s = summary
    lo, hi = s["capture_rate_ci95"]
    median = s["first_capture_median"]
    at = s["first_capture_censored_at"]
    first = f"first capture: median step {median:.0f}" + (" (none in most games)" if median >= at else "")
    hits = " ".join(f"{v:.1f}" for v in s["hits_by_k_per_game"][:6])
    return (f"captures {s['captures_per_game']:.2f}/game, in {s['capture_rate']:.0%} of games ({lo:.0%}..{hi:.0%}); "
            f"{first}, mean {s['first_capture_mean']:.0f} ({s['first_capture_censored']} games without one counted "
            f"at {at}); hit reward earned where no capture was possible {s['held_where_uncapturable']:.0%}, with "
            f"fewer strikes than a capture takes {s['held_below_threshold']:.0%}; hits/game by k=1..6: {hits}")
