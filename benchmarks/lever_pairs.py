"""A lever's effect, paired game by game: two sets of runs (a lever and its base, one run per seed in each) judged
at their final checkpoints on the same fixed games against the same opponents.

For each ``--pair NAME:LEVER_DIR:BASE_DIR`` (folders holding ``seed<k>`` run directories, as schedule_ab.py and
recipe_runs.py write them) and each seed of ``--seeds``, both final checkpoints play ``--games`` fixed games
(seeds 500000000..: final_vs_greedy's judged games) against scripted fleeing prey and against the world's shared
trained prey of that seed; per seed the lever's mean and median game, the base's, and the paired difference
(lever - base) with its 95% CI, then the difference pooled over the seeds' games; the same for the captures per
game (what a capture recipe is judged on). The LAST line is JSON.

    OMP_NUM_THREADS=1 python benchmarks/lever_pairs.py --seeds 0,1 \\
        --pair "sightings:runs/ab1/sight:runs/ab1/shared" --pair "shaping:runs/ab2/shape3:runs/ab1/sight"
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))  # benchmarks/ is not a package: its helpers by path
from _smoke import parse_args as smoke_args  # noqa: E402
from final_vs_greedy import GAMES_SEED  # noqa: E402
from pursuit_marl.errors import CheckpointError, ConfigError  # noqa: E402
from pursuit_marl.training.evaluation import compare_games, play_team  # noqa: E402
from pursuit_marl.training.metrics import paired_difference  # noqa: E402
from pursuit_marl.training.prey import committed_prey  # noqa: E402
from pursuit_marl.training.teams import ScriptedTeam  # noqa: E402
from pursuit_marl.training.loaded_run import load_prey_run, load_run  # noqa: E402

SMOKE = ["--games", "4", "--seeds", "0"]


def judge_pair(lever: Path, base: Path, seed: int, games: int) -> dict[str, dict]:
    a, b = load_run(lever / f"seed{seed}", games), load_run(base / f"seed{seed}", games)
    if a.config.preset != b.config.preset:
        raise ConfigError(f"{lever} and {base} train in different worlds ({a.config.preset}, {b.config.preset})")
    world = a.world
    out = {}
    for opponent in ("flee", "trained"):
        prey = (ScriptedTeam("flee", "prey", world) if opponent == "flee" else
                load_prey_run(committed_prey() / a.config.preset / f"seed{seed}", games, world=world).prey)
        # each team in its own world: a lever may add features (its world's options) that the base lacks
        played_a = play_team(world, "lever", a.predators, prey, games, GAMES_SEED)
        played_b = play_team(b.world, "base", b.predators, prey, games, GAMES_SEED)
        c = compare_games(played_a, played_b, GAMES_SEED)
        out[opponent] = {"seed": seed, "lever": c.a.mean, "lever_median": c.a.median, "base": c.b.mean,
                         "base_median": c.b.median, "difference": c.difference.mean,
                         "difference_ci95": list(c.difference.ci95), "lever_captures": c.a.captures_per_game,
                         "base_captures": c.b.captures_per_game, "captures_difference": c.capture_difference.mean,
                         "captures_difference_ci95": list(c.capture_difference.ci95),
                         "lever_returns": list(c.a.returns), "base_returns": list(c.b.returns),
                         "lever_capture_games": list(c.a.captures), "base_capture_games": list(c.b.captures)}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--pair", action="append", default=[], metavar="NAME:LEVER_DIR:BASE_DIR")
    p.add_argument("--seeds", default="0,1")
    p.add_argument("--games", type=int, default=500)
    args = smoke_args(p, SMOKE, argv)
    if args.smoke:
        return smoke()
    result = {}
    try:
        pairs = [text.split(":") for text in args.pair]
        if not pairs or any(len(pair) != 3 for pair in pairs):
            raise ConfigError("give --pair NAME:LEVER_DIR:BASE_DIR (repeat)")
        for name, lever, base in pairs:
            result[name] = [judge_pair(Path(lever), Path(base), int(s), args.games) for s in args.seeds.split(",")]
    except (ConfigError, CheckpointError, OSError) as err:
        print(f"lever_pairs: error: {err}", file=sys.stderr)
        return 2
    summary: dict[str, dict] = {}
    for name, seeds in result.items():
        summary[name] = {}
        for opponent in ("flee", "trained"):
            rows = [s[opponent] for s in seeds]
            pooled, caught = _pooled(rows, "returns"), _pooled(rows, "capture_games")
            per_seed = "; ".join(f"seed {r['seed']}: {r['lever']:.1f} ({r['lever_median']:.0f}) vs {r['base']:.1f} "
                                 f"({r['base_median']:.0f}), {_interval(r['difference'], r['difference_ci95'], '.1f')}"
                                 for r in rows)
            print(f"{name} against {opponent}: pooled {_interval(pooled.mean, pooled.ci95, '.1f')}; {per_seed}")
            per_seed = "; ".join(f"seed {r['seed']}: {r['lever_captures']:.2f} vs {r['base_captures']:.2f}, "
                                 f"{_interval(r['captures_difference'], r['captures_difference_ci95'], '.2f')}"
                                 for r in rows)
            print(f"{name} against {opponent}, captures per game: pooled {_interval(caught.mean, caught.ci95, '.2f')}; "
                  f"{per_seed}")
            kept = [{k: v for k, v in r.items() if not k.endswith(("_returns", "_games"))} for r in rows]
            summary[name][opponent] = {"pooled": pooled.mean, "pooled_ci95": list(pooled.ci95),
                                       "pooled_captures": caught.mean, "pooled_captures_ci95": list(caught.ci95),
                                       "seeds": kept}
    print(json.dumps(summary))
    return 0


def _pooled(rows: list[dict], games: str):
    """The lever's and the base's per-game ``games`` ('returns' or 'capture_games') of every seed, paired."""
    return paired_difference([x for r in rows for x in r[f"lever_{games}"]], [x for r in rows for x in r[f"base_{games}"]])


def _interval(mean: float, ci95, spec: str) -> str:
    return f"{mean:+{spec}} [{ci95[0]:+{spec}}, {ci95[1]:+{spec}}]"


def smoke() -> int:
    """Two one-episode runs of a tiny schedule, judged against each other on 4 games (what the tests run)."""
    from pursuit_marl.training.config import TrainConfig
    from pursuit_marl.training.run import train_group

    with tempfile.TemporaryDirectory() as scratch:
        dirs = []
        for name, mode in (("a", "centralised"), ("b", "distributed")):
            config = TrainConfig.of(preset="paper-15x15-4v1", mode=mode, episodes=1, num_envs=2, updates_per_episode=1,
                                    eval_points=0, progress=False)
            train_group([config], [Path(scratch) / name / "seed0"])
            dirs.append(str(Path(scratch) / name))
        return main(["--pair", f"smoke:{dirs[0]}:{dirs[1]}", "--seeds", "0", "--games", "4"])


if __name__ == "__main__":
    torch.set_num_threads(1)
    sys.exit(main())
