"""The training loop: play an episode in E worlds, learn, log, checkpoint (paper Algorithm 1).

Read top to bottom, one episode is:

1. epsilon from the schedule; every world reset on the episode's seed;
2. one game in every world (:func:`~pursuit_marl.training.rollout.play_games`): each team
   acts, the world steps, learners store the step (and update during the game where their
   schedule says so);
3. the per-episode schedule: ``updates_per_episode`` batches (paper: 1000);
4. a row of ``metrics.csv``; at the run's evaluation points (and before the first episode) the
   predators play greedily on fixed games against fixed opponents (``eval.csv``,
   :class:`~pursuit_marl.training.evaluation.Evaluator`); a checkpoint every
   ``checkpoint_every`` episodes.

:func:`_train_runs` is that loop; :class:`_RunGroup` builds what the runs share (world, teams,
schedule, evaluator) and :class:`_Recorder` writes what each run keeps (rows, checkpoints, summary).

A *run group* (:func:`train_group`) trains S runs that differ only in their seed in one
process: one world of S x E worlds (run r's worlds seeded as run r alone seeds them) and
one learner per side whose members are every run's (:mod:`pursuit_marl.learners.base`).
Each run writes its own run directory, exactly what it writes when trained alone.

A run directory holds ``config.json``, ``metrics.csv``, ``eval.csv``, ``checkpoints/``,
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

from ..devices import check_device, describe_machine
from ..env import PursuitEnv
from ..errors import ConfigError
from ..learners.precision import precision_record
from .checkpoint import (check_tensors_match, drop_replay, load_latest_checkpoint, load_replay_part,
                         save_checkpoint, save_replay_part, write_atomic_text)
from .config import TrainConfig
from .evaluation import Evaluator, eval_columns
from .metrics import MetricsLog, metric_columns
from .prey import load_prey_into
from .rollout import GameTotals, play_games, updates_after_game
from .rundir import EVAL_FILE, METRICS_FILE, SUMMARY_FILE, check_resumable, holds_run, is_finished, run_directory
from .capture_team import scripted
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
    todo = []
    for c, o in zip(configs, outs):
        if resume and is_finished(o, c):
            check_resumable(c, o)  # finished: nothing to train, but a change of its settings is refused, not ignored
        else:
            todo.append(_Run(c, o))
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
    eval_cpu_offset: float = 0.0
    total_steps: int = 0
    tensors: dict = field(default_factory=dict, repr=False)
    ckpt: Path | None = None
    replay: dict = field(default_factory=dict)  # side -> [[file, rows], ...]: the checkpoint's replay chain
    machines: list = field(default_factory=list)  # the machines it trained on before (describe_machine)

    def load_checkpoint(self) -> None:
        found = load_latest_checkpoint(self.out)  # skips a corrupt latest, with a warning
        if found is None:
            if holds_run(self.out):  # episodes logged, none checkpointed
                warnings.warn(f"{self.out} has no checkpoint yet: the run starts again from episode 0 (a checkpoint "
                              f"is written every {self.config.checkpoint_every} episodes, --checkpoint-every)", stacklevel=2)
            return
        self.ckpt, self.tensors, state = found
        self.start, self.wall_offset = int(state["episode"]), float(state["wall_time"])
        self.total_steps = int(state["total_steps"])
        self.cpu_offset = float(state.get("cpu_time", 0.0))  # absent in checkpoints of older versions
        self.eval_cpu_offset = float(state.get("eval_cpu_time", 0.0))
        self.replay = state.get("replay", {})  # absent in checkpoints of older versions: memories start empty
        self.machines = list(state.get("machines", []))  # absent in checkpoints of older versions
        if state.get("replay_dropped"):
            warnings.warn(f"{self.out} finished before and its replay memory was not kept (checkpoint.drop_replay): "
                          "it goes on training with empty memories, so it is not the run one longer run would be",
                          stacklevel=2)


def _train_runs(runs: list[_Run]) -> None:
    """Train runs that all start at the same episode as one group, to the end (paper Algorithm 1)."""
    group = _RunGroup(runs)
    base, S = group.config, len(runs)
    recorders = [_Recorder(run, r, group) for r, run in enumerate(runs)]
    bar = _progress(base, group.start, S)
    with contextlib.ExitStack() as stack:
        for rec in recorders:
            stack.callback(rec.close)
        if bar is not None:
            stack.callback(bar.close)
        if group.start == 0 and group.evaluator is not None:
            group.evaluate(recorders, 0)
        done = group.start  # episodes played so far
        for episode in range(group.start, base.episodes):
            t0 = time.perf_counter()
            eps = group.schedule(episode)
            totals = play_games(group.env, group.predators, group.prey, world_seeds(group.configs, episode), eps,
                                config=base)
            for team in group.learners:
                updates_after_game(team, base)
                team.end_of_episode(episode)
            losses = _run_losses(group.learners, S)
            done, dt = episode + 1, time.perf_counter() - t0
            over_budget = any([rec.record_episode(episode, totals, eps, losses[r], dt) for r, rec in enumerate(recorders)])
            last = done == base.episodes or over_budget
            if bar is not None:
                bar.update(1)
                bar.set_postfix(eps=f"{eps:.2f}", **recorders[0].postfix(S))
            if group.evaluator is not None and (group.evaluator.due(done) or over_budget):
                group.evaluate(recorders, done)  # a run stopped by its CPU budget is evaluated where it stops
            if done % base.checkpoint_every == 0 or last:
                for rec in recorders:
                    rec.checkpoint(done)
            if over_budget:
                break
    for rec in recorders:
        rec.write_summary(done)
        drop_replay(rec.run.out)  # finished: nothing reads its replay files but a run trained further


class _RunGroup:
    """What the runs of a group share while they train: one world of S x E worlds, one team per side
    (holding every run's members), the epsilon schedule, the clocks and the evaluator."""

    def __init__(self, runs: list[_Run]):
        base = runs[0].config
        self.config, self.configs, self.start = base, [run.config for run in runs], runs[0].start
        world = self.world = base.world()
        device = torch.device(base.device)
        check_device(base.device)
        precision = base.learner_config().precision  # every learner config has one (LearnerConfig)
        self.machine = describe_machine(device) | precision_record(device, precision)
        S, E = len(runs), base.num_envs
        self.env = PursuitEnv(world, num_envs=S * E, device=device, seed=0)
        self.teams = build_teams(base, world, device, seeds=[c.seed for c in self.configs])
        self.predators, self.prey = teams_by_side(self.teams)
        if base.teacher:  # a scripted team plays some worlds, its moves stored as the learners' (config.teacher)
            self.predators.take_teacher(scripted(base.teacher, "predator", world))
        if base.prey_checkpoint:  # trained prey, frozen (the runs' own checkpoints, if any, follow)
            for r, c in enumerate(self.configs):
                load_prey_into(self.prey, c.prey_path(), r)
        self._restore(runs)
        self.learners = [t for t in self.teams if isinstance(t, LearningTeam)]
        self.schedule = epsilon_schedule(base)
        self.evaluator = None
        if base.team == "predator" and base.eval_points > 0:
            self.evaluator = Evaluator(base, world, [c.seed for c in self.configs],
                                       [c.eval_prey_path() for c in self.configs], device)
        # CPU seconds of this process (all its threads), shared equally by the group's runs: unlike wall
        # time, not inflated when a shared machine runs other work, so it is what budgets are sized by.
        self.t_start, self.cpu_start = time.perf_counter(), time.process_time()

    def _restore(self, runs: list[_Run]) -> None:
        """Load each resumed run's checkpoint into its members of every team."""
        for r, run in enumerate(runs):
            if run.ckpt is None:
                continue
            expected = {}
            for team in self.teams:
                expected.update(team.state_tensors(r))
            check_tensors_match(expected, run.tensors, run.ckpt)
            for team in self.teams:
                team.load_state_tensors(run.tensors, r)
                for rel, _rows in run.replay.get(team.side, []):  # oldest first
                    team.learner.load_replay_changes(load_replay_part(run.out, rel), r)
            run.tensors = {}

    def train_cpu(self) -> float:
        """CPU seconds per run spent training since this group started (evaluations not counted)."""
        spent = time.process_time() - self.cpu_start
        return (spent - (self.evaluator.cpu if self.evaluator else 0.0)) / len(self.configs)

    def eval_cpu(self) -> float:
        return (self.evaluator.cpu if self.evaluator else 0.0) / len(self.configs)

    def evaluate(self, recorders: list["_Recorder"], episodes_done: int) -> None:
        """Evaluate every run's predators as they are after ``episodes_done`` episodes; each run writes its rows."""
        for rec, rows in zip(recorders, self.evaluator.evaluate(self.predators, episodes_done)):
            rec.record_evaluation(rows)


class _Recorder:
    """What one run of a group writes: its metrics.csv rows, eval.csv rows, TensorBoard scalars,
    checkpoints and summary.json."""

    def __init__(self, run: _Run, index: int, group: _RunGroup):
        self.run, self.r, self.group = run, index, group
        resumed = run.ckpt is not None or run.start > 0
        n = group.world.num_predators
        self.metrics = MetricsLog(run.out / METRICS_FILE, metric_columns(n),
                                  resume_from_episode=run.start if resumed else None)
        self.evals = None
        if group.evaluator is not None:  # evaluations up to and including the checkpoint's episode are kept
            self.evals = MetricsLog(run.out / EVAL_FILE, eval_columns(n),
                                    resume_from_episode=run.start + 1 if resumed else None)
        self.writer = _tensorboard(run.out) if run.config.tensorboard else None
        self.last_row: dict = {}
        self.replay = _ReplayChains(run, index, group.learners)

    def wall(self) -> float:
        return self.run.wall_offset + time.perf_counter() - self.group.t_start

    def cpu(self) -> float:
        return self.run.cpu_offset + self.group.train_cpu()

    def record_episode(self, episode: int, totals: GameTotals, eps: float, loss: float, dt: float) -> bool:
        """Write the episode's row; returns whether the run's CPU budget is spent."""
        config, world = self.run.config, self.group.world
        self.run.total_steps += world.max_steps * config.num_envs
        row = {"episode": episode, "step": self.run.total_steps, **episode_row(totals, self.r, config.num_envs),
               "epsilon": eps, "loss": loss, "steps_per_second": world.max_steps * config.num_envs / dt,
               "wall_time": self.wall(), "cpu_time": self.cpu()}
        self.metrics.write(row)
        if self.writer is not None:
            for key in ("team_return", "captures", "epsilon", "loss", "steps_per_second"):
                if not (isinstance(row[key], float) and math.isnan(row[key])):
                    self.writer.add_scalar(f"charts/{key}", row[key], episode)
        self.last_row = row
        return config.cpu_minutes is not None and row["cpu_time"] >= 60 * config.cpu_minutes

    def record_evaluation(self, rows: list[dict]) -> None:
        for row in rows:
            self.evals.write(row)
            if self.writer is not None:
                self.writer.add_scalar(f"eval/{row['opponent']}/team_return", row["team_return"], row["episode"])

    def postfix(self, runs: int) -> dict[str, str]:
        row = self.last_row
        return dict(ret=f"{row['team_return']:.1f}", cap=f"{row['captures']:.2f}",
                    sps=f"{runs * row['steps_per_second']:.0f}")

    def checkpoint(self, episodes_done: int) -> None:
        tensors = {}
        for team in self.group.teams:
            tensors.update(team.state_tensors(self.r))
        replay = self.replay.write(episodes_done)  # before the checkpoint that lists it
        save_checkpoint(self.run.out, episodes_done, tensors, {
            "replay": replay,
            "wall_time": self.wall(), "cpu_time": self.cpu(), "eval_cpu_time": self.eval_cpu(),
            "total_steps": self.run.total_steps, "config": self.run.config.to_dict(),
            "teams": [team.describe() for team in self.group.teams],
            "group_seeds": [c.seed for c in self.group.configs], "machines": self.machines(),
        })

    def machines(self) -> list[dict]:
        """Every machine the run has trained on, in order (one unless it was resumed elsewhere)."""
        before = self.run.machines
        return before if before and before[-1] == self.group.machine else [*before, self.group.machine]

    def eval_cpu(self) -> float:
        return self.run.eval_cpu_offset + self.group.eval_cpu()

    def write_summary(self, episodes_done: int) -> None:
        config = self.run.config
        summary = {"episodes": episodes_done, "wall_time": self.wall(), "cpu_time": self.cpu(),
                   "eval_cpu_time": self.eval_cpu(), "env_steps": self.run.total_steps,
                   "group": {"seeds": [c.seed for c in self.group.configs], "cpu_time_shared_equally": True},
                   "machine": self.group.machine}
        if len(self.machines()) > 1:  # its CPU seconds were spent on several machines: they do not add up to one
            summary["machines"] = self.machines()
        if episodes_done < config.episodes:
            summary["stopped"] = f"cpu_minutes={config.cpu_minutes} reached"
        write_atomic_text(self.run.out / SUMMARY_FILE, json.dumps(summary, indent=1) + "\n")

    def close(self) -> None:
        self.metrics.close()
        if self.evals is not None:
            self.evals.close()
        if self.writer is not None:
            self.writer.close()


class _ReplayChains:
    """One run's replay memories on disk, written incrementally (see :mod:`~pursuit_marl.training.checkpoint`):
    each checkpoint adds, per learning side, the slots written since the last one; once a chain's files
    add up to twice the memory, the whole memory starts a new chain. So a checkpoint costs about what
    its episodes added, and a resume rebuilds each memory exactly (``tests/test_exact_resume.py``)."""

    def __init__(self, run: _Run, index: int, learners: list[LearningTeam]):
        self.run, self.r = run, index
        self.teams = [t for t in learners if t.learner.replay_positions(index) is not None]
        # a resumed run goes on with its checkpoint's chains, from where its memories now are
        self.chains = {t.side: [list(part) for part in run.replay.get(t.side, [])] for t in self.teams}
        self.marks = {t.side: t.learner.replay_positions(index) if self.chains[t.side] else None for t in self.teams}

    def write(self, episodes_done: int) -> dict[str, list]:
        for team in self.teams:
            side, learner = team.side, team.learner
            chain, mark = self.chains[side], self.marks[side]
            changes = learner.replay_changes(self.r, mark) if chain else None
            if changes is None or sum(rows for _, rows in chain) + len(changes["rows"]) > 2 * learner.replay_slots():
                changes, chain = learner.replay_changes(self.r, None), []  # a new chain: the whole memory
            kind = "delta" if chain else "base"
            rel = save_replay_part(self.run.out, f"{side}-ep-{episodes_done:06d}-{kind}", changes)
            self.chains[side] = chain + [[rel, len(changes["rows"])]]
            self.marks[side] = learner.replay_positions(self.r)
        return {side: [list(part) for part in chain] for side, chain in self.chains.items()}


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
