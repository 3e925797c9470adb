"""What a user gets when the run ends: the final checkpoint of the paper's method against the greedy team.

Trains distributed duelling DQN on one world for a fixed CPU budget per seed (``--cpu-minutes``; the
seeds of ``--seeds`` as one run group, each run's CPU time its share of the group's), then judges
**only the final checkpoint**: its predators play greedily on ``--games`` fixed games against the
opponents (``--prey``: scripted fleeing prey and the world's shared trained prey by default), and the
scripted greedy predators play the same games against the same opponent. Per seed it prints the CPU
minutes and episodes the run had, the learned team's and greedy's mean team return per game, the
paired difference with its 95% CI, both median games, the captures per game, and how often a predator
that sees no prey does not move (stays or attacks an empty cell: how the team searches; the attacks
among them in brackets), and the learned team again with greedy's random walk in place of its own
actions wherever a predator sees no prey (``WalkWhenBlind``: its return, its paired difference with
greedy's, its median game: how much of the gap is the search); then a verdict line
("K of S seeds beat greedy at the final checkpoint": the paired CI above 0 and the learned median
game above greedy's), for each opponent, and a last JSON line. Run again on the same ``--out``, it
resumes unfinished runs and judges finished ones again (another ``--prey``, more ``--games``).

    python benchmarks/final_vs_greedy.py --world paper-15x15-4v1 --cpu-minutes 5 --seeds 0,1,2,3,4
    python benchmarks/final_vs_greedy.py --world paper-20x20-8v2 --cpu-minutes 15 --prey flee,trained \\
        --prey-dir results/quick/prey/paper-20x20-8v2

The schedule is the quick budget's for that world (``schedule_of``: fig6's on paper-15x15-4v1, the
figures' on 20x20 and 30x30), its epsilon schedule stretched to ``--episodes`` (the run stops at its
CPU budget if that comes first); ``--set FIELD=VALUE`` changes any training setting (read as ``train``'s option for it reads its value:
``--set hidden=64,64 --set eps_points=0:1.0,100:0.05``) or world field (``--set max_steps=100``).
The judging is the library's (``training.evaluation.compare_teams``, the hybrid ``training.hybrids.WalkWhenBlind``):
for one run, ``pursuit-marl evaluate --run DIR --prey flee --hybrid walk_when_blind`` prints the same comparison.
``--smoke`` trains one tiny episode of one seed and judges it on 4 games (seconds: what the tests run).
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
from pursuit_marl.errors import CheckpointError, ConfigError  # noqa: E402
from pursuit_marl.experiments.specs.budgets import BUDGETS  # noqa: E402
from pursuit_marl.experiments.specs.figures import schedule_of  # noqa: E402
from pursuit_marl.training.config import TrainConfig  # noqa: E402
from pursuit_marl.training.hybrids import WalkWhenBlind  # noqa: E402
from pursuit_marl.training.prey import COMMITTED_PREY, committed_prey  # noqa: E402
from pursuit_marl.training.run import train_group  # noqa: E402
from pursuit_marl.training.config_options import train_settings  # noqa: E402
from pursuit_marl.training.judge import GAMES_SEED, judge_run  # noqa: E402

# Episodes the quick schedule of each world plays per CPU-minute on this project's 2-core machine with both
# cores busy (measured 2026-12-21: 32 on 15x15 in 64 worlds, 25 on 20x20 in 16; 23 and 15 with a third job
# sharing them), so that the epsilon schedule, stretched to the planned episodes, spans the CPU budget (the
# run stops at its budget if that comes first; on a quieter machine it ends its episodes first).
EPISODES_PER_CPU_MINUTE = {"paper-15x15-4v1": 32, "paper-20x20-8v2": 25}
PREY_NAMES = {"flee": "fleeing prey", "random": "random prey", "trained": "the world's trained prey"}
#: --smoke: one seed, one episode of 10-step games in 2 worlds, judged on 4 games against both opponents.
SMOKE = ["--world", "paper-15x15-4v1", "--cpu-minutes", "1", "--episodes", "1", "--seeds", "0", "--games", "4",
         "--prey", "flee,trained", "--set", "max_steps=10", "--set", "num_envs=2", "--set", "updates_per_episode=1"]


def run_configs(world: str, seeds: list[int], cpu_minutes: float, episodes: int, overrides: dict) -> list[TrainConfig]:
    figure = "fig6" if world == "paper-15x15-4v1" else None
    quick = BUDGETS["quick"]
    base = dict(preset=world, algo="dueling_dqn", mode="distributed", prey="flee", episodes=episodes,
                cpu_minutes=cpu_minutes, eps_scale=True, precision=quick.overrides["precision"], progress=False,
                checkpoint_every=max(1, episodes), eval_points=0, **schedule_of(quick, figure=figure))
    base.update(overrides)
    return [TrainConfig.from_dict({**base, "seed": s}) for s in seeds]


def judge(run_dir: Path, opponents: list[str], prey_dir: Path | None, games: int) -> dict[str, dict]:
    """The run's final checkpoint, its WalkWhenBlind hybrid and the scripted teams on the same ``games`` games
    against each opponent (training/judge.py)."""
    return judge_run(run_dir, games, GAMES_SEED, tuple(opponents), prey_dir, extra={"walk_when_blind": WalkWhenBlind})


def main(argv: list[str] | None = None) -> int:
    return 0 if run(argv) is not None else 2


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--world", default="paper-15x15-4v1", help="world preset (default paper-15x15-4v1)")
    p.add_argument("--cpu-minutes", type=float, default=5.0, help="CPU budget per seed (default 5)")
    p.add_argument("--episodes", type=int, default=None,
                   help="episodes planned (the epsilon schedule's length); default: what the world's schedule plays in "
                        "the CPU budget here (EPISODES_PER_CPU_MINUTE)")
    p.add_argument("--seeds", default="0,1,2,3,4", help="seeds, trained as one run group (default 0-4)")
    p.add_argument("--prey", default="flee,trained",
                   help="the opponents judged against, comma-separated among flee, random, trained (default flee,trained)")
    p.add_argument("--prey-dir", default=None,
                   help=f"with trained: the world's prey, seed<s> inside (default {COMMITTED_PREY}/<world> in the repository)")
    p.add_argument("--games", type=int, default=1000, help="judged games (default 1000)")
    p.add_argument("--out", default=None, help="where the runs are written (resumed if there; default "
                                               "runs/final_vs_greedy, with --smoke a temporary folder)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="a training setting")
    return smoke_args(p, SMOKE, argv)


def run(argv: list[str] | None = None) -> dict | None:
    """Train, judge and print; the result (what the last JSON line holds), or None after a one-line error."""
    args = parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(args.out or (scratch if args.smoke else "runs/final_vs_greedy"))
        try:
            seeds, opponents, prey_dir, episodes = checked(args)
            configs = run_configs(args.world, seeds, args.cpu_minutes, episodes, train_settings(args.set))
            runs = train_group(configs, [out / f"seed{s}" for s in seeds], resume=(out / f"seed{seeds[0]}").exists())
            judged = [judge(r, opponents, prey_dir, args.games) for r in runs]
        except (ConfigError, CheckpointError, ValueError) as err:
            print(f"final_vs_greedy: error: {err}", file=sys.stderr)
            return None
    result = {"world": args.world, "cpu_minutes": args.cpu_minutes, "games": args.games, "opponents": {}}
    for opponent in opponents:
        rows = [j[opponent] for j in judged]
        print_table(args, opponent, rows)
        result["opponents"][opponent] = {"beat_greedy": sum(r["beats_greedy"] for r in rows), "seeds": rows}
    print(json.dumps(result))
    return result


def checked(args) -> tuple[list[int], list[str], Path, int]:
    """The seeds, the opponents, the trained prey's folder and the episodes planned; a ConfigError for bad ones."""
    seeds = [int(s) for s in args.seeds.split(",")]
    opponents = [o.strip() for o in args.prey.split(",") if o.strip()]
    if not opponents or any(o not in PREY_NAMES for o in opponents):
        raise ConfigError(f"--prey takes opponents among {', '.join(PREY_NAMES)}, comma-separated; got {args.prey!r}")
    prey_dir = Path(args.prey_dir or committed_prey() / args.world)
    if "trained" in opponents and not (prey_dir / f"seed{seeds[0]}").is_dir():
        raise ConfigError(f"no trained prey in {prey_dir}/seed{seeds[0]}: give --prey-dir (the world's prey, as "
                          f"`pursuit-marl reproduce` writes them) or leave trained out of --prey")
    if args.games < 2:
        raise ConfigError(f"--games must be >= 2, got {args.games}")
    episodes = args.episodes
    if episodes is None:
        if args.world not in EPISODES_PER_CPU_MINUTE:
            raise ConfigError(f"--episodes is needed for {args.world} (known rates: "
                              f"{', '.join(EPISODES_PER_CPU_MINUTE)})")
        episodes = max(1, round(EPISODES_PER_CPU_MINUTE[args.world] * args.cpu_minutes))
    return seeds, opponents, prey_dir, episodes


def print_table(args, opponent: str, rows: list[dict]) -> None:
    print(f"{args.world}, {args.cpu_minutes:g} CPU-minutes per seed, final checkpoint against "
          f"{PREY_NAMES[opponent]}, {args.games} games (seeds {GAMES_SEED}..)")
    print("seed  cpu-min  episodes  learned  greedy  difference [95% CI]      median (learned/greedy)  captures"
          "     idle when blind (of which attacks)  with greedy's walk when blind: return, difference, median")
    for r in rows:
        lo, hi = r["difference_ci95"]
        print(f"{r['seed']:>4}  {r['cpu_minutes']:7.2f}  {r['episodes']:8d}  {r['learned']:7.1f}  {r['greedy']:6.1f}  "
              f"{r['difference']:+8.1f} [{lo:+.1f}, {hi:+.1f}]  {r['learned_median']:8.1f} / "
              f"{r['greedy_median']:<8.1f}  {r['learned_captures']:.2f} / {r['greedy_captures']:.2f}  "
              f"{r['learned_idle_when_blind']:.0%} ({r['learned_attacks_when_blind']:.0%}) / "
              f"{r['greedy_idle_when_blind']:.0%} ({r['greedy_attacks_when_blind']:.0%})  "
              f"{r['walk_when_blind']:.1f}, {r['walk_when_blind_difference']:+.1f} "
              f"[{r['walk_when_blind_difference_ci95'][0]:+.1f}, {r['walk_when_blind_difference_ci95'][1]:+.1f}], "
              f"{r['walk_when_blind_median']:.1f}")
    wins = sum(r["beats_greedy"] for r in rows)
    print(f"{args.world} (against {PREY_NAMES[opponent]}): {wins} of {len(rows)} seeds beat greedy at the final "
          f"checkpoint")


if __name__ == "__main__":
    torch.set_num_threads(1)
    sys.exit(main())
