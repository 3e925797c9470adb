"""`make demo`: a distributed duelling DQN team learns, for a few minutes on two CPU cores, to
out-hunt the scripted greedy team, in a small world where that shows within minutes.

The demo plays the scripted teams (a GIF of the greedy team's captures), trains the
team, evaluates it beside the greedy and random teams on the same 100 seeds (the table
``evaluate`` prints), draws its learning curve and the comparison with 95% confidence
intervals, and renders an episode of the learned team.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .play import play_episode
from .training.config import TrainConfig
from .training.metrics import read_metrics
from .training.teams import scripted_team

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


def run_demo(out: str | Path, seed: int = 0, episodes: int | None = None, train: bool = True) -> dict | None:
    """The whole demo; returns the evaluation (None with ``train=False``)."""
    out = Path(out)
    config = DEMO_CONFIG.replace(seed=seed, episodes=episodes or DEMO_CONFIG.episodes)
    world = config.world()
    print(f"demo world: {world.height}x{world.width}, {world.num_predators} predators, {world.num_prey} random prey, "
          f"{world.max_steps}-step games, {world.capture_threshold} attackers capture")
    for name in ("greedy", "random"):
        episode = play_episode(world, scripted_team(name, "predator", world), scripted_team(config.prey, "prey", world),
                               seed=seed, render=name == "greedy", show_views=True)
        print(f"  scripted {name} predators, one game: {episode.describe()}")
        if episode.frames:
            print(f"  wrote {episode.save(out / 'greedy_team.gif')}")
    if not train:
        return None

    from .training.commands import cmd_evaluate, parse_evaluate
    from .training.trained import load_run
    from .training.rundir import is_finished
    from .training.run import train as train_run

    run_dir = out / "run"
    t0 = time.perf_counter()
    already = is_finished(run_dir, config)
    train_run(config, run_dir, resume=(run_dir / "config.json").exists())
    summary = json.loads((run_dir / "summary.json").read_text())
    if already:  # a rerun: nothing was trained now
        print(f"trained already: {summary['episodes']} episodes in {run_dir} (the run's CPU time when it was "
              f"trained: {summary['cpu_time']:.0f} s; delete it to train again)")
    else:
        print(f"trained {config.episodes} episodes in {time.perf_counter() - t0:.0f} s "
              f"(the run's CPU time: {summary['cpu_time']:.0f} s) -> {run_dir}")

    # the table `evaluate` prints, through its own options (so the demo's evaluation is the command's)
    cmd_evaluate(parse_evaluate(["--run", str(run_dir), "--games", str(EVAL_GAMES), "--seed", str(EVAL_SEED),
                                 "--json", str(out / "evaluation.json")]))
    evaluation = json.loads((out / "evaluation.json").read_text())
    plot = plot_demo(run_dir, evaluation, out / "demo.png")
    run = load_run(run_dir)
    episode = play_episode(run.world, run.predators, run.prey, seed=seed, render=True, show_views=True)
    print(f"  learned team, one game: {episode.describe()}")
    print(f"wrote {plot} and {episode.save(out / 'learned_team.gif')}")
    return evaluation
