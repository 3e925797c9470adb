"""The pursuit world: config, batched core, scripted policies, PettingZoo adapter, rendering."""

from .config import NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PRESETS, PursuitConfig
from .core import Draws, Observations, PursuitEnv, StepInfo, StepResult

__all__ = [
    "PursuitConfig", "PursuitEnv", "Observations", "StepResult", "StepInfo", "Draws",
    "PRESETS", "NUM_PREDATOR_ACTIONS", "NUM_PREY_ACTIONS",
]
