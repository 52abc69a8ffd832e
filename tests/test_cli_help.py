"""The help a newcomer reads says what the program does (issue 38, item 14): ``hexbridge``
alone prints the help, each command's help names everything the command takes or
writes, as the README and the program do, and the guard error of a script that calls
run_study outside a main guard arrives as one line."""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

from hexbridge.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def _sub(command: str) -> argparse.ArgumentParser:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command]


def _words(text: str) -> str:
    return " ".join(text.split())


def _summary(command: str) -> str:
    """The command's line in the top-level help."""
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return _words(next(a.help for a in sub._choices_actions if a.dest == command))


def test_hexbridge_alone_prints_the_help(capsys):
    assert main([]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: hexbridge")
    for command in ("netgen", "run", "study", "report", "calibrate", "export", "replay"):
        assert command in out
    p = subprocess.run([sys.executable, "-m", "hexbridge.cli"], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.startswith("usage: hexbridge") and not p.stderr


def test_export_help_names_every_flag_that_says_what_to_write(capsys):
    """The flags the error of a bare export asks for are the ones its help and its line
    in the top-level help name."""
    assert main(["export", str(ROOT)]) == 2
    err = capsys.readouterr().err
    flags = [f for f in ("--geojson", "--pattern-figure", "--bluesky", "--trajectories")
             if f in err]
    assert len(flags) == 4, err
    description = _words(_sub("export").description)
    assert all(f in description for f in flags), description
    summary = _summary("export")
    for what in ("GeoJSON", "pattern map", "BlueSky", "traffic"):
        assert what in summary, summary


def test_report_help_names_every_folder_kind_it_reports():
    """Every kind hexbridge.api.report_kind tells apart is named in report's help."""
    from hexbridge import api

    kinds = {"run": "run", "study": "study", "audit": "audit", "claims": "claims",
             "capacity": "capacity", "calibration": "calibration", "regimes": "regime"}
    assert set(kinds) == {k for k, _w in api._ALONE} | {"run", "study"}
    rp = _sub("report")
    texts = [_summary("report"), _words(rp.description),
             _words(next(a.help for a in rp._actions if a.dest == "study_dirs"))]
    for text in texts:
        for word in kinds.values():
            assert word in text, (word, text)


def test_check_invariants_help_names_every_check_run_json_lists():
    from hexbridge.sim.run import RUNTIME_CHECKS
    from hexbridge.verify.invariants import CHECKS

    text = _words(next(a.help for a in _sub("run")._actions if a.dest == "check_invariants"))
    names = [*RUNTIME_CHECKS, "teleports",
             *(c.__name__.removeprefix("check_").replace("_", " ") for c in CHECKS)]
    for name in names:
        assert name.replace("kt", "k_t") in text, (name, text)


def test_seeds_help_says_the_claims_default():
    text = _words(next(a.help for a in _sub("study")._actions if a.dest == "seeds"))
    assert "claims file's first look" in text and "study file's seeds" in text


def test_the_study_bar_rate_counts_from_the_start_of_the_study():
    """The first run's rate is one run over the time since the study started, not over
    the microseconds since the bar was made (it showed 46091.25run/s)."""
    import io

    from hexbridge.cli.study import study_bar

    started = time.time() - 20.0  # the study started 20 s ago; its first run just ended
    out = io.StringIO()
    bar = study_bar("s", total=6, done=1, started=started, file=out)
    bar.update(1)
    rate = bar.format_dict["rate"]
    bar.close()
    assert rate is not None and rate <= 1 / 20.0 + 1e-9, rate


def test_a_count_of_one_is_singular():
    from hexbridge.cli.common import plural

    assert plural(1, "seed") == "1 seed" and plural(2, "seed") == "2 seeds"
    assert plural(0, "run") == "0 runs" and plural(1, "configuration") == "1 configuration"


GUARDLESS = """import hexbridge
print("top level ran")
hexbridge.run_study({study!r}, {out!r}, workers=1)
"""


def test_the_guard_error_is_one_line(tmp_path):
    """A script that calls run_study at its top level, outside a main guard: stderr is
    the one line of the StudyError, no traceback."""
    study = tmp_path / "s.toml"
    study.write_text('name = "s"\nseeds = 1\n[base]\ngrid = { rings = 1 }\n[configs.a]\n')
    script = tmp_path / "unguarded.py"
    script.write_text(GUARDLESS.format(study=str(study), out=str(tmp_path / "out")))
    p = subprocess.run([sys.executable, str(script)], capture_output=True,
                       text=True, timeout=300, cwd=tmp_path)
    assert p.returncode == 1
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith(f"hexbridge.errors.StudyError: {script} (line 3) calls "
                               f"run_study outside"), lines
