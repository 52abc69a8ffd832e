"""The README's "First look" section, run as written: the quickstart's run, then
``hexbridge report`` of its folder, then the page the browser line opens exists."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _section(title: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## )", text, re.S | re.M)
    assert m, f"README has no section {title!r}"
    return m.group(1)


def _bash_lines(section: str) -> list[list[str]]:
    blocks = re.findall(r"```bash\n(.*?)```", section, re.S)
    return [shlex.split(line, comments=True) for b in blocks for line in b.splitlines()
            if shlex.split(line, comments=True)]


def test_quickstart_is_two_commands():
    lines = _bash_lines(_section("Quickstart"))
    assert len(lines) == 2
    assert lines[0][-3:] == ["hexbridge", "run", "scenarios/paper.toml"]


def test_first_look_commands_work_as_written(tmp_path, hexbridge_cache):
    quick = _bash_lines(_section("Quickstart"))[0]
    run_cmd = quick[quick.index("hexbridge"):]
    look = _bash_lines(_section("First look"))
    assert [c[:2] for c in look] == [["hexbridge", "report"], ["python", "-m"]]
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    env = dict(os.environ)
    for cmd in (run_cmd, look[0]):
        proc = subprocess.run([sys.executable, "-m", "hexbridge.cli", *cmd[1:], "--no-progress"]
                              if cmd[1] == "run" else
                              [sys.executable, "-m", "hexbridge.cli", *cmd[1:]],
                              cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=900)
        assert proc.returncode == 0, (cmd, proc.stderr)
    assert look[1][:3] == ["python", "-m", "webbrowser"]
    page = tmp_path / look[1][3]
    assert page.is_file() and page.read_text().startswith("<!DOCTYPE html>")
    assert (page.parent / "figures" / "pattern.png").is_file()


def test_what_a_run_writes_names_every_file_of_a_run_folder(tmp_path, hexbridge_cache):
    """Every file a plain run writes into its folder is named in docs/running.md's "What
    a run writes" (the network by its role, "+ the network")."""
    import re

    from hexbridge.sim.run import NET_FILE

    text = (ROOT / "docs" / "running.md").read_text(encoding="utf-8")
    m = re.search(r"^## What a run writes\n(.*?)(?=^## )", text, re.S | re.M)
    assert m, "docs/running.md has no section 'What a run writes'"
    section = m.group(1)
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "hexbridge.cli", "run",
                           str(ROOT / "scenarios" / "demo.toml"), "--out", str(out),
                           "--no-progress"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in out.iterdir() if p.is_file() and p.name != NET_FILE)
    assert "sumo-errors.log" in names
    assert [n for n in names if f"`{n}`" not in section] == []


def test_the_readme_fits_on_a_few_screens():
    """At most 250 lines, none over 200 characters: the manual is docs/, not the README."""
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 250, len(lines)
    assert [n for n, ln in enumerate(lines, 1) if len(ln) > 200] == []
