"""Trained prey as a fixed opponent: one prey team per world and seed, trained once, shared by every run.

The paper's prey are "trained with the same distributed duelling-DQN algorithm for a period of
time" and then serve as the predators' opponent. Here that period is a run of its own
(``train --team prey``) against the **scripted greedy predators**: an opponent that hunts well from
its first step (predators learning beside the prey act at epsilon near 1 for most of that period,
and prey trained against them learn to beat near-random chasers, a pattern that chasing
exploits), that is the same whatever predator algorithm will later face the prey, and that costs
no learning. The prey's settings are :data:`PREY_LEARNER`, a block that belongs to the prey and
to no predator algorithm, so every variant of every figure meets the same opponent: prey seed s
serves run seed s.

A *prey artifact* is a directory holding

- ``config.json``, ``metrics.csv``, ``summary.json``: the prey's own training run;
- ``prey.safetensors``: the frozen prey's network (its online weights, all that acting needs);
- ``check.json``: the prey validated: greedy and random predators against fleeing, random and
  these trained prey on the same fixed games (:func:`check_prey`).

It is small (a few hundred kB), so the paper's worlds' prey are committed with the results.
A run's ``prey_checkpoint`` may name an artifact or any run directory that trained prey.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from safetensors.torch import load_file

from ..errors import CheckpointError
from .checkpoint import load_latest_checkpoint, save_tensors, write_atomic_text

PREY_WEIGHTS = "prey.safetensors"
PREY_CHECK = "check.json"

#: Where the shared trained prey committed with the quick budget's results live (one artifact per paper world,
#: ``<world>/seed<k>``), relative to the repository's root; :func:`committed_prey` finds them from anywhere.
COMMITTED_PREY = Path("results", "quick", "prey")


def portable(path: str | Path) -> Path:
    """``path`` as a run's config.json names it: relative to the working directory (the repository's root, where
    ``reproduce`` runs) when it lies under it, so that a committed tree names no machine's folders; unchanged
    otherwise (a relative path, or a tree elsewhere)."""
    p = Path(path)
    if not p.is_absolute():
        return p
    try:
        return p.relative_to(Path.cwd().resolve())
    except ValueError:
        return p


def committed_prey() -> Path:
    """The committed shared trained prey (:data:`COMMITTED_PREY`) as an absolute path, found from this file's
    place in the repository (src/pursuit_marl/training/), whatever the working directory (a run's config.json
    names it :func:`portable`)."""
    root = Path(__file__).resolve().parents[3] / COMMITTED_PREY
    if not root.is_dir():
        raise CheckpointError(f"the committed trained prey are not at {root}: they come with the repository "
                              "(git clone), not with an installed package; name a prey artifact instead")
    return root

#: The prey's learner and schedule: distributed duelling DQN (the paper's) with a small MLP, 16 worlds
#: a game, 64 updates of 256 after each, epsilon stretched to the run. Against greedy predators on
#: paper-20x20-8v2 it takes its hunters from 964 points per game (random prey) to 44-143 (5 seeds) in 40
#: episodes (docs/benchmarks.md, "The figures' trained prey, and what the evaluations cost"). The episodes
#: are the budget's (``Budget.prey_episodes``).
PREY_LEARNER: dict = dict(algo="dueling_dqn", mode="distributed", lr=1e-3, batch_size=256, target_update=200,
                          replay_capacity=2**16, hidden=(64, 64), torso="mlp", precision="bfloat16",
                          num_envs=16, updates_per_episode=64, eps_scale=True)

CHECK_GAMES = 1000
CHECK_SEED = 10**8  # the check's games are seeds CHECK_SEED.. CHECK_SEED + games - 1, apart from training's


def is_artifact(path: str | Path) -> bool:
    return (Path(path) / PREY_WEIGHTS).is_file()


def prey_tensors(path: str | Path) -> tuple[dict[str, torch.Tensor], str]:
    """The trained prey's tensors (``prey.*`` keys) of an artifact or a run that trained prey, and what was read."""
    path = Path(path)
    if not path.is_dir():
        raise CheckpointError(f"--prey-checkpoint {path} does not exist; give a prey artifact or the run directory "
                              "of a run that trained prey (--team prey or --prey learned)")
    if is_artifact(path):
        try:
            return load_file(str(path / PREY_WEIGHTS)), str(path / PREY_WEIGHTS)
        except Exception as err:  # safetensors raises its own error types for a damaged file
            raise CheckpointError(f"{path / PREY_WEIGHTS} is corrupt ({err}); delete {path} to train it again") from None
    found = load_latest_checkpoint(path)
    if found is None:
        raise CheckpointError(f"--prey-checkpoint {path} has no checkpoint")
    ckpt, tensors, _ = found
    mine = {k: v for k, v in tensors.items() if k.startswith("prey.")}
    if not mine:
        raise CheckpointError(f"--prey-checkpoint {path} holds no trained prey (train one with --team prey "
                              "or --prey learned)")
    return mine, str(ckpt)


def export_artifact(run_dir: str | Path) -> Path:
    """Write ``prey.safetensors`` (the online network of the run's trained prey) into its run directory."""
    run_dir = Path(run_dir)
    found = load_latest_checkpoint(run_dir)
    if found is None:
        raise CheckpointError(f"{run_dir} has no checkpoint to export prey from")
    _, tensors, _ = found
    online = {k: v.contiguous() for k, v in tensors.items() if k.startswith("prey.online.")}
    if not online:
        raise CheckpointError(f"{run_dir} holds no trained prey network")
    tmp = run_dir / f".{PREY_WEIGHTS}.tmp"
    save_tensors(online, tmp)
    tmp.replace(run_dir / PREY_WEIGHTS)
    return run_dir / PREY_WEIGHTS


def load_prey_into(prey, path: str | Path, run: int = 0) -> str:
    """Load trained prey (an artifact, or a run that trained prey) into run ``run`` of a prey LearningTeam; the
    file read (the artifact's weights, or the run's checkpoint).

    Only the network is loaded (online, and target as a copy): frozen prey act greedily and learn no more."""
    tensors, source = prey_tensors(path)
    online = {k[len("prey."):]: v for k, v in tensors.items() if k.startswith("prey.online.")}
    try:
        prey.learner.load_online_tensors(online, run)
    except (ValueError, KeyError) as err:
        raise CheckpointError(f"--prey-checkpoint {path} ({source}) does not fit this world's prey: {err}") from None
    return source


# ---------------------------------------------------------------------------- the check


def write_check(path: str | Path, check: dict) -> Path:
    out = Path(path) / PREY_CHECK
    write_atomic_text(out, json.dumps(check, indent=1) + "\n")
    return out


def read_check(path: str | Path) -> dict | None:
    p = Path(path) / PREY_CHECK
    try:
        return json.loads(p.read_text())
    except (OSError, json.JSONDecodeError):
        return None
