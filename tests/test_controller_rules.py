"""The controller's rules without SUMO: a test double of the vehicle kernel
(tests/kernel_double.py) stands in for libsumo. The coupling itself stays tested on
real SUMO (tests/test_cosim.py, tests/test_hold_rules.py, ...)."""

from __future__ import annotations

from pathlib import Path

import pytest
from kernel_double import KernelDouble

from hexbridge.errors import InvariantError
from hexbridge.model.config import load_scenario
from hexbridge.sim.controller import Controller

DEMO = Path(__file__).resolve().parents[1] / "scenarios" / "demo.toml"


def controller(check: bool = True, **overrides) -> tuple[Controller, KernelDouble]:
    sc = load_scenario(DEMO, overrides)
    kernel = KernelDouble()
    ctl = Controller(sc, kernel, check_invariants=check)
    ctl.setup_sumo()
    return ctl, kernel


def test_entering_an_occupied_origin_cell_breaks_capacity():
    """The capacity check of an entry runs before the entrant is placed (it used to run
    after, when the cell's occupant was already the entrant, and could never fail)."""
    ctl, kernel = controller()
    a, b = ctl.aircraft[0], ctl.aircraft[1]
    ctl.occ.take(a.origin_cell, b.idx)
    with pytest.raises(InvariantError, match="capacity"):
        ctl._enter(a, 0, 1.0)
    assert kernel.commands("add_vehicle") == []


def test_an_entry_into_a_free_cell_inserts_the_vehicle():
    ctl, kernel = controller()
    a = ctl.aircraft[0]
    ctl._enter(a, 0, 1.0)
    assert ctl.occ.occupant[a.origin_cell] == a.idx and a.status == "airborne"
    (_, vid, edges), = kernel.commands("add_vehicle")
    assert vid == a.id and edges[0].startswith("in")
