"""No import circles inside the model, the run and the checker (hexbridge/model,
hexbridge/sim, hexbridge/verify): the graph of every import between their modules,
those only for type checking and those inside functions included, has no cycle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("hexbridge.model", "hexbridge.sim", "hexbridge.verify")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules(packages: tuple[str, ...] = PACKAGES) -> dict[str, Path]:
    found = {}
    for pkg in packages:
        for p in sorted((ROOT / pkg.replace(".", "/")).rglob("*.py")):
            found[_module_name(p)] = p
    return found


def _imported(name: str, path: Path, node: ast.Import | ast.ImportFrom) -> list[str]:
    """The absolute names an import statement of module ``name`` (file ``path``) reads:
    for ``from X import y`` both X and X.y (y may be a submodule)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    base = node.module or ""
    if node.level:
        pkg = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        pkg = pkg[:len(pkg) - (node.level - 1)]
        base = ".".join([*pkg, base] if base else pkg)
    return [base, *(f"{base}.{a.name}" for a in node.names)]


def import_graph(packages: tuple[str, ...] = PACKAGES) -> dict[str, set[str]]:
    """Module -> the modules of ``packages`` it imports (itself excluded)."""
    mods = _modules(packages)
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for name, path in mods.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                graph[name].update(t for t in _imported(name, path, node)
                                   if t in mods and t != name)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of nodes (first = last), or None."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return [*stack[stack.index(m):], m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_the_graph_sees_type_checking_and_relative_imports():
    g = import_graph()
    # a relative import in a module (controller -> loop) and one under TYPE_CHECKING
    # (loop -> clock) are both edges
    assert "hexbridge.sim.loop" in g["hexbridge.sim.controller"]
    assert "hexbridge.sim.clock" in g["hexbridge.sim.loop"]
    assert "hexbridge.model.geometry" in g["hexbridge.model.config.grid"]


@pytest.mark.parametrize("pkg", PACKAGES)
def test_no_import_cycle(pkg):
    g = import_graph()
    sub = {m: {t for t in ts if t.startswith(pkg)} for m, ts in g.items()
           if m == pkg or m.startswith(pkg + ".")}
    assert find_cycle(sub) is None


def test_no_import_cycle_across_the_three():
    assert find_cycle(import_graph()) is None


def test_no_import_cycle_in_the_whole_package():
    """Every module of hexbridge, the root package, the CLI and the analysis layers
    included (the version is named through hexbridge._version, not the root package
    whose API names load hexbridge.api)."""
    assert find_cycle(import_graph(("hexbridge",))) is None
