"""VDN and QMIX: team TD targets against loops, QMIX's monotonic mixing (a property), joint replay,
state round trips, and learning through the real training loop."""

from __future__ import annotations

import copy

import pytest
import torch
import torch.nn.functional as F
from hypothesis import given, settings
from hypothesis import strategies as st

from pursuit_marl.errors import ConfigError
from pursuit_marl.learners.replay import ReplayBatch
from pursuit_marl.learners.transition import Transition
from pursuit_marl.learners.value_decomposition import QMixer, ValueDecompositionConfig, ValueDecompositionLearner
from pursuit_marl.training.run import train

from helpers import (TINY_WORLD, assert_beats_random_predators, assert_repeatable_resumable_playable,
                     tiny_value_decomposition_config)

N, E, A, FEAT = 3, 2, 5, 6
VIEW = (4, 3, 3)
GLOBAL = (3, 4, 4)


def make_learner(mixer="qmix", seeds=(1,), num_envs=E, **kw):
    base = dict(mixer=mixer, hidden=(16,), batch_size=8, replay_capacity=num_envs * 40, gamma=0.9, mixing_embed=4,
                hypernet_embed=8)
    cfg = ValueDecompositionConfig(**{**base, **kw})
    needs = ValueDecompositionLearner.needs_global_map(cfg)
    return ValueDecompositionLearner(cfg, num_agents=N, num_envs=num_envs, view_shape=VIEW, feature_size=FEAT,
                                     num_actions=A, global_shape=GLOBAL if needs else None, seeds=seeds)


# ---------------------------------------------------------------------- team TD targets against loops
def joint_batch(g, B):
    """A random joint batch of one run: N memories whose flags and global states agree, as sampled."""
    view = lambda: (torch.rand(N, B, *VIEW, generator=g) < 0.5).to(torch.uint8)
    glob = lambda: (torch.rand(1, B, *GLOBAL, generator=g) < 0.3).to(torch.uint8).expand(N, B, *GLOBAL).clone()
    term = (torch.rand(1, B, generator=g) < 0.3).expand(N, B).clone()
    trunc = (torch.rand(1, B, generator=g) < 0.4).expand(N, B) & ~term
    return ReplayBatch(view(), torch.randn(N, B, FEAT, generator=g), torch.randint(0, A, (N, B), generator=g),
                       torch.randn(N, B, generator=g), view(), torch.randn(N, B, FEAT, generator=g), term, trunc,
                       glob(), glob())


def q_of_agent(learner, net, i, view, feat):
    """Agent i's Q values (A,) of one observation, the network called on that observation alone."""
    if learner.centralised:
        return net(view.reshape(1, 1, *VIEW), feat.reshape(1, 1, FEAT))[0, 0]
    views = torch.zeros(N, 1, *VIEW, dtype=torch.uint8)
    feats = torch.zeros(N, 1, FEAT)
    views[i, 0], feats[i, 0] = view, feat
    return net(views, feats)[i, 0]


def mix_by_formula(mixer, q, state):
    """Q_tot of one step from the QMIX equations, with run 0's mixer weights, or VDN's sum (mixer None)."""
    if mixer is None:
        return sum(q)
    lin = lambda layer, x: x @ layer.weight[0] + layer.bias[0]
    s = state.reshape(-1).float()
    w1 = lin(mixer.w1, torch.relu(lin(mixer.w1_hidden, s))).abs().reshape(N, -1)
    hidden = F.elu(torch.stack(q) @ w1 + lin(mixer.b1, s))
    w2 = lin(mixer.w2, torch.relu(lin(mixer.w2_hidden, s))).abs()
    return hidden @ w2 + lin(mixer.v, torch.relu(lin(mixer.v_hidden, s)))[0]


CASES = [("qmix", "centralised", True), ("qmix", "distributed", False), ("vdn", "centralised", False),
         ("vdn", "distributed", True)]


@pytest.mark.parametrize("mixer,mode,double", CASES)
def test_team_targets_and_loss_follow_the_equations(mixer, mode, double):
    learner = make_learner(mixer, mode=mode, double=double)
    with torch.no_grad():  # targets differ from the online networks, as between syncs
        for p in learner.target.parameters():
            p.add_(0.3 * torch.randn_like(p))
        if learner.target_mixer is not None:
            for p in learner.target_mixer.parameters():
                p.add_(0.3 * torch.randn_like(p))
    B = 12
    batch = joint_batch(torch.Generator().manual_seed(4), B)
    per, q_tot, y = learner.loss(batch)
    assert per.shape == (1,) and q_tot.shape == y.shape == (1, B)
    with torch.no_grad():
        for b in range(B):
            chosen, best = [], []
            for i in range(N):
                q = q_of_agent(learner, learner.online, i, batch.view[i, b], batch.features[i, b])
                chosen.append(q[int(batch.action[i, b])])
                qt = q_of_agent(learner, learner.target, i, batch.next_view[i, b], batch.next_features[i, b])
                if double:
                    qo = q_of_agent(learner, learner.online, i, batch.next_view[i, b], batch.next_features[i, b])
                    best.append(qt[int(qo.argmax())])
                else:
                    best.append(qt.max())
            want_q = mix_by_formula(learner.mixer, chosen, batch.global_map[0, b])
            team_reward = sum(float(batch.reward[i, b]) for i in range(N))
            boot = 0.0 if bool(batch.terminated[0, b]) else 0.9 * float(
                mix_by_formula(learner.target_mixer, best, batch.next_global_map[0, b]))
            assert float(q_tot[0, b]) == pytest.approx(float(want_q), rel=1e-4, abs=1e-5)
            assert float(y[0, b]) == pytest.approx(team_reward + boot, rel=1e-4, abs=1e-5)
    assert batch.terminated[0].any() and batch.truncated[0].any(), "both kinds of episode end must be in the batch"
    torch.testing.assert_close(per, (q_tot - y).square().mean(dim=1, keepdim=False))


def test_update_steps_agents_and_mixer_and_syncs_both_targets():
    learner = make_learner("qmix", target_update=2, grad_clip=0.5)
    batch = joint_batch(torch.Generator().manual_seed(1), 8)
    before = [p.clone() for p in learner.mixer.parameters()], [p.clone() for p in learner.online.parameters()]
    out = learner.update(batch)
    assert out["td_loss"].shape == (1,) and out["grad_norm"].shape == (1,)  # shared: one member, one run
    assert all(not torch.equal(a, b) for a, b in zip(before[0], learner.mixer.parameters()))
    assert all(not torch.equal(a, b) for a, b in zip(before[1], learner.online.parameters()))
    assert not all(torch.equal(a, b) for a, b in zip(learner.target_mixer.parameters(), learner.mixer.parameters()))
    learner.update(batch)
    assert all(torch.equal(a, b) for a, b in zip(learner.target_mixer.parameters(), learner.mixer.parameters()))
    assert all(torch.equal(a, b) for a, b in zip(learner.target.parameters(), learner.online.parameters()))


# ---------------------------------------------------------------------- monotonic mixing
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), agent=st.integers(0, 3), delta=st.floats(0.0, 50.0),
       scale=st.floats(0.1, 20.0))
def test_qmix_is_monotonic_in_every_agents_q(seed, agent, delta, scale):
    g = torch.Generator().manual_seed(seed)
    mixer = QMixer(2, 4, 12, embed=6, hypernet_embed=8, generator=g)
    with torch.no_grad():  # large and negative raw hypernetwork outputs too
        for p in mixer.parameters():
            p.mul_(scale)
    state = torch.randn(2, 5, 12, generator=g)
    q = (torch.randn(2, 5, 4, generator=g) * scale).requires_grad_(True)
    tot = mixer(q, state)
    grad, = torch.autograd.grad(tot.sum(), q)
    assert (grad >= 0).all()
    raised = q.detach().clone()
    raised[..., agent] += delta
    assert (mixer(raised, state) >= tot.detach()).all()


# ---------------------------------------------------------------------- joint replay
def test_joint_replay_never_pairs_transitions_of_different_steps_or_worlds():
    """Through observe, with two runs in one learner: the sampled transitions of one row of a batch are the
    N agents' of one step of one world of the row's own run, with that world's global state."""
    S, E_, steps = 2, 3, 40
    learner = make_learner("qmix", seeds=(0, 1), num_envs=E_, replay_capacity=E_ * 12)  # wraps around
    W = S * E_
    lengths = [3, 4, 5, 3, 6, 4]

    def obs(ep, step, final):  # features [world, agent, episode, step, final, 0]
        feat = torch.tensor([[[w, n, ep[w], step[w], final[w], 0] for n in range(N)] for w in range(W)],
                            dtype=torch.float32)
        view = torch.zeros(W, N, *VIEW, dtype=torch.uint8)
        view[..., 0, 0, 0] = 1
        return view, feat

    def glob(ep, step):  # the world, episode and step in the state's bits
        g = torch.zeros(W, *GLOBAL, dtype=torch.uint8)
        for w in range(W):
            code = (w * 64 + ep[w] % 8 * 8 + step[w] % 8)
            g[w].view(-1)[:10] = torch.tensor([(code >> k) & 1 for k in range(10)], dtype=torch.uint8)
        return g

    def code_of(g):
        bits = g.reshape(-1)[:10].tolist()
        return sum(int(b) << k for k, b in enumerate(bits))

    ep, step = [0] * W, [0] * W
    cur, cur_g = obs(ep, step, [0] * W), glob(ep, step)
    ends = {}
    for _ in range(steps):
        done = [step[w] + 1 == lengths[w] for w in range(W)]
        term = torch.tensor([d and w % 2 == 0 for w, d in enumerate(done)])
        trunc = torch.tensor([d and w % 2 == 1 for w, d in enumerate(done)])
        fstep = [s + 1 for s in step]
        final, final_g = obs(ep, fstep, [int(d) for d in done]), glob(ep, fstep)
        nep = [ep[w] + done[w] for w in range(W)]
        nstep = [0 if done[w] else step[w] + 1 for w in range(W)]
        nxt, nxt_g = obs(nep, nstep, [0] * W), glob(nep, nstep)
        actions = torch.tensor([[(step[w] + n) % A for n in range(N)] for w in range(W)])
        rewards = torch.tensor([[w + n / 10 for n in range(N)] for w in range(W)])
        learner.observe(Transition(cur[0], cur[1], actions, rewards, term, trunc, nxt[0], nxt[1], final[0], final[1],
                                   global_map=cur_g, next_global_map=nxt_g, final_global_map=final_g))
        for w in range(W):
            ends[(w, ep[w], step[w])] = (bool(term[w]), bool(trunc[w]))
        ep, step, cur, cur_g = nep, nstep, nxt, nxt_g
    B = 300
    batch = learner.memory.sample(B)
    assert batch.features.shape[:2] == (S * N, B)
    seen = set()
    for run in range(S):
        for b in range(B):
            rows = [batch.features[run * N + n, b].tolist() for n in range(N)]
            w, _, w_ep, w_step, fin, _ = (int(v) for v in rows[0])
            assert w // E_ == run and fin == 0
            for n, row in enumerate(rows):
                assert [int(v) for v in row] == [w, n, w_ep, w_step, 0, 0], "one step and world for all agents"
                nrow = [int(v) for v in batch.next_features[run * N + n, b]]
                t, tr = ends[(w, w_ep, w_step)]
                assert nrow == [w, n, w_ep, w_step + 1, int(t or tr), 0]
                assert float(batch.reward[run * N + n, b]) == pytest.approx(w + n / 10)
                assert (bool(batch.terminated[run * N + n, b]), bool(batch.truncated[run * N + n, b])) == (t, tr)
                assert code_of(batch.global_map[run * N + n, b]) == w * 64 + w_ep % 8 * 8 + w_step % 8
                assert code_of(batch.next_global_map[run * N + n, b]) == w * 64 + w_ep % 8 * 8 + (w_step + 1) % 8
            seen.add((w, w_ep, w_step))
    assert len(seen) > 30  # many different transitions were sampled


# ---------------------------------------------------------------------- config and state
def test_config_checks_and_algorithm_names():
    assert ValueDecompositionConfig(mixer="qmix").algorithm == "qmix"
    with pytest.raises(ConfigError, match="mixer='sum' is invalid"):
        ValueDecompositionConfig(mixer="sum")
    with pytest.raises(ConfigError, match="mixing_embed=0 is invalid"):
        ValueDecompositionConfig(mixing_embed=0)
    with pytest.raises(ConfigError, match="replay_capacity=4 is invalid"):
        make_learner("vdn", replay_capacity=4)
    cfg = ValueDecompositionConfig(mixer="qmix")
    with pytest.raises(ConfigError, match="global_shape=None is invalid"):  # QMIX needs env.global_map()
        ValueDecompositionLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A)


def feed(learner, steps, g):
    view = lambda: (torch.rand(E, N, *VIEW, generator=g) < 0.5).to(torch.uint8)
    glob = lambda: (torch.rand(E, *GLOBAL, generator=g) < 0.3).to(torch.uint8)
    cur, cur_g = (view(), torch.randn(E, N, FEAT, generator=g)), glob()
    for t in range(steps):
        nxt, nxt_g = (view(), torch.randn(E, N, FEAT, generator=g)), glob()
        trunc = torch.full((E,), t % 5 == 4)
        learner.observe(Transition(cur[0], cur[1], torch.randint(0, A, (E, N), generator=g),
                                   torch.randn(E, N, generator=g), torch.zeros(E, dtype=torch.bool), trunc,
                                   nxt[0], nxt[1], nxt[0], nxt[1],
                                   global_map=cur_g, next_global_map=nxt_g, final_global_map=nxt_g))
        cur, cur_g = nxt, nxt_g


def test_state_dict_round_trip_continues_identically():
    a = make_learner("qmix", mode="distributed")
    g = torch.Generator().manual_seed(0)
    feed(a, 12, g)
    for _ in range(3):
        a.update()
    b = make_learner("qmix", mode="distributed")
    state = a.state_dict(include_replay=True)
    assert any(k.startswith("mixer.") for k in state) and any(k.startswith("optim.mixer.") for k in state)
    b.load_state_dict(state)
    feed(a, 3, copy.deepcopy(g)), feed(b, 3, g)
    torch.testing.assert_close(a.update()["td_loss"], b.update()["td_loss"], rtol=0, atol=0)
    for pa, pb in zip([*a.online.parameters(), *a.mixer.parameters()], [*b.online.parameters(), *b.mixer.parameters()]):
        assert torch.equal(pa, pb)


# ---------------------------------------------------------------------- through the training loop
@pytest.mark.slow
@pytest.mark.parametrize("algo", ["vdn", "qmix"])
def test_beats_random_predators_on_a_tiny_world(tmp_path, algo):
    assert_beats_random_predators(train(tiny_value_decomposition_config(algo), tmp_path / algo))


def test_same_seed_same_run_resume_evaluate_render(tmp_path):
    assert_repeatable_resumable_playable(tiny_value_decomposition_config(
        "qmix", episodes=2, updates_per_episode=2, num_envs=2, hidden=(16,), checkpoint_every=1,
        env=dict(TINY_WORLD, max_steps=20)), tmp_path)
