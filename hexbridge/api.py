"""The Python API: drive hexbridge from Python as the command line does from a shell.

``hexbridge.run``, ``hexbridge.load_run``, ``hexbridge.run_study``,
``hexbridge.run_until_decided``, ``hexbridge.make_report`` and ``hexbridge.netgen``
(exposed by the package, imported on first use); see docs/api.md. Errors are those of
:mod:`hexbridge.errors`, each one line (for bad input, naming the field).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from .errors import ConfigError, RunError
from .model.config import (
    Scenario,
    apply_overrides,
    load_scenario,
    load_toml,
    scenario_from_dict,
)
from .outputs import RESOLVED_CONFIG, TABLES, load_tables, read_marker

PathLike = str | os.PathLike[str]
ScenarioLike = Scenario | Mapping[str, Any] | PathLike


@dataclass
class Run:
    """A finished (or interrupted) run: its folder, its ``run.json`` and its tables.

    ``tables`` maps ``aircraft``, ``traversals``, ``decisions``, ``timeseries``,
    ``kt`` and ``holds`` to DataFrames (the Parquet tables of the folder); each is
    also an attribute (``run.aircraft``). ``result`` is the controller's
    :class:`hexbridge.sim.controller.RunResult` for a run made in this process
    (None for one read with :func:`load_run`).
    """

    dir: Path
    scenario: Scenario
    marker: dict[str, Any]
    tables: dict[str, pd.DataFrame]
    result: Any = field(default=None, repr=False)

    @property
    def status(self) -> str:
        """complete, gridlock, stalled, max_time, interrupted or error."""
        return str(self.marker.get("status", "unknown"))

    @property
    def end_s(self) -> float:
        return float(self.marker.get("end_s", float("nan")))

    @property
    def message(self) -> str:
        return str(self.marker.get("message", ""))

    def report(self, out: PathLike | None = None, *, animate: bool = False) -> Any:
        """The run's report (:func:`make_report` of its folder)."""
        return make_report(self.dir, out, animate=animate)

    def __getattr__(self, name: str) -> pd.DataFrame:
        if name in TABLES:
            return self.tables[name]
        raise AttributeError(name)


def scenario(scenario_or_path: ScenarioLike, seed: int | None = None,
             overrides: Mapping[str, Any] | None = None) -> Scenario:
    """A validated scenario from a TOML file, a dict of its sections, or a Scenario,
    with dotted-key ``overrides`` (``{"kt.mode": "fixed"}``) and ``seed`` applied.
    Raises ConfigError naming the key."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ConfigError(f"seed: must be an integer >= 0, got {seed!r}")
    if isinstance(scenario_or_path, (str, os.PathLike)):
        return load_scenario(scenario_or_path, overrides, seed=seed)
    if isinstance(scenario_or_path, Scenario):
        data = scenario_or_path.to_dict()
    elif isinstance(scenario_or_path, Mapping):
        data = dict(scenario_or_path)
    else:
        raise ConfigError(f"scenario: a Scenario, a dict or a TOML path, got "
                          f"{type(scenario_or_path).__name__}")
    data = apply_overrides(data, dict(overrides or {}))
    if seed is not None:
        data["seed"] = seed
    return scenario_from_dict(data)


def run(scenario_or_path: ScenarioLike, seed: int | None = None,
        overrides: Mapping[str, Any] | None = None, *, out: PathLike | None = None,
        check_invariants: bool = False, net_dir: PathLike | None = None,
        gui: bool = False, gui_delay_ms: float = 0.0,
        screenshots: PathLike | bool | None = None, screenshot_every_s: float = 300.0,
        progress: Callable[[float, int, int], None] | None = None) -> Run:
    """Run one scenario in SUMO and return it with its tables as DataFrames.

    ``out`` is the run folder (default ``runs/<name>-s<seed>``, as ``hexbridge run``);
    ``progress(t_s, arrived, total)`` is called after every controller step. ``gui``
    runs it in sumo-gui (needs a display), waiting ``gui_delay_ms`` after every step;
    ``screenshots`` (a folder, or True for ``<out>/screenshots``) saves a PNG of the
    view every ``screenshot_every_s`` simulated seconds (as ``--gui``, ``--gui-delay``,
    ``--screenshot``, ``--every``). Raises ConfigError (bad scenario), SumoError or
    RunError (the folder is marked as failed).
    """
    from .sim.run import default_run_dir, run_scenario

    sc = scenario(scenario_or_path, seed, overrides)
    res, folder = run_scenario(sc, out if out is not None else default_run_dir(sc), gui=gui,
                               check_invariants=check_invariants, progress=progress,
                               net_dir=net_dir, gui_delay_ms=gui_delay_ms,
                               screenshots=screenshots, screenshot_every_s=screenshot_every_s)
    return Run(folder, sc, read_marker(folder) or {}, load_tables(folder), res)


def load_run(run_dir: PathLike) -> Run:
    """A run folder written by :func:`run` or ``hexbridge run``, read back: its
    scenario (``config.resolved.toml``), ``run.json`` and tables. Raises RunError when
    the folder holds no run."""
    d = Path(run_dir)
    marker = read_marker(d)
    if marker is None or not (d / RESOLVED_CONFIG).is_file():
        raise RunError(f"{d}: not a run folder (no run.json or {RESOLVED_CONFIG})")
    data = load_toml(d / RESOLVED_CONFIG)
    data.pop("versions", None)
    data.pop("network", None)
    data.pop("policy", None)  # the policy's record (docs/policies.md)
    try:
        tables = load_tables(d)
    except FileNotFoundError as exc:
        raise RunError(str(exc)) from None
    return Run(d, scenario_from_dict(data), marker, tables)


def run_study(study_or_path: Any, out: PathLike | None = None, *, seeds: int | None = None,
              workers: int | None = None, scheduler: str | None = None,
              progress: Callable[[int, int, dict[str, Any]], None] | None = None,
              notify: Callable[[str], None] | None = None, outputs: str | None = None,
              sumo_start: str | None = None) -> Any:
    """Run a study file (or a :class:`hexbridge.study.Study`) on Dask, resuming what a
    previous call left unfinished; returns its :class:`hexbridge.study.StudyResult`
    (``.table``: one row per run, ``.study_dir``). ``seeds``: the study's first N seeds;
    ``out``: the study folder (default ``runs/studies/<name>``); ``workers``: local
    worker processes (default one per CPU, as ``hexbridge study``); ``notify(line)``: what
    the user should know before the runs start (damaged runs run again); ``outputs``:
    ``"lean"`` (the default: tables, config and run.json; ``hexbridge replay RUN_DIR``
    writes a run's replay files afterwards) or ``"full"`` (also SUMO's XML outputs and
    the replay files, as ``hexbridge run`` writes); ``sumo_start``: ``"reuse"`` (the
    default: a worker keeps its SUMO between runs that write no SUMO output, the same
    tables) or ``"fresh"`` (SUMO started for every run)."""
    from .outputs import STUDY_OUTPUTS, STUDY_SUMO_START
    from .study import Study, default_study_dir, load_study
    from .study import run_study as _run_study

    st = study_or_path if isinstance(study_or_path, Study) else load_study(study_or_path)
    if seeds is not None:
        st = st.with_seeds(seeds)
    folder = Path(out) if out is not None else default_study_dir(st)
    return _run_study(st, folder, workers=workers, scheduler=scheduler, progress=progress,
                      notify=notify, outputs=outputs or STUDY_OUTPUTS,
                      sumo_start=sumo_start or STUDY_SUMO_START)


def make_report(dirs: PathLike | list[PathLike] | tuple[PathLike, ...],
                out: PathLike | None = None, *, animate: bool = False, frame_s: float | None = None,
                reference: str | None = None) -> Any:
    """The report that ``hexbridge report`` writes for the folder(s) ``dirs``, chosen by
    what they hold (:func:`report_kind`; default folder ``DIR/report``).

    A run folder gives a :class:`hexbridge.report.run.report.RunReport` (``.html``,
    ``.figures``, ``.animation`` with ``animate``: ``frame_s`` simulated seconds between
    frames, by default a multiple of 10 s keeping it to 300 frames; ``.screenshots``: the
    PNGs of ``RUN_DIR/screenshots``); one or two study folders a
    :class:`hexbridge.report.Report` (``reference`` as ``--reference``); a claims folder
    a :class:`hexbridge.report.claims.report.ClaimsReport` (``.verdicts``,
    ``.comparisons``, ``.html``); an audit folder an ``AuditReport``, a capacity study
    folder a ``CapacityReport``, a calibration study folder the fit's
    :class:`hexbridge.report.CalibrationResult` (default folder ``DIR/calibration``, as
    ``hexbridge calibrate --fit-only``), a regime folder a
    :class:`hexbridge.report.regimes.RegimesReport` (``.cells``, ``.answers``, ``.best``,
    ``.html``). Raises ReportError."""
    return write_folder_report(dirs, out, animate=animate, frame_s=frame_s,
                               reference=reference)[1]


# the folder kinds that are reported alone (one folder, no reference), each with its
# test and what the one-line errors call it
_ALONE = (("regimes", "a regime folder"), ("claims", "a claims folder"),
          ("audit", "an audit folder"),
          ("capacity", "a capacity study folder"),
          ("calibration", "a calibration study folder"))


def _is_calibration_dir(d: Path) -> bool:
    import tomllib

    from .outputs import STUDY_RESOLVED

    try:
        return tomllib.loads((d / STUDY_RESOLVED).read_text(encoding="utf-8")).get(
            "kind") == "calibration"
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False


def _paths(dirs: PathLike | list[PathLike] | tuple[PathLike, ...]) -> list[Path]:
    return [Path(d) for d in dirs] if isinstance(dirs, (list, tuple)) else [Path(dirs)]


def report_kind(dirs: PathLike | list[PathLike] | tuple[PathLike, ...]) -> str:
    """Which report ``hexbridge report`` (and :func:`make_report`) writes for ``dirs``:
    ``run``, ``regimes``, ``claims``, ``audit``, ``capacity``, ``calibration`` or ``study`` (one or
    two study folders). Raises ReportError for a run folder given with others."""
    from .errors import ReportError
    from .report.audit.report import is_audit_dir
    from .report.capacity.report import is_capacity_dir
    from .report.claims.data import is_claims_dir
    from .report.regimes import is_regimes_dir
    from .report.run.report import is_run_dir

    paths = _paths(dirs)
    runs = [is_run_dir(p) for p in paths]
    if runs == [True]:
        return "run"
    if any(runs):
        raise ReportError("a run folder is reported on its own: give one run folder, or one "
                          "or two study folders")
    tests = {"regimes": is_regimes_dir, "claims": is_claims_dir, "audit": is_audit_dir,
             "capacity": is_capacity_dir,
             "calibration": _is_calibration_dir}
    for kind, _what in _ALONE:  # a claims folder has an audit's plan too: claims first
        if any(tests[kind](p) for p in paths):
            return kind
    return "study"


def write_folder_report(dirs: PathLike | list[PathLike] | tuple[PathLike, ...],
                        out: PathLike | None = None, *, reference: str | None = None,
                        animate: bool = False, frame_s: float | None = None,
                        progress: Callable[[int, int], None] | None = None) -> tuple[str, Any]:
    """The one dispatch of ``hexbridge report`` and :func:`make_report`: (the
    :func:`report_kind` of ``dirs``, the report written). ``progress(frame, frames)``:
    the run report's animation. Raises ReportError (ConfigError for a damaged study
    file)."""
    from .errors import CalibrationError, ReportError

    paths = _paths(dirs)
    kind = report_kind(paths)
    if kind == "run":
        from .report.run.report import write_run_report

        if reference is not None:
            raise ReportError("reference: for study folders; a run folder has no "
                              "configurations")
        return kind, write_run_report(paths[0], out, animate=animate, frame_s=frame_s,
                                      progress=progress)
    if animate:
        raise ReportError(f"animate: for a run folder (written by hexbridge run); "
                          f"{paths[0]} is not one")
    if kind == "study":
        from .report import write_report

        return kind, write_report(paths, out, reference=reference)
    what = dict(_ALONE)[kind]
    if len(paths) != 1 or reference is not None:
        raise ReportError(f"{paths[0]}: {what} is reported alone: one folder, no reference")
    if kind == "regimes":
        from .report.regimes import write_regimes_report as write
    elif kind == "claims":
        from .report.claims.report import write_claims_report as write
    elif kind == "audit":
        from .report.audit.report import write_audit_report as write
    elif kind == "capacity":
        from .report.capacity.report import write_capacity_report as write
    else:
        from .report.calibration.report import write_calibration as write
    try:
        return kind, write(paths[0], out)
    except CalibrationError as exc:
        raise ReportError(str(exc)) from None


def netgen(rings: int = 5, edge_miles: float = 2.5, out: PathLike | None = None,
           origin_lonlat: tuple[float, float] | None = None, *, force: bool = False) -> Path:
    """Write the SUMO network of the grid into ``out`` (``hex.net.xml``, its plain XML,
    ``edges.parquet``); returns the network file. ``out`` is required, as
    ``hexbridge netgen --out``: there is no default, so the committed ``sumo_net/`` is
    never rewritten by accident; a folder holding a network is replaced, any other
    non-empty folder refused unless ``force``. ``origin_lonlat``: geo-reference it (the
    centre cell at that longitude, latitude). Raises NetgenError."""
    from .errors import NetgenError
    from .sumo.netgen import META_FILE, generate_network

    if out is None:
        raise NetgenError("out: required, the folder to write the network into (there is "
                          "no default, so the committed sumo_net/ is never rewritten by "
                          "accident)")
    folder = Path(out)
    if (folder.is_dir() and any(folder.iterdir()) and not (folder / META_FILE).is_file()
            and not force):
        raise NetgenError(f"out: {folder} is not empty and holds no hexbridge network (no "
                          f"{META_FILE}); give an empty or new folder, or force=True")
    return Path(generate_network(rings, edge_miles, folder, origin_lonlat=tuple(
        origin_lonlat or ())))


def run_until_decided(study_or_path: Any, out: PathLike | None = None, *,
                      workers: int | None = None, scheduler: str | None = None,
                      progress: Callable[[int, int, dict[str, Any]], None] | None = None,
                      notify: Callable[[str], None] | None = None,
                      run_look: Callable[[Any], Any] | None = None,
                      on_look: Callable[[int, pd.DataFrame], None] | None = None
                      ) -> tuple[Any, int, pd.DataFrame]:
    """Run a claims file or a regime map look by look until every claim is decided in
    every form (every cell of the map is decided), or the last planned look is done
    (``hexbridge study FILE --until-decided``).

    Each look runs the study's first N seeds (finished runs are kept, as on any resume),
    evaluates the verdicts, adds them to ``STUDY_DIR/report/looks.csv`` and calls
    ``on_look(seeds, verdicts)``. ``run_look(study)`` runs one look (default
    :func:`run_study` with ``out``, ``workers``, ``scheduler``, ``progress``, ``notify``)
    and returns its StudyResult. Returns (the last look's StudyResult, its seeds, its
    verdicts: one row per claim x form, or per cell of the map). Raises ConfigError for
    a study of another kind."""
    from .study import Study, load_study

    st = study_or_path if isinstance(study_or_path, Study) else load_study(study_or_path)
    if st.kind == "regimes" and st.regimes:
        from .report.regimes import all_decided, append_look, evaluate_regimes

        looks, evaluate = st.regimes["looks"], evaluate_regimes
    elif st.kind == "claims" and st.audit:
        from .report.claims.evaluate import all_decided, evaluate_claims
        from .report.claims.report import append_look

        looks, evaluate = st.audit["looks"], evaluate_claims
    else:
        raise ConfigError(f"--until-decided: for a claims file (kind = \"claims\") or a "
                          f"regime map (kind = \"regimes\"); {st.name} is a {st.kind} "
                          f"study")
    if run_look is None:
        def run_look(s: Any) -> Any:
            return run_study(s, out, workers=workers, scheduler=scheduler,
                             progress=progress, notify=notify)
    res, n, verdicts = None, 0, pd.DataFrame()
    for n in looks:
        res = run_look(st.with_seeds(int(n)))
        verdicts = evaluate(res.study_dir, int(n))
        append_look(res.study_dir / "report", int(n), verdicts)
        if on_look is not None:
            on_look(int(n), verdicts)
        if all_decided(verdicts):
            break
    return res, int(n), verdicts
