"""Judging a trained run as a user would (``pursuit-marl judge``; benchmarks/recipe_runs.py and final_vs_greedy.py).

The run's final checkpoint plays as it ships (its recorded evaluation policy) on ``games`` fixed games (seeds
GAMES_SEED..: apart from training's, the evaluations' and the prey check's), beside the scripted greedy, capture
and random teams, against each opponent: scripted fleeing prey, the world's committed trained prey of the run's
seed (the one a recipe trains against) and a trained prey it never met (seed + HELD_OUT). Every team meets the
same opponent on the same games, and the learned team is compared game by game with greedy and with the
capture team, on the world's own return (the paired CI above 0 and the median game above) and on captures
per game (the paired CI above 0): one row per opponent, flat, as judged.json holds it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

from ..env import PursuitConfig
from .capture_team import scripted
from .evaluation import TeamComparison, TeamGames, compare_games, play_team
from .prey import committed_prey
from .teams import Team
from .loaded_run import load_prey_run, load_run

GAMES_SEED = 5 * 10**8
HELD_OUT = 5  # the held-out trained prey of run seed k: the world's committed prey seed k + 5
OPPONENTS = ("flee", "trained", "held_out")
OPPONENT_NAMES = {"flee": "fleeing prey", "trained": "the world's trained prey (the run's seed: trained against)",
                  "held_out": f"a trained prey it never met (seed + {HELD_OUT})", "random": "random prey"}
REFERENCES = ("greedy", "capture", "random")  # the scripted teams judged beside the learned one


def opponent(name: str, world: PursuitConfig, prey_dir: Path, seed: int, games: int) -> Team | None:
    """The prey team ``name`` ('flee', 'random', 'trained', 'held_out') of a run of seed ``seed``, the trained ones
    from ``prey_dir``/seed<k>, or None where there is no such trained prey."""
    if name in ("flee", "random"):
        return scripted(name, "prey", world)
    path = prey_dir / f"seed{seed + (HELD_OUT if name == 'held_out' else 0)}"
    return load_prey_run(path, games, world=world).prey if path.is_dir() else None


def judge_run(run_dir: str | Path, games: int = 1000, seed: int = GAMES_SEED,
              opponents: tuple[str, ...] = OPPONENTS, prey_dir: Path | None = None,
              extra: dict[str, Callable[[Team, PursuitConfig], Team]] | None = None,
              walls_count: bool = False, scripted_games: dict | None = None) -> dict[str, dict]:
    """The run's final checkpoint judged against each opponent (see the module docstring): opponent -> row.
    ``prey_dir``: the trained prey (default: the world's committed ones); ``extra``: more teams made from the
    learned one (name -> make(learned, world), e.g. a hybrid), judged and compared like it; ``walls_count``: in the
    run's world under the walls-count capture rule (capture_counts_walls) instead of its own. ``scripted_games``:
    a dict shared by the runs judged together, where the scripted teams' games are kept and read again wherever
    they are the same games (the same world, opponent, prey and seeds: fleeing prey, for every run)."""
    run_dir = Path(run_dir)
    run = load_run(run_dir, games, world={"capture_counts_walls": True} if walls_count else None)
    world = run.world
    prey_dir = committed_prey() / run.config.preset if prey_dir is None else Path(prey_dir)
    summary = json.loads((run_dir / "summary.json").read_text()) if (run_dir / "summary.json").is_file() else {}
    made = {name: make(run.predators, world) for name, make in (extra or {}).items()}
    teams = {"learned": run.predators, **made, **{name: scripted(name, "predator", world) for name in REFERENCES}}
    out = {}
    kept = {} if scripted_games is None else scripted_games
    for name in opponents:
        prey = opponent(name, world, prey_dir, run.config.seed, games)
        if prey is None:
            continue
        which = None if name == "flee" else (prey_dir.resolve(), run.config.seed, name)  # whose games these are
        played = {}
        for team, t in teams.items():
            key = (world, name, which, games, seed, team)
            if team in REFERENCES and key in kept:
                played[team] = kept[key]
                continue
            played[team] = play_team(world, team, t, prey, games, seed)
            if team in REFERENCES:
                kept[key] = played[team]
        out[name] = {"seed": run.config.seed, "cpu_minutes": summary.get("cpu_time", float("nan")) / 60,
                     "episodes": summary.get("episodes"), "machine": summary.get("machine"),
                     "games": games, "games_seed": seed,
                     "capture_rule": "walls count" if world.capture_counts_walls else "the paper's",
                     **judged_row(played, world, seed, judged=("learned", *made))}
    return out


def judged_row(played: dict[str, TeamGames], world: PursuitConfig, seed: int, judged=("learned",)) -> dict:
    """One opponent's figures: each team's mean, median game and capture figures, and each judged team (the
    learned one's keys unprefixed, another's prefixed by its name) against greedy and against the capture team,
    on the return and on captures."""
    row: dict = {}
    for name, games in played.items():
        figures = games.capture_figures(world)
        row.update({name: games.mean, f"{name}_median": games.median, f"{name}_captures": games.captures_per_game,
                    f"{name}_idle_when_blind": games.idle_when_blind,
                    f"{name}_attacks_when_blind": games.attacks_when_blind,
                    **{f"{name}_{key}": figures[key] for key in ("capture_rate", "capture_rate_ci95",
                                                                 "first_capture_median", "first_capture_mean",
                                                                 "first_capture_censored", "hits_by_k_per_game",
                                                                 "held_where_uncapturable", "held_below_threshold")}})
    for team in judged:
        for ref in ("greedy", "capture"):
            c: TeamComparison = compare_games(played[team], played[ref], seed)
            # the learned team against greedy keeps the names judged.json had
            head = "" if team == "learned" else f"{team}_"
            at = "" if ref == "greedy" else "capture_"
            row.update({f"{head}{at}difference": c.difference.mean,
                        f"{head}{at}difference_ci95": list(c.difference.ci95), f"{head}beats_{ref}": c.beats,
                        f"{head}{ref}_captures_difference": c.capture_difference.mean,
                        f"{head}{ref}_captures_difference_ci95": list(c.capture_difference.ci95),
                        f"{head}beats_{ref}_on_captures": c.beats_on_captures})
    return row


def judged_lines(world: str, method: str, judged: list[dict], games: int) -> list[str]:
    """The judged rows as a person reads them: per opponent a row per seed, then how many seeds beat greedy and
    the capture team, on the return and on captures."""
    lines = []
    for name in OPPONENT_NAMES:
        rows = [j[name] for j in judged if name in j]
        if not rows:
            continue
        lines += [f"{world}, {method}, final checkpoint against {OPPONENT_NAMES[name]}, {games} games "
                  f"(seeds {rows[0]['games_seed']}..), captures under {rows[0]['capture_rule']} rule",
                  "seed  cpu-min  episodes  learned (median)   greedy (median)  return difference [95% CI]   "
                  "captures/game learned, greedy, capture  capture rate learned, capture  held  idle when blind"]
        for r in rows:
            lo, hi = r["difference_ci95"]
            lines.append(f"{r['seed']:>4}  {r['cpu_minutes']:7.2f}  {r['episodes'] or 0:8d}  {r['learned']:7.1f} "
                         f"({r['learned_median']:6.1f})  {r['greedy']:6.1f} ({r['greedy_median']:5.1f})  "
                         f"{r['difference']:+8.1f} [{lo:+.1f}, {hi:+.1f}]  {r['learned_captures']:12.2f}, "
                         f"{r['greedy_captures']:.2f}, {r['capture_captures']:.2f}  {r['learned_capture_rate']:17.0%}, "
                         f"{r['capture_capture_rate']:.0%}  {r['learned_held_where_uncapturable']:5.0%}  "
                         f"{r['learned_idle_when_blind']:.0%}")
        count = lambda key: sum(r[key] for r in rows)  # noqa: E731
        lines += [f"{world} ({method}, against {OPPONENT_NAMES[name]}): of {len(rows)} seeds, "
                  f"{count('beats_greedy')} beat greedy on the return, {count('beats_greedy_on_captures')} on "
                  f"captures; {count('beats_capture')} beat the capture team on the return, "
                  f"{count('beats_capture_on_captures')} on captures", ""]
    return lines
