"""Run directories in train()'s layout with metrics chosen by the test, for the report's statistics.

Each value given is written twice: as episode e of metrics.csv (the training returns) and as
evaluation e of eval.csv against the shared trained prey (after e episodes), which the
statistics read; an evaluation against fleeing prey of half that value is written beside it.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from pursuit_marl.experiments.judging.run_statistics import load_figure
from pursuit_marl.experiments.specs.figures import FIGURES
from pursuit_marl.experiments.judging.verdicts import evaluate_figure
from pursuit_marl.training.evaluation import eval_columns
from pursuit_marl.training.metrics import metric_columns


def write_run(d: Path, team: np.ndarray, per_agent_share: np.ndarray | None = None, seed: int = 0,
              n_predators: int = 8, max_steps: int = 400, finished: bool = True, captures=None, hits=None,
              num_envs: int = 1, cpu_seconds_per_episode: float | None = None, config: dict | None = None,
              machine: dict | None = None) -> None:
    """A run whose episode e has team return ``team[e]``, split between the predators by
    ``per_agent_share`` (one share vector, or one per episode), ``captures[e]`` captures and
    ``hits[e]`` hits by one predator (hits_k1; zero when not given); with
    ``cpu_seconds_per_episode`` a ``cpu_time`` column is written; ``machine`` goes into summary.json."""
    d.mkdir(parents=True)
    n = len(team)
    share = np.full(n_predators, 1 / n_predators) if per_agent_share is None else np.asarray(per_agent_share)
    captures = np.zeros(n) if captures is None else np.asarray(captures, dtype=float)
    hits = np.zeros(n) if hits is None else np.asarray(hits, dtype=float)
    cols = metric_columns(n_predators) + (["cpu_time"] if cpu_seconds_per_episode is not None else [])
    with open(d / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for ep, t in enumerate(team):
            s = share[ep] if share.ndim == 2 else share
            row = {"episode": ep, "step": (ep + 1) * max_steps * num_envs, "team_return": t, "captures": captures[ep],
                   "epsilon": 0.1, "loss": 0.0, "steps_per_second": 1.0, "wall_time": float(ep),
                   **{f"return_predator_{i}": t * s[i] for i in range(n_predators)},
                   **{f"hits_k{k}": 0 for k in range(1, 9)}, "hits_k1": hits[ep]}
            if cpu_seconds_per_episode is not None:
                row["cpu_time"] = (ep + 1) * cpu_seconds_per_episode
            w.writerow([row.get(c, 0.0) for c in cols])
    ecols = eval_columns(n_predators)
    with open(d / "eval.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(ecols)
        for ep, t in enumerate(team):
            s = share[ep] if share.ndim == 2 else share
            for opponent, scale in (("trained", 1.0), ("flee", 0.5)):
                row = {"episode": ep, "games_trained": ep * num_envs, "opponent": opponent, "team_return": scale * t,
                       "captures": scale * captures[ep], "hits": scale * hits[ep], "games": 128, "cpu_time": 0.1,
                       **{f"return_predator_{i}": scale * t * s[i] for i in range(n_predators)}}
                w.writerow([row[c] for c in ecols])
    cfg = {"seed": seed, "episodes": n, "num_envs": num_envs, "env": {"max_steps": max_steps}, **(config or {})}
    (d / "config.json").write_text(json.dumps(cfg))
    if finished:
        (d / "summary.json").write_text(json.dumps({"episodes": n, "wall_time": 1.0, "cpu_time": 10.0,
                                                     "eval_cpu_time": 1.0, **({"machine": machine} if machine else {})}))


def curve(n: int, start: float, end: float, noise: float, rng: np.random.Generator) -> np.ndarray:
    """A straight rise from start to end over n episodes, with Gaussian noise."""
    return np.linspace(start, end, n) + rng.normal(0, noise, n)


def settle(n: int, start: float, end: float, noise: float, rng: np.random.Generator) -> np.ndarray:
    """A straight rise from start to end over the first half of n episodes, then level at end (a run that has
    plateaued by the second half, as the plateau test asks), with Gaussian noise."""
    half = n // 2
    return np.concatenate([np.linspace(start, end, half), np.full(n - half, float(end))]) + rng.normal(0, noise, n)


def fig11_verdicts(root: Path, dueling: float, others: float, noise: float, evaluations: int, rng_seed: int,
                   seeds: int = 5) -> dict[str, list[str]]:
    """fig11's runs with level curves (duelling DQN at ``dueling``, the other variants at ``others``, each point
    with Gaussian noise), written under ``root``: the verdicts of each of fig11's claims on them, by its quote."""
    rng = np.random.default_rng(rng_seed)
    for seed in range(seeds):
        for v in FIGURES["fig11"].variants:
            level = dueling if v.name == "dueling_dqn" else others
            y = np.full(evaluations, level) + rng.normal(0, noise, evaluations)
            write_run(root / "fig11" / v.name / f"seed{seed}", y, seed=seed)
    return {c.quote: [r.verdict for r in rs] for c, rs in evaluate_figure(FIGURES["fig11"], load_figure(root, "fig11"))}
