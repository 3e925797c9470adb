"""The one check of a torch device argument, shared by the world, training and the command line."""

from __future__ import annotations

import torch

from .errors import ConfigError


def check_device(device, what: str = "--device") -> torch.device:
    """``device`` as a torch.device, or a one-line ConfigError (instead of an error deep inside torch) naming
    ``what`` (a flag such as ``--device``, or an argument such as ``PursuitEnv device``), the value given and
    what is allowed: 'cpu', or 'cuda[:i]' where torch finds that CUDA device."""
    flag = what.startswith("--")

    def given(value, quoted: bool = True) -> str:  # as the user wrote it: `--device cuda`, or `device='cuda'`
        if not flag:
            return f"{what}={value!r}"
        return f"{what} {value!r}" if quoted else f"{what} {value}"

    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ConfigError(f"{given(device)} is not a torch device; use 'cpu' or 'cuda[:i]'") from None
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError(f"{given(device, False)} was asked for, but torch finds no CUDA device; use "
                              + (f"{what} cpu" if flag else "device='cpu'"))
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise ConfigError(f"{given(device, False)}: torch sees {torch.cuda.device_count()} CUDA device(s), "
                              f"numbered from 0")
    elif dev.type != "cpu":
        raise ConfigError(f"{given(device)} is not supported; use 'cpu' or 'cuda[:i]'")
    return dev
