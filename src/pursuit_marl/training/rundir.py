"""A run directory's life: claimed, checked, held while it trains, released.

``run_directory(config, out, resume)`` is the one way training opens a run directory.
Training code does everything else inside the ``with`` block. In order:

1. **Claim.** ``--resume`` needs an existing run; a new run creates ``out`` if needed.
   ``out/.lock`` is then locked for the whole run (an OS file lock, which the kernel
   drops when the process dies, ``kill -9`` included, so a stale lock never blocks the
   next resume). A second process is refused with a message naming the holder's PID.
2. **Check.** A new run needs a directory that holds no run; ``resume`` needs a run of
   the same settings (only :data:`RESUME_FREE_FIELDS` may differ). A directory that
   holds only the remains of a start that never finished an episode (a ``config.json``
   left by a crash) holds no run: nothing in it is worth keeping.
3. **Write** ``config.json`` and yield.
4. **Undo a failed start.** If the ``with`` block raises before the run has anything
   worth keeping, the directory is put back as it was, so that the corrected command
   works: a new run that finished no episode removes what it wrote (and ``out`` itself
   if it made it); a resume that wrote no new checkpoint restores ``config.json`` and
   ``summary.json``. A run that made progress is left as it is, ready for ``--resume``.

The context manager keeps no state outside the directory it opens (apart from a
per-process set of directories held, which makes opening the same directory twice
in one process a clear error rather than a silent mix of two runs), so a run group
can hold several run directories at once with ``contextlib.ExitStack``.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import socket
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from ..errors import CheckpointError, ConfigError
from .checkpoint import CHECKPOINTS_DIR, LATEST_FILE, write_atomic_text
from .config import TrainConfig

try:
    import fcntl
except ImportError:  # not POSIX: run directories are not locked there
    fcntl = None

CONFIG_FILE = "config.json"
SUMMARY_FILE = "summary.json"
METRICS_FILE = "metrics.csv"
EVAL_FILE = "eval.csv"
LOCK_FILE = ".lock"
#: Every name a run writes into its directory (the undo removes only these).
RUN_FILES = (CONFIG_FILE, METRICS_FILE, EVAL_FILE, SUMMARY_FILE, CHECKPOINTS_DIR, "tb", LOCK_FILE)

#: Fields that may change when a run is resumed: how long to train, how to show it, where to compute it.
RESUME_FREE_FIELDS = frozenset({"episodes", "cpu_minutes", "progress", "tensorboard", "checkpoint_every", "device"})

#: Where a run's trained prey are: a results tree moved elsewhere names the same prey by another path.
PREY_PATH_FIELDS = ("prey_checkpoint", "eval_prey")

_HELD: set[Path] = set()  # run directories this process holds open


def group_runs(out: Path) -> list[str]:
    """The ``seed<k>`` run directories of a run group's folder (``train --seeds``), by seed; [] if none."""
    runs = [p for p in Path(out).glob("seed*") if p.name[4:].isdigit() and (p / CONFIG_FILE).exists()]
    return [p.name for p in sorted(runs, key=lambda p: int(p.name[4:]))]


def load_run_config(run_dir: str | Path) -> TrainConfig:
    path = Path(run_dir) / "config.json"
    if not path.exists():
        runs = group_runs(Path(run_dir))
        if runs:
            raise CheckpointError(f"{run_dir} holds a run group ({', '.join(runs)}), not one run: give one of its "
                                  f"runs, e.g. {Path(run_dir) / runs[0]}")
        raise CheckpointError(f"{run_dir} is not a training run directory (no config.json); train one with "
                              "`pursuit-marl train --out DIR`")
    try:
        return TrainConfig.from_dict(json.loads(path.read_text()))
    except (json.JSONDecodeError, ConfigError) as err:
        raise CheckpointError(f"{path} is corrupt or from another version: {err}") from None


def holds_run(out: Path) -> bool:
    """Whether ``out`` holds something worth keeping: a played episode, a checkpoint or a summary."""
    if (out / SUMMARY_FILE).exists():
        return True
    ckpts = out / CHECKPOINTS_DIR
    if ckpts.is_dir() and any(p.is_dir() and p.name.startswith("ep-") for p in ckpts.iterdir()):
        return True
    return _metrics_rows(out / METRICS_FILE) > 0


def _metrics_rows(path: Path) -> int:
    try:
        with open(path, newline="") as f:
            return max(0, sum(1 for row in csv.reader(f) if row) - 1)  # minus the header
    except OSError:
        return 0


def check_resumable(config: TrainConfig, out: Path) -> None:
    """Raise a clear error unless the run in ``out`` may be continued with ``config``: the same settings
    as its ``config.json`` and as its last checkpoint was trained with (a config.json edited by hand
    would otherwise go on with mixed settings), but for :data:`RESUME_FREE_FIELDS`."""
    path = out / CONFIG_FILE
    try:
        saved = TrainConfig.from_dict(json.loads(path.read_text()))
    except (json.JSONDecodeError, ConfigError) as err:
        raise CheckpointError(f"{path} is corrupt or from another version: {err}") from None
    trained = _checkpoint_config(out)
    if trained is not None:
        changed = _differences(saved, trained, ignore=PREY_PATH_FIELDS)  # a moved tree renames the prey
        if changed:
            raise ConfigError(f"{path} was changed since the run's last checkpoint was written ({changed}): the run "
                              "cannot go on with other settings. Put config.json back, or train a new run in "
                              "another --out")
    differ = _differences(config, saved)
    if differ:
        raise ConfigError(f"cannot resume {out} with different settings: {differ} (only "
                          f"{', '.join(sorted(RESUME_FREE_FIELDS))} may change); train a new run in another --out")


def _differences(config: TrainConfig, saved: TrainConfig, ignore: tuple[str, ...] = ()) -> str:
    """The fields (but the resume-free ones) in which two configs differ, as 'name (saved -> new)'."""
    mine, theirs = config.resolved(), saved.resolved()  # the algorithms' defaults filled in on both sides
    differ = sorted(k for k in set(mine) | set(theirs)
                    if k not in RESUME_FREE_FIELDS and k not in ignore and mine.get(k) != theirs.get(k)
                    and not (k in PREY_PATH_FIELDS and _same_prey(config, saved, k)))
    return ", ".join(f"{k} ({theirs.get(k)!r} -> {mine.get(k)!r})" for k in differ)


def _checkpoint_config(out: Path) -> TrainConfig | None:
    """The config the run's latest checkpoint was written with (None: no readable checkpoint)."""
    from .checkpoint import latest_checkpoint

    ckpt = latest_checkpoint(out)
    try:
        return TrainConfig.from_dict(json.loads((ckpt / "state.json").read_text())["config"]) if ckpt else None
    except (OSError, KeyError, json.JSONDecodeError, ConfigError):
        return None  # unreadable: loading it says so


def _same_prey(a: TrainConfig, b: TrainConfig, field: str) -> bool:
    """Whether two configs' ``field`` (a prey path) name trained prey with the same network weights."""
    from .prey import prey_tensors

    paths = []
    for c in (a, b):
        p = c.prey_path() if field == "prey_checkpoint" else c.eval_prey_path()
        if p is None:
            return False
        paths.append(p)
    try:
        ta, tb = (prey_tensors(p)[0] for p in paths)
    except CheckpointError:
        return False
    return set(ta) == set(tb) and all(ta[k].shape == tb[k].shape and bool((ta[k] == tb[k]).all()) for k in ta)


def finished_episodes(out: Path) -> int | None:
    """Episodes a finished run trained (its summary.json), None if it is not finished."""
    try:
        return int(json.loads((out / SUMMARY_FILE).read_text())["episodes"])
    except (OSError, KeyError, ValueError, TypeError):
        return None


def is_finished(out: Path, config: TrainConfig) -> bool:
    """Whether ``out`` holds a finished run that ``config`` would not train further: one of at least
    ``config.episodes`` episodes, or one stopped by a CPU budget at least as large as ``config``'s."""
    if not (out / SUMMARY_FILE).exists() or not (out / CONFIG_FILE).exists():
        return False
    summary = json.loads((out / SUMMARY_FILE).read_text())
    saved = json.loads((out / CONFIG_FILE).read_text())
    if summary.get("episodes", saved.get("episodes")) >= config.episodes:
        return True
    budget = saved.get("cpu_minutes")
    return "stopped" in summary and budget is not None and (config.cpu_minutes is None or budget >= config.cpu_minutes)


def what_was_saved(outs: list[Path], configs: list[TrainConfig], resume_command: str) -> str:
    """One line on a stopped training command: each run's last checkpoint, and how to go on."""
    from .checkpoint import latest_checkpoint

    parts, resumable = [], False
    for out, config in zip(outs, configs):
        if not out.is_dir() or not (out / CONFIG_FILE).exists():
            parts.append(f"{out}: nothing (stopped before its first episode ended)")
            continue
        if is_finished(out, config):
            parts.append(f"{out}: finished")
            continue
        ckpt = latest_checkpoint(out)
        played = _metrics_rows(out / METRICS_FILE)
        resumable |= holds_run(out)
        if ckpt is None:
            parts.append(f"{out}: no checkpoint yet ({played} episodes logged, which a resume plays again)")
        else:
            episode = int(ckpt.name.split("-")[1])
            again = f"episode {episode} is" if played == episode + 1 else f"episodes {episode}-{played - 1} are"
            lost = f"; {again} played again" if played > episode else ""
            parts.append(f"{out}: the checkpoint of episode {episode} of {config.episodes}{lost}")
    go_on = f"resume with: {resume_command}" if resumable else "start it again with the same command"
    return "saved " + "; ".join(parts) + f". To go on, {go_on}"


# ---------------------------------------------------------------------------------------------- the lock
class RunDirLock:
    """An exclusive, non-blocking lock on ``out/.lock``; the file names its holder for the refusal message."""

    def __init__(self, out: Path):
        self.out = out
        self.path = out / LOCK_FILE
        self._file = None

    def acquire(self) -> None:
        if fcntl is None:
            warnings.warn(f"{self.out} is not locked against a second process (no fcntl on this platform)", stacklevel=3)
            return
        for _ in range(5):
            f = open(self.path, "a+")
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = self._holder(f)
                f.close()
                raise ConfigError(
                    f"{self.out} is in use by another process ({holder}); a run directory is trained by one process "
                    "at a time: wait for it to finish or stop it, then run this again"
                ) from None
            # A holder that removed its directory (an undone start) may have unlinked the file after we opened
            # it: then we hold a lock on a file nobody else sees, so open the path again.
            try:
                same = os.stat(self.path).st_ino == os.fstat(f.fileno()).st_ino
            except FileNotFoundError:
                same = False
            if same:
                f.seek(0)
                f.truncate()
                f.write(json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                    "since": time.strftime("%Y-%m-%d %H:%M:%S")}) + "\n")
                f.flush()
                self._file = f
                return
            f.close()
            if not self.out.is_dir():
                raise ConfigError(f"{self.out} was removed while this process was opening it; run this again")
        raise ConfigError(f"could not lock {self.path}; run this again")

    @staticmethod
    def _holder(f) -> str:
        try:
            f.seek(0)
            info = json.loads(f.read() or "{}")
            return f"PID {info['pid']} on {info['host']}, since {info['since']}"
        except (ValueError, KeyError, OSError):
            return "its PID is unknown"

    def release(self, remove: bool = False) -> None:
        if self._file is None:
            return
        if remove:
            with contextlib.suppress(OSError):
                self.path.unlink()
        self._file.close()  # closing drops the lock
        self._file = None


# ---------------------------------------------------------------------------------------------- the life
@dataclass
class _Entry:
    """What ``out`` held when it was opened, so that a failed start can be undone."""

    resumed_run: bool
    latest: str | None
    config_text: str | None
    summary_text: str | None


def _read(path: Path) -> str | None:
    try:
        return path.read_text()
    except OSError:
        return None


def _claim(config: TrainConfig, out: Path, resume: bool) -> _Entry:
    """Steps 2 and 3 of the module docstring (the lock is held); returns what to undo on failure."""
    running = holds_run(out)
    if running and not resume:
        raise ConfigError(
            f"{out} already holds a run; pass --resume to continue it, or choose another --out (nothing was changed)"
        )
    resumed = running and resume
    if resumed:
        check_resumable(config, out)
    entry = _Entry(resumed, _read(out / CHECKPOINTS_DIR / LATEST_FILE), _read(out / CONFIG_FILE),
                   _read(out / SUMMARY_FILE))
    if resumed and (out / SUMMARY_FILE).exists():
        (out / SUMMARY_FILE).unlink()  # asked to train for longer: not finished until it is
    write_atomic_text(out / CONFIG_FILE, json.dumps(config.to_dict(), indent=1) + "\n")
    return entry


def _undo(out: Path, entry: _Entry) -> bool:
    """Put ``out`` back as it was if the failed run left nothing worth keeping; True if a new run was removed."""
    if entry.resumed_run:
        if _read(out / CHECKPOINTS_DIR / LATEST_FILE) == entry.latest:  # no new checkpoint: nothing gained
            for name, text in ((CONFIG_FILE, entry.config_text), (SUMMARY_FILE, entry.summary_text)):
                if text is not None:
                    write_atomic_text(out / name, text)
        return False
    if holds_run(out):
        return False  # it played episodes before failing: keep them for --resume or a look
    for name in RUN_FILES:
        path = out / name
        if name == LOCK_FILE:
            continue  # removed by the lock's release, while still held
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        elif path.exists():
            path.unlink()
    return True


@contextlib.contextmanager
def run_directory(config: TrainConfig, out: str | Path, resume: bool) -> Iterator[Path]:
    """Open ``out`` for this run (see the module docstring) and yield it."""
    out = Path(out)
    key = out.resolve()
    if key in _HELD:
        raise ConfigError(f"{out} is already open for training in this process; give each run its own directory")
    if resume and not (out / CONFIG_FILE).exists():
        runs = group_runs(out)
        if runs:
            seeds = ",".join(r[4:] for r in runs)
            raise ConfigError(f"{out} holds a run group ({', '.join(runs)}), not one run: resume the group with "
                              f"--out {out} --seeds {seeds} --resume, or one of its runs with --out {out / runs[0]} "
                              "--resume")
        why = "does not exist" if not out.exists() else "holds no run (no config.json)"
        raise ConfigError(f"there is nothing to resume in {out}: it {why}. Start the run without --resume: "
                          f"pursuit-marl train --out {out} ...")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} is a file, not a directory; choose another --out")
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    had_lock_file = (out / LOCK_FILE).exists()
    lock = RunDirLock(out)
    try:
        lock.acquire()
    except BaseException:
        if created:
            with contextlib.suppress(OSError):
                out.rmdir()
        raise
    _HELD.add(key)
    entry = None
    undone = False  # the directory is back as it was before this call
    try:
        entry = _claim(config, out, resume)
        yield out
    except BaseException:
        if entry is None:  # refused before writing anything
            undone = True
        else:
            try:
                undone = _undo(out, entry)
            except OSError as err:  # never hide the run's own error behind the undo's
                warnings.warn(f"could not undo the failed start in {out}: {err}", stacklevel=3)
        raise
    finally:
        _HELD.discard(key)
        lock.release(remove=undone and not had_lock_file)
        if undone and created:
            with contextlib.suppress(OSError):
                out.rmdir()  # only if empty: never anything but what this call made
