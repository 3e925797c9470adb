"""A2C: returns and advantages against their definition, the ensemble against separate
actor-critics, acting, state, and learning through the real training loop."""

from __future__ import annotations

import math

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from pursuit_marl.learners.a2c import A2CConfig, A2CLearner, gae_advantages, nstep_returns
from pursuit_marl.learners.dqn import DQNConfig
from pursuit_marl.learners.ensemble import copy_network_member_to_torch
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.run import train

from helpers import (A, E, FEAT, N, TINY_WORLD, VIEW, advantages_by_definition, assert_beats_random_predators,
                     assert_members_equal, feed, gae_by_definition, make_rollout, metrics_of_two_runs,
                     nstep_by_definition, random_flags)


# ---------------------------------------------------------------------- returns from the definition
@pytest.mark.parametrize("lam", [0.0, 0.7, 1.0])
def test_gae_and_nstep_returns_match_their_definition(lam):
    g = torch.Generator().manual_seed(3)
    T, shape = 9, (3, 4)
    r, v, nv = (torch.randn(T, *shape, generator=g, dtype=torch.float64) for _ in range(3))
    term, trunc = random_flags(g, (T, *shape), 0.15)
    assert term.any() and trunc.any()
    gamma = 0.9
    adv = gae_advantages(r, v, nv, term, trunc, gamma, lam)
    ret = nstep_returns(r, nv, term, trunc, gamma)
    for idx in torch.cartesian_prod(torch.arange(3), torch.arange(4)).tolist():
        col = lambda x: [float(x[(t, *idx)]) for t in range(T)]
        want_a = gae_by_definition(col(r), col(v), col(nv), col(term), col(trunc), gamma, lam)
        want_g = nstep_by_definition(col(r), col(nv), col(term), col(trunc), gamma)
        assert col(adv) == pytest.approx(want_a, abs=1e-12)
        assert col(ret) == pytest.approx(want_g, abs=1e-12)


def test_termination_stops_and_truncation_bootstraps():
    r = torch.tensor([1.0, 2.0, 3.0])
    nv = torch.tensor([10.0, 20.0, 30.0])
    no = torch.zeros(3, dtype=torch.bool)
    at1 = torch.tensor([False, True, False])
    g = 0.5
    # terminated at step 1: G_1 = r_1, G_0 = r_0 + g r_1; step 2 (new episode) bootstraps from its V(s')
    assert nstep_returns(r, nv, at1, no, g).tolist() == [1 + g * 2, 2, 3 + g * 30]
    # truncated at step 1: G_1 = r_1 + g V(final obs of step 1)
    assert nstep_returns(r, nv, no, at1, g).tolist() == [1 + g * (2 + g * 20), 2 + g * 20, 3 + g * 30]
    # GAE with lambda 1 and V(s'_t) = V(s_{t+1}) inside episodes is the n-step return minus V
    v = torch.tensor([5.0, 7.0, 4.0])
    nv_c = torch.tensor([7.0, 99.0, 6.0])  # step 1's s' is its episode's final obs, not s_2
    for term, trunc in ((at1, no), (no, at1)):
        torch.testing.assert_close(gae_advantages(r, v, nv_c, term, trunc, g, 1.0) + v,
                                   nstep_returns(r, nv_c, term, trunc, g))


# ---------------------------------------------------------------------- ensemble vs separate networks
class RefAC(nn.Module):
    def __init__(self, hidden):
        super().__init__()
        sizes = [math.prod(VIEW) + FEAT, *hidden]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes, sizes[1:]))
        self.policy = nn.Linear(sizes[-1], A)
        self.value = nn.Linear(sizes[-1], 1)

    def forward(self, view, feat):
        x = torch.cat([view.float().flatten(-3), feat], dim=-1)
        for layer in self.layers:
            x = F.relu(layer(x))
        return self.policy(x), self.value(x).squeeze(-1)


def ref_loss(net, steps, rows, cfg, cut_after=None):
    """The A2C loss of one ordinary network on its rows, returns written from the definition."""
    T = len(steps)
    pick = lambda x: rows(x)
    logits, values = zip(*(net(pick(s["view"]), pick(s["feat"])) for s in steps))
    with torch.no_grad():
        nv = [net(pick(s["final_view"]), pick(s["final_feat"]))[1] for s in steps]
    R = values[0].shape[0]
    term = [rows(s["term"][:, None].expand(E, N)) for s in steps]
    trunc = [rows(s["trunc"][:, None].expand(E, N)) for s in steps]
    if cut_after is not None:
        trunc[cut_after] = trunc[cut_after] | ~term[cut_after]
    total = 0.0
    for j in range(R):
        r = [float(pick(s["reward"])[j]) for s in steps]
        v = [float(values[t][j].detach()) for t in range(T)]
        nvj = [float(nv[t][j]) for t in range(T)]
        tm = [bool(term[t][j]) for t in range(T)]
        tr = [bool(trunc[t][j]) for t in range(T)]
        adv, ret = advantages_by_definition(r, v, nvj, tm, tr, cfg.gamma, cfg.gae_lambda)
        for t in range(T):
            logp = torch.log_softmax(logits[t][j], dim=-1)
            a = int(pick(steps[t]["action"])[j])
            ent = -(logp.exp() * logp).sum()
            total = total + (-adv[t] * logp[a] + cfg.value_coef * (ret[t] - values[t][j]) ** 2
                             - cfg.entropy_coef * ent)
    return total / (T * R)


CASES = [
    ("distributed-gae", dict(mode="distributed", gae_lambda=0.9), None),
    ("distributed-nstep-cut", dict(mode="distributed", gae_lambda=None), 2),
    ("centralised-gae", dict(mode="centralised", gae_lambda=0.8), None),
]


@pytest.mark.parametrize("name,overrides,cut_after", CASES, ids=[c[0] for c in CASES])
def test_ensemble_equals_separate_actor_critics(name, overrides, cut_after):
    cfg = A2CConfig(hidden=(16, 8), lr=3e-3, gamma=0.9, n_steps=5, entropy_coef=0.05, value_coef=0.7, grad_clip=0.3,
                    **overrides)
    learner = A2CLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=5)
    if learner.centralised:
        members = [lambda x: x.reshape(E * N, *x.shape[2:])]
    else:
        members = [(lambda x, i=i: x[:, i]) for i in range(N)]
    refs = []
    for i, _ in enumerate(members):
        net = RefAC((16, 8))
        copy_network_member_to_torch(learner.net, i, net)
        refs.append((net, torch.optim.Adam(net.parameters(), lr=cfg.lr, eps=cfg.adam_eps)))

    g = torch.Generator().manual_seed(0)
    clipped = 0
    for update in range(6):
        steps = make_rollout(g, cfg.n_steps, cut_after)
        feed(learner, steps[:cfg.n_steps - 1], cut_after)
        assert not learner.ready()
        feed(learner, steps[cfg.n_steps - 1:])
        assert learner.ready()
        out = learner.update()
        assert learner.rollout_len == 0 and not learner.ready()
        for i, (rows, (net, opt)) in enumerate(zip(members, refs)):
            loss = ref_loss(net, steps, rows, cfg, cut_after)
            assert float(out["loss"][i]) == pytest.approx(float(loss.detach()), rel=1e-4, abs=1e-5), (update, i)
            opt.zero_grad()
            loss.backward()
            norm = float(torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip))
            assert float(out["grad_norm"][i]) == pytest.approx(norm, rel=1e-4)
            clipped += norm > cfg.grad_clip
            opt.step()
    assert clipped > 0, "the clip must be active for the test to mean something"
    assert_members_equal(learner.net, [net for net, _ in refs], name)


def test_members_stay_independent():
    """Changing one agent's rewards changes only that agent's network."""
    cfg = A2CConfig(hidden=(8,), n_steps=3)
    make = lambda: A2CLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=1)
    a, b = make(), make()
    steps = make_rollout(torch.Generator().manual_seed(1), 3)
    feed(a, steps)
    for s in steps:
        s["reward"] = s["reward"].clone()
        s["reward"][:, 1] += 5.0
    feed(b, steps)
    a.update(), b.update()
    for (k, pa), pb in zip(a.net.named_parameters(), b.net.parameters()):
        assert torch.equal(pa[0], pb[0]) and torch.equal(pa[2], pb[2]), k
        assert not torch.equal(pa[1], pb[1]), k


# ---------------------------------------------------------------------- acting and state
def test_act_samples_the_policy_and_is_greedy_at_epsilon_zero():
    cfg = A2CConfig(hidden=(8,))
    big = 4000
    learner = A2CLearner(cfg, num_agents=2, num_envs=big, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=2)
    view = torch.zeros(big, 2, *VIEW, dtype=torch.uint8)
    feat = torch.zeros(big, 2, FEAT)
    feat[:, 1, 0] = 3.0  # agent 1 sees something else
    probs, _ = learner.policy(view, feat)
    a = learner.act(view, feat, 0.3)
    for agent in range(2):
        freq = torch.bincount(a[:, agent], minlength=A).double() / big
        assert (freq - probs[0, agent].double()).abs().max() < 0.03
    greedy = learner.act(view, feat, 0.0)
    assert torch.equal(greedy, probs.argmax(-1))
    mixed = learner.act(view, feat, torch.tensor([0.0, 0.5]))  # per-agent epsilon: agent 0 greedy
    assert torch.equal(mixed[:, 0], probs.argmax(-1)[:, 0]) and not torch.equal(mixed[:, 1], probs.argmax(-1)[:, 1])


def test_state_dict_round_trip_continues_identically():
    cfg = A2CConfig(hidden=(8,), n_steps=3)
    make = lambda: A2CLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=4)
    a = make()
    g = torch.Generator().manual_seed(2)
    feed(a, make_rollout(g, 3))
    a.update()
    steps = make_rollout(g, 3)
    feed(a, steps[:2])
    b = make()
    b.load_state_dict(a.state_dict(include_replay=True))
    assert b.rollout_len == 2
    feed(a, steps[2:]), feed(b, steps[2:])
    torch.testing.assert_close(a.update()["loss"], b.update()["loss"], rtol=0, atol=0)
    for pa, pb in zip(a.net.parameters(), b.net.parameters()):
        assert torch.equal(pa, pb)
    obs = steps[0]["view"], steps[0]["feat"]
    assert torch.equal(a.act(*obs, 0.5), b.act(*obs, 0.5))
    # a learner built to play in another number of worlds (evaluation) loads the weights, without the rollout
    other = A2CLearner(cfg, num_agents=N, num_envs=E + 1, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=4)
    other.load_state_dict(a.state_dict())
    assert other.rollout_len == 0 and all(torch.equal(p, q) for p, q in zip(a.net.parameters(), other.net.parameters()))


def test_train_config_builds_an_a2c_learner_with_its_own_defaults():
    from pursuit_marl.training.teams import make_learner

    tc = TrainConfig.of(algo="a2c", hidden=(8,), n_steps=7, gae_lambda=None, entropy_coef=0.2, value_coef=0.3, lr=0.01,
                     mode="centralised", preset="paper-15x15-4v1")
    learner = make_learner("a2c", tc.learner_config(), tc.world(), "predator", "cpu", seeds=(0,), num_envs=3)
    c = learner.config
    assert (c.n_steps, c.gae_lambda, c.entropy_coef, c.value_coef, c.lr, c.mode) == (7, None, 0.2, 0.3, 0.01, "centralised")
    assert learner.n_nets == 1 and learner.on_policy
    # unset hyper-parameters are A2C's own defaults, not the DQN family's
    default = TrainConfig.of(algo="a2c").learner_config()
    assert default.lr == A2CConfig().lr != DQNConfig().lr and default.adam_eps == A2CConfig().adam_eps


# ---------------------------------------------------------------------- learning through the training loop
@pytest.mark.slow
def test_a2c_beats_random_predators_on_a_tiny_world(tmp_path):
    # 64 worlds and 2-step rollouts: 25 updates of 256 samples per episode; a short horizon (gamma 0.8)
    # suits the immediate hit rewards. Epsilon > 0 only means "sample" for A2C (0 would be greedy).
    # Seeds 1, 2, 3 gave 13.4, 17.0, 12.6 against 0.6 for random predators (about 20 s of CPU each).
    cfg = TrainConfig.of(preset="paper-15x15-4v1", env=TINY_WORLD, prey="random", algo="a2c", progress=False,
                      episodes=40, num_envs=64, hidden=(64, 64), lr=3e-3, gamma=0.8, n_steps=2, gae_lambda=0.9,
                      entropy_coef=0.01, value_coef=0.5, eps_points=((0, 1.0),), checkpoint_every=40, seed=1)
    assert_beats_random_predators(train(cfg, tmp_path / "a2c"))


def test_same_seed_same_run(tmp_path):
    cfg = TrainConfig.of(preset="paper-15x15-4v1", env=dict(TINY_WORLD, max_steps=20), prey="random", algo="a2c",
                      progress=False, episodes=3, num_envs=2, n_steps=3, hidden=(16,), checkpoint_every=3, seed=3)
    ra, rb = metrics_of_two_runs(cfg, tmp_path)
    assert len(ra) == 3 and ra == rb
    assert all(r["loss"] not in ("", "nan") for r in ra)
