"""The batched pursuit world: E copies of the rule book stepped together on tensors.

The state is a handful of tensors with a leading world axis E (obstacle grids,
body positions, alive flags, counters). ``reset`` and ``step`` are written as
whole-batch tensor operations: there is no Python loop over worlds or agents in
``step``; the only loops are over movement sub-steps (at most ceil(prey_speed))
and, at reset with 2x2 predators, over the predators placed one after another.

The contract (shapes, dtypes, auto-reset, random draws) is docs/env-api.md; the
rules are docs/environment.md.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch

from ..errors import ConfigError
from . import geometry
from .config import MAX_HITS_K, NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PursuitConfig
from .rng import hash_uniform, keys_from, slot_table, step_key, world_key

# Stream ids of the counter-based generator (see rng.py); user streams start at _USER.
_S_CELLS, _S_PRED2, _S_PRIORITY, _S_RESPAWN, _USER = 1, 2, 3, 4, 1000

_PAD = 2  # border of the movement grid: enough for any claim or attack cell of a 2x2 body
_WALL = -1  # movement-grid value of obstacles and outside cells (bodies are agent id + 1)


class Observations(NamedTuple):
    """Each team's views (uint8 0/1, channels first) and feature vectors (float32)."""

    predator_view: torch.Tensor  # (E, N, C, h, w)
    predator_features: torch.Tensor  # (E, N, F)
    prey_view: torch.Tensor  # (E, M, C, hp, wp)
    prey_features: torch.Tensor  # (E, M, Fp)


class Draws(NamedTuple):
    """The random draws of one step, exposed so the reference world can replay them."""

    priority: torch.Tensor  # (E, N+M) int64 permutation, larger = higher priority
    respawn_pos: torch.Tensor  # (E, M, 2) int64, -1 where the prey was not respawned


class StepInfo(NamedTuple):
    hits_by_k: torch.Tensor  # (E, 8) int64: prey hit by exactly k predators, k = 1..8
    captures: torch.Tensor  # (E,) int64
    final_obs: Observations  # observation at the end of the step, before any auto-reset
    draws: Draws
    captured: torch.Tensor  # (E, M) bool: prey captured this step


class StepResult(NamedTuple):
    obs: Observations  # after auto-reset
    predator_rewards: torch.Tensor  # (E, N) float32
    prey_rewards: torch.Tensor  # (E, M) float32
    terminated: torch.Tensor  # (E,) bool
    truncated: torch.Tensor  # (E,) bool
    info: StepInfo


class PursuitEnv:
    """E pursuit worlds stepped together.

    Args:
        config: the rule book's settings (a validated :class:`PursuitConfig`).
        num_envs: E, the number of worlds, >= 1.
        device: torch device for all state and outputs ("cpu", "cuda", ...).
        seed: world e uses seed ``seed + e``; ``reset(seed=s)`` re-seeds.

    ``step(predator_actions_EN, prey_actions_EM)`` takes int tensors (predators
    0..16, prey 0..8) and returns a :class:`StepResult`. A world whose step ends
    terminated or truncated is reset inside that same call: ``result.obs`` is the
    new episode's first observation and ``result.info.final_obs`` the finished
    episode's last one (identical to ``obs`` for worlds that did not finish).
    Rewards, flags and info always describe the step just played.
    """

    def __init__(self, config: PursuitConfig, num_envs: int = 1, device: str | torch.device = "cpu", seed: int = 0):
        if not isinstance(config, PursuitConfig):
            raise ConfigError(f"PursuitEnv needs a PursuitConfig, got {type(config).__name__}")
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"PursuitEnv num_envs={num_envs!r} is invalid: it must be an integer >= 1.")
        if not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"PursuitEnv seed={seed!r} is invalid: it must be an integer >= 0.")
        self.device = torch.device(device)
        if self.device.type == "cuda" and not torch.cuda.is_available():
            raise ConfigError("PursuitEnv device='cuda' was asked for, but torch finds no CUDA device; use device='cpu'.")
        self.config = cfg = config
        self.num_envs = E = num_envs
        self.seed = seed
        self.H, self.W = cfg.height, cfg.width
        self.N, self.M = cfg.num_predators, cfg.num_prey
        self.A = self.N + self.M
        dev = self.device
        self._max_substeps = max(1, math.ceil(cfg.prey_speed))

        # ---- constant tables
        s = cfg.predator_size
        self._pred_body = geometry.body_offsets(s).to(dev)  # (K, 2)
        self._K = self._pred_body.shape[0]
        # every agent's body as K offsets (prey repeat their single cell), so moves treat all agents alike
        self._body_AK2 = torch.cat(
            [self._pred_body.expand(self.N, -1, -1), torch.zeros(self.M, self._K, 2, dtype=torch.int64, device=dev)]
        )
        self._size_A = torch.tensor([s] * self.N + [1] * self.M, device=dev)
        self._attack_off = geometry.attack_offsets(s).to(dev)  # (8, 2, 2)
        self._dirs = geometry.DIRECTIONS_T.to(dev)  # (9, 2)
        self._Wm = self.W + 2 * _PAD  # movement-grid width
        self._Lm = (self.H + 2 * _PAD) * self._Wm
        rows = torch.arange(self.H + 2 * _PAD, device=dev)[:, None]
        cols = torch.arange(self._Wm, device=dev)[None, :]
        inside = (rows >= _PAD) & (rows < self.H + _PAD) & (cols >= _PAD) & (cols < self.W + _PAD)
        self._outside_m = (~inside).reshape(-1)  # (Lm,)
        # observation grid: padded so that every window lies inside it
        R = max(cfg.predator_view_radius, cfg.prey_view_radius)
        self._Po = R + 1
        self._Wo = self.W + 2 * self._Po
        self._Lo = (self.H + 2 * self._Po) * self._Wo
        orow = torch.arange(self.H + 2 * self._Po, device=dev)[:, None]
        ocol = torch.arange(self._Wo, device=dev)[None, :]
        oin = (orow >= self._Po) & (orow < self.H + self._Po) & (ocol >= self._Po) & (ocol < self.W + self._Po)
        self._outside_o = (~oin).to(torch.uint8)  # (Ho, Wo)
        self._pred_win = self._window_index(cfg.predator_window)
        self._prey_win = self._window_index(cfg.prey_window)
        self._pred_mask = geometry.view_mask(cfg.predator_view_radius, s).to(dev)
        self._prey_mask = geometry.view_mask(cfg.prey_view_radius, 1).to(dev)
        self._pred_self = torch.zeros(cfg.predator_window, cfg.predator_window, dtype=torch.uint8, device=dev)
        self._pred_self[cfg.predator_view_radius : cfg.predator_view_radius + s, cfg.predator_view_radius : cfg.predator_view_radius + s] = 1
        self._prey_self = torch.zeros(cfg.prey_window, cfg.prey_window, dtype=torch.uint8, device=dev)
        self._prey_self[cfg.prey_view_radius, cfg.prey_view_radius] = 1
        self._eye_N = torch.eye(self.N, device=dev)
        self._eye_M = torch.eye(self.M, device=dev)
        self._pos_denom = torch.tensor([float(self.H - 1), float(self.W - 1)], device=dev)
        # per-action constants
        self._pred_is_move = torch.zeros(NUM_PREDATOR_ACTIONS, dtype=torch.bool, device=dev)
        self._pred_is_move[1:9] = True
        self._arange_E = torch.arange(E, device=dev)
        self._k_range = torch.arange(1, MAX_HITS_K + 1, device=dev)

        # ---- state (filled by reset)
        self.obstacles = torch.zeros(E, self.H, self.W, dtype=torch.bool, device=dev)
        self.predator_pos = torch.zeros(E, self.N, 2, dtype=torch.int64, device=dev)
        self.prey_pos = torch.zeros(E, self.M, 2, dtype=torch.int64, device=dev)
        self.prey_alive = torch.ones(E, self.M, dtype=torch.bool, device=dev)
        self.step_count = torch.zeros(E, dtype=torch.int64, device=dev)
        self.episode_index = torch.zeros(E, dtype=torch.int64, device=dev)
        self._seed_E = seed + self._arange_E
        self._world_key = world_key(self._seed_E, self.episode_index)
        self._tables: dict[tuple[int, int], torch.Tensor] = {}
        self._step_key_cache: torch.Tensor | None = None
        self._last_pred_action = torch.full((E, self.N), -1, dtype=torch.int64, device=dev)
        self._last_prey_action = torch.full((E, self.M), -1, dtype=torch.int64, device=dev)
        self._last_pred_reward = torch.zeros(E, self.N, device=dev)
        self._last_prey_reward = torch.zeros(E, self.M, device=dev)
        self._needs_reset = True

    # ------------------------------------------------------------------ public API
    def reset(self, seed: int | None = None) -> Observations:
        """Reset every world; world e is seeded ``seed + e`` (default: the constructor's seed)."""
        if seed is not None:
            if not isinstance(seed, int) or seed < 0:
                raise ConfigError(f"reset seed={seed!r} is invalid: it must be an integer >= 0.")
            self.seed = seed
        self._seed_E = self.seed + self._arange_E
        self.episode_index.zero_()
        self._world_key = world_key(self._seed_E, self.episode_index)
        self._step_key_cache = None
        self._reset_worlds(torch.ones(self.num_envs, dtype=torch.bool, device=self.device))
        self._needs_reset = False
        return self.observe()

    def step(self, predator_actions: torch.Tensor, prey_actions: torch.Tensor) -> StepResult:
        """Play one step in every world (see the class docstring for auto-reset)."""
        if self._needs_reset:
            raise RuntimeError("PursuitEnv.step was called before reset(); call env.reset() first.")
        pa = self._check_actions(predator_actions, (self.num_envs, self.N), NUM_PREDATOR_ACTIONS, "predator_actions")
        qa = self._check_actions(prey_actions, (self.num_envs, self.M), NUM_PREY_ACTIONS, "prey_actions")
        cfg = self.config

        # 1. attacks on positions at the start of the step
        hit_ENM = self._attack_hits(pa)
        k_EM = hit_ENM.sum(1)
        attacking = pa >= 9

        # 2. rewards
        captured = (k_EM >= cfg.capture_threshold) & self.prey_alive
        if cfg.reward_mode == "graded":
            pred_r = (hit_ENM * k_EM[:, None, :]).sum(-1).to(torch.float32)
        else:
            pred_r = (hit_ENM & captured[:, None, :]).sum(-1).to(torch.float32) * cfg.capture_reward
            pred_r = pred_r + self._pred_is_move[pa].to(torch.float32) * cfg.move_penalty
        if cfg.attack_miss_penalty != 0.0:
            pred_r = pred_r + (attacking & ~hit_ENM.any(-1)).to(torch.float32) * cfg.attack_miss_penalty
        prey_r = -k_EM.to(torch.float32) + captured.to(torch.float32) * cfg.prey_capture_penalty
        prey_r = prey_r * self.prey_alive
        hits_by_k = (k_EM[:, :, None] == self._k_range).sum(1)
        captures = captured.sum(1)

        # 3. capture: captured prey leave the board before anyone moves
        alive_before = self.prey_alive
        self.prey_alive = alive_before & ~captured

        # 4. moves
        priority = self._priorities()
        self._move(pa, qa, priority)
        respawn_pos = torch.full((self.num_envs, self.M, 2), -1, dtype=torch.int64, device=self.device)
        if cfg.respawn_prey and bool(captured.any()):
            respawn_pos = self._respawn(captured)

        # 5. counters, features' memory, observation, auto-reset
        self.step_count = self.step_count + 1
        self._step_key_cache = None
        self._last_pred_action = pa
        self._last_prey_action = torch.where(alive_before, qa, -1)
        self._last_pred_reward = pred_r
        self._last_prey_reward = prey_r
        terminated = ~self.prey_alive.any(1)
        truncated = (self.step_count >= cfg.max_steps) & ~terminated
        final_obs = self.observe()
        obs = final_obs
        done = terminated | truncated
        if bool(done.any()):
            self.episode_index += done.to(torch.int64)
            self._world_key = torch.where(done, world_key(self._seed_E, self.episode_index), self._world_key)
            self._step_key_cache = None
            self._reset_worlds(done)
            fresh = self.observe()
            d = done.view(-1, 1, 1, 1, 1)
            obs = Observations(
                torch.where(d, fresh.predator_view, final_obs.predator_view),
                torch.where(done.view(-1, 1, 1), fresh.predator_features, final_obs.predator_features),
                torch.where(d, fresh.prey_view, final_obs.prey_view),
                torch.where(done.view(-1, 1, 1), fresh.prey_features, final_obs.prey_features),
            )
        info = StepInfo(hits_by_k, captures, final_obs, Draws(priority, respawn_pos), captured)
        return StepResult(obs, pred_r, prey_r, terminated, truncated, info)

    def observe(self) -> Observations:
        """Both teams' observations of the current state."""
        cfg = self.config
        E, dev = self.num_envs, self.device
        Ho = self.H + 2 * self._Po
        grid = torch.zeros(E, 3, Ho, self._Wo, dtype=torch.uint8, device=dev)
        P = self._Po
        grid[:, 0] = self._outside_o
        grid[:, 0, P : P + self.H, P : P + self.W] = self.obstacles.to(torch.uint8)
        flat = grid.view(E, 3, -1)
        pcells = self._body_cells(self.predator_pos, self._pred_body)  # (E, N, K, 2)
        flat[:, 1].scatter_(1, ((pcells[..., 0] + P) * self._Wo + pcells[..., 1] + P).reshape(E, -1), 1)
        prey_idx = (self.prey_pos[..., 0] + P) * self._Wo + self.prey_pos[..., 1] + P
        flat[:, 2].scatter_add_(1, torch.where(self.prey_alive, prey_idx, 0), self.prey_alive.to(torch.uint8))
        flat[:, 2, 0] = 0  # the sink cell (index 0 lies in the padding) of prey not in the game

        pv = self._windows(flat, self.predator_pos, self._pred_win, cfg.predator_view_radius)
        pv[:, :, 1] -= self._pred_self  # a predator's own body is not "other predators"
        pv = self._masked(pv, self._pred_mask)
        qv = self._windows(flat, self.prey_pos, self._prey_win, cfg.prey_view_radius)
        qv[:, :, 2] -= self._prey_self * self.prey_alive.to(torch.uint8)[:, :, None, None]
        qv = self._masked(qv, self._prey_mask) * self.prey_alive.to(torch.uint8)[:, :, None, None, None]

        pf = self._features(self._eye_N, self._last_pred_action, NUM_PREDATOR_ACTIONS, self._last_pred_reward, self.predator_pos)
        qf = self._features(self._eye_M, self._last_prey_action, NUM_PREY_ACTIONS, self._last_prey_reward, self.prey_pos)
        qf = qf * self.prey_alive[:, :, None]
        return Observations(pv, pf, qv, qf)

    def state(self) -> torch.Tensor:
        """Global state (E, 3, H, W) uint8: channels obstacle, predator body cells, prey."""
        E = self.num_envs
        st = torch.zeros(E, 3, self.H, self.W, dtype=torch.uint8, device=self.device)
        st[:, 0] = self.obstacles
        flat = st.view(E, 3, -1)
        cells = self._body_cells(self.predator_pos, self._pred_body)
        flat[:, 1].scatter_(1, (cells[..., 0] * self.W + cells[..., 1]).reshape(E, -1), 1)
        idx = self.prey_pos[..., 0] * self.W + self.prey_pos[..., 1]
        flat[:, 2].scatter_add_(1, torch.where(self.prey_alive, idx, 0), self.prey_alive.to(torch.uint8))
        return st

    def uniform(self, stream: int, shape_tail: tuple[int, ...]) -> torch.Tensor:
        """Deterministic uniforms in [0, 1) of shape (E, *shape_tail) for this step and stream."""
        n = math.prod(shape_tail)
        return hash_uniform(self._keys(_USER + int(stream), n)).view(self.num_envs, *shape_tail)

    def _keys(self, stream: int, n: int) -> torch.Tensor:
        """(E, n) random keys of this step and stream (see rng.py)."""
        table = self._tables.get((stream, n))
        if table is None:
            table = self._tables[(stream, n)] = slot_table(stream, n, self.device)
        if self._step_key_cache is None:  # invalidated whenever the step counter or episode changes
            self._step_key_cache = step_key(self._world_key, self.step_count)
        return keys_from(self._step_key_cache, table)

    # ------------------------------------------------------------------ step parts
    def _check_actions(self, actions, shape, n_actions: int, name: str) -> torch.Tensor:
        if not isinstance(actions, torch.Tensor):
            actions = torch.as_tensor(actions)
        if tuple(actions.shape) != shape:
            raise ValueError(f"{name} must have shape {shape} (worlds, agents), got {tuple(actions.shape)}")
        if actions.dtype.is_floating_point or actions.dtype == torch.bool:
            raise ValueError(f"{name} must be an integer tensor, got {actions.dtype}")
        actions = actions.to(device=self.device, dtype=torch.int64)
        if bool(((actions < 0) | (actions >= n_actions)).any()):
            raise ValueError(f"{name} must lie in 0..{n_actions - 1}, got values {actions.min().item()}..{actions.max().item()}")
        return actions

    def _attack_hits(self, pa: torch.Tensor) -> torch.Tensor:
        """(E, N, M) bool: predator i's attack hits prey j this step."""
        E = self.num_envs
        attacking = pa >= 9
        d = (pa - 9).clamp(min=0)
        cells = self.predator_pos[:, :, None, :] + self._attack_off[d]  # (E, N, 2, 2)
        grid = torch.zeros(E, self._Lm, dtype=torch.int64, device=self.device)
        prey_idx = (self.prey_pos[..., 0] + _PAD) * self._Wm + self.prey_pos[..., 1] + _PAD
        ids = torch.arange(1, self.M + 1, device=self.device).expand(E, -1)
        grid.scatter_(1, torch.where(self.prey_alive, prey_idx, 0), torch.where(self.prey_alive, ids, 0))
        grid[:, 0] = 0
        flat = ((cells[..., 0] + _PAD) * self._Wm + cells[..., 1] + _PAD).view(E, -1)
        hit_id = grid.gather(1, flat).view(E, self.N, 2)  # 0 = nothing, j + 1 = prey j
        hit = (hit_id[..., None] == ids[:, None, None, :]).any(2)  # (E, N, M)
        return hit & attacking[..., None]

    def _priorities(self) -> torch.Tensor:
        keys = self._keys(_S_PRIORITY, self.A)
        # rank of each agent's key: a uniformly random permutation, larger = higher priority
        return keys.argsort(1).argsort(1)

    def _move(self, pa: torch.Tensor, qa: torch.Tensor, priority: torch.Tensor) -> None:
        """Resolve all moves in one-cell sub-steps (rule book, step order item 4)."""
        E, dev = self.num_envs, self.device
        v = self.config.prey_speed
        t = self.step_count.to(torch.float64)
        prey_cells = (torch.floor((t + 1) * v) - torch.floor(t * v)).to(torch.int64)  # (E,)
        pred_dir = torch.where(pa < 9, pa, 0)
        want = torch.cat([(pred_dir > 0).to(torch.int64), (qa > 0) * prey_cells[:, None]], 1)  # (E, A)
        want[:, self.N :] *= self.prey_alive
        delta = self._dirs[torch.cat([pred_dir, qa], 1)]  # (E, A, 2)
        pos = torch.cat([self.predator_pos, self.prey_pos], 1)  # (E, A, 2)
        present = torch.cat([torch.ones(E, self.N, dtype=torch.bool, device=dev), self.prey_alive], 1)
        ids = torch.arange(1, self.A + 1, device=dev).expand(E, -1)
        body = self._body_AK2
        walls = self._obstacle_flat_m() | self._outside_m
        for sub in range(self._max_substeps):
            moving = want > sub
            if not bool(moving.any()):
                break
            # who covers what at the start of the sub-step
            cells = pos[:, :, None, :] + body  # (E, A, K, 2)
            occ_idx = ((cells[..., 0] + _PAD) * self._Wm + cells[..., 1] + _PAD).view(E, -1)
            occ = torch.zeros(E, self._Lm, dtype=torch.int64, device=dev)
            occ.scatter_(1, torch.where(present[:, :, None], occ_idx.view(E, self.A, -1), 0).view(E, -1),
                         torch.where(present, ids, 0)[:, :, None].expand(-1, -1, self._K).reshape(E, -1))
            occ = occ.masked_fill(walls, _WALL)  # also covers the sink cell 0 of absent prey
            # claims
            target = cells + delta[:, :, None, :]
            tgt_idx = ((target[..., 0] + _PAD) * self._Wm + target[..., 1] + _PAD).clamp(0, self._Lm - 1)
            tgt_flat = tgt_idx.view(E, -1)
            owner = occ.gather(1, tgt_flat).view(E, self.A, self._K)
            free = ((owner == 0) | (owner == ids[:, :, None])).all(2)
            claim_pri = torch.where(moving, priority, -1)[:, :, None].expand(-1, -1, self._K).reshape(E, -1)
            best = torch.full((E, self._Lm), -1, dtype=torch.int64, device=dev)
            best.scatter_reduce_(1, tgt_flat, claim_pri, reduce="amax")
            top = (best.gather(1, tgt_flat).view(E, self.A, self._K) == priority[:, :, None]).all(2)
            ok = moving & free & top
            pos = pos + delta * ok[..., None]
            want = torch.where(moving & ~ok, 0, want)  # a failed claim stops the agent for the step
        self.predator_pos = pos[:, : self.N].contiguous()
        self.prey_pos = pos[:, self.N :].contiguous()

    def _obstacle_flat_m(self) -> torch.Tensor:
        padded = torch.zeros(self.num_envs, self.H + 2 * _PAD, self._Wm, dtype=torch.bool, device=self.device)
        padded[:, _PAD : _PAD + self.H, _PAD : _PAD + self.W] = self.obstacles
        return padded.view(self.num_envs, -1)

    def _occupied_cells(self) -> torch.Tensor:
        """(E, H*W) bool: obstacles and the bodies of predators and prey in the game."""
        E, HW = self.num_envs, self.H * self.W
        occ = torch.cat([self.obstacles.reshape(E, HW), torch.zeros(E, 1, dtype=torch.bool, device=self.device)], 1)
        cells = self._body_cells(self.predator_pos, self._pred_body)
        occ.scatter_(1, (cells[..., 0] * self.W + cells[..., 1]).reshape(E, -1), True)
        idx = self.prey_pos[..., 0] * self.W + self.prey_pos[..., 1]
        occ.scatter_(1, torch.where(self.prey_alive, idx, HW), True)  # prey out of the game go to the sink
        return occ[:, :HW]

    def _free_cell_keys(self, occupied: torch.Tensor, stream: int) -> torch.Tensor:
        keys = self._keys(stream, self.H * self.W)
        return torch.where(occupied, -1, keys)

    def _respawn(self, captured: torch.Tensor) -> torch.Tensor:
        """Place each captured prey on a distinct uniformly random free cell; return the cells."""
        occ = self._occupied_cells()
        keys = self._free_cell_keys(occ, _S_RESPAWN)
        best = keys.topk(self.M, dim=1).indices  # (E, M) distinct free cells, best first
        rank = (captured.cumsum(1) - 1).clamp(min=0)
        cell = best.gather(1, rank)
        new = torch.stack([cell // self.W, cell % self.W], -1)
        self.prey_pos = torch.where(captured[..., None], new, self.prey_pos)
        self.prey_alive = self.prey_alive | captured
        return torch.where(captured[..., None], new, -1)

    # ------------------------------------------------------------------ reset
    def _reset_worlds(self, mask: torch.Tensor) -> None:
        """Re-draw obstacles and placements of the worlds in mask (E,) bool."""
        cfg = self.config
        E, dev, HW = self.num_envs, self.device, self.H * self.W
        self.step_count = torch.where(mask, 0, self.step_count)
        self._step_key_cache = None
        occupied = torch.zeros(E, HW, dtype=torch.bool, device=dev)
        pred_pos = torch.zeros(E, self.N, 2, dtype=torch.int64, device=dev)
        if cfg.predator_size == 2:
            # one after another, each uniform over the anchors whose 2x2 cells are all free
            keys = self._keys(_S_PRED2, self.N * HW).view(E, self.N, HW)
            r = torch.arange(HW, device=dev) // self.W
            c = torch.arange(HW, device=dev) % self.W
            in_grid = (r <= self.H - 2) & (c <= self.W - 2)
            shifts = (0, 1, self.W, self.W + 1)
            for i in range(self.N):
                free = ~occupied
                ok = in_grid.clone().expand(E, -1).clone()
                for sft in shifts:
                    ok[:, : HW - sft] &= free[:, sft:]
                anchor = torch.where(ok, keys[:, i], -1).argmax(1)
                pred_pos[:, i, 0], pred_pos[:, i, 1] = anchor // self.W, anchor % self.W
                for sft in shifts:
                    occupied.scatter_(1, (anchor + sft)[:, None], True)
            n_pred_cells = 0
        else:
            n_pred_cells = self.N
        keys = self._free_cell_keys(occupied, _S_CELLS)
        order = keys.argsort(1, descending=True)  # a uniformly random order of the free cells
        n_obs = cfg.num_obstacles
        obst_cells = order[:, :n_obs]
        obstacles = torch.zeros(E, HW, dtype=torch.bool, device=dev)
        obstacles.scatter_(1, obst_cells, True)
        if n_pred_cells:
            pc = order[:, n_obs : n_obs + self.N]
            pred_pos = torch.stack([pc // self.W, pc % self.W], -1)
        qc = order[:, n_obs + n_pred_cells : n_obs + n_pred_cells + self.M]
        prey_pos = torch.stack([qc // self.W, qc % self.W], -1)

        m2, m3 = mask[:, None], mask[:, None, None]
        self.obstacles = torch.where(m3, obstacles.view(E, self.H, self.W), self.obstacles)
        self.predator_pos = torch.where(m3, pred_pos, self.predator_pos)
        self.prey_pos = torch.where(m3, prey_pos, self.prey_pos)
        self.prey_alive = torch.where(m2, True, self.prey_alive)
        self._last_pred_action = torch.where(m2, -1, self._last_pred_action)
        self._last_prey_action = torch.where(m2, -1, self._last_prey_action)
        self._last_pred_reward = torch.where(m2, 0.0, self._last_pred_reward)
        self._last_prey_reward = torch.where(m2, 0.0, self._last_prey_reward)

    # ------------------------------------------------------------------ observation helpers
    @staticmethod
    def _body_cells(pos: torch.Tensor, offsets: torch.Tensor) -> torch.Tensor:
        return pos[:, :, None, :] + offsets  # (E, n, K, 2)

    def _window_index(self, w: int) -> torch.Tensor:
        """(w*w,) flat offsets of a w x w window in the observation grid, from its top-left cell."""
        r = torch.arange(w, device=self.device)
        return (r[:, None] * self._Wo + r[None, :]).reshape(-1)

    def _windows(self, flat: torch.Tensor, pos: torch.Tensor, win: torch.Tensor, radius: int) -> torch.Tensor:
        """Cut each agent's window out of the padded grid: (E, n, 3, w, w) uint8."""
        E, n = pos.shape[:2]
        w = math.isqrt(win.numel())
        top = (pos[..., 0] - radius + self._Po) * self._Wo + pos[..., 1] - radius + self._Po  # (E, n)
        idx = (top[:, :, None] + win).view(E, 1, -1).expand(-1, 3, -1)
        out = flat.gather(2, idx).view(E, 3, n, w, w)
        return out.permute(0, 2, 1, 3, 4)

    @staticmethod
    def _masked(view3: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        m = mask.to(torch.uint8)
        E, n = view3.shape[:2]
        return torch.cat([view3 * m, m.expand(E, n, 1, *m.shape)], 2)

    def _features(self, eye, last_action, n_actions, last_reward, pos) -> torch.Tensor:
        cfg = self.config
        E, n = last_action.shape
        parts = []
        if cfg.obs_agent_index:
            parts.append(eye.expand(E, -1, -1))
        if cfg.obs_last_action:
            onehot = torch.zeros(E, n, n_actions + 1, device=self.device)
            onehot.scatter_(2, (last_action + 1)[..., None], 1.0)
            parts.append(onehot[..., 1:])
        if cfg.obs_last_reward:
            parts.append(last_reward[..., None].to(torch.float32))
        if cfg.obs_position:
            parts.append(pos.to(torch.float32) / self._pos_denom)  # a true quotient, as the rule book states
        if not parts:
            return torch.zeros(E, n, 0, device=self.device)
        return torch.cat(parts, -1)
