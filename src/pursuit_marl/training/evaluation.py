"""Evaluating teams: play at ε=0 (or a run's recorded evaluation policy) on fixed games against fixed
opponents, and compare two teams on the same games.

One rule for every use: a team is judged frozen (learned teams play their recorded evaluation
policy: greedily unless the run's ``eval_epsilon`` says otherwise), on games whose seeds are fixed,
against an opponent that is the same for every side compared.

- :func:`play_fixed_games` and :func:`summarise`: K games (seeds seed .. seed+K-1) of one
  predator team against one prey team, with their means and 95% CIs (``evaluate``, the demo,
  and :func:`check_prey`, which shows trained prey worth hunting).
- :func:`compare_teams` (and :func:`compare_games` on games already played): two teams of one
  side on the same games against the same opponent, paired game by game: a
  :class:`TeamComparison` with both teams' games, the paired difference and its 95% CI, and
  whether the first beats the second (``evaluate``, benchmarks/final_vs_greedy.py).
- :func:`scripted_references`: the scripted greedy and random predators on an Evaluator's games against
  one trained prey: what competent and what aimless hunting score there (experiments/running/reference_teams.py).
- :class:`Evaluator`: during training, before the first episode and at ``eval_points`` evenly
  spaced points of every run, the run's predators (a copy of their networks) play
  ``eval_games`` fixed games against the run's shared trained prey and against scripted
  fleeing prey; one row per opponent goes to ``eval.csv``. It plays in worlds and with learners
  of its own, so it draws on no training random stream: a run trains the same with or without
  its evaluations, and a run group's evaluations are each run's alone.
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import torch

from ..env import PursuitConfig, PursuitEnv
from ..env.config import NUM_MOVE_ACTIONS
from .captures import CaptureWatch, capture_summary
from .hybrids import blind_predators
from .metrics import Difference, contribution_shares, cooperative_capability, mean_ci95, paired_difference
from .rollout import GameTotals, play_games
from .prey import CHECK_GAMES, CHECK_SEED, load_prey_into
from .rundir import load_run_config
from .teams import LearningTeam, ScriptedTeam, Team, WrappedTeam, build_prey_team, make_learner

#: Evaluation games are seeds EVAL_SEED .. EVAL_SEED + eval_games - 1 in every run: the same games for
#: every variant and seed (apart from every training seed, which stay below 2**31 - worlds).
EVAL_SEED = 2**31 - 2**20
#: The opponents of the evaluations during training: the run's shared trained prey, scripted fleeing prey.
EVAL_OPPONENTS = ("trained", "flee")
STAY = 0  # the predators' action 0; the attacks come after the NUM_MOVE_ACTIONS moves


class _WatchedPredators(WrappedTeam):
    """A predator team as it plays its fixed games, counting the steps of each world's first game in which a
    predator sees no prey, and among them those in which it does not move (stays, or attacks an empty cell)
    and those in which it attacks: how the team searches when it sees nothing."""

    def __init__(self, team: Team, world: PursuitConfig, num_envs: int, device):
        super().__init__(team)
        self.blind, self.idle, self.attacks = (torch.zeros((), dtype=torch.int64, device=device) for _ in range(3))
        self.playing: torch.Tensor | None = None  # worlds still in their first game
        self.captures = CaptureWatch(world, num_envs, device)  # and how the team captures (training/captures.py)

    def act(self, env, obs, epsilon, global_map):
        actions = self.inner.act(env, obs, epsilon, global_map)
        blind = blind_predators(obs)
        if self.playing is not None:
            blind &= self.playing[:, None]
        self.blind += blind.sum()
        self.idle += (blind & ((actions == STAY) | (actions >= NUM_MOVE_ACTIONS))).sum()
        self.attacks += (blind & (actions >= NUM_MOVE_ACTIONS)).sum()
        return actions

    def observe(self, obs, actions, res, global_map, next_global_map) -> None:
        super().observe(obs, actions, res, global_map, next_global_map)
        self.captures.add(res.info, self.playing)
        ended = res.terminated | res.truncated
        self.playing = ~ended if self.playing is None else self.playing & ~ended


def play_fixed_games(config: PursuitConfig, predators: Team, prey: Team, games: int, seed: int,
                     device: str = "cpu") -> dict[str, torch.Tensor]:
    """Play one game in each of ``games`` worlds (world e seeded ``seed + e``): per-world totals of each world's
    first game, and the predators' blind steps in them (``blind_steps``; ``idle_steps``: those where a predator
    did not move; ``attack_steps``: those where it attacked an empty cell), and how they captured (``capture_*``,
    training/captures.py). The teams play as they are (frozen learned teams their evaluation policy)."""
    env = PursuitEnv(config, num_envs=games, device=device, seed=seed)
    watched = _WatchedPredators(predators, config, games, env.device)
    totals = play_games(env, watched, prey, [seed + e for e in range(games)], epsilon=0.0, stop_when_done=True)
    return {"returns": totals.returns, "prey_returns": totals.prey_returns, "captures": totals.captures,
            "hits": totals.hits.sum(1), "hits_by_k": totals.hits, "steps": totals.steps,
            "blind_steps": watched.blind.cpu(), "idle_steps": watched.idle.cpu(), "attack_steps": watched.attacks.cpu(),
            **watched.captures.totals()}


def blind_shares(games: dict[str, torch.Tensor]) -> tuple[float, float]:
    """The idle (staying or attacking) and the attacking shares of the predators' blind steps (0 without any)."""
    blind = max(1, int(games["blind_steps"]))
    return int(games["idle_steps"]) / blind, int(games["attack_steps"]) / blind


def lower_median(values: Sequence[float]) -> float:
    """The median game: for an even number of games the lower of the two middle ones (a game that was played)."""
    return float(statistics.median_low(values)) if len(values) else float("nan")


def summarise(games: dict[str, torch.Tensor], world: PursuitConfig | None = None) -> dict:
    """Team return, hits, captures and the prey's return per game (means with 95% CIs), the median game, the
    predators' idle share when blind, P, each predator's share; with ``world``, the capture figures of
    training/captures.py (capture rate, steps to the first capture, hits by k, where the return comes from)."""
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
        "median_team_return": lower_median(team),
        "cooperative_capability_P": cooperative_capability(per_step),
        "contribution_shares": contribution_shares(returns.sum(0).tolist()),
    }
    if "hits" in games:
        out["hits_per_game"], out["hits_ci95"] = count("hits")
    if "blind_steps" in games:
        out["idle_when_blind"], out["attacks_when_blind"] = blind_shares(games)
    if world is not None and "capture_first" in games:
        out.update(capture_summary(games, world))
    return out


# ---------------------------------------------------------------------------- two teams on the same games


@dataclass(frozen=True)
class TeamGames:
    """One team's fixed games: per game, the return of the side it plays (the predators' team return, or the
    prey team's) and the captures; for predators the share of blind steps in which they did not move."""

    name: str
    side: str
    returns: tuple[float, ...]
    captures: tuple[int, ...]
    idle_when_blind: float | None = None
    attacks_when_blind: float | None = None
    played: dict = field(default_factory=dict, repr=False, compare=False)  # play_fixed_games' totals

    @classmethod
    def of(cls, name: str, side: str, played: dict[str, torch.Tensor]) -> "TeamGames":
        own = played["returns"].sum(1) if side == "predator" else played["prey_returns"]
        idle = blind_shares(played) if side == "predator" and "blind_steps" in played else (None, None)
        return cls(name, side, tuple(own.double().tolist()), tuple(played["captures"].tolist()), *idle, played)

    @property
    def mean(self) -> float:
        return math.fsum(self.returns) / len(self.returns)

    @property
    def median(self) -> float:
        return lower_median(self.returns)

    @property
    def captures_per_game(self) -> float:
        return sum(self.captures) / len(self.captures)

    def capture_figures(self, world: PursuitConfig) -> dict:
        """How the team captured (training/captures.py): rate, first capture, hits by k, where its return comes
        from; {} for games played without a capture watch."""
        return capture_summary(self.played, world) if "capture_first" in self.played else {}

    def to_dict(self) -> dict:
        return {"name": self.name, "mean": self.mean, "median": self.median, "captures_per_game":
                self.captures_per_game, "idle_when_blind": self.idle_when_blind,
                "attacks_when_blind": self.attacks_when_blind, "returns": list(self.returns),
                "captures": list(self.captures)}


@dataclass(frozen=True)
class TeamComparison:
    """Two teams of one side on the same fixed games against the same opponent, paired game by game."""

    a: TeamGames
    b: TeamGames
    difference: Difference  # a - b, per game, of the return
    seed: int  # the games are seeds seed .. seed + games - 1
    capture_difference: Difference | None = None  # a - b, per game, of the captures (predator teams)

    @property
    def games(self) -> int:
        return len(self.a.returns)

    @property
    def quantity(self) -> str:
        return "team return" if self.a.side == "predator" else "prey return"

    @property
    def beats(self) -> bool:
        """Whether a beats b on the return: the paired 95% CI of a - b lies above 0 and a's median game is above
        b's."""
        return self.difference.above_zero and self.a.median > self.b.median

    @property
    def beats_on_captures(self) -> bool:
        """Whether a beats b on captures per game: the paired 95% CI of a - b lies above 0 (the median game of a
        rare event is 0 on both sides; the capture rate says how often a game has one)."""
        return self.capture_difference is not None and self.capture_difference.above_zero

    def to_dict(self) -> dict:
        out = {"quantity": self.quantity, "games": self.games, "seed": self.seed, "a": self.a.to_dict(),
               "b": self.b.to_dict(), "difference": self.difference.mean,
               "difference_ci95": list(self.difference.ci95), "beats": self.beats}
        if self.capture_difference is not None:
            out.update(capture_difference=self.capture_difference.mean,
                       capture_difference_ci95=list(self.capture_difference.ci95),
                       beats_on_captures=self.beats_on_captures)
        return out

    def lines(self) -> list[str]:
        """The comparison in two lines: the paired difference with its CI, and the verdict with its two reasons."""
        a, b, d = self.a, self.b, self.difference
        lo, hi = d.ci95
        word = "better" if d.above_zero else "worse" if d.below_zero else "no clear difference"
        ci = "is" if d.above_zero else "is not"
        median = "is" if a.median > b.median else "is not"
        lines = [f"{a.name} - {b.name}: {d.mean:+.1f} {self.quantity} per game (95% CI {lo:+.1f}..{hi:+.1f}, paired "
                 f"on the same seeds): {word}",
                 f"{a.name} {'beats' if self.beats else 'does not beat'} {b.name} on the {self.quantity}: the paired "
                 f"CI {ci} above 0 and its median game ({a.median:.1f}) {median} above {b.name}'s ({b.median:.1f})"]
        c = self.capture_difference
        if c is not None:
            lines.append(f"{a.name} {'beats' if self.beats_on_captures else 'does not beat'} {b.name} on captures: "
                         f"{a.captures_per_game:.2f} against {b.captures_per_game:.2f} per game, difference "
                         f"{c.mean:+.2f} (95% CI {c.ci95[0]:+.2f}..{c.ci95[1]:+.2f}, paired)")
        return lines


def compare_games(a: TeamGames, b: TeamGames, seed: int) -> TeamComparison:
    """Two teams' games, played on the same seeds against the same opponent, compared game by game."""
    if a.side != b.side or len(a.returns) != len(b.returns):
        raise ValueError(f"compare teams of one side on the same games: {a.name} played {len(a.returns)} games "
                         f"as {a.side}, {b.name} {len(b.returns)} as {b.side}")
    captures = paired_difference(a.captures, b.captures) if a.side == "predator" else None
    return TeamComparison(a, b, paired_difference(a.returns, b.returns), seed, captures)


def play_team(world: PursuitConfig, name: str, team: Team, opponent: Team, games: int, seed: int,
              device: str = "cpu") -> TeamGames:
    """``team`` (either side) against ``opponent`` on the fixed games seed .. seed + games - 1."""
    predators, prey = (team, opponent) if team.side == "predator" else (opponent, team)
    return TeamGames.of(name, team.side, play_fixed_games(world, predators, prey, games, seed, device))


def compare_teams(world: PursuitConfig, team_a: Team, team_b: Team, opponent: Team, games: int, seed: int,
                  device: str = "cpu", names: tuple[str, str] = ("a", "b")) -> TeamComparison:
    """``team_a`` and ``team_b`` (two predator teams, or two prey teams) each against ``opponent`` on the same
    ``games`` fixed games (seeds seed .. seed + games - 1), compared game by game: does a beat b?"""
    if team_a.side != team_b.side or opponent.side == team_a.side:
        raise ValueError("compare two teams of one side against an opponent of the other side")
    return compare_games(play_team(world, names[0], team_a, opponent, games, seed, device),
                         play_team(world, names[1], team_b, opponent, games, seed, device), seed)


# ---------------------------------------------------------------------------- trained prey, checked


def check_prey(path: str | Path, world: PursuitConfig | None = None, games: int = CHECK_GAMES,
               seed: int = CHECK_SEED, device: str = "cpu") -> dict:
    """Trained prey checked: greedy and random predators against fleeing, random and the trained prey of
    ``path``, on the same ``games`` fixed games; per pairing the team return, hits and captures per game with
    95% CIs; and whether the trained prey are worth hunting (greedy predators score no more per game against
    them than against random prey)."""
    from .loaded_run import load_prey_run

    trained = load_prey_run(path, games, device, world)
    world = trained.world
    opponents = {"flee": ScriptedTeam("flee", "prey", world), "random": ScriptedTeam("random", "prey", world),
                 "trained": trained.side("prey")}
    table, per_game = {}, {}
    for hunters in ("greedy", "random"):
        for name, prey in opponents.items():
            played = play_fixed_games(world, ScriptedTeam(hunters, "predator", world), prey, games, seed, device)
            table[f"{hunters}_vs_{name}"] = summarise(played)
            per_game[(hunters, name)] = played["returns"].sum(1).tolist()
    diff = paired_difference(per_game[("greedy", "trained")], per_game[("greedy", "random")])
    greedy = table["greedy_vs_trained"]["team_return_mean"], table["greedy_vs_random"]["team_return_mean"]
    return {"world": world.to_dict(), "games": games, "seed": seed, "prey_seed": trained.config.seed, "table": table,
            "greedy_trained_minus_random": {"mean": diff.mean, "ci95": list(diff.ci95)},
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
    from .loaded_run import load_prey_run

    prey = load_prey_run(prey_path, games, device, world).side("prey")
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
    """The evaluations of a run group's predators during training (see the module docstring), played with the
    runs' evaluation policy (ε=0, or ``eval_epsilon``).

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
        self.predators.play_epsilon = config.eval_epsilon  # the run's recorded evaluation policy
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

