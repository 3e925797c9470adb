"""A slow, plain-Python statement of the pursuit world's rule book, for one world.

This module is the *reference* against which the batched torch world
(:class:`pursuit_marl.env.PursuitEnv`) is tested. It is written independently of
that implementation, directly from docs/environment.md, and favours clarity
over speed: plain lists, tuples and ints, explicit loops, no torch and no
vectorisation. numpy is used only to pack the observations into arrays at the
end, in the batched env's layout (docs/env-api.md) so that the two can be
compared element by element.

The reference has no random generator of its own: everything random in a step
(the priority permutation and where captured prey reappear) is passed in, so a
test can feed it the draws the batched env exposes in ``res.info.draws``.

One step, in the rule book's order:

1. attacks, on the positions at the start of the step;
2. rewards, from the number k of distinct predators hitting each prey;
3. capture (k >= capture_threshold, or under the walls-count rule the strikes
   that fit where the prey stands): the prey is taken off the grid before the
   moves; with respawn it is put back at the end of the step on the given cell,
   without respawn it has left the game;
4. moves, in sub-steps of one cell (see :meth:`ReferenceWorld._move`);
5. the step counter advances; terminated / truncated; observations.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field
from typing import NamedTuple, Optional, Sequence

import numpy as np

from .reference_memory import TeamMemory
from .config import (
    DIRECTIONS,
    MAX_HITS_K,
    NUM_CHANNELS,
    NUM_PREDATOR_ACTIONS,
    NUM_PREY_ACTIONS,
    PursuitConfig,
)

Cell = tuple[int, int]

STAY = 0
FIRST_MOVE, LAST_MOVE = 1, 8
FIRST_ATTACK, LAST_ATTACK = 9, 16


# ---------------------------------------------------------------------- geometry
def body_cells(top_left: Cell, size: int) -> list[Cell]:
    """The cells covered by a square body of side ``size`` whose top-left cell is ``top_left``."""
    r, c = top_left
    return [(r + dr, c + dc) for dr in range(size) for dc in range(size)]


def attack_cells(top_left: Cell, size: int, direction: int) -> list[Cell]:
    """Cells adjacent to the body on side ``direction`` (0..7 = N, NE, E, SE, S, SW, W, NW).

    1x1 body at (r, c): the one neighbouring cell in that direction.
    2x2 body with top-left (r, c): N (r-1,c),(r-1,c+1); E (r,c+2),(r+1,c+2);
    S (r+2,c),(r+2,c+1); W (r,c-1),(r+1,c-1); NE (r-1,c+2); SE (r+2,c+2);
    SW (r+2,c-1); NW (r-1,c-1).
    """
    r, c = top_left
    if size == 1:
        dr, dc = DIRECTIONS[direction]
        return [(r + dr, c + dc)]
    if size != 2:
        raise ValueError(f"body size must be 1 or 2, got {size}")
    table = {
        0: [(r - 1, c), (r - 1, c + 1)],  # N
        1: [(r - 1, c + 2)],  # NE
        2: [(r, c + 2), (r + 1, c + 2)],  # E
        3: [(r + 2, c + 2)],  # SE
        4: [(r + 2, c), (r + 2, c + 1)],  # S
        5: [(r + 2, c - 1)],  # SW
        6: [(r, c - 1), (r + 1, c - 1)],  # W
        7: [(r - 1, c - 1)],  # NW
    }
    return table[direction]


@functools.lru_cache(maxsize=None)
def _most_apart(size: int, top_lefts: tuple[Cell, ...]) -> int:
    """The largest number of the bodies at ``top_lefts`` that overlap nowhere (every set tried, largest first)."""
    bodies = [set(body_cells(t, size)) for t in top_lefts]
    for n in range(len(bodies), 0, -1):
        if any(all(not (a & b) for a, b in itertools.combinations(chosen, 2))
               for chosen in itertools.combinations(bodies, n)):
            return n
    return 0


def prey_steps_wanted(step: int, speed: float) -> int:
    """Cells a moving prey tries to cover on step ``step`` (the counter before the step)."""
    return math.floor((step + 1) * speed) - math.floor(step * speed)


def _is_none_cell(cell) -> bool:
    if cell is None:
        return True
    r, c = int(cell[0]), int(cell[1])
    return r < 0 and c < 0


# ---------------------------------------------------------------------- results
class ReferenceObs(NamedTuple):
    """Observations of one world, in the batched layout without the leading E axis."""

    predator_view: np.ndarray  # (N, 4, h, w) uint8
    predator_features: np.ndarray  # (N, F) float32
    prey_view: np.ndarray  # (M, 4, hp, wp) uint8
    prey_features: np.ndarray  # (M, Fp) float32


@dataclass
class ReferenceStep:
    """What one reference step produced."""

    predator_rewards: list[float]
    prey_rewards: list[float]
    terminated: bool
    truncated: bool
    hits_by_k: list[int]  # hits_by_k[k-1] = number of prey hit by exactly k predators, k = 1..8
    captures: int
    obs: ReferenceObs
    # Diagnostics (not part of the batched API; tests use them to avoid vacuous passes).
    hits: list[int] = field(default_factory=list)  # k of each prey this step
    captured: list[bool] = field(default_factory=list)
    blocked: int = 0  # number of failed move claims this step
    moved_cells: int = 0  # number of successful one-cell moves this step


# ---------------------------------------------------------------------- the world
class ReferenceWorld(TeamMemory):
    """One pursuit world, stated step by step from the rule book.

    Parameters
    ----------
    config:
        The :class:`PursuitConfig`.
    obstacles:
        The obstacle cells: an iterable of (row, col), or an H x W boolean array.
    predator_pos:
        Top-left cell of each predator's body, a list of N (row, col).
    prey_pos:
        Cell of each prey, a list of M (row, col).
    prey_alive:
        Which prey are in the game (default: all). Positions of prey not alive are ignored.
    step_count:
        Steps already taken in the episode (default 0, a fresh episode).
    """

    def __init__(
        self,
        config: PursuitConfig,
        obstacles,
        predator_pos: Sequence[Cell],
        prey_pos: Sequence[Cell],
        prey_alive: Optional[Sequence[bool]] = None,
        step_count: int = 0,
    ) -> None:
        self.cfg = config
        self.H = config.height
        self.W = config.width
        self.N = config.num_predators
        self.M = config.num_prey
        self.size = config.predator_size

        self.obstacles: set[Cell] = set()
        if hasattr(obstacles, "shape") and len(obstacles.shape) == 2:
            grid = np.asarray(obstacles)
            assert grid.shape == (self.H, self.W), f"obstacle grid shape {grid.shape} != {(self.H, self.W)}"
            for r in range(self.H):
                for c in range(self.W):
                    if bool(grid[r, c]):
                        self.obstacles.add((r, c))
        else:
            for cell in obstacles:
                self.obstacles.add((int(cell[0]), int(cell[1])))

        self.predator_pos: list[Cell] = [(int(p[0]), int(p[1])) for p in predator_pos]
        self.prey_pos: list[Cell] = [(int(p[0]), int(p[1])) for p in prey_pos]
        assert len(self.predator_pos) == self.N, "one position per predator"
        assert len(self.prey_pos) == self.M, "one position per prey"
        if prey_alive is None:
            self.prey_alive = [True] * self.M
        else:
            self.prey_alive = [bool(a) for a in prey_alive]
            assert len(self.prey_alive) == self.M
        self.step_count = int(step_count)
        # Diagnostics over the world's lifetime (tests use them to make sure a rule was exercised):
        # claims lost to a higher-priority claim, and those where every such claim failed itself.
        self.stats = {"priority_losses": 0, "losses_to_failed_claims": 0}

        # Feature memory: None = nothing yet (after reset the one-hot is all zeros, reward 0).
        self.last_predator_action: list[Optional[int]] = [None] * self.N
        self.last_prey_action: list[Optional[int]] = [None] * self.M
        self.last_predator_reward: list[float] = [0.0] * self.N
        self.last_prey_reward: list[float] = [0.0] * self.M
        # Team sightings (obs_team_sightings): per prey, (cell, steps since) of the team's last sighting, or None.
        self.sightings: list[Optional[tuple[Cell, int]]] = [None] * self.M
        # Team coverage (obs_team_coverage): the step at which the team last saw each cell (absent: not yet).
        self.cell_seen_at: dict[Cell, int] = {}

        self._check_state()
        self._sight(elapsed=0)

    # ------------------------------------------------------------------ state helpers
    def inside(self, cell: Cell) -> bool:
        r, c = cell
        return 0 <= r < self.H and 0 <= c < self.W

    def predator_cells(self, i: int) -> list[Cell]:
        return body_cells(self.predator_pos[i], self.size)

    def occupancy(self) -> dict[Cell, tuple[str, int]]:
        """Map of every cell covered by a body to its owner ('predator', i) or ('prey', j)."""
        owner: dict[Cell, tuple[str, int]] = {}
        for i in range(self.N):
            for cell in self.predator_cells(i):
                owner[cell] = ("predator", i)
        for j in range(self.M):
            if self.prey_alive[j]:
                owner[self.prey_pos[j]] = ("prey", j)
        return owner

    def _check_state(self) -> None:
        """Assert that every body is inside the grid, off obstacles, and that no two overlap."""
        seen: dict[Cell, tuple[str, int]] = {}
        bodies = [(("predator", i), self.predator_cells(i)) for i in range(self.N)]
        bodies += [(("prey", j), [self.prey_pos[j]]) for j in range(self.M) if self.prey_alive[j]]
        for who, cells in bodies:
            for cell in cells:
                assert self.inside(cell), f"{who} covers {cell}, outside the {self.H}x{self.W} grid"
                assert cell not in self.obstacles, f"{who} covers obstacle cell {cell}"
                assert cell not in seen, f"{who} and {seen[cell]} both cover {cell}"
                seen[cell] = who

    # ------------------------------------------------------------------ one step
    def step(
        self,
        predator_actions: Sequence[int],
        prey_actions: Sequence[int],
        priority: Sequence[int],
        respawn_pos: Optional[Sequence] = None,
    ) -> ReferenceStep:
        N, M = self.N, self.M
        predator_actions = [int(a) for a in predator_actions]
        prey_actions = [int(a) for a in prey_actions]
        priority = [int(p) for p in priority]
        if respawn_pos is None:
            respawn_pos = [None] * M
        self._check_step_input(predator_actions, prey_actions, priority, respawn_pos)
        t = self.step_count

        # 1. Attacks, on the positions at the start of the step.
        hit_by_predator = self._attacks(predator_actions)  # prey hit by each predator
        k = [sum(j in hit for hit in hit_by_predator) for j in range(M)]
        captured = [self.prey_alive[j] and k[j] >= self.strikes_to_capture(j) for j in range(M)]

        # 2. Rewards.
        predator_rewards = [self._predator_reward(predator_actions[i], hit_by_predator[i], k, captured)
                            for i in range(N)]
        prey_rewards = [-float(k[j]) + (self.cfg.prey_capture_penalty if captured[j] else 0.0) for j in range(M)]
        hits_by_k = [sum(1 for j in range(M) if k[j] == kk) for kk in range(1, MAX_HITS_K + 1)]

        # 3. Capture: captured prey are off the grid from now on (they do not block the moves).
        for j in range(M):
            if captured[j]:
                self.prey_alive[j] = False

        # 4. Moves; then the captured prey come back at the end of the step, onto the given cells.
        blocked, moved_cells = self._move(predator_actions, prey_actions, priority, t)
        self._respawn(captured, respawn_pos)

        # Feature memory for the next observation.
        self.last_predator_action = list(predator_actions)
        self.last_prey_action = list(prey_actions)
        self.last_predator_reward = list(predator_rewards)
        self.last_prey_reward = list(prey_rewards)

        # 5. The step counter advances; episode end; the team remembers what it sees after the moves.
        self.step_count += 1
        self._sight(elapsed=1)
        terminated = (not self.cfg.respawn_prey) and not any(self.prey_alive)
        truncated = (self.step_count == self.cfg.max_steps) and not terminated

        self._check_state()
        return ReferenceStep(predator_rewards=predator_rewards, prey_rewards=prey_rewards, terminated=terminated,
                             truncated=truncated, hits_by_k=hits_by_k, captures=sum(captured), obs=self.observe(),
                             hits=k, captured=captured, blocked=blocked, moved_cells=moved_cells)

    def _check_step_input(self, predator_actions, prey_actions, priority, respawn_pos) -> None:
        N, M = self.N, self.M
        assert len(predator_actions) == N and len(prey_actions) == M
        assert sorted(priority) == list(range(N + M)), f"priority must be a permutation of 0..{N + M - 1}"
        assert len(respawn_pos) == M
        for a in predator_actions:
            assert 0 <= a < NUM_PREDATOR_ACTIONS, f"predator action {a} out of range"
        for a in prey_actions:
            assert 0 <= a < NUM_PREY_ACTIONS, f"prey action {a} out of range"

    def _attacks(self, predator_actions: list[int]) -> list[list[int]]:
        """For each predator, the prey its attack hits (none unless it attacks)."""
        hit_by_predator: list[list[int]] = [[] for _ in range(self.N)]
        for i, a in enumerate(predator_actions):
            if FIRST_ATTACK <= a <= LAST_ATTACK:
                cells = attack_cells(self.predator_pos[i], self.size, a - FIRST_ATTACK)
                hit_by_predator[i] = [j for j in range(self.M) if self.prey_alive[j] and self.prey_pos[j] in cells]
        return hit_by_predator

    def strikes_to_capture(self, j: int) -> int:
        """The strikes that capture prey j where it stands: capture_threshold, or under the walls-count rule
        (capture_counts_walls) min(capture_threshold, the most predators that can strike it there), at least 1."""
        cfg = self.cfg
        if not cfg.capture_counts_walls:
            return cfg.capture_threshold
        return max(1, min(cfg.capture_threshold, self.most_strikers(self.prey_pos[j])))

    def most_strikers(self, cell: Cell) -> int:
        """The most predator bodies that fit at once, inside the grid, off obstacles and without overlapping,
        with ``cell`` on their attack ring (found by trying every set of such bodies: slow, and plain)."""
        s = self.size
        fitting = []  # the top-left cells, relative to ``cell``, of the bodies that fit and can strike it
        for r in range(cell[0] - s, cell[0] + 2):
            for c in range(cell[1] - s, cell[1] + 2):
                ring = {x for d in range(8) for x in attack_cells((r, c), s, d)}
                if cell in ring and all(self.inside(x) and x not in self.obstacles for x in body_cells((r, c), s)):
                    fitting.append((r - cell[0], c - cell[1]))
        return _most_apart(s, tuple(fitting))

    def _predator_reward(self, action: int, hit: list[int], k: list[int], captured: list[bool]) -> float:
        cfg = self.cfg
        reward = 0.0
        if cfg.reward_mode == "graded":
            for j in hit:
                reward += k[j]
        else:  # sparse
            for j in hit:
                if captured[j]:
                    reward += cfg.capture_reward
            if FIRST_MOVE <= action <= LAST_MOVE:
                reward += cfg.move_penalty
        if FIRST_ATTACK <= action <= LAST_ATTACK and not hit:
            reward += cfg.attack_miss_penalty
        return reward

    def _respawn(self, captured: list[bool], respawn_pos: Sequence) -> None:
        for j, given in enumerate(respawn_pos):
            if captured[j] and self.cfg.respawn_prey:
                assert not _is_none_cell(given), f"captured prey {j} needs a respawn cell"
                cell = (int(given[0]), int(given[1]))
                assert self.inside(cell), f"respawn cell {cell} of prey {j} is outside the grid"
                assert cell not in self.obstacles, f"respawn cell {cell} of prey {j} is an obstacle"
                assert cell not in self.occupancy(), f"respawn cell {cell} of prey {j} is covered by a body"
                self.prey_pos[j] = cell
                self.prey_alive[j] = True
            else:
                assert _is_none_cell(given), f"prey {j} was not respawned but got respawn cell {given}"

    def _move(
        self, predator_actions: list[int], prey_actions: list[int], priority: list[int], t: int
    ) -> tuple[int, int]:
        """Resolve the moves in sub-steps of one cell; returns (failed claims, successful one-cell moves).

        Agents are indexed 0..N-1 (predators) and N..N+M-1 (prey), as in ``priority``.
        In each sub-step every agent that still wants to move claims the cells its body
        would cover after moving one cell. A claim succeeds iff every claimed cell is
        inside the grid, not an obstacle, not covered by another agent at the start of
        the sub-step, and not also claimed in this sub-step by an agent of higher
        priority (any claim of a higher-priority agent counts, successful or not).
        A failed claimer stays and stops moving for the rest of the step; successful
        claimers all move at once and go on if they want more cells.
        """
        N = self.N
        wanted, direction = self._wanted_moves(predator_actions, prey_actions, t)
        blocked = 0
        moved_cells = 0
        while any(w > 0 for w in wanted):
            owner = {cell: (i if team == "predator" else N + i) for cell, (team, i) in self.occupancy().items()}
            claims, new_top_left = self._claims(wanted, direction)
            succeeded = {agent: self._claim_succeeds(agent, cells, claims, owner, priority)
                         for agent, cells in claims.items()}
            self._count_priority_losses(claims, succeeded, owner, priority)
            for agent in claims:  # applied all at once
                if succeeded[agent]:
                    if agent < N:
                        self.predator_pos[agent] = new_top_left[agent]
                    else:
                        self.prey_pos[agent - N] = new_top_left[agent]
                    wanted[agent] -= 1
                    moved_cells += 1
                else:
                    wanted[agent] = 0
                    blocked += 1
        return blocked, moved_cells

    def _wanted_moves(self, predator_actions: list[int], prey_actions: list[int], t: int):
        """(cells each agent wants to cover this step, its direction): predators 1, moving prey by their speed."""
        N, M = self.N, self.M
        wanted = [0] * (N + M)
        direction: list[Optional[tuple[int, int]]] = [None] * (N + M)
        for i in range(N):
            a = predator_actions[i]
            if FIRST_MOVE <= a <= LAST_MOVE:
                wanted[i] = 1
                direction[i] = DIRECTIONS[a - FIRST_MOVE]
        for j in range(M):
            a = prey_actions[j]
            if self.prey_alive[j] and FIRST_MOVE <= a <= LAST_MOVE:
                wanted[N + j] = prey_steps_wanted(t, self.cfg.prey_speed)
                direction[N + j] = DIRECTIONS[a - FIRST_MOVE]
        return wanted, direction

    def _claims(self, wanted: list[int], direction: list) -> tuple[dict[int, list[Cell]], dict[int, Cell]]:
        """Every agent still moving claims the cells of its body after one cell of movement: (claims, new top-left)."""
        N = self.N
        claims: dict[int, list[Cell]] = {}
        new_top_left: dict[int, Cell] = {}
        for agent in range(N + self.M):
            if wanted[agent] <= 0:
                continue
            dr, dc = direction[agent]
            r, c = self.predator_pos[agent] if agent < N else self.prey_pos[agent - N]
            new_top_left[agent] = (r + dr, c + dc)
            claims[agent] = body_cells((r + dr, c + dc), self.size if agent < N else 1)
        return claims, new_top_left

    def _claim_succeeds(self, agent: int, cells: list[Cell], claims: dict[int, list[Cell]], owner: dict[Cell, int],
                        priority: list[int]) -> bool:
        """A claim against the state at the start of the sub-step and the claims of higher priority."""
        for cell in cells:
            if not self.inside(cell) or cell in self.obstacles:
                return False
            if cell in owner and owner[cell] != agent:
                return False
            if any(other != agent and priority[other] > priority[agent] and cell in other_cells
                   for other, other_cells in claims.items()):
                return False
        return True

    def _count_priority_losses(self, claims, succeeded, owner, priority) -> None:
        """Diagnostics only: claims that failed *only* because of higher-priority claims, and among
        them those where every such higher-priority claim failed as well."""
        for agent, cells in claims.items():
            if succeeded[agent]:
                continue
            free = all(
                self.inside(cell) and cell not in self.obstacles and owner.get(cell, agent) == agent
                for cell in cells
            )
            if not free:
                continue
            winners = [
                other
                for other, other_cells in claims.items()
                if other != agent and priority[other] > priority[agent] and any(c in other_cells for c in cells)
            ]
            self.stats["priority_losses"] += 1
            if not any(succeeded[w] for w in winners):
                self.stats["losses_to_failed_claims"] += 1

    # ------------------------------------------------------------------ observations
    def _view(self, top_left: Cell, size: int, radius: int, self_key: tuple[str, int],
              owner: dict[Cell, tuple[str, int]]) -> np.ndarray:
        """The (4, win, win) view of the agent ``self_key`` whose body has top-left ``top_left``;
        ``owner`` is :meth:`occupancy` (computed once for all the views of a step)."""
        win = 2 * radius + size
        view = np.zeros((NUM_CHANNELS, win, win), dtype=np.uint8)
        r0 = top_left[0] - radius
        c0 = top_left[1] - radius
        for a in range(win):
            for b in range(win):
                # Euclidean distance from the body's centre to the cell's centre, in half cells so
                # that it stays in integers: body centre (r + (size-1)/2, c + (size-1)/2).
                dr2 = 2 * a - (2 * radius + size - 1)
                dc2 = 2 * b - (2 * radius + size - 1)
                if dr2 * dr2 + dc2 * dc2 > 4 * radius * radius:
                    continue  # masked: every channel stays 0
                view[3, a, b] = 1
                cell = (r0 + a, c0 + b)
                if not self.inside(cell) or cell in self.obstacles:
                    view[0, a, b] = 1
                who = owner.get(cell)
                if who is None or who == self_key:
                    continue
                if who[0] == "predator":
                    view[1, a, b] = 1  # predators' channel 1: other predators; prey's: predators
                else:
                    view[2, a, b] = 1  # predators' channel 2: prey; prey's: other prey
        return view

    def _features(self, team: str, index: int, coverage: list[float]) -> np.ndarray:
        """``coverage``: the team's coverage map (the same for every predator, so computed once per observation)."""
        cfg = self.cfg
        if team == "predator":
            count, actions = self.N, NUM_PREDATOR_ACTIONS
            last_action = self.last_predator_action[index]
            last_reward = self.last_predator_reward[index]
            r, c = self.predator_pos[index]
        else:
            count, actions = self.M, NUM_PREY_ACTIONS
            last_action = self.last_prey_action[index]
            last_reward = self.last_prey_reward[index]
            r, c = self.prey_pos[index]
        parts: list[float] = []
        if cfg.obs_agent_index:
            parts += [1.0 if n == index else 0.0 for n in range(count)]
        if cfg.obs_last_action:
            parts += [1.0 if last_action is not None and n == last_action else 0.0 for n in range(actions)]
        if cfg.obs_last_reward:
            parts.append(float(last_reward))
        if cfg.obs_position:
            parts.append(r / (self.H - 1))
            parts.append(c / (self.W - 1))
        if team == "predator" and cfg.obs_team_sightings:
            parts += self._sighting_features(index)
        if team == "predator" and cfg.obs_team_coverage:
            parts += coverage
        out = np.array(parts, dtype=np.float32)
        assert out.shape == (cfg.feature_size(team),)
        return out

    def observe(self) -> ReferenceObs:
        cfg = self.cfg
        predator_window, prey_window = cfg.predator_window, cfg.prey_window
        predator_view = np.zeros((self.N, NUM_CHANNELS, predator_window, predator_window), dtype=np.uint8)
        predator_features = np.zeros((self.N, cfg.feature_size("predator")), dtype=np.float32)
        prey_view = np.zeros((self.M, NUM_CHANNELS, prey_window, prey_window), dtype=np.uint8)
        prey_features = np.zeros((self.M, cfg.feature_size("prey")), dtype=np.float32)
        owner = self.occupancy()
        coverage = self._coverage_features() if cfg.obs_team_coverage else []
        for i in range(self.N):
            predator_view[i] = self._view(self.predator_pos[i], self.size, cfg.predator_view_radius, ("predator", i),
                                          owner)
            predator_features[i] = self._features("predator", i, coverage)
        for j in range(self.M):
            if not self.prey_alive[j]:
                continue  # left the game: all-zero view and features
            prey_view[j] = self._view(self.prey_pos[j], 1, cfg.prey_view_radius, ("prey", j), owner)
            prey_features[j] = self._features("prey", j, coverage)
        return ReferenceObs(predator_view, predator_features, prey_view, prey_features)

    def global_map(self) -> np.ndarray:
        """The global map, (3, H, W) uint8: obstacles, predators' body cells, alive prey."""
        grid = np.zeros((3, self.H, self.W), dtype=np.uint8)
        for r, c in self.obstacles:
            grid[0, r, c] = 1
        for i in range(self.N):
            for r, c in self.predator_cells(i):
                grid[1, r, c] = 1
        for j in range(self.M):
            if self.prey_alive[j]:
                r, c = self.prey_pos[j]
                grid[2, r, c] = 1
        return grid


def alive_prey_positions(world: ReferenceWorld) -> list[Optional[Cell]]:
    """Prey cells, None for prey that have left the game."""
    return [world.prey_pos[j] if world.prey_alive[j] else None for j in range(world.M)]


__all__ = [
    "ReferenceWorld",
    "ReferenceStep",
    "ReferenceObs",
    "attack_cells",
    "body_cells",
    "prey_steps_wanted",
    "alive_prey_positions",
]
