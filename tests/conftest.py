"""Shared pytest fixtures for the hexbridge test suite.

* ``sumo_home``: makes sure ``SUMO_HOME`` points at the ``eclipse-sumo`` wheel
  (needed by libsumo and by the ``sumo`` binary), returns its value.
* ``hex_net``: a session-wide factory ``hex_net(rings, edge_miles)`` that runs
  the real netconvert once per parameter set into a session temp folder and
  returns that folder (holding ``hex.net.xml``, ``edges.parquet``, ...).
* ``hex_net_r5``: the default network (R = 5, s = 2.5 mi), generated once.
* ``HEXBRIDGE_CHECK_INVARIANTS=1`` is set for the whole session: every run
  checks its invariants (see ``hexbridge.verify.invariants``).
* ``hexbridge_cache``: points ``HEXBRIDGE_CACHE`` (where ``run_scenario`` and
  ``hexbridge run`` cache networks) at a session temp folder; returns it.
* The ``gui`` and ``browser`` tests need programs outside Python (tests/viewers.py):
  where one is missing they are skipped with one line naming it and its install
  command, or fail when ``HEXBRIDGE_REQUIRE_VIEWERS=1`` (``.ci/run``); the summary's
  end says how many were skipped so.

Tests that use the networks must not modify the folders they get.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests import viewers

# Every run in the test suite checks its invariants (capacity, continuity,
# conservation, optimal decisions) while running and on its tables at the end;
# CLI subprocesses inherit this.
os.environ["HEXBRIDGE_CHECK_INVARIANTS"] = "1"


@pytest.fixture(scope="session")
def sumo_home() -> str:
    import sumo

    os.environ.setdefault("SUMO_HOME", sumo.SUMO_HOME)
    return os.environ["SUMO_HOME"]


@pytest.fixture(scope="session")
def hex_net(tmp_path_factory, sumo_home):
    from hexbridge.sumo.netgen import generate_network

    cache: dict[tuple[int, float], Path] = {}

    def make(rings: int = 5, edge_miles: float = 2.5) -> Path:
        key = (int(rings), float(edge_miles))
        if key not in cache:
            out = tmp_path_factory.mktemp(f"net_r{key[0]}_s{key[1]:g}")
            generate_network(key[0], key[1], out)
            cache[key] = out
        return cache[key]

    return make


@pytest.fixture(scope="session")
def hex_net_r5(hex_net) -> Path:
    return hex_net(5, 2.5)


@pytest.fixture(scope="session")
def hexbridge_cache(tmp_path_factory, sumo_home):
    """``HEXBRIDGE_CACHE`` pointed at a session temp folder for the whole session, so
    runs (in this process and in CLI subprocesses, which inherit the environment)
    generate and cache their networks there, never in the user's cache. Restored at
    the end of the session."""
    path = tmp_path_factory.mktemp("hexbridge_cache")
    old = os.environ.get("HEXBRIDGE_CACHE")
    os.environ["HEXBRIDGE_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("HEXBRIDGE_CACHE", None)
    else:
        os.environ["HEXBRIDGE_CACHE"] = old


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    """A ``gui`` or ``browser`` test whose programs are missing is skipped (one line:
    the program and its install command) before any of its fixtures run; with
    ``HEXBRIDGE_REQUIRE_VIEWERS=1`` it fails with that line instead. The test is also
    recorded for the viewer helpers (:func:`tests.viewers.need`), which check its
    marker again where the viewer is started."""
    viewers.current_item = item
    gap = viewers.missing_for(item)
    if gap is None:
        return
    if viewers.required():
        pytest.fail(f"{gap} ({viewers.REQUIRE_ENV}=1 requires these tests)", pytrace=False)
    pytest.skip(gap)


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item, nextitem):  # noqa: ARG001
    viewers.current_item = None


def _skipped_for_viewers(terminalreporter) -> int:
    """The tests skipped for want of a viewer: their skip line starts with
    :data:`tests.viewers.PREFIX`, wherever the skip was raised (the setup hook or a
    helper)."""
    n = 0
    for rep in terminalreporter.stats.get("skipped", []):
        longrepr = getattr(rep, "longrepr", None)
        reason = longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else ""
        n += viewers.PREFIX in str(reason)
    return n


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """One line at the end (after the short summary): how many tests were skipped for
    want of a display or a browser, and how to run them."""
    yield
    n = _skipped_for_viewers(terminalreporter)
    if n:
        terminalreporter.write_line(
            f"{n} test{'s' if n != 1 else ''} skipped for want of a display or browser "
            f"(gui, browser): {viewers.XVFB_INSTALL} chromium chromium-driver to run them; "
            f"{viewers.REQUIRE_ENV}=1 makes them required")


@pytest.fixture(scope="session")
def x_display(tmp_path_factory):
    """An X display for sumo-gui: ``$DISPLAY`` when set, else a private Xvfb server
    started for the session (on a free display number, ``Xvfb -displayfd``: it writes
    the number once it accepts connections, so no waiting on a clock). A machine with
    neither fails the test and says what to install (the ``gui`` marker's check in
    :func:`pytest_runtest_setup` skips or fails such a test before it gets here)."""
    import select
    import shutil
    import subprocess

    viewers.need("gui")
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.fail(f"the gui tests need an X display and DISPLAY is not set; Xvfb is not "
                    f"installed: {viewers.XVFB_INSTALL}", pytrace=False)
    log = tmp_path_factory.mktemp("xvfb") / "xvfb.log"
    r, w = os.pipe()
    with open(log, "wb") as fh:
        proc = subprocess.Popen([xvfb, "-displayfd", str(w), "-screen", "0", "1280x1024x24",
                                 "-nolisten", "tcp"], pass_fds=(w,), stdout=fh, stderr=fh)
    os.close(w)
    number = b""
    try:
        while not number.endswith(b"\n"):  # the display number, then a newline
            ready, _, _ = select.select([r], [], [], 60.0)  # a guard against a hang only
            chunk = os.read(r, 16) if ready else b""
            if not chunk:
                break
            number += chunk
    finally:
        os.close(r)
    if not number.strip().isdigit():
        proc.kill()
        proc.wait()
        pytest.fail(f"Xvfb did not start: {log.read_text(errors='replace')[-500:]}",
                    pytrace=False)
    yield f":{number.strip().decode()}"
    proc.terminate()
    proc.wait(timeout=30)


@pytest.fixture
def gui_env(x_display, monkeypatch):
    """DISPLAY set to :func:`x_display` for one test (and its subprocesses)."""
    viewers.need("gui")
    monkeypatch.setenv("DISPLAY", x_display)
    return x_display
