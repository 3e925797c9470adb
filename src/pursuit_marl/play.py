"""The old home of :mod:`pursuit_marl.training.play` (playing whole episodes with any two teams), which builds
on training: each name read here warns and is the one there."""

from __future__ import annotations

from typing import Any

from .renamed import warn_renamed


def __getattr__(name: str) -> Any:
    from .training import play

    if name.startswith("_") or not hasattr(play, name):
        raise AttributeError(f"module 'pursuit_marl.play' has no attribute {name!r}")
    warn_renamed(f"pursuit_marl.play.{name}", f"pursuit_marl.training.play.{name}")
    return getattr(play, name)
