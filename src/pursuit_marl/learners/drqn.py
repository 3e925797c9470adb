"""DRQN: a recurrent Q network (torso -> GRU -> Q head) trained on windows of stored episodes.

Network (:class:`RecurrentQNetwork`, an ensemble of ``n_nets`` members like
:class:`~pursuit_marl.learners.networks.QNetwork`): the mlp/conv torso of the DQN
family, an :class:`EnsembleGRUCell` (``torch.nn.GRUCell`` per member) of ``rnn_hidden``
units on the torso's output, then a plain (default) or duelling Q head on the GRU's
state. ``mode`` as in the DQN family: ``"distributed"`` gives every agent its own
network, target network, Adam, clipping, sequence memory and sampling stream
(n_nets = N, one batched computation); ``"centralised"`` shares one network and one
memory by all agents (n_nets = 1, the agent index is in the features), data-fair as in
the DQN family: N x batch_size windows per update from N x replay_capacity slots.

Acting carries the GRU state of every (world, agent) from step to step
(``hidden``, (n_nets, rows, H)); it is zeroed for the worlds whose episode ended
(from the flags given to :meth:`DRQNLearner.observe`) and for all worlds on
:meth:`DRQNLearner.break_streams`, so every episode starts from the zero state.

Learning samples, per agent with its own stream, ``batch_size`` windows of
``burn_in + seq_len + 1`` consecutive stored slots
(:class:`~pursuit_marl.learners.sequence_replay.SequenceReplay`). Both networks start
each window from the zero state and zero it again before every episode start inside
the window, exactly as acting does. The online network runs the first ``burn_in``
slots under ``torch.no_grad`` (they only warm the state: no loss, no gradient); the
loss covers the transitions starting in the next ``seq_len`` slots, each bootstrapping
from the next slot (its next observation; the episode's final observation if it
ended there, processed with that episode's state), so no target crosses an episode
boundary:

    DRQN:   y_t = r_t + gamma * (1 - terminated_t) * max_a Q_target(o_{t+1}, a)
    double: y_t = r_t + gamma * (1 - terminated_t) * Q_target(o_{t+1}, argmax_a Q_online(o_{t+1}, a))

(terminated stops bootstrapping, truncated does not), loss per agent = mean over the
window transitions of L(Q_online(o_t, a_t) - y_t), L squared error or Huber (delta 1).
Slots that start no transition (an episode's final observation, a cut) are masked out.
The target network is copied from the online one every ``target_update`` updates.

Defaults are plain DRQN (Hausknecht & Stone 2015): ``dueling=False``, ``double=False``;
both are flags, as in the DQN family.

Shapes: E worlds, N agents, B windows, L slots, H hidden units, A actions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import torch
import torch.nn.functional as F
from torch import nn

from ..checks import is_int
from ..errors import ConfigError
from .base import ReplayQLearner
from .dqn import LOSSES, MODES, QLearningConfig, td_errors_loss, td_targets, validate_q_learning_fields
from .networks import DuelingHead, QHead, build_torso
from .precision import forward_precision
from .sequence_replay import SequenceBatch, SequenceReplay
from .transition import Transition

__all__ = [
    "EnsembleGRUCell", "copy_gru_member_to_torch", "copy_gru_member_from_torch", "RecurrentQNetwork",
    "DRQNConfig", "DRQNLearner", "MODES", "LOSSES",
]



# ---------------------------------------------------------------------- ensemble GRU cell
class EnsembleGRUCell(nn.Module):
    """N independent ``torch.nn.GRUCell`` s, evaluated as one batched computation.

    Member i computes, exactly as ``nn.GRUCell`` (gates in the order r, z, n):

        r = sigmoid(x W_ir + b_ir + h W_hr + b_hr)
        z = sigmoid(x W_iz + b_iz + h W_hz + b_hz)
        n = tanh(x W_in + b_in + r * (h W_hn + b_hn))
        h' = (1 - z) * n + z * h

    Parameters: ``weight_ih`` (N, I, 3H), ``weight_hh`` (N, H, 3H) (transposed with respect
    to ``nn.GRUCell``'s, for ``baddbmm``), ``bias_ih``, ``bias_hh`` (N, 3H). Initialised member
    by member as ``nn.GRUCell`` does (every parameter uniform(+-1/sqrt(H)), in the order
    weight_ih, weight_hh, bias_ih, bias_hh, each drawn in torch's layout).

    ``forward(x (N, M, I), h (N, M, H)) -> h' (N, M, H)``. For sequences, project all
    inputs at once with :meth:`input_projection` and step with :meth:`cell`.
    """

    def __init__(self, n: int, input_size: int, hidden_size: int, generator: torch.Generator | None = None,
                 device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> None:
        super().__init__()
        for name, v in (("n", n), ("input_size", input_size), ("hidden_size", hidden_size)):
            if not is_int(v) or v < 1:
                raise ValueError(f"{name}={v!r} is invalid: it must be an integer >= 1")
        self.n, self.input_size, self.hidden_size = n, input_size, hidden_size
        kw = {"device": device, "dtype": dtype}
        self.weight_ih = nn.Parameter(torch.empty(n, input_size, 3 * hidden_size, **kw))
        self.weight_hh = nn.Parameter(torch.empty(n, hidden_size, 3 * hidden_size, **kw))
        self.bias_ih = nn.Parameter(torch.empty(n, 3 * hidden_size, **kw))
        self.bias_hh = nn.Parameter(torch.empty(n, 3 * hidden_size, **kw))
        self.reset_parameters(generator)

    @torch.no_grad()
    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        bound = 1.0 / math.sqrt(self.hidden_size)
        H, dev, dt = self.hidden_size, self.weight_ih.device, self.weight_ih.dtype
        for i in range(self.n):
            for p, torch_shape in ((self.weight_ih, (3 * H, self.input_size)), (self.weight_hh, (3 * H, H))):
                w = torch.empty(torch_shape, device=dev, dtype=dt)
                nn.init.uniform_(w, -bound, bound, generator=generator)
                p[i].copy_(w.T)
            for p in (self.bias_ih, self.bias_hh):
                nn.init.uniform_(p[i], -bound, bound, generator=generator)

    def input_projection(self, x: torch.Tensor) -> torch.Tensor:
        """(N, ..., I) -> (N, ..., 3H): x W_i + b_i for all rows and steps at once."""
        n, i = self.n, self.input_size
        if x.dim() < 3 or x.shape[0] != n or x.shape[-1] != i:
            raise ValueError(f"EnsembleGRUCell expects input (N={n}, ..., {i}), got {tuple(x.shape)}")
        y = torch.baddbmm(self.bias_ih.unsqueeze(1), x.reshape(n, -1, i), self.weight_ih)
        return y.reshape(*x.shape[:-1], 3 * self.hidden_size)

    def cell(self, gi: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        """One step from the projected input ``gi`` (N, M, 3H) and the state ``h`` (N, M, H)."""
        gh = torch.baddbmm(self.bias_hh.unsqueeze(1), h, self.weight_hh)
        i_r, i_z, i_n = gi.chunk(3, dim=-1)
        h_r, h_z, h_n = gh.chunk(3, dim=-1)
        r = torch.sigmoid(i_r + h_r)
        z = torch.sigmoid(i_z + h_z)
        cand = torch.tanh(i_n + r * h_n)
        return cand + z * (h - cand)

    def forward(self, x: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        if h.shape != (*x.shape[:-1], self.hidden_size) or x.dim() != 3:
            raise ValueError(f"expected x (N, M, {self.input_size}) and h (N, M, {self.hidden_size}), "
                             f"got {tuple(x.shape)} and {tuple(h.shape)}")
        return self.cell(self.input_projection(x), h)

    def extra_repr(self) -> str:
        return f"n={self.n}, input_size={self.input_size}, hidden_size={self.hidden_size}"


def _check_gru_pair(cell: EnsembleGRUCell, i: int, gru: nn.GRUCell) -> None:
    if not isinstance(gru, nn.GRUCell):
        raise TypeError(f"EnsembleGRUCell pairs with nn.GRUCell, got {type(gru).__name__}")
    if not 0 <= i < cell.n:
        raise IndexError(f"member {i} out of range 0..{cell.n - 1}")
    if (gru.input_size, gru.hidden_size) != (cell.input_size, cell.hidden_size) or gru.bias_ih is None:
        raise ValueError("nn.GRUCell must have the same input and hidden sizes and biases")


@torch.no_grad()
def copy_gru_member_to_torch(cell: EnsembleGRUCell, i: int, gru: nn.GRUCell) -> None:
    """Copy member ``i`` of an :class:`EnsembleGRUCell` into an ``nn.GRUCell`` (in place)."""
    _check_gru_pair(cell, i, gru)
    gru.weight_ih.copy_(cell.weight_ih[i].T)
    gru.weight_hh.copy_(cell.weight_hh[i].T)
    gru.bias_ih.copy_(cell.bias_ih[i])
    gru.bias_hh.copy_(cell.bias_hh[i])


@torch.no_grad()
def copy_gru_member_from_torch(cell: EnsembleGRUCell, i: int, gru: nn.GRUCell) -> None:
    """Overwrite member ``i`` of an :class:`EnsembleGRUCell` with an ``nn.GRUCell``'s weights."""
    _check_gru_pair(cell, i, gru)
    cell.weight_ih[i].copy_(gru.weight_ih.T)
    cell.weight_hh[i].copy_(gru.weight_hh.T)
    cell.bias_ih[i].copy_(gru.bias_ih)
    cell.bias_hh[i].copy_(gru.bias_hh)


# ---------------------------------------------------------------------- recurrent Q network
class RecurrentQNetwork(nn.Module):
    """N independent recurrent Q networks: ``torso`` -> ``gru`` -> ``head``.

    Args: as :class:`~pursuit_marl.learners.networks.QNetwork`, plus ``rnn_hidden`` (H, the
    GRU's width); the head reads the GRU state (width H). ``dueling`` defaults to False here.

    :meth:`step` advances one step for M rows; :meth:`forward_seq` runs windows (N, B, L, ...)
    with state resets at the given episode starts.
    """

    def __init__(self, n: int, view_shape: Sequence[int], feature_size: int, num_actions: int, *,
                 torso: str = "mlp", hidden: Sequence[int] = (256, 256), conv_channels: Sequence[int] = (32, 32),
                 conv_dense: int = 256, feature_dense: int = 256, rnn_hidden: int = 128, dueling: bool = False,
                 dueling_agg: str = "mean", global_shape: Sequence[int] | None = None, global_dense: int = 256,
                 generator: torch.Generator | None = None, device: torch.device | str | None = None) -> None:
        super().__init__()
        self.n, self.num_actions, self.rnn_hidden = n, num_actions, rnn_hidden
        self.torso = build_torso(torso, n, view_shape, feature_size, hidden=hidden, conv_channels=conv_channels,
                                 conv_dense=conv_dense, feature_dense=feature_dense, global_shape=global_shape,
                                 global_dense=global_dense, generator=generator, device=device)
        self.gru = EnsembleGRUCell(n, self.torso.output_size, rnn_hidden, generator=generator, device=device)
        if dueling:
            self.head: nn.Module = DuelingHead(n, rnn_hidden, num_actions, dueling_agg, generator, device)
        else:
            self.head = QHead(n, rnn_hidden, num_actions, generator, device)

    def initial_state(self, rows: int) -> torch.Tensor:
        """The zero state (N, rows, H)."""
        p = self.gru.weight_hh
        return torch.zeros(self.n, rows, self.rnn_hidden, device=p.device, dtype=p.dtype)

    def step(self, view: torch.Tensor, features: torch.Tensor, h: torch.Tensor,
             global_map: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """One step: view (N, M, C, h, w), features (N, M, F), state h (N, M, H) -> (q (N, M, A), h')."""
        h = self.gru(self.torso(view, features, global_map), h)
        return self.head(h), h

    def forward_seq(self, view: torch.Tensor, features: torch.Tensor, h0: torch.Tensor | None = None,
                    start: torch.Tensor | None = None,
                    global_map: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Windows view (N, B, L, C, h, w), features (N, B, L, F) from state h0 (N, B, H) (None: zeros).

        ``start`` (N, B, L) bool: the state is zeroed before every slot where it is True.
        Returns q (N, B, L, A) and the state after the last slot (N, B, H).
        """
        n, b, length = features.shape[:3]
        gi = self.gru.input_projection(self.torso(view, features, global_map))  # (N, B, L, 3H)
        h = self.initial_state(b) if h0 is None else h0
        keep = None if start is None else (~start.bool()).to(gi.dtype).unsqueeze(-1)  # (N, B, L, 1)
        states = []
        for t in range(length):
            if keep is not None:
                h = h * keep[:, :, t]
            h = self.gru.cell(gi[:, :, t], h)
            states.append(h)
        return self.head(torch.stack(states, dim=2)), h

    def forward(self, view: torch.Tensor, features: torch.Tensor, h0: torch.Tensor | None = None,
                start: torch.Tensor | None = None, global_map: torch.Tensor | None = None) -> torch.Tensor:
        """Q values (N, B, L, A) of :meth:`forward_seq`."""
        return self.forward_seq(view, features, h0, start, global_map)[0]


# ---------------------------------------------------------------------- config
@dataclass(frozen=True)
class DRQNConfig(QLearningConfig):
    """Hyper-parameters of DRQN: the fields of :class:`~pursuit_marl.learners.dqn.QLearningConfig` (network,
    optimizer, the Q settings: ``batch_size`` counts windows, ``replay_capacity`` slots of the sequence memory)
    with plain DRQN's defaults, and these; frozen and validated at construction (``to_dict``/``from_dict``)."""

    dueling: bool = False
    """Duelling head on the GRU state (True) or a plain linear Q head (False, plain DRQN)."""
    batch_size: int = 32
    """Windows per agent per update (centralised: N x batch_size per update), 1..2**20."""
    rnn_hidden: int = 128
    """GRU state size H, 1..65536."""
    seq_len: int = 16
    """Trained slots per window (transitions starting there get a loss), >= 1."""
    burn_in: int = 8
    """Slots before them that only warm the GRU state (no loss, no gradient), >= 0."""

    def _validate(self) -> None:
        need = validate_q_learning_fields(
            self, "DRQNConfig", dense=("conv_dense", "feature_dense", "global_dense", "rnn_hidden"))
        need(is_int(self.seq_len) and self.seq_len >= 1, "seq_len", "allowed is an integer >= 1")
        need(is_int(self.burn_in) and self.burn_in >= 0, "burn_in", "allowed is an integer >= 0")
        need(is_int(self.replay_capacity) and self.replay_capacity >= self.min_stream_slots, "replay_capacity",
             f"allowed is an integer >= burn_in + seq_len + 2 = {self.window + 1} (per stream)")

    @property
    def window(self) -> int:
        """Slots per sampled window: burn_in + seq_len transitions' starts plus the last next observation."""
        return self.burn_in + self.seq_len + 1

    @property
    def min_stream_slots(self) -> int:
        """The fewest slots one stream of the sequence memory needs: a window and one more."""
        return self.window + 1

    @property
    def algorithm(self) -> str:
        return "drqn"



# ---------------------------------------------------------------------- learner
class DRQNLearner(ReplayQLearner):
    """Recurrent epsilon-greedy acting, sequence replay and updates for N agents (module docstring).

    Args: as :class:`~pursuit_marl.learners.base.EnsembleLearner` (``config`` a :class:`DRQNConfig`).

    Attributes: ``online``, ``target`` (:class:`RecurrentQNetwork`, n_nets members),
    ``optimizer`` (one Adam over the ensemble = n_nets independent Adams), ``memory``
    (:class:`SequenceReplay`), ``hidden`` (n_nets, rows, H) acting state (rows = E
    distributed, E * N centralised, world-major), ``num_updates``.
    """

    config_cls = DRQNConfig
    max_actions = 256

    def __init__(self, config: DRQNConfig, **kwargs: Any) -> None:
        super().__init__(config, **kwargs)
        streams = self.rows
        scale = self.num_agents if self.centralised else 1  # data-fair: per-agent batch and capacity
        self.batch_per_member = config.batch_size * scale
        capacity = config.replay_capacity * scale
        if capacity // streams < config.min_stream_slots:
            raise ConfigError(
                f"DRQNConfig.replay_capacity={config.replay_capacity} is invalid for {streams} streams and windows of "
                f"{config.window} slots: allowed is >= {streams * config.min_stream_slots // scale}."
            )
        self.online = self.build_ensemble(lambda n, g: RecurrentQNetwork(
            n, self.view_shape, self.feature_size, self.num_actions, torso=config.torso, hidden=config.hidden,
            conv_channels=config.conv_channels, conv_dense=config.conv_dense, feature_dense=config.feature_dense,
            rnn_hidden=config.rnn_hidden, dueling=config.dueling, dueling_agg=config.dueling_agg,
            global_shape=self.global_shape, global_dense=config.global_dense, generator=g))
        self._init_target_and_optimizer()
        self.memory = SequenceReplay(
            self.n_nets, streams, capacity, window=config.window, view_shape=self.view_shape,
            feature_size=self.feature_size, global_shape=self.global_shape, device=self.device,
            groups=self.num_runs, seeds=self.seeds,
        )
        self.hidden = self.online.initial_state(self.rows)

    # ------------------------------------------------------------------ acting
    @torch.no_grad()
    def step_q(self, view: torch.Tensor, features: torch.Tensor, global_map: torch.Tensor | None = None) -> torch.Tensor:
        """Online Q values (E, N, A) for this step's observations; advances the acting state ``hidden``."""
        e = self._check_worlds(view, features)
        q, self.hidden = self.online.step(self.layout.to_nets(view), self.layout.to_nets(features), self.hidden,
                                          self.layout.global_to_nets(global_map, e))
        return self.layout.from_nets(q, self.num_envs)

    @torch.no_grad()
    def act(self, view: torch.Tensor, features: torch.Tensor, epsilon: float | torch.Tensor,
            global_map: torch.Tensor | None = None) -> torch.Tensor:
        """Epsilon-greedy actions (E, N) int64; advances the GRU state of every world and agent.

        Each call is one draw of every run's acting stream (E*N uniforms and E*N random actions)
        whatever epsilon is; the network always runs (even at epsilon 1), so that the state
        follows the observations. Greedy ties go to the lowest action.
        """
        e = self._check_worlds(view, features)
        greedy = self.step_q(view, features, global_map).argmax(dim=-1)
        return self.epsilon_greedy(lambda: greedy, e, epsilon)

    def reset_hidden(self, done: torch.Tensor | None = None) -> None:
        """Zero the acting state of the worlds where ``done`` (E,) is True (None: of every world)."""
        if done is None:
            self.hidden = torch.zeros_like(self.hidden)
            return
        rows = self.layout.run_rows(done.bool())  # (S, rows): member (s, i) uses run s's rows
        keep = (~self.per_memory_rows(rows)).to(self.hidden.dtype).unsqueeze(-1)
        self.hidden = self.hidden * keep

    def per_memory_rows(self, x_S: torch.Tensor) -> torch.Tensor:
        """A per-run (S, rows) tensor repeated for each member of the run: (n_nets, rows)."""
        return x_S.repeat_interleave(self.members_per_run, dim=0) if self.members_per_run > 1 else x_S

    # ------------------------------------------------------------------ replay
    def observe(self, step: Transition) -> None:
        """Store one env step (as :meth:`ReplayQLearner.observe`); zero the state of worlds whose episode ended."""
        super().observe(step)
        self.reset_hidden(step.terminated.bool() | step.truncated.bool())

    def break_streams(self) -> None:
        """The worlds were reset outside the step loop: end the stored episodes and zero every acting state."""
        self.memory.break_streams()
        self.reset_hidden()

    # ------------------------------------------------------------------ learning
    def loss(self, batch: SequenceBatch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per-network losses (n_nets,), Q(o_t, a_t), targets y and the mask, each (n_nets, B, seq_len).

        ``batch`` holds windows of ``burn_in + seq_len + 1`` slots (fields (n_nets, B, L, ...)).
        """
        cfg = self.config
        b = cfg.burn_in
        if batch.features.shape[2] != cfg.window:
            raise ValueError(f"windows must have burn_in + seq_len + 1 = {cfg.window} slots, got {batch.features.shape[2]}")

        def part(x: torch.Tensor | None, s: slice) -> torch.Tensor | None:
            return None if x is None else x[:, :, s]

        warm, rest = slice(0, b), slice(b, None)
        with forward_precision(cfg.precision, self.device):
            with torch.no_grad():
                q_target, _ = self.target.forward_seq(batch.view, batch.features, start=batch.start,
                                                      global_map=batch.global_map)
                h = None
                if b > 0:
                    _, h = self.online.forward_seq(batch.view[:, :, warm], batch.features[:, :, warm],
                                                   start=batch.start[:, :, warm],
                                                   global_map=part(batch.global_map, warm))
            q_online, _ = self.online.forward_seq(batch.view[:, :, rest], batch.features[:, :, rest], h0=h,
                                                  start=batch.start[:, :, rest],
                                                  global_map=part(batch.global_map, rest))
        q_target, q_online = q_target.float(), q_online.float()
        train = slice(b, b + cfg.seq_len)
        q_sa = q_online[:, :, :-1].gather(-1, batch.action[:, :, train].unsqueeze(-1)).squeeze(-1)
        with torch.no_grad():
            y = td_targets(batch.reward[:, :, train], batch.terminated[:, :, train], q_target[:, :, b + 1:], cfg.gamma,
                           q_online[:, :, 1:].detach() if cfg.double else None)
        mask = batch.valid[:, :, train]
        per = td_errors_loss(q_sa, y, cfg.loss)
        per = torch.where(mask, per, torch.zeros((), dtype=per.dtype, device=per.device))
        count = mask.sum(dim=(1, 2)).clamp(min=1).to(per.dtype)
        return per.sum(dim=(1, 2)) / count, q_sa, y, mask

    def update(self, batch: SequenceBatch | None = None) -> dict[str, torch.Tensor]:
        """One gradient step of every network on its own windows (sampled if not given).

        Returns detached (n_nets,) tensors: ``td_loss``, ``q_mean``, ``target_mean`` (over the
        masked transitions) and, with ``grad_clip``, ``grad_norm`` (before clipping).
        """
        if batch is None:
            batch = self.memory.sample(self.batch_per_member)
        per, q_sa, y, mask = self.loss(batch)
        m = mask.to(y.dtype)
        count = m.sum(dim=(1, 2)).clamp(min=1)
        return {"td_loss": per.detach(), "q_mean": (q_sa.detach() * m).sum(dim=(1, 2)) / count,
                "target_mean": (y * m).sum(dim=(1, 2)) / count, **self.q_update_step(per)}

    def load_state_dict(self, learner_state: dict[str, torch.Tensor], run: int = 0) -> None:
        """Restore what :meth:`state_dict` returned (same config and shapes); the acting state is not
        saved (it is zero at every episode start) and is zeroed."""
        super().load_state_dict(learner_state, run)
        self.reset_hidden()
