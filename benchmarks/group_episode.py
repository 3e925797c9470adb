"""Where a run's episode goes, alone and in a run group: the rollout and the updates, in CPU seconds.

fig4's graded variant at the quick budget (paper-20x20-8v2, 16 worlds, 64 bfloat16 updates of
8 x 256 per episode), the predators' learning only; for each group size S, episodes 2..K of one
group are timed with ``time.process_time`` and divided by S (CPU time: not inflated by other work
on a shared machine).

    python benchmarks/group_episode.py [--sizes 1,5] [--episodes 3] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from pursuit_marl.env import PursuitEnv
from pursuit_marl.experiments.specs import BUDGETS, FIGURES, run_config
from pursuit_marl.training.rollout import play_games, updates_after_game
from pursuit_marl.training.run import world_seeds
from pursuit_marl.training.teams import build_teams, teams_by_side


def per_run_costs(S: int, episodes: int) -> list[tuple[float, float]]:
    fig = FIGURES["fig4"]
    cfg = run_config(fig, fig.variant("graded"), BUDGETS["quick"], 0)
    configs = [cfg.replace(seed=s) for s in range(S)]
    world = cfg.world()
    env = PursuitEnv(world, num_envs=S * cfg.num_envs, seed=0)
    predators, prey = teams_by_side(build_teams(cfg, world, "cpu", seeds=[c.seed for c in configs]))
    out = []
    for episode in range(episodes):
        c0 = time.process_time()
        play_games(env, predators, prey, world_seeds(configs, episode), 1.0, config=cfg)
        c1 = time.process_time()
        updates_after_game(predators, cfg)
        c2 = time.process_time()
        if episode > 0:  # the first warms up
            out.append(((c1 - c0) / S, (c2 - c1) / S))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1,5")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    result = {}
    for S in (int(s) for s in args.sizes.split(",")):
        costs = per_run_costs(S, args.episodes)
        result[S] = costs
        for rollout, updates in costs:
            print(f"S={S}: per run, rollout {rollout:.2f} s CPU, updates {updates:.2f} s CPU, "
                  f"episode {rollout + updates:.2f} s CPU", flush=True)
    print(json.dumps({"per_run_rollout_and_updates_cpu_s": result, "threads": args.threads}))


if __name__ == "__main__":
    main()
