"""The HTML reports in a real browser (headless Chromium, tests/browser.py): every
image loaded, every table has rows, no console error, nothing wider than the viewport
at 1280 and 800 px. Adding a report page is one test calling ``check_report_page``."""

from __future__ import annotations

from pathlib import Path

import pytest

from hexbridge.report import write_report
from hexbridge.study import run_study, study_from_dict
from tests.browser import check_report_page

DEMO = Path(__file__).resolve().parents[1] / "scenarios" / "demo.toml"

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def demo_study(tmp_path_factory, sumo_home):
    """A small study of the demo scenario: adaptive against fixed k_t, 2 seeds."""
    d = tmp_path_factory.mktemp("browser") / "demo-study"
    st = study_from_dict({"name": "demo-study", "base": str(DEMO), "seeds": 2,
                          "reference": "adaptive",
                          "configs": {"adaptive": {},
                                      "fixed3": {"kt.mode": "fixed", "kt.value": 3.0}}})
    run_study(st, d, workers=2)
    return d


@pytest.mark.sumo
def test_the_study_report_in_a_browser(demo_study):
    assert check_report_page(write_report([demo_study]).html) == []


@pytest.mark.sumo
def test_the_side_by_side_report_in_a_browser(demo_study, tmp_path):
    assert check_report_page(write_report([demo_study, demo_study], out=tmp_path).html) == []


def test_the_checker_finds_what_is_wrong(tmp_path):
    """A page with a broken image, an empty table, a script error and a wide element
    fails each check: the checks can fail."""
    page = tmp_path / "bad.html"
    page.write_text("<!DOCTYPE html><html><body><img alt='broken' src='missing.png'>"
                    "<table><tr><th>head only</th></tr></table>"
                    "<div style='width:1000px'>wide</div>"
                    "<script>undefinedFunction()</script></body></html>")
    problems = check_report_page(page)
    text = "\n".join(problems)
    assert "img 0 (broken): not loaded" in text
    assert "table 0" in text and "no rows" in text
    assert "console error" in text and "undefinedFunction" in text
    assert "at 800 px: <div> 1000 px wide" in text
    assert "at 1280 px" not in text  # 1000 px fits in 1280
    ok = tmp_path / "ok.html"
    ok.write_text("<!DOCTYPE html><html><body><table><tr><td>1</td></tr></table></body></html>")
    assert check_report_page(ok) == []


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory, sumo_home):
    """One demo run folder, with a PNG in screenshots/ as the gui run would leave."""
    import hexbridge

    d = tmp_path_factory.mktemp("browser-run") / "demo-s1"
    run = hexbridge.run(str(DEMO), seed=1, out=d)
    shots = run.dir / "screenshots"
    shots.mkdir()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0, 1], [0, 1], color="tab:red")
    fig.savefig(shots / "t000300s.png")
    plt.close(fig)
    return run.dir


@pytest.mark.sumo
def test_the_run_report_in_a_browser(demo_run, tmp_path):
    from hexbridge.report.run.report import write_run_report

    rep = write_run_report(demo_run, tmp_path / "report", animate=True)
    assert check_report_page(rep.html) == []


@pytest.mark.sumo
def test_the_audit_report_in_a_browser(tmp_path, sumo_home):
    from hexbridge.cli import main
    from hexbridge.report.audit.report import write_audit_report
    from tests.test_audit import write_audit

    out = tmp_path / "out"
    assert main(["study", str(write_audit(tmp_path)), "--seeds", "2", "--workers", "2",
                 "--out", str(out), "--no-progress"]) == 0
    assert check_report_page(write_audit_report(out).html) == []


@pytest.mark.sumo
def test_the_regime_map_in_a_browser(tmp_path, sumo_home):
    from hexbridge.report.regimes import write_regimes_report
    from hexbridge.study import load_study
    from tests.test_regimes import _write_map

    st = load_study(_write_map(tmp_path / "map.toml"))
    run_study(st, tmp_path / "out", workers=2)
    assert check_report_page(write_regimes_report(tmp_path / "out").html) == []
