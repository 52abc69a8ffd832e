"""The study kinds that compile from a file of their own, found through one registry
(hexbridge/study/kinds.py), and the study as its folder holds it read without them
(hexbridge/results/spec.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hexbridge.errors import ConfigError
from hexbridge.model.config import load_toml
from hexbridge.results.spec import dump_study, parse_study, read_study_dir
from hexbridge.study import kinds, load_study

ROOT = Path(__file__).resolve().parents[1]


def test_the_compiled_kinds_are_registered():
    assert set(kinds.kind_names()) == {"audit", "claims", "capacity", "regimes"}
    assert kinds.study_kind("comparison") is None and kinds.study_kind("calibration") is None


@pytest.mark.parametrize("path,kind", [
    ("scenarios/studies/audit.toml", "audit"),
    ("scenarios/claims/paper.toml", "claims"),
    ("scenarios/studies/capacity.toml", "capacity"),
    ("scenarios/regimes/paper.toml", "regimes"),
])
def test_a_kind_compiles_through_the_registry_and_its_resolved_form_reads_back(
        path, kind, tmp_path):
    compiled = kinds.study_kind(kind)
    assert compiled.compiles(load_toml(ROOT / path))  # the file as written
    assert not compiled.compiles({"kind": kind, "configs": {"a": {}}})  # its resolved form
    st = load_study(ROOT / path)
    assert st.kind == kind and st.configs
    (tmp_path / "study.resolved.toml").write_text(dump_study(st))
    back = read_study_dir(tmp_path)  # the reports' reader: no kind module needed
    assert back.kind == kind and back.config_names == st.config_names
    assert back.seeds == st.seeds and back.base == st.base


def test_a_kind_outside_study_kinds_cannot_register():
    bogus = kinds.StudyKind("bogus", compiles=lambda data: True, from_dict=parse_study)
    with pytest.raises(ValueError, match="bogus.*STUDY_KINDS"):
        kinds.register(bogus)
    assert kinds.study_kind("bogus") is None


def test_the_plain_parser_does_not_compile_a_kind():
    with pytest.raises(ConfigError, match="comparisons: unknown key"):
        parse_study({"kind": "audit", "comparisons": ["discounting.toml"]})
