"""The budgets of a reproduction: the scale (episodes, updates, worlds, seeds) and each algorithm's
own settings at that scale. ``paper`` is the paper's scale; ``quick`` a figure in tens of minutes on
a 2-core CPU; ``smoke`` everything end to end in seconds. Budget settings are plain TrainConfig
fields, so each run's ``config.json`` records the budget it ran under; to recalibrate ``quick``, edit
``BUDGETS``, ``TUNED_QUICK`` and ``SWEPT_QUICK`` here: the only place those numbers live.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ...learners.registry import DQN_FAMILY


@dataclass(frozen=True)
class Budget:
    """The scale of a reproduction: TrainConfig overrides for every run, episodes per figure, seeds.

    ``episodes`` maps figure name -> episodes; a figure not listed uses its
    ``paper_episodes`` (``episodes=None``) or ``episodes["default"]``. ``figure_algo_overrides``
    maps figure name -> algorithm -> settings: a tuning sweep's picks for that figure's world, or
    an update schedule measured for it, applied over ``algo_overrides`` for that figure only (so
    that tuning Fig. 11's algorithms does not change the runs of the figures that share an
    algorithm with it).
    ``env`` is merged under each variant's own env overrides. ``algo_overrides`` maps an
    algorithm name -> its own settings at this budget (learning rate, DRQN's window
    batches, a sweep's picks), applied over ``overrides`` and under the figure's and
    the variant's own overrides.
    """

    name: str
    description: str
    seeds: int
    """The seed count fixed in advance: ``reproduce`` runs seeds 0..seeds-1 of every variant, and every table,
    plot and test of the report reads each variant's first ``seeds`` (more seeds in a tree, run to top a test
    up, are read by none)."""
    overrides: dict
    env: dict = field(default_factory=dict)
    episodes: dict | None = None
    algo_overrides: dict = field(default_factory=dict)
    figure_algo_overrides: dict = field(default_factory=dict)
    prey_episodes: int = 40
    """Episodes the shared prey of each world and seed train for (against scripted greedy predators)."""
    prey_overrides: dict = field(default_factory=dict)
    """Settings of the prey runs over the prey's own block (``training.prey.PREY_LEARNER``): smoke's tiny ones."""

    def episodes_for(self, figure) -> int:
        """Episodes of a figure spec's runs (its ``budget_figure``'s where it tunes another figure)."""
        if self.episodes is None:
            return figure.paper_episodes
        return int(self.episodes.get(figure.budget_figure or figure.name, self.episodes["default"]))

    def settings(self) -> dict[str, Any]:
        """Everything this budget sets, for the report."""
        d: dict[str, Any] = {"seeds": self.seeds}
        d["episodes"] = "each figure's paper episode count" if self.episodes is None else dict(self.episodes)
        d.update(self.overrides)
        if self.env:
            d["env"] = dict(self.env)
        for algo, over in self.algo_overrides.items():
            if over:
                d[f"{algo} runs"] = dict(over)
        for figure, picks in self.figure_algo_overrides.items():
            for algo, over in picks.items():
                if over:
                    d[f"{figure} {algo} runs"] = dict(over)
        return d


# Settings common to every experiment run whatever the budget: the protocol (the runs' prey are the
# results tree's shared trained prey: experiments/specs/shared_prey.py).
COMMON_OVERRIDES: dict[str, Any] = {"progress": False, "device": "cpu", "prey": "learned"}


def _per_algo(dqn: dict, drqn: dict | None = None, a2c: dict | None = None) -> dict[str, dict]:
    """algo_overrides giving every DQN-family algorithm ``dqn``, DRQN ``dqn`` + ``drqn``, A2C ``a2c``."""
    out = {algo: dict(dqn) for algo in DQN_FAMILY}
    out["drqn"] = {**dqn, **(drqn or {})}
    out["a2c"] = dict(a2c or {})
    return out


# The quick budget's per-algorithm settings of Fig. 11's algorithms, from the tuning sweep
# (SWEEPS["sweep_fig11"]; `pursuit-marl report` writes its summary, with the picks, from the sweep's runs, which are
# not committed: SWEPT_QUICK["fig11"] below records the picks). Until the sweep has run: the DQN family's learning rate and target
# period of the previous quick budget, A2C its own default learning rate.
TUNED_QUICK: dict[str, dict] = {
    **{algo: {"lr": 1e-3, "target_update": 200} for algo in DQN_FAMILY},
    "drqn": {"lr": 1e-3, "target_update": 200},
    "a2c": {"lr": 7e-4},  # A2C's own default (A2CConfig.lr)
    # the ctde figure's baselines (SWEEPS["sweep_ctde"], docs/sweeps/ctde.md): the value-decomposition
    # learners sync their target as often as the DQN family does at this budget (their default 1000 would
    # be 3 syncs in a 3,200-update run)
    "vdn": {"target_update": 200},
    "qmix": {"target_update": 200},
}

# The tuning sweeps' picks at the quick budget, per figure and algorithm (applied to that figure's runs
# only): SWEEPS["sweep_fig11"] for Fig. 11's algorithms on its 30x30 world, SWEEPS["sweep_ctde"] for the
# ctde figure's methods. `pursuit-marl report` writes each sweep's summary (docs/sweeps/<figure>.md),
# which prints the dict to put here. A figure missing here runs with TUNED_QUICK's settings.
SWEPT_QUICK: dict[str, dict[str, dict]] = {
    # sweep_fig11 (its runs not committed, so no docs/sweeps/fig11.md): 6 settings per algorithm, 1 seed each
    # (seed 1000), picked by the area under the curve
    "fig11": {"dueling_dqn": {"lr": 0.001, "target_update": 100}, "dqn": {"lr": 0.001, "target_update": 400},
              "double_dqn": {"lr": 0.001, "target_update": 100}, "a2c": {"lr": 0.0003, "n_steps": 5},
              "drqn": {"lr": 0.001, "target_update": 100}},
    # docs/sweeps/ctde.md: three learning rates a factor 3 apart per method (specs._CTDE_LRS, each pick inside
    # its grid), 3 seeds each (seeds 1000-1002, against their own shared prey), by the area under the
    # evaluation curve against the shared prey
    "ctde": {"dueling_dqn": {"lr": 0.001}, "vdn": {"lr": 0.0001}, "qmix": {"lr": 0.0003}, "ippo": {"lr": 0.001},
             "mappo": {"lr": 0.01}},
}

# The quick budget's update schedule for fig6's world (paper-15x15-4v1: four predators, one prey), over
# the quick schedule below: 64 worlds per episode, 32 updates of 512, lr 5e-4, target sync 400.
# Measured (docs/benchmarks.md, "The quick schedule of each world"): on that world it learns more per
# CPU-minute (benchmarks/time_to_beat_greedy.py: the learned team beats the greedy one, CIs apart, in 3.6-5.4
# CPU-minutes in 4 seeds, where the 16-world schedule had not in 5.3; budget_ab.py, a benchmark removed after
# 85c2a1e, on fig6: final 323 [107, 540] against 204 [-299, 708], 144 episodes against 180 at 10% less CPU per run; the
# figure keeps its 180 episodes, 227 CPU s per run against 207), while on fig4's 20x20 8v2
# world it learns less at the same cost (1065 [788, 1342] against 1552 [911, 2194]), so the figures on
# 20x20 and 30x30 keep the quick schedule.
_QUICK_SCHEDULE_15X15 = dict(num_envs=64, updates_per_episode=32, batch_size=512, lr=5e-4, target_update=400)

# Table 2 (the paper's algorithm; applied to its DQN family and DRQN), Algorithm 1, and the conv layers.
_PAPER_SCHEDULE = dict(num_envs=1, updates_per_episode=1000, batch_size=512, replay_capacity=2**20,
                       target_update=1000, gamma=0.99)
_QUICK_SCHEDULE = dict(num_envs=16, updates_per_episode=64, batch_size=256, replay_capacity=2**17)

BUDGETS: dict[str, Budget] = {
    "paper": Budget(
        name="paper",
        description="the paper's scale: Table 2's hyper-parameters, 1000 updates of 512 after each 400-step "
                    "episode, one world, conv torso, 5 seeds",
        seeds=5,
        overrides=dict(**_PAPER_SCHEDULE, torso="conv", checkpoint_every=50),
        episodes=None,
        prey_episodes=200,
        # DRQN batches are windows of burn_in + seq_len steps: 32 of them hold about as many steps as 512 transitions
        algo_overrides=_per_algo({"lr": 1e-4}, drqn={"batch_size": 32}),
    ),
    # Calibrate here: each figure must finish within ~20 minutes on a 2-core CPU (i.e. seeds * variants
    # runs on 2 workers) and still show learning.
    "quick": Budget(
        name="quick",
        description="a scaled-down schedule: fewer episodes, several worlds per episode, fewer and smaller "
                    "updates in bfloat16 mixed precision, the epsilon schedule stretched to the run, 5 seeds",
        seeds=5,
        overrides=dict(**_QUICK_SCHEDULE, eps_scale=True, checkpoint_every=10, precision="bfloat16"),
        # DRQN's update replays 32 windows of 16 learned steps (512 transitions, twice a DQN batch of
        # 256), so half the updates learn from as many transitions per episode, at its far higher cost
        # per update (a GRU unrolled over 24 steps).
        algo_overrides={algo: {**TUNED_QUICK.get(algo, {}), **extra} for algo, extra in
                        {**{a: {} for a in TUNED_QUICK},
                         **_per_algo({}, drqn={"updates_per_episode": 32, "batch_size": 32})}.items()},
        # Calibrated in CPU seconds per run (docs/benchmarks.md, "The quick budget, per figure"): with scripted
        # prey 183-207 s for 50 episodes on 20x20, 445-450 s for fig6's 180 on 15x15 (three stages of 60;
        # 30-episode stages made P per stage noise), 101-121 s on 30x30 (DQN family, A2C), 214-233 s (DRQN);
        # 25 episodes (12 for fig11) were too few to show learning. bfloat16 products (measured on a CPU with AMX; on one without bfloat16 units
        # learners/precision.py emulates them at about float32's cost) buy 64 updates per episode instead of 32.
        # The torso stays the MLP: MAgent's conv torso costs 2.1-2.7x its CPU time per episode and ends below it
        # at one CPU budget (docs/benchmarks.md, "Levers measured as A/Bs"); the report lists it as a deviation.
        episodes={"default": 50, "fig6": 180, "fig11": 32},
        figure_algo_overrides={**SWEPT_QUICK, "fig6": {"dueling_dqn": _QUICK_SCHEDULE_15X15}},
    ),
    "smoke": Budget(
        name="smoke",
        description="a seconds-long end-to-end check of the whole pipeline (not a result): 20-step games, "
                    "3 episodes, 2 updates of 16 per episode, 2 seeds",
        seeds=2,
        overrides=dict(num_envs=1, updates_per_episode=2, batch_size=16, replay_capacity=4096,
                       target_update=10, eps_scale=True, checkpoint_every=1, hidden=(32,),
                       seq_len=4, burn_in=2, rnn_hidden=16, n_steps=5),
        env={"max_steps": 20},
        episodes={"default": 3},
        prey_episodes=2,
        prey_overrides=dict(num_envs=1, updates_per_episode=2, batch_size=16, replay_capacity=4096, hidden=(16,)),
    ),
}


