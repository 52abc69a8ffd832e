"""The README's test command on a machine without the viewers: the ``gui`` and
``browser`` tests are skipped with one line naming the missing program and its
install command, the summary's end counts them, and ``HEXBRIDGE_REQUIRE_VIEWERS=1``
(set by ``.ci/run``) makes them fail instead. The absence is simulated in a pytest
subprocess: no DISPLAY, a PATH without Xvfb, xvfb-run or chromium, and
HEXBRIDGE_CHROMIUM naming a file that does not exist."""

from __future__ import annotations

import ast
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


# What shows that a test uses a viewer: a name it calls (the browser helpers) or a
# fixture it takes (the display fixtures), directly or through a fixture of its module.
VIEWER_NAMES = {"check_report_page": "browser", "start_browser": "browser"}
VIEWER_FIXTURES = {"x_display": "gui", "gui_env": "gui"}


def _marks(decorators) -> set[str]:
    """The ``pytest.mark.X`` names among ``decorators`` (or a ``pytestmark`` value)."""
    out = set()
    for d in decorators:
        for node in ast.walk(d):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute) \
                    and node.value.attr == "mark":
                out.add(node.attr)
    return out


def _is_fixture(fn) -> bool:
    return any("fixture" in ast.unparse(d) for d in fn.decorator_list)


def _viewers_used(fn, fixtures: dict) -> set[str]:
    """The viewers (gui, browser) that ``fn`` uses: by the helpers it names, the display
    fixtures it takes, or a fixture of its module that uses one."""
    used = {VIEWER_NAMES[n.id] for n in ast.walk(fn)
            if isinstance(n, ast.Name) and n.id in VIEWER_NAMES}
    for arg in fn.args.args:
        if arg.arg in VIEWER_FIXTURES:
            used.add(VIEWER_FIXTURES[arg.arg])
        elif arg.arg in fixtures and fixtures[arg.arg] is not fn:
            used |= _viewers_used(fixtures[arg.arg], fixtures)
    return used


def unmarked_viewer_tests(paths) -> list[str]:
    """``file::test (viewer)`` for every test of ``paths`` that uses a viewer without its
    marker (on the test or the module's ``pytestmark``)."""
    out = []
    for path in paths:
        tree = ast.parse(Path(path).read_text(encoding="utf-8"))
        module_marks = set()
        for node in tree.body:
            if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "pytestmark"
                                                    for t in node.targets):
                module_marks |= _marks([node.value])
        fns = [n for n in tree.body if isinstance(n, ast.FunctionDef)]
        fixtures = {f.name: f for f in fns if _is_fixture(f)}
        for fn in fns:
            if not fn.name.startswith("test"):
                continue
            missing = _viewers_used(fn, fixtures) - _marks(fn.decorator_list) - module_marks
            out += [f"{Path(path).name}::{fn.name} ({m})" for m in sorted(missing)]
    return out


def test_every_test_that_uses_a_viewer_carries_its_marker():
    assert unmarked_viewer_tests(sorted((REPO / "tests").glob("test_*.py"))) == []


# the sample test files the checks below read or run: they call the browser helper
# (named once, here) without the marker, which is what the checks must catch
_PAGE = "check_report_page"
FORGOTTEN_MARKERS = (
    "import pytest\n\n"
    "@pytest.fixture\n"
    "def shown(x_display):\n    return x_display\n\n"
    f"def test_page(tmp_path):\n    from tests.browser import {_PAGE}\n"
    f"    assert {_PAGE}(tmp_path / 'a.html') == []\n\n"
    "def test_gui(shown):\n    pass\n\n"
    "@pytest.mark.browser\ndef test_marked(tmp_path):\n"
    f"    assert {_PAGE}(tmp_path) == []\n\n"
    "@pytest.mark.gui(needs='xvfb-run')\ndef test_marked_gui(gui_env):\n    pass\n")
UNMARKED_HELPER = ("def test_page(tmp_path):\n"
                   f"    from tests.browser import {_PAGE}\n"
                   f"    assert {_PAGE}(tmp_path / 'a.html') == []\n")


def test_the_marker_check_finds_a_forgotten_marker(tmp_path):
    sample = tmp_path / "test_sample.py"
    sample.write_text(FORGOTTEN_MARKERS)
    assert unmarked_viewer_tests([sample]) == ["test_sample.py::test_page (browser)",
                                               "test_sample.py::test_gui (gui)"]


def test_a_helper_fails_a_test_without_the_marker(tmp_path):
    """The rule where the viewer is used: an unmarked test that calls the browser helper
    fails on every machine (with or without chromium), naming the marker to add."""
    sample = tmp_path / "test_unmarked_helper.py"
    sample.write_text(UNMARKED_HELPER)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTEST_ADDOPTS", "COLUMNS")}
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir", str(REPO),
         "-c", str(REPO / "pyproject.toml"), "--confcutdir", str(REPO / "tests"),
         "-p", "tests.conftest", str(sample)],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "lacks @pytest.mark.browser" in proc.stdout, proc.stdout
