"""Studies: study files, the Dask runner (real SUMO, real LocalCluster with 2 workers),
resume, recorded failures, the CLI and a tiny calibration sweep."""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from hexbridge.model.config import ConfigError, scenario_from_dict
from hexbridge.outputs import read_marker, write_marker
from hexbridge.study import (
    ConfigSpec,
    Study,
    check_scheduler_address,
    dump_study,
    load_study,
    reusable_row,
    run_study,
    study_from_dict,
)

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "scenarios" / "studies"

# a rings=1 (7-cell) airspace, 6 aircraft, short runs
TINY_BASE = {
    "grid": {"rings": 1},
    "traffic": {"kind": "batches", "batch_sizes": [3, 3], "batch_times_s": [0.0, 150.0]},
    "end": {"max_time_s": 2500.0, "gridlock_s": 1200.0},
}
TINY_TOML = """
name = "tiny"
seeds = 2
reference = "windowed"

[base]
grid = { rings = 1 }
traffic = { kind = "batches", batch_sizes = [3, 3], batch_times_s = [0.0, 150.0] }
end = { max_time_s = 2500.0, gridlock_s = 1200.0 }

[configs.windowed]
"routing.view" = "windowed"
"routing.window_s" = 500.0

[configs.fixed3.kt]
mode = "fixed"
value = 3.0
"""


def _mtimes(run_dir: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in run_dir.iterdir() if p.is_file()}


# -- study files (no SUMO) ---------------------------------------------------------

@pytest.mark.parametrize("path", sorted(STUDIES.rglob("*.toml")), ids=lambda p: p.stem)
def test_shipped_study_files_validate(path):
    st = load_study(path)
    assert st.name == path.stem
    assert len(st.seeds) >= 1
    for c in st.configs:
        sc = st.scenario(c.name, st.seeds[0])
        assert sc.name == f"{st.name}-{c.name}"
    again = study_from_dict(tomllib.loads(dump_study(st)))
    assert again.configs == st.configs and again.base == st.base and again.seeds == st.seeds


def test_publication_studies_are_as_specified():
    disc = load_study(STUDIES / "discounting.toml")
    assert disc.seeds == tuple(range(1, 16))
    w, none = disc.scenario("w500", 1), disc.scenario("no-discount", 1)
    assert (w.routing.view, w.routing.window_s, w.kt.mode, w.kt.range_miles) == \
        ("windowed", 500.0, "adaptive", 50.0)
    assert none.routing.view == "none" and none.kt.mode == "adaptive"
    assert w.traffic.batch_sizes == none.traffic.batch_sizes and sum(w.traffic.batch_sizes) == 279
    fva = load_study(STUDIES / "fixed-vs-adaptive.toml")
    assert [fva.scenario(f"fixed{k}", 1).kt.value for k in (0, 3, 5, 6)] == [0, 3, 5, 6]
    assert fva.scenario("adaptive", 1).kt.mode == "adaptive"
    rng = load_study(STUDIES / "range.toml")
    assert [rng.scenario(c, 1).kt.range_miles for c in rng.config_names] == [15, 25, 35, 50]
    for name in ("discounting", "fixed-vs-adaptive", "range"):
        plain, lim = load_study(STUDIES / f"{name}.toml"), load_study(
            STUDIES / f"{name}-limited.toml")
        assert plain.config_names == lim.config_names
        for c in plain.config_names:
            a, b = plain.scenario(c, 3), lim.scenario(c, 3)
            assert a.holding.max_in_airspace == 0 and b.holding.max_in_airspace == 40
            assert a.kt == b.kt and a.routing == b.routing and a.traffic == b.traffic
    cal = load_study(STUDIES / "calibration.toml")
    assert cal.kind == "calibration"
    assert cal.calibration.volumes == (1, 5, 10, 15, 20, 25, 35, 45, 55)
    assert cal.calibration.kt_values == tuple(float(k) for k in range(7))
    sc = cal.scenario("n35-kt4", 1)
    assert (sc.traffic.kind, sc.traffic.volume, sc.kt.mode, sc.kt.value) == \
        ("constant", 35, "fixed", 4.0)


def test_dotted_and_nested_overrides_are_the_same(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(TINY_TOML)
    st = load_study(p)
    assert st.config("fixed3").override_dict == {"kt.mode": "fixed", "kt.value": 3.0}
    assert st.seeds == (1, 2) and st.reference == "windowed"
    assert st.with_seeds(1).seeds == (1,) and st.with_seeds(4).seeds == (1, 2, 3, 4)


def test_base_path_is_relative_to_the_study_file(tmp_path):
    (tmp_path / "scen").mkdir()
    (tmp_path / "scen" / "b.toml").write_text('name = "b"\n[grid]\nrings = 2\n')
    (tmp_path / "scen" / "studies").mkdir()
    p = tmp_path / "scen" / "studies" / "s.toml"
    p.write_text('base = "../b.toml"\nseeds = [4, 9]\n[base_overrides]\n'
                 '"holding.max_in_airspace" = 5\n[configs.a]\n')
    st = load_study(p)
    assert st.base["grid"]["rings"] == 2 and st.seeds == (4, 9)
    assert st.scenario("a", 9).holding.max_in_airspace == 5 and st.scenario("a", 9).seed == 9


@pytest.mark.parametrize("data, message", [
    ({"configs": {"fixed3": {"kt.value": -3.0}}}, "configs.fixed3.kt.value: must be"),
    ({"configs": {"fixed3": {"kt": {"valu": 3.0}}}}, "configs.fixed3.kt.valu: unknown key"),
    ({"configs": {"x": {"ktx.mode": "fixed"}}}, "configs.x.ktx.mode: unknown section"),
    ({"configs": {"x": {"seed": 3}}}, "configs.x.seed: set by the study"),
    ({"configs": {"a": {}}, "seeds": 0}, "seeds: must be a count"),
    ({"configs": {"a": {}}, "seeds": [1, 1]}, "seeds: seed 1 is listed twice"),
    ({"configs": {"a": {}}, "seeds": [1, -2]}, "seeds[1]: must be an integer >= 0"),
    ({"configs": {}}, "configs: must hold at least one"),
    ({"configs": {"a/b": {}}}, "configs.a/b: must be"),
    ({"configs": {"a": {}}, "reference": "b"}, "reference: must name one of"),
    ({"configs": {"a": {}}, "colour": "red"}, "colour: unknown key"),
    ({"configs": {"a": {}}, "base_overrides": {"holding.max_in_airspace": -1}},
     "base_overrides.holding.max_in_airspace"),
    ({"kind": "calibration", "calibration": {"volumes": [1, 0], "kt_values": [0]}},
     "calibration.volumes[1]: must be an integer >= 1"),
    ({"kind": "calibration", "calibration": {"volumes": [8], "kt_values": [0]}},
     "calibration.volumes[0]: 8 exceeds the grid's 7 cells"),
    ({"kind": "calibration", "calibration": {"volumes": [1], "kt_values": [-1]}},
     "calibration.kt_values[0]"),
    ({"kind": "calibration", "configs": {"a": {}}}, "configs: unknown key for a calibration"),
    ({"kind": "sweep", "configs": {"a": {}}}, "kind: must be one of"),
])
def test_study_errors_name_the_key(data, message):
    data = {"base": {"grid": {"rings": 1}}, **data}
    with pytest.raises(ConfigError) as err:
        study_from_dict(data)
    assert message in str(err.value)


def test_missing_base_file_is_named(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('base = "nope.toml"\n[configs.a]\n')
    with pytest.raises(ConfigError, match=r"base: .*nope.toml: no such file"):
        load_study(p)


@pytest.mark.parametrize("addr", ["tcp://127.0.0.1:8786", "tls://scheduler.example:443",
                                  "ws://h:1", "tcp://[::1]:8786", "inproc://host:65535"])
def test_scheduler_address_ok(addr):
    assert check_scheduler_address(addr) == addr


@pytest.mark.parametrize("addr, message", [
    ("localhost:8786", "must look like tcp://host:port"),
    ("udp://h:8786", "scheme must be one of"),
    ("tcp://:8786", "host is missing"),
    ("tcp://h", "port must be"),
    ("tcp://h:0", "port must be"),
    ("tcp://h:65536", "port must be"),
    ("tcp://h:port", "port must be"),
    ("tcp://h:8786/path", "nothing else"),
])
def test_scheduler_address_bad(addr, message):
    with pytest.raises(ValueError, match=message):
        check_scheduler_address(addr)


def test_cli_bad_scheduler_is_one_line(tmp_path, capsys):
    from hexbridge.cli import main

    p = tmp_path / "s.toml"
    p.write_text(TINY_TOML)
    assert main(["study", str(p), "--scheduler", "tcp://host:99999", "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["hexbridge study: error: --scheduler 'tcp://host:99999': port must be an "
                   "integer in 1..65535"]
    assert not (tmp_path / "o").exists()


def test_cli_bad_outputs_is_an_error(tmp_path, capsys):
    from hexbridge.cli import main

    p = tmp_path / "s.toml"
    p.write_text(TINY_TOML)
    with pytest.raises(SystemExit) as exc:
        main(["study", str(p), "--outputs", "some", "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--outputs" in err[-1] and "'full', 'lean'" in err[-1]
    assert not (tmp_path / "o").exists()
    with pytest.raises(ValueError, match="outputs must be one of full, lean, got 'some'"):
        run_study(load_study(p), tmp_path / "o", outputs="some")
    assert not (tmp_path / "o").exists()


def test_cli_bad_study_is_one_line(tmp_path, capsys):
    from hexbridge.cli import main

    p = tmp_path / "s.toml"
    p.write_text(TINY_TOML.replace("value = 3.0", "value = -3.0"))
    assert main(["study", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "configs.fixed3.kt.value: must be" in err[0]


# -- running studies (real SUMO, real Dask) ---------------------------------------

@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory, sumo_home):
    """The tiny study run once through the CLI (its own LocalCluster of 2 workers)."""
    from hexbridge.cli import main

    d = tmp_path_factory.mktemp("tiny")
    p = d / "tiny.toml"
    p.write_text(TINY_TOML)
    out = d / "study"
    rc = main(["study", str(p), "--workers", "2", "--out", str(out), "--no-progress"])
    return p, out, rc


@pytest.mark.sumo
def test_tiny_study_runs(tiny_study):
    path, out, rc = tiny_study
    assert rc == 0
    table = pd.read_parquet(out / "study.parquet")
    assert list(table.columns[:7]) == ["config", "seed", "status", "error", "wall_s",
                                       "aircraft", "arrived"]
    assert sorted(zip(table["config"], table["seed"], strict=True)) == [
        ("fixed3", 1), ("fixed3", 2), ("windowed", 1), ("windowed", 2)]
    assert set(table["status"]) <= {"complete", "gridlock", "max_time"}
    assert (table["aircraft"] == 6).all() and (table["error"] == "").all()
    for row in table.itertuples():
        rd = out / "runs" / f"{row.config}-s{row.seed}"
        m = read_marker(rd)
        assert m["complete"] and m["status"] == row.status and m["seed"] == row.seed
        for t in ("aircraft", "traversals", "decisions", "timeseries", "kt", "holds"):
            assert (rd / f"{t}.parquet").is_file()
        assert not (rd / "hex.net.xml").exists()  # the study's one network is shared
        # lean by default: no SUMO XML outputs, no replay files (hexbridge replay)
        assert m["outputs"] == "lean" and "replay" in m
        for f in ("tripinfo.xml", "vehroutes.xml", "routes.rou.xml", "run.sumocfg"):
            assert not (rd / f).exists(), f
        resolved = tomllib.loads((rd / "config.resolved.toml").read_text())
        assert Path(resolved["network"]["path"]) == (out / "net" / "hex.net.xml").resolve()
        assert resolved["kt"]["mode"] == ("fixed" if row.config == "fixed3" else "adaptive")
    st = load_study(out / "study.resolved.toml")
    assert st.name == "tiny" and st.config_names == ["windowed", "fixed3"]
    assert st.seeds == (1, 2)
    info = json.loads((out / "study.json").read_text())
    assert info["complete"] and info["runs"] == 4 and info["workers"] == 2
    assert info["outputs"] == "lean"
    # the replay files of a lean run, afterwards: the study's network, replayed by SUMO
    from hexbridge.cli import main

    rd = out / "runs" / "windowed-s1"
    assert main(["replay", str(rd), "--sumo"]) == 0
    cfg = (rd / "run.sumocfg").read_text()
    assert '<net-file value="../../net/hex.net.xml"/>' in cfg
    assert (rd / "replay-tripinfo.xml").is_file()
    # same seed, same origin/destination draws in both configurations
    a = pd.read_parquet(out / "runs" / "windowed-s1" / "aircraft.parquet")
    b = pd.read_parquet(out / "runs" / "fixed3-s1" / "aircraft.parquet")
    cols = ["origin_q", "origin_r", "origin_edge", "dest_q", "dest_r", "dest_edge", "release_s"]
    pd.testing.assert_frame_equal(a[cols], b[cols])


@pytest.mark.sumo
def test_resume_reruns_only_the_missing_run(tiny_study):
    path, out, _ = tiny_study
    runs = out / "runs"
    before = {d.name: _mtimes(d) for d in runs.iterdir()}
    shutil.rmtree(runs / "fixed3-s2")
    done = []
    res = run_study(load_study(path), out, workers=2,
                    progress=lambda k, n, row: done.append((k, n, row["config"], row["seed"])))
    assert (res.ran, res.reused) == (1, 3)
    assert done == [(4, 4, "fixed3", 2)]
    assert read_marker(runs / "fixed3-s2")["complete"]
    for name, mt in before.items():
        if name != "fixed3-s2":
            assert _mtimes(runs / name) == mt, name
    table = pd.read_parquet(out / "study.parquet")
    assert len(table) == 4
    assert not table.set_index(["config", "seed"]).loc[("fixed3", 2), "reused"]
    assert table["reused"].sum() == 3


@pytest.mark.sumo
def test_reuse_needs_a_final_status_and_the_same_config(tiny_study):
    path, out, _ = tiny_study
    st = load_study(path)
    assert reusable_row(st, out, "windowed", 1) is not None
    rd = out / "runs" / "windowed-s1"
    m = read_marker(rd)
    try:
        write_marker(rd, {**m, "status": "interrupted"})
        assert reusable_row(st, out, "windowed", 1) is None
    finally:
        write_marker(rd, m)
    changed = study_from_dict({**tomllib.loads(TINY_TOML),
                               "configs": {"windowed": {"routing.window_s": 400.0}}})
    assert reusable_row(changed, out, "windowed", 1) is None
    assert reusable_row(st, out, "windowed", 1) is not None


@pytest.mark.sumo
def test_failing_configurations_are_recorded(tmp_path, sumo_home):
    from hexbridge.sumo.netgen import generate_network

    base = study_from_dict({"base": TINY_BASE, "configs": {"ok": {}}}).base
    st = Study(name="fails", base=base, seeds=(1, 2), configs=(
        ConfigSpec("ok"),
        # invalid at task time: a value the scenario validation refuses
        ConfigSpec("badvalue", (("kt.value", -1.0),)),
        # valid, fails inside the run: its grid's network (below) is garbage, and libsumo
        # dies of it (a segmentation fault takes the worker process down)
        ConfigSpec("badnet", (("grid.rings", 2),)),
    ))
    sdir = tmp_path / "fails"
    generate_network(2, 2.5, sdir / "net-r2_s2.5")
    (sdir / "net-r2_s2.5" / "hex.net.xml").write_text("<net>not a network")
    res = run_study(st, sdir, workers=2)
    t = res.table.set_index(["config", "seed"])
    assert set(t.loc["ok", "status"]) <= {"complete", "gridlock", "max_time"}
    assert (t.loc["ok", "error"] == "").all() and (t.loc["ok", "aircraft"] == 6).all()
    assert (t.loc["badvalue", "status"] == "error").all()
    assert t.loc["badvalue", "error"].str.contains(
        "invalid configuration: kt.value: must be a finite number >= 0").all()
    assert (t.loc["badnet", "status"] == "error").all()
    assert t.loc["badnet", "error"].str.contains("worker process died").all()
    for cfg in ("badvalue", "badnet"):
        for seed in (1, 2):
            m = read_marker(sdir / "runs" / f"{cfg}-s{seed}")
            assert m["complete"] is False and m["status"] == "error" and m["error"]
    assert (sdir / "runs" / "badnet-s1" / "config.resolved.toml").is_file()  # it did start
    # failed runs are run again on resume, finished ones are kept
    again = run_study(Study(name="fails", base=base, seeds=(1, 2), configs=st.configs[:2]),
                      sdir, workers=2)
    assert (again.ran, again.reused) == (2, 2)
    with pytest.raises(ConfigError, match="configs.badvalue.kt.value"):
        study_from_dict({"base": TINY_BASE, "configs": {"badvalue": {"kt.value": -1.0}}})


@pytest.mark.sumo
def test_tiny_calibration(tmp_path, sumo_home):
    from hexbridge.report.calibration.report import write_calibration

    st = study_from_dict({
        "kind": "calibration", "name": "cal", "seeds": 1, "base": {"grid": {"rings": 1}},
        "base_overrides": {"traffic.duration_s": 400.0, "traffic.warmup_s": 100.0,
                           "end.max_time_s": 1500.0, "end.gridlock_s": 600.0},
        "calibration": {"volumes": [1, 2, 3], "kt_values": [0, 3]},
    })
    assert st.config_names == ["n01-kt0", "n01-kt3", "n02-kt0", "n02-kt3", "n03-kt0",
                               "n03-kt3"]
    res = run_study(st, tmp_path / "cal", workers=2)
    assert res.ran == 6
    cal = write_calibration(tmp_path / "cal")
    assert len(cal.sweep) == 6 and set(cal.best["volume"]) == {1, 2, 3}
    sw = cal.sweep
    assert (sw["complete"] + sw["gridlock"] + sw["stalled"] + sw["max_time"]
            == sw["runs_ok"]).all()
    runs = pd.read_csv(cal.files["runs"])
    done = runs[runs["ok"] & (runs["status"] == "complete")]
    assert sw["complete"].sum() == len(done)
    area = scenario_from_dict({"grid": {"rings": 1}}).make_grid().reference_area
    assert cal.best["rho"].tolist() == pytest.approx([1 / area, 2 / area, 3 / area])
    assert set(cal.best["best_kt"]) <= {0.0, 3.0}
    for k in ("runs", "sweep", "best", "figure", "html"):
        assert cal.files[k].is_file()
    page = cal.files["html"].read_text()
    assert "x 1 seed;" in page and "1 seeds" not in page  # one seed, said as one
    # hexbridge report and hexbridge.make_report of the folder: the same fit, where
    # hexbridge calibrate --fit-only writes it (issue 38, item 4)
    import hexbridge
    from hexbridge.api import report_kind
    from hexbridge.cli import main
    from hexbridge.report import CalibrationResult

    assert report_kind(tmp_path / "cal") == "calibration"
    api = hexbridge.make_report(tmp_path / "cal")
    assert isinstance(api, CalibrationResult) and api.files["html"] == cal.files["html"]
    assert api.best.equals(cal.best)
    assert main(["report", str(tmp_path / "cal")]) == 0
    if cal.fit is not None:  # three points: the fit is defined; its snippet is a [kt] table
        kt = tomllib.loads(cal.files["toml"].read_text())["kt"]
        assert set(kt) == {"k_max", "slope", "intercept"}
        assert scenario_from_dict({"kt": kt}).kt.k_max == pytest.approx(cal.fit.k_max)


@pytest.mark.sumo
def test_study_on_a_scheduler_address(tmp_path, sumo_home):
    """--scheduler: the runs go to an existing scheduler (here a LocalCluster's)."""
    import logging

    from distributed import LocalCluster

    st = study_from_dict({**tomllib.loads(TINY_TOML), "seeds": 1})
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster:
        res = run_study(st, tmp_path / "remote", scheduler=cluster.scheduler_address)
        assert cluster.scheduler_address.startswith("tcp://")
    assert res.ran == 2 and set(res.table["status"]) <= {"complete", "gridlock", "max_time"}
    info = json.loads((tmp_path / "remote" / "study.json").read_text())
    assert info["scheduler"] == cluster.scheduler_address


def test_the_code_fingerprint_covers_the_c_kernels(tmp_path, monkeypatch):
    import hexbridge.study.execute as study_mod

    def fingerprint() -> str:
        study_mod.code_fingerprint.cache_clear()  # it is cached per process
        return study_mod.code_fingerprint()

    (tmp_path / "model").mkdir()
    (tmp_path / "model" / "router.py").write_text("x = 1\n")
    (tmp_path / "model" / "_speedups.c").write_text("int x;\n")
    (tmp_path / "report").mkdir()
    monkeypatch.setattr(study_mod, "SOURCE_ROOT", tmp_path)
    try:
        before = fingerprint()
        (tmp_path / "model" / "_speedups.c").write_text("int y;\n")
        after_c = fingerprint()
        (tmp_path / "model" / "notes.txt").write_text("not a source\n")
        (tmp_path / "report" / "report.py").write_text("not the simulation\n")
        assert after_c != before
        assert fingerprint() == after_c
    finally:
        study_mod.code_fingerprint.cache_clear()  # the real sources for later tests


# -- the runs' measures in study.parquet -------------------------------------------

MEASURES_IN_TABLE = ["travel", "congestion", "entropy", "entropy_final", "entropy_drops",
                     "entropy_max_drop", "period_end_s", "travel_seed_mean_s", "entered",
                     "entropy_weighted_final", "entropy_windowed_final",
                     "entropy_weighted_drops"]


def _measures_from_tables(rd: Path, period_end_s: float = 12_000.0) -> dict:
    from hexbridge.results.measures import entropy_decreases, run_measures

    ac = pd.read_parquet(rd / "aircraft.parquet")
    ts = pd.read_parquet(rd / "timeseries.parquet")
    out = run_measures(ac, ts, period_end_s)
    out["entropy_drops"], out["entropy_max_drop"] = entropy_decreases(ts)
    out["entropy_weighted_drops"] = entropy_decreases(ts, column="entropy_weighted")[0]
    return out


@pytest.mark.sumo
def test_study_table_has_each_runs_measures(tiny_study):
    """The measures of every run in its row, equal to the ones computed from its own
    tables, and the report's per-run values (per-seed mean travel, final entropies)."""
    from hexbridge.report.study.report import load_study_data, per_seed_means

    _path, out, _rc = tiny_study
    table = pd.read_parquet(out / "study.parquet")
    assert list(table.columns[-len(MEASURES_IN_TABLE):]) == MEASURES_IN_TABLE
    data = load_study_data(out)
    for row in table.to_dict("records"):
        rd = out / "runs" / f"{row['config']}-s{row['seed']}"
        want = _measures_from_tables(rd)
        for k, v in want.items():
            assert row[k] == v or (v != v and row[k] != row[k]), (k, row[k], v)
        assert row["period_end_s"] == 12_000.0
        assert row["travel_seed_mean_s"] == per_seed_means(data, row["config"])[row["seed"]]
        ts = data.timeseries[(row["config"], row["seed"])]
        for col in ("entropy", "entropy_weighted", "entropy_windowed"):
            assert row[f"{col}_final"] == float(ts[col].iloc[-1])
        ac = pd.read_parquet(rd / "aircraft.parquet")
        assert row["entered"] == int(ac["entry_s"].notna().sum())
    assert table["travel"].notna().all() and (table["entered"] > 0).all()


@pytest.mark.sumo
def test_kept_runs_get_their_measures(tiny_study, tmp_path):
    """A study resumed from a table without measures (an older one) computes them for
    the runs it keeps; a changed release period computes them again."""
    import dataclasses

    path, out, _ = tiny_study
    copy = tmp_path / "study"
    shutil.copytree(out, copy)
    full = pd.read_parquet(copy / "study.parquet")
    full.drop(columns=MEASURES_IN_TABLE).to_parquet(copy / "study.parquet")
    st = load_study(path)
    res = run_study(st, copy, workers=1)
    assert (res.ran, res.reused) == (0, 4)
    again = pd.read_parquet(copy / "study.parquet")
    pd.testing.assert_frame_equal(again[MEASURES_IN_TABLE], full[MEASURES_IN_TABLE])
    # a claims study's own release period
    claims = dataclasses.replace(st, kind="claims", audit={"period_end_s": 600.0})
    res = run_study(claims, copy, workers=1)
    assert res.reused == 4
    t = pd.read_parquet(copy / "study.parquet")
    assert (t["period_end_s"] == 600.0).all()
    for row in t.to_dict("records"):
        want = _measures_from_tables(copy / "runs" / f"{row['config']}-s{row['seed']}", 600.0)
        assert row["congestion"] == want["congestion"] and row["entropy"] == want["entropy"]
    assert (t["travel"] == full["travel"]).all()


def test_measure_columns_of_a_failed_run_are_missing():
    from hexbridge.study import study_table

    t = study_table([{"config": "a", "seed": 1, "status": "error", "error": "x",
                      "wall_s": 1.0, "aircraft": 0, "arrived": 0, "end_s": float("nan"),
                      "message": "", "reused": False, "code": "", "run_dir": "/r"}])
    assert t["travel"].isna().all() and t["entropy_drops"].isna().all()
    assert str(t["entropy_drops"].dtype) == "Int64" and t["travel"].dtype == "float64"
