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


def seed_ranges(seeds) -> str:
    """Sorted seeds, three or more consecutive ones as a range: [0, 1, 2, 3, 7, 1000, 1001] -> "0-3, 7, 1000, 1001"."""
    runs: list[list[int]] = []
    for s in sorted(seeds):
        if runs and s == runs[-1][-1] + 1:
            runs[-1].append(s)
        else:
            runs.append([s])
    return ", ".join(f"{r[0]}-{r[-1]}" if len(r) >= 3 else ", ".join(map(str, r)) for r in runs)


def pct(t: tuple[float, float, float] | None) -> str:
    """A fraction's (mean, low, high) as percentages: '2.3% [0.9%, 3.7%]'; '-' for none, 'n/a' if undefined."""
    if t is None:
        return "-"
    if not math.isfinite(t[0]):
        return "n/a"
    return f"{fmt(100 * t[0])}% [{fmt(100 * t[1])}%, {fmt(100 * t[2])}%]"


def count(x: float | None) -> str:
    """A large quantity with thousands separators ('2,000,000'); three significant digits below 1000."""
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x:,.0f}" if abs(x) >= 1000 else fmt(x)
