"""The reproduction report, computed from a results tree alone, and its machine-readable record.

The report opens with what the data show (findings.py), then the summary of every test of the paper's
claims, the protocol and the rules (the verdicts, the plateau, the seeds fixed in advance), the shared
prey and the deviations from the paper (whole_tree.py), one section per figure and one for the
conclusion (figure_runs.py, figure_verdicts.py), and, marked as such, this project's own questions. Every
number comes from the outcomes (judging/outcomes.py), computed once; ``verdicts.json`` (verdicts_record.py)
is written from the same outcomes beside the report. Regenerate both with
``pursuit-marl report results/quick --out docs/reproduction.md --figures-dir docs/figures``; do not
edit them. A results tree that holds no runs at all is an error: nothing is written.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ...errors import ConfigError
from ..specs.claims import ABOUT, statistics_legend
from .findings import findings_markdown, multiplicity_line
from ..judging.outcomes import FigureOutcome, Multiplicity, figure_outcome, multiplicity
from ..judging.plateau import PLATEAU_RULE
from .recipe_results import recipe_findings, recipe_markdown
from .verdicts_record import verdicts_json
from .figure_verdicts import describe_test, figure_section, learned_word, summary_rows
from ..specs.figures import CONCLUSION, EXTRA, FIGURES
from .sweep_summaries import write_sweep_summaries
from .markdown import cell as _cell
from .markdown import ci as _ci
from .markdown import fmt as _fmt
from .markdown import short as _short
from .whole_tree import (budgets_markdown, deviations_markdown, prey_markdown, shared_line, shared_runs,
                            shared_summary)
from ..judging.inference import RANGE_RULE, POWER, detectable_effect, t_quantile
from ..judging.verdicts import (EVALUATION, FAILS, HOLDS, INCONCLUSIVE, NO_EVIDENCE, NO_EVIDENCE_RULE, NOT_RUN,
                                NOT_TESTABLE, TRAINING, VERDICT_RULES, seeds_to_decide)
from .figure_verdicts import differ_reason

PROJECT_FIGURES = ("schedule",)  # the project's questions reported beside the paper's figures (plus FIGURES of origin 'project')
VERDICTS_FILE = "verdicts.json"

PROTOCOL_TEXT = """\
- **One trained prey per world and seed, the same for every variant** (the paper trains its prey
  "with the same distributed duelling-DQN algorithm ... for a period of time"): the prey of each
  world and seed are trained once, against the scripted greedy predators, with settings of their
  own that no predator algorithm shares, then frozen (they act at ε=0). Run seed s of every
  variant of every figure on that world plays prey seed s, so paired comparisons meet the same
  opponent. The table below shows that they are worth hunting.
- **Every claim on two quantities: the ε=0 evaluations and the training return**: every run's
  predators play at ε=0 on the same fixed games against its shared prey before training and at
  ten evenly spaced points of it (`eval.csv`); the paper's figures plot the training return (the
  return of the games trained, at the run's decaying epsilon, against its training prey:
  `metrics.csv`). Every test is computed on both: on the training return each point is the mean
  per game over the episodes between two evaluations, so the windows (initial, early, final,
  overall), the stages and the plateau rule read it as they read the evaluations. Where the two
  verdicts differ, the claim's row gives both and why. Variants trained against scripted fleeing
  prey (a robustness line of Figs. 4 and 5) are evaluated the same way.
- **Reference teams on the same games**: the scripted greedy predators (each chases the nearest
  prey it sees) and random predators play each run's prey seed on the run's own evaluation games
  (`references.json` beside each prey); every table and plot shows them, and each variant's final
  return as a fraction of greedy's. (The "greedy predators" are this scripted team; the learned
  teams' play at ε=0 is called an ε=0 evaluation.)
- **Seeds fixed in advance**: every table, plot and test of a figure reads the first `seeds` of
  each variant, its budget's count (`Budget.seeds`), whatever more seeds the tree holds.
- **Data-fair centralised learner**: in centralised mode `batch_size` and `replay_capacity` are
  per agent, so the shared learner samples N x batch_size transitions per update and keeps N x
  replay_capacity, as the N distributed learners do together.
- **Each algorithm with its own settings**: baselines run with the settings their users would
  choose at the budget (`Budget.algo_overrides`); at the quick budget those of Fig. 11 come from a
  tuning sweep of the same size for every algorithm (its runs are not committed: the picks are
  `SWEPT_QUICK["fig11"]` in experiments/specs/budgets.py).
- **Claims tested as stated**: "far", "much", "clearly", "excellent", "crucial" claims must clear
  the strong margin, not merely 0; claims about the end of learning need a plateau first (rules
  below)."""


@dataclass
class ReportContext:
    """What every section of the report reads: the tree, where the report goes, every figure's outcomes."""

    results: Path
    out: Path
    figures_dir: Path | None
    paper: list[FigureOutcome]  # the paper's figures, then the conclusion
    project: list[FigureOutcome]  # this project's questions
    shared: list[list[str]]  # "<figure>/<variant>" groups that are the same runs
    multiplicity: Multiplicity


def _labels(o: FigureOutcome) -> dict[str, str]:
    return {v.name: v.label for v in o.spec.variants}


def _figure_lines(ctx: ReportContext, o: FigureOutcome) -> list[str]:
    return figure_section(o, ctx.results, ctx.out, ctx.figures_dir, shared_line(o.spec.name, ctx.shared, _labels(o)))


def _project_figures(ctx: ReportContext) -> list[str]:
    lines = ["# This project's questions", "", "Not claims of the paper: questions this project asks of its own runs.", ""]
    for o in ctx.project:
        lines += _figure_lines(ctx, o)
    return lines


# The sections after the paper's, in order: each reads the context and returns markdown lines. A section on
# this project's own results (e.g. committed JSON of its recipe) is one more function here.
PROJECT_SECTIONS: tuple[Callable[[ReportContext], list[str]], ...] = (_project_figures,
                                                                     lambda ctx: recipe_markdown(ctx.results))


def _rules() -> list[str]:
    return ["## How the claims are tested", "",
            "Statistics (per game, from each run's ε=0 evaluations: the mean over the evaluation's fixed games "
            "against the run's shared trained prey, eval.csv):", "", *statistics_legend(), "",
            "What each test is about (the *about* column), one definition each; a claim's reading says which it "
            "takes where it speaks of \"learning efficiency\":", "",
            *[f"- {text}" for text in ABOUT.values()], "", VERDICT_RULES, "", NO_EVIDENCE_RULE, "", RANGE_RULE, "",
            PLATEAU_RULE, ""]


VERDICT_WORDS = (HOLDS, FAILS, INCONCLUSIVE, NO_EVIDENCE, NOT_TESTABLE, NOT_RUN)


def _summary(ctx: ReportContext, summary: list[tuple], learning: list[tuple]) -> list[str]:
    m = ctx.multiplicity
    trained = {id(e): t for o in ctx.paper for _, e, t in o.pairs()}
    counts = {q: ", ".join(f"{w}: {sum((r.verdict if r else v) == w for _, _, _, v, r in rows)}" for w in VERDICT_WORDS)
              for q, rows in ((EVALUATION, summary),
                              (TRAINING, [(f, c, t, v, trained.get(id(r))) for f, c, t, v, r in summary]))}
    shown = sum(v == HOLDS for _, _, v, _, _ in learning)
    rows = []
    for f, q, t, v, r in summary:
        tr = trained.get(id(r))
        holm = f"{m.status(r)} / {m.status(tr)}" if r is not None and tr is not None else "-"
        why = differ_reason(r, tr) if r is not None and tr is not None else ""
        rows.append(f"| {f} | {_cell(_short(q))} | {r.test.topic if r else '-'} | {_cell(t)} | **{v}** | "
                    f"**{tr.verdict if tr else v}** | {holm} | {_cell(why) if why else 'the same'} |")
    return ["## Summary", "", *shared_summary(ctx.shared),
            f"Claim tests: {len(summary)}, each on the {EVALUATION} ({counts[EVALUATION]}) and on the {TRAINING} "
            f"({counts[TRAINING]}); not run: a variant the test reads has no runs yet.", "",
            f"| figure | claim | about | test | verdict: {EVALUATION} | verdict: {TRAINING} | Holm (evaluations / "
            f"training) | where the two differ, why |", "|---|---|---|---|---|---|---|---|", *rows, "",
            multiplicity_line(ctx.multiplicity, ctx.paper), "", *_seeds_markdown(ctx),
            f"Learning shown (final return above initial, under both intervals) by {shown} of {len(learning)} "
            f"variants: " + ", ".join(f"{f} {_cell(label)}: {v if v == NOT_RUN else learned_word(v)}"
                                      f"{f' ({r} of {n} seeds end above their start)' if n else ''}"
                                      for f, label, v, r, n in learning) + ".", "", _figures_that_learned(learning), ""]


def _figures_that_learned(learning: list) -> str:
    """One line: the figures where at least one variant / every variant showed learning."""
    figures = list(dict.fromkeys(f for f, *_ in learning))
    some = [f for f in figures if any(v == HOLDS for g, _, v, _, _ in learning if g == f)]
    every = [f for f in figures if all(v == HOLDS for g, _, v, _, _ in learning if g == f)]
    return (f"Figures where some variant showed learning: {len(some)} of {len(figures)} ({', '.join(some) or 'none'}); "
            f"where every variant did: {len(every)} of {len(figures)} ({', '.join(every) or 'none'}).")


def _five_seeds(n: int, tests: int) -> str:
    """What n seeds can and cannot decide, in numbers."""
    half = t_quantile(0.975, n - 1) / math.sqrt(n)
    detect = detectable_effect(1.0, n)
    return (f"**What {n} seeds can and cannot decide.** A 95% t-interval of the mean of {n} per-seed values is "
            f"±{half:.2f} standard deviations (sd) of those values wide; a test clears its boundary with "
            f"{POWER:.0%} power only when the true mean lies {detect:.2f} sd beyond it, so an effect smaller than "
            f"about {detect:.1f}x the seeds' spread is not detected, and a claim of equality can be shown only "
            f"within a margin at least that wide. {n} of {n} seeds in one direction has a two-sided sign-test p "
            f"of {2 * 0.5 ** n:.4f}: a count of seeds alone never decides at 5%. The percentile bootstrap of {n} "
            f"values has {math.comb(2 * n - 1, n)} distinct resamples and no t correction: it is narrower than the "
            f"t-interval (anti-conservative), so it serves only as a second check: a verdict needs both intervals "
            f"to agree, so the bootstrap can withhold a verdict the t-interval gives, never add one. Holm's "
            f"correction over the {tests} tests of the family asks the smallest p-value to be below "
            f"{0.05 / max(tests, 1):.2g}. Each test's smallest detectable effect at its measured spread is in the "
            f"table below (and, for the inconclusive ones, the seeds at which their t-interval would decide if the "
            f"mean and spread stayed as measured: a power estimate for a future budget, not a plan to add seeds to "
            f"this one; longer runs may change both).")


def _seeds_markdown(ctx: ReportContext) -> list[str]:
    """The five-seeds paragraph and, per statistical test on either quantity, the smallest effect it could detect."""
    rows, n_fixed = [], None
    for o in ctx.paper:
        for r in o.results + o.training_results:
            if not r.statistical:
                continue
            x = np.asarray([v for v in r.per_seed if v is not None and math.isfinite(v)], dtype=np.float64)
            n_fixed = n_fixed or len(x)
            sd = float(x.std(ddof=1)) if len(x) >= 2 else math.nan
            detect = detectable_effect(sd, len(x))
            boundary = r.margin if r.test.strong else 0.0
            if r.test.kind in ("similar", "near_zero"):
                effect = f"equality within ±{_fmt(detect)} (margin ±{_fmt(r.margin)})"
            else:
                effect = f"{_fmt(boundary + detect)} (boundary {_fmt(boundary)})"
            need = seeds_to_decide(r) if r.verdict == INCONCLUSIVE else None
            when = (f"{need[0]} ({need[1]})" if need else "more than 500") if r.verdict == INCONCLUSIVE else "-"
            rows.append(f"| {o.spec.name} | {_cell(describe_test(r.test, o.spec))} | {r.quantity} | {_ci(r.diff)} | "
                        f"{_fmt(sd)} | {effect} | **{r.verdict}** | {when} |")
    if not rows:
        return []
    return [_five_seeds(n_fixed or 5, ctx.multiplicity.tests), "",
            f"| figure | test | quantity | difference now [95% t-CI] | sd over seeds | smallest effect detectable "
            f"({POWER:.0%} power) | verdict | seeds that would decide it (verdict) |",
            "|---|---|---|---|---|---|---|---|", *rows, ""]


def _learning_rows(o: FigureOutcome) -> list[tuple]:
    """(figure, variant's label, learning verdict, seeds rising, seeds) per variant; not run where it has no runs."""
    if not o.runs:
        return [(o.spec.name, v.label, NOT_RUN, 0, 0) for v in o.spec.variants]
    return [(o.spec.name, c.label, c.result.verdict, c.rising, c.result.seeds) for c in o.learning]


def _outcomes(results: Path) -> tuple[list[FigureOutcome], list[FigureOutcome]]:
    paper = [s for s in FIGURES.values() if s.origin == "paper"] + [CONCLUSION]
    project = [s for s in FIGURES.values() if s.origin == "project"] + [EXTRA[n] for n in PROJECT_FIGURES]
    paper_out, project_out = [figure_outcome(results, s) for s in paper], [figure_outcome(results, s) for s in project]
    if not any(o.runs for o in paper_out + project_out):
        raise ConfigError(f"no runs found under {results}: it holds none of "
                          f"{', '.join(s.name for s in paper + project if s is not CONCLUSION)} with a metrics.csv; "
                          f"check the directory, or run `pursuit-marl reproduce` first (nothing was written)")
    return paper_out, project_out


def build(results: str | Path, out: str | Path, figures_dir: str | Path | None = None) -> tuple[str, str]:
    """The report's markdown and its verdicts.json text (``out`` is where the report will be written, for
    relative links). Raises ConfigError if ``results`` holds no run of any figure (a mistyped directory)."""
    results, out = Path(results), Path(out)
    figures_dir = Path(figures_dir) if figures_dir is not None else None
    paper, project = _outcomes(results)
    groups = shared_runs([(o.spec, o.runs) for o in paper + project if not any(v.source for v in o.spec.variants)])
    ctx = ReportContext(results, out, figures_dir, paper, project, groups, multiplicity(paper))
    summary = [row for o in paper for row in summary_rows(o)]
    learning = [row for o in paper if not any(v.source for v in o.spec.variants) for row in _learning_rows(o)]
    command = (f"pursuit-marl report {results.as_posix()} --out {out.as_posix()}"
               + (f" --figures-dir {figures_dir.as_posix()}" if figures_dir is not None else ""))
    head = ["# Reproduction report", "",
            f"Generated by `{command}` from the logged `eval.csv`, `metrics.csv` and `config.json` of every run under "
            f"`{results.as_posix()}` and the reference teams' `references.json` beside its prey (committed with it); "
            f"do not edit by hand, regenerate. `{VERDICTS_FILE}` beside this report records every test. The claims "
            f"are quoted from the paper (section 5 and the conclusion); everything else is computed. Sections marked "
            f"\"this project's question\" ask questions of this project, not claims of the paper.", ""]
    lines = head + findings_markdown(paper, ctx.multiplicity, groups, recipe_findings(results)) + _summary(ctx, summary, learning)
    lines += ["## The protocol", "", PROTOCOL_TEXT, "", *_rules(), *prey_markdown(results)]
    lines += deviations_markdown([(o.spec, o.runs) for o in paper if o.runs and not any(v.source for v in o.spec.variants)])
    for o in paper:
        lines += _figure_lines(ctx, o)
    for section in PROJECT_SECTIONS:
        lines += section(ctx)
    return "\n".join(lines + budgets_markdown()) + "\n", verdicts_json(paper, ctx.multiplicity)


def build_report(results: str | Path, out: str | Path, figures_dir: str | Path | None = None) -> str:
    """The whole report as markdown (see :func:`build`)."""
    return build(results, out, figures_dir)[0]


def _plotted_specs():
    return [s for s in FIGURES.values()] + [EXTRA[n] for n in PROJECT_FIGURES]


def figure_files(results: str | Path) -> list[str]:
    """The names of the PNGs ``report --figures-dir`` writes for a results tree (``<figure>-<plot>.png``), known
    from its runs alone: every file of a committed figures folder is one of these (tests/test_report_files.py)."""
    from ..judging.run_statistics import first_seeds, load_figure
    from ..running.manifest import fixed_seed_count
    from .plots import plot_names

    names = []
    for spec in _plotted_specs():
        runs = first_seeds(load_figure(results, spec.name), fixed_seed_count(results, spec.name))
        names += [f"{spec.name}-{stem}.png" for stem in plot_names(spec, runs)]
    return names


def _draw_plots(results: Path, figures_dir: Path | None) -> None:
    from .plots import plot_figure

    for spec in _plotted_specs():
        for path in plot_figure(results, spec):
            if figures_dir is not None and path.suffix == ".png":
                figures_dir.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(path, figures_dir / f"{spec.name}-{path.stem}.png")


def write_report(results: str | Path, out: str | Path, figures_dir: str | Path | None = None) -> Path:
    """Draw every figure's plots from its runs (copied to ``figures_dir`` if given), write the report and
    verdicts.json beside it, and the summary of every sweep in ``results`` into ``<out's folder>/sweeps/``;
    returns the report's path. A tree with sweep runs but no figure runs writes only the sweep summaries
    (returning the first) and leaves ``out`` as it was. A tree with no runs at all raises ConfigError and
    writes nothing."""
    out = Path(out)
    try:
        text, record = build(results, out, figures_dir)
        _draw_plots(Path(results), None if figures_dir is None else Path(figures_dir))
    except ConfigError:
        written = write_sweep_summaries(results, out.parent / "sweeps")
        if written:
            return written[0]
        raise
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    (out.parent / VERDICTS_FILE).write_text(record)
    write_sweep_summaries(results, out.parent / "sweeps")
    return out
