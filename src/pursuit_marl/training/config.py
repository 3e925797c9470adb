"""The configuration of one training run: the world, the algorithm, the schedule.

:class:`TrainConfig` is a frozen dataclass written out below: the run's own fields (world,
opponents, schedule, evaluation, run), each with its docstring, and ``learner``, the
learner's hyper-parameters that were given (``{"lr": 1e-3, "batch_size": 256}``). Those are
declared once, in the learner config classes (``learners/dqn.py``, ``drqn.py``, ``a2c.py``,
``ppo.py``, ``value_decomposition.py``), with their ranges and docstrings; a field left out
takes the chosen algorithm's own default (A2C's learning rate is not the DQN family's), and
None stays a value (``gae_lambda=None``: n-step returns). :meth:`TrainConfig.learner_config`
resolves them and validates them with the learner config's own checks.

On the command line, in a config file (``--config run.json``) and in ``config.json`` the
fields are flat: ``--lr``, ``{"lr": 1e-3}``, one option per field, its help the field's
docstring (:meth:`TrainConfig.from_dict` takes flat or nested ``{"learner": {...}}``;
:meth:`TrainConfig.to_dict` writes flat, so the config files of every version stay valid).
"""

from __future__ import annotations

import dataclasses
import json
import typing
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ..checks import is_int, is_number
from ..env import PRESETS, PursuitConfig
from ..errors import ConfigError
from ..learners.config import LearnerConfig, field_docs
from .recipes import RECIPES, recipe_settings
from ..learners.registry import ALGORITHM_NAMES, ALGORITHMS, config_fields, learner_config
from ..deprecations import module_getattr


#: The learner hyper-parameters a run may set (``TrainConfig.learner``'s keys; one ``train`` option each): every
#: field of every algorithm's config class that some algorithm lets users set.
LEARNER_FIELDS: dict[str, dataclasses.Field] = config_fields()
#: Names that earlier versions used for a field, and the field's name now: refused, with the new name in the
#: error (their settings meant something else then).
RENAMED = {"drqn_dueling": "dueling", "drqn_double": "double"}
#: Earlier names of fields whose meaning did not change, read as the field's name now: the config files and
#: run directories of earlier versions (the committed results/quick among them) still load.
OLD_NAMES = {"epsilon": "eps_schedule"}


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run needs; validated at construction (see the module docstring)."""

    recipe: str | None = None
    """Start from one of the project's recipes (training/recipes.py; beyond the paper): 'team-hunt', whose team
    beats the scripted greedy one; options given beside it override its settings. config.json records it."""
    # ---- world and opponents
    preset: str = "paper-20x20-8v2"
    """World preset (see PRESETS); --set FIELD=VALUE changes any of its fields."""
    env: dict = field(default_factory=dict)
    """PursuitConfig fields overriding the preset, e.g. {"num_obstacles": 40} (command line: --set FIELD=VALUE)."""
    prey: str = "flee"
    """Prey: 'flee' or 'random' (scripted), or 'learned' (distributed duelling DQN, trained alongside, then frozen)."""
    prey_checkpoint: str | None = None
    """With prey 'learned': trained prey to play against, frozen, instead of training them: a prey artifact or
    a run directory that trained prey ({seed} in the path is replaced by the run's seed)."""
    flee_share: float = 0.0
    """With trained prey (prey_checkpoint): the share of each run's worlds whose prey flee (scripted) instead, a
    mixture of opponents to train against, in [0, 1) (evaluations play each opponent on its own)."""
    teacher: str | None = None
    """Beyond the paper (the team-capture recipe): a scripted predator team ('capture': training/capture_team.py)
    that plays teacher_share of each run's worlds while the predators learn; its moves go to the learner's replay
    like the learner's own (learning from demonstrations). Evaluations play the learned team alone."""
    teacher_share: float = 0.5
    """With a teacher: the share of each run's worlds it plays, in (0, 1), spread evenly over the worlds."""
    prey_train_episodes: int = 100
    """With prey 'learned': episodes the prey learn before they are frozen, >= 0."""
    team: str = "predator"
    """Which team learns: 'predator', or 'prey' (against the scripted greedy predators)."""
    algo: str = "dueling_dqn"
    """Learning algorithm: dueling_dqn (the paper's), dqn, double_dqn, dueling_double_dqn, drqn, a2c, or the
    centralised-training baselines vdn, qmix, ippo, mappo."""
    # ---- schedule
    episodes: int = 500
    """Training episodes, >= 1; one episode is one game in each of the num_envs worlds."""
    num_envs: int = 1
    """Worlds E played per episode, >= 1 (the paper plays 1)."""
    updates_per_episode: int = 1000
    """Replay learners' per-episode schedule: batches after each episode (the paper: 1000), >= 0."""
    learn_every: int = 0
    """Replay learners: if > 0, one update every this many env steps instead of the per-episode schedule."""
    learning_starts: int = 0
    """Replay learners: env steps (per world) stored before the first update, >= 0."""
    eps_schedule: str = "piecewise"
    """How epsilon decays over episodes: 'piecewise' or 'exponential' (earlier name: epsilon)."""
    eps_points: tuple = ((0, 1.0), (200, 0.2), (400, 0.05))
    """Piecewise: (episode, epsilon) breakpoints, e.g. 0:1.0,200:0.2,400:0.05."""
    eps_start: float = 1.0
    """Exponential: epsilon at episode 0, in [0, 1]."""
    eps_decay: float = 0.99
    """Exponential: factor per episode, in (0, 1]."""
    eps_min: float = 0.05
    """Exponential: floor, in [0, 1]."""
    eps_scale: bool = False
    """Stretch the epsilon schedule to the run: its breakpoints and decay are given for 500 episodes."""
    shaping: float = 0.0
    """Beyond the paper (training only): potential-based shaping of each predator's reward toward the nearest prey
    its team knows of, this large at distance 0 for a fresh sighting (training/shaping.py; needs the world's
    obs_team_sightings), >= 0; 0: none. Logged and judged returns are the world's own."""
    search_shaping: float = 0.0
    """Beyond the paper (training only): potential-based shaping for the search, this much times how stale the
    team's coverage map is (training/shaping.py; needs the world's obs_team_coverage), >= 0; 0: none."""
    strike_cost: float = 0.0
    """Beyond the paper (training only): subtracted from a predator's learning signal for each strike that earns
    it nothing from the world (with the sparse reward: a strike that captures nothing; a striker stands still,
    and the prey runs), >= 0; 0: none. Unlike the shaping it changes what is best to do; logged and judged
    returns are the world's own."""
    cpu_minutes: float | None = None
    """Stop after the episode in which the run's CPU time passes this many minutes (> 0), or none."""
    # ---- evaluation
    eval_points: int = 10
    """Predator runs: evaluate the predators greedily before the first episode and at this many evenly spaced
    points (eval.csv; 0: never), >= 0."""
    eval_games: int = 128
    """Fixed games of each evaluation (the same seeds in every run), >= 1."""
    eval_prey: str | None = None
    """Trained prey the evaluations play against beside scripted fleeing prey ({seed}: the run's seed); default
    the run's prey_checkpoint, if any."""
    eval_epsilon: float = 0.0
    """The learning team's exploration whenever it is judged (the evaluations of eval.csv, and `evaluate --run` and
    `render --run` by default): epsilon-greedy with this epsilon (a2c, ippo and mappo sample from their policy
    where it is above 0); 0 plays greedily, as the paper does. Trained prey met as an opponent play greedily.
    In [0, 1]."""
    # ---- run
    seed: int = 0
    """Root seed of the run, >= 0; every random draw of the run derives from it."""
    device: str = "cpu"
    """Torch device: 'cpu' or 'cuda[:i]'."""
    checkpoint_every: int = 50
    """Episodes between checkpoints, >= 1; one is also written at the end."""
    tensorboard: bool = False
    """Also write TensorBoard event files to the run directory."""
    progress: bool = True
    """Show a progress bar."""
    # ---- the learner
    learner: dict = field(default_factory=dict)
    """The learner's hyper-parameters given, by name (lr, batch_size, hidden, ...; each declared in its
    algorithm's config class); the others take the algorithm's own defaults (learner_config())."""

    def __post_init__(self) -> None:
        if not isinstance(self.learner, dict):
            raise ConfigError(f"TrainConfig.learner={self.learner!r} is invalid: it must be a mapping of learner "
                              "hyper-parameters by name")
        unknown = sorted(set(self.learner) - set(LEARNER_FIELDS))
        if unknown:
            raise ConfigError(_no_such_fields(unknown))
        # JSON gives lists: store tuples (hashable, comparable)
        object.__setattr__(self, "learner", {k: tuple(v) if isinstance(v, list) else v for k, v in self.learner.items()})
        if isinstance(self.eps_points, list):
            object.__setattr__(self, "eps_points", tuple(tuple(p) if isinstance(p, list) else p for p in self.eps_points))
        self._validate()

    def _validate(self) -> None:
        def need(ok: bool, name: str, allowed: str) -> None:
            if not ok:
                raise ConfigError(f"TrainConfig.{name}={getattr(self, name)!r} is invalid: {allowed}.")

        need(self.preset in PRESETS, "preset", f"choose one of {', '.join(PRESETS)}")
        need(self.recipe is None or self.recipe in RECIPES, "recipe", f"choose one of {', '.join(RECIPES)}")
        need(isinstance(self.env, dict), "env", "it must be a mapping of PursuitConfig fields")
        self.world()  # validates the overrides
        need(self.prey in ("flee", "random", "learned"), "prey", "choose 'flee', 'random' or 'learned'")
        for name in ("prey_checkpoint", "eval_prey"):
            need(getattr(self, name) is None or (isinstance(getattr(self, name), str) and getattr(self, name)), name,
                 "give a prey artifact or a run directory that trained prey")
        need(self.team in ("predator", "prey"), "team", "choose 'predator' or 'prey'")
        need(self.algo in ALGORITHM_NAMES, "algo", f"choose one of {', '.join(ALGORITHM_NAMES)}")
        for name in ("episodes", "num_envs", "checkpoint_every", "eval_games"):
            need(is_int(getattr(self, name)) and getattr(self, name) >= 1, name, "it must be an integer >= 1")
        for name in ("updates_per_episode", "learn_every", "learning_starts", "prey_train_episodes", "seed",
                     "eval_points"):
            need(is_int(getattr(self, name)) and getattr(self, name) >= 0, name, "it must be an integer >= 0")
        need(self.eps_schedule in ("piecewise", "exponential"), "eps_schedule", "choose 'piecewise' or 'exponential'")
        pts = self.eps_points
        need(isinstance(pts, tuple) and len(pts) >= 1
             and all(isinstance(p, tuple) and len(p) == 2 and is_number(p[0]) and is_number(p[1]) and 0 <= p[1] <= 1
                     for p in pts)
             and all(pts[i][0] < pts[i + 1][0] for i in range(len(pts) - 1)), "eps_points",
             "give (episode, epsilon) pairs with increasing episodes and epsilons in [0, 1]")
        need(is_number(self.eps_start) and 0 <= self.eps_start <= 1, "eps_start", "allowed is 0..1")
        need(is_number(self.eps_decay) and 0 < self.eps_decay <= 1, "eps_decay", "allowed is 0 < decay <= 1")
        need(is_number(self.eps_min) and 0 <= self.eps_min <= 1, "eps_min", "allowed is 0..1")
        self._validate_signals(need)
        need(is_number(self.eval_epsilon) and 0 <= self.eval_epsilon <= 1, "eval_epsilon", "allowed is 0..1")
        need(self.cpu_minutes is None or (is_number(self.cpu_minutes) and self.cpu_minutes > 0), "cpu_minutes",
             "it must be > 0 or none")
        for name in ("eps_scale", "tensorboard", "progress"):
            need(isinstance(getattr(self, name), bool), name, "allowed is true or false")
        need(isinstance(self.device, str) and (self.device == "cpu" or self.device.startswith("cuda")), "device",
             "use 'cpu' or 'cuda[:i]'")
        self._validate_company(need)
        try:
            learner = self.learner_config()
        except ConfigError as err:
            raise ConfigError(f"TrainConfig (algo {self.algo}): {err}") from None
        except TypeError as err:  # a value of the wrong type that a check compared
            raise ConfigError(f"TrainConfig (algo {self.algo}): a learner setting has the wrong type: {err}") from None
        if learner.learns_from_demonstrations and not self.teacher:
            raise ConfigError(f"TrainConfig.demo_margin={learner.demo_margin!r} is invalid: the margin loss learns "
                              "from a teacher's moves; give --teacher capture, or leave demo_margin at 0")
        world = self.world()
        agents = world.num_predators if self.team == "predator" else world.num_prey
        if learner.mode == "centralised" and agents > 1 and not world.obs_agent_index:
            raise ConfigError(f"TrainConfig (algo {self.algo}): one network shared by the {agents} agents "
                              f"(mode centralised) needs the agent index in its input to tell them apart; leave "
                              f"obs_agent_index on (drop --set obs_agent_index=false) or use --mode distributed")

    def _validate_signals(self, need) -> None:
        """The checks of what the learner learns from beside the world's reward: the shaping, the strike cost."""
        for name, option in (("shaping", "obs_team_sightings"), ("search_shaping", "obs_team_coverage")):
            need(is_number(getattr(self, name)) and getattr(self, name) >= 0, name, "it must be a number >= 0")
            need(not (getattr(self, name) and not (self.team == "predator" and getattr(self.world(), option))), name,
                 f"it reads what the predator team has seen: it needs --set {option}=true (and --team predator)")
        need(is_number(self.strike_cost) and 0 <= self.strike_cost <= 1e6, "strike_cost",
             "it must be a number in [0, 1e6]")
        need(not (self.strike_cost and self.team != "predator"), "strike_cost", "it costs predators' strikes: "
             "--team predator")

    def _validate_company(self, need) -> None:
        """The checks of whom the team plays with and against: the opponents' mixture, the teacher."""
        need(is_number(self.flee_share) and 0 <= self.flee_share < 1, "flee_share", "allowed is 0 <= flee_share < 1")
        need(not (self.flee_share and not self.prey_checkpoint), "flee_share",
             "it mixes fleeing prey into trained prey: give --prey learned --prey-checkpoint PATH")
        need(self.teacher in (None, "capture", "capture-global", "greedy"), "teacher",
             "choose 'capture' (the scripted capture team), 'capture-global' or 'greedy', or none")
        need(is_number(self.teacher_share) and 0 < self.teacher_share < 1, "teacher_share",
             "allowed is 0 < teacher_share < 1")
        need(not (self.teacher and self.team != "predator"), "teacher", "a teacher plays predators: --team predator")
        need(not (self.prey_checkpoint and self.prey != "learned"), "prey_checkpoint",
             "a prey checkpoint is only used with --prey learned")
        need(not (self.team == "prey" and self.prey == "learned"), "team",
             "--team prey trains the prey already; leave --prey at its default")

    # ------------------------------------------------------------------ derived
    def world(self) -> PursuitConfig:
        """The PursuitConfig of this run (preset + overrides)."""
        return PursuitConfig.preset(self.preset, **self.env)

    def learner_fields(self) -> dict[str, Any]:
        """The learner hyper-parameters given (the others are the algorithm's defaults)."""
        return dict(self.learner)

    def learner_config(self) -> LearnerConfig:
        """The config of the learning team's learner: the algorithm's defaults, then the fields given."""
        return learner_config(self.algo, **self.learner_fields())

    def prey_learner_config(self) -> LearnerConfig:
        """With prey 'learned' (trained beside the predators): the prey's own settings
        (:data:`~pursuit_marl.training.prey.PREY_LEARNER`, distributed duelling DQN), whatever the
        predators' algorithm, mode or settings: every predator run meets prey trained alike."""
        from .prey import PREY_LEARNER

        usable = set(ALGORITHMS[PREY_LEARNER["algo"]].fields())
        return learner_config(PREY_LEARNER["algo"], **{k: v for k, v in PREY_LEARNER.items() if k in usable})

    def prey_path(self) -> str | None:
        """This run's trained prey (prey_checkpoint with {seed} filled in), or None."""
        return None if self.prey_checkpoint is None else self.prey_checkpoint.replace("{seed}", str(self.seed))

    def eval_prey_path(self) -> str | None:
        """The trained prey of this run's evaluations (eval_prey, else prey_checkpoint; {seed} filled in), or None."""
        path = self.eval_prey if self.eval_prey is not None else self.prey_checkpoint
        return None if path is None else path.replace("{seed}", str(self.seed))

    def resolved(self) -> dict[str, Any]:
        """``to_dict()`` with every learner field of the algorithm filled in (what the run computes with)."""
        d = self.to_dict()
        d.update({k: v for k, v in self.learner_config().to_dict().items() if k in LEARNER_FIELDS})
        return d

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        """The fields as JSON-able values, flat (the learner's given ones beside the run's; see the module
        docstring)."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "learner"}
        d["env"] = dict(self.env)
        d.update(self.learner)
        for k, v in d.items():
            if isinstance(v, tuple):
                d[k] = [list(p) if isinstance(p, tuple) else p for p in v]
        return d

    @classmethod
    def field_names(cls) -> set[str]:
        """Every flat field name: the run's own and the learner hyper-parameters."""
        return {f.name for f in fields(cls) if f.name != "learner"} | set(LEARNER_FIELDS)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrainConfig":
        """A TrainConfig from flat fields (as ``to_dict`` writes them), or with the learner's nested under
        ``"learner"``; a ``recipe`` named there lies under the fields given (training/recipes.py)."""
        data = _new_names(dict(data))
        if data.get("recipe"):
            recipe = recipe_settings(data["recipe"], data.get("preset", cls.preset))
            data = {**recipe, **data, "env": {**recipe["env"], **(data.get("env") or {})}}
        learner = dict(data.pop("learner", None) or {})
        unknown = sorted(set(data) - cls.field_names())
        if unknown:
            raise ConfigError(_no_such_fields(unknown))
        learner.update({k: data.pop(k) for k in list(data) if k in LEARNER_FIELDS})
        return cls(**data, learner=learner)

    @classmethod
    def of(cls, **fields_: Any) -> "TrainConfig":
        """A TrainConfig from flat keyword fields, as the command line gives them: ``TrainConfig.of(algo="a2c",
        lr=1e-3)`` is ``TrainConfig(algo="a2c", learner={"lr": 1e-3})``."""
        return cls.from_dict(fields_)

    @classmethod
    def from_file(cls, path: str | Path) -> "TrainConfig":
        return cls.from_dict(cls.read_file(path))

    @staticmethod
    def read_file(path: str | Path) -> dict[str, Any]:
        """The fields a config file gives (a JSON object), as given: one-line errors for a missing or bad file."""
        try:
            data = json.loads(Path(path).read_text())
        except FileNotFoundError:
            raise ConfigError(f"config file {path} does not exist") from None
        except (OSError, UnicodeDecodeError) as err:
            raise ConfigError(f"config file {path} cannot be read: {err}") from None
        except json.JSONDecodeError as err:
            raise ConfigError(f"config file {path} is not valid JSON: {err}") from None
        if not isinstance(data, dict):
            raise ConfigError(f"config file {path} must hold a JSON object of TrainConfig fields")
        return data

    def replace(self, **changes: Any) -> "TrainConfig":
        """A copy with ``changes``: run fields, or learner hyper-parameters by their own names (``lr=1e-3``)."""
        learner = {k: changes.pop(k) for k in list(changes) if k in LEARNER_FIELDS}
        if learner:
            changes["learner"] = {**self.learner, **changes.get("learner", {}), **learner}
        return dataclasses.replace(self, **changes)


def _new_names(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with each field of an earlier name (OLD_NAMES) under its name now; both names of different
    values are a ConfigError."""
    for old, new in OLD_NAMES.items():
        if old in data:
            value = data.pop(old)
            if new in data and data[new] != value:
                raise ConfigError(f"TrainConfig: {old}={value!r} (the earlier name of {new}) and {new}={data[new]!r} "
                                  f"disagree; give {new} only")
            data[new] = value
    return data


def _no_such_fields(unknown: list[str]) -> str:
    hint = "".join(f" ({k} is now {RENAMED[k]})" for k in unknown if k in RENAMED)
    return (f"TrainConfig has no field(s) {', '.join(unknown)}{hint}; known: "
            f"{', '.join(sorted(TrainConfig.field_names()))}")


def default_settings() -> dict[str, Any]:
    """The default of every run field as ``config.json`` holds it, under its name now and its earlier names
    (OLD_NAMES): what a run directory of any version leaves out, or gives at its default."""
    d = TrainConfig().to_dict()
    return {**d, **{old: d[new] for old, new in OLD_NAMES.items()}}


def learner_field_types() -> dict[str, Any]:
    """The type of each learner hyper-parameter (from the config class that declares it)."""
    hints: dict[str, Any] = {}
    for spec in ALGORITHMS.values():
        hints.update({k: v for k, v in typing.get_type_hints(spec.config_cls).items() if k not in hints})
    return {name: hints[name] for name in LEARNER_FIELDS}


def field_help() -> dict[str, str]:
    """Help text of every TrainConfig field: its docstring, where the learner fields' are their configs'."""
    docs = {k: v for k, v in field_docs(TrainConfig).items() if k != "learner"}
    for spec in ALGORITHMS.values():
        for name, doc in field_docs(spec.config_cls).items():
            docs.setdefault(name, doc)
    return docs


__getattr__ = module_getattr(__name__, {"ALGOS": ("pursuit_marl.learners.registry.ALGORITHM_NAMES", ALGORITHM_NAMES)})
