"""Reading a results tree back, and the statistics the report and plots are made of.

Only logged files are read: ``<results>/<figure>/<variant>/seed<k>/eval.csv``,
``metrics.csv`` and ``config.json`` (and ``summary.json`` to tell finished runs from
interrupted ones). Nothing here imports the trainer.

Every statistic is read from the run's **evaluations** against the shared trained prey
(``eval.csv``, opponent ``trained``): the predators playing at ε=0 on the same fixed games
before training and at evenly spaced points of it. The training returns (``metrics.csv``,
played at the run's epsilon against whatever prey it trained with) draw the secondary curves.
Each run also carries its *references* (running/reference_teams.py): what the scripted greedy and random
predators score against the same prey on the same games.
"""

from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...training.metrics import contribution_shares, cooperative_capability, read_metrics
from .inference import range_ci95
from ..specs.claims import QUANTITIES, RELATIVE_WINDOWS, STAGES, VS_GREEDY
from ..running.reference_teams import reference_of
from ..specs.figures import FigureSpec

STAGE_NAMES = ("early", "middle", "later")
EVAL_OPPONENT = "trained"  # the statistics' opponent: the shared trained prey of the run's world and seed


@dataclass
class RunData:
    figure: str
    variant: str
    seed: int
    path: Path
    metrics: dict[str, np.ndarray]
    config: dict
    finished: bool
    evals: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # opponent -> eval.csv's columns
    summary: dict = field(default_factory=dict)
    reference: dict | None = None  # {"greedy": row, "random": row} on the run's evaluation games (running/reference_teams.py)

    def reference_value(self, team: str, column: str = "team_return") -> float:
        """What the reference ``team`` (greedy or random) scores per game on this run's evaluation games (nan if
        the tree holds no references for it)."""
        return float(self.reference[team][column]) if self.reference else float("nan")

    @property
    def episodes(self) -> int:
        return len(self.metrics.get("team_return", ()))

    def evaluations(self, opponent: str = EVAL_OPPONENT) -> dict[str, np.ndarray]:
        """The run's evaluations against ``opponent`` (columns of eval.csv, in order), empty if none."""
        return self.evals.get(opponent, {})

    @property
    def num_evaluations(self) -> int:
        return len(self.evaluations().get("team_return", ()))

    @property
    def planned_episodes(self) -> int:
        return int(self.config.get("episodes", self.episodes))

    @property
    def team_return(self) -> np.ndarray:
        """Training return per game, per episode (metrics.csv)."""
        return self.metrics["team_return"]

    @property
    def num_predators(self) -> int:
        return sum(1 for k in self.metrics if k.startswith("return_predator_"))

    def predator_returns(self) -> np.ndarray:
        """(evaluations, N) per-predator return per game of each evaluation against the shared prey."""
        ev = self.evaluations()
        if not ev:
            return np.zeros((0, self.num_predators))
        return np.stack([ev[f"return_predator_{i}"] for i in range(self.num_predators)], axis=1)

    def quantity(self, prefix: str) -> np.ndarray:
        """Per-evaluation values of a statistic's quantity: '' team return, 'captures_', 'hits_' (per game)."""
        column = {"": "team_return", "captures_": "captures", "hits_": "hits"}[prefix]
        return self.evaluations().get(column, np.zeros(0))

    @property
    def eval_games_trained(self) -> np.ndarray:
        """Games trained before each evaluation (episodes x worlds per episode)."""
        return self.evaluations().get("games_trained", np.zeros(0))

    @property
    def eval_episodes(self) -> np.ndarray:
        return self.evaluations().get("episode", np.zeros(0))

    @property
    def worlds_per_episode(self) -> int:
        """Games per episode: the run's num_envs (1 when its config does not say)."""
        return int(self.config.get("num_envs", 1))

    @property
    def games(self) -> np.ndarray:
        """Games played by the end of each episode (episodes x worlds per episode)."""
        return (np.arange(self.episodes) + 1) * self.worlds_per_episode

    @property
    def cpu_minutes(self) -> np.ndarray | None:
        """CPU minutes of the run by the end of each episode (metrics.csv's cpu_time), or None if not logged."""
        t = self.metrics.get("cpu_time")
        return None if t is None or not np.all(np.isfinite(t)) else t / 60.0


_SEED_DIR = re.compile(r"^seed(\d+)$")


def load_figure(results: str | Path, figure: str) -> dict[str, dict[int, RunData]]:
    """variant -> seed -> RunData for every run of ``figure`` with a non-empty metrics.csv."""
    fig_dir = Path(results) / figure
    out: dict[str, dict[int, RunData]] = {}
    if not fig_dir.is_dir():
        return out
    references: dict = {}  # prey directory -> its references, read once
    for vdir in sorted(p for p in fig_dir.iterdir() if p.is_dir()):
        for sdir in sorted(p for p in vdir.iterdir() if p.is_dir()):
            m = _SEED_DIR.match(sdir.name)
            if not m or not (sdir / "metrics.csv").exists():
                continue
            metrics = read_metrics(sdir / "metrics.csv")
            if not metrics or len(metrics.get("team_return", ())) == 0:
                continue
            config = json.loads((sdir / "config.json").read_text()) if (sdir / "config.json").exists() else {}
            summary = json.loads((sdir / "summary.json").read_text()) if (sdir / "summary.json").exists() else {}
            out.setdefault(vdir.name, {})[int(m.group(1))] = RunData(
                figure, vdir.name, int(m.group(1)), sdir, metrics, config, bool(summary), read_evals(sdir / "eval.csv"),
                summary, reference_of(Path(results), config, references))
    return out


def first_seeds(runs: dict[str, dict[int, RunData]], count: int | None) -> dict[str, dict[int, RunData]]:
    """Each variant's ``count`` lowest seeds (every seed with ``count`` None): the seeds fixed in advance that
    every test reads, whatever more a tree holds."""
    if count is None:
        return runs
    return {v: {s: seeds[s] for s in sorted(seeds)[:count]} for v, seeds in runs.items()}


def read_evals(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """eval.csv as opponent -> columns of floats, rows in order (empty if the run has none)."""
    if not path.exists():
        return {}
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("opponent")]
    out: dict[str, dict[str, list[float]]] = {}
    for r in rows:
        cols = out.setdefault(r["opponent"], {})
        for k, v in r.items():
            if k != "opponent":
                cols.setdefault(k, []).append(float(v) if v not in ("", "nan") else np.nan)
    return {opp: {k: np.array(v) for k, v in cols.items()} for opp, cols in out.items()}


# ---------------------------------------------------------------------------- windows and stages


def window(n: int, which: str) -> slice:
    """The evaluations a statistic averages over, for a run of n evaluations (the first is before training):
    ``initial`` the first, ``early`` the first third of those after training (the untrained one is not part
    of any stage of learning), ``final`` the last two; ``overall`` is the area under the curve (:func:`statistic`)."""
    if which == "initial":
        return slice(0, 1)
    if which == "early":
        if n < 2:
            return slice(0, n)
        return slice(1, 1 + max(1, math.ceil((n - 1) / 3)))
    if which == "final":
        return slice(max(0, n - 2), n)
    if which == "overall":
        return slice(0, n)
    raise KeyError(which)


def area_mean(x: np.ndarray, y: np.ndarray) -> float:
    """The area under the curve y(x) (trapezoids) over its span, divided by the span: its mean height."""
    if len(y) == 0:
        return float("nan")
    if len(y) == 1 or x[-1] == x[0]:
        return float(np.mean(y))
    return float(np.sum((y[1:] + y[:-1]) * np.diff(x)) / 2.0 / (x[-1] - x[0]))


def stage_slices(n: int, stages: int = 3) -> list[slice]:
    """``stages`` consecutive, (nearly) equal parts of n episodes, as the paper's 1-700, 701-1400, 1401-2100."""
    bounds = [round(i * n / stages) for i in range(stages + 1)]
    return [slice(bounds[i], bounds[i + 1]) for i in range(stages)]


def stage_label(episodes: np.ndarray, i: int, stages: int = 3) -> str:
    """A stage's name and the evaluations it holds (``episodes``: the episodes trained before each)."""
    s = trained_stages(len(episodes), stages)[i]
    name = STAGE_NAMES[i] if stages == 3 else f"stage {i + 1}"
    first, last = int(episodes[s.start]), int(episodes[s.stop - 1])
    return (f"{name} (evaluation after {first} episodes)" if s.stop - s.start == 1
            else f"{name} (evaluations after {first}-{last} episodes)")


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if len(x) else float("nan")


def stage_p(run: RunData, sl: slice) -> float:
    """Cooperative capability P over the episodes in ``sl`` (paper eq. 12, docs/paper-notes.md item 1): the
    population std over the predators of each one's mean return per game, the scale of the
    paper's P = 2.7386. Undefined (nan) where no predator earned or lost any reward in the period:
    P = 0 there says nothing."""
    r = run.predator_returns()[sl]
    if len(r) == 0 or not np.any(r):
        return float("nan")
    return cooperative_capability(r.mean(axis=0))


def stage_cv(run: RunData, sl: slice) -> float:
    """The coefficient of variation of the predators' contribution shares over ``sl``: std/mean of
    the shares, equal to P / (mean predator return per game), so scale-free. nan if the team's
    return there is not positive (shares are undefined)."""
    per_game = run.predator_returns()[sl].mean(axis=0) if len(run.predator_returns()[sl]) else np.array([])
    if len(per_game) == 0 or per_game.mean() <= 0:
        return float("nan")
    return cooperative_capability(per_game) / float(per_game.mean())


def stage_shares(run: RunData, sl: slice) -> list[float]:
    """Each predator's share of the team's reward over the episodes in ``sl``."""
    return contribution_shares(run.predator_returns()[sl].sum(axis=0).tolist())


def trained_stages(n: int, stages: int = 3) -> list[slice]:
    """The stages of a run of n evaluations: thirds of the evaluations after training (the untrained one,
    before the paper's episode 1, belongs to none), as slices of all n."""
    first = 1 if n > stages else 0
    return [slice(first + s.start, first + s.stop) for s in stage_slices(n - first, stages)]


def stage_slice(n: int, stage: str) -> slice:
    if stage == "overall":
        return slice(1 if n > 1 else 0, n)
    return trained_stages(n)[STAGE_NAMES.index(stage)]


def statistic(run: RunData, name: str) -> float:
    """The named statistic (see specs.STATISTICS) of one run, from its evaluations against the shared prey
    (nan for a run without any)."""
    n = run.num_evaluations
    if name.endswith(VS_GREEDY) and name[: -len(VS_GREEDY)] in RELATIVE_WINDOWS:
        greedy = run.reference_value("greedy")
        return statistic(run, name[: -len(VS_GREEDY)]) / greedy if greedy > 0 else float("nan")
    for prefix in sorted(QUANTITIES, key=len, reverse=True):
        which = name[len(prefix):]
        if name.startswith(prefix) and which in ("initial", "early", "final", "overall"):
            if which == "overall":
                return area_mean(run.eval_games_trained, run.quantity(prefix))
            return _mean(run.quantity(prefix)[window(n, which)])
    for prefix, fn in (("p_", stage_p), ("cv_", stage_cv)):
        if name.startswith(prefix) and name[len(prefix):] in STAGES:
            return fn(run, stage_slice(n, name[len(prefix):]))
    raise KeyError(f"unknown statistic {name!r}")


# ---------------------------------------------------------------------------- curves


def smooth(x: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average of ``width`` episodes, shrinking at the edges (no zero padding)."""
    x = np.asarray(x, dtype=np.float64)
    if width <= 1 or len(x) == 0:
        return x.copy()
    k = np.ones(width)
    num = np.convolve(x, k, mode="same")
    den = np.convolve(np.ones_like(x), k, mode="same")
    return num / den


def smoothing_width(n: int, fraction: float = 0.05) -> int:
    return max(1, int(round(fraction * n)))


def eval_curve(runs: dict[int, RunData], x_axis: str = "games") -> dict[str, np.ndarray]:
    """The evaluations' team return against the shared prey: mean over seeds and a 95% CI band, unsmoothed.

    ``x_axis="games"``: at each evaluation every seed has, ``x`` the games trained before it.
    ``"cpu_minutes"``: on a grid of CPU minutes up to the shortest seed's, each seed's evaluations
    placed at the CPU time of the episode they followed and interpolated onto it.
    """
    seeds = [s for s in sorted(runs) if runs[s].num_evaluations]
    if not seeds:
        raise ValueError("these runs have no evaluations (eval.csv)")
    n = min(runs[s].num_evaluations for s in seeds)
    if x_axis == "games":
        x = runs[seeds[0]].eval_games_trained[:n].astype(np.float64)
        curves = np.stack([runs[s].quantity("")[:n] for s in seeds])
    elif x_axis == "cpu_minutes":
        at = {}
        for s in seeds:
            clock = runs[s].cpu_minutes
            if clock is None:
                raise ValueError("these runs log no cpu_time column: they cannot be plotted against CPU minutes")
            at[s] = np.concatenate([[0.0], clock])[runs[s].eval_episodes.astype(int)]
        x = np.linspace(0.0, min(float(a[-1]) for a in at.values()), 50)
        curves = np.stack([np.interp(x, at[s], runs[s].quantity("")) for s in seeds])
        n = len(x)
    else:
        raise ValueError(f"unknown x axis {x_axis!r}: choose games or cpu_minutes")
    stats = [range_ci95(curves[:, t]) for t in range(n)]
    return {"x": x, "mean": np.array([s[0] for s in stats]), "ci_low": np.array([s[1] for s in stats]),
            "ci_high": np.array([s[2] for s in stats]), "n_seeds": np.full(n, len(seeds))}


def training_curve(runs: dict[int, RunData], fraction: float = 0.05, x_axis: str = "games"
                   ) -> dict[str, np.ndarray]:
    """Smoothed training return (metrics.csv: played at the run's epsilon, against its training prey):
    mean over seeds and a 95% CI band.

    ``x_axis="games"``: per episode over the episodes every seed has, with ``x`` the games
    played by the end of each (episodes x worlds per episode). ``"cpu_minutes"``: on a grid
    of CPU minutes up to the shortest seed's, each seed's curve interpolated onto it (its
    episodes end at different CPU times); needs the ``cpu_time`` column.
    """
    seeds = sorted(runs)
    n = min(runs[s].episodes for s in seeds)
    width = smoothing_width(n, fraction)
    smoothed = {s: smooth(runs[s].team_return, smoothing_width(runs[s].episodes, fraction)) for s in seeds}
    if x_axis == "games":
        x = runs[seeds[0]].games[:n].astype(np.float64)
        curves = np.stack([smooth(runs[s].team_return[:n], width) for s in seeds])  # (S, n)
    elif x_axis == "cpu_minutes":
        clocks = {s: runs[s].cpu_minutes for s in seeds}
        if any(c is None for c in clocks.values()):
            raise ValueError("these runs log no cpu_time column: they cannot be plotted against CPU minutes")
        x = np.linspace(0.0, min(float(c[-1]) for c in clocks.values()), 200)
        curves = np.stack([np.interp(x, clocks[s], smoothed[s]) for s in seeds])  # (S, 200)
        n = len(x)
    else:
        raise ValueError(f"unknown x axis {x_axis!r}: choose games or cpu_minutes")
    stats = [range_ci95(curves[:, t]) for t in range(n)]
    return {
        "x": x,
        "mean": np.array([s[0] for s in stats]),
        "ci_low": np.array([s[1] for s in stats]),
        "ci_high": np.array([s[2] for s in stats]),
        "n_seeds": np.full(n, len(seeds)),
        "width": np.array(width),
        "worlds": np.array(runs[seeds[0]].worlds_per_episode),
    }


def cooperation_table(runs: dict[int, RunData], stages: int = 3) -> dict:
    """Per stage (and overall): each predator's share, P and the shares' coefficient of variation,
    mean and 95% CI over the seeds where each is defined."""
    seeds = [s for s in sorted(runs) if runs[s].num_evaluations]
    n = min(runs[s].num_evaluations for s in seeds)
    N = runs[seeds[0]].num_predators
    episodes = runs[seeds[0]].eval_episodes[:n]
    whole = stage_slice(n, "overall")
    periods = [("overall", f"overall ({whole.stop - whole.start} evaluations after training, after "
                           f"{int(episodes[whole.start])}-{int(episodes[-1])} episodes)", whole)]
    periods += [(STAGE_NAMES[i] if stages == 3 else f"stage{i + 1}", stage_label(episodes, i, stages), sl)
                for i, sl in enumerate(trained_stages(n, stages))]
    rows = []
    for key, label, sl in periods:
        shares = np.array([stage_shares(runs[s], sl) for s in seeds])  # (S, N)
        ps = [stage_p(runs[s], sl) for s in seeds]
        cvs = [stage_cv(runs[s], sl) for s in seeds]
        rows.append({
            "period": key, "label": label, "first": sl.start + 1, "last": sl.stop,
            "shares": [range_ci95(shares[:, i], upper=1.0) for i in range(N)],
            "P": range_ci95(_defined(ps)), "P_seeds": ps, "CV": range_ci95(_defined(cvs)), "n_seeds": len(seeds),
        })
    return {"num_predators": N, "evaluations": n, "rows": rows}


def _defined(values) -> list[float]:
    return [v for v in values if v is not None and np.isfinite(v)]


def figure_runs_complete(runs: dict[str, dict[int, RunData]], fig: FigureSpec) -> bool:
    return all(v.name in runs for v in fig.variants)


# ---------------------------------------------------------------------------- the training return


TRAINING_BLOCKS = 10  # a run without evaluations: its training episodes in this many blocks


def _training_blocks(run: RunData) -> list[tuple[int, int]]:
    """The training episodes each point of the training view averages: [start, stop) between consecutive
    evaluations (the episodes trained between them), or TRAINING_BLOCKS equal blocks for a run without any."""
    n = run.episodes
    bounds = [int(e) for e in run.eval_episodes] if run.num_evaluations > 1 else \
        [round(i * n / TRAINING_BLOCKS) for i in range(TRAINING_BLOCKS + 1)]
    bounds = [min(max(b, 0), n) for b in bounds]
    return [(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def training_view(run: RunData) -> RunData:
    """The run read from its training rows (metrics.csv: the return the paper plots, played at the run's epsilon
    against its training prey) in the shape of its evaluations, so that every statistic reads it as it reads
    eval.csv: one point per stretch of training between two evaluations (the mean per game over its episodes),
    placed at the games trained by its end. Its first point (the first games, at epsilon near 1) is the view's
    ``initial``; ``final`` is its last two points; the references stay the evaluations' (greedy at ε=0)."""
    blocks = _training_blocks(run)
    m = run.metrics
    hits = sum(m[k] for k in m if k.startswith("hits_k")) if any(k.startswith("hits_k") for k in m) else None
    columns = {"team_return": m["team_return"], "captures": m.get("captures"), "hits": hits,
               **{k: m[k] for k in m if k.startswith("return_predator_")}}
    cols = {k: np.array([float(np.mean(v[a:b])) for a, b in blocks]) for k, v in columns.items() if v is not None}
    cols["games_trained"] = np.array([float(b * run.worlds_per_episode) for _, b in blocks])
    cols["episode"] = np.array([float(b) for _, b in blocks])
    return RunData(run.figure, run.variant, run.seed, run.path, run.metrics, run.config, run.finished,
                   {EVAL_OPPONENT: cols}, run.summary, run.reference)


def training_views(runs: dict[str, dict[int, RunData]]) -> dict[str, dict[int, RunData]]:
    return {v: {s: training_view(r) for s, r in seeds.items()} for v, seeds in runs.items()}
