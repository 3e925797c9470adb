"""The training loop: play an episode in E worlds, learn, log, checkpoint (paper Algorithm 1).

Read top to bottom, one episode is:

1. epsilon from the schedule; every world reset on the episode's seed;
2. one game in every world (:func:`~pursuit_marl.training.rollout.play_games`): each team
   acts, the world steps, learners store the step (and update during the game where their
   schedule says so);
3. the per-episode schedule: ``updates_per_episode`` batches (paper: 1000);
4. a row of ``metrics.csv``; a checkpoint every ``checkpoint_every`` episodes.

A *run group* (:func:`train_group`) trains S runs that differ only in their seed in one
process: one world of S x E worlds (run r's worlds seeded as run r alone seeds them) and
one learner per side whose members are every run's (:mod:`pursuit_marl.learners.base`).
Each run writes its own run directory, exactly what it writes when trained alone.

A run directory holds ``config.json``, ``metrics.csv``, ``checkpoints/``,
``summary.json`` once finished, and ``tb/`` with ``--tensorboard``.
"""

from __future__ import annotations

import contextlib
import json
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import torch

from ..env import PursuitEnv
from ..errors import ConfigError
from ..learners.precision import cpu_has_native_bfloat16
from .checkpoint import check_tensors_match, load_latest_checkpoint, save_checkpoint, write_atomic_text
from .config import TrainConfig
from .metrics import MetricsLog, metric_columns
from .policies import load_prey_into
from .rollout import GameTotals, play_games, updates_after_game
from .rundir import SUMMARY_FILE, is_finished, run_directory
from .teams import LearningTeam, build_teams, epsilon_schedule, teams_by_side


def episode_seed(config: TrainConfig, episode: int) -> int:
    """Seed of world 0 in an episode; world e uses this + e. Distinct for every (seed, episode, world)."""
    return (config.seed * 1_000_003 + episode * config.num_envs) % (2**31 - config.num_envs)


def world_seeds(configs: Sequence[TrainConfig], episode: int) -> list[int]:
    """The seed of every world of a run group in an episode: run r's worlds as run r alone seeds them."""
    return [episode_seed(c, episode) + e for c in configs for e in range(c.num_envs)]


def train(config: TrainConfig, out: str | Path, resume: bool = False) -> Path:
    """Run (or resume) one training run; returns the run directory."""
    return train_group([config], [out], resume)[0]


def check_group(configs: Sequence[TrainConfig]) -> None:
    """Runs of a group must differ in their seed only (ConfigError otherwise)."""
    if not configs:
        raise ConfigError("a run group needs at least one run")
    seeds = [c.seed for c in configs]
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"the runs of a group need distinct seeds, got {seeds}")
    first = configs[0].resolved()
    for c in configs[1:]:
        other = c.resolved()
        differ = sorted(k for k in first if k != "seed" and first[k] != other[k])
        if differ:
            raise ConfigError(f"the runs of a group may differ only in their seed; seed {c.seed} differs in "
                              f"{', '.join(differ)}")


def train_group(configs: Sequence[TrainConfig], outs: Sequence[str | Path], resume: bool = False) -> list[Path]:
    """Train S runs that differ only in their seed as one run group (see the module docstring).

    ``outs[r]`` is run r's directory. With ``resume``, finished runs are skipped and every other
    run continues from its own last checkpoint; runs whose checkpoints are at different episodes
    (a group killed while writing them) are trained as separate groups, one after the other.
    """
    check_group(configs)
    if len(outs) != len(configs):
        raise ConfigError(f"give one run directory per run: {len(configs)} runs, {len(outs)} directories")
    outs = [Path(o) for o in outs]
    todo = [_Run(c, o) for c, o in zip(configs, outs) if not (resume and is_finished(o, c))]
    if not todo:
        return outs
    with contextlib.ExitStack() as stack:
        for run in todo:
            stack.enter_context(run_directory(run.config, run.out, resume))
        if resume:
            for run in todo:
                run.load_checkpoint()
        for start in sorted({run.start for run in todo}):
            _train_runs([run for run in todo if run.start == start])
    return outs


@dataclass
class _Run:
    """One run of a group: its config, directory, and where it resumes from."""

    config: TrainConfig
    out: Path
    start: int = 0
    wall_offset: float = 0.0
    cpu_offset: float = 0.0
    total_steps: int = 0
    tensors: dict = field(default_factory=dict, repr=False)
    ckpt: Path | None = None

    def load_checkpoint(self) -> None:
        found = load_latest_checkpoint(self.out)  # skips a corrupt latest, with a warning
        if found is None:
            return
        self.ckpt, self.tensors, state = found
        self.start, self.wall_offset = int(state["episode"]), float(state["wall_time"])
        self.total_steps = int(state["total_steps"])
        self.cpu_offset = float(state.get("cpu_time", 0.0))  # absent in checkpoints of older versions


def _train_runs(runs: list[_Run]) -> None:
    """Train runs that all start at the same episode as one group, to the end."""
    base = runs[0].config
    S, E = len(runs), base.num_envs
    world = base.world()
    device = torch.device(base.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError("--device cuda was asked for, but torch finds no CUDA device; use --device cpu")
    if getattr(base.learner_config(), "precision", "float32") == "bfloat16" and device.type == "cpu" \
            and cpu_has_native_bfloat16() is False:
        warnings.warn("precision='bfloat16' on a CPU without bfloat16 units (no amx_bf16 or avx512_bf16 flag): "
                      "torch emulates it, and updates will be slower than --precision float32", stacklevel=2)
    configs = [run.config for run in runs]
    env = PursuitEnv(world, num_envs=S * E, device=device, seed=0)
    teams = build_teams(base, world, device, seeds=[c.seed for c in configs])
    predators, prey = teams_by_side(teams)
    if base.prey_checkpoint:  # a trained prey team, frozen (the runs' own checkpoints, if any, follow)
        for r in range(S):
            load_prey_into(prey, base.prey_checkpoint, r)
        prey.frozen = True
    for r, run in enumerate(runs):
        if run.ckpt is not None:
            expected = {}
            for team in teams:
                expected.update(team.state_tensors(r))
            check_tensors_match(expected, run.tensors, run.ckpt)
            for team in teams:
                team.load_state_tensors(run.tensors, r)
            run.tensors = {}
    learners = [t for t in teams if isinstance(t, LearningTeam)]
    schedule = epsilon_schedule(base)
    start = runs[0].start
    logs = [MetricsLog(run.out / "metrics.csv", metric_columns(world.num_predators),
                       resume_from_episode=start if run.ckpt is not None or start > 0 else None) for run in runs]
    writers = [_tensorboard(run.out) if base.tensorboard else None for run in runs]
    bar = _progress(base, start, S)
    t_start = time.perf_counter()
    # CPU seconds of this process (all its threads), shared equally by the group's runs: unlike wall
    # time, not inflated when a shared machine runs other work, so it is what budgets are sized by.
    cpu_start = time.process_time()

    def cpu_of(run: _Run) -> float:
        return run.cpu_offset + (time.process_time() - cpu_start) / S

    done = start  # episodes played so far
    try:
        for episode in range(start, base.episodes):
            done = episode + 1
            t0 = time.perf_counter()
            eps = schedule(episode)
            totals = play_games(env, predators, prey, world_seeds(configs, episode), eps, config=base)
            for team in learners:
                updates_after_game(team, base)
                team.end_of_episode(episode)
            losses = _run_losses(learners, S)
            dt = time.perf_counter() - t0
            last = done == base.episodes
            over_budget = False
            for r, run in enumerate(runs):
                run.total_steps += world.max_steps * E
                row = {"episode": episode, "step": run.total_steps, **episode_row(totals, r, E),
                       "epsilon": eps, "loss": losses[r], "steps_per_second": world.max_steps * E / dt,
                       "wall_time": run.wall_offset + time.perf_counter() - t_start, "cpu_time": cpu_of(run)}
                logs[r].write(row)
                if writers[r] is not None:
                    for key in ("team_return", "captures", "epsilon", "loss", "steps_per_second"):
                        if not (isinstance(row[key], float) and math.isnan(row[key])):
                            writers[r].add_scalar(f"charts/{key}", row[key], episode)
                over_budget |= base.cpu_minutes is not None and row["cpu_time"] >= 60 * base.cpu_minutes
            if bar is not None:
                bar.update(1)
                bar.set_postfix(eps=f"{eps:.2f}", ret=f"{row['team_return']:.1f}", cap=f"{row['captures']:.2f}",
                                sps=f"{S * row['steps_per_second']:.0f}")
            if (episode + 1) % base.checkpoint_every == 0 or last or over_budget:
                for r, run in enumerate(runs):
                    tensors = {}
                    for team in teams:
                        tensors.update(team.state_tensors(r))
                    save_checkpoint(run.out, episode + 1, tensors, {
                        "wall_time": run.wall_offset + time.perf_counter() - t_start, "cpu_time": cpu_of(run),
                        "total_steps": run.total_steps, "config": run.config.to_dict(),
                        "teams": [team.describe() for team in teams], "group_seeds": [c.seed for c in configs],
                    })
            if over_budget:
                break
    finally:
        for log in logs:
            log.close()
        if bar is not None:
            bar.close()
        for w in writers:
            if w is not None:
                w.close()
    for run in runs:
        summary = {"episodes": done, "wall_time": run.wall_offset + time.perf_counter() - t_start,
                   "cpu_time": cpu_of(run), "env_steps": run.total_steps,
                   "group": {"seeds": [c.seed for c in configs], "cpu_time_shared_equally": True}}
        if done < base.episodes:
            summary["stopped"] = f"cpu_minutes={base.cpu_minutes} reached"
        write_atomic_text(run.out / SUMMARY_FILE, json.dumps(summary, indent=1) + "\n")


def episode_row(totals: GameTotals, run: int, worlds: int) -> dict[str, float]:
    """The metrics of run ``run``'s worlds (``worlds`` of them) in one episode: means over its worlds of
    each world's first game. Summed exactly (math.fsum), so a run's row does not depend on its group."""
    sl = slice(run * worlds, (run + 1) * worlds)
    returns = totals.returns[sl].tolist()  # (E, N)

    def mean(values) -> float:
        return math.fsum(values) / worlds

    row = {f"return_predator_{i}": mean(r[i] for r in returns) for i in range(len(returns[0]))}
    row["team_return"] = mean(math.fsum(r) for r in returns)
    row["captures"] = mean(totals.captures[sl].tolist())
    row["prey_return"] = mean(totals.prey_returns[sl].tolist())
    hits = totals.hits[sl].tolist()
    row.update({f"hits_k{k + 1}": mean(h[k] for h in hits) for k in range(8)})
    return row


def _run_losses(learners: list[LearningTeam], runs: int) -> list[float]:
    """Each run's loss of this episode: the mean over the learning teams that updated (nan if none did)."""
    per_team = [team.take_losses() for team in learners]
    out = []
    for r in range(runs):
        values = [losses[r] for losses in per_team if losses[r] is not None]
        out.append(math.fsum(values) / len(values) if values else float("nan"))
    return out


def _progress(config: TrainConfig, start: int, runs: int):
    if not config.progress:
        return None
    from tqdm import tqdm

    desc = "episodes" if runs == 1 else f"episodes ({runs} runs)"
    return tqdm(total=config.episodes, initial=start, desc=desc, unit="ep", dynamic_ncols=True)


def _tensorboard(out: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise ConfigError("--tensorboard needs the tensorboard package: pip install 'pursuit-marl[tensorboard]'") from None
    return SummaryWriter(str(out / "tb"))
