"""The training loop end to end: learning on a tiny world, determinism, checkpoints and resume."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from pursuit_marl import CheckpointError, ConfigError
from pursuit_marl.cli import main
from pursuit_marl.training.loaded_run import load_run
from pursuit_marl.training.run import train

from helpers import TINY_WORLD, assert_beats_random_predators, metrics_of_two_runs, rows, tiny_dqn_config, untimed_rows


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["distributed", "centralised"])
def test_dueling_dqn_beats_random_predators_on_a_tiny_world(tmp_path, mode):
    assert_beats_random_predators(train(tiny_dqn_config(mode=mode, seed=1), tmp_path / mode))


def test_same_seed_same_metrics(tmp_path):
    # two worlds of 20-step games and batches of 32 (not the learning settings' 8 worlds of 50 steps and
    # 128): every step still draws from the seeded streams and every update samples them, so a seed that
    # leaked anywhere would show as it does at the larger size
    cfg = tiny_dqn_config(episodes=4, updates_per_episode=5, num_envs=2, batch_size=32,
                          env=dict(TINY_WORLD, max_steps=20))
    ra, rb = metrics_of_two_runs(cfg, tmp_path)
    assert len(ra) == 4
    assert ra == rb
    c = train(cfg.replace(seed=5), tmp_path / "c")
    assert [r["team_return"] for r in rows(c)] != [r["team_return"] for r in ra] or \
        [r["loss"] for r in rows(c)] != [r["loss"] for r in ra]


def test_existing_run_is_never_overwritten(tmp_path):
    cfg = tiny_dqn_config(episodes=2, updates_per_episode=2)
    train(cfg, tmp_path / "r")
    before = (tmp_path / "r" / "metrics.csv").read_text()
    with pytest.raises(ConfigError, match="--resume"):
        train(cfg, tmp_path / "r")
    assert (tmp_path / "r" / "metrics.csv").read_text() == before
    with pytest.raises(ConfigError, match="different settings: lr"):
        train(cfg.replace(lr=0.5, episodes=4), tmp_path / "r", resume=True)


def test_resume_extends_a_finished_run(tmp_path):
    cfg = tiny_dqn_config(episodes=3, updates_per_episode=2, checkpoint_every=1)
    train(cfg, tmp_path / "r")
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert 0 < summary["cpu_time"] and 0 < summary["wall_time"]
    # Time spent before the interruption is carried over from the checkpoint, not restarted at zero.
    state_file = tmp_path / "r" / "checkpoints" / (tmp_path / "r" / "checkpoints" / "latest").read_text().strip() / "state.json"
    state = json.loads(state_file.read_text())
    assert 0 < state["cpu_time"] <= summary["cpu_time"]
    state_file.write_text(json.dumps({**state, "cpu_time": 1000.0, "wall_time": 2000.0}))
    train(cfg.replace(episodes=5), tmp_path / "r", resume=True)
    assert [int(r["episode"]) for r in rows(tmp_path / "r")] == list(range(5))
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["cpu_time"] > 1000.0 and summary["wall_time"] > 2000.0


def test_corrupt_checkpoint_is_a_clear_error(tmp_path):
    cfg = tiny_dqn_config(episodes=2, updates_per_episode=2, checkpoint_every=1)
    run = train(cfg, tmp_path / "r")
    for ckpt in (run / "checkpoints").glob("ep-*"):  # no intact one left to fall back to (tests/test_rundir.py)
        (ckpt / "tensors.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(CheckpointError, match="corrupt"):
        train(cfg.replace(episodes=3), run, resume=True)
    assert main(["evaluate", "--run", str(run), "--games", "4"]) == 2


def test_mismatched_checkpoint_is_a_clear_error(tmp_path):
    cfg = tiny_dqn_config(episodes=1, updates_per_episode=1)
    run = train(cfg, tmp_path / "r")
    other = train(cfg.replace(hidden=(32,)), tmp_path / "o")
    # graft the other run's checkpoint into this one
    import shutil
    shutil.rmtree(run / "checkpoints")
    shutil.copytree(other / "checkpoints", run / "checkpoints")
    with pytest.raises(CheckpointError, match="does not match"):
        load_run(run)


@pytest.mark.slow
def test_killed_run_resumes_without_lost_or_duplicate_episodes(tmp_path):
    run = tmp_path / "killed"
    args = ["train", "--preset", "paper-15x15-4v1", "--out", str(run), "--episodes", "30", "--num-envs", "2",
            "--updates-per-episode", "3", "--batch-size", "16", "--replay-capacity", "5000", "--hidden", "16",
            "--checkpoint-every", "3", "--no-progress", "--prey", "random"]
    for kv in ("height=7", "width=7", "num_predators=2", "num_prey=1", "capture_threshold=2", "max_steps=20"):
        args += ["--set", kv]
    code = "import sys; from pursuit_marl.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen([sys.executable, "-c", code, *args], env={**os.environ, "OMP_NUM_THREADS": "1"})
    deadline = time.time() + 120
    while time.time() < deadline:
        n = len(rows(run)) if (run / "metrics.csv").exists() else 0
        if n >= 7 and (run / "checkpoints" / "latest").exists():
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    played = len(rows(run))
    assert 0 < played < 30, "the run must be killed mid-way for this test to mean anything"
    state = json.loads((run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip() / "state.json").read_text())
    assert played - state["episode"] < 3 + 1  # lost at most the episodes since the last checkpoint (+ the one in flight)
    assert main([*args, "--resume"]) == 0
    episodes = [int(r["episode"]) for r in rows(run)]
    assert episodes == list(range(30))
    assert (run / "summary.json").exists()


def test_train_cli_options_and_config_file(tmp_path, capsys):
    cfg_file = tmp_path / "run.json"
    cfg_file.write_text(json.dumps({"episodes": 2, "updates_per_episode": 1, "batch_size": 8, "replay_capacity": 4000,
                                    "hidden": [8], "progress": False, "env": TINY_WORLD, "preset": "paper-15x15-4v1"}))
    out = tmp_path / "r"
    assert main(["train", "--config", str(cfg_file), "--out", str(out), "--lr", "0.003", "--grad-clip", "5",
                 "--eps-points", "0:1,1:0.5"]) == 0
    saved = json.loads((out / "config.json").read_text())
    assert saved["lr"] == 0.003 and saved["grad_clip"] == 5.0 and saved["episodes"] == 2
    assert saved["eps_points"] == [[0, 1.0], [1, 0.5]] and saved["env"]["height"] == 7
    assert [float(r["epsilon"]) for r in rows(out)] == [1.0, 0.5]
    assert main(["train", "--out", str(tmp_path / "bad"), "--gamma", "2"]) == 2
    assert "gamma" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path / "bad2"), "--config", str(tmp_path / "missing.json")]) == 2


def test_evaluate_writes_json_with_baselines(tmp_path, capsys):
    run = train(tiny_dqn_config(episodes=1, updates_per_episode=1), tmp_path / "r")
    assert main(["evaluate", "--run", str(run), "--games", "6"]) == 0
    result = json.loads((run / "evaluation.json").read_text())
    for team in ("learned", "greedy", "random"):
        s = result[team]
        assert s["games"] == 6
        lo, hi = s["team_return_ci95"]
        assert lo <= s["team_return_mean"] <= hi
        assert len(s["contribution_shares"]) == 2 and s["cooperative_capability_P"] >= 0
    assert main(["render", "--run", str(run), "--out", str(tmp_path / "ep.gif")]) == 0
    assert (tmp_path / "ep.gif").stat().st_size > 0


def test_evaluate_replays_the_evaluation_policy_the_run_records(tmp_path, capsys):
    """A run trained with --eval-epsilon is judged that way by default: its evaluations in eval.csv and
    `evaluate --run`, whose games are those of the loaded team playing that epsilon; --eval-epsilon overrides it."""
    from pursuit_marl.training.evaluation import play_team

    cfg = tiny_dqn_config(episodes=2, num_envs=2, updates_per_episode=2, eval_points=1, eval_games=16)
    run = train(cfg.replace(eval_epsilon=0.5), tmp_path / "explores")
    greedy_run = train(cfg, tmp_path / "greedy")
    assert main(["evaluate", "--run", str(run), "--games", "16"]) == 0
    assert "playing epsilon 0.5" in capsys.readouterr().out.splitlines()[0]
    recorded = json.loads((run / "evaluation.json").read_text())
    assert recorded["eval_epsilon"] == 0.5
    for epsilon in (None, 0.0):  # the run's own policy, and greedy play asked for
        loaded = load_run(run, 16, epsilon=epsilon)
        assert loaded.predators.play_epsilon == (0.5 if epsilon is None else 0.0)
        played = play_team(loaded.world, "learned", loaded.predators, loaded.prey, 16, 12345)
        if epsilon is None:
            assert list(played.returns) == recorded["comparisons"]["learned_vs_greedy"]["a"]["returns"]
        else:
            assert main(["evaluate", "--run", str(run), "--games", "16", "--eval-epsilon", "0",
                         "--json", str(tmp_path / "greedy.json")]) == 0
            asked = json.loads((tmp_path / "greedy.json").read_text())
            assert asked["eval_epsilon"] == 0.0
            assert list(played.returns) == asked["comparisons"]["learned_vs_greedy"]["a"]["returns"]
    # asking for another policy leaves the run's own evaluation.json as it was
    assert json.loads((run / "evaluation.json").read_text()) == recorded
    # training is the same with either evaluation policy; its evaluations are not
    assert untimed_rows(run) == untimed_rows(greedy_run)
    assert (run / "eval.csv").read_text() != (greedy_run / "eval.csv").read_text()
    with pytest.raises(ConfigError, match="eval_epsilon"):
        tiny_dqn_config(eval_epsilon=1.5)
    assert main(["evaluate", "--run", str(run), "--eval-epsilon", "2"]) == 2
    assert "--eval-epsilon must be in [0, 1]" in capsys.readouterr().err


def test_a_frozen_team_plays_its_evaluation_epsilon():
    """Frozen, a learning team acts greedily at play_epsilon 0 whatever epsilon the loop passes, and at random at
    play_epsilon 1."""
    from pursuit_marl.env import NUM_PREDATOR_ACTIONS, PursuitEnv
    from pursuit_marl.training.teams import LearningTeam, make_learner

    cfg = tiny_dqn_config()
    world = cfg.world()
    env = PursuitEnv(world, num_envs=256, seed=0)
    obs = env.reset()
    team = LearningTeam("predator", make_learner(cfg.algo, cfg.learner_config(), world, "predator", "cpu", [0], 256,
                                                 for_play=True), cfg)
    team.frozen = True
    greedy = team.learner.act(obs.predator_view, obs.predator_features, 0.0)
    assert torch.equal(team.act(env, obs, 1.0, None), greedy)
    team.play_epsilon = 1.0
    explored = team.act(env, obs, 0.0, None)
    assert len(explored.unique()) == NUM_PREDATOR_ACTIONS and not torch.equal(explored, greedy)


@pytest.mark.parametrize("algo", ["dueling_dqn", "drqn"])
def test_centralised_with_global_state_trains_resumes_and_evaluates(tmp_path, algo):
    recurrent = dict(seq_len=4, burn_in=2) if algo == "drqn" else {}
    cfg = tiny_dqn_config(mode="centralised", global_state=True, algo=algo, episodes=2, updates_per_episode=2,
                          batch_size=8, checkpoint_every=1, **recurrent)
    run = train(cfg, tmp_path / "c")
    train(cfg.replace(episodes=3), run, resume=True)
    assert [int(r["episode"]) for r in rows(run)] == [0, 1, 2]
    assert main(["evaluate", "--run", str(run), "--games", "3"]) == 0
