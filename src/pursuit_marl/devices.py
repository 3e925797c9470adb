"""The one check of a torch device argument, shared by the world, training and the command line; and the
record of the machine a run ran on."""

from __future__ import annotations

import os
import platform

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


def _cpu_model(cpuinfo: str = "/proc/cpuinfo") -> str:
    try:
        with open(cpuinfo) as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def describe_machine(device: torch.device) -> dict:
    """What a run's CPU seconds were spent on (summary.json's ``machine``): the CPU model, the cores this
    process may use, torch's version and threads, and the device. How a bfloat16 run's products were
    computed is the learners' to say (:func:`~pursuit_marl.learners.precision.precision_record`): the world
    and this module sit below the learners."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    record = {"cpu": _cpu_model(), "cores": cores, "torch": torch.__version__, "threads": torch.get_num_threads(),
              "device": str(device)}
    if device.type == "cuda":
        record["gpu"] = torch.cuda.get_device_name(device)
    return record
