"""sumo-gui for a hexbridge run: its command line, the view settings that make the
aircraft visible on a 25-mile airspace, and screenshots taken while the run goes.

sumo-gui driven by TraCI waits for the play button unless it gets ``--start``, and
stays open after the client closes unless it gets ``--quit-on-end``; both are always
given. ``--delay`` (ms per simulation step) lets a person watch the traffic move.

A screenshot requested through TraCI (``gui.screenshot``) is taken at the end of the
next simulation step, and sumo-gui finishes writing it before that step returns. The
controller advances SUMO straight to the next step that needs it, often many steps
in one call; to picture the airspace at t = S the adapter advances to the step before
S, requests the picture and goes on to where the controller asked. Splitting one
advance into two changes nothing in SUMO (it makes the same steps), so a run with
screenshots gives the same tables as one without, and as a libsumo run (tested).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

VIEW = "View #0"  # sumo-gui's first (only) view
SETTINGS_FILE = "gui-settings.xml"  # written into the run folder of a --gui run
SCREENSHOT_DIR = "screenshots"  # RUN_DIR/screenshots/: where the run report looks
DEFAULT_EVERY_S = 300.0
# the sumo-gui window of a run with screenshots: its view (the picture) is about
# 950 x 725 pixels; a picture of another size than the view would be distorted
WINDOW_PX = (960, 940)

# Aircraft are 1 m long on edges of kilometres: drawn at a constant size on screen,
# coloured by speed (blue flying, red held), on a white background. Held aircraft
# stand at the end of their edge; the yellow marks are the stops every segment carries.
SETTINGS_XML = """<?xml version="1.0" encoding="UTF-8"?>
<!-- hexbridge's sumo-gui view: sumo-gui -c run.sumocfg -g gui-settings.xml -->
<viewsettings>
    <scheme name="hexbridge">
        <background backgroundColor="white" showGrid="0"/>
        <vehicles vehicleMode="8" vehicleQuality="0" vehicle_minSize="1.00"
                  vehicle_exaggeration="3.00" vehicle_constantSize="1">
            <colorScheme name="by speed" interpolated="1">
                <entry color="220,0,0" threshold="0.00"/>
                <entry color="0,90,200" threshold="1.00"/>
            </colorScheme>
        </vehicles>
    </scheme>
</viewsettings>
"""


def write_settings(folder: Path) -> Path:
    """``folder/gui-settings.xml``, the view settings of hexbridge's sumo-gui window."""
    path = Path(folder) / SETTINGS_FILE
    path.write_text(SETTINGS_XML, encoding="utf-8")
    return path


def gui_options(settings: Path, delay_ms: float, screenshots: bool = False) -> list[str]:
    """sumo-gui's options of a run: start at once, quit at the end, ``delay_ms`` per step
    (and a window of :data:`WINDOW_PX` for screenshots)."""
    args = ["--start", "--quit-on-end", "--delay", f"{delay_ms:g}",
            "--gui-settings-file", str(settings)]
    if screenshots:
        args += ["--window-size", f"{WINDOW_PX[0]},{WINDOW_PX[1]}", "--window-pos", "0,0"]
    return args


def check_delay(delay_ms: float) -> float:
    """``delay_ms`` if it is a delay sumo-gui accepts, else ValueError (one line)."""
    if not (isinstance(delay_ms, int | float) and math.isfinite(delay_ms) and delay_ms >= 0):
        raise ValueError(f"--gui-delay: must be a number of milliseconds >= 0, got {delay_ms}")
    return float(delay_ms)


def check_every(every_s: float) -> float:
    """``every_s`` if it is a screenshot interval (seconds > 0), else ValueError."""
    if not (isinstance(every_s, int | float) and math.isfinite(every_s) and every_s > 0):
        raise ValueError(f"--every: must be a number of seconds > 0, got {every_s}")
    return float(every_s)


def is_screenshot(name: str) -> bool:
    """A file name a screenshot plan writes (``t<time>s.png``)."""
    return name.startswith("t") and name.endswith("s.png") and name[1:-5].replace(
        ".", "", 1).isdigit()


class ScreenshotPlan:
    """Screenshots of the view at t = every, 2 every, ... (rounded to whole steps) into
    ``folder``, named ``t<seconds>s.png`` (zero-padded, so names sort by time). Earlier
    screenshots in the folder are removed first, so it pictures one run only."""

    def __init__(self, folder: str | os.PathLike[str], every_s: float, step_s: float):
        every_s = check_every(every_s)
        self.folder = Path(folder)
        self.step_s = float(step_s)
        self.every_steps = max(1, round(every_s / step_s))
        self.next_step = self.every_steps
        self.whole = abs(self.every_steps * step_s - round(self.every_steps * step_s)) < 1e-9
        self.written: list[Path] = []
        self.folder.mkdir(parents=True, exist_ok=True)
        clear_screenshots(self.folder)

    def path(self, k: int) -> Path:
        t = k * self.step_s
        name = f"t{t:06.0f}s.png" if self.whole else f"t{t:09.2f}s.png"
        return self.folder / name


def clear_screenshots(folder: Path) -> None:
    """Remove the screenshots of an earlier run from ``folder`` (nothing else)."""
    if folder.is_dir():
        for p in folder.iterdir():
            if p.is_file() and is_screenshot(p.name):
                p.unlink()
