"""Environment speed: our batched pursuit world against MAgent2 and PettingZoo SISL pursuit.

Usage::

    OMP_NUM_THREADS=1 python benchmarks/env_throughput.py [--seconds S] [--rounds R] [--device cpu|cuda|auto]

Measures agent-steps per second (agents x env steps per second; every agent's
observation is computed every step; uniformly random actions; the resets of
finished episodes are counted) for

- ours, ``PursuitEnv`` on preset ``paper-20x20-8v2-obstacles40`` with E = 1, 64
  and 1024 worlds (agent-steps/s = E * (N + M) * steps/s, N + M = 10): predators
  draw uniformly from 17 actions, prey from 9 (``torch.randint`` on the env's
  device, inside the timed loop); on CPU, and on CUDA when
  ``torch.cuda.is_available()`` (``--device auto``, the default);
- ours, E = 1, through our PettingZoo adapter
  ``pursuit_marl.parallel_env(preset, prey_policy="random")`` (8 predator agents);
- MAgent2 through its own PettingZoo API (``magent2``), configured as our world
  (``benchmarks/_peers.py`` says how, and what differs).

These contenders are timed **alternately in one process**: R rounds, each giving
every contender one window of S seconds (a window of ours with E >= 64 also holds
at least one whole episode, so its resets are counted in their share); each
figure is the best window of its contender (the least disturbed by other load on
a shared machine). Both the wall-clock rate and the rate per second of this
process's CPU time are kept (``*_cpu`` keys), since the CPU time is what the
work costs when other jobs share the cores. The torch intra-op threads are set
by ``--threads`` (default 1, as are the measurements in docs/benchmarks.md).

Then, informational, each in a child process (``python benchmarks/_peers.py
NAME``; reported as null with the reason if they fail to import, raise or crash):
MAgent2's engine called directly, MAgent2 with the literal predator speed 1, and
PettingZoo's SISL pursuit (``sisl/pursuit_v6``, the current version).

The table is printed first; the LAST line of stdout is one JSON object with the
keys ``ours_E1``, ``ours_E64``, ``ours_E1024``, ``ours_pz_E1``, ``magent2``,
``pettingzoo``, ``ratio_vs_magent2`` (ours_E1024 / magent2),
``ratio_E1_vs_magent2``, ``ratio_pz_vs_magent2`` and extras (``*_cpu``,
``magent2_raw``, ``magent2_pred_speed1``, ``cuda_E*``, ``device``, ``threads``, ``versions``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import traceback
from typing import Any, Callable

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402

import _peers  # noqa: E402  (benchmarks/ is not a package)
from _peers import PeerResult  # noqa: E402
from _smoke import parse_args  # noqa: E402

PRESET = "paper-20x20-8v2-obstacles40"
SMOKE = ["--seconds", "0.1", "--rounds", "1", "--warmup", "0.05", "--sizes", "1,64", "--device", "cpu"]
SIZES = (1, 64, 1024)


# ------------------------------------------------------------------------ ours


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
            predator_actions = torch.randint(0, NUM_PREDATOR_ACTIONS, (E, N), device=dev, generator=gen)
            prey_actions = torch.randint(0, NUM_PREY_ACTIONS, (E, M), device=dev, generator=gen)
            env.step(predator_actions, prey_actions)
        if cuda:
            torch.cuda.synchronize(dev)
        return chunk * E * (N + M)

    return env, step, chunk


def alternate(contenders: dict[str, tuple[Callable[[], int], int]], seconds: float, warmup: float,
              rounds: int) -> dict[str, PeerResult]:
    """Time the contenders in turn: ``rounds`` rounds of one window each (at least ``seconds``
    and at least the contender's minimum number of steps); returns each one's best window."""
    import time

    for step, _ in contenders.values():
        t_end = time.perf_counter() + warmup
        while time.perf_counter() < t_end:
            step()
    windows: dict[str, list[tuple[int, int, float, float]]] = {name: [] for name in contenders}
    for _ in range(rounds):
        for name, (step, min_steps) in contenders.items():
            steps = agent_steps = 0
            c0, t0 = time.process_time(), time.perf_counter()
            while True:
                agent_steps += step()
                steps += 1
                if steps >= min_steps and time.perf_counter() - t0 >= seconds:
                    break
            windows[name].append((steps, agent_steps, time.perf_counter() - t0, time.process_time() - c0))
    out = {}
    for name, ws in windows.items():
        steps, agent_steps, dt, cpu = max(ws, key=lambda w: w[1] / w[2])
        out[name] = PeerResult(name=name, agent_steps_per_s=agent_steps / dt, env_steps_per_s=steps / dt,
                               agents_per_step=agent_steps / steps, steps=sum(w[0] for w in ws), resets=0,
                               seconds=sum(w[2] for w in ws),
                               window_agent_steps_per_s=[w[1] / w[2] for w in ws],
                               notes={"cpu_agent_steps_per_s": max(w[1] / w[3] for w in ws)})
    return out


def contenders_cpu(sizes, include_pz: bool, include_magent2: bool, seed: int, errors: dict[str, str]):
    """name -> (step function, minimum steps per window) of the alternating group on the CPU."""
    from pursuit_marl.env import PursuitConfig

    cfg = PursuitConfig.preset(PRESET)
    out = {}
    for E in sizes:
        _, step, _ = _ours_stepper(cfg, E, "cpu", seed)
        out[f"ours_E{E}"] = (step, cfg.max_steps + 1 if E >= 64 else 0)
    if include_pz:
        import pursuit_marl

        env = pursuit_marl.parallel_env(PRESET, prey_policy="random")
        step, _ = _peers._parallel_env_step_fn(env, np.random.default_rng(seed))
        out["ours_pz_E1"] = (step, 0)
    if include_magent2:
        try:
            env = _peers.magent2_parallel_env(seed=seed)
            step, _ = _peers._parallel_env_step_fn(env, np.random.default_rng(seed))
            out["magent2"] = (step, 0)
        except Exception as exc:  # noqa: BLE001 - a missing peer is reported, not fatal
            errors["magent2"] = f"{type(exc).__name__}: {exc}"
    return out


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


def _parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="seconds per window, default 2")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds (one window per contender each), default 3")
    ap.add_argument("--warmup", type=float, default=0.5, help="warm-up wall time per contender, default 0.5")
    ap.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto",
                    help="auto (default): CPU, plus CUDA when available; cpu / cuda: that device only")
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)), help="numbers of worlds E, default 1,64,1024")
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads, default 1")
    ap.add_argument("--no-peers", action="store_true", help="skip MAgent2 and PettingZoo")
    ap.add_argument("--seed", type=int, default=0)
    args = parse_args(ap, SMOKE, argv)

    import torch

    if args.device == "cuda" and not torch.cuda.is_available():
        ap.error("--device cuda: torch finds no CUDA device")
    return args


def _measure(args: argparse.Namespace, errors: dict[str, str]) -> tuple[dict[str, Any], list]:
    """Every contender's agent-steps/s (``out``) and the table's rows (label, result or None, comment)."""
    import torch

    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    S, W = args.seconds, args.warmup
    out: dict[str, Any] = {}
    rows: list[tuple[str, PeerResult | None, str]] = []
    if args.device in ("auto", "cpu"):
        group = contenders_cpu(sizes, include_pz=True, include_magent2=not args.no_peers, seed=args.seed, errors=errors)
        print(f"  alternating: {', '.join(group)} ...", file=sys.stderr, flush=True)
        results = alternate(group, S, W, args.rounds)
        comments = {"ours_pz_E1": "PettingZoo adapter, 8 agents/step", "magent2": "PettingZoo API, pred speed 1.5"}
        for name, r in results.items():
            out[name] = r.agent_steps_per_s
            out[f"{name}_cpu"] = r.notes["cpu_agent_steps_per_s"]
            rows.append((name, r, comments.get(name, "")))
    if torch.cuda.is_available() and args.device in ("auto", "cuda"):
        from pursuit_marl.env import PursuitConfig

        cfg = PursuitConfig.preset(PRESET)
        group = {f"cuda_E{E}": (_ours_stepper(cfg, E, "cuda", args.seed)[1], cfg.max_steps + 1) for E in sizes}
        for name, r in alternate(group, S, W, args.rounds).items():
            out[name] = r.agent_steps_per_s
            rows.append((name, r, "CUDA"))
    if not args.no_peers:
        for name in ("magent2_raw", "magent2_pred_speed1", "pettingzoo"):
            r = _try(name, lambda: measure_peer_subprocess(name, S * args.rounds, W, args.seed), errors)
            out[name] = r.agent_steps_per_s if r else None
            rows.append((name, r, {"magent2_raw": "engine calls, no PettingZoo",
                                   "magent2_pred_speed1": "PettingZoo API, pred speed 1 (13 actions)",
                                   "pettingzoo": "SISL pursuit_v6, 8 pursuer agents"}[name]))
    for key in ("ours_E1", "ours_E64", "ours_E1024", "ours_pz_E1", "magent2", "pettingzoo"):
        out.setdefault(key, None)  # the keys every run reports, null when not measured
    return out, rows


def _add_ratios(out: dict[str, Any]) -> None:
    def ratio(a, b):
        return None if a is None or not b else a / b

    out["ratio_vs_magent2"] = ratio(out.get("ours_E1024"), out.get("magent2"))
    out["ratio_E1_vs_magent2"] = ratio(out.get("ours_E1"), out.get("magent2"))
    out["ratio_pz_vs_magent2"] = ratio(out.get("ours_pz_E1"), out.get("magent2"))
    out["ratio_vs_pettingzoo"] = ratio(out.get("ours_E1024"), out.get("pettingzoo"))
    for key in ("ours_E1024", "ours_E1", "ours_pz_E1"):
        if out.get(f"{key}_cpu") and out.get("magent2_cpu"):
            out[f"{key}_vs_magent2_cpu"] = out[f"{key}_cpu"] / out["magent2_cpu"]


def _print_table(rows: list, out: dict[str, Any], errors: dict[str, str]) -> None:
    print()
    print(f"{'what':<22} {'agent-steps/s':>14} {'per CPU second':>15} {'env-steps/s':>12} {'agents':>7}  note")
    print("-" * 100)
    for label, r, comment in rows:
        if r is None:
            print(f"{label:<22} {'null':>14} {'':>15} {'':>12} {'':>7}  {errors.get(label, '')}")
        else:
            cpu = r.notes.get("cpu_agent_steps_per_s")
            print(f"{label:<22} {r.agent_steps_per_s:>14,.0f} {_fmt(cpu):>15} {r.env_steps_per_s:>12,.1f} "
                  f"{r.agents_per_step:>7g}  {comment}")
    print("-" * 100)
    for key, text in (("ratio_vs_magent2", "ours E=1024 / MAgent2"), ("ratio_E1_vs_magent2", "ours E=1 / MAgent2"),
                      ("ratio_pz_vs_magent2", "our PettingZoo adapter / MAgent2")):
        value = out[key]
        cpu = out.get({"ratio_vs_magent2": "ours_E1024", "ratio_E1_vs_magent2": "ours_E1",
                       "ratio_pz_vs_magent2": "ours_pz_E1"}[key] + "_vs_magent2_cpu")
        print(f"{text:<34} = {'null' if value is None else f'{value:.2f}'}"
              + ("" if cpu is None else f"  (per CPU second: {cpu:.2f})"))
    print("env-steps/s: step() calls per second (for ours each call steps all E worlds; agents = E x 10).")
    print("How the MAgent2 and PettingZoo worlds differ from ours: see benchmarks/_peers.py.")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = _parse(argv)

    import torch

    torch.set_num_threads(args.threads)
    errors: dict[str, str] = {}
    print(f"# env throughput, preset {PRESET}, {args.rounds} alternating rounds of {args.seconds:g} s windows, "
          f"torch {torch.__version__}, {args.threads} thread(s), {os.cpu_count()} CPUs, "
          f"{platform.processor() or platform.machine()}", file=sys.stderr, flush=True)
    out, rows = _measure(args, errors)
    _add_ratios(out)
    out["threads"] = args.threads
    out["seconds"], out["rounds"] = args.seconds, args.rounds
    out["versions"] = {"torch": torch.__version__, "magent2": _peers.dist_version("magent2"),
                       "pettingzoo": _peers.dist_version("pettingzoo"), "python": platform.python_version()}
    if errors:
        out["errors"] = errors
    _print_table(rows, out, errors)
    print(json.dumps(out), flush=True)
    return out

if __name__ == "__main__":
    main()
