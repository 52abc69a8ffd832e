"""The programs the viewer tests need, and what is missing of them.

Two markers need programs outside Python: ``gui`` (sumo-gui under an X display:
``DISPLAY``, else ``Xvfb``; the example of docs/running.md also ``xvfb-run``, marked
``@pytest.mark.gui(needs="xvfb-run")``) and ``browser`` (headless Chromium:
``chromium`` and ``chromedriver``, found on PATH or through HEXBRIDGE_CHROMIUM /
HEXBRIDGE_CHROMEDRIVER, and selenium from the ``test`` extra).
:func:`missing_for` says, in one line, which program a test lacks and how to install
it; conftest.py skips the test with that line, or fails it when
``HEXBRIDGE_REQUIRE_VIEWERS=1`` (as ``.ci/run`` sets), so CI never skips them.

The rule also lives where the viewers are used: :func:`need` is called by the browser
helpers (tests/browser.py) and the display fixture (conftest.py) before they start
anything. It fails a test that uses a viewer without carrying its marker (on every
machine, so CI sees a forgotten marker too), and skips or fails, as above, a marked
test whose program is missing. A test cannot forget the rule by forgetting the marker;
tests/test_viewers.py also reads every test's source for viewers used without their
marker.
"""

from __future__ import annotations

import importlib.util
import os
import shutil

import pytest

REQUIRE_ENV = "HEXBRIDGE_REQUIRE_VIEWERS"
XVFB_INSTALL = "sudo apt-get install xvfb"
CHROMIUM_INSTALL = "sudo apt-get install chromium chromium-driver"
SELENIUM_INSTALL = "pip install -e '.[test]'"
# every skip line starts so: the summary counts the tests skipped for want of a viewer
PREFIX = "needs a viewer:"


def required() -> bool:
    """Whether the viewer tests must run (``HEXBRIDGE_REQUIRE_VIEWERS=1``)."""
    return os.environ.get(REQUIRE_ENV, "") == "1"


def find_program(env: str | None, *names: str) -> str | None:
    """The program named by ``env`` when that variable is set (None when it names no
    executable file), else the first of ``names`` on PATH."""
    if env and os.environ.get(env):
        path = os.environ[env]
        return path if os.path.isfile(path) and os.access(path, os.X_OK) else None
    for name in names:
        found = shutil.which(name)
        if found:
            return found
    return None


def missing_display(need_xvfb_run: bool = False) -> str | None:
    """What a gui test lacks: an X display (``DISPLAY`` or ``Xvfb``), and for the
    example of docs/running.md ``xvfb-run``; None when nothing."""
    if need_xvfb_run and find_program(None, "xvfb-run") is None:
        return f"{PREFIX} xvfb-run is not installed: {XVFB_INSTALL}"
    if not os.environ.get("DISPLAY") and find_program(None, "Xvfb") is None:
        return f"{PREFIX} DISPLAY is not set and Xvfb is not installed: {XVFB_INSTALL}"
    return None


def missing_browser() -> str | None:
    """What a browser test lacks (chromium, chromedriver, selenium); None when nothing."""
    if find_program("HEXBRIDGE_CHROMIUM", "chromium", "chromium-browser") is None:
        return (f"{PREFIX} chromium is not installed (PATH or HEXBRIDGE_CHROMIUM): "
                f"{CHROMIUM_INSTALL}")
    if find_program("HEXBRIDGE_CHROMEDRIVER", "chromedriver") is None:
        return (f"{PREFIX} chromedriver is not installed (PATH or HEXBRIDGE_CHROMEDRIVER): "
                f"{CHROMIUM_INSTALL}")
    if importlib.util.find_spec("selenium") is None:
        return f"{PREFIX} selenium is not installed: {SELENIUM_INSTALL}"
    return None


def missing_for(item) -> str | None:
    """What the test ``item`` (a pytest item) lacks of its viewers; None when nothing
    or when it is neither a ``gui`` nor a ``browser`` test."""
    gui = item.get_closest_marker("gui")
    if gui is not None:
        gap = missing_display(need_xvfb_run=gui.kwargs.get("needs") == "xvfb-run")
        if gap:
            return gap
    if item.get_closest_marker("browser") is not None:
        return missing_browser()
    return None


# The test being run (set by conftest.py's autouse fixture), so that a helper can ask
# whether it carries the marker of the viewer it is about to start.
current_item = None


def need(marker: str) -> None:
    """Called by a helper before it starts a viewer (``marker`` "gui" or "browser").

    Fails the current test when it lacks ``@pytest.mark.<marker>``; skips it (one line
    naming the program and its install command) when the program is missing, or fails
    it so with ``HEXBRIDGE_REQUIRE_VIEWERS=1``."""
    item = current_item
    if item is not None and item.get_closest_marker(marker) is None:
        pytest.fail(f"{item.nodeid} uses a viewer ({marker}) but lacks "
                    f"@pytest.mark.{marker}: add the marker, so that a machine without "
                    f"the program skips it", pytrace=False)
    if marker == "gui":
        gui = item.get_closest_marker("gui") if item is not None else None
        gap = missing_display(need_xvfb_run=gui is not None
                              and gui.kwargs.get("needs") == "xvfb-run")
    else:
        gap = missing_browser()
    if gap is None:
        return
    if required():
        pytest.fail(f"{gap} ({REQUIRE_ENV}=1 requires these tests)", pytrace=False)
    pytest.skip(gap)
