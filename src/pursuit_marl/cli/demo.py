"""The demo's run, its description and its plot: a distributed duelling DQN team learns, for a few minutes on
two CPU cores, to out-hunt the scripted greedy team, in a small world where that shows within minutes.

``pursuit-marl demo`` (and ``make demo``) plays it: :func:`pursuit_marl.cli.play.run_demo`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..training.config import TrainConfig
from ..training.metrics import read_metrics

#: The demo's world and schedule. An 8x8 world, 3 predators, one prey moving at random, 100-step games;
#: two predators hitting the prey at once capture it (it reappears elsewhere). Greedy predators score
#: well here (about 8 captures a game), so beating them takes teamwork: attacking together (graded
#: reward: +k to each of k attackers) rather than one at a time. The length was chosen by measuring
#: (docs/benchmarks.md, "The demo"): shorter runs end below the greedy team.
DEMO_CONFIG = TrainConfig(
    preset="paper-15x15-4v1",
    env={"height": 8, "width": 8, "num_predators": 3, "max_steps": 100, "capture_threshold": 2},
    prey="random", episodes=300, num_envs=8, updates_per_episode=40, eps_points=((0, 1.0), (100, 0.1), (250, 0.02)),
    eps_scale=False, checkpoint_every=50,
    learner=dict(batch_size=128, lr=1e-3, hidden=(128, 128), target_update=100, replay_capacity=100_000),
)
EVAL_GAMES = 100
EVAL_SEED = 12345


def describe_demo(config: TrainConfig = DEMO_CONFIG) -> str:
    w = config.world()
    return (
        f"Train the paper's distributed duelling DQN for {config.episodes} episodes (each {config.num_envs} games "
        f"played at once; about 3 minutes on two CPU cores) with {w.num_predators} predators against "
        f"{w.num_prey} randomly moving prey on an {w.height}x{w.width} grid ({w.max_steps}-step games; "
        f"{w.capture_threshold} predators attacking at once capture), then play it beside the scripted greedy and "
        f"random predators on the same {EVAL_GAMES} seeds. Writes a table (evaluation.json), a plot "
        "(demo.png: learning curve and comparison with 95% confidence intervals) and GIFs of the greedy and the "
        "learned team."
    )


def plot_demo(run_dir: Path | None, evaluation: dict | None, out: Path) -> Path:
    """Left: team return per training episode (raw and smoothed) with the evaluated teams as lines.
    Right: the evaluated teams' team return per game with 95% confidence intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ("learned", "greedy", "random")
    labels = {"learned": "learned team", "greedy": "scripted greedy", "random": "random"}
    colours = {"learned": "C0", "greedy": "C2", "random": "C3"}
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4), gridspec_kw={"width_ratios": [2, 1]})
    if run_dir is not None:
        m = read_metrics(run_dir / "metrics.csv")
        ep, ret = m["episode"], m["team_return"]
        k = max(1, len(ret) // 20)
        smooth = np.convolve(ret, np.ones(k) / k, mode="valid")
        ax.plot(ep, ret, alpha=0.25, color="C0")
        ax.plot(ep[k - 1:], smooth, color="C0", label="learning (epsilon-greedy play)")
    if evaluation:
        for name in names:
            ax.axhline(evaluation[name]["team_return_mean"], ls="--", color=colours[name],
                       label=f"{labels[name]} (evaluation)")
        means = [evaluation[n]["team_return_mean"] for n in names]
        err = np.array([[m - evaluation[n]["team_return_ci95"][0], evaluation[n]["team_return_ci95"][1] - m]
                        for n, m in zip(names, means)]).T
        bars = bx.bar([labels[n].replace(" ", "\n") for n in names], means, yerr=err, capsize=6,
                      color=[colours[n] for n in names])
        bx.bar_label(bars, [f"{m:.1f}" for m in means], padding=8, fontsize=8)
        bx.set_ylim(0, 1.15 * max(evaluation[n]["team_return_ci95"][1] for n in names))
        bx.set_title(f"{evaluation['games']} games, same seeds (95% CI)", fontsize=9)
    ax.set_xlabel("Training episode")
    ax.set_ylabel("Total reward of predators per game")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    bx.set_ylabel("Total reward of predators per game")
    bx.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
