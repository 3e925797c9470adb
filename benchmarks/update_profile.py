"""Where the grouped DQN update's time goes: matrix products against everything else (torch.profiler).

Issue 10 set the goal of the grouped update at half the bfloat16 matmul peak. This profiles the
update of S runs x 8 agents (batch per member, the quick budget's 256 by default) and splits its
CPU time into the matrix products (mm/bmm/addmm/baddbmm and their backward kernels) and the rest
(Adam, autocast's casts, activations, the loss, the replay sample, indexing). The products' own
rate over the peak bounds what the update could reach if all the rest cost nothing; the last line
is JSON.

    OMP_NUM_THREADS=1 python benchmarks/update_profile.py [--seeds 5] [--batch 256] [--precision bfloat16] [--updates 20]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import defaultdict

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import torch  # noqa: E402
from torch.profiler import ProfilerActivity, profile  # noqa: E402

from _learner_bench import _fill, _learner, matmul_peak, update_flops, update_shapes  # noqa: E402

PRODUCTS = ("aten::mm", "aten::bmm", "aten::addmm", "aten::baddbmm", "aten::matmul", "aten::linear")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--precision", default="bfloat16")
    ap.add_argument("--updates", type=int, default=20)
    args = ap.parse_args()
    torch.set_num_threads(1)
    learner = _learner(8, 16, args.batch, precision=args.precision, seeds=range(args.seeds))
    _fill(learner, 120)
    batch = learner.memory.sample(args.batch)
    for _ in range(3):
        learner.update(batch)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(args.updates):
            learner.update(batch)
    self_us: dict[str, float] = defaultdict(float)
    for e in prof.key_averages():
        self_us[e.key] += e.self_cpu_time_total
    total = sum(self_us.values())
    products = sum(v for k, v in self_us.items() if k in PRODUCTS)
    flops = update_flops(learner, args.batch) * args.updates
    dtype = torch.bfloat16 if args.precision == "bfloat16" else torch.float32
    peak, which = matmul_peak(dtype, update_shapes(learner.n_nets, args.batch), [1])
    update_rate, product_rate = flops / (total / 1e6), flops / (products / 1e6)
    print(f"S={args.seeds} runs x 8 agents, batch {args.batch}, {args.precision}: {total / args.updates / 1e3:.1f} ms "
          f"per update, of which matrix products {products / total:.0%}")
    print("the ten costliest ops (self CPU time share): " + ", ".join(
        f"{k} {v / total:.0%}" for k, v in sorted(self_us.items(), key=lambda kv: -kv[1])[:10]))
    print(f"{args.precision} peak {peak / 1e9:.0f} GFLOP/s ({which}); the update {update_rate / 1e9:.0f} GFLOP/s = "
          f"{update_rate / peak:.2f} of it; its products alone {product_rate / 1e9:.0f} GFLOP/s = {product_rate / peak:.2f}")
    print(json.dumps({"seeds": args.seeds, "batch": args.batch, "precision": args.precision,
                      "ms_per_update": total / args.updates / 1e3, "product_share": products / total,
                      "update_fraction_of_peak": update_rate / peak, "products_fraction_of_peak": product_rate / peak,
                      "top_ops": {k: v / total for k, v in sorted(self_us.items(), key=lambda kv: -kv[1])[:15]}}))


if __name__ == "__main__":
    main()
