"""Epsilon schedules stretched to the run (``eps_scale``), against their unstretched 500-episode forms.

With ``eps_scale`` a schedule written for a 500-episode run (breakpoints 200 and 400, or a
decay per episode) is stretched to the run's own length T: epsilon at episode e of T must
equal the 500-episode schedule's epsilon at episode 500 e / T.
"""

from __future__ import annotations

import math

import pytest

from pursuit_marl.errors import ConfigError
from pursuit_marl.learners.schedules import ExponentialEpsilon, PiecewiseLinearEpsilon, make_epsilon_schedule
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.teams import epsilon_schedule


def _piecewise_by_hand(x: float, points) -> float:
    """Linear interpolation between (x, y) points, flat outside them: written independently."""
    if x <= points[0][0]:
        return points[0][1]
    for (x0, y0), (x1, y1) in zip(points, points[1:]):
        if x0 <= x <= x1:
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    return points[-1][1]


@pytest.mark.parametrize("episodes", [3, 50, 180, 2000])
def test_stretched_piecewise_is_the_500_episode_schedule_rescaled(episodes):
    cfg = TrainConfig.of(episodes=episodes, eps_scale=True)
    stretched = epsilon_schedule(cfg)
    original = epsilon_schedule(TrainConfig.of(episodes=episodes, eps_scale=False))
    pts = [(0, 1.0), (200, 0.2), (400, 0.05)]
    for e in range(0, episodes, max(1, episodes // 40)):
        x = 500 * e / episodes
        assert stretched(e) == pytest.approx(original(x)) == pytest.approx(_piecewise_by_hand(x, pts))
    # epsilon reaches 0.2 at 40% of the run and its floor at 80%, whatever the run's length
    assert stretched(0.4 * episodes) == pytest.approx(0.2) and stretched(0.8 * episodes) == pytest.approx(0.05)
    assert stretched(episodes - 1) == pytest.approx(0.05 if episodes >= 5 else _piecewise_by_hand(
        500 * (episodes - 1) / episodes, pts))


def test_stretched_piecewise_keeps_custom_breakpoints():
    cfg = TrainConfig.of(episodes=100, eps_scale=True, eps_points=((0, 0.9), (100, 0.5), (250, 0.1), (500, 0.0)))
    s = epsilon_schedule(cfg)
    assert [s(e) for e in (0, 20, 50, 100)] == pytest.approx([0.9, 0.5, 0.1, 0.0])
    assert s(35) == pytest.approx(0.5 + (0.1 - 0.5) * (35 - 20) / 30)


@pytest.mark.parametrize("episodes", [10, 50, 500, 3000])
def test_stretched_exponential_decays_as_the_500_episode_schedule(episodes):
    cfg = TrainConfig.of(episodes=episodes, eps_schedule="exponential", eps_scale=True, eps_decay=0.99, eps_min=0.05)
    s = epsilon_schedule(cfg)
    for e in range(0, episodes, max(1, episodes // 25)):
        assert s(e) == pytest.approx(max(0.05, 0.99 ** (500 * e / episodes)), rel=1e-9)
    # the floor is reached at the same fraction of every run: 0.99^k = 0.05 at k = 298.07 of 500
    k = math.log(0.05) / math.log(0.99)
    assert s(episodes * (k / 500) * 0.98) > 0.05 and s(episodes * (k / 500) * 1.02) == 0.05


def test_unstretched_schedules_count_episodes():
    assert epsilon_schedule(TrainConfig.of(episodes=50))(200) == pytest.approx(0.2)  # no stretching: breakpoints in episodes
    s = epsilon_schedule(TrainConfig.of(episodes=50, eps_schedule="exponential", eps_decay=0.9))
    assert s(3) == pytest.approx(0.9**3)


def test_stretched_schedules_round_trip_and_validate():
    s = epsilon_schedule(TrainConfig.of(episodes=64, eps_scale=True))
    assert isinstance(s, PiecewiseLinearEpsilon) and s.total_episodes == 64
    again = make_epsilon_schedule(**{k: v for k, v in s.to_dict().items() if k != "kind"})
    assert [again(e) for e in range(64)] == [s(e) for e in range(64)]
    e = epsilon_schedule(TrainConfig.of(episodes=64, eps_schedule="exponential", eps_scale=True))
    assert isinstance(e, ExponentialEpsilon) and e.decay == pytest.approx(0.99**500)
    with pytest.raises(ConfigError, match="fractions"):
        PiecewiseLinearEpsilon(points=((0, 1.0), (2, 0.1)), total_episodes=10)
    with pytest.raises(ConfigError, match="total_episodes"):
        ExponentialEpsilon(total_episodes=0)
    with pytest.raises(ValueError, match="episode"):
        s(-1)


def test_stretched_schedules_never_increase():
    for kind in ("piecewise", "exponential"):
        s = epsilon_schedule(TrainConfig.of(episodes=37, eps_schedule=kind, eps_scale=True))
        values = [s(e) for e in range(37)]
        assert all(b <= a for a, b in zip(values, values[1:])) and values[0] == 1.0
