"""One figure's section of the report: what was run (figure_runs.py), whether each variant learned and
plateaued, where it ends beside the greedy and random predators on the same prey, and every claim of the
paper the figure bears on, tested or said untestable, with both intervals and the verdict."""

from __future__ import annotations

from pathlib import Path

from ..specs.claims import STATISTICS, Test
from ..judging.outcomes import FigureOutcome
from .plots import compares_methods
from .figure_runs import cost_markdown, heading, run_lines
from ..specs.figures import FigureSpec
from .markdown import cell as _cell
from .markdown import ci as _ci
from .markdown import fmt as _fmt
from .markdown import pct as _pct
from ..judging.verdicts import (EVALUATION, FAILS, HOLDS, NO_EVIDENCE, NOT_RUN, NOT_TESTABLE, TRAINING, LearningCheck,
                                TestResult, answer_question)

_KIND_WORDS = {"greater": ">", "less": "<", "similar": "≈", "near_zero": "≈ 0"}
RISING_SEED = "rising"  # one meaning only: a seed whose own slope interval over the second half lies above 0


def differ_reason(ev: TestResult, tr: TestResult) -> str:
    """Why a test's verdicts on the ε=0 evaluations and on the training return differ ('' where they agree)."""
    if ev.verdict == tr.verdict:
        return ""
    for a, b in ((ev, tr), (tr, ev)):
        if a.verdict in (NO_EVIDENCE, NOT_TESTABLE) and b.verdict not in (NO_EVIDENCE, NOT_TESTABLE):
            return f"on the {a.quantity}: {a.verdict} ({a.reason}); on the {b.quantity} the data decide"
    return (f"the difference is {_ci(ev.diff)} on the {EVALUATION} and {_ci(tr.diff)} on the {TRAINING}: the "
            f"training return is played at the run's epsilon (exploring) against its training prey, over every game "
            f"trained; the evaluations at ε=0 on fixed games at evenly spaced points; each reading's intervals "
            f"decide differently ({EVALUATION}: {ev.reason}; {TRAINING}: {tr.reason})")


def describe_test(t: Test, spec: FigureSpec) -> str:
    """A test in one line: 'A: stat > B: stat by 25% (strong)', 'A: stat ≈ 0 (margin ...)', 'A: stat ≈ 2.74'."""
    la = f"{spec.variant(t.a).label}: {t.stat_a}"
    if t.kind == "near_zero":
        ref = (f"margin {t.margin_abs:g}" if t.margin_abs is not None
               else f"margin {t.margin_fraction:.0%} of abs({spec.variant(t.var_b).label}: {t.st_b})")
        return f"{la} ≈ 0 ({ref})"
    lb = f"{t.value:g}" if t.value is not None else f"{spec.variant(t.var_b).label}: {t.st_b}"
    strong = f" by {t.margin_fraction:.0%} (strong)" if t.strong else ""
    return f"{la} {_KIND_WORDS[t.kind]} {lb}{strong}"


def learned_word(verdict_: str) -> str:
    return "yes" if verdict_ == HOLDS else "no" if verdict_ == FAILS else "not shown"


def learning_markdown(checks: list[LearningCheck]) -> list[str]:
    """Per variant: did it learn (final above initial), and has it stopped rising (the plateau test)."""
    lines = ["Did this budget show learning, and has it stopped? Each variant's final team return against its "
             "initial one, both ε=0 evaluations against the shared prey (not a claim of the paper; the same verdict "
             "rules; no plateau needed: a rising run has learned at least this much), and the plateau test (the "
             "slope over the second half of training, mean over seeds [95% t-interval]):", "",
             "| variant | initial return | final return | difference [95% CI] | captures per game: initial | final | "
             "seeds ending above their start | learned | slope per evaluation, second half | seeds plateaued | "
             "plateau |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in checks:
        r, p = c.result, c.end.plateau
        lines.append(f"| {_cell(c.label)} | {_ci(r.b)} | {_ci(r.a)} | {_ci(r.diff)} | {_ci(c.captures_initial)} | "
                     f"{_ci(c.captures_final)} | {c.rising} of {r.seeds} | "
                     f"**{learned_word(r.verdict)}** ({r.reason}) | {_ci(p.slope_t)} | "
                     f"{p.plateaued_seeds} of {len(p.seeds)} ({p.rising_seeds} {RISING_SEED}) | "
                     f"**{'yes' if p.plateaued else 'no'}** |")
    return lines + [""]


def references_markdown(checks: list[LearningCheck]) -> list[str]:
    """Per variant: its final return beside the greedy and random predators' on the same prey seeds and games."""
    lines = ["Where each variant ends, beside the reference teams: the scripted greedy and random predators against "
             "the same prey seeds on the same evaluation games (references.json), mean [95% t-interval] over the "
             "seeds read; the final return as a fraction of greedy's, per seed:", "",
             "| variant | final return | greedy predators | random predators | final / greedy | "
             "captures per game: final | greedy |", "|---|---|---|---|---|---|---|"]
    for c in checks:
        e = c.end
        lines.append(f"| {_cell(c.label)} | {_ci(e.final)} | {_ci(e.greedy)} | {_ci(e.random)} | {_pct(e.of_greedy)} | "
                     f"{_ci(c.captures_final)} | {_ci(e.greedy_captures)} |")
    return lines + [""]


def _statistic_words(t: Test) -> str:
    if t.value is not None:
        return f"{STATISTICS[t.stat_a]}, against {t.value:g}"
    if t.st_b == t.stat_a:
        return STATISTICS[t.stat_a]
    return f"{t.stat_a} (scale: {t.st_b})" if t.kind == "near_zero" else f"{t.stat_a} vs {t.st_b}"


def claims_markdown(spec: FigureSpec, evaluated, training=None) -> list[str]:
    """The claims' tests: what each reads, both intervals of the difference, the margin and the verdict, on the
    ε=0 evaluations and (``training``, the same tests in the same order) on the training return; where the two
    verdicts differ, the training row says why."""
    lines = ["Each test on both quantities: the ε=0 evaluations (eval.csv) and the training return the paper plots "
             "(metrics.csv, one point per stretch of training between two evaluations); A and B are level "
             "intervals (range-respecting), the differences t and bootstrap intervals:", "",
             "| claim (paper, quoted) | about | test | quantity | statistic | A: mean [95% CI] | B: mean [95% CI] | "
             "difference: t 95% CI | bootstrap 95% CI | margin | seeds | verdict |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    trained = [rs for _, rs in training] if training else [[None] * len(rs) for _, rs in evaluated]
    for (claim, results_), train_ in zip(evaluated, trained):
        for i, (r, tr) in enumerate(zip(results_, train_)):
            quote = (f"“{claim.quote}”" + (f" (read as: {claim.reading})" if claim.reading else "")) if i == 0 else "″"
            for q, x in ((EVALUATION, r), (TRAINING, tr)):
                if x is None:
                    continue
                t = x.test
                why = differ_reason(r, tr) if q == TRAINING and tr is not None else ""
                cells = [quote if q == EVALUATION else "″", t.topic, describe_test(t, spec), q, _statistic_words(t),
                         _ci(x.a), _ci(x.b), _ci(x.diff), _ci(x.boot), _fmt(x.margin), str(x.seeds),
                         f"**{x.verdict}** ({x.reason})" + (f"; **differs from the evaluations**: {why}" if why else "")]
                lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return lines + [""]


def untestable_markdown(spec: FigureSpec) -> list[str]:
    claims = [c for c in spec.claims if c.untestable]
    if not claims:
        return []
    return (["Claims of this part of the paper that no measurement here can decide, and why:", ""]
            + [f"- “{c.quote}”: {c.untestable}." for c in claims] + [""])


def robustness_markdown(o: FigureOutcome) -> list[str]:
    if not o.robustness or not any(r.seeds for _, rs in o.robustness for r in rs):
        return []
    lines = ["Robustness: the same tests with every variant replaced by its twin against scripted fleeing prey "
             "(not counted in the summary):", "",
             "| claim | test | difference: t 95% CI | bootstrap 95% CI | seeds | verdict |", "|---|---|---|---|---|---|"]
    for claim, rs in o.robustness:
        for r in rs:
            lines.append(f"| {_cell(claim.quote[:77] + '...' if len(claim.quote) > 80 else claim.quote)} | "
                         f"{_cell(describe_test(r.test, o.spec))} | {_ci(r.diff)} | {_ci(r.boot)} | {r.seeds} | "
                         f"**{r.verdict}** ({_cell(r.reason)}) |")
    return lines + [""]


def question_markdown(o: FigureOutcome) -> list[str]:
    lines = []
    for q in o.spec.questions:
        rows = answer_question(q, o.spec, o.runs)
        lines += [f"**Question: {q.text}** (this project's, not the paper's)", ""]
        if q.kind == "learns":
            learned = [r.label for r in rows if r.result.verdict == HOLDS]
            lines += [f"Answer: learning shown by {len(learned)} of {len(rows)} ({', '.join(learned) or 'none'}).", "",
                      "| variant | final - initial return [95% CI] | learned |", "|---|---|---|"]
            lines += [f"| {_cell(r.label)} | {_ci(r.value)} | **{learned_word(r.result.verdict)}** "
                      f"({r.result.reason}) |" for r in rows]
        else:
            ahead = [r.label for r in rows[1:] if r.result.verdict == HOLDS]
            level = [r.label for r in rows[1:] if r.result.verdict != HOLDS]
            answer = f"Answer: {rows[0].label} has the highest mean {q.stat}" if rows else "Answer: not run"
            answer += f"; it is ahead of {', '.join(ahead)} (CI of the paired difference above 0)" if ahead else ""
            answer += f"; it is not separated from {', '.join(level)}" if level else ""
            lines += [answer + ".", "", f"| variant | {q.stat}: mean [95% CI] | leader ahead? (paired difference) |",
                      "|---|---|---|"]
            lines += [f"| {_cell(r.label)} | {_ci(r.value)} | "
                      + ("leader" if r.result is None else f"**{r.result.verdict}** ({_ci(r.result.diff)})") + " |"
                      for r in rows]
        lines.append("")
    return lines


def figure_section(o: FigureOutcome, results: Path, out: Path, figures_dir: Path | None = None,
                   shared: str = "") -> list[str]:
    """The markdown of one figure (or of the conclusion, whose runs are the figures'); ``shared`` says which
    of its variants are the same runs as other figures' variants. With ``figures_dir`` the PNGs are linked
    from there (``<figure>-<plot>.png``), so the report can be committed with its images while results/ is not."""
    spec = o.spec
    lines = [heading(spec), ""]
    if not o.runs:
        where = Path(results) / spec.name
        lines += [f"No runs found under `{where.as_posix()}`: run `pursuit-marl reproduce {spec.name}`.", ""]
        return lines + untestable_markdown(spec)
    if any(v.source for v in spec.variants):
        lines += [f"Note: {n}" for n in spec.notes] + [""]
        lines += ["Runs read: " + "; ".join(f"{v.label} = `{v.source}`" for v in spec.variants) + ".", ""]
    else:
        lines += run_lines(o, results, out, figures_dir)
    if shared:
        lines += [shared, ""]
    if compares_methods(spec) and not any(v.source for v in spec.variants):
        lines += cost_markdown(spec, o.runs)
    lines += learning_markdown(o.learning) + references_markdown(o.learning)
    if o.claims:
        lines += claims_markdown(spec, o.claims, o.training)
    lines += untestable_markdown(spec) + robustness_markdown(o) + question_markdown(o)
    return lines


def summary_rows(o: FigureOutcome) -> list[tuple]:
    """(figure, quote, test, verdict, TestResult or None) of every test of the figure, for the summary."""
    if not o.runs:
        return [(o.spec.name, c.quote, describe_test(t, o.spec), NOT_RUN, None) for c in o.spec.claims for t in c.tests]
    return [(o.spec.name, claim.quote, describe_test(r.test, o.spec), r.verdict, r) for claim, rs in o.claims for r in rs]
