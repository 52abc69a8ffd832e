"""Regime maps: the file (no SUMO), their statistics, and one small map end to end
(real SUMO, Dask) through ``hexbridge study --until-decided`` and ``hexbridge report``."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hexbridge.model.config import ConfigError, load_toml
from hexbridge.stats import regimes as R
from hexbridge.stats.verdicts import log_interval
from hexbridge.study import dump_study, load_study, study_from_dict

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "scenarios" / "demo.toml"


def _data(**over):
    data = {"name": "map", "kind": "regimes", "base": str(DEMO), "volumes": [3, 6],
            "looks": [2, 3], "duration_s": 600.0, "warmup_s": 200.0,
            "rows": {"fixed3": {"mode": "fixed", "value": 3.0},
                     "adaptive": {"mode": "adaptive"}}}
    data.update(over)
    return data


def test_a_regime_file_compiles_into_one_study_sharing_seeds():
    st = study_from_dict(_data())
    assert st.kind == "regimes" and st.seeds == (1, 2)  # the first look's seeds
    assert st.config_names == ["baseline+n3", "fixed3+n3", "adaptive+n3",
                               "baseline+n6", "fixed3+n6", "adaptive+n6"]
    b = st.scenario("baseline+n6", 2)
    assert b.kt.mode == "fixed" and b.kt.value == 0.0  # the default baseline
    assert b.traffic.kind == "constant" and b.traffic.volume == 6
    assert b.traffic.duration_s == 600.0 and b.traffic.warmup_s == 200.0
    assert b.holding.max_in_airspace == 0 and b.holding.max_density_at_origin == 0.0
    f = st.scenario("fixed3+n3", 2)
    assert f.kt.value == 3.0 and f.seed == b.seed == 2
    plan = st.regimes
    assert plan["rows"] == ["fixed3", "adaptive"] and plan["looks"] == [2, 3]
    area = b.make_grid().reference_area
    assert plan["density"]["6"] == pytest.approx(6 / area)
    assert plan["row_kt"]["fixed3"] == {"mode": "fixed", "value": 3.0}
    assert {r["run"]: (r["row"], r["volume"]) for r in plan["runs"]}["adaptive+n6"] \
        == ("adaptive", 6)
    again = study_from_dict(tomllib.loads(dump_study(st)))  # its resolved form reads back
    assert again.config_names == st.config_names
    assert again.scenario("fixed3+n3", 1) == st.scenario("fixed3+n3", 1)
    assert st.with_seeds(3).seeds == (1, 2, 3)


def test_a_row_is_a_kt_table_passed_through(tmp_path):
    """Every key of a row's table reaches the scenario's [kt] as it is, a nested table
    as one value, and a file policy is made relative to the regime file."""
    from hexbridge.study.regimes import _kt_table

    over = _kt_table({"mode": "policy", "policy": "mine.py:Law",
                      "params": {"gain": 2.0}}, "rows.mine", tmp_path)
    assert over == {"kt.mode": "policy", "kt.policy": f"{(tmp_path / 'mine.py').resolve()}:Law",
                    "kt.params": {"gain": 2.0}}
    assert _kt_table({"policy": "pkg.mod:Law"}, "rows.x", tmp_path) == {"kt.policy":
                                                                        "pkg.mod:Law"}
    with pytest.raises(ConfigError, match=r"^rows\.mine\.kt\.mode: "):
        study_from_dict(_data(rows={"mine": {"mode": "no-such-mode"}}))


@pytest.mark.parametrize("over, message", [
    ({"volumes": [3, 3]}, "volumes: 3 is listed twice"),
    ({"volumes": [30]}, "volumes[0]: must be an integer in 1..19"),
    ({"volumes": []}, "volumes: must be a non-empty list"),
    ({"looks": [3, 2]}, "looks[1]: must be larger than the look before it (3), got 2"),
    ({"looks": [1]}, "looks[0]: must be a seed count >= 2"),
    ({"warmup_s": 700.0}, "warmup_s: must be below duration_s (600)"),
    ({"duration_s": "long"}, "duration_s: must be a number of seconds >= 0"),
    ({"rows": {}}, "rows: must hold at least one [rows.NAME] table"),
    ({"rows": {"baseline": {"mode": "fixed"}}}, "rows.baseline: must not contain"),
    ({"rows": {"a+b": {"mode": "fixed"}}}, "rows.a+b: must not contain"),
    ({"rows": {"x": 3}}, "rows.x: must be a [kt] table"),
    ({"rows": {"x": {"mode": "fixed", "value": 0.0}}}, "rows.x: the same [kt] table as the "
                                                       "baseline"),
    ({"rows": {"x": {"mode": "fixed", "value": -2.0, "extra": 1}}}, "rows.x.kt.extra"),
    ({"baseline": {"mode": "fixed", "value": "zero"}}, "baseline.kt.value"),
    ({"base_overrides": {"traffic.volume": 4}}, "base_overrides.traffic.volume: set by the "
                                                 "regime map"),
    ({"seeds": 3}, "seeds: unknown key for a regime map"),
])
def test_regime_errors_name_the_key(over, message):
    with pytest.raises(ConfigError) as exc:
        study_from_dict(_data(**over))
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_the_shipped_map():
    st = load_study(ROOT / "scenarios" / "regimes" / "paper.toml")
    plan = st.regimes
    assert plan["volumes"] == [5, 10, 15, 20, 25, 35, 45, 55, 70]
    assert plan["looks"] == [10, 20, 40, 80] and st.seeds == tuple(range(1, 11))
    assert plan["baseline"] == {"mode": "fixed", "value": 0.0}
    assert plan["rows"] == ["fixed3", "fixed6", "adaptive", "adaptive-own"]
    assert plan["duration_s"] == 7200.0 and plan["warmup_s"] == 1800.0
    # the fitted curve is the one the own-curve claims use
    own = load_toml(ROOT / "scenarios" / "studies" / "own-curve.toml")["configs"]
    for k in ("k_max", "slope", "intercept"):
        assert plan["row_kt"]["adaptive-own"][k] == own["adaptive-own"][f"kt.{k}"]
    pub = st.scenario("adaptive+n45", 1).kt
    assert (pub.mode, pub.k_max, pub.slope, pub.intercept, pub.range_miles) == \
        ("adaptive", 6.024, 0.0005, 15.193, 50.0)
    sc = st.scenario("fixed6+n70", 1)
    assert sc.traffic.volume == 70 and sc.routing.window_s == 500.0


# -- the statistics -----------------------------------------------------------------

@pytest.mark.parametrize("lo, hi, verdict", [
    (-0.10, -0.01, R.PAYS), (0.001, 0.2, R.COSTS), (-0.015, 0.019, R.NO_DIFFERENCE),
    (-0.05, 0.01, R.UNDECIDED), (-0.01, 0.03, R.UNDECIDED), (math.nan, 0.1, R.UNDECIDED),
])
def test_a_cell_verdict(lo, hi, verdict):
    assert R.decide_cell(lo, hi) == verdict


def test_the_level_is_split_over_volumes_and_looks():
    assert R.cell_level(9, 4) == pytest.approx(0.05 / 36)
    with pytest.raises(ValueError):
        R.cell_level(0, 1)


def test_seeds_needed_is_the_first_count_that_decides():
    rng = np.random.default_rng(3)
    logs = -0.05 + 0.2 * rng.standard_normal(6)
    alpha = 0.05 / 9 / 4
    iv = log_interval(logs, alpha)
    assert R.decide_cell(iv.lo, iv.hi) == R.UNDECIDED
    n = R.cell_seeds_needed(iv, alpha)
    assert n is not None and n > iv.n
    from scipy import stats

    def decided(k):
        h = stats.t.ppf(1 - alpha / 2, k - 1) * iv.sd_log / math.sqrt(k)
        return R.decide_cell(math.expm1(iv.mean_log - h), math.expm1(iv.mean_log + h)) \
            != R.UNDECIDED
    assert decided(n) and not decided(n - 1)
    assert R.cell_seeds_needed(log_interval([0.1], alpha), alpha) is None  # no sd


def test_a_row_answer_in_one_sentence():
    vols = [5, 15, 45, 55, 70]
    text = R.row_answer("fixed6", vols, [R.COSTS, R.UNDECIDED, R.PAYS, R.PAYS, R.PAYS],
                        [0.08, 0.01, -0.1, -0.2, -0.15])
    assert text == ("fixed6 pays from 45 aircraft on by 10-20%; costs at 5 aircraft by 8%; "
                    "is undecided at 15 aircraft.")
    gap = R.row_answer("x", vols, [R.PAYS, R.NO_DIFFERENCE, R.PAYS, R.UNDECIDED, R.PAYS],
                       [-0.1, 0.0, -0.1, 0.0, -0.1])
    assert gap.startswith("x pays at 5, 45, 70 aircraft by 10%;")
    assert "makes no difference (within 2%) at 15 aircraft" in gap
    dens = [v / 1786.78 for v in vols]
    text = R.row_answer("fixed6", vols, [R.COSTS, R.COSTS, R.PAYS, R.PAYS, R.PAYS],
                        [0.03, 0.08, -0.1, -0.2, -0.15], dens)
    assert text == ("fixed6 pays from 45 aircraft on (25.2 per 1,000 sq mi and above) by "
                    "10-20%; costs at 5, 15 aircraft (2.8-8.4 per 1,000 sq mi) by 3-8%.")


def test_the_best_option_and_its_bootstrap_interval():
    # seeds x k_t (0, 3, 6): k_t = 3 is the least on average, 6 close behind
    vals = np.array([[10.0, 8.0, 8.5], [11.0, 9.0, 8.8], [12.0, 9.5, 9.9], [10.5, 8.4, 8.6]])
    best, lo, hi, share = R.best_option_bootstrap(vals, [0.0, 3.0, 6.0])
    assert best == 3.0 and lo == 3.0 and hi in (3.0, 6.0) and 0.5 < share <= 1.0
    assert R.best_option_bootstrap(vals[:1], [0.0, 3.0, 6.0])[0] == 3.0
    assert math.isnan(R.best_option_bootstrap(vals[:1], [0.0, 3.0, 6.0])[1])
    # a fixed stream: the same interval for the same runs
    assert R.best_option_bootstrap(vals, [0.0, 3.0, 6.0]) == (best, lo, hi, share)


# -- one small map end to end -----------------------------------------------------------

def _write_map(path: Path) -> Path:
    lines = ['name = "tiny-map"', 'kind = "regimes"', f'base = "{DEMO}"', "volumes = [3, 6]",
             "looks = [2, 3]", "duration_s = 600.0", "warmup_s = 200.0",
             "[base_overrides]", '"end.gridlock_s" = 600.0', '"end.stall_s" = 600.0',
             "[rows.fixed3]", 'mode = "fixed"', "value = 3.0",
             "[rows.adaptive]", 'mode = "adaptive"']
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.sumo
def test_a_small_map_until_decided_and_its_report(tmp_path, sumo_home, capsys):
    from hexbridge.cli import main
    from hexbridge.report.regimes import load_regimes, write_regimes_report

    p = _write_map(tmp_path / "map.toml")
    out = tmp_path / "study"
    code = main(["study", str(p), "--until-decided", "--workers", "2", "--out", str(out),
                 "--no-progress"])
    text = capsys.readouterr().out
    assert code == 0 and "look 2 seeds:" in text and "regime map:" in text
    assert (out / "regimes.json").is_file()
    looks = pd.read_csv(out / "report" / "looks.csv")
    assert set(looks["look"]) <= {2, 3} and 2 in set(looks["look"])
    last = int(looks["look"].max())
    if last == 2:  # it stopped at the first look: every cell decided there
        assert (looks["verdict"] != R.UNDECIDED).all()
    cells = pd.read_csv(out / "report" / "regimes.csv")
    assert len(cells) == 4 and set(cells["verdict"]) <= set(R.CELL_VERDICTS)
    for col in ("row", "volume", "density", "seeds", "effect", "lo", "hi", "verdict",
                "seeds_needed", "throughput_effect"):
        assert col in cells
    # one cell recomputed from the runs' own tables
    data = load_regimes(out, seeds=last)
    c = cells[(cells["row"] == "fixed3") & (cells["volume"] == 6)].iloc[0]
    logs = []
    for s in range(1, last + 1):
        vals = []
        for rc in ("fixed3+n6", "baseline+n6"):
            ac = pd.read_parquet(out / "runs" / f"{rc}-s{s}" / "aircraft.parquet")
            w = ac[(ac["entry_s"] >= 200.0) & (ac["entry_s"] <= 600.0)
                   & (ac["status"] == "arrived")]
            vals.append(w["travel_s"].mean())
        logs.append(math.log(vals[0] / vals[1]))
    assert c["effect"] == pytest.approx(math.expm1(np.mean(logs)))
    assert c["alpha"] == pytest.approx(0.05 / 2 / 2) and c["seeds"] == last
    assert len(data.runs) == 6 * last
    # hexbridge report DIR writes the same page again
    assert main(["report", str(out)]) == 0
    assert "regime map:" in capsys.readouterr().out
    rep = write_regimes_report(out)
    page = rep.html.read_text()
    assert "<table class='map'>" in page and "Best fixed k_t per volume" in page
    assert set(rep.best["best_kt"]) <= {0.0, 3.0}
    assert len(rep.answers) == 2 and rep.answers["answer"].str.startswith("fixed3 ").any()


@pytest.mark.sumo
def test_make_report_and_run_until_decided_take_a_regime_map(tmp_path, sumo_home):
    import hexbridge

    p = _write_map(tmp_path / "map.toml")
    res, n, cells = hexbridge.run_until_decided(p, tmp_path / "out", workers=2)
    assert n in (2, 3) and len(cells) == 4 and res.study_dir == (tmp_path / "out").resolve()
    rep = hexbridge.make_report(tmp_path / "out")
    assert rep.html.name == "report.html" and len(rep.cells) == 4


def test_the_wrong_command_for_a_regime_map_says_which_to_use(tmp_path, capsys):
    from hexbridge.cli import main

    shipped = str(ROOT / "scenarios" / "regimes" / "paper.toml")
    for argv in (["run", shipped, "--out", str(tmp_path / "r")], ["report", shipped]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "this is a regime map (kind = \"regimes\")" in err[0]
        assert f"hexbridge study {shipped}" in err[0]
    assert main(["study", shipped, "--until-decided", "--seeds", "2", "--out",
                 str(tmp_path / "o")]) == 2
    assert "give no --seeds" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
