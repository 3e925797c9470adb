"""TD targets, duelling aggregation, epsilon-greedy acting, schedules and config validation.

Targets are checked against Python loops written from the equations (NOTES items 2, 3):
    DQN    y = r + gamma * (1 - terminated) * max_a Q_target(s', a)
    double y = r + gamma * (1 - terminated) * Q_target(s', argmax_a Q_online(s', a))
"""

from __future__ import annotations

import math

import pytest
import torch

from pursuit_marl.errors import ConfigError
from pursuit_marl.learners.dqn import DQN_PRESETS, DQNConfig, DQNLearner, td_targets
from pursuit_marl.learners.networks import DuelingHead
from pursuit_marl.learners.replay import ReplayBatch
from pursuit_marl.learners.schedules import (
    ExponentialEpsilon,
    PiecewiseLinearEpsilon,
    make_epsilon_schedule,
    schedule_from_dict,
)

N, B, A, FEAT = 2, 16, 6, 5
VIEW = (4, 5, 5)


def loop_targets(reward, terminated, q_next_target, gamma, q_next_online=None):
    n, b, a = q_next_target.shape
    out = torch.zeros(n, b)
    for i in range(n):
        for j in range(b):
            qt = [float(q_next_target[i, j, k]) for k in range(a)]
            if q_next_online is None:
                best = max(qt)
            else:
                qo = [float(q_next_online[i, j, k]) for k in range(a)]
                best = qt[qo.index(max(qo))]
            out[i, j] = float(reward[i, j]) + (0.0 if bool(terminated[i, j]) else gamma * best)
    return out


def test_td_targets_match_loop():
    g = torch.Generator().manual_seed(0)
    r = torch.randn(N, B, generator=g)
    term = torch.rand(N, B, generator=g) < 0.3
    qt, qo = torch.randn(N, B, A, generator=g), torch.randn(N, B, A, generator=g)
    torch.testing.assert_close(td_targets(r, term, qt, 0.9), loop_targets(r, term, qt, 0.9))
    torch.testing.assert_close(td_targets(r, term, qt, 0.9, qo), loop_targets(r, term, qt, 0.9, qo))
    # double differs from DQN somewhere (otherwise the comparison proves little)
    assert not torch.allclose(td_targets(r, term, qt, 0.9), td_targets(r, term, qt, 0.9, qo))


def make_learner(preset, **kw):
    cfg = DQNConfig.preset(preset, batch_size=B, replay_capacity=64, hidden=(16,), gamma=0.95, **kw)
    return DQNLearner(cfg, num_agents=N, num_envs=2, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=1)


def random_batch(seed, truncated_only=False):
    g = torch.Generator().manual_seed(seed)

    def view():
        return (torch.rand(N, B, *VIEW, generator=g) < 0.5).to(torch.uint8)

    term = torch.rand(N, B, generator=g) < 0.3
    trunc = torch.rand(N, B, generator=g) < 0.3
    if truncated_only:
        term, trunc = torch.zeros_like(term), torch.ones_like(trunc)
    return ReplayBatch(view(), torch.randn(N, B, FEAT, generator=g), torch.randint(0, A, (N, B), generator=g),
                       torch.randn(N, B, generator=g), view(), torch.randn(N, B, FEAT, generator=g), term & ~trunc, trunc)


@pytest.mark.parametrize("preset", list(DQN_PRESETS))
def test_learner_targets_and_loss_follow_the_equations(preset):
    learner = make_learner(preset)
    # make target and online differ, as they do between syncs
    with torch.no_grad():
        for p in learner.target.parameters():
            p.add_(0.3 * torch.randn_like(p))
    batch = random_batch(2)
    per, q_sa, y = learner.loss(batch)
    with torch.no_grad():
        q_next_t = learner.target(batch.next_view, batch.next_features)
        q_next_o = learner.online(batch.next_view, batch.next_features)
        q = learner.online(batch.view, batch.features)
    want_y = loop_targets(batch.reward, batch.terminated, q_next_t, 0.95, q_next_o if learner.config.double else None)
    torch.testing.assert_close(y, want_y, atol=1e-5, rtol=1e-5)
    # the loss is on Q(s_t, a_t) (NOTES item 2), mean squared over the batch, per agent
    for i in range(N):
        qs = [float(q[i, j, int(batch.action[i, j])]) for j in range(B)]
        torch.testing.assert_close(q_sa[i], torch.tensor(qs), atol=1e-5, rtol=1e-5)
        want = sum((qs[j] - float(want_y[i, j])) ** 2 for j in range(B)) / B
        assert float(per[i].detach()) == pytest.approx(want, rel=1e-4)
    assert learner.config.dueling == ("dueling" in preset) and learner.config.double == ("double" in preset)
    assert learner.config.algorithm == preset


def test_truncation_bootstraps_and_termination_does_not():
    learner = make_learner("dqn")
    batch = random_batch(3, truncated_only=True)
    _, _, y = learner.loss(batch)
    with torch.no_grad():
        best = learner.target(batch.next_view, batch.next_features).max(dim=-1).values
    torch.testing.assert_close(y, batch.reward + 0.95 * best)
    batch = batch._replace(terminated=torch.ones(N, B, dtype=torch.bool), truncated=torch.zeros(N, B, dtype=torch.bool))
    _, _, y = learner.loss(batch)
    torch.testing.assert_close(y, batch.reward)


def test_huber_loss_option():
    learner = make_learner("dqn", loss="huber")
    batch = random_batch(4)
    per, q_sa, y = learner.loss(batch)
    d = (q_sa - y).abs()
    want = torch.where(d < 1, 0.5 * d**2, d - 0.5).mean(dim=1)
    torch.testing.assert_close(per, want)


@pytest.mark.parametrize("agg", ["mean", "max"])
def test_dueling_aggregation(agg):
    g = torch.Generator().manual_seed(0)
    head = DuelingHead(N, 8, A, agg=agg, generator=g).requires_grad_(False)
    h = torch.randn(N, B, 8, generator=g)
    q = head(h)
    for i in range(N):
        for j in range(B):
            v = float(h[i, j] @ head.value.weight[i][:, 0] + head.value.bias[i][0])
            adv = [float(h[i, j] @ head.advantage.weight[i][:, k] + head.advantage.bias[i][k]) for k in range(A)]
            base = sum(adv) / A if agg == "mean" else max(adv)
            want = [v + a - base for a in adv]
            torch.testing.assert_close(q[i, j], torch.tensor(want), atol=1e-5, rtol=1e-5)
    # the aggregation pins V: mean_a Q = V (eq. 10), max_a Q = V (eq. 8)
    v = head.value(h).squeeze(-1)
    pinned = q.mean(-1) if agg == "mean" else q.amax(-1)
    torch.testing.assert_close(pinned, v, atol=1e-5, rtol=1e-5)


def test_target_sync_every_target_update_updates():
    learner = make_learner("dueling_dqn", target_update=3, lr=1e-2)
    for k in range(1, 7):
        learner.update(random_batch(10 + k))
        same = all(torch.equal(a, b) for a, b in zip(learner.online.parameters(), learner.target.parameters()))
        assert same == (k % 3 == 0), f"after update {k}"


def test_state_dict_round_trip_resumes_exactly():
    a = make_learner("dueling_double_dqn", lr=1e-2, target_update=5, grad_clip=1.0)
    for k in range(3):
        a.update(random_batch(20 + k))
    state = a.state_dict()
    assert all(isinstance(v, torch.Tensor) for v in state.values())
    b = make_learner("dueling_double_dqn", lr=1e-2, target_update=5, grad_clip=1.0)
    b.load_state_dict(state)
    assert b.num_updates == 3
    for k in range(3):  # crosses a target sync at update 5
        a.update(random_batch(30 + k))
        b.update(random_batch(30 + k))
    for p, q in zip(list(a.online.parameters()) + list(a.target.parameters()),
                    list(b.online.parameters()) + list(b.target.parameters())):
        assert torch.equal(p, q)
    import json

    json.dumps(a.metadata())


def test_epsilon_greedy_acting():
    E = 400
    cfg = DQNConfig(hidden=(16,), replay_capacity=E * 3)
    learner = DQNLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=0)
    g = torch.Generator().manual_seed(0)
    view = (torch.rand(E, N, *VIEW, generator=g) < 0.5).to(torch.uint8)
    feat = torch.randn(E, N, FEAT, generator=g)
    greedy = learner.q_values(view, feat).argmax(-1)
    # q_values in env layout: agent n's Q comes from member n on that agent's observation
    with torch.no_grad():
        q1 = learner.online(view[:, 1:2].transpose(0, 1).expand(N, E, *VIEW), feat[:, 1:2].transpose(0, 1).expand(N, E, FEAT))
    torch.testing.assert_close(learner.q_values(view, feat)[:, 1], q1[1])
    assert torch.equal(learner.act(view, feat, 0.0), greedy)
    twin = DQNLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=0)
    other = DQNLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=1)
    twin.act(view, feat, 0.0)  # the same draws as learner so far
    acts = learner.act(view, feat, 1.0)
    assert set(acts.flatten().tolist()) == set(range(A))
    assert torch.equal(acts, twin.act(view, feat, 1.0)), "the same seed and draw count give the same draws"
    assert not torch.equal(acts, other.act(view, feat, 1.0)), "another seed gives other draws"
    acts = learner.act(view, feat, 0.3)
    # a random action equals the greedy one with probability 1/A
    differ = (acts != greedy).float().mean().item()
    assert differ == pytest.approx(0.3 * (1 - 1 / A), abs=0.05)
    assert torch.equal(acts, twin.act(view, feat, 0.3))
    per_agent = learner.act(view, feat, torch.tensor([0.0, 1.0]))
    assert torch.equal(per_agent[:, 0], greedy[:, 0]) and not torch.equal(per_agent[:, 1], greedy[:, 1])


def test_centralised_acting_uses_one_network_for_all_agents():
    E = 5
    cfg = DQNConfig(mode="centralised", hidden=(16,), replay_capacity=E * N * 3)
    learner = DQNLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=0)
    assert learner.n_nets == 1 and learner.memory.num_memories == 1 and learner.memory.num_streams == E * N
    g = torch.Generator().manual_seed(0)
    view = (torch.rand(E, N, *VIEW, generator=g) < 0.5).to(torch.uint8)
    feat = torch.randn(E, N, FEAT, generator=g)
    q = learner.q_values(view, feat)
    with torch.no_grad():
        for n in range(N):
            torch.testing.assert_close(q[:, n], learner.online(view[None, :, n], feat[None, :, n])[0])


# ---------------------------------------------------------------------- schedules
def interp(points, x):
    """Linear interpolation written out: constant outside the breakpoints."""
    if x <= points[0][0]:
        return points[0][1]
    if x >= points[-1][0]:
        return points[-1][1]
    for (x0, y0), (x1, y1) in zip(points, points[1:]):
        if x0 <= x <= x1:
            w = (x - x0) / (x1 - x0)
            return (1 - w) * y0 + w * y1


def test_piecewise_schedule():
    s = PiecewiseLinearEpsilon()
    pts = [(0, 1.0), (200, 0.2), (400, 0.05)]
    for ep, want in pts:
        assert s(ep) == pytest.approx(want)
    for ep in [0, 1, 57, 100, 199, 250, 300, 399, 400, 401, 5000]:
        assert s(ep) == pytest.approx(interp(pts, ep))
    assert s(100) == pytest.approx(0.6) and s(300) == pytest.approx(0.125)
    late = PiecewiseLinearEpsilon(points=((10, 0.5), (20, 0.1)))
    assert late(0) == 0.5 and late(15) == pytest.approx(0.3) and late(99) == pytest.approx(0.1)
    # relative: breakpoints are fractions of the run
    rel = PiecewiseLinearEpsilon(points=((0, 1.0), (0.5, 0.2), (1.0, 0.05)), total_episodes=1000)
    for ep in [0, 250, 500, 750, 1000, 2000]:
        assert rel(ep) == pytest.approx(interp([(0, 1.0), (500, 0.2), (1000, 0.05)], ep))


def test_exponential_schedule():
    s = ExponentialEpsilon(eps0=0.9, decay=0.95, eps_min=0.1)
    floor_at = math.ceil(math.log(0.1 / 0.9) / math.log(0.95))
    for ep in [0, 1, 10, floor_at - 1]:
        assert s(ep) == pytest.approx(0.9 * 0.95**ep)
        assert s(ep) > 0.1
    for ep in [floor_at, floor_at + 1, 10 * floor_at]:
        assert s(ep) == 0.1
    rel = ExponentialEpsilon(eps0=1.0, decay=0.01, eps_min=0.0, total_episodes=200)
    assert rel(100) == pytest.approx(0.1) and rel(200) == pytest.approx(0.01)
    d = ExponentialEpsilon()
    assert d(0) == 1.0 and d(298) > 0.05 and d(299) == 0.05


def test_schedule_dict_round_trip_and_factory():
    for s in (PiecewiseLinearEpsilon(), ExponentialEpsilon(total_episodes=50)):
        import json

        back = schedule_from_dict(json.loads(json.dumps(s.to_dict())))
        assert back == s
    assert make_epsilon_schedule("exponential", decay=0.9)(1) == pytest.approx(0.9)


@pytest.mark.parametrize("kwargs,field", [
    (dict(points=()), "points"),
    (dict(points=((0, 1.0), (0, 0.5))), "points"),
    (dict(points=((0, 1.5),)), "points"),
    (dict(points=((-1, 0.5),)), "points"),
    (dict(points=((0, 1.0), (200, 0.1)), total_episodes=100), "points"),
    (dict(total_episodes=0), "total_episodes"),
])
def test_piecewise_validation(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        PiecewiseLinearEpsilon(**kwargs)


@pytest.mark.parametrize("kwargs,field", [
    (dict(eps0=1.5), "eps0"), (dict(decay=0.0), "decay"), (dict(decay=1.2), "decay"),
    (dict(eps_min=0.6, eps0=0.5), "eps_min"), (dict(total_episodes=-3), "total_episodes"),
])
def test_exponential_validation(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        ExponentialEpsilon(**kwargs)


def test_schedule_factory_errors():
    with pytest.raises(ConfigError, match="kind"):
        make_epsilon_schedule("linear")
    with pytest.raises(ConfigError, match="decay_rate"):
        make_epsilon_schedule("exponential", decay_rate=0.9)


# ---------------------------------------------------------------------- config validation
@pytest.mark.parametrize("field,value", [
    ("lr", 0.0), ("lr", -1e-4), ("lr", float("nan")), ("gamma", 1.5), ("gamma", -0.1),
    ("batch_size", 0), ("batch_size", 3.5), ("target_update", 0), ("grad_clip", 0.0), ("grad_clip", -5.0),
    ("loss", "l1"), ("dueling_agg", "sum"), ("torso", "resnet"), ("mode", "decentralised"),
    ("hidden", ()), ("hidden", (256, 0)), ("conv_channels", (32, 32, 32, 32, 32)), ("replay_capacity", 2),
    ("double", 1), ("dueling", "yes"), ("adam_eps", 0.0), ("conv_dense", 0),
])
def test_config_validation_names_field_and_value(field, value):
    with pytest.raises(ConfigError) as err:
        DQNConfig(**{field: value})
    msg = str(err.value)
    assert f"DQNConfig.{field}=" in msg and repr(value) in msg and "allowed" in msg


def test_config_presets_defaults_and_json():
    cfg = DQNConfig.preset("dueling_dqn")
    assert (cfg.lr, cfg.gamma, cfg.batch_size, cfg.target_update, cfg.replay_capacity) == (1e-4, 0.99, 512, 1000, 2**20)
    assert cfg.dueling and not cfg.double and cfg.loss == "mse" and cfg.dueling_agg == "mean"
    import json

    assert DQNConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    with pytest.raises(ConfigError, match="preset"):
        DQNConfig.preset("rainbow")
    with pytest.raises(ConfigError, match="lerning_rate"):
        DQNConfig.from_dict({"lerning_rate": 1})


def test_learner_argument_validation():
    with pytest.raises(ConfigError, match="global_shape"):
        DQNLearner(DQNConfig(global_state=True), num_agents=2, num_envs=1, view_shape=VIEW, feature_size=FEAT, num_actions=A)
    with pytest.raises(ConfigError, match="replay_capacity"):
        DQNLearner(DQNConfig(replay_capacity=10), num_agents=2, num_envs=4, view_shape=VIEW, feature_size=FEAT, num_actions=A)
    with pytest.raises(ConfigError, match="num_actions"):
        DQNLearner(DQNConfig(replay_capacity=64), num_agents=2, num_envs=1, view_shape=VIEW, feature_size=FEAT, num_actions=300)
