"""Playing whole episodes with any pair of team policies, for rendering and quick summaries.

A *team policy* is a callable ``(env, obs) -> actions (E, n)``; scripted ones come
from :func:`scripted_team`, learned ones from the training package.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Callable

import numpy as np
import torch

from .env import PursuitConfig, PursuitEnv
from .env.policies import scripted_actions
from .env.render import check_render_options, render_frame, save_animation

TeamPolicy = Callable[[PursuitEnv, object], torch.Tensor]


def scripted_team(name: str, team: str) -> TeamPolicy:
    """A scripted team policy ('random'/'greedy' predators, 'random'/'flee' prey) as a TeamPolicy."""
    from .env.policies import make_policy

    make_policy(name, team, PursuitConfig())  # validate the name now, not mid-episode
    return lambda env, obs: scripted_actions(name, team, env, obs)


@dataclass
class EpisodeSummary:
    team_return: float
    predator_returns: list[float]
    captures: int
    hits_by_k: list[int]
    steps: int
    frames: list[np.ndarray] = field(default_factory=list, repr=False)
    capture_frames: list[int] = field(default_factory=list)  # indices of the frames of steps that capture

    def save(self, path, fps: int = 8):
        """Save the frames as an animated GIF or PNG (by the suffix), holding each capture on screen a while."""
        return save_animation(self.frames, path, fps=fps, hold=self.capture_frames)

    def describe(self) -> str:
        hits = ", ".join(f"k={k + 1}: {n}" for k, n in enumerate(self.hits_by_k) if n)
        return (
            f"team return {self.team_return:.1f} over {self.steps} steps, captures {self.captures}, "
            f"prey hits by k predators: {hits or 'none'}"
        )


def play_episode(
    config: PursuitConfig,
    predators: TeamPolicy,
    prey: TeamPolicy,
    seed: int = 0,
    render: bool = False,
    show_views: bool = False,
    cell: int = 20,
) -> EpisodeSummary:
    """Play one episode in a single world; optionally collect a frame per step.

    Each step's frame shows the positions the step starts from (where its attacks are
    resolved), its attacks as lines, and a ring around each prey those attacks capture.
    """
    if render:
        check_render_options(cell=cell)
    env = PursuitEnv(config, num_envs=1, seed=seed)
    obs = env.reset()
    ret = torch.zeros(config.num_predators)
    hits = torch.zeros(8, dtype=torch.int64)
    captures = 0
    frames, capture_frames = [], []
    if render:
        frames.append(render_frame(env, 0, cell=cell, show_views=show_views, caption="step 0"))
    for t in range(config.max_steps):
        pa, qa = predators(env, obs), prey(env, obs)
        before = _snapshot(env) if render else None
        res = env.step(pa, qa)
        step_captures = int(res.info.captures[0])
        ret += res.predator_rewards[0].cpu()
        hits += res.info.hits_by_k[0].cpu()
        captures += step_captures
        if render:  # the totals include this step
            caption = f"step {t + 1}  return {float(ret.sum()):.0f}  captures {captures}"
            frames.append(render_frame(before, 0, cell=cell, show_views=show_views, predator_actions=pa,
                                       captured=res.info.captured, caption=caption + ("  capture!" if step_captures else "")))
            if step_captures:
                capture_frames.append(len(frames) - 1)
        obs = res.obs
        if bool(res.terminated[0] | res.truncated[0]):
            break
    return EpisodeSummary(float(ret.sum()), ret.tolist(), captures, hits.tolist(), t + 1, frames, capture_frames)


def _snapshot(env: PursuitEnv) -> SimpleNamespace:
    """What a frame is drawn from, copied before a step moves it (the step's attacks act on these positions)."""
    return SimpleNamespace(config=env.config, obstacles=env.obstacles.clone(), predator_pos=env.predator_pos.clone(),
                           prey_pos=env.prey_pos.clone(), prey_alive=env.prey_alive.clone())
