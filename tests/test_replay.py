"""Replay memory: next observations by index, episode boundaries, wraparound, flags, bits, size.

The memory is filled with identifiable observations (features encode memory, stream,
episode, step and whether the slot is an episode's final observation; views are a hash
of the same identity) and checked against a plain-Python log of what each stream wrote:
the last T entries of a stream's log are what its ring holds, and a transition may be
sampled exactly when it and its next observation are both among them.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
import torch

from pursuit_marl.errors import ConfigError
from pursuit_marl.learners.dqn import DQNConfig, DQNLearner
from pursuit_marl.learners.replay import ReplayMemory, pack_bits, unpack_bits
from pursuit_marl.learners.transition import Transition

VIEW = (4, 7, 7)
F = 5  # features: [memory, stream, episode, step, is_final]
A = 17


def ident(m, s, ep, step, final):
    return (((m * 64 + s) * 1000 + ep) * 1000 + step) * 2 + final


def make_view(ids: torch.Tensor) -> torch.Tensor:
    """A deterministic 0/1 view per identity (..., C, h, w) from a multiplicative hash."""
    pos = torch.arange(math.prod(VIEW), dtype=torch.int64)
    x = (ids.unsqueeze(-1) * 2654435761 + pos * 40503 + 12345) % (2**31)
    x = (x * 1103515245 + 12345) % (2**31)
    return ((x >> 16) & 1).to(torch.uint8).reshape(*ids.shape, *VIEW)


def make_obs(M, S, ep, step, final):
    """Observations of all (m, s) for per-stream episode/step lists and a final flag per stream."""
    feat = torch.zeros(M, S, F)
    ids = torch.zeros(M, S, dtype=torch.int64)
    for m in range(M):
        for s in range(S):
            feat[m, s] = torch.tensor([m, s, ep[s], step[s], final[s]], dtype=torch.float32)
            ids[m, s] = ident(m, s, ep[s], step[s], final[s])
    return make_view(ids), feat


def reward_of(m, s, ep, step):
    return float(m * 0.5 + s * 0.25 + ep + step / 1024)


class StreamSim:
    """Drives a ReplayMemory with S streams of random-length episodes and logs every write."""

    def __init__(self, M, S, T, seed=0, with_global_map=False):
        self.M, self.S, self.T = M, S, T
        self.rng = random.Random(seed)
        self.mem = ReplayMemory(M, S, S * T, view_shape=VIEW, feature_size=F, seed=seed,
                                global_shape=(1, 3, 3) if with_global_map else None)
        self.ep = [0] * S
        self.step = [0] * S
        self.length = [self._new_length() for _ in range(S)]
        self.log = [[("obs", 0, 0)] for _ in range(S)]  # per stream: (kind, episode, step) per written slot
        self.flags = {}  # (s, ep, step) -> (terminated, truncated) of the transition leaving that obs
        self.cur = make_obs(M, S, self.ep, self.step, [0] * S)

    def _new_length(self):
        return self.rng.randint(1, 6)

    def _global(self, ep, step, final):
        g = torch.zeros(self.S, 1, 3, 3, dtype=torch.uint8)
        for s in range(self.S):
            code = (ep[s] * 31 + step[s] * 7 + final[s]) % 512
            g[s].view(-1)[:] = torch.tensor([(code >> k) & 1 for k in range(9)], dtype=torch.uint8)
        return g

    def advance(self):
        M, S = self.M, self.S
        action = torch.tensor([[self.step[s] % A for s in range(S)] for m in range(M)])
        reward = torch.tensor([[reward_of(m, s, self.ep[s], self.step[s]) for s in range(S)] for m in range(M)])
        done = [self.step[s] + 1 == self.length[s] for s in range(S)]
        term = [d and self.rng.random() < 0.5 for d in done]
        trunc = [d and not t for d, t in zip(done, term)]
        fin_step = [self.step[s] + 1 for s in range(S)]
        final = make_obs(M, S, self.ep, fin_step, [int(d) for d in done])
        new_ep = [self.ep[s] + done[s] for s in range(S)]
        new_step = [0 if done[s] else self.step[s] + 1 for s in range(S)]
        nxt = make_obs(M, S, new_ep, new_step, [0] * S)
        kw = {}
        if self.mem.global_shape is not None:
            kw = dict(global_map=self._global(self.ep, self.step, [0] * S),
                      next_global_map=self._global(new_ep, new_step, [0] * S),
                      final_global_map=self._global(self.ep, fin_step, [int(d) for d in done]))
        self.mem.add(Transition(self.cur[0], self.cur[1], action, reward, torch.tensor(term), torch.tensor(trunc),
                                nxt[0], nxt[1], final[0], final[1], **kw))
        for s in range(S):
            self.flags[(s, self.ep[s], self.step[s])] = (term[s], trunc[s])
            if done[s]:
                self.log[s].append(("final", self.ep[s], fin_step[s]))
                self.length[s] = self._new_length()
            self.log[s].append(("obs", new_ep[s], new_step[s]))
        self.ep, self.step, self.cur = new_ep, new_step, nxt

    def expected_valid(self):
        """{(s, ep, step)} of transitions whose obs and next obs are both still in the ring."""
        out = set()
        for s in range(self.S):
            entries = self.log[s]
            start = max(0, len(entries) - self.T)
            for j in range(start, len(entries) - 1):
                kind, ep, step = entries[j]
                if kind == "obs":
                    out.add((s, ep, step))
        return out


def check_batch(sim: StreamSim, batch, expected):
    M, B = batch.action.shape
    feat, nfeat = batch.features, batch.next_features
    for m in range(M):
        for b in range(B):
            mm, s, ep, step, fin = (int(v) for v in feat[m, b])
            assert mm == m and fin == 0, "a sampled transition must start at a normal observation of its own memory"
            assert (s, ep, step) in expected, f"sampled {(s, ep, step)}, which is overwritten or has no next yet"
            nm, ns, nep, nstep, nfin = (int(v) for v in nfeat[m, b])
            term, trunc = sim.flags[(s, ep, step)]
            # The next observation is the same episode's next step; at an episode end its final observation.
            assert (nm, ns, nep, nstep) == (m, s, ep, step + 1)
            assert nfin == int(term or trunc)
            assert bool(batch.terminated[m, b]) == term and bool(batch.truncated[m, b]) == trunc
            assert int(batch.action[m, b]) == step % A
            assert float(batch.reward[m, b]) == pytest.approx(reward_of(m, s, ep, step))
    ids = torch.tensor([[ident(m, *(int(v) for v in feat[m, b, 1:4]), 0) for b in range(B)] for m in range(M)])
    nids = torch.tensor([[ident(m, *(int(v) for v in nfeat[m, b, 1:5])) for b in range(B)] for m in range(M)])
    assert torch.equal(batch.view, make_view(ids))
    assert torch.equal(batch.next_view, make_view(nids))


def test_next_obs_never_crosses_episode_or_overwrite():
    sim = StreamSim(M=2, S=3, T=13, seed=1)
    checked_wrapped = False
    for t in range(80):  # about 6 wraparounds of each 13-slot ring
        sim.advance()
        expected = sim.expected_valid()
        assert sim.mem.num_valid == len(expected)
        if t % 3 == 0 or t < 15:
            check_batch(sim, sim.mem.sample(64), expected)
        checked_wrapped |= min(len(lg) for lg in sim.log) > sim.T
    assert checked_wrapped


@pytest.mark.parametrize("steps", [9, 50])  # before wraparound (streams filled unevenly) and after
def test_sampling_is_uniform_over_valid_transitions(steps):
    sim = StreamSim(M=1, S=4, T=16, seed=2)
    for _ in range(steps):
        sim.advance()
    if steps < sim.T:
        assert len({len(lg) for lg in sim.log}) > 1, "streams should have written different numbers of slots"
    expected = sim.expected_valid()
    n = 40000
    batch = sim.mem.sample(n)
    keys = [tuple(int(v) for v in row[1:4]) for row in batch.features[0]]
    counts = {k: 0 for k in expected}
    for k in keys:
        counts[k] += 1  # KeyError if an invalid transition was sampled
    k = len(expected)
    chi2 = sum((c - n / k) ** 2 / (n / k) for c in counts.values())
    assert min(counts.values()) > 0
    assert chi2 < (k - 1) + 6 * math.sqrt(2 * (k - 1)), f"chi2={chi2:.1f} with {k - 1} dof: sampling is not uniform"


def test_memories_sample_independently_and_reproducibly():
    runs = []
    for _ in range(2):
        sim = StreamSim(M=3, S=2, T=20, seed=3)
        for _ in range(15):
            sim.advance()
        runs.append(sim.mem.sample(32).index)
    assert torch.equal(runs[0], runs[1])  # same seed, same draws
    idx = runs[0]
    assert not torch.equal(idx[0], idx[1]) and not torch.equal(idx[1], idx[2])  # each memory its own generator


def test_the_global_map_follows_its_transition():
    sim = StreamSim(M=2, S=2, T=9, seed=4, with_global_map=True)
    for _ in range(30):
        sim.advance()
    batch = sim.mem.sample(128)
    for m in range(2):
        for b in range(128):
            _, s, ep, step, _ = (int(v) for v in batch.features[m, b])
            _, _, nep, nstep, nfin = (int(v) for v in batch.next_features[m, b])
            want = sim._global([ep] * 2, [step] * 2, [0] * 2)[0]
            nwant = sim._global([nep] * 2, [nstep] * 2, [nfin] * 2)[0]
            assert torch.equal(batch.global_map[m, b], want)
            assert torch.equal(batch.next_global_map[m, b], nwant)


def test_break_streams_does_not_pair_across_an_external_reset():
    M, S = 1, 2
    mem = ReplayMemory(M, S, 40, view_shape=VIEW, feature_size=F)
    no = torch.zeros(S, dtype=torch.bool)
    a = torch.zeros(M, S, dtype=torch.int64)
    r = torch.zeros(M, S)
    obs = [make_obs(M, S, [ep] * S, [st] * S, [0] * S) for ep, st in [(0, 0), (0, 1), (0, 2), (5, 0), (5, 1)]]
    mem.add(Transition(*obs[0], a, r, no, no, *obs[1]))
    mem.add(Transition(*obs[1], a, r, no, no, *obs[2]))
    mem.break_streams()  # the worlds are reset: obs[3] does not follow obs[2]
    mem.add(Transition(*obs[3], a, r, no, no, *obs[4]))
    assert mem.num_valid == 3 * S
    batch = mem.sample(200)
    pairs = {(int(f[2]), int(f[3]), int(nf[2]), int(nf[3])) for f, nf in zip(batch.features[0], batch.next_features[0])}
    assert pairs == {(0, 0, 0, 1), (0, 1, 0, 2), (5, 0, 5, 1)}


def test_errors_for_missing_final_obs_and_empty_memory():
    mem = ReplayMemory(1, 2, 12, view_shape=VIEW, feature_size=F)
    with pytest.raises(RuntimeError):
        mem.sample(4)
    v, f = make_obs(1, 2, [0, 0], [0, 0], [0, 0])
    with pytest.raises(ValueError, match="final"):
        mem.add(Transition(v, f, torch.zeros(1, 2), torch.zeros(1, 2), torch.tensor([True, False]),
                           torch.zeros(2, dtype=torch.bool), v, f))
    with pytest.raises(ConfigError, match="capacity"):
        ReplayMemory(1, 8, 16, view_shape=VIEW, feature_size=F)


@pytest.mark.parametrize("shape", [(5, 196), (3, 2, 9), (7, 8), (1, 1), (4, 1200)])
def test_bit_packing_round_trips_and_matches_numpy(shape):
    g = torch.Generator().manual_seed(shape[-1])
    x = (torch.rand(shape, generator=g) < 0.4).to(torch.uint8)
    packed = pack_bits(x)
    assert packed.dtype == torch.uint8 and packed.shape[-1] == (shape[-1] + 7) // 8
    assert np.array_equal(packed.numpy(), np.packbits(x.numpy(), axis=-1))
    assert torch.equal(unpack_bits(packed, shape[-1]), x)
    # any nonzero value counts as 1, bool input too, and a non-contiguous input is fine
    assert torch.equal(pack_bits(x * 255), packed) and torch.equal(pack_bits(x.bool()), packed)
    wide = torch.cat([x, x], dim=-1)[..., : shape[-1]]
    assert torch.equal(pack_bits(wide), packed)


def test_bytes_match_allocation_and_default_config_fits_3_gib():
    for kw in ({}, {"global_shape": (3, 20, 20)}):
        mem = ReplayMemory(8, 4, 4 * 50, view_shape=(4, 7, 7), feature_size=28, **kw)
        est = ReplayMemory.estimate_bytes(8, 200, (4, 7, 7), 28, num_streams=4, **kw)
        assert mem.nbytes == est
        assert mem.bytes_per_transition == pytest.approx(est / (8 * 200))
    # The paper's default: 20x20 world, 8 predators with 4x7x7 views and F = 28, 2**20 slots per agent.
    from pursuit_marl.env.config import PursuitConfig

    cfg = PursuitConfig()
    w = cfg.predator_window
    default = ReplayMemory.estimate_bytes(cfg.num_predators, DQNConfig().replay_capacity, (4, w, w),
                                          cfg.feature_size("predator"), num_streams=16)
    assert default < 3 * 2**30, f"default replay needs {default / 2**30:.2f} GiB"
    # The same for the centralised memory with the global map (one memory of 2**20 slots, E*N streams).
    central = ReplayMemory.estimate_bytes(1, 2**20, (4, w, w), cfg.feature_size("predator"), num_streams=16 * 8,
                                          global_shape=(3, cfg.height, cfg.width))
    assert central < 3 * 2**30


@pytest.mark.parametrize("mode", ["distributed", "centralised"])
def test_learner_observe_routes_agents_and_final_obs(mode):
    """Through DQNLearner.observe: each sample's next observation is its own world's and agent's next."""
    E, N = 3, 2
    cfg = DQNConfig(mode=mode, replay_capacity=E * N * 30, batch_size=16)
    learner = DQNLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=F, num_actions=A, seed=5)

    def obs(ep, step, final):  # env layout (E, N, ...), features [e, n, ep, step, final]
        feat = torch.tensor([[[e, n, ep[e], step[e], final[e]] for n in range(N)] for e in range(E)], dtype=torch.float32)
        ids = torch.tensor([[ident(n, e, ep[e], step[e], final[e]) for n in range(N)] for e in range(E)])
        return make_view(ids), feat

    lengths = [3, 4, 5]
    ep, step = [0] * E, [0] * E
    cur = obs(ep, step, [0] * E)
    ends = {}
    for _ in range(25):
        done = [step[e] + 1 == lengths[e] for e in range(E)]
        term = torch.tensor([d and e == 0 for e, d in enumerate(done)])
        trunc = torch.tensor([d and e != 0 for e, d in enumerate(done)])
        final = obs(ep, [s + 1 for s in step], [int(d) for d in done])
        nep = [ep[e] + done[e] for e in range(E)]
        nstep = [0 if done[e] else step[e] + 1 for e in range(E)]
        nxt = obs(nep, nstep, [0] * E)
        actions = torch.tensor([[(step[e] + n) % A for n in range(N)] for e in range(E)])
        rewards = torch.tensor([[e + n / 10 for n in range(N)] for e in range(E)])
        learner.observe(Transition(cur[0], cur[1], actions, rewards, term, trunc, nxt[0], nxt[1], final[0], final[1]))
        for e in range(E):
            ends[(e, ep[e], step[e])] = (bool(term[e]), bool(trunc[e]))
        ep, step, cur = nep, nstep, nxt
    batch = learner.memory.sample(200)
    assert batch.features.shape[0] == (N if mode == "distributed" else 1)
    for m in range(batch.features.shape[0]):
        for b in range(200):
            e, n, e_ep, e_step, fin = (int(v) for v in batch.features[m, b])
            if mode == "distributed":
                assert n == m  # agent n's transitions live in memory n only
            assert fin == 0
            ne, nn_, nep_, nstep_, nfin = (int(v) for v in batch.next_features[m, b])
            t, tr = ends[(e, e_ep, e_step)]
            assert (ne, nn_, nep_, nstep_, nfin) == (e, n, e_ep, e_step + 1, int(t or tr))
            assert (bool(batch.terminated[m, b]), bool(batch.truncated[m, b])) == (t, tr)
            assert int(batch.action[m, b]) == (e_step + n) % A
            assert float(batch.reward[m, b]) == pytest.approx(e + n / 10)
