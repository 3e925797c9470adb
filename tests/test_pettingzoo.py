"""The PettingZoo adapter passes PettingZoo's own API, seed and render tests."""

import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test, render_test
from pettingzoo.utils import parallel_to_aec

import pursuit_marl
from pursuit_marl import ConfigError


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(preset_or_config="paper-15x15-4v1", max_steps=60),
        dict(preset_or_config="paper-20x20-8v2-2x2", max_steps=40, prey_policy="random"),
        dict(preset_or_config="paper-15x15-4v1", max_steps=60, learning_prey=True, respawn_prey=False,
             capture_threshold=1),
    ],
)
def test_parallel_api(kwargs):
    env = pursuit_marl.parallel_env(**kwargs)
    parallel_api_test(env, num_cycles=100)


def test_parallel_seed():
    parallel_seed_test(lambda: pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=50))
    parallel_seed_test(lambda: pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=50, learning_prey=True))


def test_episode_runs_to_truncation_and_spaces_are_stable():
    env = pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=25, render_mode="rgb_array")
    obs, infos = env.reset(seed=3)
    assert env.observation_space("predator_0") is env.observation_space("predator_0")
    assert set(obs) == {f"predator_{i}" for i in range(4)}
    assert obs["predator_0"]["view"].shape == (4, 7, 7)
    steps = 0
    while env.agents:
        obs, rew, term, trunc, info = env.step({a: env.action_space(a).sample() for a in env.agents})
        steps += 1
        frame = env.render()
    assert steps == 25 and all(trunc.values())
    assert frame.shape[2] == 3 and frame.dtype == np.uint8


def test_learning_prey_leave_when_captured_without_respawn():
    # capture threshold 1 and prey standing still next to greedy attacks is hard to script here, so
    # check the bookkeeping directly: a prey that is terminated is no longer an agent.
    env = pursuit_marl.parallel_env("paper-15x15-4v1", learning_prey=True, respawn_prey=False,
                                    capture_threshold=1, max_steps=400, height=5, width=5)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(400):
        if not env.agents:
            break
        acts = {a: int(rng.integers(9, 17)) if a.startswith("predator") else 0 for a in env.agents}
        obs, rew, term, trunc, info = env.step(acts)
        for a, t in term.items():
            if t:
                assert a not in env.agents
    assert not env.agents  # the single prey was captured (terminated) or time ran out


def test_bad_arguments_are_clear():
    with pytest.raises(ConfigError, match="prey_policy"):
        pursuit_marl.parallel_env("paper-15x15-4v1", prey_policy="smart")
    with pytest.raises(ConfigError, match="unknown preset"):
        pursuit_marl.parallel_env("paper-99x99")
    with pytest.raises(ConfigError, match="num_obstacles"):
        pursuit_marl.parallel_env("paper-15x15-4v1", num_obstacles=-1)
    with pytest.raises(ConfigError, match="render_mode='ansi' is invalid: use None, 'human'"):
        pursuit_marl.parallel_env("paper-15x15-4v1", render_mode="ansi")


# ---------------------------------------------------------------------- actions checked as PettingZoo envs do
def _ready(**kw):
    env = pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=30, **kw)
    env.reset(seed=1)
    return env


@pytest.mark.parametrize("value, shown", [
    (np.float64(3.7), r"3\.7"), (2.5, r"2\.5"), ("3", "'3'"), (None, "None"), (np.array([3]), r"array\(\[3\]\)"),
    (17, "17"), (-1, "-1"), (np.int64(99), "99"),
])
def test_bad_action_names_the_agent_and_the_value(value, shown):
    env = _ready()
    before = env.state().copy()
    acts = {a: 0 for a in env.agents}
    acts["predator_2"] = value
    with pytest.raises(ValueError, match=rf"action for agent 'predator_2' is [^;]*{shown}[^;]*; it must be an integer in 0\.\.16"):
        env.step(acts)
    assert np.array_equal(env.state(), before) and int(env.world.step_count[0]) == 0  # nothing was played


def test_good_actions_of_every_integer_kind_are_taken():
    env = _ready()
    kinds = [3, np.int64(3), np.int32(3), np.array(3), np.uint8(3)]
    env.step({a: kinds[i % len(kinds)] for i, a in enumerate(env.agents)})
    assert int(env.world.step_count[0]) == 1


def test_missing_live_agent_and_unknown_agent_are_errors():
    env = _ready()
    with pytest.raises(ValueError, match=r"no action for agent\(s\) \['predator_3'\]"):
        env.step({a: 0 for a in env.agents if a != "predator_3"})
    with pytest.raises(ValueError, match=r"unknown agent\(s\) \['prey_0'\]"):  # prey are scripted here
        env.step({**{a: 0 for a in env.agents}, "prey_0": 1})
    with pytest.raises(ValueError, match="dict of actions"):
        env.step([0, 0, 0, 0])


def test_step_before_reset_and_after_the_end_say_what_to_do():
    env = pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=2)
    with pytest.raises(RuntimeError, match=r"before reset\(\); call reset\(\) first"):
        env.step({"predator_0": 0})
    env.reset(seed=0)
    for _ in range(2):
        env.step({a: 0 for a in env.agents})
    assert env.agents == []
    with pytest.raises(RuntimeError, match=r"finished episode .* call reset\(\)"):
        env.step({})


def test_actions_of_agents_that_have_left_are_ignored():
    """Two prey, no respawn: once one is captured it leaves the agents while the game goes on; an action
    still given for it changes nothing (two worlds stepped alike, one told the departed prey's action)."""
    kw = dict(learning_prey=True, respawn_prey=False, capture_threshold=1, num_prey=2, max_steps=60, height=5,
              width=5)
    told, plain = (pursuit_marl.parallel_env("paper-15x15-4v1", **kw) for _ in range(2))
    for seed in range(20):
        told.reset(seed=seed)
        plain.reset(seed=seed)
        rng = np.random.default_rng(seed)
        left = None
        for _ in range(60):
            gone = [p for p in ("prey_0", "prey_1") if p not in told.agents]
            if len(gone) == 1 and told.agents:
                left = gone[0]
                break
            if not told.agents:
                break
            actions = {a: int(rng.integers(9, 17)) if a.startswith("predator") else 0 for a in told.agents}
            told.step(actions)
            plain.step(actions)
        if left is None:
            continue
        actions = {a: 0 for a in plain.agents}
        a = told.step({**actions, left: 3})
        b = plain.step(actions)
        for x, y in zip(a, b):  # observations, rewards, terminations, truncations, infos
            assert set(x) == set(y) and left not in x
        for agent in a[0]:
            assert np.array_equal(a[0][agent]["view"], b[0][agent]["view"]) and a[1][agent] == b[1][agent]
        return
    pytest.fail("no seed left one of two prey captured while the game went on")


# ---------------------------------------------------------------------- flat observations
def test_flat_obs_is_the_view_then_the_features_as_float32():
    flat = pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=20, flat_obs=True)
    plain = pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=20)
    space = flat.observation_space("predator_0")
    assert space.dtype == np.float32 and space.shape == (4 * 7 * 7 + plain.config.feature_size("predator"),)
    fo, _ = flat.reset(seed=4)
    po, _ = plain.reset(seed=4)
    for _ in range(5):
        for a in po:
            want = np.concatenate([po[a]["view"].reshape(-1).astype(np.float32), po[a]["features"]])
            assert fo[a].dtype == np.float32 and np.array_equal(fo[a], want)
            assert space.contains(fo[a])
        acts = {a: (i * 5) % 17 for i, a in enumerate(flat.agents)}
        fo, *_ = flat.step(acts)
        po, *_ = plain.step(acts)


def test_flat_obs_passes_the_parallel_api_test():
    parallel_api_test(pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=40, flat_obs=True, learning_prey=True),
                      num_cycles=50)
    with pytest.raises(ConfigError, match="flat_obs"):
        pursuit_marl.parallel_env("paper-15x15-4v1", flat_obs="yes")


def test_random_prey_without_views_act_as_the_scripted_random_policy():
    import torch

    from pursuit_marl.env import PursuitConfig, PursuitEnv
    from pursuit_marl.env.policies import random_team_actions, scripted_actions

    for E in (1, 200):  # NumPy and torch worlds
        env = PursuitEnv(PursuitConfig.preset("paper-20x20-8v2"), num_envs=E, seed=2)
        obs = env.reset()
        for _ in range(3):
            fast = torch.as_tensor(random_team_actions("prey", env, 2))
            assert torch.equal(fast, scripted_actions("random", "prey", env, obs))
            obs = env.step(torch.zeros(E, 8, dtype=torch.int64), fast).obs


# ---------------------------------------------------------------------- render modes
@pytest.fixture
def no_window(monkeypatch):
    """matplotlib on its file-only backend (Agg), as on a machine without a display: the tests never open a
    window, and render_mode="human" takes the path that warns and plays on."""
    import matplotlib

    monkeypatch.setenv("MPLBACKEND", "Agg")
    before = matplotlib.get_backend()
    matplotlib.use("Agg")
    yield
    matplotlib.use(before)


def _no_window_warnings(caught):
    return [w for w in caught if "render_mode='human' shows no window" in str(w.message)]


def test_pettingzoo_render_test_passes_and_human_mode_warns_once_without_a_window(no_window):
    def env_fn(render_mode=None):
        return parallel_to_aec(pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=30, render_mode=render_mode))

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # count every warning, not Python's once per place
        render_test(env_fn)  # makes a "human" env first, then plays 5 frames in each mode of metadata
    (warning,) = _no_window_warnings(caught)  # one env rendered in "human": one warning, not one per frame
    assert "\n" not in str(warning.message) and "Agg" in str(warning.message)


def _same(a, b) -> bool:
    """Equal nested tuples / dicts of arrays and numbers (what reset and step return)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(map(_same, a, b))
    return np.array_equal(a, b)


def test_human_mode_without_a_window_plays_the_same_game_and_rgb_array_still_draws(no_window):
    human = pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=12, render_mode="human")
    frames = pursuit_marl.parallel_env("paper-15x15-4v1", max_steps=12, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert _same(human.reset(seed=4), frames.reset(seed=4))
        while human.agents:
            acts = {a: (i * 7) % 17 for i, a in enumerate(human.agents)}
            assert _same(human.step(acts), frames.step(acts))
            assert human.render() is None
            frame = frames.render()
            assert frame.dtype == np.uint8 and frame.shape == (15 * 20, 15 * 20, 3)
        human.close()
    assert len(_no_window_warnings(caught)) == 1


@pytest.mark.parametrize("backend, environ, platform, says", [
    ("agg", {}, "linux", "no display"),
    ("agg", {"DISPLAY": ":0"}, "linux", "MPLBACKEND"),
    ("module://matplotlib_inline.backend_inline", {"DISPLAY": ":0"}, "linux", "opens no windows"),
    ("TkAgg", {}, "linux", "DISPLAY and WAYLAND_DISPLAY are not set"),
    ("QtAgg", {"WAYLAND_DISPLAY": "wayland-0"}, "linux", None),
    ("TkAgg", {"DISPLAY": ":0"}, "linux", None),
    ("macosx", {}, "darwin", None),
])
def test_the_reason_no_window_opens(backend, environ, platform, says):
    from pursuit_marl.env.render import no_window_reason

    reason = no_window_reason(backend, environ, platform)
    assert reason is None if says is None else says in reason
