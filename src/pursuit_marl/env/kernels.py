"""The optimised kernels of a step: attacks, moves and views on flat cell indices.

Every body is the flat index of its top-left cell in the padded grid
(:class:`geometry.PaddedGrid`), so a move is an addition and a neighbouring cell
an offset. Each family has one signature; where there are several variants they
give the same results (the parity and golden tests force each one):

- :func:`attack_hits` - which prey each attack hits, by a table of relative offsets;
- moves, one sub-step loop of the rule book's claims:
  :func:`moves_pairwise` compares every claim with every other body and claim of
  its world (any body size; few agents), :func:`moves_scatter` marks bodies and
  claims on per-cell grids of all worlds (1x1 bodies; many worlds or agents), and
  compiled.moves_compiled is moves_pairwise as numba loops (NumPy arrays; :func:`move_kernel`);
- views: every observer's window gathered from the static grid, then every body
  cell written into the windows that see it; :func:`views` does one team,
  :func:`views_joint` both teams at once (NumPy arrays: fewer calls), and
  compiled.CompiledObserver both teams' views and features as numba loops (NumPy
  arrays; :func:`compiled_observer`).

The tables are built once per world config by :class:`KernelTables` (plain
loops over the few offsets of a body, an attack or a window).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from . import geometry
from ..errors import ConfigError
from .arrays import Arrays
from .config import NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PursuitConfig

@dataclass(frozen=True)
class KernelChoice:
    """Which implementation steps the worlds; every choice gives the same results.

    arrays: "numpy" (host arrays: quickest for few worlds on the CPU; pairwise or compiled
        moves, no sync_free) or "torch".
    moves: "pairwise" (any body size), "scatter" (1x1 predators, torch arrays) or "compiled"
        (pairwise as loops compiled by numba: NumPy arrays, needs numba).
    sync_free: never read device data on the host inside ``step`` (respawns and
        resets are then computed for every world and applied where they happen);
        the default on CUDA. Without it, the step reads a few flags to skip work,
        which costs nothing on the CPU.
    views: "by_team" (a gather per team), "joint" (both teams in one gather, NumPy arrays:
        fewer calls, quicker for one world only, where calls cost more than cells) or
        "compiled" (both teams' views and features in one call compiled by numba: NumPy arrays,
        needs numba).
    """

    arrays: str = "torch"
    moves: str = "pairwise"
    sync_free: bool = False
    views: str = "by_team"


def choose_kernels(config: PursuitConfig, num_envs: int, device_type: str) -> KernelChoice:
    """The quickest choice measured for this size (docs/benchmarks.md, "Kernel choice")."""
    agents = config.num_predators + config.num_prey
    if device_type == "cpu" and num_envs * agents <= 2560:
        if compiled_available():
            return KernelChoice("numpy", "compiled", False, "compiled")
        return KernelChoice("numpy", "pairwise", False, "joint" if num_envs == 1 else "by_team")
    # pairwise moves compare A x 2A pairs per world: quicker for the paper's teams, not for large ones
    scatter = config.predator_size == 1 and agents > 16
    return KernelChoice("torch", "scatter" if scatter else "pairwise", device_type != "cpu")


@functools.cache
def compiled_available() -> bool:
    """numba imports, so the compiled kernels (compiled.py) can run; asked once, at the first world."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def check_kernels(k: KernelChoice, cfg: PursuitConfig, device) -> None:
    """Raise ConfigError unless the choice is one the world can run."""
    if (not isinstance(k, KernelChoice) or k.arrays not in ("numpy", "torch") or k.moves not in MOVES
            or k.views not in VIEWS):
        raise ConfigError(f"PursuitEnv kernels={k!r} is invalid: give a KernelChoice(arrays='numpy'|'torch', "
                          f"moves={'|'.join(repr(m) for m in MOVES)}, sync_free=bool, "
                          f"views={'|'.join(repr(v) for v in VIEWS)}) or None.")
    for part, name in (("views", "joint"), ("views", "compiled"), ("moves", "compiled")):
        if getattr(k, part) == name and k.arrays != "numpy":
            raise ConfigError(f"PursuitEnv kernels {k} cannot be: {part}={name!r} needs arrays='numpy'; "
                              f"use {part}={'by_team' if part == 'views' else 'pairwise'!r}.")
    for part in ("moves", "views"):
        if getattr(k, part) == "compiled" and not compiled_available():
            raise ConfigError(f"PursuitEnv kernels {part}='compiled' needs numba, which is not installed: "
                              "pip install 'pursuit-marl[fast]', or leave kernels=None.")
    if k.arrays == "numpy" and (device.type != "cpu" or k.moves not in ("pairwise", "compiled") or k.sync_free):
        raise ConfigError(f"PursuitEnv kernels {k} cannot be: arrays='numpy' runs on the CPU, with "
                          f"moves='pairwise' or 'compiled' and sync_free=False (the host's arrays need no sync).")
    if k.moves == "scatter" and cfg.predator_size != 1:
        raise ConfigError("PursuitEnv kernels moves='scatter' needs 1x1 predators (predator_size=1); use 'pairwise'.")


class KernelTables:
    """Constant tables of one world config, as arrays of ``xp``."""

    def __init__(self, cfg: PursuitConfig, grid: geometry.PaddedGrid, xp: Arrays, num_envs: int):
        N, M, s = cfg.num_predators, cfg.num_prey, cfg.predator_size
        L, Wp = grid.size, grid.width
        self.grid = grid
        arr = lambda x, dtype=xp.int64: xp.asarray(np.asarray(x), dtype)  # noqa: E731
        dirs = [grid.offset(dr, dc) for dr, dc in geometry.DIRECTIONS_T.tolist()]  # stay + 8 moves
        # per action of the combined index (predators 0..16, then prey 17..25): flat step and "moves"
        self.action_base = arr([0] * N + [NUM_PREDATOR_ACTIONS] * M)  # (A,)
        self.action_count = arr([NUM_PREDATOR_ACTIONS] * N + [NUM_PREY_ACTIONS] * M)
        nP = NUM_PREDATOR_ACTIONS
        self.move_step = arr(dirs + [0] * (nP - 9) + dirs)
        self.is_move = arr([0] + [1] * 8 + [0] * (nP - 9) + [0] + [1] * 8)
        self.predator_is_move = arr([False] + [True] * 8 + [False] * (nP - 9), xp.bool_)

        # attacks: attack_hit[action * span + L + (prey cell - attacker cell)]
        span = 2 * L + 1
        hit = np.zeros(nP * span, dtype=bool)
        for d, cells in enumerate(geometry.attack_offsets(s).tolist()):
            for dr, dc in cells:
                hit[(9 + d) * span + L + grid.offset(dr, dc)] = True
        self.attack_hit = arr(hit, xp.bool_)
        self.attack_base = arr(np.arange(nP) * span + L)

        # moves of 2x2 bodies: overlap[pair * span + L + (other cell - claimed cell)] for the four
        # pairs of sizes (claimer, other); the walls of a 2x2 anchor follow the 1x1 walls (offset L)
        body = [grid.offset(dr, dc) for dr, dc in geometry.body_offsets(s).tolist()]
        self.body_cells = arr(body)
        # every body cell of a step's views (each predator's s x s cells, then each prey's): whose
        # body it is, and its offset from that agent's cell plus its channel base (ViewTables.slot)
        self.body_agent = arr([i for i in range(N) for _ in body] + list(range(N, N + M)))
        self.body_source_offset = arr([L + b for _ in range(N) for b in body] + [3 * L] * M)
        self.void_claim = 8 * L + 4  # a "cell" that overlaps nothing (claims of agents not moving)
        others = np.broadcast_to(~np.eye(N + M, dtype=bool), (num_envs, N + M, N + M))
        self.others = arr(others.copy(), xp.bool_)  # (E, A, A): body j counts against i if j != i
        self.wall_row = arr(np.arange(num_envs)[:, None] * L * (1 if s == 1 else 2)
                            + np.array([L * (s > 1)] * N + [0] * M))  # (E, A) start of each agent's walls
        if s > 1:
            overlap = np.zeros(16 * L + 8, dtype=bool)
            for t, (si, sj) in enumerate(((s, s), (s, 1), (1, s), (1, 1))):
                for dr in range(-sj + 1, si):
                    for dc in range(-sj + 1, si):
                        overlap[t * span + L + grid.offset(dr, dc)] = True
            self.overlap = arr(overlap, xp.bool_)
            prey = np.arange(N + M) >= N
            self.overlap_base = arr((2 * prey[None, :] + np.tile(prey, 2)[:, None]) * span + L)  # (2A, A)
        else:
            self.overlap = self.overlap_base = None
        # for the compiled moves (NumPy arrays only), which take arrays where the others take None
        self.everyone_present = np.ones((num_envs, N + M), dtype=bool)
        self.no_overlap, self.no_overlap_base = np.zeros(0, dtype=bool), np.zeros((1, 1), dtype=np.int64)
        self.xp, self._grids = xp, None

    def scatter_grids(self, size: int):
        """Per-cell grids of all worlds for :func:`moves_scatter`: covered (False) and best claim (-1);
        kept from call to call, and left clear by the kernel after each use."""
        if self._grids is None or self._grids[0].shape[0] != size:
            self._grids = (self.xp.zeros(size, self.xp.bool_), self.xp.full((size,), -1, self.xp.int64))
        return self._grids


def attack_hits(xp: Arrays, tables: KernelTables, predator_cell, prey_cell, actions, prey_alive):
    """(E, N, M) bool: predator i's attack (action 9..16) hits prey j, which is in the game
    (prey_alive (E, M) bool, or None: every prey is)."""
    base = predator_cell - xp.take(tables.attack_base, actions)  # (E, N)
    hit = xp.take(tables.attack_hit, prey_cell[:, None, :] - base[:, :, None])
    return hit if prey_alive is None else hit & prey_alive[:, None, :]


def moves_pairwise(xp: Arrays, tables: KernelTables, cell, step, want, priority, present, walls, substeps):
    """Resolve the moves (rule book, order of a step, item 4), each claim against every body and claim.

    cell, step, want, priority: (E, A) flat cell, flat step of the move, cells it wants to
    cover this step, priority (larger wins). present: (E, A) bool, the bodies in the game
    (None: all). walls: (E, L) bool, or (E, 2L) [1x1 | 2x2 anchors] with 2x2 predators.
    Returns the new (E, A) cells.
    """
    counts = priority[:, :, None] > priority[:, None, :]  # (E, A, A): claim j counts against claimer i
    others = tables.others
    if present is not None:
        others = others & present[:, :, None]
        want = xp.where(present, want, 0)
    mask = xp.cat([others, counts], 1)  # (E, 2A, A): bodies, then claims
    ok = None
    for sub in range(substeps):
        moving = want > 0 if sub == 0 else ok & (want > sub)
        target = cell + step
        blocked = xp.take(walls, target + tables.wall_row)
        bodies_and_claims = xp.cat([cell, xp.where(moving, target, tables.void_claim)], 1)[:, :, None]
        if tables.overlap is None:
            meets = bodies_and_claims == target[:, None, :]
        else:
            meets = xp.take(tables.overlap, bodies_and_claims - target[:, None, :] + tables.overlap_base)
        ok = moving > ((meets & mask).any(1) | blocked)  # moving and not blocked
        cell = xp.where(ok, target, cell)
    return cell


def moves_scatter(xp: Arrays, tables: KernelTables, cell, step, want, priority, present, walls, substeps):
    """:func:`moves_pairwise` for 1x1 bodies on flat per-cell grids of all worlds (same arguments).

    A moving 1x1 body never claims its own cell, so "covered by another agent" is
    "covered"; the highest priority among the claims of a cell is a scatter-max.
    """
    E, A = cell.shape
    L = walls.shape[1]
    spare = E * L  # one extra cell: absent bodies and void claims go there
    covered, best = tables.scatter_grids(E * L + 1)
    world = tables.wall_row
    if present is not None:
        want = xp.where(present, want, 0)
    ok = None
    for sub in range(substeps):
        moving = want > 0 if sub == 0 else ok & (want > sub)
        target = cell + step
        g = target + world
        bodies = cell + world if present is None else xp.where(present, cell + world, spare)
        xp.set_at(covered, bodies, True)
        xp.max_at(best, xp.where(moving, g, spare), priority)
        ok = moving & (xp.take(best, g) == priority) & ~(xp.take(covered, g) | xp.take(walls, g))
        xp.set_at(covered, bodies, False)
        xp.set_at(best, xp.where(moving, g, spare), -1)
        cell = xp.where(ok, target, cell)
    return cell


#: the moves kernels by name ("compiled": :func:`moves_pairwise` compiled by numba, compiled.py,
#: which :func:`move_kernel` imports when a world first asks for it)
MOVES = {"pairwise": moves_pairwise, "scatter": moves_scatter, "compiled": None}


def move_kernel(name: str):
    """The moves kernel called ``name`` (one of MOVES)."""
    if name == "compiled":
        from .compiled import moves_compiled
        return moves_compiled
    return MOVES[name]

#: how the observations are made: :func:`views` per team, :func:`views_joint`, or views and
#: features in one compiled call (:func:`compiled_observer`)
VIEWS = ("by_team", "joint", "compiled")


def compiled_observer(*args):
    """compiled.CompiledObserver(*args): the observations compiled by numba (imported on first use)."""
    from .compiled import CompiledObserver
    return CompiledObserver(*args)


class ViewTables:
    """One team's view tables, for E worlds of n observers.

    ``gather[k]`` (w w,) is the offset from the observer's cell of what channel 0 of window
    cell k shows: the static grid (obstacle or outside) where the cell is visible, a zero
    otherwise (the source is [static | zeros] per world). Channels 1-3 start as constants:
    zeros, zeros and the visibility mask. ``slot[base + rel]`` is the window slot where a body
    cell at relative offset ``rel`` from the observer appears (base L: a predator cell,
    channel 1; base 3L: a prey, channel 2), or a mask cell (already 1) where it is not seen:
    outside the window or the circle, the observer's own body, or a prey out of the game
    (body source 5L).
    """

    def __init__(self, grid: geometry.PaddedGrid, radius: int, size: int, own_channel: int, xp: Arrays,
                 num_envs: int, n: int):
        L = grid.size
        w = 2 * radius + size
        self.window, ww = w, w * w
        mask = geometry.view_mask(radius, size).reshape(-1).numpy()
        rel = [grid.offset(a - radius, b - radius) for a in range(w) for b in range(w)]
        zero = L - grid.first  # observer cell + this lies in the zeros half of its world's source
        self.gather = xp.asarray(np.array([r if v else zero for r, v in zip(rel, mask)]), xp.index)
        constant = np.concatenate([np.zeros(2 * ww, np.uint8), mask.astype(np.uint8)])
        self.constant = xp.asarray(np.broadcast_to(constant, (num_envs, n, 3 * ww)).copy())
        sink = 3 * ww + radius * w + radius  # the mask cell of the window's centre (always 1)
        slot = np.full(5 * L + 1, sink, dtype=np.int64)
        own = {(a, b) for a in range(radius, radius + size) for b in range(radius, radius + size)}
        for channel, base in ((1, L), (2, 3 * L)):
            for k, (r, v) in enumerate(zip(rel, mask)):
                if v and not (channel == own_channel and divmod(k, w) in own):
                    slot[base + r] = channel * ww + k
        self.slot = xp.asarray(slot, xp.int64)
        self.world = xp.asarray(np.arange(num_envs)[:, None] * 2 * L, xp.index)  # (E, 1) start of each world's source
        self.row = xp.asarray((np.arange(num_envs * n) * 4 * ww).reshape(num_envs, n, 1))  # (E, n, 1)


def views(xp: Arrays, tables: ViewTables, source, observer_cell, body_source):
    """(E, n, 4 w w) uint8 views of the observers at flat cells observer_cell (E, n).

    source: (E, 2L) uint8 [static | zeros] of each world; body_source: (E, J) every body
    cell as channel base + flat cell (see :class:`ViewTables`).
    """
    observer_world = xp.astype(observer_cell, xp.index) + tables.world
    channel0 = xp.take(source, observer_world[:, :, None] + tables.gather)  # (E, n, ww)
    out = xp.cat([channel0, tables.constant], 2)
    slot = xp.take(tables.slot, body_source[:, None, :] - observer_cell[:, :, None])  # (E, n, J)
    xp.set_at(out.reshape(-1), slot + tables.row, 1)
    return out


class JointViewTables:
    """The two teams' :class:`ViewTables` merged, so that :func:`views_joint` makes every view of a
    step with one gather and one write (observer a = agent a: predators, then prey).

    The views are one flat array: every world's predator windows, then every world's prey windows
    (so each team's part reshapes to (E, n, 4, w, w) without a copy). ``observer`` and ``gather``
    (K,) give each channel-0 cell's observer and offset, ``gather_at`` (E, K) its place; ``slot``
    holds both teams' slot tables (``team_base`` (A,) where each agent's starts) and
    ``window_at`` (E, A, 1) where each agent's window starts.
    """

    def __init__(self, teams: list[ViewTables], xp: Arrays, num_envs: int):
        E = num_envs
        observer, gather, gather_at, window_at, constant, team_base = [], [], [], [], [], []
        first = first_agent = first_slot = 0  # where the team's windows, agents and slot table start
        for team in teams:
            n, ww = team.constant.shape[1], team.window * team.window
            start = first + (np.arange(E)[:, None] * n + np.arange(n)) * 4 * ww  # (E, n)
            observer.append(np.repeat(first_agent + np.arange(n), ww))
            gather.append(np.tile(np.asarray(team.gather), n))
            gather_at.append((start[:, :, None] + np.arange(ww)).reshape(E, n * ww))
            window_at.append(start)
            constant.append(np.concatenate([np.zeros((E, n, ww), np.uint8), np.asarray(team.constant)], 2).reshape(-1))
            team_base += [first_slot] * n
            first, first_agent, first_slot = first + E * n * 4 * ww, first_agent + n, first_slot + len(team.slot)
        self.split = len(constant[0])  # the prey's views start here
        self.observer = xp.asarray(np.concatenate(observer))
        self.gather = xp.asarray(np.concatenate(gather))
        self.gather_at = xp.asarray(np.concatenate(gather_at, 1))
        self.constant = xp.asarray(np.concatenate(constant))
        self.slot = xp.asarray(np.concatenate([np.asarray(team.slot) for team in teams]))
        self.team_base = xp.asarray(np.array(team_base, np.int64))
        self.window_at = xp.asarray(np.concatenate(window_at, 1)[:, :, None])
        self.world = teams[0].world


def views_joint(xp: Arrays, tables: JointViewTables, source, cell, body_source):
    """Flat uint8 views of all agents (see :class:`JointViewTables`), at flat cells cell (E, A);
    arguments as :func:`views`. The same views as :func:`views` per team, in half the array calls:
    the quicker for one world on NumPy arrays (its only use), where the calls cost more than the
    cells; from two worlds on, and on torch, the per-team gathers are quicker."""
    out = xp.copy(tables.constant)
    out[tables.gather_at] = xp.take(source, (cell + tables.world)[:, tables.observer] + tables.gather)  # channel 0
    slot = xp.take(tables.slot, body_source[:, None, :] - (cell - tables.team_base)[:, :, None])  # (E, A, J)
    xp.set_at(out, slot + tables.window_at, 1)
    return out
