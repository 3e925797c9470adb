"""The batched pursuit world: E copies of the rule book stepped together on tensors.

The state is a handful of tensors with a leading world axis E (obstacle grids,
body positions, alive flags, counters). ``reset`` and ``step`` are written as
whole-batch tensor operations: there is no Python loop over worlds or agents in
``step``; the only loops are over movement sub-steps (at most ceil(prey_speed))
and, at reset with 2x2 predators, over the predators placed one after another.

The contract (shapes, dtypes, auto-reset, random draws) is docs/env-api.md; the
rules are docs/environment.md.

How it is made fast. The results are those of the plain grid formulation, bit
for bit (the same random draws, the same outputs); that formulation is kept as
the fallback for large teams (``_*_grid``):

- Every body is kept as one flat index into a padded grid (``_pf``, (E, N+M)),
  padded so that every claim, attack cell and view window stays inside it. The
  per-world static part (obstacle or outside) is cached at reset, as the views'
  channel 0 and as the walls of moves. ``predator_pos`` / ``prey_pos`` are made
  from ``_pf`` when read; edits of the readable state from outside are taken in
  (``_sync``), as the plain formulation reads that state afresh.
- Small teams (the paper's) resolve moves, attacks and views pairwise instead
  of on grids: a claim is compared with every other body and claim (a lookup
  table of relative offsets decides the overlap of 2x2 bodies), an attack with
  every prey by a table of relative offsets, and each body is scattered straight
  into the views of the observers whose window holds it (a table from relative
  offset to window cell, which also drops masked cells and the observer's own
  body). With many worlds, kernels with fewer passes per element take over
  (``_MANY_*``): moves of 1x1 bodies on flat per-cell grids of all worlds, the
  views' channel 0 gathered from the grids of all worlds, lookups by index_select.
- The random draws that depend only on (world, episode, step) - the step keys,
  the priority permutations and the prey's cells per step - are computed for up
  to ``_CHUNK`` steps at a time and looked up; worlds that reset get their rows
  recomputed. The values are exactly those of rng.py for each step.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import torch

from ..errors import ConfigError
from . import geometry
from .config import MAX_HITS_K, NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PursuitConfig
from ..rng import hash_uniform, keys_from, slot_table, step_key, world_key

# Stream ids of the counter-based generator (see rng.py); user streams start at _USER.
_S_CELLS, _S_PRED2, _S_PRIORITY, _S_RESPAWN, _USER = 1, 2, 3, 4, 1000

_PAD = 2  # border of the movement grid: enough for any claim or attack cell of a 2x2 body
_WALL = -1  # movement-grid value of obstacles and outside cells (bodies are agent id + 1)

#: Which kernels resolve moves, attacks and views: None picks by team size ("pairwise" for
#: small teams, "grid" for large ones); tests may force either (both give the same results).
KERNEL: str | None = None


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
    final_state: torch.Tensor | None = None  # (E, 3, H, W) state() before any auto-reset, if env.record_final_state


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

    _CHUNK = 64  # most steps of random draws computed at a time (fewer for many worlds: see _C)
    # batch sizes (elements) from which the kernels for many worlds are used (same results, faster per element)
    _MANY_VIEW = 1 << 15  # E * n * 4 * w * w of a team's views
    _MANY_MOVE = 1 << 14  # E * A * 2A of the pairwise move comparisons (1x1 bodies)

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
        #: set True to get ``info.final_state`` (the global state before auto-reset) from every step;
        #: centralised learners with the global map bootstrap from it
        self.record_final_state = False
        self.num_envs = E = num_envs
        self.seed = seed
        self.H, self.W = cfg.height, cfg.width
        self.N, self.M = cfg.num_predators, cfg.num_prey
        self.A = self.N + self.M
        N, M, A = self.N, self.M, self.A
        dev = self.device
        self._max_substeps = max(1, math.ceil(cfg.prey_speed))
        i64 = dict(dtype=torch.int64, device=dev)

        # ---- constant tables
        s = cfg.predator_size
        self._pred_body = geometry.body_offsets(s).to(dev)  # (K, 2)
        self._K = K = self._pred_body.shape[0]
        # every agent's body as K offsets (prey repeat their single cell), so moves treat all agents alike
        self._body_AK2 = torch.cat([self._pred_body.expand(N, -1, -1), torch.zeros(M, K, 2, **i64)])
        self._attack_off = geometry.attack_offsets(s).to(dev)  # (8, 2, 2)
        self._dirs = geometry.DIRECTIONS_T.to(dev)  # (9, 2)
        self._Wm = self.W + 2 * _PAD  # movement-grid width
        self._Lm = (self.H + 2 * _PAD) * self._Wm
        rows = torch.arange(self.H + 2 * _PAD, device=dev)[:, None]
        cols = torch.arange(self._Wm, device=dev)[None, :]
        inside = (rows >= _PAD) & (rows < self.H + _PAD) & (cols >= _PAD) & (cols < self.W + _PAD)
        self._outside_m = (~inside).reshape(-1)  # (Lm,)
        # observation grid: padded so that every window lies inside it (P >= 2 also holds every
        # claim and attack cell, so the same padded grid indexes all bodies: see _pf)
        R = max(cfg.predator_view_radius, cfg.prey_view_radius)
        self._Po = P = R + 1
        self._Wo = Wo = self.W + 2 * P
        self._Lo = Lo = (self.H + 2 * P) * Wo
        orow = torch.arange(self.H + 2 * P, device=dev)[:, None]
        ocol = torch.arange(Wo, device=dev)[None, :]
        oin = (orow >= P) & (orow < self.H + P) & (ocol >= P) & (ocol < self.W + P)
        self._outside_o = (~oin).to(torch.uint8)  # (Ho, Wo)
        self._pred_win = self._window_index(cfg.predator_window)
        self._prey_win = self._window_index(cfg.prey_window)
        self._pred_mask = geometry.view_mask(cfg.predator_view_radius, s).to(dev)
        self._prey_mask = geometry.view_mask(cfg.prey_view_radius, 1).to(dev)
        self._pred_self = torch.zeros(cfg.predator_window, cfg.predator_window, dtype=torch.uint8, device=dev)
        self._pred_self[cfg.predator_view_radius : cfg.predator_view_radius + s, cfg.predator_view_radius : cfg.predator_view_radius + s] = 1
        self._prey_self = torch.zeros(cfg.prey_window, cfg.prey_window, dtype=torch.uint8, device=dev)
        self._prey_self[cfg.prey_view_radius, cfg.prey_view_radius] = 1
        self._eye_N = torch.eye(N, device=dev)
        self._eye_M = torch.eye(M, device=dev)
        self._pos_denom = torch.tensor([float(self.H - 1), float(self.W - 1)], device=dev)
        # per-action constants
        self._pred_is_move = torch.zeros(NUM_PREDATOR_ACTIONS, dtype=torch.bool, device=dev)
        self._pred_is_move[1:9] = True
        self._arange_E = torch.arange(E, device=dev)
        self._k_range = torch.arange(1, MAX_HITS_K + 1, device=dev)
        self._zero = torch.tensor(0, **i64)
        self._minus1 = torch.tensor(-1, **i64)
        self._thr = torch.tensor(cfg.capture_threshold, **i64)
        self._max_steps_t = torch.tensor(cfg.max_steps, **i64)

        # ---- tables of the flat padded grid (index f = (row + P) * Wo + col + P)
        f = torch.arange(Lo, device=dev)
        self._rc_tab = torch.stack([f // Wo - P, f % Wo - P], -1)  # (Lo, 2) flat index -> (row, col)
        self._posf_tab = self._rc_tab.to(torch.float32) / self._pos_denom  # the position feature of each cell
        u = torch.arange(self.H * self.W, device=dev)
        self._u2p = (u // self.W + P) * Wo + u % self.W + P  # unpadded cell index -> flat index
        self._pf_min = P * Wo + P  # smallest flat index of a cell in the grid
        # actions: combined index a + _act_off (predators 0..16, prey 17..25)
        nP = NUM_PREDATOR_ACTIONS
        self._act_off = torch.tensor([0] * N + [nP] * M, **i64)
        self._act_hi = torch.tensor([nP] * N + [NUM_PREY_ACTIONS] * M, **i64)
        self._zero_EA = torch.zeros(E, N + M, **i64)
        dflat = (self._dirs[:, 0] * Wo + self._dirs[:, 1]).tolist()  # (9,) flat steps of the moves
        self._dflat_tab = torch.tensor(dflat + [0] * (nP - 9) + dflat, **i64)
        self._mv_tab = torch.tensor([0] + [1] * 8 + [0] * (nP - 9) + [0] + [1] * 8, **i64)
        # attacks: hit[a * span + Lo + (prey - attacker)] (span = 2Lo + 1) says whether attack a hits
        span = 2 * Lo + 1
        atk = (self._attack_off[..., 0] * Wo + self._attack_off[..., 1]).tolist()  # (8, 2) flat offsets
        atk_lut = torch.zeros(NUM_PREDATOR_ACTIONS * span, dtype=torch.bool)
        for a, cells in enumerate(atk):
            for off in cells:
                atk_lut[(9 + a) * span + Lo + off] = True
        self._atk_lut = atk_lut.to(dev)
        self._atk_base = torch.arange(NUM_PREDATOR_ACTIONS, **i64) * span + Lo  # (17,)
        kk = torch.arange(N + 1, device=dev)
        # prey reward by k (times alive at use): the rule book's -k + [captured] * penalty, as computed per prey
        self._kf_tab = kk.to(torch.float32)
        self._zero_f = torch.tensor(0.0, device=dev)
        self._prey_r_tab = -kk.to(torch.float32) + (kk >= cfg.capture_threshold).to(torch.float32) * cfg.prey_capture_penalty
        # moves: mask (A, A) of the other agents; overlap table of 2x2 bodies by relative offset
        self._noteye_A = ~torch.eye(A, dtype=torch.bool, device=dev)
        self._true_EN = torch.ones(E, N, dtype=torch.bool, device=dev)
        self._true_EA = torch.ones(E, A, dtype=torch.bool, device=dev)
        self._sent = torch.tensor(8 * Lo + 4, **i64)  # flat "position" of a claim that does not count: overlaps nothing
        self._cells_pred = torch.ones(N, **i64)
        # the move masks of a whole chunk, (C, E, 2A, A) bool, when small enough to keep (set below)
        self._keep_masks = False
        self._size_off = None
        if K > 1:
            span = 2 * Lo + 1
            lut = torch.zeros(16 * Lo + 8, dtype=torch.bool, device=dev)
            tp = {}
            for si in (s, 1):
                for sj in (s, 1):
                    t = len(tp)
                    tp[(si, sj)] = t
                    for dr in range(-sj + 1, si):  # (other anchor - claimer anchor) with overlapping bodies
                        for dc in range(-sj + 1, si):
                            lut[t * span + Lo + dr * Wo + dc] = True
            self._ovl_lut = lut
            is_prey = torch.arange(A, device=dev) >= N  # tp above: 2 * (claimer is prey) + (other is prey)
            self._pair_off = (2 * is_prey[None, :] + is_prey.repeat(2)[:, None]) * span + Lo
            # (2A, A): LUT base of the pair (body or claim j, claimer i)
            self._size_off = torch.tensor([Lo] * N + [0] * M, **i64)  # walls of 2x2 anchors follow the 1x1 walls
        kernel = KERNEL
        if kernel is None:
            kernel = "pairwise" if 2 * A * A + A * (N * K + M) + 2 * N * M <= 4 * Lo else "grid"
        self._pairwise = kernel == "pairwise"
        # views: per team, gather offsets (4*w*w,) into the per-world [static | zeros | ones] grid and a
        # table from (channel base + relative offset of a body cell) to the window slot (sink: a mask cell)
        self._chan_base = torch.tensor([Lo] * (N * K) + [3 * Lo] * M, **i64)
        self._pred_cell_off = (self._pred_body[:, 0] * Wo + self._pred_body[:, 1]) + Lo  # (K,)
        self._dead_src = torch.tensor(5 * Lo, **i64)
        self._prey_base = torch.tensor(3 * Lo, **i64)
        self._view_pred = self._view_tables(cfg.predator_view_radius, s, self._pred_mask, N, exclude_channel=1)
        self._view_prey = self._view_tables(cfg.prey_view_radius, 1, self._prey_mask, M, exclude_channel=2)
        self._world_base = torch.arange(E, device=dev)[:, None] * Lo  # (E, 1) flat offset of each world
        self._pred_view_shape = (E, N, 4, cfg.predator_window, cfg.predator_window)
        self._prey_view_shape = (E, M, 4, cfg.prey_window, cfg.prey_window)
        # features: one-hot of the last action a by row (row -1, the last one, is "none yet")
        self._onehot_pred = torch.cat([torch.eye(NUM_PREDATOR_ACTIONS, device=dev), torch.zeros(1, NUM_PREDATOR_ACTIONS, device=dev)])
        self._onehot_prey = torch.cat([torch.eye(NUM_PREY_ACTIONS, device=dev), torch.zeros(1, NUM_PREY_ACTIONS, device=dev)])
        self._eye_EN = self._eye_N.expand(E, -1, -1)
        self._eye_EM = self._eye_M.expand(E, -1, -1)
        # many worlds of 1x1 bodies: moves on flat per-cell grids of all worlds (fewer operations per agent)
        self._flat_moves = self._pairwise and K == 1 and E * A * 2 * A > self._MANY_MOVE
        self._keep_masks = self._pairwise and not self._flat_moves and self._CHUNK * E * A * 2 * A <= (1 << 22)
        self._dummy = torch.tensor(E * Lo, **i64)  # the extra cell of the flat grids: absent bodies, void claims
        self._prio_dtype = torch.int32
        if self._flat_moves:  # kept clear (False / -1) between uses
            self._occ_flat = torch.zeros(E * Lo + 1, dtype=torch.bool, device=dev)
            self._best_flat = torch.full((E * Lo + 1,), -1, dtype=self._prio_dtype, device=dev)

        # ---- state (filled by reset)
        self.obstacles = torch.zeros(E, self.H, self.W, dtype=torch.bool, device=dev)
        self._pf = torch.full((E, A), self._pf_min, **i64)  # every body's flat index (see above)
        self._pos_cache = None  # (predator_pos, prey_pos), computed from _pf when read
        self.prey_alive = torch.ones(E, M, dtype=torch.bool, device=dev)
        self.step_count = torch.zeros(E, **i64)
        self.episode_index = torch.zeros(E, **i64)
        self._seed_E = seed + self._arange_E
        self._world_key = world_key(self._seed_E, self.episode_index)
        self._tables: dict[tuple[int, int], torch.Tensor] = {}
        self._C = max(1, min(self._CHUNK, cfg.max_steps, max(4, (1 << 16) // (E * A))))
        self._p = self._C  # row of the current step in the chunk tables; C = to be recomputed
        self._last_pred_action = torch.full((E, N), -1, **i64)
        self._last_prey_action = torch.full((E, M), -1, **i64)
        self._last_pred_reward = torch.zeros(E, N, device=dev)
        self._last_prey_reward = torch.zeros(E, M, device=dev)
        self._count_hi = 0  # an upper bound of max(step_count), kept on the host
        self._alive_known = True  # every prey is known to be alive (then some work is skipped)
        self._rebuild_static()
        self._mark()
        self._needs_reset = True

    @staticmethod
    def _take(table: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        """table[idx] for a 1-D table: take for few indices, index_select (faster per element) for many."""
        if idx.numel() <= 4096:
            return torch.take(table, idx)
        return table.index_select(0, idx.reshape(-1)).view(idx.shape)

    @staticmethod
    def _rows(table: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        """table[idx] for a 2-D table (rows)."""
        if idx.numel() <= 4096:
            return table[idx]
        return table.index_select(0, idx.reshape(-1)).view(*idx.shape, table.shape[1])

    # ------------------------------------------------------------------ positions
    @property
    def predator_pos(self) -> torch.Tensor:
        """(E, N, 2) int64 top-left cell of each predator's body."""
        return self._positions()[0]

    @predator_pos.setter
    def predator_pos(self, pos: torch.Tensor) -> None:
        self._set_pf(pos, self.prey_pos)

    @property
    def prey_pos(self) -> torch.Tensor:
        """(E, M, 2) int64 cell of each prey (unspecified for prey not alive)."""
        return self._positions()[1]

    @prey_pos.setter
    def prey_pos(self, pos: torch.Tensor) -> None:
        self._set_pf(self.predator_pos, pos)

    @property
    def _pf(self) -> torch.Tensor:
        """(E, N+M) flat index of every body (predators first); _pf_pred, _pf_prey are its two parts."""
        return self._pf_all

    @_pf.setter
    def _pf(self, pf: torch.Tensor) -> None:
        self._pf_all = pf
        self._pf_pred, self._pf_prey = pf[:, : self.N], pf[:, self.N :]
        self._pos_cache = None

    def _positions(self):
        if self._pos_cache is None:
            self._pos_cache = (self._rows(self._rc_tab, self._pf_pred), self._rows(self._rc_tab, self._pf_prey))
            self._pos_ver = (self._pos_cache[0]._version, self._pos_cache[1]._version)
        return self._pos_cache

    def _mark(self) -> None:
        """Remember the readable state as this class left it (see _sync)."""
        self._marks = (self.obstacles, self.obstacles._version, self.prey_alive, self.prey_alive._version,
                       self.step_count, self.step_count._version)

    def _sync(self) -> None:
        """Take in edits of the readable state made from outside (in place or by assignment), which the
        plain formulation reads afresh: positions, obstacles, alive flags and step counters."""
        c = self._pos_cache
        if c is not None and (c[0]._version, c[1]._version) != self._pos_ver:
            self._set_pf(c[0], c[1])  # the edited tensors stay the state's positions
            self._pos_cache, self._pos_ver = c, (c[0]._version, c[1]._version)
        ob, obv, al, alv, sc, scv = self._marks
        if self.obstacles is not ob or self.obstacles._version != obv:
            self._rebuild_static()
        if self.prey_alive is not al or self.prey_alive._version != alv:
            self._alive_known = bool(self.prey_alive.all())
        if self.step_count is not sc or self.step_count._version != scv:
            self._p = self._C  # the draws follow the counters
            self._count_hi = int(self.step_count.max())
        self._mark()

    def _set_pf(self, predator_pos: torch.Tensor, prey_pos: torch.Tensor) -> None:
        pos = torch.cat([predator_pos, prey_pos], 1)
        self._pf = (pos[..., 0] + self._Po) * self._Wo + pos[..., 1] + self._Po

    # ------------------------------------------------------------------ public API
    def reset(self, seed: int | Sequence[int] | torch.Tensor | None = None) -> Observations:
        """Reset every world. ``seed`` an int s: world e is seeded ``s + e``; a sequence or tensor of E
        ints: world e is seeded ``seed[e]`` (how a run group plays each of its runs' worlds as that
        run alone would); None: the seeds of the last reset (at first, the constructor's seed + e)."""
        if seed is not None:
            self._seed_E = self._world_seeds(seed)
            self.seed = int(self._seed_E[0])
        self.episode_index.zero_()
        self._world_key = world_key(self._seed_E, self.episode_index)
        self._reset_worlds(torch.ones(self.num_envs, dtype=torch.bool, device=self.device))
        self._p = self._C
        self._count_hi = 0
        self._alive_known = True
        self._needs_reset = False
        self._mark()
        return self._observe()

    def _world_seeds(self, seed) -> torch.Tensor:
        """(E,) int64 seeds of the worlds from an int s (s + e) or E ints; each must be in 0..2**62."""
        if isinstance(seed, int) and not isinstance(seed, bool):
            if seed < 0:
                raise ConfigError(f"reset seed={seed!r} is invalid: it must be an integer >= 0.")
            return seed + self._arange_E
        values = seed.tolist() if isinstance(seed, torch.Tensor) else list(seed)
        if len(values) != self.num_envs or not all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**62
                                                   for v in values):
            raise ConfigError(f"reset seed={seed!r} is invalid: give an integer >= 0, or {self.num_envs} integers "
                              ">= 0 (one per world).")
        return torch.tensor(values, dtype=torch.int64, device=self.device)

    def step(self, predator_actions: torch.Tensor, prey_actions: torch.Tensor) -> StepResult:
        """Play one step in every world (see the class docstring for auto-reset)."""
        if self._needs_reset:
            raise RuntimeError("PursuitEnv.step was called before reset(); call env.reset() first.")
        pa, qa, act = self._check_both(predator_actions, prey_actions)
        self._sync()
        cfg = self.config
        E = self.num_envs
        if self._p >= self._C:
            self._refresh_chunk()
        p = self._p
        # with respawn, a step that starts with every prey alive ends so (captured ones come back)
        all_alive = cfg.respawn_prey and self._alive_known
        alive_before = self.prey_alive

        # 1. attacks on positions at the start of the step
        hit_ENM = self._attack_hits(pa, all_alive)
        k_EM = hit_ENM.sum(1)

        # 2. rewards
        if all_alive:
            captured = k_EM >= self._thr
            prey_r = self._take(self._prey_r_tab, k_EM)  # (times alive = 1.0: the same bits)
        else:
            captured = (k_EM >= self._thr) & alive_before
            prey_r = self._take(self._prey_r_tab, k_EM) * alive_before  # dead prey are hit by nobody: k = 0
        if cfg.reward_mode == "graded":
            # sum of small integers in float32: exact, the same as the integer sum converted
            pred_r = torch.where(hit_ENM, self._take(self._kf_tab, k_EM).unsqueeze(1), self._zero_f).sum(-1)
        else:
            pred_r = (hit_ENM & captured[:, None, :]).sum(-1).to(torch.float32) * cfg.capture_reward
            pred_r = pred_r + self._pred_is_move[pa].to(torch.float32) * cfg.move_penalty
        if cfg.attack_miss_penalty != 0.0:
            pred_r = pred_r + ((pa >= 9) & ~hit_ENM.any(-1)).to(torch.float32) * cfg.attack_miss_penalty
        hits_by_k = (k_EM.unsqueeze(2) == self._k_range).sum(1)
        captures = captured.sum(1)

        # 3. capture: captured prey leave the board before anyone moves
        any_captured = captured.any().item()
        self.prey_alive = ~captured if all_alive else alive_before & ~captured

        # 4. moves
        priority = self._prio_tab[p]
        if self._pairwise:
            everyone = all_alive and not any_captured
            self._move_pairwise(act, p, priority, everyone)
        else:
            self._move_grid(pa, qa, priority, self._cells_tab[p])
        respawn_pos = torch.full((E, self.M, 2), -1, dtype=torch.int64, device=self.device)
        if cfg.respawn_prey and any_captured:
            respawn_pos = self._respawn(captured)

        # 5. counters, features' memory, observation, auto-reset
        self.step_count = self.step_count + 1
        self._p = p + 1
        self._count_hi += 1
        self._last_pred_action = pa
        # every prey alive (respawn): the where would copy qa
        self._last_prey_action = qa if all_alive else torch.where(alive_before, qa, self._minus1)
        self._last_pred_reward = pred_r
        self._last_prey_reward = prey_r
        self._alive_known = all_alive
        if all_alive:  # nobody leaves the game for good: no world terminates
            terminated = torch.zeros(E, dtype=torch.bool, device=self.device)
            truncated = self.step_count >= self._max_steps_t
            done = truncated if self._count_hi >= cfg.max_steps else None
        else:
            terminated = ~self.prey_alive.any(1)
            truncated = (self.step_count >= self._max_steps_t) & ~terminated
            done = terminated | truncated
        final_obs = self._observe()
        obs = final_obs
        final_state = self.state() if self.record_final_state else None
        if done is not None and done.any().item():
            self.episode_index += done.to(torch.int64)
            self._world_key = torch.where(done, world_key(self._seed_E, self.episode_index), self._world_key)
            self._reset_worlds(done)
            self._refresh_rows(done)
            self._count_hi = int(self.step_count.max())
            fresh = self._observe()
            d = done.view(-1, 1, 1, 1, 1)
            obs = Observations(
                torch.where(d, fresh.predator_view, final_obs.predator_view),
                torch.where(done.view(-1, 1, 1), fresh.predator_features, final_obs.predator_features),
                torch.where(d, fresh.prey_view, final_obs.prey_view),
                torch.where(done.view(-1, 1, 1), fresh.prey_features, final_obs.prey_features),
            )
        info = StepInfo(hits_by_k, captures, final_obs, Draws(priority, respawn_pos), captured, final_state)
        self._mark()
        return StepResult(obs, pred_r, prey_r, terminated, truncated, info)

    def observe(self) -> Observations:
        """Both teams' observations of the current state."""
        self._sync()
        return self._observe()

    def _observe(self) -> Observations:
        if not self._pairwise:
            return self._observe_grid()
        E = self.num_envs
        pf_pred, pf_prey = self._pf_pred, self._pf_prey
        all_alive = self._alive_known
        alive = self.prey_alive
        # every body cell, as (channel base + flat index); prey out of the game go where no window sees
        if self._K == 1:
            src = self._pf + self._chan_base
            if not all_alive:
                src = torch.where(torch.cat([self._true_EN, alive], 1), src, self._dead_src)
        else:
            prey_src = pf_prey + self._prey_base if all_alive else torch.where(alive, pf_prey + self._prey_base, self._dead_src)
            src = torch.cat([(pf_pred.unsqueeze(2) + self._pred_cell_off).view(E, -1), prey_src], 1)
        src = src.unsqueeze(1)
        pv = self._views(src, pf_pred, self._view_pred, self._static_pred).view(self._pred_view_shape)
        qv = self._views(src, pf_prey, self._view_prey, self._static_prey)
        if not all_alive:
            qv = qv * alive.unsqueeze(2)
        qv = qv.view(self._prey_view_shape)
        pf_ = self._features(self._eye_EN, self._onehot_pred, self._last_pred_action, self._last_pred_reward, pf_pred)
        qf = self._features(self._eye_EM, self._onehot_prey, self._last_prey_action, self._last_prey_reward, pf_prey)
        if not all_alive:
            qf = qf * alive[:, :, None]
        return Observations(pv, pf_, qv, qf)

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
        self._sync()
        return hash_uniform(self._keys(_USER + int(stream), n)).view(self.num_envs, *shape_tail)

    def _keys(self, stream: int, n: int) -> torch.Tensor:
        """(E, n) random keys of this step and stream (see rng.py)."""
        if self._p >= self._C:
            self._refresh_chunk()
        return keys_from(self._sk_tab[self._p], self._slot_table(stream, n))

    def _slot_table(self, stream: int, n: int) -> torch.Tensor:
        table = self._tables.get((stream, n))
        if table is None:
            table = self._tables[(stream, n)] = slot_table(stream, n, self.device)
        return table

    # ------------------------------------------------------------------ draws of (world, episode, step)
    def _chunk_values(self, wk: torch.Tensor, t: torch.Tensor):
        """Draws of worlds with keys wk (n,) at steps t (L, n): step keys (L, n), priorities (L, n, A),
        the cells a moving prey covers (L, n), per agent (L, n, A) (predators 1), and the move masks
        (L, n, 2A, A) (see _move_pairwise) or None."""
        L, n = t.shape
        A = self.A
        sk = step_key(wk, t)  # (L, n)
        keys = keys_from(sk.reshape(-1), self._slot_table(_S_PRIORITY, A)).view(L, n, A)
        # rank of each agent's key: a uniformly random permutation, larger = higher priority
        prio = keys.argsort(-1).argsort(-1)
        v = self.config.prey_speed
        tf = t.to(torch.float64)
        cells = (torch.floor((tf + 1) * v) - torch.floor(tf * v)).to(torch.int64)
        cells_A = torch.cat([self._cells_pred.expand(L, n, -1), cells[:, :, None].expand(-1, -1, self.M)], 2)
        masks = None
        if self._keep_masks:
            masks = torch.cat([self._noteye_A.expand(L, n, -1, -1), prio[:, :, :, None] > prio[:, :, None, :]], 2)
        return sk, prio, cells, cells_A, masks

    def _refresh_chunk(self) -> None:
        """Draws of the next C steps of every world (the current step is row 0)."""
        t = self.step_count[None, :] + torch.arange(self._C, device=self.device)[:, None]
        self._sk_tab, self._prio_tab, self._cells_tab, self._cellsA_tab, self._mask_tab = self._chunk_values(self._world_key, t)
        self._maxc = self._cells_tab.amax(1).tolist()
        self._p = 0

    def _refresh_rows(self, done: torch.Tensor) -> None:
        """After the worlds in done were reset: recompute their rows from the current one on."""
        p = self._p
        if p >= self._C:
            return
        if bool(done.all()):
            self._p = self._C
            return
        idx = done.nonzero().squeeze(1)
        t = self.step_count[idx][None, :] + torch.arange(self._C - p, device=self.device)[:, None]
        sk, prio, cells, cells_A, masks = self._chunk_values(self._world_key[idx], t)
        self._sk_tab[p:, idx] = sk
        self._prio_tab[p:, idx] = prio
        self._cells_tab[p:, idx] = cells
        self._cellsA_tab[p:, idx] = cells_A
        if masks is not None:
            self._mask_tab[p:, idx] = masks
        self._maxc = self._cells_tab.amax(1).tolist()

    # ------------------------------------------------------------------ step parts
    def _check_form(self, actions, shape, name: str) -> torch.Tensor:
        if not isinstance(actions, torch.Tensor):
            actions = torch.as_tensor(actions)
        if tuple(actions.shape) != shape:
            raise ValueError(f"{name} must have shape {shape} (worlds, agents), got {tuple(actions.shape)}")
        if actions.dtype.is_floating_point or actions.dtype == torch.bool:
            raise ValueError(f"{name} must be an integer tensor, got {actions.dtype}")
        if actions.dtype != torch.int64 or actions.device != self.device:
            actions = actions.to(device=self.device, dtype=torch.int64)
        return actions

    @staticmethod
    def _check_range(actions, n_actions: int, name: str) -> None:
        if bool(((actions < 0) | (actions >= n_actions)).any()):
            raise ValueError(f"{name} must lie in 0..{n_actions - 1}, got values {actions.min().item()}..{actions.max().item()}")

    def _check_both(self, predator_actions, prey_actions):
        """Both teams' actions checked (errors as checking predators fully, then prey) and combined (E, A)."""
        pa = self._check_form(predator_actions, (self.num_envs, self.N), "predator_actions")
        try:
            qa = self._check_form(prey_actions, (self.num_envs, self.M), "prey_actions")
        except Exception:
            self._check_range(pa, NUM_PREDATOR_ACTIONS, "predator_actions")
            raise
        act = torch.cat([pa, qa], 1)
        # the quotient is nonzero iff an action is out of 0..hi-1 (equal: one call, no item())
        if not torch.equal(torch.div(act, self._act_hi, rounding_mode="floor"), self._zero_EA):
            self._check_range(pa, NUM_PREDATOR_ACTIONS, "predator_actions")
            self._check_range(qa, NUM_PREY_ACTIONS, "prey_actions")
        return pa, qa, act

    def _attack_hits(self, pa: torch.Tensor, all_alive: bool) -> torch.Tensor:
        """(E, N, M) bool: predator i's attack hits prey j this step."""
        if not self._pairwise:
            return self._attack_hits_grid(pa)
        base = self._pf_pred - self._take(self._atk_base, pa)  # (E, N)
        hit = self._take(self._atk_lut, self._pf_prey.unsqueeze(1) - base.unsqueeze(2))  # (E, N, M)
        return hit if all_alive else hit & self.prey_alive.unsqueeze(1)

    def _move_pairwise(self, act: torch.Tensor, p: int, priority: torch.Tensor, everyone: bool) -> None:
        """Resolve all moves in one-cell sub-steps (rule book, step order item 4), body against body.

        A claim fails if it overlaps a wall (a gather from the per-world wall grid, of 2x2
        anchors for 2x2 bodies), another agent's body at the start of the sub-step, or the
        claim of a moving agent of higher priority. ``mask`` (E, 2A, A) says which of the
        bodies (first A) and claims (last A) count against each claimer (last axis): the bodies
        of the others in the game, the claims of higher priority. ``everyone``: all prey are in the game.
        """
        idx = act + self._act_off
        delta = self._take(self._dflat_tab, idx)  # (E, A) flat step of each agent's move
        want = self._take(self._mv_tab, idx) * self._cellsA_tab[p]  # cells each agent wants to cover
        if self._flat_moves:
            if not everyone:
                present = torch.cat([self._true_EN, self.prey_alive], 1)
                want = torch.where(present, want, self._zero)
            return self._move_flat(delta, want, p, priority, None if everyone else present)
        mask = self._mask_tab[p] if self._mask_tab is not None else None
        if mask is None:
            mask = torch.cat([self._noteye_A.expand(self.num_envs, -1, -1), priority.unsqueeze(2) > priority.unsqueeze(1)], 1)
        if not everyone:
            present = torch.cat([self._true_EN, self.prey_alive], 1)
            want = torch.where(present, want, self._zero)
            mask = mask & torch.cat([present, self._true_EA], 1).unsqueeze(2)
        pf = self._pf
        ok = None
        for sub in range(min(self._max_substeps, max(1, self._maxc[p]))):
            if sub == 0:
                moving = want > self._zero
            else:
                moving = ok & (want > sub)
                if not moving.any().item():
                    break
            tgt = pf + delta
            wall = self._wall.gather(1, tgt if self._size_off is None else tgt + self._size_off)
            others = torch.cat([pf, torch.where(moving, tgt, self._sent)], 1).unsqueeze(2)  # (E, 2A, 1): bodies, claims
            if self._size_off is None:
                hit = others == tgt.unsqueeze(1)
            else:
                hit = self._take(self._ovl_lut, (others - tgt.unsqueeze(1)) + self._pair_off)
            ok = moving > ((hit & mask).any(1) | wall)  # moving and not blocked
            pf = torch.where(ok, tgt, pf)
        self._pf = pf

    def _move_flat(self, delta, want, p: int, priority: torch.Tensor, present) -> None:
        """_move_pairwise for 1x1 bodies on per-cell grids of all worlds (flat index + world base).

        A moving 1x1 body never claims its own cell, so "covered by another agent" is "covered".
        The highest priority among the moving claimers of each cell is a scatter-amax.
        """
        E, A = self.num_envs, self.A
        wb = self._world_base
        occ, best = self._occ_flat, self._best_flat
        prio = priority.to(self._prio_dtype).view(-1)
        pf = self._pf
        ok = None
        for sub in range(min(self._max_substeps, max(1, self._maxc[p]))):
            if sub == 0:
                moving = want > self._zero
            else:
                moving = ok & (want > sub)
                if not moving.any().item():
                    break
            tgt = pf + delta
            g = (tgt + wb).view(-1)
            wall = self._wall_flat.index_select(0, g)
            bodies = (pf + wb if present is None else torch.where(present, pf + wb, self._dummy)).view(-1)
            claims = torch.where(moving.view(-1), g, self._dummy)
            occ.index_fill_(0, bodies, True)
            best.scatter_reduce_(0, claims, prio, "amax")
            ok = moving & (best.index_select(0, g) == prio).view(E, A) & ~(occ.index_select(0, g) | wall).view(E, A)
            occ.index_fill_(0, bodies, False)  # clear the grids again
            best.index_fill_(0, claims, -1)
            pf = torch.where(ok, tgt, pf)
        self._pf = pf

    def _occupied_cells(self) -> torch.Tensor:
        """(E, H*W) bool: obstacles and the bodies of predators and prey in the game."""
        E, HW = self.num_envs, self.H * self.W
        occ = torch.cat([self.obstacles.reshape(E, HW), torch.zeros(E, 1, dtype=torch.bool, device=self.device)], 1)
        cells = self._body_cells(self.predator_pos, self._pred_body)
        occ.scatter_(1, (cells[..., 0] * self.W + cells[..., 1]).reshape(E, -1), True)
        idx = self.prey_pos[..., 0] * self.W + self.prey_pos[..., 1]
        occ.scatter_(1, torch.where(self.prey_alive, idx, HW), True)  # prey out of the game go to the sink
        return occ[:, :HW]

    def _respawn(self, captured: torch.Tensor) -> torch.Tensor:
        """Place each captured prey on a distinct uniformly random free cell; return the cells."""
        occ = self._occupied_cells()
        keys = torch.where(occ, -1, self._keys(_S_RESPAWN, self.H * self.W))
        best = keys.topk(self.M, dim=1).indices  # (E, M) distinct free cells, best first
        rank = (captured.cumsum(1) - 1).clamp(min=0)
        cell = best.gather(1, rank)
        new = torch.stack([cell // self.W, cell % self.W], -1)
        self.prey_alive = self.prey_alive | captured
        self._pf = torch.cat([self._pf_pred, torch.where(captured, self._take(self._u2p, cell), self._pf_prey)], 1)
        return torch.where(captured[..., None], new, -1)

    # ------------------------------------------------------------------ reset
    def _reset_worlds(self, mask: torch.Tensor) -> None:
        """Re-draw obstacles and placements of the worlds in mask (E,) bool."""
        cfg = self.config
        E, dev, HW = self.num_envs, self.device, self.H * self.W
        self.step_count = torch.where(mask, 0, self.step_count)
        sk = step_key(self._world_key, self.step_count)
        occupied = torch.zeros(E, HW, dtype=torch.bool, device=dev)
        pred_pos = torch.zeros(E, self.N, 2, dtype=torch.int64, device=dev)
        if cfg.predator_size == 2:
            # one after another, each uniform over the anchors whose 2x2 cells are all free
            keys = keys_from(sk, self._slot_table(_S_PRED2, self.N * HW)).view(E, self.N, HW)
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
        keys = torch.where(occupied, -1, keys_from(sk, self._slot_table(_S_CELLS, HW)))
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
        self._set_pf(torch.where(m3, pred_pos, self.predator_pos), torch.where(m3, prey_pos, self.prey_pos))
        self.prey_alive = torch.where(m2, True, self.prey_alive)
        self._last_pred_action = torch.where(m2, -1, self._last_pred_action)
        self._last_prey_action = torch.where(m2, -1, self._last_prey_action)
        self._last_pred_reward = torch.where(m2, 0.0, self._last_pred_reward)
        self._last_prey_reward = torch.where(m2, 0.0, self._last_prey_reward)
        self._rebuild_static()

    def _rebuild_static(self) -> None:
        """The per-world padded grids of what does not move: the view source and the walls of moves."""
        E, P, Lo = self.num_envs, self._Po, self._Lo
        g = self._outside_o.expand(E, -1, -1).clone()
        g[:, P : P + self.H, P : P + self.W] = self.obstacles.to(torch.uint8)
        g = g.view(E, Lo)
        wall = g.bool()
        if self._size_off is not None:  # a 2x2 anchor is walled when any of its four cells is
            Wo = self._Wo
            w2 = wall.clone()
            w2[:, :-1] |= wall[:, 1:]
            w2[:, :-Wo] |= wall[:, Wo:]
            w2[:, : -Wo - 1] |= wall[:, Wo + 1 :]
            wall = torch.cat([wall, w2], 1)
        self._wall = wall
        if self._flat_moves:
            self._wall_flat = wall.reshape(-1)
        few = "off" in self._view_pred or "off" in self._view_prey
        many = "off" not in self._view_pred or "off" not in self._view_prey
        if few:  # per observer: [static | zeros | ones] of its world, gathered at anchor + offsets
            static3 = torch.cat([g, torch.zeros_like(g), torch.ones_like(g)], 1)  # (E, 3Lo)
        if many:  # all worlds' static grids, then zeros (the masked cells): (1, 2 E Lo)
            flat = torch.cat([g.reshape(1, -1), torch.zeros_like(g).view(1, -1)], 1)
        self._static_pred = static3.unsqueeze(1).expand(-1, self.N, -1) if "off" in self._view_pred else flat
        self._static_prey = static3.unsqueeze(1).expand(-1, self.M, -1) if "off" in self._view_prey else flat

    # ------------------------------------------------------------------ observation helpers
    def _view_tables(self, radius: int, size: int, mask: torch.Tensor, n: int, exclude_channel: int):
        """One team's view tables (see observe and _views): a dict with the gather offsets "off"
        (4ww,) or, for large batches, the window geometry and the constant channels; the slot table "lut"."""
        Wo, Lo, dev = self._Wo, self._Lo, self.device
        w = 2 * radius + size
        ww = w * w
        vis = mask.reshape(-1).tolist()
        zero = Lo - self._pf_min  # flat index + zero lies in the zeros part of the static grid
        one = 2 * Lo - self._pf_min  # ... in the ones part
        rel = [(a - radius) * Wo + (b - radius) for a in range(w) for b in range(w)]  # window cell - body anchor
        off = [r if v else zero for r, v in zip(rel, vis)] + [zero] * (2 * ww) + [one if v else zero for v in vis]
        sink = 3 * ww + radius * w + radius  # a visible cell of the mask channel (it is 1 anyway)
        lut = torch.full((5 * Lo + 1,), sink, dtype=torch.int64)
        own = [(a, b) for a in range(radius, radius + size) for b in range(radius, radius + size)]
        for ch, base in ((1, Lo), (2, 3 * Lo)):
            for k, (r, v) in enumerate(zip(rel, vis)):
                if v and not (ch == exclude_channel and divmod(k, w) in own):
                    lut[base + r] = ch * ww + k
        t = dict(lut=lut.to(dev), w=w)
        E = self.num_envs
        if E * n * 4 * ww <= self._MANY_VIEW or not self._pairwise:  # small: gather all four channels at flat offsets
            t["off"] = torch.tensor(off, dtype=torch.int64, device=dev)
        else:  # large: gather channel 0 from the flat [static grids | zeros] of all worlds (_rebuild_static)
            m = mask.to(device=dev, dtype=torch.uint8)
            t["win"] = torch.tensor([r if v else r + E * Lo for r, v in zip(rel, vis)], dtype=torch.int64, device=dev)
            t["const4"] = torch.stack([torch.zeros_like(m), m]).expand(E, n, -1, -1, -1)[:, :, [0, 0, 0, 1]].contiguous()
            t["lin"] = (torch.arange(E * n, dtype=torch.int64, device=dev) * (4 * ww)).view(E, n, 1)
            t["shape"] = (E, n, 4, w, w)
        return t

    def _views(self, src: torch.Tensor, pf_obs: torch.Tensor, t: dict, static: torch.Tensor) -> torch.Tensor:
        """(E, n, 4*w*w) uint8 views of the observers at flat indices pf_obs (E, n), from the static
        grid and the body cells src (E, 1, J) (channel base + flat index): the static channel and
        the constant ones first, then every body cell scattered into its window slot."""
        u = pf_obs.unsqueeze(2)
        if "off" in t:  # static: (E, n, 3Lo) [static | zeros | ones], gathered at anchor + offsets
            out = static.gather(2, u + t["off"])
            return out.scatter_(2, torch.take(t["lut"], src - u), 1)
        # static: (1, 2 E Lo) [static grids | zeros]; slots set by linear index (faster for many)
        E, n = pf_obs.shape
        w = t["shape"][3]
        ch0 = static.gather(1, ((pf_obs + self._world_base).unsqueeze(2) + t["win"]).view(1, -1))
        out = t["const4"].clone()
        out[:, :, 0] = ch0.view(E, n, w, w)
        out = out.view(E, n, -1)
        slot = self._take(t["lut"], src - u) + t["lin"]
        out.view(-1).index_fill_(0, slot.view(-1), 1)
        return out

    def _features(self, eye, onehot, last_action, last_reward, pf) -> torch.Tensor:
        cfg = self.config
        E, n = last_action.shape
        parts = []
        if cfg.obs_agent_index:
            parts.append(eye)
        if cfg.obs_last_action:
            if last_action.numel() <= 4096:
                parts.append(onehot[last_action])
            else:  # index_select needs indices >= 0: "none yet" (-1) is the last row
                parts.append(self._rows(onehot, torch.where(last_action < self._zero, onehot.shape[0] - 1, last_action)))
        if cfg.obs_last_reward:
            parts.append(last_reward[..., None])
        if cfg.obs_position:
            parts.append(self._rows(self._posf_tab, pf))  # a true quotient, as the rule book states
        if not parts:
            return torch.zeros(E, n, 0, device=self.device)
        return torch.cat(parts, -1)

    # ------------------------------------------------------------------ grid kernels (large teams)
    def _attack_hits_grid(self, pa: torch.Tensor) -> torch.Tensor:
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

    def _move_grid(self, pa: torch.Tensor, qa: torch.Tensor, priority: torch.Tensor, prey_cells: torch.Tensor) -> None:
        E, dev = self.num_envs, self.device
        pred_dir = torch.where(pa < 9, pa, 0)
        want = torch.cat([(pred_dir > 0).to(torch.int64), (qa > 0) * prey_cells[:, None]], 1)  # (E, A)
        want[:, self.N :] *= self.prey_alive
        delta = self._dirs[torch.cat([pred_dir, qa], 1)]  # (E, A, 2)
        pos = torch.cat([self.predator_pos, self.prey_pos], 1)  # (E, A, 2)
        present = torch.cat([torch.ones(E, self.N, dtype=torch.bool, device=dev), self.prey_alive], 1)
        ids = torch.arange(1, self.A + 1, device=dev).expand(E, -1)
        body = self._body_AK2
        padded = torch.zeros(E, self.H + 2 * _PAD, self._Wm, dtype=torch.bool, device=dev)
        padded[:, _PAD : _PAD + self.H, _PAD : _PAD + self.W] = self.obstacles
        walls = padded.view(E, -1) | self._outside_m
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
        self._set_pf(pos[:, : self.N], pos[:, self.N :])

    def _observe_grid(self) -> Observations:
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

        pf = self._features(self._eye_EN, self._onehot_pred, self._last_pred_action, self._last_pred_reward, self._pf_pred)
        qf = self._features(self._eye_EM, self._onehot_prey, self._last_prey_action, self._last_prey_reward, self._pf_prey)
        qf = qf * self.prey_alive[:, :, None]
        return Observations(pv, pf, qv, qf)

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
