"""Has a run stopped rising? The plateau test a claim about the end of learning needs first, and the
visible decay a claim of gradual convergence needs.

A run's final evaluation says what it converged to only if it has converged. At a budget far below
the paper's the curves may still be rising, or too noisy to tell; a claim about "the end of
convergence", "the final reward" or "the later period" is then *not testable at this budget*
(verdicts.py). The rule (``PLATEAU_RULE``, printed in the report):

- per seed: the least-squares slope of the team return per ε=0 evaluation over the second half of
  training (the evaluations at or after half of the run's games), with its 95% t-interval from the
  fit's residuals. The seed has *plateaued* if that interval lies within
  +-``PLATEAU_TOLERANCE`` of the seed's final return (the mean of its last two evaluations) per
  evaluation, or of its change from the untrained evaluation where that is larger (a return that
  settles at zero, as the sparse reward's does, has no final return to scale by): an equivalence
  test, so a slope measured to be non-zero but smaller than that counts as level (an interval that
  must also contain 0 would fail one flat seed in twenty, and the more often the more precise the
  fit); it is *rising* (or *falling*) if the interval lies above (below) 0 and is not level;
- per variant: plateaued if at least ``PLATEAU_SHARE`` of its seeds have.

A claim that a return *gradually converges* also needs a decay one can see: in at least
``PLATEAU_SHARE`` of the seeds, the first evaluation after training still lies outside the claim's
margin around the final value (a step to the final value at the first evaluation is a stand-still,
not a convergence).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ...training.metrics import mean_ci95, t975
from .run_statistics import RunData
from .inference import bootstrap_ci95

PLATEAU_TOLERANCE = 0.05
PLATEAU_SHARE = 0.8

PLATEAU_RULE = (
    f"**Plateau** (before any claim about the end of learning): per seed, the least-squares slope of the team "
    f"return per ε=0 evaluation over the second half of training (the evaluations at or after half of the run's "
    f"games), with its 95% t-interval from the fit's residuals. A seed has *plateaued* if that interval lies "
    f"within ±{PLATEAU_TOLERANCE:.0%} per evaluation of the seed's final return (or of its change from the "
    f"untrained evaluation, where that is larger: a return that settles at zero); it is *rising* if the "
    f"interval lies above 0 and not within that band. A variant has plateaued if at least {PLATEAU_SHARE:.0%} of its seeds have (4 of 5). "
    f"A claim about the final return, the end of convergence or the later period whose variants have not "
    f"plateaued is **not testable at this budget**, with the slope shown. A claim of *gradual* convergence also "
    f"needs a decay one can see: in at least {PLATEAU_SHARE:.0%} of the seeds the first evaluation after training "
    f"still lies outside the claim's margin around the final value (a step there is a stand-still).")


@dataclass(frozen=True)
class SeedSlope:
    """One seed's fit over the second half of its training."""

    slope: float  # team return per evaluation
    ci: tuple[float, float]
    final: float  # mean of the last two evaluations
    points: int
    change: float = 0.0  # final minus the untrained evaluation

    @property
    def scale(self) -> float:
        """What the tolerance is a share of: the final return, or the change from the untrained one if larger."""
        return max(abs(self.final), abs(self.change))

    @property
    def state(self) -> str:
        """'plateaued', 'rising', 'falling' or 'not shown' (an interval too wide to tell)."""
        lo, hi = self.ci
        if not (math.isfinite(lo) and math.isfinite(hi)):
            return "not shown"
        if max(-lo, hi) <= PLATEAU_TOLERANCE * self.scale:
            return "plateaued"
        return "rising" if lo > 0 else "falling" if hi < 0 else "not shown"


def second_half(games_trained: np.ndarray) -> slice:
    """The evaluations at or after half of the run's games (at least three, where there are three)."""
    n = len(games_trained)
    if n == 0:
        return slice(0, 0)
    first = int(np.searchsorted(games_trained, games_trained[-1] / 2.0, side="left"))
    return slice(min(first, max(0, n - 3)), n)


def seed_slope(y: np.ndarray, games_trained: np.ndarray) -> SeedSlope:
    """The least-squares slope of ``y`` per evaluation over the second half, and its 95% t-interval."""
    window = np.asarray(y, dtype=np.float64)[second_half(np.asarray(games_trained))]
    final = float(np.mean(y[-2:])) if len(y) else math.nan
    change = final - float(y[0]) if len(y) else math.nan
    w = len(window)
    if w < 3:
        return SeedSlope(math.nan, (math.nan, math.nan), final, w, change)
    x = np.arange(w, dtype=np.float64) - (w - 1) / 2.0
    slope = float(np.dot(x, window - window.mean()) / np.dot(x, x))
    residuals = window - window.mean() - slope * x
    se = math.sqrt(float(np.dot(residuals, residuals)) / (w - 2) / float(np.dot(x, x)))
    half = t975(w - 2) * se
    return SeedSlope(slope, (slope - half, slope + half), final, w, change)


@dataclass(frozen=True)
class Plateau:
    """A variant's plateau test: each seed's fit, how many plateaued, and the slope over seeds."""

    seeds: tuple[SeedSlope, ...]
    slope_t: tuple[float, float, float]  # mean slope over seeds, 95% t-interval
    slope_boot: tuple[float, float, float]  # the same, percentile bootstrap

    @property
    def plateaued_seeds(self) -> int:
        return sum(s.state == "plateaued" for s in self.seeds)

    @property
    def rising_seeds(self) -> int:
        return sum(s.state == "rising" for s in self.seeds)

    @property
    def plateaued(self) -> bool:
        return enough(self.plateaued_seeds, len(self.seeds))

    @property
    def final(self) -> float:
        return float(np.mean([s.final for s in self.seeds])) if self.seeds else math.nan

    def describe(self) -> str:
        """'k of n seeds plateaued (r rising); slope +a [lo, hi] per evaluation (p% of the final return)'."""
        m, lo, hi = self.slope_t
        share = f" ({m / abs(self.final):+.0%} of the final return)" if self.final and math.isfinite(m) else ""
        return (f"{self.plateaued_seeds} of {len(self.seeds)} seeds plateaued ({self.rising_seeds} rising); slope "
                f"{m:+.3g} [{lo:.3g}, {hi:.3g}] per evaluation{share}")


def plateau_of(runs: Sequence[RunData]) -> Plateau:
    """The plateau test of one variant's runs (their team return against the shared prey)."""
    fits = tuple(seed_slope(r.quantity(""), r.eval_games_trained) for r in runs if r.num_evaluations)
    slopes = [f.slope for f in fits if math.isfinite(f.slope)]
    return Plateau(fits, mean_ci95(slopes), bootstrap_ci95(slopes))


def reaches_gradually(y: np.ndarray, margin: float) -> bool:
    """Whether a seed's curve is seen approaching its final value: its first evaluation after training
    (``y[1]``) still lies outside ``margin`` around the final value (the mean of the last two)."""
    if len(y) < 3:
        return False
    return bool(abs(y[1] - np.mean(y[-2:])) > abs(margin))


def gradual_seeds(runs: Sequence[RunData], margin: float) -> tuple[int, int]:
    """(seeds seen approaching their final value, seeds) for a claim of gradual convergence."""
    curves = [r.quantity("") for r in runs if r.num_evaluations]
    return sum(reaches_gradually(y, margin) for y in curves), len(curves)


def enough(count: int, seeds: int) -> bool:
    """Whether ``count`` of ``seeds`` is the share the plateau and decay rules ask for."""
    return seeds > 0 and count >= math.ceil(PLATEAU_SHARE * seeds - 1e-9)
