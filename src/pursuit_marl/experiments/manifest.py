"""``<out>/<figure>/experiment.json``: which budget a figure was (last) asked for, and its seeds, for the
report (:func:`~pursuit_marl.experiments.data.seeds_asked` reads it back)."""

from __future__ import annotations

import json
from pathlib import Path

from ..training.checkpoint import write_atomic_text
from .data import seeds_asked
from .specs import Budget, FigureSpec, Variant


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
