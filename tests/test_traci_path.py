"""The --gui code path: the same controller over traci (a SUMO server process)
instead of libsumo. sumo-gui needs a display, so the test starts the plain
`sumo` binary through traci; everything else is the --gui path."""

from __future__ import annotations

import pandas as pd
import pytest

import hexbridge.sim.run
import hexbridge.sumo.adapter as sumo_adapter
from hexbridge.model.config import scenario_from_dict
from hexbridge.sim.run import run_scenario

SCENARIO = {"grid": {"rings": 2}, "traffic": {"batch_sizes": [6, 6], "batch_times_s": [0, 300]},
            "end": {"max_time_s": 4000.0, "gridlock_s": 1200.0}}


@pytest.mark.sumo
def test_traci_path_gives_the_libsumo_tables(tmp_path, monkeypatch, hexbridge_cache):
    sc = scenario_from_dict(SCENARIO)
    lib, lib_dir = run_scenario(sc, tmp_path / "libsumo")
    real = sumo_adapter.sumo_binary
    monkeypatch.setattr(sumo_adapter, "sumo_binary", lambda name: real("sumo"))
    # plain sumo needs no display: the run's check for one is sumo-gui's
    monkeypatch.setattr(hexbridge.sim.run, "no_display", lambda: None)
    tra, tra_dir = run_scenario(sc, tmp_path / "traci", gui=True)
    assert lib.status == tra.status
    assert len(lib.decisions) > 10
    for name in ("aircraft", "traversals", "decisions", "holds"):
        pd.testing.assert_frame_equal(pd.read_parquet(lib_dir / f"{name}.parquet"),
                                      pd.read_parquet(tra_dir / f"{name}.parquet"))
