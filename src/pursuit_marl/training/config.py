"""The configuration of one training run: the world, the algorithm, the schedule.

One flat, frozen dataclass so that it maps one-to-one onto the ``train`` command
line (every field is an option, its docstring the help text), onto a config file
(``--config run.json``) and onto ``config.json`` in the run directory.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from ..env import PRESETS, PursuitConfig
from ..errors import ConfigError
from ..learners._precision import PRECISIONS

DQN_ALGOS = ("dueling_dqn", "dqn", "double_dqn", "dueling_double_dqn")
ALGOS = DQN_ALGOS + ("drqn", "a2c")


def _opt(default, help: str):
    return field(default=default, metadata={"help": help})


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run needs; validated at construction."""

    # ---- world and opponents
    preset: str = _opt("paper-20x20-8v2", f"world preset, one of: {', '.join(PRESETS)}")
    env: dict = field(default_factory=dict, metadata={
        "help": "PursuitConfig fields overriding the preset, e.g. {\"num_obstacles\": 40}"})
    prey: str = _opt("flee", "prey: 'flee' or 'random' (scripted), or 'learned' (trained alongside, then frozen)")
    prey_checkpoint: str | None = _opt(None, "run directory of a trained prey team to load instead of training one")
    prey_train_episodes: int = _opt(100, "with --prey learned: episodes the prey learn before they are frozen (>= 0)")
    team: str = _opt("predator", "which team learns: 'predator' (default) or 'prey' (against scripted greedy predators)")
    # ---- algorithm
    algo: str = _opt("dueling_dqn", f"learning algorithm, one of: {', '.join(ALGOS)}")
    mode: str = _opt("distributed", "'distributed' (a network, memory and update per agent) or 'centralised' (one shared)")
    global_state: bool = _opt(False, "centralised mode: add the global map to the network's input")
    torso: str = _opt("mlp", "network torso: 'mlp' (flattened view + features) or 'conv' (MAgent's conv torso)")
    hidden: tuple = _opt((256, 256), "hidden layer sizes of the mlp torso")
    dueling_agg: str = _opt("mean", "duelling aggregation: 'mean' (paper eq. 10) or 'max' (eq. 8)")
    loss: str = _opt("mse", "TD loss: 'mse' (the paper's squared loss) or 'huber'")
    lr: float = _opt(1e-4, "Adam learning rate (> 0)")
    gamma: float = _opt(0.99, "discount factor, in [0, 1]")
    batch_size: int = _opt(512, "DQN: transitions per update per agent; DRQN: windows (about 32 is practical) (>= 1)")
    target_update: int = _opt(1000, "DQN/DRQN: updates between hard target-network syncs (>= 1)")
    grad_clip: float | None = _opt(None, "per-agent gradient-norm clip (> 0), or none")
    replay_capacity: int = _opt(2**20, "DQN/DRQN: replay memory per agent, in stored steps (slots) (>= batch_size)")
    precision: str = _opt("float32", "updates' matrix products: 'float32' or 'bfloat16' (mixed precision; weights, "
                          "optimizer, loss and acting stay float32; faster updates on CPUs with AMX or AVX512-BF16)")
    # ---- schedule
    episodes: int = _opt(500, "training episodes (>= 1); one episode = one game in each of the num_envs worlds")
    num_envs: int = _opt(1, "parallel worlds E played per episode (>= 1; the paper plays 1)")
    updates_per_episode: int = _opt(1000, "DQN/DRQN per-episode schedule: batches after each episode (paper: 1000; unused by A2C)")
    learn_every: int = _opt(0, "DQN/DRQN: if > 0, one update every this many env steps instead of the per-episode schedule")
    learning_starts: int = _opt(0, "DQN/DRQN: env steps stored before the first update (>= 0)")
    epsilon: str = _opt("piecewise", "epsilon decay over episodes: 'piecewise' or 'exponential'")
    eps_points: tuple = _opt(((0, 1.0), (200, 0.2), (400, 0.05)), "piecewise: (episode, epsilon) breakpoints")
    eps_start: float = _opt(1.0, "exponential: epsilon at episode 0")
    eps_decay: float = _opt(0.99, "exponential: factor per episode, in (0, 1]")
    eps_min: float = _opt(0.05, "exponential: floor")
    eps_scale: bool = _opt(False, "stretch the schedule to the run: breakpoints and decay are given for 500 episodes")
    # ---- A2C
    n_steps: int = _opt(5, "A2C: rollout length per update (>= 1)")
    gae_lambda: float | None = _opt(0.95, "A2C: GAE lambda in [0, 1], or none for plain n-step returns")
    entropy_coef: float = _opt(0.01, "A2C: entropy bonus coefficient (>= 0)")
    value_coef: float = _opt(0.5, "A2C: value loss coefficient (>= 0)")
    # ---- DRQN
    seq_len: int = _opt(16, "DRQN: length of the trained part of each sampled window (>= 1)")
    burn_in: int = _opt(8, "DRQN: steps before each window that only warm the hidden state (>= 0)")
    rnn_hidden: int = _opt(128, "DRQN: GRU hidden size (>= 1)")
    drqn_dueling: bool = _opt(False, "DRQN: duelling head instead of a plain Q head")
    drqn_double: bool = _opt(False, "DRQN: double-DQN targets")
    # ---- run
    seed: int = _opt(0, "root seed of the run (>= 0); every generator is derived from it")
    device: str = _opt("cpu", "torch device: 'cpu' or 'cuda'")
    checkpoint_every: int = _opt(50, "episodes between checkpoints (>= 1); one is also written at the end")
    tensorboard: bool = _opt(False, "also write TensorBoard event files to the run directory")
    progress: bool = _opt(True, "show a progress bar")

    def __post_init__(self) -> None:
        self._validate()

    def _validate(self) -> None:
        def need(ok: bool, name: str, allowed: str) -> None:
            if not ok:
                raise ConfigError(f"TrainConfig.{name}={getattr(self, name)!r} is invalid: {allowed}.")

        need(self.preset in PRESETS, "preset", f"choose one of {', '.join(PRESETS)}")
        need(isinstance(self.env, dict), "env", "it must be a mapping of PursuitConfig fields")
        self.world()  # validates the overrides
        need(self.prey in ("flee", "random", "learned"), "prey", "choose 'flee', 'random' or 'learned'")
        need(self.team in ("predator", "prey"), "team", "choose 'predator' or 'prey'")
        need(self.algo in ALGOS, "algo", f"choose one of {', '.join(ALGOS)}")
        need(self.mode in ("distributed", "centralised"), "mode", "choose 'distributed' or 'centralised'")
        need(self.torso in ("mlp", "conv"), "torso", "choose 'mlp' or 'conv'")
        need(len(self.hidden) >= 1 and all(isinstance(h, int) and h >= 1 for h in self.hidden), "hidden",
             "give one or more positive layer sizes")
        need(self.dueling_agg in ("mean", "max"), "dueling_agg", "choose 'mean' or 'max'")
        need(self.loss in ("mse", "huber"), "loss", "choose 'mse' or 'huber'")
        need(self.precision in PRECISIONS, "precision", f"choose one of {', '.join(PRECISIONS)}")
        need(self.lr > 0 and math.isfinite(self.lr), "lr", "it must be > 0")
        need(0 <= self.gamma <= 1, "gamma", "allowed is 0..1")
        for name in ("batch_size", "target_update", "episodes", "num_envs", "n_steps", "seq_len", "rnn_hidden",
                     "checkpoint_every"):
            need(isinstance(getattr(self, name), int) and getattr(self, name) >= 1, name, "it must be an integer >= 1")
        for name in ("updates_per_episode", "learn_every", "learning_starts", "burn_in", "prey_train_episodes", "seed"):
            need(isinstance(getattr(self, name), int) and getattr(self, name) >= 0, name, "it must be an integer >= 0")
        need(self.grad_clip is None or self.grad_clip > 0, "grad_clip", "it must be > 0 or none")
        need(self.replay_capacity >= self.batch_size, "replay_capacity", f"it must be >= batch_size ({self.batch_size})")
        need(self.epsilon in ("piecewise", "exponential"), "epsilon", "choose 'piecewise' or 'exponential'")
        pts = self.eps_points
        need(len(pts) >= 1 and all(len(p) == 2 and 0 <= p[1] <= 1 for p in pts)
             and all(pts[i][0] < pts[i + 1][0] for i in range(len(pts) - 1)), "eps_points",
             "give (episode, epsilon) pairs with increasing episodes and epsilons in [0, 1]")
        need(0 <= self.eps_start <= 1, "eps_start", "allowed is 0..1")
        need(0 < self.eps_decay <= 1, "eps_decay", "allowed is 0 < decay <= 1")
        need(0 <= self.eps_min <= 1, "eps_min", "allowed is 0..1")
        need(self.gae_lambda is None or 0 <= self.gae_lambda <= 1, "gae_lambda", "allowed is 0..1 or none")
        need(self.entropy_coef >= 0, "entropy_coef", "it must be >= 0")
        need(self.value_coef >= 0, "value_coef", "it must be >= 0")
        need(self.device == "cpu" or self.device.startswith("cuda"), "device", "use 'cpu' or 'cuda[:i]'")
        need(not (self.prey_checkpoint and self.prey != "learned"), "prey_checkpoint",
             "a prey checkpoint is only used with --prey learned")
        need(not (self.team == "prey" and self.prey == "learned"), "team",
             "--team prey trains the prey already; leave --prey at its default")

    def world(self) -> PursuitConfig:
        """The PursuitConfig of this run (preset + overrides)."""
        return PursuitConfig.preset(self.preset, **self.env)

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["hidden"] = list(self.hidden)
        d["eps_points"] = [list(p) for p in self.eps_points]
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrainConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"TrainConfig has no field(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        data = dict(data)
        if "hidden" in data:
            data["hidden"] = tuple(data["hidden"])
        if "eps_points" in data:
            data["eps_points"] = tuple(tuple(p) for p in data["eps_points"])
        return cls(**data)

    @classmethod
    def from_file(cls, path: str | Path) -> "TrainConfig":
        try:
            data = json.loads(Path(path).read_text())
        except FileNotFoundError:
            raise ConfigError(f"config file {path} does not exist") from None
        except json.JSONDecodeError as err:
            raise ConfigError(f"config file {path} is not valid JSON: {err}") from None
        if not isinstance(data, dict):
            raise ConfigError(f"config file {path} must hold a JSON object of TrainConfig fields")
        return cls.from_dict(data)

    def replace(self, **changes: Any) -> "TrainConfig":
        return dataclasses.replace(self, **changes)
