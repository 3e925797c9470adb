"""pursuit-marl: cooperative multi-robot pursuit with multi-agent deep reinforcement learning."""

from .errors import CheckpointError, ConfigError

__version__ = "0.1.0"

__all__ = ["ConfigError", "CheckpointError", "__version__"]
