"""A run group of 5 seeds against 5 separate runs, side by side (alternating rounds).

The runs: fig4's graded variant at the quick budget (paper-20x20-8v2, 16 worlds, 64 bfloat16
updates of 256 per episode), ``--episodes`` episodes each, 5 seeds.

- separate: 5 ``train`` processes on a pool of ``--workers`` workers, one torch thread each
  (what ``reproduce`` did before run groups);
- group: the 5 seeds as one run group in one process with ``--workers`` torch threads;
- planned: the runner's plan for 5 seeds of one variant on ``--workers`` workers (groups of 3 and
  2, one per worker, one thread each).

Each measurement spawns fresh processes and times the whole job (start-up, training, writing).
Also: ``identical`` (a group of 3 seeds at the smoke scale in float32 gives every seed exactly the
metrics and final weights of the seed alone), and the grouped update's share of the
matrix-multiply peak of the products a bfloat16 update runs (float32 where bfloat16 is emulated) at the
group's shapes (the peak is the best over square products, the update's own shapes and the thread counts used).

    python benchmarks/group_throughput.py [--episodes 3] [--rounds 2] [--workers 2]

``--seeds K`` times K seeds instead of 5, ``--set FIELD=VALUE`` changes a training setting or world field of
every run; ``--smoke`` is one round of one 10-step episode of 2 seeds in 2 worlds.

The last line is one JSON object with group_speedup (separate wall time / group wall time),
planned_speedup, identical and update_fraction_of_bf16_peak.
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing as mp
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _learner_bench import bench_group_update, matmul_peak, product_dtype, update_shapes  # noqa: E402
from _smoke import parse_args  # noqa: E402

SMOKE = ["--episodes", "1", "--rounds", "1", "--seeds", "2", "--min-time", "0.05", "--set", "max_steps=10",
         "--set", "num_envs=2",
         "--set", "updates_per_episode=1"]


def quick_config(episodes: int, seed: int, settings: list[str] = ()):
    from pursuit_marl.experiments.specs.figures import BUDGETS, FIGURES, run_config
    from pursuit_marl.training.config_options import apply_settings

    fig = FIGURES["fig4"]
    config = run_config(fig, fig.variant("graded"), BUDGETS["quick"], seed)
    return apply_settings(config.replace(episodes=episodes, checkpoint_every=episodes), list(settings))


def _train_group(config_dicts: list[dict], outs: list[str], threads: int) -> float:
    import torch

    from pursuit_marl.training.config import TrainConfig
    from pursuit_marl.training.run import train_group

    torch.set_num_threads(threads)
    t0 = time.process_time()
    train_group([TrainConfig.from_dict(c) for c in config_dicts], [Path(o) for o in outs])
    return time.process_time() - t0


def run_jobs(jobs: list[list[int]], episodes: int, workers: int, threads: int, root: Path,
             settings: list[str]) -> tuple[float, float]:
    """Wall seconds and total CPU seconds to train the seed groups ``jobs`` on a spawn pool."""
    ctx = mp.get_context("spawn")
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futs = [pool.submit(_train_group, [quick_config(episodes, s, settings).to_dict() for s in job],
                            [str(root / f"seed{s}") for s in job], threads) for job in jobs]
        cpu = sum(f.result() for f in futs)
    return time.perf_counter() - t0, cpu


def identical_check(root: Path) -> bool:
    """A group of 3 seeds equals the seeds alone (smoke scale, float32): metrics and final tensors."""
    from pursuit_marl.training.checkpoint import latest_checkpoint, load_checkpoint
    from pursuit_marl.training.config import TrainConfig
    from pursuit_marl.training.metrics import TIMING_COLUMNS
    from pursuit_marl.training.run import train, train_group

    base = TrainConfig.of(preset="paper-15x15-4v1", episodes=3, num_envs=3, updates_per_episode=4, batch_size=32,
                       replay_capacity=4000, hidden=(32, 32), target_update=5, lr=1e-3, eps_scale=True,
                       env={"max_steps": 30}, progress=False, checkpoint_every=3)
    configs = [base.replace(seed=s) for s in (0, 5, 9)]
    group = train_group(configs, [root / "g" / f"seed{c.seed}" for c in configs])
    alone = [train(c, root / "a" / f"seed{c.seed}") for c in configs]

    def rows(d):
        with open(d / "metrics.csv", newline="") as f:
            return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(f)]

    for g, a in zip(group, alone):
        tg, ta = load_checkpoint(latest_checkpoint(g))[0], load_checkpoint(latest_checkpoint(a))[0]
        if rows(g) != rows(a) or set(tg) != set(ta) or not all(torch.equal(tg[k], ta[k]) for k in tg):
            return False
    return True


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=5, help="seeds trained, alone and as a group (default 5)")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a training setting or world field of every run (repeatable)")
    ap.add_argument("--min-time", type=float, default=1.0,
                    help="seconds of each timing of the grouped update (the matmul peak: 0.6 of it), default 1")
    args = parse_args(ap, SMOKE, argv)
    seeds = tuple(range(args.seeds))
    separate = [[s] for s in seeds]
    half = (len(seeds) + 1) // 2
    planned = [list(seeds[:half]), list(seeds[half:])]
    times: dict[str, list[tuple[float, float]]] = {"separate": [], "group": [], "planned": []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for name, jobs, workers, threads in (("separate", separate, args.workers, 1),
                                                 ("group", [list(seeds)], 1, args.workers),
                                                 ("planned", planned, args.workers, 1)):
                root = Path(tmp) / f"{name}{r}"
                times[name].append(run_jobs(jobs, args.episodes, workers, threads, root, args.set))
                wall, cpu = times[name][-1]
                print(f"round {r}: {name:8s} {wall:7.1f} s wall, {cpu:7.1f} s CPU", flush=True)
        identical = identical_check(Path(tmp) / "identical")
    wall = {k: statistics.median(w for w, _ in v) for k, v in times.items()}
    cpu = {k: statistics.median(c for _, c in v) for k, v in times.items()}
    torch.set_num_threads(args.workers)
    upd = bench_group_update((len(seeds),), precision="bfloat16", rounds=2, min_time=args.min_time)[len(seeds)]
    dtype = product_dtype("bfloat16")
    peak, which = matmul_peak(dtype, update_shapes(8 * len(seeds), 256), sorted({1, args.workers}),
                              seconds=0.6 * args.min_time)
    fraction = upd["gflops"] * 1e9 / peak
    dtype_name = str(dtype).removeprefix("torch.")
    print(f"{len(seeds)} seeds x {args.episodes} episodes of fig4 graded (quick budget) on {args.workers} workers:")
    for k in wall:
        print(f"  {k:8s} {wall[k]:7.1f} s wall, {cpu[k]:7.1f} s CPU")
    print(f"group speedup {wall['separate'] / wall['group']:.2f}x, the runner's plan {wall['separate'] / wall['planned']:.2f}x; "
          f"identical: {identical}; grouped update {upd['gflops']:.1f} GFLOP/s = {fraction:.0%} of the {dtype_name} peak "
          f"{peak / 1e9:.1f} GFLOP/s ({which})")
    print(json.dumps({"group_speedup": wall["separate"] / wall["group"], "planned_speedup": wall["separate"] / wall["planned"],
                      "identical": identical, "update_fraction_of_bf16_peak": fraction,
                      "wall_s": wall, "cpu_s": cpu, "cpu_ratio": cpu["separate"] / cpu["group"],
                      "episodes": args.episodes, "workers": args.workers, "peak_gflops_bf16": peak / 1e9}))


if __name__ == "__main__":
    main()
