"""How the runs differ from the paper: each setting of their config.json against the paper's value.

The paper's values are Table 2 (batch 512, lr 1e-4, gamma 0.99, target update 1000,
memory 2^20), Algorithm 1 (1000 batches after each 400-step game, one world), the
figures' game counts (2000, or 2100 for Figs. 6-8), learned prey and convolutional
layers. Quantities derived from several settings are computed per run, so that a
difference is given with its size: first the budget in totals per run (games, gradient
updates, transitions sampled, environment steps: e.g. "3,200 of 2,000,000" updates),
then rates such as "transitions sampled per transition stored: 2.56 vs 1,280".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from ...checks import is_int
from ...env import PursuitConfig
from ...errors import ConfigError
from ...training.config import TrainConfig
from .run_statistics import RunData
from ..specs.figures import FigureSpec

PAPER_STEPS = 400
PAPER_BATCH = 512
PAPER_UPDATES = 1000
PAPER_REPLAY_RATIO = PAPER_UPDATES * PAPER_BATCH / PAPER_STEPS  # 1,280 sampled per stored, per agent
ON_POLICY = ("a2c",)


def _steps(c: dict) -> int:
    try:
        return PursuitConfig.preset(c.get("preset", "paper-20x20-8v2"), **c.get("env", {})).max_steps
    except Exception:  # a config of another version: its explicit override, else the paper's
        return int(c.get("env", {}).get("max_steps", PAPER_STEPS))


def _transitions_per_update(c: dict) -> float | None:
    """Transitions one agent's update learns from: a DQN batch, or DRQN windows x their trained steps."""
    b = c.get("batch_size")
    if b is None or c.get("algo") in ON_POLICY:
        return None
    return float(b * c.get("seq_len", 16)) if c.get("algo") == "drqn" else float(b)


def _updates(c: dict) -> float | None:
    """Gradient updates one agent's learner makes in the run: episodes x updates after each (replay learners),
    or one per rollout of ``n_steps`` steps of every world (A2C)."""
    if c.get("algo") in ON_POLICY:
        n = c.get("n_steps")
        return None if not n else float(c.get("episodes", 0) * math.ceil(_steps(c) / n))
    if c.get("updates_per_episode") is None:
        return None
    return float(c.get("episodes", 0) * c["updates_per_episode"])


def _samples(c: dict) -> float | None:
    """Transitions one agent's updates learn from in the run (an on-policy learner: each transition once)."""
    if c.get("algo") in ON_POLICY:
        return _env_steps(c)
    per_update, updates = _transitions_per_update(c), _updates(c)
    return None if per_update is None or updates is None else per_update * updates


def _env_steps(c: dict) -> float:
    """Environment steps of the run: games (episodes x worlds per episode) x steps per game."""
    return float(c.get("episodes", 0) * c.get("num_envs", 1) * _steps(c))


def _replay_ratio(c: dict) -> float | None:
    """Transitions sampled per transition stored, per agent (A2C learns from each once)."""
    if c.get("algo") in ON_POLICY:
        return 1.0
    per_update = _transitions_per_update(c)
    if per_update is None or c.get("updates_per_episode") is None:
        return None
    return c["updates_per_episode"] * per_update / (_steps(c) * c.get("num_envs", 1))


DEFAULT = "the algorithm's default"


def _field(name: str, dqn_only: bool = False) -> Callable[[dict, FigureSpec], Any]:
    """A config field's value; a field left at None means the algorithm's own default; None where
    the field does not apply (``dqn_only`` and an on-policy algorithm)."""
    def value(c: dict, f: FigureSpec) -> Any:
        if dqn_only and c.get("algo") in ON_POLICY:
            return None
        v = c.get(name)
        return DEFAULT if v is None else v
    return value


PAPER_PREY = "learned for a period, then fixed"
PAPER_EPSILON = "in episodes, as the reference code (breakpoints 200 and 400)"


def _prey(c: dict) -> str:
    if c.get("team") == "prey":
        return "scripted greedy predators (a prey training run)"
    if c.get("prey") != "learned":
        return f"scripted ({c.get('prey')})"
    if c.get("prey_checkpoint"):
        return "learned for a period in a separate run (against scripted greedy predators), then fixed"
    return PAPER_PREY if c.get("prey_train_episodes", 0) < c.get("episodes", 0) else "learned throughout"


def _epsilon(c: dict) -> str:
    return "stretched to each run's length" if c.get("eps_scale") else PAPER_EPSILON


@dataclass(frozen=True)
class Setting:
    """One compared setting: its name, the paper's value (or a function of the figure giving it: the
    budget's totals scale with the figure's games) and where the paper gives it, and how a run's value
    is read from its config (None: not applicable to that run)."""

    name: str
    paper: Any
    source: str
    value: Callable[[dict, FigureSpec], Any]

    def paper_value(self, figure: FigureSpec) -> Any:
        return self.paper(figure) if callable(self.paper) else self.paper


_TOTALS_SOURCE = "the figure's games x Algorithm 1's 1000 updates of 512 after each 400-step game"
SETTINGS: tuple[Setting, ...] = (
    Setting("games per run (episodes x worlds per episode)", lambda f: f.paper_episodes,
            "section 5 (2000 assumed; 2100 for Figs. 6-8)", lambda c, f: c.get("episodes", 0) * c.get("num_envs", 1)),
    Setting("gradient updates per run (each agent's learner)", lambda f: float(f.paper_episodes * PAPER_UPDATES),
            _TOTALS_SOURCE, lambda c, f: _updates(c)),
    Setting("transitions sampled per run, per agent", lambda f: float(f.paper_episodes * PAPER_UPDATES * PAPER_BATCH),
            _TOTALS_SOURCE, lambda c, f: _samples(c)),
    Setting("environment steps per run (games x steps per game)", lambda f: float(f.paper_episodes * PAPER_STEPS),
            _TOTALS_SOURCE, lambda c, f: _env_steps(c)),
    Setting("worlds played per episode", 1, "Algorithm 1", lambda c, f: c.get("num_envs", 1)),
    Setting("steps per game", PAPER_STEPS, "section 4.2, Table 2", lambda c, f: _steps(c)),
    Setting("updates after each episode", PAPER_UPDATES, "Algorithm 1",
            _field("updates_per_episode", dqn_only=True)),
    Setting("transitions per update per agent (batch size)", PAPER_BATCH, "Table 2",
            lambda c, f: _transitions_per_update(c)),
    Setting("transitions sampled per transition stored", PAPER_REPLAY_RATIO,
            "Algorithm 1 and Table 2: 1000 x 512 / 400", lambda c, f: _replay_ratio(c)),
    Setting("learning rate", 1e-4, "Table 2", _field("lr")),
    Setting("reward decay (gamma)", 0.99, "Table 2", _field("gamma")),
    Setting("target update (updates between syncs)", 1000, "Table 2", _field("target_update", dqn_only=True)),
    Setting("memory size (transitions per agent)", 2**20, "Table 2", _field("replay_capacity", dqn_only=True)),
    Setting("network torso", "conv", "section 4.1 (convolutional layers)", lambda c, f: c.get("torso", "mlp")),
    Setting("prey", PAPER_PREY, "section 4.2", lambda c, f: _prey(c)),
    Setting("update precision", "float32", "not stated; the usual", lambda c, f: c.get("precision", "float32")),
    Setting("epsilon schedule", PAPER_EPSILON, "section 5.2.5; MAgent's pursuit example", lambda c, f: _epsilon(c)),
)


@dataclass
class Deviation:
    setting: Setting
    paper: str
    groups: list[tuple[str, str, list[str]]]  # (value, size of the difference, the figure/variants using it)


def _text(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:,.0f}"
    if is_int(v):
        return f"2^{int(math.log2(v))}" if v >= 2**16 and v & (v - 1) == 0 else f"{v:,}"
    return str(v)


def _size(v: Any, paper: Any) -> str:
    """How far a numeric value is from the paper's: a factor; '' where not numeric."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not isinstance(paper, (int, float)) or not paper:
        return ""
    r = v / paper
    if r >= 1:
        return f"{_factor(r)}x the paper's"
    return f"1/{_factor(1 / r)} of the paper's" if r > 0 else "none"


def _factor(x: float) -> str:
    return f"{x:,.0f}" if x >= 100 else f"{x:.3g}"


def updates_per_run(config: dict) -> float | None:
    """Gradient updates one agent's learner makes in a run of this config.json (None where not known)."""
    return _updates(_resolved(config))


def _resolved(config: dict) -> dict:
    """A run's config with every learner setting filled in (config.json leaves the algorithm's defaults out)."""
    try:
        return TrainConfig.from_dict(config).resolved()
    except (ConfigError, TypeError):  # a config of another version: as it is
        return config


def deviations(figures: list[tuple[FigureSpec, dict[str, dict[int, RunData]]]]) -> tuple[list[Deviation], list[str]]:
    """Every setting on which some run differs from the paper (with the sizes), and the names of
    the settings on which every run agrees with it."""
    out, same = [], []
    for setting in SETTINGS:
        groups: dict[tuple[str, str], list[str]] = {}
        differs = False
        for spec, runs in figures:
            for vname, seeds in runs.items():
                config = next(iter(seeds.values())).config
                if not config:
                    continue
                value = setting.value(_resolved(config), spec)
                if value is None:
                    continue
                paper = setting.paper_value(spec)
                equal = value == paper or (isinstance(value, float) and isinstance(paper, (int, float))
                                           and math.isclose(value, paper, rel_tol=1e-9))
                differs |= not equal
                size = "as the paper" if equal else _size(value, paper)
                label = f"{_text(value)} of {_text(paper)}" if callable(setting.paper) else _text(value)
                groups.setdefault((label, size), []).append(f"{spec.name}/{vname}")
        if not groups:
            continue
        if differs:
            paper_text = "each figure's" if callable(setting.paper) else _text(setting.paper)
            out.append(Deviation(setting, paper_text, [(v, s, w) for (v, s), w in groups.items()]))
        else:
            same.append(setting.name)
    return out, same
