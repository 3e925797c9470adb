"""Evaluating predators: play at ε=0 on fixed games against fixed opponents.

Two uses, one rule: a team is judged playing greedily (epsilon 0), on games whose seeds are
fixed, against an opponent that is the same for every side compared.

- :func:`play_fixed_games` and :func:`summarise`: K games (seeds seed .. seed+K-1) of one
  predator team against one prey team, with their means and 95% CIs (``evaluate``, the demo,
  and :func:`check_prey`, which shows trained prey worth hunting).
- :func:`scripted_references`: the scripted greedy and random predators on an Evaluator's games against
  one trained prey: what competent and what aimless hunting score there (experiments/references.py).
- :class:`Evaluator`: during training, before the first episode and at ``eval_points`` evenly
  spaced points of every run, the run's predators (a copy of their networks) play
  ``eval_games`` fixed games against the run's shared trained prey and against scripted
  fleeing prey; one row per opponent goes to ``eval.csv``. It plays in worlds and with learners
  of its own, so it draws on no training random stream: a run trains the same with or without
  its evaluations, and a run group's evaluations are each run's alone.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Sequence

import torch

from ..env import PursuitConfig, PursuitEnv
from .metrics import contribution_shares, cooperative_capability, mean_ci95
from .rollout import GameTotals, play_games
from .prey import CHECK_GAMES, CHECK_SEED, load_prey_into
from .rundir import load_run_config
from .teams import LearningTeam, ScriptedTeam, Team, build_prey_team, load_prey_team, make_learner

#: Evaluation games are seeds EVAL_SEED .. EVAL_SEED + eval_games - 1 in every run: the same games for
#: every variant and seed (apart from every training seed, which stay below 2**31 - worlds).
EVAL_SEED = 2**31 - 2**20
#: The opponents of the evaluations during training: the run's shared trained prey, scripted fleeing prey.
EVAL_OPPONENTS = ("trained", "flee")


def play_fixed_games(config: PursuitConfig, predators: Team, prey: Team, games: int, seed: int,
                     device: str = "cpu") -> dict[str, torch.Tensor]:
    """Play one game in each of ``games`` worlds (world e seeded ``seed + e``); per-world totals of
    each world's first game (learned teams play greedily: epsilon 0)."""
    env = PursuitEnv(config, num_envs=games, device=device, seed=seed)
    totals = play_games(env, predators, prey, [seed + e for e in range(games)], epsilon=0.0, stop_when_done=True)
    return {"returns": totals.returns, "prey_returns": totals.prey_returns, "captures": totals.captures,
            "hits": totals.hits.sum(1), "steps": totals.steps}


def summarise(games: dict[str, torch.Tensor]) -> dict:
    """Team return, hits, captures and the prey's return per game (means with 95% CIs), P, each predator's share."""
    returns = games["returns"]
    team = returns.sum(1).tolist()
    mean, lo, hi = mean_ci95(team)

    def count(key: str) -> tuple[float, list[float]]:
        m, c_lo, c_hi = mean_ci95(games[key].double().tolist())
        return m, [max(0.0, c_lo), c_hi]  # a count: the interval of its mean does not reach below zero

    captures, captures_ci = count("captures")
    _, prey_lo, prey_hi = mean_ci95(games["prey_returns"].tolist())
    per_step = (returns.sum(0) / games["steps"].sum()).tolist()  # each agent's mean reward per step
    out = {
        "games": len(team),
        "team_return_mean": mean,
        "team_return_ci95": [lo, hi],
        "captures_per_game": captures,
        "captures_ci95": captures_ci,
        "prey_return_mean": float(games["prey_returns"].mean()),
        "prey_return_ci95": [prey_lo, prey_hi],
        "median_team_return": float(torch.tensor(team, dtype=torch.float64).median()) if team else float("nan"),
        "cooperative_capability_P": cooperative_capability(per_step),
        "contribution_shares": contribution_shares(returns.sum(0).tolist()),
    }
    if "hits" in games:
        out["hits_per_game"], out["hits_ci95"] = count("hits")
    return out


def check_prey(path: str | Path, world: PursuitConfig | None = None, games: int = CHECK_GAMES,
               seed: int = CHECK_SEED, device: str = "cpu") -> dict:
    """Trained prey checked: greedy and random predators against fleeing, random and the trained prey of
    ``path``, on the same ``games`` fixed games; per pairing the team return, hits and captures per game with
    95% CIs; and whether the trained prey are worth hunting (greedy predators score no more per game against
    them than against random prey)."""
    prey_run = load_run_config(path)
    world = world or prey_run.world()
    opponents = {"flee": ScriptedTeam("flee", "prey", world), "random": ScriptedTeam("random", "prey", world),
                 "trained": load_prey_team(path, world, [prey_run.seed], games, device)}
    table, per_game = {}, {}
    for hunters in ("greedy", "random"):
        for name, prey in opponents.items():
            played = play_fixed_games(world, ScriptedTeam(hunters, "predator", world), prey, games, seed, device)
            table[f"{hunters}_vs_{name}"] = summarise(played)
            per_game[(hunters, name)] = played["returns"].sum(1)
    diff = mean_ci95((per_game[("greedy", "trained")] - per_game[("greedy", "random")]).tolist())
    greedy = table["greedy_vs_trained"]["team_return_mean"], table["greedy_vs_random"]["team_return_mean"]
    return {"world": world.to_dict(), "games": games, "seed": seed, "prey_seed": prey_run.seed, "table": table,
            "greedy_trained_minus_random": {"mean": diff[0], "ci95": [diff[1], diff[2]]},
            "worth_hunting": bool(greedy[0] <= greedy[1])}


def evaluation_points(episodes: int, points: int) -> list[int]:
    """The episode counts after which a run of ``episodes`` is evaluated: 0 (before training) and
    ``points`` evenly spaced ones up to the end (none when ``points`` is 0)."""
    if points <= 0:
        return []
    return sorted({round(k * episodes / points) for k in range(points + 1)})


def evaluation_seeds(games: int) -> list[int]:
    """The seeds of a run's ``games`` evaluation games: the same for every run, variant and figure."""
    return [EVAL_SEED + e for e in range(games)]


def evaluation_row(totals: GameTotals, run: int, games: int) -> dict[str, float]:
    """Means over run ``run``'s ``games`` games of ``totals``, summed exactly (math.fsum): a run's row does
    not depend on the group it was played in."""
    sl = slice(run * games, (run + 1) * games)
    returns = totals.returns[sl].tolist()

    def mean(values) -> float:
        return math.fsum(values) / games

    row = {"team_return": mean(math.fsum(r) for r in returns), "captures": mean(totals.captures[sl].tolist()),
           "hits": mean(totals.hits[sl].sum(1).tolist())}
    row.update({f"return_predator_{i}": mean(r[i] for r in returns) for i in range(len(returns[0]))})
    return row


def scripted_references(prey_path: str | Path, world: PursuitConfig, games: int, device: str = "cpu"
                        ) -> dict[str, dict[str, float]]:
    """What competent and what aimless hunting score on a run's evaluation games: the scripted greedy and
    random predators against the trained prey of ``prey_path`` on the games an :class:`Evaluator` plays
    (seeds :func:`evaluation_seeds`, in a world of its own), one :func:`evaluation_row` each."""
    prey_run = load_run_config(prey_path)
    prey = load_prey_team(prey_path, world, [prey_run.seed], games, device)
    env = PursuitEnv(world, num_envs=games, device=device, seed=0)
    out = {}
    for hunters in ("greedy", "random"):
        totals = play_games(env, ScriptedTeam(hunters, "predator", world), prey, evaluation_seeds(games), epsilon=0.0,
                            stop_when_done=True)
        out[hunters] = evaluation_row(totals, 0, games)
    return out


def eval_columns(num_predators: int) -> list[str]:
    return (["episode", "games_trained", "opponent", "team_return", "captures", "hits"]
            + [f"return_predator_{i}" for i in range(num_predators)] + ["games", "cpu_time"])


class Evaluator:
    """The ε=0 evaluations of a run group's predators during training (see the module docstring).

    ``prey``: per run, the directory of its shared trained prey (an artifact or a prey run), or
    None where it has none (then it is evaluated against fleeing prey only).
    """

    def __init__(self, config, world: PursuitConfig, seeds: Sequence[int], prey: Sequence[str | None], device):
        self.S, self.games, self.world = len(seeds), config.eval_games, world
        self.points = set(evaluation_points(config.episodes, config.eval_points))
        self.num_envs = config.num_envs
        learner = make_learner(config.algo, config.learner_config(), world, "predator", device, seeds, self.games,
                               for_play=True)
        self.predators = LearningTeam("predator", learner, config)
        self.predators.frozen = True
        self.env = PursuitEnv(world, num_envs=self.S * self.games, device=device, seed=0)
        self.seeds = [s for _ in range(self.S) for s in evaluation_seeds(self.games)]
        self.opponents: dict[str, Team] = {}
        self.runs_with = {"flee": list(range(self.S))}
        with_prey = [r for r, p in enumerate(prey) if p]
        if with_prey:  # a run without trained prey plays another's in its worlds; its rows are not written
            team = build_prey_team(load_run_config(prey[with_prey[0]]), world, seeds, self.games, device)
            for r in range(self.S):
                load_prey_into(team, prey[r] or prey[with_prey[0]], r)
            team.frozen = True
            self.opponents["trained"] = team
            self.runs_with["trained"] = with_prey
        self.opponents["flee"] = ScriptedTeam("flee", "prey", world)
        self.cpu = 0.0  # CPU seconds spent evaluating, for the whole group

    def due(self, episodes_done: int) -> bool:
        return episodes_done in self.points

    def evaluate(self, predators: LearningTeam, episodes_done: int) -> list[list[dict]]:
        """Each run's rows (one per opponent) of an evaluation of ``predators`` after ``episodes_done`` episodes."""
        t0 = time.process_time()
        for r in range(self.S):
            self.predators.learner.load_state_dict(predators.learner.state_dict(r), r)
        rows: list[list[dict]] = [[] for _ in range(self.S)]
        totals = {name: play_games(self.env, self.predators, prey, self.seeds, epsilon=0.0, stop_when_done=True)
                  for name, prey in self.opponents.items()}
        cpu = (time.process_time() - t0) / self.S
        self.cpu += cpu * self.S
        for name in self.opponents:
            for r in self.runs_with[name]:
                rows[r].append({"episode": episodes_done, "games_trained": episodes_done * self.num_envs,
                                "opponent": name, **evaluation_row(totals[name], r, self.games), "games": self.games,
                                "cpu_time": cpu / len(self.opponents)})
        return rows

