"""``--set FIELD=VALUE`` options: world-field overrides from the command line."""

from __future__ import annotations

import json

from .errors import ConfigError


def parse_overrides(pairs: list[str]) -> dict:
    """'field=value' strings to a dict, values parsed as JSON where possible (numbers, true/false)."""
    out = {}
    for pair in pairs:
        if "=" not in pair:
            raise ConfigError(f"--set expects FIELD=VALUE, got {pair!r}")
        key, value = pair.split("=", 1)
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out
