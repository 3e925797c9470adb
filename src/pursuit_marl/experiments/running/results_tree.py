"""What a results tree holds already: whether a run directory is new, interrupted or finished, what a
run computes (its settings), and the finished runs a planned run may copy.

A run whose ``summary.json`` exists is finished and skipped; one whose directory holds a
``config.json`` but no summary was interrupted and is resumed (``train(..., resume=True)``). A
directory that holds a run of another configuration is an error (delete it or choose another ``--out``).

Runs of identical settings (the same TrainConfig up to cosmetic fields, seed included) are
trained once: figs. 4, 5, 9 and 10 share their baseline (distributed duelling DQN on
paper-20x20-8v2, graded reward, piecewise epsilon), so ``reproduce all`` trains it once per
seed and copies the finished run directory to the other figures (status ``copied``). Each
run is deterministic, so a copy is what training it again would write.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from ...errors import ConfigError
from ...training.checkpoint import write_atomic_text
from ...training.config import TrainConfig
from .plan import RunSpec

# Fields that do not change what a run computes: a differing value does not make it another run. The
# prey's paths are among them: in a results tree a run's prey are the tree's prey of its world and seed
# (both in its settings), wherever the tree is (a tree moved or read from another folder is the same).
COSMETIC_FIELDS = ("progress", "tensorboard", "device", "checkpoint_every", "prey_checkpoint", "eval_prey")


def run_state(spec: RunSpec) -> str:
    """'finished', 'interrupted' or 'new'; raises ConfigError if the directory holds another run."""
    d = spec.out
    if not (d / "config.json").exists():
        if (d / "summary.json").exists():
            raise ConfigError(f"{d} has a summary.json but no config.json; delete it to rerun")
        return "new"
    try:
        existing = TrainConfig.from_dict(json.loads((d / "config.json").read_text())).resolved()
    except (json.JSONDecodeError, ConfigError) as err:
        raise ConfigError(f"{d}/config.json is not a valid run config ({err}); delete {d} to rerun") from None
    planned = spec.config.resolved()
    differing = sorted(k for k in set(existing) | set(planned)
                       if k not in COSMETIC_FIELDS and _norm(existing.get(k)) != _norm(planned.get(k)))
    if differing:
        raise ConfigError(
            f"{d} holds a run of another configuration (differs in {', '.join(differing)}); "
            f"delete it or choose another --out")
    return "finished" if (d / "summary.json").exists() else "interrupted"


def _norm(v):
    return json.loads(json.dumps(v))


def settings_key(config: TrainConfig) -> str:
    """What a run computes, as canonical JSON: its resolved config (every learner setting filled in)
    without the cosmetic fields, with the world overrides (``env``) replaced by the whole world they
    make (the preset and overrides ``{"reward_mode": "graded"}`` and ``{}`` are one world when graded
    is the preset's)."""
    d = {k: v for k, v in _norm(config.resolved()).items() if k not in COSMETIC_FIELDS and k not in ("env", "preset")}
    d["world"] = _norm(config.world().to_dict())
    return json.dumps(d, sort_keys=True)


def finished_runs(root: Path) -> dict[str, Path]:
    """settings -> run directory, for every finished run under a results tree (``<root>/*/*/seed*``)."""
    out: dict[str, Path] = {}
    for summary in sorted(Path(root).glob("*/*/seed*/summary.json")):
        try:
            config = TrainConfig.from_dict(json.loads((summary.parent / "config.json").read_text()))
        except (OSError, ValueError):  # no, corrupt or foreign config: not a twin of anything
            continue
        out.setdefault(settings_key(config), summary.parent)
    return out


def copy_run(src: Path, spec: RunSpec) -> None:
    """Replace spec.out (a new or interrupted run directory) with a copy of the finished run src,
    whose config.json is then this run's own (the same settings, perhaps spelt otherwise)."""
    dst = spec.out
    tmp = dst.with_name(dst.name + ".copying")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(src, tmp)
    write_atomic_text(tmp / "config.json", json.dumps(spec.config.to_dict(), indent=1) + "\n")
    shutil.rmtree(dst, ignore_errors=True)
    tmp.rename(dst)
