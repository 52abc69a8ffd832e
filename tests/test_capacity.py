"""Capacity studies: the file (no SUMO) and one small study end to end (real SUMO, Dask)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pandas as pd
import pytest

from hexbridge.model.config import ConfigError
from hexbridge.study import dump_study, load_study, study_from_dict

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "scenarios" / "demo.toml"


def _data(**over):
    data = {
        "name": "cap", "kind": "capacity", "base": str(DEMO), "seeds": 1,
        "configs": {"adaptive": {"kt.mode": "adaptive"},
                    "fixed0": {"kt.mode": "fixed", "kt.value": 0.0}},
        "capacity": {"limit": "max_in_airspace", "values": [4, 12],
                     "demands": {"demo": {}},
                     "mfd": {"volumes": [3, 8], "duration_s": 900.0, "warmup_s": 300.0}},
    }
    for k, v in over.items():
        if k.startswith("capacity."):
            data["capacity"][k.split(".", 1)[1]] = v
        else:
            data[k] = v
    return data


def test_a_capacity_file_compiles_into_run_configurations():
    st = study_from_dict(_data())
    assert st.kind == "capacity"
    assert st.config_names == ["adaptive+mfd+n3", "fixed0+mfd+n3", "adaptive+mfd+n8",
                               "fixed0+mfd+n8", "adaptive+demo+L4", "fixed0+demo+L4",
                               "adaptive+demo+L12", "fixed0+demo+L12"]
    sc = st.scenario("fixed0+demo+L12", 1)
    assert sc.holding.max_in_airspace == 12 and sc.kt.mode == "fixed"
    assert sc.traffic.kind == "batches"
    m = st.scenario("adaptive+mfd+n8", 1)
    assert m.traffic.kind == "constant" and m.traffic.volume == 8
    assert m.end.max_time_s == 900.0 and m.traffic.warmup_s == 300.0
    assert m.holding.max_in_airspace == 0
    plan = {r["run"]: r for r in st.capacity["runs"]}
    assert plan["fixed0+demo+L4"] == {"run": "fixed0+demo+L4", "config": "fixed0",
                                      "demand": "demo", "limit": 4, "volume": None}
    # the resolved form reads back as the same runs
    again = study_from_dict(tomllib.loads(dump_study(st)))
    assert again.kind == "capacity" and again.config_names == st.config_names
    assert again.scenario("fixed0+demo+L12", 1) == sc


def test_the_shipped_capacity_study():
    st = load_study(ROOT / "scenarios" / "studies" / "capacity.toml")
    plan = st.capacity
    assert plan["limit"] == "max_in_airspace"
    assert plan["values"] == list(range(10, 100, 10))
    assert plan["configs"] == ["adaptive", "fixed0", "fixed6"]
    stream = st.scenario("fixed6+stream+L50", 1)
    paper = st.scenario("fixed6+paper+L50", 1)
    assert stream.traffic.kind == "releases"  # one release every 24 s for an hour
    assert stream.traffic.releases_s == tuple(24.0 * k for k in range(150))
    assert sum(paper.traffic.batch_sizes) == 279 and paper.traffic.kind == "batches"
    assert stream.kt.value == 6.0 and stream.routing.window_s == 500.0
    assert stream.holding.max_in_airspace == 50 == paper.holding.max_in_airspace


@pytest.mark.parametrize("over, message", [
    ({"capacity.limit": "max_speed"}, "capacity.limit: must be one of"),
    ({"capacity.values": [4, 4]}, "capacity.values[1]: 4 is listed twice"),
    ({"capacity.values": [4.5]}, "capacity.values[0]: must be an integer >= 0"),
    ({"capacity.demands": {}}, "capacity.demands: must hold at least one"),
    ({"capacity.demands": {"c": {"traffic.kind": "constant"}}},
     "capacity.demands.c: traffic.kind is constant"),
    ({"capacity.demands": {"c": {"holding.max_in_airspace": 3}}},
     "capacity.demands.c.holding.max_in_airspace: set by the sweep"),
    ({"configs": {"a": {"holding.max_in_airspace": 3}}},
     "configs.a.holding.max_in_airspace: set by the capacity sweep"),
    ({"capacity.mfd": {"volumes": [30]}}, "capacity.mfd.volumes[0]: must be an integer in 1..19"),
    ({"capacity.mfd": {"volumes": [3], "warmup_s": 900.0, "duration_s": 600.0}},
     "capacity.mfd.warmup_s: must be below duration_s"),
    ({"capacity.extra": 1}, "capacity.extra: unknown key"),
    ({"reference": "adaptive"}, "reference: unknown key for a capacity study"),
])
def test_capacity_errors_name_the_key(over, message):
    with pytest.raises(ConfigError) as exc:
        study_from_dict(_data(**over))
    assert message in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.sumo
def test_a_small_capacity_study_end_to_end(tmp_path, sumo_home, capsys):
    from hexbridge.cli import main
    from hexbridge.report.capacity.report import write_capacity_report

    p = tmp_path / "cap.toml"
    lines = ['name = "cap"', 'kind = "capacity"', f'base = "{DEMO}"', "seeds = 1",
             "[base_overrides]", '"end.gridlock_s" = 600.0', '"end.stall_s" = 600.0',
             "[configs.adaptive]", '"kt.mode" = "adaptive"',
             "[configs.fixed0]", '"kt.mode" = "fixed"', '"kt.value" = 0.0',
             "[capacity]", 'limit = "max_in_airspace"', "values = [4, 12]",
             "[capacity.demands.demo]",
             "[capacity.mfd]", "volumes = [3, 8]", "duration_s = 600.0", "warmup_s = 200.0"]
    p.write_text("\n".join(lines) + "\n")
    out = tmp_path / "study"
    assert main(["study", str(p), "--workers", "2", "--out", str(out), "--no-progress"]) == 0
    assert (out / "capacity.json").is_file()
    assert main(["report", str(out)]) == 0
    assert "capacity report:" in capsys.readouterr().out
    rep = write_capacity_report(out)
    # the API writes what the CLI wrote (issue 38, item 4): the capacity report
    import hexbridge
    from hexbridge.report.capacity.report import CapacityReport

    api = hexbridge.make_report(out, tmp_path / "api")
    assert isinstance(api, CapacityReport)
    assert sorted(str(p.relative_to(tmp_path / "api")) for p in (tmp_path / "api").rglob("*")) \
        == sorted(str(p.relative_to(out / "report")) for p in (out / "report").rglob("*"))
    runs = rep.tables["capacity-runs"]
    table = pd.read_csv(runs)
    sweep = table[table["volume"].isna()]
    assert len(sweep) == 4 and table["ok"].all()
    for r in sweep.itertuples():
        ts = pd.read_parquet(out / "runs" / f"{r.run}-s1" / "timeseries.parquet")
        assert ts["in_airspace"].max() <= r.limit  # the swept limit is what the run used
        ac = pd.read_parquet(out / "runs" / f"{r.run}-s1" / "aircraft.parquet")
        arrived = ac[ac["status"] == "arrived"]
        assert r.never_arrived == len(ac) - len(arrived)
        assert r.time_in_system_s == pytest.approx(
            (arrived["exit_s"] - arrived["release_s"]).mean())
        assert r.throughput_per_h == pytest.approx(len(arrived) / r.busy_h)
        assert 0 < r.busy_h <= ts["t_s"].max() / 3600.0
    cells = rep.cells
    assert len(cells) == 4
    shares = cells[["share_complete", "share_gridlock", "share_stalled", "share_max_time"]]
    assert shares.sum(axis=1).tolist() == pytest.approx([1.0] * 4)
    assert set(rep.best["config"]) == {"adaptive", "fixed0"}
    for b in rep.best.itertuples():
        assert b.best_limit in (4.0, 12.0) or b.admissible == 0
    assert set(rep.critical["config"]) == {"adaptive", "fixed0"}
    mfd_runs = table[table["volume"].notna()]
    assert len(mfd_runs) == 4
    assert (mfd_runs["accumulation"] <= mfd_runs["volume"] + 1e-9).all()
    assert set(rep.agreement["agrees"]) <= {"yes", "no"}
    paired = pd.read_csv(rep.tables["capacity-paired"])
    assert len(paired) == 2  # 2 limit values x 1 pair of configurations, 1 demand
    assert set(paired["b"]) == {"fixed0"} and set(paired["a"]) == {"adaptive"}
    assert "configuration against configuration" in rep.html.read_text()
    for key in ("throughput", "time", "mfd"):
        assert rep.figures[key].is_file()
    assert rep.html.is_file()


def _cell_runs(rows):
    """Sweep runs of one configuration and demand: (limit, seed, status, never arrived,
    throughput per hour)."""
    return pd.DataFrame([{"run": f"a+d+L{lim}", "config": "a", "demand": "d", "limit": lim,
                          "volume": None, "seed": s, "status": st, "ok": True,
                          "never_arrived": na, "throughput_per_h": tp,
                          "time_in_system_s": 100.0, "time_in_system_all_s": 100.0}
                         for lim, s, st, na, tp in rows])


def test_a_limit_where_aircraft_never_arrived_is_not_admissible():
    """A run that ends at the time limit with aircraft still out (max_time) makes its
    limit inadmissible, as a gridlocked or stalled one does: admissible means every
    aircraft of every run got through."""
    from hexbridge.report.capacity.report import admissible, best_limits, cell_table

    runs = _cell_runs([(4, 1, "complete", 0, 10.0), (4, 2, "complete", 0, 11.0),
                       (12, 1, "max_time", 114, 20.0), (12, 2, "complete", 0, 21.0),
                       (20, 1, "complete", 0, 15.0), (20, 2, "complete", 0, 15.5)])
    cells = cell_table(runs)
    assert admissible(cells).tolist() == [True, False, True]
    best = best_limits(runs, cells).iloc[0]
    assert best["best_limit"] == 20.0 and best["admissible"] == 2


def test_the_capacity_page_spells_out_the_mfd_and_summarises_long_lists():
    from hexbridge.report.capacity.report import CapacityData, _page, setting_text

    releases = [24.0 * k for k in range(150)]
    assert setting_text("traffic.releases_s", releases) == \
        "traffic.releases_s: 150 releases, one every 24 s from 0 to 3,576 s"
    assert setting_text("traffic.batch_sizes", [4, 5, 4, 5, 40, 20, 10]) == \
        "traffic.batch_sizes: 7 batches, from 4 to 40 (total 88)"
    assert setting_text("traffic.batch_times_s", [0, 10, 30]) == \
        "traffic.batch_times_s = [0, 10, 30]"
    plan = {"limit": "max_in_airspace", "values": [4], "configs": ["a"],
            "demands": [{"name": "stream", "overrides": {"traffic.kind": "releases",
                                                         "traffic.releases_s": releases}}]}
    runs = pd.DataFrame({"seed": [1], "ok": [True]})
    empty = pd.DataFrame()
    page = _page(CapacityData(Path("cap"), plan, runs, {}), empty, empty, empty, empty, {}, {})
    assert page.count("macroscopic fundamental diagram (MFD)") == 1
    assert page.index("macroscopic fundamental diagram (MFD)") < page.index("MFD:")
    assert "150 releases, one every 24 s from 0 to 3,576 s" in page
    assert "3576.0" not in page and "24.0, 48.0" not in page
def test_paired_comparisons_of_the_throughput_use_the_shared_seeds():
    import math

    import numpy as np
    from scipy import stats

    from hexbridge.report.capacity.paired import paired_table

    rows = []
    thr = {"adaptive": [60.0, 66.0, 63.0], "fixed0": [50.0, 52.0, 51.0],
           "fixed6": [61.0, 65.0, 62.0]}
    for lim in (10.0, 20.0):
        for cfg, xs in thr.items():
            for s, x in enumerate(xs, start=1):
                ok = not (cfg == "fixed6" and s == 3 and lim == 20.0)  # one failed run
                rows.append({"config": cfg, "demand": "paper", "limit": lim, "volume": None,
                             "seed": s, "ok": ok, "throughput_per_h": x if ok else math.nan})
    runs = pd.DataFrame(rows)
    paired = paired_table(runs, ["adaptive", "fixed0", "fixed6"], [10.0, 20.0])
    assert len(paired) == 2 * 3  # limits x pairs
    assert set(zip(paired["b"], paired["a"], strict=True)) == {("fixed0", "adaptive"),
                                                  ("fixed6", "adaptive"),
                                                  ("fixed6", "fixed0")}
    r = paired[(paired["limit"] == 10.0) & (paired["b"] == "fixed0")].iloc[0]
    logs = np.log(np.array(thr["fixed0"]) / np.array(thr["adaptive"]))
    lo, hi = stats.t.interval(1 - 0.025, 2, loc=logs.mean(), scale=stats.sem(logs))
    assert r["alpha"] == 0.025 and r["seeds"] == 3
    assert r["effect"] == pytest.approx(math.expm1(logs.mean()))
    assert (r["lo"], r["hi"]) == (pytest.approx(math.expm1(lo)), pytest.approx(math.expm1(hi)))
    assert r["verdict"] == "lower"  # fixed0 keeps less throughput than adaptive, every seed
    dropped = paired[(paired["limit"] == 20.0) & (paired["b"] == "fixed6")]
    assert (dropped["seeds"] == 2).all() and (dropped["seeds_dropped"] == 1).all()
    assert set(paired["verdict"]) <= {"higher", "lower", "no difference", "undecided"}
