"""Step time of this checkout's world against an earlier commit's, on every face, in alternating processes.

Usage::

    OMP_NUM_THREADS=1 python benchmarks/env_core_ab.py --base cb16a2a [--alternations 3]

``--base`` defaults to HEAD, the commit this checkout is on: the world's uncommitted changes against it.
``--scale`` multiplies every face's number of timed steps (``--smoke``: one alternation at 1/100).

The base commit's ``src/`` is exported (``git archive``) to a temporary folder; then,
``--alternations`` times, a child process times the base world and one times this
checkout's (``paper-20x20-8v2-obstacles40``, the same random actions, one torch thread),
each reporting the best of 5 rounds of CPU time per step of each face:

- ``E=1``, ``E=64``, ``E=1024``: ``PursuitEnv.step`` of that many worlds;
- ``pettingzoo``: ``pursuit_marl.parallel_env`` (one world, random prey), a dict step;
- ``sb3``: ``PursuitVecEnv(num_worlds=16)`` (128 sub-environments), ``step_async`` + ``step_wait``.

Separate processes, because two packages in one process slowed each other in ways that the
worlds alone do not. Use it for any change to the world's step (the state-and-rules split was
measured with it). The LAST line is JSON: {face: {"base": [us, ...], "this": [us, ...]}}.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _smoke import parse_args  # noqa: E402

LOOP = r"""
import json, sys, time
import numpy as np, torch
SCALE = float(sys.argv[1])
torch.set_num_threads(1)
import pursuit_marl
from pursuit_marl.env import PursuitConfig, PursuitEnv
PRESET = "paper-20x20-8v2-obstacles40"
out = {}

def steps(n):
    return max(2, round(n * SCALE))

def best_of(step, n):
    best = float("inf")
    for _ in range(5):
        t0 = time.process_time()
        for i in range(n):
            step(i)
        best = min(best, (time.process_time() - t0) / n)
    return best * 1e6

for E in (1, 64, 1024):
    env = PursuitEnv(PursuitConfig.preset(PRESET), num_envs=E, seed=0)
    env.reset()
    g = torch.Generator().manual_seed(0)
    n = steps(max(20, 3000 // E))
    acts = [(torch.randint(0, 17, (E, 8), generator=g), torch.randint(0, 9, (E, 2), generator=g)) for _ in range(n)]
    out[f"E={E}"] = best_of(lambda i: env.step(*acts[i]), n)

pz = pursuit_marl.parallel_env(PRESET, prey_policy="random")
pz.reset(seed=0)
rng = np.random.default_rng(0)
moves = [dict(zip(pz.possible_agents, rng.integers(0, 17, len(pz.possible_agents)).tolist())) for _ in range(steps(800))]
def pz_step(i):
    if not pz.agents:
        pz.reset()
    pz.step({a: moves[i][a] for a in pz.agents})
out["pettingzoo"] = best_of(pz_step, steps(800))

from pursuit_marl.env.vector_env import PursuitVecEnv
vec = PursuitVecEnv(PRESET, num_worlds=16, seed=0)
vec.reset()
vacts = [rng.integers(0, 17, vec.num_envs) for _ in range(steps(200))]
def vec_step(i):
    vec.step_async(vacts[i])
    vec.step_wait()
out["sb3"] = best_of(vec_step, steps(200))
print(json.dumps(out))
"""


SMOKE = ["--alternations", "1", "--scale", "0.01"]


def run(src: str, scale: float) -> dict:
    env = {**os.environ, "PYTHONPATH": src, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", LOOP, str(scale)], capture_output=True, text=True, env=env, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="HEAD", help="the earlier commit, e.g. cb16a2a (before the state-and-rules split); "
                                                  "default HEAD: this checkout's changes against its commit")
    ap.add_argument("--alternations", type=int, default=3)
    ap.add_argument("--scale", type=float, default=1.0, help="times the timed steps of every face (default 1)")
    args = parse_args(ap, SMOKE, argv)
    root = subprocess.run(["git", "rev-parse", "--show-toplevel"], capture_output=True, text=True, check=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", root, "archive", args.base, "src"], capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        out: dict = {}
        for _ in range(args.alternations):
            for side, src in (("base", os.path.join(tmp, "src")), ("this", os.path.join(root, "src"))):
                for face, us in run(src, args.scale).items():
                    out.setdefault(face, {"base": [], "this": []})[side].append(round(us, 1))
    for face, sides in out.items():
        print(f"{face}: base {min(sides['base']):,.1f}-{max(sides['base']):,.1f} us/step, "
              f"this {min(sides['this']):,.1f}-{max(sides['this']):,.1f} us/step, "
              f"this/base {min(sides['this']) / min(sides['base']):.3f} (best against best)")
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
