"""The committed evidence of the project's recipe: its runs on a paper world, and each final checkpoint judged.

Trains ``--method`` on ``--world`` for the seeds of ``--seeds`` (split into ``--workers`` run groups, one forked
process each, so that both cores work), keeps each run's final checkpoint only, then judges every final
checkpoint as a user would, with the library's judge (training/judge.py, ``pursuit-marl judge``): its predators
play as the run records on ``--games`` fixed games beside the scripted greedy, capture and random predators,
against scripted fleeing prey, the world's shared trained prey of the run's seed (results/quick/prey/<world>/
seed<k>, the prey the recipe trained against) and a trained prey it never met (seed k + 5: held out). Writes
``<out>/judged.json`` and prints one table per opponent: per seed the CPU-minutes and episodes, learned and greedy
mean and median, the paired difference with its 95% CI, captures per game of the learned, greedy and capture
teams, capture rates, the share of the return held where no capture was possible, and how often a predator that
sees no prey stays idle; then how many seeds beat greedy and the capture team, on the return and on captures.

Methods: ``recipe`` (``train --recipe team-hunt``: training/recipes.py), ``capture`` (``--recipe team-capture``),
and for the report's comparison at equal
CPU, ``paper`` (the paper's distributed duelling DQN) and ``shared`` (the same with one network shared by all
predators), each on the world's quick schedule (benchmarks/final_vs_greedy.py) and stopped at ``--cpu-minutes``.

    OMP_NUM_THREADS=1 python benchmarks/recipe_runs.py --world paper-15x15-4v1 --seeds 0,1,2,3,4 --workers 2 \\
        --out results/recipe/paper-15x15-4v1
    OMP_NUM_THREADS=1 python benchmarks/recipe_runs.py --method paper --cpu-minutes 7 --world paper-15x15-4v1 \\
        --seeds 0,1,2 --workers 2 --out results/recipe/paper-15x15-4v1/baselines/paper

Run again on the same ``--out``, it resumes unfinished runs and judges finished ones again.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import shutil
import sys
import tempfile
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))  # benchmarks/ is not a package: its helpers by path
from _smoke import parse_args as smoke_args  # noqa: E402
from final_vs_greedy import EPISODES_PER_CPU_MINUTE, run_configs  # noqa: E402
from pursuit_marl.errors import CheckpointError, ConfigError  # noqa: E402
from pursuit_marl.training.checkpoint import CHECKPOINTS_DIR  # noqa: E402
from pursuit_marl.training.config import TrainConfig  # noqa: E402
from pursuit_marl.training.run import train_group  # noqa: E402
from pursuit_marl.training.judge import GAMES_SEED, HELD_OUT, OPPONENTS, judge_run, judged_lines  # noqa: E402

METHODS = ("recipe", "capture", "paper", "shared")  # recipe: team-hunt; capture: team-capture
SMOKE = ["--world", "paper-15x15-4v1", "--seeds", "0", "--games", "4", "--set", "episodes=1", "--set", "num_envs=2",
         "--set", "updates_per_episode=1", "--set", "eval_points=0"]


def configs(method: str, world: str, seeds: list[int], cpu_minutes: float | None, overrides: dict) -> list[TrainConfig]:
    if method in ("recipe", "capture"):
        base = {"recipe": "team-hunt" if method == "recipe" else "team-capture", "preset": world, "progress": False,
                **overrides}
        if cpu_minutes:
            base["cpu_minutes"] = cpu_minutes
        return [TrainConfig.from_dict({**base, "seed": s}) for s in seeds]
    if not cpu_minutes:
        raise ConfigError(f"--method {method} trains to a CPU budget: give --cpu-minutes (the recipe's, for equal CPU)")
    episodes = max(1, round(EPISODES_PER_CPU_MINUTE.get(world, 25) * cpu_minutes * 1.5))  # the budget stops it
    mode = {"paper": "distributed", "shared": "centralised"}[method]
    return run_configs(world, seeds, cpu_minutes, episodes, {"mode": mode, "eval_points": 10, **overrides})


def train(configs_: list[TrainConfig], out: Path, workers: int) -> None:
    """Every run trained (resumed where begun), ``workers`` run groups at once, then only its final checkpoint kept."""
    groups = [configs_[i::workers] for i in range(min(workers, len(configs_)))]
    dirs = [[out / f"seed{c.seed}" for c in group] for group in groups]
    resume = [(d[0] / "config.json").exists() for d in dirs]
    context = multiprocessing.get_context("fork")
    processes = [context.Process(target=train_group, args=(g, d), kwargs={"resume": r})
                 for g, d, r in zip(groups, dirs, resume)]
    for p in processes:
        p.start()
    for p in processes:
        p.join()
    if any(p.exitcode for p in processes):
        raise CheckpointError(f"a run group ended with an error (exit codes {[p.exitcode for p in processes]}): "
                              f"run the same command again to resume")
    for run in (d for group in dirs for d in group):
        keep_final_checkpoint(run)


def keep_final_checkpoint(run: Path) -> None:
    """Only the newest checkpoint stays (what evaluate --run plays), and the run's lock file goes."""
    root = run / CHECKPOINTS_DIR
    latest = (root / "latest").read_text().strip()
    for child in root.iterdir():
        if child.is_dir() and child.name != latest:
            shutil.rmtree(child)
    (run / ".lock").unlink(missing_ok=True)


def markdown(world: str, method: str, judged: list[dict], games: int) -> list[str]:
    """The table of docs/benchmarks.md: one row per seed and opponent (fleeing prey, the trained prey of the run's
    seed), then a line per opponent with the seeds that beat greedy (the held-out trained prey's in that line
    only)."""
    short = {"flee": "fleeing", "trained": "trained (seed k)", "held_out": f"held-out trained (seed k + {HELD_OUT})"}
    lines = [f"| seed | CPU-min | episodes | prey | learned: mean (median game) | greedy: mean (median game) | "
             f"learned - greedy [95% CI] | captures per game, learned / greedy / capture team | capture rate, "
             f"learned / capture team | held where no capture was possible | idle when blind, learned / greedy |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    na = "n/a"  # judged files older than the capture figures
    for j in judged:
        for opponent in ("flee", "trained"):
            r = j.get(opponent)
            if r is not None:
                lines.append(f"| {r['seed']} | {r['cpu_minutes']:.2f} | {r['episodes']} | {short[opponent]} | "
                             f"{r['learned']:.1f} ({r['learned_median']:.0f}) | {r['greedy']:.1f} "
                             f"({r['greedy_median']:.0f}) | {r['difference']:+.1f} [{r['difference_ci95'][0]:+.1f}, "
                             f"{r['difference_ci95'][1]:+.1f}] | {r['learned_captures']:.2f} / "
                             f"{r['greedy_captures']:.2f} / {_fmt(r.get('capture_captures'), '.2f', na)} | "
                             f"{_fmt(r.get('learned_capture_rate'), '.0%', na)} / "
                             f"{_fmt(r.get('capture_capture_rate'), '.0%', na)} | "
                             f"{_fmt(r.get('learned_held_where_uncapturable'), '.1%', na)} | "
                             f"{r['learned_idle_when_blind']:.0%} / {r['greedy_idle_when_blind']:.0%} |")
    lines.append("")
    for opponent in OPPONENTS:
        rows = [j[opponent] for j in judged if opponent in j]
        if rows:
            extra = "" if opponent != "held_out" else " (" + "; ".join(
                f"seed {r['seed']}: {r['learned']:.0f} ({r['learned_median']:.0f}) against greedy's "
                f"{r['greedy']:.0f} ({r['greedy_median']:.0f})" for r in rows) + ")"
            captures = "" if "beats_capture_on_captures" not in rows[0] else (
                f"; on captures per game {sum(r['beats_greedy_on_captures'] for r in rows)} beat greedy and "
                f"{sum(r['beats_capture_on_captures'] for r in rows)} the scripted capture team")
            lines.append(f"- against {short[opponent]} prey: **{sum(r['beats_greedy'] for r in rows)} of {len(rows)} "
                         f"seeds beat greedy** on the return at the final checkpoint ({games} games){captures}{extra}")
    return lines


def _fmt(value, spec: str, missing: str) -> str:
    return missing if value is None else format(value, spec)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--method", choices=METHODS, default="recipe")
    p.add_argument("--world", default="paper-15x15-4v1", help="world preset (default paper-15x15-4v1)")
    p.add_argument("--seeds", default="0,1,2,3,4", help="seeds (default 0-4)")
    p.add_argument("--workers", type=int, default=2, help="run groups trained at once, one process each (default 2)")
    p.add_argument("--cpu-minutes", type=float, default=None, help="CPU budget per seed (paper, shared: needed)")
    p.add_argument("--games", type=int, default=1000, help="judged games per opponent (default 1000)")
    p.add_argument("--out", default=None, help="where the runs go (default results/recipe/<world>; with --smoke a "
                                               "temporary folder)")
    p.add_argument("--judge-only", action="store_true", help="judge the runs in --out again without training")
    p.add_argument("--markdown", action="store_true", help="print the tables of --out/judged.json as markdown, "
                                                          "without training or judging")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="a TrainConfig field (JSON value)")
    args = smoke_args(p, SMOKE, argv)
    try:
        if args.workers < 1 or args.games < 2:
            raise ConfigError("--workers must be >= 1 and --games >= 2")
        overrides = {k: json.loads(v) for k, _, v in (s.partition("=") for s in args.set)}
        seeds = [int(s) for s in args.seeds.split(",")]
        with tempfile.TemporaryDirectory() as scratch:
            out = Path(scratch if args.smoke else args.out or f"results/recipe/{args.world}")
            if args.markdown:
                saved = json.loads((out / "judged.json").read_text())
                print("\n".join(markdown(saved["world"], saved["method"], saved["judged"], saved["games"])))
                return 0
            if not args.judge_only:
                train(configs(args.method, args.world, seeds, args.cpu_minutes, overrides), out, args.workers)
            kept: dict = {}  # the scripted teams' games against fleeing prey: the same for every seed
            judged = [judge_run(out / f"seed{s}", args.games, GAMES_SEED, scripted_games=kept) for s in seeds]
            result = {"world": args.world, "method": args.method, "games": args.games, "games_seed": GAMES_SEED,
                      "judged": judged}
            (out / "judged.json").write_text(json.dumps(result, indent=1) + "\n")
    except (ConfigError, CheckpointError, ValueError, OSError) as err:
        print(f"recipe_runs: error: {err}", file=sys.stderr)
        return 2
    print("\n".join(judged_lines(args.world, args.method, judged, args.games)))
    return 0


if __name__ == "__main__":
    torch.set_num_threads(1)
    sys.exit(main())
