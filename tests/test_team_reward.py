"""The reward choice every learner has: each agent's own, or its team's sum (``team_reward``), applied in one
place (``EnsembleLearner.learned_rewards``) and seen in what each learner keeps to learn from."""

from __future__ import annotations

import pytest
import torch

from pursuit_marl.errors import ConfigError
from pursuit_marl.learners.registry import ALGORITHMS, learner_config

from helpers import A, E, FEAT, N, VIEW, feed, make_rollout

SMALL = dict(hidden=(8,))
# the learners that keep per-agent rewards to learn from (VDN and QMIX keep each agent's and sum them in the
# team's target: always the team's reward)
OWN_OR_TEAM = [a for a in ALGORITHMS if a not in ("vdn", "qmix", "mappo")]


def kept(algo: str, team_reward: bool, split: int) -> dict[str, torch.Tensor]:
    """What a learner of ``algo`` keeps after three steps whose rewards are split among the agents by
    ``split`` (a roll of the agent axis: the team's sums are the same for every split)."""
    cfg = learner_config(algo, team_reward=team_reward, **SMALL)
    learner = ALGORITHMS[algo].learner_cls(cfg, num_agents=N, num_envs=E, view_shape=VIEW, feature_size=FEAT,
                                           num_actions=A, seed=3)
    steps = make_rollout(torch.Generator().manual_seed(0), 3)
    for s in steps:  # whole numbers, so that every order of summing gives the same float
        s["reward"] = (s["reward"] * 4).round().roll(split, dims=1)
    start = learner.replay_positions()
    feed(learner, steps)
    if start is None:  # on-policy: the rollout is in the state
        return {k: v for k, v in learner.state_dict().items() if k.startswith("rollout.")}
    return learner.replay_changes(0, since=start)  # the replay slots these steps wrote


@pytest.mark.parametrize("algo", OWN_OR_TEAM)
def test_team_reward_makes_every_agent_learn_from_the_team_sum(algo):
    a, b = kept(algo, True, 0), kept(algo, True, 1)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), "the team's sum is all that counts"
    own_a, own_b = kept(algo, False, 0), kept(algo, False, 1)
    assert any(not torch.equal(own_a[k], own_b[k]) for k in own_a), "each agent's own reward must be kept"
    assert any(not torch.equal(a[k], own_a[k]) for k in a), "the team's reward must differ from the agents' own"


def test_value_decomposition_always_learns_from_the_team_reward():
    for algo in ("vdn", "qmix"):
        assert learner_config(algo).team_reward is True
        with pytest.raises(ConfigError, match="team_reward=False is invalid: VDN and QMIX learn one team value"):
            learner_config(algo, team_reward=False)
