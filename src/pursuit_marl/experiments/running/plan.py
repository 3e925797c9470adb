"""Which runs a reproduction asks for, and how they are grouped to train.

A figure's runs are (figure, variant, seed) -> one training run each, in the run directory
``<out>/<figure>/<variant>/seed<k>/`` (:func:`expand`); the shared prey they play are runs of the
same layout under ``<out>/prey/`` (:func:`prey_specs`).

Run groups: the seeds of a (figure, variant) that are to be trained are trained together,
as one run group in one process (:func:`~pursuit_marl.training.run.train_group`: one world of
S x E worlds, one ensemble of every seed's members; each seed's run directory is exactly
what the seed alone writes). How the seeds are grouped is chosen from the machine
(:func:`plan_groups`): one group per (figure, variant), split in halves while there are
fewer groups than workers, so that every worker has a group to train; the groups start
longest first, so that the last one to finish is short.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from ...errors import ConfigError
from ...training.config import TrainConfig
from ...training.prey import portable
from ..specs.shared_prey import PREY_FIGURE
from .prey_runs import prey_runs
from ..specs.figures import Budget, FigureSpec, Variant, run_config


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
                config = run_config(fig, variant, budget, seed, prey_root=portable(Path(out) / PREY_FIGURE))
                if device != config.device:
                    config = config.replace(device=device)
                runs.append(RunSpec(fig.name, variant.name, seed, config, run_dir(out, fig.name, variant.name, seed)))
    return runs


def prey_specs(runs: list[RunSpec], budget: Budget, out: str | Path, device: str = "cpu") -> list[RunSpec]:
    """The prey runs (``<out>/prey/<preset>/seed<s>``) that the given runs play or are evaluated against."""
    specs = []
    for preset, seed, config, path in prey_runs([r.config for r in runs], budget, Path(out) / PREY_FIGURE):
        config = config if device == config.device else config.replace(device=device)
        specs.append(RunSpec(PREY_FIGURE, preset, seed, config, path))
    return specs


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
