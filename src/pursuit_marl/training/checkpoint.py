"""Checkpoints: tensors as safetensors, everything else as JSON, written atomically.

A checkpoint is a folder ``checkpoints/ep-000123/`` holding ``tensors.safetensors``
(weights, target weights, optimizer moments, generator states) and ``state.json``
(counters, the episode reached, the config). It is written under a temporary
name and renamed into place, and ``checkpoints/latest`` (a one-line file, itself
replaced atomically) names the newest complete one. A crash at any moment leaves
either the old or the new checkpoint, never a half-written one; a write that
fails (a full disk) removes what it wrote. Loading never unpickles: safetensors and
JSON hold only tensors, numbers and strings. The newest two checkpoints are kept,
so when the latest turns out corrupt, :func:`load_latest_checkpoint` goes on from
the one before it, with a warning naming the bad file.

The replay memories are written incrementally beside them, in ``checkpoints/replay/``: each
checkpoint adds one file per learning side holding the slots written since the previous one
(or, once those files add up to twice the memory, one holding all of it, which starts a new
chain); a checkpoint's ``state.json`` lists the chain it needs under ``"replay"``, and a file
no kept checkpoint lists is removed (:func:`prune_replay`). A finished run's replay files are
removed (:func:`drop_replay`): they are large, and a finished run resumed to train longer is the
only one that would read them.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import warnings
from pathlib import Path
from typing import Any, Callable, Iterator

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from ..errors import CheckpointError

CHECKPOINTS_DIR = "checkpoints"
LATEST_FILE = "latest"
REPLAY_DIR = "replay"  # under CHECKPOINTS_DIR
_TENSORS = "tensors.safetensors"
_STATE = "state.json"
_KEEP = 2
_VALID_NAME = re.compile(r"ep-\d+")


class CheckpointWarning(UserWarning):
    """A checkpoint was skipped (corrupt, incomplete or wrongly named by ``latest``) for an older intact one."""


def replace_atomically(path: Path, write: Callable[[Path], None]) -> None:
    """Make ``path`` by ``write``-ing a temporary sibling, syncing it, and renaming it over the target.

    A failure (disk full, say) leaves the target as it was and removes the temporary file.
    """
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        write(tmp)
        _fsync(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_atomic_text(path: Path, text: str) -> None:
    """Write a text file atomically (:func:`replace_atomically`)."""
    replace_atomically(path, lambda tmp: tmp.write_text(text))


def save_tensors(tensors: dict[str, torch.Tensor], path: Path) -> None:
    """safetensors' save_file, readable as every other file of a run (it creates its file 0600)."""
    save_file(tensors, str(path))
    os.chmod(path, 0o644)


def _fsync(path: Path) -> None:
    with open(path, "rb") as f:
        os.fsync(f.fileno())


def save_checkpoint(run_dir: Path, episode: int, tensors: dict[str, torch.Tensor], state: dict[str, Any]) -> Path:
    """Write checkpoint ``ep-{episode}`` atomically and point ``latest`` at it; keep the newest two.

    If it cannot be written (a full disk, say), nothing of it is left behind, the previous
    checkpoint is still the latest, and a CheckpointError says so.
    """
    root = Path(run_dir) / CHECKPOINTS_DIR
    root.mkdir(parents=True, exist_ok=True)
    name = f"ep-{episode:06d}"
    tmp = root / f".{name}.tmp-{os.getpid()}"
    try:
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
        save_tensors({k: v.detach().contiguous().cpu() for k, v in tensors.items()}, tmp / _TENSORS)
        _fsync(tmp / _TENSORS)
        with open(tmp / _STATE, "w") as f:
            json.dump({**state, "episode": episode}, f, indent=1)
            f.flush()
            os.fsync(f.fileno())
        final = root / name
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
        write_atomic_text(root / LATEST_FILE, name + "\n")
    except (OSError, SafetensorError) as err:
        shutil.rmtree(tmp, ignore_errors=True)
        raise CheckpointError(
            f"could not write checkpoint {name} in {root}: {_reason(err)}; nothing of it was kept and {_still(root)}. "
            "Free some space, then continue with --resume"
        ) from None
    done = sorted(p for p in root.glob("ep-*") if p.is_dir() and p.name <= name)
    later = [p for p in root.glob("ep-*") if p.is_dir() and p.name > name]  # corrupt ones a resume skipped
    for old in done[:-_KEEP] + later:
        shutil.rmtree(old, ignore_errors=True)
    prune_replay(run_dir)
    return final


def save_replay_part(run_dir: Path, name: str, tensors: dict[str, torch.Tensor]) -> str:
    """Write ``checkpoints/replay/<name>.safetensors`` atomically (synced); returns its path under
    ``checkpoints/`` (what a checkpoint's ``state.json`` lists). A failure leaves nothing of it."""
    root = Path(run_dir) / CHECKPOINTS_DIR / REPLAY_DIR
    root.mkdir(parents=True, exist_ok=True)
    final = root / f"{name}.safetensors"
    try:
        replace_atomically(final, lambda tmp: save_tensors(
            {k: v.detach().contiguous().cpu() for k, v in tensors.items()}, tmp))
    except (OSError, SafetensorError) as err:
        raise CheckpointError(f"could not write the replay file {final} of the next checkpoint: {_reason(err)}; "
                              f"nothing of it was kept and {_still(Path(run_dir) / CHECKPOINTS_DIR)}. Free some space, "
                              "then continue with --resume") from None
    return f"{REPLAY_DIR}/{final.name}"


def _still(root: Path) -> str:
    previous = _pointer_name(root)
    return f"the latest checkpoint is still {previous}" if previous else "no earlier checkpoint exists"


def load_replay_part(run_dir: Path, rel: str) -> dict[str, torch.Tensor]:
    path = Path(run_dir) / CHECKPOINTS_DIR / rel
    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as err:
        raise CheckpointError(f"replay file {path} of the checkpoint is missing or corrupt ({err}); continue "
                              "from an earlier checkpoint by removing the later ones, or start the run again") from None


def prune_replay(run_dir: Path) -> None:
    """Remove the replay files that no kept checkpoint lists (kept when a checkpoint cannot be read)."""
    root = Path(run_dir) / CHECKPOINTS_DIR
    if not (root / REPLAY_DIR).is_dir():
        return
    listed = set()
    for _ckpt, state in _states(root):
        if state is None:
            return  # a checkpoint we cannot read may need any of them
        for chain in state.get("replay", {}).values():
            listed.update(rel for rel, _rows in chain)
    for path in (root / REPLAY_DIR).glob("*.safetensors"):
        if f"{REPLAY_DIR}/{path.name}" not in listed:
            with contextlib.suppress(OSError):
                path.unlink()


def drop_replay(run_dir: Path) -> None:
    """For a finished run: remove its replay files (up to twice its memories: hundreds of MB at the quick
    budget, tens of GB for a whole reproduction) and record in its checkpoints that they are gone; a run
    trained further from them starts with empty memories. State first, then files: a crash between them
    leaves files that no checkpoint lists, removed by the next :func:`prune_replay`."""
    root = Path(run_dir) / CHECKPOINTS_DIR
    for ckpt, state in _states(root):
        if state is not None and state.get("replay"):
            state.update(replay={}, replay_dropped=True)
            write_atomic_text(ckpt / _STATE, json.dumps(state, indent=1))
    shutil.rmtree(root / REPLAY_DIR, ignore_errors=True)


def _states(root: Path) -> Iterator[tuple[Path, dict | None]]:
    """Each checkpoint folder under ``root`` and its state.json (None where it cannot be read)."""
    for ckpt in root.glob("ep-*"):
        try:
            yield ckpt, json.loads((ckpt / _STATE).read_text())
        except (OSError, json.JSONDecodeError):
            yield ckpt, None


def _reason(err: Exception) -> str:
    if isinstance(err, OSError):
        return err.strerror or str(err)
    text = str(err)  # safetensors wraps the OS error in its own message
    return "No space left on device" if "StorageFull" in text or "No space left" in text else text


def _pointer_name(root: Path) -> str | None:
    try:
        return (root / LATEST_FILE).read_text().strip() or None
    except OSError:
        return None


def _is_complete(path: Path) -> bool:
    return (path / _STATE).is_file() and (path / _TENSORS).is_file()


def _candidates(root: Path) -> list[Path]:
    """Checkpoint folders to try, best first: the one ``latest`` names, then the others, newest first."""
    named = _pointer_name(root)
    others = sorted((p for p in root.glob("ep-*") if p.is_dir()), key=lambda p: p.name, reverse=True)
    first = [root / named] if named and _VALID_NAME.fullmatch(named) and (root / named).is_dir() else []
    return first + [p for p in others if not first or p != first[0]]


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The checkpoint ``latest`` names if it is complete, else the newest complete one; None if there is none.

    A ``latest`` pointer naming a missing or incomplete folder is warned about, not fatal: the run
    goes on from the newest complete checkpoint (see :func:`load_latest_checkpoint` for corrupt files).
    """
    root = Path(run_dir) / CHECKPOINTS_DIR
    named = _pointer_name(root)
    for path in _candidates(root):
        if _is_complete(path):
            if named and path.name != named:
                warnings.warn(CheckpointWarning(
                    f"{root / LATEST_FILE} names {named!r}, which is missing or incomplete; using {path.name}, "
                    "the newest complete checkpoint"))
            return path
    return None


def load_latest_checkpoint(run_dir: Path) -> tuple[Path, dict[str, torch.Tensor], dict[str, Any]] | None:
    """(path, tensors, state) of the newest intact checkpoint of a run, or None if it has no checkpoint.

    A corrupt or incomplete newer checkpoint is skipped with a warning naming the bad file, so
    that evaluating, rendering and resuming go on from the previous one, which is still on
    disk. If every checkpoint is bad, a CheckpointError lists them.
    """
    root = Path(run_dir) / CHECKPOINTS_DIR
    named = _pointer_name(root)
    bad = []
    if named and not (root / named).is_dir():
        bad.append(f"{root / LATEST_FILE} names {named!r}, which does not exist")
    for path in _candidates(root):
        if not _is_complete(path):
            bad.append(f"{path.name} is incomplete")
            continue
        try:
            tensors, state = load_checkpoint(path)
        except CheckpointError as err:
            bad.append(str(err))
            continue
        if bad:
            warnings.warn(CheckpointWarning(f"skipped a bad checkpoint ({'; '.join(bad)}); using {path}"))
        return path, tensors, state
    if bad:
        raise CheckpointError(f"no intact checkpoint in {root} ({'; '.join(bad)}); start the run again in a new "
                              "--out directory")
    return None


def load_checkpoint(path: Path) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Read a checkpoint folder; a corrupt or unreadable one raises CheckpointError."""
    path = Path(path)
    try:
        tensors = load_file(str(path / _TENSORS))
    except (SafetensorError, OSError, ValueError) as err:
        raise CheckpointError(f"checkpoint {path / _TENSORS} is corrupt or unreadable ({err})") from None
    try:
        state = json.loads((path / _STATE).read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise CheckpointError(f"checkpoint {path / _STATE} is corrupt or unreadable ({err})") from None
    if not isinstance(state, dict) or "episode" not in state:
        raise CheckpointError(f"checkpoint {path / _STATE} has no episode counter")
    return tensors, state


def check_tensors_match(expected: dict[str, torch.Tensor], found: dict[str, torch.Tensor], where: Path) -> None:
    """Raise a clear CheckpointError if a checkpoint's tensors do not fit the model being restored."""
    # a rollout's length is that of the steps collected when the checkpoint was written (checked on loading)
    missing = sorted(k for k in set(expected) - set(found) if "rollout." not in k)
    # optimizer moments exist only after a first update, so a fresh model lacks them: never a mismatch
    extra = sorted(k for k in set(found) - set(expected) if "optim." not in k and "rollout." not in k)
    if missing or extra:
        raise CheckpointError(
            f"checkpoint {where} does not match this run's model: missing {missing[:5]}, unexpected {extra[:5]}. "
            "Was it written with another --algo, --mode or world?"
        )
    for key, tensor in expected.items():
        if "rollout." in key or key not in found:
            continue
        if tuple(found[key].shape) != tuple(tensor.shape):
            raise CheckpointError(
                f"checkpoint {where} does not match this run's model: {key} has shape {tuple(found[key].shape)}, "
                f"expected {tuple(tensor.shape)}. Was it written with another world or network size?"
            )
