"""Shared pytest fixtures for the hexbridge test suite.

* ``sumo_home``: makes sure ``SUMO_HOME`` points at the ``eclipse-sumo`` wheel
  (needed by libsumo and by the ``sumo`` binary), returns its value.
* ``hex_net``: a session-wide factory ``hex_net(rings, edge_miles)`` that runs
  the real netconvert once per parameter set into a session temp folder and
  returns that folder (holding ``hex.net.xml``, ``edges.parquet``, ...).
* ``hex_net_r5``: the default network (R = 5, s = 2.5 mi), generated once.
* ``HEXBRIDGE_CHECK_INVARIANTS=1`` is set for the whole session: every run
  checks its invariants (see ``hexbridge.verify.invariants``).
* ``hexbridge_cache``: points ``HEXBRIDGE_CACHE`` (where ``run_scenario`` and
  ``hexbridge run`` cache networks) at a session temp folder; returns it.

Tests that use the networks must not modify the folders they get.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# Every run in the test suite checks its invariants (capacity, continuity,
# conservation, optimal decisions) while running and on its tables at the end;
# CLI subprocesses inherit this.
os.environ["HEXBRIDGE_CHECK_INVARIANTS"] = "1"


@pytest.fixture(scope="session")
def sumo_home() -> str:
    import sumo

    os.environ.setdefault("SUMO_HOME", sumo.SUMO_HOME)
    return os.environ["SUMO_HOME"]


@pytest.fixture(scope="session")
def hex_net(tmp_path_factory, sumo_home):
    from hexbridge.sumo.netgen import generate_network

    cache: dict[tuple[int, float], Path] = {}

    def make(rings: int = 5, edge_miles: float = 2.5) -> Path:
        key = (int(rings), float(edge_miles))
        if key not in cache:
            out = tmp_path_factory.mktemp(f"net_r{key[0]}_s{key[1]:g}")
            generate_network(key[0], key[1], out)
            cache[key] = out
        return cache[key]

    return make


@pytest.fixture(scope="session")
def hex_net_r5(hex_net) -> Path:
    return hex_net(5, 2.5)


@pytest.fixture(scope="session")
def hexbridge_cache(tmp_path_factory, sumo_home):
    """``HEXBRIDGE_CACHE`` pointed at a session temp folder for the whole session, so
    runs (in this process and in CLI subprocesses, which inherit the environment)
    generate and cache their networks there, never in the user's cache. Restored at
    the end of the session."""
    path = tmp_path_factory.mktemp("hexbridge_cache")
    old = os.environ.get("HEXBRIDGE_CACHE")
    os.environ["HEXBRIDGE_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("HEXBRIDGE_CACHE", None)
    else:
        os.environ["HEXBRIDGE_CACHE"] = old
