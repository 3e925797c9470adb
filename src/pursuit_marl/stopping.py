"""Stopping on Ctrl-C and SIGTERM: at once, cleanly, and by force on the second signal.

A user stops a long job with Ctrl-C (SIGINT, sent by the terminal to the whole process group)
and a cluster with SIGTERM (often to the main process only) before it kills. Both mean the
same here: stop now, keep what is saved (checkpoints, finished runs), release every run
directory's lock, leave no process behind, and say in one line what was saved and which
command resumes.

- :func:`stop_on_signals` (the main process: ``train``, ``reproduce``): the first SIGINT or
  SIGTERM raises :class:`Interrupted` where the program is, so ``with`` blocks close files and
  release locks on the way out; a second one forces: the ``on_force`` callbacks run (kill the
  workers) and the process exits at once.
- :func:`worker_signals` (a pool worker process): SIGINT is ignored (the parent decides, and
  a terminal's Ctrl-C reaches every process of the group); SIGTERM, which the parent sends,
  raises :class:`Interrupted` inside a task and makes every later task return at once.

An interrupted run is not failed: its directory holds its last checkpoint, and the same command
(``--resume`` for ``train``) goes on from it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from typing import Callable, Iterator

__all__ = ["Interrupted", "stop_on_signals", "on_force", "worker_signals", "stop_requested", "in_task"]

_NAMES = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM"}


class Interrupted(KeyboardInterrupt):
    """The user (Ctrl-C) or the system (SIGTERM) asked the program to stop.

    A KeyboardInterrupt, so ``except Exception`` does not swallow it; ``exit_code`` is the
    shell's convention, 128 + the signal's number (130 for Ctrl-C, 143 for SIGTERM).
    """

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(_NAMES.get(signum, f"signal {signum}"))
        self.signum = signum
        self.detail = ""  # what was saved and how to go on, filled in by the command that was stopped

    @property
    def name(self) -> str:
        return _NAMES.get(self.signum, f"signal {self.signum}")

    @property
    def exit_code(self) -> int:
        return 128 + int(self.signum)


_FORCE: list[Callable[[], None]] = []  # what a forced stop does first (kill the workers), newest last


@contextlib.contextmanager
def on_force(callback: Callable[[], None]) -> Iterator[None]:
    """Within the block, a forced stop (the second signal) calls ``callback`` before exiting."""
    _FORCE.append(callback)
    try:
        yield
    finally:
        _FORCE.remove(callback)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise :class:`Interrupted` (the first) or force the exit
    (a second: the :func:`on_force` callbacks run, then the process exits with 128 + the first
    signal's number). Outside the main thread (a test runner's, say) it changes nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    first: list[int] = []

    def handler(signum, frame):
        if not first:
            first.append(signum)
            raise Interrupted(signum)
        for cb in reversed(_FORCE):  # a second signal: no more waiting for a clean stop
            with contextlib.suppress(Exception):
                cb()
        print(f"pursuit-marl: stopped by force ({_NAMES.get(signum, signum)} again); a run stopped while writing "
              "resumes from its last complete checkpoint", file=sys.stderr, flush=True)
        os._exit(128 + int(first[0]))

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


# ------------------------------------------------------------------------------------- pool workers
_STOP = threading.Event()  # set in a worker once its parent asked it to stop
_IN_TASK = threading.Event()  # set while a worker trains a task (then SIGTERM raises there)


def _worker_term(signum, frame):
    first = not _STOP.is_set()
    _STOP.set()
    if first and _IN_TASK.is_set():
        raise Interrupted(signum)


def worker_signals() -> None:
    """The initializer of a pool worker process (see the module docstring)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_term)


def stop_requested() -> bool:
    """Whether this worker process was asked to stop (a task given to it now returns at once)."""
    return _STOP.is_set()


@contextlib.contextmanager
def in_task() -> Iterator[None]:
    """Mark the body as a worker's task: a SIGTERM arriving meanwhile raises :class:`Interrupted` in it."""
    _IN_TASK.set()
    try:
        if _STOP.is_set():
            raise Interrupted(signal.SIGTERM)
        yield
    finally:
        _IN_TASK.clear()
