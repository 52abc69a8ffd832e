"""The command line's errors as a newcomer meets them: one line on stderr, no usage
block, no empty progress bar before it, nothing written by a run that cannot start,
and a file or folder of the wrong kind named for what it is."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hexbridge.cli import main

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "scenarios" / "demo.toml"


def _cli(*args: str, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in (os.environ if env is None else env).items() if k != "COLUMNS"}
    return subprocess.run([sys.executable, "-m", "hexbridge.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def _one_line(capsys, argv: list[str]) -> str:
    """main(argv)'s error: exit status 2 and exactly one line on stderr (returned)."""
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's errors exit
        rc = exc.code
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize(("argv", "line"), [
    (["run", "x.toml", "--seed", "abc"],
     "hexbridge run: error: argument --seed: must be an integer >= 0, got 'abc' "
     "(see hexbridge run --help)"),
    (["study", "x.toml", "--seeds", "0"],
     "hexbridge study: error: argument --seeds: must be an integer >= 1, got 0 "
     "(see hexbridge study --help)"),
    (["study", "x.toml", "--workers", "two"],
     "hexbridge study: error: argument --workers: must be an integer >= 1, got 'two' "
     "(see hexbridge study --help)"),
    (["run"], "hexbridge run: error: the following arguments are required: scenario "
              "(see hexbridge run --help)"),
    (["frobnicate"], None),
])
def test_argument_errors_are_one_line(capsys, argv, line):
    got = _one_line(capsys, argv)
    if line is None:
        assert got.startswith("hexbridge: error: argument command: invalid choice: "
                              "'frobnicate'"), got
    else:
        assert got == line
    assert "usage:" not in got


@pytest.mark.sumo
@pytest.mark.parametrize("case", ["non-empty", "a-file", "gui-no-display"])
def test_no_empty_progress_bar_before_an_error(tmp_path, hexbridge_cache, case):
    """stderr is not a terminal here (captured): the error is the only line on it, and
    --gui without a display writes nothing at all (no folder)."""
    out = tmp_path / "out"
    env = dict(os.environ)
    args = ["run", str(DEMO), "--out", str(out)]
    if case == "non-empty":
        out.mkdir()
        (out / "notes.txt").write_text("mine")
    elif case == "a-file":
        out.write_text("a file")
    else:
        env = {k: v for k, v in env.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
        args.append("--gui")
    proc = _cli(*args, cwd=tmp_path, env=env)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hexbridge run: error: "), proc.stderr
    assert "ac/s" not in proc.stderr
    if case == "gui-no-display":
        assert "--gui needs a display" in lines[0]
        assert not out.exists()  # no config.resolved.toml, gui-settings.xml, network, run.json
    elif case == "non-empty":
        assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    else:
        assert out.read_text() == "a file"


@pytest.mark.parametrize(("argv", "line"), [
    (["run", "scenarios/studies/discounting.toml"],
     "hexbridge run: error: scenarios/studies/discounting.toml: this is a study file, not "
     "for hexbridge run: use hexbridge study scenarios/studies/discounting.toml"),
    (["run", "scenarios/studies/audit.toml"],
     "hexbridge run: error: scenarios/studies/audit.toml: this is an audit file (kind = "
     "\"audit\"), not for hexbridge run: use hexbridge study scenarios/studies/audit.toml"),
    (["run", "scenarios/claims/paper.toml"],
     "hexbridge run: error: scenarios/claims/paper.toml: this is a claims file (kind = "
     "\"claims\"), not for hexbridge run: use hexbridge study scenarios/claims/paper.toml"),
    (["run", "scenarios/studies/calibration.toml"],
     "hexbridge run: error: scenarios/studies/calibration.toml: this is a calibration study "
     "file (kind = \"calibration\"), not for hexbridge run: use hexbridge calibrate "
     "scenarios/studies/calibration.toml"),
    (["study", "scenarios/demo.toml"],
     "hexbridge study: error: scenarios/demo.toml: this is a scenario file, not for "
     "hexbridge study: use hexbridge run scenarios/demo.toml"),
    (["calibrate", "scenarios/demo.toml"],
     "hexbridge calibrate: error: scenarios/demo.toml: this is a scenario file, not for "
     "hexbridge calibrate: use hexbridge run scenarios/demo.toml"),
    (["report", "runs/papr-s1"],
     "hexbridge report: error: runs/papr-s1: no such folder (hexbridge report takes a run, "
     "study or audit folder)"),
    (["report", "scenarios/demo.toml"],
     "hexbridge report: error: scenarios/demo.toml: this is a scenario file, not a folder: "
     "run it with hexbridge run scenarios/demo.toml, then report the folder it writes"),
    (["report", "scenarios"],
     "hexbridge report: error: scenarios: not a run, study or audit folder: this is a folder "
     "that holds no hexbridge run, study or audit (no run.json, study.parquet)"),
    (["report", "sumo_net"],
     "hexbridge report: error: sumo_net: not a run, study or audit folder: this is a network "
     "folder (written by hexbridge netgen)"),
    (["export", "scenarios/paper.toml", "--bluesky"],
     "hexbridge export: error: scenarios/paper.toml: this is a scenario file, not a run "
     "folder: run it with hexbridge run scenarios/paper.toml, then give hexbridge export a "
     "run folder it writes"),
    (["replay", "scenarios/studies/discounting.toml"],
     "hexbridge replay: error: scenarios/studies/discounting.toml: this is a study file, not "
     "a run folder: run it with hexbridge study scenarios/studies/discounting.toml, then "
     "give hexbridge replay a run folder it writes"),
    (["export", "sumo_net", "--geojson"],
     "hexbridge export: error: sumo_net: this is a network folder (written by hexbridge "
     "netgen), not a run folder (hexbridge export takes a run folder, written by hexbridge "
     "run)"),
    (["replay", "runs/papr-s1"],
     "hexbridge replay: error: runs/papr-s1: no such run folder (hexbridge replay takes a "
     "run folder, written by hexbridge run)"),
    (["study", "scenarios"],
     "hexbridge study: error: scenarios: a folder, not a study file: hexbridge study takes a "
     "study file (TOML), e.g. scenarios/studies/discounting.toml"),
    (["calibrate", "sumo_net"],
     "hexbridge calibrate: error: sumo_net: a folder, not a study file: hexbridge calibrate "
     "takes a study file (TOML), e.g. scenarios/studies/discounting.toml"),
])
def test_the_wrong_kind_of_file_or_folder_says_what_it_is(capsys, monkeypatch, argv, line):
    monkeypatch.chdir(REPO)
    assert _one_line(capsys, argv) == line


def test_a_report_or_runs_folder_given_to_report_says_what_it_is(tmp_path, capsys):
    run = tmp_path / "runs" / "demo-s1"
    (run / "report").mkdir(parents=True)
    (run / "run.json").write_text("{}")
    (run / "report" / "report.html").write_text("<html></html>")
    assert _one_line(capsys, ["report", str(run / "report")]) == (
        f"hexbridge report: error: {run / 'report'}: not a run, study or audit folder: this "
        f"is a report folder; report the folder it belongs to: hexbridge report {run}")
    got = _one_line(capsys, ["report", str(tmp_path / "runs")])
    assert got == (f"hexbridge report: error: {tmp_path / 'runs'}: not a run, study or audit "
                   f"folder: this is a folder of run folders; report one of them (hexbridge "
                   f"report {run}) or the study folder it belongs to")


def test_export_without_a_flag_says_what_to_give(capsys, tmp_path):
    assert _one_line(capsys, ["export", str(tmp_path)]).startswith(
        "hexbridge export: error: say what to export: --geojson")


def test_a_claims_folder_given_to_export_replay_or_study_says_what_it_is(tmp_path, capsys):
    """A claims folder (its plan, its table, one run folder): export and replay say it
    is a claims folder and name one of its run folders; study says it is a folder, not
    a study file, and how to report it (issue 38, item 12)."""
    d = tmp_path / "claims"
    run = d / "runs" / "published+adaptive-s1"
    run.mkdir(parents=True)
    (run / "run.json").write_text("{}")
    (d / "claims.json").write_text("{}")
    (d / "study.parquet").write_bytes(b"")
    (d / "study.resolved.toml").write_text('kind = "claims"\n')
    what = "a claims folder (written by hexbridge study of a claims file)"
    for argv in (["export", str(d), "--bluesky"], ["replay", str(d)]):
        assert _one_line(capsys, argv) == (
            f"hexbridge {argv[0]}: error: {d}: this is {what}, not a run folder: give "
            f"hexbridge {argv[0]} one of its run folders, e.g. {run}")
    assert _one_line(capsys, ["study", str(d)]) == (
        f"hexbridge study: error: {d}: this is {what}, not a study file: hexbridge study "
        f"takes a study file (TOML), and the same file again continues the study; report "
        f"the folder with hexbridge report {d}")
