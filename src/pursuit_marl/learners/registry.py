"""The algorithms by name: each one's learner class, config class and the settings its name fixes.

``ALGORITHMS[name]`` is what ``train --algo name`` builds. A learner's hyper-parameters are
the fields of its config class, declared there once (with their ranges and docstrings);
:func:`learner_config` fills the fields not given with the algorithm's own defaults.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError
from .a2c import A2CConfig, A2CLearner
from .base import EnsembleLearner
from .config import LearnerConfig
from .dqn import DQN_PRESETS, DQNConfig, DQNLearner
from .drqn import DRQNConfig, DRQNLearner
from .ppo import PPOConfig, PPOLearner
from .value_decomposition import ValueDecompositionConfig, ValueDecompositionLearner

__all__ = ["Algorithm", "ALGORITHMS", "ALGORITHM_NAMES", "DQN_FAMILY", "learner_config", "config_fields",
           "field_defaults"]


@dataclass(frozen=True)
class Algorithm:
    """A named algorithm: its learner and config classes, and the config fields its name fixes."""

    name: str
    learner_cls: type[EnsembleLearner]
    config_cls: type[LearnerConfig]
    fixed: dict[str, Any] = field(default_factory=dict)
    summary: str = ""
    unused: frozenset[str] = frozenset()  # config fields this algorithm ignores (VDN has no mixing network)

    def fields(self) -> tuple[str, ...]:
        """The hyper-parameters a user may set for this algorithm (its config's fields but the fixed and unused ones)."""
        return tuple(f.name for f in dataclasses.fields(self.config_cls)
                     if f.name not in self.fixed and f.name not in self.unused)

    def defaults(self) -> dict[str, Any]:
        """Each settable field's default for this algorithm."""
        base = self.config_cls(**self.fixed)
        return {name: getattr(base, name) for name in self.fields()}


#: The DQN family's names, in DQN_PRESETS' order (the one list of the family: learners/dqn.py).
DQN_FAMILY: tuple[str, ...] = tuple(DQN_PRESETS)
_DQN_SUMMARIES = {  # train --help's line for each of DQN_PRESETS
    "dueling_dqn": "the paper's method: duelling DQN, one per agent by default",
    "dqn": "DQN (plain Q head, max target)",
    "double_dqn": "double DQN (online network picks, target network scores)",
    "dueling_double_dqn": "duelling double DQN (MAgent's default)",
}
ALGORITHMS: dict[str, Algorithm] = {
    name: Algorithm(name, DQNLearner, DQNConfig, dict(flags), _DQN_SUMMARIES[name])
    for name, flags in DQN_PRESETS.items()
}
ALGORITHMS["drqn"] = Algorithm("drqn", DRQNLearner, DRQNConfig, {}, "DRQN (a GRU between torso and Q head)")
ALGORITHMS["a2c"] = Algorithm("a2c", A2CLearner, A2CConfig, {}, "A2C (synchronous advantage actor-critic)")
# centralised training, decentralised execution: every agent acts on its own view
ALGORITHMS["vdn"] = Algorithm("vdn", ValueDecompositionLearner, ValueDecompositionConfig, {"mixer": "vdn"},
                              "VDN (the agents' Q values summed, trained on the team reward)",
                              unused=frozenset({"mixing_embed", "hypernet_embed"}))
ALGORITHMS["qmix"] = Algorithm("qmix", ValueDecompositionLearner, ValueDecompositionConfig, {"mixer": "qmix"},
                               "QMIX (a monotonic mixing network on the global state, trained on the team reward)")
ALGORITHMS["ippo"] = Algorithm("ippo", PPOLearner, PPOConfig, {"critic": "local"},
                               "IPPO (PPO, each agent's critic on its own view)")
ALGORITHMS["mappo"] = Algorithm("mappo", PPOLearner, PPOConfig, {"critic": "global"},
                                "MAPPO (PPO with a centralised critic on the global state)")

ALGORITHM_NAMES: tuple[str, ...] = tuple(ALGORITHMS)


def _algorithm(name: str) -> Algorithm:
    if name not in ALGORITHMS:
        raise ConfigError(f"unknown algorithm {name!r}; choose one of: {', '.join(ALGORITHMS)}")
    return ALGORITHMS[name]


def learner_config(algo: str, **fields: Any) -> LearnerConfig:
    """The config of ``algo``'s learner: its defaults, the fields its name fixes, then ``fields``.

    A field the algorithm does not have, or one its name fixes, is a ConfigError that says so.
    """
    alg = _algorithm(algo)
    settable = set(alg.fields())
    fixed, unknown = [], []  # every one at once, not one per try
    for name in fields:
        if name in alg.fixed:
            fixed.append(f"{name} is set by the algorithm's name ({algo}: {name}={alg.fixed[name]}); choose "
                         "another --algo instead of setting it")
        elif name not in settable:
            users = [a for a, spec in ALGORITHMS.items() if name in spec.fields()]
            used = f"it is a setting of {', '.join(users)}" if users else "no algorithm has it"
            unknown.append(f"{name} is not a setting of {algo} ({used})")
    if unknown:
        fixed.append("; ".join(unknown) + ("; leave them unset" if len(unknown) > 1 else "; leave it unset"))
    if fixed:
        raise ConfigError("; ".join(fixed))
    return alg.config_cls(**{**alg.fixed, **fields})


def config_fields() -> dict[str, dataclasses.Field]:
    """Every learner config field that some algorithm lets users set, by name, in declaration order (first
    seen); fields every algorithm fixes by its name (VDN/QMIX's mixer, IPPO/MAPPO's critic) are left out."""
    settable = {name for alg in ALGORITHMS.values() for name in alg.fields()}
    out: dict[str, dataclasses.Field] = {}
    for alg in ALGORITHMS.values():
        for f in dataclasses.fields(alg.config_cls):
            if f.name in settable:
                out.setdefault(f.name, f)
    return out


def field_defaults(name: str) -> dict[str, Any]:
    """``{algorithm: default}`` of one learner field, for the algorithms that let users set it."""
    return {a: spec.defaults()[name] for a, spec in ALGORITHMS.items() if name in spec.fields()}
