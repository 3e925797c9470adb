"""The experiments as data: one spec per figure, the claims or questions it tests, the budgets.

A *figure* (``FigureSpec``) names a world, the variants it compares (each a set
of ``TrainConfig`` overrides) and what it tests: the paper's *claims* (quoted,
``origin="paper"``) or this project's own *questions* (``origin="project"``). A
claim is tested by one or more ``Test``s: a statistic of each run's logged
metrics (``STATISTICS``), compared across variants (or stages of one variant)
per seed and judged from its 95% confidence interval (``verdicts.verdict``). A
question (``Question``) ranks the variants or asks which of them learned.

A *budget* (``Budget``) sets the scale: episodes, updates, worlds, seeds. ``paper``
is the paper's scale; ``quick`` a scaled-down schedule for a 2-core CPU; ``smoke``
runs everything end to end in seconds. Budget settings are plain ``TrainConfig``
fields, so each run's ``config.json`` records them; ``BUDGETS`` (budgets.py) is the
only place those numbers live.

The protocol every budget shares:

- **One trained prey per world and seed, the same for every variant.** The paper trains its
  prey "with the same distributed duelling-DQN algorithm ... for a period of time". Here the
  prey of each world and seed are trained once, against the scripted greedy predators, with
  the prey's own settings (``training.prey.PREY_LEARNER``, no predator algorithm's), then
  frozen (greedy); every run of seed s on that world plays them (experiments/specs/shared_prey.py). A
  variant against scripted fleeing prey (a robustness line of Figs. 4 and 5) is still
  evaluated against them.
- **Verdicts on ε=0 evaluations.** Every run's predators play epsilon 0 on the same fixed
  games against those prey before training and at ten evenly spaced points (eval.csv); the
  report's statistics are read from these evaluations, not from training returns.
- **Fair baselines.** Each algorithm runs with its own settings at each budget
  (``Budget.algo_overrides``); at the quick budget those of Fig. 11 are picked by a
  tuning sweep of the same size for every algorithm (``SWEEPS``).
- **Data-fair centralised learner.** In centralised mode ``batch_size`` and
  ``replay_capacity`` are per agent (the shared learner samples N x batch_size and
  keeps N x replay_capacity, as the N distributed learners do together).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...errors import ConfigError
from ...learners.registry import ALGORITHMS
from ...training.config import LEARNER_FIELDS, TrainConfig
from ...training.prey import committed_prey, portable
from .budgets import BUDGETS, COMMON_OVERRIDES, SWEPT_QUICK, TUNED_QUICK, Budget  # noqa: F401
from .claims import METHOD_QUESTIONS, STATISTICS, Claim, Question, Test  # noqa: F401 (the specs' vocabulary)
from .shared_prey import prey_template
from .spec_types import FigureSpec, Variant, check_spec

# ---------------------------------------------------------------------------- figures


_DEFAULT_EPISODES = 2000
_DEFAULT_NOTE = ("the paper does not state the episode count of this figure; 2000 is assumed "
                 "(the scale of its 2100-episode cooperation experiment)")
FLEE = {"prey": "flee"}
_FLEE_LABEL = " (scripted fleeing prey)"

FIGURES: dict[str, FigureSpec] = {}  # the figures of `reproduce all` and of the report
EXTRA: dict[str, FigureSpec] = {}  # runnable like a figure, run on their own: the schedule check, sweeps


def _fig(spec: FigureSpec) -> None:
    FIGURES[spec.name] = check_spec(spec)


def _flee(v: Variant) -> Variant:
    return Variant(f"{v.name}_flee", v.label + _FLEE_LABEL, {**v.overrides, **FLEE}, robustness_of=v.name)


_SPARSE = Variant("sparse", "Direct sparse reward", {"env": {"reward_mode": "sparse"}})
_GRADED = Variant("graded", "Graded reward", {"env": {"reward_mode": "graded"}})
_fig(FigureSpec(
    name="fig4",
    title="Sparse versus graded reward",
    paper_figures="Fig. 4",
    preset="paper-20x20-8v2",
    variants=(_SPARSE, _GRADED, _flee(_SPARSE), _flee(_GRADED)),
    claims=(
        Claim("a proper formulation of reward functions plays the most crucial role in the success of RL",
              untestable="a statement about reinforcement learning in general, not about these experiments"),
        Claim("under this reward function, the predator agents could not learn to capture the prey agents "
              "successfully",
              (Test("near_zero", "sparse", "captures_final", "graded", "captures_final"),),
              reading="at the end of learning, the sparse reward's predators capture less than 10% of what the "
                      "graded reward's capture per game"),
        Claim("the reward gradually converges to zero",
              (Test("near_zero", "sparse", "final", "sparse", "initial", about="convergence"),),
              reading="the sparse team return settles within 10% of its initial magnitude of zero, and is seen "
                      "approaching it (not a step to it at the first evaluation after training)"),
        Claim("the agents can learn to maximise the reward value",
              (Test("greater", "sparse", "final", "sparse", "initial"),),
              reading="at the end of learning the sparse team return is above its initial one"),
        Claim("It indicates that this direct reward function is too sparse for the agents to learn satisfactory "
              "strategies in proper time",
              untestable="an explanation of an outcome, not an outcome: nothing here measures why a reward fails; "
                         "the outcome it explains (no captures under the sparse reward) is tested above"),
        Claim("In order to introduce more intermediate reward, we design the reward function as follows",
              (Test("greater", "graded", "final", "graded", "initial"),
               Test("greater", "graded", "captures_final", "sparse", "captures_final"),
               Test("greater", "graded", "hits_final", "sparse", "hits_final")),
              reading="the graded reward is the remedy for the sparse one: under it the predators learn, and "
                      "at the end of learning they capture and hit more per game than under the sparse reward "
                      "(returns under two reward functions are not compared: one carries -0.2 per move)"),
    ),
    paper_episodes=_DEFAULT_EPISODES,
    episodes_note=_DEFAULT_NOTE,
))

_DIST = Variant("distributed", "Distributed duelling DQN", {"mode": "distributed"})
_CENT = Variant("centralised", "Centralised duelling DQN (local views)", {"mode": "centralised"})
_fig(FigureSpec(
    name="fig5",
    title="Centralised versus distributed duelling DQN",
    paper_figures="Fig. 5",
    preset="paper-20x20-8v2",
    variants=(_DIST, _CENT,
              Variant("centralised_global", "Centralised duelling DQN (global state)",
                      {"mode": "centralised", "global_state": True}),
              _flee(_DIST), _flee(_CENT)),
    claims=(
        Claim("it is clear that the distributed duelling DQN is far more efficient than the centralised DQN, "
              "especially in the early stage",
              (Test("greater", "distributed", "overall", "centralised", "overall", strong=True),
               Test("greater", "distributed", "overall", "centralised_global", "overall", strong=True),
               Test("greater", "distributed", "early", "centralised", "early", strong=True),
               Test("greater", "distributed", "early", "centralised_global", "early", strong=True)),
              reading="learning efficiency = the area under the ε=0 evaluation curve over the games trained "
                      "(overall); \"especially in the early stage\" as the mean over the first third of the "
                      "evaluations after training (early)"),
        Claim("the total reward value at the end of convergence is similar",
              (Test("similar", "distributed", "final", "centralised", "final"),
               Test("similar", "distributed", "final", "centralised_global", "final")),
              reading="once the runs have plateaued, their final team returns are within 10% of each other"),
        Claim("This result fully demonstrates the benefits of distributed learning among agents, compared to the "
              "centralised learning methods when agents either communicate freely with a central controller ... or "
              "have full observability of the environment",
              untestable="an interpretation of the two claims above, which decide it; and no controller over the "
                         "joint action is run (intractable: docs/paper-notes.md, decision 8): the centralised "
                         "variants are one shared network, on local views or with the global state"),
    ),
    paper_episodes=_DEFAULT_EPISODES,
    episodes_note=_DEFAULT_NOTE,
    notes=("The comparison is data-fair: in centralised mode `batch_size` and `replay_capacity` are per agent, "
           "so the one shared learner samples N x batch_size transitions per update and keeps N x "
           "replay_capacity, as the N distributed learners do together.",
           "The paper's centralised method has \"full observability of the environment to receive the "
           "joint-state-action information\": the global-state variant adds the whole map to the shared "
           "network's input; the local-view variant sees what each predator sees (and its index)."),
))

_fig(FigureSpec(
    name="fig6",
    title="Cooperative capability of four predators",
    paper_figures="Figs. 6-8",
    preset="paper-15x15-4v1",
    variants=(Variant("distributed", "Distributed duelling DQN", {}),),
    claims=(
        Claim("the performance of the four agents is almost the same over the entire period",
              (Test("near_zero", "distributed", "cv_overall", margin_abs=0.10),),
              reading="the coefficient of variation of the four predators' contribution shares over the whole "
                      "run (every evaluation after training) is within 0.10 (shares typically within 10% of 1/4)"),
        Claim("causing a cooperative capability P = 2.7386",
              (Test("similar", "distributed", "p_overall", value=2.7386, about="value"),),
              reading="P over the whole run (every evaluation after training, per game) within 10% of the paper's "
                      "2.7386; P grows with the rewards themselves (a team that earns less has a smaller P), so "
                      "this compares the scale of the predators' returns as much as their cooperation"),
        Claim("At the beginning of learning, the agents may not be able to cooperate over their behaviours, so "
              "the performance difference between the agents is still huge. ... the difference in the performance "
              "between the agents in the later period will be much smaller",
              (Test("less", "distributed", "p_later", "distributed", "p_early", strong=True),
               Test("less", "distributed", "cv_later", "distributed", "cv_early", strong=True)),
              reading="P (Fig. 8, per game) is much smaller in the later stage than in the early one; so is the "
                      "scale-free spread of the contribution shares (their coefficient of variation), which does "
                      "not grow with the size of the rewards as P does; the later stage is the end of learning, "
                      "so the runs must have plateaued"),
        Claim("which indicates that their cooperative ability has been greatly improved",
              untestable="an interpretation of the claim above (a smaller spread of the contributions read as "
                         "better cooperation), which decides it"),
    ),
    paper_episodes=2100,
    episodes_note="the paper states 2100 episodes in three stages of 700 (early, middle, later)",
    stages=3,
    notes=("The paper reports P = 2.7386 for its four predators over the whole run (Fig. 6); P here is computed "
           "the same way, from each predator's mean return per game, and tested against it.",
           "At the quick budget this figure's runs have an update schedule of their own "
           "(`budgets._QUICK_SCHEDULE_15X15`, in the settings below), the one that learned most per CPU-minute on "
           "its world (docs/benchmarks.md, \"The quick schedule of each world\"); the figures on 20x20 and 30x30 "
           "keep the quick schedule, which learned more there."),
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
              (Test("greater", "obstacles40", "overall_vs_greedy", "no_obstacles", "overall_vs_greedy", strong=True),),
              reading="learning efficiency = the area under the ε=0 evaluation curve (overall) as a fraction "
                      "of the greedy predators' return against the same prey on the same games, as the prey of the "
                      "two worlds differ (greedy hunters score several times as much with obstacles); excellent = "
                      "that fraction above the one without obstacles by the strong margin"),
        Claim("obstacles can hinder the move of prey agents, which can facilitate the learning of predators "
              "accordingly",
              (Test("greater", "obstacles40", "early_vs_greedy", "no_obstacles", "early_vs_greedy"),),
              reading="the paper offers this as a speculation; read as: with obstacles the predators learn "
                      "faster early on than without, as fractions of greedy's return against the same prey"),
        Claim("since the agents have more accurate information to help them judge the state and thus perform an "
              "action",
              untestable="a mechanism: nothing here measures the information the predators act on"),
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
        Variant("piecewise", "Piecewise descent", {"eps_schedule": "piecewise"}),
        Variant("exponential", "Exponential descent", {"eps_schedule": "exponential"}),
    ),
    claims=(
        Claim("the learning efficiency of the agent with piecewise descent is higher than the exponential "
              "descent method",
              (Test("greater", "piecewise", "overall", "exponential", "overall"),),
              reading="learning efficiency = the area under the ε=0 evaluation curve over the games trained "
                      "(overall)"),
        Claim("Therefore, a careful selection of exploration strategies is crucial in affecting the final "
              "performance of RL algorithms",
              (Test("greater", "piecewise", "final", "exponential", "final", strong=True),),
              reading="crucial to the final performance = the schedule the paper favours (piecewise) ends higher "
                      "than the other by the strong margin"),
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
        Variant("drqn", "DRQN", {"algo": "drqn"}),
    ),
    claims=(
        Claim("the learning efficiency of distributed duelling DQN is comparable with many existing algorithms",
              (Test("similar", "dueling_dqn", "overall", "dqn", "overall"),
               Test("similar", "dueling_dqn", "overall", "double_dqn", "overall")),
              reading="learning efficiency = the area under the ε=0 evaluation curve over the games trained "
                      "(overall); comparable = within 10% of DQN's and double DQN's"),
        Claim("the final reward of distributed duelling DQN is a bit lower than the double-DQN and naive DQN "
              "algorithms",
              (Test("less", "dueling_dqn", "final", "double_dqn", "final"),
               Test("less", "dueling_dqn", "final", "dqn", "final")),
              reading="the final team return, once the runs have plateaued"),
        Claim("the learning efficiency in the early stage is better",
              (Test("greater", "dueling_dqn", "early", "double_dqn", "early"),
               Test("greater", "dueling_dqn", "early", "dqn", "early")),
              reading="learning efficiency in the early stage = the mean team return over the first third of "
                      "the evaluations after training (early)"),
        Claim("The A2C and the DRQN algorithms all perform far worse than the distributed duelling DQN algorithm",
              (Test("greater", "dueling_dqn", "overall", "a2c", "overall", strong=True),
               Test("greater", "dueling_dqn", "overall", "drqn", "overall", strong=True)),
              reading="performance over the whole run = the area under the ε=0 evaluation curve (overall)"),
        Claim("which fully demonstrates the benefits of distributed learning of agents using only limited partial "
              "observations",
              untestable="an interpretation: every algorithm of this figure learns from the same limited partial "
                         "views, so the comparison cannot tell the benefit of distributed learning from that of "
                         "one algorithm over another"),
    ),
    paper_episodes=_DEFAULT_EPISODES,
    episodes_note=_DEFAULT_NOTE,
    notes=("Every algorithm runs with its own settings (`Budget.algo_overrides`); at the quick budget these were "
           "picked by a tuning sweep of the same size for each algorithm (its runs are not committed; the "
           "picks are `SWEPT_QUICK[\"fig11\"]` in experiments/specs/budgets.py).",),
))

_fig(FigureSpec(
    name="ctde",
    title="The paper's distributed duelling DQN against centralised training with decentralised execution",
    paper_figures="beyond the paper",
    preset="paper-20x20-8v2",
    origin="project",
    variants=(
        Variant("dueling_dqn", "Distributed duelling DQN (the paper's)", {"algo": "dueling_dqn"}),
        Variant("vdn", "VDN (shared agent network)", {"algo": "vdn"}),
        Variant("qmix", "QMIX (shared agent network)", {"algo": "qmix"}),
        Variant("ippo", "IPPO (shared actor and critic)", {"algo": "ippo"}),
        Variant("mappo", "MAPPO (shared actor, centralised critic)", {"algo": "mappo"}),
    ),
    questions=METHOD_QUESTIONS,
    overrides={"team_reward": True},
    paper_episodes=_DEFAULT_EPISODES,
    episodes_note="not a figure of the paper: the question its reader asks next",
    notes=("Is the paper's method competitive with centralised training and decentralised execution? In every "
           "method each predator acts on its own partial view; VDN and QMIX learn from the team reward through "
           "a mixing of the agents' Q values (QMIX's mixer sees the global map), IPPO and MAPPO are PPO with a "
           "critic on the agent's view (IPPO) or on its view and the global map (MAPPO). The four share one "
           "network among the agents, as their papers do; the paper's method gives each agent its own.",
           "Every method learns from the same reward: the team's (the sum of the predators' rewards, given to "
           "each). VDN and QMIX are defined on it (their mixed value has one target), and the task is "
           "cooperative, as in the IPPO and MAPPO papers; so the paper's method and PPO learn from it here "
           "too, and this figure shares no runs with the paper's figures, whose predators learn from their own.",
           "IPPO and MAPPO run as MAPPO's code does: values normalised by running statistics (ValueNorm), value "
           "updates clipped at 0.2, and the actor's and the critic's gradients clipped each on its own.",
           "Every method runs with its own settings; at the quick budget its learning rate was picked by a "
           "tuning sweep of the same size for each method (docs/sweeps/ctde.md).",),
))

# The conclusion's claims (section 6), tested on the runs of the figures that bear on them: a spec that is
# never run (its variants' ``source``), reported after the figures.
_CONCLUSION_RUNS = (("fig5/distributed", "Distributed duelling DQN (Fig. 5, 20x20)"),
                    ("fig5/centralised", "Centralised duelling DQN, local views (Fig. 5, 20x20)"),
                    ("fig5/centralised_global", "Centralised duelling DQN, global state (Fig. 5, 20x20)"),
                    ("fig6/distributed", "Distributed duelling DQN (Fig. 6, 15x15)"),
                    ("fig11/dueling_dqn", "Distributed duelling DQN (Fig. 11, 30x30)"))
_DIST5, _CENT5, _GLOBAL5 = "fig5/distributed", "fig5/centralised", "fig5/centralised_global"
CONCLUSION = check_spec(FigureSpec(
    name="conclusion",
    title="The conclusion's claims, on the figures' runs",
    paper_figures="Section 6",
    preset="",
    variants=tuple(Variant(name, label, source=name) for name, label in _CONCLUSION_RUNS),
    claims=(
        Claim("Various experimental settings such as different scales of environments, different deep RL algorithms "
              "... are used to verify the feasibility of the proposed algorithm",
              untestable="a description of the experiments, not an outcome: their outcomes are the claims of "
                         "section 5 above"),
        Claim("both distributed and centralised approaches can ultimately solve the pursuit-evasion problem in "
              "different dimensions",
              tuple(Test("greater", name, "captures_final", value=0.0) for name, _ in _CONCLUSION_RUNS),
              reading="solve = at the end of learning the predators capture prey (captures per game above 0): the "
                      "distributed method in each world size it was run in (15x15, 20x20, 30x30), the centralised "
                      "one in the one it was run in (20x20)"),
        Claim("the learning efficiency and coordination performance of the proposed distributed approach are much "
              "better than the traditional centralised approach",
              (Test("greater", _DIST5, "overall", _CENT5, "overall", strong=True),
               Test("greater", _DIST5, "overall", _GLOBAL5, "overall", strong=True),
               Test("greater", _DIST5, "captures_overall", _CENT5, "captures_overall", strong=True),
               Test("greater", _DIST5, "captures_overall", _GLOBAL5, "captures_overall", strong=True)),
              reading="learning efficiency = the area under the ε=0 evaluation curve over the games trained "
                      "(overall); coordination performance as the captures per game over the whole run (a capture "
                      "takes four predators attacking at once)"),
    ),
    notes=("Every variant here is the runs of a figure's variant (named beside it): the same data as that figure's "
           "tests, not independent evidence.",),
))


def algo_of(*overrides: dict) -> str:
    """The algorithm a run of these overrides (later wins) trains."""
    algo = TrainConfig.algo
    for over in overrides:
        algo = over.get("algo", algo)
    return algo


def run_config(figure: FigureSpec, variant: Variant, budget: Budget, seed: int,
               prey_root: str | Path | None = None) -> TrainConfig:
    """The TrainConfig of one run. Later wins: the preset, the protocol (COMMON_OVERRIDES), the budget,
    the budget's settings for the run's algorithm, its sweep picks for this figure and algorithm, the
    figure's overrides, the variant's; env merged.
    The budget's episodes unless the figure or variant sets them; the seed is ``figure.seed_offset + seed``;
    the prey (played, or only evaluated against where the variant plays scripted prey) are the shared
    trained prey of the run's world and seed under ``prey_root`` (``<results>/prey``; by default the committed
    prey of the quick budget, ``training.prey.committed_prey()``, so that a script on a fresh clone finds them).
    """
    env: dict[str, Any] = dict(budget.env)
    env.update(figure.overrides.get("env", {}))
    env.update(variant.overrides.get("env", {}))
    own = [{k: v for k, v in o.items() if k != "env"} for o in (figure.overrides, variant.overrides)]
    fields_: dict[str, Any] = {"preset": figure.preset, **COMMON_OVERRIDES, **budget.overrides}
    algo = algo_of(fields_, *own)
    fields_.update(budget.algo_overrides.get(algo, {}))
    fields_.update(budget.figure_algo_overrides.get(figure.name, {}).get(algo, {}))  # a sweep's picks, or a schedule for the world
    fields_["episodes"] = budget.episodes_for(figure)
    for o in own:
        fields_.update(o)
    fields_["env"] = env
    fields_["seed"] = figure.seed_offset + seed
    prey_root = portable(committed_prey()) if prey_root is None else prey_root
    shared_prey = prey_template(prey_root, fields_["preset"], env)
    if fields_.get("prey") == "learned" and not fields_.get("prey_checkpoint"):
        fields_["prey_checkpoint"] = shared_prey
    else:
        fields_.setdefault("eval_prey", shared_prey)
    known = TrainConfig.field_names()
    missing = sorted(set(fields_) - known)
    if missing:
        raise ConfigError(f"{figure.name}/{variant.name} sets {', '.join(missing)}, which this version's "
                          f"TrainConfig does not have; update pursuit-marl to run it")
    # a budget's learner settings apply to the algorithms that have them (A2C has no batch_size)
    usable = set(ALGORITHMS[fields_.get("algo", "dueling_dqn")].fields())
    fields_ = {k: v for k, v in fields_.items() if k not in LEARNER_FIELDS or k in usable}
    return TrainConfig.from_dict(fields_)


# ---------------------------------------------------------------------------- the schedule check

SCHEDULE_KEYS = ("num_envs", "updates_per_episode", "batch_size", "replay_capacity", "target_update", "lr")
SCHEDULE_CPU_MINUTES = 15.0


def schedule_of(budget: Budget, algo: str = TrainConfig.algo, figure: str | None = None) -> dict[str, Any]:
    """A budget's update schedule (worlds, updates, batch, memory, target period, lr) for one algorithm,
    and for one figure's runs where ``figure`` is given (its own settings at the budget over the rest)."""
    merged = {**budget.overrides, **budget.algo_overrides.get(algo, {}),
              **(budget.figure_algo_overrides.get(figure, {}).get(algo, {}) if figure else {})}
    return {k: merged[k] for k in SCHEDULE_KEYS if k in merged}


# Episodes each schedule plays in SCHEDULE_CPU_MINUTES on fig6's world, so that each one's stretched
# epsilon schedule spans its run; the run stops at the CPU time (cpu_minutes) if that comes first.
# Measured with learned prey (docs/benchmarks.md, "The schedule check"), one thread, bfloat16: the paper's
# schedule 26.7 CPU s per episode (900 / 26.7 = 34), the quick one 2.47 (444.7 s for 180 episodes: 364);
# fig6's own quick schedule (64 worlds) 1.3-1.6 in run groups (900 / 1.6 = 560).
_SCHEDULE_EPISODES = {"paper": 34, "quick": 364, "fig6": 560}
_SCHEDULES = (("paper", BUDGETS["paper"], None, "Paper's schedule"), ("quick", BUDGETS["quick"], None, "Quick schedule"),
              ("fig6", BUDGETS["quick"], "fig6", "Fig. 6's quick schedule"))

def _describe(schedule: dict[str, Any]) -> str:
    worlds = schedule["num_envs"]
    return (f"{worlds} world{'s' if worlds > 1 else ''}, {schedule['updates_per_episode']} updates of "
            f"{schedule['batch_size']} per episode, lr {schedule['lr']:g}, target update {schedule['target_update']}")

EXTRA["schedule"] = check_spec(FigureSpec(
    name="schedule",
    title="the paper's update schedule against the quick ones at equal CPU time",
    paper_figures="Schedule check",
    preset="paper-15x15-4v1",
    origin="project",
    variants=tuple(
        Variant(f"{name}_schedule", f"{label} ({_describe(schedule_of(budget, figure=figure))})",
                {**schedule_of(budget, figure=figure), "episodes": _SCHEDULE_EPISODES[name]})
        for name, budget, figure, label in _SCHEDULES),
    questions=(
        Question("Which schedule reaches the higher team return after the same CPU time?", "highest", "final"),
        Question("Which schedule learns more per CPU minute over the whole run (area under the curve)?",
                 "highest", "overall"),
        Question("Does each schedule learn?", "learns"),
    ),
    paper_episodes=_SCHEDULE_EPISODES["paper"],
    episodes_note=(f"each run stops after {SCHEDULE_CPU_MINUTES:g} CPU minutes or its planned episodes, "
                   "whichever comes first"),
    overrides={"cpu_minutes": SCHEDULE_CPU_MINUTES},
    notes=("Run it with `pursuit-marl reproduce schedule --budget quick --num-seeds 3`; every schedule uses the "
           "quick budget's precision, network and stretched epsilon schedule, so only the update schedule "
           "differs. Curves are plotted against CPU minutes. This tells a user which budget to scale up. "
           "Fig. 6's quick schedule is the one its runs use at the quick budget; the figures on 20x20 and 30x30 "
           "use the quick schedule.",),
    x_axis="cpu_minutes",
    seeds=3,
))

# ---------------------------------------------------------------------------- tuning sweeps


@dataclass(frozen=True)
class Sweep:
    """A tuning sweep: for each variant of ``figure``, a grid of settings, each run on ``seeds`` seeds.

    Every variant gets a grid of the same size, so each algorithm gets as many tries. The
    settings are scored by ``pick_by`` (mean over the sweep's seeds); the best one of each
    variant is its pick. Sweep seeds start at ``seed_offset``, apart from the figures' seeds.
    """

    name: str
    figure: str
    grids: dict  # variant name -> {field: (values...)}
    why: dict  # variant name -> why these values
    seeds: int = 2
    seed_offset: int = 1000
    pick_by: str = "overall"

    def settings(self, variant: str) -> list[dict[str, Any]]:
        """Every combination of the variant's grid, in grid order."""
        combos: list[dict[str, Any]] = [{}]
        for key, values in self.grids[variant].items():
            combos = [{**c, key: v} for c in combos for v in values]
        return combos

    def entries(self) -> list[tuple[Variant, dict[str, Any], Variant]]:
        """(the figure's variant, one setting of its grid, the sweep's variant that runs it), in order."""
        fig = FIGURES[self.figure]
        sizes = {len(self.settings(v)) for v in self.grids}
        if len(sizes) != 1 or set(self.grids) != {v.name for v in fig.main_variants}:
            raise ValueError(f"sweep {self.name}: give every variant of {self.figure} a grid of the same size")
        out = []
        for base in fig.main_variants:
            for s in self.settings(base.name):
                tag = "__".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in s.items())
                out.append((base, s, Variant(f"{base.name}__{tag}", f"{base.label}, {tag.replace('__', ', ')}",
                                             {**base.overrides, **s})))
        return out

    def spec(self) -> FigureSpec:
        """The sweep as a figure-like spec the runner runs: one variant per (variant, setting)."""
        fig = FIGURES[self.figure]
        return check_spec(FigureSpec(
            name=self.name, title=f"Tuning sweep of {fig.paper_figures}", paper_figures=fig.paper_figures,
            preset=fig.preset, variants=tuple(v for *_, v in self.entries()), origin="sweep",
            paper_episodes=fig.paper_episodes, episodes_note=fig.episodes_note, overrides=fig.overrides,
            seeds=self.seeds, seed_offset=self.seed_offset, budget_figure=fig.name))


_LRS = (3e-4, 1e-3, 3e-3)
_TARGETS = (100, 400)
SWEEPS: dict[str, Sweep] = {
    "sweep_fig11": Sweep(
        name="sweep_fig11",
        figure="fig11",
        grids={**{a: {"lr": _LRS, "target_update": _TARGETS} for a in ("dueling_dqn", "dqn", "double_dqn", "drqn")},
               "a2c": {"lr": _LRS, "n_steps": (5, 20)}},
        why={**{a: "the learning rate (3x either side of the quick budget's 1e-3) and the target network's "
                   "period (100 or 400 updates: 20 or 5 syncs in a 2,048-update run), the two settings DQN "
                   "users tune first" for a in ("dueling_dqn", "dqn", "double_dqn", "drqn")},
             "a2c": "the learning rate (the same three values, which bracket A2C's own default 7e-4) and the "
                    "rollout length (Stable-Baselines3's 5 steps, or 20 for less biased returns in 400-step "
                    "games), the two settings A2C users tune first"},
    ),
}
CTDE_METHODS = ("dueling_dqn", "vdn", "qmix", "ippo", "mappo")
# Each method's learning-rate grid: three values a factor 3 apart, moved (never widened, so every method
# gets as many tries) until the 3-seed sweep's pick is inside it. The moves, with what caused them:
# - every method started on _LRS (3e-4..3e-3); a 1-seed sweep scored on training returns picked 3e-3 for
#   IPPO and MAPPO, its top, so theirs moved up to 1e-3..1e-2;
# - the 3-seed sweep scored on the evaluations against the shared prey picked 3e-4 for VDN and QMIX, the
#   bottom (3e-3 scored 0.1 against 1.8 and 2.8), so theirs moved down to 1e-4..1e-3: QMIX's pick, 3e-4,
#   is inside; VDN's, 1e-4, was the bottom again, so VDN's moved down once more to 3e-5..3e-4;
# - the same sweep picked 1e-3 for IPPO, the bottom of 1e-3..1e-2, so IPPO's moved back down to _LRS;
# - it picked 1e-2 for MAPPO, the top of 1e-3..1e-2, on scores within each other's CIs (0.75, 0.66, 1.5),
#   so MAPPO's moved up to 3e-3..3e-2: 3e-2 scored 0.21 [-0.38, 0.79], and 1e-2 is inside.
_CTDE_LRS = {"dueling_dqn": _LRS, "vdn": (3e-5, 1e-4, 3e-4), "qmix": (1e-4, 3e-4, 1e-3), "ippo": _LRS,
             "mappo": (3e-3, 1e-2, 3e-2)}
SWEEPS["sweep_ctde"] = Sweep(
    name="sweep_ctde",
    figure="ctde",
    grids={m: {"lr": _CTDE_LRS[m]} for m in CTDE_METHODS},
    why={"dueling_dqn": "the learning rate, 3x either side of 1e-3 (a 1-seed sweep found the value-based methods "
                        "best at 1e-3, with 3e-3 diverging)",
         "vdn": "the learning rate, 3x either side of 1e-4 (the 3-seed sweep picked the bottom of 3e-4..3e-3, then "
                "of 1e-4..1e-3, so the grid moved down twice)",
         "qmix": "the learning rate, 3x either side of 3e-4 (the 3-seed sweep picked 3e-4, the bottom of 3e-4..3e-3, "
                 "so the grid moved down to bracket it)",
         "ippo": "the learning rate, 3x either side of 1e-3 (a 1-seed sweep on training returns picked 3e-3, the top "
                 "of 3e-4..3e-3; the 3-seed sweep on 1e-3..1e-2 then picked 1e-3, its bottom, so the grid is back)",
         "mappo": "the learning rate, 3x either side of 1e-2 (a 1-seed sweep on 3e-4..3e-3 picked 3e-3, its edge, so "
                  "the grid moved up; the 3-seed sweep on 1e-3..1e-2 then picked 1e-2, its top, so it moved up "
                  "again)"},
    seeds=3,
)
for _sweep in SWEEPS.values():
    EXTRA[_sweep.name] = _sweep.spec()

FIGURE_NAMES: tuple[str, ...] = tuple(FIGURES) + tuple(EXTRA)  # everything `reproduce` can run


def spec_for(name: str) -> FigureSpec:
    """A figure, the schedule check or a sweep, by name."""
    if name in FIGURES:
        return FIGURES[name]
    if name in EXTRA:
        return EXTRA[name]
    raise KeyError(f"unknown figure {name!r}; choose one of: {', '.join(FIGURE_NAMES)}, all")


def figures_for(name: str) -> list[FigureSpec]:
    """``all`` (every figure of the report; not the schedule check or the sweeps) or one name -> specs."""
    if name == "all":
        return list(FIGURES.values())
    return [spec_for(name)]
