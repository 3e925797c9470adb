"""A run directory's life: checked before a run starts, held while it trains.

``run_directory(out, config, resume)`` is the one way training opens a run directory:
it checks that ``out`` may hold this run (a new directory, or an earlier run of the
same settings when resuming), writes ``config.json`` and yields the directory.
Training code does everything else inside the ``with`` block.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Iterator

from ..errors import CheckpointError, ConfigError
from .checkpoint import write_atomic_text
from .config import TrainConfig

CONFIG_FILE = "config.json"
SUMMARY_FILE = "summary.json"

#: Fields that may change when a run is resumed: how long to train and how to show it.
RESUME_FREE_FIELDS = frozenset({"episodes", "cpu_minutes", "progress", "tensorboard", "checkpoint_every"})


def prepare_run_dir(config: TrainConfig, out: Path, resume: bool) -> TrainConfig:
    """Create the run directory, or check that an existing one may be resumed with this config."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / CONFIG_FILE
    if path.exists():
        if not resume:
            raise ConfigError(
                f"{out} already holds a run; pass --resume to continue it, or choose another --out (nothing was changed)"
            )
        try:
            saved = TrainConfig.from_dict(json.loads(path.read_text()))
        except (json.JSONDecodeError, ConfigError) as err:
            raise CheckpointError(f"{path} is corrupt or from another version: {err}") from None
        mine, theirs = config.resolved(), saved.resolved()
        differ = sorted(k for k in mine if k not in RESUME_FREE_FIELDS and mine[k] != theirs[k])
        if differ:
            raise ConfigError(
                f"cannot resume {out} with different settings: {', '.join(f'{k} ({theirs[k]!r} -> {mine[k]!r})' for k in differ)}"
            )
    write_atomic_text(path, json.dumps(config.to_dict(), indent=1) + "\n")
    return config


def is_finished(out: Path, config: TrainConfig) -> bool:
    """Whether ``out`` holds a finished run that ``config`` would not train further: one of at least
    ``config.episodes`` episodes, or one stopped by a CPU budget at least as large as ``config``'s."""
    if not (out / SUMMARY_FILE).exists():
        return False
    summary = json.loads((out / SUMMARY_FILE).read_text())
    saved = json.loads((out / CONFIG_FILE).read_text())
    if summary.get("episodes", saved.get("episodes")) >= config.episodes:
        return True
    budget = saved.get("cpu_minutes")
    return "stopped" in summary and budget is not None and (config.cpu_minutes is None or budget >= config.cpu_minutes)


@contextlib.contextmanager
def run_directory(config: TrainConfig, out: str | Path, resume: bool) -> Iterator[Path]:
    """Open ``out`` for this run (see the module docstring) and yield it."""
    out = Path(out)
    if resume and (out / SUMMARY_FILE).exists():
        (out / SUMMARY_FILE).unlink()  # asked to train for longer
    prepare_run_dir(config, out, resume)
    yield out
