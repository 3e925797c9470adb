"""How long distributed duelling DQN takes to beat the scripted greedy team on paper-15x15-4v1.

Trains the paper's method (one network, memory and update per predator) against fleeing
prey, and every ``--eval-every`` episodes plays the learned team greedily in ``--games``
worlds on fixed seeds beside the scripted greedy predators on the same seeds. A run has
*beaten* greedy when the 95% CI of its mean team return lies wholly above greedy's (CIs
over games). Prints, per seed, the CPU minutes (the run's share of its group's process
CPU time) and wall minutes to that point, and a last JSON line.

The runs of ``--seeds`` train as one run group (one process). Evaluation does not touch the
runs' random streams, so a seed learns exactly as it does without it.

    python benchmarks/time_to_beat_greedy.py [--seeds 0,1] [--num-envs 64] [--updates 32] [--batch 512]
        [--lr 5e-4] [--target-update 400] [--episodes 400 | --plan-cpu-minutes 5] [--eval-every 20]
        [--games 1000] [--max-cpu-minutes 6] [--threads 1]

The defaults are the schedule the quick budget uses on this world, sized to 5 CPU-minutes per seed;
``--num-envs 16 --updates 64 --batch 256 --lr 1e-3 --target-update 200`` is the quick schedule of the
figures on 20x20.

``--plan-cpu-minutes M`` sizes the run to M CPU-minutes per seed instead of a number of episodes: the
first 4 episodes are timed, and the epsilon schedule is stretched to the episodes M minutes allow (so
settings of different costs per episode are compared at equal CPU time, each with its whole schedule).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))  # benchmarks/ is not a package: its helpers by path
from _smoke import parse_args  # noqa: E402
from pursuit_marl.env import PursuitEnv  # noqa: E402
from pursuit_marl.experiments.specs.budgets import BUDGETS  # noqa: E402
from pursuit_marl.experiments.specs.figures import schedule_of  # noqa: E402
from pursuit_marl.training.config import TrainConfig  # noqa: E402
from pursuit_marl.training.metrics import mean_ci95  # noqa: E402
from pursuit_marl.training.rollout import play_games, updates_after_game  # noqa: E402
from pursuit_marl.training.run import world_seeds  # noqa: E402
from pursuit_marl.training.teams import ScriptedTeam, build_teams, epsilon_schedule, teams_by_side  # noqa: E402

EVAL_SEED = 777_000
#: --smoke: one seed, 2 episodes of 2 worlds with one small update each, evaluated after each on 4 games.
SMOKE = ["--seeds", "0", "--num-envs", "2", "--updates", "1", "--batch", "32", "--capacity", "2000", "--episodes", "2",
         "--eval-every", "1", "--games", "4"]


def team_ci(returns: torch.Tensor) -> tuple[float, float, float]:
    return mean_ci95(returns.sum(1).tolist())


def evaluate(team, prey, world, runs: int, games: int) -> list[tuple[float, float, float]]:
    """Each run's learned team, greedy (epsilon 0, frozen), over ``games`` worlds on the evaluation seeds;
    the team's random streams and replay are left as they were."""
    learner = team.learner
    counter, frozen = learner.act_draws.counter, team.frozen
    team.frozen = True
    env = PursuitEnv(world, num_envs=runs * games, seed=EVAL_SEED)
    seeds = [EVAL_SEED + g for _ in range(runs) for g in range(games)]
    totals = play_games(env, team, prey, seeds, epsilon=0.0, stop_when_done=True)
    team.frozen, learner.act_draws.counter = frozen, counter
    return [team_ci(totals.returns[r * games:(r + 1) * games]) for r in range(runs)]


def _parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    # defaults: the schedule the quick budget's runs use on this world (fig6's), which learned most per
    # CPU-minute here (docs/benchmarks.md, "The quick schedule of each world"), sized to 5 CPU-minutes
    sched = schedule_of(BUDGETS["quick"], figure="fig6")
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--num-envs", type=int, default=sched["num_envs"])
    ap.add_argument("--updates", type=int, default=sched["updates_per_episode"], help="updates per episode")
    ap.add_argument("--batch", type=int, default=sched["batch_size"])
    ap.add_argument("--lr", type=float, default=sched["lr"])
    ap.add_argument("--target-update", type=int, default=sched["target_update"])
    ap.add_argument("--capacity", type=int, default=sched["replay_capacity"])
    ap.add_argument("--precision", default="bfloat16")
    ap.add_argument("--episodes", type=int, default=None,
                    help="planned episodes (the epsilon schedule is stretched to them); instead of --plan-cpu-minutes")
    ap.add_argument("--plan-cpu-minutes", type=float, default=None,
                    help="plan the episodes that this many CPU-minutes per seed allow (default 5, unless --episodes)")
    ap.add_argument("--eval-every", type=int, default=20)
    ap.add_argument("--games", type=int, default=1000,
                    help="evaluation games (1000: greedy's CI is half as wide as over 200; returns are heavy-tailed)")
    ap.add_argument("--max-cpu-minutes", type=float, default=6.0)
    ap.add_argument("--threads", type=int, default=1)
    args = parse_args(ap, SMOKE, argv)
    if args.episodes is None:
        args.episodes, args.plan_cpu_minutes = 400, args.plan_cpu_minutes or 5.0
    return args


def _greedy_score(world, games: int) -> tuple[float, float, float]:
    """The scripted greedy team's mean team return and its 95% CI over the evaluation games."""
    env = PursuitEnv(world, num_envs=games, seed=EVAL_SEED)
    return team_ci(play_games(env, ScriptedTeam("greedy", "predator", world), ScriptedTeam("flee", "prey", world),
                              [EVAL_SEED + g for g in range(games)], stop_when_done=True).returns)


def _train_until_beaten(args: argparse.Namespace, base: TrainConfig, seeds: list[int], greedy) -> tuple[int, dict, list]:
    """Train the seeds as one group, evaluating every ``eval_every`` episodes, until every seed beats greedy
    (or the CPU budget is spent): the planned episodes, each beating seed's first win, the evaluations."""
    configs = [base.replace(seed=s) for s in seeds]
    world, S, E = base.world(), len(seeds), base.num_envs
    env = PursuitEnv(world, num_envs=S * E, seed=0)
    predators, prey = teams_by_side(build_teams(base, world, "cpu", seeds=seeds))
    schedule = epsilon_schedule(base)
    cpu0, wall0 = time.process_time(), time.perf_counter()
    eval_cpu = 0.0  # evaluation's CPU time, not counted as training
    beaten: dict[int, dict] = {}
    history = []
    planned, episode = args.episodes, 0
    while episode < planned:
        play_games(env, predators, prey, world_seeds(configs, episode), schedule(episode), config=base)
        updates_after_game(predators, base)
        predators.take_losses()
        episode += 1
        if args.plan_cpu_minutes and episode == 1:
            cpu1 = time.process_time()
        if args.plan_cpu_minutes and episode == 4:  # size the run from episodes 2..4 (the first warms up)
            per_episode = (time.process_time() - cpu1) / 3 / S
            planned = max(5, int(args.plan_cpu_minutes * 60 / per_episode))
            base = base.replace(episodes=planned)
            configs = [c.replace(episodes=planned) for c in configs]
            schedule = epsilon_schedule(base)
            print(f"planned {planned} episodes ({per_episode:.2f} CPU-s per episode per seed)", flush=True)
        if episode % args.eval_every:
            continue
        c = time.process_time()
        scores = evaluate(predators, prey, world, S, args.games)
        eval_cpu += time.process_time() - c
        cpu_min = (time.process_time() - cpu0 - eval_cpu) / 60 / S
        wall_min = (time.perf_counter() - wall0) / 60
        history.append({"episode": episode, "cpu_minutes_per_run": cpu_min, "scores": [s[0] for s in scores]})
        for seed, (m, lo, hi) in zip(seeds, scores):
            if seed not in beaten and lo > greedy[2]:
                beaten[seed] = {"episode": episode, "cpu_minutes": cpu_min, "wall_minutes": wall_min,
                                "learned": [m, lo, hi]}
        print(f"episode {episode}: {cpu_min:.1f} CPU-min per run, {wall_min:.1f} min wall; learned "
              + ", ".join(f"{m:.1f} [{lo:.1f}, {hi:.1f}]" for m, lo, hi in scores)
              + f"; beaten by {sorted(beaten) or 'none'}", flush=True)
        if len(beaten) == S or cpu_min >= args.max_cpu_minutes:
            break
    return planned, beaten, history


def main(argv: list[str] | None = None) -> None:
    args = _parse(argv)
    torch.set_num_threads(args.threads)
    seeds = [int(s) for s in args.seeds.split(",")]
    base = TrainConfig.of(preset="paper-15x15-4v1", prey="flee", episodes=args.episodes, num_envs=args.num_envs,
                       updates_per_episode=args.updates, batch_size=args.batch, lr=args.lr,
                       target_update=args.target_update, replay_capacity=args.capacity, precision=args.precision,
                       eps_scale=True, progress=False)
    greedy = _greedy_score(base.world(), args.games)
    print(f"greedy team: {greedy[0]:.1f} [{greedy[1]:.1f}, {greedy[2]:.1f}] over {args.games} games; settings: "
          f"E={base.num_envs} updates={args.updates} batch={args.batch} lr={args.lr} target_update={args.target_update} "
          f"{args.precision}, {len(seeds)} seed(s) in one group, {torch.get_num_threads()} thread(s)", flush=True)
    planned, beaten, history = _train_until_beaten(args, base, seeds, greedy)
    minutes = [beaten[s]["cpu_minutes"] if s in beaten else None for s in seeds]
    print(json.dumps({"greedy": greedy, "seeds": seeds, "planned_episodes": planned, "cpu_minutes_to_beat_greedy": minutes,
                      "beaten": {str(k): v for k, v in beaten.items()}, "settings": vars(args), "history": history}))

if __name__ == "__main__":
    main()
