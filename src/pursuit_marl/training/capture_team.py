"""The scripted capture team (beyond the paper): predators that drive a prey to a wall or a corner, close in,
and strike together only when the strike captures. The reference a learned team must beat at capturing.

The greedy team strikes whenever a prey is beside it, so it never waits for the others and captures almost
never (0.007 prey a game on paper-15x15-4v1). This team plays to capture, by the capture rule of its world:

- **what it knows** (``capture``): where its predators are (each knows its own position), the prey any of
  them sees now (within the view radius) and, for a prey out of sight, where the team saw it last; the
  obstacles it has seen this episode. ``capture-global`` knows where every prey is at every step (the
  global state), and the whole obstacle map: a separately named variant, for reference only;
- **groups**: the predators split into groups of ``capture_threshold`` (8 predators and 2 prey: two
  groups of 4), group g hunting prey g while the team knows where it is, else the nearest known prey;
- **slots**: the cells (for 2x2 bodies, the top-left cells) from which a predator can strike the target; each
  predator of the group takes one, nearest first, and moves toward it (8-neighbour distance, ties to the
  straight line, then at random), around the bodies and the obstacles beside it. A fleeing prey runs from
  the group and ends against a wall or in a corner;
- **striking**: the predators on the target's slots strike together when there are enough of them to capture
  it where it stands (``capture_threshold``; under the walls-count rule min(threshold, the room beside it)),
  and otherwise hold their cells, blocking its way;
- **the trap door** (the paper's rule): a prey where fewer than ``capture_threshold`` can strike (a corner)
  can never be captured there. The group then takes the slots around a neighbouring cell x of the prey
  where a capture is possible (not the prey's own cell, nor x), leaving x open: those slots also block the
  prey's other ways out, and when the prey steps into x, enough predators stand beside it to capture it;
- **search**: with no prey known, each predator walks to a random cell of the grid, and draws another
  when it gets there.

All of it is batched over the worlds (E, N) with no Python loop over worlds or predators, and every random
choice is drawn from the world's own generator (``env.uniform``), so its games are as reproducible as the
world.
"""

from __future__ import annotations

import torch

from ..env import PursuitConfig, geometry
from .teams import ScriptedTeam, Team

VARIANTS = ("capture", "capture-global")
#: every scripted predator team a command accepts (--predators)
SCRIPTED_PREDATORS = ("greedy", "random", *VARIANTS)
_STREAM = 3  # the team's draws (env.uniform streams 1 and 2 are the scripted predators' and prey's)
_FAR = 10 ** 6
FIRST_ATTACK = 9  # the first attack action (after stay and the 8 moves)
SEARCH_HORIZON = 60  # steps after which a cell the team has not seen counts as unseen


class CaptureTeam(Team):
    """The scripted capture team (see the module docstring); ``name`` 'capture' or 'capture-global'."""

    side = "predator"

    def __init__(self, name: str, world: PursuitConfig):
        if name not in VARIANTS:
            raise ValueError(f"unknown capture team {name!r}; choose one of: {', '.join(VARIANTS)}")
        self.name, self.world = name, world
        self.omniscient = name == "capture-global"
        s = world.predator_size
        self.anchors = torch.tensor(geometry.striking_anchors(s), dtype=torch.int64)  # (A, 2) from the prey
        # the attack that strikes the prey from each anchor: the direction whose attack cells hold the prey
        attack = geometry.attack_offsets(s)  # (8, 2, 2) from the top-left cell
        self.strike = torch.tensor([next(d for d in range(8) if any((-a).tolist() == c for c in attack[d].tolist()))
                                    for a in self.anchors], dtype=torch.int64)
        self.capacity = geometry.capture_capacity_table(s)
        self.groups = max(1, min(world.num_prey, world.num_predators // world.capture_threshold))
        rows, cols = torch.meshgrid(torch.arange(world.height), torch.arange(world.width), indexing="ij")
        self.cells = torch.stack([rows.reshape(-1), cols.reshape(-1)], -1)  # (HW, 2) every cell of the grid
        self.sectors = self._sectors()  # (N, HW) each predator's part of the grid to search
        self.memory: dict[str, torch.Tensor] | None = None

    def describe(self):
        return {"side": self.side, "scripted": self.name}

    # ------------------------------------------------------------------ what the team knows
    def _remember(self, env) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(known (E, M) bool, prey cell (E, M, 2), known obstacles (E, H, W) bool), after this step's look."""
        cfg, E = self.world, env.num_envs
        prey, alive = env.prey_pos, env.prey_alive
        obstacles = env.obstacles
        if self.memory is None or self.memory["seen_map"].shape[0] != E:
            self.memory = {"known": torch.zeros_like(alive), "cell": torch.zeros_like(prey),
                           "seen_map": torch.zeros_like(obstacles),
                           "seen_at": torch.full(obstacles.shape, -_FAR, dtype=torch.int64)}
        m = self.memory
        fresh = env.step_count == 0  # a world that starts a game forgets the last one
        m["known"] &= ~fresh[:, None]
        m["seen_map"] &= ~fresh[:, None, None]
        m["seen_at"] = torch.where(fresh[:, None, None], -_FAR, m["seen_at"])
        if self.omniscient:
            return alive.clone(), prey, obstacles
        centre = env.predator_pos.to(torch.float32) + (cfg.predator_size - 1) / 2.0  # (E, N, 2)
        r2 = cfg.predator_view_radius ** 2 + 1e-6
        seen_prey = (((prey[:, None].float() - centre[:, :, None]) ** 2).sum(-1) <= r2).any(1) & alive  # (E, M)
        m["known"] = (m["known"] | seen_prey) & alive  # a captured prey is gone from where it was seen
        m["cell"] = torch.where(seen_prey[..., None], prey, m["cell"])
        rows = torch.arange(cfg.height, dtype=torch.float32)
        cols = torch.arange(cfg.width, dtype=torch.float32)
        d2 = ((rows[None, None, :, None] - centre[..., 0, None, None]) ** 2
              + (cols[None, None, None, :] - centre[..., 1, None, None]) ** 2)  # (E, N, H, W)
        seen_now = (d2 <= r2).any(1)
        m["seen_map"] |= seen_now
        m["seen_at"] = torch.where(seen_now, env.step_count[:, None, None], m["seen_at"])
        # a prey remembered where the team now sees nothing has moved on: forget it
        here = ((m["cell"][:, None].float() - centre[:, :, None]) ** 2).sum(-1) <= r2  # (E, N, M)
        seen_there = here.any(1)
        m["known"] &= seen_prey | ~seen_there
        return m["known"].clone(), m["cell"], obstacles & m["seen_map"]

    # ------------------------------------------------------------------ acting
    def act(self, env, obs, epsilon, global_map):
        cfg, E, N = self.world, env.num_envs, self.world.num_predators
        known, prey_cell, walls_known = self._remember(env)
        noise = env.uniform(_STREAM, (N, 12))  # (E, N, 12): tie-breaks (9) and search targets (3)
        me = env.predator_pos  # (E, N, 2)
        target, has = self._targets(me, known, prey_cell)  # (E, N) prey index, (E, N) bool
        tcell = torch.gather(prey_cell, 1, target[..., None].expand(E, N, 2))  # (E, N, 2)
        free_cell, free_wall = self._free_maps(walls_known)  # (E, H+4, W+4): where a prey, a body may stand
        # the room to strike the target where it stands, and the cell the group captures it on
        room = self._room(free_wall, tcell)  # (E, N)
        need = room.clamp(1, cfg.capture_threshold) if cfg.capture_counts_walls else torch.full_like(
            room, cfg.capture_threshold)
        trap = room < need  # the paper's rule and a cornered prey: capture it one cell on
        capture_cell, door = self._capture_cells(free_cell, free_wall, tcell, trap)
        slots, slot_ok, blocking = self._slots(free_wall, capture_cell, tcell, trap, door)  # (E, N, A, 2), (E, N, A)
        goal = self._assign(me, target, has, slots, slot_ok, blocking)  # (E, N, 2) each predator's cell to reach
        # strike when enough of the team stand where they can strike the target where it stands
        on = self._striking_anchor(me, tcell)  # (E, N) index of the anchor a predator is on, -1 if none
        same = target[:, :, None] == target[:, None, :]  # (E, N, N)
        strikers = ((on >= 0)[:, None, :] & same & has[:, None, :]).sum(-1)  # (E, N) team beside its target
        strike = has & (on >= 0) & (strikers >= need) & ~trap
        search = self._search_goal(env, noise[..., 9:])
        goal = torch.where(has[..., None], goal, search)
        move = self._step_toward(env, me, goal, noise[..., :9])  # a predator on its goal stays: it holds its cell
        return torch.where(strike, FIRST_ATTACK + self.strike[on.clamp(min=0)], move)

    def _targets(self, me, known, prey_cell):
        """Each predator's prey (its group's while known, else the nearest known) and whether it has one."""
        E, N = me.shape[:2]
        M = known.shape[1]
        group = (torch.arange(N) * self.groups) // N  # (N,)
        d = (me[:, :, None] - prey_cell[:, None]).abs().amax(-1)  # (E, N, M) 8-neighbour distance
        d = torch.where(known[:, None], d, _FAR)
        nearest = d.argmin(-1)
        own = group.clamp(max=M - 1).expand(E, N)
        own_known = torch.gather(known, 1, own)
        target = torch.where(own_known, own, nearest)
        return target, known.any(1)[:, None].expand(E, N)

    def _free_maps(self, walls):
        """(E, H+4, W+4) bool twice, as the team knows the map, padded by 2 so that a cell beyond the grid reads as
        walled: where a prey may stand (inside, no known obstacle), and where a body's top-left cell may."""
        E, H, W = walls.shape
        cell = torch.zeros(E, H + 4, W + 4, dtype=torch.bool)
        cell[:, 2:H + 2, 2:W + 2] = ~walls
        if self.world.predator_size == 1:
            return cell, cell
        body = torch.zeros_like(cell)
        body[:, :-1, :-1] = cell[:, :-1, :-1] & cell[:, 1:, :-1] & cell[:, :-1, 1:] & cell[:, 1:, 1:]
        return cell, body

    def _read(self, grid, cells):
        """grid (E, H+4, W+4) at cells (E, ..., 2) of the unpadded grid (clamped into the padding)."""
        E = grid.shape[0]
        r = (cells[..., 0] + 2).clamp(0, grid.shape[1] - 1)
        c = (cells[..., 1] + 2).clamp(0, grid.shape[2] - 1)
        flat = (r * grid.shape[2] + c).reshape(E, -1)
        return torch.gather(grid.reshape(E, -1), 1, flat).reshape(cells.shape[:-1])

    def _room(self, free, cells):
        """(E, ...) the most predators that can strike a prey at ``cells`` (E, ..., 2), as the team knows the map."""
        anchors = cells[..., None, :] + self.anchors  # (E, ..., A, 2)
        ok = self._read(free, anchors)
        bits = (ok.long() << torch.arange(len(self.anchors))).sum(-1)
        return self.capacity[bits]

    def _capture_cells(self, free_cell, free_body, tcell, trap):
        """Where the group captures its prey: where it stands, or for a trapped-in prey (``trap``) the neighbouring
        cell with the most room to strike (the trap door): (E, N, 2) cells, (E, N, 2) the door (-9 where none)."""
        neighbours = tcell[..., None, :] + geometry.DIRECTIONS_T[1:]  # (E, N, 8, 2) the prey's neighbour cells
        room = torch.where(self._read(free_cell, neighbours), self._room(free_body, neighbours), -1)
        best = room.argmax(-1)
        door = torch.gather(neighbours, 2, best[..., None, None].expand(*best.shape, 1, 2)).squeeze(2)
        good = trap & (room.amax(-1) >= self.world.capture_threshold)
        return torch.where(good[..., None], door, tcell), torch.where(good[..., None], door, -9)

    def _slots(self, free, capture_cell, tcell, trap, door):
        """(E, N, A, 2) the cells from which a predator strikes a prey on ``capture_cell``; whether each may be
        taken: a body fits there, and (the trap door) it covers neither the prey's cell nor the door; and (the trap
        door) whether it also blocks the prey where it stands, which is taken first: the door must be its only way."""
        slots = capture_cell[..., None, :] + self.anchors  # (E, N, A, 2)
        ok = self._read(free, slots)
        s = self.world.predator_size
        for cell in (tcell, door):  # a slot whose body would cover the prey or the door is no slot
            rel = cell[..., None, :] - slots  # the cell relative to the slot body's top-left
            covers = ((rel >= 0) & (rel < s)).all(-1)
            ok &= ~(covers & trap[..., None])
        beside = ((slots[..., None, :] - tcell[..., None, None, :] - self.anchors) == 0).all(-1).any(-1)
        return slots, ok, beside & trap[..., None] & ok

    def _assign(self, me, target, has, slots, slot_ok, first):
        """Each predator's goal: the slots of its target shared out among the predators hunting it, those of
        ``first`` before the others, then nearest pair first; a predator left without a slot goes to the nearest."""
        E, N, A, _ = slots.shape
        d = (me[:, :, None] - slots).abs().amax(-1)  # (E, N, A)
        d = torch.where(slot_ok, d - 10_000 * first.long(), _FAR)
        goal = torch.gather(slots, 2, d.argmin(-1)[..., None, None].expand(E, N, 1, 2)).squeeze(2)
        taken = torch.zeros(E, N, A, dtype=torch.bool)  # per predator: slots already given to its target's hunters
        assigned = torch.zeros(E, N, dtype=torch.bool)
        hunting = target[:, :, None] == target[:, None, :]  # (E, N, N)
        for _ in range(N):
            cost = torch.where(taken | assigned[..., None] | ~has[..., None], _FAR, d)
            flat = cost.reshape(E, -1).argmin(-1)
            who, slot = flat // A, flat % A
            valid = cost.reshape(E, -1).gather(1, flat[:, None]).squeeze(1) < _FAR
            rows = torch.arange(E)
            goal[rows[valid], who[valid]] = slots[rows[valid], who[valid], slot[valid]]
            assigned[rows[valid], who[valid]] = True
            # the slot is taken for every predator hunting the same prey (the slots of one prey are shared)
            mates = hunting[rows, who] & valid[:, None]  # (E, N)
            taken[rows[:, None].expand(E, N)[mates], torch.nonzero(mates)[:, 1], slot[:, None].expand(E, N)[mates]] = True
            if not valid.any():
                break
        return goal

    def _striking_anchor(self, me, tcell):
        """(E, N): the anchor index a predator stands on for striking its target, -1 where it cannot strike it."""
        rel = me[:, :, None] - tcell[:, :, None] - self.anchors  # (E, N, A, 2)
        on = (rel == 0).all(-1)
        return torch.where(on.any(-1), on.long().argmax(-1), -1)

    def _search_goal(self, env, noise):
        """Where to look while no prey is known: the cell the team has not seen for longest (up to SEARCH_HORIZON
        steps), less its distance, in the predator's own sector of the grid (the grid cut into one block per
        predator, so that the team spreads out), ties by a random draw."""
        E, N = env.predator_pos.shape[:2]
        staleness = (env.step_count[:, None, None] - self.memory["seen_at"]).clamp(max=SEARCH_HORIZON)  # (E, H, W)
        cells = self.cells
        d = (env.predator_pos[:, :, None] - cells).abs().amax(-1).double()  # (E, N, HW)
        weight = torch.where(self.sectors[None], 1.0, 0.25)  # (1, N, HW) a predator looks in its sector first
        tie = (cells[:, 0] * 7 + cells[:, 1] * 13) % 29  # (HW,) scrambled by the draw below
        score = staleness.reshape(E, 1, -1).double() * weight - d + noise[..., :1].double() * tie / 1000
        return cells[score.argmax(-1)]

    def _sectors(self) -> torch.Tensor:
        """(N, HW) bool: predator i's block of the grid, rows x columns blocks as square as N allows."""
        cfg = self.world
        N = cfg.num_predators
        rows_of = max(r for r in range(1, int(N ** 0.5) + 1) if N % r == 0)
        cols_of = N // rows_of
        cells = self.cells
        block = (cells[:, 0] * rows_of // cfg.height) * cols_of + cells[:, 1] * cols_of // cfg.width  # (HW,)
        return block[None] == torch.arange(N)[:, None]

    def _step_toward(self, env, me, goal, noise):
        """The move (0-8) that brings each predator nearest its goal (8-neighbour distance, then the straight line,
        then at random) among those its body can make now (inside the grid, off obstacles and other bodies)."""
        cfg = self.world
        E, N = me.shape[:2]
        s = cfg.predator_size
        occupied = env.obstacles.clone()
        body = geometry.body_offsets(s)
        cells = (me[:, :, None] + body).reshape(E, -1, 2)
        rows = torch.arange(E)[:, None].expand_as(cells[..., 0])
        occupied[rows, cells[..., 0], cells[..., 1]] = True
        alive = env.prey_alive
        prey = env.prey_pos
        pr = torch.arange(E)[:, None].expand_as(prey[..., 0])
        occupied[pr[alive], prey[..., 0][alive], prey[..., 1][alive]] = True
        dest = me[:, :, None] + geometry.DIRECTIONS_T  # (E, N, 9, 2) new top-left cells
        dest_cells = dest[:, :, :, None] + body  # (E, N, 9, K, 2)
        own = ((dest_cells[..., None, :] - me[:, :, None, None, None]) >= 0).all(-1) & (
            (dest_cells[..., None, :] - me[:, :, None, None, None]) < s).all(-1)  # covered by itself now
        own = own.squeeze(-1)
        inside = ((dest_cells[..., 0] >= 0) & (dest_cells[..., 0] < cfg.height)
                  & (dest_cells[..., 1] >= 0) & (dest_cells[..., 1] < cfg.width))
        r = dest_cells[..., 0].clamp(0, cfg.height - 1)
        c = dest_cells[..., 1].clamp(0, cfg.width - 1)
        flat = (r * cfg.width + c).reshape(E, -1)
        taken = torch.gather(occupied.reshape(E, -1), 1, flat).reshape(inside.shape)
        blocked = (~inside | (taken & ~own)).any(-1)  # (E, N, 9)
        blocked[..., 0] = False
        chebyshev = (dest - goal[:, :, None]).abs().amax(-1).double()
        straight = ((dest - goal[:, :, None]).double() ** 2).sum(-1)
        score = torch.where(blocked, float("inf"), chebyshev * 1e7 + straight + noise[..., :9].double())
        return score.argmin(-1)


def scripted(name: str, side: str, world: PursuitConfig | None = None) -> Team:
    """Any scripted team by name: the capture team ('capture', 'capture-global') or teams.ScriptedTeam's ('greedy',
    'random' predators, 'flee', 'random' prey); an unknown name is a clear error now."""
    world = PursuitConfig() if world is None else world
    if side == "predator" and name in VARIANTS:
        return CaptureTeam(name, world)
    return ScriptedTeam(name, side, world)
