"""The pursuit world: config, batched core, scripted policies, PettingZoo adapter, rendering."""

from ..deprecations import module_getattr
from .config import NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PRESETS, PursuitConfig
from .core import RENAMED as _CORE_RENAMED, Observations, PursuitEnv, ReplayDraws, StepInfo, StepResult

__all__ = [
    "PursuitConfig", "PursuitEnv", "Observations", "StepResult", "StepInfo", "ReplayDraws",
    "PRESETS", "NUM_PREDATOR_ACTIONS", "NUM_PREY_ACTIONS",
]

__getattr__ = module_getattr(__name__, _CORE_RENAMED)  # the old names of core's classes, here too
