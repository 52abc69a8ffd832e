"""Policies in real SUMO runs (docs/policies.md): a plug-in runs, is recorded, shows in
the run report and is checked decision by decision (a tampered decision fails); its
errors stop the run with one line and a traceback in errors.log; in a study (local Dask
and a scheduler address) a failing policy's runs are recorded failed and the others
finish; the example laws load and run."""

from __future__ import annotations

import json
import logging
import textwrap
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from hexbridge.errors import InvariantError, PolicyError
from hexbridge.model.config import scenario_from_dict
from hexbridge.outputs import load_tables, read_marker
from hexbridge.sim.run import run_scenario
from hexbridge.study.spec import study_from_dict
from hexbridge.verify.invariants import check_tables

pytestmark = pytest.mark.sumo

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "policies"
TINY = {"grid": {"rings": 1},
        "traffic": {"kind": "batches", "batch_sizes": [3, 3], "batch_times_s": [0.0, 150.0]},
        "end": {"max_time_s": 2500.0, "gridlock_s": 1200.0}}


def tiny(policy: str, seed: int = 1, **params) -> dict:
    return {**TINY, "name": "pol", "seed": seed,
            "kt": {"mode": "policy", "policy": policy, "params": params, "update_s": 50.0}}


def run(tmp_path, hex_net, data, name="run", **kw):
    return run_scenario(scenario_from_dict(data), tmp_path / name, net_dir=hex_net(1, 2.5),
                        **kw)


@pytest.fixture(scope="module")
def squared_run(tmp_path_factory, hex_net, sumo_home):
    data = tiny(f"{EXAMPLES / 'squared.py'}:SquaredShare", k_max=5.0, slope=0.0005,
                intercept=0.0)
    res, out = run(tmp_path_factory.mktemp("sq"), hex_net, data, check_invariants=True)
    return data, res, out


def test_a_plugin_runs_checked_and_recorded(squared_run):
    data, res, out = squared_run
    assert res.status in ("complete", "max_time", "gridlock")
    info = read_marker(out)
    assert info["invariants"]["passed"] is True
    rec = info["policy"]
    assert rec["name"] == "squared.py:SquaredShare"
    assert rec["origin"] == f"file {EXAMPLES / 'squared.py'}:SquaredShare"
    assert rec["params"] == {"k_max": 5.0, "slope": 0.0005, "intercept": 0.0}
    assert len(rec["source_sha256"]) == 64
    resolved = tomllib.loads((out / "config.resolved.toml").read_text())
    assert resolved["policy"] == rec and resolved["kt"]["params"]["k_max"] == 5.0
    kt = pd.read_parquet(out / "kt.parquet")
    assert (kt["rho"] > 0).all() and (kt["k_t"] > 2.5).all()  # intercept 0: k_t >= k_max/2


def test_the_report_shows_the_policy(squared_run, tmp_path):
    from hexbridge.report.run.report import write_run_report

    rep = write_run_report(squared_run[2], tmp_path / "rep")
    page = rep.html.read_text()
    assert "squared.py:SquaredShare (k_max = 5.0, slope = 0.0005, intercept = 0.0)" in page


def test_a_tampered_decision_of_a_plugin_run_fails_the_check(squared_run):
    data, _res, out = squared_run
    sc = scenario_from_dict(data)
    tables = load_tables(out)
    check_tables(tables, sc, sc.make_grid(), tol_s=1e-6)  # as run: passes
    de = tables["decisions"].copy()
    k = len(de) // 2
    de.loc[de.index[k], "path_cost"] = float(de["path_cost"].iloc[k]) * 1.001
    with pytest.raises(InvariantError, match="decision: .*path_cost"):
        check_tables({**tables, "decisions": de}, sc, sc.make_grid(), tol_s=1e-6)


BAD = textwrap.dedent('''
    import math
    import numpy as np

    class NanLater:
        def kt(self, obs):
            return math.nan if obs.t_s >= 100 else 1.0

    class Raises:
        def kt(self, obs):
            return 1.0
        def following(self, share, kt):
            raise RuntimeError("no following today")

    class Shape:
        def kt(self, obs):
            return 1.0
        def following(self, share, kt):
            return kt * share[0]
    ''')


@pytest.mark.parametrize(("cls", "needle"), [
    ("NanLater", r"policy 'bad.py:NanLater', kt: returned nan; k_t must be a finite number "
                 r"\(aircraft \w+, t = 1\d\d.00 s\)"),
    ("Raises", r"policy 'bad.py:Raises', following: raised RuntimeError: no following today "
               r"\(aircraft \w+, t = \d+.00 s\)"),
    ("Shape", r"policy 'bad.py:Shape', following: returned shape \(6, 6\), the shares' shape "
              r"is \(7, 6, 6\) \(aircraft \w+, t = \d+.00 s\)"),
])
def test_policy_errors_stop_the_run_with_one_line_and_a_traceback(tmp_path, hex_net, sumo_home,
                                                                   cls, needle):
    (tmp_path / "bad.py").write_text(BAD)
    with pytest.raises(PolicyError, match=needle) as ei:
        run(tmp_path, hex_net, tiny(f"{tmp_path / 'bad.py'}:{cls}"))
    assert "\n" not in str(ei.value)
    info = read_marker(tmp_path / "run")
    assert info["status"] == "error" and info["error"] == str(ei.value)
    log = (tmp_path / "run" / "errors.log").read_text()
    assert log.startswith(str(ei.value)) and "Traceback" in log and "bad.py" in log


def test_a_policy_that_cannot_be_imported_fails_before_sumo(tmp_path, hex_net, sumo_home):
    (tmp_path / "broken.py").write_text("import not_a_module_anywhere\n")
    with pytest.raises(PolicyError, match="policy 'broken.py:X', import: .*ModuleNotFound"):
        run(tmp_path, hex_net, tiny(f"{tmp_path / 'broken.py'}:X"))
    assert "ModuleNotFoundError" in (tmp_path / "run" / "errors.log").read_text()
    assert read_marker(tmp_path / "run")["status"] == "error"


@pytest.mark.parametrize(("name", "cls", "params"), [
    ("threshold.py", "Threshold", {}), ("smoothed.py", "SmoothedCurve", {"step": 0.5}),
    ("curve.py", "PaperCurve", {}),
])
def test_the_examples_run_checked(tmp_path, hex_net, sumo_home, name, cls, params):
    res, out = run(tmp_path, hex_net, tiny(f"{EXAMPLES / name}:{cls}", **params),
                   check_invariants=True)
    assert read_marker(out)["invariants"]["passed"] is True and res.aircraft


def test_the_plugin_curve_makes_the_builtin_run(tmp_path, hex_net, sumo_home):
    plug = tiny(f"{EXAMPLES / 'curve.py'}:PaperCurve")
    built = {**plug, "kt": {"mode": "adaptive", "update_s": 50.0}}
    _r, a = run(tmp_path, hex_net, plug, "plug")
    _r, b = run(tmp_path, hex_net, built, "built")
    ta, tb = load_tables(a), load_tables(b)
    for name in ("aircraft", "traversals", "decisions", "kt"):
        pd.testing.assert_frame_equal(ta[name], tb[name], check_exact=True)


def study_data(tmp_path) -> dict:
    (tmp_path / "bad.py").write_text(BAD)
    return {"name": "pols", "seeds": 2, "base": TINY, "configs": {
        "adaptive": {"kt.mode": "adaptive"},
        "threshold": {"kt.mode": "policy", "kt.policy": f"{EXAMPLES / 'threshold.py'}:Threshold",
                      "kt.params": {"rho_switch": 0.002}},
        "nan": {"kt.mode": "policy", "kt.policy": "bad.py:NanLater"},
    }}


def check_study_rows(table: pd.DataFrame) -> None:
    t = table.set_index(["config", "seed"])
    for cfg in ("adaptive", "threshold"):
        assert set(t.loc[cfg, "status"]) <= {"complete", "gridlock", "max_time"}
    assert (t.loc["nan", "status"] == "error").all()
    assert t.loc["nan", "error"].str.contains("policy 'bad.py:NanLater', kt: returned nan").all()


def test_in_a_study_a_failing_policy_fails_its_runs_only(tmp_path, sumo_home):
    from hexbridge.study.execute import run_study

    st = study_from_dict(study_data(tmp_path), folder=tmp_path)  # bad.py: the study's folder
    res = run_study(st, tmp_path / "out", workers=2)
    check_study_rows(res.table)
    assert (tmp_path / "out" / "runs" / "nan-s1" / "errors.log").is_file()


def test_file_policies_on_a_scheduler_address(tmp_path, sumo_home):
    from distributed import LocalCluster

    from hexbridge.study.execute import run_study

    st = study_from_dict(study_data(tmp_path), folder=tmp_path)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster:
        res = run_study(st, tmp_path / "remote", scheduler=cluster.scheduler_address)
    check_study_rows(res.table)
    info = json.loads((tmp_path / "remote" / "runs" / "threshold-s1" / "run.json").read_text())
    assert info["policy"]["name"] == "threshold.py:Threshold"
    assert info["policy"]["params"]["rho_switch"] == 0.002


def test_a_study_reruns_a_run_whose_policy_file_changed(tmp_path, sumo_home):
    from hexbridge.study.execute import run_study

    law = tmp_path / "law.py"
    law.write_text((EXAMPLES / "threshold.py").read_text())
    st = study_from_dict({"name": "edit", "seeds": 1, "base": TINY, "configs": {
        "law": {"kt.mode": "policy", "kt.policy": "law.py:Threshold"}}}, folder=tmp_path)
    assert run_study(st, tmp_path / "out", workers=1).ran == 1
    assert run_study(st, tmp_path / "out", workers=1).ran == 0  # kept: the same file
    law.write_text(law.read_text() + "\n# edited\n")
    assert run_study(st, tmp_path / "out", workers=1).ran == 1  # rerun: the file changed


def test_hexbridge_run_prints_the_policy_error_as_one_line(tmp_path, capsys, hexbridge_cache):
    from hexbridge.cli import main

    (tmp_path / "bad.py").write_text(BAD)
    (tmp_path / "s.toml").write_text('[grid]\nrings = 1\n[kt]\nmode = "policy"\n'
                                     'policy = "bad.py:NanLater"\n'
                                     '[traffic]\nkind = "batches"\nbatch_sizes = [3]\n'
                                     'batch_times_s = [0.0]\n')
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "r"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "policy 'bad.py:NanLater', kt: returned nan" in err[0]
    assert (tmp_path / "r" / "errors.log").is_file()
