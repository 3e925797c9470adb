"""Old names kept working for users' code and scripts: each use warns (DeprecationWarning) and names the new
one. The package itself uses the new names only (tests check that an old name warns and still works)."""

from __future__ import annotations

import argparse
import sys
import warnings
from typing import Any, Callable


def warn_renamed(old: str, new: str, stacklevel: int = 3) -> None:
    """Warn that ``old`` is deprecated and ``new`` is its name now (``stacklevel``: the user's call)."""
    warnings.warn(f"{old} is deprecated: it is now {new}", DeprecationWarning, stacklevel=stacklevel)


def renamed_attribute(owner: str, old: str, new: str) -> property:
    """A class's attribute ``old`` that reads and sets its attribute ``new``, with a warning each time
    (``owner``: the class's name, for the warning)."""

    def get(self):
        warn_renamed(f"{owner}.{old}", f"{owner}.{new}")
        return getattr(self, new)

    def set_(self, value) -> None:
        warn_renamed(f"{owner}.{old}", f"{owner}.{new}")
        setattr(self, new, value)

    return property(get, set_, doc=f"The earlier name of ``{new}`` (deprecated).")


def module_getattr(module: str, renamed: dict[str, tuple[str, Any]]) -> Callable[[str], Any]:
    """A module's ``__getattr__`` that serves each old name of ``renamed`` (old -> (new name, object)) with a
    warning, and raises AttributeError for every other missing name."""

    def __getattr__(name: str) -> Any:
        if name in renamed:
            new, obj = renamed[name]
            warn_renamed(f"{module}.{name}", f"{module}.{new}")
            return obj
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__


class RenamedOption(argparse.Action):
    """A command-line option's earlier name, hidden from --help: it sets the option of its name now (``new``,
    e.g. ``--eps-schedule``) and says on stderr, once per use, that it is deprecated."""

    def __init__(self, option_strings, dest, new: str, **kwargs):
        kwargs.setdefault("default", argparse.SUPPRESS)  # the new option's default stands
        kwargs.setdefault("help", argparse.SUPPRESS)
        super().__init__(option_strings, dest, **kwargs)
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog}: {option_string} is deprecated: it is now {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, values)
