"""Environment speed: our batched pursuit world against MAgent2 and PettingZoo SISL pursuit.

Usage::

    python benchmarks/env_throughput.py [--seconds S] [--device cpu|cuda|auto]

Measures agent-steps per second (agents x env steps per second; every agent's
observation is computed every step; uniformly random actions; the resets of
finished episodes are counted) for

- ours, ``PursuitEnv`` on preset ``paper-20x20-8v2-obstacles40`` with E = 1, 64
  and 1024 worlds (agent-steps/s = E * (N + M) * steps/s, N + M = 10): predators
  draw uniformly from 17 actions, prey from 9 (``torch.randint`` on the env's
  device, inside the timed loop). On CPU, and on CUDA when
  ``torch.cuda.is_available()`` (``--device auto``, the default; ``cpu`` or
  ``cuda`` measure one device only). ``torch.set_num_threads`` is left at its
  default; with ``--single-thread`` (on by default when the default is > 1
  thread) the CPU sizes are measured again with 1 thread, because an
  oversubscribed intra-op pool on a small shared machine can be several times
  slower than one thread;
- ours, E = 1, through our PettingZoo adapter
  ``pursuit_marl.parallel_env(preset, prey_policy="random")`` (skipped with a
  note if the adapter is missing or fails);
- the peers of ``benchmarks/_peers.py`` (MAgent2 through its PettingZoo API and
  raw, PettingZoo SISL pursuit), each in a child process (``python
  benchmarks/_peers.py NAME``), reported as null with the reason if they fail
  to import, raise, or crash. What differs between their worlds and ours is listed in
  ``_peers.py``'s docstring.

Each figure is the best of a few equal timing windows after a warm-up (the
machine may be shared). All E worlds of ours start together and, with respawn
on, all truncate together every 400 steps; where the best window holds no
reset (it spans less than an episode: large E on CPU), a second short run of the same world with
``max_steps=1`` (an auto-reset on every step) gives the cost of a reset step
and the reported rate is amortised over a 400-step episode:
``t = t_step + (t_reset_step - t_step) / 400`` (marked "amortised").

The table is printed first; the LAST line of stdout is one JSON object with the
keys ``ours_E1``, ``ours_E64``, ``ours_E1024``, ``magent2``, ``pettingzoo``,
``ratio_vs_magent2`` (ours_E1024 / magent2) and extras (``ours_pz_E1``,
``magent2_raw``, ``magent2_pred_speed1``, ``ratio_E1_vs_magent2``,
``ratio_vs_pettingzoo``, ``ratio_vs_magent2_1thread``,
``cuda_E*``, ``ours_E*_1thread``, ``device``, ``threads``, ``versions``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import time
import traceback
from typing import Any, Callable

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _peers  # noqa: E402  (benchmarks/ is not a package)
from _peers import PeerResult, make_result, timed_loop  # noqa: E402

PRESET = "paper-20x20-8v2-obstacles40"
SIZES = (1, 64, 1024)


# ------------------------------------------------------------------------ ours


class _EpisodeCounter(dict):
    """``counters["resets"]`` for :func:`_peers.timed_loop`: the worlds' episode
    counters summed (read, and so synchronised, only at window boundaries)."""

    def __init__(self, env):
        super().__init__()
        self._env = env

    def __getitem__(self, key):
        assert key == "resets"
        return int(self._env.episode_index.sum())


def _ours_stepper(cfg, E: int, device: str, seed: int = 0):
    """(env, step_fn): step_fn plays ``chunk`` random-action steps (chunk > 1 on
    CUDA, then synchronises) and returns the agent-steps played."""
    import torch

    from pursuit_marl.env import NUM_PREDATOR_ACTIONS, NUM_PREY_ACTIONS, PursuitEnv

    env = PursuitEnv(cfg, num_envs=E, device=device, seed=seed)
    env.reset()
    dev = torch.device(device)
    gen = torch.Generator(device=dev)
    gen.manual_seed(seed)
    N, M = cfg.num_predators, cfg.num_prey
    cuda = dev.type == "cuda"
    chunk = 8 if cuda else 1

    def step() -> int:
        for _ in range(chunk):
            pa = torch.randint(0, NUM_PREDATOR_ACTIONS, (E, N), device=dev, generator=gen)
            qa = torch.randint(0, NUM_PREY_ACTIONS, (E, M), device=dev, generator=gen)
            env.step(pa, qa)
        if cuda:
            torch.cuda.synchronize(dev)
        return chunk * E * (N + M)

    return env, step, chunk


def measure_ours(E: int, device: str, seconds: float, warmup: float, seed: int = 0) -> PeerResult:
    import torch

    from pursuit_marl.env import PursuitConfig

    cfg = PursuitConfig.preset(PRESET)
    env, step, chunk = _ours_stepper(cfg, E, device, seed)
    counters = _EpisodeCounter(env)
    windows = timed_loop(step, seconds, warmup, counters)
    res = make_result(
        f"ours_E{E}",
        windows,
        "",
        notes={"device": device, "E": E, "threads": torch.get_num_threads(), "chunk": chunk},
    )
    res.steps *= chunk
    res.env_steps_per_s *= chunk  # batched step() calls (each steps all E worlds) per second
    res.agents_per_step = float(E * (cfg.num_predators + cfg.num_prey))
    best = max(windows, key=lambda w: w[1] / w[3])
    res.notes["steps_in_best_window"] = best[0] * chunk
    if best[2] == 0:
        # No reset fell in the best window (it spans less than an episode, and all
        # E worlds truncate together): amortise the cost of a reset step instead.
        cfg1 = dataclasses.replace(cfg, max_steps=1)
        _, step1, _ = _ours_stepper(cfg1, E, device, seed)
        w1 = timed_loop(step1, max(0.5, min(seconds / 2, 2.0)), min(warmup, 0.5), {"resets": 0}, windows=2)
        s1, a1, _, dt1 = max(w1, key=lambda w: w[1] / w[3])
        t_step = best[3] / best[1]  # seconds per agent-step without resets
        t_reset = dt1 / a1  # seconds per agent-step when every step auto-resets
        t = t_step + max(0.0, t_reset - t_step) / cfg.max_steps
        res.notes["unamortised_agent_steps_per_s"] = res.agent_steps_per_s
        res.notes["reset_step_agent_steps_per_s"] = a1 / dt1
        res.notes["amortised"] = True
        res.agent_steps_per_s = 1.0 / t
        res.env_steps_per_s = res.agent_steps_per_s / (E * (cfg.num_predators + cfg.num_prey))
    del env
    return res


def measure_ours_pettingzoo(seconds: float, warmup: float, seed: int = 0) -> PeerResult:
    import pursuit_marl

    if not hasattr(pursuit_marl, "parallel_env"):
        raise ImportError("pursuit_marl.parallel_env does not exist (yet)")
    env = pursuit_marl.parallel_env(PRESET, prey_policy="random")
    return _peers.measure_parallel_env(
        env,
        "ours_pz_E1",
        "",
        seconds,
        warmup,
        seed,
        notes={"api": "pursuit_marl.parallel_env(prey_policy='random')", "agents": len(env.possible_agents)},
    )


# ----------------------------------------------------------------------- peers


def measure_peer_subprocess(name: str, seconds: float, warmup: float, seed: int) -> PeerResult:
    """One peer of ``_peers.PEERS`` measured in a child process (``python _peers.py NAME``)."""
    import signal
    import subprocess

    cmd = [sys.executable, os.path.join(os.path.dirname(os.path.abspath(__file__)), "_peers.py"), name,
           "--seconds", str(seconds), "--warmup", str(warmup), "--seed", str(seed)]
    budget = 120 + 10 * (seconds + warmup)
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=budget)
    except subprocess.TimeoutExpired:
        raise RuntimeError(f"no result within {budget:.0f} s") from None
    if proc.returncode != 0:
        if proc.returncode < 0:
            why = f"killed by {signal.Signals(-proc.returncode).name}"
        else:
            why = f"exit status {proc.returncode}"
        tail = (proc.stderr.strip().splitlines() or [""])[-1]
        raise RuntimeError(f"{why}: {tail}" if tail else why)
    data = json.loads(proc.stdout.strip().splitlines()[-1])
    return PeerResult(**data)


# ------------------------------------------------------------------------ main


def _try(label: str, fn: Callable[[], PeerResult], errors: dict[str, str]) -> PeerResult | None:
    t0 = time.perf_counter()
    print(f"  measuring {label} ...", file=sys.stderr, flush=True)
    try:
        res = fn()
    except BaseException as exc:  # noqa: BLE001 - a failing peer is reported, not fatal
        if isinstance(exc, KeyboardInterrupt):
            raise
        reason = f"{type(exc).__name__}: {exc}"
        errors[label] = reason
        print(f"  {label}: FAILED ({reason})", file=sys.stderr, flush=True)
        if os.environ.get("BENCH_TRACEBACK"):
            traceback.print_exc()
        return None
    print(f"  {label}: {res.agent_steps_per_s:,.0f} agent-steps/s ({time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)
    return res


def _fmt(x: float | None) -> str:
    return "null" if x is None else f"{x:,.0f}"


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=4.0, help="timed wall time per figure (after warm-up), default 4")
    ap.add_argument("--warmup", type=float, default=0.5, help="warm-up wall time per figure, default 0.5")
    ap.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto",
                    help="auto (default): CPU, plus CUDA when available; cpu / cuda: that device only")
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)), help="numbers of worlds E, default 1,64,1024")
    ap.add_argument("--single-thread", dest="single_thread", action=argparse.BooleanOptionalAction, default=None,
                    help="also measure CPU with torch.set_num_threads(1) (default: when the default is > 1 thread)")
    ap.add_argument("--no-peers", action="store_true", help="skip MAgent2 and PettingZoo")
    ap.add_argument("--peers-in-process", action="store_true",
                    help="measure the peers in this process (default: one child process each, so a crash is reported)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    import torch

    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    cuda_ok = torch.cuda.is_available()
    if args.device == "cuda" and not cuda_ok:
        ap.error("--device cuda: torch finds no CUDA device")
    devices = {"auto": ["cpu"] + (["cuda"] if cuda_ok else []), "cpu": ["cpu"], "cuda": ["cuda"]}[args.device]
    primary = devices[0]
    default_threads = torch.get_num_threads()
    single = args.single_thread if args.single_thread is not None else default_threads > 1
    S, W = args.seconds, args.warmup

    errors: dict[str, str] = {}
    rows: list[tuple[str, PeerResult | None, str]] = []  # (label, result, comment)
    out: dict[str, Any] = {}

    print(f"# env throughput, preset {PRESET}, {S:g} s per figure (best of 3 windows), "
          f"torch {torch.__version__}, {default_threads} threads by default, "
          f"{os.cpu_count()} CPUs, {platform.processor() or platform.machine()}", file=sys.stderr, flush=True)

    for dev in devices:
        for E in sizes:
            label = f"ours E={E} {dev}"
            r = _try(label, lambda: measure_ours(E, dev, S, W, args.seed), errors)
            key = f"ours_E{E}" if dev == primary else f"{dev}_E{E}"
            out[key] = r.agent_steps_per_s if r else None
            rows.append((label, r, "amortised reset" if r and r.notes.get("amortised") else ""))
    if single and "cpu" in devices:
        torch.set_num_threads(1)
        try:
            for E in sizes:
                label = f"ours E={E} cpu 1 thread"
                r = _try(label, lambda: measure_ours(E, "cpu", S, W, args.seed), errors)
                out[f"ours_E{E}_1thread"] = r.agent_steps_per_s if r else None
                rows.append((label, r, "amortised reset" if r and r.notes.get("amortised") else ""))
        finally:
            torch.set_num_threads(default_threads)

    r = _try("ours E=1 PettingZoo adapter", lambda: measure_ours_pettingzoo(S, W, args.seed), errors)
    out["ours_pz_E1"] = r.agent_steps_per_s if r else None
    rows.append(("ours E=1 PettingZoo adapter", r, f"{r.agents_per_step:g} agents/step" if r else ""))

    if not args.no_peers:
        comments = {
            "magent2": "PettingZoo API, pred speed 1.5 (17 actions)",
            "magent2_raw": "engine calls, no PettingZoo",
            "magent2_pred_speed1": "PettingZoo API, pred speed 1 (13 actions)",
            "pettingzoo": "SISL pursuit, 8 pursuer agents",
        }
        for name, fn in _peers.PEERS.items():
            if args.peers_in_process:
                r = _try(name, lambda: fn(S, W, args.seed), errors)
            else:
                r = _try(name, lambda: measure_peer_subprocess(name, S, W, args.seed), errors)
            out[name] = r.agent_steps_per_s if r else None
            rows.append((name, r, comments.get(name, "")))
    else:
        out["magent2"] = out["pettingzoo"] = None
        errors["peers"] = "skipped (--no-peers)"

    for key in ("ours_E1", "ours_E64", "ours_E1024", "magent2", "pettingzoo"):
        out.setdefault(key, None)  # the keys every run reports, null when not measured

    def ratio(a, b):
        return None if a is None or not b else a / b

    out["ratio_vs_magent2"] = ratio(out.get("ours_E1024"), out.get("magent2"))
    out["ratio_E1_vs_magent2"] = ratio(out.get("ours_E1"), out.get("magent2"))
    out["ratio_vs_pettingzoo"] = ratio(out.get("ours_E1024"), out.get("pettingzoo"))
    if "ours_E1024_1thread" in out:
        out["ratio_vs_magent2_1thread"] = ratio(out.get("ours_E1024_1thread"), out.get("magent2"))
    out["device"] = primary
    out["threads"] = default_threads
    out["seconds"] = S
    out["versions"] = {
        "torch": torch.__version__,
        "magent2": _peers.dist_version("magent2"),
        "pettingzoo": _peers.dist_version("pettingzoo"),
        "python": platform.python_version(),
    }
    if errors:
        out["errors"] = errors

    # ---- table
    print()
    print(f"{'what':<34} {'agent-steps/s':>15} {'env-steps/s':>13} {'agents':>7}  note")
    print("-" * 100)
    for label, r, comment in rows:
        if r is None:
            print(f"{label:<34} {'null':>15} {'':>13} {'':>7}  {errors.get(label, '')}")
        else:
            print(f"{label:<34} {r.agent_steps_per_s:>15,.0f} {r.env_steps_per_s:>13,.1f} "
                  f"{r.agents_per_step:>7g}  {comment}")
    print("-" * 100)
    print(f"ours E=1024 / MAgent2 = {out['ratio_vs_magent2']:.2f}" if out["ratio_vs_magent2"] is not None
          else "ours E=1024 / MAgent2 = null")
    print(f"ours E=1 / MAgent2    = {out['ratio_E1_vs_magent2']:.3f}" if out["ratio_E1_vs_magent2"] is not None
          else "ours E=1 / MAgent2    = null")
    if out.get("ratio_vs_magent2_1thread") is not None:
        print(f"ours E=1024 (1 thread) / MAgent2 = {out['ratio_vs_magent2_1thread']:.2f}")
    print("env-steps/s: step() calls per second (for ours each call steps all E worlds; agents = E x 10).")
    print("How the MAgent2 and PettingZoo worlds differ from ours: see benchmarks/_peers.py.")
    print(json.dumps(out), flush=True)
    return out


if __name__ == "__main__":
    main()
