"""Peer environments for the speed benchmark (``benchmarks/env_throughput.py``).

Each ``measure_*`` function builds one peer world configured as close to ours
(``paper-20x20-8v2-obstacles40``: 20x20 cells, 8 predators 1x1, 2 prey, 40
obstacles, view radius 3 / 4, 400-step episodes) as the peer allows, drives it
with uniformly random actions for every agent, and returns a :class:`PeerResult`
whose ``agent_steps_per_s`` is (agents acting in a step, summed over steps) /
seconds. Every agent's observation is computed on every step (both peers do
that inside ``step``), and the resets of finished episodes happen inside the
timed loop. Each measurement runs a short warm-up, then a fixed wall-time
budget split into a few windows; the best window is reported (the machine may
be shared, and the best window is the least disturbed one).

Peers and what differs from our world
-------------------------------------

**MAgent2** (``magent2``, C++ gridworld engine, single-threaded in the PyPI
wheel: ``libmagent.so`` is not linked against OpenMP). We build a custom
``magent2.gridworld.Config`` (the pattern of
``magent2/environments/adversarial_pursuit/adversarial_pursuit.py``'s
``get_config``) and drive it through MAgent2's own PettingZoo parallel API, a
subclass of ``magent2.environments.magent_env.magent_parallel_env`` (figure
``magent2``); the same engine is also driven directly (``GridWorld.set_action`` /
``step`` / ``get_observation`` / ``get_reward`` / ``clear_dead``, figure
``magent2_raw``). What is matched: 20x20 free interior, 40 random walls, 8
predators 1x1, 2 prey 1x1, circular views of radius 3 (7x7) and 4 (9x9) with
the same "Euclidean distance <= R" rule, attacks on the 8 neighbouring cells,
400-step episodes (truncation), random placement at every reset. What differs:

1. *Border walls.* MAgent2's ``Map::reset`` turns the outermost ring of the
   map into walls, so ``map_size=22`` is used to get our 20x20 playable area
   (outside the grid counts as wall for us too, so views agree). The
   ``adversarial_pursuit_v4.parallel_env(map_size=20)`` shortcut would give an
   18x18 interior and the agent counts of its own formula (predators 2x2,
   5 of them, 10 prey and 12 walls at 20x20), which is why it is not used.
2. *Minimum map size.* ``adversarial_pursuit`` asserts ``map_size >= 7``; a
   custom config has no such check (22 is far above it anyway).
3. *Speed means move radius, moves are teleports.* A MAgent2 move action picks
   any cell of a disc of radius ``speed`` around the agent and jumps there if
   that cell is free at that moment (no path, no sub-steps). Predators: our
   speed 1 with 8 directions is MAgent2 ``speed=1.5`` (a 3x3 disc: stay + 8
   one-cell moves); MAgent2 ``speed=1`` would allow only stay + N/E/S/W. The
   figure ``magent2`` uses 1.5 (the closer match), ``magent2_pred_speed1`` the
   literal ``speed=1``. Prey: our 1.5 cells per step on average (alternating
   1 and 2 cells along a path) cannot be expressed; ``speed=1.5`` (as in
   ``adversarial_pursuit``) gives one-cell moves in 8 directions, and
   ``speed=2`` would be a 13-cell disc (2 cells only straight N/E/S/W).
4. *Action spaces.* With predator speed 1.5 and ``attack_range=CircleRange(1.5)``
   a predator has 9 moves + 8 attacks = 17 actions (ours: 17, in another order:
   MAgent2 lists the 3x3 disc row by row with stay in the middle, index 4,
   then the 8 attack cells); with the literal ``speed=1`` it has 5 + 8 = 13.
   Prey have 9 (ours 9). The attack radius is 1.5, not 1: MAgent2's attack disc
   for a 1x1 body keeps cells with 0.5 < distance < radius, so radius 1 would
   reach only the 4 orthogonal neighbours; 1.5 reaches all 8 (distance <= sqrt 2).
5. *Move resolution.* MAgent2 applies moves one agent after another in buffer
   order (the shuffle is commented out in ``GridWorld::step``), each into the
   cells free at that moment, so an agent may enter a cell vacated earlier in
   the same step; ours resolves claims simultaneously in one-cell sub-steps
   with a fresh random priority permutation.
6. *No capture rule.* MAgent2 has hit points and damage, not "k >= 4 distinct
   predators in the same step". As in ``adversarial_pursuit`` an attack is a
   tag (``damage=0``): +1 to the tagging predator and -1 to the prey per tag,
   nothing is ever captured, so the prey never respawn and 10 agents act every
   step. Our graded reward (+k to each of k hitters), capture, respawn and the
   per-k hit counts are not modelled; nor are priorities.
7. *Observations.* MAgent2 gives float32 (H, W, 5) views: wall, own group
   presence, own group hp, other group presence, other group hp (the agent
   itself is in its own presence channel); there is no mask channel (cells
   outside the disc are just 0). Ours is uint8 (4, h, w) with a visibility
   mask, "other predators" excluding oneself. MAgent2's engine also fills a
   feature vector (embedding 10, last action, last reward) every step; the
   PettingZoo wrapper drops it with ``extra_features=False`` (the default),
   ours always returns features. MAgent2's wrapper returns per-agent dicts of
   copies; ours returns batched tensors.
8. *A wrapper bug is worked around.* ``magent_parallel_env.reset`` in magent2
   0.3.4 counts the team sizes before placing the agents, so after every
   reset they are 0 and the next step passes empty action arrays that the C++
   engine reads past (garbage actions; with random attacks the process dies
   with "corrupted size vs. prev_size" or a segfault within a few thousand
   steps). The subclass recounts them after ``generate_map`` (as ``__init__``
   does); it costs nothing measurable.
9. *Placement.* MAgent2 draws walls and agents by rejection sampling of random
   blank cells; ours draws uniformly from free cells (the same law).

**PettingZoo SISL pursuit** (``sisl/pursuit_v6`` from PettingZoo 1.28's registry,
``pettingzoo.make("parallel", "sisl/pursuit_v6", ...)``; older releases' newest
``pettingzoo.sisl.pursuit_v*`` module where ``make`` does not exist; pure Python /
NumPy, parallel API over the AEC env): ``x_size=20,
y_size=20, n_pursuers=8, n_evaders=2, max_cycles=400``, other arguments
default. Differs: only the 8 pursuers are agents (the 2 evaders move by SISL's
internal random policy and get no observations, so agent-steps count 8 per
step, not 10); no obstacles (rectangle map); 5 actions (stay + N/E/S/W), no
attack action; square 7x7 views (``obs_range=7``) with 3 float channels
(wall, pursuer count, evader count); an evader is removed when surrounded
(``surround=True``, ``n_catch=2``) and the episode terminates when none is
left.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import numpy as np

#: Our world's numbers that the peers are configured after.
GRID = 20
NUM_PREDATORS = 8
NUM_PREY = 2
NUM_OBSTACLES = 40
PREDATOR_VIEW_RADIUS = 3
PREY_VIEW_RADIUS = 4
MAX_STEPS = 400


@dataclass
class PeerResult:
    """One throughput measurement: rates of the best timing window; ``steps``,
    ``resets`` and ``seconds`` are totals over all windows."""

    name: str
    agent_steps_per_s: float
    env_steps_per_s: float
    agents_per_step: float
    steps: int
    resets: int
    seconds: float
    version: str = ""
    window_agent_steps_per_s: list[float] = field(default_factory=list)
    notes: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def timed_loop(
    step_fn: Callable[[], int],
    seconds: float,
    warmup: float,
    counters: dict[str, int],
    windows: int = 3,
) -> list[tuple[int, int, int, float]]:
    """Call ``step_fn`` (returns the number of agents that acted) for ``warmup``, then
    for ``seconds`` of wall time split into ``windows`` equal windows; returns
    (steps, agent_steps, resets, elapsed) of each window, resets read from
    ``counters["resets"]`` (kept up to date by ``step_fn``)."""
    t_end = time.perf_counter() + warmup
    while time.perf_counter() < t_end:
        step_fn()
    windows = max(1, windows)
    out = []
    for _ in range(windows):
        steps = agent_steps = 0
        resets0 = counters["resets"]
        t0 = time.perf_counter()
        t_end = t0 + seconds / windows
        while True:
            agent_steps += step_fn()
            steps += 1
            now = time.perf_counter()
            if now >= t_end:
                break
        out.append((steps, agent_steps, counters["resets"] - resets0, now - t0))
    return out


def make_result(
    name: str, windows: list[tuple[int, int, int, float]], version: str, notes: dict[str, Any]
) -> PeerResult:
    """Rates of the best window (the one least disturbed by other load on the machine)."""
    steps, agent_steps, _, dt = max(windows, key=lambda w: w[1] / w[3])
    return PeerResult(
        name=name,
        agent_steps_per_s=agent_steps / dt,
        env_steps_per_s=steps / dt,
        agents_per_step=agent_steps / steps,
        steps=sum(w[0] for w in windows),
        resets=sum(w[2] for w in windows),
        seconds=sum(w[3] for w in windows),
        version=version,
        window_agent_steps_per_s=[w[1] / w[3] for w in windows],
        notes=notes,
    )


def dist_version(dist: str) -> str:
    try:
        from importlib.metadata import version

        return version(dist)
    except Exception:  # pragma: no cover - metadata missing
        return "?"


def _parallel_env_step_fn(env, rng: np.random.Generator) -> tuple[Callable[[], int], dict[str, int]]:
    """Random-action stepping of a PettingZoo ParallelEnv that resets (inside the
    step function, so inside the timed loop) when no agent is left."""
    env.reset(seed=0)
    n_actions = {a: int(env.action_space(a).n) for a in env.possible_agents}
    counters = {"resets": 0}

    def step() -> int:
        agents = env.agents
        if not agents:
            env.reset()
            counters["resets"] += 1
            agents = env.agents
        n = np.fromiter((n_actions[a] for a in agents), dtype=np.int64, count=len(agents))
        acts = (rng.random(len(agents)) * n).astype(np.int64).tolist()
        env.step(dict(zip(agents, acts)))
        return len(agents)

    return step, counters


def measure_parallel_env(
    env, name: str, version: str, seconds: float = 4.0, warmup: float = 0.5, seed: int = 0,
    notes: dict[str, Any] | None = None,
) -> PeerResult:
    """Agent-steps/s of any PettingZoo ParallelEnv under uniformly random actions."""
    step, counters = _parallel_env_step_fn(env, np.random.default_rng(seed))
    windows = timed_loop(step, seconds, warmup, counters)
    return make_result(name, windows, version, notes or {})


# --------------------------------------------------------------------- MAgent2


def magent2_config(
    *,
    map_size: int = GRID + 2,
    predator_speed: float = 1.5,
    prey_speed: float = 1.5,
    attack_radius: float = 1.5,
    seed: int | None = None,
):
    """A ``magent2.gridworld.Config`` for our world (see the module docstring)."""
    import magent2

    gw = magent2.gridworld
    cfg = gw.Config()
    cfg.set({"map_width": map_size, "map_height": map_size})
    cfg.set({"minimap_mode": False})
    cfg.set({"embedding_size": 10})
    if seed is not None:
        cfg.set({"seed": seed})
    predator = cfg.register_agent_type(
        "predator",
        {
            "width": 1,
            "length": 1,
            "hp": 1,
            "speed": predator_speed,
            "view_range": gw.CircleRange(PREDATOR_VIEW_RADIUS),
            "attack_range": gw.CircleRange(attack_radius),
            "attack_penalty": 0.0,
        },
    )
    prey = cfg.register_agent_type(
        "prey",
        {
            "width": 1,
            "length": 1,
            "hp": 1,
            "speed": prey_speed,
            "view_range": gw.CircleRange(PREY_VIEW_RADIUS),
            "attack_range": gw.CircleRange(0),
        },
    )
    predator_group = cfg.add_group(predator)
    prey_group = cfg.add_group(prey)
    a = gw.AgentSymbol(predator_group, index="any")
    b = gw.AgentSymbol(prey_group, index="any")
    # A tag, as in adversarial_pursuit: damage 0, so no prey is ever removed.
    cfg.add_reward_rule(gw.Event(a, "attack", b), receiver=[a, b], value=[1, -1])
    return cfg


def _magent2_generate_map(engine) -> None:
    predators, prey = engine.get_handles()
    engine.add_walls(method="random", n=NUM_OBSTACLES)
    engine.add_agents(predators, method="random", n=NUM_PREDATORS)
    engine.add_agents(prey, method="random", n=NUM_PREY)


def magent2_parallel_env(*, max_cycles: int = MAX_STEPS, predator_speed: float = 1.5, seed: int | None = 0):
    """Our world in MAgent2, as a PettingZoo ``ParallelEnv`` (MAgent2's own wrapper)."""
    import magent2
    from magent2.environments.magent_env import magent_parallel_env

    map_size = GRID + 2  # + the border ring of walls

    class PursuitLikeParallelEnv(magent_parallel_env):
        metadata = {"render_modes": ["human", "rgb_array"], "name": "pursuit_like", "render_fps": 5}

        def __init__(self):
            engine = magent2.GridWorld(
                magent2_config(map_size=map_size, predator_speed=predator_speed, seed=seed),
                map_size=map_size,
            )
            super().__init__(
                engine,
                engine.get_handles(),
                ["predator", "prey"],
                map_size,
                max_cycles,
                [-float(NUM_PREDATORS), float(NUM_PREDATORS)],  # reward range: tags per step
                False,  # minimap_mode
                False,  # extra_features
                None,  # render_mode
            )

        def generate_map(self):
            _magent2_generate_map(self.env)

        def reset(self, seed=None, options=None):
            # magent2 0.3.4's reset counts team_sizes before generate_map: recount
            # (see the module docstring, item 8).
            out = super().reset(seed=seed, options=options)
            self.team_sizes = [self.env.get_num(h) for h in self.handles]
            return out

    return PursuitLikeParallelEnv()


def measure_magent2(
    seconds: float = 4.0, warmup: float = 0.5, seed: int = 0, predator_speed: float = 1.5
) -> PeerResult:
    """MAgent2 through its PettingZoo parallel API (custom config, see module docstring)."""
    env = magent2_parallel_env(predator_speed=predator_speed, seed=seed)
    pred, prey = env.possible_agents[0], env.possible_agents[-1]
    name = "magent2" if predator_speed == 1.5 else f"magent2_pred_speed{predator_speed:g}"
    return measure_parallel_env(
        env,
        name,
        dist_version("magent2"),
        seconds,
        warmup,
        seed,
        notes={
            "api": "PettingZoo parallel (magent_parallel_env subclass)",
            "map_size": GRID + 2,
            "predator_speed": predator_speed,
            "predator_actions": int(env.action_space(pred).n),
            "prey_actions": int(env.action_space(prey).n),
            "predator_obs": [int(x) for x in env.observation_space(pred).shape],
            "prey_obs": [int(x) for x in env.observation_space(prey).shape],
        },
    )


def measure_magent2_speed1(seconds: float = 4.0, warmup: float = 0.5, seed: int = 0) -> PeerResult:
    """As :func:`measure_magent2` with the literal predator ``speed=1`` (13 actions)."""
    return measure_magent2(seconds, warmup, seed, predator_speed=1.0)


def measure_magent2_raw(
    seconds: float = 4.0, warmup: float = 0.5, seed: int = 0, predator_speed: float = 1.5
) -> PeerResult:
    """The same MAgent2 world driven through the engine directly (no PettingZoo dicts)."""
    import magent2

    map_size = GRID + 2
    engine = magent2.GridWorld(
        magent2_config(map_size=map_size, predator_speed=predator_speed, seed=seed),
        map_size=map_size,
    )
    handles = engine.get_handles()
    n_actions = [int(engine.get_action_space(h)[0]) for h in handles]
    rng = np.random.default_rng(seed)
    state = {"frames": 0, "resets": 0}

    def reset() -> None:
        engine.reset()
        _magent2_generate_map(engine)
        for h in handles:
            engine.get_observation(h)
        state["frames"] = 0

    reset()

    def step() -> int:
        if state["frames"] >= MAX_STEPS:
            reset()
            state["resets"] += 1
        acted = 0
        for h, na in zip(handles, n_actions):
            n = engine.get_num(h)
            engine.set_action(h, rng.integers(0, na, size=n, dtype=np.int32))
            acted += n
        engine.step()
        for h in handles:
            engine.get_observation(h)
            engine.get_reward(h)
        engine.clear_dead()
        state["frames"] += 1
        return acted

    windows = timed_loop(step, seconds, warmup, state)
    return make_result(
        "magent2_raw",
        windows,
        dist_version("magent2"),
        notes={
            "api": "magent2.GridWorld set_action/step/get_observation/get_reward/clear_dead",
            "map_size": map_size,
            "predator_actions": n_actions[0],
            "prey_actions": n_actions[1],
            "predator_view": [int(x) for x in engine.get_view_space(handles[0])],
            "prey_view": [int(x) for x in engine.get_view_space(handles[1])],
        },
    )


# ------------------------------------------------------------ PettingZoo SISL


def _sisl_pursuit_parallel_env(**kwargs):
    """SISL pursuit through PettingZoo's registry (``sisl/pursuit_v6``, PettingZoo >= 1.28), or
    the newest ``pettingzoo.sisl.pursuit_v*`` module of older releases; returns (env, its name)."""
    import pettingzoo

    if hasattr(pettingzoo, "make"):
        return pettingzoo.make("parallel", "sisl/pursuit_v6", **kwargs), "pettingzoo.make('parallel', 'sisl/pursuit_v6')"
    import importlib

    for version in (6, 5, 4):
        try:
            mod = importlib.import_module(f"pettingzoo.sisl.pursuit_v{version}")
            return mod.parallel_env(**kwargs), f"{mod.__name__}.parallel_env"
        except ImportError:
            continue
    raise ImportError("no SISL pursuit in this PettingZoo (install pettingzoo[sisl])")


def measure_pettingzoo(seconds: float = 4.0, warmup: float = 0.5, seed: int = 0) -> PeerResult:
    """PettingZoo SISL pursuit, parallel API, 20x20, 8 pursuers, 2 evaders, 400 cycles."""
    env, api = _sisl_pursuit_parallel_env(
        x_size=GRID, y_size=GRID, n_pursuers=NUM_PREDATORS, n_evaders=NUM_PREY, max_cycles=MAX_STEPS
    )
    env.reset(seed=seed)
    a0 = env.possible_agents[0]
    return measure_parallel_env(
        env,
        "pettingzoo",
        dist_version("pettingzoo"),
        seconds,
        warmup,
        seed,
        notes={
            "api": api,
            "pursuer_actions": int(env.action_space(a0).n),
            "pursuer_obs": [int(x) for x in env.observation_space(a0).shape],
            "evaders_are_agents": False,
        },
    )


#: name -> measuring function ``f(seconds, warmup, seed) -> PeerResult``, in run order.
PEERS: dict[str, Callable[..., PeerResult]] = {
    "magent2": measure_magent2,
    "magent2_raw": measure_magent2_raw,
    "magent2_pred_speed1": measure_magent2_speed1,
    "pettingzoo": measure_pettingzoo,
}


#: --smoke: SISL pursuit (pettingzoo[sisl]) for a tenth of a second.
SMOKE = ["pettingzoo", "--seconds", "0.1", "--warmup", "0.05"]


def main(argv: list[str] | None = None) -> None:
    """``python benchmarks/_peers.py NAME [--seconds S] [--warmup W] [--seed K]``: one
    peer's measurement; the last stdout line is its :class:`PeerResult` as JSON.
    ``env_throughput.py`` runs the informational peers this way, in a child process, so
    that a crash inside a peer's C++ engine is reported instead of ending the benchmark
    (MAgent2 through its PettingZoo API runs in the benchmark's own process, alternating
    with ours)."""
    import argparse
    import json

    from _smoke import parse_args

    ap = argparse.ArgumentParser(description="Measure one peer environment's agent-steps/s.")
    ap.add_argument("name", choices=sorted(PEERS))
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--warmup", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=0)
    args = parse_args(ap, SMOKE, argv)
    res = PEERS[args.name](args.seconds, args.warmup, args.seed)
    print(json.dumps(res.as_dict()), flush=True)


if __name__ == "__main__":
    main()
