"""The grouped DQN update of S runs x 8 agents (run groups) on one device, for several S.

For each S: updates/s, milliseconds per run (the S-th share of an update) and the achieved
GFLOP/s, beside the device's matrix-multiply peak (the best over square products and the
update's own shapes). The S values alternate between rounds. On a GPU a group amortises the
per-call overhead over S runs, which is where run groups pay most.

    python benchmarks/group_update.py [--device cuda] [--seeds 1,2,5,10,20] [--batch 256] [--precision both]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _learner_bench import bench_group_update, matmul_peak, product_dtype, update_shapes  # noqa: E402
from _smoke import parse_args  # noqa: E402

SMOKE = ["--seeds", "1,2", "--batch", "32", "--precision", "float32", "--rounds", "1", "--min-time", "0.05"]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--seeds", default="1,3,5", help="run-group sizes S to measure")
    ap.add_argument("--batch", type=int, default=256, help="transitions per member per update")
    ap.add_argument("--precision", choices=["both", "float32", "bfloat16"], default="both")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--min-time", type=float, default=1.0,
                    help="seconds of each timing of an update (the matmul peak: 0.6 of it), default 1")
    args = parse_args(ap, SMOKE, argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    sizes = tuple(int(s) for s in args.seeds.split(","))
    precisions = ["float32", "bfloat16"] if args.precision == "both" else [args.precision]
    device = torch.cuda.get_device_name() if args.device.startswith("cuda") else f"CPU, {torch.get_num_threads()} thread(s)"
    out = {"device": device, "batch": args.batch, "results": {}}
    for p in precisions:
        dtype = product_dtype(p, args.device)
        shapes = [s for S in sizes for s in update_shapes(8 * S, args.batch)]
        peak, which = matmul_peak(dtype, shapes, [torch.get_num_threads()], device=args.device,
                                  seconds=0.6 * args.min_time)
        res = bench_group_update(sizes, batch=args.batch, precision=p, device=args.device, rounds=args.rounds,
                                 min_time=args.min_time)
        print(f"{device}, {p}: matmul peak {peak / 1e9:.1f} GFLOP/s ({which})")
        for S, r in res.items():
            print(f"  S={S:3d} runs x 8 agents x batch {args.batch}: {r['updates_per_s']:8.1f} updates/s, "
                  f"{r['ms_per_run']:7.2f} ms per run, {r['gflops']:8.1f} GFLOP/s = {r['gflops'] * 1e9 / peak:.0%} of peak",
                  flush=True)
        out["results"][p] = {"peak_gflops": peak / 1e9,
                             **{str(S): {k: v for k, v in r.items() if k != "shapes"} for S, r in res.items()}}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
