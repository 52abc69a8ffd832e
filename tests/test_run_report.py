"""``hexbridge report RUN_DIR``: the report of one run folder, from a real run.

The figures are checked through the numbers they draw: the animation's aircraft at the
sample times are the timeseries' counts (in the airspace, holding), the k_t spread's mean
is the timeseries' mean k_t, the holds map adds up to the holds table. The page embeds
its figures and the run folder's screenshots (a PNG made here).
"""

from __future__ import annotations

import base64
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hexbridge.errors import ReportError
from hexbridge.model.config import load_scenario
from hexbridge.report.run import figures as run_figures
from hexbridge.report.run import report as rr
from hexbridge.sim.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def gridlocked_run(tmp_path_factory, hex_net, sumo_home):
    """The demo with 40 aircraft a batch: gridlocks with aircraft holding at the end."""
    sc = load_scenario(ROOT / "scenarios" / "demo.toml",
                       {"traffic.batch_sizes": [40, 40, 40], "end.gridlock_s": 300.0}, seed=2)
    res, out = run_scenario(sc, tmp_path_factory.mktemp("run") / "demo-gl",
                            net_dir=hex_net(2, 2.5))
    assert res.status == "gridlock"
    return out


def test_never_admitted_aircraft_have_no_time_in_airspace_nor_kt(gridlocked_run):
    ac = pd.read_parquet(gridlocked_run / "aircraft.parquet")
    never = ac["entry_s"].isna()
    assert never.sum() > 0
    assert ac.loc[never, "time_in_airspace_s"].isna().all()
    assert ac.loc[never, "final_kt"].isna().all()
    assert ac.loc[~never, "time_in_airspace_s"].notna().all()
    assert ac.loc[~never, "final_kt"].notna().all()


def _samples(run):
    ts = run.tables["timeseries"].drop_duplicates("t_s", keep="last").sort_values("t_s")
    return ts, ts["t_s"].to_numpy(float)


def test_animation_positions_agree_with_the_timeseries(gridlocked_run):
    run = rr._load(gridlocked_run)
    ts, t = _samples(run)
    ids, pos, holding = rr.frame_positions(run, t)
    drawn = np.isfinite(pos[:, :, 0])
    assert (drawn.sum(axis=1) == ts["in_airspace"].to_numpy()).all()
    assert (holding.sum(axis=1) == ts["holding"].to_numpy()).all()
    assert holding[-1].sum() > 0  # aircraft stuck in a hold at the end are drawn holding
    # every drawn aircraft is inside the airspace's hexagons' bounding box
    v = run.grid.vertices.reshape(-1, 2)
    p = pos[drawn]
    assert (p[:, 0] >= v[:, 0].min() - 1e-9).all() and (p[:, 0] <= v[:, 0].max() + 1e-9).all()
    assert len(ids) == int(run.tables["aircraft"]["entry_s"].notna().sum())


def test_kt_spread_and_holds_map_agree_with_the_tables(gridlocked_run):
    run = rr._load(gridlocked_run)
    ts, t = _samples(run)
    sp = rr.kt_spread(run, t)
    m = ts["mean_kt"].to_numpy(float)
    assert (np.isfinite(sp["mean"].to_numpy()) == np.isfinite(m)).all()
    ok = np.isfinite(m)
    assert np.allclose(sp["mean"].to_numpy()[ok], m[ok], atol=1e-5)
    # aircraft that enter at T get their first k_t in step T, after the sample
    assert (sp["n"].to_numpy() <= ts["in_airspace"].to_numpy()).all()
    assert ((sp["min"] <= sp["p10"] + 1e-12) & (sp["p90"] <= sp["max"] + 1e-12))[ok].all()
    per = rr.holds_per_cell(run)
    holds = run.tables["holds"]
    assert per["holds"].sum() == len(holds)
    assert per["hold_s"].sum() == pytest.approx(float((holds["end_s"] - holds["start_s"]).sum()))


def test_report_cli_on_a_run_folder_with_screenshots(gridlocked_run, tmp_path):
    from PIL import Image

    shots = gridlocked_run / rr.SCREENSHOTS_DIR
    shots.mkdir(exist_ok=True)
    Image.new("RGB", (32, 24), (200, 30, 30)).save(shots / "step-0100.png")
    out = tmp_path / "rep"
    proc = subprocess.run([sys.executable, "-m", "hexbridge.cli", "report", str(gridlocked_run),
                           "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert f"report: {out / 'report.html'}" in proc.stdout
    page = (out / "report.html").read_text()
    figs = sorted((out / "figures").glob("*.png"))
    assert [p.stem for p in figs] == sorted([*rr.ORDER, "mfd"])
    assert "Macroscopic fundamental diagram" in page and (out / "mfd-critical.csv").is_file()
    for p in figs:
        assert p.read_bytes()[:8] == PNG_MAGIC
        assert base64.b64encode(p.read_bytes()).decode("ascii") in page  # embedded
    assert "<h2>Screenshots</h2>" in page and "step-0100.png" in page
    assert base64.b64encode((shots / "step-0100.png").read_bytes()).decode("ascii") in page
    assert "Animation" not in page and not (out / rr.ANIMATION_FILE).exists()
    # a study option on a run folder, and --animate on a folder that is no run: one line
    bad = subprocess.run([sys.executable, "-m", "hexbridge.cli", "report", str(gridlocked_run),
                          "--reference", "a"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--reference is for study folders" in bad.stderr
    bad = subprocess.run([sys.executable, "-m", "hexbridge.cli", "report", str(tmp_path),
                          "--animate"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--animate is for a run folder" in bad.stderr


def test_report_api_with_animation(gridlocked_run, tmp_path):
    from PIL import Image

    import hexbridge

    rep = hexbridge.make_report(gridlocked_run, tmp_path / "rep", animate=True, frame_s=100.0)
    assert isinstance(rep, rr.RunReport) and rep.animation is not None
    run = rr._load(gridlocked_run)
    with Image.open(rep.animation) as im:
        assert im.format == "GIF"
        assert im.n_frames == len(rr.frame_times(run.end_s, 100.0))
    page = rep.html.read_text()
    assert base64.b64encode(rep.animation.read_bytes()).decode("ascii") in page
    assert rr.frame_times(901.0)[-1] == 901.0 and len(rr.frame_times(14250.0)) <= rr.MAX_FRAMES + 1
    with pytest.raises(ReportError, match="not a run folder"):
        rr.write_run_report(tmp_path)
    assert not rr.is_run_dir(tmp_path) and rr.is_run_dir(gridlocked_run)
    # the Run of the API makes the same report
    again = hexbridge.load_run(gridlocked_run).report(tmp_path / "rep2")
    assert sorted(again.figures) == sorted([*rr.ORDER, "mfd"])
    assert pd.read_parquet(gridlocked_run / "aircraft.parquet").shape[0] == 120


def test_a_new_run_in_the_folder_removes_the_old_report(tmp_path, hex_net, sumo_home):
    from fnmatch import fnmatch

    from hexbridge.outputs import RUN_DERIVED

    sc = load_scenario(ROOT / "scenarios" / "demo.toml", {"end.max_time_s": 700.0})
    out = tmp_path / "run"
    run_scenario(sc, out, net_dir=hex_net(2, 2.5))
    rep = rr.write_run_report(out)
    written = sorted(str(p.relative_to(rep.out)) for p in rep.out.rglob("*") if p.is_file())
    patterns = dict(RUN_DERIVED)["report"]
    assert all(any(fnmatch(w, p) for p in patterns) for w in written)  # every file is known
    (rep.out / "notes.txt").write_text("mine")
    run_scenario(sc, out, net_dir=hex_net(2, 2.5))
    assert [p.name for p in rep.out.iterdir()] == ["notes.txt"]


def _drawn(monkeypatch, module):
    """The figures ``module`` saves, kept to be measured."""
    figs = []

    def keep(fig, path):
        figs.append(fig)
        return path

    monkeypatch.setattr(module, "save_figure", keep)
    return figs


def test_the_kt_legend_is_beside_the_axes(gridlocked_run, monkeypatch, tmp_path):
    """Inside the axes, the legend covered the k_t of the first hour (the paper run's
    rise between 0.55 h and 0.9 h)."""
    figs = _drawn(monkeypatch, run_figures)  # where fig_kt draws
    rr.fig_kt(rr._load(gridlocked_run), tmp_path / "kt.png")
    fig = figs[0]
    fig.canvas.draw()
    ax = fig.axes[0]
    legend, frame = ax.get_legend().get_window_extent(), ax.get_window_extent()
    assert legend.x0 >= frame.x1  # nothing of it over the plotting area
    assert legend.x1 <= fig.bbox.x1 + 1  # and inside the figure


def test_the_run_page_lists_the_scenario(gridlocked_run, tmp_path):
    page = rr.write_run_report(gridlocked_run, tmp_path / "rep").html.read_text()
    section = page[page.index("<h2>The scenario</h2>"):page.index("<h2>Figures</h2>")]
    for text in ("adaptive: k_t = k_max / (1 + exp(-(rho / slope - intercept)))",
                 "k_max = 6.024", "windowed, W = 500 s", "R_s (density range)", "50 mi",
                 "150 s, exclude-occupied, next-cell", "batches: 3 batches, 120 aircraft",
                 "gridlock after 300 s"):
        assert text in section, text
