"""Old names kept working for users' code and scripts: each use warns and names the new one and the version the
old name goes in (:data:`REMOVED_IN`), in one wording (:func:`renamed_message`): a DeprecationWarning in Python, a
line on stderr on the command line. The package itself uses the new names only (tests/test_deprecations.py checks that
every old name warns and still works).

The one helper is :func:`warn_renamed`; the others serve old names through it: :func:`renamed_attribute` (a class's
attribute), :func:`module_getattr` (a module's names), :class:`RenamedOption` (a command-line option).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from typing import Any, Callable


#: The release in which every old name served here goes: the next minor release after this one (0.1.0).
REMOVED_IN = "0.2.0"


def renamed_message(old: str, new: str) -> str:
    """The one wording of every old name's warning."""
    return f"{old} is deprecated and will be removed in pursuit-marl {REMOVED_IN}: use {new}"


def warn_renamed(old: str, new: str, stacklevel: int = 3) -> None:
    """Warn (DeprecationWarning) that ``old`` is deprecated, naming ``new`` and the release it goes in
    (``stacklevel``: the user's call)."""
    warnings.warn(renamed_message(old, new), DeprecationWarning, stacklevel=stacklevel)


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
    warning, and raises AttributeError for every other missing name. A new name with a dot is its full name
    (where it lives now); one without is the module's own."""

    def __getattr__(name: str) -> Any:
        if name in renamed:
            new, obj = renamed[name]
            warn_renamed(f"{module}.{name}", new if "." in new else f"{module}.{new}")
            return obj
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__


def moved_module(old: str, new: str) -> Callable[[str], Any]:
    """The ``__getattr__`` of a module's old home ``old``, now module ``new``: each name read there warns and is the
    one in ``new`` (imported when first read); a name ``new`` lacks raises AttributeError."""

    def __getattr__(name: str) -> Any:
        moved = importlib.import_module(new)
        if name.startswith("_") or not hasattr(moved, name):
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        warn_renamed(f"{old}.{name}", f"{new}.{name}")
        return getattr(moved, name)

    return __getattr__


class RenamedOption(argparse.Action):
    """A command-line option's earlier name, hidden from --help: it sets the option of its name now (``new``,
    e.g. ``--eps-schedule``, or what to write instead, e.g. ``--json PATH``) and says on stderr, once per use,
    that it is deprecated (:func:`renamed_message`'s wording)."""

    def __init__(self, option_strings, dest, new: str, **kwargs):
        kwargs.setdefault("default", argparse.SUPPRESS)  # the new option's default stands
        kwargs.setdefault("help", argparse.SUPPRESS)
        super().__init__(option_strings, dest, **kwargs)
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog}: warning: {renamed_message(option_string, self.new)}", file=sys.stderr)
        setattr(namespace, self.dest, values)
