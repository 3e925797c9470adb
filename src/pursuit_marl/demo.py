"""`make demo`: train a small distributed duelling DQN team for a few minutes, evaluate it
against the scripted baselines on the same seeds, plot its learning curve and render it."""

from __future__ import annotations

import json
import time
from types import SimpleNamespace
from pathlib import Path

import numpy as np

from .env.render import save_gif
from .play import play_episode
from .training.commands import cmd_evaluate
from .training.config import TrainConfig
from .training.metrics import read_metrics
from .training.policies import load_team_policies
from .training.run import train

#: A small world where learning shows within minutes on two CPU cores.
DEMO_CONFIG = TrainConfig(
    preset="paper-15x15-4v1",
    env={"height": 8, "width": 8, "num_predators": 3, "max_steps": 100, "capture_threshold": 2},
    prey="random", episodes=50, num_envs=8, updates_per_episode=40, batch_size=128, lr=1e-3, hidden=(128, 128),
    target_update=100, replay_capacity=100_000, eps_points=((0, 1.0), (25, 0.1), (45, 0.05)),
    checkpoint_every=10,
)


def plot_run(run_dir: Path, evaluation: dict | None, out: Path) -> Path:
    """Team return per episode (raw and smoothed), with the baselines' evaluation means as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = read_metrics(run_dir / "metrics.csv")
    ep, ret = m["episode"], m["team_return"]
    k = max(1, len(ret) // 20)
    smooth = np.convolve(ret, np.ones(k) / k, mode="valid")
    fig, ax = plt.subplots(figsize=(6.4, 4))
    ax.plot(ep, ret, alpha=0.3, color="C0")
    ax.plot(ep[k - 1:], smooth, color="C0", label="Distributed duelling DQN (training, epsilon-greedy)")
    if evaluation:
        for name, colour in (("learned", "C0"), ("greedy", "C2"), ("random", "C3")):
            label = {"learned": "learned team, greedy play", "greedy": "scripted greedy predators",
                     "random": "random predators"}[name]
            ax.axhline(evaluation[name]["team_return_mean"], ls="--", color=colour, label=f"{label} (evaluation)")
    ax.set_xlabel("Episode")
    ax.set_ylabel("Total reward of predators")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def run_demo(out: str | Path, seed: int = 0, episodes: int | None = None) -> dict:
    out = Path(out)
    run_dir = out / "run"
    config = DEMO_CONFIG.replace(seed=seed, episodes=episodes or DEMO_CONFIG.episodes)
    t0 = time.perf_counter()
    train(config, run_dir, resume=True)
    print(f"trained {config.episodes} episodes in {time.perf_counter() - t0:.0f} s -> {run_dir}")

    cmd_evaluate(SimpleNamespace(run=str(run_dir), episodes=100, seed=12345, prey=None, device="cpu",
                                 out=str(out / "evaluation.json")))
    evaluation = json.loads((out / "evaluation.json").read_text())
    plot = plot_run(run_dir, evaluation, out / "learning_curve.png")
    world, predators, prey = load_team_policies(run_dir)
    episode = play_episode(world, predators, prey, seed=seed, render=True, show_views=True)
    gif = save_gif(episode.frames, out / "learned_team.gif")
    print(f"learned team, one episode: {episode.describe()}")
    for name in ("learned", "greedy", "random"):
        e = evaluation[name]
        lo, hi = e["team_return_ci95"]
        print(f"  {name:8s} team return {e['team_return_mean']:7.1f}  (95% CI {lo:.1f}..{hi:.1f}), "
              f"captures/game {e['captures_per_game']:.2f}, P {e['cooperative_capability_P']:.3f}")
    print(f"wrote {plot} and {gif}")
    return evaluation
