"""The old home of :mod:`pursuit_marl.deprecations` (the one deprecation path): each name read here warns and is the one there."""

from __future__ import annotations

from .deprecations import moved_module

__getattr__ = moved_module(__name__, "pursuit_marl.deprecations")
