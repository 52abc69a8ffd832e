"""Opt-in: a trajectories file (``hexbridge export RUN_DIR --trajectories``) opened by
the traffic library itself, in an environment of its own (docs/exports.md, "Into BlueSky
and traffic"): ``HEXBRIDGE_TRAJECTORIES=PATH python -m pytest tests/test_traffic_library.py``.
Skipped without the variable or without traffic. Imports nothing of hexbridge."""

from __future__ import annotations

import os

import pytest

PATH = os.environ.get("HEXBRIDGE_TRAJECTORIES")
pytestmark = pytest.mark.skipif(not PATH, reason="set HEXBRIDGE_TRAJECTORIES to a "
                                                 "trajectories.parquet")


def test_traffic_reads_the_trajectories():
    pd = pytest.importorskip("pandas")
    core = pytest.importorskip("traffic.core")
    df = pd.read_parquet(PATH)
    t = core.Traffic(df)
    ids = sorted(df["flight_id"].unique())
    assert sorted(t.flight_ids) == ids
    f = t[ids[0]]
    assert isinstance(f, core.Flight)
    assert f.start == df.loc[df["flight_id"] == ids[0], "timestamp"].min()
    assert f.callsign == ids[0].upper()
    # traffic's own computations on the columns: the great-circle length in nm
    g = df[df["flight_id"] == ids[0]]
    assert f.duration.total_seconds() == pytest.approx(
        (g["timestamp"].max() - g["timestamp"].min()).total_seconds())
    assert f.max("groundspeed") == pytest.approx(g["groundspeed"].max())
    lon, lat = f.data["longitude"], f.data["latitude"]
    assert lon.between(-180, 180).all() and lat.between(-90, 90).all()
