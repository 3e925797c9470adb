"""The DQN family in one implementation: DQN, double DQN, duelling DQN, duelling double DQN.

``DQNConfig.double`` chooses the target rule and ``DQNConfig.dueling`` the head;
``DQNConfig.preset(name)`` gives the four named algorithms (the paper's method is
``"dueling_dqn"``). ``DQNConfig.mode`` chooses how the predators share learning:

``"distributed"`` (the paper's method)
    every agent has its own online network, target network, Adam state, gradient
    clipping, replay memory and sampling generator. They are stored as ensembles
    with a leading agent axis N and updated in one batched step; because the loss is
    a sum of per-agent losses, members never mix and Adam is element-wise, this is
    exactly N separate learners (``tests/test_ensemble_independence.py``).
``"centralised"`` (the paper's baseline, docs/paper-notes.md item 8)
    one network and one replay memory shared by all predators, trained on every
    predator's transitions (the agent index is already in the features); with
    ``global_state=True`` the global map is an extra input. The comparison is data-fair:
    ``batch_size`` and ``replay_capacity`` are per agent, so the shared learner samples
    N x batch_size transitions per update from a memory of N x replay_capacity slots, as
    many as the N distributed learners see and keep together.

TD target (docs/paper-notes.md items 2 and 3), per agent and sampled transition:

    DQN:    y = r + gamma * (1 - terminated) * max_a Q_target(s', a)
    double: y = r + gamma * (1 - terminated) * Q_target(s', argmax_a Q_online(s', a))

and the loss is mean_b L(Q_online(s_t, a_t) - y) with L squared error ("mse", the
paper's) or Huber (delta 1). Only ``terminated`` stops bootstrapping: a truncated
step bootstraps from its final observation.

Beyond the paper, learning from a teacher's demonstrations (DQfD, Hester et al. 2018): where
:meth:`DQNLearner.mark_demonstrations` says which worlds a scripted teacher plays, ``demo_margin``
> 0 adds ``demo_weight`` times the large-margin loss on the batch's demonstrated transitions,

    mean over demonstrations of  max_a [Q(s, a) + demo_margin * (a != a_E)] - Q(s, a_E),

which makes the teacher's move a_E the greedy one by at least the margin; the TD loss is unchanged.

Shapes: E worlds, N agents, A actions; the learner takes env tensors (E, N, ...) (S * E worlds
for a run group of S runs, see :mod:`~pursuit_marl.learners.base`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import torch
import torch.nn.functional as F

from ..checks import is_int, is_number
from ..errors import ConfigError
from .base import ReplayQLearner
from .config import MODES, LearnerConfig, validate_learner_fields
from .networks import DUELING_AGGS, QNetwork
from .precision import forward_precision
from .replay import ReplayBatch, ReplayMemory

__all__ = ["QLearningConfig", "DQNConfig", "DQNLearner", "td_targets", "large_margin_loss", "DQN_PRESETS", "MODES", "LOSSES"]

LOSSES = ("mse", "huber")

#: The four algorithms of the family, as overrides of the DQNConfig defaults.
DQN_PRESETS: dict[str, dict[str, Any]] = {
    "dueling_dqn": {"dueling": True, "double": False},  # the paper's method
    "dqn": {"dueling": False, "double": False},
    "double_dqn": {"dueling": False, "double": True},
    "dueling_double_dqn": {"dueling": True, "double": True},  # MAgent's DeepQNetwork default
}


def validate_q_learning_fields(cfg: Any, cls: str, dense: Sequence[str]):
    """Check the fields every Q-learning config shares (DQN, DRQN); returns the ``need`` checker.

    Each failure raises ``ConfigError("<cls>.<field>=<value> is invalid: <allowed>.")``.
    """
    need = validate_learner_fields(cfg, cls, dense)
    for name in ("double", "dueling"):
        need(isinstance(getattr(cfg, name), bool), name, "allowed is True or False")
    need(cfg.dueling_agg in DUELING_AGGS, "dueling_agg", f"allowed is one of {DUELING_AGGS}")
    need(cfg.loss in LOSSES, "loss", f"allowed is one of {LOSSES}")
    need(is_int(cfg.batch_size) and 1 <= cfg.batch_size <= 2**20, "batch_size", "allowed is an integer in 1..2**20")
    need(is_int(cfg.target_update) and cfg.target_update >= 1, "target_update", "allowed is an integer >= 1")
    return need


@dataclass(frozen=True)
class QLearningConfig(LearnerConfig):
    """The settings every replay Q learner has (the DQN family, VDN and QMIX, DRQN), each declared once, with
    the DQN family's defaults (a subclass may redeclare a default): the fields of
    :class:`~pursuit_marl.learners.config.LearnerConfig` and these."""

    double: bool = False
    """Double DQN target: the online network picks argmax_a Q(s', a), the target network scores it."""
    dueling: bool = True
    """Duelling head Q = V + A - agg(A) (True) or a plain linear Q head (False)."""
    dueling_agg: str = "mean"
    """Duelling aggregation: 'mean' (paper eq. 10) or 'max' (eq. 8)."""
    batch_size: int = 512
    """Transitions per agent per update (centralised: N x batch_size per update), 1..2**20."""
    target_update: int = 1000
    """Updates between hard copies of the online network into the target network, >= 1."""
    loss: str = "mse"
    """TD loss: 'mse' (squared error, the paper's) or 'huber' (delta 1)."""
    replay_capacity: int = 2**20
    """Slots per agent's replay memory (centralised: the shared memory has N x replay_capacity); at least 3 per
    world played (num_envs), and per agent too when centralised."""

    @property
    def min_stream_slots(self) -> int:
        """The fewest replay slots one stream (a world, or a (world, agent) pair centralised) needs: 3, a
        transition's two observations and the next one's."""
        return 3

    def _validate(self) -> None:
        validate_q_learning_fields(self, type(self).__name__, dense=("conv_dense", "feature_dense", "global_dense"))


@dataclass(frozen=True)
class DQNConfig(QLearningConfig):
    """Hyper-parameters of the DQN family, with the paper's defaults (Table 2): the fields of
    :class:`QLearningConfig` (network, optimizer, precision, the Q settings).

    Frozen and validated at construction; ``DQNConfig.preset(name, **overrides)``
    for the named algorithms, ``to_dict``/``from_dict`` for JSON.
    """

    demo_margin: float = 0.0
    """Beyond the paper: with a teacher (--teacher), the margin of DQfD's large-margin loss on its moves
    (learners/dqn.py), which makes the teacher's move the greedy one in its states, >= 0; 0: no such loss."""
    demo_weight: float = 1.0
    """The weight of that loss beside the TD loss, > 0."""

    def _validate(self) -> None:
        need = validate_q_learning_fields(self, "DQNConfig", dense=("conv_dense", "feature_dense", "global_dense"))
        need(is_int(self.replay_capacity) and self.replay_capacity >= 3, "replay_capacity",
             "allowed is an integer >= 3 (and >= 3 slots per stream)")
        need(is_number(self.demo_margin) and 0 <= self.demo_margin <= 1e6, "demo_margin",
             "allowed is a number in [0, 1e6] (0: no margin loss)")
        need(is_number(self.demo_weight) and 0 < self.demo_weight <= 1e6, "demo_weight",
             "allowed is a number in (0, 1e6]")

    @property
    def learns_from_demonstrations(self) -> bool:
        return self.demo_margin > 0

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> "DQNConfig":
        """The DQN_PRESETS algorithm ``name`` (its dueling and double flags), with overrides."""
        if name not in DQN_PRESETS:
            raise ConfigError(f"unknown DQN preset {name!r}; choose one of: {', '.join(DQN_PRESETS)}")
        return cls.from_dict({**DQN_PRESETS[name], **overrides})

    @property
    def algorithm(self) -> str:
        """The preset name this config's (dueling, double) flags correspond to."""
        for name, flags in DQN_PRESETS.items():
            if flags == {"dueling": self.dueling, "double": self.double}:
                return name
        raise AssertionError("unreachable")



def td_targets(reward: torch.Tensor, terminated: torch.Tensor, next_q_target: torch.Tensor, gamma: float,
               next_q_online: torch.Tensor | None = None) -> torch.Tensor:
    """TD targets y (..., ) from rewards (...), terminated flags (...) and next-state Q values (..., A).

    ``next_q_online`` None: DQN, y = r + gamma (1 - term) max_a Q_target(s', a).
    Given: double DQN, y = r + gamma (1 - term) Q_target(s', argmax_a Q_online(s', a)).
    """
    best = next_state_values(next_q_target, next_q_online)
    return reward + gamma * (~terminated.bool()).to(best.dtype) * best


def td_errors_loss(q: torch.Tensor, y: torch.Tensor, loss: str) -> torch.Tensor:
    """Element-wise TD loss of predictions ``q`` against targets ``y``: 'mse' (squared error) or 'huber' (delta 1)."""
    if loss == "mse":
        return F.mse_loss(q, y, reduction="none")
    return F.huber_loss(q, y, reduction="none", delta=1.0)


def large_margin_loss(q: torch.Tensor, action: torch.Tensor, demonstrated: torch.Tensor,
                      margin: float) -> torch.Tensor:
    """DQfD's supervised loss per network (n_nets,) from Q values (n_nets, B, A), the actions taken (n_nets, B)
    and which of them a teacher took (n_nets, B) bool: the mean over the demonstrated transitions of
    max_a [Q(s, a) + margin * (a != a_E)] - Q(s, a_E) (0 for a network whose batch holds none)."""
    taken = action.unsqueeze(-1)
    margins = torch.full_like(q, margin).scatter(-1, taken, 0.0)
    gap = (q + margins).amax(dim=-1) - q.gather(-1, taken).squeeze(-1)  # >= 0; 0 once a_E leads by the margin
    weight = demonstrated.to(q.dtype)
    return (gap * weight).sum(dim=1) / weight.sum(dim=1).clamp(min=1.0)


def next_state_values(next_q_target: torch.Tensor, next_q_online: torch.Tensor | None = None) -> torch.Tensor:
    """The bootstrap values (...,) of next states from their Q values (..., A): max_a Q_target(s', a), or
    with ``next_q_online`` (double DQN) Q_target(s', argmax_a Q_online(s', a))."""
    if next_q_online is None:
        return next_q_target.amax(dim=-1)
    choice = next_q_online.argmax(dim=-1, keepdim=True)
    return next_q_target.gather(-1, choice).squeeze(-1)


def check_capacity(config: Any, capacity: int, streams: int, scale: int = 1) -> None:
    """A replay memory of ``capacity`` slots (``config.replay_capacity`` x ``scale``) needs 3 per stream."""
    if capacity < 3 * streams:
        raise ConfigError(
            f"{type(config).__name__}.replay_capacity={config.replay_capacity} is invalid for {streams} replay "
            f"streams: allowed is >= {3 * streams // scale} (3 slots per stream)."
        )


class DQNLearner(ReplayQLearner):
    """Epsilon-greedy acting, replay and updates for N predators (see the module docstring).

    Args: as :class:`~pursuit_marl.learners.base.EnsembleLearner` (``config`` a :class:`DQNConfig`).

    Attributes: ``online``, ``target`` (:class:`QNetwork`, ``n_nets`` members), ``optimizer``
    (one Adam over the ensemble, element-wise, so one independent Adam per member), ``memory``
    (:class:`ReplayMemory`, one memory per member), ``num_updates``.
    """

    config_cls = DQNConfig
    max_actions = 256

    def __init__(self, config: DQNConfig, **kwargs: Any) -> None:
        super().__init__(config, **kwargs)
        self.online = self.build_ensemble(lambda n, g: QNetwork(
            n, self.view_shape, self.feature_size, self.num_actions, torso=config.torso, hidden=config.hidden,
            conv_channels=config.conv_channels, conv_dense=config.conv_dense, feature_dense=config.feature_dense,
            dueling=config.dueling, dueling_agg=config.dueling_agg, global_shape=self.input_global_shape,
            global_dense=config.global_dense, generator=g))
        self._init_target_and_optimizer()
        self.memory = self._build_memory()
        self._demo_streams: torch.Tensor | None = None  # (n_nets, streams) bool: a teacher plays the stream

    def mark_demonstrations(self, worlds: torch.Tensor) -> None:
        """Say which worlds (S * E,) bool a scripted teacher plays: the transitions their replay streams hold are
        demonstrations, on which ``demo_margin`` adds the large-margin loss. Fixed for the run (the teacher's
        worlds do not change), so nothing of it goes into a checkpoint."""
        rows = worlds.to(self.device, torch.bool)[:, None].expand(worlds.shape[0], self.num_agents)
        self._demo_streams = self.memory_layout.to_nets(rows)

    def _build_memory(self) -> ReplayMemory:
        """One memory per member, a stream per row (world, or (world, agent) pair centralised)."""
        config, streams = self.config, self.rows
        scale = self.num_agents if self.centralised else 1  # data-fair: per-agent batch and capacity
        self.batch_per_member = config.batch_size * scale
        capacity = config.replay_capacity * scale
        check_capacity(config, capacity, streams, scale)
        return ReplayMemory(
            self.n_nets, streams, capacity, view_shape=self.view_shape, feature_size=self.feature_size,
            global_shape=self.global_shape, device=self.device, groups=self.num_runs, seeds=self.seeds,
        )

    # ------------------------------------------------------------------ acting
    @torch.inference_mode()
    def q_values(self, view: torch.Tensor, features: torch.Tensor, global_map: torch.Tensor | None = None) -> torch.Tensor:
        """Online Q values (E, N, A) for env observations view (E, N, C, h, w), features (E, N, F)."""
        e = self.layout.check_obs(view, features)
        q = self.online(self.layout.to_nets(view), self.layout.to_nets(features), self.layout.global_to_nets(global_map, e))
        return self.layout.from_nets(q, e // self.num_runs)

    @torch.inference_mode()
    def act(self, view: torch.Tensor, features: torch.Tensor, epsilon: float | torch.Tensor,
            global_map: torch.Tensor | None = None) -> torch.Tensor:
        """Epsilon-greedy actions (E, N) int64 for all worlds and agents at once.

        ``epsilon``: a float in [0, 1] or a tensor broadcastable to (E, N) (e.g. (N,) per agent).
        Each call is one draw of every run's acting stream (E*N uniforms and E*N random actions),
        whatever epsilon is, so a run's random numbers do not depend on the schedule. Greedy ties
        go to the lowest action.
        """
        e = self.layout.check_obs(view, features)
        return self.epsilon_greedy(lambda: self.q_values(view, features, global_map).argmax(dim=-1), e, epsilon)

    # ------------------------------------------------------------------ learning
    def loss(self, batch: ReplayBatch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per-network losses (n_nets,) (the TD loss, plus the margin loss on demonstrations), Q(s_t, a_t)
        (n_nets, B) and targets y (n_nets, B) for a batch."""
        cfg = self.config
        with forward_precision(cfg.precision, self.device):
            q = self.online(batch.view, batch.features, batch.global_map)
            with torch.no_grad():
                q_next_t = self.target(batch.next_view, batch.next_features, batch.next_global_map)
                q_next_o = self.online(batch.next_view, batch.next_features, batch.next_global_map) if cfg.double else None
        q_sa = q.float().gather(-1, batch.action.unsqueeze(-1)).squeeze(-1)
        with torch.no_grad():
            y = td_targets(batch.reward, batch.terminated, q_next_t.float(), cfg.gamma,
                           None if q_next_o is None else q_next_o.float())
        per = td_errors_loss(q_sa, y, cfg.loss).mean(dim=1)
        if cfg.demo_margin > 0 and self._demo_streams is not None and batch.index is not None:
            demonstrated = self._demo_streams.gather(1, batch.index // self.memory.slots_per_stream)
            per = per + cfg.demo_weight * large_margin_loss(q.float(), batch.action, demonstrated, cfg.demo_margin)
        return per, q_sa, y

    def update(self, batch: ReplayBatch | None = None) -> dict[str, torch.Tensor]:
        """One gradient step of every network on its own batch (sampled from replay if not given).

        Returns detached tensors of shape (n_nets,): ``td_loss`` (with the margin loss on demonstrations when
        ``demo_margin`` > 0), ``q_mean`` (mean Q(s_t, a_t)),
        ``target_mean`` (mean y) and, with ``grad_clip``, ``grad_norm`` (before clipping).
        Every ``target_update`` updates the target networks are synced.
        """
        if batch is None:
            batch = self.memory.sample(self.batch_per_member)
        per, q_sa, y = self.loss(batch)
        return {"td_loss": per.detach(), "q_mean": q_sa.detach().mean(dim=1), "target_mean": y.mean(dim=1),
                **self.q_update_step(per)}
