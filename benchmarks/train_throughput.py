"""Ensemble learner vs a naive per-agent reference, side by side in one process.

On paper-20x20-8v2 (8 predators, views 4x7x7, 28 features, 17 actions), the
default network (MLP 256-256, duelling head) and DQN update (batch 512, Adam):

- rollout: epsilon-greedy action selection for E = 64 worlds, agent-steps / s;
- update: one DQN update of all 8 agents (sample, TD target, backward, Adam), updates / s;
- the machine's float32 matrix-multiply peak and the update's achieved FLOP rate;
- replay bytes per stored transition.

The naive reference is what one writes with per-agent policies: 8 separate
torch.nn.Modules, 8 Adam optimizers, a Python loop over agents for acting and
for updates, and 8 replay memories sampled one by one.

    python benchmarks/train_throughput.py [--seconds 3] [--threads 0]

The last line printed is one JSON object with rollout_ratio, update_ratio,
update_fraction_of_peak and bytes_per_transition (plus the raw figures).
"""

from __future__ import annotations

import argparse
import json
import time

import torch
from torch import nn
import torch.nn.functional as F

from pursuit_marl.env import PursuitConfig
from pursuit_marl.learners.dqn import DQNConfig, DQNLearner

N, E, B, A = 8, 64, 512, 17


class NaiveDuelingQ(nn.Module):
    """One agent's duelling Q network written the ordinary way."""

    def __init__(self, d_in: int, hidden=(256, 256), actions: int = A):
        super().__init__()
        layers, w = [], d_in
        for h in hidden:
            layers += [nn.Linear(w, h), nn.ReLU()]
            w = h
        self.torso = nn.Sequential(*layers)
        self.value = nn.Linear(w, 1)
        self.advantage = nn.Linear(w, actions)

    def forward(self, view, feat):
        h = self.torso(torch.cat([view.flatten(1).float(), feat], 1))
        adv = self.advantage(h)
        return self.value(h) + adv - adv.mean(1, keepdim=True)


def timed(fn, seconds: float) -> float:
    """Calls per second of fn over about ``seconds`` after a warm-up (best of 3 windows)."""
    for _ in range(3):
        fn()
    best = 0.0
    for _ in range(3):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / 3:
            fn()
            n += 1
        best = max(best, n / (time.perf_counter() - t0))
    return best


def matmul_peak(seconds: float) -> float:
    """float32 GEMM FLOP/s of a large square matrix multiply."""
    a, b = torch.randn(1024, 1024), torch.randn(1024, 1024)
    return timed(lambda: torch.mm(a, b), seconds) * 2 * 1024**3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="timing budget per figure")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0 = torch's default)")
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    cfg = PursuitConfig.preset("paper-20x20-8v2")
    view_shape = (4, cfg.predator_window, cfg.predator_window)
    F_ = cfg.feature_size("predator")
    d_in = view_shape[0] * view_shape[1] * view_shape[2] + F_
    g = torch.Generator().manual_seed(0)
    view = (torch.rand(E, N, *view_shape, generator=g) < 0.2).to(torch.uint8)
    feat = torch.rand(E, N, F_, generator=g)

    # ---- ours: one ensemble learner with replay filled by real-shaped random data
    dqn = DQNConfig.preset("dueling_dqn", batch_size=B, replay_capacity=E * 200)
    ours = DQNLearner(dqn, num_agents=N, num_envs=E, view_shape=view_shape, feature_size=F_, num_actions=A)
    acts = torch.zeros(E, N, dtype=torch.int64)
    zeros = torch.zeros(E, dtype=torch.bool)
    for _ in range(100):
        ours.observe(view, feat, acts, torch.rand(E, N, generator=g), zeros, zeros, view, feat)
    bytes_per_transition = ours.memory.bytes_per_transition

    # ---- naive: N modules, N optimizers, N replay tensors of the same content
    nets = [NaiveDuelingQ(d_in) for _ in range(N)]
    targets = [NaiveDuelingQ(d_in) for _ in range(N)]
    opts = [torch.optim.Adam(n.parameters(), lr=1e-4) for n in nets]
    size = E * 100
    mem = [dict(view=(torch.rand(size, *view_shape, generator=g) < 0.2).to(torch.uint8),
                feat=torch.rand(size, F_, generator=g), action=torch.randint(0, A, (size,), generator=g),
                reward=torch.rand(size, generator=g), done=torch.zeros(size)) for _ in range(N)]

    @torch.no_grad()
    def naive_act():
        out = []
        for i in range(N):
            q = nets[i](view[:, i], feat[:, i])
            greedy = q.argmax(1)
            explore = torch.rand(E) < 0.1
            out.append(torch.where(explore, torch.randint(0, A, (E,)), greedy))
        return torch.stack(out, 1)

    def naive_update():
        for i in range(N):
            m = mem[i]
            idx = torch.randint(0, size - 1, (B,))
            nxt = idx + 1
            q = nets[i](m["view"][idx], m["feat"][idx]).gather(1, m["action"][idx, None]).squeeze(1)
            with torch.no_grad():
                y = m["reward"][idx] + 0.99 * (1 - m["done"][idx]) * targets[i](m["view"][nxt], m["feat"][nxt]).amax(1)
            loss = F.mse_loss(q, y)
            opts[i].zero_grad(set_to_none=True)
            loss.backward()
            opts[i].step()

    s = args.seconds
    ours_act = timed(lambda: ours.act(view, feat, 0.1), s) * E * N
    naive_act_rate = timed(naive_act, s) * E * N
    ours_upd = timed(ours.update, s)
    naive_upd = timed(naive_update, s)
    peak = matmul_peak(s)
    # FLOPs of one update of all agents: online forward + backward (about 3x a forward) on s,
    # and target forward on s' (double DQN would add one more forward).
    macs = sum(p.numel() for name, p in ours.online.named_parameters() if name.endswith("weight"))
    update_flops = 2 * macs * B * 4
    achieved = ours_upd * update_flops

    rows = [
        ("action selection, E=64 (agent-steps/s)", ours_act, naive_act_rate),
        ("DQN update, 8 agents x batch 512 (updates/s)", ours_upd, naive_upd),
    ]
    print(f"threads: {torch.get_num_threads()}")
    print(f"{'':50s} {'ensemble':>14s} {'naive loop':>14s} {'ratio':>8s}")
    for name, a, b in rows:
        print(f"{name:50s} {a:14,.0f} {b:14,.1f} {a / b:8.2f}")
    print(f"matmul peak (1024^2 float32): {peak / 1e9:.1f} GFLOP/s; update achieves {achieved / 1e9:.1f} GFLOP/s "
          f"({achieved / peak:.0%} of peak)")
    print(f"replay: {bytes_per_transition:.1f} bytes per stored transition; 8 agents x 2^20 = "
          f"{bytes_per_transition * N * 2**20 / 2**30:.2f} GiB")
    print(json.dumps({
        "rollout_ratio": ours_act / naive_act_rate, "update_ratio": ours_upd / naive_upd,
        "update_fraction_of_peak": achieved / peak, "bytes_per_transition": bytes_per_transition,
        "ours_act_agent_steps_per_s": ours_act, "naive_act_agent_steps_per_s": naive_act_rate,
        "ours_updates_per_s": ours_upd, "naive_updates_per_s": naive_upd, "matmul_peak_gflops": peak / 1e9,
        "update_gflops": achieved / 1e9, "threads": torch.get_num_threads(),
    }))


if __name__ == "__main__":
    main()
