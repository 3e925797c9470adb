"""Counter-based random numbers: a hash of (world seed, episode, step, stream, slot).

Why not ``torch.Generator``: a generator's stream depends on how many numbers were
drawn before, so world e of a batch would differ from a single world with the same
seed, and drawing only for the worlds that need it would shift every later draw.
A hash of counters gives every world its own independent stream, is vectorised
over worlds, identical on CPU and CUDA, and needs no state to save in checkpoints.

All arithmetic stays in int64 with values below 2**32 so that no multiplication
overflows (each 32-bit product is computed in two 16-bit halves).
"""

from __future__ import annotations

import operator

import torch

from .errors import ConfigError

_MASK32 = 0xFFFFFFFF

#: World seeds are integers in [0, SEED_LIMIT): a world's draws hash only the low 32 bits of its seed
#: (:func:`world_key`), so seeds s and s + 2**32 would play the very same games.
SEED_LIMIT = 2**32


def check_seed(seed, what: str, worlds: int = 1, none: bool = False) -> int:
    """``seed`` as an int (a Python or NumPy integer, not a bool), or a one-line ConfigError naming ``what``, the
    value and what is allowed: worlds seed, seed + 1, ... seed + worlds - 1 must all be below SEED_LIMIT.
    ``none``: the caller also takes None (say so in the message)."""
    try:
        value = None if isinstance(seed, bool) else operator.index(seed)
    except TypeError:
        value = None
    if value is None or not 0 <= value <= SEED_LIMIT - worlds:
        top = "2**32 - 1" if worlds == 1 else f"2**32 - {worlds} (world e of {worlds} is seeded seed + e)"
        raise ConfigError(f"{what}={seed!r} is invalid: it must be {'None or ' if none else ''}an integer in "
                          f"0..{top}; a world's seed is 32 bits")
    return value


def _mul32(x: torch.Tensor, c: int) -> torch.Tensor:
    """(x * c) mod 2**32 for int64 x in [0, 2**32), without int64 overflow."""
    hi = ((x >> 16) * c) & 0xFFFF
    return ((hi << 16) + (x & 0xFFFF) * c) & _MASK32


def mix32(x: torch.Tensor) -> torch.Tensor:
    """MurmurHash3's 32-bit finaliser: a bijection on [0, 2**32) with good avalanche."""
    x = x ^ (x >> 16)
    x = _mul32(x, 0x85EBCA6B)
    x = x ^ (x >> 13)
    x = _mul32(x, 0xC2B2AE35)
    return x ^ (x >> 16)


def world_key(seed_E: torch.Tensor, episode_E: torch.Tensor) -> torch.Tensor:
    """(E,) key of each world's current episode; computed at reset and kept."""
    return mix32(mix32((seed_E & _MASK32) ^ 0x9E3779B9) ^ (episode_E & _MASK32))


def step_key(world_key_E: torch.Tensor, step_E: torch.Tensor) -> torch.Tensor:
    """(E,) key of each world's current step."""
    return mix32(world_key_E ^ _mul32(step_E & _MASK32, 0x632BE5AB))


def slot_table(stream: int, n: int, device: torch.device | str = "cpu") -> torch.Tensor:
    """(n,) constants that make the n keys of one stream distinct; cache it per (stream, n)."""
    slots = torch.arange(n, dtype=torch.int64, device=device)
    return mix32(_mul32(slots, 0x9E3779B1) ^ mix32(torch.tensor(stream * 0x51ED27 & _MASK32, device=device)))


def keys_from(step_key_E: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
    """(E, n) random 32-bit keys: a hash of the step key and each slot of a stream's table."""
    return mix32(step_key_E[:, None] ^ table[None, :])


def hash_uniform(keys: torch.Tensor) -> torch.Tensor:
    """Keys in [0, 2**32) to float32 uniforms in [0, 1) (24 random bits, exact)."""
    return (keys >> 8).to(torch.float32) * (1.0 / (1 << 24))
