"""The pinned install: constraints.txt pins every dependency within pyproject.toml's ranges, and this
environment was installed with it (what `make test` and CI do)."""

from __future__ import annotations

import re
import sys
from importlib import metadata
from pathlib import Path

import pytest
from packaging.markers import Marker
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]


def declared() -> list[Requirement]:
    """Every requirement of pyproject.toml: the core ones and those of every extra."""
    if sys.version_info >= (3, 11):
        import tomllib

        project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
        texts = project["dependencies"] + [r for reqs in project["optional-dependencies"].values() for r in reqs]
    else:  # the installed metadata of the same file
        texts = [t.split(";")[0] for t in metadata.requires("pursuit-marl")]
    return [Requirement(t) for t in texts]


def pins() -> dict[str, tuple[Version, Marker]]:
    out = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        req = Requirement(line)
        (spec,) = req.specifier
        assert spec.operator == "==", f"constraints.txt must pin exact versions: {line}"
        out[canonicalize_name(req.name)] = (Version(spec.version), req.marker)
    return out


def test_every_dependency_is_pinned_within_its_range():
    pinned = pins()
    for req in declared():
        name = canonicalize_name(req.name)
        assert name in pinned, f"{req.name} is not in constraints.txt: run `make constraints`"
        assert req.specifier.contains(pinned[name][0], prereleases=True), \
            f"constraints.txt pins {req.name}=={pinned[name][0]}, outside pyproject.toml's {req}"


def test_this_environment_has_the_pinned_versions():
    pinned = pins()
    assert pinned["torch"][0] == Version("2.13.0")
    assert re.search(r"^TORCH\s*:=\s*torch==2\.13\.0$", (ROOT / "Makefile").read_text(), re.M)
    here = {name: v for name, (v, marker) in pinned.items() if marker is None or marker.evaluate()}
    if not here:
        pytest.skip(f"constraints.txt pins versions for another interpreter or platform (its header says which)")
    checked = 0
    for name, version in here.items():
        try:
            installed = Version(metadata.version(name)).public
        except metadata.PackageNotFoundError:
            continue  # an extra this environment does not install (e.g. the benchmark peers)
        assert Version(installed) == version, \
            f"{name} {installed} is installed but constraints.txt pins {version}: run `make install`"
        checked += 1
    assert checked >= 10  # at least the core dependencies and the test tools
