"""Ensemble learner vs a naive per-agent reference, side by side in one process.

On paper-20x20-8v2's shapes (8 predators, views 4x7x7, 28 features, 17 actions),
the default network (MLP 256-256, duelling head) and DQN update (batch 512, Adam):

- rollout: epsilon-greedy action selection for E = 64 worlds, against a loop over
  the 8 agents' own nn.Modules (each batched over the worlds) and against a loop
  over every (world, agent) pair, as per-agent policies behind a dict API act;
- update: one DQN update of all 8 agents against 8 nn.Modules with 8 Adams;
- the machine's float32 matrix-multiply peak and the update's achieved FLOP rate;
- the matrix products alone of an update and of an action selection (the
  compute floor; naive time / floor bounds any same-precision ratio: the
  "ceiling" column);
- the update in float32 and in the learners' bfloat16 mixed precision
  (``--precision``; the naive loop then runs under the same autocast); acting
  is float32 in both (``learners/_precision.py`` says why), so its rows repeat;
- replay bytes per stored transition.

Ratios are medians over rounds that time both sides one after the other
(benchmarks/_learner_bench.py), so load from other processes hits both alike.

    python benchmarks/train_throughput.py [--threads N] [--rounds 5] [--precision both]

The last line is one JSON object: rollout_ratio, update_ratio,
update_fraction_of_peak (all float32, against the float32 peak),
bytes_per_transition, the ceilings, and every figure again for bfloat16 with
the suffix ``_bf16``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _learner_bench import _learner, bench_act, bench_update, matmul_floor  # noqa: E402


def matmul_peak(seconds: float = 2.0, dtype: torch.dtype = torch.float32) -> float:
    """GEMM FLOP/s of a 1024^2 matrix multiply in ``dtype`` (best of 3 windows)."""
    a, b = torch.randn(1024, 1024).to(dtype), torch.randn(1024, 1024).to(dtype)
    torch.mm(a, b)
    best = 0.0
    for _ in range(3):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / 3:
            torch.mm(a, b)
            n += 1
        best = max(best, n / (time.perf_counter() - t0))
    return best * 2 * 1024**3


def measure(precision: str, rounds: int) -> dict[str, float]:
    """Update and act figures of one precision, with their compute-bound ceilings."""
    upd = bench_update(rounds=rounds, min_time=1.0, precision=precision)
    act = bench_act(rounds=rounds, min_time=0.5)  # acting is float32 in both precisions (learners/_precision.py)
    learner = _learner(8, 16, 512)
    # FLOPs of one update of all 8 agents: online forward and backward (~3 forwards) on s, target forward on s'
    macs = sum(p.numel() for name, p in learner.online.named_parameters() if name.endswith("weight"))
    update_flops = 2 * macs * 512 * 4
    floor_update, floor_act = matmul_floor("update", precision), matmul_floor("act", rows=64)
    return {
        "rollout_ratio": act["ratio_vs_per_agent_loop"], "rollout_ratio_vs_per_pair": act["ratio_vs_per_pair_loop"],
        "rollout_ratio_ceiling": floor_act and (1.0 / act["naive_per_agent_calls_per_s"]) / floor_act,
        "ensemble_act_calls_per_s": act["ensemble_calls_per_s"],
        "naive_act_calls_per_s": act["naive_per_agent_calls_per_s"],
        "naive_pair_act_calls_per_s": act["naive_per_pair_calls_per_s"],
        "act_floor_ms": floor_act * 1e3,
        "update_ratio": upd["ratio"], "update_ratio_with_sampling": upd["ratio_with_sampling"],
        "update_ratio_ceiling": (1.0 / upd["naive_updates_per_s"]) / floor_update,
        "ensemble_updates_per_s": upd["ensemble_updates_per_s"], "naive_updates_per_s": upd["naive_updates_per_s"],
        "update_floor_ms": floor_update * 1e3,
        "update_gflops": upd["ensemble_updates_per_s"] * update_flops / 1e9,
        "update_ratio_cpu_time": upd["ratio_cpu_time"], "rollout_ratio_cpu_time": act["ratio_cpu_time_vs_per_agent_loop"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0 = torch's default)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--precision", choices=["both", "float32", "bfloat16"], default="both",
                    help="learner precision(s) to measure (bfloat16: the learner's mixed precision, and the "
                         "naive loop under the same torch.autocast)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    precisions = ["float32", "bfloat16"] if args.precision == "both" else [args.precision]
    peak = {"float32": matmul_peak(), "bfloat16": matmul_peak(dtype=torch.bfloat16)}
    res = {p: measure(p, args.rounds) for p in precisions}
    bpt = _learner(8, 16, 512).memory.bytes_per_transition
    e_n = 64 * 8
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}")
    for p, r in res.items():
        print(f"\n[{p}]  {'':40s} {'ensemble':>12s} {'naive':>12s} {'ratio':>7s} {'ceiling':>8s}")
        print(f"{'action selection E=64, agent-steps/s (loop over agents)':56s} {r['ensemble_act_calls_per_s'] * e_n:12,.0f} "
              f"{r['naive_act_calls_per_s'] * e_n:12,.0f} {r['rollout_ratio']:7.2f} {r['rollout_ratio_ceiling']:8.2f}")
        print(f"{'action selection E=64, agent-steps/s (loop over pairs)':56s} {r['ensemble_act_calls_per_s'] * e_n:12,.0f} "
              f"{r['naive_pair_act_calls_per_s'] * e_n:12,.0f} {r['rollout_ratio_vs_per_pair']:7.2f}")
        print(f"{'DQN update, 8 agents x batch 512, updates/s':56s} {r['ensemble_updates_per_s']:12.2f} "
              f"{r['naive_updates_per_s']:12.2f} {r['update_ratio']:7.2f} {r['update_ratio_ceiling']:8.2f}")
        print(f"  matrix products alone: {r['act_floor_ms']:.2f} ms per act, {r['update_floor_ms']:.1f} ms per update "
              f"(ceiling = naive time / that); the update achieves {r['update_gflops']:.1f} GFLOP/s = "
              f"{r['update_gflops'] * 1e9 / peak['float32']:.0%} of the float32 peak, "
              f"{r['update_gflops'] * 1e9 / peak[p]:.0%} of the {p} peak")
    print(f"\nmatmul peak (1024^2): float32 {peak['float32'] / 1e9:.1f} GFLOP/s, bfloat16 {peak['bfloat16'] / 1e9:.1f} GFLOP/s")
    print(f"replay: {bpt:.1f} bytes per stored transition; 8 agents x 2^20 = {bpt * 8 * 2**20 / 2**30:.2f} GiB")
    first = res[precisions[0]]
    out = {
        "rollout_ratio": first["rollout_ratio"], "update_ratio": first["update_ratio"],
        "update_fraction_of_peak": first["update_gflops"] * 1e9 / peak["float32"],
        "bytes_per_transition": bpt, "precision": precisions[0],
    }
    for p, r in res.items():
        suffix = "" if p == "float32" else "_bf16"
        out.update({f"{k}{suffix}": v for k, v in r.items()})
        out[f"update_fraction_of_{'float32' if p == 'float32' else 'bfloat16'}_peak{suffix}"] = r["update_gflops"] * 1e9 / peak[p]
    out.update({"matmul_peak_gflops": peak["float32"] / 1e9, "matmul_peak_bf16_gflops": peak["bfloat16"] / 1e9,
                "threads": torch.get_num_threads()})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
