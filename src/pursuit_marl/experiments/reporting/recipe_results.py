"""The report's section beyond the paper: the project's recipe against the paper's method, one shared network,
the scripted greedy and random teams, on the paper's worlds at equal CPU.

It reads only committed files: the judged final checkpoints that ``benchmarks/recipe_runs.py`` writes
(``<recipe root>/<world>/judged.json`` for the recipe, ``<world>/baselines/<method>/judged.json`` for the
others), each a list per seed of every team's mean and median game on the same fixed games against each
opponent, with the paired difference to greedy. The recipe root is the ``recipe`` folder beside the results
tree (results/recipe beside results/quick); a tree without one has no such section.
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

from ..judging.inference import range_ci95
from .markdown import ci, fmt

METHODS = (("recipe", "the project's recipe (`train --recipe team-hunt`)"),
           ("paper", "the paper's method (distributed duelling DQN)"),
           ("shared", "one shared network (centralised duelling DQN)"))
OPPONENTS = (("trained", "the world's shared trained prey (each run's seed)"), ("flee", "scripted fleeing prey"),
             ("held_out", "a trained prey the run never met (seed + 5)"))


def recipe_root(results: Path) -> Path:
    return Path(results).parent / "recipe"


def _recipe_worlds(root: Path) -> list[str]:
    """The worlds with a judged.json of recipe runs under ``root``, sorted."""
    return sorted(p.name for p in root.iterdir() if (p / "judged.json").is_file()) if root.is_dir() else []


def _judged(root: Path, world: str, method: str) -> dict | None:
    path = root / world / ("judged.json" if method == "recipe" else f"baselines/{method}/judged.json")
    return json.loads(path.read_text()) if path.is_file() else None


def _row(label: str, rows: list[dict], key: str) -> str:
    """One team's line: its mean over seeds with the CI across seeds, median game (median over seeds), and its
    share of greedy's return."""
    means = [r[key] for r in rows]
    medians = [r[f"{key}_median"] for r in rows]
    greedy = [r["greedy"] for r in rows]
    share = math.fsum(means) / math.fsum(greedy) if math.fsum(greedy) else float("nan")
    beats = f"{sum(r['beats_greedy'] for r in rows)} of {len(rows)}" if key == "learned" else "-"
    cpu = _cpu_cell(rows) if key == "learned" else "-"
    return (f"| {label} | {cpu} | {ci(range_ci95(means))} | {fmt(statistics.median(medians))} | {fmt(100 * share)}% "
            f"| {beats} |")


def _machine_label(machine: dict | None) -> str:
    """The machine a run recorded (summary.json's ``machine``), as much of it as sets a CPU-minute's worth."""
    if not machine:
        return "machine not recorded"
    arithmetic = f", bfloat16 {machine['bfloat16']}" if machine.get("bfloat16") else ""
    return f"{machine.get('cpu', 'CPU not recorded')}, {machine.get('cores', '?')} cores{arithmetic}"


def _cpu_cell(rows: list[dict]) -> str:
    """The median CPU-minutes per seed; where the seeds ran on machines of different speed, per machine, with
    the seeds and the episodes each played (a CPU-minute buys different work on each: docs/benchmarks.md)."""
    by_machine: dict[str, list[dict]] = {}
    for r in rows:
        by_machine.setdefault(_machine_label(r.get("machine")), []).append(r)
    if len(by_machine) == 1:
        return fmt(statistics.median(r["cpu_minutes"] for r in rows))
    parts = []
    for label, group in by_machine.items():
        episodes = sorted(r["episodes"] for r in group)
        played = f"{episodes[0]}" if episodes[0] == episodes[-1] else f"{episodes[0]}-{episodes[-1]}"
        seeds = f"seed{'s' if len(group) > 1 else ''} {', '.join(str(r['seed']) for r in group)}"
        parts.append(f"{fmt(statistics.median(r['cpu_minutes'] for r in group))} ({seeds}: {label}; {played} episodes)")
    return "; ".join(parts)


def _world_table(root: Path, world: str) -> list[str]:
    judged = {m: _judged(root, world, m) for m, _ in METHODS}
    if judged["recipe"] is None:
        return []
    lines = [f"### {world}", ""]
    for opponent, name in OPPONENTS:
        have = {m: [j[opponent] for j in judged[m]["judged"] if opponent in j] for m, _ in METHODS if judged[m]}
        if not have.get("recipe"):
            continue
        seeds = sorted(r["seed"] for r in have["recipe"])
        games = judged["recipe"]["games"]
        lines += [f"Against {name}, {games} fixed games per seed (recipe seeds {', '.join(map(str, seeds))}):", "",
                  "| team | CPU-minutes per seed (median) | mean return per game [95% CI across seeds] | median game "
                  "(median over seeds) | share of greedy's return | seeds that beat greedy |", "|---|---|---|---|---|---|"]
        lines += [_row(label, have[m], "learned") for m, label in METHODS if have.get(m)]
        lines += [_row("scripted greedy predators", have["recipe"], "greedy"),
                  _row("random predators", have["recipe"], "random"), ""]
    return lines + _fewer_seeds(judged)


def _fewer_seeds(judged: dict) -> list[str]:
    """A plain line where a baseline has fewer seeds than the recipe (the count every comparison here fixes)."""
    n = len(judged["recipe"]["judged"])
    short = [(label.split(" (")[0], len(judged[m]["judged"])) for m, label in METHODS[1:]
             if judged[m] and len(judged[m]["judged"]) < n]
    if not short:
        return []
    return [f"**Fewer seeds:** {'; '.join(f'{label}: {k} seeds' for label, k in short)}, where the recipe has {n} and "
            f"the rule fixes {n}: the other seeds were not trained (each costs about the recipe's CPU time, and the "
            f"machine's CPU went to other work). Their counts above are of those seeds only: \"0 of 3\" is not "
            f"\"0 of {n}\".", ""]


def recipe_markdown(results: Path) -> list[str]:
    """The section, or nothing where the tree has no recipe runs beside it."""
    root = recipe_root(results)
    worlds = _recipe_worlds(root)
    if not worlds:
        return []
    lines = ["# Beyond the paper: the project's recipe against the greedy team", "",
             "Not a claim of the paper. The paper's method at this budget loses to the scripted greedy team; the "
             "project's recipe (training/recipes.py: one shared network, the team's sightings and coverage in its "
             "features (the predators share what they see: communication within the team, which the paper's "
             "predators do not have, is this world's choice), shaping toward the prey and the search during "
             "training, opponents half trained and half fleeing prey) is judged the same way: each run's final "
             "checkpoint, playing as it ships, on the same fixed games as greedy, against the same opponent. A seed "
             "beats greedy when the paired 95% CI of (learned - greedy) lies above 0 and its median game is above "
             "greedy's. The paper's method and the shared network train on the world's quick schedule for about "
             "the recipe's CPU time (the tables give each one's). Data: "
             f"`{root.as_posix()}/<world>/judged.json` (benchmarks/recipe_runs.py).", ""]
    for world in worlds:
        lines += _world_table(root, world) + _capture_table(root, world)
    return lines + _capture_recipe_markdown(Path(results).parent / "recipe-capture")


def _capture_recipe_markdown(root: Path) -> list[str]:
    """The capture recipe's judged runs (results/recipe-capture/<world>/judged.json), where committed."""
    worlds = _recipe_worlds(root)
    if not worlds:
        return []
    lines = ["## The capture recipe (`train --recipe team-capture`)", "",
             "Beyond the paper: team-hunt's network, features and opponents, a reward that pays captures only "
             "(the paper's sparse reward without its move penalty), and the scripted capture team playing half of "
             "its worlds while it learns, its moves stored in the replay and learned with DQfD's large-margin loss "
             "(training/recipes.py). Its final "
             "checkpoints judged the same way, beside greedy and the capture team:", ""]
    for world in worlds:
        lines += [f"### {world}", ""] + _capture_table(root, world, (("judged.json", CAPTURE_FILES[0][1]),),
                                                       "the capture recipe (team-capture)")
    return lines

# ---------------------------------------------------------------------------- how the recipe's return is earned
CAPTURE_FILES = (("judged-captures.json", "the paper's capture rule"),
                 ("judged-captures-walls.json", "the walls-count capture rule (beyond the paper)"))
CAPTURE_TEAMS = (("learned", "the recipe (team-hunt)"), ("greedy", "scripted greedy predators"),
                 ("capture", "the scripted capture team"))


def _captures_judged(root: Path, world: str, name: str) -> dict | None:
    path = root / world / name
    return json.loads(path.read_text()) if path.is_file() else None


def _capture_cells(rows: list[dict], team: str) -> str:
    """A team's captures per game (median over seeds, and their range), capture rate and held share."""
    captures = [r[f"{team}_captures"] for r in rows]
    rate = [r[f"{team}_capture_rate"] for r in rows]
    held = [r[f"{team}_held_where_uncapturable"] for r in rows]
    return (f"{fmt(statistics.median(captures))} ({fmt(min(captures))}-{fmt(max(captures))}) | "
            f"{fmt(100 * statistics.median(rate))}% | {fmt(100 * statistics.median(held))}%")


def _capture_table(root: Path, world: str, files=CAPTURE_FILES, learned: str = CAPTURE_TEAMS[0][1]) -> list[str]:
    """How a recipe's return is earned, beside greedy and the scripted capture team: per capture rule (``files``)
    and opponent, captures per game, the capture rate and the share of the hit reward earned where no capture was
    possible (training/captures.py); ``learned``: the recipe's name in the table."""
    lines = []
    teams = ((CAPTURE_TEAMS[0][0], learned),) + CAPTURE_TEAMS[1:]
    for name, rule in files:
        judged = _captures_judged(root, world, name)
        if judged is None:
            continue
        lines += [f"How its return is earned, under {rule}: {judged['games']} fixed games per seed (seeds from "
                  f"{judged['games_seed']}), `{(root / world / name).as_posix()}` (`pursuit-marl judge`):", "",
                  "| opponent | team | captures per game, median over seeds (range) | capture rate (median) | hit "
                  "reward earned where fewer than the threshold can strike, no capture under the paper's rule "
                  "(median) | seeds that beat the capture team on captures |", "|---|---|---|---|---|---|"]
        for opponent, label in OPPONENTS:
            rows = [j[opponent] for j in judged["judged"] if opponent in j]
            for team, team_label in teams if rows else ():
                beats = (f"{sum(r['beats_capture_on_captures'] for r in rows)} of {len(rows)}" if team == "learned"
                         else "-")
                lines.append(f"| {label} | {team_label} | {_capture_cells(rows, team)} | {beats} |")
        lines.append("")
    return lines


def capture_findings(results: Path) -> tuple[str, ...]:
    """One finding line per world whose recipe runs were judged by captures: the team the graded reward trains
    holds the prey where no capture can happen, and does not capture; the scripted capture team does."""
    root = recipe_root(results)
    lines = []
    for world in _recipe_worlds(root):
        judged = _captures_judged(root, world, CAPTURE_FILES[0][0])
        if judged is None:
            continue
        parts = []
        for opponent, label in OPPONENTS:
            rows = [j[opponent] for j in judged["judged"] if opponent in j]
            if rows:
                med = lambda key: statistics.median(r[key] for r in rows)  # noqa: E731
                parts.append(f"against {label} it captures {fmt(med('learned_captures'))} prey per game (median over "
                             f"{len(rows)} seeds; greedy {fmt(med('greedy_captures'))}, the scripted capture team "
                             f"{fmt(med('capture_captures'))}), and earns {fmt(100 * med('learned_held_where_uncapturable'))}% "
                             f"of its hit reward on prey standing where no capture is possible")
        walls = _captures_judged(root, world, CAPTURE_FILES[1][0])
        flee = [j["flee"] for j in walls["judged"] if "flee" in j] if walls else []
        counted = (f"; judged under the walls-count rule (beyond the paper) the same checkpoints capture "
                   f"{fmt(statistics.median(r['learned_captures'] for r in flee))} fleeing prey per game: their hold "
                   f"is a capture there" if flee else "")
        lines.append(f"**Beyond the paper, {world}: under the paper's graded reward the best team found holds the prey "
                     f"rather than capture it.** The recipe's final checkpoints: {'; '.join(parts)} (a held prey pays "
                     f"9 a step, a capture 16 once){counted} (section \"Beyond the paper\").")
    return tuple(lines)


def recipe_findings(results: Path) -> tuple[str, ...]:
    """One finding line per world with recipe runs: how many seeds beat greedy against each opponent, at what CPU
    cost, beside the paper's method where its baseline runs are committed."""
    root = recipe_root(results)
    worlds = _recipe_worlds(root)
    lines = []
    for world in worlds:
        judged = {m: _judged(root, world, m) for m, _ in METHODS}
        parts = []
        for opponent, name in OPPONENTS:
            rows = {m: [j[opponent] for j in judged[m]["judged"] if opponent in j] for m, _ in METHODS if judged[m]}
            if rows.get("recipe"):
                others = [f"{label.split(' (')[0]}: {sum(r['beats_greedy'] for r in rows[m])} of {len(rows[m])}"
                          for m, label in METHODS[1:] if rows.get(m)]
                parts.append(f"{sum(r['beats_greedy'] for r in rows['recipe'])} of {len(rows['recipe'])} seeds against "
                             f"{name}" + (f" ({'; '.join(others)})" if others else ""))
        cpu = statistics.median(j["trained"]["cpu_minutes"] for j in judged["recipe"]["judged"] if "trained" in j)
        lines.append(f"**Beyond the paper, {world}: the project's recipe beats the scripted greedy team** at its final "
                     f"checkpoint (paired CI above 0 and median game above greedy's) in {', '.join(parts)}, "
                     f"after {fmt(cpu)} CPU-minutes per seed (section \"Beyond the paper\").")
    return tuple(lines) + capture_findings(results)
