"""The report's machine-readable record: ``verdicts.json``, written beside the report.

One entry per test of the paper's claims (the figures' and the conclusion's) and quantity, in this shape::

    {"tests": [{"figure", "claim", "kind", "test", "quantity", "statistic", "seeds", "t_ci95", "bootstrap_ci95",
                "verdict", "no_evidence", "reason", "holm", "p_value",
                "variants": {NAME: {"plateau": {"seeds_plateaued", "seeds"}, "final", "greedy", "random"}}}]}

``quantity`` is what the test read: ``"evaluation"`` (the ε=0 evaluations, eval.csv) or ``"training return"``
(metrics.csv: the return the paper plots); every test has one entry of each, in that order. ``no_evidence`` is
true where the data cannot decide (verdicts.NO_EVIDENCE_RULE; ``reason`` says which rule); ``holm`` is
``"survives"``, ``"does not survive"`` (a decided verdict Holm's correction does not keep) or null (not in the
family); ``p_value`` that of a decided verdict's t-test, else null.

``kind`` is what the test is about (``claims.ABOUT``: early, overall, final, convergence, value);
``test`` is ``greater``, ``strong`` (greater by the strong margin) or ``similar`` (within the margin);
``statistic`` names the per-seed quantity the intervals are of, oriented so that ``greater`` and
``strong`` claim it is positive (a "less" claim is recorded as B - A), with the margin; ``final``,
``greedy`` and ``random`` are the mean team returns per game over the seeds read (the variant's last
two evaluations, and the reference teams' on the same prey and games). Undefined numbers are null.
"""

from __future__ import annotations

import json
import math

from ..judging.outcomes import FigureOutcome, Multiplicity
from ..judging.verdicts import TRAINING, TestResult

QUANTITY_NAMES = {TRAINING: "training return"}  # else "evaluation"


def _number(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def _interval(t: tuple[float, float, float], flip: bool) -> list[float | None]:
    lo, hi = (-t[2], -t[1]) if flip else (t[1], t[2])
    return [_number(lo), _number(hi)]


def _statistic(r: TestResult) -> str:
    t = r.test
    a = f"{t.a}.{t.stat_a}"
    if t.kind == "near_zero":
        return f"{a} (margin {r.margin:.6g})"
    b = f"{t.value:g}" if t.value is not None else f"{t.var_b}.{t.st_b}"
    what = f"{b} - {a}" if t.kind == "less" else f"{a} - {b}"
    return f"{what} (margin {r.margin:.6g})"


def entry_of(figure: str, quote: str, r: TestResult, m: Multiplicity | None = None) -> dict:
    """One test's entry of verdicts.json."""
    t = r.test
    flip = t.kind == "less"
    holm = m.status(r) if m is not None else "-"
    return {
        "figure": figure, "claim": quote, "kind": t.topic,
        "test": "strong" if t.strong else "greater" if t.kind in ("greater", "less") else "similar",
        "quantity": QUANTITY_NAMES.get(r.quantity, "evaluation"),
        "statistic": _statistic(r), "seeds": r.seeds,
        "t_ci95": _interval(r.diff, flip), "bootstrap_ci95": _interval(r.boot, flip),
        "verdict": r.verdict, "no_evidence": r.no_evidence, "reason": r.reason,
        "holm": None if holm == "-" else holm, "p_value": _number(r.p_value),
        "variants": {name: {"plateau": {"seeds_plateaued": e.plateau.plateaued_seeds, "seeds": len(e.plateau.seeds)},
                            "final": _number(e.final[0]), "greedy": _number(e.greedy[0]),
                            "random": _number(e.random[0])}
                     for name, e in r.ends.items()},
    }


def verdicts_record(outcomes: list[FigureOutcome], m: Multiplicity | None = None) -> dict:
    return {"tests": [entry_of(o.spec.name, claim.quote, r, m) for o in outcomes for claim, e, tr in o.pairs()
                      for r in (e, tr)]}


def verdicts_json(outcomes: list[FigureOutcome], m: Multiplicity | None = None) -> str:
    """verdicts.json's text (deterministic: the same outcomes give the same bytes)."""
    return json.dumps(verdicts_record(outcomes, m), indent=1, ensure_ascii=False, allow_nan=False) + "\n"
