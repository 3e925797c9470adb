"""SB3 PPO training speed through our vector face against SuperSuit over our PettingZoo face.

Usage::

    OMP_NUM_THREADS=1 python benchmarks/sb3_throughput.py [--timesteps T] [--rounds R] [--ppo-defaults]

Both sides train Stable-Baselines3's PPO with ``MlpPolicy`` (64-64) on preset
``paper-20x20-8v2`` (8 predators sharing one policy, fleeing prey) and are timed
alternately in one process, R rounds of ``learn(T)`` each; the figure is the
best round's agent-steps per second (timesteps / wall seconds, PPO's updates
included), and per CPU second of this process:

- ours: ``PursuitVecEnv(num_worlds=16)``, 16 x 8 = 128 sub-environments, ``n_steps=16``;
- SuperSuit: ``parallel_env(flat_obs=True)`` through ``pettingzoo_env_to_vec_env_v1``
  and ``concat_vec_envs_v1(..., base_class="stable_baselines3")``, one world of 8
  sub-environments (the standard tutorial path), ``n_steps=256``.

Both collect 2048 transitions per rollout. By default each rollout is learned
from in one epoch of 512-sample minibatches, a setting where collecting the
transitions is most of the cost; ``--ppo-defaults`` uses PPO's defaults (10 epochs
of 64-sample minibatches), where the updates are, and the faces matter less.
The LAST line of stdout is JSON: ``ours``, ``supersuit``, ``ratio`` and ``*_cpu``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))  # benchmarks/ is not a package: its helpers by path
from _smoke import parse_args  # noqa: E402

#: --smoke: one round of one rollout each (a learn() call collects at least one rollout: 2048 steps here).
SMOKE = ["--timesteps", "2048", "--rounds", "1"]


def make_models(ppo_defaults: bool, seed: int):
    import supersuit as ss
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    import pursuit_marl
    from pursuit_marl.env.vector_env import PursuitVecEnv

    set_random_seed(seed)
    extra = {} if ppo_defaults else dict(batch_size=512, n_epochs=1)
    ours = PPO("MlpPolicy", PursuitVecEnv("paper-20x20-8v2", num_worlds=16, seed=seed), n_steps=16,
               device="cpu", **extra)
    pz = ss.pettingzoo_env_to_vec_env_v1(pursuit_marl.parallel_env("paper-20x20-8v2", flat_obs=True))
    pz = ss.concat_vec_envs_v1(pz, 1, num_cpus=0, base_class="stable_baselines3")
    theirs = PPO("MlpPolicy", pz, n_steps=256, device="cpu", **extra)  # SuperSuit's wrapper has no seed()
    return {"ours": ours, "supersuit": theirs}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--timesteps", type=int, default=8192, help="timesteps per learn() round, default 8192")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds, default 3")
    ap.add_argument("--ppo-defaults", action="store_true", help="PPO's default epochs and minibatch size")
    ap.add_argument("--threads", type=int, default=1, help="torch threads, default 1")
    ap.add_argument("--seed", type=int, default=0)
    args = parse_args(ap, SMOKE, argv)

    import torch

    torch.set_num_threads(args.threads)
    models = make_models(args.ppo_defaults, args.seed)
    for model in models.values():  # warm-up: one rollout and update each
        model.learn(2048)
    best: dict[str, tuple[float, float]] = {name: (0.0, 0.0) for name in models}
    for r in range(args.rounds):
        for name, model in models.items():
            c0, t0 = time.process_time(), time.perf_counter()
            model.learn(args.timesteps, reset_num_timesteps=False)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            rate = (args.timesteps / wall, args.timesteps / cpu)
            best[name] = max(best[name], rate)
            print(f"  round {r}: {name} {rate[0]:,.0f} agent-steps/s ({rate[1]:,.0f} per CPU second)",
                  file=sys.stderr, flush=True)
    out = {"ours": best["ours"][0], "supersuit": best["supersuit"][0], "ratio": best["ours"][0] / best["supersuit"][0],
           "ours_cpu": best["ours"][1], "supersuit_cpu": best["supersuit"][1],
           "ratio_cpu": best["ours"][1] / best["supersuit"][1], "ppo_defaults": args.ppo_defaults,
           "timesteps": args.timesteps, "rounds": args.rounds, "threads": args.threads}
    print(f"SB3 PPO agent-steps/s: ours (PursuitVecEnv, 16 worlds) {out['ours']:,.0f}, SuperSuit over the "
          f"PettingZoo face {out['supersuit']:,.0f}: ratio {out['ratio']:.1f} (per CPU second {out['ratio_cpu']:.1f})")
    print(json.dumps(out), flush=True)
    return out


if __name__ == "__main__":
    main()
