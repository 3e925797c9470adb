"""Ensemble learner vs a naive per-agent reference, side by side in one process.

On paper-20x20-8v2's shapes (8 predators, views 4x7x7, 28 features, 17 actions),
the default network (MLP 256-256, duelling head) and DQN update (batch 512, Adam):

- rollout: epsilon-greedy action selection for E = 64 worlds, against a loop over
  the 8 agents' own nn.Modules (each batched over the worlds) and against a loop
  over every (world, agent) pair, as per-agent policies behind a dict API act;
- update: one DQN update of all 8 agents against 8 nn.Modules with 8 Adams;
- the machine's matrix-multiply peak in each precision, the best over square products, the
  update's own batched shapes and the thread counts 1 and torch's default (so that no fraction
  of it can exceed 1), and the update's achieved FLOP rate;
- the grouped update of S = 1, 3, 5 runs (run groups: S x 8 members, batch 256, the quick
  budget's shapes) in both precisions: updates/s and milliseconds per run;
- the matrix products alone of an update and of an action selection (the
  compute floor; naive time / floor bounds any same-precision ratio: the
  "ceiling" column);
- the update in float32 and in the learners' bfloat16 mixed precision
  (``--precision``; the naive loop then runs under the same autocast); acting
  is float32 in both (``learners/precision.py`` says why), so it is measured once;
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
from _learner_bench import (_learner, bench_act, bench_group_update, bench_update, matmul_floor,  # noqa: E402
                            matmul_peak, product_dtype, update_flops, update_shapes)
from _smoke import parse_args  # noqa: E402

SMOKE = ["--rounds", "1", "--precision", "float32", "--time-scale", "0.05"]


def measure_act(rounds: int, scale: float = 1.0) -> dict[str, float]:
    """Action selection (float32 in both precisions: learners/precision.py) and its ceiling."""
    act = bench_act(rounds=rounds, min_time=0.5 * scale)
    floor = matmul_floor("act", rows=64, min_time=scale)
    return {
        "rollout_ratio": act["ratio_vs_per_agent_loop"], "rollout_ratio_vs_per_pair": act["ratio_vs_per_pair_loop"],
        "rollout_ratio_ceiling": (1.0 / act["naive_per_agent_calls_per_s"]) / floor,
        "ensemble_act_calls_per_s": act["ensemble_calls_per_s"],
        "naive_act_calls_per_s": act["naive_per_agent_calls_per_s"],
        "naive_pair_act_calls_per_s": act["naive_per_pair_calls_per_s"],
        "act_floor_ms": floor * 1e3, "rollout_ratio_cpu_time": act["ratio_cpu_time_vs_per_agent_loop"],
    }


def measure_update(precision: str, rounds: int, update_flops: float, scale: float = 1.0) -> dict[str, float]:
    """The DQN update in one precision, with its ceiling and achieved FLOP rate."""
    upd = bench_update(rounds=rounds, min_time=scale, precision=precision)
    floor = matmul_floor("update", precision, min_time=scale)
    return {
        "update_ratio": upd["ratio"], "update_ratio_with_sampling": upd["ratio_with_sampling"],
        "update_ratio_ceiling": (1.0 / upd["naive_updates_per_s"]) / floor,
        "ensemble_updates_per_s": upd["ensemble_updates_per_s"], "naive_updates_per_s": upd["naive_updates_per_s"],
        "update_floor_ms": floor * 1e3, "update_gflops": upd["ensemble_updates_per_s"] * update_flops / 1e9,
        "update_ratio_cpu_time": upd["ratio_cpu_time"],
    }


def _print_table(act: dict, upd: dict, groups: dict, peaks: dict, threads: list[int], bpt: float) -> None:
    """The measurements, one line each (the JSON line follows)."""
    peak = {p: v[0] for p, v in peaks.items()}
    e_n = 64 * 8
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}")
    print(f"{'':56s} {'ensemble':>12s} {'naive':>12s} {'ratio':>7s} {'ceiling':>8s}")
    print(f"{'action selection E=64, agent-steps/s (loop over agents)':56s} {act['ensemble_act_calls_per_s'] * e_n:12,.0f} "
          f"{act['naive_act_calls_per_s'] * e_n:12,.0f} {act['rollout_ratio']:7.2f} {act['rollout_ratio_ceiling']:8.2f}")
    print(f"{'action selection E=64, agent-steps/s (loop over pairs)':56s} {act['ensemble_act_calls_per_s'] * e_n:12,.0f} "
          f"{act['naive_pair_act_calls_per_s'] * e_n:12,.0f} {act['rollout_ratio_vs_per_pair']:7.2f}")
    for p, r in upd.items():
        print(f"{f'DQN update, 8 agents x batch 512, {p}, updates/s':56s} {r['ensemble_updates_per_s']:12.2f} "
              f"{r['naive_updates_per_s']:12.2f} {r['update_ratio']:7.2f} {r['update_ratio_ceiling']:8.2f}")
    print(f"matrix products alone (ceiling = naive time / that): {act['act_floor_ms']:.2f} ms per act; per update "
          + ", ".join(f"{r['update_floor_ms']:.1f} ms in {p}" for p, r in upd.items()))
    for p, r in upd.items():
        print(f"the {p} update achieves {r['update_gflops']:.1f} GFLOP/s = "
              f"{r['update_gflops'] * 1e9 / peak['float32']:.0%} of the float32 peak, "
              f"{r['update_gflops'] * 1e9 / peak[p]:.0%} of the {p} peak")
    for p, g in groups.items():
        for S, r in g.items():
            print(f"grouped update, S={S} runs x 8 agents x batch 256, {p}: {r['updates_per_s']:.2f} updates/s, "
                  f"{r['ms_per_run']:.1f} ms per run ({r['cpu_ms_per_run']:.1f} CPU-ms), {r['gflops']:.1f} GFLOP/s = "
                  f"{r['gflops'] * 1e9 / peak[p]:.0%} of the {p} peak")
    for p, (v, which) in peaks.items():
        print(f"matmul peak {p}: {v / 1e9:.1f} GFLOP/s (best of square and update shapes, threads {threads}: {which})")
    print(f"replay: {bpt:.1f} bytes per stored transition; 8 agents x 2^20 = {bpt * 8 * 2**20 / 2**30:.2f} GiB")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0 = torch's default)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--precision", choices=["both", "float32", "bfloat16"], default="both",
                    help="learner precision(s) of the update to measure (bfloat16: the learner's mixed precision, "
                         "and the naive loop under the same torch.autocast)")
    ap.add_argument("--time-scale", type=float, default=1.0, help="times every timing window's length (default 1)")
    args = parse_args(ap, SMOKE, argv)
    scale = args.time_scale
    if args.threads:
        torch.set_num_threads(args.threads)
    precisions = ["float32", "bfloat16"] if args.precision == "both" else [args.precision]
    threads = sorted({1, torch.get_num_threads()})
    shapes = update_shapes(8, 512) + [s for S in (1, 3, 5) for s in update_shapes(8 * S, 256)]
    peaks = {p: matmul_peak(product_dtype(p), shapes, threads, seconds=0.6 * scale)
             for p in ("float32", "bfloat16")}
    peak = {p: v[0] for p, v in peaks.items()}
    learner = _learner(8, 16, 512)
    flops = update_flops(learner, 512)  # one update of all 8 agents
    act = measure_act(args.rounds, scale)
    upd = {p: measure_update(p, args.rounds, flops, scale) for p in precisions}
    groups = {p: bench_group_update((1, 3, 5), precision=p, rounds=max(2, args.rounds // 2), min_time=scale)
              for p in precisions}
    bpt = learner.memory.bytes_per_transition
    _print_table(act, upd, groups, peaks, threads, bpt)
    first = upd[precisions[0]]
    out = {
        "rollout_ratio": act["rollout_ratio"], "update_ratio": first["update_ratio"],
        "update_fraction_of_peak": first["update_gflops"] * 1e9 / peak["float32"],
        "bytes_per_transition": bpt, "precision": precisions[0], **act,
    }
    for p, r in upd.items():
        suffix = "" if p == "float32" else "_bf16"
        out.update({f"{k}{suffix}": v for k, v in r.items()})
        out[f"update_fraction_of_{p}_peak{suffix}"] = r["update_gflops"] * 1e9 / peak[p]
    out.update({"matmul_peak_gflops": peak["float32"] / 1e9, "matmul_peak_bf16_gflops": peak["bfloat16"] / 1e9,
                "threads": torch.get_num_threads()})
    for p, g in groups.items():
        suffix = "" if p == "float32" else "_bf16"
        for S, r in g.items():
            out[f"group_S{S}_ms_per_run{suffix}"] = r["ms_per_run"]
            out[f"group_S{S}_fraction_of_peak{suffix}"] = r["gflops"] * 1e9 / peak[p]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
