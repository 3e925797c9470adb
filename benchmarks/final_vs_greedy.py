"""What a user gets when the run ends: the final checkpoint of the paper's method against the greedy team.

Trains distributed duelling DQN on one world for a fixed CPU budget per seed (``--cpu-minutes``; the
seeds of ``--seeds`` as one run group, each run's CPU time its share of the group's), then judges
**only the final checkpoint**: its predators play greedily on ``--games`` fixed games against the
opponents (``--prey``: scripted fleeing prey and the world's shared trained prey by default), and the
scripted greedy predators play the same games against the same opponent. Per seed it prints the CPU
minutes and episodes the run had, the learned team's and greedy's mean team return per game, the
paired difference with its 95% CI, both median games, the captures per game, and how often a predator
that sees no prey does not move (stays or attacks an empty cell: how the team searches; the attacks
among them in brackets), and the learned team again with greedy's random walk in place of its own
actions wherever a predator sees no prey (``WalkWhenBlind``: its return, its paired difference with
greedy's, its median game: how much of the gap is the search); then a verdict line
("K of S seeds beat greedy at the final checkpoint": the paired CI above 0 and the learned median
game above greedy's), for each opponent, and a last JSON line. Run again on the same ``--out``, it
resumes unfinished runs and judges finished ones again (another ``--prey``, more ``--games``).

    python benchmarks/final_vs_greedy.py --world paper-15x15-4v1 --cpu-minutes 5 --seeds 0,1,2,3,4
    python benchmarks/final_vs_greedy.py --world paper-20x20-8v2 --cpu-minutes 15 --prey flee,trained \\
        --prey-dir results/quick/prey/paper-20x20-8v2

The schedule is the quick budget's for that world (``schedule_of``: fig6's on paper-15x15-4v1, the
figures' on 20x20 and 30x30), its epsilon schedule stretched to ``--episodes`` (the run stops at its
CPU budget if that comes first); ``--set FIELD=VALUE`` changes any training setting (read as ``train``'s option for it reads its value:
``--set hidden=64,64 --set eps_points=0:1.0,100:0.05``) or world field (``--set max_steps=100``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

from pursuit_marl.env.config import NUM_MOVE_ACTIONS
from pursuit_marl.errors import CheckpointError, ConfigError
from pursuit_marl.experiments.budgets import BUDGETS
from pursuit_marl.experiments.specs import schedule_of
from pursuit_marl.training.commands import train_settings
from pursuit_marl.training.config import TrainConfig
from pursuit_marl.training.evaluation import play_fixed_games
from pursuit_marl.training.metrics import mean_ci95
from pursuit_marl.training.trained import load_trained
from pursuit_marl.training.run import train_group
from pursuit_marl.training.teams import ScriptedTeam, Team, load_prey_team

GAMES_SEED = 5 * 10**8  # the judged games: apart from training's, the evaluations' and the prey check's

# Episodes the quick schedule of each world plays per CPU-minute on this project's 2-core machine with both
# cores busy (measured 2026-12-21: 32 on 15x15 in 64 worlds, 25 on 20x20 in 16; 23 and 15 with a third job
# sharing them), so that the epsilon schedule, stretched to the planned episodes, spans the CPU budget (the
# run stops at its budget if that comes first; on a quieter machine it ends its episodes first).
EPISODES_PER_CPU_MINUTE = {"paper-15x15-4v1": 32, "paper-20x20-8v2": 25}


def run_configs(world: str, seeds: list[int], cpu_minutes: float, episodes: int, overrides: dict) -> list[TrainConfig]:
    figure = "fig6" if world == "paper-15x15-4v1" else None
    quick = BUDGETS["quick"]
    base = dict(preset=world, algo="dueling_dqn", mode="distributed", prey="flee", episodes=episodes,
                cpu_minutes=cpu_minutes, eps_scale=True, precision=quick.overrides["precision"], progress=False,
                checkpoint_every=max(1, episodes), eval_points=0, **schedule_of(quick, figure=figure))
    base.update(overrides)
    return [TrainConfig.from_dict({**base, "seed": s}) for s in seeds]


class IdleWhenBlind:
    """Counts, as ``team`` plays, the predator steps with no prey in view, those among them where the
    predator does not move (stays, or attacks an empty cell), and those where it attacks: how a team
    searches when it sees nothing."""

    def __init__(self, team):
        self.blind = self.stay = self.attack = 0
        act = team.act

        def counted(env, obs, epsilon, state):
            actions = act(env, obs, epsilon, state)
            blind = blind_predators(obs)
            self.blind += int(blind.sum())
            self.stay += int((blind & (actions == 0)).sum())  # action 0: stay
            self.attack += int((blind & (actions >= NUM_MOVE_ACTIONS)).sum())  # the actions after the moves
            return actions

        team.act = counted

    def take_shares(self) -> tuple[float, float]:
        """The idle (staying or attacking) and the attacking shares of the blind steps counted since the
        last call (one pair per set of games)."""
        blind = max(1, self.blind)
        shares = (self.stay + self.attack) / blind, self.attack / blind
        self.blind = self.stay = self.attack = 0
        return shares


def blind_predators(obs) -> torch.Tensor:
    """(E, N) bool: the predators with no prey in their view."""
    view = obs.predator_view  # (E, N, channels, w, w); channel 2: prey
    return ~view[:, :, 2].flatten(2).bool().any(-1)  # (a uint8 any() is uint8: ~ would flip bits)


class WalkWhenBlind(Team):
    """The learned team with greedy's search: a predator that sees a prey acts as the learned team does, one that
    sees none takes greedy's random move. Judged beside both, it splits the gap to greedy into what the learned
    team's search costs (this team against the learned one) and what its pursuit is worth (this team against
    greedy, whose pursuit is the only other difference)."""

    def __init__(self, learned: Team, world):
        self.learned, self.walk = learned, ScriptedTeam("greedy", "predator", world)
        self.learned_act = learned.act  # bound now: a counter that wraps learned.act later does not count this team
        self.side, self.needs_state = learned.side, learned.needs_state

    def start_episode(self) -> None:
        self.learned.start_episode()

    def act(self, env, obs, epsilon, state):
        actions = self.learned_act(env, obs, epsilon, state)
        return torch.where(blind_predators(obs), self.walk.act(env, obs, epsilon, state), actions)


def judge(run_dir: Path, opponents: list[str], prey_dir: Path | None, games: int) -> dict[str, dict]:
    """The run's final checkpoint and the greedy team on the same ``games`` games against each opponent."""
    trained = load_trained(run_dir, num_envs=games)
    world, seed = trained.world, trained.config.seed
    summary = json.loads((run_dir / "summary.json").read_text())
    # the two teams and their counters once: every opponent plays the same team objects
    ours_team, greedy_team = trained.side("predator"), ScriptedTeam("greedy", "predator", world)
    walk_team = WalkWhenBlind(ours_team, world)  # before the counters wrap the teams' act: it is not counted
    ours_idle, greedy_idle = IdleWhenBlind(ours_team), IdleWhenBlind(greedy_team)
    out = {}
    for opponent in opponents:
        if opponent == "trained":
            prey = load_prey_team(prey_dir / f"seed{seed}", world, [seed], games)
        else:
            prey = ScriptedTeam(opponent, "prey", world)
        learned = play_fixed_games(world, ours_team, prey, games, GAMES_SEED)
        greedy = play_fixed_games(world, greedy_team, prey, games, GAMES_SEED)
        walked = play_fixed_games(world, walk_team, prey, games, GAMES_SEED)["returns"].sum(1).double()
        ours, theirs = learned["returns"].sum(1).double(), greedy["returns"].sum(1).double()
        diff, walk_diff = mean_ci95((ours - theirs).tolist()), mean_ci95((walked - theirs).tolist())
        out[opponent] = {
            "seed": seed, "cpu_minutes": summary["cpu_time"] / 60, "episodes": summary["episodes"],
            "learned": float(ours.mean()), "greedy": float(theirs.mean()), "difference": diff[0],
            "difference_ci95": [diff[1], diff[2]], "learned_median": float(ours.median()),
            "greedy_median": float(theirs.median()), "walk_when_blind": float(walked.mean()),
            "walk_difference": walk_diff[0], "walk_difference_ci95": [walk_diff[1], walk_diff[2]],
            "walk_median": float(walked.median()), "learned_captures": float(learned["captures"].double().mean()),
            "greedy_captures": float(greedy["captures"].double().mean()),
            **idle_columns("learned", ours_idle), **idle_columns("greedy", greedy_idle),
            "beats_greedy": bool(diff[1] > 0 and ours.median() > theirs.median())}
    return out


def idle_columns(side: str, counter: IdleWhenBlind) -> dict[str, float]:
    idle, attack = counter.take_shares()
    return {f"{side}_idle_when_blind": idle, f"{side}_attacks_when_blind": attack}


PREY_NAMES = {"flee": "fleeing prey", "random": "random prey", "trained": "the world's trained prey"}


def main(argv: list[str] | None = None) -> int:
    return 0 if run(argv) is not None else 2


def run(argv: list[str] | None = None) -> dict | None:
    """Train, judge and print; the result (what the last JSON line holds), or None after a one-line error."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--world", default="paper-15x15-4v1", help="world preset (default paper-15x15-4v1)")
    p.add_argument("--cpu-minutes", type=float, default=5.0, help="CPU budget per seed (default 5)")
    p.add_argument("--episodes", type=int, default=None,
                   help="episodes planned (the epsilon schedule's length); default: what the world's schedule plays in "
                        "the CPU budget here (EPISODES_PER_CPU_MINUTE)")
    p.add_argument("--seeds", default="0,1,2,3,4", help="seeds, trained as one run group (default 0-4)")
    p.add_argument("--prey", default="flee,trained",
                   help="the opponents judged against, comma-separated among flee, random, trained (default flee,trained)")
    p.add_argument("--prey-dir", default=None,
                   help="with trained: the world's prey, seed<s> inside (default results/quick/prey/<world>)")
    p.add_argument("--games", type=int, default=1000, help="judged games (default 1000)")
    p.add_argument("--out", default="runs/final_vs_greedy", help="where the runs are written (resumed if there)")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="a training setting")
    args = p.parse_args(argv)
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
        opponents = [o.strip() for o in args.prey.split(",") if o.strip()]
        if not opponents or any(o not in PREY_NAMES for o in opponents):
            raise ConfigError(f"--prey takes opponents among {', '.join(PREY_NAMES)}, comma-separated; got {args.prey!r}")
        prey_dir = Path(args.prey_dir or f"results/quick/prey/{args.world}")
        if "trained" in opponents and not (prey_dir / f"seed{seeds[0]}").is_dir():
            raise ConfigError(f"no trained prey in {prey_dir}/seed{seeds[0]}: give --prey-dir (the world's prey, as "
                              f"`pursuit-marl reproduce` writes them) or leave trained out of --prey")
        if args.games < 2:
            raise ConfigError(f"--games must be >= 2, got {args.games}")
        episodes = args.episodes
        if episodes is None:
            if args.world not in EPISODES_PER_CPU_MINUTE:
                raise ConfigError(f"--episodes is needed for {args.world} (known rates: "
                                  f"{', '.join(EPISODES_PER_CPU_MINUTE)})")
            episodes = max(1, round(EPISODES_PER_CPU_MINUTE[args.world] * args.cpu_minutes))
        configs = run_configs(args.world, seeds, args.cpu_minutes, episodes, train_settings(args.set))
        out = Path(args.out)
        runs = train_group(configs, [out / f"seed{s}" for s in seeds], resume=(out / f"seed{seeds[0]}").exists())
        judged = [judge(r, opponents, prey_dir, args.games) for r in runs]
    except (ConfigError, CheckpointError, ValueError) as err:
        print(f"final_vs_greedy: error: {err}", file=sys.stderr)
        return None
    result = {"world": args.world, "cpu_minutes": args.cpu_minutes, "games": args.games, "opponents": {}}
    for opponent in opponents:
        rows = [j[opponent] for j in judged]
        print(f"{args.world}, {args.cpu_minutes:g} CPU-minutes per seed, final checkpoint against "
              f"{PREY_NAMES[opponent]}, {args.games} games (seeds {GAMES_SEED}..)")
        print("seed  cpu-min  episodes  learned  greedy  difference [95% CI]      median (learned/greedy)  captures"
              "     idle when blind (of which attacks)  with greedy's walk when blind: return, difference, median")
        for r in rows:
            lo, hi = r["difference_ci95"]
            print(f"{r['seed']:>4}  {r['cpu_minutes']:7.2f}  {r['episodes']:8d}  {r['learned']:7.1f}  {r['greedy']:6.1f}  "
                  f"{r['difference']:+8.1f} [{lo:+.1f}, {hi:+.1f}]  {r['learned_median']:8.1f} / "
                  f"{r['greedy_median']:<8.1f}  {r['learned_captures']:.2f} / {r['greedy_captures']:.2f}  "
                  f"{r['learned_idle_when_blind']:.0%} ({r['learned_attacks_when_blind']:.0%}) / "
                  f"{r['greedy_idle_when_blind']:.0%} ({r['greedy_attacks_when_blind']:.0%})  "
                  f"{r['walk_when_blind']:.1f}, {r['walk_difference']:+.1f} [{r['walk_difference_ci95'][0]:+.1f}, "
                  f"{r['walk_difference_ci95'][1]:+.1f}], {r['walk_median']:.1f}")
        wins = sum(r["beats_greedy"] for r in rows)
        print(f"{args.world} (against {PREY_NAMES[opponent]}): {wins} of {len(rows)} seeds beat greedy at the final "
              f"checkpoint")
        result["opponents"][opponent] = {"beat_greedy": wins, "seeds": rows}
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    torch.set_num_threads(1)
    sys.exit(main())
