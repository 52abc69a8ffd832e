"""The README's test command on a machine without the viewers: the ``gui`` and
``browser`` tests are skipped with one line naming the missing program and its
install command, the summary's end counts them, and ``HEXBRIDGE_REQUIRE_VIEWERS=1``
(set by ``.ci/run``) makes them fail instead. The absence is simulated in a pytest
subprocess: no DISPLAY, a PATH without Xvfb, xvfb-run or chromium, and
HEXBRIDGE_CHROMIUM naming a file that does not exist."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SUMMARY = re.compile(r"^(\d+) tests? skipped for want of a display or browser \(gui, browser\): "
                     r"sudo apt-get install xvfb chromium chromium-driver to run them; "
                     r"HEXBRIDGE_REQUIRE_VIEWERS=1 makes them required$", re.M)


def _viewer_tests(tmp_path: Path, *, require: bool) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "HEXBRIDGE_CHROMIUM", "HEXBRIDGE_CHROMEDRIVER", "COLUMNS",
                        "HEXBRIDGE_REQUIRE_VIEWERS", "PYTEST_ADDOPTS")}
    env["PATH"] = str(Path(sys.executable).parent)  # the venv's programs only
    env["HEXBRIDGE_CHROMIUM"] = str(tmp_path / "no-such-chromium")
    if require:
        env["HEXBRIDGE_REQUIRE_VIEWERS"] = "1"
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "gui or browser",
         "tests/test_gui.py", "tests/test_browser.py"],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=600)


def _count(word: str, out: str) -> int:
    found = re.search(rf"(\d+) {word}", out.splitlines()[-1])
    return int(found.group(1)) if found else 0


def test_without_the_viewers_their_tests_are_skipped_and_counted(tmp_path):
    proc = _viewer_tests(tmp_path, require=False)
    out = proc.stdout
    assert proc.returncode == 0, out + proc.stderr
    skipped = _count("skipped", out)
    assert skipped >= 5, out  # gui and browser tests, all of them
    assert _count("passed", out) == 0 and _count("failed", out) == 0, out
    assert _count("error", out) == 0, out
    # one reason line per missing program, naming it and the install command
    assert ("needs a viewer: DISPLAY is not set and Xvfb is not installed: "
            "sudo apt-get install xvfb") in out
    assert "needs a viewer: xvfb-run is not installed: sudo apt-get install xvfb" in out
    assert ("needs a viewer: chromium is not installed (PATH or HEXBRIDGE_CHROMIUM): "
            "sudo apt-get install chromium chromium-driver") in out
    line = SUMMARY.search(out)
    assert line is not None, out
    assert int(line.group(1)) == skipped


def test_required_viewers_fail_and_say_what_to_install(tmp_path):
    proc = _viewer_tests(tmp_path, require=True)
    out = proc.stdout
    assert proc.returncode == 1, out + proc.stderr
    assert _count("skipped", out) == 0, out
    assert _count("error", out) >= 5, out  # failed in their setup, before any fixture
    assert ("DISPLAY is not set and Xvfb is not installed: sudo apt-get install xvfb "
            "(HEXBRIDGE_REQUIRE_VIEWERS=1 requires these tests)") in out
    assert ("chromium is not installed (PATH or HEXBRIDGE_CHROMIUM): sudo apt-get install "
            "chromium chromium-driver (HEXBRIDGE_REQUIRE_VIEWERS=1 requires these tests)") in out
    assert SUMMARY.search(out) is None


def test_ci_requires_the_viewers():
    text = (REPO / ".ci" / "run").read_text()
    assert "export HEXBRIDGE_REQUIRE_VIEWERS=1" in text
    assert text.index("export HEXBRIDGE_REQUIRE_VIEWERS=1") < text.index("python -m pytest -q")
