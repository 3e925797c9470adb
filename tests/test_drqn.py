"""DRQN: sequence replay windows, hidden-state resets at episode starts (acting and learning),
burn-in without gradient, the ensemble against separate recurrent Q networks, and learning
through the real training loop."""

from __future__ import annotations

import copy
import math
import random

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from pursuit_marl.learners.drqn import (DRQNConfig, DRQNLearner, EnsembleGRUCell, copy_gru_member_from_torch,
                                        copy_gru_member_to_torch)
from pursuit_marl.learners.ensemble import copy_network_member_to_torch
from pursuit_marl.learners.sequence_replay import SequenceBatch, SequenceReplay
from pursuit_marl.learners.transition import Transition
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.run import train

from helpers import TINY_WORLD, assert_beats_random_predators, metrics_of_two_runs

N, E, A, FEAT = 2, 3, 5, 6
VIEW = (4, 3, 3)


def small(**kw) -> DRQNConfig:
    base = dict(hidden=(12,), rnn_hidden=7, seq_len=6, burn_in=2, batch_size=4, replay_capacity=400, lr=3e-3,
                gamma=0.9, target_update=3)
    base.update(kw)
    return DRQNConfig(**base)


def learner_for(cfg: DRQNConfig, num_envs=E, seed=0) -> DRQNLearner:
    return DRQNLearner(cfg, num_agents=N, num_envs=num_envs, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=seed)


def random_obs(g, e=E):
    return (torch.rand(e, N, *VIEW, generator=g) < 0.4).to(torch.uint8), torch.randn(e, N, FEAT, generator=g)


# ---------------------------------------------------------------------- the GRU cell
def test_ensemble_gru_cell_is_torch_gru_cell_per_member():
    g = torch.Generator().manual_seed(0)
    cell = EnsembleGRUCell(3, 4, 5, generator=g)
    x, h = torch.randn(3, 8, 4), torch.randn(3, 8, 5)
    out = cell(x, h)
    for i in range(3):
        ref = nn.GRUCell(4, 5)
        copy_gru_member_to_torch(cell, i, ref)
        torch.testing.assert_close(out[i], ref(x[i], h[i]), atol=1e-6, rtol=1e-5)
        ref2 = nn.GRUCell(4, 5)
        copy_gru_member_from_torch(cell, i, ref2)
        torch.testing.assert_close(cell(x, h)[i], ref2(x[i], h[i]), atol=1e-6, rtol=1e-5)
    # initialisation as nn.GRUCell: member 0 from a generator seeded s equals the torch cell after manual_seed(s)
    torch.manual_seed(7)
    ref = nn.GRUCell(4, 5)
    cell = EnsembleGRUCell(2, 4, 5, generator=torch.Generator().manual_seed(7))
    mine = nn.GRUCell(4, 5)
    copy_gru_member_to_torch(cell, 0, mine)
    for a, b in zip(mine.parameters(), ref.parameters()):
        assert torch.equal(a, b)


# ---------------------------------------------------------------------- sequence replay vs a plain log
def obs_id(s, ep, step, final):
    return ((s * 1000 + ep) * 1000 + step) * 2 + final


def test_sequence_replay_windows_match_a_plain_log():
    """Identifiable observations through add/break_streams (with ring wraparound); every sampled window
    must be consecutive entries of the stream's log, with its start/valid/terminal flags."""
    M, S, T, L = 2, 3, 17, 6
    mem = SequenceReplay(M, S, S * T, window=L, view_shape=VIEW, feature_size=2, seed=3)
    rng = random.Random(0)
    ep, step = [0] * S, [0] * S
    log = [[] for _ in range(S)]  # entries: dict(id, start, valid, term, trunc, action)

    def obs(ids_final):
        feat = torch.zeros(M, S, 2)
        for s, (i, fin) in enumerate(ids_final):
            feat[:, s, 0] = float(i)
            feat[:, s, 1] = torch.tensor([m for m in range(M)], dtype=torch.float32)
        view = torch.zeros(M, S, *VIEW, dtype=torch.uint8)
        return view, feat

    need_current = True
    for t in range(120):
        if t in (40, 41, 77):
            mem.break_streams()
            need_current = True
            for s in range(S):
                ep[s] += 1
                step[s] = 0
        cur = [(obs_id(s, ep[s], step[s], 0), 0) for s in range(S)]
        if need_current:
            for s in range(S):
                log[s].append(dict(id=cur[s][0], start=True, valid=False, term=False, trunc=False))
            need_current = False
        term = torch.tensor([rng.random() < 0.08 for _ in range(S)])
        trunc = torch.tensor([(not term[s]) and rng.random() < 0.08 for s in range(S)])
        action = torch.randint(0, A, (M, S))
        reward = torch.randn(M, S)
        final_ids, next_ids = [], []
        for s in range(S):
            done = bool(term[s] or trunc[s])
            final_ids.append((obs_id(s, ep[s], step[s] + 1, int(done)), 1))
            e = log[s][-1]
            e.update(valid=True, term=bool(term[s]), trunc=bool(trunc[s]), action=action[:, s].tolist(),
                     reward=reward[:, s].tolist())
            log[s].append(dict(id=final_ids[-1][0], start=False, valid=False, term=False, trunc=False))
            if done:
                ep[s] += 1
                step[s] = 0
                next_ids.append((obs_id(s, ep[s], 0, 0), 0))
                log[s].append(dict(id=next_ids[-1][0], start=True, valid=False, term=False, trunc=False))
            else:
                step[s] += 1
                next_ids.append(final_ids[-1])
        mem.add(Transition(*obs(cur), action, reward, term, trunc, *obs(next_ids), *obs(final_ids)))

        held = [max(0, len(lg) - T) for lg in log]  # oldest held position per stream
        windows = sum(max(0, len(lg) - held[s] - L + 1) for s, lg in enumerate(log))
        assert mem.num_windows == windows
        if windows == 0:
            continue
        batch = mem.sample(8)
        assert batch.features.shape == (M, 8, L, 2) and batch.view.shape == (M, 8, L, *VIEW)
        for m in range(M):
            for b in range(8):
                s, a = int(batch.stream[m, b]), int(batch.position[m, b])
                assert held[s] <= a and a + L <= len(log[s])
                for k in range(L):
                    e = log[s][a + k]
                    assert int(batch.features[m, b, k, 0]) == e["id"]
                    assert int(batch.features[m, b, k, 1]) == m
                    assert bool(batch.start[m, b, k]) == e["start"]
                    valid = e["valid"] and k < L - 1
                    assert bool(batch.valid[m, b, k]) == valid
                    if valid:
                        assert bool(batch.terminated[m, b, k]) == e["term"]
                        assert bool(batch.truncated[m, b, k]) == e["trunc"]
                        assert int(batch.action[m, b, k]) == e["action"][m]
                        assert float(batch.reward[m, b, k]) == pytest.approx(e["reward"][m])
                        # a transition's next observation is in its own episode
                        assert not log[s][a + k + 1]["start"]
                    else:
                        assert int(batch.action[m, b, k]) == 0 and float(batch.reward[m, b, k]) == 0.0
    assert len(log[0]) > 2 * T, "the ring must wrap for the test to mean something"
    # the memories sample independently
    batch = mem.sample(16)
    assert not torch.equal(batch.position[0], batch.position[1])


# ---------------------------------------------------------------------- acting: state resets
@pytest.mark.parametrize("mode", ["distributed", "centralised"])
def test_acting_state_is_zeroed_exactly_for_worlds_whose_episode_ended(mode):
    learner = learner_for(small(mode=mode))
    g = torch.Generator().manual_seed(1)
    fresh = learner.online.initial_state(learner.rows)
    for _ in range(3):
        view, feat = random_obs(g)
        actions = learner.act(view, feat, 0.0)
        learner.observe(Transition(view, feat, actions, torch.zeros(E, N), torch.zeros(E, dtype=torch.bool),
                                   torch.zeros(E, dtype=torch.bool), *random_obs(g)))
    carried = learner.hidden.clone()
    assert (carried.abs().sum(-1) > 0).all()
    view, feat = random_obs(g)
    actions = learner.act(view, feat, 0.0)
    before = learner.hidden.clone()
    term = torch.tensor([False, True, False])
    trunc = torch.tensor([False, False, True])
    nview, nfeat = random_obs(g)
    learner.observe(Transition(view, feat, actions, torch.zeros(E, N), term, trunc, nview, nfeat, *random_obs(g)))
    rows = learner.layout.run_rows(term | trunc)[0]  # (rows,) world-major
    assert torch.equal(learner.hidden[:, rows], torch.zeros_like(learner.hidden[:, rows]))
    assert torch.equal(learner.hidden[:, ~rows], before[:, ~rows])
    # the next step: ended worlds act from the zero state, the others from their carried state
    q = learner.step_q(nview, nfeat)
    lay = learner.layout
    want_q, _ = learner.online.step(lay.to_nets(nview), lay.to_nets(nfeat), before * (~rows).float()[None, :, None])
    torch.testing.assert_close(q, lay.from_nets(want_q, E))
    q_no_reset, _ = learner.online.step(lay.to_nets(nview), lay.to_nets(nfeat), before)
    assert not torch.allclose(lay.from_nets(q_no_reset, E)[1], q[1], atol=1e-4)
    # break_streams zeroes every world
    learner.break_streams()
    assert torch.equal(learner.hidden, fresh)


def test_acting_and_learning_see_the_same_recurrent_q_values():
    """Q values while acting (carried state, resets at episode ends) equal those recomputed on the
    stored window from the episode start: the resets of acting and learning are at the same slots."""
    cfg = small(burn_in=0, seq_len=30, replay_capacity=E * 80)
    learner = learner_for(cfg)
    g = torch.Generator().manual_seed(2)
    view, feat = random_obs(g)
    acted = [[] for _ in range(E)]  # per world: (q (N, A)) for each stored non-final slot, in order
    ends = {3: torch.tensor([True, False, False]), 9: torch.tensor([False, True, True]), 14: torch.tensor([True, True, False])}
    for t in range(20):
        q = learner.step_q(view, feat)
        actions = q.argmax(-1)
        for e in range(E):
            acted[e].append(q[e])
        done = ends.get(t, torch.zeros(E, dtype=torch.bool))
        term = done & (torch.arange(E) % 2 == 0)
        trunc = done & ~term
        nview, nfeat = random_obs(g)
        fview, ffeat = random_obs(g)
        learner.observe(Transition(view, feat, actions, torch.zeros(E, N), term, trunc, nview, nfeat, fview, ffeat))
        for e in range(E):
            if done[e]:
                acted[e].append(None)  # the final observation's slot: never acted from
        view, feat = nview, nfeat
    mem = learner.memory
    window = min(len(a) for a in acted)  # slots every world has stored
    streams = torch.arange(E).unsqueeze(0).expand(N, E)
    batch = mem.gather(streams, torch.zeros(N, E, dtype=torch.int64))
    batch = batch._replace(view=batch.view[:, :, :window], features=batch.features[:, :, :window],
                           start=batch.start[:, :, :window])
    q_seq = learner.online(batch.view, batch.features, start=batch.start)  # (N, E, window, A)
    checked = 0
    for e in range(E):
        for k in range(window):
            if acted[e][k] is not None:
                torch.testing.assert_close(q_seq[:, e, k], acted[e][k], atol=1e-5, rtol=1e-5)
                checked += 1
    assert checked > 50
    # without the resets the recomputed values differ after the first episode end
    q_bad = learner.online(batch.view, batch.features)
    assert not torch.allclose(q_bad, q_seq, atol=1e-4)


# ---------------------------------------------------------------------- learning: resets and burn-in
def hand_window(g, n, b, length, boundary_done_slot, terminated):
    """Windows of ``length`` slots: episode 1 until slot d (done), its final obs at d+1, episode 2 from d+2."""
    d = boundary_done_slot
    valid = torch.ones(n, b, length, dtype=torch.bool)
    valid[:, :, d + 1] = False
    valid[:, :, -1] = False
    start = torch.zeros(n, b, length, dtype=torch.bool)
    start[:, :, d + 2] = True
    term = torch.zeros(n, b, length, dtype=torch.bool)
    trunc = torch.zeros(n, b, length, dtype=torch.bool)
    (term if terminated else trunc)[:, :, d] = True
    action = torch.randint(0, A, (n, b, length), generator=g) * valid
    reward = torch.randn(n, b, length, generator=g) * valid
    return SequenceBatch(view=(torch.rand(n, b, length, *VIEW, generator=g) < 0.4).to(torch.uint8),
                         features=torch.randn(n, b, length, FEAT, generator=g), action=action, reward=reward,
                         terminated=term, truncated=trunc, valid=valid, start=start)


def piece(batch, s):
    return batch.view[:, :, s], batch.features[:, :, s]


@pytest.mark.parametrize("terminated", [True, False], ids=["terminated", "truncated"])
@pytest.mark.parametrize("double", [False, True], ids=["dqn", "double"])
def test_window_crossing_an_episode_boundary_equals_the_two_episodes_computed_separately(terminated, double):
    cfg = small(burn_in=2, seq_len=7, double=double, dueling=double)
    learner = learner_for(cfg)
    with torch.no_grad():  # a target network different from the online one
        for p in learner.target.parameters():
            p.add_(0.1 * torch.randn_like(p))
    g = torch.Generator().manual_seed(5)
    L, d, B = cfg.window, 4, 3  # slots 0..4 episode 1 (done at 4), 5 its final obs, 6..9 episode 2
    batch = hand_window(g, N, B, L, d, terminated)
    per, q_sa, y, mask = learner.loss(batch)

    with torch.no_grad():
        q1 = learner.online(*piece(batch, slice(0, d + 2)))  # episode 1 and its final obs, from the zero state
        q2 = learner.online(*piece(batch, slice(d + 2, L)))  # episode 2 on its own, from the zero state
        t1 = learner.target(*piece(batch, slice(0, d + 2)))
        t2 = learner.target(*piece(batch, slice(d + 2, L)))
    q_all, t_all = torch.cat([q1, q2], dim=2), torch.cat([t1, t2], dim=2)
    gamma = cfg.gamma
    for k in range(cfg.burn_in, cfg.burn_in + cfg.seq_len):
        j = k - cfg.burn_in
        if not batch.valid[0, 0, k]:
            assert not mask[:, :, j].any()
            continue
        want_q = q_all[:, :, k].gather(-1, batch.action[:, :, k, None]).squeeze(-1)
        nxt_t = t_all[:, :, k + 1]
        if double:
            best = nxt_t.gather(-1, q_all[:, :, k + 1].argmax(-1, keepdim=True)).squeeze(-1)
        else:
            best = nxt_t.amax(-1)
        boot = torch.zeros_like(best) if bool(batch.terminated[0, 0, k]) else best
        want_y = batch.reward[:, :, k] + gamma * boot
        torch.testing.assert_close(q_sa[:, :, j].detach(), want_q, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(y[:, :, j], want_y, atol=1e-5, rtol=1e-5)
    expected = ((q_sa.detach() - y) ** 2 * mask).sum((1, 2)) / mask.sum((1, 2))
    torch.testing.assert_close(per.detach(), expected)
    # the check has teeth: without the reset at slot d+2 the second episode's values differ
    with torch.no_grad():
        q_carried = learner.online(*piece(batch, slice(0, L)))
    assert not torch.allclose(q_carried[:, :, d + 2:], q2, atol=1e-4)


def test_burn_in_slots_carry_no_gradient():
    cfg = small(burn_in=3, seq_len=4)
    learner = learner_for(cfg)
    g = torch.Generator().manual_seed(6)
    batch = hand_window(g, N, 5, cfg.window, 4, True)
    feats = batch.features.clone().requires_grad_(True)
    per, _, _, _ = learner.loss(batch._replace(features=feats))
    per.sum().backward()
    assert torch.equal(feats.grad[:, :, :cfg.burn_in], torch.zeros_like(feats.grad[:, :, :cfg.burn_in]))
    trained = batch.valid.clone()
    trained[:, :, :cfg.burn_in] = False
    assert trained.any() and (feats.grad.abs().sum(-1)[trained] > 0).all()

    def grads(b):
        learner.optimizer.zero_grad(set_to_none=True)
        learner.loss(b)[0].sum().backward()
        return [p.grad.clone() for p in learner.params]

    base = grads(batch)
    # burn-in rewards, actions and flags are not part of the loss
    other = batch._replace(reward=batch.reward.clone(), action=batch.action.clone())
    other.reward[:, :, :cfg.burn_in] += 10.0
    other.action[:, :, :cfg.burn_in] = (other.action[:, :, :cfg.burn_in] + 1) % A
    for a, b in zip(base, grads(other)):
        assert torch.equal(a, b)
    # burn-in observations do reach the loss through the warmed state (they are not ignored)
    warmed = batch._replace(features=batch.features.clone())
    warmed.features[:, :, :cfg.burn_in] += 1.0
    assert not all(torch.allclose(a, b) for a, b in zip(base, grads(warmed)))


# ---------------------------------------------------------------------- ensemble vs separate networks
class RefDRQN(nn.Module):
    def __init__(self, hidden, rnn, dueling):
        super().__init__()
        sizes = [math.prod(VIEW) + FEAT, *hidden]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes, sizes[1:]))
        self.gru = nn.GRUCell(sizes[-1], rnn)
        self.dueling = dueling
        if dueling:
            self.value, self.advantage = nn.Linear(rnn, 1), nn.Linear(rnn, A)
        else:
            self.q = nn.Linear(rnn, A)

    def step(self, view, feat, h):
        x = torch.cat([view.float().flatten(1), feat], dim=1)
        for layer in self.layers:
            x = F.relu(layer(x))
        h = self.gru(x, h)
        if not self.dueling:
            return self.q(h), h
        adv = self.advantage(h)
        return self.value(h) + adv - adv.mean(dim=1, keepdim=True), h

    def run(self, view, feat, start, slots, h=None):
        """Q values of the given slots of windows (B, L, ...), zeroing the state at episode starts."""
        b = view.shape[0]
        h = torch.zeros(b, self.gru.hidden_size) if h is None else h
        out = []
        for k in slots:
            h = h * (~start[:, k]).float()[:, None]
            q, h = self.step(view[:, k], feat[:, k], h)
            out.append(q)
        return torch.stack(out, dim=1), h


def ref_loss(net, target, batch, i, cfg):
    L, b0 = cfg.window, cfg.burn_in
    view, feat, start = batch.view[i], batch.features[i], batch.start[i]
    with torch.no_grad():
        q_t, _ = target.run(view, feat, start, range(L))
        _, h = net.run(view, feat, start, range(b0))
    q, _ = net.run(view, feat, start, range(b0, L), h)  # slots b0..L-1
    total, count = 0.0, 0
    for bi in range(view.shape[0]):
        for k in range(b0, L - 1):
            if not batch.valid[i, bi, k]:
                continue
            with torch.no_grad():
                nxt = q_t[bi, k + 1]
                best = nxt[q[bi, k + 1 - b0].argmax()] if cfg.double else nxt.max()
                yv = batch.reward[i, bi, k] + (0.0 if batch.terminated[i, bi, k] else cfg.gamma * best)
            err = q[bi, k - b0, batch.action[i, bi, k]] - yv
            total = total + (err ** 2 if cfg.loss == "mse" else F.huber_loss(err, torch.zeros(()), delta=1.0))
            count += 1
    return total / max(count, 1)


def random_batch(g, n, b, length):
    valid = torch.rand(n, b, length, generator=g) < 0.85
    valid[:, :, -1] = False
    start = torch.rand(n, b, length, generator=g) < 0.15
    term = (torch.rand(n, b, length, generator=g) < 0.1) & valid
    trunc = (torch.rand(n, b, length, generator=g) < 0.1) & valid & ~term
    return SequenceBatch(view=(torch.rand(n, b, length, *VIEW, generator=g) < 0.4).to(torch.uint8),
                         features=torch.randn(n, b, length, FEAT, generator=g),
                         action=torch.randint(0, A, (n, b, length), generator=g) * valid,
                         reward=torch.randn(n, b, length, generator=g) * 2 * valid, terminated=term, truncated=trunc,
                         valid=valid, start=start)


CASES = [("plain-mse", dict()), ("duelling-double-huber", dict(dueling=True, double=True, loss="huber"))]


@pytest.mark.parametrize("name,overrides", CASES, ids=[c[0] for c in CASES])
def test_ensemble_equals_separate_recurrent_q_networks(name, overrides):
    cfg = small(grad_clip=0.5, target_update=3, burn_in=2, seq_len=4, **overrides)
    learner = learner_for(cfg, seed=9)
    refs = []
    for i in range(N):
        net = RefDRQN((12,), 7, cfg.dueling)
        copy_network_member_to_torch(learner.online, i, net)
        copy_gru_member_to_torch(learner.online.gru, i, net.gru)
        refs.append((net, copy.deepcopy(net), torch.optim.Adam(net.parameters(), lr=cfg.lr)))
    g = torch.Generator().manual_seed(1)
    clipped = 0
    for step in range(8):
        batch = random_batch(g, N, 5, cfg.window)
        out = learner.update(batch)
        for i, (net, target, opt) in enumerate(refs):
            loss = ref_loss(net, target, batch, i, cfg)
            assert float(out["td_loss"][i]) == pytest.approx(float(loss.detach()), rel=1e-4, abs=1e-6)
            opt.zero_grad()
            loss.backward()
            norm = float(torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip))
            assert float(out["grad_norm"][i]) == pytest.approx(norm, rel=1e-4)
            clipped += norm > cfg.grad_clip
            opt.step()
            if (step + 1) % cfg.target_update == 0:
                target.load_state_dict(net.state_dict())
    assert clipped > 0, "the clip must be active for the test to mean something"
    for i, (net, target, _) in enumerate(refs):
        for ens, ref in ((learner.online, net), (learner.target, target)):
            mine = copy.deepcopy(ref)
            copy_network_member_to_torch(ens, i, mine)
            copy_gru_member_to_torch(ens.gru, i, mine.gru)
            for (k, a), (_, b) in zip(mine.named_parameters(), ref.named_parameters()):
                torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4, msg=f"{name}: member {i} {k}")


# ---------------------------------------------------------------------- state, factory
def test_state_dict_round_trip_continues_identically():
    cfg = small()
    a = learner_for(cfg, seed=4)
    g = torch.Generator().manual_seed(3)
    view, feat = random_obs(g)
    for t in range(15):
        act = a.act(view, feat, 0.5)
        nview, nfeat = random_obs(g)
        done = torch.tensor([t == 6, False, t == 10])
        a.observe(Transition(view, feat, act, torch.randn(E, N, generator=g), done, torch.zeros(E, dtype=torch.bool),
                             nview, nfeat, *random_obs(g)))
        view, feat = nview, nfeat
    a.update()
    b = learner_for(cfg, seed=0)
    b.load_state_dict(a.state_dict(include_replay=True))
    for _ in range(2):
        torch.testing.assert_close(a.update()["td_loss"], b.update()["td_loss"], rtol=0, atol=0)
    a.break_streams(), b.break_streams()
    assert torch.equal(a.act(view, feat, 0.5), b.act(view, feat, 0.5))
    keys = set(a.state_dict())
    assert "replay.sample_draws" in keys and not any(k == "replay.view_bits" for k in keys)


def test_train_config_builds_a_drqn_learner():
    from pursuit_marl.training.teams import make_learner

    tc = TrainConfig.of(algo="drqn", hidden=(8,), seq_len=5, burn_in=3, rnn_hidden=9, batch_size=16, lr=0.01,
                     mode="centralised", preset="paper-15x15-4v1")
    learner = make_learner("drqn", tc.learner_config(), tc.world(), "predator", "cpu", seeds=(0,), num_envs=3,
                           for_play=True)
    c = learner.config
    assert (c.seq_len, c.burn_in, c.rnn_hidden, c.batch_size, c.lr) == (5, 3, 9, 16, 0.01)
    assert (c.dueling, c.double) == (False, False)
    assert learner.n_nets == 1 and learner.memory.slots_per_stream >= c.window + 1 and not learner.on_policy
    # data-fair: the shared learner samples N x batch_size windows per update
    assert learner.batch_per_member == 4 * 16
    assert TrainConfig.of(algo="drqn", dueling=True, double=True).learner_config().dueling


# ---------------------------------------------------------------------- learning through the training loop
@pytest.mark.slow
def test_drqn_beats_random_predators_on_a_tiny_world(tmp_path):
    # 20 episodes of 8 worlds, 25 updates of 32 windows (4 burn-in + 8 trained slots) after each.
    # Seeds 1, 2, 3 gave 13.9, 11.2, 12.7 against 0.6 for random predators (about 17 s of CPU each).
    cfg = TrainConfig.of(preset="paper-15x15-4v1", env=TINY_WORLD, prey="random", algo="drqn", progress=False,
                      episodes=20, num_envs=8, updates_per_episode=25, batch_size=32, seq_len=8, burn_in=4,
                      rnn_hidden=64, hidden=(64,), lr=1e-3, target_update=100, replay_capacity=50_000,
                      eps_points=((0, 1.0), (10, 0.1), (20, 0.05)), checkpoint_every=20, seed=1)
    assert_beats_random_predators(train(cfg, tmp_path / "drqn"))


def test_same_seed_same_run(tmp_path):
    cfg = TrainConfig.of(preset="paper-15x15-4v1", env=dict(TINY_WORLD, max_steps=20), prey="random", algo="drqn",
                      progress=False, episodes=3, num_envs=2, updates_per_episode=3, batch_size=4, seq_len=4,
                      burn_in=2, rnn_hidden=8, hidden=(16,), replay_capacity=2000, checkpoint_every=3, seed=3)
    ra, rb = metrics_of_two_runs(cfg, tmp_path)
    assert len(ra) == 3 and ra == rb
    assert all(r["loss"] not in ("", "nan") for r in ra)
