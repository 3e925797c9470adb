"""The paper's experiments as data: one spec per figure, the claims it makes, and the budgets.

A *figure* (``FigureSpec``) names a world, the variants it compares (each a set
of ``TrainConfig`` overrides) and the claims the paper makes about them, quoted.
A *claim* is tested by one or more ``Test``s: a statistic of each run's logged
metrics (``STATISTICS``), compared across variants (or stages of one variant)
per seed, and judged from its 95% confidence interval (``report.verdict``).

A *budget* (``Budget``) sets the scale: how many episodes, updates, worlds and
seeds. ``paper`` is the paper's scale; ``quick`` fits a figure into about 20
minutes on a 2-core CPU; ``smoke`` runs everything end to end in seconds.
Budget settings are plain ``TrainConfig`` fields, so each run's ``config.json``
records the budget it ran under. To recalibrate ``quick``, edit ``BUDGETS``
below: it is the only place those numbers live.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..learners.registry import ALGORITHMS
from ..training.config import LEARNER_FIELDS, TrainConfig

# ---------------------------------------------------------------------------- claims


@dataclass(frozen=True)
class Test:
    """One comparison that decides (part of) a claim.

    ``kind``:

    - ``greater`` / ``less``: stat_a(a) - stat_b(b), per seed, is > 0 / < 0.
    - ``similar``: the difference lies within +-margin, margin = ``margin_rel`` times
      the larger |mean| of the two statistics.
    - ``near_zero``: stat_a(a) lies within +-margin of zero, margin = ``margin_rel``
      times |mean stat_b(b)| (the reference scale), or ``margin_abs`` when given.

    ``b`` and ``stat_b`` default to ``a`` and ``stat_a``; a test of one variant
    across two statistics (``learns``: final vs initial) names only ``a``.
    """

    kind: str
    a: str
    stat_a: str
    b: str | None = None
    stat_b: str | None = None
    margin_rel: float = 0.10
    margin_abs: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("greater", "less", "similar", "near_zero"):
            raise ValueError(f"Test.kind {self.kind!r}: choose greater, less, similar or near_zero")
        for s in (self.stat_a, self.stat_b):
            if s is not None and s not in STATISTICS:
                raise ValueError(f"unknown statistic {s!r}; known: {', '.join(STATISTICS)}")

    @property
    def var_b(self) -> str:
        return self.b if self.b is not None else self.a

    @property
    def st_b(self) -> str:
        return self.stat_b if self.stat_b is not None else self.stat_a


@dataclass(frozen=True)
class Claim:
    """A statement of the paper (``quote``, verbatim), tested by ``tests`` (each judged on its own).

    ``reading`` says how the quote is read where that is not obvious from the tests.
    """

    quote: str
    tests: tuple[Test, ...]
    reading: str = ""


# Statistic name -> description. The functions are in report.py (they read metrics);
# the names live here so that specs can be validated without importing the report.
STATISTICS: dict[str, str] = {
    "initial": "mean team return over the first 10% of episodes",
    "early": "mean team return over the first third of episodes",
    "final": "mean team return over the last 10% of episodes",
    "overall": "mean team return over all episodes (area under the learning curve)",
    "p_early": "cooperative capability P (population std of per-agent mean reward per step) in the early stage",
    "p_middle": "cooperative capability P in the middle stage",
    "p_later": "cooperative capability P in the later stage",
    "p_overall": "cooperative capability P over the whole run",
    "share_dev": "largest relative deviation of a predator's contribution share from the equal share 1/N, "
                 "over the whole run",
    "share_dev_early": "share_dev over the early stage",
    "share_dev_later": "share_dev over the later stage",
}

# ---------------------------------------------------------------------------- figures


@dataclass(frozen=True)
class Variant:
    """One learning curve of a figure: a directory name, the paper's label, TrainConfig overrides."""

    name: str
    label: str
    overrides: dict = field(default_factory=dict)


@dataclass(frozen=True)
class FigureSpec:
    name: str
    title: str
    paper_figures: str
    preset: str
    variants: tuple[Variant, ...]
    claims: tuple[Claim, ...]
    paper_episodes: int
    episodes_note: str
    stages: int = 0  # > 0: split the run into this many equal stages (fig6)
    overrides: dict = field(default_factory=dict)  # TrainConfig overrides common to every variant

    def variant(self, name: str) -> Variant:
        for v in self.variants:
            if v.name == name:
                return v
        raise KeyError(f"{self.name} has no variant {name!r}; it has {', '.join(v.name for v in self.variants)}")


_DEFAULT_EPISODES = 2000
_DEFAULT_NOTE = ("the paper does not state the episode count of this figure; 2000 is assumed "
                 "(the scale of its 2100-episode cooperation experiment)")

FIGURES: dict[str, FigureSpec] = {}


def _fig(spec: FigureSpec) -> None:
    for claim in spec.claims:
        for t in claim.tests:
            for v in (t.a, t.var_b):
                spec.variant(v)  # raises on a typo
    FIGURES[spec.name] = spec


_fig(FigureSpec(
    name="fig4",
    title="Sparse versus graded reward",
    paper_figures="Fig. 4",
    preset="paper-20x20-8v2",
    variants=(
        Variant("sparse", "Direct sparse reward", {"env": {"reward_mode": "sparse"}}),
        Variant("graded", "Graded reward", {"env": {"reward_mode": "graded"}}),
    ),
    claims=(
        Claim("under this reward function, the predator agents could not learn to capture the prey agents "
              "successfully ... the reward gradually converges to zero",
              (Test("near_zero", "sparse", "final", "graded", "final"),)),
        Claim("the agents can learn to maximise the reward value",
              (Test("greater", "sparse", "final", "sparse", "initial"),)),
        Claim("In order to introduce more intermediate reward, we design the reward function as follows",
              (Test("greater", "graded", "final", "graded", "initial"),
               Test("greater", "graded", "final", "sparse", "final")),
              reading="the graded reward is the remedy for the sparse one: it learns, and ends above it"),
    ),
    paper_episodes=_DEFAULT_EPISODES,
    episodes_note=_DEFAULT_NOTE,
))

_fig(FigureSpec(
    name="fig5",
    title="Centralised versus distributed duelling DQN",
    paper_figures="Fig. 5",
    preset="paper-20x20-8v2",
    variants=(
        Variant("distributed", "Distributed duelling DQN", {"mode": "distributed"}),
        Variant("centralised", "Centralised duelling DQN", {"mode": "centralised"}),
    ),
    claims=(
        Claim("it is clear that the distributed duelling DQN is far more efficient than the centralised DQN, "
              "especially in the early stage",
              (Test("greater", "distributed", "early", "centralised", "early"),)),
        Claim("the total reward value at the end of convergence is similar",
              (Test("similar", "distributed", "final", "centralised", "final"),)),
    ),
    paper_episodes=_DEFAULT_EPISODES,
    episodes_note=_DEFAULT_NOTE,
))

_fig(FigureSpec(
    name="fig6",
    title="Cooperative capability of four predators",
    paper_figures="Figs. 6-8",
    preset="paper-15x15-4v1",
    variants=(Variant("distributed", "Distributed duelling DQN", {}),),
    claims=(
        Claim("the performance of the four agents is almost the same over the entire period",
              (Test("near_zero", "distributed", "share_dev", margin_abs=0.10),),
              reading="every predator's share of the team reward is within 10% (relative) of 1/4"),
        Claim("At the beginning of learning, the agents may not be able to cooperate over their behaviours, so "
              "the performance difference between the agents is still huge. ... the difference in the performance "
              "between the agents in the later period will be much smaller",
              (Test("less", "distributed", "p_later", "distributed", "p_early"),
               Test("less", "distributed", "share_dev_later", "distributed", "share_dev_early")),
              reading="P (Fig. 8) is smaller in the later stage than in the early one; so is the spread of "
                      "the contribution shares (Fig. 7), which does not grow with the size of the rewards"),
    ),
    paper_episodes=2100,
    episodes_note="the paper states 2100 episodes in three stages of 700 (early, middle, later)",
    stages=3,
))

_fig(FigureSpec(
    name="fig9",
    title="Influence of random obstacles",
    paper_figures="Fig. 9",
    preset="paper-20x20-8v2",
    variants=(
        Variant("obstacles40", "40 random obstacles", {"env": {"num_obstacles": 40}}),
        Variant("no_obstacles", "No obstacles", {"env": {"num_obstacles": 0}}),
    ),
    claims=(
        Claim("The agents show excellent learning efficiency with obstacles",
              (Test("greater", "obstacles40", "final", "obstacles40", "initial"),)),
        Claim("obstacles can hinder the move of prey agents, which can facilitate the learning of predators "
              "accordingly",
              (Test("greater", "obstacles40", "early", "no_obstacles", "early"),),
              reading="the paper offers this as a speculation; read as: with obstacles the predators learn "
                      "faster early on than without"),
    ),
    paper_episodes=_DEFAULT_EPISODES,
    episodes_note=_DEFAULT_NOTE,
))

_fig(FigureSpec(
    name="fig10",
    title="Influence of epsilon descent methods",
    paper_figures="Fig. 10",
    preset="paper-20x20-8v2",
    variants=(
        Variant("piecewise", "Piecewise descent", {"epsilon": "piecewise"}),
        Variant("exponential", "Exponential descent", {"epsilon": "exponential"}),
    ),
    claims=(
        Claim("the learning efficiency of the agent with piecewise descent is higher than the exponential "
              "descent method",
              (Test("greater", "piecewise", "overall", "exponential", "overall"),)),
    ),
    paper_episodes=_DEFAULT_EPISODES,
    episodes_note=_DEFAULT_NOTE,
))

_fig(FigureSpec(
    name="fig11",
    title="Different learning algorithms",
    paper_figures="Fig. 11",
    preset="paper-30x30-8v2",
    variants=(
        Variant("dueling_dqn", "Distributed duelling DQN", {"algo": "dueling_dqn"}),
        Variant("dqn", "DQN", {"algo": "dqn"}),
        Variant("double_dqn", "Double DQN", {"algo": "double_dqn"}),
        Variant("a2c", "A2C", {"algo": "a2c"}),
        # DRQN batches are windows of burn_in + seq_len steps: 32 of them hold about as many steps as 512 transitions
        Variant("drqn", "DRQN", {"algo": "drqn", "batch_size": 32}),
    ),
    claims=(
        Claim("the learning efficiency of distributed duelling DQN is comparable with many existing algorithms",
              (Test("similar", "dueling_dqn", "final", "dqn", "final"),
               Test("similar", "dueling_dqn", "final", "double_dqn", "final")),
              reading="comparable = final team return within 10% of DQN's and double DQN's"),
        Claim("the final reward of distributed duelling DQN is a bit lower than the double-DQN and naive DQN "
              "algorithms",
              (Test("less", "dueling_dqn", "final", "double_dqn", "final"),
               Test("less", "dueling_dqn", "final", "dqn", "final"))),
        Claim("the learning efficiency in the early stage is better",
              (Test("greater", "dueling_dqn", "early", "double_dqn", "early"),
               Test("greater", "dueling_dqn", "early", "dqn", "early"))),
        Claim("The A2C and the DRQN algorithms all perform far worse than the distributed duelling DQN algorithm",
              (Test("greater", "dueling_dqn", "overall", "a2c", "overall"),
               Test("greater", "dueling_dqn", "overall", "drqn", "overall"))),
    ),
    paper_episodes=_DEFAULT_EPISODES,
    episodes_note=_DEFAULT_NOTE,
))

FIGURE_NAMES: tuple[str, ...] = tuple(FIGURES)


def figures_for(name: str) -> list[FigureSpec]:
    """``all`` or one figure name -> the figure specs."""
    if name == "all":
        return list(FIGURES.values())
    if name not in FIGURES:
        raise KeyError(f"unknown figure {name!r}; choose one of: {', '.join(FIGURE_NAMES)}, all")
    return [FIGURES[name]]


# ---------------------------------------------------------------------------- budgets


@dataclass(frozen=True)
class Budget:
    """The scale of a reproduction: TrainConfig overrides for every run, episodes per figure, seeds.

    ``episodes`` maps figure name -> episodes; a figure not listed uses its
    ``paper_episodes`` (``episodes=None``) or ``episodes["default"]``.
    ``env`` is merged under each variant's own env overrides. ``algo_overrides`` maps an
    algorithm name -> overrides applied after the variant's, for settings whose fair value
    differs by algorithm within one budget (DRQN replays windows, not single transitions).
    """

    name: str
    description: str
    seeds: int
    overrides: dict
    env: dict = field(default_factory=dict)
    episodes: dict | None = None
    algo_overrides: dict = field(default_factory=dict)

    def episodes_for(self, figure: FigureSpec) -> int:
        if self.episodes is None:
            return figure.paper_episodes
        return int(self.episodes.get(figure.name, self.episodes["default"]))

    def settings(self) -> dict[str, Any]:
        """Everything this budget sets, for the report."""
        d: dict[str, Any] = {"seeds": self.seeds}
        d["episodes"] = "each figure's paper episode count" if self.episodes is None else dict(self.episodes)
        d.update(self.overrides)
        if self.env:
            d["env"] = dict(self.env)
        for algo, over in self.algo_overrides.items():
            d[f"{algo} runs"] = dict(over)
        return d


# Settings common to every experiment run whatever the budget.
COMMON_OVERRIDES: dict[str, Any] = {"progress": False, "device": "cpu"}

BUDGETS: dict[str, Budget] = {
    "paper": Budget(
        name="paper",
        description="the paper's scale: Table 2's hyper-parameters, 1000 updates of 512 after each 400-step "
                    "episode, one world, 5 seeds",
        seeds=5,
        overrides=dict(num_envs=1, updates_per_episode=1000, batch_size=512, replay_capacity=2**20,
                       target_update=1000, lr=1e-4, gamma=0.99, checkpoint_every=50),
        episodes=None,
    ),
    # Calibrate here: each figure must finish within ~20 minutes on a 2-core CPU with 3 seeds
    # (i.e. 3 * variants runs on 2 workers) and still show learning.
    "quick": Budget(
        name="quick",
        description="a scaled-down schedule that finishes each figure in about 20 minutes on a 2-core CPU "
                    "with 3 seeds: fewer episodes, several worlds per episode, fewer and smaller updates in "
                    "bfloat16 mixed precision, the epsilon schedule stretched to the run",
        seeds=3,
        overrides=dict(num_envs=16, updates_per_episode=64, batch_size=256, replay_capacity=2**17,
                       target_update=200, lr=1e-3, eps_scale=True, checkpoint_every=10,
                       precision="bfloat16"),
        # DRQN's update replays 32 windows of 16 learned steps (512 transitions, twice a DQN batch of
        # 256), so half the updates learn from as many transitions per episode, at its far higher cost
        # per update (a GRU unrolled over 24 steps).
        algo_overrides={"drqn": dict(updates_per_episode=32)},
        # Measured in CPU seconds per run (= wall time with one single-threaded run per core): 183-207 s
        # for 50 episodes on 20x20, 445-450 s for fig6's 180 on 15x15, on 30x30 101-121 s (DQN family,
        # A2C) and 214-233 s (DRQN): per figure 9.6 (fig4), 7.2, 15, 9.3, 9.3 and about 18.5 minutes
        # (fig11: 16.8 of work, then its last DRQN run alone) on 2 workers; `reproduce all` 49 minutes
        # of work, its 9 twin runs copied (docs/benchmarks.md).
        # Calibrated on this 2-core CPU with two runs sharing it. bfloat16 products make a batch-256
        # update of 8 agents 1.6x faster than float32 here (this CPU has AMX; a CPU without bfloat16
        # units emulates it, slower than float32, and the trainer warns), which buys 64 updates per
        # episode instead of 32 in about the same time. At 32 float32 updates the graded reward rose in
        # every seed but not consistently enough to show (finals 1.6, 11.9, 12.5 from 0.4); at 64
        # bfloat16 updates it ended at 9.6, 9.0 and 13.9 from 0.3-0.5.
        # 25 episodes (12 for fig11) were too few for the graded reward and for 30x30 to show learning.
        # fig6 (three runs, so two rounds on 2 workers) has room for 180 episodes, three stages of 60:
        # at 90 its seeds ended at 2.1, 6.1 and 21.0, and 30-episode stages made P per stage noise.
        episodes={"default": 50, "fig6": 180, "fig11": 32},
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
    ),
}


def run_config(figure: FigureSpec, variant: Variant, budget: Budget, seed: int) -> TrainConfig:
    """The TrainConfig of one run: preset, figure overrides, budget, variant, seed (later wins; env merged)."""
    env: dict[str, Any] = dict(budget.env)
    env.update(figure.overrides.get("env", {}))
    env.update(variant.overrides.get("env", {}))
    fields_: dict[str, Any] = {"preset": figure.preset}
    fields_.update(COMMON_OVERRIDES)
    fields_.update(budget.overrides)
    fields_.update({k: v for k, v in figure.overrides.items() if k != "env"})
    fields_.update({k: v for k, v in variant.overrides.items() if k != "env"})
    fields_.update(budget.algo_overrides.get(fields_.get("algo", TrainConfig.algo), {}))
    fields_["env"] = env
    fields_["episodes"] = budget.episodes_for(figure)
    fields_["seed"] = seed
    # a budget's learner settings apply to the algorithms that have them (A2C has no batch_size)
    usable = set(ALGORITHMS[fields_.get("algo", "dueling_dqn")].fields())
    fields_ = {k: v for k, v in fields_.items() if k not in LEARNER_FIELDS or k in usable}
    return TrainConfig(**fields_)
