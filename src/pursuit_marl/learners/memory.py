"""What the replay memories share: G groups of memories over ring buffers of streams.

A replay memory of a learner holds one memory per network member. Members come in
*groups* that step together and so share their streams' bookkeeping: a group is one run
(seed) of a run group, holding that run's N agents' memories (distributed) or its one
shared memory (centralised). Layout: G groups x m memories per group (M = G * m memories),
S streams per memory (E worlds, or E * N (world, agent) pairs centralised), T slots per
stream. Slot t of stream s is slot index ``s * T + t`` of a memory.

Storage, flattened so that one index_select reads or writes any set of slots:

- per memory and slot (``M * S * T`` rows, memory-major): view bits, features, action, reward;
- per group and slot (``G * S * T`` rows, group-major): the flags (terminated, truncated,
  valid, ...) and the global state's bits, shared by the group's memories.

Each memory samples with its own counter-based stream (:class:`~pursuit_marl.learners.seeding.DrawStream`),
keyed by its run's seed and its index within the run, so a run's memories draw the same
batches whether the run trains alone or in a group.
"""

from __future__ import annotations

import math
from typing import Sequence

import torch

from ..checks import is_int
from ..errors import ConfigError
from .bits import pack_bits
from .seeding import DrawStream, stream_keys
from .transition import Transition

__all__ = ["StreamMemory"]


class StreamMemory:
    """Base of :class:`~pursuit_marl.learners.replay.ReplayMemory` and
    :class:`~pursuit_marl.learners.sequence_replay.SequenceReplay`: sizes, storage, argument checks
    of ``add``, index helpers, sampling streams, and the state round trip (per group)."""

    _STORAGE_PER_MEMORY = ("view_bits", "features", "action", "reward")
    _STORAGE_PER_GROUP: tuple[str, ...] = ()  # flags and pointers; subclasses name theirs

    def __init__(self, num_memories: int, num_streams: int, capacity: int, *, view_shape: Sequence[int],
                 feature_size: int, global_shape: Sequence[int] | None = None, device: torch.device | str = "cpu",
                 seed: int = 0, groups: int = 1, seeds: Sequence[int] | None = None, min_slots: int = 3) -> None:
        name = type(self).__name__

        def need(ok: bool, field: str, value: object, allowed: str) -> None:
            if not ok:
                raise ConfigError(f"{name}.{field}={value!r} is invalid: {allowed}.")

        for field, v in (("num_memories", num_memories), ("num_streams", num_streams), ("capacity", capacity),
                         ("groups", groups)):
            need(is_int(v) and v >= 1, field, v, "it must be an integer >= 1")
        need(num_memories % groups == 0, "num_memories", num_memories, f"it must be a multiple of groups={groups}")
        need(capacity // num_streams >= min_slots, "capacity", capacity,
             f"each of the {num_streams} streams needs at least {min_slots} slots, so allowed is "
             f">= {num_streams * min_slots}")
        need(len(view_shape) == 3 and all(int(v) >= 1 for v in view_shape), "view_shape", tuple(view_shape),
             "it must be (C, h, w) with positive sizes")
        need(is_int(feature_size) and feature_size >= 0, "feature_size", feature_size, "allowed is >= 0")
        if global_shape is not None:
            need(len(global_shape) == 3 and all(int(v) >= 1 for v in global_shape), "global_shape",
                 tuple(global_shape), "it must be (Cg, H, W) with positive sizes, or None")
        seeds = tuple(seeds) if seeds is not None else tuple(seed + g for g in range(groups))
        need(len(seeds) == groups, "seeds", seeds, f"give one seed per group ({groups})")

        self.num_memories, self.num_streams, self.num_groups = num_memories, num_streams, groups
        self.per_group = num_memories // groups
        self.slots_per_stream = T = capacity // num_streams
        self.capacity = T * num_streams  # slots actually used per memory
        self.view_shape = tuple(int(v) for v in view_shape)
        self.feature_size = int(feature_size)
        self.global_shape = None if global_shape is None else tuple(int(v) for v in global_shape)
        self.device = dev = torch.device(device)
        self._view_len = math.prod(self.view_shape)
        self._global_len = 0 if self.global_shape is None else math.prod(self.global_shape)

        M, G, S = num_memories, groups, num_streams
        rows = M * S * T
        self.view_bits = torch.empty(rows, (self._view_len + 7) // 8, dtype=torch.uint8, device=dev)
        self.features = torch.empty(rows, self.feature_size, dtype=torch.float32, device=dev)
        self.action = torch.zeros(rows, dtype=torch.uint8, device=dev)
        self.reward = torch.zeros(rows, dtype=torch.float32, device=dev)
        self.terminated = torch.zeros(G * S * T, dtype=torch.bool, device=dev)
        self.truncated = torch.zeros(G * S * T, dtype=torch.bool, device=dev)
        self.valid = torch.zeros(G * S * T, dtype=torch.bool, device=dev)
        self.global_bits = (None if self.global_shape is None
                            else torch.empty(G * S * T, (self._global_len + 7) // 8, dtype=torch.uint8, device=dev))
        self._base = torch.arange(S, device=dev) * T  # slot index of each stream's slot 0
        self._group_of = torch.arange(M, device=dev) // self.per_group  # (M,) group of each memory
        self._memory_rows = (torch.arange(M, device=dev) * (S * T))[:, None]  # (M, 1) first data row
        self._group_rows = (torch.arange(G, device=dev) * (S * T))[:, None]  # (G, 1) first flag row
        self.head = torch.zeros(G, S, dtype=torch.int64, device=dev)  # each stream's current slot (or position)
        self._need_current = True  # the current observation of every stream still has to be written
        # memory j of group g samples with stream key (seed_g, 1, j)
        self.sampler = DrawStream(stream_keys(seeds, 1, per_seed=self.per_group, device=dev), salt=11)

    # ------------------------------------------------------------------ index helpers
    def data_rows(self, slots_MX: torch.Tensor) -> torch.Tensor:
        """Rows of the per-memory storage for slot indices (M, ...) of each memory."""
        return self._memory_rows.reshape(-1, *([1] * (slots_MX.dim() - 1))) + slots_MX

    def flag_rows(self, slots_MX: torch.Tensor) -> torch.Tensor:
        """Rows of the per-group storage (flags, global state) for slot indices (M, ...) of each memory."""
        base = self._group_rows[self._group_of]
        return base.reshape(-1, *([1] * (slots_MX.dim() - 1))) + slots_MX

    def per_memory(self, x_G: torch.Tensor) -> torch.Tensor:
        """A per-group tensor (G, ...) repeated for each memory of the group: (M, ...)."""
        return x_G if self.per_group == 1 else x_G.repeat_interleave(self.per_group, dim=0)

    def _write_obs_rows(self, slots_GS: torch.Tensor, view: torch.Tensor, feat: torch.Tensor,
                        g: torch.Tensor | None) -> torch.Tensor:
        """Write observations (M, S, ...) at slots (G, S) of every stream; returns the (G * S,) flag rows."""
        M, S = self.num_memories, self.num_streams
        rows = self.data_rows(self.per_memory(slots_GS)).reshape(-1)
        self.view_bits[rows] = pack_bits(view.to(self.device).reshape(M * S, self._view_len))
        self.features[rows] = feat.to(device=self.device, dtype=torch.float32).reshape(M * S, self.feature_size)
        flags = (self._group_rows + slots_GS).reshape(-1)
        if self.global_bits is not None:
            self.global_bits[flags] = pack_bits(g.to(self.device).reshape(self.num_groups * S, self._global_len))
        return flags

    def _write_step(self, slots_GS: torch.Tensor, action: torch.Tensor, reward: torch.Tensor,
                    terminated: torch.Tensor, truncated: torch.Tensor) -> torch.Tensor:
        """Write a step's actions and rewards (M, S) and flags (G, S) at slots (G, S); returns the flag rows."""
        rows = self.data_rows(self.per_memory(slots_GS)).reshape(-1)
        self.action[rows] = action.to(device=self.device, dtype=torch.uint8).reshape(-1)
        self.reward[rows] = reward.to(device=self.device, dtype=torch.float32).reshape(-1)
        flags = (self._group_rows + slots_GS).reshape(-1)
        self.terminated[flags] = terminated.reshape(-1)
        self.truncated[flags] = truncated.reshape(-1)
        return flags

    # ------------------------------------------------------------------ checks of add()
    def _check_obs(self, name: str, view: torch.Tensor, feat: torch.Tensor) -> None:
        M, S = self.num_memories, self.num_streams
        if tuple(view.shape) != (M, S, *self.view_shape):
            raise ValueError(f"{name} view must be (M={M}, S={S}, {self.view_shape}), got {tuple(view.shape)}")
        if tuple(feat.shape) != (M, S, self.feature_size):
            raise ValueError(f"{name} features must be (M={M}, S={S}, {self.feature_size}), got {tuple(feat.shape)}")

    def _check_global(self, name: str, g: torch.Tensor | None) -> None:
        G, S = self.num_groups, self.num_streams
        if self.global_shape is None:
            if g is not None:
                raise ValueError(f"{name}: this memory stores no global state (build it with global_shape)")
        elif g is None or tuple(g.shape) != (G, S, *self.global_shape):
            got = None if g is None else tuple(g.shape)
            raise ValueError(f"{name} must be (G={G}, S={S}, {self.global_shape}), got {got}")

    def _flags(self, name: str, x: torch.Tensor) -> torch.Tensor:
        G, S = self.num_groups, self.num_streams
        if G == 1 and tuple(x.shape) == (S,):
            x = x.reshape(1, S)  # one group: (S,) flags are accepted as they are
        if tuple(x.shape) != (G, S):
            raise ValueError(f"{name} must be (G={G}, S={S}) (or (S,) with one group), got {tuple(x.shape)}")
        return x.to(device=self.device, dtype=torch.bool)

    def _global(self, g: torch.Tensor | None) -> torch.Tensor | None:
        if g is not None and self.num_groups == 1 and g.dim() == 4:
            g = g.unsqueeze(0)  # one group: (S, Cg, H, W) is accepted as it is
        return g

    def _checked_step(self, step: Transition) -> tuple[Transition, torch.Tensor]:
        """Check one step (see ``ReplayMemory.add``); returns it with terminated and truncated as (G, S) bool on
        the memory's device, the global maps per group, the final observation filled in (next_* where none is
        given), and done (G, S). The current observation is checked only when it is to be read."""
        M, S = self.num_memories, self.num_streams
        action, reward, next_view, next_features = step.actions, step.rewards, step.next_view, step.next_features
        self._check_obs("next", next_view, next_features)
        if tuple(action.shape) != (M, S) or tuple(reward.shape) != (M, S):
            raise ValueError(f"action and reward must be (M={M}, S={S}), got {tuple(action.shape)}, {tuple(reward.shape)}")
        terminated, truncated = self._flags("terminated", step.terminated), self._flags("truncated", step.truncated)
        next_global_map, final_global_map = self._global(step.next_global_map), self._global(step.final_global_map)
        self._check_global("next_global_map", next_global_map)
        done = terminated | truncated
        final_view, final_features = step.final_view, step.final_features
        if final_view is None or final_features is None:
            if final_view is not None or final_features is not None:
                raise ValueError("give both final_view and final_features, or neither")
            if bool(done.any()):
                raise ValueError("an episode ended at this step: pass final_view and final_features (the env's info.final_obs)")
            final_view, final_features, final_global_map = next_view, next_features, next_global_map
        else:
            self._check_obs("final", final_view, final_features)
            if self.global_shape is not None and final_global_map is None:
                if bool(done.any()):
                    raise ValueError("an episode ended at this step: pass final_global_map")
                final_global_map = next_global_map
            self._check_global("final_global_map", final_global_map)
        global_map = step.global_map
        if self._need_current:
            global_map = self._global(global_map)
            self._check_obs("current", step.view, step.features)
            self._check_global("global_map", global_map)
        return step._replace(terminated=terminated, truncated=truncated, final_view=final_view,
                             final_features=final_features, global_map=global_map, next_global_map=next_global_map,
                             final_global_map=final_global_map), done

    # ------------------------------------------------------------------ state, per group
    def _group_views(self, group: int) -> dict[str, torch.Tensor]:
        """The storage of one group as views (its memories' rows, its flag rows, its pointers)."""
        m, S, T = self.per_group, self.num_streams, self.slots_per_stream
        d0, d1 = group * m * S * T, (group + 1) * m * S * T
        f0, f1 = group * S * T, (group + 1) * S * T
        out = {name: getattr(self, name)[d0:d1] for name in self._STORAGE_PER_MEMORY}
        for name in self._STORAGE_PER_GROUP:
            t = getattr(self, name)
            out[name] = t[f0:f1] if t.dim() == 1 and t.numel() == self.num_groups * S * T else t[group]
        if self.global_bits is not None:
            out["global_bits"] = self.global_bits[f0:f1]
        return out

    def state_dict(self, group: int = 0) -> dict[str, torch.Tensor]:
        """One group's storage, pointers and sampling counter as plain tensors (safetensors-ready); the
        same tensors a memory of that group alone would give."""
        out = {k: v.clone() for k, v in self._group_views(group).items()}
        out["need_current"] = torch.tensor(self._need_current)
        out.update(self.sampler_state(group))
        return out

    def sampler_state(self, group: int = 0) -> dict[str, torch.Tensor]:
        """One group's sampling streams: their keys and the draw counter (restoring them continues the draws)."""
        m = self.per_group
        return {"sample_keys": self.sampler.key[group * m:(group + 1) * m].clone(),
                "sample_draws": torch.tensor(self.sampler.counter, dtype=torch.int64)}

    def load_sampler_state(self, memory_state: dict[str, torch.Tensor], group: int = 0) -> None:
        m = self.per_group
        keys = memory_state["sample_keys"]
        if tuple(keys.shape) != (m,):
            raise ValueError(f"replay state sample_keys has shape {tuple(keys.shape)}, expected ({m},)")
        self.sampler.key[group * m:(group + 1) * m] = keys.to(self.sampler.key.device)
        self.sampler.counter = int(memory_state["sample_draws"])

    def load_state_dict(self, memory_state: dict[str, torch.Tensor], group: int = 0) -> None:
        """Restore what :meth:`state_dict` returned into ``group`` (shapes must match)."""
        for name, dst in self._group_views(group).items():
            if tuple(memory_state[name].shape) != tuple(dst.shape):
                raise ValueError(f"replay state {name} has shape {tuple(memory_state[name].shape)}, "
                                 f"expected {tuple(dst.shape)}")
            dst.copy_(memory_state[name])
        self._need_current = bool(memory_state["need_current"])
        self.load_sampler_state(memory_state, group)
        self._after_load()

    def _after_load(self) -> None:
        """Derived counters to recompute after loading (none by default)."""

    # ------------------------------------------------------------------ what changed, per group
    def positions(self, group: int = 0) -> torch.Tensor:
        """(S,) int64 absolute position of each stream of ``group`` (slots advanced since the memory was
        made): the marks of :meth:`changes`."""
        raise NotImplementedError

    def changes(self, group: int = 0, since: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """The slots of ``group`` written since its streams were at positions ``since`` ((S,), from
        :meth:`positions`; None: since the memory was made), with the group's pointers: what
        :meth:`apply_changes` needs to bring a memory at ``since`` to this one's state.

        After a step, a stream at position P has changed slots P (its step's action, reward and
        flags) up to its current position (the observations written after it), at most all T of
        them; earlier slots are as they were. So a checkpoint writes only what its episodes added
        (``rows``: the slots as ``stream * T + t``), and the changes since position 0 hold every
        slot ever written (a memory that has wrapped: all of them).
        """
        S, T, m = self.num_streams, self.slots_per_stream, self.per_group
        cur = self.positions(group).to(torch.int64)
        since = torch.zeros_like(cur) if since is None else since.to(cur)
        count = torch.clamp(cur - since + 1, min=0, max=T)  # (S,)
        back = torch.arange(int(count.max()) if count.numel() else 0, device=cur.device)
        slots = (cur[:, None] - back[None, :]) % T  # (S, C): newest first
        streams = torch.arange(S, device=cur.device)[:, None] * T
        rows = (streams + slots)[back[None, :] < count[:, None]]
        out = {"rows": rows.clone()}
        for name, view in self._group_views(group).items():
            if name in self._STORAGE_PER_MEMORY:
                out[name] = view.reshape(m, S * T, *view.shape[1:])[:, rows].clone()
            elif view.shape[0] == S * T:  # per slot, shared by the group's memories
                out[name] = view[rows].clone()
            else:  # the group's pointers
                out[name] = view.clone()
        out["need_current"] = torch.tensor(self._need_current)
        return out

    def apply_changes(self, memory_state: dict[str, torch.Tensor], group: int = 0) -> None:
        """Write :meth:`changes` into ``group`` (which must be where those changes started from)."""
        S, T, m = self.num_streams, self.slots_per_stream, self.per_group
        rows = memory_state["rows"].to(device=self.device, dtype=torch.int64)
        for name, view in self._group_views(group).items():
            src = memory_state[name].to(view.device)
            if name in self._STORAGE_PER_MEMORY:
                view.reshape(m, S * T, *view.shape[1:])[:, rows] = src
            elif view.shape[0] == S * T:
                view[rows] = src
            else:
                view.copy_(src)
        self._need_current = bool(memory_state["need_current"])
        self._after_load()
