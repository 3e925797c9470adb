"""Learners: ensemble layers, Q networks, replay memories, the DQN family, VDN/QMIX, IPPO/MAPPO, schedules.

See each module's docstring; the names most code needs are re-exported here.
"""

from .dqn import DQN_PRESETS, DQNConfig, DQNLearner, td_targets
from .ensemble import EnsembleConv2d, EnsembleLinear
from .networks import ConvTorso, DuelingHead, MLPTorso, QHead, QNetwork, build_torso
from .ppo import PPOConfig, PPOLearner
from .replay import ReplayBatch, ReplayMemory, pack_bits, unpack_bits
from .schedules import ExponentialEpsilon, PiecewiseLinearEpsilon, make_epsilon_schedule, schedule_from_dict
from .transition import Transition
from .value_decomposition import QMixer, ValueDecompositionConfig, ValueDecompositionLearner

__all__ = [
    "DQNConfig", "DQNLearner", "DQN_PRESETS", "td_targets",
    "ValueDecompositionConfig", "ValueDecompositionLearner", "QMixer", "PPOConfig", "PPOLearner",
    "EnsembleLinear", "EnsembleConv2d",
    "QNetwork", "MLPTorso", "ConvTorso", "DuelingHead", "QHead", "build_torso",
    "ReplayMemory", "ReplayBatch", "pack_bits", "unpack_bits", "Transition",
    "PiecewiseLinearEpsilon", "ExponentialEpsilon", "make_epsilon_schedule", "schedule_from_dict",
]
