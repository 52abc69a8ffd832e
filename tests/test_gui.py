"""sumo-gui for real: ``hexbridge run --gui`` under an X display (a private Xvfb when
DISPLAY is not set; the ``x_display`` fixture in conftest.py) starts at once, closes
at the end, gives the libsumo run's tables, and ``--screenshot`` writes pictures of
the grid that change nothing in the run. The option checks and the stale-picture
cleanup need no display."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import sumolib

from hexbridge.model.config import load_scenario
from hexbridge.outputs import TABLES
from hexbridge.sim.run import run_scenario
from hexbridge.sumo import adapter as sumo_adapter
from hexbridge.sumo.gui import is_screenshot

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "scenarios" / "demo.toml"
FLYING = (0, 90, 200)  # the aircraft colours of hexbridge's view (hexbridge/sumo/gui.py)
HELD = (220, 0, 0)


def hexbridge_run(*args: str, cwd: Path, env: dict | None = None,
                  timeout: float = 300) -> subprocess.CompletedProcess:
    env = dict(os.environ if env is None else env)
    env.pop("COLUMNS", None)
    return subprocess.run([sys.executable, "-m", "hexbridge.cli", "run", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, env=env)


def _sumo_body(path: Path) -> str:
    """A SUMO output without its header comment (which names the binary and the time)."""
    return re.sub(r"<!--.*?-->", "", path.read_text(), count=1, flags=re.S)


def _sumo_end_s(statistics: Path) -> float:
    """The last simulated time of SUMO (statistics.xml)."""
    return float(ET.parse(statistics).getroot().find("performance").get("end"))


@pytest.fixture(scope="module")
def demo_runs(tmp_path_factory, x_display, hexbridge_cache):
    """The demo run by libsumo and by sumo-gui with a screenshot every 300 s."""
    d = tmp_path_factory.mktemp("gui")
    lib = hexbridge_run(str(DEMO), "--out", str(d / "libsumo"), "--no-progress", cwd=d)
    assert lib.returncode == 0, lib.stderr
    env = {**os.environ, "DISPLAY": x_display}
    gui = hexbridge_run(str(DEMO), "--out", str(d / "gui"), "--no-progress", "--gui",
                        "--screenshot", "--every", "300", cwd=d, env=env)
    assert gui.returncode == 0, gui.stderr
    return d / "libsumo", d / "gui", gui.stdout


@pytest.mark.gui
@pytest.mark.sumo
def test_a_gui_run_gives_the_libsumo_tables(demo_runs):
    """sumo-gui starts at once and quits at the end (the run returned), and the demo run
    in it, with screenshots, writes what the libsumo run writes."""
    lib, gui, _ = demo_runs
    a, b = (json.loads((d / "run.json").read_text()) for d in (lib, gui))
    assert a["complete"] and b["complete"]
    assert (a["status"], a["end_s"], a["arrived"]) == (b["status"], b["end_s"], b["arrived"])
    assert a["arrived"] > 10
    for t in TABLES:
        if (lib / f"{t}.parquet").is_file() or (gui / f"{t}.parquet").is_file():
            pd.testing.assert_frame_equal(pd.read_parquet(lib / f"{t}.parquet"),
                                          pd.read_parquet(gui / f"{t}.parquet"),
                                          check_exact=True, obj=t)
    for f in ("tripinfo.xml", "vehroutes.xml", "routes.rou.xml"):  # SUMO's own, too
        assert _sumo_body(lib / f) == _sumo_body(gui / f), f
    assert _sumo_end_s(lib / "statistics.xml") == _sumo_end_s(gui / "statistics.xml")


@pytest.mark.gui
@pytest.mark.sumo
def test_screenshots_are_pictures_of_the_grid(demo_runs):
    """One PNG per 300 s SUMO simulated, named by its time, in RUN_DIR/screenshots; each
    is the whole grid undistorted (the drawn lines span the network's proportions),
    drawn in more than one colour, and the aircraft are in the pictures."""
    from PIL import Image

    _, gui, stdout = demo_runs
    shots = gui / "screenshots"
    end = _sumo_end_s(gui / "statistics.xml")
    want = [f"t{t:06d}s.png" for t in range(300, int(end) + 1, 300)]
    assert len(want) >= 5
    assert sorted(p.name for p in shots.iterdir()) == want
    assert json.loads((gui / "run.json").read_text())["screenshots"]["files"] == want
    assert f"screenshots     {len(want)} in {shots}" in stdout
    net = sumolib.net.readNet(str(gui / "hex.net.xml"))
    (x0, y0, x1, y1) = net.getBoundary()
    net_aspect = (x1 - x0) / (y1 - y0)
    aircraft_px = 0
    for name in want:
        img = np.asarray(Image.open(shots / name).convert("RGB")).astype(int)
        h, w, _ = img.shape
        assert w >= 400 and h >= 300, name
        colours = np.unique((img[..., 0] << 16) | (img[..., 1] << 8) | img[..., 2])
        assert len(colours) > 2, name
        grey = (img.max(axis=2) - img.min(axis=2) < 16) & (img.max(axis=2) < 160)
        grey[int(h * 0.9):, : int(w * 0.3)] = False  # the scale bar, bottom left
        assert grey.mean() > 0.01, name  # the grid's lines
        ys, xs = np.nonzero(grey)
        aspect = (xs.max() - xs.min()) / (ys.max() - ys.min())
        assert aspect == pytest.approx(net_aspect, rel=0.08), name
        for colour in (FLYING, HELD):
            aircraft_px += int((np.abs(img - colour).sum(axis=2) < 40).sum())
    assert aircraft_px > 50


@pytest.mark.gui
@pytest.mark.sumo
def test_gui_delay_reaches_sumo_gui(gui_env, tmp_path, hexbridge_cache, monkeypatch):
    """--gui-delay MS is sumo-gui's delay between steps, and sumo-gui was told to start
    at once and quit at the end (its options read back from sumo-gui)."""
    seen: list[tuple[str, ...]] = []
    real = sumo_adapter.SumoAdapter.start

    def start(self, *args, **kwargs):
        real(self, *args, **kwargs)
        seen.append(tuple(self.api.simulation.getOption(o)
                          for o in ("delay", "start", "quit-on-end")))

    monkeypatch.setattr(sumo_adapter.SumoAdapter, "start", start)
    sc = load_scenario(DEMO, {"end.max_time_s": 60.0})
    res, _ = run_scenario(sc, tmp_path / "run", gui=True, gui_delay_ms=7)
    assert res.status == "max_time"
    # the Python API's screenshots into a folder of one's own, every 20 s
    _, out = run_scenario(sc, tmp_path / "run", gui=True, screenshots=tmp_path / "shots",
                          screenshot_every_s=20)
    assert [(float(d), s, q) for d, s, q in seen] == [(7.0, "true", "true"),
                                                     (0.0, "true", "true")]
    end = int(_sumo_end_s(out / "statistics.xml"))
    want = [f"t{t:06d}s.png" for t in range(20, end + 1, 20)]
    assert len(want) >= 2 and sorted(p.name for p in (tmp_path / "shots").iterdir()) == want
    assert not (out / "screenshots").exists()


@pytest.mark.sumo
@pytest.mark.parametrize(("args", "first"), [
    (["--screenshot"], "--screenshot: needs --gui"),
    (["--screenshot", "shots", "--every", "60"], "--screenshot: needs --gui"),
    (["--gui-delay", "100"], "--gui-delay: needs --gui"),
    (["--gui", "--every", "60"], "--every: needs --screenshot"),
    (["--gui", "--gui-delay", "-5"], "--gui-delay: must be a number of milliseconds >= 0"),
    (["--gui", "--screenshot", "--every", "0"], "--every: must be a number of seconds > 0"),
    (["--gui", "--gui-delay", "soon"], "--gui-delay: must be a number of milliseconds >= 0"),
    (["--gui", "--screenshot", "--every", "often"], "--every: must be a number of seconds"),
])
def test_gui_options_are_checked_in_one_line(args, first, tmp_path, hexbridge_cache):
    proc = hexbridge_run(str(DEMO), "--out", str(tmp_path / "out"), "--no-progress", *args,
                         cwd=tmp_path)
    err = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(err) == 1, proc.stderr
    assert first in err[0]
    assert not (tmp_path / "out").exists() and not (tmp_path / "shots").exists()


@pytest.mark.sumo
def test_screenshot_without_a_display_is_the_one_line_error(tmp_path, hexbridge_cache):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = hexbridge_run(str(DEMO), "--out", str(tmp_path / "out"), "--no-progress", "--gui",
                         "--screenshot", cwd=tmp_path, env=env, timeout=60)
    err = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(err) == 1
    assert err[0].startswith("hexbridge run: error: --gui needs a display")


@pytest.mark.sumo
def test_a_new_run_removes_the_old_screenshots(tmp_path, hexbridge_cache):
    """A run into a folder of an earlier run leaves none of its pictures (the run report
    shows what is in RUN_DIR/screenshots); other files there stay."""
    out = tmp_path / "run"
    sc = load_scenario(DEMO, {"end.max_time_s": 30.0})
    run_scenario(sc, out)
    (out / "screenshots").mkdir()
    for name in ("t000300s.png", "t000600s.png", "notes.txt"):
        (out / "screenshots" / name).write_bytes(b"x")
    assert is_screenshot("t000300s.png") and not is_screenshot("notes.txt")
    run_scenario(sc, out)
    assert [p.name for p in (out / "screenshots").iterdir()] == ["notes.txt"]
    (out / "screenshots" / "notes.txt").unlink()
    (out / "screenshots" / "t000900s.png").write_bytes(b"x")
    run_scenario(sc, out)
    assert not (out / "screenshots").exists()


@pytest.mark.gui(needs="xvfb-run")
@pytest.mark.sumo
def test_the_documented_xvfb_run_command(tmp_path, hexbridge_cache):
    """docs/running.md's `xvfb-run -a hexbridge run scenarios/demo.toml --gui --screenshot
    --every 300`, as written (xvfb-run gives it a display of its own)."""
    xvfb_run = shutil.which("xvfb-run")
    if xvfb_run is None:
        pytest.fail("the documented gui example needs xvfb-run: apt-get install xvfb (or "
                    "deselect with -m 'not gui')", pytrace=False)
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "COLUMNS")}
    hexbridge = Path(sys.executable).with_name("hexbridge")
    proc = subprocess.run([xvfb_run, "-a", str(hexbridge), "run", str(DEMO), "--gui",
                           "--screenshot", "--every", "300", "--no-progress"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    run = tmp_path / "runs" / "demo-s1"
    assert json.loads((run / "run.json").read_text())["status"] == "complete"
    assert (run / "screenshots" / "t000300s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
