"""Ensemble learner vs a naive per-agent reference, side by side in one process.

On paper-20x20-8v2's shapes (8 predators, views 4x7x7, 28 features, 17 actions),
the default network (MLP 256-256, duelling head) and DQN update (batch 512, Adam):

- rollout: epsilon-greedy action selection for E = 64 worlds, against a loop over
  the 8 agents' own nn.Modules (each batched over the worlds) and against a loop
  over every (world, agent) pair, as per-agent policies behind a dict API act;
- update: one DQN update of all 8 agents against 8 nn.Modules with 8 Adams;
- the machine's float32 matrix-multiply peak and the update's achieved FLOP rate;
- replay bytes per stored transition.

Ratios are medians over rounds that time both sides one after the other
(benchmarks/_learner_bench.py), so load from other processes hits both alike.

    python benchmarks/train_throughput.py [--threads N] [--rounds 5]

The last line is one JSON object: rollout_ratio, update_ratio,
update_fraction_of_peak, bytes_per_transition, and the raw figures.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _learner_bench import _learner, bench_act, bench_update  # noqa: E402


def matmul_peak(seconds: float = 2.0) -> float:
    """float32 GEMM FLOP/s of a 1024^2 matrix multiply (best of 3 windows)."""
    a, b = torch.randn(1024, 1024), torch.randn(1024, 1024)
    torch.mm(a, b)
    best = 0.0
    for _ in range(3):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / 3:
            torch.mm(a, b)
            n += 1
        best = max(best, n / (time.perf_counter() - t0))
    return best * 2 * 1024**3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0 = torch's default)")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    upd = bench_update(rounds=args.rounds, min_time=1.0)
    act = bench_act(rounds=args.rounds, min_time=0.5)
    peak = matmul_peak()
    learner = _learner(8, 16, 512)
    # FLOPs of one update of all 8 agents: online forward and backward (~3 forwards) on s, target forward on s'
    macs = sum(p.numel() for name, p in learner.online.named_parameters() if name.endswith("weight"))
    update_flops = 2 * macs * 512 * 4
    achieved = upd["ensemble_updates_per_s"] * update_flops
    bpt = learner.memory.bytes_per_transition
    e_n = 64 * 8
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}")
    print(f"{'':52s} {'ensemble':>12s} {'naive':>12s} {'ratio':>7s}")
    print(f"{'action selection E=64, agent-steps/s (loop over agents)':52s} "
          f"{act['ensemble_calls_per_s'] * e_n:12,.0f} {act['naive_per_agent_calls_per_s'] * e_n:12,.0f} "
          f"{act['ratio_vs_per_agent_loop']:7.2f}")
    print(f"{'action selection E=64, agent-steps/s (loop over pairs)':52s} "
          f"{act['ensemble_calls_per_s'] * e_n:12,.0f} {act['naive_per_pair_calls_per_s'] * e_n:12,.0f} "
          f"{act['ratio_vs_per_pair_loop']:7.2f}")
    print(f"{'DQN update, 8 agents x batch 512, updates/s':52s} {upd['ensemble_updates_per_s']:12.2f} "
          f"{upd['naive_updates_per_s']:12.2f} {upd['ratio']:7.2f}")
    print(f"matmul peak (1024^2 float32) {peak / 1e9:.1f} GFLOP/s; the update achieves {achieved / 1e9:.1f} GFLOP/s "
          f"({achieved / peak:.0%} of peak)")
    print(f"replay: {bpt:.1f} bytes per stored transition; 8 agents x 2^20 = {bpt * 8 * 2**20 / 2**30:.2f} GiB")
    print(json.dumps({
        "rollout_ratio": act["ratio_vs_per_agent_loop"], "rollout_ratio_vs_per_pair": act["ratio_vs_per_pair_loop"],
        "update_ratio": upd["ratio"], "update_ratio_with_sampling": upd["ratio_with_sampling"],
        "update_fraction_of_peak": achieved / peak, "bytes_per_transition": bpt,
        "ensemble_updates_per_s": upd["ensemble_updates_per_s"], "naive_updates_per_s": upd["naive_updates_per_s"],
        "update_ratio_cpu_time": upd["ratio_cpu_time"], "rollout_ratio_cpu_time": act["ratio_cpu_time_vs_per_agent_loop"],
        "matmul_peak_gflops": peak / 1e9, "update_gflops": achieved / 1e9, "threads": torch.get_num_threads(),
    }))


if __name__ == "__main__":
    main()
