"""Random scenarios, checked: hypothesis draws small scenarios on the 7- and 19-cell
grids and runs each one on real SUMO with the invariant checks on (what
``hexbridge run --check-invariants`` does: capacity, conservation and SUMO agreeing at
every step, then every check of ``hexbridge.verify.check_tables`` on the written
tables, optimal decisions included).

Drawn: the traffic (batches, constant volume, random releases, sweeps, explicit pairs),
k_t mode (adaptive with a drawn range, or fixed with a drawn value), the routing view
(windowed, decayed, none), the hold policy and exclusion scope, the tie rule,
``holding.max_in_airspace``, closed cells and per-cell ``u_scale`` factors, the seed.

* In the suite: ``EXAMPLES_IN_SUITE`` examples (about a minute).
* The long drill: ``HEXBRIDGE_LONG_DRILLS=1 python -m pytest -q -m slow
  tests/test_random_scenarios.py`` runs ``HEXBRIDGE_LONG_EXAMPLES`` examples (default
  1,000); ``HEXBRIDGE_LONG_SEED=N`` draws another reproducible set (hypothesis seed N).
  See RELIABILITY.md for the results.

Both are derandomized (``derandomize=True``, no example database): the same examples on
every machine, so the suite never fails by chance; a failure is a real bug, and
hypothesis prints the scenario that shows it.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, seed, settings
from hypothesis import strategies as st

from hexbridge.errors import ConfigError
from hexbridge.model.config import scenario_from_dict
from hexbridge.model.geometry import HexGrid
from hexbridge.outputs import FINAL_STATUSES, is_finished, read_marker

pytestmark = pytest.mark.sumo

EXAMPLES_IN_SUITE = 60
LONG = os.environ.get("HEXBRIDGE_LONG_DRILLS") == "1"
LONG_EXAMPLES = int(os.environ.get("HEXBRIDGE_LONG_EXAMPLES", "1000"))
# HEXBRIDGE_LONG_SEED=N: the long drill draws other examples (hypothesis seed N, not
# derandomized): still reproducible, with the same N
LONG_SEED = os.environ.get("HEXBRIDGE_LONG_SEED")
GRIDS = {rings: HexGrid(rings, 2.5) for rings in (1, 2)}


@st.composite
def traffic(draw, rings: int) -> dict:
    g = GRIDS[rings]
    kind = draw(st.sampled_from(["batches", "constant", "releases", "sweep", "pairs"]))
    if kind == "batches":
        n = draw(st.integers(1, 3))
        sizes = draw(st.lists(st.integers(1, 6), min_size=n, max_size=n))
        gaps = draw(st.lists(st.sampled_from([0.0, 100.0, 300.0, 600.0]), min_size=n - 1,
                             max_size=n - 1))
        times = [0.0]
        for gap in gaps:
            times.append(times[-1] + gap + 1.0)
        return {"kind": "batches", "batch_sizes": sizes, "batch_times_s": times}
    if kind == "constant":
        return {"kind": "constant", "volume": draw(st.integers(1, 4)),
                "duration_s": draw(st.sampled_from([300.0, 800.0, 1500.0])),
                "warmup_s": draw(st.sampled_from([0.0, 100.0]))}
    if kind == "releases":
        times = draw(st.lists(st.floats(0.0, 1500.0).map(lambda x: round(x, 1)),
                              min_size=1, max_size=10))
        return {"kind": "releases", "releases_s": sorted(times)}
    if kind == "sweep":
        n = draw(st.integers(1, 2))
        return {"kind": "sweep", "releases_s": [0.0, 700.0][:n]}
    # explicit pairs between boundary edges that do not share a vertex
    allowed = ~g.boundary_adjacency
    pairs = []
    for _ in range(draw(st.integers(1, 5))):
        o = draw(st.integers(0, g.n_boundary - 1))
        ds = [d for d in range(g.n_boundary) if allowed[o, d]]
        d = draw(st.sampled_from(ds))
        oc, oe = (int(x) for x in g.boundary[o])
        dc, de = (int(x) for x in g.boundary[d])
        pairs.append({"release_s": draw(st.sampled_from([0.0, 50.0, 400.0])),
                      "origin": [*g.coord(oc), oe], "dest": [*g.coord(dc), de]})
    return {"kind": "pairs", "pairs": pairs}


@st.composite
def scenarios(draw) -> dict:
    rings = draw(st.sampled_from([1, 2]))
    g = GRIDS[rings]
    cells = [g.coord(c) for c in range(g.n_cells)]
    closed = draw(st.lists(st.sampled_from(cells), max_size=2, unique=True))
    u_scale = [[q, r, f] for (q, r), f in draw(st.lists(
        st.tuples(st.sampled_from(cells), st.sampled_from([0.5, 1.5, 3.0])),
        max_size=2, unique_by=lambda x: x[0]))]
    adaptive = draw(st.booleans())
    kt = ({"mode": "adaptive", "range_miles": draw(st.sampled_from([5.0, 20.0, 50.0]))}
          if adaptive else {"mode": "fixed", "value": draw(st.sampled_from([0.0, 1.0, 6.0]))})
    view = draw(st.sampled_from(["windowed", "decayed", "none"]))
    tr = draw(traffic(rings))
    if tr["kind"] == "pairs" and closed:
        closed_set = {tuple(c) for c in closed}
        tr["pairs"] = [p for p in tr["pairs"] if tuple(p["origin"][:2]) not in closed_set
                       and tuple(p["dest"][:2]) not in closed_set]
        if not tr["pairs"]:
            closed = []
            tr = draw(traffic(rings).filter(lambda t: t["kind"] != "pairs"))
    return {
        "name": "random", "seed": draw(st.integers(0, 2**31 - 1)),
        "grid": {"rings": rings, "edge_miles": 2.5, "closed": [list(c) for c in closed],
                 "u_scale": u_scale},
        "holding": {"policy": draw(st.sampled_from(["exclude-occupied", "exclude-waited"])),
                    "exclude_scope": draw(st.sampled_from(["next-cell", "whole-plan"])),
                    "max_in_airspace": draw(st.sampled_from([0, 0, 1, 2, 4])),
                    "t_hold_s": draw(st.sampled_from([30.0, 150.0]))},
        "kt": kt,
        "routing": {"view": view, "window_s": 500.0, "tau_s": 300.0,
                    "tie_break": draw(st.sampled_from(["random", "lowest-edge"]))},
        "traffic": tr,
        "end": {"max_time_s": 12000.0, "gridlock_s": 2400.0, "stall_s": 2400.0},
    }


def check_random_scenario(data: dict) -> None:
    """Run ``data`` with invariants checked; a broken invariant raises InvariantError
    (a RunError), SUMO disagreeing raises RunError: either fails the test."""
    try:
        sc = scenario_from_dict(data)
    except ConfigError as exc:
        # closed cells that disconnect an origin from a destination: refused, as designed
        assert str(exc).startswith("grid.closed"), exc
        event("refused: the closed cells disconnect the airspace")
        return
    event(f"{len(sc.grid.closed)} closed cells, {len(sc.grid.u_scale)} u_scale cells")
    event(f"max_in_airspace {sc.holding.max_in_airspace}")
    from hexbridge.sim.run import run_scenario

    with tempfile.TemporaryDirectory(prefix="hexbridge-random-") as td:
        res, out = run_scenario(sc, Path(td) / "run", check_invariants=True)
        marker = read_marker(out)
        event(f"grid {sc.grid.rings} rings, traffic {sc.traffic.kind}")
        event(f"status {res.status}")
        event(f"{len(res.aircraft)} aircraft" if len(res.aircraft) < 10 else ">= 10 aircraft")
        assert res.status in FINAL_STATUSES, (res.status, res.message)
        assert is_finished(marker), marker
        assert marker["aircraft"] == len(res.aircraft)


_COMMON = dict(deadline=None, derandomize=True, database=None, print_blob=True,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                      HealthCheck.data_too_large])


@settings(max_examples=EXAMPLES_IN_SUITE, **_COMMON)
@given(scenarios())
def test_random_scenarios_keep_every_invariant(hexbridge_cache, data):
    check_random_scenario(data)


def _long_settings(f):
    if LONG_SEED is None:
        return settings(max_examples=LONG_EXAMPLES, **_COMMON)(f)
    return seed(int(LONG_SEED))(settings(max_examples=LONG_EXAMPLES,
                                         **{**_COMMON, "derandomize": False})(f))


@pytest.mark.slow
@pytest.mark.skipif(not LONG, reason="the long drill: set HEXBRIDGE_LONG_DRILLS=1")
@_long_settings
@given(scenarios())
def test_random_scenarios_long(hexbridge_cache, data):
    check_random_scenario(data)
