"""Sequence replay for recurrent learners: episodes stored per stream, fixed-length windows sampled.

Layout (G groups x m memories, S streams, T slots per stream), as
:class:`~pursuit_marl.learners.replay.ReplayMemory` (see :mod:`~pursuit_marl.learners.memory`):
a group is a run of a run group, a stream is one world (distributed: m = N agents, S = E
worlds) or one (world, agent) pair (centralised: m = 1, S = E * N), and consecutive slots of
a stream hold consecutive observations of its world. A slot holds an observation and, if one was
taken from it, that step's action, reward, terminated and truncated flags. When an
episode ends, its final observation (the env's ``info.final_obs``) goes into the next
slot, which starts no transition, and the new episode starts in the slot after it.
After :meth:`SequenceReplay.break_streams` (worlds reset outside the step loop) the
stream's current observation ends its episode the same way (a cut, bootstrapped
through like a truncation) and the next :meth:`add` starts a new episode.

Two flags per slot tell a learner what to do in a window:

``valid``  the slot starts a transition whose next observation is the next slot
           (the continuation, or the episode's final observation if it ended there);
``start``  the slot is the first observation of an episode: the recurrent state must
           be zeroed before it is processed.

So, scanning a window slot by slot, a recurrent network resets its state exactly at
episode starts, the final observation of an episode is processed with that episode's
state (it is the bootstrap target of the episode's last transition), and no
transition's next observation ever lies in another episode.

Slots are addressed by an absolute, ever-increasing position per stream (slot
``pos % T`` in the ring); a stream holds its newest ``min(T, written)`` positions. A
window is ``length`` consecutive positions that are all held; sampling draws, for each
memory independently with its own counter-based stream, B windows uniformly over all
such (stream, first position) pairs of its group, with replacement. Windows may start anywhere in
an episode (a learner warms its state up with a burn-in prefix) and may cross episode
boundaries.

Storage per slot and memory: ceil(C*h*w / 8) bytes of view bits, 4F bytes of features,
1 byte action (A <= 256), 4 bytes reward; per slot, stream and group: terminated, truncated,
valid, start (1 byte each), and the global state's bits if stored.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import torch

from ..checks import is_int
from ..errors import ConfigError
from .bits import unpack_bits
from .memory import StreamMemory
from .transition import Transition

__all__ = ["SequenceBatch", "SequenceReplay"]


class SequenceBatch(NamedTuple):
    """Sampled windows; every field has leading shape (M memories, B windows, L slots)."""

    view: torch.Tensor
    """(M, B, L, C, h, w) uint8 0/1: the observation in each slot."""
    features: torch.Tensor
    """(M, B, L, F) float32."""
    action: torch.Tensor
    """(M, B, L) int64: the action taken in the slot (0 where ``valid`` is False)."""
    reward: torch.Tensor
    """(M, B, L) float32: the reward of that step (0 where ``valid`` is False)."""
    terminated: torch.Tensor
    """(M, B, L) bool: that step ended the episode in a terminal state (no bootstrap)."""
    truncated: torch.Tensor
    """(M, B, L) bool: that step ended the episode by the time limit (bootstrap from the next slot)."""
    valid: torch.Tensor
    """(M, B, L) bool: the slot starts a transition whose next observation is the next slot
    (always False in the last slot of a window, whose next observation is outside it)."""
    start: torch.Tensor
    """(M, B, L) bool: the slot is the first observation of an episode (zero the state before it)."""
    global_map: torch.Tensor | None = None
    """(M, B, L, Cg, H, W) uint8, or None when no global state is stored."""
    stream: torch.Tensor | None = None
    """(M, B) int64: the stream of each window (diagnostics and tests)."""
    position: torch.Tensor | None = None
    """(M, B) int64: the absolute position of each window's first slot in its stream."""


class SequenceReplay(StreamMemory):
    """M memories in G groups, S streams of T slots, for windows of ``window`` slots (module docstring).

    Args:
        num_memories: M >= 1 (agents in distributed mode, 1 in centralised mode; times G).
        num_streams: S >= 1 streams per memory.
        capacity: slots per memory; each stream gets T = capacity // S slots, which must be
            >= window + 1.
        window: slots per sampled window L >= 2 (a recurrent learner uses burn_in + seq_len + 1:
            its transitions plus the last one's next observation).
        view_shape: (C, h, w) of the views (uint8 0/1). feature_size: F >= 0.
        global_shape: (Cg, H, W) to store a global state per slot, or None.
        device: where the storage lives. seed / groups / seeds: as :class:`~pursuit_marl.learners.replay.ReplayMemory`.
    """

    _STORAGE_PER_GROUP = ("terminated", "truncated", "valid", "start", "head")

    def __init__(self, num_memories: int, num_streams: int, capacity: int, *, window: int,
                 view_shape: Sequence[int], feature_size: int, global_shape: Sequence[int] | None = None,
                 device: torch.device | str = "cpu", seed: int = 0, groups: int = 1,
                 seeds: Sequence[int] | None = None) -> None:
        if not (is_int(window) and window >= 2):
            raise ConfigError(f"SequenceReplay.window={window!r} is invalid: it must be an integer >= 2.")
        self.window = window
        super().__init__(num_memories, num_streams, capacity, view_shape=view_shape, feature_size=feature_size,
                         global_shape=global_shape, device=device, seed=seed, groups=groups, seeds=seeds,
                         min_slots=window + 1)
        self.start = torch.zeros(self.num_groups * self.capacity, dtype=torch.bool, device=self.device)  # episode starts

    # ------------------------------------------------------------------ sizes
    @property
    def nbytes(self) -> int:
        """Bytes of all storage tensors."""
        ts = [self.view_bits, self.features, self.action, self.reward, self.terminated, self.truncated,
              self.valid, self.start]
        if self.global_bits is not None:
            ts.append(self.global_bits)
        return sum(t.numel() * t.element_size() for t in ts)

    def _newest(self) -> torch.Tensor:
        """(G, S) absolute position of each stream's newest written slot (-1: none yet)."""
        return self.head - int(self._need_current)

    def window_counts(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(G, S) number of windows that can be sampled from each stream, and (G, S) their first start position."""
        newest = self._newest()
        oldest = torch.clamp(newest - self.slots_per_stream + 1, min=0)
        counts = torch.clamp(newest - oldest + 2 - self.window, min=0)
        return counts, oldest

    @property
    def num_windows(self) -> int:
        """Windows that can be sampled now by every memory (the fewest of any group)."""
        return int(self.window_counts()[0].sum(1).min())

    # ------------------------------------------------------------------ writing
    def _write_obs(self, pos_GS: torch.Tensor, view: torch.Tensor, feat: torch.Tensor, g: torch.Tensor | None,
                   start: torch.Tensor) -> None:
        flags = self._write_obs_rows(self._base + pos_GS % self.slots_per_stream, view, feat, g)
        self.valid[flags] = False
        self.terminated[flags] = False
        self.truncated[flags] = False
        self.start[flags] = start.reshape(-1)

    @torch.no_grad()
    def add(self, step: Transition) -> None:
        """Record one step of every stream; ``step`` in the memory's layout exactly as :meth:`ReplayMemory.add`.

        view (M, S, C, h, w) / features (M, S, F) are read only when the streams have no current
        observation (first call, or after :meth:`break_streams`); actions, rewards (M, S);
        terminated, truncated (G, S); next_* after auto-reset; final_* the finished episode's last
        observation (required where an episode ended); global states (G, S, Cg, H, W).
        """
        step, done = self._checked_step(step)
        p = self.head  # (G, S)
        if self._need_current:
            self._write_obs(p, step.view, step.features, step.global_map, torch.ones_like(done))
            self._need_current = False
        slots_p = self._base + p % self.slots_per_stream
        flags = self._write_step(slots_p, step.actions, step.rewards, step.terminated, step.truncated)
        # p+1: the final observation (== next where no episode ended); p+2: the new episode's first
        # observation where one ended (elsewhere the next observation overwrites p+1, start False).
        q1, q2 = p + 1, p + 1 + done.to(torch.int64)
        self._write_obs(q1, step.final_view, step.final_features, step.final_global_map, torch.zeros_like(done))
        self._write_obs(q2, step.next_view, step.next_features, step.next_global_map, done)
        self.valid[flags] = True
        self.head = q2

    def break_streams(self) -> None:
        """The worlds were reset outside the step loop: the current observations end their episodes.

        They stay stored (the last transition bootstraps from them, as through a truncation),
        and the next :meth:`add` reads its ``view``/``features`` as the first observations of
        new episodes.
        """
        if self._need_current:
            return
        self.head = self.head + 1
        self._need_current = True

    def positions(self, group: int = 0) -> torch.Tensor:
        return self.head[group].clone()  # absolute positions already

    # ------------------------------------------------------------------ sampling
    def _sample_starts(self, batch_size: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(M, B) streams and (M, B) absolute first positions, uniform over its group's windows, per memory."""
        counts, oldest = self.window_counts()  # (G, S)
        total = counts.sum(1)  # (G,)
        if int(total.min()) == 0:
            raise RuntimeError(
                f"the sequence replay holds no window of {self.window} consecutive slots yet: "
                "add more steps before sampling (or use a shorter burn_in + seq_len)"
            )
        cum = self.per_memory(torch.cumsum(counts, 1))  # (M, S)
        counts_m, oldest_m = self.per_memory(counts), self.per_memory(oldest)
        u = self.sampler.below(self.sampler.keys(batch_size), self.per_memory(total)[:, None])  # (M, B)
        s = torch.searchsorted(cum, u, right=True)
        offset = u - (cum.gather(1, s) - counts_m.gather(1, s))
        return s, oldest_m.gather(1, s) + offset

    @torch.no_grad()
    def gather(self, stream: torch.Tensor, position: torch.Tensor) -> SequenceBatch:
        """The windows starting at absolute ``position`` (M, B) of ``stream`` (M, B); not checked for being held."""
        M, B = stream.shape
        L = self.window
        pos = position.unsqueeze(-1) + torch.arange(L, device=self.device)  # (M, B, L)
        slots = self._base[stream].unsqueeze(-1) + pos % self.slots_per_stream
        rows, frows = self.data_rows(slots), self.flag_rows(slots)
        valid = self.valid[frows]
        valid[..., -1] = False
        view = unpack_bits(self.view_bits[rows], self._view_len).reshape(M, B, L, *self.view_shape)
        g = None
        if self.global_bits is not None:
            g = unpack_bits(self.global_bits[frows], self._global_len).reshape(M, B, L, *self.global_shape)
        zero_a = torch.zeros((), dtype=torch.int64, device=self.device)
        return SequenceBatch(
            view=view, features=self.features[rows],
            action=torch.where(valid, self.action[rows].long(), zero_a),
            reward=torch.where(valid, self.reward[rows], torch.zeros((), device=self.device)),
            terminated=self.terminated[frows] & valid, truncated=self.truncated[frows] & valid,
            valid=valid, start=self.start[frows], global_map=g, stream=stream, position=position,
        )

    def sample(self, batch_size: int) -> SequenceBatch:
        """B windows per memory, each memory sampling independently (uniform, with replacement)."""
        if not is_int(batch_size) or batch_size < 1:
            raise ValueError(f"batch_size={batch_size!r} is invalid: it must be an integer >= 1")
        stream, position = self._sample_starts(batch_size)
        return self.gather(stream, position)
