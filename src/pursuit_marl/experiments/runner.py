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

Backends: ``local`` runs the runs in a pool of W worker processes (spawned, one
torch thread each); ``ray`` submits each run as a Ray task (one CPU) to a local
Ray instance of W CPUs, or to an existing cluster at ``ray_address`` (whose
workers must see ``<out>``). Each run is deterministic per seed, so both
backends write the same metrics.
"""

from __future__ import annotations

import importlib
import json
import multiprocessing as mp
import shutil
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from ..errors import ConfigError
from ..training.checkpoint import write_atomic_text
from ..training.config import TrainConfig
from .specs import BUDGETS, Budget, FigureSpec, figures_for, run_config

DEFAULT_TRAINER = "pursuit_marl.training.run:train"
RAY_INSTALL_HINT = "pip install 'pursuit-marl[ray]'"

# Fields that do not change what a run computes: a differing value does not make it another run.
_COSMETIC_FIELDS = ("progress", "tensorboard", "device", "checkpoint_every")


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


def expand(figures: Iterable[FigureSpec], budget: Budget, seeds: int, out: str | Path) -> list[RunSpec]:
    """Every (figure, variant, seed) run of the given figures under a budget."""
    runs = []
    for fig in figures:
        for variant in fig.variants:
            for seed in range(seeds):
                runs.append(RunSpec(fig.name, variant.name, seed, run_config(fig, variant, budget, seed),
                                    run_dir(out, fig.name, variant.name, seed)))
    return runs


def run_state(spec: RunSpec) -> str:
    """'finished', 'interrupted' or 'new'; raises ConfigError if the directory holds another run."""
    d = spec.out
    if not (d / "config.json").exists():
        if (d / "summary.json").exists():
            raise ConfigError(f"{d} has a summary.json but no config.json; delete it to rerun")
        return "new"
    try:
        existing = json.loads((d / "config.json").read_text())
    except json.JSONDecodeError as err:
        raise ConfigError(f"{d}/config.json is not valid JSON ({err}); delete {d} to rerun") from None
    planned = spec.config.to_dict()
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
    """What a run computes, as canonical JSON: its config without the cosmetic fields, with the
    world overrides (``env``) replaced by the whole world they make (the preset and overrides
    ``{"reward_mode": "graded"}`` and ``{}`` are one world when graded is the preset's)."""
    d = {k: v for k, v in _norm(config.to_dict()).items() if k not in _COSMETIC_FIELDS and k not in ("env", "preset")}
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


def execute(config_dict: dict, out: str, resume: bool, trainer: str = DEFAULT_TRAINER) -> float:
    """Run one training run in this process (a pool worker or a Ray task); returns its seconds."""
    import torch

    torch.set_num_threads(1)
    train = load_trainer(trainer)
    t0 = time.perf_counter()
    train(TrainConfig.from_dict(config_dict), Path(out), resume=resume)
    return time.perf_counter() - t0


def _execute_safely(config_dict: dict, out: str, resume: bool, trainer: str) -> tuple[float, str | None]:
    t0 = time.perf_counter()
    try:
        return execute(config_dict, out, resume, trainer), None
    except BaseException as err:  # report, do not kill the other runs
        return time.perf_counter() - t0, f"{type(err).__name__}: {err}\n{traceback.format_exc()}"


def import_ray():
    """Import Ray, or raise BackendUnavailable with how to install it."""
    try:
        import ray  # noqa: F401
    except ImportError as err:
        raise BackendUnavailable(
            f"--backend ray needs Ray, which is not installed ({err}). Install it with: {RAY_INSTALL_HINT}"
        ) from None
    return ray


def run_all(runs: list[RunSpec], workers: int = 1, backend: str = "local", ray_address: str | None = None,
            trainer: str = DEFAULT_TRAINER, log: Callable[[str], None] | None = print) -> list[RunResult]:
    """Run every run that is not finished; skip finished ones, resume interrupted ones."""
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
    skipped = len(results)
    n_twins = sum(len(v) for v in twins.values())
    log(f"{len(runs)} runs: {skipped} finished already, {len(todo)} to run "
        f"({sum(r for _, r in todo)} to resume), {n_twins} to copy from a run of the same settings, "
        f"on {backend} with {workers} worker(s)")
    results += _copy_twins(twins, finished, log)
    if not todo:
        return results

    for spec, _ in todo:
        spec.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if backend == "local":
        done = _run_local(todo, workers, trainer)
    else:
        done = _run_ray(ray, todo, workers, ray_address, trainer)
    for (spec, resumed), (seconds, error) in done:
        status = "failed" if error else ("resumed" if resumed else "trained")
        results.append(RunResult(spec, status, seconds, error))
        log(f"  {spec.label}: {status} in {seconds:.1f}s" + (f"\n{error}" if error else ""))
        if not error:
            finished.setdefault(settings_key(spec.config), spec.out)
    log(f"ran {len(todo)} runs in {time.perf_counter() - t0:.1f}s")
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


def _run_local(todo, workers, trainer):
    if workers == 1:
        return [((spec, resumed), _execute_safely(spec.config.to_dict(), str(spec.out), resumed, trainer))
                for spec, resumed in todo]
    ctx = mp.get_context("spawn")
    out = []
    with ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=ctx) as pool:
        futures = {pool.submit(_execute_safely, spec.config.to_dict(), str(spec.out), resumed, trainer):
                   (spec, resumed) for spec, resumed in todo}
        for fut in as_completed(futures):
            out.append((futures[fut], fut.result()))
    order = {id(item[0]): i for i, item in enumerate(todo)}
    out.sort(key=lambda r: order[id(r[0][0])])
    return out


def _run_ray(ray, todo, workers, ray_address, trainer):
    started_here = False
    if not ray.is_initialized():
        if ray_address:
            ray.init(address=ray_address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started_here = True
    try:
        task = ray.remote(num_cpus=1)(_execute_safely)
        refs = [task.remote(spec.config.to_dict(), str(spec.out.resolve()), resumed, trainer)
                for spec, resumed in todo]
        return [(item, res) for item, res in zip(todo, ray.get(refs))]
    finally:
        if started_here:
            ray.shutdown()


def reproduce(figure: str, budget: str, out: str | Path, seeds: int | None = None, workers: int = 1,
              backend: str = "local", ray_address: str | None = None, trainer: str = DEFAULT_TRAINER,
              log: Callable[[str], None] | None = print) -> list[RunResult]:
    """Run (or finish) a figure's experiments, or every figure's with ``figure='all'``."""
    if budget not in BUDGETS:
        raise ConfigError(f"unknown budget {budget!r}; choose one of: {', '.join(BUDGETS)}")
    try:
        figs = figures_for(figure)
    except KeyError as err:
        raise ConfigError(str(err.args[0])) from None
    b = BUDGETS[budget]
    k = b.seeds if seeds is None else seeds
    if k < 1:
        raise ConfigError(f"--seeds must be >= 1, got {k}")
    runs = expand(figs, b, k, out)
    for spec in runs:
        run_state(spec)  # refuse a results tree of another budget before touching anything
    for fig in figs:
        _write_manifest(Path(out) / fig.name, fig, b, k)
    return run_all(runs, workers=workers, backend=backend, ray_address=ray_address, trainer=trainer, log=log)


def _write_manifest(fig_dir: Path, fig: FigureSpec, budget: Budget, seeds: int) -> None:
    """``<out>/<figure>/experiment.json``: which budget the figure was (last) asked for, for the report."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    data = {"figure": fig.name, "budget": budget.name, "seeds": seeds,
            "variants": [v.name for v in fig.variants]}
    (fig_dir / "experiment.json").write_text(json.dumps(data, indent=2) + "\n")


if __name__ == "__main__":  # pragma: no cover
    sys.exit("use `pursuit-marl reproduce`")
