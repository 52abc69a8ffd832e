"""Security drills (real files, real processes, no mocks).

1. No code is executed from configuration but through one door: ``kt.mode = "policy"``
   runs the traffic-following policy ``kt.policy`` names (docs/policies.md), and the
   only import of code by name is hexbridge/model/policies/loading.py's. Elsewhere the
   package has no eval/exec/pickle/yaml/__import__/import_module/exec_module/
   os.system/shell=True (checked on its source text and its syntax tree).
2. A configuration value that looks like code (``__import__('os').system('touch X')``,
   ``$(touch X)``, ...) in any field is a validation error naming the field or stays
   the same plain string; X is never created.
3. Outputs never leave the chosen output folder: names with '..', '/', absolute paths
   or NUL are rejected with a one-line error naming the field; a run's and a study's
   files are all under --out (apart from Dask's and matplotlib's scratch folders).
4. A Dask scheduler address is checked before use: a bad one is a one-line error, a
   non-zero exit, and nothing is written.
"""

from __future__ import annotations

import ast
import dataclasses
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from hexbridge.model.config import (
    SECTIONS,
    ConfigError,
    parse_override,
    scenario_from_dict,
)
from hexbridge.outputs import read_marker
from hexbridge.study import (
    check_scheduler_address,
    dump_study,
    load_study,
    run_study,
    study_from_dict,
)

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hexbridge"
SOURCES = sorted(PKG.rglob("*.py"))

TINY_BASE = {
    "grid": {"rings": 1},
    "traffic": {"kind": "batches", "batch_sizes": [3, 3], "batch_times_s": [0.0, 150.0]},
    "end": {"max_time_s": 2500.0, "gridlock_s": 1200.0},
}
TINY_STUDY = """
name = "tiny"
seeds = 1

[base]
grid = { rings = 1 }
traffic = { kind = "batches", batch_sizes = [3, 3], batch_times_s = [0.0, 150.0] }
end = { max_time_s = 2500.0, gridlock_s = 1200.0 }

[configs.a]
"""


def _payloads(target: Path) -> list[str]:
    """Values that would create ``target`` if anything evaluated or shelled them. The
    relative ones touch ``target.name`` in the current folder (the tests chdir there)."""
    rel = target.name
    return [
        f"__import__('os').system('touch {rel}')",
        f"__import__('os').system('touch {target}')",
        f"exec(\"open('{target}', 'w').close()\")",
        f"$(touch {rel})",
        f"`touch {rel}`",
        f"x; touch {rel}",
        f"x && touch {target}",
        f"{{__import__('os').system('touch {rel}')}}",  # str.format / f-string style
        "{{7*7}}",  # template style
        f"!!python/object/apply:os.system ['touch {rel}']",  # YAML style
    ]


def _one_line(msg: str) -> None:
    assert msg and "\n" not in msg and "\r" not in msg, repr(msg)


# -- 1. no code execution primitives in the package -----------------------------------

FORBIDDEN_TEXT = {
    "eval(": r"\beval\s*\(",
    "exec(": r"\bexec\s*\(",
    "__import__": r"__import__",
    "pickle": r"\b(c?pickle|dill|cloudpickle|shelve|marshal)\b",
    "yaml.load": r"\byaml\b",
    "os.system/popen": r"\bos\s*\.\s*(system|popen|exec\w*|spawn\w*)\b",
    "shell=True": r"shell\s*=\s*True",
    "import_module": r"\bimport_module\b|\brunpy\b",
    "exec_module": r"\bexec_module\b|\bspec_from_file_location\b",
}
# the one door: a policy named by kt.policy (a module or a file) is imported here, and
# only when kt.mode = "policy" (tests/test_policies.py); what it may hold is listed
POLICY_DOOR = "model/policies/loading.py"
POLICY_DOOR_HITS = {"import_module", "exec_module", "import importlib",
                    "importlib.import_module()",
                    "getattr() with a computed name on mod"}  # the class in the module
DANGEROUS_NAMES = {"eval", "exec", "compile", "__import__", "breakpoint", "input"}
DANGEROUS_MODULES = {"pickle", "cPickle", "dill", "cloudpickle", "shelve", "marshal", "yaml",
                     "runpy", "code", "codeop", "importlib"}
DANGEROUS_ATTRS = {("os", "system"), ("os", "popen"), ("os", "execv"), ("os", "execvp"),
                   ("os", "execl"), ("os", "spawnv"), ("pickle", "load"), ("pickle", "loads"),
                   ("yaml", "load"), ("yaml", "unsafe_load"), ("marshal", "loads"),
                   ("importlib", "import_module")}


def _ast_findings(source: str, name: str) -> list[str]:
    """Calls and imports that could run code chosen by a configuration."""
    out = []
    tree = ast.parse(source, name)
    for node in ast.walk(tree):
        where = f"{name}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Import | ast.ImportFrom):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""]
            out += [f"{where}: import {m}" for m in mods
                    if m.split(".")[0] in DANGEROUS_MODULES and m != "importlib.metadata"]
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        if isinstance(f, ast.Name) and f.id in DANGEROUS_NAMES:
            out.append(f"{where}: {f.id}()")
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and \
                (f.value.id, f.attr) in DANGEROUS_ATTRS:
            out.append(f"{where}: {f.value.id}.{f.attr}()")
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and \
                f.value.id == "subprocess":
            for kw in node.keywords:
                if kw.arg == "shell" and not (isinstance(kw.value, ast.Constant)
                                              and kw.value.value is False):
                    out.append(f"{where}: subprocess.{f.attr}(shell=...)")
            if node.args and isinstance(node.args[0], ast.Constant | ast.JoinedStr | ast.BinOp):
                out.append(f"{where}: subprocess.{f.attr}() with a command string")
        if isinstance(f, ast.Name) and f.id in ("getattr", "setattr") and len(node.args) >= 2:
            obj, attr = node.args[0], node.args[1]
            if not (isinstance(attr, ast.Constant) or (isinstance(obj, ast.Name)
                                                       and obj.id == "self")):
                out.append(f"{where}: {f.id}() with a computed name on {ast.unparse(obj)}")
    return out


def test_the_checks_would_find_code_execution():
    bad = ("import pickle\nimport subprocess\nx = eval(s)\nexec(s)\n__import__(m)\n"
           "os.system(c)\nsubprocess.run(c, shell=True)\nsubprocess.run(f'ls {d}')\n"
           "getattr(mod, name)\nimportlib.import_module(m)\nspec.loader.exec_module(m)\n")
    found = _ast_findings(bad, "bad.py")
    assert len(found) == 9, found
    missed = [w for w, p in FORBIDDEN_TEXT.items() if not re.search(p, bad + "yaml.load(f)")]
    assert missed == []


def test_the_package_sources_execute_no_code_from_configuration():
    assert len(SOURCES) >= 15, SOURCES  # the whole package is read
    text_hits, ast_hits = [], []
    for p in SOURCES:
        if p.relative_to(PKG).as_posix() == POLICY_DOOR:
            continue  # the policy loader: test_the_policy_loader_is_the_one_door
        src = p.read_text(encoding="utf-8")
        for what, pat in FORBIDDEN_TEXT.items():
            for m in re.finditer(pat, src):
                line = src.count("\n", 0, m.start()) + 1
                text_hits.append(f"{p.name}:{line}: {what}: {src.splitlines()[line - 1]}")
        ast_hits += _ast_findings(src, p.name)
    assert text_hits == []
    assert ast_hits == []


def test_the_policy_loader_is_the_one_door():
    """The policy loader imports what kt.policy names (import_module, a file's
    exec_module) and does nothing else the checks above forbid."""
    src = (PKG / POLICY_DOOR).read_text(encoding="utf-8")
    kinds = {what for what, pat in FORBIDDEN_TEXT.items() if re.search(pat, src)}
    kinds |= {h.split(": ", 1)[1] for h in _ast_findings(src, POLICY_DOOR)}
    kinds = {k.replace("import importlib.util", "import importlib") for k in kinds}
    assert {"import_module", "exec_module"} <= kinds, kinds  # the door is where it says
    assert kinds <= POLICY_DOOR_HITS, kinds


def test_a_policy_is_loaded_only_in_policy_mode(tmp_path, monkeypatch):
    """A kt.policy without kt.mode = "policy" is a validation error: the file it names
    is never imported (it would create X)."""
    monkeypatch.chdir(tmp_path)
    target = tmp_path / "PWNED"
    law = tmp_path / "law.py"
    law.write_text(f"open({str(target)!r}, 'w').close()\nclass Law:\n"
                   f"    def kt(self, obs):\n        return 0.0\n")
    for mode in ("fixed", "adaptive"):
        with pytest.raises(ConfigError) as err:
            scenario_from_dict({"kt": {"mode": mode, "policy": f"{law}:Law"}})
        _one_line(str(err.value))
        assert str(err.value).startswith("kt."), err.value
    assert not target.exists()


def test_external_programs_run_with_argument_lists_only():
    """netconvert and sumo are the only programs started; always as an argv list."""
    calls = []
    for p in SOURCES:
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and \
                    isinstance(node.func.value, ast.Name) and node.func.value.id == "subprocess":
                calls.append((p.relative_to(PKG).as_posix(), node.func.attr,
                              ast.unparse(node.args[0])))
    assert {c[0] for c in calls} <= {"sumo/netgen.py", "sumo/adapter.py", "sumo/rebuild.py"}, \
        calls
    assert all(a.startswith("[") or a.startswith("netconvert_command(") for _, _, a in calls), \
        calls


# -- 2. code-like values are validation errors or plain strings -----------------------

def _fields() -> list[tuple[str, str]]:
    return [(sec, f.name) for sec, cls in SECTIONS.items() for f in dataclasses.fields(cls)]


def test_every_scenario_field_is_covered():
    assert len(_fields()) == 42  # every key of every section (a new key is tested too)


@pytest.mark.parametrize("sec, name", _fields(), ids=lambda x: x)
def test_code_in_a_scenario_field_is_a_validation_error(sec, name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    target = tmp_path / "PWNED"
    for payload in _payloads(target):
        with pytest.raises(ConfigError) as err:
            scenario_from_dict({sec: {name: payload}})
        msg = str(err.value)
        _one_line(msg)
        assert msg.startswith(f"{sec}.{name}"), msg
        # the same through --set (the value is TOML, else a plain string)
        key, value = parse_override(f"{sec}.{name}={payload}")
        assert key == f"{sec}.{name}"
        with pytest.raises(ConfigError, match=re.escape(f"{sec}.{name}")):
            scenario_from_dict({sec: {name: value}})
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_code_in_the_scenario_name_stays_a_plain_string(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    target = tmp_path / "PWNED"
    for payload in _payloads(target):
        try:
            sc = scenario_from_dict({"name": payload})
        except ConfigError as exc:  # the ones with a '/' (absolute paths)
            assert "/" in payload and str(exc).startswith("name: "), exc
            _one_line(str(exc))
        else:
            assert sc.name == payload and type(sc.name) is str
            assert tomllib.loads(f"name = {_toml(payload)}")["name"] == payload
    assert not target.exists()


def _toml(s: str) -> str:
    from hexbridge.model.config import toml_value

    return toml_value(s)


STUDY_KEYS = ["name", "kind", "reference", "seeds", "base", "configs-name",
              "base_overrides-key", "base_overrides-value", "config-value", "calibration"]


@pytest.mark.parametrize("where", STUDY_KEYS)
def test_code_in_a_study_field_is_a_validation_error(where, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    target = tmp_path / "PWNED"
    for payload in _payloads(target):
        data = {"base": TINY_BASE, "configs": {"a": {}}}
        key = where
        if where in ("name", "kind", "reference", "seeds", "base"):
            data[where] = payload
        elif where == "configs-name":
            data["configs"] = {payload: {}}
            key = "configs."
        elif where == "base_overrides-key":
            data["base_overrides"] = {payload: 1}
            key = "base_overrides."
        elif where == "base_overrides-value":
            data["base_overrides"] = {"kt.mode": payload}
            key = "base_overrides.kt.mode"
        elif where == "config-value":
            data["configs"] = {"a": {"routing.view": payload}}
            key = "configs.a.routing.view"
        else:
            data = {"kind": "calibration", "base": TINY_BASE,
                    "calibration": {"volumes": [payload], "kt_values": [payload]}}
            key = "calibration.volumes[0]"
        with pytest.raises(ConfigError) as err:
            study_from_dict(data, folder=tmp_path)
        msg = str(err.value)
        _one_line(msg)
        assert msg.startswith(key), (where, msg)
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_free_text_round_trips_as_a_plain_string(tmp_path):
    """The description is free text: it is kept as typed, also through the resolved
    study file (quotes, backslashes, newlines, control characters)."""
    target = tmp_path / "PWNED"
    for payload in _payloads(target):
        for text in (payload, payload + "\n\"]\n[configs.evil]\n'''", "\t\\u0041\x00\x1b\x7f"):
            st = study_from_dict({"base": TINY_BASE, "configs": {"a": {}}, "description": text})
            assert st.description == text
            resolved = dump_study(st)
            assert tomllib.loads(resolved)["description"] == text
            assert "evil" not in tomllib.loads(resolved)["configs"]
            p = tmp_path / "resolved.toml"
            p.write_text(resolved)
            assert load_study(p).description == text
    assert not target.exists()


# -- 3. outputs stay under the chosen folder ------------------------------------------

ESCAPING_NAMES = ["..", "../x", "x/..", "a/../../b", "/tmp/evil", "/", "..\\x", "a\\b",
                  "a\x00b", "a..b", "a\nb", "."]


@pytest.mark.parametrize("bad", ESCAPING_NAMES, ids=repr)
def test_names_that_could_leave_the_folder_are_rejected(bad):
    for data, key in (
            ({"name": bad, "base": TINY_BASE, "configs": {"a": {}}}, "name: "),
            ({"base": TINY_BASE, "configs": {bad: {}}}, f"configs.{bad}: "),
            ({"base": TINY_BASE, "configs": {"a": {}}, "reference": bad}, "reference: ")):
        with pytest.raises(ConfigError) as err:
            study_from_dict(data)
        msg = str(err.value)
        _one_line(msg)
        assert msg.startswith(key) or msg.startswith(repr(key[:-2])), msg
    if bad != ".":  # "." is a fine scenario name (its run folder is "runs/.-s1")
        with pytest.raises(ConfigError) as err:
            scenario_from_dict({"name": bad})
        _one_line(str(err.value))
        assert str(err.value).startswith("name: must be a non-empty string without path")


def test_a_study_file_name_with_dots_is_no_default_name(tmp_path):
    p = tmp_path / "a..b.toml"
    p.write_text(TINY_STUDY.replace('name = "tiny"', ""))
    with pytest.raises(ConfigError, match=r"^name: must be .*got 'a\.\.b'$"):
        load_study(p)


def _env(tmp_path: Path) -> dict[str, str]:
    """The environment of a CLI subprocess with its own empty HOME and TMPDIR (to see
    what it writes there) and matplotlib's cache in a folder of its own."""
    env = dict(os.environ)
    for d in ("home", "tmp", "mpl"):
        (tmp_path / d).mkdir(exist_ok=True)
    env.update(HOME=str(tmp_path / "home"), TMPDIR=str(tmp_path / "tmp"),
               MPLCONFIGDIR=str(tmp_path / "mpl"))
    env.pop("XDG_CACHE_HOME", None)
    env.pop("HEXBRIDGE_CACHE", None)
    return env


def _cli(args: list[str], cwd: Path, env: dict[str, str] | None = None,
         timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hexbridge.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _all_files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file()}


@pytest.mark.parametrize("case", ["study-name", "config-name", "config-abs", "study-nul",
                                  "run-name-abs", "run-name-nul", "run-name-dots"])
def test_cli_rejects_escaping_names_in_one_line(case, tmp_path):
    """Real ``hexbridge study`` / ``hexbridge run``: exit 2, one line naming the field,
    nothing written (no --out folder, nothing beside the input file)."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    files = {
        "study-name": ("study", 'name = "../../escaped"\n', "name: "),
        "config-name": ("study", '[configs."../../escaped"]\n', "configs.../../escaped: "),
        "config-abs": ("study", f'[configs."{tmp_path}/escaped"]\n', f"configs.{tmp_path}/"),
        "study-nul": ("study", 'name = "a\\u0000b"\n', "name: "),
        "run-name-abs": ("run", f'name = "{tmp_path}/escaped"\n', "name: "),
        "run-name-nul": ("run", 'name = "a\\u0000b"\n', "name: "),
        "run-name-dots": ("run", 'name = ".."\n', "name: "),
    }
    cmd, line, key = files[case]
    p = cwd / "input.toml"
    if cmd == "study":
        text = TINY_STUDY.replace('name = "tiny"\n', "") if line.startswith("name") else \
            TINY_STUDY
        text = (line + text) if line.startswith("name") else text.replace("[configs.a]\n",
                                                                          line)
        p.write_text(text)
    else:
        p.write_text(line + "[grid]\nrings = 1\n")
    r = _cli([cmd, str(p), "--out", str(tmp_path / "out")] +
             (["--no-progress"] if cmd == "study" else []), cwd)
    assert r.returncode == 2, r.stdout + r.stderr
    err = r.stderr.strip().splitlines()
    assert len(err) == 1, r.stderr
    assert err[0].startswith(f"hexbridge {cmd}: error: {key}"), err[0]
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert not (tmp_path / "out").exists()
    assert not (tmp_path / "escaped").exists() and not (tmp_path.parent / "escaped").exists()
    assert sorted(x.name for x in tmp_path.iterdir()) == ["cwd"]
    assert [x.name for x in cwd.iterdir()] == ["input.toml"]


@pytest.mark.sumo
def test_a_run_writes_only_under_its_out_and_code_names_stay_strings(tmp_path, hex_net):
    """A real ``hexbridge run`` of a scenario named like code: it runs, the name is the
    plain string everywhere, and every file it writes is under --out (none in the
    working folder, in HOME, in TMPDIR, or in the network folder it reads)."""
    payload = "__import__('os').system('touch PWNED'); $(touch PWNED) `touch PWNED`"
    net = hex_net(1, 2.5)
    net_before = {p: p.stat().st_mtime_ns for p in _all_files(net)}
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    scen = tmp_path / "scen.toml"
    scen.write_text(f"name = {_toml(payload)}\n" + "[grid]\nrings = 1\n"
                    "[traffic]\nkind = \"batches\"\nbatch_sizes = [3, 3]\n"
                    "batch_times_s = [0.0, 150.0]\n[end]\nmax_time_s = 2500.0\n")
    env = _env(tmp_path)
    before = _all_files(tmp_path)
    out = tmp_path / "out"
    r = _cli(["run", str(scen), "--out", str(out), "--net", str(net), "--no-progress"], cwd,
             env)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"run {payload} seed 1:" in r.stdout
    new = _all_files(tmp_path) - before
    assert new and all(out in p.parents for p in new), sorted(map(str, new - {
        p for p in new if out in p.parents}))
    assert list(cwd.iterdir()) == [] and list((tmp_path / "home").iterdir()) == []
    assert list((tmp_path / "tmp").iterdir()) == []
    assert {p: p.stat().st_mtime_ns for p in _all_files(net)} == net_before
    assert tomllib.loads((out / "config.resolved.toml").read_text())["name"] == payload
    assert read_marker(out)["scenario"] == payload and read_marker(out)["complete"]
    assert not list(tmp_path.rglob("PWNED")) and not Path("PWNED").exists()
    # a code-like --set value is one line naming the key, and nothing is written
    r = _cli(["run", str(scen), "--set", "routing.view=__import__('os').system('touch "
              "PWNED')", "--out", str(tmp_path / "out2"), "--net", str(net)], cwd, env)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "hexbridge run: error: routing.view: must be one of windowed, decayed, none; got "
        "\"__import__('os').system('touch PWNED')\""]
    assert not (tmp_path / "out2").exists() and not list(tmp_path.rglob("PWNED"))


@pytest.mark.sumo
def test_a_study_writes_only_under_its_out(tmp_path, sumo_home):
    """A real ``hexbridge study --report`` (its own LocalCluster): every file is under
    --out except Dask's scratch folder in TMPDIR and matplotlib's cache; the run
    folders and the network they use are under STUDY_DIR; a code-like, multi-line
    description is read back as typed and HTML-escaped in the report."""
    desc = ("__import__('os').system('touch PWNED')\n<script>alert(1)</script> "
            "\"quoted\" \\ back $(touch PWNED)")
    study = tmp_path / "tiny.toml"
    study.write_text(TINY_STUDY.replace('seeds = 1', f"seeds = 2\ndescription = {_toml(desc)}"))
    assert load_study(study).description == desc
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    env = _env(tmp_path)
    before = _all_files(tmp_path)
    out = tmp_path / "out"
    r = _cli(["study", str(study), "--workers", "2", "--out", str(out), "--no-progress",
              "--report"], cwd, env)
    assert r.returncode == 0, r.stdout + r.stderr
    new = _all_files(tmp_path) - before
    scratch = {tmp_path / "tmp" / "dask-scratch-space", tmp_path / "mpl"}
    outside = {p for p in new if out not in p.parents and not scratch & set(p.parents)}
    assert outside == set(), sorted(map(str, outside))
    assert list(cwd.iterdir()) == [] and list((tmp_path / "home").iterdir()) == []
    runs = sorted((out / "runs").iterdir())
    assert [d.name for d in runs] == ["a-s1", "a-s2"]
    for d in runs:
        resolved = tomllib.loads((d / "config.resolved.toml").read_text())
        assert out.resolve() in Path(resolved["network"]["path"]).parents
        assert read_marker(d)["complete"]
    assert load_study(out / "study.resolved.toml").description == desc
    page = (out / "report" / "report.html").read_text()
    assert "<script>alert(1)</script>" not in page and "&lt;script&gt;alert(1)" in page
    assert not list(tmp_path.rglob("PWNED"))


# -- 4. scheduler addresses -----------------------------------------------------------

BAD_SCHEDULERS = [
    ("http://127.0.0.1:8786", "scheme must be one of"),
    ("https://scheduler:443", "scheme must be one of"),
    ("file:///etc/passwd", "scheme must be one of"),
    ("TCP://127.0.0.1:8786", "scheme must be one of"),
    ("udp://h:8786", "scheme must be one of"),
    ("127.0.0.1:8786", "must look like tcp://host:port"),
    ("", "must look like tcp://host:port"),
    ("tcp://127.0.0.1", "port must be"),
    ("tcp://127.0.0.1:", "port must be"),
    ("tcp://h:0", "port must be"),
    ("tcp://h:70000", "port must be"),
    ("tcp://h:65536", "port must be"),
    ("tcp://h:-1", "port must be"),
    ("tcp://h:+1", "port must be"),
    ("tcp://h:1_0", "port must be"),
    ("tcp://h:port", "port must be"),
    ("tcp://h :8786", "spaces"),
    ("tcp://h: 8786", "spaces"),
    (" tcp://127.0.0.1:8786", "spaces"),
    ("tcp://127.0.0.1:8786 ", "spaces"),
    ("tcp://127.0.0.1:8786\n", "spaces"),
    ("tcp://127.0.0.1\t:8786", "spaces"),
    ("tcp://host:22;rm -rf", "spaces"),
    ("tcp://host:22;rm", "port must be"),
    ("tcp://host:22;touch PWNED", "spaces"),
    ("tcp://$(touch PWNED):1", "spaces"),
    ("tcp://`id`:1", "host is missing or invalid"),
    ("tcp://h;id:1", "host is missing or invalid"),
    ("tcp://:8786", "host is missing"),
    ("tcp://h:8786/", "nothing else"),
    ("tcp://h:8786/path", "nothing else"),
    ("tcp://h:8786?x=1", "nothing else"),
    ("tcp://h:8786#x", "nothing else"),
    ("tcp://user@h:8786", "nothing else"),
    ("tcp://:pw@h:8786", "nothing else"),
]


@pytest.mark.parametrize("addr, message", BAD_SCHEDULERS, ids=repr)
def test_bad_scheduler_address_is_one_line_and_writes_nothing(addr, message, tmp_path,
                                                              monkeypatch, capsys):
    from hexbridge.cli import main

    monkeypatch.chdir(tmp_path)
    p = tmp_path / "s.toml"
    p.write_text(TINY_STUDY)
    with pytest.raises(ValueError, match=re.escape(message)):
        check_scheduler_address(addr)
    for cmd in ("study", "calibrate"):
        rc = main([cmd, str(p), "--scheduler", addr, "--out", str(tmp_path / "o")])
        assert rc == 2
        cap = capsys.readouterr()
        err = cap.err.strip().splitlines()
        assert len(err) == 1, cap.err
        assert err[0].startswith(f"hexbridge {cmd}: error: --scheduler {addr!r}: "), err[0]
        assert message in err[0] and cap.out == ""
    # the library checks it too, before writing anything
    with pytest.raises(ValueError, match=re.escape(message)):
        run_study(load_study(p), tmp_path / "o", scheduler=addr)
    assert [x.name for x in tmp_path.iterdir()] == ["s.toml"]  # no study folder, no runs/


@pytest.mark.parametrize("addr", ["tcp://host:22;touch PWNED", "tcp://$(touch PWNED):1",
                                  " tcp://127.0.0.1:8786", "http://127.0.0.1:8786",
                                  "tcp://127.0.0.1:0"], ids=repr)
def test_cli_bad_scheduler_in_a_real_process(addr, tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(TINY_STUDY)
    r = _cli(["study", str(p), "--scheduler", addr, "--no-progress"], tmp_path, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"hexbridge study: error: --scheduler {addr!r}")
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert [x.name for x in tmp_path.iterdir()] == ["s.toml"]  # no runs/studies/tiny
    assert not Path("PWNED").exists()


@pytest.mark.parametrize("addr", ["tcp://127.0.0.1:8786", "tls://scheduler.example:443",
                                  "ws://h:1", "wss://h:65535", "tcp://[::1]:8786",
                                  "inproc://host:1", "tcp://10.0.0.7:022"])
def test_good_scheduler_addresses_still_pass(addr):
    assert check_scheduler_address(addr) == addr
