"""Side-by-side timings of the ensemble learner against a naive loop of separate networks.

``python benchmarks/_learner_bench.py [--threads 2] [--rounds 7]`` prints ratios
(ensemble speed / naive speed), each the median over rounds in which the two are
timed one after the other, so that load from other processes hits both alike, by
wall clock and by this process's CPU time (with ``--threads 1`` the CPU-time figures
are what an idle machine would show; with more threads they include OpenMP spinning).

``bench_update`` takes ``precision``: "float32", or "bfloat16", where the learner is built
with ``precision="bfloat16"`` and the naive loop runs under the same ``torch.autocast``.

update  one DQN update of N=8 agents, batch 512, default MLP torso and duelling head:
        ``DQNLearner.update(batch)`` vs a loop over 8 ``nn.Module`` networks, each with
        its own target network and ``torch.optim.Adam``, on the same pre-sampled batch;
        also ``DQNLearner.update()`` with its own replay sampling.
act     epsilon-greedy actions for E=64 worlds x N=8 agents: ``DQNLearner.act`` vs a loop
        over the 8 networks (each batched over the 64 worlds), and vs a loop over all
        E*N (world, agent) pairs with one forward each.
floor   the matrix products alone of an update or of an action selection (the same bmm
        shapes, nothing else): no implementation of the same network in the same precision
        can be faster, so naive time / floor time bounds any ensemble's ratio.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Callable

import torch
import torch.nn.functional as F
from torch import nn

from pursuit_marl.learners.precision import forward_precision
from pursuit_marl.learners.dqn import DQNConfig, DQNLearner
from pursuit_marl.learners.ensemble import copy_network_member_to_torch
from pursuit_marl.learners.replay import ReplayBatch
from pursuit_marl.learners.transition import Transition

VIEW, FEAT, ACTIONS = (4, 7, 7), 28, 17


class NaiveQNet(nn.Module):
    """One agent's duelling MLP, the same architecture as the default ensemble member."""

    def __init__(self, hidden=(256, 256)):
        super().__init__()
        sizes = [4 * 7 * 7 + FEAT, *hidden]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes, sizes[1:]))
        self.value, self.advantage = nn.Linear(sizes[-1], 1), nn.Linear(sizes[-1], ACTIONS)

    def forward(self, view, feat):
        x = torch.cat([view.float().flatten(1), feat], dim=1)
        for layer in self.layers:
            x = F.relu(layer(x))
        a = self.advantage(x)
        return self.value(x) + a - a.mean(dim=1, keepdim=True)


_CPU_RATES: list[float] = []  # calls per CPU-second of the latest _timeit, read by the bench functions


def _timeit(fn: Callable[[], object], min_time: float) -> float:
    """Calls per wall-clock second of fn, repeated for at least min_time seconds.

    Also appends calls per second of this process's CPU time to ``_CPU_RATES``: with one
    thread that is what the wall clock would show on an idle machine.
    """
    fn()
    n, start, cpu = 0, time.perf_counter(), time.process_time()
    while True:
        fn()
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_time:
            _CPU_RATES.append(n / max(time.process_time() - cpu, 1e-9))
            return n / elapsed


def _median_ratio(num: list[float], den: list[float]) -> float:
    return statistics.median(a / b for a, b in zip(num, den))


DIMS = (4 * 7 * 7 + FEAT, 256, 256, 1 + ACTIONS)  # layer widths of the default network (duelling V and A as one)


def matmul_floor(kind: str, precision: str = "float32", n: int = 8, rows: int = 512, min_time: float = 1.0) -> float:
    """Seconds for just the batched matrix products of one update ("update") or act ("act")."""
    dt = torch.float32 if precision == "float32" else torch.bfloat16
    g = torch.Generator().manual_seed(0)
    layers = list(zip(DIMS, DIMS[1:]))
    xs = [torch.randn(n, rows, i, generator=g).to(dt) for i, _ in layers]
    ws = [torch.randn(n, i, o, generator=g).to(dt) for i, o in layers]
    gs = [torch.randn(n, rows, o, generator=g).to(dt) for _, o in layers]

    def forward():
        for x, w in zip(xs, ws):
            torch.bmm(x, w)

    def update():
        forward()  # online network on s
        forward()  # target network on s'
        for k, (x, w, gr) in enumerate(zip(xs, ws, gs)):
            torch.bmm(x.transpose(1, 2), gr)  # weight gradient
            if k > 0:
                torch.bmm(gr, w.transpose(1, 2))  # input gradient (none for the first layer)

    fn = update if kind == "update" else forward
    return 1.0 / max(_timeit(fn, min_time) for _ in range(3))


def _learner(n, e, batch, capacity=2**16, precision="float32", seeds=(0,), device="cpu"):
    cfg = DQNConfig(batch_size=batch, replay_capacity=capacity, precision=precision)
    return DQNLearner(cfg, num_agents=n, num_envs=e, view_shape=VIEW, feature_size=FEAT, num_actions=ACTIONS,
                      seeds=tuple(seeds), device=device)


def update_flops(learner: DQNLearner, batch: int) -> float:
    """FLOPs of one update: online forward and backward (~3 forwards) on s, target forward on s', per row."""
    macs = sum(p.numel() for name, p in learner.online.named_parameters() if name.endswith("weight"))
    return 2.0 * macs * batch * 4


def update_shapes(n_nets: int, batch: int) -> list[tuple[int, int, int, int]]:
    """The (members, rows, in, out) products of one update of the default network (forward layers)."""
    return [(n_nets, batch, i, o) for i, o in zip(DIMS, DIMS[1:])]


def product_dtype(precision: str, device: str = "cpu") -> torch.dtype:
    """The dtype an update of ``precision`` really multiplies in on ``device``: bfloat16 under autocast, but
    float32 where the learners emulate bfloat16 (a CPU without bfloat16 units: learners/precision.py), so that
    the update's fraction of the peak compares it with the products it runs."""
    from pursuit_marl.learners.precision import bfloat16_arithmetic

    if precision == "float32" or bfloat16_arithmetic(torch.device(device)) == "emulated":
        return torch.float32
    return torch.bfloat16


def matmul_peak(dtype: torch.dtype, shapes: list[tuple[int, int, int, int]], threads: list[int],
                device: str = "cpu", seconds: float = 0.6) -> tuple[float, str]:
    """The best FLOP/s of a matrix product in ``dtype`` over square products (512^2 up to 2048^2), the given
    batched shapes (members, rows, in, out) and thread counts; and which shape/threads gave it. A rate
    measured this way bounds every update that uses these products, so a fraction of it stays <= 1.
    The squares grow only while one product takes under ``seconds``: where a precision has no fast kernels
    (bfloat16 on a CPU without AVX-512 BF16 runs at about 1 GFLOP/s) one 2048^2 product takes 20 s."""
    before = torch.get_num_threads()
    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)
    best, which = 0.0, ""

    def timed(m: int, r: int, i: int, o: int, t: int) -> float:
        """The seconds of one (warm-up) product; the best rate of three timings goes into ``best``."""
        nonlocal best, which
        g = torch.Generator().manual_seed(0)
        a = torch.randn(m, r, i, generator=g).to(device=device, dtype=dtype)
        b = torch.randn(m, i, o, generator=g).to(device=device, dtype=dtype)
        t0 = time.perf_counter()
        torch.bmm(a, b)
        sync()
        once = time.perf_counter() - t0
        for _ in range(3 if once < seconds / 3 else 0):
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds / 3:
                torch.bmm(a, b)
                n += 1
            sync()
            rate = n * 2 * m * r * i * o / (time.perf_counter() - t0)
            if rate > best:
                best, which = rate, f"{m}x{r}x{i}x{o}, {t} thread(s)"
        if 2 * m * r * i * o / once > best:  # a product too slow to time more than once counts by its one run
            best, which = 2 * m * r * i * o / once, f"{m}x{r}x{i}x{o}, {t} thread(s)"
        return once

    try:
        for t in threads:
            torch.set_num_threads(t)
            for n in (512, 1024, 2048):
                if timed(1, n, n, n, t) > seconds / 3:
                    break
            for shape in shapes:
                timed(*shape, t)
    finally:
        torch.set_num_threads(before)
    return best, which


def bench_group_update(seed_counts=(1, 3, 5), n=8, batch=256, precision="bfloat16", device="cpu",
                       min_time=1.0, rounds=3) -> dict[int, dict[str, float]]:
    """The grouped DQN update of S runs x n agents, batch per member, for each S: updates/s (wall and
    CPU), milliseconds per run (S-th share), achieved GFLOP/s. Rounds alternate between the S values."""
    learners = {}
    for S in seed_counts:
        lr = _learner(n, 16, batch, precision=precision, seeds=range(S), device=device)
        _fill(lr, 120)
        learners[S] = (lr, lr.memory.sample(batch))
    wall = {S: [] for S in seed_counts}
    cpu = {S: [] for S in seed_counts}
    sync = torch.cuda.synchronize if str(device).startswith("cuda") else (lambda: None)
    for _ in range(rounds):
        for S, (lr, batch_) in learners.items():
            wall[S].append(_timeit(lambda: (lr.update(batch_), sync()), min_time))
            cpu[S].append(_CPU_RATES[-1])
    out = {}
    for S, (lr, _) in learners.items():
        w, c = max(wall[S]), max(cpu[S])
        out[S] = {"updates_per_s": w, "updates_per_cpu_s": c, "ms_per_run": 1e3 / w / S,
                  "cpu_ms_per_run": 1e3 / c / S, "gflops": w * update_flops(lr, batch) / 1e9,
                  "shapes": update_shapes(lr.n_nets, batch)}
    return out


def _fill(learner: DQNLearner, steps: int) -> None:
    e, n = learner.num_envs * learner.num_runs, learner.num_agents
    g = torch.Generator().manual_seed(0)
    view = (torch.rand(e, n, *VIEW, generator=g) < 0.2).to(torch.uint8)
    feat = torch.rand(e, n, FEAT, generator=g)
    for t in range(steps):
        nv = (torch.rand(e, n, *VIEW, generator=g) < 0.2).to(torch.uint8)
        nf = torch.rand(e, n, FEAT, generator=g)
        trunc = torch.full((e,), (t + 1) % 400 == 0)
        learner.observe(Transition(view, feat, torch.randint(0, ACTIONS, (e, n), generator=g),
                                   torch.rand(e, n, generator=g), torch.zeros(e, dtype=torch.bool), trunc, nv, nf, nv, nf))
        view, feat = nv, nf


def bench_update(n=8, batch=512, rounds=7, min_time=2.0, precision="float32") -> dict[str, float]:
    learner = _learner(n, 16, batch, precision=precision)
    _fill(learner, 200)
    fixed: ReplayBatch = learner.memory.sample(batch)
    nets = []
    for i in range(n):
        net = NaiveQNet()
        copy_network_member_to_torch(learner.online, i, net)
        tgt = NaiveQNet()
        tgt.load_state_dict(net.state_dict())
        nets.append((net, tgt, torch.optim.Adam(net.parameters(), lr=1e-4)))
    # the naive loop gets float inputs ready, as it would from a per-agent float replay
    v, nv = fixed.view.float(), fixed.next_view.float()

    def naive():
        for i, (net, tgt, opt) in enumerate(nets):
            with forward_precision(precision, torch.device("cpu")):
                with torch.no_grad():
                    q_next = tgt(nv[i], fixed.next_features[i]).float()
                    y = fixed.reward[i] + 0.99 * (~fixed.terminated[i]).float() * q_next.max(1).values
                q = net(v[i], fixed.features[i]).float().gather(1, fixed.action[i].unsqueeze(1)).squeeze(1)
            loss = F.mse_loss(q, y)
            opt.zero_grad()
            loss.backward()
            opt.step()

    res: dict[str, list[float]] = {"naive": [], "ensemble": [], "ensemble+sample": []}
    cpu: dict[str, list[float]] = {k: [] for k in res}
    for _ in range(rounds):
        for key, fn in (("naive", naive), ("ensemble", lambda: learner.update(fixed)), ("ensemble+sample", learner.update)):
            res[key].append(_timeit(fn, min_time))
            cpu[key].append(_CPU_RATES[-1])
    return {
        "naive_updates_per_s": statistics.median(res["naive"]),
        "ensemble_updates_per_s": statistics.median(res["ensemble"]),
        "ensemble_with_sampling_updates_per_s": statistics.median(res["ensemble+sample"]),
        "ratio": _median_ratio(res["ensemble"], res["naive"]),
        "ratio_with_sampling": _median_ratio(res["ensemble+sample"], res["naive"]),
        "naive_updates_per_cpu_s": statistics.median(cpu["naive"]),
        "ensemble_updates_per_cpu_s": statistics.median(cpu["ensemble"]),
        "ratio_cpu_time": _median_ratio(cpu["ensemble"], cpu["naive"]),
        "ratio_cpu_time_with_sampling": _median_ratio(cpu["ensemble+sample"], cpu["naive"]),
    }


def bench_act(n=8, e=64, rounds=7, min_time=1.0) -> dict[str, float]:
    learner = _learner(n, e, 512, capacity=e * 64)
    nets = []
    for i in range(n):
        net = NaiveQNet()
        copy_network_member_to_torch(learner.online, i, net)
        nets.append(net)
    g = torch.Generator().manual_seed(1)
    view = (torch.rand(e, n, *VIEW, generator=g) < 0.2).to(torch.uint8)
    feat = torch.rand(e, n, FEAT, generator=g)
    eps = 0.1
    gen = torch.Generator().manual_seed(2)

    @torch.inference_mode()
    def per_agent():
        out = torch.empty(e, n, dtype=torch.int64)
        for i, net in enumerate(nets):
            greedy = net(view[:, i], feat[:, i]).argmax(1)
            rand = torch.randint(0, ACTIONS, (e,), generator=gen)
            out[:, i] = torch.where(torch.rand(e, generator=gen) < eps, rand, greedy)
        return out

    @torch.inference_mode()
    def per_pair():
        out = torch.empty(e, n, dtype=torch.int64)
        for w in range(e):
            for i, net in enumerate(nets):
                if float(torch.rand(1, generator=gen)) < eps:
                    out[w, i] = int(torch.randint(0, ACTIONS, (1,), generator=gen))
                else:
                    out[w, i] = int(net(view[w, i : i + 1], feat[w, i : i + 1]).argmax(1))
        return out

    res: dict[str, list[float]] = {"per_agent": [], "per_pair": [], "ensemble": []}
    cpu: dict[str, list[float]] = {k: [] for k in res}
    for _ in range(rounds):
        for key, fn in (("per_agent", per_agent), ("per_pair", per_pair), ("ensemble", lambda: learner.act(view, feat, eps))):
            res[key].append(_timeit(fn, min_time))
            cpu[key].append(_CPU_RATES[-1])
    return {
        "ensemble_calls_per_s": statistics.median(res["ensemble"]),
        "naive_per_agent_calls_per_s": statistics.median(res["per_agent"]),
        "naive_per_pair_calls_per_s": statistics.median(res["per_pair"]),
        "ratio_vs_per_agent_loop": _median_ratio(res["ensemble"], res["per_agent"]),
        "ratio_vs_per_pair_loop": _median_ratio(res["ensemble"], res["per_pair"]),
        "ensemble_calls_per_cpu_s": statistics.median(cpu["ensemble"]),
        "ratio_cpu_time_vs_per_agent_loop": _median_ratio(cpu["ensemble"], cpu["per_agent"]),
        "ratio_cpu_time_vs_per_pair_loop": _median_ratio(cpu["ensemble"], cpu["per_pair"]),
    }


SMOKE = ["--rounds", "1", "--min-time", "0.05"]


def main(argv=None) -> None:
    from _smoke import parse_args

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=None, help="torch intra-op threads (default: torch's)")
    p.add_argument("--rounds", type=int, default=7)
    p.add_argument("--min-time", type=float, default=None, help="seconds each contender is timed for, per round "
                                                                "(default: 2 for an update, 1 for acting)")
    p.add_argument("--only", choices=["update", "act"], default=None)
    p.add_argument("--precision", choices=["float32", "bfloat16"], default="float32")
    args = parse_args(p, SMOKE, argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}")
    timed = {} if args.min_time is None else {"min_time": args.min_time}
    if args.only in (None, "update"):
        for k, v in bench_update(rounds=args.rounds, precision=args.precision, **timed).items():
            print(f"update  {k:40s} {v:10.2f}")
    if args.only in (None, "act"):
        for k, v in bench_act(rounds=args.rounds, **timed).items():
            print(f"act     {k:40s} {v:10.2f}")


if __name__ == "__main__":
    main()
