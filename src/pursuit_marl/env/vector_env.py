"""E batched worlds as one Stable-Baselines3 ``VecEnv`` of E x N single-predator environments.

For libraries that train one policy shared by every predator (SB3's PPO, A2C,
DQN): sub-environment ``e * N + i`` is predator i of world e. Its observation is
the flat float32 vector of the PettingZoo face's ``flat_obs`` (view flattened,
channels first, then the features); its action is one of the 17 predator
actions; its reward is that predator's reward.

Why SB3's ``VecEnv`` and not Gymnasium's vector API: SB3's algorithms take a
``VecEnv`` as it is (a Gymnasium ``VectorEnv`` has to be adapted first), and
the world already resets the way a ``VecEnv`` does (below), so nothing sits
between the batched world and the learner.

**Auto-reset** (SB3's convention, stated once): when a world's episode ends, all
its N sub-environments report ``done``; the observation returned for them is
the first one of the world's next episode, and ``infos[k]["terminal_observation"]``
holds the last one of the finished episode. ``infos[k]["TimeLimit.truncated"]``
is True where the episode was cut off at ``max_steps`` (truncated, so SB3
bootstraps from the terminal observation) and False where the prey were all
caught (terminated, ``respawn_prey=False``).

Prey follow a scripted policy ("flee" or "random"), or any callable
``prey_policy(world, obs) -> (E, M) int tensor`` of the world and its
:class:`Observations` (for example a trained prey team).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np
import torch
from gymnasium import spaces

from ..checks import is_int
from ..errors import ConfigError
from .config import NUM_PREDATOR_ACTIONS, PursuitConfig
from .core import Observations, PursuitEnv
from .pettingzoo_env import resolve_config
from .policies import PREY_POLICIES, random_team_actions, scripted_actions

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as exc:  # pragma: no cover - only without the dev extra
    raise ImportError("pursuit_marl.env.vector_env needs stable-baselines3: pip install stable-baselines3") from exc


class PursuitVecEnv(VecEnv):
    """E pursuit worlds as an SB3 ``VecEnv`` of E x N predators (see the module docstring).

    Args:
        preset_or_config: a preset name, a PursuitConfig or a dict of fields.
        num_worlds: E, the worlds stepped together (num_envs = E x N).
        prey_policy: 'flee', 'random' or a callable ``(world, obs) -> (E, M)`` prey actions.
        device: torch device of the world.
        seed: world e is seeded seed + e; ``seed(s)`` re-seeds at the next ``reset()``.
        **overrides: PursuitConfig fields to change.
    """

    def __init__(self, preset_or_config: str | PursuitConfig | dict = "paper-20x20-8v2", num_worlds: int = 16,
                 prey_policy: str | Callable = "flee", device: str = "cpu", seed: int = 0, **overrides: Any):
        if not callable(prey_policy) and prey_policy not in PREY_POLICIES:
            raise ConfigError(f"prey_policy={prey_policy!r} is invalid: choose one of {', '.join(PREY_POLICIES)} "
                              "or give a callable (world, obs) -> (E, M) prey actions")
        if not is_int(num_worlds) or num_worlds < 1:
            raise ConfigError(f"PursuitVecEnv num_worlds={num_worlds!r} is invalid: it must be an integer >= 1 "
                              "(the worlds stepped together; each gives num_predators sub-environments)")
        cfg = resolve_config(preset_or_config, **overrides)
        self.config, self.prey_policy, self.render_mode = cfg, prey_policy, None
        self.world = PursuitEnv(cfg, num_envs=num_worlds, device=device, seed=seed)
        self.num_worlds, self.N = num_worlds, cfg.num_predators
        size = 4 * cfg.predator_window ** 2 + cfg.feature_size("predator")
        super().__init__(num_worlds * self.N, spaces.Box(-np.inf, np.inf, (size,), np.float32),
                         spaces.Discrete(NUM_PREDATOR_ACTIONS))
        self._obs: Observations | None = None
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------------ VecEnv
    def reset(self) -> np.ndarray:
        seed = self._seeds[0]  # set by seed(); None: the worlds' seeds of the last reset
        self._obs = self.world.reset(seed=seed)
        self._reset_seeds()
        return self._flat(self._obs)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.shape not in ((self.num_envs,), (self.num_envs, 1)) or actions.dtype.kind not in "iu":
            raise ValueError(f"PursuitVecEnv.step takes {self.num_envs} integer actions (one per predator of each "
                             f"world), got an array of shape {actions.shape} and dtype {actions.dtype}")
        self._actions = actions.reshape(self.num_worlds, self.N).astype(np.int64)

    def step_wait(self):
        if self._obs is None:
            raise RuntimeError("PursuitVecEnv.step was called before reset(); call reset() first.")
        world = self.world
        res = world.step(torch.from_numpy(self._actions), self._prey_actions())
        self._obs = res.obs
        obs = self._flat(res.obs)
        rewards = res.predator_rewards.reshape(-1).cpu().numpy()
        terminated, truncated = res.terminated.cpu().numpy(), res.truncated.cpu().numpy()
        dones = np.repeat(terminated | truncated, self.N)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final = self._flat(res.info.final_obs)
            for k in np.nonzero(dones)[0]:
                infos[k] = {"terminal_observation": final[k], "TimeLimit.truncated": bool(truncated[k // self.N])}
        return obs, rewards, dones, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        result = getattr(self, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Worlds seeded seed + e at the next reset() (SB3 passes its ``seed`` here)."""
        if seed is None:  # a fresh seed from the OS's entropy: NumPy's global generator is the user's, not ours
            seed = int(np.random.SeedSequence().entropy % (2**31 - 1))
        self._seeds = [seed] * self.num_envs
        return [seed + k // self.N for k in range(self.num_envs)]

    # ------------------------------------------------------------------ helpers
    def _prey_actions(self) -> torch.Tensor:
        if callable(self.prey_policy):
            return self.prey_policy(self.world, self._obs)
        if self.prey_policy == "random":
            return torch.as_tensor(random_team_actions("prey", self.world, self.config.num_prey))
        return scripted_actions(self.prey_policy, "prey", self.world, self._obs)

    def _flat(self, obs: Observations) -> np.ndarray:
        """(E x N, 4 h w + F) float32: each predator's view flattened, then its features."""
        n = self.num_envs
        return torch.cat([obs.predator_view.reshape(n, -1).to(torch.float32),
                          obs.predator_features.reshape(n, -1)], 1).cpu().numpy()
