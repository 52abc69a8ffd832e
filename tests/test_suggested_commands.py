"""Every command an error message suggests runs as printed (issue 38, item 11).

Each test makes the situation of a message for real (a network of the wrong grid, a
file or folder of the wrong kind), takes the ``hexbridge ...`` command out of the one
line the CLI printed, and runs exactly that command: it must succeed. The commands that
name a placeholder (``hexbridge run SCENARIO --overrides FILE``, ``xvfb-run -a hexbridge
run ... --gui``) are templates, not commands, and are left out. The command of the
Ctrl-C message is run by tests/test_study_faults.py.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "scenarios" / "demo.toml"
COMMANDS = "netgen|run|study|report|calibrate|export|replay"

TINY_STUDY = """
name = "tiny"
seeds = 1

[base]
grid = { rings = 1 }
traffic = { kind = "batches", batch_sizes = [3], batch_times_s = [0.0] }
end = { max_time_s = 2500.0, gridlock_s = 1200.0 }

[configs.fixed3]
"kt.mode" = "fixed"
"kt.value" = 3.0
"""

TINY_CALIBRATION = """
name = "tinycal"
kind = "calibration"
seeds = 1

[base]
grid = { rings = 1 }

[base_overrides]
"traffic.duration_s" = 400.0
"traffic.warmup_s" = 100.0
"end.max_time_s" = 1500.0
"end.gridlock_s" = 600.0

[calibration]
volumes = [1]
kt_values = [0]
"""


def _cli(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    return subprocess.run([sys.executable, "-m", "hexbridge.cli", *argv], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def _error(argv: list[str], cwd: Path) -> str:
    """The one line of a command that fails with exit status 2."""
    p = _cli(argv, cwd)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, (p.returncode, p.stdout, p.stderr)
    return lines[0]


def suggested(line: str) -> list[str]:
    """The ``hexbridge COMMAND ARG ...`` commands in a line, each up to a comma,
    semicolon, closing parenthesis or the line's end; a command's first argument is an
    option or a path (``hexbridge run takes ...``, ``written by hexbridge run`` and the
    templates ``hexbridge run SCENARIO``, ``hexbridge run ... --gui`` are no commands)."""
    found = re.findall(rf"hexbridge (?:{COMMANDS}) [^,;)]*", line)
    return [c.strip() for c in found
            if re.match(r"-|\S*[/.]", c.split()[2]) and c.split()[2] != "..."]


def _run_suggested(line: str, cwd: Path, index: int = 0) -> subprocess.CompletedProcess:
    cmds = suggested(line)
    assert cmds, line
    argv = shlex.split(cmds[index])
    assert argv[0] == "hexbridge", cmds
    p = _cli(argv[1:], cwd)
    assert p.returncode == 0, (cmds[index], p.stdout, p.stderr)
    return p


def test_the_netgen_commands_of_a_run_on_another_network_run_as_printed(
        tmp_path, hexbridge_cache):
    """A demo run (2 rings) on a 3-ring --net, and on a folder without a network: the
    netgen command of each message runs, and then so does the run, on the network it
    wrote (the folder the message names)."""
    assert _cli(["netgen", "--rings", "3", "--out", "nets/r3"], tmp_path).returncode == 0
    line = _error(["run", str(DEMO), "--net", "nets/r3", "--out", "r", "--no-progress"],
                  tmp_path)
    _run_suggested(line, tmp_path)
    net = re.search(r"then give --net (\S+)$", line)
    assert net, line
    assert _cli(["run", str(DEMO), "--net", net.group(1), "--out", "r", "--no-progress"],
                tmp_path).returncode == 0
    (tmp_path / "nets" / "empty").mkdir()
    line = _error(["run", str(DEMO), "--net", "nets/empty", "--out", "r2", "--no-progress"],
                  tmp_path)
    _run_suggested(line, tmp_path)
    assert _cli(["run", str(DEMO), "--net", "nets/empty", "--out", "r2", "--no-progress"],
                tmp_path).returncode == 0


def test_the_commands_for_a_scenario_file_given_elsewhere_run_as_printed(
        tmp_path, hexbridge_cache):
    """A scenario file given to study, calibrate, report, export and replay: each says
    to run it with the same hexbridge run command, and that command runs."""
    lines = [_error(argv, tmp_path) for argv in (
        ["study", str(DEMO)], ["calibrate", str(DEMO)], ["report", str(DEMO)],
        ["export", str(DEMO), "--bluesky"], ["replay", str(DEMO)])]
    assert {suggested(x)[0] for x in lines} == {f"hexbridge run {DEMO}"}, lines
    _run_suggested(lines[0], tmp_path)
    assert (tmp_path / "runs" / "demo-s1" / "run.json").is_file()


def test_the_commands_for_a_study_and_its_folders_run_as_printed(tmp_path, hexbridge_cache):
    """A study file given to run and to calibrate says to use hexbridge study (it runs);
    the study's summary names its report command (it runs); its folder given to study,
    its report folder and its folder of runs given to report name a report command (each
    runs)."""
    study = tmp_path / "tiny.toml"
    study.write_text(TINY_STUDY)
    line = _error(["run", str(study)], tmp_path)
    assert suggested(line) == [f"hexbridge study {study}"]
    done = _run_suggested(line, tmp_path)
    assert suggested(_error(["calibrate", str(study)], tmp_path)) == [
        f"hexbridge study {study}"]
    report = [x for x in done.stdout.splitlines() if x.strip().startswith("report ")]
    assert len(report) == 1, done.stdout
    _run_suggested(report[0], tmp_path)
    sdir = tmp_path / "runs" / "studies" / "tiny"
    line = _error(["study", str(sdir)], tmp_path)
    assert line.startswith(f"hexbridge study: error: {sdir}: this is a study folder"), line
    _run_suggested(line, tmp_path)
    _run_suggested(_error(["report", str(sdir / "report")], tmp_path), tmp_path)
    _run_suggested(_error(["report", str(sdir / "runs")], tmp_path), tmp_path)


def test_the_commands_for_a_calibration_run_as_printed(tmp_path, hexbridge_cache):
    """A calibration file given to run says to use hexbridge calibrate (it runs); its
    folder given to the study report (hexbridge.report.write_report) names hexbridge
    calibrate --fit-only (it runs)."""
    from hexbridge.errors import ReportError
    from hexbridge.report import write_report

    cal = tmp_path / "tinycal.toml"
    cal.write_text(TINY_CALIBRATION)
    line = _error(["run", str(cal)], tmp_path)
    assert suggested(line) == [f"hexbridge calibrate {cal}"]
    _run_suggested(line, tmp_path)
    cdir = tmp_path / "runs" / "studies" / "tinycal"
    with pytest.raises(ReportError) as err:
        write_report([cdir])
    fit = _run_suggested(str(err.value), tmp_path)
    assert "calibration fit:" in fit.stdout
