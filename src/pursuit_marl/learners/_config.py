"""JSON round trip shared by the learners' frozen config dataclasses."""

from __future__ import annotations

import dataclasses
from typing import Any

from ..errors import ConfigError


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
