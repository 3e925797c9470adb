"""Playing whole episodes with any pair of team policies, for rendering and quick summaries.

A team is a :class:`~pursuit_marl.training.teams.Team`: scripted ones come from
:func:`pursuit_marl.training.teams.scripted_team`, learned ones from
:func:`pursuit_marl.training.loaded_run.load_run` (its ``predators`` and ``prey``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import numpy as np
import torch

from ..env import PursuitConfig, PursuitEnv
from ..env.render import check_render_options, render_frame, save_animation
from .rollout import play_games
from .teams import Team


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
    predators: Team,
    prey: Team,
    seed: int = 0,
    render: bool = False,
    show_views: bool = False,
    cell: int = 20,
    device: str = "cpu",
) -> EpisodeSummary:
    """Play one episode in a single world (the rollout loop of training and evaluation) on the torch
    ``device`` (where the teams' networks are); optionally collect a frame per step.

    Each step's frame shows the positions the step starts from (where its attacks are
    resolved), its attacks as lines, and a ring around each prey those attacks capture.
    """
    if render:
        check_render_options(cell=cell)
    env = PursuitEnv(config, num_envs=1, device=device, seed=seed)
    frames, capture_frames = [], []

    def draw(before, predator_actions, prey_actions, res, t, returns, captures) -> None:
        if t == 0:
            frames.append(render_frame(before, 0, cell=cell, show_views=show_views, caption="step 0"))
        step_captures = int(res.info.captures[0])
        caption = f"step {t + 1}  return {float(returns[0].sum()):.0f}  captures {int(captures[0])}"
        frames.append(render_frame(before, 0, cell=cell, show_views=show_views, predator_actions=predator_actions,
                                   captured=res.info.captured,
                                   caption=caption + ("  capture!" if step_captures else "")))
        if step_captures:
            capture_frames.append(len(frames) - 1)

    totals = play_games(env, predators, prey, [seed], epsilon=0.0, stop_when_done=True,
                        on_step=draw if render else None)
    ret = totals.returns[0]
    return EpisodeSummary(float(ret.sum()), ret.tolist(), int(totals.captures[0]), totals.hits[0].tolist(),
                          int(totals.steps[0]), frames, capture_frames)
