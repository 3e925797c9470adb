"""Where the learners' random numbers come from: one root seed per run, and counter-based draws.

Network initialisation uses a ``torch.Generator`` seeded by :func:`make_generator` (on the CPU, so
that a network is the same on every device). Everything drawn while training - exploration,
policy sampling, replay sampling - is a counter-based hash instead (:mod:`pursuit_marl.rng`, the
hash the world uses): draw number ``counter`` of a stream with key ``k`` is a pure function of
(k, counter, slot). That is what lets a run group train S runs at once exactly as S runs alone
would (each run's streams have their own keys, whatever else is in the batch), vectorised over
runs and memories, identical on CPU and CUDA, and with nothing to save but the counters.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch

from ..rng import hash_uniform, keys_from, mix32, slot_table

MASK32 = 0xFFFFFFFF

__all__ = ["derive_seed", "make_generator", "stream_keys", "DrawStream"]


def derive_seed(seed: int, *keys: int) -> int:
    """A 63-bit seed for the stream named by ``keys`` under ``seed`` (numpy SeedSequence)."""
    if seed < 0 or any(k < 0 for k in keys):
        raise ValueError(f"seeds and keys must be >= 0, got seed={seed}, keys={keys}")
    state = np.random.SeedSequence([int(seed), *map(int, keys)]).generate_state(2, dtype=np.uint32)
    return (int(state[0]) << 31 | int(state[1]) >> 1) & ((1 << 63) - 1)


def make_generator(seed: int, *keys: int, device: torch.device | str = "cpu") -> torch.Generator:
    """A ``torch.Generator`` on ``device`` seeded with :func:`derive_seed`."""
    g = torch.Generator(device=device)
    g.manual_seed(derive_seed(seed, *keys))
    return g


def stream_keys(seeds: Sequence[int], *keys: int, per_seed: int = 1, device: torch.device | str = "cpu") -> torch.Tensor:
    """(len(seeds) * per_seed,) 32-bit keys: stream ``(*keys, j)`` of each seed, j < per_seed, seed-major."""
    return torch.tensor([derive_seed(s, *keys, j) & MASK32 for s in seeds for j in range(per_seed)],
                        dtype=torch.int64, device=device)


class DrawStream:
    """Counter-based draws for G independent streams (one per run, or per replay memory).

    Draw number ``counter`` gives every stream as many 32-bit keys as asked for, key k a pure
    function of (the stream's key, counter, k): so a stream draws the same numbers whether it is
    alone or batched with others, and however many keys are asked for at once.
    """

    def __init__(self, keys: torch.Tensor, salt: int) -> None:
        self.key = keys  # (G,) int64 in [0, 2**32)
        self.salt = salt  # distinguishes the uses of one key (acting, sampling, ...)
        self.counter = 0
        self._table = torch.zeros(0, dtype=torch.int64, device=keys.device)

    def next_draw(self) -> torch.Tensor:
        """(G,) base keys of the next draw; advances the counter."""
        base = mix32(self.key ^ mix32(torch.tensor(self.counter & MASK32, device=self.key.device)))
        self.counter += 1
        return base

    def slot_keys(self, base: torch.Tensor, start: int, n: int) -> torch.Tensor:
        """(G, n) keys k = start .. start + n - 1 of a draw's base keys (G,)."""
        if self._table.numel() < start + n:
            self._table = slot_table(self.salt, max(start + n, 2 * self._table.numel()), device=self.key.device)
        return keys_from(base, self._table[start:start + n])

    def keys(self, n: int) -> torch.Tensor:
        """(G, n) 32-bit keys of the next draw."""
        return self.slot_keys(self.next_draw(), 0, n)

    def uniform(self, n: int) -> torch.Tensor:
        """(G, n) float32 uniforms in [0, 1) of the next draw."""
        return hash_uniform(self.keys(n))

    @staticmethod
    def below(keys: torch.Tensor, bound: torch.Tensor | int) -> torch.Tensor:
        """Integers in [0, bound) from 32-bit keys (Lemire's multiply-shift; bound < 2**31)."""
        return (keys * bound) >> 32
