"""Replay memory: each network member's own memory of single transitions, sampled uniformly.

Layout (see :mod:`~pursuit_marl.learners.memory`): G groups (runs) x m memories (agents, or
one shared), S streams per memory (a world, or a (world, agent) pair), T = capacity // S slots
per stream. Consecutive slots of a stream hold consecutive observations of one world, so a
transition's next observation is found at slot ``t + 1`` (mod T) and is never stored twice.

A slot holds an observation (view as bits, features, optional global state as bits)
and, if it starts a transition, that transition's action, reward, terminated and
truncated. A slot is *valid* (may be sampled as a transition start) iff its
transition was recorded and slot t + 1 still holds that transition's next
observation. When an episode ends (terminated or truncated), the episode's final
observation goes into slot t + 1, which is never valid (it has no action), and the
next episode starts at slot t + 2. Writing an observation into a slot invalidates
it, so overwritten data are never paired with new data; the newest slot of each
stream (its next observation not yet known) is never valid.

Storage per slot and memory: ceil(C*h*w / 8) bytes of view bits, 4F bytes of float32
features, 1 byte action (uint8, so A <= 256), 4 bytes float32 reward; per slot, stream and
group (shared by the group's memories, which step together): terminated, truncated and
valid flags (1 byte each) and ceil(Cg*H*W / 8) bytes of global-state bits if stored.
Features stay float32: their last-reward and position parts are not exact in fewer
bits. The paper's default (8 predators, 4x7x7 views, F = 28, 2**20 slots per agent)
needs :meth:`ReplayMemory.estimate_bytes` = 1.11 GiB.

Memory is allocated at construction with ``torch.empty`` (the operating system
commits pages only when first written), flags with zeros.

Sampling draws, for each memory independently and with its own counter-based stream,
B slots uniformly from its valid slots (with replacement); with ``joint=True`` the
memories of a group draw the same slots (all agents' transitions of one step together,
for value-decomposition learners).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import torch

from ..checks import is_int
from .bits import pack_bits, unpack_bits
from .memory import StreamMemory
from .transition import Transition

__all__ = ["ReplayBatch", "ReplayMemory", "pack_bits", "unpack_bits"]


class ReplayBatch(NamedTuple):
    """A sampled batch; every field has leading shape (M memories, B)."""

    view: torch.Tensor
    """(M, B, C, h, w) uint8 0/1: observation s_t."""
    features: torch.Tensor
    """(M, B, F) float32."""
    action: torch.Tensor
    """(M, B) int64: a_t."""
    reward: torch.Tensor
    """(M, B) float32: r_t (the reward of the step s_t -> s_{t+1})."""
    next_view: torch.Tensor
    """(M, B, C, h, w) uint8: s_{t+1} (the episode's final observation if it ended at this step)."""
    next_features: torch.Tensor
    """(M, B, F) float32."""
    terminated: torch.Tensor
    """(M, B) bool: the episode ended in a terminal state at this step (no bootstrap)."""
    truncated: torch.Tensor
    """(M, B) bool: the episode was cut by the time limit at this step (bootstrap from s_{t+1})."""
    global_map: torch.Tensor | None = None
    """(M, B, Cg, H, W) uint8 or None when the memory stores no global state."""
    next_global_map: torch.Tensor | None = None
    """(M, B, Cg, H, W) uint8 or None."""
    index: torch.Tensor | None = None
    """(M, B) int64 flat slot index s * T + t (for diagnostics and tests)."""


class ReplayMemory(StreamMemory):
    """M replay memories in G groups, S streams each (see the module docstring for the layout).

    Args:
        num_memories: M >= 1 (agents in distributed mode, 1 in centralised mode; times G).
        num_streams: S >= 1 parallel streams per memory (E worlds, or E * N in centralised mode).
        capacity: slots per memory, >= 3 * S; each stream gets T = capacity // S slots
            (default 2**20, the paper's memory size).
        view_shape: (C, h, w) of the stored views (uint8 0/1).
        feature_size: F >= 0.
        global_shape: (Cg, H, W) to store a global state per step (uint8 0/1), or None.
        device: where the storage lives.
        seed: root seed of one group (seeds ``seed + g`` for G groups unless ``seeds`` is given).
        groups: G >= 1 groups of M / G memories that step together (the runs of a run group).
        seeds: one root seed per group; memory j of group g samples with the stream (seeds[g], 1, j).
        joint: the memories of a group sample the same slots (with the stream of the group's memory 0).

    Writing: :meth:`add` once per environment step (all streams at once); after an
    external reset of the worlds call :meth:`break_streams`. Reading: :meth:`sample`.
    """

    _STORAGE_PER_GROUP = ("terminated", "truncated", "valid", "head", "written")

    def __init__(self, num_memories: int, num_streams: int, capacity: int = 2**20, *,
                 view_shape: Sequence[int], feature_size: int, global_shape: Sequence[int] | None = None,
                 device: torch.device | str = "cpu", seed: int = 0, groups: int = 1,
                 seeds: Sequence[int] | None = None, joint: bool = False) -> None:
        super().__init__(num_memories, num_streams, capacity, view_shape=view_shape, feature_size=feature_size,
                         global_shape=global_shape, device=device, seed=seed, groups=groups, seeds=seeds)
        G, S, dev = self.num_groups, self.num_streams, self.device
        self.joint = bool(joint)
        self.written = torch.zeros(G, S, dtype=torch.int64, device=dev)  # slots written so far (the sampling range)
        self._valid_count = torch.zeros(G, dtype=torch.int64, device=dev)  # == valid per group, kept up to date

    # ------------------------------------------------------------------ sizes
    @staticmethod
    def estimate_bytes(num_memories: int, capacity: int, view_shape: Sequence[int], feature_size: int,
                       num_streams: int = 1, global_shape: Sequence[int] | None = None, groups: int = 1) -> int:
        """Bytes the storage of such a memory takes, computed without allocating it."""
        slots = (capacity // num_streams) * num_streams
        per_memory = (math.prod(view_shape) + 7) // 8 + 4 * feature_size + 1 + 4
        shared = 3 + (0 if global_shape is None else (math.prod(global_shape) + 7) // 8)
        return slots * (num_memories * per_memory + groups * shared)

    @property
    def nbytes(self) -> int:
        """Bytes of all storage tensors (allocated; pages may not be committed yet)."""
        ts = [self.view_bits, self.features, self.action, self.reward, self.terminated, self.truncated, self.valid]
        if self.global_bits is not None:
            ts.append(self.global_bits)
        return sum(t.numel() * t.element_size() for t in ts)

    @property
    def bytes_per_transition(self) -> float:
        """Storage bytes per stored transition of one memory (shared flags amortised)."""
        return self.nbytes / (self.num_memories * self.capacity)

    @property
    def num_valid(self) -> int:
        """Transitions that can be sampled now by every memory (the fewest of any group)."""
        return int(self._valid_count.min())

    # ------------------------------------------------------------------ writing
    def _write_obs(self, slots_GS: torch.Tensor, view: torch.Tensor, feat: torch.Tensor, g: torch.Tensor | None) -> None:
        """Write observations of all streams at slots (G, S) and invalidate those slots."""
        flags = self._write_obs_rows(slots_GS, view, feat, g)
        self._valid_count -= self.valid[flags].reshape(self.num_groups, -1).sum(1)  # the slots are distinct
        self.valid[flags] = False

    @torch.no_grad()
    def add(self, step: Transition) -> None:
        """Record one step of every stream: ``step`` (a :class:`~pursuit_marl.learners.transition.Transition`) in
        the memory's layout, M memories, G groups, S streams:

            view (M, S, C, h, w), features (M, S, F): the observation the actions were taken in.
                Only read when the streams have no current observation yet (first call, or after
                :meth:`break_streams`); otherwise it is the ``next_*`` of the previous call, already stored.
            actions (M, S) integer in 0..255; rewards (M, S) float.
            terminated (G, S), truncated (G, S) bool (or (S,) with one group): how the step ended
                each stream's episode.
            next_view, next_features: the observation after the step (after auto-reset: the
                first observation of the new episode where the episode ended).
            final_view, final_features: the episode's last observation before auto-reset (the
                env's ``info.final_obs``; equal to next_* where no episode ended). May be None
                only if no episode ended at this step.
            global_map / next_global_map / final_global_map (G, S, Cg, H, W) (or (S, ...) with
                one group): the same for the global state, required exactly when the memory was
                built with ``global_shape``.
        """
        S, T = self.num_streams, self.slots_per_stream
        step, done = self._checked_step(step)
        p = self.head  # (G, S)
        if self._need_current:
            self._write_obs(self._base + p, step.view, step.features, step.global_map)
            self._need_current = False

        slots_p = self._base + p
        flags = self._write_step(slots_p, step.actions, step.rewards, step.terminated, step.truncated)
        # Slot p+1 gets the final observation (== next where no episode ended), then the next
        # observation goes to p+2 where an episode ended and overwrites p+1 where none did.
        q1 = (p + 1) % T
        q2 = (p + 1 + done.to(torch.int64)) % T
        self._write_obs(self._base + q1, step.final_view, step.final_features, step.final_global_map)
        self._write_obs(self._base + q2, step.next_view, step.next_features, step.next_global_map)
        self.valid[flags] = True  # these slots were invalidated when their observation was written
        self._valid_count += S
        self.head = q2
        self.written = self.written + 1 + done.to(torch.int64)

    def break_streams(self) -> None:
        """Declare that the worlds were reset outside the step loop.

        The stored current observations end their streams (like a final observation) and
        the next :meth:`add` reads its ``view``/``features`` as the new current observations.
        """
        if self._need_current:
            return
        T = self.slots_per_stream
        self.head = (self.head + 1) % T
        flags = (self._group_rows + self._base + self.head).reshape(-1)
        self._valid_count -= self.valid[flags].reshape(self.num_groups, -1).sum(1)
        self.valid[flags] = False
        self.written = self.written + 1
        self._need_current = True

    # ------------------------------------------------------------------ sampling
    def _sample_indices(self, batch_size: int) -> torch.Tensor:
        """(M, B) slot indices, each row uniform over its group's valid slots, drawn from its own stream.

        Candidate k of a memory's draw is a slot drawn uniformly from the rectangle of streams x
        slots written so far (a pure function of its stream key, the draw counter and k); the
        first B candidates that are valid are taken, in order (exactly uniform over the valid
        slots). How many candidates are hashed at once does not change which are taken.
        """
        S, T, B = self.num_streams, self.slots_per_stream, batch_size
        counts = self._valid_count
        if int(counts.min()) == 0:
            raise RuntimeError("the replay memory holds no complete transition yet: add steps before sampling")
        span_G = torch.clamp(self.written.amax(dim=1), max=T)  # (G,) slots written per stream
        area_G = S * span_G
        frac = float((counts.double() / area_G.double()).min())
        keys_of = self.sampler.next_draw()  # (rows,) base keys; rows = G (joint) or M
        rows = self.num_groups if self.joint else self.num_memories
        span = span_G if self.joint else self.per_memory(span_G)
        group_rows = self._group_rows.reshape(-1) if self.joint else self._group_rows[self._group_of].reshape(-1)
        if self.joint:
            keys_of = keys_of.reshape(self.num_groups, self.per_group)[:, 0]
        cand, accept, start = [], [], 0
        need = int(math.ceil(B / frac * 1.1)) + 16
        while True:
            r = self.sampler.below(self.sampler.slot_keys(keys_of, start, need), (S * span)[:, None])  # (rows, need)
            c = (r // span[:, None]) * T + r % span[:, None]  # stream r // span, slot r % span
            cand.append(c)
            accept.append(self.valid[group_rows[:, None] + c])
            start += need
            have = torch.cat(accept, 1).sum(1)
            if int(have.min()) >= B:
                break
        cand_t, acc_t = torch.cat(cand, 1), torch.cat(accept, 1)
        take = acc_t & (acc_t.cumsum(1) <= B)
        idx = cand_t[take].reshape(rows, B)
        return self.per_memory(idx) if self.joint else idx

    @torch.no_grad()
    def sample(self, batch_size: int) -> ReplayBatch:
        """B transitions per memory, each memory sampling independently (with replacement), or each
        group's memories the same transitions with ``joint``."""
        if not is_int(batch_size) or batch_size < 1:
            raise ValueError(f"batch_size={batch_size!r} is invalid: it must be an integer >= 1")
        T = self.slots_per_stream
        idx = self._sample_indices(batch_size)  # (M, B)
        nxt = idx - idx % T + (idx % T + 1) % T
        M, B = idx.shape
        rows, nrows = self.data_rows(idx).reshape(-1), self.data_rows(nxt).reshape(-1)
        frows, fnrows = self.flag_rows(idx), self.flag_rows(nxt)

        def take(t: torch.Tensor, flat: torch.Tensor) -> torch.Tensor:
            # index_select of whole rows is ~4x faster on CPU than advanced indexing
            return t.index_select(0, flat).reshape(M, B, *t.shape[1:])

        def views(flat: torch.Tensor) -> torch.Tensor:
            return unpack_bits(take(self.view_bits, flat), self._view_len).reshape(M, B, *self.view_shape)

        def glob(flat: torch.Tensor) -> torch.Tensor | None:
            if self.global_bits is None:
                return None
            if self.joint and self.per_group > 1:  # a group's memories sampled the same slots: unpack once
                first = flat.reshape(self.num_groups, self.per_group, B)[:, 0]
                bits = self.global_bits.index_select(0, first.reshape(-1))
                g = unpack_bits(bits, self._global_len).reshape(self.num_groups, 1, B, *self.global_shape)
                return g.expand(-1, self.per_group, -1, *self.global_shape).reshape(M, B, *self.global_shape)
            bits = self.global_bits.index_select(0, flat.reshape(-1))
            return unpack_bits(bits, self._global_len).reshape(M, B, *self.global_shape)

        return ReplayBatch(
            view=views(rows), features=take(self.features, rows), action=take(self.action, rows).long(),
            reward=take(self.reward, rows), next_view=views(nrows), next_features=take(self.features, nrows),
            terminated=self.terminated[frows], truncated=self.truncated[frows],
            global_map=glob(frows), next_global_map=glob(fnrows), index=idx,
        )

    def positions(self, group: int = 0) -> torch.Tensor:
        return self.written[group].clone()  # head == written % T: one advance per slot

    def _after_load(self) -> None:
        T = self.slots_per_stream
        self._valid_count = self.valid.reshape(self.num_groups, -1).sum(1)
