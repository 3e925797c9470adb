"""The rule book as pure functions of the world's state (docs/environment.md).

:func:`step_rules` plays one step of E worlds: given the constant tables (:class:`Rules`), a
:class:`~pursuit_marl.env.state.WorldState`, the actions and the step's random draws, it
returns the next state and what happened, in the rule book's order: attacks, rewards,
captures, moves, respawns, then the counter and the feature memory. It changes none of its
inputs. :func:`start_episodes` lays out new episodes, :func:`observe` and
:func:`global_map` read a state. The same code runs on NumPy arrays and on torch tensors
(arrays.py); the kernels it calls are kernels.py's, picked by the :class:`KernelChoice`.

The optional :class:`~pursuit_marl.env.state.StepHints` only lets a function skip work that
cannot change its result (masks where every prey is alive, respawns where nobody was
captured); without it everything is computed, and the results are the same bits.

Bodies are flat indices into a padded grid (geometry.PaddedGrid), so the kernels resolve
attacks, moves and views with additions and table lookups.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import torch

from ..rng import step_key, world_key
from . import draws, geometry
from .arrays import arrays_for, host_array
from .config import MAX_HITS_K, NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PursuitConfig
from .kernels import (JointViewTables, KernelChoice, KernelTables, ViewTables, attack_hits, compiled_observer,
                      move_kernel, views, views_joint)
from .sightings import coverage_features, forget, sight, sighting_features
from .state import StepHints, WorldState

NO_HINTS = StepHints()  # compute everything (the sync-free path): what the rules give without hints


class Observations(NamedTuple):
    """Each team's views (uint8 0/1, channels first) and feature vectors (float32)."""

    predator_view: torch.Tensor  # (E, N, C, h, w)
    predator_features: torch.Tensor  # (E, N, F)
    prey_view: torch.Tensor  # (E, M, C, hp, wp)
    prey_features: torch.Tensor  # (E, M, Fp)


class StepDraws(NamedTuple):
    """The random draws of one step of every world (draws.StepDrawCache makes them)."""

    key: object  # (E,) the step's key (respawn cells hash from it)
    priority: object  # (E, N+M) int64 permutation, larger = higher priority
    wanted: object  # (E, N+M) cells each body wants to cover this step (prey: by its speed)


class Outcome(NamedTuple):
    """What a step did (arrays of the world's kind)."""

    predator_rewards: object  # (E, N) float32
    prey_rewards: object  # (E, M) float32
    terminated: object  # (E,) bool
    truncated: object  # (E,) bool
    hits_by_k: object  # (E, 8) int64: prey hit by exactly k predators, k = 1..8
    captured: object  # (E, M) bool
    respawn_pos: object  # (E, M, 2) int64 (row, col) of the respawned prey, -1 elsewhere
    prey_hits: object  # (E, M) int64: k, the predators whose attack hit each prey
    strike_room: object  # (E, M) int64: the most predators that could strike each prey where it stood (strike_room)


class Rules:
    """The constant tables of one world config at E worlds, in the arrays of ``kernels.arrays``."""

    def __init__(self, config: PursuitConfig, num_envs: int, kernels: KernelChoice, device: torch.device):
        cfg, E = config, num_envs
        self.config, self.num_envs, self.kernels = cfg, E, kernels
        self.N, self.M = N, M = cfg.num_predators, cfg.num_prey
        self.xp = xp = arrays_for(kernels.arrays, device)
        self.grid = grid = geometry.PaddedGrid(cfg.height, cfg.width,
                                               max(cfg.predator_view_radius, cfg.prey_view_radius) + 1)
        self.tables = KernelTables(cfg, grid, xp, E)
        self.predator_views = ViewTables(grid, cfg.predator_view_radius, cfg.predator_size, 1, xp, E, N)
        self.prey_views = ViewTables(grid, cfg.prey_view_radius, 1, 2, xp, E, M)
        self.joint_views = (JointViewTables([self.predator_views, self.prey_views], xp, E)
                            if kernels.views == "joint" else None)
        self.move = move_kernel(kernels.moves)
        # the view kernel, picked once here so that observe() calls one function whatever the choice
        self.team_views = self._views_joint if self.joint_views is not None else self._views_by_team
        self.streams = draws.Streams(xp)
        HW = cfg.height * cfg.width
        for stream, n in ((draws.PRIORITY, N + M), (draws.RESPAWN, HW), (draws.CELLS, HW),
                          (draws.PREDATORS_2X2, N * HW)):
            self.streams.prepare(stream, n)
        rows_cols = grid.rows_cols()
        self.rows_cols = xp.asarray(rows_cols.numpy())  # flat cell -> (row, col)
        position = rows_cols.to(torch.float32) / torch.tensor([float(cfg.height - 1), float(cfg.width - 1)])
        self.position_feature = xp.asarray(position.numpy())  # flat cell -> (row/(H-1), col/(W-1)), float32
        index = torch.where(grid.inside(), rows_cols[:, 0] * cfg.width + rows_cols[:, 1], HW)
        self.cell_index = xp.asarray(index.numpy())  # flat cell -> r*W + c (padding: HW)
        self.flat_of_cell = xp.asarray(grid.of_cells().numpy())
        self.outside = xp.asarray((~grid.inside()).numpy())
        self.one_hot = {team: xp.asarray(torch.cat([torch.eye(n), torch.zeros(1, n)]).numpy())  # row -1: none yet
                        for team, n in (("predator", NUM_PREDATOR_ACTIONS), ("prey", NUM_PREY_ACTIONS))}
        self.agent_index = {team: xp.asarray(np.broadcast_to(np.eye(n, dtype=np.float32), (E, n, n)).copy())
                            for team, n in (("predator", N), ("prey", M))}
        self.observer = None if kernels.views != "compiled" else compiled_observer(
            cfg, E, self.tables, (self.predator_views, self.prey_views),
            {team: index[0] for team, index in self.agent_index.items()}, self.one_hot, self.position_feature)
        # the room to strike each prey (the walls-count capture rule, and the step's information): the anchors of
        # the bodies that can strike a prey, and how many fit on each set of free ones (geometry)
        anchors = geometry.striking_anchors(cfg.predator_size)
        base = grid.size if cfg.predator_size > 1 else 0  # a 2x2 anchor's walls follow the 1x1 ones
        self.striking_anchor = xp.asarray(np.array([base + grid.offset(dr, dc) for dr, dc in anchors]))
        self.anchor_bit = xp.asarray(1 << np.arange(len(anchors), dtype=np.int64))
        self.capture_capacity = xp.asarray(geometry.capture_capacity_table(cfg.predator_size).numpy())
        self.k_range = xp.asarray(np.arange(1, MAX_HITS_K + 1))
        self.no_respawn = xp.full((E, M, 2), -1, xp.int64)  # respawn_pos of a step without respawns
        t = np.arange(cfg.max_steps + 1, dtype=np.float64)  # sub-steps of a step by its counter (host)
        self.substeps_at = np.maximum(1, np.floor((t + 1) * cfg.prey_speed)
                                      - np.floor(t * cfg.prey_speed)).astype(np.int64)

    def _views_by_team(self, view_source, cell, body_source):
        """(predator views, prey views) flat, one gather per team (kernels.views)."""
        xp, N = self.xp, self.N
        return (views(xp, self.predator_views, view_source, cell[:, :N], body_source),
                views(xp, self.prey_views, view_source, cell[:, N:], body_source))

    def _views_joint(self, view_source, cell, body_source):
        """The same in one gather for both teams (kernels.views_joint)."""
        flat = views_joint(self.xp, self.joint_views, view_source, cell, body_source)
        return flat[: self.joint_views.split], flat[self.joint_views.split :]

    def static_grids(self, obstacles):
        """(walls, view_source) of obstacles (E, H, W): the padded grids of what does not move, the walls
        of moves (E, L) bool ((E, 2L) with 2x2 anchors appended) and the view source [static | zeros]
        (E, 2L) uint8."""
        xp, g = self.xp, self.grid
        E = obstacles.shape[0]
        obstacle = xp.zeros((E, g.size), xp.bool_)
        obstacle[:, self.flat_of_cell] = obstacles.reshape(E, -1)
        wall = obstacle | self.outside
        if self.config.predator_size == 2:  # a 2x2 anchor is walled when any of its four cells is
            w2 = xp.copy(wall)
            w2[:, :-1] |= wall[:, 1:]
            w2[:, : -g.width] |= wall[:, g.width :]
            w2[:, : -g.width - 1] |= wall[:, g.width + 1 :]
            wall = xp.cat([wall, w2], 1)
        return wall, xp.cat([xp.astype(obstacle | self.outside, xp.uint8), xp.zeros((E, g.size), xp.uint8)], 1)

    def empty_state(self, seeds) -> WorldState:
        """A state of E worlds with seeds ``seeds`` (E,) before their first episode (start_episodes lays them out)."""
        xp, cfg, E, N, M = self.xp, self.config, self.num_envs, self.N, self.M
        obstacles = xp.zeros((E, cfg.height, cfg.width), xp.bool_)
        episode = xp.zeros(E, xp.int64)
        return WorldState(
            seeds=seeds, episode=episode, world_key=world_key(seeds, episode), step_count=xp.zeros(E, xp.int64),
            obstacles=obstacles, cell=xp.full((E, N + M), self.grid.first, xp.int64),
            prey_alive=xp.full((E, M), True, xp.bool_), predator_last_action=xp.full((E, N), -1, xp.int64),
            prey_last_action=xp.full((E, M), -1, xp.int64), predator_last_reward=xp.zeros((E, N), xp.float32),
            prey_last_reward=xp.zeros((E, M), xp.float32), **dict(zip(("walls", "view_source"),
                                                                       self.static_grids(obstacles))),
            sighting_cell=xp.full((E, M), -1, xp.int64), sighting_age=xp.zeros((E, M), xp.int64),
            cell_seen_at=xp.full((E, cfg.height * cfg.width), -1, xp.int64))


# ---------------------------------------------------------------------------- the step
def step_rules(rules: Rules, state: WorldState, actions, step_draws: StepDraws,
               hints: StepHints = NO_HINTS) -> tuple[WorldState, Outcome]:
    """One step of every world, in the rule book's order; ``actions`` (E, N+M) checked integer actions,
    predators first. Returns the state after the step (before any auto-reset) and its :class:`Outcome`."""
    xp, tables, cfg, N, E = rules.xp, rules.tables, rules.config, rules.N, rules.num_envs
    predator_actions, prey_actions = actions[:, :N], actions[:, N:]
    alive = state.prey_alive
    all_in = hints.all_alive  # every prey is in the game: less to mask

    # 1. Attacks, on the positions at the start of the step: k = distinct predators hitting each prey
    hit = attack_hits(xp, tables, state.cell[:, :N], state.cell[:, N:], predator_actions,
                      None if all_in else alive)  # (E, N, M)
    k = hit.sum(1)  # (E, M)
    # 2. Rewards, from the attack counts
    room = strike_room(rules, state)
    need = xp.clip(room, 1, cfg.capture_threshold) if cfg.capture_counts_walls else cfg.capture_threshold
    captured = k >= need if all_in else alive & (k >= need)
    predator_rewards = _predator_rewards(rules, predator_actions, hit, k, captured)
    prey_rewards = -xp.astype(k, xp.float32) + xp.astype(captured, xp.float32) * cfg.prey_capture_penalty
    hits_by_k = (k[:, :, None] == rules.k_range).sum(1)
    # 3. Captures: the captured prey leave the board before anyone moves
    prey_alive = alive & ~captured
    any_captured = True if hints.sync_free else xp.any_host(captured)
    # 4. Moves, in one-cell sub-steps
    act = actions + tables.action_base
    present = None if all_in and not any_captured else xp.cat([xp.full((E, N), True, xp.bool_), prey_alive], 1)
    cell = rules.move(xp, tables, state.cell, xp.take(tables.move_step, act),
                      xp.take(tables.is_move, act) * step_draws.wanted, step_draws.priority, present, state.walls,
                      _substeps(rules, hints))
    respawn_pos = xp.copy(rules.no_respawn)
    if cfg.respawn_prey and any_captured:
        cell, prey_alive, respawn_pos = _respawn(rules, state.obstacles, cell, prey_alive, step_draws.key, captured,
                                                 hints)
    # 5. The counter advances; the feature memory takes this step's actions and rewards
    step_count = state.step_count + 1
    truncated = step_count >= cfg.max_steps
    if cfg.respawn_prey:  # the game never ends early
        terminated = xp.full((E,), False, xp.bool_)
    else:
        terminated = ~prey_alive.any(1)
        truncated = truncated & ~terminated
    after = state._replace(step_count=step_count, cell=cell, prey_alive=prey_alive,
                           predator_last_action=predator_actions,
                           prey_last_action=prey_actions if all_in else xp.where(alive, prey_actions, -1),
                           predator_last_reward=predator_rewards, prey_last_reward=prey_rewards)
    if cfg.obs_team_sightings or cfg.obs_team_coverage:  # the team's memory takes what it sees after the moves
        after = sight(rules, after, elapsed=1)
    return after, Outcome(predator_rewards, prey_rewards, terminated, truncated, hits_by_k, captured, respawn_pos, k,
                          room)


def strike_room(rules: Rules, state: WorldState):
    """(E, M) int64: the most predators that can strike each prey where it stands (its neighbour cells inside the
    grid and clear of obstacles; for 2x2 bodies the most that fit beside it without overlapping); 0 for a prey out
    of the game. The walls-count capture rule (``capture_counts_walls``) captures on min(threshold, this) strikes."""
    xp, N = rules.xp, rules.N
    anchors = state.cell[:, N:, None] + rules.striking_anchor  # (E, M, A) flat anchors of the striking bodies
    walled = xp.take_along(state.walls, anchors.reshape(anchors.shape[0], -1), 1).reshape(anchors.shape)
    free_set = (xp.astype(~walled, xp.int64) * rules.anchor_bit).sum(-1)
    return xp.where(state.prey_alive, xp.take(rules.capture_capacity, free_set), 0)


def _predator_rewards(rules: Rules, actions, hit, k, captured):
    """(E, N) float32 reward of each predator (rule book, "Rewards")."""
    xp, cfg = rules.xp, rules.config
    if cfg.reward_mode == "graded":
        # +k for each prey it hits, where k predators hit that prey this step
        reward = xp.astype((hit * k[:, None, :]).sum(2), xp.float32)
    else:
        # capture_reward for each capture it takes part in; move_penalty for choosing a move
        reward = xp.astype((hit & captured[:, None, :]).sum(2), xp.float32) * cfg.capture_reward
        reward = reward + xp.astype(xp.take(rules.tables.predator_is_move, actions), xp.float32) * cfg.move_penalty
    if cfg.attack_miss_penalty != 0.0:  # both modes: an attack that hits no prey
        reward = reward + xp.astype((actions >= 9) & ~hit.any(2), xp.float32) * cfg.attack_miss_penalty
    return reward


def _substeps(rules: Rules, hints: StepHints) -> int:
    """Movement sub-steps this step: the most cells any prey may cover (1 for predators)."""
    if hints.steps is None:
        return max(1, math.ceil(rules.config.prey_speed))
    if hints.uniform:
        return int(rules.substeps_at[hints.most])
    return int(rules.substeps_at[hints.steps].max())


def _respawn(rules: Rules, obstacles, cell, prey_alive, key, captured, hints: StepHints):
    """Each captured prey put on a distinct uniformly random free cell (end of the step): the new cells,
    prey_alive, and (E, M, 2) the cells taken, -1 for the prey not respawned."""
    xp, E, N, cfg = rules.xp, rules.num_envs, rules.N, rules.config
    HW = cfg.height * cfg.width
    rows = xp.arange(E) if hints.sync_free else xp.asarray(np.nonzero(host_array(captured.any(1)))[0])
    part, alive = cell[rows], prey_alive[rows]
    occupied = xp.cat([obstacles[rows].reshape(-1, HW), xp.zeros((len(rows), 1), xp.bool_)], 1)
    world = xp.arange(len(rows))[:, None]
    occupied[world, xp.take(rules.cell_index, (part[:, :N, None] + rules.tables.body_cells).reshape(len(rows), -1))] = True
    occupied[world, xp.where(alive, xp.take(rules.cell_index, part[:, N:]), HW)] = True
    new = draws.respawn_cells(xp, rules.streams, key[rows], occupied[:, :HW], captured[rows])
    caught = captured[rows]
    part[:, N:] = xp.where(caught, xp.take(rules.flat_of_cell, new), part[:, N:])
    cell = xp.copy(cell)
    cell[rows] = part
    pos = xp.full((E, rules.M, 2), -1, xp.int64)
    pos[rows] = xp.where(caught[:, :, None], xp.stack([new // cfg.width, new % cfg.width], 2), -1)
    return cell, prey_alive | captured, pos


# ---------------------------------------------------------------------------- episodes
def start_episodes(rules: Rules, state: WorldState, mask, rows=None) -> WorldState:
    """``state`` with new episodes in the worlds of ``mask`` (E,) bool: the next episode index, a new layout,
    the counter at 0 and the feature memory cleared. ``rows``: those worlds as host indices, or None (then
    the layout is drawn for every world and taken where mask holds: no host read)."""
    xp, cfg, E = rules.xp, rules.config, rules.num_envs
    episode = state.episode + mask
    key = xp.where(mask, world_key(state.seeds, episode), state.world_key)
    idx = xp.arange(E) if rows is None else xp.asarray(rows, xp.int64)
    laid, predators, prey = draws.placement(xp, rules.streams, step_key(key[idx], 0), cfg, len(idx))
    laid = laid.reshape(-1, cfg.height, cfg.width)
    cells = xp.take(rules.flat_of_cell, xp.cat([predators, prey], 1))
    if rows is None:
        obstacles = xp.where(mask[:, None, None], laid, state.obstacles)
        cell = xp.where(mask[:, None], cells, state.cell)
    else:
        obstacles, cell = xp.copy(state.obstacles), xp.copy(state.cell)
        obstacles[idx] = laid
        cell[idx] = cells
    return _laid_out(rules, state, mask, episode, key, obstacles, cell)


def _laid_out(rules: Rules, state: WorldState, mask, episode, key, obstacles, cell) -> WorldState:
    """The state of the new layouts: counters, the prey back in the game, the static grids, no feature memory."""
    xp, m = rules.xp, mask[:, None]
    walls, view_source = rules.static_grids(obstacles)
    laid = state._replace(
        episode=episode, world_key=key, step_count=xp.where(mask, 0, state.step_count), obstacles=obstacles,
        cell=cell, prey_alive=state.prey_alive | m, walls=walls, view_source=view_source,
        predator_last_action=xp.where(m, -1, state.predator_last_action),
        prey_last_action=xp.where(m, -1, state.prey_last_action),
        predator_last_reward=xp.where(m, 0.0, state.predator_last_reward),
        prey_last_reward=xp.where(m, 0.0, state.prey_last_reward))
    if rules.config.obs_team_sightings or rules.config.obs_team_coverage:  # what the team sees at its first state
        laid = sight(rules, forget(rules, laid, mask), elapsed=0)
    return laid


# ---------------------------------------------------------------------------- reading a state
def observe(rules: Rules, state: WorldState, hints: StepHints = NO_HINTS) -> Observations:
    """Both teams' observations of ``state`` (arrays of the world's kind)."""
    xp, N, M, E, L = rules.xp, rules.N, rules.M, rules.num_envs, rules.grid.size
    last_action = {"predator": state.predator_last_action, "prey": state.prey_last_action}
    last_reward = {"predator": state.predator_last_reward, "prey": state.prey_last_reward}
    if rules.observer is not None:  # the same, in one compiled call (compiled.py)
        seen = Observations(*rules.observer.observe(state.cell, state.prey_alive, state.view_source,
                                                    last_action, last_reward))
        return _with_sightings(rules, state, seen)
    predators, prey = state.cell[:, :N], state.cell[:, N:]
    alive = state.prey_alive
    # every body cell as channel base + flat cell (kernels.ViewTables); prey out of the game go nowhere
    tables = rules.tables
    body_source = state.cell[:, tables.body_agent] + tables.body_source_offset  # (E, J)
    if not hints.all_alive:
        body_source[:, -M:] = xp.where(alive, body_source[:, -M:], 5 * L)
    predator_window, prey_window = rules.predator_views.window, rules.prey_views.window
    predator_view, prey_view = rules.team_views(state.view_source, state.cell, body_source)
    predator_view = predator_view.reshape(E, N, 4, predator_window, predator_window)
    prey_view = prey_view.reshape(E, M, -1)
    predator_features = _features(rules, "predator", predators, last_action, last_reward)
    prey_features = _features(rules, "prey", prey, last_action, last_reward)
    if not hints.all_alive:  # prey out of the game see nothing and have all-zero features
        prey_view = prey_view * alive[:, :, None]
        prey_features = prey_features * alive[:, :, None]
    prey_view = prey_view.reshape(E, M, 4, prey_window, prey_window)
    return _with_sightings(rules, state, Observations(predator_view, predator_features, prey_view, prey_features))


def _with_sightings(rules: Rules, state: WorldState, obs: Observations) -> Observations:
    """``obs`` with what the team has seen after each predator's features: its sightings of the prey
    (obs_team_sightings), then its coverage map (obs_team_coverage) (sightings.py)."""
    cfg = rules.config
    parts = ([sighting_features(rules, state)] if cfg.obs_team_sightings else []) + (
        [coverage_features(rules, state)] if cfg.obs_team_coverage else [])
    if not parts:
        return obs
    return obs._replace(predator_features=rules.xp.cat([obs.predator_features, *parts], 2))


def _features(rules: Rules, team: str, cells, last_action, last_reward):
    """(E, n, F) float32: [one-hot index in team | one-hot last action | last reward | position]."""
    cfg, xp = rules.config, rules.xp
    parts = [rules.agent_index[team]] if cfg.obs_agent_index else []
    if cfg.obs_last_action:
        parts.append(xp.rows(rules.one_hot[team], last_action[team]))
    if cfg.obs_last_reward:
        parts.append(last_reward[team][:, :, None])
    if cfg.obs_position:
        parts.append(xp.rows(rules.position_feature, cells))
    return xp.cat(parts, 2) if parts else xp.zeros((rules.num_envs, cells.shape[1], 0), xp.float32)


def global_map(rules: Rules, state: WorldState):
    """The global map of every world (the global-state observation): (E, 3, H, W) uint8, channels obstacle,
    predator body cells, prey in the game."""
    xp, E, cfg, N = rules.xp, rules.num_envs, rules.config, rules.N
    HW = cfg.height * cfg.width
    st = xp.zeros((E, 3, HW + 1), xp.uint8)  # + a sink cell for prey out of the game
    st[:, 0, :HW] = xp.astype(state.obstacles.reshape(E, HW), xp.uint8)
    world = xp.arange(E)[:, None]
    st[world, 1, xp.take(rules.cell_index, (state.cell[:, :N, None] + rules.tables.body_cells).reshape(E, -1))] = 1
    st[world, 2, xp.where(state.prey_alive, xp.take(rules.cell_index, state.cell[:, N:]), HW)] = 1
    return xp.copy(st[:, :, :HW]).reshape(E, 3, cfg.height, cfg.width)
