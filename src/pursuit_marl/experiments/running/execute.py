"""Training one run group in this process: a pool worker, a Ray task, or the runner itself with one worker.

The trainer is named by a path (``module:function``) so that a spawned worker or a Ray task can import
it; a group's outcome is (seconds, error), where a failure is reported, not raised, so that the other
groups go on, and a stop (Ctrl-C, SIGTERM) ends a worker's group as :data:`INTERRUPTED`.
"""

from __future__ import annotations

import importlib
import time
import traceback
from pathlib import Path
from typing import Callable

from ...stopping import in_task, stop_requested
from ...training.config import TrainConfig
from .plan import Group

DEFAULT_TRAINER = "pursuit_marl.training.run:train_group"

#: The outcome's message of a group stopped by Ctrl-C or SIGTERM: not failed, it resumes from its checkpoints.
INTERRUPTED = "interrupted"


def load_trainer(path: str) -> Callable:
    module, _, name = path.partition(":")
    try:
        mod = importlib.import_module(module)
    except ImportError as err:
        raise RuntimeError(f"cannot import the trainer {path!r}: {err}") from err
    return getattr(mod, name)


def execute_group(config_dicts: list[dict], outs: list[str], resume: bool, trainer: str = DEFAULT_TRAINER,
                  threads: int = 1) -> float:
    """Train one run group in this process (a pool worker or a Ray task); returns its seconds."""
    import torch

    torch.set_num_threads(threads)
    train_group = load_trainer(trainer)
    t0 = time.perf_counter()
    train_group([TrainConfig.from_dict(c) for c in config_dicts], [Path(o) for o in outs], resume=resume)
    return time.perf_counter() - t0


def execute_safely(config_dicts: list[dict], outs: list[str], resume: bool, trainer: str,
                   threads: int = 1) -> tuple[float, str | None]:
    """Train a group in this process; a failure is reported, not raised (the other groups go on).
    Ctrl-C and SIGTERM (:class:`~pursuit_marl.stopping.Interrupted`) are raised: they stop everything."""
    t0 = time.perf_counter()
    try:
        return execute_group(config_dicts, outs, resume, trainer, threads), None
    except KeyboardInterrupt:
        raise
    except BaseException as err:  # report, do not kill the other groups
        return time.perf_counter() - t0, f"{type(err).__name__}: {err}\n{traceback.format_exc()}"


def execute_in_worker(config_dicts: list[dict], outs: list[str], resume: bool, trainer: str,
                      threads: int = 1) -> tuple[float, str | None]:
    """:func:`execute_safely` in a pool worker or a Ray task: a stop asked for by the parent (SIGTERM,
    see :mod:`~pursuit_marl.stopping`) ends the group as INTERRUPTED, and every group after it at once."""
    if stop_requested():
        return 0.0, INTERRUPTED
    t0 = time.perf_counter()
    try:
        with in_task():
            return execute_safely(config_dicts, outs, resume, trainer, threads)
    except KeyboardInterrupt:
        return time.perf_counter() - t0, INTERRUPTED


def group_args(group: Group, trainer: str, threads: int, resolve: bool = False) -> tuple:
    """The arguments of :func:`execute_in_worker` for ``group``: plain data, to pickle to a worker
    (``resolve``: absolute run directories, for a Ray worker in another folder)."""
    outs = [str(s.out.resolve() if resolve else s.out) for s in group.runs]
    return [s.config.to_dict() for s in group.runs], outs, group.resume, trainer, threads


def outcome_status(group: Group, error: str | None) -> str:
    """The status of each run of a group that ended with ``error``: trained, resumed, interrupted or failed."""
    if error == INTERRUPTED:
        return INTERRUPTED
    return "failed" if error else ("resumed" if group.resume else "trained")


def in_group_order(groups: list[Group], outcomes: list[tuple[Group, tuple]]) -> list[tuple[Group, tuple]]:
    """(group, outcome) pairs, gathered as the groups finished, in the order of ``groups``."""
    order = {id(g): i for i, g in enumerate(groups)}
    return sorted(outcomes, key=lambda r: order[id(r[0])])
