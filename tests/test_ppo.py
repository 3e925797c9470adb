"""IPPO and MAPPO: the clipped loss, advantages with truncation, and the epochs of minibatches against
separate networks updated by plain loops; acting, state, and learning through the real training loop."""

from __future__ import annotations

import copy
import math

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from pursuit_marl.errors import ConfigError
from pursuit_marl.learners.ensemble import copy_network_member_to_torch
from pursuit_marl.learners.ppo import PPOConfig, PPOLearner, clipped_policy_loss, normalise_advantages
from pursuit_marl.learners.transition import Transition
from pursuit_marl.training.run import train

from helpers import (A, E, FEAT, N, TINY_WORLD, VIEW, advantages_by_definition, assert_beats_random_predators,
                     assert_members_equal, assert_repeatable_resumable_playable, feed, make_rollout, tiny_ppo_config)

GLOBAL = (3, 4, 4)


def test_clipped_loss_matches_its_definition():
    g = torch.Generator().manual_seed(0)
    logp, logp_old = torch.randn(2, 50, generator=g) * 0.5, torch.randn(2, 50, generator=g) * 0.5
    adv = torch.randn(2, 50, generator=g)
    got = clipped_policy_loss(logp, logp_old, adv, 0.2)
    for n in range(2):
        terms = []
        for j in range(50):
            rho = math.exp(float(logp[n, j]) - float(logp_old[n, j]))
            a = float(adv[n, j])
            terms.append(min(rho * a, min(max(rho, 0.8), 1.2) * a))
        assert float(got[n]) == pytest.approx(-sum(terms) / 50, rel=1e-5)
    ratio = (logp - logp_old).exp()
    assert ((ratio > 1.2) & (adv > 0)).any() and ((ratio < 0.8) & (adv < 0)).any(), "both clips must be exercised"
    norm = normalise_advantages(adv)
    torch.testing.assert_close(norm.mean(1), torch.zeros(2), atol=1e-6, rtol=0)
    torch.testing.assert_close(norm.std(1, correction=0), torch.ones(2), atol=1e-5, rtol=0)
    assert torch.equal(normalise_advantages(torch.tensor([[3.0]])), torch.tensor([[0.0]]))


# ---------------------------------------------------------------------- PPO against separate networks and loops
class RefPPO(nn.Module):
    """One agent's actor and critic as ordinary modules (the critic optionally on the global map too)."""

    def __init__(self, hidden, global_size=0, global_dense=8):
        super().__init__()
        sizes = [math.prod(VIEW) + FEAT, *hidden]
        self.actor = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes, sizes[1:]))
        self.policy = nn.Linear(sizes[-1], A)
        self.critic = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes, sizes[1:]))
        self.critic_global = nn.Linear(global_size, global_dense) if global_size else None
        self.value = nn.Linear(sizes[-1] + (global_dense if global_size else 0), 1)

    @staticmethod
    def _mlp(layers, view, feat):
        x = torch.cat([view.float().flatten(-3), feat], dim=-1)
        for layer in layers:
            x = F.relu(layer(x))
        return x

    def forward(self, view, feat, glob=None):
        h = self._mlp(self.critic, view, feat)
        if self.critic_global is not None:
            h = torch.cat([h, F.relu(self.critic_global(glob.float().flatten(-3)))], dim=-1)
        return self.policy(self._mlp(self.actor, view, feat)), self.value(h).squeeze(-1)


def with_global(steps, g):
    for s in steps:
        s["glob"] = (torch.rand(E, *GLOBAL, generator=g) < 0.4).to(torch.uint8)
        done = (s["term"] | s["trunc"]).view(E, 1, 1, 1)
        s["final_glob"] = torch.where(done, (torch.rand(E, *GLOBAL, generator=g) < 0.4).to(torch.uint8), s["glob"])
    return steps


def feed_global(learner, steps):
    for s in steps:
        learner.observe(Transition(s["view"], s["feat"], s["action"], s["reward"], s["term"], s["trunc"],
                                   s["next_view"], s["next_feat"], s["final_view"], s["final_feat"], global_map=s["glob"],
                                   next_global_map=s["glob"], final_global_map=s["final_glob"]))


class RefValueNorm:
    """MAPPO's ValueNorm (valuenorm.py, per_element_update=False) for one network, in Python floats."""

    def __init__(self, beta=0.99999, eps=1e-5):
        self.beta, self.eps, self.m, self.s, self.d = beta, eps, 0.0, 0.0, 0.0

    def update(self, xs):
        self.m = self.m * self.beta + sum(xs) / len(xs) * (1 - self.beta)
        self.s = self.s * self.beta + sum(x * x for x in xs) / len(xs) * (1 - self.beta)
        self.d = self.d * self.beta + (1 - self.beta)

    def stats(self):
        mu = self.m / max(self.d, self.eps)
        return mu, math.sqrt(max(self.s / max(self.d, self.eps) - mu * mu, 1e-2))


def ref_update(net, opt, steps, member, cfg, perms, norm):
    """PPO on one agent's samples, written with loops over samples: old log-probs and values, GAE or n-step
    returns from their definition, then the learner's permutations cut into minibatches (with MAPPO's value
    normalisation, value clipping and separate gradient clipping where the config asks for them).
    Returns the minibatch losses and how many samples' value loss took the clipped branch."""
    T = len(steps)
    rows = lambda x: x[:, member]
    reward = lambda s: s["reward"].sum(1) if cfg.team_reward else rows(s["reward"])
    denorm = (lambda v: v * norm.stats()[1] + norm.stats()[0]) if cfg.value_norm else (lambda v: v)
    samples = []  # time-major, world within step, as the learner's K = T * E samples
    with torch.no_grad():
        for t, s in enumerate(steps):
            logits, v = net(rows(s["view"]), rows(s["feat"]), s.get("glob"))
            _, nv = net(rows(s["final_view"]), rows(s["final_feat"]), s.get("final_glob"))
            for e in range(E):
                samples.append(dict(t=t, e=e, logp_old=float(torch.log_softmax(logits[e], -1)[int(rows(s["action"])[e])]),
                                    v_old=float(v[e]), v=denorm(float(v[e])), nv=denorm(float(nv[e])),
                                    r=float(reward(s)[e]), term=bool(s["term"][e]), trunc=bool(s["trunc"][e])))
    for e in range(E):
        col = [samples[t * E + e] for t in range(T)]
        r, v, nv = [c["r"] for c in col], [c["v"] for c in col], [c["nv"] for c in col]
        term, trunc = [c["term"] for c in col], [c["trunc"] for c in col]
        adv, ret = advantages_by_definition(r, v, nv, term, trunc, cfg.gamma, cfg.gae_lambda)
        for t in range(T):
            col[t]["adv"], col[t]["ret"] = adv[t], ret[t]
    losses, clipped_branch = [], 0
    for perm in perms:
        for mb in perm.tensor_split(cfg.minibatches):
            chosen = [samples[int(k)] for k in mb]
            if cfg.value_norm:
                norm.update([c["ret"] for c in chosen])
            mu, sigma = norm.stats() if cfg.value_norm else (0.0, 1.0)
            advs = torch.tensor([c["adv"] for c in chosen])
            if cfg.norm_advantages:
                advs = (advs - advs.mean()) / (advs.std(correction=0) + 1e-8)
            total = 0.0
            for c, a in zip(chosen, advs):
                s = steps[c["t"]]
                glob = None if "glob" not in s else s["glob"][c["e"]:c["e"] + 1]
                logits, value = net(rows(s["view"])[c["e"]:c["e"] + 1], rows(s["feat"])[c["e"]:c["e"] + 1], glob)
                logp = torch.log_softmax(logits[0], -1)
                ratio = torch.exp(logp[int(rows(s["action"])[c["e"]])] - c["logp_old"])
                pg = -torch.minimum(ratio * a, ratio.clamp(1 - cfg.clip_coef, 1 + cfg.clip_coef) * a)
                ent = -(logp.exp() * logp).sum()
                target = (c["ret"] - mu) / sigma
                v_loss = (target - value[0]) ** 2
                if cfg.value_clip is not None:
                    v_clip = c["v_old"] + (value[0] - c["v_old"]).clamp(-cfg.value_clip, cfg.value_clip)
                    if float((target - v_clip).detach()) ** 2 > float(v_loss.detach()):
                        v_loss, clipped_branch = (target - v_clip) ** 2, clipped_branch + 1
                total = total + pg + cfg.value_coef * v_loss - cfg.entropy_coef * ent
            loss = total / len(chosen)
            opt.zero_grad()
            loss.backward()
            if cfg.clip_separately:
                torch.nn.utils.clip_grad_norm_([*net.actor.parameters(), *net.policy.parameters()], cfg.grad_clip)
                critic = [*net.critic.parameters(), *net.value.parameters()]
                if net.critic_global is not None:
                    critic += list(net.critic_global.parameters())
                torch.nn.utils.clip_grad_norm_(critic, cfg.grad_clip)
            else:
                torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip)
            opt.step()
            losses.append(float(loss.detach()))
    return losses, clipped_branch


# the first two with MAPPO's value normalisation, value clipping (a small range, so that it acts) and separate
# gradient clips (the defaults),
# the last with none of them (one clip over actor and critic, the plain squared error)
PLAIN = dict(value_norm=False, value_clip=None, clip_separately=False)
CASES = [("ippo-gae", dict(critic="local", gae_lambda=0.9, value_clip=0.005), False),
         ("mappo-nstep-team", dict(critic="global", gae_lambda=None, team_reward=True, global_dense=8, value_clip=0.005),
          True),
         ("ippo-plain", dict(critic="local", gae_lambda=0.9, **PLAIN), False)]


@pytest.mark.parametrize("name,overrides,glob", CASES, ids=[c[0] for c in CASES])
def test_update_equals_loops_over_separate_networks(name, overrides, glob):
    cfg = PPOConfig(mode="distributed", hidden=(8,), lr=3e-3, gamma=0.9, n_steps=4, epochs=2, minibatches=3,
                    clip_coef=0.02, entropy_coef=0.05, value_coef=0.7, grad_clip=0.3, **overrides)
    learner = PPOLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=5,
                         global_shape=GLOBAL if glob else None)
    refs = []
    for i in range(N):
        net = RefPPO((8,), math.prod(GLOBAL) if glob else 0)
        copy_network_member_to_torch(learner.net, i, net)
        refs.append((net, torch.optim.Adam(net.parameters(), lr=cfg.lr, eps=cfg.adam_eps), RefValueNorm()))
    clipped_branch = 0
    g = torch.Generator().manual_seed(0)
    for update in range(2):
        steps = make_rollout(g, cfg.n_steps)
        if glob:
            feed_global(learner, with_global(steps, g))
        else:
            feed(learner, steps)
        draws = copy.deepcopy(learner.minibatch_draws)
        perms = [torch.argsort(draws.keys(cfg.n_steps * E)[0], stable=True) for _ in range(cfg.epochs)]
        assert not torch.equal(perms[0], perms[1])
        out = learner.update()
        for i, (net, opt, norm) in enumerate(refs):
            losses, clipped = ref_update(net, opt, steps, i, cfg, perms, norm)
            clipped_branch += clipped
            assert float(out["loss"][i]) == pytest.approx(sum(losses) / len(losses), rel=1e-4, abs=1e-5), (update, i)
        norms = ("actor_grad_norm", "critic_grad_norm") if cfg.clip_separately else ("grad_norm",)
        assert float(out["clip_fraction"].max()) > 0 and all(float(out[k].max()) > cfg.grad_clip for k in norms), \
            "the ratio clip and the gradient clips must be active for the test to mean something"
    assert (clipped_branch > 0) == (cfg.value_clip is not None), "value clipping must be exercised where it is on"
    assert learner.num_updates == 2 * cfg.epochs * cfg.minibatches
    assert_members_equal(learner.net, [net for net, *_ in refs], name)
    if cfg.value_norm:  # the statistics the learner kept are the loops' own
        mu, sigma = learner.value_norm.stats()
        for i, (_, _, norm) in enumerate(refs):
            assert (float(mu[i, 0]), float(sigma[i, 0])) == pytest.approx(norm.stats(), rel=1e-6, abs=1e-9)


def test_minibatches_cover_every_sample_once_per_epoch_and_truncation_bootstraps():
    cfg = PPOConfig(hidden=(8,), n_steps=3, epochs=3, minibatches=4, gamma=0.5, gae_lambda=1.0)
    learner = PPOLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=2)
    K = 3 * E * N  # shared network: every agent's rows
    seen = []
    for _ in range(cfg.epochs):
        parts = learner._permutations(K).tensor_split(cfg.minibatches, dim=1)
        assert [p.shape[1] for p in parts] == [9, 9, 9, 9]
        seen.append(torch.cat(parts, 1)[0].sort().values)
    assert all(torch.equal(s, torch.arange(K)) for s in seen)
    # a truncated step's return bootstraps from its final observation's value; a terminated one does not
    g = torch.Generator().manual_seed(3)
    steps = make_rollout(g, 3)
    for s in steps:  # no episode ends but two: world 0 truncated, world 1 terminated at step 1
        s["term"], s["trunc"] = torch.zeros(E, dtype=torch.bool), torch.zeros(E, dtype=torch.bool)
        s["final_view"], s["final_feat"] = s["next_view"].clone(), s["next_feat"].clone()
    steps[1]["trunc"][0], steps[1]["term"][1] = True, True
    steps[1]["final_view"][:2] = (torch.rand(2, N, *VIEW, generator=g) < 0.5).to(torch.uint8)
    steps[1]["final_feat"][:2] = torch.randn(2, N, FEAT, generator=g)
    feed(learner, steps)
    data = learner.prepare()
    _, v_final = learner.policy(steps[1]["final_view"], steps[1]["final_feat"])
    ret = data["return"].reshape(3, E, N)  # time-major samples, worlds then agents (shared rows)
    r = steps[1]["reward"]
    torch.testing.assert_close(ret[1, 0], r[0] + 0.5 * v_final[0], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(ret[1, 1], r[1], rtol=1e-5, atol=1e-5)
    r0 = steps[0]["reward"]
    torch.testing.assert_close(ret[0, 0], r0[0] + 0.5 * ret[1, 0], rtol=1e-5, atol=1e-5)  # lambda 1: within the game


def test_shared_critic_reads_each_worlds_state_once_and_values_it_as_per_row():
    cfg = PPOConfig(hidden=(8,), n_steps=3, critic="global", global_dense=8)
    learner = PPOLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=4,
                         global_shape=GLOBAL)
    g = torch.Generator().manual_seed(5)
    feed_global(learner, with_global(make_rollout(g, 3), g))
    K = 3 * E * N
    idx = learner._permutations(K)[:, :20]
    once = learner._critic_inputs(3, idx, final=False)
    assert once["global_map"].shape[1] == 3 * E and "global_index" in once  # 20 samples, 12 states
    data = learner.prepare()
    view, feat = learner._take(data["view"], idx), learner._take(data["feat"], idx)
    per_row = learner.net.values(view, feat, learner._global_of(learner._global[:3], idx))
    torch.testing.assert_close(learner.net.values(view, feat, **once), per_row, rtol=1e-6, atol=1e-6)


def test_config_and_construction_errors():
    assert PPOConfig(critic="global").algorithm == "mappo" and PPOConfig().algorithm == "ippo"
    for bad, match in ((dict(critic="joint"), "critic='joint' is invalid"), (dict(epochs=0), "epochs=0 is invalid"),
                       (dict(clip_coef=0.0), "clip_coef=0.0 is invalid"), (dict(team_reward=1), "team_reward=1"),
                       (dict(value_clip=0), "value_clip=0 is invalid"), (dict(value_norm=None), "value_norm=None"),
                       (dict(clip_separately="yes"), "clip_separately='yes'")):
        with pytest.raises(ConfigError, match=match):
            PPOConfig(**bad)
    with pytest.raises(ConfigError, match="minibatches=100 is invalid"):
        PPOLearner(PPOConfig(n_steps=2, minibatches=100), num_agents=N, num_envs=E, view_shape=VIEW,
                   feature_size=FEAT, num_actions=A)
    with pytest.raises(ConfigError, match="global_shape=None is invalid"):  # MAPPO's critic needs env.global_map()
        PPOLearner(PPOConfig(critic="global"), num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT,
                   num_actions=A)


def test_state_dict_round_trip_continues_identically():
    cfg = PPOConfig(hidden=(8,), n_steps=3, critic="global", global_dense=8)
    make = lambda: PPOLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A,
                              seed=4, global_shape=GLOBAL)
    a = make()
    g = torch.Generator().manual_seed(2)
    feed_global(a, with_global(make_rollout(g, 3), g))
    a.update()
    b = make()
    b.load_state_dict(a.state_dict())
    steps = with_global(make_rollout(g, 3), g)
    feed_global(a, steps), feed_global(b, steps)
    torch.testing.assert_close(a.update()["loss"], b.update()["loss"], rtol=0, atol=0)  # same minibatches too
    for pa, pb in zip(a.net.parameters(), b.net.parameters()):
        assert torch.equal(pa, pb)
    obs = steps[0]["view"], steps[0]["feat"]
    assert torch.equal(a.act(*obs, 0.5), b.act(*obs, 0.5))


# ---------------------------------------------------------------------- through the training loop
@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ippo", "mappo"])
def test_beats_random_predators_on_a_tiny_world(tmp_path, algo):
    assert_beats_random_predators(train(tiny_ppo_config(algo), tmp_path / algo))


def test_same_seed_same_run_resume_evaluate_render(tmp_path):
    assert_repeatable_resumable_playable(tiny_ppo_config("mappo", episodes=2, num_envs=2, n_steps=5, hidden=(16,),
                                              checkpoint_every=1, env=dict(TINY_WORLD, max_steps=20)), tmp_path)


def test_value_normalisation_brings_the_critics_gradient_to_the_actors_scale():
    """At this game's reward scale (team returns of hundreds) the critic's gradient on raw returns is hundreds
    of times the actor's, so one clip over both would shrink the actor's step to nothing; on normalised
    returns the two are of one scale, and clip_separately bounds each by its own norm."""
    ratios = {}
    for name, kw in (("plain", dict(value_norm=False, value_clip=None)), ("mappo", {})):
        cfg = PPOConfig(hidden=(64, 64), n_steps=16, epochs=1, minibatches=1, clip_separately=True, **kw)
        learner = PPOLearner(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=0)
        steps = make_rollout(torch.Generator().manual_seed(0), 16)
        for s in steps:
            s["reward"] = s["reward"].abs() * 30
        feed(learner, steps)
        out = learner.update()
        ratios[name] = float(out["critic_grad_norm"][0] / out["actor_grad_norm"][0])
    assert ratios["plain"] > 100 and ratios["mappo"] < 10, ratios
