"""The ``ray`` backend: each run group is a Ray task (one CPU) on a local Ray instance of W CPUs, or on an
existing cluster at ``ray_address`` (whose workers must see the results tree)."""

from __future__ import annotations

from contextlib import suppress

from .execute import execute_in_worker, group_args, in_group_order
from .plan import Group
from .progress import Progress

RAY_INSTALL_HINT = "pip install 'pursuit-marl[ray]'"


class BackendUnavailable(RuntimeError):
    """The requested backend cannot be used here (e.g. Ray is not installed)."""


def import_ray():
    """Import Ray, or raise BackendUnavailable with how to install it."""
    try:
        import ray  # noqa: F401
    except ImportError as err:
        raise BackendUnavailable(
            f"--backend ray needs Ray, which is not installed ({err}). Install it with: {RAY_INSTALL_HINT}"
        ) from None
    return ray


def run_ray(ray, groups: list[Group], workers: int, ray_address: str | None, trainer: str, threads: int,
            progress: Progress):
    """Train ``groups`` as Ray tasks; returns (group, outcome) in the order of ``groups``. A Ray started
    here is shut down at the end."""
    started_here = False
    if not ray.is_initialized():
        if ray_address:
            ray.init(address=ray_address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started_here = True
    refs: dict = {}
    try:
        task = ray.remote(num_cpus=threads)(execute_in_worker)
        refs = {task.remote(*group_args(g, trainer, threads, resolve=True)): g for g in groups}
        out, pending = [], list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1, timeout=5.0)
            for ref in ready:
                outcome = ray.get(ref)
                progress.finished(refs[ref], outcome)
                out.append((refs[ref], outcome))
            progress.tick(refs[r] for r in pending)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: stop every task (ray.shutdown below ends a local Ray)
        for ref in refs:
            with suppress(Exception):
                ray.cancel(ref, force=True)
        raise
    else:
        return in_group_order(groups, out)
    finally:
        if started_here:
            ray.shutdown()
