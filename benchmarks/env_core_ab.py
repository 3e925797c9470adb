"""Step time of this checkout's world against the world of an earlier commit, in alternating processes.

Usage::

    OMP_NUM_THREADS=1 python benchmarks/env_core_ab.py --base 3cb03b7 [--sizes 1,64,1024] [--alternations 3]

The base commit's ``src/`` is exported (``git archive``) to a temporary folder;
then, ``--alternations`` times, a child process steps the base world and one
steps this checkout's world (``paper-20x20-8v2-obstacles40``, the same random
actions, one torch thread), each reporting the best of 5 rounds of CPU time per
step. Separate processes, because the two packages in one process slowed each
other in ways that the worlds alone do not. The LAST line is JSON:
{E: {"base": [us, ...], "this": [us, ...]}}.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

LOOP = r"""
import json, sys, time, torch
torch.set_num_threads(1)
from pursuit_marl.env import PursuitConfig, PursuitEnv
out = {}
for E in [int(x) for x in sys.argv[1].split(",")]:
    env = PursuitEnv(PursuitConfig.preset("paper-20x20-8v2-obstacles40"), num_envs=E, seed=0)
    env.reset()
    g = torch.Generator().manual_seed(0)
    n = max(20, 3000 // E)
    acts = [(torch.randint(0, 17, (E, 8), generator=g), torch.randint(0, 9, (E, 2), generator=g)) for _ in range(n)]
    best = float("inf")
    for _ in range(5):
        t0 = time.process_time()
        for pa, qa in acts:
            env.step(pa, qa)
        best = min(best, (time.process_time() - t0) / n)
    out[E] = best * 1e6
print(json.dumps(out))
"""


def run(src: str, sizes: str) -> dict:
    env = {**os.environ, "PYTHONPATH": src, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", LOOP, sizes], capture_output=True, text=True, env=env, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", required=True, help="the earlier commit, e.g. 3cb03b7 (before the core's rewrite)")
    ap.add_argument("--sizes", default="1,64,1024")
    ap.add_argument("--alternations", type=int, default=3)
    args = ap.parse_args(argv)
    root = subprocess.run(["git", "rev-parse", "--show-toplevel"], capture_output=True, text=True, check=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", root, "archive", args.base, "src"], capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        out: dict = {}
        for _ in range(args.alternations):
            for side, src in (("base", os.path.join(tmp, "src")), ("this", os.path.join(root, "src"))):
                for E, us in run(src, args.sizes).items():
                    out.setdefault(E, {"base": [], "this": []})[side].append(round(us))
    for E, sides in out.items():
        print(f"E={E}: base {min(sides['base']):,}-{max(sides['base']):,} us/step, "
              f"this {min(sides['this']):,}-{max(sides['this']):,} us/step, "
              f"speed-up {min(sides['base']) / min(sides['this']):.2f}x (best against best)")
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
