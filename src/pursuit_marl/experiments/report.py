"""The reproduction report, computed from a results tree alone.

For every figure: the paper's claims (quoted, from specs.py), the statistic that
tests each, its value per variant with a 95% CI over seeds, the difference, and
a verdict computed from those numbers (verdicts.py); a robustness line where a
figure repeats its variants under another protocol; the deviations of the runs'
settings from the paper's (deviations.py); and, marked as such, this project's own
questions (the schedule check). Regenerate it with
``pursuit-marl report results/ --out docs/reproduction.md``; do not edit it.
A results tree that holds no runs at all is an error: nothing is written.
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

from ..errors import ConfigError
from ..training.config import TrainConfig, default_settings
from ..training.metrics import mean_ci95
from ..training.prey import read_check
from .claims import STATISTICS, Test, statistics_legend
from ..learners.registry import field_defaults
from .data import RunData, cooperation_table, load_figure, load_manifest, statistic
from .plots import compares_methods, plot_names
from .deviations import deviations
from .prey import PREY_FIGURE
from .specs import BUDGETS, EXTRA, FIGURE_NAMES, FIGURES, FigureSpec
from .sweeps import write_sweep_summaries
from .text import cell as _cell
from .text import ci as _ci
from .text import fmt as _fmt
from .text import short as _short
from .verdicts import (FAILS, HOLDS, INCONCLUSIVE, NOT_RUN, VERDICT_RULES, LearningCheck, TestResult,  # noqa: F401
                       answer_question, evaluate_figure, evaluate_robustness, evaluate_test, learning_checks,
                       seeds_to_decide, verdict)

PROJECT_FIGURES = ("schedule",)  # the project's questions reported beside the paper's figures (plus FIGURES of origin 'project')

PROTOCOL_TEXT = """\
- **One trained prey per world and seed, the same for every variant** (the paper trains its prey
  "with the same distributed duelling-DQN algorithm ... for a period of time"): the prey of each
  world and seed are trained once, against the scripted greedy predators, with settings of their
  own that no predator algorithm shares, then frozen (greedy). Run seed s of every variant of
  every figure on that world plays prey seed s, so paired comparisons meet the same opponent. The
  table below shows that they are worth hunting.
- **Verdicts on greedy evaluations, not training returns**: every run's predators play epsilon 0
  on the same fixed games against its shared prey before training and at ten evenly spaced
  points of it (`eval.csv`); every statistic is read from these evaluations. The training
  returns (at the run's decaying epsilon) are drawn as secondary plots only. Variants trained
  against scripted fleeing prey (a robustness line of Figs. 4 and 5) are evaluated the same way.
- **Data-fair centralised learner**: in centralised mode `batch_size` and `replay_capacity` are
  per agent, so the shared learner samples N x batch_size transitions per update and keeps N x
  replay_capacity, as the N distributed learners do together.
- **Each algorithm with its own settings**: baselines run with the settings their users would
  choose at the budget (`Budget.algo_overrides`); at the quick budget those of Fig. 11 come from a
  tuning sweep of the same size for every algorithm (docs/sweeps/fig11.md).
- **Claims tested as stated**: "far", "much", "clearly", "excellent" claims must clear the strong
  margin, not merely 0 (rules below)."""


# ---------------------------------------------------------------------------- markdown helpers


_KIND_WORDS = {"greater": ">", "less": "<", "similar": "≈", "near_zero": "≈ 0"}


def _describe_test(t: Test, spec: FigureSpec) -> str:
    la = f"{spec.variant(t.a).label}: {t.stat_a}"
    if t.kind == "near_zero":
        ref = (f"margin {t.margin_abs:g}" if t.margin_abs is not None
               else f"margin {t.margin_fraction:.0%} of abs({spec.variant(t.var_b).label}: {t.st_b})")
        return f"{la} ≈ 0 ({ref})"
    lb = f"{spec.variant(t.var_b).label}: {t.st_b}"
    strong = f" by {t.margin_fraction:.0%} (strong)" if t.strong else ""
    return f"{la} {_KIND_WORDS[t.kind]} {lb}{strong}"


def _rel(path: Path, out: Path) -> str:
    return Path(os.path.relpath(path.resolve(), out.resolve().parent)).as_posix()


def _learned_word(verdict_: str) -> str:
    return "yes" if verdict_ == HOLDS else "no" if verdict_ == FAILS else "not shown"


def _settings_table(runs: dict[str, dict[int, RunData]], spec: FigureSpec) -> list[str]:
    """The settings the runs actually used (from their config.json): shared ones, then per variant."""
    configs = {(v, s): r.config for v, seeds in runs.items() for s, r in seeds.items() if r.config}
    if not configs:
        return ["(no config.json found)"]
    default = default_settings()  # config.json of earlier versions holds earlier names of some fields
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


# ---------------------------------------------------------------------------- sections


def _heading(spec: FigureSpec) -> str:
    mark = " — this project's question, not the paper's" if spec.origin == "project" else ""
    return f"## {spec.paper_figures}: {spec.title} (`{spec.name}`){mark}"


def _run_lines(results: Path, spec: FigureSpec, runs, out: Path, figures_dir: Path | None) -> list[str]:
    """What was run (world, budget, seeds, episodes, settings), the notes and the plots."""
    budget = load_manifest(results, spec.name).get("budget", "unknown")
    n_runs = sum(len(s) for s in runs.values())
    unfinished = [f"{r.variant}/seed{r.seed} ({r.episodes}/{r.planned_episodes} episodes)"
                  for seeds in runs.values() for r in seeds.values() if not r.finished]
    episodes = sorted({r.episodes for seeds in runs.values() for r in seeds.values()})
    games = sorted({r.episodes * r.worlds_per_episode for seeds in runs.values() for r in seeds.values()})
    labels = {v.name: v.label for v in spec.variants}
    order = [v.name for v in spec.variants] + sorted(set(runs) - set(labels))
    per_variant = ", ".join(f"{labels.get(v, v)}: {len(runs[v])} seeds" for v in order if v in runs)
    scale = (f" (paper scale: {spec.paper_episodes} games; {spec.episodes_note})" if spec.origin == "paper"
             else f" ({spec.episodes_note})" if spec.episodes_note else "")
    lines = [f"World `{spec.preset}`; budget **{budget}**; {n_runs} runs ({per_variant}); "
             f"episodes per run: {', '.join(map(str, episodes))}, games per run: {', '.join(map(str, games))}"
             f"{scale}.", ""]
    if unfinished:
        lines += [f"Unfinished runs (included as far as they got): {', '.join(unfinished)}.", ""]
    if spec.x_axis == "cpu_minutes":  # a CPU budget is a cap: say how much each variant's runs used
        lines += [_cpu_used(runs, order, labels), "", _machines_line(runs, labels), ""]
    lines += [_eval_cost(runs), ""]
    lines += [f"Note: {n}" for n in spec.notes] + ([""] if spec.notes else [])
    lines += _settings_table(runs, spec)
    for name, caption in (("team_return", "Team return of the greedy evaluations against the shared prey"),
                          ("team_return_cpu", "The same evaluations against each run's training CPU minutes"),
                          ("training_return", "Training return (secondary: at the run's epsilon)"),
                          ("contribution_shares", "Contribution shares"),
                          ("cooperative_capability", "Cooperative capability by stage")):
        if name in plot_names(spec, runs):  # the plots write_report draws from the same runs
            png = (figures_dir / f"{spec.name}-{name}.png") if figures_dir is not None else \
                results / spec.name / f"{name}.png"
            lines += [f"![{spec.name}: {caption}]({_rel(png, out)})", ""]
    if "contribution_shares" in plot_names(spec, runs):  # the stages' table, from the evaluations
        for v in spec.main_variants:
            if v.name in runs:
                lines += _cooperation_markdown(cooperation_table(runs[v.name], spec.stages), v.label)
    return lines


def _eval_cost(runs) -> str:
    """What the evaluations cost: their share of each run's CPU time (summary.json), and how many there were."""
    shares = [r.summary["eval_cpu_time"] / (r.summary["eval_cpu_time"] + r.summary["cpu_time"])
              for seeds in runs.values() for r in seeds.values()
              if r.summary.get("eval_cpu_time") is not None and r.summary.get("cpu_time")]
    counts = sorted({r.num_evaluations for seeds in runs.values() for r in seeds.values()})
    games = sorted({int(r.config.get("eval_games", 0)) for seeds in runs.values() for r in seeds.values()})
    text = (f"Evaluations per run: {', '.join(map(str, counts))}, each of {', '.join(map(str, games))} fixed games "
            f"per opponent")
    if shares:
        text += f"; their share of a run's CPU time: {100 * min(shares):.0f}-{100 * max(shares):.0f}%"
    return text + "."


def _cpu_used(runs, order: list[str], labels: dict[str, str]) -> str:
    """The CPU minutes each variant's runs used (their last logged cpu_time), lowest to highest."""
    parts = []
    for v in order:
        clocks = [r.cpu_minutes for r in runs.get(v, {}).values()]
        used = [c[-1] for c in clocks if c is not None and len(c)]
        if used:
            parts.append(f"{labels.get(v, v)}: {min(used):.1f}-{max(used):.1f}")
    return ("CPU minutes each run used (a run stops at its CPU budget or at its planned episodes, whichever "
            "comes first): " + "; ".join(parts) + ".")


def _machine_name(machine: dict | None) -> str:
    """A run's machine (summary.json's ``machine``, written by ``devices.describe_machine``) in words."""
    if not machine:
        return "not recorded"
    text = f"{machine.get('cpu', '?')}, {machine.get('threads', '?')} thread(s), torch {machine.get('torch', '?')}"
    if machine.get("device", "cpu") != "cpu":
        text += f", {machine.get('gpu', machine['device'])}"
    if "bfloat16" in machine:
        text += f", bfloat16 {'emulated (no bfloat16 units)' if machine['bfloat16'] == 'emulated' else 'by autocast'}"
    return text


def _machines_line(runs, labels: dict[str, str]) -> str:
    """Which machine the runs trained on: CPU minutes compare only between runs of one machine, so a
    table of costs over several says which variant ran where."""
    where: dict[str, list[str]] = {}
    for v, seeds in runs.items():
        for r in seeds.values():
            summary = r.summary or {}
            names = [_machine_name(m) for m in summary.get("machines") or [summary.get("machine")]]
            name = " then ".join(dict.fromkeys(names))
            if labels.get(v, v) not in where.setdefault(name, []):
                where[name].append(labels.get(v, v))
    if set(where) == {"not recorded"}:
        return "The runs do not record the machine they trained on (they were written before summary.json had a `machine`)."
    if len(where) == 1:
        return f"Every run trained on one machine ({next(iter(where))}), so their CPU minutes compare."
    return ("**The runs trained on different machines, so CPU minutes compare only within one:** "
            + "; ".join(f"{name}: {', '.join(vs)}" for name, vs in where.items()) + ".")


def _reward_learned(config: dict) -> str:
    """What a run's predators learn from (its config.json's ``team_reward``, else its algorithm's default)."""
    algo = config.get("algo", TrainConfig.algo)
    team = config.get("team_reward", field_defaults("team_reward").get(algo, False))
    return "team (the sum of the predators' rewards)" if team else "own (each predator's reward)"


def _cost_markdown(spec: FigureSpec, runs) -> list[str]:
    """For a comparison of methods: each method's reward, CPU minutes per run and final evaluation."""
    lines = ["What each method learns from, what a run cost (CPU minutes per run from summary.json: training, "
             "then the evaluations; in a run group each run's share) and its final greedy evaluation against the "
             "shared prey (the curve against CPU minutes is plotted below):", "",
             "| variant | reward it learns from | training CPU minutes [95% CI] | evaluation CPU minutes | "
             "final return [95% CI] | final return per training CPU minute |", "|---|---|---|---|---|---|"]
    for v in spec.variants:
        if v.name not in runs:
            continue
        seeds = runs[v.name].values()
        rewards = sorted({_reward_learned(r.config) for r in seeds})
        train = mean_ci95([r.summary["cpu_time"] / 60 for r in seeds if r.summary.get("cpu_time") is not None])
        ev = mean_ci95([r.summary["eval_cpu_time"] / 60 for r in seeds if r.summary.get("eval_cpu_time") is not None])
        final = mean_ci95([statistic(r, "final") for r in seeds])
        per_minute = final[0] / train[0] if train[0] and math.isfinite(train[0]) else math.nan
        lines.append(f"| {_cell(v.label)} | {'; '.join(rewards)} | {_ci(train)} | {_ci(ev)} | {_ci(final)} | "
                     f"{_fmt(per_minute)} |")
    return lines + ["", _machines_line(runs, {v.name: v.label for v in spec.variants}), ""]


def _learning_markdown(checks: list[LearningCheck]) -> list[str]:
    lines = ["Did this budget show learning? Each variant's final team return against its initial one, both "
             "greedy evaluations against the shared prey (not a claim of the paper; the same verdict rules), and "
             "its captures per game:", "",
             "| variant | initial return | final return | difference [95% CI] | seeds rising | learned | "
             "captures per game: initial | final |", "|---|---|---|---|---|---|---|---|"]
    for c in checks:
        r = c.result
        lines.append(f"| {_cell(c.label)} | {_ci(r.b)} | {_ci(r.a)} | {_ci(r.diff)} | {c.rising} of {r.seeds} | "
                     f"**{_learned_word(r.verdict)}** ({r.reason}) | {_ci(c.captures_initial)} | "
                     f"{_ci(c.captures_final)} |")
    return lines + [""]


def _claims_markdown(spec: FigureSpec, evaluated) -> list[str]:
    lines = ["| claim (paper, quoted) | test | statistic | A: mean [95% CI] | B: mean [95% CI] | "
             "difference [95% CI] | margin | seeds | verdict |",
             "|---|---|---|---|---|---|---|---|---|"]
    for claim, results_ in evaluated:
        for i, r in enumerate(results_):
            t = r.test
            stat = (STATISTICS[t.stat_a] if t.st_b == t.stat_a else f"{t.stat_a} (scale: {t.st_b})"
                    if t.kind == "near_zero" else f"{t.stat_a} vs {t.st_b}")
            quote = (f"“{claim.quote}”" + (f" (read as: {claim.reading})" if claim.reading else "")) if i == 0 else "″"
            cells = [quote, _describe_test(t, spec), stat, _ci(r.a), _ci(r.b), _ci(r.diff), _fmt(r.margin),
                     str(r.seeds), f"**{r.verdict}** ({r.reason})"]
            lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return lines + [""]


def _robustness_markdown(spec: FigureSpec, runs) -> list[str]:
    evaluated = evaluate_robustness(spec, runs)
    if not evaluated or not any(r.seeds for _, rs in evaluated for r in rs):
        return []
    lines = ["Robustness: the same tests with every variant replaced by its twin against scripted fleeing prey "
             "(not counted in the summary):", "",
             "| claim | test | difference [95% CI] | seeds | verdict |", "|---|---|---|---|---|"]
    for claim, rs in evaluated:
        for r in rs:
            lines.append(f"| {_cell(_short(claim.quote))} | {_cell(_describe_test(r.test, spec))} | {_ci(r.diff)} | "
                         f"{r.seeds} | **{r.verdict}** ({r.reason}) |")
    return lines + [""]


def _question_markdown(spec: FigureSpec, runs) -> list[str]:
    lines = []
    for q in spec.questions:
        rows = answer_question(q, spec, runs)
        lines += [f"**Question: {q.text}** (this project's, not the paper's)", ""]
        if q.kind == "learns":
            learned = [r.label for r in rows if r.result.verdict == HOLDS]
            lines += [f"Answer: learning shown by {len(learned)} of {len(rows)} ({', '.join(learned) or 'none'}).", "",
                      "| variant | final - initial return [95% CI] | learned |", "|---|---|---|"]
            lines += [f"| {_cell(r.label)} | {_ci(r.value)} | **{_learned_word(r.result.verdict)}** "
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


def figure_section(results: Path, spec: FigureSpec, out: Path, figures_dir: Path | None = None
                   ) -> tuple[list[str], list[tuple[str, str, str, str]], list[tuple[str, str, str, int, int]]]:
    """The markdown of one figure, its (figure, claim, test, verdict, TestResult or None) rows for the summary and
    its (figure, variant, learning verdict, seeds rising, seeds) rows.

    With ``figures_dir`` the PNGs are copied there (as ``<figure>-<plot>.png``) and linked from
    there, so that the report can be committed with its images while results/ is not.
    """
    runs = load_figure(results, spec.name)
    lines = [_heading(spec), ""]
    if not runs:
        lines += [f"No runs found under `{_rel(results / spec.name, out)}`: "
                  f"run `pursuit-marl reproduce {spec.name}`.", ""]
        return (lines, [(spec.name, c.quote, _describe_test(t, spec), NOT_RUN, None) for c in spec.claims for t in c.tests],
                [(spec.name, v.label, NOT_RUN, 0, 0) for v in spec.variants])
    lines += _run_lines(results, spec, runs, out, figures_dir)
    if compares_methods(spec):
        lines += _cost_markdown(spec, runs)
    checks = learning_checks(spec, runs)
    lines += _learning_markdown(checks)
    learning = [(spec.name, c.label, c.result.verdict, c.rising, c.result.seeds) for c in checks]
    evaluated = evaluate_figure(spec, runs)
    if evaluated:
        lines += _claims_markdown(spec, evaluated)
    lines += _robustness_markdown(spec, runs)
    lines += _question_markdown(spec, runs)
    summary = [(spec.name, claim.quote, _describe_test(r.test, spec), r.verdict, r) for claim, rs in evaluated for r in rs]
    return lines, summary, learning


def _cooperation_markdown(table: dict, label: str) -> list[str]:
    N = table["num_predators"]
    lines = [f"Contribution shares, cooperative capability P (per game) and the shares' coefficient of variation "
             f"({label}; mean [95% CI] over {table['rows'][0]['n_seeds']} seeds):", "",
             "| period | " + " | ".join(f"predator {i + 1} share" for i in range(N)) + " | P | CV |",
             "|---" * (N + 3) + "|"]
    for r in table["rows"]:
        lines.append(f"| {r['label']} | " + " | ".join(_ci(s) for s in r["shares"])
                     + f" | {_ci(r['P'])} | {_ci(r['CV'])} |")
    return lines + [""]


def _deviations_markdown(figures: list[tuple[FigureSpec, dict]]) -> list[str]:
    found, same = deviations(figures)
    lines = ["## Deviations from the paper", "",
             "Computed from the runs' config.json against the paper's values (Table 2, Algorithm 1, the figures' "
             "game counts, learned prey, convolutional layers); each difference with its size and the runs it "
             "applies to.", "",
             "| setting | paper (source) | these runs | size | runs |", "|---|---|---|---|---|"]
    for d in found:
        for i, (value, size, where) in enumerate(d.groups):
            head = (f"{_cell(d.setting.name)} | {_cell(d.paper)} ({_cell(d.setting.source)})" if i == 0 else "″ | ″")
            lines.append(f"| {head} | {_cell(value)} | {_cell(size)} | {_cell(_where(where))} |")
    lines.append("")
    if same:
        lines += [f"As the paper in every run: {', '.join(same)}.", ""]
    return lines


def _where(names: list[str]) -> str:
    figures = sorted({n.split("/")[0] for n in names}, key=lambda f: FIGURE_NAMES.index(f) if f in FIGURE_NAMES else 99)
    if len(names) > 6:
        return f"{len(names)} variants of {', '.join(figures)}"
    return ", ".join(names)


def _seed_ranges(seeds: list[int]) -> str:
    """Sorted seeds, three or more consecutive ones as a range: [0, 1, 2, 3, 7, 1000, 1001] -> "0-3, 7, 1000, 1001"."""
    runs: list[list[int]] = []
    for s in sorted(seeds):
        if runs and s == runs[-1][-1] + 1:
            runs[-1].append(s)
        else:
            runs.append([s])
    return ", ".join(f"{r[0]}-{r[-1]}" if len(r) >= 3 else ", ".join(map(str, r)) for r in runs)


def _prey_markdown(results: Path) -> list[str]:
    """The shared prey, validated: greedy and random predators against fleeing, random and trained prey."""
    root = results / PREY_FIGURE
    lines = ["## The shared prey", ""]
    presets = sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    checks = {p.name: sorted((c for c in (read_check(d) for d in p.glob("seed*")) if c), key=lambda c: c["prey_seed"])
              for p in presets}
    if not any(checks.values()):
        return lines + [f"No checked prey under `{root.as_posix()}`.", ""]
    lines += ["Each world's prey, checked on fixed games (the same for every pairing): scripted greedy and random "
              "predators against scripted fleeing prey, scripted random prey and the trained prey (mean over the "
              "prey seeds of each seed's mean per game, 95% CI over the seeds; scripted prey: 95% CI over the "
              "games). The prey are worth hunting where greedy predators score no more per game against them "
              "than against random prey.", ""]
    for preset, seeds in checks.items():
        if not seeds:
            continue
        for w, first in enumerate(seeds[0]["worlds"]):
            world = first["world"]
            worth = sum(s["worlds"][w]["worth_hunting"] for s in seeds)
            lines += [f"`{preset}` ({world['num_obstacles']} obstacles, {world['reward_mode']} reward, "
                      f"{first['games']} games; prey seeds {_seed_ranges([s['prey_seed'] for s in seeds])}): "
                      f"worth hunting for **{worth} of {len(seeds)}** prey seeds.", "",
                      "| predators | prey | team return / game | hits / game | captures / game |",
                      "|---|---|---|---|---|"]
            for hunters in ("greedy", "random"):
                for prey in ("flee", "random", "trained"):
                    key = f"{hunters}_vs_{prey}"
                    if prey == "trained":
                        cells = [_ci(mean_ci95([s["worlds"][w]["table"][key][m] for s in seeds]))
                                 for m in ("team_return_mean", "hits_per_game", "captures_per_game")]
                    else:
                        e = first["table"][key]
                        cells = [_ci((e["team_return_mean"], *e["team_return_ci95"])),
                                 _ci((e["hits_per_game"], *e["hits_ci95"])),
                                 _ci((e["captures_per_game"], *e["captures_ci95"]))]
                    lines.append(f"| {hunters} | {prey} | " + " | ".join(cells) + " |")
            lines.append("")
    return lines


def _shared_runs_markdown(loaded) -> list[str]:
    """Which figures' variants are the same runs (one training per seed, copied), so their tests share data."""
    from .runner import settings_key

    by_key: dict[str, list[str]] = {}
    for spec, runs in loaded:
        for variant, seeds in runs.items():
            first = seeds[min(seeds)]
            try:
                key = settings_key(TrainConfig.from_dict(first.config))
            except (ConfigError, TypeError):
                continue
            by_key.setdefault(key, []).append(f"{spec.name} {variant}")
    shared = [names for names in by_key.values() if len(names) > 1]
    if not shared:
        return []
    return ["Runs shared between figures (the same settings and seeds, trained once and copied): "
            + "; ".join(" = ".join(names) for names in shared)
            + ". Tests that read these variants read the same data: they are not independent evidence.", ""]


def _head(results: Path, out: Path, summary, learning, figures_dir: Path | None = None) -> list[str]:
    verdicts_ = [v for _, _, _, v, _ in summary]
    decided = sum(v in (HOLDS, FAILS) for v in verdicts_)
    shown = sum(v == HOLDS for _, _, v, _, _ in learning)
    rising_all = sum(n > 0 and r == n for _, _, _, r, n in learning)
    return [
        "# Reproduction report", "",
        f"Generated by `pursuit-marl report {results.as_posix()} --out {out.as_posix()}"
        + (f" --figures-dir {figures_dir.as_posix()}" if figures_dir is not None else "")
        + f"` from the logged `eval.csv`, `metrics.csv` and `config.json` of every run under "
        f"`{results.as_posix()}` (committed with it); do not edit by hand, "
        f"regenerate. The claims are quoted from the paper (section 5); everything else is computed. Sections "
        f"marked \"this project's question\" ask questions of this project, not claims of the paper.", "",
        "## The protocol", "", PROTOCOL_TEXT, "",
        "## How the claims are tested", "",
        "Statistics (per game, from each run's greedy evaluations: the mean over the evaluation's fixed games "
        "against the run's shared trained prey, eval.csv):", "",
        *statistics_legend(), "",
        VERDICT_RULES, "",
        "## Summary", "",
        f"Claim tests decided: {decided} of {len(summary)} (holds: {verdicts_.count(HOLDS)}, does not "
        f"hold: {verdicts_.count(FAILS)}, inconclusive: {verdicts_.count(INCONCLUSIVE)}, "
        f"not run: {verdicts_.count(NOT_RUN)}, where a variant the test reads has no runs yet).", "",
        "| figure | claim | test | verdict |", "|---|---|---|---|",
        *[f"| {f} | {_cell(_short(q))} | {_cell(t)} | **{v}** |" for f, q, t, v, _ in summary], "",
        *_open_tests_markdown(summary),
        f"Learning shown (final return above initial, CI of the difference above 0) by {shown} of "
        f"{len(learning)} variants; final above initial in every seed in {rising_all} of them: "
        + ", ".join(f"{f} {_cell(label)}: {v if v == NOT_RUN else _learned_word(v)}"
                    f"{f' ({r} of {n} seeds rising)' if n else ''}" for f, label, v, r, n in learning) + ".", "",
        _figures_that_learned(learning), "",
    ]


def _open_tests_markdown(summary) -> list[str]:
    """The inconclusive tests, each with the seeds that would decide it at its measured mean and spread."""
    rows = []
    for fig, _, test, v, r in summary:
        if v != INCONCLUSIVE or r is None:
            continue
        need = seeds_to_decide(r)
        when = (f"{need[0]} | {need[1]}" if need else "more than 500 | -") if r.seeds >= 2 else "- | -"
        rows.append(f"| {fig} | {_cell(test)} | {_ci(r.diff)} | {r.seeds} | {when} |")
    if not rows:
        return []
    return ["What would decide the inconclusive tests: the seeds at which each test's 95% CI would clear its "
            "boundary if its per-seed differences kept the mean and spread measured here (an extrapolation, "
            "not a verdict; longer runs may change the spread as well as the mean):", "",
            "| figure | test | difference now [95% CI] | seeds now | seeds that would decide it | verdict it would give |",
            "|---|---|---|---|---|---|", *rows, ""]


def build_report(results: str | Path, out: str | Path, figures_dir: str | Path | None = None) -> str:
    """The whole report as markdown (``out`` is where it will be written, for relative links).

    Raises ConfigError if ``results`` holds no run of any figure (a mistyped directory)."""
    results, out = Path(results), Path(out)
    figures_dir = Path(figures_dir) if figures_dir is not None else None
    paper = [s for s in FIGURES.values() if s.origin == "paper"]
    project = [s for s in FIGURES.values() if s.origin == "project"] + [EXTRA[n] for n in PROJECT_FIGURES]
    loaded = [(spec, load_figure(results, spec.name)) for spec in paper + project]
    if not any(runs for _, runs in loaded):
        raise ConfigError(f"no runs found under {results}: it holds none of {', '.join(s.name for s in paper + project)}"
                          f" with a metrics.csv; check the directory, or run `pursuit-marl reproduce` first "
                          f"(nothing was written)")
    sections, summary, learning = [], [], []
    for spec in paper:
        lines, rows, learned = figure_section(results, spec, out, figures_dir)
        sections += lines
        summary += rows
        learning += learned
    questions = ["# This project's questions", "",
                 "Not claims of the paper: questions this project asks of its own runs.", ""]
    for spec in project:
        questions += figure_section(results, spec, out, figures_dir)[0]
    budgets = ["## Budgets", "", "Each budget's settings (TrainConfig fields written into every run's config.json):", ""]
    for b in BUDGETS.values():
        budgets += [f"- **{b.name}**: {b.description}. "
                    + ", ".join(f"`{k}={_short(v)}`" for k, v in b.settings().items()), ""]
    deviations_ = _deviations_markdown([(s, r) for s, r in loaded if s.origin == "paper" and r])
    shared = _shared_runs_markdown(loaded)
    head = _head(results, out, summary, learning, figures_dir)
    at = head.index("## Summary") + 2
    head[at:at] = shared
    return "\n".join(head + _prey_markdown(results) + deviations_ + sections + questions + budgets) + "\n"


def _draw_plots(results: Path, figures_dir: Path | None) -> None:
    from .plots import plot_figure

    for spec in [s for s in FIGURES.values()] + [EXTRA[n] for n in PROJECT_FIGURES]:
        for path in plot_figure(results, spec):
            if figures_dir is not None and path.suffix == ".png":
                figures_dir.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(path, figures_dir / f"{spec.name}-{path.stem}.png")


def _figures_that_learned(learning: list) -> str:
    """One line: the figures where at least one variant / every variant showed learning."""
    figures = list(dict.fromkeys(f for f, *_ in learning))
    some = [f for f in figures if any(v == HOLDS for g, _, v, _, _ in learning if g == f)]
    every = [f for f in figures if all(v == HOLDS for g, _, v, _, _ in learning if g == f)]
    return (f"Figures where some variant showed learning: {len(some)} of {len(figures)} ({', '.join(some) or 'none'}); "
            f"where every variant did: {len(every)} of {len(figures)} ({', '.join(every) or 'none'}).")


def write_report(results: str | Path, out: str | Path, figures_dir: str | Path | None = None) -> Path:
    """Draw every figure's plots from its runs (copied to ``figures_dir`` if given), write the report, and
    the summary of every sweep in ``results`` into ``<out's folder>/sweeps/``; returns the report's path.
    A tree with sweep runs but no figure runs writes only the sweep summaries (returning the first) and
    leaves ``out`` as it was. A tree with no runs at all raises ConfigError and writes nothing."""
    out = Path(out)
    try:
        text = build_report(results, out, figures_dir)
        _draw_plots(Path(results), None if figures_dir is None else Path(figures_dir))
    except ConfigError:
        written = write_sweep_summaries(results, out.parent / "sweeps")
        if written:
            return written[0]
        raise
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    write_sweep_summaries(results, out.parent / "sweeps")
    return out
