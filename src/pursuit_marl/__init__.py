"""pursuit-marl: cooperative multi-robot pursuit with multi-agent deep reinforcement learning."""

from .errors import CheckpointError, ConfigError

__version__ = "0.1.0"


def parallel_env(*args, **kwargs):
    """A PettingZoo ParallelEnv of the pursuit world; see :func:`pursuit_marl.env.pettingzoo_env.parallel_env`."""
    from .env.pettingzoo_env import parallel_env as _parallel_env

    return _parallel_env(*args, **kwargs)


__all__ = ["ConfigError", "CheckpointError", "parallel_env", "__version__"]
