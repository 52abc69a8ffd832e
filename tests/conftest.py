"""Shared pytest fixtures for the hexbridge test suite.

* ``sumo_home``: makes sure ``SUMO_HOME`` points at the ``eclipse-sumo`` wheel
  (needed by libsumo and by the ``sumo`` binary), returns its value.
* ``hex_net``: a session-wide factory ``hex_net(rings, edge_miles)`` that runs
  the real netconvert once per parameter set into a session temp folder and
  returns that folder (holding ``hex.net.xml``, ``edges.parquet``, ...).
* ``hex_net_r5``: the default network (R = 5, s = 2.5 mi), generated once.

Tests that use the networks must not modify the folders they get.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def sumo_home() -> str:
    import sumo

    os.environ.setdefault("SUMO_HOME", sumo.SUMO_HOME)
    return os.environ["SUMO_HOME"]


@pytest.fixture(scope="session")
def hex_net(tmp_path_factory, sumo_home):
    from hexbridge.netgen import generate_network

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
