"""The HTML reports in a real browser: headless Chromium (Debian's ``chromium`` and
``chromium-driver`` packages) driven by selenium.

``check_report_page(path)`` loads one HTML file and returns what is wrong with it
(an empty list when nothing is):

* every ``<img>`` has loaded, with a non-zero natural size;
* every ``<table>`` has rows (a row of data cells, not only a header);
* the browser console has no errors (a failed image or script, a JavaScript error);
* at 1280 px and 800 px wide no element is wider than the viewport and the page does
  not scroll sideways.

With ``HEXBRIDGE_SCREENSHOTS=DIR`` set, each page checked is also saved there as a
whole-page PNG at each width (``<folder>-<page>-<width>px.png``), to look at the
figures and tables as a reader sees them.

A report page is one line in a test: ``assert check_report_page(html) == []``. The
browser is found as ``chromium``/``chromium-browser`` and ``chromedriver`` on PATH
(or HEXBRIDGE_CHROMIUM / HEXBRIDGE_CHROMEDRIVER); a ``browser`` test is skipped when
one is missing (failed with ``HEXBRIDGE_REQUIRE_VIEWERS=1``; tests/viewers.py), and a
call from a test without the marker fails and says to add it. Nothing is downloaded.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests import viewers

WIDTHS = (1280, 800)
HEIGHT = 900

INSTALL = ("apt-get install chromium chromium-driver (Debian), and pip install -e "
           "'.[test]' for selenium; or deselect these tests with -m 'not browser'")


def _binary(env: str, *names: str) -> str:
    found = viewers.find_program(env, *names)
    if found is None:
        pytest.fail(f"the browser tests need {names[0]} ({env} or PATH): {INSTALL}",
                    pytrace=False)
    return found


def start_browser():
    """A headless Chromium under selenium, logging the console. A test without the
    ``browser`` marker fails here, and a marked one is skipped (or fails, with
    ``HEXBRIDGE_REQUIRE_VIEWERS=1``) when a program is missing (tests/viewers.py)."""
    viewers.need("browser")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.fail(f"the browser tests need selenium: {INSTALL}", pytrace=False)
    opts = webdriver.ChromeOptions()
    opts.binary_location = _binary("HEXBRIDGE_CHROMIUM", "chromium", "chromium-browser")
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--hide-scrollbars", f"--window-size={WIDTHS[0]},{HEIGHT}"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    service = Service(executable_path=_binary("HEXBRIDGE_CHROMEDRIVER", "chromedriver"))
    return webdriver.Chrome(options=opts, service=service)


_IMAGES = """return Array.from(document.images).map((im, i) => [i, im.alt || im.src.slice(0, 60),
    im.complete, im.naturalWidth, im.naturalHeight]);"""
_TABLES = """return Array.from(document.querySelectorAll('table')).map((t, i) =>
    [i, (t.caption ? t.caption.textContent : (t.previousElementSibling ?
         t.previousElementSibling.textContent : '')).slice(0, 60),
     Array.from(t.rows).filter(r => r.querySelector('td')).length]);"""
_TOO_WIDE = """const vw = document.documentElement.clientWidth;
const out = [];
for (const el of document.body.querySelectorAll('*')) {
  const r = el.getBoundingClientRect();
  if (r.width > vw + 0.5 || r.right > vw + 0.5) {
    const text = (el.textContent || el.getAttribute('alt') || '').trim().slice(0, 50);
    out.push([el.tagName.toLowerCase(), Math.round(r.width), Math.round(r.right), text]);
  }
}
return [vw, document.documentElement.scrollWidth, out];"""


def _wait_for_width(driver, width: int) -> None:
    """Wait until the page is laid out at the emulated width: the override reaches the
    renderer asynchronously, and on a loaded machine a check right after it can still
    see the previous width (a condition, not a clock, decides; the long timeout only
    stops a hang)."""
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(driver, 120, poll_frequency=0.05).until(
        lambda d: d.execute_script("return window.innerWidth") == width,
        f"the page never took the width {width} px")


def _screenshot(driver, page: Path, width: int, folder: Path) -> Path:
    """The whole page at ``width`` as a PNG in ``folder`` (the viewport is stretched to
    the page's height for the shot, then set back)."""
    folder.mkdir(parents=True, exist_ok=True)
    height = int(driver.execute_script("return document.documentElement.scrollHeight"))
    driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
        "width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})
    out = folder / f"{page.parent.name}-{page.stem}-{width}px.png"
    driver.save_screenshot(str(out))
    driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
        "width": width, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False})
    return out


def check_report_page(path: str | os.PathLike[str], widths=WIDTHS) -> list[str]:
    """What is wrong with the HTML page at ``path`` in a real browser (see the module
    docstring); an empty list when nothing is."""
    viewers.need("browser")
    page = Path(path).resolve()
    if not page.is_file():
        return [f"{page}: no such file"]
    problems: list[str] = []
    driver = start_browser()
    try:
        driver.get(page.as_uri())  # returns once the page and its images have loaded
        for i, alt, complete, w, h in driver.execute_script(_IMAGES):
            if not complete or not w or not h:
                problems.append(f"img {i} ({alt}): not loaded (complete={complete}, "
                                f"natural size {w} x {h})")
        for i, label, rows in driver.execute_script(_TABLES):
            if rows == 0:
                problems.append(f"table {i} (after {label.strip()!r}): no rows")
        for entry in driver.get_log("browser"):
            if entry.get("level") == "SEVERE":
                problems.append(f"console error: {entry.get('message')}")
        for width in widths:
            driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
                "width": width, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False})
            _wait_for_width(driver, width)
            vw, scroll_w, wide = driver.execute_script(_TOO_WIDE)
            if scroll_w > vw:
                problems.append(f"at {width} px: the page scrolls sideways (content "
                                f"{scroll_w} px wide in a {vw} px viewport)")
            # the outermost offenders (their children are wide because they are)
            for tag, w, right, text in wide[:5]:
                problems.append(f"at {width} px: <{tag}> {w} px wide, right edge at "
                                f"{right} px in a {vw} px viewport ({text!r})")
            if os.environ.get("HEXBRIDGE_SCREENSHOTS"):
                from selenium.common.exceptions import WebDriverException

                try:  # an aid to the eye, not a check: a shot the renderer cannot make
                    # in time (a tall page with an animation, a loaded machine) is left out
                    _screenshot(driver, page, width, Path(os.environ["HEXBRIDGE_SCREENSHOTS"]))
                except WebDriverException:
                    pass
    finally:
        driver.quit()
    return problems
