"""Running a study on Dask: one task per (configuration, seed), resumable.

Every task builds and validates its scenario and calls
:func:`hexbridge.sim.run.run_scenario` (looked up when the task runs) into
``STUDY_DIR/runs/<config>-s<seed>`` with the study's one shared network; see
:mod:`hexbridge.study.spec` for the study file and the rules of a resumed study.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from .._version import __version__
from ..errors import ConfigError, FolderLocked, NetgenError, StudyError
from ..model.config import Scenario, apply_overrides, load_toml, scenario_from_dict
from ..outputs import (
    NET_DIR,
    OUTPUTS,
    RESOLVED_CONFIG,
    RUNS_DIR,
    STUDY_INFO,
    STUDY_OUTPUTS,
    STUDY_RESOLVED,
    STUDY_SUMO_START,
    STUDY_TABLE,
    SUMO_STARTS,
    atomic_write_parquet,
    atomic_write_text,
    damaged_files,
    errno_text,
    is_finished,
    lock_writable_folder,
    read_marker,
    study_run_dir,
    write_marker,
)
from ..results.measures import RELEASE_PERIOD_END_S
from ..results.row_measures import (
    MEASURE_COLUMNS,
    MEASURE_DTYPES,
    has_measures,
    no_measures,
    run_dir_measures,
)
from ..results.spec import Study, dump_study
from .cluster import WORKER_RETRIES, StudyDask, slots
from .guard import check_main_guard

# the run's own columns, then its measures (hexbridge.results.row_measures)
STUDY_COLUMNS = ["config", "seed", "status", "error", "wall_s", "aircraft", "arrived", "end_s",
                 "message", "reused", "code", "run_dir", *MEASURE_COLUMNS]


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
    period_end_s: float = RELEASE_PERIOD_END_S  # of the measures' time-averages
    outputs: str = "full"  # what the run writes beside its tables (hexbridge.outputs.OUTPUTS)
    sumo_start: str = "fresh"  # or "reuse": the worker's SUMO kept between runs

    def scenario(self) -> Scenario:
        """Build and validate the run's scenario (ConfigError names the key)."""
        data = apply_overrides(self.base, self.overrides)
        data["name"] = f"{self.study}-{self.config}"
        data["seed"] = int(self.seed)
        return scenario_from_dict(data)


# libsumo holds one simulation per process: a worker with several threads must still
# run one task at a time. (Not run state: a lock for the process's one libsumo.)
_SUMO_LOCK = threading.Lock()


# the sources of what a run computes: the packages of the model, the SUMO coupling, the
# run loop and the checker, and the package's top-level modules (errors, folder layout)
# but the Python API (studies, reports and the command line do not change a run)
SOURCE_ROOT = Path(__file__).resolve().parent.parent
SIMULATION_PACKAGES = ("model", "sumo", "sim", "verify")
_NOT_SIMULATION = {"api.py"}


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """Short hash of the hexbridge simulation sources this process runs (model, run loop,
    SUMO coupling, checker, the C kernels' source): runs made by different code show up
    in the study table (and the report) instead of mixing silently."""
    h = hashlib.sha256(__version__.encode())
    files = [p for p in sorted(SOURCE_ROOT.glob("*.py")) if p.name not in _NOT_SIMULATION]
    for pkg in SIMULATION_PACKAGES:
        d = SOURCE_ROOT / pkg
        files += sorted([*d.rglob("*.py"), *d.rglob("*.c")])
    for p in files:
        h.update(p.relative_to(SOURCE_ROOT).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def _row(task: RunTask, **kw: Any) -> dict[str, Any]:
    row: dict[str, Any] = {"config": task.config, "seed": task.seed, "status": "error",
                           "error": "", "wall_s": math.nan, "aircraft": 0, "arrived": 0,
                           "end_s": math.nan, "message": "", "reused": False,
                           "code": "", "run_dir": task.run_dir, **no_measures()}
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
        from ..sim.run import run_scenario

        try:
            res, _out = run_scenario(sc, task.run_dir, net_dir=task.net_dir, copy_net=False,
                                     outputs=task.outputs, sumo_start=task.sumo_start)
        except FolderLocked as exc:  # another process writes there: leave its folder alone
            return _row(task, error=f"FolderLocked: {exc}", wall_s=time.perf_counter() - t0,
                        code=code)
        except Exception as exc:  # noqa: BLE001 - any failure is this run's result
            return _record_failure(task, f"{type(exc).__name__}: {exc}",
                                   time.perf_counter() - t0, code=code)
        info = read_marker(Path(task.run_dir)) or {}
        if not info.get("complete"):  # e.g. interrupted: tables written, not finished
            return _row(task, status=res.status, error=res.message or res.status,
                        wall_s=time.perf_counter() - t0, code=code)
        measures = run_dir_measures(task.run_dir, task.period_end_s)
        return _row(task, status=res.status, error="", wall_s=time.perf_counter() - t0,
                    aircraft=int(info.get("aircraft", len(res.aircraft))),
                    arrived=int(info.get("arrived", 0)), end_s=float(res.end_s),
                    message=res.message, code=code, **measures)


# -- the study runner -----------------------------------------------------------------

def run_dir_for(study_dir: Path, config: str, seed: int) -> Path:
    return study_run_dir(study_dir, config, seed)


GridKey = tuple[int, float, tuple[float, ...]]  # rings, edge miles, origin_lonlat


def _grid_key(st: Study, config: str, seed: int) -> GridKey | None:
    try:
        sc = scenario_from_dict(st.scenario_data(config, seed))
    except ConfigError:
        return None  # the run records the error
    return sc.grid.rings, sc.grid.edge_miles, tuple(sc.grid.origin_lonlat)


def _base_key(st: Study) -> GridKey:
    g = st.base["grid"]
    return (int(g["rings"]), float(g["edge_miles"]),
            tuple(float(v) for v in g.get("origin_lonlat", ())))


def prepare_networks(st: Study, study_dir: Path) -> dict[GridKey, Path]:
    """Generate the study's shared network(s) once: ``STUDY_DIR/net`` for the base grid,
    ``STUDY_DIR/net-r<R>_s<s>`` (``_lon<lon>_lat<lat>`` for a geo-referenced one) for
    configurations that change the grid."""
    from ..sim.run import network_in

    base_key = _base_key(st)
    keys = {base_key}
    for c in st.configs:
        k = _grid_key(st, c.name, st.seeds[0])
        if k is not None:
            keys.add(k)
    nets = {}
    for k in sorted(keys):
        geo = f"_lon{k[2][0]:.9g}_lat{k[2][1]:.9g}" if k[2] else ""
        d = study_dir / (NET_DIR if k == base_key else f"{NET_DIR}-r{k[0]}_s{k[1]:g}{geo}")
        try:
            network_in(d, k[0], k[1], k[2])
        except NetgenError as exc:
            raise StudyError(str(exc)) from None
        nets[k] = d.resolve()
    return nets


def _same_config(run_dir: Path, data: Mapping[str, Any]) -> bool:
    """True if the run folder's resolved config is the scenario the study asks for."""
    try:
        have = load_toml(run_dir / RESOLVED_CONFIG)
        have.pop("versions", None)
        have.pop("network", None)
        record = have.pop("policy", None)
        want = scenario_from_dict(data)
        return (scenario_from_dict(have).to_dict() == want.to_dict()
                and _same_policy_file(want, record))
    except (ConfigError, TypeError, ValueError):
        return False


def _same_policy_file(sc: Scenario, record: Any) -> bool:
    """A run of a policy file is kept only while the file is the one it ran with (its
    source hash in config.resolved.toml, docs/policies.md)."""
    from ..model.policies import is_file_spec

    if sc.kt.mode != "policy" or not is_file_spec(sc.kt.policy):
        return True
    path = Path(sc.kt.policy.rpartition(":")[0])
    try:
        now = hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return False
    return isinstance(record, Mapping) and record.get("source_sha256") == now


def reusable_row(st: Study, study_dir: Path, config: str, seed: int,
                 damaged: list[str] | None = None) -> dict[str, Any] | None:
    """The study-table row of a finished run that can be kept, else None. A finished run
    whose files no longer match its run.json's record is not kept; what is wrong with
    them is appended to ``damaged`` (one line) if given."""
    d = run_dir_for(study_dir, config, seed)
    m = read_marker(d)
    if not is_finished(m):
        return None
    try:
        data = st.scenario_data(config, seed)
    except ConfigError:
        return None
    if not _same_config(d, data):
        return None
    bad = damaged_files(d, m)
    if bad:
        if damaged is not None:
            damaged.append(f"{d.name}: " + "; ".join(bad))
        return None
    return {"config": config, "seed": seed, "status": m["status"], "error": "",
            "wall_s": float(m.get("wall_s", math.nan)), "aircraft": int(m.get("aircraft", 0)),
            "arrived": int(m.get("arrived", 0)), "end_s": float(m.get("end_s", math.nan)),
            "message": str(m.get("message", "")), "reused": True, "code": "",
            "run_dir": str(d.resolve()), **no_measures()}


def study_period_end_s(st: Study) -> float:
    """The end of the release period of the study's measures: a claims file's
    ``period_end_s``, else the publication's 12,000 s."""
    if st.kind == "claims" and st.audit is not None and "period_end_s" in st.audit:
        return float(st.audit["period_end_s"])
    return RELEASE_PERIOD_END_S


def _with_measures(row: dict[str, Any], period_end_s: float) -> dict[str, Any]:
    """``row`` of a finished run, its measures computed from its tables if it lacks them."""
    if not has_measures(row, period_end_s):
        row.update(run_dir_measures(row["run_dir"], period_end_s))
    return row


def _stopped_row(st: Study, sdir: Path, key: tuple[str, int], row: dict[str, Any]
                 ) -> dict[str, Any]:
    """The row of a run not collected when the study stopped: what its folder says. A run
    that finished (in this invocation: it was not reusable when the study started) is
    listed as finished; the others are ``not_run`` and run on the next call."""
    on_disk = reusable_row(st, sdir, *key)
    if on_disk is not None:
        return _with_measures({**on_disk, "reused": False, "code": code_fingerprint()},
                              study_period_end_s(st))
    return {**row, "status": "not_run", "error": "the study was stopped"}


def _previous_rows(study_dir: Path, period_end_s: float
                   ) -> dict[tuple[str, int], dict[str, Any]]:
    """Task wall time, code fingerprint and measures (those over this release period) of
    the runs in an existing study table."""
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
        if has_measures(r, period_end_s):
            keep.update({c: r[c] for c in MEASURE_COLUMNS})
        out[(str(r["config"]), int(r["seed"]))] = keep
    return out


def study_table(rows: Iterable[dict[str, Any]]) -> pd.DataFrame:
    df = pd.DataFrame(list(rows), columns=STUDY_COLUMNS)
    return df.astype({"config": "str", "seed": "int64", "status": "str", "error": "str",
                      "wall_s": "float64", "aircraft": "int64", "arrived": "int64",
                      "end_s": "float64", "message": "str", "reused": "bool", "code": "str",
                      "run_dir": "str", **MEASURE_DTYPES})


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
    rerun_damaged: list[str] = field(default_factory=list)  # finished runs found damaged

    def counts(self) -> dict[str, int]:
        return {str(k): int(v) for k, v in self.table["status"].value_counts().items()}


ProgressFn = Callable[[int, int, dict[str, Any]], None]
NotifyFn = Callable[[str], None]


def default_workers() -> int:
    """The local worker processes of a study by default: one per CPU (``hexbridge study``
    and ``hexbridge.run_study`` alike)."""
    return os.cpu_count() or 1


def run_study(st: Study, study_dir: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, progress: ProgressFn | None = None,
              notify: NotifyFn | None = None, outputs: str = STUDY_OUTPUTS,
              sumo_start: str = STUDY_SUMO_START) -> StudyResult:
    """Run every (configuration, seed) of ``st`` not finished yet in ``study_dir``.

    ``workers`` local single-threaded worker processes (default one per CPU,
    :func:`default_workers`), or the Dask scheduler at
    ``scheduler`` (connected to first: a wrong address leaves nothing behind).
    ``progress(done, total, row)`` is called once per run finished in this call (``done``
    counts kept runs too). Writes ``study.resolved.toml``, the shared network, the run
    folders, ``study.parquet`` (after every run) and ``study.json``. Wall times in seconds.
    ``notify(line)`` is called for what the user should know before the runs start (a
    finished run found damaged, to be run again). ``outputs``: what each run writes beside
    its tables (:data:`hexbridge.outputs.OUTPUTS`; kept runs keep what they have).
    ``sumo_start``: ``"reuse"`` (a worker keeps its SUMO between runs that write no SUMO
    output, :mod:`hexbridge.sumo.kept`; the same tables) or ``"fresh"`` (SUMO started
    for every run).

    The study folder is locked while the study writes in it (and every run folder while
    its run runs): a study folder in use by another process raises
    :class:`hexbridge.errors.FolderLocked` before anything is written. A script that
    calls this at its top level, outside ``if __name__ == "__main__":``, raises
    StudyError at once (:mod:`hexbridge.study.guard`).
    """
    if workers is None:
        workers = default_workers()
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if scheduler is None:  # the local cluster's workers import the main script again
        check_main_guard()
    if outputs not in OUTPUTS:
        raise ValueError(f"outputs must be one of {', '.join(OUTPUTS)}, got {outputs!r}")
    if sumo_start not in SUMO_STARTS:
        raise ValueError(f"sumo_start must be one of {', '.join(SUMO_STARTS)}, got "
                         f"{sumo_start!r}")
    clocks = time.time(), time.perf_counter()
    dask = StudyDask(workers, scheduler)
    lock = None
    try:
        if scheduler is not None:
            dask.get()
        lock = _lock_study_folder(Path(study_dir))
        sdir = _prepare_folder(st, Path(study_dir))
        return _run_in_folder(st, sdir, dask, clocks, progress, notify, outputs, sumo_start)
    except OSError as exc:  # the study's own files (study.parquet, ...) on a full disk
        where = Path(exc.filename).name if exc.filename else str(study_dir)
        raise StudyError(f"cannot write {where} in {study_dir}: {errno_text(exc)}") from None
    finally:
        dask.close()
        if lock is not None:
            lock.release()


def _run_in_folder(st: Study, sdir: Path, dask: StudyDask, clocks: tuple[float, float],
                   progress: ProgressFn | None, notify: NotifyFn | None,
                   outputs: str = STUDY_OUTPUTS,
                   sumo_start: str = STUDY_SUMO_START) -> StudyResult:
    """The study in its locked and prepared folder (see :func:`run_study`); ``clocks``:
    the Unix time and the perf counter at its start."""
    t_start, t0 = clocks
    nets = prepare_networks(st, sdir)
    damaged: list[str] = []
    rows, tasks = _plan(st, sdir, nets, damaged, outputs, sumo_start)
    for line in damaged:
        if notify is not None:
            notify(f"damaged, running it again: {line}")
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
                            "started": t_start,
                            "complete": False, "configs": st.config_names,
                            "seeds": list(st.seeds), "reference": st.reference,
                            "workers": dask.workers, "scheduler": dask.scheduler,
                            "runs": total, "reused": n_reused, "outputs": outputs,
                            "sumo_start": sumo_start}
    atomic_write_text(sdir / STUDY_INFO, json.dumps(info, indent=1) + "\n")
    done = n_reused
    try:
        for row in _execute(dask.get(), tasks) if tasks else ():
            rows[(row["config"], row["seed"])] = row
            done += 1
            write_table()
            if progress is not None:
                progress(done, total, row)
    except BaseException:  # Ctrl-C, ...: the runs in flight end first (the cluster closed),
        dask.close()  # so that one that finished meanwhile is listed finished, with its code
        raise
    finally:
        for k, r in rows.items():
            if r["status"] == "pending":
                rows[k] = _stopped_row(st, sdir, k, r)
        write_table()
    df = write_table()
    wall = time.perf_counter() - t0
    info.update({"complete": True, "finished": time.time(), "wall_s": wall,
                 "ran": len(tasks), "rerun_damaged": damaged,
                 "counts": {str(k): int(v) for k, v in df["status"].value_counts().items()}})
    atomic_write_text(sdir / STUDY_INFO, json.dumps(info, indent=1) + "\n")
    return StudyResult(st, sdir, df, wall, len(tasks), n_reused, damaged)


def _lock_study_folder(sdir: Path):
    """Create the study folder and take its lock, before anything is written in it."""
    return lock_writable_folder(sdir, "hexbridge study", "study folder", StudyError)


def _prepare_folder(st: Study, sdir: Path) -> Path:
    try:
        (sdir / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StudyError(f"--out {sdir}: cannot create the study folder ({exc.strerror})") \
            from None
    sdir = sdir.resolve()
    atomic_write_text(sdir / STUDY_RESOLVED, dump_study(st))
    if st.audit is not None:  # an audit's or a claims file's plan, for its report
        from .audit import AUDIT_PLAN
        from .claims import CLAIMS_PLAN

        plan_file = CLAIMS_PLAN if st.kind == "claims" else AUDIT_PLAN
        atomic_write_text(sdir / plan_file, json.dumps(st.audit, indent=1) + "\n")
    if st.capacity is not None:  # a capacity study's plan, for its report
        from .capacity import CAPACITY_PLAN

        atomic_write_text(sdir / CAPACITY_PLAN, json.dumps(st.capacity, indent=1) + "\n")
    if st.regimes is not None:  # a regime map's plan, for its report
        from .regimes import REGIMES_PLAN

        atomic_write_text(sdir / REGIMES_PLAN, json.dumps(st.regimes, indent=1) + "\n")
    return sdir


def _plan(st: Study, sdir: Path, nets: dict[tuple[int, float], Path],
          damaged: list[str] | None = None, outputs: str = "full", sumo_start: str = "fresh"
          ) -> tuple[dict[tuple[str, int], dict[str, Any]], list[RunTask]]:
    """Rows of the runs kept from before, and the tasks of the others (seed-major order,
    so that the configurations of one seed finish close together)."""
    base_net = nets[_base_key(st)]
    rows: dict[tuple[str, int], dict[str, Any]] = {}
    tasks: list[RunTask] = []
    period = study_period_end_s(st)
    before = _previous_rows(sdir, period)
    for seed in st.seeds:
        for c in st.configs:
            kept = reusable_row(st, sdir, c.name, seed, damaged)
            if kept is not None:
                # the task's wall time as measured when it ran (run.json has the loop's)
                kept.update(before.get((c.name, seed), {}))
                rows[(c.name, seed)] = _with_measures(kept, period)
                continue
            key = _grid_key(st, c.name, seed)
            net = nets.get(key, base_net) if key else base_net
            t = RunTask(st.name, c.name, seed, st.base, c.override_dict,
                        str(run_dir_for(sdir, c.name, seed)), str(net), period, outputs,
                        sumo_start)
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

    ac = as_completed([submit() for _ in range(min(len(queue), slots(client)))])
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
            while queue and len(futs) < slots(client):
                ac.add(submit())
            yield row
    finally:
        for f in futs:
            f.cancel()


def default_study_dir(st: Study) -> Path:
    return Path("runs") / "studies" / st.name
