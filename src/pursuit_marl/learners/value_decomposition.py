"""Value decomposition: VDN and QMIX, trained on the team reward, acting on each agent's own view.

Each agent i has a Q network Q_i(o_i, a) on its own partial view (the DQN family's network:
mlp/conv torso, duelling or plain head) and acts epsilon-greedily on it alone, as the
distributed DQN does. Training is centralised: the chosen actions' Q values of all N
agents of one step and world are *mixed* into a joint value Q_tot, which is regressed on
the team's TD target

    y = sum_i r_i + gamma (1 - terminated) Q_tot^target(s', a'_1 .. a'_N)

with a'_i the greedy next action of agent i (``double``: picked by the online agent
network, scored by the target one; else the target network's max), r_i each predator's
reward. Only ``terminated`` stops bootstrapping (a truncated step bootstraps).

Mixers (``mixer``, fixed by the algorithm's name):

``"vdn"`` (Sunehag et al. 2018)
    Q_tot = sum_i Q_i(o_i, a_i).
``"qmix"`` (Rashid et al. 2018)
    Q_tot = w2(s) . elu(W1(s)^T q + b1(s)) + V(s), q = (Q_1 .. Q_N), where the weights W1(s)
    (N x mixing_embed) and w2(s) (mixing_embed) are the absolute values of hypernetwork outputs
    on the global map s = env.global_map() (2 layers, ``hypernet_embed`` wide, ReLU), and b1(s) and
    V(s) (Linear-ReLU-Linear) are free. Non-negative weights and a monotone activation make
    Q_tot monotone in every Q_i, so each agent's greedy action is the greedy joint action
    (``tests/test_value_decomposition.py`` checks monotonicity as a property). It has a target
    copy, synced with the agent networks'.

Parameter sharing (``mode``): ``"centralised"`` (default, as in PyMARL's and EPyMARL's VDN and
QMIX) shares one agent network among the agents of a run, the one-hot agent index in the
features telling them apart; ``"distributed"`` gives every agent a network of its own, as
the paper's method does.

Replay is joint: every agent has its own memory (one stream per world), and a run's memories
sample the same slots, i.e. all N agents' transitions of the same step and world together
(``ReplayMemory(joint=True)``); the global state is stored once per world and step.
``batch_size`` counts sampled steps, so each agent sees ``batch_size`` transitions per
update, as a distributed DQN agent does; ``replay_capacity`` is per agent, as there.

Optimisation: one Adam over the agent networks and the mixer of each run (per-run blocks,
:mod:`~pursuit_marl.learners.optim`); with ``grad_clip`` each run's whole gradient is clipped
as one, as PyMARL clips its learner's.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from ..checks import is_int
from .base import AgentLayout
from .dqn import (DQNConfig, DQNLearner, check_capacity, next_state_values, td_errors_loss,
                  validate_q_learning_fields)
from .ensemble import EnsembleLinear
from .precision import forward_precision
from .replay import ReplayBatch, ReplayMemory

__all__ = ["MIXERS", "ValueDecompositionConfig", "ValueDecompositionLearner", "QMixer", "team_td_targets"]

MIXERS = ("vdn", "qmix")
_MIXER_KEY = 3  # make_generator(seed, 3) initialises a run's mixer (0: agent networks, 1: replay, 2: acting)


@dataclass(frozen=True)
class ValueDecompositionConfig(DQNConfig):
    """Hyper-parameters of VDN and QMIX: the DQN family's (network, replay, target network, loss) with
    the defaults below, and the mixer's. Frozen and validated at construction."""

    mixer: str = "vdn"
    """Mixing of the agents' Q values: 'vdn' (their sum) or 'qmix' (monotonic, on the global state); set by --algo."""
    mode: str = "centralised"
    """'centralised' (one agent network shared by the agents, as PyMARL's VDN and QMIX) or 'distributed' (one each)."""
    double: bool = True
    """Double Q target (the online agent networks pick the next actions), as PyMARL's VDN and QMIX."""
    batch_size: int = 512
    """Sampled steps per update (each holds all N agents' transitions of one step and world), 1..2**20."""
    grad_clip: float | None = 10.0
    """Max L2 norm of each run's whole gradient (agent networks and mixer together; PyMARL's 10), or None, > 0."""
    mixing_embed: int = 32
    """QMIX: width of the mixing network's hidden layer, 1..65536."""
    hypernet_embed: int = 64
    """QMIX: width of the hypernetworks' hidden layer, 1..65536."""
    team_reward: bool = True
    """Always True: the mixed value Q_tot has one target, on the team's summed reward (False is refused)."""

    def _validate(self) -> None:
        need = validate_q_learning_fields(self, "ValueDecompositionConfig",
                                          dense=("conv_dense", "feature_dense", "global_dense"))
        need(is_int(self.replay_capacity) and self.replay_capacity >= 3, "replay_capacity",
             "allowed is an integer >= 3 (and >= 3 slots per stream)")
        need(self.mixer in MIXERS, "mixer", f"allowed is one of {MIXERS}")
        need(self.demo_margin == 0, "demo_margin", "VDN and QMIX have no margin loss on demonstrations (the DQN "
             "family has: --algo dueling_dqn); leave it at 0")
        need(self.team_reward is True, "team_reward", "VDN and QMIX learn one team value Q_tot from the team's "
             "summed reward, so allowed is only True (for each agent on its own reward, use --algo dqn or dueling_dqn)")
        for name in ("mixing_embed", "hypernet_embed"):
            v = getattr(self, name)
            need(is_int(v) and 1 <= v <= 65536, name, "allowed is an integer in 1..65536")

    @property
    def algorithm(self) -> str:
        return self.mixer


# ---------------------------------------------------------------------- mixing
class QMixer(nn.Module):
    """QMIX's monotonic mixing network, ``n`` independent members (one per run).

    ``forward(q (n, B, N), state (n, B, D))`` -> Q_tot (n, B), D the flattened global state's size.
    Layers: hypernetworks ``w1_hidden``/``w1`` (-> N x embed weights), ``w2_hidden``/``w2``
    (-> embed weights), ``b1`` (-> embed biases), ``v_hidden``/``v`` (-> the state value).
    """

    def __init__(self, n: int, num_agents: int, state_size: int, embed: int = 32, hypernet_embed: int = 64,
                 generator: torch.Generator | None = None, device: torch.device | str | None = None) -> None:
        super().__init__()
        self.n, self.num_agents, self.state_size, self.embed = n, num_agents, state_size, embed
        kw = {"generator": generator, "device": device}
        self.w1_hidden = EnsembleLinear(n, state_size, hypernet_embed, **kw)
        self.w1 = EnsembleLinear(n, hypernet_embed, num_agents * embed, **kw)
        self.b1 = EnsembleLinear(n, state_size, embed, **kw)
        self.w2_hidden = EnsembleLinear(n, state_size, hypernet_embed, **kw)
        self.w2 = EnsembleLinear(n, hypernet_embed, embed, **kw)
        self.v_hidden = EnsembleLinear(n, state_size, embed, **kw)
        self.v = EnsembleLinear(n, embed, 1, **kw)

    def forward(self, q: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        n, B, N = q.shape
        if N != self.num_agents or tuple(state.shape) != (n, B, self.state_size):
            raise ValueError(f"QMixer expects q (n, B, {self.num_agents}) and state (n, B, {self.state_size}), "
                             f"got {tuple(q.shape)} and {tuple(state.shape)}")
        # the four layers on the state as one matrix product (the layers stay separate parameters): the
        # state is the widest input here (3 x H x W), and one product reads it once
        first = (self.w1_hidden, self.b1, self.w2_hidden, self.v_hidden)
        weight = torch.cat([layer.weight for layer in first], dim=-1)
        bias = torch.cat([layer.bias for layer in first], dim=-1)
        out = torch.baddbmm(bias.unsqueeze(1), state.to(weight.dtype), weight)
        h_w1, b1, h_w2, h_v = out.split([layer.out_features for layer in first], dim=-1)
        w1 = self.w1(torch.relu(h_w1)).abs().reshape(n * B, N, self.embed)
        hidden = F.elu(torch.bmm(q.reshape(n * B, 1, N).to(w1.dtype), w1).reshape(n, B, self.embed) + b1)
        w2 = self.w2(torch.relu(h_w2)).abs()
        value = self.v(torch.relu(h_v)).squeeze(-1)
        return (hidden * w2).sum(dim=-1) + value


def team_td_targets(rewards: torch.Tensor, terminated: torch.Tensor, next_q_tot: torch.Tensor, gamma: float) -> torch.Tensor:
    """The team's TD targets (..., B): the agents' rewards (..., N, B) summed, plus the discounted mixed next
    value (..., B) unless the step terminated (terminated (..., B))."""
    return rewards.sum(dim=-2) + gamma * (~terminated.bool()).to(next_q_tot.dtype) * next_q_tot


# ---------------------------------------------------------------------- learner
class ValueDecompositionLearner(DQNLearner):
    """VDN or QMIX for N agents (see the module docstring); acting, ``q_values`` and ``observe`` are the
    DQN family's (epsilon-greedy on each agent's own Q values).

    Args: as :class:`~pursuit_marl.learners.base.EnsembleLearner` (``config`` a
    :class:`ValueDecompositionConfig`; ``global_shape`` required for QMIX).

    Attributes: ``online``, ``target`` (the agents' Q networks), ``mixer``, ``target_mixer``
    (:class:`QMixer` with one member per run, or None for VDN), ``optimizer``, ``memory`` (joint
    :class:`ReplayMemory` of N memories per run), ``num_updates``.
    """

    config_cls = ValueDecompositionConfig

    @classmethod
    def needs_global_map(cls, config: ValueDecompositionConfig) -> bool:
        return config.mixer == "qmix" or bool(config.global_state)

    def learned_rewards(self, rewards: torch.Tensor) -> torch.Tensor:
        """Each agent's own reward goes to replay: the team's target sums them (:func:`team_td_targets`)."""
        return rewards

    def _init_target_and_optimizer(self) -> None:
        cfg = self.config
        self.mixer: QMixer | None = None
        if cfg.mixer == "qmix":
            state_size = self.global_shape[0] * self.global_shape[1] * self.global_shape[2]
            self.mixer = self.build_ensemble(lambda n, g: QMixer(
                n, self.num_agents, state_size, cfg.mixing_embed, cfg.hypernet_embed, generator=g),
                members_per_run=1, key=_MIXER_KEY)
        self.target = copy.deepcopy(self.online).requires_grad_(False)
        self.target_mixer = None if self.mixer is None else copy.deepcopy(self.mixer).requires_grad_(False)
        self.optimizer = self.make_optimizer(self.online, *([] if self.mixer is None else [self.mixer]))

    def _build_memory(self) -> ReplayMemory:
        """N memories per run (one per agent, a stream per world), sampled jointly."""
        cfg, E = self.config, self.num_envs
        self.memory_layout = AgentLayout(self.num_runs, self.num_agents, False, self.view_shape, self.feature_size,
                                         self.global_shape, self.device)
        self.batch_per_member = cfg.batch_size
        check_capacity(cfg, cfg.replay_capacity, E)
        return ReplayMemory(
            self.num_runs * self.num_agents, E, cfg.replay_capacity, view_shape=self.view_shape,
            feature_size=self.feature_size, global_shape=self.global_shape, device=self.device,
            groups=self.num_runs, seeds=self.seeds, joint=True,
        )

    @torch.no_grad()
    def sync_target(self) -> None:
        """Copy the online agent networks (and the mixer) into their targets."""
        super().sync_target()
        if self.mixer is not None:
            for t, o in zip(self.target_mixer.parameters(), self.mixer.parameters()):
                t.copy_(o)

    # ------------------------------------------------------------------ learning
    def _agent_q(self, net: nn.Module, view: torch.Tensor, features: torch.Tensor,
                 global_map: torch.Tensor | None) -> torch.Tensor:
        """Q values (S * N, B, A) of the memories' batch (S * N, B, ...): a shared network takes a run's
        N agents' rows together."""
        g = global_map if self.input_global_shape is not None else None
        if not self.centralised:
            return net(view, features, g)
        S, M, B = self.num_runs, view.shape[0], view.shape[1]
        shared = lambda x: None if x is None else x.reshape(S, M // S * B, *x.shape[2:])
        return net(shared(view), shared(features), shared(g)).reshape(M, B, -1)

    def _mix(self, mixer: QMixer | None, q_SNB: torch.Tensor, state: torch.Tensor | None) -> torch.Tensor:
        """Q_tot (S, B) of the agents' values (S, N, B) in the global states (S * N, B, Cg, H, W)."""
        if mixer is None:
            return q_SNB.sum(dim=1)
        S, N, B = q_SNB.shape
        s = state.reshape(S, N, B, -1)[:, 0]  # the memories of a run hold the same states
        return mixer(q_SNB.transpose(1, 2), s).float()

    def loss(self, batch: ReplayBatch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per-run TD losses (S,), Q_tot(s_t, a_t) (S, B) and team targets y (S, B) for a joint batch."""
        cfg, S, N = self.config, self.num_runs, self.num_agents
        B = batch.action.shape[1]
        per_run = lambda x: x.reshape(S, N, B)
        with forward_precision(cfg.precision, self.device):
            q = self._agent_q(self.online, batch.view, batch.features, batch.global_map)
            with torch.no_grad():
                q_next_t = self._agent_q(self.target, batch.next_view, batch.next_features, batch.next_global_map)
                q_next_o = (self._agent_q(self.online, batch.next_view, batch.next_features, batch.next_global_map)
                            if cfg.double else None)
            q_sa = q.float().gather(-1, batch.action.unsqueeze(-1)).squeeze(-1)
            q_tot = self._mix(self.mixer, per_run(q_sa), batch.global_map)
            with torch.no_grad():
                best = next_state_values(q_next_t.float(), None if q_next_o is None else q_next_o.float())
                next_tot = self._mix(self.target_mixer, per_run(best), batch.next_global_map)
        with torch.no_grad():
            y = team_td_targets(per_run(batch.reward), per_run(batch.terminated)[:, 0], next_tot, cfg.gamma)
        return td_errors_loss(q_tot, y, cfg.loss).mean(dim=1), q_tot, y

    def update(self, batch: ReplayBatch | None = None) -> dict[str, torch.Tensor]:
        """One gradient step of every run's agent networks and mixer on a joint batch (sampled if not given).

        Returns detached tensors: ``td_loss``, ``q_mean`` (mean Q_tot(s_t, a_t)) and ``target_mean``
        (mean y) as (n_nets,), each member carrying its run's figure; with ``grad_clip``, ``grad_norm``
        (S,) (each run's, before clipping). Every ``target_update`` updates the targets are synced.
        """
        if batch is None:
            batch = self.memory.sample(self.config.batch_size)
        per, q_tot, y = self.loss(batch)
        members = lambda x: x.detach().repeat_interleave(self.members_per_run)
        return {"td_loss": members(per), "q_mean": members(q_tot.mean(dim=1)), "target_mean": members(y.mean(dim=1)),
                **self.q_update_step(per, clip_groups=self.num_runs)}

    # ------------------------------------------------------------------ state
    def state_dict(self, run: int = 0, include_replay: bool = False) -> dict[str, torch.Tensor]:
        """The DQN family's state (``online.*``, ``target.*``, ``optim.*``, ``counters.*``, ``replay.*``) and,
        for QMIX, ``mixer.*``, ``target_mixer.*`` and the mixer's Adam moments ``optim.mixer.*``."""
        out = super().state_dict(run, include_replay)
        if self.mixer is not None:
            out.update(self.network_tensors("mixer", self.mixer, run))
            out.update(self.network_tensors("target_mixer", self.target_mixer, run))
            out.update(self.optimizer_tensors(self.mixer, run, prefix="optim.mixer"))
        return out

    def load_state_dict(self, learner_state: dict[str, torch.Tensor], run: int = 0) -> None:
        super().load_state_dict(learner_state, run)
        if self.mixer is not None:
            self.load_network_tensors("mixer", self.mixer, learner_state, run)
            self.load_network_tensors("target_mixer", self.target_mixer, learner_state, run)
            self.load_optimizer_tensors(self.mixer, learner_state, run, prefix="optim.mixer")

    def metadata(self, run: int = 0) -> dict[str, Any]:
        return {**super().metadata(run), "mixer": self.config.mixer}
