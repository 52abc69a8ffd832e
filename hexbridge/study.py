"""Comparison studies: one base scenario, named configurations, many seeds, on Dask.

A study file (TOML) names a base scenario, the seeds and the configurations::

    name = "discounting"              # optional, default: the file's stem
    base = "../paper.toml"            # relative to the study file, or an inline [base] table
    seeds = 15                        # seeds 1..15, or an explicit list [3, 7, 11]
    reference = "adaptive"            # optional: test each configuration against this one

    [base_overrides]                  # optional, applied to the base for every configuration
    "holding.max_in_airspace" = 40

    [configs.adaptive]                # dotted keys, or nested tables ([configs.x.kt])
    "routing.view" = "windowed"

    [configs.none]
    "routing.view" = "none"

``kind = "calibration"`` studies generate their configurations from a
``[calibration]`` table (``volumes``, ``kt_values``; see :mod:`hexbridge.calibrate`).

Every (configuration, seed) is one task: it builds and validates its scenario and
calls :func:`hexbridge.simulation.run_scenario` into ``STUDY_DIR/runs/<config>-s<seed>``
with the study's one shared network. Tasks run in Dask worker processes, one at a
time per process (libsumo allows one simulation per process). A run whose
``run.json`` says complete with a final status (complete, gridlock, stalled, max_time) and
whose resolved config matches is kept when the study is run again; all others are
(re)run. A failing run is recorded (its ``run.json`` and a row of
``STUDY_DIR/study.parquet``) and never stops the others.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import re
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pandas as pd

from . import __version__
from .config import (
    ConfigError,
    Scenario,
    _toml_value,
    apply_overrides,
    load_toml,
    scenario_from_dict,
)
from .outputs import (
    FINAL_STATUSES,
    atomic_write_parquet,
    atomic_write_text,
    read_marker,
    write_marker,
)

STUDY_KINDS = ("comparison", "calibration")
OK_STATUSES = FINAL_STATUSES  # a finished run, kept on resume
STUDY_TABLE = "study.parquet"
STUDY_RESOLVED = "study.resolved.toml"
STUDY_INFO = "study.json"
RUNS_DIR = "runs"
NET_DIR = "net"
STUDY_COLUMNS = ["config", "seed", "status", "error", "wall_s", "aircraft", "arrived", "end_s",
                 "message", "reused", "code", "run_dir"]
WORKER_RETRIES = 1  # a task whose worker process dies (SUMO crash) is tried once more
SCHEDULER_SCHEMES = ("tcp", "tls", "inproc", "ws", "wss")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}$")
_TOP_KEYS = {
    "comparison": {"name", "kind", "description", "base", "base_overrides", "seeds",
                   "reference", "configs"},
    "calibration": {"name", "kind", "description", "base", "base_overrides", "seeds",
                    "calibration"},
}


class StudyError(RuntimeError):
    """A study cannot run (scheduler, network, folder); the message is one line."""


@dataclass(frozen=True)
class ConfigSpec:
    """One configuration of a study: a name and dotted-key overrides of the base."""

    name: str
    overrides: tuple[tuple[str, Any], ...] = ()

    @property
    def override_dict(self) -> dict[str, Any]:
        return dict(self.overrides)


@dataclass(frozen=True)
class CalibrationSpec:
    """Fixed-k_t sweeps at constant traffic volumes (SPEC section 9, calibration)."""

    volumes: tuple[int, ...]
    kt_values: tuple[float, ...]


@dataclass(frozen=True)
class Study:
    """A validated study: ``base`` is the scenario data every configuration starts from
    (base overrides already applied)."""

    name: str
    base: dict[str, Any] = field(hash=False)
    seeds: tuple[int, ...]
    configs: tuple[ConfigSpec, ...]
    kind: str = "comparison"
    reference: str | None = None
    description: str = ""
    calibration: CalibrationSpec | None = None
    source: str | None = None

    @property
    def config_names(self) -> list[str]:
        return [c.name for c in self.configs]

    def config(self, name: str) -> ConfigSpec:
        for c in self.configs:
            if c.name == name:
                return c
        raise KeyError(name)

    def scenario_data(self, config: str, seed: int) -> dict[str, Any]:
        """The scenario mapping of one run (not yet validated)."""
        data = apply_overrides(self.base, self.config(config).override_dict)
        data["name"] = f"{self.name}-{config}"
        data["seed"] = int(seed)
        return data

    def scenario(self, config: str, seed: int) -> Scenario:
        """The validated scenario of one run; a ConfigError names ``configs.NAME.key``."""
        try:
            return scenario_from_dict(self.scenario_data(config, seed))
        except ConfigError as exc:
            raise ConfigError(f"configs.{config}.{exc}") from None

    def with_seeds(self, n: int) -> Study:
        """The study restricted (or extended) to ``n`` seeds: the first ``n`` of its seeds,
        continued with consecutive seeds after its last one."""
        if n < 1:
            raise ConfigError(f"--seeds: must be >= 1, got {n}")
        seeds = list(self.seeds[:n])
        nxt = max(self.seeds) + 1
        while len(seeds) < n:
            seeds.append(nxt)
            nxt += 1
        return dataclasses.replace(self, seeds=tuple(seeds))


# -- loading --------------------------------------------------------------------------

def flatten_overrides(table: Mapping[str, Any], key: str) -> dict[str, Any]:
    """Dotted keys from a table that may mix ``"kt.mode" = ...`` and nested ``[x.kt]``."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{key}: must be a table of overrides, e.g. \"kt.mode\" = \"fixed\"")
    out: dict[str, Any] = {}

    def walk(tbl: Mapping[str, Any], prefix: str) -> None:
        for k, v in tbl.items():
            dotted = f"{prefix}{k}"
            if isinstance(v, Mapping):
                walk(v, dotted + ".")
            else:
                out[dotted] = v

    walk(table, "")
    for k in out:
        if k in ("name", "seed"):
            raise ConfigError(f"{key}.{k}: set by the study (its name and seeds), not allowed "
                              f"here")
    return out


def _check_name(key: str, v: Any) -> str:
    # names make folder names (runs/<config>-s<seed>, runs/studies/<name>): never '..'
    if not isinstance(v, str) or not _NAME_RE.match(v) or ".." in v:
        key = key if key.isprintable() else repr(key)  # a configuration name with a newline
        raise ConfigError(f"{key}: must be 1-64 letters, digits or _.+- (starting with a letter "
                          f"or digit, no '..'), got {v!r}")
    return v


def _seeds(v: Any) -> tuple[int, ...]:
    if isinstance(v, bool):
        raise ConfigError(f"seeds: must be a count >= 1 or a list of seeds, got {v!r}")
    if isinstance(v, int):
        if v < 1:
            raise ConfigError(f"seeds: must be a count >= 1 or a list of seeds, got {v}")
        return tuple(range(1, v + 1))
    if isinstance(v, list):
        if not v:
            raise ConfigError("seeds: must list at least one seed")
        out = []
        for k, s in enumerate(v):
            if isinstance(s, bool) or not isinstance(s, int) or s < 0:
                raise ConfigError(f"seeds[{k}]: must be an integer >= 0, got {s!r}")
            out.append(s)
        if len(set(out)) != len(out):
            dup = next(s for s in out if out.count(s) > 1)
            raise ConfigError(f"seeds: seed {dup} is listed twice")
        return tuple(out)
    raise ConfigError(f"seeds: must be a count >= 1 or a list of seeds, got {v!r}")


def _load_base(v: Any, folder: Path) -> dict[str, Any]:
    if isinstance(v, str):
        p = (folder / v) if not Path(v).is_absolute() else Path(v)
        try:
            data = load_toml(p)
        except ConfigError as exc:
            raise ConfigError(f"base: {exc}") from None
        data.setdefault("name", p.stem)
        return data
    if isinstance(v, Mapping):
        return {k: (dict(x) if isinstance(x, Mapping) else x) for k, x in v.items()}
    raise ConfigError(f"base: must be a scenario file path or a [base] table, got {v!r}")


def _calibration(v: Any) -> CalibrationSpec:
    if not isinstance(v, Mapping):
        raise ConfigError("calibration: must be a table with volumes and kt_values")
    allowed = {"volumes", "kt_values"}
    extra = sorted(set(v) - allowed)
    if extra:
        raise ConfigError(f"calibration.{extra[0]}: unknown key; allowed keys are "
                          f"{', '.join(sorted(allowed))} (durations go in [base_overrides]: "
                          f"traffic.duration_s, traffic.warmup_s, end.max_time_s)")
    for req in ("volumes", "kt_values"):
        if req not in v:
            raise ConfigError(f"calibration.{req}: missing")
    vols, kts = v["volumes"], v["kt_values"]
    if not isinstance(vols, list) or not vols:
        raise ConfigError(f"calibration.volumes: must be a non-empty list, got {vols!r}")
    if not isinstance(kts, list) or not kts:
        raise ConfigError(f"calibration.kt_values: must be a non-empty list, got {kts!r}")
    volumes = []
    for k, n in enumerate(vols):
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(f"calibration.volumes[{k}]: must be an integer >= 1, got {n!r}")
        volumes.append(n)
    values = []
    for k, x in enumerate(kts):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) \
                or x < 0:
            raise ConfigError(f"calibration.kt_values[{k}]: must be a finite number >= 0, "
                              f"got {x!r}")
        values.append(float(x))
    for nm, seq in (("volumes", volumes), ("kt_values", values)):
        if len(set(seq)) != len(seq):
            raise ConfigError(f"calibration.{nm}: values must be distinct")
    return CalibrationSpec(tuple(volumes), tuple(values))


def calibration_config_name(volume: int, kt: float) -> str:
    return f"n{volume:02d}-kt{kt:g}"


def calibration_configs(cal: CalibrationSpec) -> tuple[ConfigSpec, ...]:
    """One configuration per (volume, fixed k_t): constant traffic of that volume."""
    out = []
    for n in cal.volumes:
        for k in cal.kt_values:
            out.append(ConfigSpec(calibration_config_name(n, k), (
                ("traffic.kind", "constant"), ("traffic.volume", n),
                ("kt.mode", "fixed"), ("kt.value", float(k)))))
    return tuple(out)


def study_from_dict(data: Mapping[str, Any], folder: str | Path = ".",
                    default_name: str = "study", source: str | None = None) -> Study:
    """Build and validate a study from a parsed TOML mapping. Relative ``base`` paths are
    resolved against ``folder``. Every configuration's scenario is validated (seed 1)."""
    if not isinstance(data, Mapping):
        raise ConfigError("study: must be a table")
    kind = data.get("kind", "comparison")
    if kind not in STUDY_KINDS:
        raise ConfigError(f"kind: must be one of {', '.join(STUDY_KINDS)}; got {kind!r}")
    allowed = _TOP_KEYS[kind]
    extra = sorted(set(data) - allowed)
    if extra:
        raise ConfigError(f"{extra[0]}: unknown key for a {kind} study; allowed keys are "
                          f"{', '.join(sorted(allowed))}")
    name = _check_name("name", data.get("name", default_name))
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise ConfigError(f"description: must be a string, got {desc!r}")
    if "base" not in data:
        raise ConfigError("base: missing; give a scenario file (base = \"../paper.toml\") or "
                          "a [base] table")
    base = _load_base(data["base"], Path(folder))
    base_over = flatten_overrides(data.get("base_overrides", {}), "base_overrides")
    try:
        base = apply_overrides(base, base_over)
    except ConfigError as exc:
        raise ConfigError(f"base_overrides.{exc}") from None
    base.pop("seed", None)
    try:
        base = scenario_from_dict({**base, "seed": 1}).to_dict()
    except ConfigError as exc:
        where = "base_overrides" if str(exc).split(":", 1)[0] in base_over else "base"
        raise ConfigError(f"{where}.{exc}") from None
    base.pop("seed", None)
    seeds = _seeds(data.get("seeds", 1))
    cal = None
    if kind == "calibration":
        if "calibration" not in data:
            raise ConfigError("calibration: missing; a calibration study needs "
                              "[calibration] volumes and kt_values")
        cal = _calibration(data["calibration"])
        n_cells = scenario_from_dict({**base, "seed": 1}).make_grid().n_cells
        for k, n in enumerate(cal.volumes):
            if n > n_cells:
                raise ConfigError(f"calibration.volumes[{k}]: {n} exceeds the grid's {n_cells} "
                                  f"cells (one aircraft per cell)")
        configs = calibration_configs(cal)
        reference = None
    else:
        raw = data.get("configs")
        if not isinstance(raw, Mapping) or not raw:
            raise ConfigError("configs: must hold at least one [configs.NAME] table")
        specs = []
        for cname, tbl in raw.items():
            _check_name(f"configs.{cname}", cname)
            over = flatten_overrides(tbl, f"configs.{cname}")
            specs.append(ConfigSpec(cname, tuple(over.items())))
        configs = tuple(specs)
        reference = data.get("reference")
        if reference is not None and reference not in {c.name for c in configs}:
            raise ConfigError(f"reference: must name one of the configurations "
                              f"({', '.join(c.name for c in configs)}), got {reference!r}")
    st = Study(name=name, base=base, seeds=seeds, configs=configs, kind=kind,
               reference=reference, description=desc, calibration=cal, source=source)
    for c in st.configs:
        st.scenario(c.name, st.seeds[0])
    return st


def load_study(path: str | Path) -> Study:
    """Read and validate a study file."""
    p = Path(path)
    data = load_toml(p)
    return study_from_dict(data, folder=p.parent, default_name=p.stem, source=str(p.resolve()))


def dump_study(st: Study) -> str:
    """The resolved study as TOML (inline base, explicit seeds); :func:`load_study` reads it."""
    lines = [f"# resolved study, written by hexbridge {__version__}"]
    if st.source:  # a comment line: a control character (newline) in the path would end it
        lines.append("# from " + re.sub(r"[\x00-\x1f\x7f]", "?", st.source))
    lines += [f"name = {_toml_value(st.name)}", f"kind = {_toml_value(st.kind)}"]
    if st.description:
        lines.append(f"description = {_toml_value(st.description)}")
    lines.append(f"seeds = {_toml_value(list(st.seeds))}")
    if st.reference:
        lines.append(f"reference = {_toml_value(st.reference)}")
    lines += ["", "[base]"]
    for k, v in st.base.items():
        if not isinstance(v, Mapping):
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in st.base.items():
        if isinstance(v, Mapping):
            lines += ["", f"[base.{k}]"]
            lines += [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
    if st.kind == "calibration" and st.calibration is not None:
        lines += ["", "[calibration]",
                  f"volumes = {_toml_value(list(st.calibration.volumes))}",
                  f"kt_values = {_toml_value(list(st.calibration.kt_values))}"]
    else:
        for c in st.configs:
            lines += ["", f"[configs.{_toml_key(c.name)}]"]
            lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in c.overrides]
    return "\n".join(lines) + "\n"


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_value(k)


def read_study_dir(study_dir: str | Path) -> Study:
    """The study of a study folder, from its ``study.resolved.toml``."""
    d = Path(study_dir)
    p = d / STUDY_RESOLVED
    if not p.is_file():
        raise ConfigError(f"{d}: not a study folder (no {STUDY_RESOLVED}); run hexbridge study")
    return study_from_dict(load_toml(p), folder=d, default_name=d.name, source=str(p))


# -- scheduler addresses --------------------------------------------------------------

def check_scheduler_address(addr: str) -> str:
    """Validate ``scheme://host:port`` (scheme tcp, tls, inproc, ws or wss; port 1..65535)
    without connecting. Returns the address; ValueError says what is wrong."""
    if not isinstance(addr, str) or "://" not in addr:
        raise ValueError(f"--scheduler {addr!r}: must look like tcp://host:port")
    # urlsplit drops leading spaces, tabs and newlines and lower-cases the scheme, but Dask
    # gets the address as typed: check the text itself
    if any(c.isspace() or not c.isprintable() for c in addr):
        raise ValueError(f"--scheduler {addr!r}: must not contain spaces or control "
                         f"characters")
    scheme = addr.split("://", 1)[0]
    if scheme not in SCHEDULER_SCHEMES:
        raise ValueError(f"--scheduler {addr!r}: scheme must be one of "
                         f"{', '.join(SCHEDULER_SCHEMES)}, got {scheme!r}")
    try:
        parts = urlsplit(addr)
    except ValueError as exc:
        raise ValueError(f"--scheduler {addr!r}: {exc}") from None
    if parts.path or parts.query or parts.fragment or parts.username or "@" in addr:
        raise ValueError(f"--scheduler {addr!r}: must be scheme://host:port and nothing else")
    host = parts.hostname
    if not host or not re.fullmatch(r"[A-Za-z0-9._:-]+", host):
        raise ValueError(f"--scheduler {addr!r}: host is missing or invalid")
    try:
        port = parts.port
    except ValueError:
        raise ValueError(f"--scheduler {addr!r}: port must be an integer in 1..65535") from None
    if port is None or not 1 <= port <= 65535:
        raise ValueError(f"--scheduler {addr!r}: port must be an integer in 1..65535")
    return addr


# -- one run (executed in a worker process) -------------------------------------------

@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs for one run; paths are absolute."""

    study: str
    config: str
    seed: int
    base: dict[str, Any] = field(hash=False)
    overrides: dict[str, Any] = field(hash=False)
    run_dir: str
    net_dir: str

    def scenario(self) -> Scenario:
        """Build and validate the run's scenario (ConfigError names the key)."""
        data = apply_overrides(self.base, self.overrides)
        data["name"] = f"{self.study}-{self.config}"
        data["seed"] = int(self.seed)
        return scenario_from_dict(data)


# libsumo holds one simulation per process: a worker with several threads must still
# run one task at a time. (Not run state: a lock for the process's one libsumo.)
_SUMO_LOCK = threading.Lock()


# modules that do not change what a run computes (analysis and command line)
_NOT_SIMULATION = {"study.py", "report.py", "calibrate.py", "cli.py", "cli_sim.py",
                   "cli_study.py"}


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """Short hash of the hexbridge simulation sources this process runs (model, runner,
    adapter, network, the C kernels' source): runs made by different code show up in the
    study table (and the report) instead of mixing silently."""
    h = hashlib.sha256(__version__.encode())
    here = Path(__file__).resolve().parent
    for p in sorted([*here.glob("*.py"), *here.glob("*.c")]):
        if p.name in _NOT_SIMULATION:
            continue
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def _row(task: RunTask, **kw: Any) -> dict[str, Any]:
    row: dict[str, Any] = {"config": task.config, "seed": task.seed, "status": "error",
                           "error": "", "wall_s": math.nan, "aircraft": 0, "arrived": 0,
                           "end_s": math.nan, "message": "", "reused": False,
                           "code": "", "run_dir": task.run_dir}
    row.update(kw)
    return row


def _record_failure(task: RunTask, error: str, wall_s: float, **kw: Any) -> dict[str, Any]:
    out = Path(task.run_dir)
    info = read_marker(out) or {}
    if info.get("status") != "error":
        info = {"complete": False, "scenario": f"{task.study}-{task.config}", "seed": task.seed,
                "status": "error", "error": error}
    info["wall_s"] = wall_s
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_marker(out, info)
    except OSError:
        pass
    return _row(task, error=str(info.get("error", error)), wall_s=wall_s, **kw)


def run_task(task: RunTask) -> dict[str, Any]:
    """Run one (configuration, seed) and return its row of the study table. Never raises
    for a failing run: the error is recorded in the run's ``run.json`` and in the row."""
    with _SUMO_LOCK:
        t0 = time.perf_counter()
        code = code_fingerprint()
        try:
            sc = task.scenario()
        except ConfigError as exc:
            return _record_failure(task, f"invalid configuration: {exc}",
                                   time.perf_counter() - t0, code=code)
        from .simulation import run_scenario

        try:
            res, _out = run_scenario(sc, task.run_dir, net_dir=task.net_dir, copy_net=False)
        except Exception as exc:  # noqa: BLE001 - any failure is this run's result
            return _record_failure(task, f"{type(exc).__name__}: {exc}",
                                   time.perf_counter() - t0, code=code)
        info = read_marker(Path(task.run_dir)) or {}
        if not info.get("complete"):  # e.g. interrupted: tables written, not finished
            return _row(task, status=res.status, error=res.message or res.status,
                        wall_s=time.perf_counter() - t0, code=code)
        return _row(task, status=res.status, error="", wall_s=time.perf_counter() - t0,
                    aircraft=int(info.get("aircraft", len(res.aircraft))),
                    arrived=int(info.get("arrived", 0)), end_s=float(res.end_s),
                    message=res.message, code=code)


# -- the study runner -----------------------------------------------------------------

def run_dir_for(study_dir: Path, config: str, seed: int) -> Path:
    return Path(study_dir) / RUNS_DIR / f"{config}-s{seed}"


def _grid_key(st: Study, config: str, seed: int) -> tuple[int, float] | None:
    try:
        sc = scenario_from_dict(st.scenario_data(config, seed))
    except ConfigError:
        return None  # the run records the error
    return sc.grid.rings, sc.grid.edge_miles


def prepare_networks(st: Study, study_dir: Path) -> dict[tuple[int, float], Path]:
    """Generate the study's shared network(s) once: ``STUDY_DIR/net`` for the base grid,
    ``STUDY_DIR/net-r<R>_s<s>`` for configurations that change the grid."""
    from .netgen import NetgenError, generate_network, network_matches

    base_key = (int(st.base["grid"]["rings"]), float(st.base["grid"]["edge_miles"]))
    keys = {base_key}
    for c in st.configs:
        k = _grid_key(st, c.name, st.seeds[0])
        if k is not None:
            keys.add(k)
    nets = {}
    for k in sorted(keys):
        d = study_dir / (NET_DIR if k == base_key else f"{NET_DIR}-r{k[0]}_s{k[1]:g}")
        if not network_matches(d, k[0], k[1]):
            try:
                generate_network(k[0], k[1], d)
            except NetgenError as exc:
                raise StudyError(str(exc)) from None
        nets[k] = d.resolve()
    return nets


def _same_config(run_dir: Path, data: Mapping[str, Any]) -> bool:
    """True if the run folder's resolved config is the scenario the study asks for."""
    try:
        have = load_toml(run_dir / "config.resolved.toml")
        have.pop("versions", None)
        have.pop("network", None)
        return scenario_from_dict(have).to_dict() == scenario_from_dict(data).to_dict()
    except (ConfigError, TypeError, ValueError):
        return False


def reusable_row(st: Study, study_dir: Path, config: str, seed: int) -> dict[str, Any] | None:
    """The study-table row of a finished run that can be kept, else None."""
    d = run_dir_for(study_dir, config, seed)
    m = read_marker(d)
    if not m or not m.get("complete") or m.get("status") not in OK_STATUSES:
        return None
    try:
        data = st.scenario_data(config, seed)
    except ConfigError:
        return None
    if not _same_config(d, data):
        return None
    return {"config": config, "seed": seed, "status": m["status"], "error": "",
            "wall_s": float(m.get("wall_s", math.nan)), "aircraft": int(m.get("aircraft", 0)),
            "arrived": int(m.get("arrived", 0)), "end_s": float(m.get("end_s", math.nan)),
            "message": str(m.get("message", "")), "reused": True, "code": "",
            "run_dir": str(d.resolve())}


def _previous_rows(study_dir: Path) -> dict[tuple[str, int], dict[str, Any]]:
    """Task wall time and code fingerprint of the runs in an existing study table."""
    try:
        old = pd.read_parquet(study_dir / STUDY_TABLE)
    except (OSError, ValueError):
        return {}
    out = {}
    for r in old.to_dict("records"):
        keep = {}
        if math.isfinite(float(r.get("wall_s", math.nan))):
            keep["wall_s"] = float(r["wall_s"])
        if r.get("code"):
            keep["code"] = str(r["code"])
        out[(str(r["config"]), int(r["seed"]))] = keep
    return out


def study_table(rows: Iterable[dict[str, Any]]) -> pd.DataFrame:
    df = pd.DataFrame(list(rows), columns=STUDY_COLUMNS)
    return df.astype({"config": "str", "seed": "int64", "status": "str", "error": "str",
                      "wall_s": "float64", "aircraft": "int64", "arrived": "int64",
                      "end_s": "float64", "message": "str", "reused": "bool", "code": "str",
                      "run_dir": "str"})


def _slots(client: Any) -> int:
    """Worker threads of the cluster now (at least 1: tasks wait for workers to join)."""
    try:
        return max(1, sum(client.nthreads().values()))
    except Exception:  # noqa: BLE001 - scheduler busy or gone: keep one in flight
        return 1


def _task_error(exc: BaseException) -> str:
    """One line for a task that did not return (its worker process died, e.g. a SUMO crash)."""
    text = " ".join(str(exc).split())
    if type(exc).__name__ == "KilledWorker":
        return (f"the worker process died while running it (SUMO crashed?), "
                f"{WORKER_RETRIES + 1} attempts; KilledWorker: {text[:300]}")
    return f"{type(exc).__name__}: {text[:500]}"


@dataclass
class StudyResult:
    study: Study
    study_dir: Path
    table: pd.DataFrame
    wall_s: float
    ran: int
    reused: int

    def counts(self) -> dict[str, int]:
        return {str(k): int(v) for k, v in self.table["status"].value_counts().items()}


ProgressFn = Callable[[int, int, dict[str, Any]], None]


def _client(workers: int, scheduler: str | None):
    """A Dask client: a LocalCluster of ``workers`` single-threaded processes, or the
    scheduler at ``scheduler``. Returns (client, cluster-or-None)."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler is not None:  # "" is a bad address, not the local cluster
        check_scheduler_address(scheduler)
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise StudyError(f"cannot connect to the Dask scheduler at {scheduler}: "
                             f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
    import dask

    # ':0': a free port for the dashboard (the default 8787 clashes with other clusters)
    with dask.config.set({"distributed.scheduler.allowed-failures": WORKER_RETRIES}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
    try:
        client = Client(cluster)
        client.register_plugin(_ignore_sigint_plugin(), name="hexbridge-ignore-sigint")
        return client, cluster
    except BaseException:
        cluster.close()
        raise


def _quiet_worker_shutdown(client: Any) -> None:
    """Before a local cluster closes, its workers log only critical errors: a worker whose
    heartbeat meets the closing scheduler logs "Failed to communicate with scheduler
    during heartbeat" with a traceback (an ERROR of distributed's), which is shutdown
    noise after every run has been collected, not a failure (seen in the fault drills
    on a loaded machine, 1 time in 40)."""
    import logging

    try:
        client.run(_set_distributed_log_level, logging.CRITICAL)
    except Exception:  # noqa: BLE001 - a worker that is gone already logs nothing more
        pass


def _set_distributed_log_level(level: int) -> None:
    import logging

    logging.getLogger("distributed").setLevel(level)


def _ignore_sigint_plugin():
    """A worker plugin (built here so that importing hexbridge.study stays light)."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class IgnoreSigint(WorkerPlugin):
        """Ctrl-C reaches the whole process group: local workers leave it to the client,
        which closes the cluster (unfinished runs stay incomplete and rerun on resume)."""

        def setup(self, worker) -> None:
            import signal

            try:
                signal.signal(signal.SIGINT, signal.SIG_IGN)
            except ValueError:  # not the worker's main thread: keep the default
                pass

    return IgnoreSigint()


def run_study(st: Study, study_dir: str | Path, *, workers: int = 2,
              scheduler: str | None = None, progress: ProgressFn | None = None) -> StudyResult:
    """Run every (configuration, seed) of ``st`` not finished yet in ``study_dir``.

    ``workers`` local single-threaded worker processes, or the Dask scheduler at
    ``scheduler`` (connected to first: a wrong address leaves nothing behind).
    ``progress(done, total, row)`` is called once per run finished in this call (``done``
    counts kept runs too). Writes ``study.resolved.toml``, the shared network, the run
    folders, ``study.parquet`` (after every run) and ``study.json``. Wall times in seconds.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    t_start = time.time()
    t0 = time.perf_counter()
    client = cluster = None
    if scheduler is not None:
        client, cluster = _client(workers, scheduler)
    try:
        sdir = _prepare_folder(st, Path(study_dir))
        nets = prepare_networks(st, sdir)
        rows, tasks = _plan(st, sdir, nets)
        order = [(c.name, s) for c in st.configs for s in st.seeds]
        total = len(order)
        n_reused = total - len(tasks)

        def write_table() -> pd.DataFrame:
            df = study_table(rows[k] for k in order)
            atomic_write_parquet(sdir / STUDY_TABLE, df)
            return df

        write_table()
        info: dict[str, Any] = {"name": st.name, "kind": st.kind, "source": st.source,
                                "hexbridge": __version__, "code": code_fingerprint(),
                                "started": t_start, "complete": False,
                                "configs": st.config_names, "seeds": list(st.seeds),
                                "reference": st.reference, "workers": workers,
                                "scheduler": scheduler, "runs": total, "reused": n_reused}
        atomic_write_text(sdir / STUDY_INFO, json.dumps(info, indent=1) + "\n")
        done = n_reused
        try:
            if tasks and client is None:
                client, cluster = _client(workers, scheduler)
            for row in _execute(client, tasks) if tasks else ():
                rows[(row["config"], row["seed"])] = row
                done += 1
                write_table()
                if progress is not None:
                    progress(done, total, row)
        finally:
            for k, r in rows.items():
                if r["status"] == "pending":
                    rows[k] = {**r, "status": "not_run", "error": "the study was stopped"}
            write_table()
    finally:
        if client is not None:
            if cluster is not None:
                _quiet_worker_shutdown(client)
            client.close()
        if cluster is not None:
            cluster.close()
    df = write_table()
    wall = time.perf_counter() - t0
    info.update({"complete": True, "finished": time.time(), "wall_s": wall,
                 "ran": len(tasks),
                 "counts": {str(k): int(v) for k, v in df["status"].value_counts().items()}})
    atomic_write_text(sdir / STUDY_INFO, json.dumps(info, indent=1) + "\n")
    return StudyResult(st, sdir, df, wall, len(tasks), n_reused)


def _prepare_folder(st: Study, sdir: Path) -> Path:
    try:
        (sdir / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StudyError(f"--out {sdir}: cannot create the study folder ({exc.strerror})") \
            from None
    sdir = sdir.resolve()
    atomic_write_text(sdir / STUDY_RESOLVED, dump_study(st))
    return sdir


def _plan(st: Study, sdir: Path, nets: dict[tuple[int, float], Path]
          ) -> tuple[dict[tuple[str, int], dict[str, Any]], list[RunTask]]:
    """Rows of the runs kept from before, and the tasks of the others (seed-major order,
    so that the configurations of one seed finish close together)."""
    base_net = nets[(int(st.base["grid"]["rings"]), float(st.base["grid"]["edge_miles"]))]
    rows: dict[tuple[str, int], dict[str, Any]] = {}
    tasks: list[RunTask] = []
    before = _previous_rows(sdir)
    for seed in st.seeds:
        for c in st.configs:
            kept = reusable_row(st, sdir, c.name, seed)
            if kept is not None:
                # the task's wall time as measured when it ran (run.json has the loop's)
                kept.update(before.get((c.name, seed), {}))
                rows[(c.name, seed)] = kept
                continue
            key = _grid_key(st, c.name, seed)
            net = nets.get(key, base_net) if key else base_net
            t = RunTask(st.name, c.name, seed, st.base, c.override_dict,
                        str(run_dir_for(sdir, c.name, seed)), str(net))
            tasks.append(t)
            rows[(c.name, seed)] = _row(t, status="pending")
    return rows, tasks


def _execute(client: Any, tasks: list[RunTask]) -> Iterator[dict[str, Any]]:
    """Yield the row of every task as it finishes. At most one task per worker thread is
    handed out: a worker then holds only the run it executes, so a worker that dies (a
    SUMO crash) loses no other run."""
    from distributed import as_completed

    token = uuid.uuid4().hex[:8]
    queue = list(reversed(tasks))
    futs: dict[Any, RunTask] = {}

    def submit() -> Any:
        t = queue.pop()
        f = client.submit(run_task, t, key=f"hexbridge-{t.config}-s{t.seed}-{token}",
                          pure=False)
        futs[f] = t
        return f

    ac = as_completed([submit() for _ in range(min(len(queue), _slots(client)))])
    try:
        for fut in ac:
            t = futs.pop(fut)
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 - worker died, task lost, ...
                row = _record_failure(t, _task_error(exc), math.nan)
            # Let go of the result now: a result the client still holds lives only in the
            # worker that computed it, and if that worker dies (while running its next
            # run) Dask runs the finished task again, rewriting a finished run folder.
            fut.release()
            del fut
            while queue and len(futs) < _slots(client):
                ac.add(submit())
            yield row
    finally:
        for f in futs:
            f.cancel()


def default_study_dir(st: Study) -> Path:
    return Path("runs") / "studies" / st.name
