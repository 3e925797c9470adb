"""The report's account of what a figure's runs were: world, budget, seeds read, settings, cost, machines,
plots and the cooperation table; figure_verdicts.py adds the verdicts."""

from __future__ import annotations

import math
import os
from pathlib import Path

from ...learners.registry import field_defaults
from ...training.config import TrainConfig, default_settings
from ..judging.inference import range_ci95
from ..judging.run_statistics import RunData, cooperation_table, statistic
from ..judging.outcomes import FigureOutcome
from .plots import plot_names
from ..specs.figures import FigureSpec
from ..specs.shared_prey import PREY_FIGURE
from .markdown import cell as _cell
from .markdown import ci as _ci
from .markdown import fmt as _fmt
from .markdown import seed_ranges
from .markdown import short as _short

PLOTS = (("team_return", "Team return of the ε=0 evaluations against the shared prey, with the greedy and random "
                         "predators' on the same prey"),
         ("team_return_cpu", "The same evaluations against each run's training CPU minutes"),
         ("training_return", "Training return (secondary: at the run's epsilon)"),
         ("contribution_shares", "Contribution shares"),
         ("cooperative_capability", "Cooperative capability by stage"))


def rel(path: Path, out: Path) -> str:
    return Path(os.path.relpath(path.resolve(), out.resolve().parent)).as_posix()



PREY_PATH_FIELDS = ("prey_checkpoint", "eval_prey")


def shown_config(run: RunData) -> dict:
    """A run's config.json as the report shows it: a prey path that names a machine's folders (an absolute path,
    as runs of earlier versions wrote) is named under the run's results root instead (``<root>/prey/...``), the
    tree the report reads, so that the report names no machine's folders whatever its runs' files say."""
    config = dict(run.config)
    root = Path(run.path).parents[2].as_posix()  # <root>/<figure>/<variant>/seed<k>
    for k in PREY_PATH_FIELDS:
        v = config.get(k)
        marker = f"/{PREY_FIGURE}/"
        if isinstance(v, str) and os.path.isabs(v) and marker in v:
            config[k] = f"{root}{marker}{v.rsplit(marker, 1)[1]}"
    return config


def settings_table(runs: dict[str, dict[int, RunData]], spec: FigureSpec) -> list[str]:
    """The settings the runs actually used (from their config.json): shared ones, then per variant."""
    configs = {(v, s): shown_config(r) for v, seeds in runs.items() for s, r in seeds.items() if r.config}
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
                c = shown_config(next(iter(runs[v.name].values())))
                lines.append(f"| {_cell(v.label)} | " + " | ".join(_cell(f"`{_short(c.get(k))}`") for k in varying)
                             + " |")
        lines.append("")
    return lines


# ---------------------------------------------------------------------------- sections


def heading(spec: FigureSpec) -> str:
    mark = " — this project's question, not the paper's" if spec.origin == "project" else ""
    return f"## {spec.paper_figures}: {spec.title} (`{spec.name}`){mark}"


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


def cost_markdown(spec: FigureSpec, runs) -> list[str]:
    """For a comparison of methods: each method's reward, CPU minutes per run and final evaluation."""
    lines = ["What each method learns from, what a run cost (CPU minutes per run from summary.json: training, "
             "then the evaluations; in a run group each run's share) and its final ε=0 evaluation against the "
             "shared prey (the curve against CPU minutes is plotted below):", "",
             "| variant | reward it learns from | training CPU minutes [95% CI] | evaluation CPU minutes | "
             "final return [95% CI] | final captures per game [95% CI] | final return per training CPU minute |",
             "|---|---|---|---|---|---|---|"]
    for v in spec.variants:
        if v.name not in runs:
            continue
        seeds = runs[v.name].values()
        rewards = sorted({_reward_learned(r.config) for r in seeds})
        train = range_ci95([r.summary["cpu_time"] / 60 for r in seeds if r.summary.get("cpu_time") is not None])
        ev = range_ci95([r.summary["eval_cpu_time"] / 60 for r in seeds if r.summary.get("eval_cpu_time") is not None])
        final = range_ci95([statistic(r, "final") for r in seeds])
        captures = range_ci95([statistic(r, "captures_final") for r in seeds])
        per_minute = final[0] / train[0] if train[0] and math.isfinite(train[0]) else math.nan
        lines.append(f"| {_cell(v.label)} | {'; '.join(rewards)} | {_ci(train)} | {_ci(ev)} | {_ci(final)} | "
                     f"{_ci(captures)} | {_fmt(per_minute)} |")
    return lines + ["", _machines_line(runs, {v.name: v.label for v in spec.variants}), ""]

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




def _seeds_line(o: FigureOutcome) -> str:
    """Which seeds the tests read: the budget's count fixed in advance, and what the tree holds beyond it."""
    read = sorted({s for seeds in o.runs.values() for s in seeds})
    if o.seeds_fixed is None:
        return (f"Seeds read: every seed there is ({seed_ranges(read)}): the runs record no budget whose seed count "
                f"was fixed in advance.")
    text = (f"Seeds read by every table, plot and test: the first {o.seeds_fixed} of each variant "
            f"({seed_ranges(read)}), the {o.budget} budget's count, fixed in advance (`Budget.seeds`).")
    short = [f"{_label(o.spec, v)} ({len(s)})" for v, s in o.runs.items() if len(s) < o.seeds_fixed]
    if short:
        text += f" Fewer than that: {', '.join(short)}."
    extra = o.unread_seeds
    if extra:
        text += (" The tree holds more seeds of " + ", ".join(f"{_label(o.spec, v)} (+{n})" for v, n in extra.items())
                 + ", run to top up tests: none of them is read.")
    return text


def _label(spec: FigureSpec, name: str) -> str:
    return next((v.label for v in spec.variants if v.name == name), name)


def run_lines(o: FigureOutcome, results: Path, out: Path, figures_dir: Path | None) -> list[str]:
    """What was run (world, budget, seeds, episodes, settings), the notes and the plots."""
    spec, runs = o.spec, o.runs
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
    lines = [f"World `{spec.preset}`; budget **{o.budget}**; {n_runs} runs ({per_variant}); "
             f"episodes per run: {', '.join(map(str, episodes))}, games per run: {', '.join(map(str, games))}"
             f"{scale}.", "", _seeds_line(o), ""]
    if unfinished:
        lines += [f"Unfinished runs (included as far as they got): {', '.join(unfinished)}.", ""]
    if spec.x_axis == "cpu_minutes":  # a CPU budget is a cap: say how much each variant's runs used
        lines += [_cpu_used(runs, order, labels), "", _machines_line(runs, labels), ""]
    lines += [_eval_cost(runs), ""]
    lines += [f"Note: {n}" for n in spec.notes] + ([""] if spec.notes else [])
    lines += settings_table(runs, spec)
    lines += plot_links(spec, runs, results, out, figures_dir)
    if "contribution_shares" in plot_names(spec, runs):  # the stages' table, from the evaluations
        for v in spec.main_variants:
            if v.name in runs:
                lines += _cooperation_markdown(cooperation_table(runs[v.name], spec.stages), v.label)
    return lines


def plot_links(spec: FigureSpec, runs, results: Path, out: Path, figures_dir: Path | None) -> list[str]:
    """The figure's plots (those write_report draws from the same runs), linked from the report."""
    lines = []
    for name, caption in PLOTS:
        if name in plot_names(spec, runs):
            png = (figures_dir / f"{spec.name}-{name}.png") if figures_dir is not None else \
                results / spec.name / f"{name}.png"
            lines += [f"![{spec.name}: {caption}]({rel(png, out)})", ""]
    return lines
