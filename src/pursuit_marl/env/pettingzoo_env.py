"""The pursuit world behind PettingZoo's Parallel API.

One world (the batched core with E = 1) seen as a dict of agents. Predators are
always agents; prey are agents only with ``learning_prey=True`` and otherwise
follow a scripted policy drawn from the world's own generator, so the whole game
is reproducible from ``reset(seed=...)``.

Observations are ``Dict(view=Box(0, 1, (4, h, w), uint8), features=Box(F,))``:
the view's channels are obstacle/outside, other predators (prey: predators),
prey (prey: other prey), visibility mask. With ``flat_obs=True`` they are one
float32 ``Box((4*h*w + F,))`` instead: the view flattened (channels first) and
then the features, which is what single-policy libraries (Stable-Baselines3's
``MlpPolicy``, SuperSuit's wrappers) take as they are. See docs/environment.md.

Actions follow PettingZoo's conventions: ``step`` takes a dict with an action
for every agent in ``env.agents``, each a member of ``action_space(agent)``
(``Discrete.contains``: a Python or NumPy integer, or a 0-d integer array);
anything else is a ``ValueError`` naming the agent and the value. Actions for
agents that have left (in ``possible_agents`` but not in ``agents``) are ignored,
as PettingZoo's own AEC-to-parallel conversion does.

Rendering follows PettingZoo's (and Gymnasium's) modes: ``render_mode="rgb_array"``
makes ``render()`` return the frame; ``"human"`` draws every frame (at ``reset``,
each ``step`` and ``render()``, which returns None) in a matplotlib window at
``metadata["render_fps"]``. Where no window can open (no display, or a backend
such as Agg), it warns once and the game goes on unshown.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ..errors import ConfigError
from ..rng import check_seed
from .arrays import host_array
from .config import NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PursuitConfig
from .core import Observations, PursuitEnv
from .policies import PREY_POLICIES, make_policy, random_team_actions
from .render import FrameWindow, render_frame

_PREY_STREAM = 2  # the scripted prey's noise stream (policies.scripted_actions uses the same)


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

    metadata = {"render_modes": ["human", "rgb_array"], "name": "pursuit_marl_v0", "is_parallelizable": True,
                "render_fps": 8}

    def __init__(
        self,
        config: PursuitConfig,
        prey_policy: str = "flee",
        learning_prey: bool = False,
        render_mode: str | None = None,
        device: str = "cpu",
        flat_obs: bool = False,
    ):
        if not learning_prey and prey_policy not in PREY_POLICIES:
            raise ConfigError(f"prey_policy={prey_policy!r} is invalid: choose one of {', '.join(PREY_POLICIES)}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError(f"render_mode={render_mode!r} is invalid: use None, 'human' (a window) or "
                              "'rgb_array' (render() returns the frame)")
        if not isinstance(flat_obs, bool):
            raise ConfigError(f"flat_obs={flat_obs!r} is invalid: use True (one float32 Box) or False (a Dict)")
        self.config = config
        self.prey_policy = prey_policy
        self.learning_prey = learning_prey
        self.render_mode = render_mode
        self.flat_obs = flat_obs
        self.world = PursuitEnv(config, num_envs=1, device=device, seed=0)
        N, M = config.num_predators, config.num_prey
        self._predators = [f"predator_{i}" for i in range(N)]
        self._prey = [f"prey_{j}" for j in range(M)]
        self._index = {a: i for i, a in enumerate(self._predators + self._prey)}  # predators 0..N-1, prey N..
        self.possible_agents = self._predators + (self._prey if learning_prey else [])
        self.agents: list[str] = []
        pred_space = self._space(config.predator_window, config.feature_size("predator"))
        prey_space = self._space(config.prey_window, config.feature_size("prey"))
        self.observation_spaces = {a: pred_space for a in self._predators}
        self.observation_spaces.update({a: prey_space for a in self._prey})
        self.action_spaces = {a: spaces.Discrete(NUM_PREDATOR_ACTIONS) for a in self._predators}
        self.action_spaces.update({a: spaces.Discrete(NUM_PREY_ACTIONS) for a in self._prey})
        self.state_space = spaces.Box(0, 1, (3, config.height, config.width), np.uint8)
        self._scripted_prey = None if learning_prey else make_policy(prey_policy, "prey", config)
        self._seed_rng = np.random.default_rng()
        self._obs = None
        self._last_predator_actions = None
        self._window = (FrameWindow(f"{self.metadata['name']}: {config.height}x{config.width}",
                                    self.metadata["render_fps"]) if render_mode == "human" else None)

    def _space(self, window: int, features: int) -> spaces.Space:
        if self.flat_obs:
            return spaces.Box(-np.inf, np.inf, (4 * window * window + features,), np.float32)
        return spaces.Dict(view=spaces.Box(0, 1, (4, window, window), np.uint8),
                           features=spaces.Box(-np.inf, np.inf, (features,), np.float32))

    def observation_space(self, agent: str) -> spaces.Space:
        return self._space_of(self.observation_spaces, agent, "observation_space")

    def action_space(self, agent: str) -> spaces.Space:
        return self._space_of(self.action_spaces, agent, "action_space")

    def _space_of(self, spaces_by_agent: dict, agent: str, method: str) -> spaces.Space:
        try:
            return spaces_by_agent[agent]
        except (KeyError, TypeError):  # TypeError: an unhashable name
            teams = [f"{names[0]} .. {names[-1]}" if len(names) > 1 else names[0]
                     for names in (self._predators, self._prey) if names]
            raise ValueError(f"{method}(agent={agent!r}): no such agent; valid names are "
                             f"{' and '.join(teams)}") from None

    # ------------------------------------------------------------------ API
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            world_seed = check_seed(seed, "reset seed", none=True)
            self._seed_rng = np.random.default_rng(world_seed)
        else:
            world_seed = int(self._seed_rng.integers(0, 2**31 - 1))
        self.world.reset(seed=world_seed)
        self._obs = self.world.observe_arrays()
        self.agents = list(self.possible_agents)
        self._last_predator_actions = None
        self._show()
        return self._agent_obs(self._obs), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]):
        if self._obs is None:
            raise RuntimeError("step() was called before reset(); call reset() first.")
        if not self.agents:
            raise RuntimeError("step() was called on a finished episode (every agent is done); call reset() "
                               "to start a new one.")
        world, N = self.world, self.config.num_predators
        act = np.zeros((1, N + self.config.num_prey), dtype=np.int64)
        self._read_actions(actions, act[0])
        if not self.learning_prey:
            act[:, N:] = self._prey_actions()
        res = world.step_arrays(act[:, :N], act[:, N:])
        self._last_predator_actions = torch.from_numpy(act[:, :N])
        self._obs = res.obs
        obs = self._agent_obs(res.info.final_obs)
        term, trunc = bool(res.terminated[0]), bool(res.truncated[0])
        rewards_all = np.concatenate([host_array(res.predator_rewards)[0], host_array(res.prey_rewards)[0]]).tolist()
        left = host_array(res.info.captured)[0].tolist() if not self.config.respawn_prey else None  # prey that left
        team = {"captures": int(res.info.captures[0]), "hits_by_k": host_array(res.info.hits_by_k)[0].tolist()}
        rewards, terms, truncs, infos = {}, {}, {}, {}
        for a in self.agents:
            i = self._index[a]
            rewards[a] = rewards_all[i]
            terms[a] = term or (i >= N and left is not None and left[i - N])
            truncs[a] = trunc
            infos[a] = dict(team)
        obs = {a: obs[a] for a in self.agents}
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        self._show()  # "human": every step is drawn, as Gymnasium's convention has it
        return obs, rewards, terms, truncs, infos

    def render(self):
        if self.render_mode is None:  # PettingZoo's (and Gymnasium's) convention: warn, draw nothing
            gymnasium.logger.warn("render() was called, but this env was made with render_mode=None, so it draws "
                                  "nothing; make it with render_mode='rgb_array' to get frames, or 'human' for "
                                  "a window", stacklevel=2)
            return None
        if self._window is None:
            return self._frame()
        self._show()
        return None

    def state(self) -> np.ndarray:
        return self.world.global_map()[0].cpu().numpy()  # PettingZoo's name for the global-state observation

    def close(self):
        if self._window is not None:
            self._window.close()

    # ------------------------------------------------------------------ helpers
    def _frame(self) -> np.ndarray:
        return render_frame(self.world, 0, predator_actions=self._last_predator_actions)

    def _show(self) -> None:
        """render_mode="human": the frame drawn in the window (not even drawn once no window can open)."""
        if self._window is not None and not self._window.unavailable:
            self._window.show(self._frame())

    def _read_actions(self, actions: dict[str, Any], out: np.ndarray) -> None:
        """Write each live agent's action into out (by agent index), checked as PettingZoo envs do."""
        if not isinstance(actions, dict):
            raise ValueError(f"step() takes a dict of actions {{agent: action}}, got {type(actions).__name__}")
        unknown = [a for a in actions if a not in self._index or a not in self.possible_agents]
        if unknown:
            raise ValueError(f"step() got actions for unknown agent(s) {unknown}; agents are {self.possible_agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"step() got no action for agent(s) {missing}: every agent in env.agents must act "
                             f"(live agents: {self.agents})")
        for a in self.agents:
            value = actions[a]
            if type(value) is not int or not 0 <= value < self.action_spaces[a].n:  # quick path for plain ints
                if not self.action_spaces[a].contains(value):
                    raise ValueError(f"action for agent {a!r} is {value!r} ({type(value).__name__}); it must be an "
                                     f"integer in 0..{self.action_spaces[a].n - 1}, a member of "
                                     f"action_space({a!r}) = {self.action_spaces[a]}")
            out[self._index[a]] = value

    def _prey_actions(self):
        world, M = self.world, self.config.num_prey
        if self.prey_policy == "random":
            return host_array(random_team_actions("prey", world, M))
        view = torch.as_tensor(self._obs.prey_view)
        return self._scripted_prey(view, world.uniform(_PREY_STREAM, (M, NUM_PREY_ACTIONS))).cpu().numpy()

    def _agent_obs(self, obs: Observations) -> dict[str, Any]:
        teams = [(self._predators, host_array(obs.predator_view)[0], host_array(obs.predator_features)[0])]
        if self.learning_prey:
            teams.append((self._prey, host_array(obs.prey_view)[0], host_array(obs.prey_features)[0]))
        out = {}
        for agents, view, features in teams:
            if self.flat_obs:
                flat = np.concatenate([view.reshape(len(agents), -1).astype(np.float32), features], 1)
                out.update(zip(agents, flat))
            else:
                out.update({a: {"view": view[i], "features": features[i]} for i, a in enumerate(agents)})
        return out


def parallel_env(
    preset_or_config: str | PursuitConfig | dict = "paper-20x20-8v2",
    prey_policy: str = "flee",
    learning_prey: bool = False,
    render_mode: str | None = None,
    device: str = "cpu",
    flat_obs: bool = False,
    **overrides: Any,
) -> PursuitParallelEnv:
    """A PettingZoo ParallelEnv of the pursuit world.

    Args:
        preset_or_config: a preset name (``pursuit_marl.env.PRESETS``), a PursuitConfig or a dict of fields.
        prey_policy: scripted prey when prey do not learn: 'flee' (default) or 'random'.
        learning_prey: if True, prey are agents too (``prey_0`` ...).
        render_mode: None, 'rgb_array' (``render()`` returns the frame) or 'human' (each frame drawn in a
            matplotlib window; where none can open, one warning and no window).
        device: torch device of the underlying world.
        flat_obs: if True, each observation is one float32 vector (view flattened, then features)
            in a ``Box``, for libraries whose policies take flat vectors; otherwise a ``Dict``.
        **overrides: PursuitConfig fields to change, e.g. ``num_obstacles=40``.
    """
    return PursuitParallelEnv(resolve_config(preset_or_config, **overrides), prey_policy, learning_prey, render_mode,
                              device, flat_obs)
