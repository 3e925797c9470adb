"""Running a figure's experiments: (figure, variant, seed) -> one training run each, done once.

:func:`reproduce` plans a figure's runs (:mod:`.plan`), refuses a results tree of another budget,
writes the figure's manifest (:mod:`.manifest`), trains the shared prey the runs need, then the runs.
:func:`run_all` skips the runs that are finished, resumes the interrupted ones, copies those whose
settings a finished run computed already (:mod:`.results_tree`), and trains the others in run groups
(:func:`~.plan.plan_groups`) on a backend, saying how far it got (:mod:`.progress`).

Backends: ``local`` runs the groups in a pool of W worker processes (:mod:`.local_pool`); ``ray``
submits each group as a Ray task (:mod:`.ray_backend`). Each run is deterministic per seed, so both
backends write the same metrics.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from ...devices import check_device
from ...errors import ConfigError
from ...training.prey import read_check
from .execute import DEFAULT_TRAINER, outcome_status
from .local_pool import run_local
from .manifest import write_manifest
from .plan import RunSpec, chosen_variants, expand, plan_groups, prey_specs, seeds_of
from .prey_runs import PREY_TRAINER, artifact_complete, finish_artifact
from .progress import Progress
from .ray_backend import import_ray, run_ray
from .results_tree import copy_run, finished_runs, run_state, settings_key
from ..specs.figures import BUDGETS, figures_for


def say(message: str) -> None:
    """The runner's default log: printed and flushed at once (so a piped `reproduce` shows progress)."""
    print(message, flush=True)


@dataclass(frozen=True)
class RunResult:
    spec: RunSpec
    status: str  # 'skipped' (already finished), 'trained', 'resumed', 'copied' (from a twin run), 'failed'
    seconds: float
    error: str | None = None


@dataclass
class _Sorted:
    """The runs of one :func:`run_all` call by what is to be done with them."""

    skipped: list[RunResult]  # finished already
    finished: dict[str, Path]  # settings -> a finished run directory (of these runs, or elsewhere in their trees)
    twins: dict[str, list[RunSpec]]  # settings -> runs to copy from the one trained (or finished)
    todo: list[tuple[RunSpec, bool]]  # the runs to train, and whether each resumes


def _sort_runs(runs: list[RunSpec]) -> _Sorted:
    finished: dict[str, Path] = {}
    for root in sorted({spec.out.parents[2] for spec in runs}):
        finished.update(finished_runs(root))
    skipped, twins = [], {}
    to_train: dict[str, tuple[RunSpec, bool]] = {}  # settings -> the run that computes them, and whether it resumes
    for spec in runs:
        state = run_state(spec)
        key = settings_key(spec.config)
        if state == "finished":
            skipped.append(RunResult(spec, "skipped", 0.0))
        elif key in finished or key in to_train:
            twins.setdefault(key, []).append(spec)
        else:
            to_train[key] = (spec, state == "interrupted")
    return _Sorted(skipped, finished, twins, list(to_train.values()))


def run_all(runs: list[RunSpec], workers: int = 1, backend: str = "local", ray_address: str | None = None,
            trainer: str = DEFAULT_TRAINER, log: Callable[[str], None] | None = say,
            progress_every: float = 60.0) -> list[RunResult]:
    """Run every run that is not finished (in run groups); skip finished ones, resume interrupted ones."""
    log = log or (lambda _msg: None)
    if backend not in ("local", "ray"):
        raise ConfigError(f"unknown backend {backend!r}; choose 'local' or 'ray'")
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    ray = import_ray() if backend == "ray" else None  # fail before any work starts
    runs_by = _sort_runs(runs)
    todo, twins, finished = runs_by.todo, runs_by.twins, runs_by.finished
    groups = plan_groups(todo, workers)
    log(f"{len(runs)} runs: {len(runs_by.skipped)} finished already, {len(todo)} to run "
        f"({sum(r for _, r in todo)} to resume) in {len(groups)} run group(s), "
        f"{sum(len(v) for v in twins.values())} to copy from a run of the same settings, on {backend} with "
        f"{workers} worker(s)")
    results = runs_by.skipped + _copy_twins(twins, finished, log)
    if not groups:
        return results
    for group in groups:
        for spec in group.runs:
            spec.out.parent.mkdir(parents=True, exist_ok=True)
    progress, threads, t0 = Progress(groups, log, progress_every), 1, time.perf_counter()
    if backend == "local":
        done = run_local(groups, workers, trainer, threads, progress)
    else:
        done = run_ray(ray, groups, workers, ray_address, trainer, threads, progress)
    for group, (seconds, error) in done:
        for spec in group.runs:
            results.append(RunResult(spec, outcome_status(group, error), seconds, error))
            if not error:
                finished.setdefault(settings_key(spec.config), spec.out)
    log(f"ran {len(todo)} runs in {len(groups)} group(s) in {time.perf_counter() - t0:.1f}s")
    results += _copy_twins(twins, finished, log)
    for specs in twins.values():  # their twin failed
        for spec in specs:
            results.append(RunResult(spec, "failed", 0.0, "the run of the same settings it copies failed"))
            log(f"  {spec.label}: failed (the run of the same settings it copies failed)")
    return results


def _copy_twins(twins: dict[str, list[RunSpec]], finished: dict[str, Path],
                log: Callable[[str], None]) -> list[RunResult]:
    """Copy a finished run to each of its twins (and forget them); twins whose run failed fail too."""
    out = []
    for key in list(twins):
        src = finished.get(key)
        if src is None:
            continue
        for spec in twins.pop(key):
            copy_run(src, spec)
            out.append(RunResult(spec, "copied", 0.0))
            log(f"  {spec.label}: copied from {src}")
    return out


def reproduce(figure: str, budget: str, out: str | Path, seeds: int | None = None, workers: int = 1,
              backend: str = "local", ray_address: str | None = None, trainer: str = DEFAULT_TRAINER,
              log: Callable[[str], None] | None = say, device: str = "cpu",
              variants: Iterable[str] | None = None) -> list[RunResult]:
    """Run (or finish) a figure's experiments, or every figure's with ``figure='all'``; ``device`` is where
    every run trains (not part of what a run computes: a run may resume on another device). ``variants``
    names some of one figure's variants, to run only theirs (e.g. more seeds where a test needs them)."""
    if budget not in BUDGETS:
        raise ConfigError(f"unknown budget {budget!r}; choose one of: {', '.join(BUDGETS)}")
    try:
        figs = figures_for(figure)
    except KeyError as err:
        raise ConfigError(str(err.args[0])) from None
    b = BUDGETS[budget]
    if workers < 1:  # before anything is written
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if variants is not None and len(figs) != 1:
        raise ConfigError(f"--variants names the variants of one figure; run `reproduce FIGURE --variants ...` "
                          f"for each figure instead of {figure!r}")
    check_device(device)  # the one device check (devices.py)
    runs = expand(figs, b, seeds, out, device, variants)
    prey = prey_specs(runs, b, out, device)
    for spec in prey + runs:
        run_state(spec)  # refuse a results tree of another budget before touching anything
    for fig in figs:
        write_manifest(Path(out) / fig.name, fig, b, seeds_of(fig, b, seeds), chosen_variants(fig, variants))
    results = train_prey(prey, workers=workers, backend=backend, ray_address=ray_address, log=log)
    if any(r.status == "failed" for r in results):
        return results  # the figures' runs need their prey
    return results + run_all(runs, workers=workers, backend=backend, ray_address=ray_address, trainer=trainer,
                             log=log)


def train_prey(prey: list[RunSpec], workers: int = 1, backend: str = "local", ray_address: str | None = None,
               log: Callable[[str], None] | None = say) -> list[RunResult]:
    """Train the shared prey that are missing (each then exported and checked), before any figure run."""
    log = log or (lambda _msg: None)
    todo = [spec for spec in prey if not artifact_complete(spec.out)]
    if not todo:
        return []
    log(f"shared prey: {len(todo)} of {len(prey)} to train (against scripted greedy predators) and check "
        f"(a prey run that finished is only checked)")
    results = run_all(todo, workers=workers, backend=backend, ray_address=ray_address, trainer=PREY_TRAINER, log=log)
    for r in results:
        if r.status != "failed" and not artifact_complete(r.spec.out):  # trained earlier, then stopped before its check
            finish_artifact(r.spec.out)
    for spec in todo:
        check = read_check(spec.out)
        if check is not None and not check["worth_hunting"]:
            log(f"  warning: {spec.label}: greedy predators score more against these prey than against random "
                f"prey (see {spec.out / 'check.json'})")
    return results


if __name__ == "__main__":  # pragma: no cover
    sys.exit("use `pursuit-marl reproduce`")
