"""`pursuit-marl render` and `pursuit-marl demo`: the commands that play games to watch (their options:
parser.py; the demo's settings, description and plot: demo.py)."""

from __future__ import annotations

import json
import time
from pathlib import Path

from .demo import DEMO_CONFIG, EVAL_GAMES, EVAL_SEED, plot_demo


def cmd_render(args) -> int:
    from ..devices import check_device
    from ..env.render import check_render_options
    from ..training.play import play_episode
    from ..training.capture_team import scripted
    from .options import run_world_from_args, world_from_args

    check_render_options(args.out, args.fps, args.cell)  # before the episode is played
    check_device(args.device)
    if args.run:
        from ..training.loaded_run import load_run

        scripted = {side: name for side, name in (("predator", args.predators), ("prey", args.prey)) if name}
        run = load_run(args.run, games=1, device=args.device, world=run_world_from_args(args), scripted=scripted)
        world, predators, prey = run.world, run.predators, run.prey
        print(f"predators: {run.describe('predator')}; prey: {run.describe('prey')}"
              + ("" if run.own_world else "; in a world it did not train in"))
    else:
        world = world_from_args(args)
        predators = scripted(args.predators or "greedy", "predator", world)
        prey = scripted(args.prey or "flee", "prey", world)
    summary = play_episode(world, predators, prey, seed=args.seed, render=True, show_views=args.views, cell=args.cell,
                           device=args.device)
    path = summary.save(args.out, fps=args.fps)
    print(summary.describe())
    print(f"wrote {path} ({len(summary.frames)} frames)")
    return 0


def cmd_demo(args) -> int:
    import torch

    # The demo's networks are small: a second intra-op thread only adds contention (on two shared cores
    # it made training several times slower, docs/benchmarks.md), so the demo runs on one.
    torch.set_num_threads(1)
    run_demo(args.out, seed=args.seed, episodes=args.episodes, train=not args.no_train)
    return 0


def run_demo(out: str | Path, seed: int = 0, episodes: int | None = None, train: bool = True) -> dict | None:
    """The whole demo: play the scripted teams (a GIF of the greedy team's captures), train the team, evaluate it
    beside the greedy and random teams on the same seeds (the table ``evaluate`` prints), draw its learning curve
    and the comparison with 95% confidence intervals, and render an episode of the learned team. Returns the
    evaluation (None with ``train=False``)."""
    from ..training.play import play_episode
    from ..training.teams import scripted_team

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
    run_dir = out / "run"
    _train_demo_team(config, run_dir)
    evaluation = _evaluate_demo_team(run_dir, out / "evaluation.json")
    plot = plot_demo(run_dir, evaluation, out / "demo.png")
    from ..training.loaded_run import load_run

    run = load_run(run_dir)
    episode = play_episode(run.world, run.predators, run.prey, seed=seed, render=True, show_views=True)
    print(f"  learned team, one game: {episode.describe()}")
    print(f"wrote {plot} and {episode.save(out / 'learned_team.gif')}")
    return evaluation


def _train_demo_team(config, run_dir: Path) -> None:
    """Train the demo's run in ``run_dir`` (a finished one is reused, an interrupted one resumed)."""
    from ..training.rundir import is_finished
    from ..training.run import train as train_run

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


def _evaluate_demo_team(run_dir: Path, out: Path) -> dict:
    """The table ``evaluate`` prints, through its own options (so the demo's evaluation is the command's); the
    evaluation it writes to ``out``."""
    from .parser import build_parser
    from .train import cmd_evaluate

    cmd_evaluate(build_parser().parse_args(["evaluate", "--run", str(run_dir), "--games", str(EVAL_GAMES),
                                            "--seed", str(EVAL_SEED), "--json", str(out)]))
    return json.loads(out.read_text())
