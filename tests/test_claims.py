"""Claims files (kind = "claims"): errors as one line naming the key, the shipped file,
and a tiny claims file run with --until-decided on real SUMO (19-cell demo grid, 2 looks)
and reported: looks.csv, verdicts.csv, comparisons.csv and the page, the page in a
browser, and the verdicts against a direct scipy computation on the run tables."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hexbridge.model.config import ConfigError
from hexbridge.study import load_study

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "scenarios" / "demo.toml"

STUDY = f"""
name = "kt"
base = "{DEMO}"
seeds = 3
reference = "adaptive"

[configs.adaptive]

[configs.fixed3]
"kt.mode" = "fixed"
"kt.value" = 3.0
"""

CLAIMS = """
name = "tiny-claims"
kind = "claims"
studies = ["kt.toml"]
looks = [2, 3]

[forms.published]

[forms.limited]
"holding.max_in_airspace" = 6

[[claims]]
id = "adaptive-faster"
says = "adaptive beats fixed k_t = 3"
measure = "travel"
expected = "< 0"
figure = -0.1
comparisons = [["adaptive", "fixed3"]]

[[claims]]
id = "same-order"
says = "entropy about the same"
measure = "entropy"
expected = "within 5%"
comparisons = [["adaptive", "fixed3"], {b = "fixed3", a = "adaptive"}]

[[claims]]
id = "congestion"
says = "fixed k_t = 3 at least as congested"
measure = "congestion"
expected = ">= 0"
comparisons = [["fixed3", "adaptive"]]

[[claims]]
id = "never"
measure = "entropy"
expected = "never decreases"
"""


def write_claims(d: Path, text: str = CLAIMS) -> Path:
    (d / "kt.toml").write_text(STUDY)
    p = d / "claims.toml"
    p.write_text(text)
    return p


def test_the_tiny_claims_file_compiles(tmp_path):
    st = load_study(write_claims(tmp_path))
    assert st.kind == "claims" and st.seeds == (1, 2)
    assert st.config_names == ["published+adaptive", "published+fixed3", "limited+adaptive",
                               "limited+fixed3"]
    c = {x["id"]: x for x in st.audit["claims"]}
    assert c["same-order"]["comparisons"][0]["tolerance"] == pytest.approx(0.05)
    assert c["same-order"]["comparisons"][1] == {"b": "kt:fixed3", "a": "kt:adaptive",
                                                 "expected": "within", "tolerance": 0.05}


@pytest.mark.parametrize("old,new,message", [
    ('comparisons = [["adaptive", "fixed3"]]', 'comparisons = [["adaptive", "fixed9"]]',
     "claims.adaptive-faster.comparisons[0].a: unknown configuration 'fixed9'"),
    ('measure = "travel"', 'measure = "speed"',
     "claims.adaptive-faster.measure: must be one of travel, congestion, entropy"),
    ('expected = "< 0"', 'expected = "lower"', "claims.adaptive-faster.expected: must be"),
    ('expected = ">= 0"', 'expected = 5', "claims.congestion.expected: must be"),
    ('id = "same-order"', 'id = "adaptive-faster"',
     "claims.adaptive-faster: duplicate claim id"),
    ('looks = [2, 3]', 'looks = [3, 2]', "looks[1]: must be larger"),
    ('figure = -0.1', 'figure = "big"', "claims.adaptive-faster.figure: must be a number"),
])
def test_claims_file_errors_are_one_line_naming_the_key(tmp_path, capsys, old, new, message):
    from hexbridge.cli import main

    assert old in CLAIMS
    p = write_claims(tmp_path, CLAIMS.replace(old, new, 1))
    with pytest.raises(ConfigError) as exc:
        load_study(p)
    assert str(exc.value).startswith(message) and "\n" not in str(exc.value)
    out = tmp_path / "out"
    assert main(["study", str(p), "--until-decided", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


def test_the_shipped_claims_file_is_the_publications_thirteen():
    st = load_study(ROOT / "scenarios" / "claims" / "paper.toml")
    claims = st.audit["claims"]
    assert len(claims) == 13 and st.audit["looks"] == [15, 30, 60, 120]
    assert sum(len(c["comparisons"]) for c in claims) == 1 + 1 + 1 + 3 + 1 + 1 + 4 + 7 + 7 \
        + 3 + 5 + 3


def test_the_own_curve_claims_compare_the_fitted_curve_with_the_same_runs():
    st = load_study(ROOT / "scenarios" / "claims" / "own-curve.toml")
    ids = [c["id"] for c in st.audit["claims"]]
    assert ids == ["own-vs-fixed6", "own-vs-fixed0", "own-best", "own-congestion",
                   "own-vs-paper-curve"]
    assert st.audit["looks"] == [15, 30, 60, 120]
    own, paper = (st.scenario(f"limited+{c}", 1) for c in ("adaptive-own", "adaptive"))
    assert (own.kt.mode, paper.kt.mode) == ("adaptive", "adaptive")
    assert own.kt.k_max != paper.kt.k_max and own.holding.max_in_airspace == 40
    # every configuration but the fitted curve is the paper-claims study's own scenario
    pub = load_study(ROOT / "scenarios" / "claims" / "paper.toml")
    for c in ("fixed0", "fixed6"):
        a = st.scenario(f"limited+{c}", 1).to_dict()
        b = pub.scenario(f"limited+{c}", 1).to_dict()
        a.pop("name"), b.pop("name")
        assert a == b


def test_until_decided_is_for_claims_files(tmp_path, capsys):
    from hexbridge.cli import main

    (tmp_path / "kt.toml").write_text(STUDY)
    assert main(["study", str(tmp_path / "kt.toml"), "--until-decided", "--no-progress",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--until-decided: for a claims file" in err[0]
    p = write_claims(tmp_path)
    assert main(["study", str(p), "--until-decided", "--seeds", "3", "--no-progress",
                 "--out", str(tmp_path / "o")]) == 2
    assert "give no --seeds" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# -- a tiny claims file on real SUMO ------------------------------------------------

@pytest.fixture(scope="module")
def decided(tmp_path_factory, sumo_home):
    from hexbridge.cli import main

    d = tmp_path_factory.mktemp("claims")
    p = write_claims(d)
    out = d / "out"
    rc = main(["study", str(p), "--until-decided", "--workers", "2", "--out", str(out),
               "--no-progress"])
    return out, rc


@pytest.mark.sumo
def test_until_decided_runs_the_looks_and_records_each(decided):
    out, rc = decided
    assert rc == 0
    looks = pd.read_csv(out / "report" / "looks.csv")
    at2 = looks[looks["look"] == 2]
    assert len(at2) == 4 * 2  # 4 claims x 2 forms
    stopped_early = bool((at2["verdict"] != "undecided").all())
    assert sorted(set(looks["look"])) == ([2] if stopped_early else [2, 3])
    table = pd.read_parquet(out / "study.parquet")
    assert len(table) == 4 * looks["look"].max()  # 4 run configurations x the seeds run
    for f in ("verdicts.csv", "comparisons.csv", "report.html"):
        assert (out / "report" / f).is_file()
    v = pd.read_csv(out / "report" / "verdicts.csv")
    assert len(v) == 8 and set(v["verdict"]) <= {"holds", "fails", "undecided"}
    last = looks[looks["look"] == looks["look"].max()].set_index(["claim", "form"])
    assert (v.set_index(["claim", "form"])["verdict"] == last["verdict"]).all()
    assert len(list((out / "report" / "figures").glob("claim-*.png"))) == 3


@pytest.mark.sumo
def test_the_verdicts_equal_scipy_on_the_run_tables(decided, tmp_path):
    from scipy import stats

    from hexbridge.report.claims.report import write_claims_report

    out, _rc = decided
    rep = write_claims_report(out, tmp_path / "rep")
    c = rep.comparisons.set_index(["claim", "form"])
    n = rep.seeds
    for form in ("published", "limited"):
        tt = {}
        for cfg in ("adaptive", "fixed3"):
            for s in range(1, n + 1):
                ac = pd.read_parquet(out / "runs" / f"{form}+{cfg}-s{s}" / "aircraft.parquet")
                tt[(cfg, s)] = ac.loc[ac["status"] == "arrived", "travel_s"].to_numpy(float)
        logs = np.log([tt[("adaptive", s)].mean() / tt[("fixed3", s)].mean()
                       for s in range(1, n + 1)])
        alpha = 0.05 / 1 / 2
        lo, hi = stats.t.interval(1 - alpha, n - 1, loc=logs.mean(), scale=stats.sem(logs))
        r = c.loc[("adaptive-faster", form)]
        assert r["n"] == n and r["alpha"] == pytest.approx(alpha)
        assert r["lo"] == pytest.approx(math.expm1(lo)) and r["hi"] == pytest.approx(
            math.expm1(hi))
        pooled = stats.ttest_ind(np.concatenate([tt[("adaptive", s)] for s in range(1, n + 1)]),
                                 np.concatenate([tt[("fixed3", s)] for s in range(1, n + 1)]),
                                 equal_var=False)
        assert r["pooled_welch_p"] == pytest.approx(pooled.pvalue)
    v = rep.verdicts.set_index(["claim", "form"])
    assert v.loc[[("same-order", f) for f in ("published", "limited")], "alpha"].tolist() \
        == pytest.approx([0.05 / 2 / 2] * 2)
    plan = json.loads((out / "claims.json").read_text())
    assert plan["looks"] == [2, 3]


@pytest.mark.sumo
def test_hexbridge_report_finds_a_claims_folder(decided, tmp_path, capsys):
    from hexbridge.cli import main

    out, _rc = decided
    assert main(["report", str(out), "--out", str(tmp_path / "cli")]) == 0
    text = capsys.readouterr().out
    assert "claims report:" in text and "Evaluated at" in text
    page = (tmp_path / "cli" / "report.html").read_text()
    assert page.count("<table class='verdicts'>") == 1  # looks.csv is in out/report only
    assert "gridlocked" in page and "adaptive-faster" in page
    assert main(["report", str(out), str(out)]) == 2


@pytest.mark.sumo
@pytest.mark.browser
def test_the_claims_page_in_a_browser(decided):
    from tests.browser import check_report_page

    out, _rc = decided
    assert check_report_page(out / "report" / "report.html") == []


# -- an audit that names a claims file ------------------------------------------------

AUDIT = """
name = "tiny-audit-claims"
kind = "audit"
seeds = 2
comparisons = ["kt.toml"]
claims = "claims.toml"

[variants.baseline]

[variants.limit6]
"holding.max_in_airspace" = 6
"""


def test_an_audits_claims_must_name_its_configurations(tmp_path, capsys):
    from hexbridge.cli import main

    write_claims(tmp_path)
    (tmp_path / "audit.toml").write_text(AUDIT)
    st = load_study(tmp_path / "audit.toml")
    assert [c["id"] for c in st.audit["claims"]] == ["adaptive-faster", "same-order",
                                                     "congestion", "never"]
    assert load_study(ROOT / "scenarios" / "studies" / "audit.toml").audit["claims"]
    (tmp_path / "other.toml").write_text(STUDY.replace('"kt"', '"other"').replace(
        "fixed3", "fixed4"))
    (tmp_path / "audit.toml").write_text(AUDIT.replace('["kt.toml"]', '["other.toml"]'))
    out = tmp_path / "out"
    assert main(["study", str(tmp_path / "audit.toml"), "--out", str(out),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ("claims: claims.toml: claims.adaptive-faster.comparisons[0].a: "
                              "unknown configuration 'fixed3'") in err[0], err
    assert not out.exists()
    (tmp_path / "audit.toml").write_text(AUDIT.replace('"claims.toml"', '"nope.toml"'))
    with pytest.raises(ConfigError, match=r"^claims: .*nope\.toml"):
        load_study(tmp_path / "audit.toml")


@pytest.fixture(scope="module")
def audit_with_claims(tmp_path_factory, sumo_home):
    """An audit that names a claims file, run and reported once for the tests below."""
    from hexbridge.cli import main
    from hexbridge.report.audit.report import write_audit_report

    d = tmp_path_factory.mktemp("audit_claims")
    write_claims(d)
    (d / "audit.toml").write_text(AUDIT)
    out = d / "out"
    assert main(["study", str(d / "audit.toml"), "--workers", "2", "--out", str(out),
                 "--no-progress"]) == 0
    return write_audit_report(out)


@pytest.mark.sumo
def test_the_audit_report_adds_the_verdict_table(audit_with_claims):
    rep = audit_with_claims
    v = pd.read_csv(rep.out / "audit-verdicts.csv")
    assert len(v) == 4 * 2 and set(v["form"]) == {"baseline", "limit6"}
    assert (v.loc[v["claim"] == "adaptive-faster", "alpha"] == 0.05).all()  # one look
    c = pd.read_csv(rep.out / "audit-verdict-comparisons.csv")
    assert set(c["run_b"]) <= {"baseline+adaptive", "limit6+adaptive", "baseline+fixed3",
                               "limit6+fixed3"}
    page = rep.html.read_text()
    assert "Verdicts of the claims" in page and page.count("<table class='verdicts'>") == 1


def _names(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*"))


@pytest.mark.sumo
def test_make_report_of_an_audit_or_claims_folder_writes_what_hexbridge_report_does(
        audit_with_claims, decided, tmp_path, capsys):
    """hexbridge.make_report of an audit folder is its audit report, of a claims folder
    its verdict page: the files hexbridge report writes (issue 38, item 4)."""
    import hexbridge
    from hexbridge.api import report_kind
    from hexbridge.cli import main
    from hexbridge.report.audit.report import AuditReport
    from hexbridge.report.claims.report import ClaimsReport

    audit_dir = audit_with_claims.out.parent
    claims_dir, _rc = decided
    for d, kind, cls in ((audit_dir, "audit", AuditReport), (claims_dir, "claims",
                                                             ClaimsReport)):
        assert report_kind(d) == kind
        assert main(["report", str(d), "--out", str(tmp_path / kind / "cli")]) == 0
        rep = hexbridge.make_report(d, tmp_path / kind / "api")
        assert isinstance(rep, cls)
        assert _names(tmp_path / kind / "api") == _names(tmp_path / kind / "cli")
    capsys.readouterr()


@pytest.mark.sumo
@pytest.mark.browser
def test_the_audit_report_with_verdicts_in_a_browser(audit_with_claims):
    from tests.browser import check_report_page

    assert check_report_page(audit_with_claims.html) == []


def _synthetic_folder(d: Path, travel: dict[tuple[str, int], float]) -> Path:
    """A claims folder without SUMO: the tiny file's plan, a study table that carries the
    measures (as the executor writes them), and each run's aircraft table."""
    st = load_study(write_claims(d))
    out = d / "out"
    (out / "runs").mkdir(parents=True)
    (out / "claims.json").write_text(json.dumps(st.audit))
    (out / "study.json").write_text(json.dumps({"name": st.name, "seeds": [1, 2, 3, 4]}))
    rows = []
    for c in st.config_names:
        for s in (1, 2, 3, 4):
            t = travel[(c, s)]
            status = "error" if math.isnan(t) else ("gridlock" if s == 4 else "complete")
            rows.append({"config": c, "seed": s, "status": status, "travel": t,
                         "congestion": 5.0 + s, "entropy": 10.0 + s, "entropy_final": 12.0,
                         "entropy_drops": 0.0, "entropy_max_drop": 0.0})
            rd = out / "runs" / f"{c}-s{s}"
            rd.mkdir()
            pd.DataFrame({"status": ["arrived"] * 3, "travel_s": [t - 1, t, t + 1]}).to_parquet(
                rd / "aircraft.parquet")
    pd.DataFrame(rows).to_parquet(out / "study.parquet")
    return out


def test_a_failed_run_drops_its_seed_from_the_claims_that_need_it(tmp_path):
    from scipy import stats

    from hexbridge.report.claims.evaluate import evaluate_claims

    travel = {}
    for form in ("published", "limited"):
        for s, (ad, fx) in enumerate([(90, 100), (95, 100), (80, 100), (85, 101)], start=1):
            travel[(f"{form}+adaptive", s)] = float(ad)
            travel[(f"{form}+fixed3", s)] = float(fx)
    travel[("published+fixed3", 2)] = math.nan  # failed
    out = _synthetic_folder(tmp_path, travel)
    v = evaluate_claims(out, 4).set_index(["claim", "form"])
    pub, lim = v.loc[("adaptive-faster", "published")], v.loc[("adaptive-faster", "limited")]
    assert (pub["seeds_used"], pub["seeds_dropped"]) == (3, 1)
    assert (lim["seeds_used"], lim["seeds_dropped"]) == (4, 0)
    assert pub["gridlocked"] == 2 and pub["runs"] == 7  # the failed run is not counted
    logs = np.log([90 / 100, 80 / 100, 85 / 101])
    lo, hi = stats.t.interval(1 - 0.025, 2, loc=logs.mean(), scale=stats.sem(logs))
    assert pub["lo"] == pytest.approx(math.expm1(lo)) and pub["hi"] == pytest.approx(
        math.expm1(hi))
    # the measures came from the study table: every run's entropy is 10 + seed, so the
    # per-seed ratios are 1 and the entropy claim holds (inside +-5%)
    assert v.loc[("same-order", "limited"), "verdict"] == "holds"
    assert v.loc[("never", "published"), "verdict"] == "holds"


def test_the_page_names_an_earlier_look_whose_verdict_differs():
    from hexbridge.report.claims.report import earlier_verdicts, verdict_cell

    looks = pd.DataFrame({"look": [2, 2, 3, 3], "claim": ["a", "b", "a", "b"],
                          "form": ["published"] * 4,
                          "verdict": ["undecided", "holds", "holds", "holds"]})
    assert earlier_verdicts(looks, "a", "published", 3, "holds") == [(2, "undecided")]
    assert earlier_verdicts(looks, "b", "published", 3, "holds") == []
    assert earlier_verdicts(None, "a", "published", 3, "holds") == []
    v = {"verdict": "holds", "magnitude": "", "expected": "never-decreases",
         "runs_decreasing": 0, "runs": 4, "decreasing_samples": 0, "largest_drop_bits": 0.0,
         "weighted_decreasing_samples": 0, "weighted_runs_decreasing": 0,
         "seeds_needed": "", "gridlocked": 0}
    cell = verdict_cell(v, pd.DataFrame(), [(2, "undecided")])
    assert "earlier looks differ</b>: undecided at 2 seeds" in cell
    assert "count-weighted entropy (a check of the recorder, not a verdict): 0 decreasing " \
           "samples in 0 runs" in cell
    assert "earlier looks differ" not in verdict_cell(v, pd.DataFrame())


@pytest.mark.sumo
def test_never_decreases_shows_the_count_weighted_check(decided, tmp_path):
    import shutil

    from hexbridge.report.claims.evaluate import evaluate_claims

    out, _rc = decided
    # a study table written before the column existed: read from the runs' timeseries
    old = tmp_path / "old"
    shutil.copytree(out, old)
    t = pd.read_parquet(old / "study.parquet").drop(columns=["entropy_weighted_drops"])
    t.to_parquet(old / "study.parquet")
    n = int(pd.read_csv(out / "report" / "looks.csv")["look"].max())
    v_old = evaluate_claims(old, n).set_index(["claim", "form"])
    assert v_old.loc[("never", "published"), "weighted_decreasing_samples"] == 0
    v = pd.read_csv(out / "report" / "verdicts.csv").set_index(["claim", "form"])
    r = v.loc[("never", "published")]
    assert r["weighted_decreasing_samples"] == 0 and r["weighted_runs_decreasing"] == 0
    table = pd.read_parquet(out / "study.parquet")
    assert (table["entropy_weighted_drops"] == 0).all()
    assert "count-weighted entropy" in (out / "report" / "report.html").read_text()
