"""Sensitivity audits: audit files, variants, the shared configurations, a small audit on
real SUMO (7-cell airspace, 2 Dask workers) end to end, resume, and the report's numbers
against a direct scipy computation on the run tables."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hexbridge.model.config import ConfigError
from hexbridge.study import load_study, run_study, study_from_dict

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "scenarios" / "studies"

TINY_AUDIT = """
name = "tiny-audit"
kind = "audit"
seeds = 3
comparisons = ["disc.toml", "fixed.toml"]

[variants.baseline]

[variants.limit6]
"holding.max_in_airspace" = 6

[variants.decayed]
"routing.view" = "decayed"
"routing.tau_s" = 300.0
"""

TINY_BASE = """
[base]
grid = { rings = 2 }
traffic = { kind = "batches", batch_sizes = [8, 8], batch_times_s = [0.0, 300.0] }
end = { max_time_s = 3000.0, gridlock_s = 1200.0 }
"""

DISC = """
name = "disc"
reference = "w500"
""" + TINY_BASE + """
[configs.w500]
"kt.mode" = "adaptive"
"kt.range_miles" = 50.0
"routing.view" = "windowed"
"routing.window_s" = 500.0

[configs.none]
"kt.mode" = "adaptive"
"kt.range_miles" = 50.0
"routing.view" = "none"
"""

FIXED = """
name = "fixed"
reference = "adaptive"
""" + TINY_BASE + """
[base_overrides]
"routing.view" = "windowed"
"routing.window_s" = 500.0

[configs.fixed3]
"kt.mode" = "fixed"
"kt.value" = 3.0

[configs.adaptive]
"kt.mode" = "adaptive"
"kt.range_miles" = 50.0
"""


def write_audit(d: Path, audit: str = TINY_AUDIT) -> Path:
    (d / "disc.toml").write_text(DISC)
    (d / "fixed.toml").write_text(FIXED)
    p = d / "audit.toml"
    p.write_text(audit)
    return p


# -- audit files (no SUMO) ---------------------------------------------------------

def test_shipped_audit_is_as_specified():
    st = load_study(STUDIES / "audit.toml")
    plan = st.audit
    assert st.kind == "audit" and st.seeds == tuple(range(1, 16))
    variants = {v["name"]: v["overrides"] for v in plan["variants"]}
    assert variants["baseline"] == {}
    expected = {("holding.exclude_scope", "whole-plan"), ("holding.policy", "exclude-waited"),
                ("holding.t_hold_s", 60.0), ("holding.t_hold_s", 300.0),
                ("holding.max_in_airspace", 40), ("holding.max_in_airspace", 60),
                ("routing.min_arc_cost", 0.1), ("kt.update_s", 10.0),
                ("routing.view", "decayed"), ("routing.window_s", 250.0),
                ("routing.window_s", 1000.0), ("routing.tie_break", "lowest-edge")}
    have = {kv for o in variants.values() for kv in o.items()}
    assert expected <= have
    assert [c["label"] for c in plan["comparisons"]] == [
        "no-discount vs w500", "fixed0 vs adaptive", "fixed3 vs adaptive",
        "fixed5 vs adaptive", "fixed6 vs adaptive", "rs15 vs rs50", "rs25 vs rs50",
        "rs35 vs rs50"]
    # 11 configurations in three studies, 9 distinct: w500 = adaptive = rs50
    for v, runs in plan["runs"].items():
        assert len(plan["unique"][v]) == 9
        assert runs["discounting:w500"] == runs["fixed-vs-adaptive:adaptive"] \
            == runs["range:rs50"] == f"{v}+w500"
    assert len(st.configs) == 9 * len(variants)
    assert len({c.name for c in st.configs}) == len(st.configs)
    # the combination rule: the decayed variant replaces the window, no-discount keeps
    # its cumulative map (its contrast with w500)
    by = {(n["variant"], n["study"], n["config"], n["key"]): n for n in plan["notes"]}
    assert by[("decayed500", "discounting", "no-discount", "routing.view")]["rule"] == "kept"
    assert by[("decayed500", "discounting", "w500", "routing.view")]["rule"] == "replaced"
    assert by[("window250", "range", "rs15", "routing.window_s")]["rule"] == "replaced"
    cfg = {c.name: c.override_dict for c in st.configs}
    assert cfg["decayed500+no-discount"]["routing.view"] == "none"
    assert cfg["decayed500+w500"]["routing.view"] == "decayed"
    assert cfg["window250+fixed3"]["routing.window_s"] == 250.0
    assert cfg["limit40+rs15"]["holding.max_in_airspace"] == 40
    assert cfg["limit40+rs15"]["kt.range_miles"] == 15.0


def test_audit_resolved_form_reads_back(tmp_path):
    from hexbridge.study import dump_study

    st = load_study(write_audit(tmp_path))
    back = study_from_dict(tomllib.loads(dump_study(st)))
    assert back.kind == "audit" and back.configs == st.configs and back.base == st.base
    assert [c.name for c in st.configs] == [
        "baseline+w500", "baseline+none", "baseline+fixed3", "limit6+w500", "limit6+none",
        "limit6+fixed3", "decayed+w500", "decayed+none", "decayed+fixed3"]


@pytest.mark.parametrize("variants, message", [
    ('[variants.odd]\n"holding.bogus" = 1\n', "variants.odd.holding.bogus"),
    ('[variants.odd]\n"holding.t_hold_s" = -5.0\n', "variants.odd.holding.t_hold_s: must"),
    ('[variants.odd]\n"routing.view" = "sideways"\n', "variants.odd.routing.view: must"),
    ('[variants.odd]\n"nosection.x" = 1\n', "variants.odd.nosection.x: unknown section"),
    ('[variants.odd]\n"a" = 1\n[variants.odd]\n"b" = 2\n',
     "variants.odd: duplicate variant name"),
    ('[variants.baseline]\n"kt.update_s" = 10.0\n', "variants.baseline: must have no"),
    ('[variants.empty]\n', "variants.empty: has no overrides"),
    ('[variants.odd]\n"seed" = 3\n', "variants.odd.seed: set by the study"),
])
def test_bad_variants_are_one_line_errors_before_anything_runs(tmp_path, capsys, variants,
                                                                message):
    from hexbridge.cli import main

    p = write_audit(tmp_path, TINY_AUDIT.split("[variants.baseline]")[0] + variants)
    with pytest.raises(ConfigError, match=message.replace(".", r"\.").replace("(", r"\(")):
        load_study(p)
    out = tmp_path / "out"
    assert main(["study", str(p), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


def test_audit_studies_need_a_reference_and_one_base(tmp_path):
    p = write_audit(tmp_path)
    (tmp_path / "fixed.toml").write_text(FIXED.replace('reference = "adaptive"\n', ""))
    with pytest.raises(ConfigError, match=r"comparisons\[1\]: study fixed needs a reference"):
        load_study(p)
    (tmp_path / "fixed.toml").write_text(FIXED.replace("rings = 2", "rings = 1"))
    with pytest.raises(ConfigError, match=r"comparisons\[1\]: .*another base scenario"):
        load_study(p)


# -- a small audit on real SUMO ---------------------------------------------------

@pytest.fixture(scope="module")
def tiny_audit(tmp_path_factory, sumo_home):
    from hexbridge.cli import main

    d = tmp_path_factory.mktemp("audit")
    p = write_audit(d)
    out = d / "out"
    rc = main(["study", str(p), "--workers", "2", "--out", str(out), "--no-progress"])
    return p, out, rc


def _mtimes(run_dir: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in run_dir.iterdir() if p.is_file()}


@pytest.mark.sumo
def test_tiny_audit_runs_shared_configurations_once(tiny_audit):
    path, out, rc = tiny_audit
    assert rc == 0
    plan = json.loads((out / "audit.json").read_text())
    table = pd.read_parquet(out / "study.parquet")
    # 4 configurations in two studies, 3 distinct (w500 = adaptive), x 3 variants x 3 seeds
    assert len(table) == 3 * 3 * 3
    assert not table.duplicated(["config", "seed"]).any()
    assert set(table["status"]) <= {"complete", "gridlock", "stalled", "max_time"}
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(
        f"{c}-s{s}" for c in set(table["config"]) for s in (1, 2, 3))
    for v in ("baseline", "limit6", "decayed"):
        assert plan["runs"][v]["disc:w500"] == plan["runs"][v]["fixed:adaptive"] == f"{v}+w500"
    res = tomllib.loads((out / "runs" / "limit6+none-s1" / "config.resolved.toml").read_text())
    assert res["holding"]["max_in_airspace"] == 6 and res["routing"]["view"] == "none"
    res = tomllib.loads((out / "runs" / "decayed+none-s1" / "config.resolved.toml").read_text())
    assert res["routing"]["view"] == "none"  # the configuration keeps its contrast
    res = tomllib.loads((out / "runs" / "decayed+fixed3-s1" / "config.resolved.toml")
                        .read_text())
    assert res["routing"]["view"] == "decayed" and res["kt"]["mode"] == "fixed"


@pytest.mark.sumo
def test_resumed_audit_reruns_nothing(tiny_audit):
    path, out, _ = tiny_audit
    before = {d.name: _mtimes(d) for d in (out / "runs").iterdir()}
    res = run_study(load_study(path), out, workers=2)
    assert (res.ran, res.reused) == (0, 27)
    assert {d.name: _mtimes(d) for d in (out / "runs").iterdir()} == before
    assert json.loads((out / "study.json").read_text())["ran"] == 0


@pytest.mark.sumo
def test_audit_report_equals_scipy_on_the_run_tables(tiny_audit, tmp_path):
    from scipy import stats

    from hexbridge.cli import main
    from hexbridge.report.audit.report import write_audit_report

    _path, out, _ = tiny_audit
    rep = write_audit_report(out, tmp_path / "rep")
    page = rep.html.read_text()
    assert "src=\"http" not in page and page.count("data:image/png;base64,") == 2
    for v in ("baseline", "limit6", "decayed"):
        assert v in page
    travel = pd.read_csv(tmp_path / "rep" / "audit-travel.csv")
    assert len(travel) == 3 * 2

    def run_tables(cfg: str, seed: int) -> pd.DataFrame:
        return pd.read_parquet(out / "runs" / f"{cfg}-s{seed}" / "aircraft.parquet")

    raw_p = {}
    for r in travel.itertuples():
        a = {s: run_tables(r.run_a, s) for s in (1, 2, 3)}
        b = {s: run_tables(r.run_b, s) for s in (1, 2, 3)}
        ma = np.array([a[s].loc[a[s]["status"] == "arrived", "travel_s"].mean()
                       for s in (1, 2, 3)])
        mb = np.array([b[s].loc[b[s]["status"] == "arrived", "travel_s"].mean()
                       for s in (1, 2, 3)])
        ratio = mb / ma
        assert r.n_seeds == 3
        assert r.effect == pytest.approx(ratio.mean() - 1, rel=1e-12)
        h = stats.t.ppf(0.975, 2) * ratio.std(ddof=1) / math.sqrt(3)
        assert r.effect_ci_lo == pytest.approx(ratio.mean() - h - 1, rel=1e-9)
        assert r.effect_ci_hi == pytest.approx(ratio.mean() + h - 1, rel=1e-9)
        if np.any(mb - ma != (mb - ma)[0]):
            assert r.paired_p == pytest.approx(stats.ttest_rel(mb, ma).pvalue, rel=1e-12)
        if np.any(mb != ma):
            assert r.wilcoxon_p == pytest.approx(stats.wilcoxon(mb, ma).pvalue, rel=1e-12)
        pa = np.concatenate([a[s].loc[a[s]["status"] == "arrived", "travel_s"]
                             for s in (1, 2, 3)])
        pb = np.concatenate([b[s].loc[b[s]["status"] == "arrived", "travel_s"]
                             for s in (1, 2, 3)])
        assert r.pooled_effect == pytest.approx(pb.mean() / pa.mean() - 1, rel=1e-12)
        assert r.welch_p == pytest.approx(
            stats.ttest_ind(pb, pa, equal_var=False).pvalue, rel=1e-12, nan_ok=True)
        raw_p[r.Index] = r.paired_p
    # Holm over the table's cells: sorted p_(k) * (m - k), running maximum, capped at 1
    p = travel["paired_p"].to_numpy()
    fin = np.isfinite(p)
    order = np.argsort(p[fin])
    adj = np.minimum(1, np.maximum.accumulate(p[fin][order] * (fin.sum() - np.arange(
        fin.sum()))))
    expect = np.full(len(p), np.nan)
    expect[np.flatnonzero(fin)[order]] = adj
    np.testing.assert_allclose(travel["paired_p_holm"], expect, rtol=1e-12)
    assert (travel["significant"] == (travel["paired_p_holm"] < 0.05)).all()
    # the outcome shares count every run of a variant
    oc = pd.read_csv(tmp_path / "rep" / "audit-outcomes.csv").set_index("variant")
    tbl = pd.read_parquet(out / "study.parquet")
    for v in ("baseline", "limit6", "decayed"):
        t = tbl[tbl["config"].str.startswith(f"{v}+")]
        assert oc.loc[v, "runs"] == len(t) == 9
        assert oc.loc[v, "complete_share"] == pytest.approx((t["status"] == "complete").mean())
        assert oc.loc[v, "never_arrived"] == int((t["aircraft"] - t["arrived"]).sum())
    for m in ("airspace", "entropy"):
        assert len(pd.read_csv(tmp_path / "rep" / f"audit-{m}.csv")) == 6
    # docs/audit.md's tables come from benchmarks/audit_tables.py
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "audit_tables.py"),
                           str(out), "--report", str(tmp_path / "rep")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "| baseline |" in proc.stdout and "finished runs: 27 of 27" in proc.stdout
    # the CLI finds the audit folder
    assert main(["report", str(out), "--out", str(tmp_path / "cli")]) == 0
    assert (tmp_path / "cli" / "report.html").is_file()
    assert main(["report", str(out), str(out)]) == 2


@pytest.mark.sumo
def test_more_seeds_run_only_the_new_seed_and_failed_runs_are_left_out(tiny_audit, tmp_path):
    import shutil

    from hexbridge.outputs import read_marker, write_marker
    from hexbridge.report.audit.report import write_audit_report

    path, out, _ = tiny_audit
    d = tmp_path / "copy"
    shutil.copytree(out, d)
    res = run_study(load_study(path).with_seeds(4), d, workers=2)
    assert (res.ran, res.reused) == (9, 27)
    assert set(res.table.loc[~res.table["reused"], "seed"]) == {4}
    # a run that failed is counted as failed and leaves its seed out of its cells
    rd = d / "runs" / "limit6+none-s2"
    write_marker(rd, {**read_marker(rd), "complete": False, "status": "error",
                      "error": "drill"})
    rep = write_audit_report(d, tmp_path / "rep")
    oc = rep.outcomes.set_index("variant")
    assert oc.loc["limit6", "failed"] == 1 and oc.loc["baseline", "failed"] == 0
    t = rep.effects["travel"].set_index(["variant", "comparison"])
    assert t.loc[("limit6", "disc:none-vs-w500"), "n_seeds"] == 3
    assert t.loc[("limit6", "fixed:fixed3-vs-adaptive"), "n_seeds"] == 4
    page = rep.html.read_text()
    assert "&dagger;" in page and "keeps routing.view = &#x27;none&#x27;" in page
