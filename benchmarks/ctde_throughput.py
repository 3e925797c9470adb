"""Throughput of the centralised-training baselines (VDN, QMIX, IPPO, MAPPO) beside the DQN family's.

On paper-20x20-8v2 (8 predators, views 4x7x7, 28 features, 17 actions, global state 3x20x20)
at the quick budget's scale (E = 16 worlds, batch 256, MLP 256-256, replay 2^17 per agent),
each learner built by the training code itself (``build_teams``), and measured two ways:

- agent-steps/s: 100-step games in the 16 worlds against scripted fleeing prey, through the
  real rollout loop (``play_games``): every agent acts (epsilon 0.1, or sampling), the world
  steps, the learner stores the step (the global state too where the learner needs it); no
  updates. An agent-step is one agent's action in one world.
- updates/s: gradient steps per second of the learner's own ``update`` on what those games
  stored (replay learners: one sampled batch per step, 256 transitions per agent, VDN/QMIX
  256 joint steps of all 8 agents; IPPO/MAPPO: a whole 100-step rollout of the 16 worlds,
  4 epochs x 4 minibatches = 16 gradient steps per ``update`` of 3,200 samples each, the
  rollout's log-probabilities, values and advantages computed once per ``update``), and the
  samples per second those steps learn from.

Ratios and the derived columns use the CPU-time rates (this process's CPU seconds: with one
thread, what an idle machine would show; the wall-clock rates are printed too). The derived last
column, CPU seconds per quick-budget training episode (a 400-step game of the
16 worlds, then 64 gradient steps: the DQN family's and VDN/QMIX's updates_per_episode, and
IPPO's/MAPPO's 4 rollouts of 16), is what a run of the ``ctde`` figure spends per episode.

Each round measures every learner one after the other (acting, then updating), so load from
other processes hits all alike; figures are medians over rounds, ratios (against distributed
duelling DQN, the paper's method) medians of per-round ratios.

    OMP_NUM_THREADS=1 python benchmarks/ctde_throughput.py [--rounds 3] [--precision bfloat16] [--threads 1]

The last line is one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _learner_bench import _CPU_RATES, _median_ratio, _timeit  # noqa: E402
from _smoke import parse_args  # noqa: E402

from pursuit_marl.env import PursuitEnv  # noqa: E402
from pursuit_marl.learners.registry import ALGORITHMS  # noqa: E402
from pursuit_marl.training.config import LEARNER_FIELDS, TrainConfig  # noqa: E402
from pursuit_marl.training.rollout import play_games  # noqa: E402
from pursuit_marl.training.teams import build_teams, teams_by_side  # noqa: E402

#: (label, TrainConfig overrides); the first is the reference of the ratios
LEARNERS = (
    ("dueling_dqn (distributed)", {"algo": "dueling_dqn"}),
    ("dueling_dqn (centralised)", {"algo": "dueling_dqn", "mode": "centralised"}),
    ("dqn (distributed)", {"algo": "dqn"}),
    ("vdn (shared)", {"algo": "vdn"}),
    ("qmix (shared)", {"algo": "qmix"}),
    ("ippo (shared)", {"algo": "ippo"}),
    ("mappo (shared)", {"algo": "mappo"}),
)
QUICK = dict(num_envs=16, batch_size=256, replay_capacity=2**17, lr=1e-3, target_update=200)
GAME_STEPS, EPISODE_STEPS, EPISODE_UPDATES = 100, 400, 64
SMOKE = ["--rounds", "1", "--min-time", "0.01"]


class Bench:
    """One learner on the bench: its team, a world of 16, and what one act or update call covers."""

    def __init__(self, overrides: dict, precision: str) -> None:
        fields = {**QUICK, "precision": precision, **overrides}
        usable = set(ALGORITHMS[fields["algo"]].fields())
        fields = {k: v for k, v in fields.items() if k not in LEARNER_FIELDS or k in usable}
        self.config = TrainConfig.of(preset="paper-20x20-8v2", env={"max_steps": GAME_STEPS}, prey="flee",
                                  progress=False, **fields)
        world = self.config.world()
        self.env = PursuitEnv(world, num_envs=self.config.num_envs, seed=0)
        self.team, self.prey = teams_by_side(build_teams(self.config, world, torch.device("cpu")))
        self.learner = self.team.learner
        self.agent_steps = GAME_STEPS * self.config.num_envs * world.num_predators
        self.game = 0
        self.play()  # fills the replay memory / the rollout
        cfg = self.learner.config
        self.steps_per_update = cfg.epochs * cfg.minibatches if self.learner.on_policy else 1
        rows = self.learner.rows * (cfg.n_steps if self.learner.on_policy else 0)
        self.samples_per_step = (rows * self.learner.members_per_run // cfg.minibatches if self.learner.on_policy
                                 else cfg.batch_size * world.num_predators)

    def play(self) -> None:
        """One 100-step game of the 16 worlds, storing every step (an on-policy rollout restarts empty)."""
        if self.learner.on_policy:
            self.learner.rollout_len = 0
        seeds = [self.game * 1000 + e for e in range(self.config.num_envs)]
        play_games(self.env, self.team, self.prey, seeds, epsilon=0.1, config=None)
        self.game += 1

    def update(self) -> None:
        if self.learner.on_policy:
            self.learner.rollout_len = self.learner.config.n_steps  # the same full rollout every call
        self.learner.update()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--precision", choices=["float32", "bfloat16"], default="bfloat16",
                    help="the updates' precision (the quick budget's is bfloat16; acting is float32 in both)")
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads (default 1)")
    ap.add_argument("--min-time", type=float, default=1.0, help="seconds per measurement window")
    args = parse_args(ap, SMOKE, argv)
    torch.set_num_threads(args.threads)
    benches = {label: Bench(over, args.precision) for label, over in LEARNERS}
    # per learner and round: rates by the wall clock and by this process's CPU time (with one thread the
    # CPU-time rate is what an idle machine would show; the wall clock counts other processes' load too)
    rates: dict[str, dict[str, list[float]]] = {k: {"act": [], "act_cpu": [], "upd": [], "upd_cpu": []} for k in benches}
    for _ in range(args.rounds):
        for label, b in benches.items():
            r = rates[label]
            r["act"].append(_timeit(b.play, args.min_time) * b.agent_steps)
            r["act_cpu"].append(_CPU_RATES[-1] * b.agent_steps)
            r["upd"].append(_timeit(b.update, args.min_time) * b.steps_per_update)
            r["upd_cpu"].append(_CPU_RATES[-1] * b.steps_per_update)
    ref = rates[LEARNERS[0][0]]
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, updates in {args.precision}, "
          f"{args.rounds} rounds (medians; 'cpu' = per CPU-second of this process)")
    print(f"{'learner':28s} {'agent-steps/s':>14s} {'cpu':>9s} {'ratio':>6s} {'updates/s':>10s} {'cpu':>7s} "
          f"{'ratio':>6s} {'samples/s':>10s} {'s/episode':>10s}")
    out: dict[str, dict[str, float]] = {}
    for label, b in benches.items():
        r = rates[label]
        med = {k: statistics.median(v) for k, v in r.items()}
        # from the CPU-time rates: what a run alone on a core would take
        episode = EPISODE_STEPS * b.agent_steps / GAME_STEPS / med["act_cpu"] + EPISODE_UPDATES / med["upd_cpu"]
        out[label] = {"agent_steps_per_s": med["act"], "agent_steps_per_cpu_s": med["act_cpu"],
                      "act_ratio_cpu": _median_ratio(r["act_cpu"], ref["act_cpu"]),
                      "updates_per_s": med["upd"], "updates_per_cpu_s": med["upd_cpu"],
                      "update_ratio_cpu": _median_ratio(r["upd_cpu"], ref["upd_cpu"]),
                      "samples_per_update": b.samples_per_step, "samples_per_cpu_s": med["upd_cpu"] * b.samples_per_step,
                      "cpu_seconds_per_quick_episode": episode}
        o = out[label]
        print(f"{label:28s} {med['act']:14,.0f} {med['act_cpu']:9,.0f} {o['act_ratio_cpu']:6.2f} {med['upd']:10.1f} "
              f"{med['upd_cpu']:7.1f} {o['update_ratio_cpu']:6.2f} {o['samples_per_cpu_s']:10,.0f} {episode:10.1f}")
    print(json.dumps({"precision": args.precision, "threads": torch.get_num_threads(), "rounds": args.rounds,
                      "learners": out}))


if __name__ == "__main__":
    main()
