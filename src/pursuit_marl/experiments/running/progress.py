"""What the runner says while groups train: k/N runs done, elapsed time and an ETA, and how far each
running group is."""

from __future__ import annotations

import math
import time
from typing import Callable, Iterable

from ...training.metrics import read_metrics
from .execute import INTERRUPTED, outcome_status
from .plan import Group


class Progress:
    """k/N runs done, elapsed time and an ETA (from the episodes logged so far), flushed; and, every
    ``every`` seconds while groups train, how far each one is."""

    def __init__(self, groups: list[Group], log: Callable[[str], None], every: float = 60.0) -> None:
        self.groups, self.log, self.every = groups, log, every
        self.total_runs = sum(len(g.runs) for g in groups)
        self.done_runs = 0
        self.t0 = time.perf_counter()
        self.last = self.t0
        self.start_episodes = {id(g): self._episodes(g) for g in groups}

    @staticmethod
    def _episodes(group: Group) -> int:
        n = 0
        for spec in group.runs:
            path = spec.out / "metrics.csv"
            if path.exists():
                with open(path) as f:
                    n += max(0, sum(1 for _ in f) - 1)
        return n

    @staticmethod
    def cpu_fraction(group: Group) -> float:
        """For runs stopped by ``cpu_minutes`` (the schedule check): the share of that CPU time spent,
        from each run's last logged ``cpu_time``; 0 for runs without a CPU budget."""
        shares = []
        for spec in group.runs:
            budget, path = spec.config.cpu_minutes, spec.out / "metrics.csv"
            try:  # the trainer may be writing the last line right now
                cpu = read_metrics(path).get("cpu_time") if budget is not None and path.exists() else None
            except (TypeError, ValueError):
                cpu = None
            done = cpu is not None and len(cpu) and math.isfinite(cpu[-1])
            shares.append(min(1.0, float(cpu[-1]) / (60.0 * budget)) if done else 0.0)
        return sum(shares) / len(shares) if shares else 0.0

    def fraction(self) -> float:
        """The fraction of this call's work done, each group weighted by its cost: episodes played of
        those planned, or the CPU time spent of a CPU budget where that is further along."""
        total = sum(g.cost for g in self.groups) or 1.0
        done = 0.0
        for g in self.groups:
            planned = sum(s.config.episodes for s in g.runs) - self.start_episodes[id(g)]
            played = self._episodes(g) - self.start_episodes[id(g)]
            by_episodes = min(1.0, played / planned) if planned > 0 else 1.0
            done += g.cost * max(by_episodes, self.cpu_fraction(g))
        return done / total

    def _clock(self) -> str:
        elapsed = time.perf_counter() - self.t0
        frac = self.fraction()
        eta = f", ETA {_hms(elapsed * (1 - frac) / frac)}" if 0 < frac < 1 else ""
        return f"{self.done_runs}/{self.total_runs} runs done, {_hms(elapsed)} elapsed{eta}"

    def finished(self, group: Group, outcome: tuple[float, str | None]) -> None:
        """Say that ``group`` ended with ``outcome`` (seconds, error), and the error of a failed one."""
        seconds, error = outcome
        status = outcome_status(group, error)
        self.done_runs += len(group.runs)
        self.log(f"  [{self._clock()}] {group.label}: {status} in {seconds:.1f}s")
        if error and status != INTERRUPTED:
            self.log(error)

    def tick(self, running: Iterable[Group]) -> None:
        now = time.perf_counter()
        if now - self.last < self.every:
            return
        self.last = now
        parts = []
        for g in running:  # the groups a worker has started (a queued one has not written metrics.csv yet)
            if (g.runs[0].out / "metrics.csv").exists():
                parts.append(f"{g.label} at episode {self._episodes(g) // len(g.runs)}/{g.runs[0].config.episodes}")
        if parts:
            self.log(f"  [{self._clock()}] training: " + "; ".join(parts))


def _hms(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}" if seconds >= 3600 else \
        f"{seconds // 60}:{seconds % 60:02d}"
