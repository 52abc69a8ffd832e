"""The macroscopic fundamental diagram on constructed timeseries (no SUMO)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hexbridge.report import mfd


def _ts(t_end: float, in_airspace, arrivals_per_h: float, dt: float = 10.0) -> pd.DataFrame:
    """A timeseries: in_airspace(t) from a function, one arrival every 3600/rate s."""
    t = np.arange(0.0, t_end + dt / 2, dt)
    n = np.array([in_airspace(x) for x in t], float)
    arrived = np.floor(t * arrivals_per_h / 3600.0 + 1e-9)
    return pd.DataFrame({"t_s": t, "in_airspace": n, "waiting": 0, "arrived": arrived})


def test_constant_accumulation_and_rate_give_that_point():
    ts = _ts(3600.0, lambda t: 20, 120.0)  # one arrival every 30 s
    s = mfd.outflow_series(ts, 600.0)
    assert s["t_s"].iloc[0] == 600.0  # the first window has no value
    assert np.allclose(s["accumulation"], 20.0)
    assert np.allclose(s["outflow_per_h"], 120.0)


def test_the_accumulation_is_a_time_average_over_the_window():
    # 10 aircraft for the first 300 s of each 600 s, 30 for the rest: mean 20
    ts = _ts(3600.0, lambda t: 10 if (t % 600.0) < 300.0 else 30, 60.0)
    s = mfd.outflow_series(ts, 600.0)
    assert np.allclose(s["accumulation"], 20.0)
    assert np.allclose(s["outflow_per_h"], 60.0)


def test_binned_curve_critical_accumulation_and_interval_across_seeds():
    # two regimes per run: 1 h at 10 aircraft (rate r1), 1 h at 40 (rate r2); the seeds
    # differ in their rates, so the critical bin is known and its outflow too
    runs = {}
    rates = {1: (60.0, 180.0), 2: (72.0, 144.0), 3: (90.0, 216.0)}
    for seed, (r1, r2) in rates.items():
        part1 = _ts(3590.0, lambda t: 10, r1)
        part2 = _ts(3600.0, lambda t: 40, r2)
        part2["t_s"] += 3600.0
        part2["arrived"] += part1["arrived"].iloc[-1] + r1 * 10.0 / 3600.0 // 1
        runs[("a", seed)] = pd.concat([part1, part2], ignore_index=True)
    per_run = mfd.per_run_table(runs, window_s=600.0, bin_width=5.0)
    steady = per_run[per_run["bin"].isin([10.0, 40.0])]
    for (seed, b), g in steady.groupby(["seed", "bin"]):
        want = rates[seed][0] if b == 10.0 else rates[seed][1]
        assert g["outflow_per_h"].iloc[0] == pytest.approx(want, rel=0.02)
    crit = mfd.critical_table(per_run, min_time_s=600.0)
    assert len(crit) == 1
    r = crit.iloc[0]
    assert r["critical_accumulation"] == pytest.approx(40.0)
    assert r["max_outflow_per_h"] == pytest.approx(np.mean([180, 144, 216]), rel=0.02)
    assert r["max_outflow_ci_lo"] < r["max_outflow_per_h"] < r["max_outflow_ci_hi"]
    curves = mfd.config_curves(per_run)
    b40 = curves[curves["bin"] == 40.0].iloc[0]
    assert b40["runs"] == 3
    assert b40["outflow_min"] == pytest.approx(144.0, rel=0.02)
    assert b40["outflow_max"] == pytest.approx(216.0, rel=0.02)


def test_a_bin_visited_briefly_is_not_a_critical_candidate():
    # a 60 s burst at 60 aircraft with many arrivals must not become the critical bin
    ts = _ts(3600.0, lambda t: 60 if 1800 <= t < 1860 else 20, 120.0)
    per_run = mfd.per_run_table({("x", 1): ts}, window_s=600.0, bin_width=5.0)
    crit = mfd.run_critical(per_run, min_time_s=600.0)
    assert crit["critical_bin"].iloc[0] == 20.0


def test_steady_point_counts_a_gridlocked_tail_as_frozen():
    ts = _ts(1800.0, lambda t: 30, 120.0)  # stops at 1800 s (gridlock), window to 3600 s
    acc, out = mfd.steady_point(ts, 900.0, 3600.0)
    assert acc == pytest.approx(30.0)
    # arrivals 900..1800 s: 30 of them, over 2700 s
    assert out == pytest.approx(30 * 3600.0 / 2700.0)


def test_write_mfd_tables_figure_and_fragment(tmp_path):
    runs = {("a", 1): _ts(3600.0, lambda t: 20, 120.0),
            ("b", 1): _ts(3600.0, lambda t: 30, 60.0)}
    res = mfd.write_mfd(runs, tmp_path, tmp_path, "test", bin_width=5.0)
    assert res.figure.is_file()
    for p in res.files.values():
        assert p.is_file()
    got = pd.read_csv(res.files["mfd_critical"]).set_index("config")
    assert got.loc["a", "critical_accumulation"] == pytest.approx(20.0)
    assert got.loc["b", "max_outflow_per_h"] == pytest.approx(60.0)
    assert "Macroscopic fundamental diagram" in res.html


def test_a_series_without_the_counts_has_no_mfd_points():
    ts = pd.DataFrame({"t_s": [0.0, 600.0, 1200.0], "entropy": [0.0, 1.0, 2.0]})
    out = mfd.outflow_series(ts)
    assert list(out.columns) == ["t_s", "accumulation", "outflow_per_h"] and out.empty
