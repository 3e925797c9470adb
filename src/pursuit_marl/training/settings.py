"""The old home of :mod:`pursuit_marl.training.config_options` (TrainConfig's fields as train options and settings): each name read here warns and is the one there."""

from __future__ import annotations

from ..deprecations import moved_module

__getattr__ = moved_module(__name__, "pursuit_marl.training.config_options")
