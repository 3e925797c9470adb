"""The ensemble learner is N independent learners.

N ordinary torch.nn networks, written here from the torso/head description, each with
its own target network, its own torch.optim.Adam (torch's default implementation) and
its own torch.nn.utils.clip_grad_norm_, are trained on the same batches as the
ensemble DQNLearner (one batched network, one fused Adam over stacked parameters,
per-member clipping); both must end with the same parameters.
"""

from __future__ import annotations

import copy
import math

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from pursuit_marl.learners.dqn import DQNConfig, DQNLearner
from pursuit_marl.learners.ensemble import (
    EnsembleConv2d,
    EnsembleLinear,
    copy_network_member_to_torch,
    member_to_torch,
)
from pursuit_marl.learners.replay import ReplayBatch

N, B, A, FEAT = 3, 24, 5, 6
VIEW = (4, 7, 7)


class RefMLP(nn.Module):
    def __init__(self, hidden, dueling=True):
        super().__init__()
        sizes = [math.prod(VIEW) + FEAT, *hidden]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes, sizes[1:]))
        self.dueling = dueling
        if dueling:
            self.value, self.advantage = nn.Linear(sizes[-1], 1), nn.Linear(sizes[-1], A)
        else:
            self.q = nn.Linear(sizes[-1], A)

    def forward(self, view, feat):
        x = torch.cat([view.float().flatten(1), feat], dim=1)
        for layer in self.layers:
            x = F.relu(layer(x))
        if not self.dueling:
            return self.q(x)
        adv = self.advantage(x)
        return self.value(x) + adv - adv.mean(dim=1, keepdim=True)


class RefConv(nn.Module):
    """MAgent's torso: two 3x3 convs, a dense layer on them and one on the features, then duelling."""

    def __init__(self, channels=(8, 8), dense=16, feature_dense=12):
        super().__init__()
        self.conv1 = nn.Conv2d(VIEW[0], channels[0], 3)
        self.conv2 = nn.Conv2d(channels[0], channels[1], 3)
        self.view_dense = nn.Linear(channels[1] * 3 * 3, dense)
        self.feature_dense = nn.Linear(FEAT, feature_dense)
        self.value = nn.Linear(dense + feature_dense, 1)
        self.advantage = nn.Linear(dense + feature_dense, A)

    def forward(self, view, feat):
        h = F.relu(self.conv2(F.relu(self.conv1(view.float()))))
        x = torch.cat([F.relu(self.view_dense(h.flatten(1))), F.relu(self.feature_dense(feat))], dim=1)
        adv = self.advantage(x)
        return self.value(x) + adv - adv.mean(dim=1, keepdim=True)


def random_batch(g: torch.Generator) -> ReplayBatch:
    def view():
        return (torch.rand(N, B, *VIEW, generator=g) < 0.3).to(torch.uint8)

    return ReplayBatch(
        view=view(), features=torch.randn(N, B, FEAT, generator=g), action=torch.randint(0, A, (N, B), generator=g),
        reward=torch.randn(N, B, generator=g) * 3, next_view=view(), next_features=torch.randn(N, B, FEAT, generator=g),
        terminated=torch.rand(N, B, generator=g) < 0.2, truncated=torch.rand(N, B, generator=g) < 0.2,
    )


def ref_update(net, target, opt, batch, i, cfg):
    with torch.no_grad():
        q_next = target(batch.next_view[i], batch.next_features[i])
        if cfg.double:
            best = q_next.gather(1, net(batch.next_view[i], batch.next_features[i]).argmax(1, keepdim=True)).squeeze(1)
        else:
            best = q_next.max(dim=1).values
        y = batch.reward[i] + cfg.gamma * (1 - batch.terminated[i].float()) * best
    q = net(batch.view[i], batch.features[i]).gather(1, batch.action[i].unsqueeze(1)).squeeze(1)
    loss = F.mse_loss(q, y) if cfg.loss == "mse" else F.huber_loss(q, y)
    opt.zero_grad()
    loss.backward()
    norm = None
    if cfg.grad_clip is not None:
        norm = float(torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip))
    opt.step()
    return norm


CASES = [
    ("mlp", dict(torso="mlp", hidden=(32, 16)), lambda: RefMLP((32, 16))),
    ("mlp-plain-double-huber", dict(torso="mlp", hidden=(20,), dueling=False, double=True, loss="huber"),
     lambda: RefMLP((20,), dueling=False)),
    ("conv", dict(torso="conv", conv_channels=(8, 8), conv_dense=16, feature_dense=12), RefConv),
]


@pytest.mark.parametrize("name,overrides,ref_factory", CASES, ids=[c[0] for c in CASES])
def test_ensemble_learner_equals_separate_networks(name, overrides, ref_factory):
    cfg = DQNConfig(lr=3e-3, gamma=0.9, batch_size=B, target_update=7, grad_clip=0.5, replay_capacity=64, **overrides)
    learner = DQNLearner(cfg, num_agents=N, num_envs=2, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=11)
    refs = []
    for i in range(N):
        torch.manual_seed(100 + i)
        net = ref_factory()
        copy_network_member_to_torch(learner.online, i, net)
        target = copy.deepcopy(net)
        refs.append((net, target, torch.optim.Adam(net.parameters(), lr=cfg.lr)))

    # Same outputs before training: the ensemble member is the ordinary network.
    batch = random_batch(torch.Generator().manual_seed(0))
    q_ens = learner.online(batch.view, batch.features)
    for i, (net, _, _) in enumerate(refs):
        torch.testing.assert_close(q_ens[i], net(batch.view[i], batch.features[i]), atol=1e-5, rtol=1e-5)

    g = torch.Generator().manual_seed(1)
    clipped = 0
    for step in range(20):
        batch = random_batch(g)
        out = learner.update(batch)
        for i, (net, target, opt) in enumerate(refs):
            norm = ref_update(net, target, opt, batch, i, cfg)
            assert float(out["grad_norm"][i]) == pytest.approx(norm, rel=1e-4, abs=1e-6)
            clipped += norm > cfg.grad_clip
            if (step + 1) % cfg.target_update == 0:
                target.load_state_dict(net.state_dict())
    assert learner.num_updates == 20
    assert clipped > N * 10, "the clip must be active for the test to mean something"

    for i, (net, target, _) in enumerate(refs):
        mine = copy.deepcopy(net)
        copy_network_member_to_torch(learner.online, i, mine)
        mine_t = copy.deepcopy(target)
        copy_network_member_to_torch(learner.target, i, mine_t)
        for (k, a), (_, b) in zip(mine.named_parameters(), net.named_parameters()):
            torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4, msg=f"{name}: agent {i} online {k}")
        for (k, a), (_, b) in zip(mine_t.named_parameters(), target.named_parameters()):
            torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-4, msg=f"{name}: agent {i} target {k}")
    # and training moved the parameters at all (so the equality above is not trivial)
    start = DQNLearner(cfg, num_agents=N, num_envs=2, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=11)
    moved = [(a - b).abs().max() for a, b in zip(learner.online.parameters(), start.online.parameters())]
    assert max(moved) > 1e-3


def test_agent_update_is_unaffected_by_other_agents_data():
    cfg = DQNConfig(lr=1e-2, batch_size=B, target_update=4, grad_clip=0.3, hidden=(32, 32), replay_capacity=64)

    def run(perturb_agent):
        learner = DQNLearner(cfg, num_agents=N, num_envs=2, view_shape=VIEW, feature_size=FEAT, num_actions=A, seed=3)
        g = torch.Generator().manual_seed(7)
        for _ in range(10):
            batch = random_batch(g)
            if perturb_agent is not None:
                j = perturb_agent
                batch.reward[j] += 100.0
                batch.features[j] *= -3.0
                batch.view[j] = 1 - batch.view[j]
            learner.update(batch)
        return [p.detach().clone() for p in learner.online.parameters()]

    base, perturbed = run(None), run(1)
    for a, b in zip(base, perturbed):
        for i in (0, 2):
            torch.testing.assert_close(a[i], b[i], atol=1e-6, rtol=0)
    assert max(float((a[1] - b[1]).abs().max()) for a, b in zip(base, perturbed)) > 1e-2


def test_member_initialisation_matches_torch_defaults():
    g = torch.Generator().manual_seed(5)
    lin = EnsembleLinear(3, 7, 4, generator=g)
    torch.manual_seed(5)
    for i in range(3):  # members are initialised one after another, as 3 nn.Linear built in a row
        ref = nn.Linear(7, 4)
        torch.testing.assert_close(lin.weight[i].T, ref.weight, atol=0, rtol=0)
        torch.testing.assert_close(lin.bias[i], ref.bias, atol=0, rtol=0)
    g = torch.Generator().manual_seed(6)
    conv = EnsembleConv2d(2, 3, 5, 3, generator=g)
    torch.manual_seed(6)
    for i in range(2):
        ref = nn.Conv2d(3, 5, 3)
        torch.testing.assert_close(conv.weight[i], ref.weight, atol=0, rtol=0)
        torch.testing.assert_close(conv.bias[i], ref.bias, atol=0, rtol=0)


@pytest.mark.parametrize("impl", ["grouped", "unfold"])
def test_ensemble_layers_compute_each_member_separately(impl):
    g = torch.Generator().manual_seed(0)
    lin = EnsembleLinear(4, 6, 3, generator=g)
    x = torch.randn(4, 2, 5, 6, generator=g)  # extra middle dims are allowed
    y = lin(x)
    for i in range(4):
        torch.testing.assert_close(y[i], member_to_torch(lin, i)(x[i]), atol=1e-6, rtol=1e-5)
    conv = EnsembleConv2d(3, 4, 6, 3, padding=1, generator=g, impl=impl)
    x = torch.randn(3, 5, 4, 7, 7, generator=g)
    y = conv(x)
    assert y.shape == (3, 5, 6, 7, 7)
    for i in range(3):
        torch.testing.assert_close(y[i], member_to_torch(conv, i)(x[i]), atol=1e-5, rtol=1e-5)
