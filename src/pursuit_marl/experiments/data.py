"""Reading a results tree back, and the statistics the report and plots are made of.

Only logged files are read: ``<results>/<figure>/<variant>/seed<k>/metrics.csv``
and ``config.json`` (and ``summary.json`` to tell finished runs from
interrupted ones). Nothing here imports the trainer.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..training.config import TrainConfig
from ..training.metrics import contribution_shares, cooperative_capability, mean_ci95, read_metrics
from .specs import FigureSpec

STAGE_NAMES = ("early", "middle", "later")


@dataclass
class RunData:
    figure: str
    variant: str
    seed: int
    path: Path
    metrics: dict[str, np.ndarray]
    config: dict
    finished: bool

    @property
    def episodes(self) -> int:
        return len(self.metrics.get("team_return", ()))

    @property
    def planned_episodes(self) -> int:
        return int(self.config.get("episodes", self.episodes))

    @property
    def team_return(self) -> np.ndarray:
        return self.metrics["team_return"]

    @property
    def num_predators(self) -> int:
        return sum(1 for k in self.metrics if k.startswith("return_predator_"))

    def predator_returns(self) -> np.ndarray:
        """(episodes, N) per-predator return per episode (averaged over the run's worlds)."""
        return np.stack([self.metrics[f"return_predator_{i}"] for i in range(self.num_predators)], axis=1)

    @property
    def steps_per_episode(self) -> int:
        """The game length of the run's world (the preset's max_steps unless overridden)."""
        try:
            return TrainConfig.from_dict(self.config).world().max_steps
        except Exception:  # a config written by another version: fall back to the env override or 400
            return int(self.config.get("env", {}).get("max_steps", 400))


_SEED_DIR = re.compile(r"^seed(\d+)$")


def load_figure(results: str | Path, figure: str) -> dict[str, dict[int, RunData]]:
    """variant -> seed -> RunData for every run of ``figure`` with a non-empty metrics.csv."""
    fig_dir = Path(results) / figure
    out: dict[str, dict[int, RunData]] = {}
    if not fig_dir.is_dir():
        return out
    for vdir in sorted(p for p in fig_dir.iterdir() if p.is_dir()):
        for sdir in sorted(p for p in vdir.iterdir() if p.is_dir()):
            m = _SEED_DIR.match(sdir.name)
            if not m or not (sdir / "metrics.csv").exists():
                continue
            metrics = read_metrics(sdir / "metrics.csv")
            if not metrics or len(metrics.get("team_return", ())) == 0:
                continue
            config = json.loads((sdir / "config.json").read_text()) if (sdir / "config.json").exists() else {}
            out.setdefault(vdir.name, {})[int(m.group(1))] = RunData(
                figure, vdir.name, int(m.group(1)), sdir, metrics, config, (sdir / "summary.json").exists())
    return out


def load_manifest(results: str | Path, figure: str) -> dict:
    p = Path(results) / figure / "experiment.json"
    return json.loads(p.read_text()) if p.exists() else {}


# ---------------------------------------------------------------------------- windows and stages


def window(n: int, which: str) -> slice:
    """The episodes a statistic averages over, for a run of n episodes."""
    tenth = max(1, math.ceil(0.1 * n))
    if which == "initial":
        return slice(0, tenth)
    if which == "early":
        return slice(0, max(1, math.ceil(n / 3)))
    if which == "final":
        return slice(n - tenth, n)
    if which == "overall":
        return slice(0, n)
    raise KeyError(which)


def stage_slices(n: int, stages: int = 3) -> list[slice]:
    """``stages`` consecutive, (nearly) equal parts of n episodes, as the paper's 1-700, 701-1400, 1401-2100."""
    bounds = [round(i * n / stages) for i in range(stages + 1)]
    return [slice(bounds[i], bounds[i + 1]) for i in range(stages)]


def stage_label(n: int, i: int, stages: int = 3) -> str:
    s = stage_slices(n, stages)[i]
    name = STAGE_NAMES[i] if stages == 3 else f"stage {i + 1}"
    return f"{name} (episode {s.stop})" if s.stop - s.start == 1 else f"{name} (episodes {s.start + 1}-{s.stop})"


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if len(x) else float("nan")


def stage_p(run: RunData, sl: slice) -> float:
    """Cooperative capability P over the episodes in ``sl``: std of per-agent mean reward per step.

    Undefined (nan) where no predator earned or lost any reward in the period: P = 0 there says nothing.
    """
    r = run.predator_returns()[sl]
    if len(r) == 0 or not np.any(r):
        return float("nan")
    per_step = r.mean(axis=0) / run.steps_per_episode
    return cooperative_capability(per_step)


def share_deviation(run: RunData, sl: slice) -> float:
    """Largest relative deviation of a predator's share from 1/N over ``sl``; nan if the team earned nothing."""
    totals = run.predator_returns()[sl].sum(axis=0)
    if len(totals) == 0 or totals.sum() <= 0:
        return float("nan")
    shares = np.asarray(contribution_shares(totals.tolist()))
    equal = 1.0 / len(shares)
    return float(np.max(np.abs(shares - equal)) / equal)


def stage_shares(run: RunData, sl: slice) -> list[float]:
    """Each predator's share of the team's reward over the episodes in ``sl``."""
    return contribution_shares(run.predator_returns()[sl].sum(axis=0).tolist())


def statistic(run: RunData, name: str) -> float:
    """The named statistic (see specs.STATISTICS) of one run."""
    n = run.episodes
    if name in ("initial", "early", "final", "overall"):
        return _mean(run.team_return[window(n, name)])
    if name.startswith("p_"):
        which = name[2:]
        sl = slice(0, n) if which == "overall" else stage_slices(n)[STAGE_NAMES.index(which)]
        return stage_p(run, sl)
    if name == "share_dev":
        return share_deviation(run, slice(0, n))
    if name.startswith("share_dev_"):
        return share_deviation(run, stage_slices(n)[STAGE_NAMES.index(name[len("share_dev_"):])])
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


def aggregate_curve(runs: dict[int, RunData], fraction: float = 0.05) -> dict[str, np.ndarray]:
    """Smoothed team return per episode: mean over seeds and a 95% CI band (over the common episodes)."""
    seeds = sorted(runs)
    n = min(runs[s].episodes for s in seeds)
    width = smoothing_width(n, fraction)
    curves = np.stack([smooth(runs[s].team_return[:n], width) for s in seeds])  # (S, n)
    stats = [mean_ci95(curves[:, t]) for t in range(n)]
    episode = runs[seeds[0]].metrics["episode"][:n] if "episode" in runs[seeds[0]].metrics else np.arange(n)
    return {
        "episode": np.asarray(episode, dtype=np.int64),
        "mean": np.array([s[0] for s in stats]),
        "ci_low": np.array([s[1] for s in stats]),
        "ci_high": np.array([s[2] for s in stats]),
        "n_seeds": np.full(n, len(seeds)),
        "width": np.array(width),
    }


def cooperation_table(runs: dict[int, RunData], stages: int = 3) -> dict:
    """Per stage (and overall): each predator's share and P, mean and 95% CI over seeds."""
    seeds = sorted(runs)
    n = min(runs[s].episodes for s in seeds)
    N = runs[seeds[0]].num_predators
    periods = [("overall", f"overall (episodes 1-{n})", slice(0, n))]
    periods += [(STAGE_NAMES[i] if stages == 3 else f"stage{i + 1}", stage_label(n, i, stages), sl)
                for i, sl in enumerate(stage_slices(n, stages))]
    rows = []
    for key, label, sl in periods:
        shares = np.array([stage_shares(runs[s], sl) for s in seeds])  # (S, N)
        ps = [stage_p(runs[s], sl) for s in seeds]
        rows.append({
            "period": key, "label": label, "first": sl.start + 1, "last": sl.stop,
            "shares": [mean_ci95(shares[:, i]) for i in range(N)],
            "P": mean_ci95(ps), "P_seeds": ps, "n_seeds": len(seeds),
        })
    return {"num_predators": N, "episodes": n, "rows": rows}


def figure_runs_complete(runs: dict[str, dict[int, RunData]], fig: FigureSpec) -> bool:
    return all(v.name in runs for v in fig.variants)
