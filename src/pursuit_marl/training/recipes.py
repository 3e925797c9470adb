"""The project's own recipes (beyond the paper): named settings that train a team that beats the greedy one.

The paper's distributed duelling DQN, trained for minutes of CPU, loses to the scripted greedy team at its final
checkpoint (docs/benchmarks.md, "Learning per CPU-minute, and the final checkpoint against the greedy team"):
its blind predators stand still, and it never meets prey that hide. ``team-hunt`` changes what the team knows,
what it learns from and whom it trains against, each measured as an A/B at equal CPU (docs/benchmarks.md,
"The project's recipe against the greedy team"):

- one network shared by all predators, told apart by their index (``mode=centralised``);
- what the team has seen, in every predator's features: where the team last saw each prey and how long ago
  (``obs_team_sightings``), and how stale its picture of each part of the grid is (``obs_team_coverage``);
  the predators of a team share what they see (communication is this world's choice, env/sightings.py);
- potential-based shaping toward the prey the team knows of and for the search (``shaping``,
  ``search_shaping``, training/shaping.py): the learner's signal only; every logged and judged return is the
  world's own reward;
- opponents: half of each episode's worlds play the world's shared trained prey (the evasive kind, which
  hides from predators), half scripted fleeing prey (``flee_share=0.5``).

``pursuit-marl train --recipe team-hunt --preset paper-15x15-4v1 --seeds 0,1,2,3,4 --out runs/x`` starts from
:func:`recipe_settings`; any option given on the command line overrides it. The run's ``config.json`` holds every
resolved field, and ``recipe`` names the recipe it started from.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError
from .prey import committed_prey, portable



@dataclass(frozen=True)
class Recipe:
    """A named starting point for ``train``: settings for every world, and an update schedule per paper world."""

    name: str
    summary: str
    settings: dict[str, Any]
    """TrainConfig fields (flat: learner hyper-parameters too) for every world."""
    world: dict[str, Any]
    """PursuitConfig fields set in every world (``--set``)."""
    schedules: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per preset: the episodes and update schedule measured for it; a world not listed takes ``default_world``'s."""
    default_world: str = "paper-20x20-8v2"

    def config(self, preset: str) -> dict[str, Any]:
        """The flat TrainConfig dict of this recipe in world ``preset``."""
        schedule = self.schedules.get(preset, self.schedules.get(self.default_world, {}))
        # run seed k trains against its world's committed trained prey seed k
        return {"recipe": self.name, "preset": preset, **self.settings, **schedule,
                "prey_checkpoint": str(portable(committed_prey() / preset / "seed{seed}")), "env": dict(self.world)}


_TEAM_HUNT_SCHEDULES = {
    "paper-15x15-4v1": dict(episodes=320, num_envs=64, updates_per_episode=32, batch_size=512, lr=5e-4,
                            target_update=400, replay_capacity=2**17),
    "paper-20x20-8v2": dict(episodes=400, num_envs=16, updates_per_episode=64, batch_size=256, lr=1e-3,
                            target_update=200, replay_capacity=2**17),
}
_TEAM_HUNT = dict(algo="dueling_dqn", mode="centralised", shaping=3.0, search_shaping=3.0, prey="learned",
                  flee_share=0.5, eps_scale=True, eval_points=10, checkpoint_every=50)

RECIPES: dict[str, Recipe] = {
    "team-hunt": Recipe(
        name="team-hunt",
        summary="one shared network that knows what its team has seen, shaped toward the prey and the search, "
                "trained against trained and fleeing prey",
        settings=_TEAM_HUNT,
        world=dict(obs_team_sightings=True, obs_team_coverage=True),
        schedules=_TEAM_HUNT_SCHEDULES,
    ),
    "team-capture": Recipe(
        name="team-capture",
        summary="team-hunt's shared network and team memory, learning from a reward that pays captures only (the "
                "paper's sparse reward without its move penalty), with the scripted capture team's moves in half of "
                "its worlds (demonstrations in its replay, learned with DQfD's large-margin loss)",
        # demo_margin: DQfD's 0.8; with it seed 0 captures 1.37 fleeing prey a game against 0.60 without
        # (docs/benchmarks.md, "A first recipe that learns to capture")
        settings={**_TEAM_HUNT, "teacher": "capture", "teacher_share": 0.5, "demo_margin": 0.8, "cpu_minutes": 10.0},
        world=dict(obs_team_sightings=True, obs_team_coverage=True, reward_mode="sparse", move_penalty=0.0),
        # the teacher's moves cost about as much CPU per step whatever the worlds, so more worlds per step than
        # team-hunt and fewer episodes (docs/benchmarks.md, "A first recipe that learns to capture"). 20x20: an
        # episode of 64 worlds took 13.6 CPU-s against 9.3 for team-hunt's 16, so 110 episodes fit its 30 minutes
        schedules={**_TEAM_HUNT_SCHEDULES,
                   "paper-15x15-4v1": {**_TEAM_HUNT_SCHEDULES["paper-15x15-4v1"], "episodes": 60, "num_envs": 128,
                                       "updates_per_episode": 64},
                   "paper-20x20-8v2": {**_TEAM_HUNT_SCHEDULES["paper-20x20-8v2"], "episodes": 110, "num_envs": 64,
                                       "updates_per_episode": 64, "cpu_minutes": 30.0}},
    ),
}


def recipe_settings(name: str, preset: str) -> dict[str, Any]:
    """The flat TrainConfig settings of recipe ``name`` in world ``preset``; an unknown name is a clear error."""
    if name not in RECIPES:
        raise ConfigError(f"unknown recipe {name!r}; choose one of: {', '.join(sorted(RECIPES))}")
    return RECIPES[name].config(preset)
