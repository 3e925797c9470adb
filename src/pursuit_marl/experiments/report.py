"""The reproduction report, computed from a results tree alone.

For every figure: the paper's claims (quoted, from specs.py), the statistic that
tests each, its value per variant with a 95% CI over seeds, the difference, and
a verdict computed from those numbers by ``verdict``. Regenerate it with
``pursuit-marl report results/ --out docs/reproduction.md``; do not edit it.
"""

from __future__ import annotations

import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..training.config import TrainConfig
from ..training.metrics import mean_ci95
from .data import RunData, cooperation_table, load_figure, load_manifest, statistic
from .specs import BUDGETS, FIGURES, STATISTICS, Claim, FigureSpec, Test

HOLDS, FAILS, INCONCLUSIVE = "holds", "does not hold", "inconclusive"

VERDICT_RULES = """\
Each statistic is computed per seed (one training run), then averaged over seeds with a
95% Student-t confidence interval. Comparisons are paired by seed: d = statistic(A) -
statistic(B) for each seed present in both variants. The margin m is 10% of the larger
|mean| of the two statistics (for "near zero", 10% of the |mean| of the reference
statistic, or a fixed margin where stated).

- **greater** (A > B; "less" is the same with the sign of d flipped): *holds* if the CI of
  d lies above 0; *does not hold* if it lies below 0, or if it lies inside [-m, m] (the
  claimed difference is absent); *inconclusive* otherwise.
- **similar** (A = B): *holds* if the CI of d lies inside [-m, m]; *does not hold* if the
  CI excludes 0 and |mean d| > m; *inconclusive* otherwise.
- **near zero** (A = 0): as "similar", with d = statistic(A).
- With fewer than 2 seeds, or an undefined statistic, the verdict is *inconclusive*."""


@dataclass
class TestResult:
    test: Test
    verdict: str
    reason: str
    a: tuple[float, float, float]  # mean, ci low, ci high of stat_a over seeds of variant a
    b: tuple[float, float, float] | None
    diff: tuple[float, float, float]
    margin: float
    seeds: int
    per_seed: tuple[float, ...] = ()  # the values the verdict is computed from (differences, or stat_a for near_zero)


def verdict(kind: str, d: list[float] | np.ndarray, margin: float) -> tuple[str, str]:
    """The verdict of one test from its per-seed values ``d`` and its margin (see VERDICT_RULES)."""
    x = np.asarray([v for v in d if v is not None and math.isfinite(v)], dtype=np.float64)
    if len(x) < 2:
        return INCONCLUSIVE, f"only {len(x)} seed(s) with a defined value"
    if kind == "less":
        x = -x
        kind = "greater"
    m, lo, hi = mean_ci95(x)
    margin = abs(margin)
    if kind == "greater":
        if lo > 0:
            return HOLDS, "the CI of the difference lies above 0"
        if hi < 0:
            return FAILS, "the CI of the difference lies on the other side of 0"
        if -margin <= lo and hi <= margin:
            return FAILS, f"the CI of the difference lies within +-{margin:.3g}: no difference"
        return INCONCLUSIVE, "the CI of the difference includes 0"
    if kind in ("similar", "near_zero"):
        if -margin <= lo and hi <= margin:
            return HOLDS, f"the CI lies within the margin +-{margin:.3g}"
        if (lo > 0 or hi < 0) and abs(m) > margin:
            return FAILS, f"the CI excludes 0 and |mean| {abs(m):.3g} exceeds the margin {margin:.3g}"
        return INCONCLUSIVE, f"the CI is not within the margin +-{margin:.3g}"
    raise ValueError(f"unknown test kind {kind!r}")


def _stat_by_seed(runs: dict[int, RunData], name: str) -> dict[int, float]:
    return {s: statistic(r, name) for s, r in runs.items()}


def evaluate_test(test: Test, runs: dict[str, dict[int, RunData]]) -> TestResult:
    """Compute one test's statistics and verdict from the runs of its figure."""
    nan3 = (float("nan"),) * 3
    if test.a not in runs or test.var_b not in runs:
        missing = [v for v in (test.a, test.var_b) if v not in runs]
        return TestResult(test, INCONCLUSIVE, f"no runs of {', '.join(missing)}", nan3, None, nan3, float("nan"), 0)
    sa = _stat_by_seed(runs[test.a], test.stat_a)
    sb = _stat_by_seed(runs[test.var_b], test.st_b)
    ma = mean_ci95(_finite(sa.values()))
    mb = mean_ci95(_finite(sb.values()))
    if test.kind == "near_zero":
        d = [sa[s] for s in sorted(sa)]
        ref = abs(mb[0]) if test.margin_abs is None else float("nan")
        margin = test.margin_abs if test.margin_abs is not None else test.margin_rel * ref
        b = mb if test.margin_abs is None else None
    else:
        common = sorted(set(sa) & set(sb))
        d = [sa[s] - sb[s] for s in common]
        margin = test.margin_rel * max(abs(ma[0]), abs(mb[0]))
        b = mb
    if not math.isfinite(margin):
        margin = 0.0
    v, reason = verdict(test.kind, d, margin)
    return TestResult(test, v, reason, ma, b, mean_ci95(_finite(d)), margin, len(_finite(d)), tuple(d))


def _finite(values) -> list[float]:
    return [v for v in values if v is not None and math.isfinite(v)]


def evaluate_figure(spec: FigureSpec, runs) -> list[tuple[Claim, list[TestResult]]]:
    return [(claim, [evaluate_test(t, runs) for t in claim.tests]) for claim in spec.claims]


def learning_checks(spec: FigureSpec, runs) -> list[tuple[str, TestResult, int]]:
    """Did each variant learn under this budget? Its final return against its initial one
    (the rules of VERDICT_RULES; for a reward that is negative while untrained, "above" still
    means learning), and in how many seeds the final return is above the initial one. Not a
    claim of the paper: a check that the budget was large enough."""
    out = []
    for v in spec.variants:
        if v.name in runs:
            r = evaluate_test(Test("greater", v.name, "final", stat_b="initial"), runs)
            out.append((v.label, r, sum(x > 0 for x in _finite(r.per_seed))))
    return out


# ---------------------------------------------------------------------------- markdown


def _fmt(x: float) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x:.3g}" if abs(x) < 1000 else f"{x:.0f}"


def _ci(t: tuple[float, float, float] | None) -> str:
    if t is None:
        return "-"
    return f"{_fmt(t[0])} [{_fmt(t[1])}, {_fmt(t[2])}]"


_KIND_WORDS = {"greater": ">", "less": "<", "similar": "≈", "near_zero": "≈ 0"}


def _describe_test(t: Test, spec: FigureSpec) -> str:
    la = f"{spec.variant(t.a).label}: {t.stat_a}"
    if t.kind == "near_zero":
        ref = (f"margin {t.margin_abs:g}" if t.margin_abs is not None
               else f"margin {t.margin_rel:.0%} of abs({spec.variant(t.var_b).label}: {t.st_b})")
        return f"{la} ≈ 0 ({ref})"
    lb = f"{spec.variant(t.var_b).label}: {t.st_b}"
    return f"{la} {_KIND_WORDS[t.kind]} {lb}"


def _settings_table(runs: dict[str, dict[int, RunData]], spec: FigureSpec) -> list[str]:
    """The settings the runs actually used (from their config.json): shared ones, then per variant."""
    configs = {(v, s): r.config for v, seeds in runs.items() for s, r in seeds.items() if r.config}
    if not configs:
        return ["(no config.json found)"]
    default = TrainConfig().to_dict()
    keys = sorted(set().union(*(c.keys() for c in configs.values())) - {"seed"})
    shared, varying = {}, []
    for k in keys:
        vals = {repr(c.get(k)) for c in configs.values()}
        if len(vals) == 1:
            v = next(iter(configs.values())).get(k)
            if k in ("preset", "episodes", "num_envs", "updates_per_episode", "batch_size", "replay_capacity",
                     "env") or v != default.get(k):
                shared[k] = v
        else:
            varying.append(k)
    lines = ["Settings shared by every run (from the runs' config.json; the rest are TrainConfig defaults):", "",
             ", ".join(f"`{k}={_short(v)}`" for k, v in shared.items()), ""]
    if varying:
        lines += ["| variant | " + " | ".join(f"`{k}`" for k in varying) + " |",
                  "|---" * (len(varying) + 1) + "|"]
        for v in spec.variants:
            if v.name in runs:
                c = next(iter(runs[v.name].values())).config
                lines.append(f"| {_cell(v.label)} | " + " | ".join(_cell(f"`{_short(c.get(k))}`") for k in varying)
                             + " |")
        lines.append("")
    return lines


def _cell(text: str) -> str:
    """Text safe inside a markdown table cell."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _short(v) -> str:
    s = str(v)
    return s if len(s) <= 80 else s[:77] + "..."


def _rel(path: Path, out: Path) -> str:
    return Path(os.path.relpath(path.resolve(), out.resolve().parent)).as_posix()


def figure_section(results: Path, spec: FigureSpec, out: Path, figures_dir: Path | None = None
                   ) -> tuple[list[str], list[tuple[str, str, str, str]], list[tuple[str, str, str, int, int]]]:
    """The markdown of one figure, its (figure, claim, test, verdict) rows for the summary and
    its (figure, variant, learning verdict, seeds rising, seeds) rows.

    With ``figures_dir`` the PNGs are copied there (as ``<figure>-<plot>.png``) and linked from
    there, so that the report can be committed with its images while results/ is not.
    """
    runs = load_figure(results, spec.name)
    manifest = load_manifest(results, spec.name)
    lines = [f"## {spec.paper_figures}: {spec.title} (`{spec.name}`)", ""]
    if not runs:
        lines += [f"No runs found under `{_rel(results / spec.name, out)}`: "
                  f"run `pursuit-marl reproduce {spec.name}`.", ""]
        return (lines, [(spec.name, c.quote, _describe_test(t, spec), "not run") for c in spec.claims for t in c.tests],
                [(spec.name, v.label, "not run", 0, 0) for v in spec.variants])

    budget = manifest.get("budget", "unknown")
    n_runs = sum(len(s) for s in runs.values())
    unfinished = [f"{r.variant}/seed{r.seed} ({r.episodes}/{r.planned_episodes} episodes)"
                  for seeds in runs.values() for r in seeds.values() if not r.finished]
    episodes = sorted({r.episodes for seeds in runs.values() for r in seeds.values()})
    labels = {v.name: v.label for v in spec.variants}
    order = [v.name for v in spec.variants] + sorted(set(runs) - set(labels))
    per_variant = ", ".join(f"{labels.get(v, v)}: {len(runs[v])} seeds" for v in order if v in runs)
    lines += [f"World `{spec.preset}`; budget **{budget}**; {n_runs} runs ({per_variant}); "
              f"episodes per run: {', '.join(map(str, episodes))} "
              f"(paper scale: {spec.paper_episodes}; {spec.episodes_note}).", ""]
    if unfinished:
        lines += [f"Unfinished runs (included as far as they got): {', '.join(unfinished)}.", ""]
    lines += _settings_table(runs, spec)

    fig_dir = results / spec.name
    for name, caption in (("team_return", "Team return per episode"),
                          ("contribution_shares", "Contribution shares"),
                          ("cooperative_capability", "Cooperative capability by stage")):
        png = fig_dir / f"{name}.png"
        if png.exists():
            if figures_dir is not None:
                figures_dir.mkdir(parents=True, exist_ok=True)
                png = Path(shutil.copyfile(png, figures_dir / f"{spec.name}-{name}.png"))
            lines += [f"![{spec.name}: {caption}]({_rel(png, out)})", ""]

    if spec.stages:
        for v in spec.variants:
            if v.name in runs:
                lines += _cooperation_markdown(cooperation_table(runs[v.name], spec.stages), v.label)

    checks = learning_checks(spec, runs)
    lines += ["Did this budget show learning? Each variant's final return against its initial one "
              "(not a claim of the paper; the same verdict rules):", "",
              "| variant | initial | final | difference [95% CI] | seeds rising | learned |", "|---|---|---|---|---|---|"]
    for label, r, rising in checks:
        lines.append(f"| {_cell(label)} | {_ci(r.b)} | {_ci(r.a)} | {_ci(r.diff)} | {rising} of {r.seeds} | "
                     f"**{'yes' if r.verdict == HOLDS else 'no' if r.verdict == FAILS else 'not shown'}** ({r.reason}) |")
    lines.append("")
    learning = [(spec.name, label, r.verdict, rising, r.seeds) for label, r, rising in checks]

    lines += ["| claim (paper, quoted) | test | statistic | A: mean [95% CI] | B: mean [95% CI] | "
              "difference [95% CI] | margin | seeds | verdict |",
              "|---|---|---|---|---|---|---|---|---|"]
    summary = []
    for claim, results_ in evaluate_figure(spec, runs):
        for i, r in enumerate(results_):
            t = r.test
            stat = STATISTICS[t.stat_a] if t.st_b == t.stat_a else f"{t.stat_a} vs {t.st_b}"
            quote = (f"“{claim.quote}”" + (f" (read as: {claim.reading})" if claim.reading else "")) if i == 0 else "″"
            cells = [quote, _describe_test(t, spec), stat, _ci(r.a), _ci(r.b), _ci(r.diff), _fmt(r.margin),
                     str(r.seeds), f"**{r.verdict}** ({r.reason})"]
            lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
            summary.append((spec.name, claim.quote, _describe_test(t, spec), r.verdict))
    lines.append("")
    return lines, summary, learning


def _cooperation_markdown(table: dict, label: str) -> list[str]:
    N = table["num_predators"]
    lines = [f"Contribution shares and cooperative capability P ({label}; P per step, mean [95% CI] over "
             f"{table['rows'][0]['n_seeds']} seeds):", "",
             "| period | " + " | ".join(f"predator {i + 1} share" for i in range(N)) + " | P |",
             "|---" * (N + 2) + "|"]
    for r in table["rows"]:
        lines.append(f"| {r['label']} | " + " | ".join(_ci(s) for s in r["shares"]) + f" | {_ci(r['P'])} |")
    return lines + [""]


def build_report(results: str | Path, out: str | Path, figures_dir: str | Path | None = None) -> str:
    """The whole report as markdown (``out`` is where it will be written, for relative links)."""
    results, out = Path(results), Path(out)
    figures_dir = Path(figures_dir) if figures_dir is not None else None
    sections, summary, learning = [], [], []
    for spec in FIGURES.values():
        lines, rows, learned = figure_section(results, spec, out, figures_dir)
        sections += lines
        summary += rows
        learning += learned
    shown = sum(v == HOLDS for _, _, v, _, _ in learning)
    rising_all = sum(n > 0 and r == n for _, _, _, r, n in learning)
    head = [
        "# Reproduction report",
        "",
        f"Generated by `pursuit-marl report {results.as_posix()} --out {out.as_posix()}` from the logged "
        f"`metrics.csv` and `config.json` of every run under `{results.as_posix()}`; do not edit by hand, "
        f"regenerate. The claims are quoted from the paper (section 5); everything else is computed.",
        "",
        "## How the claims are tested",
        "",
        "Statistics (all of the team return, i.e. the sum of the predators' returns per episode, averaged "
        "over the run's parallel worlds):",
        "",
        *[f"- `{k}`: {v}" for k, v in STATISTICS.items()],
        "",
        VERDICT_RULES,
        "",
        "## Summary",
        "",
        "| figure | claim | test | verdict |",
        "|---|---|---|---|",
        *[f"| {f} | {_cell(_short(q))} | {_cell(t)} | **{v}** |" for f, q, t, v in summary],
        "",
        f"Learning shown (final return above initial, CI of the difference above 0) by {shown} of "
        f"{len(learning)} variants; final above initial in every seed in {rising_all} of them: "
        + ", ".join(f"{f} {_cell(label)}: {'yes' if v == HOLDS else v if v == 'not run' else 'no' if v == FAILS else 'not shown'}"
                    f"{f' ({r} of {n} seeds rising)' if n else ''}" for f, label, v, r, n in learning) + ".",
        "",
        _figures_that_learned(learning),
        "",
    ]
    budgets = ["## Budgets", "",
               "Each budget's settings (TrainConfig fields written into every run's config.json):", ""]
    for b in BUDGETS.values():
        budgets += [f"- **{b.name}**: {b.description}. "
                    + ", ".join(f"`{k}={_short(v)}`" for k, v in b.settings().items()), ""]
    return "\n".join(head + sections + budgets) + "\n"


def _figures_that_learned(learning: list) -> str:
    """One line: the figures where at least one variant / every variant showed learning."""
    figures = list(dict.fromkeys(f for f, *_ in learning))
    some = [f for f in figures if any(v == HOLDS for g, _, v, _, _ in learning if g == f)]
    every = [f for f in figures if all(v == HOLDS for g, _, v, _, _ in learning if g == f)]
    return (f"Figures where some variant showed learning: {len(some)} of {len(figures)} ({', '.join(some) or 'none'}); "
            f"where every variant did: {len(every)} of {len(figures)} ({', '.join(every) or 'none'}).")


def write_report(results: str | Path, out: str | Path, figures_dir: str | Path | None = None) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(build_report(results, out, figures_dir))
    return out
