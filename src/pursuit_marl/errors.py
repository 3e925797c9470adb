"""Errors users see. Each names what is wrong and how to fix it."""


class ConfigError(ValueError):
    """A configuration value is out of range, or a scenario is impossible.

    The message names the field, the value given and what is allowed.
    """


class CheckpointError(RuntimeError):
    """A checkpoint or run directory is missing, corrupt or does not match the config."""
