"""Packaging: the lower-bound constraints file pins exactly the lower bounds of pyproject.toml."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]


def _lower_bounds() -> dict[str, str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    specs = list(project["dependencies"]) + list(project["optional-dependencies"]["dev"])
    bounds = {}
    for spec in specs:
        m = re.match(r"([A-Za-z0-9_.-]+)(\[[^\]]*\])?\s*>=\s*([0-9][^,<; ]*)", spec)
        assert m, f"{spec!r} has no lower bound"
        bounds[m.group(1).lower()] = m.group(3)
    return bounds


def _pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "constraints-oldest.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, _, version = line.partition("==")
            pins[name.strip().lower()] = version.strip()
    return pins


def _release(version: str) -> Version:
    return Version(version)


def test_every_lower_bound_is_pinned_at_that_version():
    pins = _pins()
    for name, bound in _lower_bounds().items():
        assert name in pins, f"{name} >= {bound} is not pinned in constraints-oldest.txt"
        assert _release(pins[name]) == _release(bound), f"{name}: pinned {pins[name]}, lower bound {bound}"
