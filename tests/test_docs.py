"""The docs stand on their own: a reader with only the repository finds no reference
to files outside it, no traces of how the docs were written, and links that resolve.

Pure file checks: no SUMO, no simulation.
"""

from __future__ import annotations

import re
import subprocess
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# (pattern, what it is): none may appear in a tracked Markdown or scenario file
TRACES = [
    (r"SPEC(\.md)? sections?\b", "a section of a spec the repository does not have"),
    (r"\bSPEC\.md\b|SUMO_NOTES|STYLE\.md", "a file outside the repository"),
    (r"\.\./shared|/work/", "a path outside the repository"),
    (r"/tmp/", "a scratch path"),
    (r"\bthis (wave|session)\b", "when it was written, not what it is"),
    (r"\b(first|second|third|fourth|fifth) session\b", "when it was written, not what it is"),
    (r"\buntil this version\b", "version history (CHANGELOG.md)"),
    (r"worktree of|`\w+` worktree", "a working tree of the authors"),
    (r"\bcommit [0-9a-f]{7,40}\b", "a commit hash"),
]
# CHANGELOG.md is the history: the only file allowed to talk about it
HISTORY = {"CHANGELOG.md"}


def _tracked(*patterns: str) -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", *patterns], cwd=ROOT, capture_output=True,
                             text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: the files there
        out = [str(p.relative_to(ROOT)) for pat in patterns for p in ROOT.glob(pat)
               if not any(part.startswith(".") or part in ("runs", "build")
                          for part in p.relative_to(ROOT).parts)]
    return sorted({ROOT / f for f in out if (ROOT / f).is_file()})


def _docs() -> list[Path]:
    return _tracked("*.md", "**/*.md", "scenarios/*.toml", "scenarios/**/*.toml")


def test_the_docs_are_found():
    names = {p.relative_to(ROOT).as_posix() for p in _docs()}
    assert {"README.md", "docs/model.md", "docs/studies.md", "scenarios/paper.toml"} <= names


@pytest.mark.parametrize("path", _docs(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_traces_of_how_the_docs_were_written(path: Path):
    if path.name in HISTORY:
        return
    found = []
    for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        for pattern, what in TRACES:
            m = re.search(pattern, line, flags=re.IGNORECASE)
            if m:
                found.append(f"{path.relative_to(ROOT)}:{n}: {m.group(0)!r} ({what})")
    assert not found, "\n".join(found)


def github_anchor(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading: lower case, punctuation dropped
    (letters, digits, '_', '-' and spaces kept), spaces to hyphens."""
    text = re.sub(r"`|\*\*?", "", heading.strip().lower())
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)  # a link keeps its text
    kept = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in "LN")
    return kept.replace(" ", "-")


def anchors(md: Path) -> set[str]:
    """Every heading anchor of a Markdown file (repeats get -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    out = set()
    fenced = False
    for line in md.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            fenced = not fenced
        m = None if fenced else re.match(r"#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m:
            a = github_anchor(m.group(1))
            k = seen.get(a, 0)
            seen[a] = k + 1
            out.add(a if k == 0 else f"{a}-{k}")
    return out


def test_github_anchor_examples():
    assert github_anchor("8. The adaptive traffic-following factor k_t") == (
        "8-the-adaptive-traffic-following-factor-k_t")
    assert github_anchor("Run folder: `aircraft.parquet`") == "run-folder-aircraftparquet"
    assert github_anchor("[0.1.0] - 2026-12-15") == "010---2026-12-15"


LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)")


def _links(md: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", md.read_text(encoding="utf-8"), flags=re.S)
    text = re.sub(r"`[^`\n]*`", "", text)
    return [t for t in LINK.findall(text) if not re.match(r"[a-z]+:", t)]


def _markdown() -> list[str]:
    return [p.relative_to(ROOT).as_posix() for p in _tracked("*.md", "**/*.md")]


def test_the_readme_links_are_checked():
    assert "README.md" in _markdown()


@pytest.mark.parametrize("name", _markdown())
def test_links_resolve(name: str):
    md = ROOT / name
    broken = []
    for target in _links(md):
        file, _, anchor = target.partition("#")
        dest = (md.parent / file).resolve() if file else md
        if not dest.exists():
            broken.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            broken.append(f"{target}: no heading with that anchor in {dest.name}")
    assert not broken, f"{name}: " + "; ".join(broken)


def test_model_md_has_the_sections_the_docs_cite():
    """Study files and code cite docs/model.md by section number: each must exist."""
    have = anchors(ROOT / "docs" / "model.md")
    numbers = {int(a.split("-")[0]) for a in have if re.match(r"\d+-", a)}
    assert numbers >= set(range(1, 11))
    assert "extensions" in have
    cited = set()
    for p in _docs() + _tracked("hexbridge/*.py", "hexbridge/**/*.py"):
        for m in re.finditer(r"docs/model\.md,? sections? ([\d, andto]+)",
                             p.read_text(encoding="utf-8")):
            cited |= {int(n) for n in re.findall(r"\d+", m.group(1))}
    assert cited and cited <= numbers, sorted(cited - numbers)


def test_citation_cff():
    yaml = pytest.importorskip("yaml")
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0"
    for key in ("message", "title", "authors", "version", "references"):
        assert cff.get(key), key
    (paper,) = [r for r in cff["references"] if "Traffic-Following" in r["title"]]
    assert [a["family-names"] for a in paper["authors"]] == [
        "Jain", "Idris", "Clarke", "Delahaye"]
    assert paper["year"] == 2025 and "ATRDS" in paper["conference"]["name"]
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert str(cff["version"]) == project["version"]


def _api_headings() -> list[tuple[str, str]]:
    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    return re.findall(r"^## `hexbridge\.(\w+)\((.*?)\)(?: -> [^`]+)?`$", text, re.M)


def test_the_api_signatures_in_docs_api_md_are_the_functions_own():
    """Every ``## `hexbridge.f(...)` `` heading of docs/api.md is a valid Python
    signature, with the function's own parameters, kinds and defaults."""
    import ast
    import inspect

    import hexbridge

    headings = _api_headings()
    assert len(headings) >= 6
    for name, args in headings:
        try:
            tree = ast.parse(f"def {name}({args}): pass")
        except SyntaxError as exc:
            pytest.fail(f"docs/api.md: hexbridge.{name}({args}) is not a signature: {exc}")
        fn = tree.body[0].args
        doc = [(a.arg, "pos") for a in fn.posonlyargs + fn.args] + \
              [(a.arg, "kw") for a in fn.kwonlyargs]
        defaults = {a.arg: ast.literal_eval(d) for a, d in
                    zip(fn.args[len(fn.args) - len(fn.defaults):], fn.defaults,
                                       strict=True)}
        defaults.update({a.arg: ast.literal_eval(d) for a, d in
                         zip(fn.kwonlyargs, fn.kw_defaults, strict=True)
                         if d is not None})
        sig = inspect.signature(getattr(hexbridge, name))
        own = [(p.name, "kw" if p.kind is p.KEYWORD_ONLY else "pos")
               for p in sig.parameters.values()]
        assert doc == own, name
        for p in sig.parameters.values():
            if p.default is not p.empty:
                assert defaults.get(p.name, "missing") == p.default, (name, p.name)
            else:
                assert p.name not in defaults, (name, p.name)
