"""The layers of the package and the one-way arrows between them (issue 14).

Every import of every module of ``hexbridge/`` is read from its source (relative
imports resolved, lazy imports inside functions included) and checked against the
rules below; a fresh interpreter then shows that importing the report or the
checker pulls in no engine at run time either.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "hexbridge"
ENGINE = ("libsumo", "traci", "sumolib")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in ``path``; ``from X import y`` gives
    ``X.y`` too, so that ``from hexbridge import sim`` counts as importing the layer."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
            out += [(node.lineno, f"{mod}.{a.name}") for a in node.names]
    return out


def _sources(layer: str | None = None) -> list[Path]:
    root = PKG / layer if layer else PKG
    return sorted(root.rglob("*.py"))


def _hits(layer: str, forbidden: tuple[str, ...]) -> list[str]:
    hits = []
    for p in _sources(layer):
        for line, mod in _imports(p):
            if any(mod == f or mod.startswith(f + ".") for f in forbidden):
                hits.append(f"{p.relative_to(PKG.parent)}:{line} imports {mod}")
    return hits


LAYERS = ("model", "sumo", "sim", "verify", "study", "stats", "report", "export", "cli")


def _layers(*names: str) -> tuple[str, ...]:
    return tuple(f"hexbridge.{n}" for n in names)


def test_the_layers_are_packages():
    for layer in LAYERS:
        assert (PKG / layer / "__init__.py").is_file(), layer
    flat = {p.name for p in PKG.glob("*.py")}
    assert flat <= {"__init__.py", "api.py", "errors.py", "outputs.py"}, flat


def test_the_model_imports_no_other_layer_and_no_engine():
    others = _layers(*(n for n in LAYERS if n != "model"), "outputs", "api")
    assert _hits("model", (*others, *ENGINE)) == []


def test_only_the_sumo_package_imports_the_engine():
    hits = []
    for layer in LAYERS:
        if layer != "sumo":
            hits += _hits(layer, ENGINE)
    for p in PKG.glob("*.py"):
        hits += [f"{p.name}:{line} imports {mod}" for line, mod in _imports(p)
                 if mod.split(".")[0] in ENGINE]
    assert hits == []


def test_the_report_reads_tables_and_folders_only():
    assert _hits("report", ("dask", "distributed", *_layers("sumo", "sim", "cli"),
                            "hexbridge.study.execute", *ENGINE)) == []


def test_the_exports_import_no_report():
    assert _hits("export", ("dask", "distributed", *_layers("sumo", "sim", "study", "report",
                                                            "cli"), *ENGINE)) == []


def test_the_statistics_are_pure():
    """numpy and scipy only: no other hexbridge layer, no pandas, no files."""
    hits = []
    for p in _sources("stats"):
        hits += [f"{p.name}:{line} imports {mod}" for line, mod in _imports(p)
                 if mod.split(".")[0] not in {"numpy", "scipy", "math", "dataclasses",
                                               "collections", "typing", "__future__"}
                 and not mod.startswith("hexbridge.stats")]
    assert hits == []


def test_the_run_loop_imports_no_study_report_or_cli():
    assert _hits("sim", _layers("study", "report", "cli")) == []


def test_the_checker_needs_no_engine():
    assert _hits("verify", (*_layers("sim", "sumo", "study", "report", "cli"), *ENGINE)) == []


def test_the_sumo_layer_imports_no_run_loop_or_analysis():
    assert _hits("sumo", _layers("sim", "verify", "study", "report", "cli")) == []


def test_the_cli_does_not_hide_import_errors():
    """A broken command module must fail loudly, not remove its commands."""
    hits = []
    for p in _sources("cli"):
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ExceptHandler) and node.type is not None and \
                    "ImportError" in ast.unparse(node.type):
                hits.append(f"{p.name}:{node.lineno}")
    assert hits == []


@pytest.mark.parametrize("module,absent", [
    ("hexbridge.report", ("dask", "distributed", "libsumo", "traci", "hexbridge.sim",
                          "hexbridge.sumo")),
    ("hexbridge.verify", ("dask", "distributed", "libsumo", "traci", "hexbridge.sim",
                          "hexbridge.sumo")),
    ("hexbridge.model.config", ("scipy.sparse.csgraph", "hexbridge.model.router",
                                "libsumo")),
    ("hexbridge", ("numpy", "pandas", "libsumo", "hexbridge.sim")),
])
def test_importing_a_layer_loads_no_engine(module, absent):
    code = (f"import sys, {module}\n"
            f"print(' '.join(m for m in {absent!r} if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True)
    assert proc.stdout.strip() == ""
