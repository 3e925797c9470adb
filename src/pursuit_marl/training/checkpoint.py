"""Checkpoints: tensors as safetensors, everything else as JSON, written atomically.

A checkpoint is a folder ``checkpoints/ep-000123/`` holding ``tensors.safetensors``
(weights, target weights, optimizer moments, generator states) and ``state.json``
(counters, the episode reached, the config). It is written under a temporary
name and renamed into place, and ``checkpoints/latest`` (a one-line file, itself
replaced atomically) names the newest complete one. A crash at any moment leaves
either the old or the new checkpoint, never a half-written one. Loading never
unpickles: safetensors and JSON hold only tensors, numbers and strings.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from ..errors import CheckpointError

_TENSORS = "tensors.safetensors"
_STATE = "state.json"
_KEEP = 2


def write_atomic_text(path: Path, text: str) -> None:
    """Write a text file by writing a temporary sibling, syncing it, and renaming it over the target."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def save_checkpoint(run_dir: Path, episode: int, tensors: dict[str, torch.Tensor], state: dict[str, Any]) -> Path:
    """Write checkpoint ``ep-{episode}`` atomically and point ``latest`` at it; keep the newest two."""
    root = Path(run_dir) / "checkpoints"
    root.mkdir(parents=True, exist_ok=True)
    name = f"ep-{episode:06d}"
    tmp = root / f".{name}.tmp-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    save_file({k: v.detach().contiguous().cpu() for k, v in tensors.items()}, str(tmp / _TENSORS))
    with open(tmp / _STATE, "w") as f:
        json.dump({**state, "episode": episode}, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    final = root / name
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    write_atomic_text(root / "latest", name + "\n")
    done = sorted(p for p in root.glob("ep-*") if p.is_dir())
    for old in done[:-_KEEP]:
        shutil.rmtree(old, ignore_errors=True)
    return final


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The newest complete checkpoint of a run, or None if it has none."""
    root = Path(run_dir) / "checkpoints"
    pointer = root / "latest"
    if not pointer.exists():
        return None
    path = root / pointer.read_text().strip()
    if not (path / _STATE).exists() or not (path / _TENSORS).exists():
        raise CheckpointError(f"{pointer} names {path.name}, which is missing or incomplete; delete {root} to start over")
    return path


def load_checkpoint(path: Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Read a checkpoint folder; a corrupt or unreadable one raises CheckpointError."""
    path = Path(path)
    try:
        tensors = load_file(str(path / _TENSORS))
    except (SafetensorError, OSError, ValueError) as err:
        raise CheckpointError(f"checkpoint {path} is corrupt or unreadable ({_TENSORS}: {err})") from None
    try:
        state = json.loads((path / _STATE).read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise CheckpointError(f"checkpoint {path} is corrupt or unreadable ({_STATE}: {err})") from None
    if not isinstance(state, dict) or "episode" not in state:
        raise CheckpointError(f"checkpoint {path} has no episode counter in {_STATE}")
    return tensors, state


def check_tensors_match(expected: dict[str, torch.Tensor], found: dict[str, torch.Tensor], where: Path) -> None:
    """Raise a clear CheckpointError if a checkpoint's tensors do not fit the model being restored."""
    missing = sorted(set(expected) - set(found))
    # optimizer moments exist only after a first update, so a fresh model lacks them: never a mismatch
    extra = sorted(k for k in set(found) - set(expected) if "optim." not in k)
    if missing or extra:
        raise CheckpointError(
            f"checkpoint {where} does not match this run's model: missing {missing[:5]}, unexpected {extra[:5]}. "
            "Was it written with another --algo, --mode or world?"
        )
    for key, tensor in expected.items():
        if tuple(found[key].shape) != tuple(tensor.shape):
            raise CheckpointError(
                f"checkpoint {where} does not match this run's model: {key} has shape {tuple(found[key].shape)}, "
                f"expected {tuple(tensor.shape)}. Was it written with another world or network size?"
            )
