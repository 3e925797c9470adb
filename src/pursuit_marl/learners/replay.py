"""Replay memory: M independent memories, each S parallel ring buffers of T slots.

Layout (M memories, S streams, T slots), T = capacity // S. A stream is one world
(distributed mode: M = N agents, S = E worlds) or one (world, agent) pair
(centralised mode: M = 1, S = E * N). Consecutive slots of a stream hold consecutive
observations of one world, so a transition's next observation is found at slot
``t + 1`` (mod T) and is never stored twice. The tensors store the (S, T) slots
flattened, stream-major: slot t of stream s is row ``s * T + t``.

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
features, 1 byte action (uint8, so A <= 256), 4 bytes float32 reward; per slot and
stream (shared by the M memories, which step together): terminated, truncated and
valid flags (1 byte each) and ceil(Cg*H*W / 8) bytes of global-state bits if stored.
Features stay float32: their last-reward and position parts are not exact in fewer
bits. The paper's default (8 predators, 4x7x7 views, F = 28, 2**20 slots per agent)
needs :meth:`ReplayMemory.estimate_bytes` = 1.11 GiB.

Memory is allocated at construction with ``torch.empty`` (the operating system
commits pages only when first written), flags with zeros.

Sampling draws, for each memory independently and with its own ``torch.Generator``,
B slots uniformly from its valid slots (with replacement).
"""

from __future__ import annotations

import math
import sys
from typing import NamedTuple, Sequence

import torch

from ..errors import ConfigError
from ._seeding import make_generator

__all__ = ["ReplayBatch", "ReplayMemory", "pack_bits", "unpack_bits"]

_BIT_WEIGHTS = (128, 64, 32, 16, 8, 4, 2, 1)  # most significant bit first, as numpy.packbits
# Multiplying a little-endian int64 whose 8 bytes are 0/1 by this constant puts byte j's bit at
# bit 63 - j, and no two partial products share a bit (so nothing carries): the top byte is the
# 8 bits packed MSB first. Overflow past bit 63 wraps and is discarded.
_GATHER_MAGIC = 0x8040201008040201 - 2**64  # as a signed int64


def pack_bits(x: torch.Tensor) -> torch.Tensor:
    """Pack the last dimension (L values, nonzero = 1) into ceil(L/8) uint8 bytes, MSB first.

    Equal to ``numpy.packbits(x != 0, axis=-1)``.
    """
    length = x.shape[-1]
    nbytes = (length + 7) // 8
    if length == nbytes * 8:
        b = (x != 0).view(torch.uint8)
    else:
        b = torch.zeros(*x.shape[:-1], nbytes * 8, dtype=torch.uint8, device=x.device)
        b[..., :length] = x != 0
    if sys.byteorder == "little" and b.is_contiguous():
        # 10x faster on CPU than multiply-and-sum over the 8 bits.
        return ((b.view(torch.int64) * _GATHER_MAGIC) >> 56).to(torch.uint8)
    w = torch.tensor(_BIT_WEIGHTS, dtype=torch.uint8, device=x.device)  # pragma: no cover - big-endian hosts
    return (b.reshape(*x.shape[:-1], nbytes, 8) * w).sum(dim=-1, dtype=torch.uint8)


_UNPACK_TABLES: dict[torch.device, torch.Tensor] = {}


def _unpack_table(device: torch.device) -> torch.Tensor:
    """(256,) int64 whose 8 little-endian bytes are the bits of the index, MSB first."""
    if device not in _UNPACK_TABLES:
        v = torch.arange(256, dtype=torch.int64)
        table = torch.zeros(256, dtype=torch.int64)
        for j in range(8):
            table |= ((v >> (7 - j)) & 1) << (8 * j)
        _UNPACK_TABLES[device] = table.to(device)
    return _UNPACK_TABLES[device]


def unpack_bits(bits: torch.Tensor, length: int) -> torch.Tensor:
    """Inverse of :func:`pack_bits`: (..., nbytes) uint8 -> (..., length) uint8 0/1."""
    if sys.byteorder == "little":
        # One table lookup per byte, its 8 result bytes reinterpreted: 7x faster than shifts on CPU.
        flat = bits.reshape(-1).to(torch.int32)
        out = _unpack_table(bits.device).index_select(0, flat).view(torch.uint8)
    else:  # pragma: no cover - big-endian hosts
        shifts = torch.arange(7, -1, -1, dtype=torch.uint8, device=bits.device)
        out = (bits.unsqueeze(-1) >> shifts) & 1
    return out.reshape(*bits.shape[:-1], bits.shape[-1] * 8)[..., :length]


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
    global_state: torch.Tensor | None = None
    """(M, B, Cg, H, W) uint8 or None when the memory stores no global state."""
    next_global_state: torch.Tensor | None = None
    """(M, B, Cg, H, W) uint8 or None."""
    index: torch.Tensor | None = None
    """(M, B) int64 flat slot index s * T + t (for diagnostics and tests)."""


class StreamMemory:
    """What the per-stream memories (ReplayMemory, SequenceReplay) share: the argument checks of
    ``add`` and the state round trip of the storage tensors named in ``_STORAGE``.

    Needs ``num_memories``, ``num_streams``, ``view_shape``, ``feature_size``, ``global_shape``,
    ``global_bits``, ``generators``, ``_need_current`` and ``device``.
    """

    def _allocate(self, num_memories: int, num_streams: int, capacity: int, view_shape: Sequence[int],
                  feature_size: int, global_shape: Sequence[int] | None, device, seed: int) -> None:
        """Sizes and the storage both memories have: bit-packed views (and global states),
        features, actions, rewards, flags, each stream's slot 0 (``_base``) and head, one
        sampling generator per memory. Slot s of stream k is flat index k * T + s."""
        self.num_memories, self.num_streams = num_memories, num_streams
        self.slots_per_stream = capacity // num_streams
        self.capacity = self.slots_per_stream * num_streams  # slots actually used per memory
        self.view_shape = tuple(int(v) for v in view_shape)
        self.feature_size = int(feature_size)
        self.global_shape = None if global_shape is None else tuple(int(v) for v in global_shape)
        self.device = torch.device(device)
        self._view_len = math.prod(self.view_shape)
        self._global_len = 0 if self.global_shape is None else math.prod(self.global_shape)

        M, S, T, dev = num_memories, num_streams, self.slots_per_stream, self.device
        self.view_bits = torch.empty(M, S * T, (self._view_len + 7) // 8, dtype=torch.uint8, device=dev)
        self.features = torch.empty(M, S * T, self.feature_size, dtype=torch.float32, device=dev)
        self.action = torch.zeros(M, S * T, dtype=torch.uint8, device=dev)
        self.reward = torch.zeros(M, S * T, dtype=torch.float32, device=dev)
        self.terminated = torch.zeros(S * T, dtype=torch.bool, device=dev)
        self.truncated = torch.zeros(S * T, dtype=torch.bool, device=dev)
        self.valid = torch.zeros(S * T, dtype=torch.bool, device=dev)
        self.global_bits = (None if self.global_shape is None
                            else torch.empty(S * T, (self._global_len + 7) // 8, dtype=torch.uint8, device=dev))
        self._base = torch.arange(S, device=dev) * T  # flat index of each stream's slot 0
        self.head = torch.zeros(S, dtype=torch.int64, device=dev)  # slot (or position) of each stream's current obs
        self._need_current = True  # the current observation of every stream still has to be written
        self.generators = [make_generator(seed, m, device=dev) for m in range(M)]

    def _check_obs(self, name: str, view: torch.Tensor, feat: torch.Tensor) -> None:
        M, S = self.num_memories, self.num_streams
        if tuple(view.shape) != (M, S, *self.view_shape):
            raise ValueError(f"{name} view must be (M={M}, S={S}, {self.view_shape}), got {tuple(view.shape)}")
        if tuple(feat.shape) != (M, S, self.feature_size):
            raise ValueError(f"{name} features must be (M={M}, S={S}, {self.feature_size}), got {tuple(feat.shape)}")

    def _check_global(self, name: str, g: torch.Tensor | None) -> None:
        if self.global_shape is None:
            if g is not None:
                raise ValueError(f"{name}: this memory stores no global state (build it with global_shape)")
        elif g is None or tuple(g.shape) != (self.num_streams, *self.global_shape):
            got = None if g is None else tuple(g.shape)
            raise ValueError(f"{name} must be (S={self.num_streams}, {self.global_shape}), got {got}")

    def _checked_step(self, action, reward, terminated, truncated, next_view, next_features,
                      final_view, final_features, next_global_state, final_global_state):
        """Check one step's arguments (see ``ReplayMemory.add``); returns terminated and truncated
        as bool on the memory's device, done, and the final observation (next_* where none is given)."""
        M, S = self.num_memories, self.num_streams
        self._check_obs("next", next_view, next_features)
        if tuple(action.shape) != (M, S) or tuple(reward.shape) != (M, S):
            raise ValueError(f"action and reward must be (M={M}, S={S}), got {tuple(action.shape)}, {tuple(reward.shape)}")
        if tuple(terminated.shape) != (S,) or tuple(truncated.shape) != (S,):
            raise ValueError(f"terminated and truncated must be (S={S},), got {tuple(terminated.shape)}, {tuple(truncated.shape)}")
        self._check_global("next_global_state", next_global_state)
        terminated = terminated.to(device=self.device, dtype=torch.bool)
        truncated = truncated.to(device=self.device, dtype=torch.bool)
        done = terminated | truncated
        if final_view is None or final_features is None:
            if final_view is not None or final_features is not None:
                raise ValueError("give both final_view and final_features, or neither")
            if bool(done.any()):
                raise ValueError("an episode ended at this step: pass final_view and final_features (the env's info.final_obs)")
            final_view, final_features, final_global_state = next_view, next_features, next_global_state
        else:
            self._check_obs("final", final_view, final_features)
            if self.global_shape is not None and final_global_state is None:
                if bool(done.any()):
                    raise ValueError("an episode ended at this step: pass final_global_state")
                final_global_state = next_global_state
            self._check_global("final_global_state", final_global_state)
        return terminated, truncated, done, final_view, final_features, final_global_state

    # ------------------------------------------------------------------ state (subclasses name _STORAGE)
    _STORAGE: tuple[str, ...] = ()

    def state_dict(self) -> dict[str, torch.Tensor]:
        """All storage, pointers and generator states as plain tensors (safetensors-ready)."""
        out = {name: getattr(self, name) for name in self._STORAGE}
        out["need_current"] = torch.tensor(self._need_current)
        if self.global_bits is not None:
            out["global_bits"] = self.global_bits
        for m, g in enumerate(self.generators):
            out[f"generator.{m}"] = g.get_state()
        return out

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore what :meth:`state_dict` returned (shapes must match this memory)."""
        names = list(self._STORAGE) + (["global_bits"] if self.global_bits is not None else [])
        for name in names:
            dst = getattr(self, name)
            if tuple(state[name].shape) != tuple(dst.shape):
                raise ValueError(f"replay state {name} has shape {tuple(state[name].shape)}, expected {tuple(dst.shape)}")
            dst.copy_(state[name])
        self._need_current = bool(state["need_current"])
        for m, g in enumerate(self.generators):
            g.set_state(state[f"generator.{m}"])
        self._after_load()

    def _after_load(self) -> None:
        """Derived counters to recompute after loading (none by default)."""


class ReplayMemory(StreamMemory):
    """M replay memories of S streams each (see the module docstring for the layout).

    Args:
        num_memories: M >= 1 (agents in distributed mode, 1 in centralised mode).
        num_streams: S >= 1 parallel streams per memory (E worlds, or E * N in centralised mode).
        capacity: slots per memory, >= 3 * S; each stream gets T = capacity // S slots
            (default 2**20, the paper's memory size).
        view_shape: (C, h, w) of the stored views (uint8 0/1).
        feature_size: F >= 0.
        global_shape: (Cg, H, W) to store a global state per step (uint8 0/1), or None.
        device: where the storage lives.
        seed: root seed; memory m samples with its own generator derived from (seed, m).

    Writing: :meth:`add` once per environment step (all streams at once); after an
    external reset of the worlds call :meth:`break_streams`. Reading: :meth:`sample`.
    """

    def __init__(self, num_memories: int, num_streams: int, capacity: int = 2**20, *,
                 view_shape: Sequence[int], feature_size: int, global_shape: Sequence[int] | None = None,
                 device: torch.device | str = "cpu", seed: int = 0) -> None:
        def need(ok: bool, name: str, value: object, allowed: str) -> None:
            if not ok:
                raise ConfigError(f"ReplayMemory.{name}={value!r} is invalid: {allowed}.")

        for name, v in (("num_memories", num_memories), ("num_streams", num_streams), ("capacity", capacity)):
            need(isinstance(v, int) and not isinstance(v, bool) and v >= 1, name, v, "it must be an integer >= 1")
        need(capacity >= 3 * num_streams, "capacity", capacity,
             f"each of the {num_streams} streams needs at least 3 slots, so allowed is >= {3 * num_streams}")
        need(len(view_shape) == 3 and all(int(v) >= 1 for v in view_shape), "view_shape", tuple(view_shape),
             "it must be (C, h, w) with positive sizes")
        need(feature_size >= 0, "feature_size", feature_size, "allowed is >= 0")
        if global_shape is not None:
            need(len(global_shape) == 3 and all(int(v) >= 1 for v in global_shape), "global_shape",
                 tuple(global_shape), "it must be (Cg, H, W) with positive sizes, or None")

        self._allocate(num_memories, num_streams, capacity, view_shape, feature_size, global_shape, device, seed)
        S, dev = num_streams, self.device
        self.written = torch.zeros(S, dtype=torch.int64, device=dev)  # slots written so far (for the sampling range)
        self._valid_count = torch.zeros((), dtype=torch.int64, device=dev)  # == valid.sum(), kept up to date

    # ------------------------------------------------------------------ sizes
    @staticmethod
    def estimate_bytes(num_memories: int, capacity: int, view_shape: Sequence[int], feature_size: int,
                       num_streams: int = 1, global_shape: Sequence[int] | None = None) -> int:
        """Bytes the storage of such a memory takes, computed without allocating it."""
        slots = (capacity // num_streams) * num_streams
        per_memory = (math.prod(view_shape) + 7) // 8 + 4 * feature_size + 1 + 4
        shared = 3 + (0 if global_shape is None else (math.prod(global_shape) + 7) // 8)
        return slots * (num_memories * per_memory + shared)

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
        """Transitions that can be sampled now (the same for every memory)."""
        return int(self._valid_count)

    # ------------------------------------------------------------------ writing
    def _write_obs(self, flat: torch.Tensor, view: torch.Tensor, feat: torch.Tensor, g: torch.Tensor | None) -> None:
        """Write observations of all streams at flat slots ``flat`` (S,) and invalidate those slots."""
        M = self.num_memories
        self.view_bits[:, flat] = pack_bits(view.reshape(M, self.num_streams, self._view_len))
        self.features[:, flat] = feat.to(torch.float32)
        if self.global_bits is not None:
            self.global_bits[flat] = pack_bits(g.reshape(self.num_streams, self._global_len))
        self._valid_count -= self.valid[flat].sum()  # the S slots in flat are distinct
        self.valid[flat] = False

    @torch.no_grad()
    def add(self, view: torch.Tensor, features: torch.Tensor, action: torch.Tensor, reward: torch.Tensor,
            terminated: torch.Tensor, truncated: torch.Tensor, next_view: torch.Tensor, next_features: torch.Tensor,
            final_view: torch.Tensor | None = None, final_features: torch.Tensor | None = None, *,
            global_state: torch.Tensor | None = None, next_global_state: torch.Tensor | None = None,
            final_global_state: torch.Tensor | None = None) -> None:
        """Record one step of every stream.

        Args (M memories, S streams):
            view (M, S, C, h, w), features (M, S, F): the observation the actions were taken in.
                Only read when the streams have no current observation yet (first call, or after
                :meth:`break_streams`); otherwise it is the ``next_*`` of the previous call, already stored.
            action (M, S) integer in 0..255; reward (M, S) float.
            terminated (S,), truncated (S,) bool: how the step ended each stream's episode.
            next_view, next_features: the observation after the step (after auto-reset: the
                first observation of the new episode where the episode ended).
            final_view, final_features: the episode's last observation before auto-reset (the
                env's ``info.final_obs``; equal to next_* where no episode ended). May be None
                only if no episode ended at this step.
            global_state / next_global_state / final_global_state (S, Cg, H, W): the same for the
                global state, required exactly when the memory was built with ``global_shape``.
        """
        S, T = self.num_streams, self.slots_per_stream
        terminated, truncated, done, final_view, final_features, final_global_state = self._checked_step(
            action, reward, terminated, truncated, next_view, next_features, final_view, final_features,
            next_global_state, final_global_state)

        p = self.head
        if self._need_current:
            self._check_obs("current", view, features)
            self._check_global("global_state", global_state)
            self._write_obs(self._base + p, view, features, global_state)
            self._need_current = False

        flat_p = self._base + p
        self.action[:, flat_p] = action.to(device=self.device, dtype=torch.uint8)
        self.reward[:, flat_p] = reward.to(device=self.device, dtype=torch.float32)
        self.terminated[flat_p] = terminated
        self.truncated[flat_p] = truncated
        # Slot p+1 gets the final observation (== next where no episode ended), then the next
        # observation goes to p+2 where an episode ended and overwrites p+1 where none did.
        q1 = (p + 1) % T
        q2 = (p + 1 + done.to(torch.int64)) % T
        self._write_obs(self._base + q1, final_view, final_features, final_global_state)
        self._write_obs(self._base + q2, next_view, next_features, next_global_state)
        self.valid[flat_p] = True  # these slots were invalidated when their observation was written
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
        flat = self._base + self.head
        self._valid_count -= self.valid[flat].sum()
        self.valid[flat] = False
        self.written = self.written + 1
        self._need_current = True

    # ------------------------------------------------------------------ sampling
    def _sample_indices(self, batch_size: int) -> torch.Tensor:
        """(M, B) flat indices, each row uniform over the valid slots, drawn with that memory's generator.

        Candidates are drawn uniformly from the rectangle of streams x slots written so far
        and rejected when not valid (exactly uniform over the valid slots); the accepted ones
        are taken in drawing order.
        """
        M, S, T = self.num_memories, self.num_streams, self.slots_per_stream
        valid_count = self.num_valid
        if valid_count == 0:
            raise RuntimeError("the replay memory holds no complete transition yet: add steps before sampling")
        span = int(min(int(self.written.max()), T))
        frac = valid_count / (S * span)
        draw = int(math.ceil(batch_size / frac * 1.1)) + 16
        rows = []
        for m in range(M):
            g = self.generators[m]
            got = torch.empty(0, dtype=torch.int64, device=self.device)
            while got.numel() < batch_size:
                r = torch.randint(0, S * span, (draw,), generator=g, device=self.device)
                cand = (r // span) * T + r % span  # stream r // span, slot r % span
                got = torch.cat([got, cand[self.valid[cand]]])
            rows.append(got[:batch_size])
        return torch.stack(rows)

    @torch.no_grad()
    def sample(self, batch_size: int) -> ReplayBatch:
        """B transitions per memory, each memory sampling independently (with replacement)."""
        if not isinstance(batch_size, int) or batch_size < 1:
            raise ValueError(f"batch_size={batch_size!r} is invalid: it must be an integer >= 1")
        T = self.slots_per_stream
        idx = self._sample_indices(batch_size)  # (M, B)
        nxt = idx - idx % T + (idx % T + 1) % T
        M, B = idx.shape
        offset = torch.arange(M, device=self.device).unsqueeze(1) * (self.num_streams * T)
        rows, nrows = (idx + offset).reshape(-1), (nxt + offset).reshape(-1)  # into the (M * S * T) flattening

        def take(t: torch.Tensor, flat: torch.Tensor) -> torch.Tensor:
            # index_select of whole rows is ~4x faster on CPU than advanced indexing [m, idx]
            return t.reshape(-1, *t.shape[2:]).index_select(0, flat).reshape(M, B, *t.shape[2:])

        def views(flat: torch.Tensor) -> torch.Tensor:
            return unpack_bits(take(self.view_bits, flat), self._view_len).reshape(M, B, *self.view_shape)

        def glob(flat: torch.Tensor) -> torch.Tensor | None:
            if self.global_bits is None:
                return None
            bits = self.global_bits.index_select(0, flat.reshape(-1))
            return unpack_bits(bits, self._global_len).reshape(M, B, *self.global_shape)

        return ReplayBatch(
            view=views(rows), features=take(self.features, rows), action=take(self.action, rows).long(),
            reward=take(self.reward, rows), next_view=views(nrows), next_features=take(self.features, nrows),
            terminated=self.terminated[idx], truncated=self.truncated[idx],
            global_state=glob(idx), next_global_state=glob(nxt), index=idx,
        )

    # ------------------------------------------------------------------ state
    _STORAGE = ("view_bits", "features", "action", "reward", "terminated", "truncated", "valid", "head", "written")

    def _after_load(self) -> None:
        self._valid_count = self.valid.sum()
