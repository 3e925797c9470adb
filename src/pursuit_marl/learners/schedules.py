"""Exploration schedules: epsilon as a function of the episode index (paper section 5.2.5).

:class:`PiecewiseLinearEpsilon`
    linear interpolation between (episode, epsilon) breakpoints, constant before the
    first and after the last; default [(0, 1.0), (200, 0.2), (400, 0.05)] (MAgent's
    pursuit example, which the paper's reference code uses).
:class:`ExponentialEpsilon`
    ``max(eps_min, eps0 * decay ** episode)``; default eps0 = 1, decay = 0.99,
    eps_min = 0.05 (reaches its floor at episode 299, near the piecewise one's 400).

Both take ``total_episodes``: None (the default) reads episodes as episode counts; an
integer T >= 1 makes the schedule relative to the run's length, with the episode axis
measured as the fraction ``episode / T``: piecewise breakpoints are then fractions in
[0, 1] (e.g. (0.5, 0.2) means epsilon 0.2 half-way through), and the exponential
schedule is ``max(eps_min, eps0 * decay ** (episode / T))``, so ``decay`` is the factor
over the whole run.

Schedules are frozen dataclasses, validated at construction (``ConfigError`` names the
field, the value and what is allowed), callable as ``schedule(episode) -> float``, and
``to_dict`` / :func:`schedule_from_dict` round-trip them through JSON.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Union

from ..checks import is_int, is_number
from ..errors import ConfigError

__all__ = ["PiecewiseLinearEpsilon", "ExponentialEpsilon", "EpsilonSchedule", "make_epsilon_schedule", "schedule_from_dict"]


def _check_total(cls: str, total: Any) -> None:
    if total is not None and (not is_int(total) or total < 1):
        raise ConfigError(f"{cls}.total_episodes={total!r} is invalid: allowed is None or an integer >= 1.")


def _check_episode(episode: Any) -> float:
    if not is_number(episode) or episode < 0:
        raise ValueError(f"episode={episode!r} is invalid: it must be a number >= 0")
    return float(episode)


@dataclass(frozen=True)
class PiecewiseLinearEpsilon:
    """Epsilon interpolated linearly between breakpoints."""

    points: tuple[tuple[float, float], ...] = ((0, 1.0), (200, 0.2), (400, 0.05))
    """(episode, epsilon) breakpoints: at least one, episodes >= 0 and strictly increasing, epsilons in [0, 1];
    with total_episodes set, episodes are fractions of it in [0, 1]."""
    total_episodes: int | None = None
    """None: breakpoints are episode counts; T >= 1: breakpoints are fractions of T episodes."""

    def __post_init__(self) -> None:
        pts = tuple(tuple(p) for p in self.points) if isinstance(self.points, (list, tuple)) else self.points
        object.__setattr__(self, "points", pts)
        _check_total("PiecewiseLinearEpsilon", self.total_episodes)

        def bad(allowed: str) -> ConfigError:
            return ConfigError(f"PiecewiseLinearEpsilon.points={self.points!r} is invalid: {allowed}.")

        if not isinstance(pts, tuple) or len(pts) < 1 or not all(len(p) == 2 and is_number(p[0]) and is_number(p[1]) for p in pts):
            raise bad("it must be a non-empty sequence of (episode, epsilon) number pairs")
        xs = [p[0] for p in pts]
        if xs[0] < 0 or any(b <= a for a, b in zip(xs, xs[1:])):
            raise bad("breakpoint episodes must be >= 0 and strictly increasing")
        if self.total_episodes is not None and xs[-1] > 1:
            raise bad("with total_episodes set, breakpoint episodes are fractions and must lie in [0, 1]")
        if not all(0 <= p[1] <= 1 for p in pts):
            raise bad("epsilons must lie in [0, 1]")

    def __call__(self, episode: float) -> float:
        x = _check_episode(episode)
        if self.total_episodes is not None:
            x = x / self.total_episodes
        pts = self.points
        if x <= pts[0][0]:
            return float(pts[0][1])
        for (x0, y0), (x1, y1) in zip(pts, pts[1:]):
            if x <= x1:
                return float(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
        return float(pts[-1][1])

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "piecewise", "points": [list(p) for p in self.points], "total_episodes": self.total_episodes}


@dataclass(frozen=True)
class ExponentialEpsilon:
    """Epsilon decaying geometrically to a floor: max(eps_min, eps0 * decay ** episode)."""

    eps0: float = 1.0
    """Epsilon at episode 0, in [0, 1]."""
    decay: float = 0.99
    """Factor per episode (with total_episodes: per whole run), in (0, 1]."""
    eps_min: float = 0.05
    """Floor, in [0, eps0]."""
    total_episodes: int | None = None
    """None: the exponent is the episode count; T >= 1: the exponent is episode / T."""

    def __post_init__(self) -> None:
        def need(ok: bool, name: str, allowed: str) -> None:
            if not ok:
                raise ConfigError(f"ExponentialEpsilon.{name}={getattr(self, name)!r} is invalid: {allowed}.")

        need(is_number(self.eps0) and 0 <= self.eps0 <= 1, "eps0", "allowed is 0 <= eps0 <= 1")
        need(is_number(self.decay) and 0 < self.decay <= 1, "decay", "allowed is 0 < decay <= 1")
        need(is_number(self.eps_min) and 0 <= self.eps_min <= self.eps0, "eps_min",
             f"allowed is 0 <= eps_min <= eps0 ({self.eps0!r})")
        _check_total("ExponentialEpsilon", self.total_episodes)

    def __call__(self, episode: float) -> float:
        x = _check_episode(episode)
        if self.total_episodes is not None:
            x = x / self.total_episodes
        return float(max(self.eps_min, self.eps0 * self.decay**x))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "exponential", **dataclasses.asdict(self)}


EpsilonSchedule = Union[PiecewiseLinearEpsilon, ExponentialEpsilon]
_KINDS = {"piecewise": PiecewiseLinearEpsilon, "exponential": ExponentialEpsilon}


def make_epsilon_schedule(kind: str = "piecewise", **kwargs: Any) -> EpsilonSchedule:
    """A schedule by name, 'piecewise' or 'exponential', with its fields as keyword arguments."""
    if kind not in _KINDS:
        raise ConfigError(f"epsilon schedule kind={kind!r} is invalid: allowed is one of {tuple(_KINDS)}.")
    cls = _KINDS[kind]
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(kwargs) - known)
    if unknown:
        raise ConfigError(f"{cls.__name__} has no field(s) {', '.join(unknown)}; known fields are: {', '.join(sorted(known))}")
    return cls(**kwargs)


def schedule_from_dict(data: dict[str, Any]) -> EpsilonSchedule:
    """Inverse of ``schedule.to_dict()``."""
    data = dict(data)
    return make_epsilon_schedule(data.pop("kind", "piecewise"), **data)
