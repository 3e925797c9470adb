"""The type tests the config checks share: an integer, a finite number (a bool is neither)."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["is_int", "is_number"]


def is_int(v: Any) -> bool:
    """``v`` is a Python int, not a bool (``True`` is not a size or a count)."""
    return isinstance(v, int) and not isinstance(v, bool)


def is_number(v: Any) -> bool:
    """``v`` is a finite Python int or float, not a bool."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
