"""``<out>/<figure>/experiment.json``: which budget a figure was (last) asked for, and its seeds, for the
report, and the readers of it (:func:`load_manifest`, :func:`seeds_asked`, :func:`fixed_seed_count`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable

from ...training.checkpoint import write_atomic_text
from ..specs.budgets import BUDGETS
from ..specs.figures import Budget, FigureSpec, Variant


def write_manifest(fig_dir: Path, fig: FigureSpec, budget: Budget, seeds: int, variants: list[Variant]) -> None:
    """Write the figure's experiment.json: the budget, and the seeds: one count when every variant was last
    asked for the same, else the count per variant (a run of some variants, ``--variants``, keeps what the
    others were asked for before)."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    path = fig_dir / "experiment.json"
    names = [v.name for v in fig.variants]
    asked = {v.name: seeds for v in variants}
    if len(variants) < len(fig.variants):
        before = seeds_asked(json.loads(path.read_text()) if path.exists() else {}, names)
        asked = {n: asked.get(n, before.get(n)) for n in names if n in asked or n in before}
    data = {"figure": fig.name, "budget": budget.name,
            "seeds": seeds if len(asked) == len(names) and set(asked.values()) == {seeds} else asked,
            "variants": names}
    write_atomic_text(path, json.dumps(data, indent=2) + "\n")


def load_manifest(results: str | Path, figure: str) -> dict:
    """A figure's experiment.json under ``results``; {} where it has none."""
    p = Path(results) / figure / "experiment.json"
    return json.loads(p.read_text()) if p.exists() else {}


def fixed_seed_count(results: str | Path, figure: str) -> int | None:
    """The seeds every test of ``figure`` reads: its budget's count, fixed in advance (``Budget.seeds``), from
    the budget its manifest names; None (every seed) where it names none this version knows."""
    budget = BUDGETS.get(load_manifest(results, figure).get("budget", ""))
    return None if budget is None else budget.seeds


def seeds_asked(manifest: dict, names: Iterable[str]) -> dict[str, int]:
    """The seeds each of ``names`` was last asked for, from a manifest's ``seeds``: one count for every
    variant, or a count per variant (``reproduce --variants``); names it does not count are left out."""
    seeds = manifest.get("seeds")
    if isinstance(seeds, dict):
        return {n: int(seeds[n]) for n in names if n in seeds}
    return dict.fromkeys(names, int(seeds)) if seeds is not None else {}
