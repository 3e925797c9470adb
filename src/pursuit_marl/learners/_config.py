"""What the learners' frozen config dataclasses share: the JSON round trip and the checks of common fields."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Sequence

from ..errors import ConfigError
from ._precision import PRECISIONS

MODES = ("distributed", "centralised")
TORSOS = ("mlp", "conv")  # networks.build_torso's kinds


class JsonConfig:
    """Mixin for frozen config dataclasses: ``to_dict`` (tuples as lists) and a strict ``from_dict``."""

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]):
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(
                f"{cls.__name__} has no field(s) {', '.join(unknown)}; known fields are: {', '.join(sorted(known))}"
            )
        return cls(**data)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def validate_learner_fields(cfg: Any, cls: str, dense: Sequence[str]) -> Callable[[bool, str, str], None]:
    """Check the fields every learner config has (DQN, DRQN, A2C); returns the ``need`` checker.

    Those fields: mode, global_state, torso, hidden, conv_channels, the dense widths named in
    ``dense``, lr, adam_eps, gamma, grad_clip, precision. Each failure raises
    ``ConfigError("<cls>.<field>=<value> is invalid: <allowed>.")``.
    """

    def need(ok: bool, name: str, allowed: str) -> None:
        if not ok:
            raise ConfigError(f"{cls}.{name}={getattr(cfg, name)!r} is invalid: {allowed}.")

    need(isinstance(cfg.global_state, bool), "global_state", "allowed is True or False")
    need(cfg.mode in MODES, "mode", f"allowed is one of {MODES}")
    need(cfg.torso in TORSOS, "torso", f"allowed is one of {TORSOS}")
    need(isinstance(cfg.hidden, tuple) and 1 <= len(cfg.hidden) <= 8
         and all(_is_int(h) and 1 <= h <= 65536 for h in cfg.hidden),
         "hidden", "allowed is 1..8 layer widths, each an integer in 1..65536")
    need(isinstance(cfg.conv_channels, tuple) and 1 <= len(cfg.conv_channels) <= 4
         and all(_is_int(c) and 1 <= c <= 1024 for c in cfg.conv_channels),
         "conv_channels", "allowed is 1..4 filter counts, each an integer in 1..1024")
    for name in dense:
        v = getattr(cfg, name)
        need(_is_int(v) and 1 <= v <= 65536, name, "allowed is an integer in 1..65536")
    need(_is_num(cfg.lr) and 0 < cfg.lr <= 1, "lr", "allowed is 0 < lr <= 1")
    need(_is_num(cfg.adam_eps) and 0 < cfg.adam_eps <= 1, "adam_eps", "allowed is 0 < adam_eps <= 1")
    need(_is_num(cfg.gamma) and 0 <= cfg.gamma <= 1, "gamma", "allowed is 0 <= gamma <= 1")
    need(cfg.grad_clip is None or (_is_num(cfg.grad_clip) and cfg.grad_clip > 0), "grad_clip",
         "allowed is None or a number > 0")
    need(cfg.precision in PRECISIONS, "precision", f"allowed is one of {PRECISIONS}")
    return need
