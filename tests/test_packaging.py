"""Packaging: the SUMO wheels hexbridge installs are one release.

eclipse-sumo and libsumo 1.28 require ``sumo-data>=1.28.0`` (their wheel metadata), which
alone lets pip pull the newest sumo-data (1.29) beside the 1.28 binaries. pyproject.toml
pins every SUMO distribution to the same release, and the environment the tests run in
must hold that release of each.
"""

from __future__ import annotations

import importlib.metadata as md
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUMO_DISTS = ("eclipse-sumo", "libsumo", "sumolib", "traci", "sumo-data")


def _requirements() -> dict[str, str]:
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"][
        "dependencies"]
    out = {}
    for d in deps:
        m = re.match(r"([A-Za-z0-9_.-]+)(.*)", d)
        out[m.group(1).lower()] = m.group(2).replace(" ", "")
    return out


def test_every_sumo_distribution_is_pinned_to_one_release():
    req = _requirements()
    pins = {name: req.get(name) for name in SUMO_DISTS}
    assert None not in pins.values(), f"not in pyproject's dependencies: {pins}"
    assert len(set(pins.values())) == 1, pins
    assert re.fullmatch(r">=(\d+)\.(\d+),<\1\.\d+", pins["eclipse-sumo"]), pins


def _release(version: str) -> tuple[int, int]:
    major, minor = version.split(".")[:2]
    return int(major), int(minor)


def test_the_installed_sumo_distributions_are_one_release():
    """What pip installed from pyproject: eclipse-sumo's release for every SUMO wheel
    (sumo-data included, which eclipse-sumo only bounds from below)."""
    versions = {name: md.version(name) for name in SUMO_DISTS}
    assert len({_release(v) for v in versions.values()}) == 1, versions
    lower = [r for r in md.requires("eclipse-sumo") or [] if r.startswith("sumo-data")]
    assert lower, "eclipse-sumo no longer requires sumo-data: drop the pin"
