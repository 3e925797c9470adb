"""Views stored as bits: 0/1 uint8 arrays packed 8 to a byte (as ``numpy.packbits``) and back."""

from __future__ import annotations

import sys

import torch

__all__ = ["pack_bits", "unpack_bits"]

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
