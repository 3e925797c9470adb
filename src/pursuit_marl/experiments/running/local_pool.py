"""The ``local`` backend: run groups in a pool of W spawned worker processes (one torch thread each), or,
with one worker, one after another in this process.

Ctrl-C or SIGTERM stops every worker's group (their checkpoints are kept, :mod:`~pursuit_marl.stopping`),
then the workers end; a second one kills them.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager, suppress

from ...stopping import on_force, worker_signals
from .execute import execute_in_worker, execute_safely, group_args, in_group_order
from .plan import Group
from .progress import Progress


@contextmanager
def ticking(progress: Progress, group: Group, poll: float = 5.0):
    """Tick ``progress`` for ``group`` every ``poll`` seconds while the body trains it in this thread."""
    stop = threading.Event()

    def tick() -> None:
        while not stop.wait(poll):
            progress.tick([group])

    ticker = threading.Thread(target=tick, name="reproduce-progress", daemon=True)
    ticker.start()
    try:
        yield
    finally:
        stop.set()
        ticker.join()


def run_local(groups: list[Group], workers: int, trainer: str, threads: int, progress: Progress):
    """Train ``groups`` on ``workers`` processes; returns (group, outcome) in the order of ``groups``."""
    if workers == 1:
        return _run_here(groups, trainer, threads, progress)
    ctx = mp.get_context("spawn")
    out = []
    pool = ProcessPoolExecutor(max_workers=min(workers, len(groups)), mp_context=ctx, initializer=worker_signals)
    processes = []  # the pool's workers, gathered when a stop begins: what it must see ended
    with on_force(lambda: _signal_all(processes, signal.SIGKILL)):
        try:
            futures = {pool.submit(execute_in_worker, *group_args(g, trainer, threads)): g for g in groups}
            pending = set(futures)
            while pending:
                done, pending = wait(pending, timeout=5.0, return_when=FIRST_COMPLETED)
                for fut in done:
                    progress.finished(futures[fut], fut.result())
                    out.append((futures[fut], fut.result()))
                progress.tick(futures[f] for f in pending if f.running())
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the workers stop their groups (checkpoints kept), then end
            processes += list((getattr(pool, "_processes", None) or {}).values())  # before shutdown forgets them
            pool.shutdown(wait=False, cancel_futures=True)
            _signal_all(processes, signal.SIGTERM)
            for p in processes:
                p.join()  # a second Ctrl-C forces: the workers are killed (on_force above)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return in_group_order(groups, out)


def _run_here(groups: list[Group], trainer: str, threads: int, progress: Progress):
    """One worker: the groups in this process (Ctrl-C stops it at once); a thread prints the progress meanwhile."""
    out = []
    for g in groups:
        with ticking(progress, g):
            outcome = execute_safely(*group_args(g, trainer, threads))
        progress.finished(g, outcome)
        out.append((g, outcome))
    return out


def _signal_all(processes: list, signum: int) -> None:
    for p in processes:
        if p.is_alive():
            with suppress(OSError):  # it ended meanwhile
                os.kill(p.pid, signum)
