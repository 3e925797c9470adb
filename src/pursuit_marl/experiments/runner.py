"""Running a figure's experiments: (figure, variant, seed) -> one training run each.

Layout: ``<out>/<figure>/<variant>/seed<k>/`` is the run directory given to
``train``. A run whose ``summary.json`` exists is finished and skipped; one
whose directory holds a ``config.json`` but no summary was interrupted and is
resumed (``train(..., resume=True)``). A directory that holds a run of another
configuration is an error (delete it or choose another ``--out``).

Runs of identical settings (the same TrainConfig up to cosmetic fields, seed included) are
trained once: figs. 4, 5, 9 and 10 share their baseline (distributed duelling DQN on
paper-20x20-8v2, graded reward, piecewise epsilon), so ``reproduce all`` trains it once per
seed and copies the finished run directory to the other figures (status ``copied``). Each
run is deterministic, so a copy is what training it again would write.

Run groups: the seeds of a (figure, variant) that are to be trained are trained together,
as one run group in one process (:func:`~pursuit_marl.training.run.train_group`: one world of
S x E worlds, one ensemble of every seed's members; each seed's run directory is exactly
what the seed alone writes). How the seeds are grouped is chosen from the machine
(:func:`plan_groups`): one group per (figure, variant), split in halves while there are
fewer groups than workers, so that every worker has a group to train; the groups start
longest first, so that the last one to finish is short.

Backends: ``local`` runs the groups in a pool of W worker processes (spawned, one
torch thread each); ``ray`` submits each group as a Ray task (one CPU) to a local
Ray instance of W CPUs, or to an existing cluster at ``ray_address`` (whose
workers must see ``<out>``). Each run is deterministic per seed, so both
backends write the same metrics.
"""

from __future__ import annotations

import importlib
import json
import math
import multiprocessing as mp
import os
import shutil
import signal
import sys
import threading
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from ..devices import check_device
from ..errors import ConfigError
from ..stopping import in_task, on_force, stop_requested, worker_signals
from ..training.checkpoint import write_atomic_text
from ..training.config import TrainConfig
from ..training.metrics import read_metrics
from ..training.prey import read_check
from .data import seeds_asked
from .prey import PREY_FIGURE, PREY_TRAINER, artifact_complete, finish_artifact, prey_runs
from .specs import BUDGETS, Budget, FigureSpec, Variant, figures_for, run_config

DEFAULT_TRAINER = "pursuit_marl.training.run:train_group"
RAY_INSTALL_HINT = "pip install 'pursuit-marl[ray]'"

# Fields that do not change what a run computes: a differing value does not make it another run. The
# prey's paths are among them: in a results tree a run's prey are the tree's prey of its world and seed
# (both in its settings), wherever the tree is (a tree moved or read from another folder is the same).
_COSMETIC_FIELDS = ("progress", "tensorboard", "device", "checkpoint_every", "prey_checkpoint", "eval_prey")


def say(message: str) -> None:
    """The runner's default log: printed and flushed at once (so a piped `reproduce` shows progress)."""
    print(message, flush=True)


class BackendUnavailable(RuntimeError):
    """The requested backend cannot be used here (e.g. Ray is not installed)."""


@dataclass(frozen=True)
class RunSpec:
    figure: str
    variant: str
    seed: int
    config: TrainConfig
    out: Path

    @property
    def label(self) -> str:
        return f"{self.figure}/{self.variant}/seed{self.seed}"


@dataclass(frozen=True)
class RunResult:
    spec: RunSpec
    status: str  # 'skipped' (already finished), 'trained', 'resumed', 'copied' (from a twin run), 'failed'
    seconds: float
    error: str | None = None


def run_dir(out: str | Path, figure: str, variant: str, seed: int) -> Path:
    return Path(out) / figure / variant / f"seed{seed}"


def seeds_of(fig: FigureSpec, budget: Budget, seeds: int | None) -> int:
    """Seeds per variant: ``seeds`` if given, else the figure's own (a sweep's, the schedule check's), else
    the budget's."""
    k = seeds if seeds is not None else (fig.seeds or budget.seeds)
    if k < 1:
        raise ConfigError(f"--seeds must be >= 1, got {k}")
    return k


def chosen_variants(fig: FigureSpec, names: Iterable[str] | None) -> list[Variant]:
    """The figure's variants named in ``names`` (in the figure's order), or all of them when ``names`` is
    None; an unknown name is a ConfigError that lists the figure's variants."""
    if names is None:
        return list(fig.variants)
    names = list(dict.fromkeys(names))
    known = {v.name for v in fig.variants}
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        what = f"{fig.name} has no variant {', '.join(map(repr, unknown))}" if unknown else "no variant given"
        raise ConfigError(f"--variants: {what}; {fig.name}'s variants are {', '.join(v.name for v in fig.variants)}")
    return [v for v in fig.variants if v.name in names]


def expand(figures: Iterable[FigureSpec], budget: Budget, seeds: int | None, out: str | Path,
           device: str = "cpu", variants: Iterable[str] | None = None) -> list[RunSpec]:
    """Every (figure, variant, seed) run of the given figures under a budget (seeds: see :func:`seeds_of`),
    of the variants named in ``variants`` only when given (:func:`chosen_variants`)."""
    runs = []
    for fig in figures:
        for variant in chosen_variants(fig, variants):
            for seed in range(seeds_of(fig, budget, seeds)):
                config = run_config(fig, variant, budget, seed, prey_root=Path(out) / PREY_FIGURE)
                if device != config.device:
                    config = config.replace(device=device)
                runs.append(RunSpec(fig.name, variant.name, seed, config, run_dir(out, fig.name, variant.name, seed)))
    return runs


def run_state(spec: RunSpec) -> str:
    """'finished', 'interrupted' or 'new'; raises ConfigError if the directory holds another run."""
    d = spec.out
    if not (d / "config.json").exists():
        if (d / "summary.json").exists():
            raise ConfigError(f"{d} has a summary.json but no config.json; delete it to rerun")
        return "new"
    try:
        existing = TrainConfig.from_dict(json.loads((d / "config.json").read_text())).resolved()
    except (json.JSONDecodeError, ConfigError) as err:
        raise ConfigError(f"{d}/config.json is not a valid run config ({err}); delete {d} to rerun") from None
    planned = spec.config.resolved()
    differing = sorted(k for k in set(existing) | set(planned)
                       if k not in _COSMETIC_FIELDS and _norm(existing.get(k)) != _norm(planned.get(k)))
    if differing:
        raise ConfigError(
            f"{d} holds a run of another configuration (differs in {', '.join(differing)}); "
            f"delete it or choose another --out")
    return "finished" if (d / "summary.json").exists() else "interrupted"


def _norm(v):
    return json.loads(json.dumps(v))


def settings_key(config: TrainConfig) -> str:
    """What a run computes, as canonical JSON: its resolved config (every learner setting filled in)
    without the cosmetic fields, with the world overrides (``env``) replaced by the whole world they
    make (the preset and overrides ``{"reward_mode": "graded"}`` and ``{}`` are one world when graded
    is the preset's)."""
    d = {k: v for k, v in _norm(config.resolved()).items() if k not in _COSMETIC_FIELDS and k not in ("env", "preset")}
    d["world"] = _norm(config.world().to_dict())
    return json.dumps(d, sort_keys=True)


def finished_runs(root: Path) -> dict[str, Path]:
    """settings -> run directory, for every finished run under a results tree (``<root>/*/*/seed*``)."""
    out: dict[str, Path] = {}
    for summary in sorted(Path(root).glob("*/*/seed*/summary.json")):
        try:
            config = TrainConfig.from_dict(json.loads((summary.parent / "config.json").read_text()))
        except (OSError, ValueError):  # no, corrupt or foreign config: not a twin of anything
            continue
        out.setdefault(settings_key(config), summary.parent)
    return out


def _copy_run(src: Path, spec: RunSpec) -> None:
    """Replace spec.out (a new or interrupted run directory) with a copy of the finished run src,
    whose config.json is then this run's own (the same settings, perhaps spelt otherwise)."""
    dst = spec.out
    tmp = dst.with_name(dst.name + ".copying")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(src, tmp)
    write_atomic_text(tmp / "config.json", json.dumps(spec.config.to_dict(), indent=1) + "\n")
    shutil.rmtree(dst, ignore_errors=True)
    tmp.rename(dst)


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


#: The outcome's message of a group stopped by Ctrl-C or SIGTERM: not failed, it resumes from its checkpoints.
INTERRUPTED = "interrupted"


def _execute_safely(config_dicts: list[dict], outs: list[str], resume: bool, trainer: str,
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


def _execute_in_worker(config_dicts: list[dict], outs: list[str], resume: bool, trainer: str,
                       threads: int = 1) -> tuple[float, str | None]:
    """:func:`_execute_safely` in a pool worker or a Ray task: a stop asked for by the parent (SIGTERM,
    see :mod:`~pursuit_marl.stopping`) ends the group as INTERRUPTED, and every group after it at once."""
    if stop_requested():
        return 0.0, INTERRUPTED
    t0 = time.perf_counter()
    try:
        with in_task():
            return _execute_safely(config_dicts, outs, resume, trainer, threads)
    except KeyboardInterrupt:
        return time.perf_counter() - t0, INTERRUPTED


def import_ray():
    """Import Ray, or raise BackendUnavailable with how to install it."""
    try:
        import ray  # noqa: F401
    except ImportError as err:
        raise BackendUnavailable(
            f"--backend ray needs Ray, which is not installed ({err}). Install it with: {RAY_INSTALL_HINT}"
        ) from None
    return ray


# ---------------------------------------------------------------------------- groups
@dataclass(frozen=True)
class Group:
    """Runs trained together in one process: the seeds of one (figure, variant), all new or all resumed."""

    runs: tuple[RunSpec, ...]
    resume: bool

    @property
    def label(self) -> str:
        r = self.runs[0]
        seeds = ",".join(str(x.seed) for x in self.runs)
        return f"{r.figure}/{r.variant}/seed{seeds}" if len(self.runs) == 1 else f"{r.figure}/{r.variant}/seeds {seeds}"

    @property
    def cost(self) -> float:
        """A rough relative cost, to start the long groups first: agent-steps, DRQN's thrice."""
        c = self.runs[0].config
        world = c.world()
        per_run = c.episodes * c.num_envs * world.max_steps * (world.num_predators + world.num_prey)
        return per_run * len(self.runs) * (3.0 if c.algo == "drqn" else 1.0)


def plan_groups(todo: list[tuple[RunSpec, bool]], workers: int) -> list[Group]:
    """Group the runs to train: one group per (figure, variant, resumed or new), then split the largest
    group in halves while there are fewer groups than workers (each worker gets a group); longest first."""
    by_key: dict[tuple[str, str, bool], list[RunSpec]] = {}
    for spec, resumed in todo:
        by_key.setdefault((spec.figure, spec.variant, resumed), []).append(spec)
    groups = [Group(tuple(specs), resumed) for (_, _, resumed), specs in by_key.items()]
    while len(groups) < workers and any(len(g.runs) > 1 for g in groups):
        big = max((g for g in groups if len(g.runs) > 1), key=lambda g: len(g.runs))
        half = (len(big.runs) + 1) // 2
        i = groups.index(big)
        groups[i:i + 1] = [Group(big.runs[:half], big.resume), Group(big.runs[half:], big.resume)]
    return sorted(groups, key=lambda g: -g.cost)


class _Progress:
    """k/N runs done, elapsed time and an ETA (from the episodes logged so far), flushed; and, every
    ``every`` seconds while groups train, how far each one is."""

    def __init__(self, groups: list[Group], log: Callable[[str], None], every: float = 60.0) -> None:
        self.groups, self.log, self.every = groups, log, every
        self.total_runs = sum(len(g.runs) for g in groups)
        self.done_runs = 0
        self.t0 = time.perf_counter()
        self.last = self.t0
        self.start_episodes = {id(g): self._episodes(g) for g in groups}

    @staticmethod
    def _episodes(group: Group) -> int:
        n = 0
        for spec in group.runs:
            path = spec.out / "metrics.csv"
            if path.exists():
                with open(path) as f:
                    n += max(0, sum(1 for _ in f) - 1)
        return n

    @staticmethod
    def _cpu_fraction(group: Group) -> float:
        """For runs stopped by ``cpu_minutes`` (the schedule check): the share of that CPU time spent,
        from each run's last logged ``cpu_time``; 0 for runs without a CPU budget."""
        shares = []
        for spec in group.runs:
            budget, path = spec.config.cpu_minutes, spec.out / "metrics.csv"
            try:  # the trainer may be writing the last line right now
                cpu = read_metrics(path).get("cpu_time") if budget is not None and path.exists() else None
            except (TypeError, ValueError):
                cpu = None
            done = cpu is not None and len(cpu) and math.isfinite(cpu[-1])
            shares.append(min(1.0, float(cpu[-1]) / (60.0 * budget)) if done else 0.0)
        return sum(shares) / len(shares) if shares else 0.0

    def _fraction(self) -> float:
        """The fraction of this call's work done, each group weighted by its cost: episodes played of
        those planned, or the CPU time spent of a CPU budget where that is further along."""
        total = sum(g.cost for g in self.groups) or 1.0
        done = 0.0
        for g in self.groups:
            planned = sum(s.config.episodes for s in g.runs) - self.start_episodes[id(g)]
            played = self._episodes(g) - self.start_episodes[id(g)]
            by_episodes = min(1.0, played / planned) if planned > 0 else 1.0
            done += g.cost * max(by_episodes, self._cpu_fraction(g))
        return done / total

    def _clock(self) -> str:
        elapsed = time.perf_counter() - self.t0
        frac = self._fraction()
        eta = f", ETA {_hms(elapsed * (1 - frac) / frac)}" if 0 < frac < 1 else ""
        return f"{self.done_runs}/{self.total_runs} runs done, {_hms(elapsed)} elapsed{eta}"

    def finished(self, group: Group, status: str, seconds: float) -> None:
        self.done_runs += len(group.runs)
        self.log(f"  [{self._clock()}] {group.label}: {status} in {seconds:.1f}s")

    def tick(self, running: Iterable[Group]) -> None:
        now = time.perf_counter()
        if now - self.last < self.every:
            return
        self.last = now
        parts = []
        for g in running:  # the groups a worker has started (a queued one has not written metrics.csv yet)
            if (g.runs[0].out / "metrics.csv").exists():
                parts.append(f"{g.label} at episode {self._episodes(g) // len(g.runs)}/{g.runs[0].config.episodes}")
        if parts:
            self.log(f"  [{self._clock()}] training: " + "; ".join(parts))


def _hms(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}" if seconds >= 3600 else \
        f"{seconds // 60}:{seconds % 60:02d}"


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

    results: list[RunResult] = []
    finished: dict[str, Path] = {}  # settings -> a finished run directory (of these runs, or elsewhere in their trees)
    for root in sorted({spec.out.parents[2] for spec in runs}):
        finished.update(finished_runs(root))
    twins: dict[str, list[RunSpec]] = {}  # settings -> runs to copy from the one trained (or finished)
    to_train: dict[str, tuple[RunSpec, bool]] = {}  # settings -> the run that computes them, and whether it resumes
    for spec in runs:
        state = run_state(spec)
        key = settings_key(spec.config)
        if state == "finished":
            results.append(RunResult(spec, "skipped", 0.0))
        elif key in finished or key in to_train:
            twins.setdefault(key, []).append(spec)
        else:
            to_train[key] = (spec, state == "interrupted")
    todo = list(to_train.values())
    groups = plan_groups(todo, workers)
    n_twins = sum(len(v) for v in twins.values())
    log(f"{len(runs)} runs: {len(results)} finished already, {len(todo)} to run "
        f"({sum(r for _, r in todo)} to resume) in {len(groups)} run group(s), {n_twins} to copy from a run of "
        f"the same settings, on {backend} with {workers} worker(s)")
    results += _copy_twins(twins, finished, log)
    if not groups:
        return results

    for group in groups:
        for spec in group.runs:
            spec.out.parent.mkdir(parents=True, exist_ok=True)
    progress = _Progress(groups, log, progress_every)
    t0 = time.perf_counter()
    threads = 1
    if backend == "local":
        done = _run_local(groups, workers, trainer, threads, progress)
    else:
        done = _run_ray(ray, groups, workers, ray_address, trainer, threads, progress)
    for group, (seconds, error) in done:
        for spec in group.runs:
            status = _status(group, error)
            results.append(RunResult(spec, status, seconds, error))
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
            _copy_run(src, spec)
            out.append(RunResult(spec, "copied", 0.0))
            log(f"  {spec.label}: copied from {src}")
    return out


def _group_args(group: Group, trainer: str, threads: int, resolve: bool = False) -> tuple:
    outs = [str(s.out.resolve() if resolve else s.out) for s in group.runs]
    return [s.config.to_dict() for s in group.runs], outs, group.resume, trainer, threads


def _status(group: Group, error: str | None) -> str:
    if error == INTERRUPTED:
        return INTERRUPTED
    return "failed" if error else ("resumed" if group.resume else "trained")


def _report(group: Group, outcome: tuple[float, str | None], progress: _Progress) -> None:
    seconds, error = outcome
    status = _status(group, error)
    progress.finished(group, status, seconds)
    if error and status != INTERRUPTED:
        progress.log(error)


@contextmanager
def _ticking(progress: _Progress, group: Group, poll: float = 5.0):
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


def _run_local(groups: list[Group], workers: int, trainer: str, threads: int, progress: _Progress):
    if workers == 1:  # in this process (Ctrl-C stops it at once); a thread prints the progress meanwhile
        out = []
        for g in groups:
            with _ticking(progress, g):
                outcome = _execute_safely(*_group_args(g, trainer, threads))
            _report(g, outcome, progress)
            out.append((g, outcome))
        return out
    ctx = mp.get_context("spawn")
    out = []
    pool = ProcessPoolExecutor(max_workers=min(workers, len(groups)), mp_context=ctx, initializer=worker_signals)
    processes = []  # the pool's workers, gathered when a stop begins: what it must see ended
    with on_force(lambda: _signal_all(processes, signal.SIGKILL)):
        try:
            futures = {pool.submit(_execute_in_worker, *_group_args(g, trainer, threads)): g for g in groups}
            pending = set(futures)
            while pending:
                done, pending = wait(pending, timeout=5.0, return_when=FIRST_COMPLETED)
                for fut in done:
                    _report(futures[fut], fut.result(), progress)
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
    order = {id(g): i for i, g in enumerate(groups)}
    return sorted(out, key=lambda r: order[id(r[0])])


def _signal_all(processes: list, signum: int) -> None:
    for p in processes:
        if p.is_alive():
            with suppress(OSError):  # it ended meanwhile
                os.kill(p.pid, signum)


def _run_ray(ray, groups: list[Group], workers: int, ray_address: str | None, trainer: str, threads: int,
             progress: _Progress):
    started_here = False
    if not ray.is_initialized():
        if ray_address:
            ray.init(address=ray_address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started_here = True
    refs: dict = {}
    try:
        task = ray.remote(num_cpus=threads)(_execute_in_worker)
        refs = {task.remote(*_group_args(g, trainer, threads, resolve=True)): g for g in groups}
        out, pending = [], list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1, timeout=5.0)
            for ref in ready:
                outcome = ray.get(ref)
                _report(refs[ref], outcome, progress)
                out.append((refs[ref], outcome))
            progress.tick(refs[r] for r in pending)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: stop every task (ray.shutdown below ends a local Ray)
        for ref in refs:
            with suppress(Exception):
                ray.cancel(ref, force=True)
        raise
    else:
        order = {id(g): i for i, g in enumerate(groups)}
        return sorted(out, key=lambda r: order[id(r[0])])
    finally:
        if started_here:
            ray.shutdown()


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
        _write_manifest(Path(out) / fig.name, fig, b, seeds_of(fig, b, seeds), chosen_variants(fig, variants))
    results = train_prey(prey, workers=workers, backend=backend, ray_address=ray_address, log=log)
    if any(r.status == "failed" for r in results):
        return results  # the figures' runs need their prey
    return results + run_all(runs, workers=workers, backend=backend, ray_address=ray_address, trainer=trainer,
                             log=log)


def prey_specs(runs: list[RunSpec], budget: Budget, out: str | Path, device: str = "cpu") -> list[RunSpec]:
    """The prey runs (``<out>/prey/<preset>/seed<s>``) that the given runs play or are evaluated against."""
    specs = []
    for preset, seed, config, path in prey_runs([r.config for r in runs], budget, Path(out) / PREY_FIGURE):
        config = config if device == config.device else config.replace(device=device)
        specs.append(RunSpec(PREY_FIGURE, preset, seed, config, path))
    return specs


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


def _write_manifest(fig_dir: Path, fig: FigureSpec, budget: Budget, seeds: int, variants: list[Variant]) -> None:
    """``<out>/<figure>/experiment.json``: which budget the figure was (last) asked for, for the report, and
    the seeds: one count when every variant was last asked for the same, else the count per variant (a run
    of some variants, ``--variants``, keeps what the others were asked for before)."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    path = fig_dir / "experiment.json"
    names = [v.name for v in fig.variants]
    asked = {v.name: seeds for v in variants}
    if len(variants) < len(fig.variants):
        before = seeds_asked(json.loads(path.read_text()) if path.exists() else {}, names)
        asked = {n: asked.get(n, before.get(n)) for n in names if n in asked or n in before}
    data = {"figure": fig.name, "budget": budget.name,
            "seeds": seeds if len(asked) == len(names) and set(asked.values()) == {seeds} else asked,
            "variants": names}
    write_atomic_text(path, json.dumps(data, indent=2) + "\n")


if __name__ == "__main__":  # pragma: no cover
    sys.exit("use `pursuit-marl reproduce`")
