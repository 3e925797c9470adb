"""The paper's figures redrawn from a results tree (PNG and SVG), with their data as CSV.

For every figure: ``<results>/<figure>/team_return.{png,svg}``, the team return
per game of the ε=0 evaluations against the shared trained prey (eval.csv),
against the games trained (episodes x worlds per episode; mean over seeds with a
95% confidence band; the paper's scale in the caption), and ``team_return.csv``
(games, variant, mean, ci_low, ci_high, n_seeds); ``training_return.{png,svg}``,
the secondary plot of the training returns (metrics.csv: at the run's epsilon,
lightly smoothed). On every learning-curve plot the reference teams, the scripted greedy and
random predators against the same prey seeds on the same evaluation games (running/reference_teams.py), are
drawn as horizontal bands (mean over the seeds and its 95% CI); a figure whose variants are
evaluated in worlds of different rewards or obstacles gets a pair of bands per world. Every plot
reads the seeds the report's tests read (each variant's first ``Budget.seeds``). A figure whose
``x_axis`` is ``cpu_minutes`` (the schedule
check) is plotted against CPU minutes instead (``team_return.csv``: cpu_minutes,
variant, ...). For
figures with stages (fig6): ``contribution_shares.{png,svg}`` (each predator's
share overall and per stage), ``cooperative_capability.{png,svg}`` (P by
stage), and their data in ``cooperation.csv``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from ..judging.inference import range_ci95  # noqa: E402
from ..judging.run_statistics import cooperation_table, eval_curve, first_seeds, load_figure, training_curve  # noqa: E402
from ..running.manifest import fixed_seed_count  # noqa: E402
from ..running.reference_teams import eval_world  # noqa: E402
from ..specs.figures import FIGURE_NAMES, FigureSpec, algo_of, spec_for  # noqa: E402

Y_LABEL = "Total reward of predators per game"
X_LABELS = {"games": "Games played (episodes x worlds per episode)", "cpu_minutes": "CPU minutes"}
FORMATS = ("png", "svg")


def _save(fig, base: Path) -> list[Path]:
    paths = []
    for ext in FORMATS:
        p = base.with_suffix(f".{ext}")
        fig.savefig(p, dpi=120, bbox_inches="tight")
        paths.append(p)
    plt.close(fig)
    return paths


def compares_methods(spec: FigureSpec) -> bool:
    """Whether the figure's variants train different algorithms (Fig. 11, ctde): then cost matters beside result."""
    return len({algo_of(spec.overrides, v.overrides) for v in spec.main_variants}) > 1


def plot_names(spec: FigureSpec, runs) -> list[str]:
    """The plots :func:`plot_figure` draws for a figure's runs (file stems), known from the runs alone."""
    if not runs or spec.origin == "sweep":
        return []
    names = ["training_return"]
    if any(r.num_evaluations for seeds in runs.values() for r in seeds.values()):
        names.insert(0, "team_return")
        if compares_methods(spec) and spec.x_axis == "games":
            names.insert(1, "team_return_cpu")
        if spec.stages and any(v.name in runs for v in spec.main_variants):
            names += ["contribution_shares", "cooperative_capability"]
    return names


def plot_figure(results: str | Path, figure: str | FigureSpec) -> list[Path]:
    """Draw one figure's plots from its logged runs (the seeds its tests read); returns the files written
    (none if no runs)."""
    spec = spec_for(figure) if isinstance(figure, str) else figure
    runs = first_seeds(load_figure(results, spec.name), fixed_seed_count(results, spec.name))
    if not runs or spec.origin == "sweep":  # a sweep's outcome is its summary (sweep_summaries.py), not 30 curves
        return []
    out_dir = Path(results) / spec.name
    written = []

    # ---- learning curves: the evaluations (what the verdicts read), then the training returns
    for name, curve_of, what in (("team_return", eval_curve, "ε=0 evaluations against the shared trained prey"),
                                 ("training_return", training_curve, "training returns (at the run's epsilon)")):
        try:
            written += _plot_curves(out_dir / name, spec, runs, curve_of, what)
        except ValueError:  # runs of an older version without evaluations: no evaluation curve
            continue
    if "team_return_cpu" in plot_names(spec, runs):  # methods of different cost: the same evaluations by CPU time
        written += _plot_curves(out_dir / "team_return_cpu", spec, runs, eval_curve,
                                "ε=0 evaluations against the shared trained prey, by each run's training CPU "
                                "minutes (evaluations not counted)", x_axis="cpu_minutes")

    # ---- cooperation (Figs. 6-8), from the evaluations
    if "contribution_shares" in plot_names(spec, runs):
        for variant in spec.main_variants:
            if variant.name in runs:
                written += _plot_cooperation(out_dir, spec, runs[variant.name], variant.label)
                break
    return written


def _plot_curves(base: Path, spec: FigureSpec, runs, curve_of, what: str, x_axis: str | None = None) -> list[Path]:
    """One plot of every variant's curve (``curve_of``: eval_curve or training_curve) and its data as CSV; the
    x axis the figure's own unless ``x_axis`` says (each variant's curve then spans its own CPU minutes)."""
    x_axis = x_axis or spec.x_axis
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    rows = []
    for variant in spec.variants:
        if variant.name not in runs:
            continue
        c = curve_of(runs[variant.name], x_axis=x_axis)
        line, = ax.plot(c["x"], c["mean"], label=f"{variant.label} (n={int(c['n_seeds'][0])})",
                        linestyle=":" if variant.robustness_of else "-",
                        marker="." if curve_of is eval_curve and x_axis == "games" else None)
        ax.fill_between(c["x"], c["ci_low"], c["ci_high"], color=line.get_color(), alpha=0.2, linewidth=0)
        for i in range(len(c["x"])):
            x = int(c["x"][i]) if x_axis == "games" else c["x"][i]
            rows.append([x, variant.name, c["mean"][i], c["ci_low"][i], c["ci_high"][i], int(c["n_seeds"][i])])
    if not rows:
        plt.close(fig)
        return []
    _reference_bands(ax, spec, runs)
    ax.set_xlabel(X_LABELS[x_axis])
    if x_axis == "games":
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel(Y_LABEL)
    ax.set_title(f"{spec.paper_figures}: {spec.title}", fontsize=10 if len(spec.title) < 60 else 8)
    ax.legend(loc="best", fontsize="x-small")
    ax.grid(alpha=0.3)
    fig.text(0.5, -0.01, _caption(spec, what, x_axis), ha="center", va="top", fontsize=7, color="0.4")
    written = _save(fig, base)
    csv_path = base.with_suffix(".csv")
    with open(csv_path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([("games" if x_axis == "games" else "cpu_minutes"), "variant", "mean", "ci_low", "ci_high",
                    "n_seeds"])
        w.writerows(rows)
    return written + [csv_path]


_WORLD_WORDS = {"reward_mode": "{} reward", "num_obstacles": "{} obstacles"}
_BAND_COLOURS = ("0.2", "tab:brown", "tab:olive")


def reference_bands(spec: FigureSpec, runs) -> list[tuple[str, str, tuple[float, float, float]]]:
    """(team, world's words, mean and 95% CI over the seeds) of the reference teams of a figure's runs: one
    pair per world the variants are evaluated in (words naming how the worlds differ; '' for a single one)."""
    worlds: dict[str, tuple[dict, list]] = {}
    for variant in spec.variants:
        for seed, run in sorted(runs.get(variant.name, {}).items()):
            world = eval_world(run.config)
            if run.reference is None or world is None:
                continue
            entry = worlds.setdefault(repr(sorted(world.items())), (world, {}))
            entry[1].setdefault(seed, run.reference)
    differ = sorted({k for w, _ in worlds.values() for k in w if len({repr(x[0].get(k)) for x in worlds.values()}) > 1})
    bands = []
    for world, by_seed in worlds.values():
        words = ", ".join(_WORLD_WORDS.get(k, k + "={}").format(world.get(k)) for k in differ)
        for team in ("greedy", "random"):
            bands.append((team, words, range_ci95([r[team]["team_return"] for r in by_seed.values()])))
    return bands


def _reference_bands(ax, spec: FigureSpec, runs) -> None:
    """The greedy and random predators against the same prey on the same games, as horizontal bands."""
    colours = {}  # one colour per world, so that its greedy and random bands read as a pair
    for team, words, (m, lo, hi) in reference_bands(spec, runs):
        colour = colours.setdefault(words, _BAND_COLOURS[len(colours) % len(_BAND_COLOURS)])
        style = dict(color=colour, linestyle="--" if team == "greedy" else ":")
        where = f", {words}" if words else ""
        ax.axhline(m, linewidth=1.0, label=f"{team} predators, same prey{where}: {m:.3g}", **style)
        ax.axhspan(lo, hi, color=style["color"], alpha=0.12, linewidth=0)


def _caption(spec: FigureSpec, what: str, x_axis: str) -> str:
    """What the curves are, and the paper's scale (its x axis is games of one world)."""
    what = (f"{what}: mean over seeds, 95% CI band; horizontal bands: scripted greedy and random predators "
            f"against the same prey on the same evaluation games")
    if x_axis == "cpu_minutes":
        return what
    return f"{what}; paper's scale: {spec.paper_episodes} games (1 world)"


def _plot_cooperation(out_dir: Path, spec: FigureSpec, runs, label: str) -> list[Path]:
    table = cooperation_table(runs, spec.stages)
    N, rows = table["num_predators"], table["rows"]
    written = []

    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    x = np.arange(len(rows))
    bar_w = 0.8 / N
    for i in range(N):
        means = np.array([r["shares"][i][0] for r in rows]) * 100
        err = np.array([[r["shares"][i][0] - r["shares"][i][1], r["shares"][i][2] - r["shares"][i][0]]
                        for r in rows]).T * 100
        ax.bar(x + (i - (N - 1) / 2) * bar_w, means, bar_w, yerr=err, capsize=2, label=f"Predator {i + 1}")
    ax.axhline(100 / N, color="0.3", linestyle="--", linewidth=0.8, label="Equal share")
    ax.set_xticks(x, [r["label"].replace(" (", "\n(") for r in rows], fontsize=8)
    ax.set_ylabel("Percentage of the contribution (%)")
    ax.set_title(f"Figs. 6-7: contribution of the {N} predators ({label}, n={rows[0]['n_seeds']})")
    ax.legend(fontsize="small", ncol=min(N + 1, 5), loc="upper center", bbox_to_anchor=(0.5, -0.16))
    ax.grid(axis="y", alpha=0.3)
    written += _save(fig, out_dir / "contribution_shares")

    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    stage_rows = rows[1:]
    means = [r["P"][0] for r in stage_rows]
    err = np.array([[r["P"][0] - r["P"][1], r["P"][2] - r["P"][0]] for r in stage_rows]).T
    ax.bar(np.arange(len(stage_rows)), means, 0.6, yerr=err, capsize=3, color="tab:purple")
    ax.set_xticks(np.arange(len(stage_rows)), [r["label"].replace(" (", "\n(") for r in stage_rows], fontsize=8)
    ax.set_ylabel("Cooperative capability P per game (smaller: more cooperative)")
    ax.set_title(f"Fig. 8: cooperative capability by stage (n={rows[0]['n_seeds']})")
    ax.grid(axis="y", alpha=0.3)
    written += _save(fig, out_dir / "cooperative_capability")

    csv_path = out_dir / "cooperation.csv"
    with open(csv_path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["period", "evaluations", "quantity", "mean", "ci_low", "ci_high", "n_seeds"])
        for r in rows:
            eps = f"{r['first']}-{r['last']}"
            for i, (m, lo, hi) in enumerate(r["shares"]):
                w.writerow([r["period"], eps, f"share_predator_{i}", m, lo, hi, r["n_seeds"]])
            w.writerow([r["period"], eps, "P", *r["P"], r["n_seeds"]])
            w.writerow([r["period"], eps, "CV", *r["CV"], r["n_seeds"]])
    written.append(csv_path)
    return written


def plot_all(results: str | Path, figures: list[str] | None = None) -> dict[str, list[Path]]:
    """Plots for every figure (schedule check and sweeps included) that has runs under ``results``,
    or the named ones."""
    names = figures or list(FIGURE_NAMES)
    return {name: plot_figure(results, name) for name in names}
