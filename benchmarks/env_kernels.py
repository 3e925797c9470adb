"""Step time of each kernel variant of the world, side by side (what ``kernels.choose_kernels`` is based on).

Usage::

    OMP_NUM_THREADS=1 python benchmarks/env_kernels.py [--sizes 1,2,16,64,256,1024] [--rounds 3]

For each number of worlds E, the CPU variants (NumPy arrays with pairwise moves, with
views by team and joint, and with the compiled moves and observations (numba); torch
with pairwise and with scatter moves) step preset
``paper-20x20-8v2-obstacles40`` with the same random actions, alternately in one
process; each figure is the best round's CPU time per step (process time, so
that other jobs on a shared machine count less), in microseconds. The LAST line
of stdout is JSON: {E: {variant: us per step}}.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _smoke import parse_args  # noqa: E402

from pursuit_marl.env import PursuitConfig, PursuitEnv  # noqa: E402
from pursuit_marl.env.kernels import KernelChoice, choose_kernels  # noqa: E402

SMOKE = ["--sizes", "1,16", "--rounds", "1", "--steps", "200"]

VARIANTS = {"numpy": KernelChoice("numpy"), "numpy-joint-views": KernelChoice("numpy", views="joint"),
            "numpy-compiled": KernelChoice("numpy", "compiled", views="compiled"),
            "torch-pairwise": KernelChoice("torch", "pairwise"), "torch-scatter": KernelChoice("torch", "scatter")}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1,2,16,64,256,1024")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--preset", default="paper-20x20-8v2-obstacles40")
    ap.add_argument("--steps", type=int, default=20000, help="world-steps timed per size: steps / E steps of E worlds "
                                                            "(at least 20), default 20000")
    args = parse_args(ap, SMOKE, argv)
    torch.set_num_threads(1)
    cfg = PursuitConfig.preset(args.preset)
    out = {}
    for E in [int(s) for s in args.sizes.split(",")]:
        envs = {name: PursuitEnv(cfg, num_envs=E, kernels=k) for name, k in VARIANTS.items()}
        for env in envs.values():
            env.reset()
        g = torch.Generator().manual_seed(0)
        steps = max(20, args.steps // E)
        actions = [(torch.randint(0, 17, (E, cfg.num_predators), generator=g),
                    torch.randint(0, 9, (E, cfg.num_prey), generator=g)) for _ in range(steps)]
        best = {name: float("inf") for name in envs}
        for _ in range(args.rounds):
            for name, env in envs.items():
                t0 = time.process_time()
                for predator_actions, prey_actions in actions:
                    env.step(predator_actions, prey_actions)
                best[name] = min(best[name], (time.process_time() - t0) / steps * 1e6)
        out[E] = {name: round(us) for name, us in best.items()}
        chosen = choose_kernels(cfg, E, "cpu")
        print(f"E={E:5d}: " + ", ".join(f"{n} {us:,.0f} us" for n, us in out[E].items()) + f"  (chosen: {chosen})")
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
