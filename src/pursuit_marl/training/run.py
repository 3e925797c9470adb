"""The training loop: play an episode in E worlds, learn, log, checkpoint (paper Algorithm 1).

Read top to bottom, one episode is:

1. epsilon from the schedule; every world reset on the episode's seed;
2. ``max_steps`` steps: each team acts (learners epsilon-greedy, scripted teams
   from the world's generator), the world steps, learners store the step
   (and, with ``learn_every``, update every k steps; on-policy learners update
   whenever their rollout is full);
3. the per-episode schedule: ``updates_per_episode`` batches (paper: 1000);
4. a row of ``metrics.csv``; a checkpoint every ``checkpoint_every`` episodes.

A run directory holds ``config.json``, ``metrics.csv``, ``checkpoints/``,
``summary.json`` once finished, and ``tb/`` with ``--tensorboard``.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from pathlib import Path

import torch

from ..env import PursuitConfig, PursuitEnv
from ..errors import CheckpointError, ConfigError
from ..learners._precision import cpu_has_native_bfloat16
from .checkpoint import check_tensors_match, load_latest_checkpoint, save_checkpoint, write_atomic_text
from .config import TrainConfig
from .metrics import MetricsLog, metric_columns
from .rundir import SUMMARY_FILE, is_finished, run_directory
from .teams import Team, build_teams, epsilon_schedule

def episode_seed(config: TrainConfig, episode: int) -> int:
    """Seed of world 0 in an episode; world e uses this + e. Distinct for every (seed, episode, world)."""
    return (config.seed * 1_000_003 + episode * config.num_envs) % (2**31 - config.num_envs)


def train(config: TrainConfig, out: str | Path, resume: bool = False) -> Path:
    """Run (or resume) training; returns the run directory."""
    out = Path(out)
    if resume and is_finished(out, config.episodes):
        return out
    with run_directory(config, out, resume):
        _train(config, out, resume)
    return out


def _train(config: TrainConfig, out: Path, resume: bool) -> None:
    world = config.world()
    device = torch.device(config.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError("--device cuda was asked for, but torch finds no CUDA device; use --device cpu")
    if config.precision == "bfloat16" and device.type == "cpu" and cpu_has_native_bfloat16() is False:
        warnings.warn("precision='bfloat16' on a CPU without bfloat16 units (no amx_bf16 or avx512_bf16 flag): "
                      "torch emulates it, and updates will be slower than --precision float32", stacklevel=2)
    env = PursuitEnv(world, num_envs=config.num_envs, device=device, seed=episode_seed(config, 0))
    teams = build_teams(config, world, device)
    env.record_final_state = any(t.wants_state for t in teams)
    schedule = epsilon_schedule(config)

    start, wall_offset, cpu_offset, total_steps = 0, 0.0, 0.0, 0
    found = load_latest_checkpoint(out) if resume else None  # skips a corrupt latest, with a warning
    if found is not None:
        ckpt, tensors, state = found
        expected = {}
        for team in teams:
            expected.update(team.state_tensors())
        check_tensors_match(expected, tensors, ckpt)
        for team in teams:
            team.load_state_tensors(tensors)
        start, wall_offset, total_steps = int(state["episode"]), float(state["wall_time"]), int(state["total_steps"])
        cpu_offset = float(state.get("cpu_time", 0.0))  # absent in checkpoints of older versions
    log = MetricsLog(out / "metrics.csv", metric_columns(world.num_predators), resume_from_episode=start if resume else None)
    writer = _tensorboard(out) if config.tensorboard else None
    bar = _progress(config, start)
    t_run = time.perf_counter() - wall_offset
    # CPU seconds of this process (all its threads): unlike wall time, not inflated when a shared
    # machine runs other work or its hypervisor steals time, so it is what budgets are sized by.
    cpu_run = time.process_time() - cpu_offset
    try:
        for episode in range(start, config.episodes):
            t0 = time.perf_counter()
            eps = schedule(episode)
            stats = play_training_episode(env, teams, world, config, episode, eps)
            total_steps += stats.pop("env_steps")
            losses = [team.end_of_episode(episode) for team in teams]
            loss = _mean([x for x in losses + [stats.pop("step_loss")] if x is not None])
            dt = time.perf_counter() - t0
            row = {
                "episode": episode, "step": total_steps, **stats, "epsilon": eps, "loss": loss,
                "steps_per_second": world.max_steps * config.num_envs / dt, "wall_time": time.perf_counter() - t_run,
            }
            log.write(row)
            if writer is not None:
                for key in ("team_return", "captures", "epsilon", "loss", "steps_per_second"):
                    if not (isinstance(row[key], float) and math.isnan(row[key])):
                        writer.add_scalar(f"charts/{key}", row[key], episode)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(eps=f"{eps:.2f}", ret=f"{row['team_return']:.1f}", cap=f"{row['captures']:.2f}",
                                sps=f"{row['steps_per_second']:.0f}")
            last = episode + 1 == config.episodes
            if (episode + 1) % config.checkpoint_every == 0 or last:
                tensors = {}
                for team in teams:
                    tensors.update(team.state_tensors())
                save_checkpoint(out, episode + 1, tensors, {
                    "wall_time": row["wall_time"], "cpu_time": time.process_time() - cpu_run,
                    "total_steps": total_steps, "config": config.to_dict(),
                    "teams": [team.describe() for team in teams],
                })
    finally:
        log.close()
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
    write_atomic_text(out / SUMMARY_FILE, json.dumps({
        "episodes": config.episodes, "wall_time": time.perf_counter() - t_run,
        "cpu_time": time.process_time() - cpu_run, "env_steps": total_steps}, indent=1) + "\n")


def play_training_episode(env: PursuitEnv, teams: list[Team], world: PursuitConfig, config: TrainConfig,
                          episode: int, eps: float) -> dict:
    """One game in each world; stats are means over worlds of each world's first game."""
    E, N = env.num_envs, world.num_predators
    obs = env.reset(seed=episode_seed(config, episode))
    for team in teams:
        team.start_episode()
    dev = env.device
    returns = torch.zeros(E, N, dtype=torch.float64, device=dev)
    captures = torch.zeros(E, dtype=torch.float64, device=dev)
    prey_return = torch.zeros(E, dtype=torch.float64, device=dev)
    hits = torch.zeros(E, 8, dtype=torch.float64, device=dev)
    playing = torch.ones(E, dtype=torch.bool, device=dev)
    step_losses = []
    predators, prey = teams_by_side(teams)
    for _ in range(world.max_steps):
        state = env.state() if any(t.wants_state for t in teams) else None
        pa = predators.act(env, obs, eps, state)
        qa = prey.act(env, obs, eps, state)
        res = env.step(pa, qa)
        next_state = env.state() if state is not None else None
        for team, actions in ((predators, pa), (prey, qa)):
            loss = team.observe(obs, actions, res, state, next_state, res.info.final_state)
            if loss is not None:
                step_losses.append(loss)
        live = playing.to(torch.float64)
        returns += res.predator_rewards.double() * live[:, None]
        captures += res.info.captures.double() * live
        prey_return += res.prey_rewards.double().sum(1) * live
        hits += res.info.hits_by_k.double() * live[:, None]
        playing &= ~(res.terminated | res.truncated)
        obs = res.obs
    row = {f"return_predator_{i}": float(v) for i, v in enumerate(returns.mean(0).tolist())}
    row["team_return"] = float(returns.sum(1).mean())
    row["captures"] = float(captures.mean())
    row["prey_return"] = float(prey_return.mean())
    row.update({f"hits_k{k + 1}": float(v) for k, v in enumerate(hits.mean(0).tolist())})
    row["env_steps"] = world.max_steps * E
    row["step_loss"] = _mean(step_losses) if step_losses else None
    return row


def teams_by_side(teams: list[Team]) -> tuple[Team, Team]:
    by = {t.side: t for t in teams}
    return by["predator"], by["prey"]


def _mean(xs) -> float:
    xs = [float(x) for x in xs]
    return sum(xs) / len(xs) if xs else float("nan")


def _progress(config: TrainConfig, start: int):
    if not config.progress:
        return None
    from tqdm import tqdm

    return tqdm(total=config.episodes, initial=start, desc="episodes", unit="ep", dynamic_ncols=True)


def _tensorboard(out: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise ConfigError("--tensorboard needs the tensorboard package: pip install 'pursuit-marl[tensorboard]'") from None
    return SummaryWriter(str(out / "tb"))
