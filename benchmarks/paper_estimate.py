"""An estimate of the wall time of ``reproduce all --budget paper`` on this machine, from measured costs.

The paper's schedule (Algorithm 1, Table 2): one world, a 400-step game, then 1000 updates of
512 per agent; 2000 episodes per run (2100 for fig6); 5 seeds. Each (figure, variant)'s seeds
train as one run group (runs of identical settings, e.g. the baseline shared by figs 4, 5, 9
and 10, once). For every distinct variant this builds the real run group on ``--device`` and
measures the cost of one env step of the group (act, step, store) and of one update, then

    group time = episodes x (400 x step + updates per episode x update)

(A2C updates every n_steps steps instead). The groups share ``--workers`` workers (one group
per worker at a time, longest first); the estimate is the longest worker's total. Prints a table
and a last JSON line.

    python benchmarks/paper_estimate.py [--device cpu|cuda] [--workers 2] [--steps 20] [--updates 3]
"""

from __future__ import annotations

import argparse
import heapq
import json
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))  # benchmarks/ is not a package: its helpers by path
from _smoke import parse_args  # noqa: E402
from pursuit_marl.env import PursuitEnv  # noqa: E402
from pursuit_marl.experiments.running.results_tree import settings_key  # noqa: E402
from pursuit_marl.experiments.specs.figures import BUDGETS, FIGURES, run_config  # noqa: E402
from pursuit_marl.training.run import world_seeds  # noqa: E402
from pursuit_marl.training.teams import build_teams, teams_by_side  # noqa: E402

#: --smoke: fig4's variants, one seed each, timed on 2 steps and 1 update.
SMOKE = ["--figures", "fig4", "--seeds", "1", "--steps", "2", "--updates", "1"]


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def measure(configs, device: str, steps: int, updates: int) -> tuple[float, float, int]:
    """(seconds per env step of the group, seconds per update, updates per episode) for a run group."""
    base = configs[0].replace(device=device)
    world = base.world()
    env = PursuitEnv(world, num_envs=len(configs) * base.num_envs, device=device, seed=0)
    teams = build_teams(base, world, torch.device(device), seeds=[c.seed for c in configs])
    predators, prey = teams_by_side(teams)
    obs = env.reset(seed=world_seeds(configs, 0))
    for team in teams:
        team.start_episode()
    learner = predators.learner
    window = getattr(learner.config, "window", 2) + 2
    t_step = 0.0
    for t in range(max(steps, window) + 2):
        t0 = time.perf_counter()
        global_map = env.global_map() if predators.needs_global_map else None
        predator_actions, prey_actions = predators.act(env, obs, 0.5, global_map), prey.act(env, obs, 0.5, global_map)
        res = env.step(predator_actions, prey_actions)
        nxt = env.global_map() if predators.needs_global_map else None
        for team, a in ((predators, predator_actions), (prey, prey_actions)):
            team.observe(obs, a, res, global_map, nxt)
        obs = res.obs
        _sync(device)
        if t >= 2:  # after warm-up
            t_step += time.perf_counter() - t0
        if learner.on_policy and learner.ready():
            learner.update()
    t_step /= max(steps, window)
    if learner.on_policy:  # a full rollout, then its update
        while not learner.ready():
            global_map = env.global_map() if predators.needs_global_map else None
            predator_actions, prey_actions = predators.act(env, obs, 0.5, global_map), prey.act(env, obs, 0.5, global_map)
            res = env.step(predator_actions, prey_actions)
            nxt = env.global_map() if predators.needs_global_map else None
            predators.observe(obs, predator_actions, res, global_map, nxt)
            obs = res.obs
    learner.update()  # warm-up
    _sync(device)
    t0 = time.perf_counter()
    for _ in range(updates):
        if learner.on_policy:
            learner.rollout_len = learner.config.n_steps  # re-use the rollout: the cost is the same
        learner.update()
    _sync(device)
    max_steps = world.max_steps
    if learner.on_policy:
        per_episode = max_steps // learner.config.n_steps
    else:
        per_episode = max_steps // base.learn_every if base.learn_every else base.updates_per_episode
    return t_step, (time.perf_counter() - t0) / updates, per_episode


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=None, help="seeds per variant (default: the paper budget's)")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--updates", type=int, default=3)
    ap.add_argument("--figures", default="all")
    ap.add_argument("--threads", type=int, default=0)
    args = parse_args(ap, SMOKE, argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    budget = BUDGETS["paper"]
    seeds = budget.seeds if args.seeds is None else args.seeds
    names = list(FIGURES) if args.figures == "all" else args.figures.split(",")
    seen: dict[str, str] = {}
    rows = []
    for name in names:
        fig = FIGURES[name]
        for v in fig.variants:
            configs = [run_config(fig, v, budget, s) for s in range(seeds)]
            key = settings_key(configs[0].replace(seed=0))
            label = f"{name}/{v.name}"
            if key in seen:
                rows.append({"group": label, "same_as": seen[key]})
                continue
            seen[key] = label
            step, upd, per_episode_updates = measure(configs, args.device, args.steps, args.updates)
            c = configs[0]
            episode = c.world().max_steps * step + per_episode_updates * upd
            total = c.episodes * episode
            rows.append({"group": label, "episodes": c.episodes, "step_ms": step * 1e3, "update_ms": upd * 1e3,
                         "updates_per_episode": per_episode_updates, "episode_s": episode, "hours": total / 3600})
            print(f"{label:28s} {c.episodes:5d} episodes: step {step * 1e3:7.2f} ms, update {upd * 1e3:8.1f} ms "
                  f"x {per_episode_updates}: {episode:7.1f} s per episode, {total / 3600:8.1f} h for {seeds} seeds",
                  flush=True)
    loads = [0.0] * args.workers  # longest first onto the least-loaded worker
    heapq.heapify(loads)
    for h in sorted((r["hours"] for r in rows if "hours" in r), reverse=True):
        heapq.heappush(loads, heapq.heappop(loads) + h)
    total = max(loads)
    device = torch.cuda.get_device_name() if args.device.startswith("cuda") else "CPU"
    print(f"reproduce {args.figures} --budget paper ({seeds} seeds) on {device} with {args.workers} worker(s): "
          f"about {total:.1f} hours ({total / 24:.1f} days); twin variants trained once: "
          + ", ".join(f"{r['group']} = {r['same_as']}" for r in rows if "same_as" in r))
    print(json.dumps({"device": device, "workers": args.workers, "seeds": seeds, "hours": total, "groups": rows,
                      "threads": torch.get_num_threads()}))


if __name__ == "__main__":
    main()
