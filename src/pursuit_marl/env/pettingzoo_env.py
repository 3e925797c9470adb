"""The pursuit world behind PettingZoo's Parallel API.

One world (the batched core with E = 1) seen as a dict of agents. Predators are
always agents; prey are agents only with ``learning_prey=True`` and otherwise
follow a scripted policy drawn from the world's own generator, so the whole game
is reproducible from ``reset(seed=...)``.

Observations are ``Dict(view=Box(0, 1, (4, h, w), uint8), features=Box(F,))``:
the view's channels are obstacle/outside, other predators (prey: predators),
prey (prey: other prey), visibility mask. See docs/environment.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ..errors import ConfigError
from .config import NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PursuitConfig
from .core import PursuitEnv
from .policies import PREY_POLICIES, scripted_actions
from .render import render_frame


def resolve_config(preset_or_config: str | PursuitConfig | dict, **overrides: Any) -> PursuitConfig:
    """A PursuitConfig from a preset name, a config, or a dict of fields, with overrides."""
    if isinstance(preset_or_config, PursuitConfig):
        return PursuitConfig.from_dict({**preset_or_config.to_dict(), **overrides})
    if isinstance(preset_or_config, str):
        return PursuitConfig.preset(preset_or_config, **overrides)
    if isinstance(preset_or_config, dict):
        return PursuitConfig.from_dict({**preset_or_config, **overrides})
    raise ConfigError(f"expected a preset name, a PursuitConfig or a dict, got {type(preset_or_config).__name__}")


class PursuitParallelEnv(ParallelEnv):
    """PettingZoo ParallelEnv of one pursuit world (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "name": "pursuit_marl_v0", "is_parallelizable": True, "render_fps": 8}

    def __init__(
        self,
        config: PursuitConfig,
        prey_policy: str = "flee",
        learning_prey: bool = False,
        render_mode: str | None = None,
        device: str = "cpu",
    ):
        if not learning_prey and prey_policy not in PREY_POLICIES:
            raise ConfigError(f"prey_policy={prey_policy!r} is invalid: choose one of {', '.join(PREY_POLICIES)}")
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode={render_mode!r} is invalid: use None or 'rgb_array'")
        self.config = config
        self.prey_policy = prey_policy
        self.learning_prey = learning_prey
        self.render_mode = render_mode
        self.world = PursuitEnv(config, num_envs=1, device=device, seed=0)
        N, M = config.num_predators, config.num_prey
        self._predators = [f"predator_{i}" for i in range(N)]
        self._prey = [f"prey_{j}" for j in range(M)]
        self.possible_agents = self._predators + (self._prey if learning_prey else [])
        self.agents: list[str] = []
        pred_space = spaces.Dict(
            view=spaces.Box(0, 1, (4, config.predator_window, config.predator_window), np.uint8),
            features=spaces.Box(-np.inf, np.inf, (config.feature_size("predator"),), np.float32),
        )
        prey_space = spaces.Dict(
            view=spaces.Box(0, 1, (4, config.prey_window, config.prey_window), np.uint8),
            features=spaces.Box(-np.inf, np.inf, (config.feature_size("prey"),), np.float32),
        )
        self.observation_spaces = {a: pred_space for a in self._predators}
        self.observation_spaces.update({a: prey_space for a in self._prey})
        self.action_spaces = {a: spaces.Discrete(NUM_PREDATOR_ACTIONS) for a in self._predators}
        self.action_spaces.update({a: spaces.Discrete(NUM_PREY_ACTIONS) for a in self._prey})
        self.state_space = spaces.Box(0, 1, (3, config.height, config.width), np.uint8)
        self._seed_rng = np.random.default_rng()
        self._obs = None
        self._last_predator_actions = None

    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._seed_rng = np.random.default_rng(seed)
            world_seed = int(seed)
        else:
            world_seed = int(self._seed_rng.integers(0, 2**31 - 1))
        self._obs = self.world.reset(seed=world_seed)
        self.agents = list(self.possible_agents)
        self._last_predator_actions = None
        return self._agent_obs(self._obs), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first.")
        unknown = set(actions) - set(self.possible_agents)
        if unknown:
            raise ValueError(f"unknown agent(s) {sorted(unknown)}; agents are {self.possible_agents}")
        pa = torch.tensor([[int(actions.get(a, 0)) for a in self._predators]])
        if self.learning_prey:
            qa = torch.tensor([[int(actions.get(a, 0)) for a in self._prey]])
        else:
            qa = scripted_actions(self.prey_policy, "prey", self.world, self._obs)
        res = self.world.step(pa, qa)
        self._last_predator_actions = pa
        self._obs = res.obs
        obs = self._agent_obs(res.info.final_obs)
        term, trunc = bool(res.terminated[0]), bool(res.truncated[0])
        pred_r = res.predator_rewards[0].tolist()
        prey_r = res.prey_rewards[0].tolist()
        left = (res.info.captured[0] & (not self.config.respawn_prey)).tolist()  # prey that left the game
        rewards, terms, truncs, infos = {}, {}, {}, {}
        team = {"captures": int(res.info.captures[0]), "hits_by_k": res.info.hits_by_k[0].tolist()}
        for a in self.agents:
            if a.startswith("predator"):
                rewards[a] = pred_r[int(a.split("_")[1])]
                terms[a] = term
            else:
                j = int(a.split("_")[1])
                rewards[a] = prey_r[j]
                terms[a] = term or left[j]
            truncs[a] = trunc
            infos[a] = dict(team)
        obs = {a: obs[a] for a in self.agents}
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        return obs, rewards, terms, truncs, infos

    def render(self):
        if self.render_mode is None:
            return None
        return render_frame(self.world, 0, predator_actions=self._last_predator_actions)

    def state(self) -> np.ndarray:
        return self.world.state()[0].cpu().numpy()

    def close(self):
        pass

    # ------------------------------------------------------------------ helpers
    def _agent_obs(self, obs) -> dict[str, dict[str, np.ndarray]]:
        pv, pf = obs.predator_view[0].cpu().numpy(), obs.predator_features[0].cpu().numpy()
        out = {a: {"view": pv[i], "features": pf[i]} for i, a in enumerate(self._predators)}
        if self.learning_prey:
            qv, qf = obs.prey_view[0].cpu().numpy(), obs.prey_features[0].cpu().numpy()
            out.update({a: {"view": qv[j], "features": qf[j]} for j, a in enumerate(self._prey)})
        return out


def parallel_env(
    preset_or_config: str | PursuitConfig | dict = "paper-20x20-8v2",
    prey_policy: str = "flee",
    learning_prey: bool = False,
    render_mode: str | None = None,
    device: str = "cpu",
    **overrides: Any,
) -> PursuitParallelEnv:
    """A PettingZoo ParallelEnv of the pursuit world.

    Args:
        preset_or_config: a preset name (``pursuit_marl.env.PRESETS``), a PursuitConfig or a dict of fields.
        prey_policy: scripted prey when prey do not learn: 'flee' (default) or 'random'.
        learning_prey: if True, prey are agents too (``prey_0`` ...).
        render_mode: None or 'rgb_array'.
        device: torch device of the underlying world.
        **overrides: PursuitConfig fields to change, e.g. ``num_obstacles=40``.
    """
    return PursuitParallelEnv(resolve_config(preset_or_config, **overrides), prey_policy, learning_prey, render_mode, device)
