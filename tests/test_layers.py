"""The layers of the package and the one-way arrows between them (issues 14 and 39).

The rules are import-linter contracts in pyproject.toml ([tool.importlinter]): the
layers (cli > api > report > export > study > results > sim > verify > sumo > outputs >
model | stats > errors), the forbidden arrows (only the sumo layer imports the engine;
reports, exports and the study folder reader import no study code, simulation, SUMO or
Dask; the checker no SUMO; the statistics no other layer and no pandas) and no circles in
the analysis layers. :func:`test_the_contracts_hold` runs ``lint-imports`` on the
package, and :func:`test_a_contract_catches_a_bad_import` shows that a forbidden import,
even one inside a function, breaks them. import-linter reads every import of every
module, lazy ones inside functions included.

What the contracts cannot say stays a check here: which folders are the layers and which
modules may sit flat in ``hexbridge/``; that the statistics import numpy, scipy and the
standard library only (a contract forbids named modules, it cannot allow a list); that
the CLI hides no ImportError; and, in a fresh interpreter, that importing the report or
the checker loads no engine at run time either.
"""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hexbridge"
LAYERS = ("model", "sumo", "sim", "verify", "results", "study", "stats", "report", "export",
          "cli")
STATS_ALLOWED = {"numpy", "scipy", "math", "dataclasses", "collections", "typing",
                 "__future__"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in ``path``, relative ones resolved."""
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
    return out


def _lint_imports(root: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` of the venv this test runs in, on the package under ``root``
    (its pyproject.toml's contracts)."""
    exe = Path(sys.executable).parent / "lint-imports"
    assert exe.is_file(), f"{exe}: missing; pip install -e '.[test]' installs import-linter"
    return subprocess.run([str(exe), "--no-cache", "--config", str(root / "pyproject.toml")],
                          cwd=root, env={"PATH": str(exe.parent), "PYTHONPATH": str(root)},
                          capture_output=True, text=True, timeout=300)


def test_the_contracts_hold():
    proc = _lint_imports(ROOT)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "0 broken" in proc.stdout


def test_a_contract_catches_a_bad_import(tmp_path):
    """A copy of the package with one report module that imports the run loop inside a
    function: the reports' contract and the layers break, and lint-imports says where."""
    shutil.copytree(PKG, tmp_path / "hexbridge",
                    ignore=shutil.ignore_patterns("__pycache__", "*.so", "*.pyc"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    (tmp_path / "hexbridge" / "report" / "_bad.py").write_text(
        "def f():\n    from ..sim import run  # lazy, inside a function\n\n    return run\n")
    proc = _lint_imports(tmp_path)
    assert proc.returncode == 1, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "hexbridge.report._bad -> hexbridge.sim.run (l.2)" in proc.stdout
    assert "the reports read tables and folders: no study code, simulation, SUMO or Dask " \
           "BROKEN" in proc.stdout


def test_the_layers_are_packages():
    for layer in LAYERS:
        assert (PKG / layer / "__init__.py").is_file(), layer
    flat = {p.name for p in PKG.glob("*.py")}
    assert flat <= {"__init__.py", "_version.py", "api.py", "errors.py", "outputs.py"}, flat


def test_the_statistics_import_numpy_and_scipy_only():
    """No other hexbridge layer, no pandas, no files: numpy, scipy and a few standard
    modules (the contract forbids named modules; this allows a list)."""
    hits = []
    for p in sorted((PKG / "stats").rglob("*.py")):
        hits += [f"{p.name}:{line} imports {mod}" for line, mod in _imports(p)
                 if mod.split(".")[0] not in STATS_ALLOWED
                 and not mod.startswith("hexbridge.stats")]
    assert hits == []


def test_the_cli_does_not_hide_import_errors():
    """A broken command module must fail loudly, not remove its commands."""
    hits = []
    for p in sorted((PKG / "cli").rglob("*.py")):
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ExceptHandler) and node.type is not None and \
                    "ImportError" in ast.unparse(node.type):
                hits.append(f"{p.name}:{node.lineno}")
    assert hits == []


@pytest.mark.parametrize("module,absent", [
    ("hexbridge.report", ("dask", "distributed", "libsumo", "traci", "hexbridge.sim",
                          "hexbridge.sumo", "hexbridge.study")),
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
