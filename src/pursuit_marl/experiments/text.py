"""Markdown helpers shared by the report and the sweep summaries: numbers, CIs, table cells."""

from __future__ import annotations

import math


def fmt(x: float | None) -> str:
    """A number to three significant digits (whole numbers from 1000 up); 'n/a' if undefined."""
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x:.3g}" if abs(x) < 1000 else f"{x:.0f}"


def ci(t: tuple[float, float, float] | None) -> str:
    """'mean [low, high]' of a (mean, ci low, ci high) triple; '-' for none."""
    if t is None:
        return "-"
    return f"{fmt(t[0])} [{fmt(t[1])}, {fmt(t[2])}]"


def cell(text) -> str:
    """Text safe inside a markdown table cell."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def short(v, width: int = 80) -> str:
    s = str(v)
    return s if len(s) <= width else s[:width - 3] + "..."
