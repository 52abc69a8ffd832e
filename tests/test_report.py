"""Reports: statistics against scipy on known samples, tables of a synthetic study folder,
and the full report (CSV, PNG, self-contained HTML) of a real tiny study and its twin."""

from __future__ import annotations

import base64
import math
import re

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from hexbridge.model.config import dump_toml
from hexbridge.outputs import write_marker
from hexbridge.report import (
    ReportError,
    comparison_table,
    holm,
    load_study_data,
    mean_series,
    paired_tests,
    pattern_counts,
    summary_table,
    t_interval,
    welch_test,
    write_report,
)
from hexbridge.report.calibration.report import fit_sigmoid, sigmoid
from hexbridge.study import STUDY_RESOLVED, dump_study, run_study, study_from_dict, study_table

RNG = np.random.default_rng(20250101)


# -- statistics against scipy --------------------------------------------------------

@pytest.mark.parametrize("n", [2, 3, 10, 250])
def test_t_interval_matches_scipy(n):
    x = RNG.normal(600.0, 80.0, n)
    ci = t_interval(x)
    lo, hi = stats.t.interval(0.95, n - 1, loc=x.mean(), scale=stats.sem(x))
    assert ci.mean == pytest.approx(x.mean())
    assert (ci.lo, ci.hi) == (pytest.approx(lo), pytest.approx(hi))
    assert ci.n == n and ci.sd == pytest.approx(x.std(ddof=1))
    ci90 = t_interval(x, 0.90)
    assert ci90.hi - ci90.lo < ci.hi - ci.lo


def test_t_interval_small_and_nan():
    one = t_interval([5.0, math.nan])
    assert one.mean == 5.0 and one.n == 1 and math.isnan(one.lo) and math.isnan(one.hi)
    none = t_interval([])
    assert none.n == 0 and math.isnan(none.mean)


def test_welch_matches_scipy():
    a = RNG.normal(600.0, 50.0, 40)
    b = RNG.normal(640.0, 120.0, 25)
    t, p = welch_test(a, b)
    ref = stats.ttest_ind(b, a, equal_var=False)
    assert (t, p) == (pytest.approx(ref.statistic), pytest.approx(ref.pvalue))
    assert t > 0  # b against a: positive when b is larger
    assert all(math.isnan(v) for v in welch_test([1.0], b))


def test_paired_matches_scipy():
    seeds = list(range(1, 13))
    a = {s: float(v) for s, v in zip(seeds, RNG.normal(600, 40, 12), strict=True)}
    b = {s: a[s] + float(d) for s, d in zip(seeds, RNG.normal(15, 20, 12), strict=True)}
    a[13] = 700.0  # not in b: left out
    b[5] = math.nan  # nan in b: seed 5 left out
    out = paired_tests(a, b)
    common = [s for s in seeds if s != 5]
    x = np.array([a[s] for s in common])
    y = np.array([b[s] for s in common])
    ref = stats.ttest_rel(y, x)
    assert out["n"] == 11
    assert out["t"] == pytest.approx(ref.statistic) and out["p"] == pytest.approx(ref.pvalue)
    assert out["wilcoxon_p"] == pytest.approx(stats.wilcoxon(y, x).pvalue)
    assert out["mean_a"] == pytest.approx(x.mean()) and out["mean_b"] == pytest.approx(y.mean())


def test_holm():
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    adj = holm([0.2, math.nan, 0.001, 0.5])
    assert adj[0] == pytest.approx(0.4) and math.isnan(adj[1])
    assert adj[2] == pytest.approx(0.003) and adj[3] == pytest.approx(0.5)


def test_sigmoid_fit_recovers_the_publication_curve():
    rho = np.array([1, 5, 10, 15, 20, 25, 35, 45, 55]) / 1786.78
    fit, msg = fit_sigmoid(rho, sigmoid(rho, 6.024, 0.0005, 15.193), 12.0)
    assert msg == "ok"
    assert (fit.k_max, fit.slope, fit.intercept) == (
        pytest.approx(6.024, rel=1e-4), pytest.approx(0.0005, rel=1e-3),
        pytest.approx(15.193, rel=1e-3))
    noisy = sigmoid(rho, 5.0, 0.002, 7.0) + RNG.normal(0, 0.05, len(rho))
    fit2, _ = fit_sigmoid(rho, noisy, 12.0)
    assert fit2.rmse < 0.2 and 0 <= fit2.k_max <= 12.0 and fit2.slope > 0
    assert fit_sigmoid(rho[:2], [0, 1])[0] is None


# -- a synthetic study folder with known samples ---------------------------------------

SEEDS = (1, 2, 3, 4)


def _fake_study(root, seeds=SEEDS):
    """Configurations a, b, c over 4 seeds with known travel times. c seed 4 failed (its
    tables must not count), b seed 2 gridlocked with 2 aircraft left in the airspace."""
    st = study_from_dict({"name": "fake", "seeds": list(seeds), "reference": "a",
                          "base": {"grid": {"rings": 1}},
                          "configs": {"a": {}, "b": {"kt.mode": "fixed", "kt.value": 3.0},
                                      "c": {"kt.mode": "fixed", "kt.value": 6.0}}})
    root.mkdir()
    (root / STUDY_RESOLVED).write_text(dump_study(st))
    truth, rows = {}, []
    for cfg, mu in (("a", 500.0), ("b", 560.0), ("c", 530.0)):
        for seed in seeds:
            rd = root / "runs" / f"{cfg}-s{seed}"
            rd.mkdir(parents=True)
            n = 20 + seed
            travel = RNG.normal(mu + 5 * seed, 60.0, n)
            status = np.array(["arrived"] * n, dtype=object)
            entry = np.full(n, 10.0)
            end = 5000.0
            run_status = "complete"
            if (cfg, seed) == ("b", 2):
                run_status = "gridlock"
                status[-2:] = "gridlock"
                travel[-2:] = np.nan
            failed = (cfg, seed) == ("c", 4)
            tia = np.where(status == "arrived", travel, end - entry)
            ac = pd.DataFrame({"aircraft_id": [f"a{k:05d}" for k in range(n)],
                               "status": status.astype(str), "release_s": 0.0,
                               "entry_s": entry, "exit_s": entry + travel, "travel_s": travel,
                               "entry_delay_s": entry.copy(), "time_in_airspace_s": tia})
            ac.to_parquet(rd / "aircraft.parquet")
            t = np.arange(0.0, 101.0, 10.0)
            ts = pd.DataFrame({"t_s": t, "in_airspace": np.linspace(5, 0, len(t)),
                               "waiting": 0, "mean_kt": 1.0,
                               "entropy": np.linspace(0, seed, len(t)),
                               "entropy_weighted": np.linspace(0, 10 * seed, len(t)),
                               "entropy_windowed": 0.5})
            ts.to_parquet(rd / "timeseries.parquet")
            pd.DataFrame({"aircraft_id": ["a00000"] * 3, "q": [0, 1, 1], "r": [0, 0, 0],
                          "entry_edge": [3, 3, 3], "exit_edge": [0, 0, 3],
                          "enter_s": 0.0, "exit_s": 1.0}).to_parquet(rd / "traversals.parquet")
            sc = st.scenario(cfg, seed)
            (rd / "config.resolved.toml").write_text(dump_toml(sc.to_dict()))
            if failed:
                write_marker(rd, {"complete": False, "status": "error", "error": "boom"})
            else:
                write_marker(rd, {"complete": True, "status": run_status, "end_s": end,
                                  "aircraft": n, "arrived": int((status == "arrived").sum())})
                truth[(cfg, seed)] = ac
            rows.append({"config": cfg, "seed": seed, "status": "error" if failed else
                         run_status, "error": "boom" if failed else "", "wall_s": 1.0,
                         "aircraft": 0 if failed else n, "arrived": 0, "end_s": end,
                         "message": "", "reused": False, "run_dir": str(rd)})
    study_table(rows).to_parquet(root / "study.parquet")
    return truth


def test_summary_and_tests_on_known_samples(tmp_path):
    truth = _fake_study(tmp_path / "fake")
    data = load_study_data(tmp_path / "fake")
    summ = summary_table(data).set_index("config")

    def arrived(cfg):
        return np.concatenate([ac.loc[ac["status"] == "arrived", "travel_s"].to_numpy()
                               for (c, _s), ac in sorted(truth.items()) if c == cfg])

    def seed_means(cfg):
        return {s: ac.loc[ac["status"] == "arrived", "travel_s"].mean()
                for (c, s), ac in truth.items() if c == cfg}

    for cfg in ("a", "b", "c"):
        x = arrived(cfg)
        lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
        r = summ.loc[cfg]
        assert r["travel_mean_s"] == pytest.approx(x.mean())
        assert (r["travel_ci_lo_s"], r["travel_ci_hi_s"]) == (pytest.approx(lo),
                                                              pytest.approx(hi))
        m = np.array(list(seed_means(cfg).values()))
        lo, hi = stats.t.interval(0.95, len(m) - 1, loc=m.mean(), scale=stats.sem(m))
        assert r["travel_seed_mean_s"] == pytest.approx(m.mean()) and r["n_seeds"] == len(m)
        assert (r["travel_seed_ci_lo_s"], r["travel_seed_ci_hi_s"]) == (pytest.approx(lo),
                                                                        pytest.approx(hi))
        tia = np.concatenate([ac["time_in_airspace_s"].to_numpy()
                              for (c, _s), ac in truth.items() if c == cfg])
        assert r["time_in_airspace_mean_s"] == pytest.approx(tia.mean())
    assert summ.loc["a", ["runs", "runs_ok", "gridlock", "failed"]].tolist() == [4, 4, 0, 0]
    assert summ.loc["b", ["runs_ok", "gridlock", "never_arrived"]].tolist() == [4, 1, 2]
    assert summ.loc["c", ["runs", "runs_ok", "failed"]].tolist() == [4, 3, 1]
    assert summ.loc["c", "aircraft"] == 21 + 22 + 23  # the failed run's tables do not count
    assert summ.loc["a", "entropy_final"] == pytest.approx(np.mean(SEEDS))
    assert summ.loc["c", "entropy_weighted_final"] == pytest.approx(10 * np.mean([1, 2, 3]))

    tests = comparison_table(data, "a").set_index("b")
    assert list(tests.index) == ["b", "c"] and (tests["a"] == "a").all()
    for cfg in ("b", "c"):
        ref = stats.ttest_ind(arrived(cfg), arrived("a"), equal_var=False)
        assert tests.loc[cfg, "welch_p"] == pytest.approx(ref.pvalue)
        assert tests.loc[cfg, "welch_t"] == pytest.approx(ref.statistic)
        ma, mb = seed_means("a"), seed_means(cfg)
        common = sorted(set(ma) & set(mb))
        pr = stats.ttest_rel([mb[s] for s in common], [ma[s] for s in common])
        assert tests.loc[cfg, "n_paired"] == len(common)
        assert tests.loc[cfg, "paired_p"] == pytest.approx(pr.pvalue)
        assert tests.loc[cfg, "rel_diff"] == pytest.approx(arrived(cfg).mean()
                                                           / arrived("a").mean() - 1)
    assert tests.loc["c", "n_paired"] == 3
    pairs = comparison_table(data)
    assert list(zip(pairs["a"], pairs["b"], strict=True)) == [("a", "b"), ("a", "c"),
                                                             ("b", "c")]
    assert (pairs["welch_p_holm"] >= pairs["welch_p"] - 1e-15).all()
    with pytest.raises(ReportError, match="not a configuration"):
        comparison_table(data, "zzz")


@pytest.mark.parametrize("seeds", [(1,), (1, 2)])
def test_fewer_than_3_seeds_make_no_per_seed_test_and_say_so(tmp_path, seeds):
    """One or two seeds: the paired t and Wilcoxon p are NaN (scipy would give a
    Wilcoxon p of 1.0 for one pair), the pooled Welch test is still scipy's but marked,
    and the page says so at its top."""
    truth = _fake_study(tmp_path / "fake", seeds)
    data = load_study_data(tmp_path / "fake")
    tests = comparison_table(data, "a").set_index("b")
    assert tests["few_seeds"].tolist() == [True, True]
    assert tests[["paired_t", "paired_p", "paired_p_holm", "wilcoxon_p"]].isna().all().all()
    arrived = {c: np.concatenate([ac.loc[ac["status"] == "arrived", "travel_s"]
                                  for (cc, _s), ac in truth.items() if cc == c])
               for c in ("a", "b")}
    ref = stats.ttest_ind(arrived["b"], arrived["a"], equal_var=False)
    assert tests.loc["b", "welch_p"] == pytest.approx(ref.pvalue)
    rep = write_report([tmp_path / "fake"], tmp_path / "rep")
    csv = pd.read_csv(tmp_path / "rep" / "tests.csv")
    assert csv["few_seeds"].tolist() == [True, True] and csv["wilcoxon_p"].isna().all()
    page = rep.html.read_text()
    runs = "one run" if seeds == (1,) else "two runs"
    top = page.index(f"<b>Fewer than 3 seeds:</b> 2 of 2 comparisons rest on {len(seeds)} "
                     f"seed")
    assert f"pools the aircraft of {runs} per configuration" in page
    assert top < page.index("<h2>Summary per configuration</h2>")
    assert page.count("&nbsp;&dagger;</span>") == 2 * 2  # welch_p and its Holm, per row


def test_three_seeds_make_the_per_seed_tests(tmp_path):
    _fake_study(tmp_path / "fake", (1, 2, 3))
    tests = comparison_table(load_study_data(tmp_path / "fake"), "a")
    assert not tests["few_seeds"].any() and tests["paired_p"].notna().all()
    page = write_report([tmp_path / "fake"], tmp_path / "rep").html.read_text()
    assert "Fewer than 3 seeds" not in page and "&dagger;" not in page


def test_paired_tests_need_min_seeds():
    a, b = {1: 500.0, 2: 510.0}, {1: 530.0, 2: 580.0}
    assert paired_tests(a, b)["p"] == pytest.approx(stats.ttest_rel([530, 580], [500, 510])
                                                    .pvalue)
    out = paired_tests(a, b, min_seeds=3)
    assert math.isnan(out["p"]) and math.isnan(out["wilcoxon_p"]) and out["n"] == 2
    assert out["mean_b"] == pytest.approx(555.0)


def test_mean_series_and_pattern_counts(tmp_path):
    _fake_study(tmp_path / "fake")
    data = load_study_data(tmp_path / "fake")
    s = mean_series(data, "a", "entropy")
    assert s.index.tolist() == list(np.arange(0.0, 101.0, 10.0))
    assert s.iloc[-1] == pytest.approx(np.mean(SEEDS))
    trav = pd.read_parquet(tmp_path / "fake" / "runs" / "a-s1" / "traversals.parquet")
    pc = pattern_counts(pd.concat([trav, trav]))
    assert pc.set_index(["q", "r", "entry_edge", "exit_edge"])["n"].to_dict() == {
        (0, 0, 3, 0): 2, (1, 0, 3, 0): 2, (1, 0, 3, 3): 2}


def test_report_rejects_a_folder_that_is_no_study(tmp_path, capsys):
    from hexbridge.cli import main

    with pytest.raises(ReportError, match="not a study folder"):
        write_report([tmp_path])
    assert main(["report", str(tmp_path / "nope")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


# -- the full report of real studies ---------------------------------------------------

TINY = {
    "seeds": 2, "reference": "windowed",
    "base": {"grid": {"rings": 1},
             "traffic": {"kind": "batches", "batch_sizes": [4, 4],
                         "batch_times_s": [0.0, 120.0]},
             "end": {"max_time_s": 2500.0, "gridlock_s": 1200.0}},
    "configs": {"windowed": {"routing.view": "windowed"},
                "fixed3": {"kt.mode": "fixed", "kt.value": 3.0}},
}


@pytest.fixture(scope="module")
def two_studies(tmp_path_factory, sumo_home):
    d = tmp_path_factory.mktemp("studies")
    plain = study_from_dict({**TINY, "name": "tiny"})
    lim = study_from_dict({**TINY, "name": "tiny-limited",
                           "base_overrides": {"holding.max_in_airspace": 2}})
    run_study(plain, d / "tiny", workers=2)
    run_study(lim, d / "tiny-limited", workers=2)
    return d / "tiny", d / "tiny-limited"


def _embedded(html_text, png):
    return base64.b64encode(png.read_bytes()).decode("ascii") in html_text


@pytest.mark.sumo
def test_report_of_one_study(two_studies):
    plain, _ = two_studies
    rep = write_report([plain])
    assert rep.out == plain / "report" and rep.html.is_file()
    names = {p.name for p in rep.figures}
    assert {"travel.png", "tiny-statuses.png", "tiny-traffic.png", "tiny-entropy.png",
            "tiny-kt.png", "tiny-pattern-windowed.png", "tiny-pattern-fixed3.png",
            "mfd.png"} <= names
    crit = pd.read_csv(plain / "report" / "mfd-critical.csv")  # the MFD per configuration
    assert set(crit["config"]) <= {"windowed", "fixed3"}
    for p in rep.figures:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summ = pd.read_csv(plain / "report" / "summary.csv")
    assert summ["config"].tolist() == ["windowed", "fixed3"]
    assert (summ["runs"] == 2).all() and (summ["aircraft"] == 16).all()
    for col in ("travel_mean_s", "travel_ci_lo_s", "travel_seed_mean_s", "never_arrived",
                "entry_delay_mean_s", "entropy_final", "entropy_weighted_final",
                "entropy_windowed_final", "time_in_airspace_mean_s", "gridlock", "max_time",
                "failed"):
        assert col in summ
    tests = pd.read_csv(plain / "report" / "tests.csv")
    assert tests[["a", "b"]].values.tolist() == [["windowed", "fixed3"]]
    text = rep.html.read_text()
    for p in rep.figures:
        assert _embedded(text, p), p.name
    assert "<img" in text and 'src="figures/' not in text  # self-contained
    assert "Summary per configuration" in text and "Significance tests" in text
    assert "arrived aircraft" in text  # says which aircraft the travel times include


@pytest.mark.sumo
def test_report_side_by_side(two_studies, tmp_path):
    from hexbridge.cli import main

    plain, lim = two_studies
    out = tmp_path / "both"
    assert main(["report", str(plain), str(lim), "--out", str(out)]) == 0
    summ = pd.read_csv(out / "summary.csv")
    assert summ[["study", "config"]].values.tolist() == [
        ["tiny", "windowed"], ["tiny", "fixed3"],
        ["tiny-limited", "windowed"], ["tiny-limited", "fixed3"]]
    across = pd.read_csv(out / "tests-across.csv")
    assert across["a"].tolist() == ["tiny:windowed", "tiny:fixed3"]
    assert across["b"].tolist() == ["tiny-limited:windowed", "tiny-limited:fixed3"]
    text = (out / "report.html").read_text()
    assert "hexbridge report: tiny | tiny-limited" in text
    assert len(re.findall(r"class='cols' style='--n:2'", text)) >= 5
    figs = sorted((out / "figures").glob("*.png"))
    assert {"tiny-limited-traffic.png", "tiny-traffic.png"} <= {p.name for p in figs}
    for p in figs:
        assert _embedded(text, p), p.name
    # the limited twin never has more than 2 aircraft in the airspace
    ts = pd.read_parquet(lim / "runs" / "windowed-s1" / "timeseries.parquet")
    assert ts["in_airspace"].max() <= 2


@pytest.mark.sumo
def test_report_from_study_table_equals_report_from_run_tables(two_studies, tmp_path):
    """The per-run measures the report tabulates come from study.parquet; a copy of the
    study whose table predates them (every measure column dropped, or only the report's)
    gets them from the runs' tables, and every CSV of its report is the same."""
    import shutil

    from hexbridge.report.study.data import RUN_MEASURES
    from hexbridge.results.row_measures import MEASURE_COLUMNS

    plain, _ = two_studies
    table = pd.read_parquet(plain / "study.parquet")
    assert set(RUN_MEASURES) <= set(table.columns) and table["period_end_s"].notna().all()
    reports = {"table": write_report([plain], tmp_path / "table").out}
    for name, drop in (("none", list(MEASURE_COLUMNS)), ("some", list(RUN_MEASURES))):
        old = tmp_path / name / "tiny"
        shutil.copytree(plain, old, ignore=shutil.ignore_patterns("report"))
        table.drop(columns=drop).to_parquet(old / "study.parquet", index=False)
        reports[name] = write_report([old], tmp_path / f"{name}-report").out
        for csv in sorted(reports["table"].glob("*.csv")):
            want, got = pd.read_csv(csv), pd.read_csv(reports[name] / csv.name)
            if csv.name == "runs.csv":  # the study table's own columns, less the dropped
                want = want.drop(columns=drop)
            pd.testing.assert_frame_equal(got, want, check_exact=True)
    # and the summary does read the table: a changed per-seed mean is the one it shows
    table.loc[table["config"] == "fixed3", "travel_seed_mean_s"] = 1234.5
    changed = tmp_path / "changed" / "tiny"
    shutil.copytree(plain, changed, ignore=shutil.ignore_patterns("report"))
    table.to_parquet(changed / "study.parquet", index=False)
    summ = write_report([changed], tmp_path / "changed-report").summary.set_index("config")
    assert summ.loc["fixed3", "travel_seed_mean_s"] == 1234.5
    assert summ.loc["windowed", "travel_seed_mean_s"] == pd.read_csv(
        reports["table"] / "summary.csv").set_index("config").loc["windowed",
                                                                  "travel_seed_mean_s"]


def test_calibration_warns_when_the_fit_cannot_tell():
    """An exactly determined fit, a k_max above the largest k_t tried and a k_max on the
    fit's bound each get a warning; a well-posed fit gets none."""
    from hexbridge.report.calibration.report import Fit, fit_warnings

    ok = Fit(6.0, 0.0005, 15.0, 0.1, 9)
    assert fit_warnings(ok, [0, 1, 2, 3, 4, 5, 6], 12.0) == ()
    three = Fit(5.0, 0.0005, 15.0, 0.0, 3)
    assert len(fit_warnings(three, [0, 3, 6], 12.0)) == 1
    assert "exactly determined" in fit_warnings(three, [0, 3, 6], 12.0)[0]
    high = Fit(12.0, 0.01, 3.0, 1.0, 9)  # the 5-seed calibration of docs/studies.md
    w = fit_warnings(high, [0, 1, 2, 3, 4, 5, 6], 12.0)
    assert len(w) == 2 and "above the largest k_t tried (6)" in w[0] and "upper bound" in w[1]
    assert fit_warnings(None, [0, 6], 12.0) == ()


# -- the figures, measured -------------------------------------------------------------

def _drawn(monkeypatch, module):
    """The figures ``module`` saves, kept to be measured."""
    figs = []

    def keep(fig, path):
        figs.append(fig)
        return path

    monkeypatch.setattr(module, "save_figure", keep)
    return figs


def test_statuses_count_runs_on_integer_ticks(tmp_path, monkeypatch):
    from hexbridge.report.study import figures as study_figures

    _fake_study(tmp_path / "fake", (1,))
    figs = _drawn(monkeypatch, study_figures)
    study_figures.fig_statuses(load_study_data(tmp_path / "fake"), tmp_path / "s.png")
    figs[0].canvas.draw()
    ticks = figs[0].axes[0].get_xticks()
    assert len(ticks) >= 2 and all(float(t).is_integer() for t in ticks), ticks


def test_every_entropy_panel_names_its_unit(tmp_path, monkeypatch):
    from hexbridge.report.study import figures as study_figures

    _fake_study(tmp_path / "fake", (1, 2))
    data = load_study_data(tmp_path / "fake")
    figs = _drawn(monkeypatch, study_figures)
    study_figures.fig_entropy(data, {c: "k" for c in data.configs}, tmp_path / "e.png")
    labels = [ax.get_ylabel() for ax in figs[0].axes]
    assert len(labels) == 3 and all(labels), labels
    assert "bits x traversals" in labels[1] and "bits" in labels[0] and "bits" in labels[2]


def _on_white(rgba):
    """How far a colour drawn over white is from white (0: invisible)."""
    rgb, a = np.asarray(rgba[:3], float), float(rgba[3])
    return a * float(np.linalg.norm(1.0 - rgb))


def test_the_most_used_pairs_stand_out_on_the_pattern_map(tmp_path, monkeypatch):
    """The least-used pairs were drawn bright yellow and covered the map: now width,
    darkness and opacity grow with the count, and the most used pair is drawn last."""
    from hexbridge.model.geometry import HexGrid
    from hexbridge.report import pattern

    widths, colours = pattern.pattern_style([1, 10, 100, 200], 200)
    assert np.all(np.diff(widths) > 0)
    assert np.all(np.diff(colours[:, 3]) > 0)  # opacity
    seen = [_on_white(c) for c in colours]
    assert np.all(np.diff(seen) > 0) and seen[-1] > 3 * seen[0], seen
    grid = HexGrid(1, 2.5)
    counts = pd.DataFrame({"q": [0, 0, 1], "r": [0, 0, 0], "entry_edge": [0, 3, 3],
                           "exit_edge": [3, 0, 0], "n": [200, 1, 5]})
    figs = _drawn(monkeypatch, pattern)
    pattern.fig_pattern(grid, counts, "t", tmp_path / "p.png")
    lines = [c for c in figs[0].axes[0].collections if len(c.get_linewidths()) == 3]
    assert len(lines) == 1
    lw, rgba = lines[0].get_linewidths(), lines[0].get_colors()
    assert lw[-1] == max(lw) and _on_white(rgba[-1]) == max(_on_white(c) for c in rgba)


def test_scenario_parameters_of_fixed_kt_and_limits():
    from hexbridge.report.parameters import scenario_parameters

    cfg = {"kt": {"mode": "fixed", "value": 3.0, "range_miles": 50.0},
           "routing": {"view": "none"},
           "holding": {"t_hold_s": 150.0, "policy": "exclude-waited",
                       "exclude_scope": "whole-plan", "max_in_airspace": 40},
           "end": {"max_time_s": 40000.0, "gridlock_s": 3600.0, "stall_s": 0.0}}
    p = scenario_parameters(cfg).set_index("parameter")["value"]
    assert p["k_t"] == "fixed, k_t = 3"
    assert p["R_s (density range)"] == "50 mi (not used: fixed k_t)"
    assert p["routing view"] == "none (cumulative map, W = infinity)"
    assert p["limits"] == "at most 40 aircraft in the airspace"
    assert p["hold"] == "150 s, exclude-waited, whole-plan"
    assert p["end"].endswith("no stall rule")
