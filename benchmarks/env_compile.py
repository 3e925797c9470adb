"""torch.compile of the world's step at one world, against the default (NumPy) step and the eager torch step.

Issue 13 asked to try fewer, fused torch calls for E = 1 before a second implementation of the
rules. This compiles ``PursuitEnv.step_arrays`` of a torch-array world (sync_free, so that no host
read splits the graph) with inductor and ``dynamic=True`` (the step counters change every step),
checks that the compiled world stays on the eager one's trajectory, then times the three steppers
in alternating rounds on the same pre-drawn random actions. Prints microseconds per step; the last
line is JSON.

    OMP_NUM_THREADS=1 python benchmarks/env_compile.py [--preset paper-20x20-8v2-obstacles40] [--steps 4000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from pursuit_marl.env import NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PursuitConfig, PursuitEnv
from pursuit_marl.env.kernels import KernelChoice

TORCH_SYNC_FREE = KernelChoice("torch", "pairwise", True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="paper-20x20-8v2-obstacles40")
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = PursuitConfig.preset(args.preset)

    def world(kernels=None) -> PursuitEnv:
        env = PursuitEnv(cfg, num_envs=1, seed=0, kernels=kernels)
        env.reset()
        return env

    gen = torch.Generator()
    gen.manual_seed(0)
    N, M = cfg.num_predators, cfg.num_prey
    actions = [(torch.randint(0, NUM_PREDATOR_ACTIONS, (1, N), generator=gen),
                torch.randint(0, NUM_PREY_ACTIONS, (1, M), generator=gen)) for _ in range(args.steps)]
    compiled_world, eager_check = world(TORCH_SYNC_FREE), world(TORCH_SYNC_FREE)
    compiled = torch.compile(compiled_world.step_arrays, dynamic=True)
    t0 = time.perf_counter()
    for pa, qa in actions[:30]:
        compiled(pa, qa)
        eager_check.step_arrays(pa, qa)
    compile_s = time.perf_counter() - t0
    same = bool(torch.equal(torch.as_tensor(compiled_world._cell), torch.as_tensor(eager_check._cell)))
    steppers = {"numpy (default)": world().step, "torch eager": world(TORCH_SYNC_FREE).step_arrays,
                "torch compiled": compiled}
    best = {name: float("inf") for name in steppers}
    for r in range(args.rounds):
        for name, step in steppers.items():
            t = time.perf_counter()
            for pa, qa in actions:
                step(pa, qa)
            best[name] = min(best[name], (time.perf_counter() - t) / len(actions) * 1e6)
        print(f"round {r}: " + ", ".join(f"{n} {b:.1f} us" for n, b in best.items()), flush=True)
    print(f"compile and the first 30 steps: {compile_s:.1f} s; the compiled world on the eager one's trajectory: {same}")
    print(json.dumps({"preset": args.preset, "us_per_step": best, "compile_s": compile_s, "same_trajectory": same}))


if __name__ == "__main__":
    main()
