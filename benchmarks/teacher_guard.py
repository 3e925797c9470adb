"""What a capture recipe's value function knows beyond its teacher: the scripted capture team, overruled by the
learned team wherever its Q values rate another move higher by more than a threshold.

``team-capture`` learns from the scripted capture team's moves (training/recipes.py) and captures less than it.
Is that imitation error only, or has the value function also learned where the script is wrong? For each
threshold tau of ``--taus``, a team plays the capture team's move, except where the learned team's greedy move
has a Q value above the capture team's move by more than tau (tau large: the capture team; tau 0: about the
learned team). Each plays the judge's fixed games (training/judge.py, beside the learned, greedy and capture
teams) and is paired game by game with the capture team on captures per game. If the learned Q values knew
better somewhere, some tau would capture more than the script; the LAST line is JSON.

    OMP_NUM_THREADS=1 python benchmarks/teacher_guard.py --run results/recipe-capture/paper-15x15-4v1/seed0 \\
        --games 300 --opponent flee --taus 0.05,0.2,0.5,1
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))  # benchmarks/ is not a package: its helpers by path
from _smoke import parse_args as smoke_args  # noqa: E402
from pursuit_marl.errors import CheckpointError, ConfigError  # noqa: E402
from pursuit_marl.training.capture_team import scripted  # noqa: E402
from pursuit_marl.training.judge import GAMES_SEED, OPPONENTS, judge_run  # noqa: E402
from pursuit_marl.training.teams import WrappedTeam, team_obs  # noqa: E402

SMOKE = ["--run", "results/recipe-capture/paper-15x15-4v1/seed0", "--games", "2", "--taus", "0.5"]


class GuardedCapture(WrappedTeam):
    """The capture team's moves, overruled by the learned team's greedy move where its Q gain exceeds ``tau``."""

    def __init__(self, learned, world, tau: float):
        super().__init__(learned)
        if not hasattr(learned, "learner") or not hasattr(learned.learner, "q_values"):
            raise ConfigError("the run's predators have no Q values: give a run of a DQN-family learner")
        self.script, self.tau = scripted("capture", "predator", world), tau

    def start_episode(self) -> None:
        super().start_episode()
        self.script.start_episode()

    def act(self, env, obs, epsilon, global_map):
        view, features = team_obs(obs, "predator")
        q = self.inner.learner.q_values(view, features).float()  # (E, N, A)
        scripted_move = self.script.act(env, obs, epsilon, global_map)  # called every step: it keeps its memory
        gain = q.max(-1).values - q.gather(-1, scripted_move[..., None]).squeeze(-1)
        return torch.where(gain > self.tau, q.argmax(-1), scripted_move)

    def describe(self):
        return {"side": self.side, "hybrid": f"capture overruled where the Q gain > {self.tau}"}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--run", required=True, help="a trained run directory (a DQN-family predator team)")
    p.add_argument("--games", type=int, default=300, help="fixed games (default 300)")
    p.add_argument("--opponent", choices=OPPONENTS, default="flee", help="the prey (default flee)")
    p.add_argument("--taus", default="0.05,0.2,0.5,1", help="the thresholds, comma-separated (default 0.05,0.2,0.5,1)")
    args = smoke_args(p, SMOKE, argv)
    try:
        try:
            taus = [float(t) for t in args.taus.split(",")]
        except ValueError:
            raise ConfigError(f"--taus {args.taus!r}: give numbers separated by commas, e.g. 0.2,0.5") from None
        if not Path(args.run, "config.json").is_file():
            raise ConfigError(f"--run {args.run}: no run there (no config.json); give a trained run directory")
        extra = {f"tau={t:g}": (lambda t: lambda learned, world: GuardedCapture(learned, world, t))(t) for t in taus}
        row = judge_run(args.run, args.games, GAMES_SEED, opponents=(args.opponent,), extra=extra)[args.opponent]
    except (ConfigError, CheckpointError, ValueError, OSError) as err:
        print(f"teacher_guard: error: {err}", file=sys.stderr)
        return 2
    print(f"{args.run}, {args.games} games against {args.opponent}: captures per game")
    print(f"  learned {row['learned_captures']:.2f}, capture team {row['capture_captures']:.2f}, "
          f"greedy {row['greedy_captures']:.2f}")
    result = {"run": args.run, "games": args.games, "opponent": args.opponent,
              "learned": row["learned_captures"], "capture": row["capture_captures"], "guarded": {}}
    for name in extra:
        lo, hi = row[f"{name}_capture_captures_difference_ci95"]
        print(f"  {name}: {row[f'{name}_captures']:.2f}, minus the capture team's "
              f"{row[f'{name}_capture_captures_difference']:+.2f} [{lo:+.2f}, {hi:+.2f}]")
        result["guarded"][name] = {"captures": row[f"{name}_captures"],
                                   "minus_capture": row[f"{name}_capture_captures_difference"], "ci95": [lo, hi]}
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
