"""Per-episode metrics: the CSV log of a run, and the paper's cooperation statistics.

Cooperative capability (paper eq. 12, corrected per docs/paper-notes.md item 1): with R_i an
agent's mean reward per step over a period and mu their mean,
P = sqrt(1/N * sum_i (R_i - mu)^2), the population standard deviation. A smaller
P means the agents contribute more equally. Contribution shares are R_i / sum R. Means come with
Student-t 95% confidence intervals; :func:`paired_difference` is the one paired comparison (of games or seeds).
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np

from .checkpoint import write_atomic_text


def cooperative_capability(mean_rewards: Sequence[float]) -> float:
    """P of the paper's eq. 12 (population standard deviation of per-agent mean rewards)."""
    r = np.asarray(mean_rewards, dtype=np.float64)
    return float(np.sqrt(np.mean((r - r.mean()) ** 2)))


def contribution_shares(totals: Sequence[float]) -> list[float]:
    """Each agent's share of the team's reward (0 for all when the team earned nothing)."""
    t = np.asarray(totals, dtype=np.float64)
    s = t.sum()
    return [0.0] * len(t) if s == 0 else (t / s).tolist()


def mean_ci95(values: Sequence[float]) -> tuple[float, float, float]:
    """Mean and a 95% confidence interval (Student t) of the mean."""
    x = np.asarray(values, dtype=np.float64)
    n = len(x)
    if n == 0:
        return float("nan"), float("nan"), float("nan")
    m = float(x.mean())
    if n == 1:
        return m, m, m
    half = t975(n - 1) * float(x.std(ddof=1)) / math.sqrt(n)
    return m, m - half, m + half


class Difference(NamedTuple):
    """The mean of paired differences (a - b) and its 95% confidence interval."""

    mean: float
    ci95: tuple[float, float]

    @property
    def above_zero(self) -> bool:
        return self.ci95[0] > 0

    @property
    def below_zero(self) -> bool:
        return self.ci95[1] < 0


def paired_difference(a: Sequence[float], b: Sequence[float]) -> Difference:
    """a - b paired item by item (the same game, or the same seed, on both sides): the mean difference and its
    95% CI. Pairing removes what both sides share (the game's layout, the seed's luck) from the interval."""
    if len(a) != len(b):
        raise ValueError(f"paired values must come in pairs: {len(a)} against {len(b)}")
    m, lo, hi = mean_ci95([x - y for x, y in zip(a, b)])
    return Difference(m, (lo, hi))


def t975(dof: int) -> float:
    """The 97.5% quantile of Student's t with dof degrees of freedom (exact table, then normal)."""
    table = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
             2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086]
    if dof <= len(table):
        return table[dof - 1]
    return 1.96 + 2.4 / dof  # within 0.5% of the true quantile for dof > 20


#: Columns that measure time, not what was learned: they differ between two runs of one config.
TIMING_COLUMNS = ("steps_per_second", "wall_time", "cpu_time")


def metric_columns(num_predators: int) -> list[str]:
    return (
        ["episode", "step"]
        + [f"return_predator_{i}" for i in range(num_predators)]
        + ["team_return", "captures", "prey_return"]
        + [f"hits_k{k}" for k in range(1, 9)]
        + ["epsilon", "loss", "steps_per_second", "wall_time", "cpu_time"]
    )


class MetricsLog:
    """Append-only ``metrics.csv``, one row per episode, that survives kills and resumes.

    Each row is flushed and synced when written. On resume, rows of episodes after
    the checkpoint (played but lost with the process) are dropped, so the file has
    every episode exactly once.
    """

    def __init__(self, path: Path, columns: list[str], resume_from_episode: int | None = None):
        self.path = Path(path)
        self.columns = columns
        if resume_from_episode is not None and self.path.exists():
            self._truncate_after(resume_from_episode)
        else:
            write_atomic_text(self.path, ",".join(columns) + "\n")
        self._file = open(self.path, "a", newline="")
        self._writer = csv.writer(self._file)

    def _truncate_after(self, episode: int) -> None:
        with open(self.path, newline="") as f:
            rows = list(csv.reader(f))
        if not rows or rows[0] != self.columns:
            from ..errors import CheckpointError

            raise CheckpointError(f"{self.path} does not have the columns of this run; it cannot be resumed")
        # a row cut short by a kill while it was written has fewer fields: dropped like the rows after the checkpoint
        kept = [r for r in rows[1:] if len(r) == len(self.columns) and int(r[0]) < episode]
        lines = [",".join(self.columns)] + [",".join(r) for r in kept]
        write_atomic_text(self.path, "\n".join(lines) + "\n")

    def write(self, row: dict) -> None:
        self._writer.writerow([_fmt(row[c]) for c in self.columns])
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(round(v, 6))
    return str(v)


def read_metrics(path: Path) -> dict[str, np.ndarray]:
    """metrics.csv as columns of floats."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    return {k: np.array([float(r[k]) if r[k] not in ("", "nan") else np.nan for r in rows]) for k in rows[0]}
