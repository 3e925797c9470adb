"""The reference teams of a results tree: what the scripted greedy and random predators score against
each run's shared prey, on the very games its ε=0 evaluations play.

A learned team's return means little alone: 23 points per game is good against prey that greedy
hunters catch 30 points' worth of, and poor against prey they score 370 against. So for every prey
seed and every world the tree's runs are evaluated in, the step :func:`write_references` plays the
scripted greedy and random predators against that trained prey on the evaluation games
(``training.evaluation.scripted_references``: seeds ``EVAL_SEED ..``, ``eval_games`` of them) and
writes ``<results>/prey/<world>/seed<k>/references.json``. The report only reads these files
(:func:`reference_of`), so it rebuilds byte for byte from the committed tree.

The step is deterministic (scripted predators, frozen prey, fixed seeds) and resumable: each file is
rewritten after every world it gains, and a world already in it is not played again.
``pursuit-marl reproduce FIGURE --references-only --out RESULTS`` runs it for a tree's runs; every
``reproduce`` runs it after training.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Callable

from ...env import PursuitConfig
from ...training.checkpoint import write_atomic_text
from ..specs.shared_prey import PREY_FIGURE, prey_world

REFERENCES_FILE = "references.json"
TEAMS = ("greedy", "random")


def _world_key(world: dict) -> str:
    """A world's settings as one canonical string (JSON, keys sorted), to match a run's world to an entry; a field
    that an older file leaves out takes its default (a world field is added with the default that keeps the
    rules as they were)."""
    try:
        world = PursuitConfig.from_dict(world).to_dict()
    except (TypeError, ValueError):  # not a world this version knows: matched as written
        pass
    return json.dumps(world, sort_keys=True)


def eval_world(config: dict) -> dict | None:
    """The settings of the world a run (its config.json) is evaluated in, as JSON would give them; None for a
    config with no preset this version knows (a config of another kind)."""
    if config.get("preset") is None:
        return None
    try:
        return json.loads(json.dumps(PursuitConfig.preset(config["preset"], **dict(config.get("env") or {})).to_dict()))
    except (TypeError, ValueError, KeyError):
        return None


def run_reference_key(results: Path, config: dict) -> tuple[Path, dict, int] | None:
    """(prey directory, evaluation world's settings, games) of a run's references, from its config.json;
    None for a run with no trained prey to be evaluated against, or no world this version knows."""
    world = eval_world(config)
    if world is None or not (config.get("prey_checkpoint") or config.get("eval_prey")):
        return None
    name = prey_world(config["preset"], dict(config.get("env") or {}))[0]
    prey_dir = Path(results) / PREY_FIGURE / name / f"seed{int(config.get('seed', 0))}"
    return prey_dir, world, int(config.get("eval_games", 0))


def read_references(prey_dir: Path) -> list[dict]:
    """The entries of a prey seed's references.json (none if it has no file)."""
    path = Path(prey_dir) / REFERENCES_FILE
    if not path.is_file():
        return []
    return json.loads(path.read_text())["entries"]


def reference_of(results: Path, config: dict, cache: dict | None = None) -> dict[str, dict[str, float]] | None:
    """{"greedy": row, "random": row} for a run (rows as eval.csv's: team_return, captures, hits, ...), or
    None where the tree holds none for its prey, world and games. ``cache``: prey directory -> entries."""
    key = run_reference_key(results, config)
    if key is None:
        return None
    prey_dir, world, games = key
    entries = cache.setdefault(prey_dir, read_references(prey_dir)) if cache is not None else read_references(prey_dir)
    for e in entries:
        if e["games"] == games and _world_key(e["world"]) == _world_key(world):
            return {team: e[team] for team in TEAMS}
    return None


def needed(results: Path, figures: list[str]) -> dict[Path, list[tuple[dict, int]]]:
    """prey directory -> the (world, games) its runs in ``figures`` are evaluated on, from their config.json."""
    out: dict[Path, list[tuple[dict, int]]] = {}
    for figure in figures:
        for config_path in sorted((Path(results) / figure).glob("*/seed*/config.json")):
            key = run_reference_key(results, json.loads(config_path.read_text()))
            if key is None or not (key[0] / "config.json").is_file():
                continue
            prey_dir, world, games = key
            if (world, games) not in out.setdefault(prey_dir, []):
                out[prey_dir].append((world, games))
    return out


def write_references(results: str | Path, figures: list[str],
                     log: Callable[[str], None] | None = None) -> list[Path]:
    """Play the reference teams for every prey seed and world the runs of ``figures`` need and that its
    references.json lacks; returns the files written. Resumable: each file is written after each world."""
    from ...training.evaluation import EVAL_SEED, scripted_references

    log = log or (lambda text: print(text, file=sys.stderr))
    written = []
    for prey_dir, worlds in sorted(needed(Path(results), figures).items()):
        entries = read_references(prey_dir)
        have = {(_world_key(e["world"]), e["games"]) for e in entries}
        missing = [(w, g) for w, g in worlds if (_world_key(w), g) not in have]
        for world, games in missing:
            rows = scripted_references(prey_dir, PursuitConfig.from_dict(world), games)
            entries.append({"world": world, "games": games, "first_seed": EVAL_SEED, **rows})
            entries.sort(key=lambda e: (_world_key(e["world"]), e["games"]))
            write_atomic_text(prey_dir / REFERENCES_FILE, json.dumps({"entries": entries}, indent=1) + "\n")
            log(f"references: {prey_dir} ({world.get('reward_mode')} reward, {world.get('num_obstacles')} obstacles, "
                f"{games} games): greedy {rows['greedy']['team_return']:.3g}, random {rows['random']['team_return']:.3g}")
        if missing:
            written.append(prey_dir / REFERENCES_FILE)
    return written
