"""docs/policies.md's tutorial, as written: its files (the code blocks that start with
``# mylaw/...``) written into a folder, its commands run (the study and the claims on
two seeds)."""

from __future__ import annotations

import re
import shutil
import tomllib
from pathlib import Path

import pytest

from hexbridge.cli import main

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "policies.md"


def tutorial_files() -> dict[str, str]:
    blocks = re.findall(r"```(?:python|toml)\n(# (mylaw/[\w.]+)\n.*?)```", DOC.read_text(),
                        flags=re.S)
    return {path: text for text, path in blocks}


def test_the_tutorial_has_its_files():
    assert set(tutorial_files()) == {"mylaw/busy.py", "mylaw/demo.toml", "mylaw/study.toml",
                                     "mylaw/claims.toml"}


@pytest.mark.sumo
@pytest.mark.slow
def test_the_tutorial_runs(tmp_path, monkeypatch, capsys, hexbridge_cache):
    for rel, text in tutorial_files().items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    (tmp_path / "scenarios").mkdir()
    shutil.copy(ROOT / "scenarios" / "demo.toml", tmp_path / "scenarios" / "demo.toml")
    monkeypatch.chdir(tmp_path)
    assert main(["policies", "mylaw/busy.py:Busy"]) == 0
    out = capsys.readouterr().out
    assert "params: rho_min=0.03, k=6.0" in out
    assert "Follow traffic fully, but only where the airspace is busy." in out
    assert main(["run", "mylaw/demo.toml", "--check-invariants", "--out", "runs/busy",
                 "--no-progress"]) == 0
    resolved = tomllib.loads(Path("runs/busy/config.resolved.toml").read_text())
    assert resolved["policy"]["params"] == {"rho_min": 0.04, "k": 6.0}
    assert main(["report", "runs/busy"]) == 0
    page = next(Path("runs/busy").rglob("*.html")).read_text()
    assert "busy.py:Busy (rho_min = 0.04, k = 6.0)" in page
    assert main(["study", "mylaw/study.toml", "--workers", "2", "--seeds", "2",
                 "--no-progress"]) == 0
    assert main(["report", "runs/studies/busy"]) == 0
    assert main(["study", "mylaw/claims.toml", "--workers", "2", "--seeds", "2",
                 "--no-progress"]) == 0
    assert main(["report", "runs/studies/busy-claims"]) == 0
    assert "busy-vs-curve" in (Path("runs/studies/busy-claims") / "report" /
                               "verdicts.csv").read_text()
