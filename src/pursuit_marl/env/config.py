"""The pursuit world's configuration: every field of the rule book, validated.

See docs/environment.md (the rule book) for what each field means in play.
Every invalid value raises :class:`pursuit_marl.ConfigError` naming the field,
the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields
from typing import Any

from ..checks import is_int, is_number
from ..errors import ConfigError

#: Action indices shared by both teams: 0 stay, 1-8 moves N, NE, E, SE, S, SW, W, NW.
#: Rows decrease going N, columns increase going E.
DIRECTIONS = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))
NUM_MOVE_ACTIONS = 9  # stay + 8 moves
NUM_PREDATOR_ACTIONS = 17  # stay + 8 moves + 8 attacks (9..16, same direction order)
NUM_PREY_ACTIONS = 9
NUM_CHANNELS = 4  # obstacle/outside, other team-or-predators, prey, visibility mask
MAX_HITS_K = 8  # per-step info counts prey hit by exactly k predators, k = 1..8
#: What the predator team has seen (obs_team_sightings, obs_team_coverage; env/sightings.py): features per prey
#: (known, row and column offset, age), the coverage map's blocks per side (COVERAGE_BLOCKS**2 features), and the
#: staleness in steps at which a cell counts as wholly unknown (a prey covers 1.5 cells a step: in 50 steps it
#: can be anywhere in a paper world).
SIGHTING_FEATURES = 4
COVERAGE_BLOCKS = 4
COVERAGE_HORIZON = 50

#: Most distinct predators that can hit one prey in a step, by predator body size
#: (a 1x1 prey has 8 neighbours; non-overlapping 2x2 bodies fit at most 4 around it,
#: checked by brute force in tests/test_config.py).
MAX_HITTERS_BY_SIZE = {1: 8, 2: 4}

_GRID_MAX = 512


@dataclass(frozen=True)
class PursuitConfig:
    """Every rule of the pursuit world, with the paper's defaults.

    Construct with keyword arguments; the instance is frozen and validated, so an
    env never sees an impossible value. ``PursuitConfig.preset(name)`` gives the
    paper's worlds; ``dataclasses.replace(cfg, field=value)`` derives variants
    (and validates them again).
    """

    height: int = 20
    """Grid rows, 5..512. Outside the grid counts as wall."""
    width: int = 20
    """Grid columns, 5..512 (non-square grids are allowed)."""
    num_obstacles: int = 0
    """Static obstacle cells, >= 0, placed uniformly at random on free cells at every reset."""
    num_predators: int = 8
    """Predators, >= 1."""
    predator_size: int = 1
    """Side of a predator's square body in cells: 1 or 2."""
    num_prey: int = 2
    """Prey (1x1 bodies), >= 1."""
    max_steps: int = 400
    """Steps per episode, >= 1; the episode is truncated (not terminated) at this step."""
    capture_threshold: int = 4
    """A prey hit by at least this many distinct predators in one step is captured;
    1..min(num_predators, 8) for 1x1 predators, 1..min(num_predators, 4) for 2x2."""
    capture_counts_walls: bool = False
    """Beyond the paper (off in its worlds): walls and obstacles count toward a capture, as in the classic pursuit
    domain and PettingZoo's SISL pursuit. A prey is captured when k >= min(capture_threshold, the most predators
    that can strike it where it stands), at least 1: for 1x1 predators its neighbour cells inside the grid and
    clear of obstacles (3 in a corner, 5 along a wall), for 2x2 the most bodies that fit beside it without
    overlapping. The paper's rule (False) never captures a prey in a corner, where only 3 can strike."""
    respawn_prey: bool = True
    """Captured prey reappear on a random free cell at the end of the step; if False
    they leave the game and the episode terminates when none is left."""
    prey_speed: float = 1.5
    """Average cells per step a moving prey covers, in (0, 3]; on step t it advances
    floor((t+1)*v) - floor(t*v) cells."""
    reward_mode: str = "graded"
    """'graded' (+k to each of k predators hitting a prey) or 'sparse' (capture_reward to
    each predator in a capture, move_penalty per move action)."""
    capture_reward: float = 4.0
    """Sparse mode: reward to each predator taking part in a capture (per captured prey)."""
    move_penalty: float = -0.2
    """Sparse mode: reward for choosing a move action (1-8)."""
    attack_miss_penalty: float = 0.0
    """Both modes: reward added for an attack that hits no prey."""
    prey_capture_penalty: float = -10.0
    """Prey reward when captured (on top of -k for being hit by k predators)."""
    predator_view_radius: int = 3
    """Predators see cells within this Euclidean distance of their body's centre, 1..16."""
    prey_view_radius: int = 4
    """Prey see cells within this Euclidean distance of their centre, 1..16."""
    obs_agent_index: bool = True
    """Feature vector includes the one-hot index of the agent within its team."""
    obs_last_action: bool = True
    """Feature vector includes the one-hot of the agent's last action (zeros after reset)."""
    obs_last_reward: bool = True
    """Feature vector includes the agent's last reward (0 after reset)."""
    obs_position: bool = True
    """Feature vector includes the body's top-left cell scaled to [0, 1]:
    (row / (height - 1), column / (width - 1))."""
    obs_team_sightings: bool = False
    """Beyond the paper (off in its worlds): the predators share what they see. Each predator's feature vector
    also holds, per prey (nearest first), whether the team has seen it this episode, its offset from the
    predator's body centre when last seen (rows / (height - 1), columns / (width - 1)) and the steps since
    (/ max_steps): 4 features per prey (env/sightings.py)."""
    obs_team_coverage: bool = False
    """Beyond the paper (off in its worlds): each predator's feature vector also holds the team's coverage map,
    how long ago the team last saw each of 4 x 4 blocks of the grid (0: all seen now, 1: none seen for 50 steps
    or more): 16 features (env/sightings.py)."""

    def __post_init__(self) -> None:
        self._validate()

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        def need(ok: bool, name: str, allowed: str) -> None:
            if not ok:
                raise ConfigError(
                    f"PursuitConfig.{name}={getattr(self, name)!r} is invalid: {allowed}."
                )

        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ("int", int):
                need(is_int(value), f.name, "it must be an integer")
            elif f.type in ("bool", bool):
                need(isinstance(value, bool), f.name, "it must be true or false")
            elif f.type in ("float", float):
                need(is_number(value), f.name, "it must be a finite number")
        need(5 <= self.height <= _GRID_MAX, "height", f"allowed is 5..{_GRID_MAX}")
        need(5 <= self.width <= _GRID_MAX, "width", f"allowed is 5..{_GRID_MAX}")
        need(self.num_obstacles >= 0, "num_obstacles", "allowed is >= 0")
        need(self.num_predators >= 1, "num_predators", "allowed is >= 1")
        need(self.predator_size in (1, 2), "predator_size", "allowed is 1 or 2")
        need(self.num_prey >= 1, "num_prey", "allowed is >= 1")
        need(self.max_steps >= 1, "max_steps", "allowed is >= 1")
        most = min(self.num_predators, MAX_HITTERS_BY_SIZE[self.predator_size])
        need(
            1 <= self.capture_threshold <= most,
            "capture_threshold",
            f"allowed is 1..{most} (at most min(num_predators, {MAX_HITTERS_BY_SIZE[self.predator_size]}) "
            f"predators of size {self.predator_size} can hit one prey at once)",
        )
        need(0 < self.prey_speed <= 3, "prey_speed", "allowed is 0 < prey_speed <= 3")
        need(self.reward_mode in ("graded", "sparse"), "reward_mode", "allowed is 'graded' or 'sparse'")
        need(1 <= self.predator_view_radius <= 16, "predator_view_radius", "allowed is 1..16")
        need(1 <= self.prey_view_radius <= 16, "prey_view_radius", "allowed is 1..16")
        self._validate_placement()

    def _validate_placement(self) -> None:
        cells = self.height * self.width
        body = self.predator_size**2
        needed = self.num_obstacles + body * self.num_predators + self.num_prey
        if needed > cells:
            raise ConfigError(
                f"PursuitConfig: the world is too crowded to place its bodies: {self.num_obstacles} obstacles + "
                f"{self.num_predators} predators x {body} cells + {self.num_prey} prey = {needed} cells, "
                f"but the {self.height}x{self.width} grid has {cells}. Use fewer obstacles or agents, or a larger grid."
            )
        if self.predator_size == 2:
            # 2x2 bodies are placed first, one after another on the empty grid; each one rules out at
            # most 9 top-left anchors, so placement can never get stuck if this holds.
            anchors = (self.height - 1) * (self.width - 1)
            if anchors - 9 * (self.num_predators - 1) < 1:
                raise ConfigError(
                    f"PursuitConfig: {self.num_predators} predators of size 2 cannot be guaranteed a place on a "
                    f"{self.height}x{self.width} grid (needs (height-1)*(width-1) - 9*(num_predators-1) >= 1, "
                    f"got {anchors - 9 * (self.num_predators - 1)}). Use fewer predators or a larger grid."
                )

    # ------------------------------------------------------------------ derived sizes
    @property
    def predator_window(self) -> int:
        """Side of a predator's square view window: 2R+1 (1x1 body) or 2R+2 (2x2 body)."""
        return 2 * self.predator_view_radius + self.predator_size

    @property
    def prey_window(self) -> int:
        """Side of a prey's square view window: 2R+1."""
        return 2 * self.prey_view_radius + 1

    def feature_size(self, team: str) -> int:
        """Length of the feature vector of 'predator' or 'prey' agents."""
        count, actions = (
            (self.num_predators, NUM_PREDATOR_ACTIONS) if team == "predator" else (self.num_prey, NUM_PREY_ACTIONS)
        )
        return (
            count * self.obs_agent_index
            + actions * self.obs_last_action
            + 1 * self.obs_last_reward
            + 2 * self.obs_position
            + self.sighting_feature_size(team)
        )

    def sighting_feature_size(self, team: str) -> int:
        """Length of what the team has seen at the end of the feature vector (predators only): the sightings
        (obs_team_sightings), then the coverage map (obs_team_coverage)."""
        if team != "predator":
            return 0
        return SIGHTING_FEATURES * self.num_prey * self.obs_team_sightings + COVERAGE_BLOCKS ** 2 * self.obs_team_coverage

    # ------------------------------------------------------------------ presets and (de)serialisation
    @classmethod
    def preset(cls, name: str, **overrides: Any) -> "PursuitConfig":
        """The paper's worlds by name (see ``PRESETS``), optionally with fields overridden."""
        if name not in PRESETS:
            raise ConfigError(f"unknown preset {name!r}; choose one of: {', '.join(sorted(PRESETS))}")
        return cls.from_dict({**PRESETS[name], **overrides})

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "PursuitConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(
                f"PursuitConfig has no field(s) {', '.join(unknown)}; known fields are: {', '.join(sorted(known))}"
            )
        return cls(**data)


_BASE_PRESETS: dict[str, dict[str, Any]] = {
    "paper-20x20-8v2": dict(height=20, width=20, num_predators=8, num_prey=2),
    "paper-15x15-4v1": dict(height=15, width=15, num_predators=4, num_prey=1),
    "paper-20x20-8v2-obstacles40": dict(height=20, width=20, num_predators=8, num_prey=2, num_obstacles=40),
    "paper-30x30-8v2": dict(height=30, width=30, num_predators=8, num_prey=2),
}
#: Named worlds of the paper's experiments; each also exists with a ``-2x2`` suffix (2x2 predators).
PRESETS: dict[str, dict[str, Any]] = {
    **_BASE_PRESETS,
    **{f"{name}-2x2": {**cfg, "predator_size": 2} for name, cfg in _BASE_PRESETS.items()},
}
