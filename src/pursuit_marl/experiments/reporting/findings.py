"""The report's first screen: what the data show, computed from the outcomes, in both directions.

How far every learned team ends from the scripted greedy team on the same prey; the comparisons whose
direction is the reverse of the paper's (``REVERSALS``: one shared network against the paper's
distributed learners, duelling against double DQN); how the paper's claims fare, with the count of
tests that no plateau lets decide; which verdicts survive Holm's correction; and what budget would let
Fig. 5's final claim be tested, from the measured spread of its curves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...training.metrics import t975
from ..judging.run_statistics import statistic
from ..judging.deviations import PAPER_UPDATES, updates_per_run
from ..judging.inference import HOLM_ALPHA
from ..judging.outcomes import FigureOutcome, Multiplicity
from ..judging.plateau import PLATEAU_TOLERANCE, second_half
from .figure_verdicts import describe_test
from .markdown import cell as _cell
from .markdown import ci as _ci
from .markdown import count as _count
from .markdown import fmt as _fmt
from .markdown import pct as _pct
from ..judging.verdicts import (EVALUATION, FAILS, HOLDS, INCONCLUSIVE, NO_EVIDENCE, NOT_RUN, NOT_TESTABLE, TRAINING,
                                judge)


@dataclass(frozen=True)
class Reversal:
    """A comparison the findings headline: variant ``a`` against ``b`` of ``figure`` on each of ``stats`` (the
    end of the budget, then the whole run), and what the paper says of the two."""

    figure: str
    a: str
    b: str
    paper: str
    stats: tuple[str, ...] = ("final", "overall")


REVERSALS = (
    Reversal("fig5", "centralised", "distributed",
             "the paper: distributed is far more efficient, and both end alike"),
    Reversal("fig5", "centralised_flee", "distributed_flee",
             "the same pair trained against scripted fleeing prey"),
    Reversal("fig11", "dueling_dqn", "double_dqn",
             "the paper: duelling's final reward is a bit lower than double DQN's", ("final",)),
)
_STAT_WORDS = {"final": "at the end of this budget", "overall": "over the whole run (area under the curve)"}


def _comparison(runs, rev: Reversal, stat: str) -> str:
    common = sorted(set(runs[rev.a]) & set(runs[rev.b]))
    fa = [statistic(runs[rev.a][s], stat) for s in common]
    fb = [statistic(runs[rev.b][s], stat) for s in common]
    j = judge("greater", np.subtract(fa, fb), 0.0)
    ratio = np.mean(fa) / np.mean(fb) if np.mean(fb) > 0 else math.nan
    higher = sum(x > y for x, y in zip(fa, fb))
    if j.verdict == HOLDS:
        word = "higher under both intervals"
    elif j.verdict == FAILS and j.t[2] < 0:
        word = "lower under both intervals"
    elif (j.t[1] > 0) != (j.boot[1] > 0):
        word = "not separated: the bootstrap interval lies above 0, the t-interval does not"
    else:
        word = "not separated"
    return (f"{_STAT_WORDS[stat]} {_fmt(ratio)}x ({_fmt(np.mean(fa))} against {_fmt(np.mean(fb))} per game; "
            f"difference {_ci(j.t)}, bootstrap [{_fmt(j.boot[1])}, {_fmt(j.boot[2])}]; higher in {higher} of "
            f"{len(common)} seeds: {word})")


def _reversal_line(o: FigureOutcome, rev: Reversal) -> str | None:
    runs, spec = o.runs, o.spec
    if rev.a not in runs or rev.b not in runs:
        return None
    parts = "; ".join(_comparison(runs, rev, stat) for stat in rev.stats)
    return (f"**{spec.paper_figures}: {spec.variant(rev.a).label} against {spec.variant(rev.b).label}**: {parts} "
            f"({rev.paper}). The end of this budget is not that of convergence: no variant here has plateaued.")


def _greedy_rows(outcomes: list[FigureOutcome], shared: list[list[str]]) -> list[tuple[str, object]]:
    """(names, LearningCheck) of every variant of the paper's figures (their twins against fleeing prey too), the
    runs shared by several figures listed once under all their names."""
    seen: set[str] = set()
    rows = []
    for o in outcomes:
        for c in o.learning:
            name = f"{o.spec.name}/{c.variant}"
            if name in seen or o.spec.variant(c.variant).source:
                continue
            group = next((g for g in shared if name in g), [name])
            seen.update(group)
            rows.append((" = ".join(group), c))
    return rows


def greedy_table(outcomes: list[FigureOutcome], shared: list[list[str]]) -> list[str]:
    lines = ["| variant (figure/variant; = the same runs) | label | final return | captures per game: final | "
             "greedy predators | greedy's captures per game | random predators | final / greedy | per seed | "
             "plateaued seeds |", "|---|---|---|---|---|---|---|---|---|---|"]
    for names, c in _greedy_rows(outcomes, shared):
        e = c.end
        lines.append(f"| {_cell(names)} | {_cell(c.label)} | {_ci(e.final)} | {_ci(c.captures_final)} | "
                     f"{_ci(e.greedy)} | {_ci(e.greedy_captures)} | {_ci(e.random)} | {_pct(e.of_greedy)} | "
                     f"{_per_seed_pct(c)} | {e.plateau.plateaued_seeds} of {len(e.plateau.seeds)} |")
    return lines + [""]


def _per_seed_pct(c) -> str:
    fr = [(s, f) for s, f in c.of_greedy_seeds if math.isfinite(f)]
    return ", ".join(f"{_fmt(100 * f)}%" for _, f in fr) if fr else "n/a"


def _greedy_line(outcomes, shared) -> str:
    """How the learned teams end against greedy, worded from the data: the teams whose interval of final / greedy
    lies below 100%, those it does not (with their seeds above greedy), the range of the means."""
    rows = [(n, c) for n, c in _greedy_rows(outcomes, shared) if math.isfinite(c.end.of_greedy[0])]
    if not rows:
        return "No reference teams in this tree: run `pursuit-marl reproduce all --references-only --out RESULTS`."
    below = [(n, c) for n, c in rows if c.end.of_greedy[2] < 1.0]
    open_ = [(n, c) for n, c in rows if c.end.of_greedy[2] >= 1.0]
    low, high = min(rows, key=lambda r: r[1].end.of_greedy[0]), max(rows, key=lambda r: r[1].end.of_greedy[0])
    text = (f"**{len(below)} of {len(rows)} learned teams end below the scripted greedy predators** on the same prey "
            f"and games (the 95% interval of final / greedy lies below 100%); the means range from "
            f"{_pct(low[1].end.of_greedy)} ({low[0]}) to {_pct(high[1].end.of_greedy)} ({high[0]}) of greedy's return")
    if open_:
        parts = []
        for n, c in open_:
            above = [f"seed {s} at {_fmt(100 * f)}%" for s, f in c.of_greedy_seeds if math.isfinite(f) and f > 1.0]
            parts.append(f"{n} ({_cell(c.label)}: {_pct(c.end.of_greedy)}"
                         + (f"; {', '.join(above)} above greedy" if above else "") + ")")
        text += f". Not separated from greedy: {'; '.join(parts)}"
    captured = [n for n, c in rows if c.captures_final[0] > 0]
    text += (f". Captures per game at the end: above 0 in {len(captured)} of {len(rows)} teams"
             + (f" ({', '.join(captured)})" if captured else "") + " (table below; a reward under which greedy scores "
             "below zero has no fraction).")
    return text


def _claims_line(outcomes: list[FigureOutcome]) -> str:
    untestable = sum(1 for o in outcomes for c in o.spec.claims if c.untestable)
    parts = []
    for q, results in ((EVALUATION, [r for o in outcomes for r in o.results]),
                       (TRAINING, [r for o in outcomes for r in o.training_results])):
        n = {v: sum(r.verdict == v for r in results) for v in (HOLDS, FAILS, INCONCLUSIVE, NO_EVIDENCE, NOT_TESTABLE,
                                                                NOT_RUN)}
        parts.append(f"on the {q}, {n[HOLDS]} hold, {n[FAILS]} do not hold, {n[INCONCLUSIVE]} are inconclusive, "
                     f"{n[NO_EVIDENCE]} give no evidence at this budget and {n[NOT_TESTABLE]} are not testable at this "
                     f"budget" + (f", {n[NOT_RUN]} not run" if n[NOT_RUN] else ""))
    differ = sum(e.verdict != t.verdict for o in outcomes for _, e, t in o.pairs())
    return (f"**The paper's claims** (section 5 and the conclusion): of {sum(len(o.results) for o in outcomes)} "
            f"tests, {'; '.join(parts)} (not testable: about the end of learning, on runs that have not plateaued); the "
            f"two verdicts differ in {differ} tests (the Summary gives both and why); {untestable} further statements "
            f"no measurement here can decide (each listed with the reason in its section). Holding on the "
            f"{EVALUATION}: {_by_claim(outcomes, HOLDS)}; on the {TRAINING}: {_by_claim(outcomes, HOLDS, True)}. Not "
            f"holding on the {EVALUATION}: {_by_claim(outcomes, FAILS)}; on the {TRAINING}: "
            f"{_by_claim(outcomes, FAILS, True)}.")


def _by_claim(outcomes: list[FigureOutcome], verdict_: str, training: bool = False) -> str:
    """The claims with tests of this verdict, each once: 'fig5 “quote…” (2 of 4 tests, the reverse of the claim)'."""
    parts = []
    for o in outcomes:
        for claim, rs in (o.training if training else o.claims):
            these = [r for r in rs if r.verdict == verdict_]
            if not these:
                continue
            reversed_ = sum("reverse" in r.reason or "other side of 0" in r.reason for r in these)
            quote = claim.quote if len(claim.quote) <= 60 else claim.quote[:57].rstrip() + "..."
            detail = f"{len(these)} of {len(rs)} tests" + (f", {reversed_} the reverse of the claim" if reversed_ else "")
            parts.append(f"{o.spec.name} “{quote}” ({detail})")
    return "; ".join(parts) or "none"


def _plateau_line(outcomes: list[FigureOutcome]) -> str:
    """The plateau test's outcome in words with one meaning each: a *rising* seed is one whose own slope interval
    lies above 0; a variant's *upward trend* is a mean slope over seeds whose interval lies above 0."""
    checks = [(o.spec.name, c) for o in outcomes for c in o.learning if not o.spec.variant(c.variant).source]
    flat = [f"{f} {c.label}" for f, c in checks if c.end.plateau.plateaued]
    rising = [(f, c) for f, c in checks if c.end.plateau.rising_seeds]
    n_rising = sum(c.end.plateau.rising_seeds for _, c in checks)
    seeds = sum(len(c.end.plateau.seeds) for _, c in checks)
    up = [f"{f} {c.label} ({_ci(c.end.plateau.slope_t)} per evaluation)" for f, c in checks
          if c.end.plateau.slope_t[1] > 0]
    down = [f"{f} {c.label} ({_ci(c.end.plateau.slope_t)})" for f, c in checks if c.end.plateau.slope_t[2] < 0]
    return (f"**Plateaus** (ε=0 evaluations): {len(flat)} of {len(checks)} variants have plateaued "
            f"({', '.join(flat) or 'none'}). Of all {seeds} seeds, {n_rising} "
            f"{'is' if n_rising == 1 else 'are'} *rising* (the seed's own slope interval over the second half lies above "
            f"0: {', '.join(f'{f} {c.label}: {c.end.plateau.rising_seeds}' for f, c in rising) or 'none'}); the others "
            f"that have not plateaued scatter too much between evaluations for their own slope to be told from 0 or "
            f"from a plateau. Over seeds, the mean slope lies above 0 (an *upward trend*, though no seed alone shows "
            f"one) in {len(up)} variants" + (f": {', '.join(up)}" if up else "")
            + (f"; below 0 in {', '.join(down)}" if down else "") + ".")


def multiplicity_line(m: Multiplicity, outcomes: list[FigureOutcome]) -> str:
    names = {id(r): f"{o.spec.name}: {describe_test(r.test, o.spec)} on the {r.quantity} ({r.verdict}, p = {r.p_value:.2g})"
             for o in outcomes for r in o.results + o.training_results if r.p_value is not None}
    kept = [names[id(r)] for r in m.survive]
    lost = [names[id(r)] for r in m.decided if not any(r is x for x in m.survive)]
    return (f"**Multiplicity:** {m.tests} tests on the two quantities were judged on their intervals (the others are "
            f"not testable at this budget, decided by the plateau and decay rules, or — {m.no_evidence} of them — give "
            f"no evidence at this budget, which keeps them out of the family); {len(m.decided)} of them decided. "
            f"Holm's correction at {HOLM_ALPHA:.0%} over all {m.tests} (on the t-tests' p-values) keeps {len(kept)}: "
            + ("; ".join(kept) or "none") + f". It does not keep {len(lost)}, which are verdicts of one test each, not "
            f"of the family: " + ("; ".join(lost) or "none") + ".")


def evaluations_needed(residual_share: float, tolerance: float = PLATEAU_TOLERANCE, most: int = 10_000) -> int | None:
    """The evaluations a seed's second half needs for the plateau rule's slope interval to fit within
    +-``tolerance`` of the final return, if its residual spread around the trend is ``residual_share`` of it:
    the smallest w with t(w-2) * share * sqrt(12 / (w (w^2 - 1))) <= tolerance."""
    for w in range(3, most):
        if t975(w - 2) * residual_share * math.sqrt(12.0 / (w * (w * w - 1))) <= tolerance:
            return w
    return None


def _residual_share(run) -> float:
    """The spread of one seed's second half around its least-squares line, as a share of its final return."""
    y = run.quantity("")[second_half(run.eval_games_trained)]
    x = np.arange(len(y)) - (len(y) - 1) / 2
    res = y - y.mean() - (np.dot(x, y - y.mean()) / np.dot(x, x)) * x
    final = abs(float(np.mean(run.quantity("")[-2:])))
    return math.sqrt(float(np.dot(res, res)) / (len(y) - 2)) / final if final > 0 and len(y) > 2 else math.nan


BUDGET_FIGURE = "fig5"  # the paper's headline claim: the figure whose final claim's budget the findings size


def budget_line(o: FigureOutcome) -> str:
    """What budget would let the figure's final claim be tested: from each main variant's trend (mean slope) and
    the scatter of its seeds around their trends, the evaluations the plateau rule needs at the same spacing."""
    variants = [v for v in o.spec.main_variants if v.name in o.runs]
    if not variants:
        return ""
    parts, needs = [], []
    for v in variants:
        runs = [o.runs[v.name][s] for s in sorted(o.runs[v.name])]
        share = float(np.nanmedian([_residual_share(r) for r in runs]))
        plateau = next(c.end.plateau for c in o.learning if c.variant == v.name)
        need = evaluations_needed(share) if math.isfinite(share) else None
        needs.append(need)
        parts.append(f"{v.label}: trend {plateau.slope_t[0] / abs(plateau.final):+.0%} of the final return per "
                     f"evaluation, scatter {share:.0%}")
    first = o.runs[variants[0].name][min(o.runs[variants[0].name])]
    if any(n is None for n in needs):
        return f"**What {o.spec.paper_figures}'s final claim would need:** ({'; '.join(parts)}) no budget makes it testable."
    w = max(needs)
    spacing = float(np.diff(first.eval_games_trained)[-1])
    games = 2 * (w - 1) * spacing
    updates_now = updates_per_run(first.config) or math.nan
    updates = updates_now * games / (first.episodes * first.worlds_per_episode)
    paper = float(o.spec.paper_episodes * PAPER_UPDATES)
    window = len(first.quantity("")[second_half(first.eval_games_trained)])
    return (f"**What {o.spec.paper_figures}'s final claim would need** (an estimate; no such runs were made): "
            f"{'; '.join(parts)} (median over seeds of each seed's spread around its least-squares line over the "
            f"second half, as a share of its final return). The trends are small; the scatter is what no plateau "
            f"survives: over {window} evaluations it makes a seed's slope interval far wider than "
            f"±{PLATEAU_TOLERANCE:.0%}. At that scatter the rule needs {w} evaluations in the second half, at this "
            f"spacing (one every {_count(spacing)} games): runs of {_count(games)} games, about {_count(updates)} "
            f"updates ({_fmt(updates / updates_now)}x this budget's {_count(updates_now)}; the paper's "
            f"{_count(paper)}), if the trend is flat by then and the scatter no larger.")


def findings_markdown(outcomes: list[FigureOutcome], m: Multiplicity, shared: list[list[str]],
                      beyond: tuple[str, ...] = ()) -> list[str]:
    """The first screen of the report; ``beyond``: finding lines of the project's own sections, last."""
    by_name = {o.spec.name: o for o in outcomes}
    lines = ["## Findings", "", _intro(by_name.get(BUDGET_FIGURE) or outcomes[0]), "",
             f"- {_greedy_line(outcomes, shared)}"]
    lines += [f"- {line}" for rev in REVERSALS if rev.figure in by_name
              for line in [_reversal_line(by_name[rev.figure], rev)] if line]
    lines += [f"- {_claims_line(outcomes)}", f"- {_plateau_line(outcomes)}", f"- {multiplicity_line(m, outcomes)}"]
    if BUDGET_FIGURE in by_name and by_name[BUDGET_FIGURE].runs:
        lines.append(f"- {budget_line(by_name[BUDGET_FIGURE])}")
    lines += [f"- {line}" for line in beyond]
    return lines + ["", *greedy_table(outcomes, shared)]


def _intro(o: FigureOutcome) -> str:
    if not o.runs:
        return "What the data show (every number from the ε=0 evaluations against one trained prey per world and seed):"
    first = next(iter(next(iter(o.runs.values())).values()))
    updates = updates_per_run(first.config)
    scale = (f" ({_count(updates)} gradient updates per run in {o.spec.paper_figures}, where the paper makes "
             f"{_count(o.spec.paper_episodes * PAPER_UPDATES)}: 1/{_count(o.spec.paper_episodes * PAPER_UPDATES / updates)})" if updates else "")
    seeds = f"{o.seeds_fixed} seeds per variant, fixed in advance" if o.seeds_fixed else "every seed there is"
    return (f"What the data show at the **{o.budget}** budget{scale}, {seeds}, every number from the ε=0 evaluations "
            f"against one trained prey per world and seed unless it says the training return (levels: mean [95% "
            f"range-respecting interval] over seeds; differences: mean [95% t-interval], the bootstrap interval beside "
            f"it where a verdict rests on it):")
