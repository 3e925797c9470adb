"""The learner contract (learners/base.py): every learner implements what the training side calls, and the
training side calls only that, without probing a learner for what it has."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import torch

import pursuit_marl
from pursuit_marl.learners.base import EnsembleLearner
from pursuit_marl.learners.registry import ALGORITHM_NAMES, ALGORITHMS, learner_config
from pursuit_marl.learners.transition import Transition

TRAINING = Path(pursuit_marl.__file__).parent / "training"
N, E, A, FEAT, VIEW, MAP = 2, 3, 5, 4, (4, 3, 3), (3, 5, 5)


def test_the_training_side_probes_no_learner():
    """No hasattr anywhere in training/, and no getattr with a default on a learner or its config."""
    found = []
    for path in sorted(TRAINING.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("hasattr", "getattr"):
                target = ast.unparse(node.args[0])
                if node.func.id == "hasattr" or (len(node.args) == 3 and "learner" in target):
                    found.append(f"{path.name}:{node.lineno} {ast.unparse(node)}")
    assert not found, found


@pytest.mark.parametrize("algo", ALGORITHM_NAMES)
def test_every_learner_keeps_the_contract(algo):
    cls = ALGORITHMS[algo].learner_cls
    for name in ("act", "observe", "update"):
        assert getattr(cls, name) is not getattr(EnsembleLearner, name), f"{cls.__name__} does not implement {name}"
    config = cls.play_config(learner_config(algo, hidden=(8,)), E)  # the smallest memory that holds E worlds
    learner = cls(config, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT, num_actions=A,
                  global_shape=MAP if cls.needs_global_map(config) else None, seed=3)
    g = torch.Generator().manual_seed(0)
    maps = cls.needs_global_map(config)

    def obs():
        return (torch.rand(E, N, *VIEW, generator=g) < 0.3).to(torch.uint8), torch.randn(E, N, FEAT, generator=g)

    def global_map():
        return (torch.rand(E, *MAP, generator=g) < 0.3).to(torch.uint8) if maps else None

    view, feat, gmap = *obs(), global_map()
    no = torch.zeros(E, dtype=torch.bool)
    learner.break_streams()
    for t in range(1000):
        actions = learner.act(view, feat, 0.5, global_map=gmap if config.global_state else None)
        assert actions.shape == (E, N) and actions.dtype == torch.int64
        nview, nfeat, ngmap = *obs(), global_map()
        learner.observe(Transition(view, feat, actions, torch.randn(E, N, generator=g), no, no, nview, nfeat,
                                   nview, nfeat, gmap, ngmap, ngmap))
        learner.reset_hidden(no)
        view, feat, gmap = nview, nfeat, ngmap
        if learner.ready() and (learner.on_policy or t >= 40):  # a full rollout; replay: enough for a batch
            break
    assert learner.ready()
    loss = learner.update()[learner.loss_key]
    assert loss.shape == (learner.n_nets,) and torch.isfinite(loss).all()
    assert learner.replay_slots() >= 0 and isinstance(learner.state_dict(), dict)
