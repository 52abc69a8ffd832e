"""The study commands of the CLI: ``study``, ``report`` and ``calibrate``.

Progress bars and summaries are printed here only; the library modules
(:mod:`hexbridge.study`, :mod:`hexbridge.report`) report
through callbacks and return values.
"""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

from ..errors import CalibrationError, ConfigError, FolderLocked, ReportError, StudyError
from ..outputs import OUTPUTS, STUDY_TABLE, SUMO_STARTS
from .common import CliError, CliInterrupted, plural, positive_int
from .kinds import check_file_for, check_report_dirs, check_study_file
from .report_run import add_arguments as _report_run_arguments
from .report_run import is_for_runs as _is_for_runs
from .report_run import report_run as _report_run


def add_commands(sub) -> None:
    st = sub.add_parser(
        "study", help="run a study (configurations x seeds) on Dask; resumes unfinished runs")
    st.add_argument("study", help="study TOML file (e.g. scenarios/studies/discounting.toml)")
    _run_args(st)
    st.add_argument("--report", action="store_true",
                    help="write the report (STUDY_DIR/report) when the runs are done")
    st.add_argument("--until-decided", action="store_true",
                    help="a claims file or a regime map: run its planned looks (seeds) one "
                         "after another until every claim (every cell of the map) is "
                         "decided or the last look is done; the verdicts of each look go "
                         "in STUDY_DIR/report/looks.csv")
    st.set_defaults(func=_cmd_study)

    rp = sub.add_parser("report", help="the report of a folder: a run's figures and HTML "
                                       "page; a study's tables, tests and figures (or two "
                                       "studies side by side); the page of an audit, of a "
                                       "claims folder (its verdicts) or of a capacity study; "
                                       "a calibration's fit; a regime map",
                        description="Write the report of a folder, chosen by what the folder "
                                    "holds: a run folder (hexbridge run), one or two study "
                                    "folders, an audit folder, a claims folder (the verdict "
                                    "page), a capacity study folder, a calibration study "
                                    "folder (the fit, as hexbridge calibrate --fit-only), or "
                                    "a regime folder (the regime map).")
    rp.add_argument("study_dirs", nargs="+", metavar="DIR",
                    help="one run folder (hexbridge run), one or two study folders "
                         "(hexbridge study), or one audit, claims, capacity, calibration "
                         "or regime study folder")
    rp.add_argument("--out", default=None, help="report folder (default DIR/report; a "
                                                "calibration's DIR/calibration)")
    rp.add_argument("--reference", default=None,
                    help="test every configuration against this one (default: the study's "
                         "reference, else every pair)")
    _report_run_arguments(rp)
    rp.set_defaults(func=_cmd_report)

    cal = sub.add_parser("calibrate", help="fixed-k_t sweeps at constant traffic volumes and "
                                           "the sigmoid fit of the best k_t")
    cal.add_argument("study", help="calibration study file (kind = \"calibration\"), or its "
                                   "study folder with --fit-only")
    _run_args(cal)
    cal.add_argument("--fit-only", action="store_true",
                     help="do not run anything: fit the runs already in the study folder")
    cal.set_defaults(func=_cmd_calibrate)


def _run_args(p) -> None:
    p.add_argument("--seeds", type=positive_int("--seeds"), default=None,
                   help="number of seeds: the study's first N, continued with the seeds "
                        "after its last (default: the study file's seeds; a claims file's "
                        "first look)")
    p.add_argument("--workers", type=positive_int("--workers"), default=None,
                   help="local worker processes (default: the number of CPUs, as "
                        "hexbridge.run_study)")
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="send the runs to this Dask scheduler (tcp://host:port) instead of a "
                        "local cluster; its workers must run one thread each and see --out")
    p.add_argument("--out", default=None,
                   help="study folder (default runs/studies/<study name>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--outputs", choices=OUTPUTS, default=None,
                   help="what each run writes beside its tables: lean (default; hexbridge "
                        "replay RUN_DIR writes its replay files afterwards) or full (also "
                        "SUMO's tripinfo, vehroute and statistics and the replay files)")
    p.add_argument("--sumo-start", choices=SUMO_STARTS, default=None,
                   help="reuse (default): a worker keeps its SUMO between runs that write "
                        "no SUMO output and loads its saved start state, the same tables; "
                        "fresh: SUMO started for every run")


def _load(args):
    from ..study import check_scheduler_address, load_study

    if args.scheduler is not None:  # --scheduler "" is an error, not the local cluster
        try:
            check_scheduler_address(args.scheduler)
        except ValueError as exc:
            raise CliError(str(exc)) from None
    check_study_file(args.study, args.command)  # a folder: what it is, what to do with it
    check_file_for(args.study, args.command, "comparison", "audit", "claims", "calibration",
                   "regimes")
    try:
        st = load_study(args.study)
        if args.seeds is not None:
            st = st.with_seeds(args.seeds)
    except ConfigError as exc:
        raise CliError(str(exc)) from None
    return st


def _run(st, args):
    from ..outputs import STUDY_OUTPUTS, STUDY_SUMO_START, holder_text, lock_holder
    from ..study import default_study_dir, run_study

    out = Path(args.out) if args.out else default_study_dir(st)
    if lock_holder(out) is not None:  # in use: the one line, before the study's header
        raise CliError(f"{out}: in use by {holder_text(out)}; nothing was written (wait for "
                       f"it to finish, or use another folder)")
    from ..study import default_workers

    workers = args.workers or default_workers()
    n_total = len(st.configs) * len(st.seeds)
    where = args.scheduler or f"{workers} local worker{'s' if workers != 1 else ''}"
    print(f"study {st.name}: {plural(len(st.configs), 'configuration')} x "
          f"{plural(len(st.seeds), 'seed')} = {plural(n_total, 'run')} on {where} -> {out}",
          file=sys.stderr)
    if st.audit is not None:
        n_cfg = sum(len(s["configs"]) for s in st.audit["studies"])
        what = "forms" if st.kind == "claims" else "variants"
        detail = (f"{len(st.audit['claims'])} claims" if st.kind == "claims"
                  else f"{len(st.audit['comparisons'])} comparisons")
        print(f"{st.kind} {st.name}: {len(st.audit['variants'])} {what} x {detail}; "
              f"{n_cfg} configurations of {len(st.audit['studies'])} studies, shared ones "
              f"run once per {what[:-1]}", file=sys.stderr)
    if st.regimes is not None:
        g = st.regimes
        print(f"regimes {st.name}: {len(g['rows'])} rows and the baseline x "
              f"{len(g['volumes'])} volumes; planned looks "
              f"{', '.join(map(str, g['looks']))} seeds", file=sys.stderr)
    if st.capacity is not None:
        c = st.capacity
        print(f"capacity {st.name}: holding.{c['limit']} at {len(c['values'])} values x "
              f"{len(c['demands'])} demands x {len(c['configs'])} configurations"
              + (f", and {len(c['mfd']['volumes'])} constant volumes each for the MFD"
                 if c["mfd"] else ""), file=sys.stderr)
    bar = None
    counts: dict[str, int] = {}
    started = time.time()

    def progress(done: int, total: int, row: dict) -> None:
        nonlocal bar
        counts[row["status"]] = counts.get(row["status"], 0) + 1
        if bar is None and not args.no_progress:  # made at the first run: kept runs known
            bar = study_bar(st.name, total, done - 1, started)
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(" ".join(f"{k}={v}" for k, v in sorted(counts.items())))
        if row["status"] == "error":
            msg = f"  {row['config']} seed {row['seed']}: error: {row['error']}"
            (bar.write(msg, file=sys.stderr) if bar is not None else print(msg, file=sys.stderr))

    def notify(line: str) -> None:
        print(f"  {line}", file=sys.stderr)

    # Ctrl-C stops the study (KeyboardInterrupt) even when it was started with SIGINT
    # ignored, as a background job of a script is: `hexbridge run` does the same
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        res = run_study(st, out, workers=workers, scheduler=args.scheduler, progress=progress,
                        notify=notify, outputs=args.outputs or STUDY_OUTPUTS,
                        sumo_start=args.sumo_start or STUDY_SUMO_START)
    except (StudyError, FolderLocked) as exc:
        raise CliError(str(exc)) from None
    except KeyboardInterrupt:
        raise CliInterrupted(_kept_note(out, args)) from None
    finally:
        signal.signal(signal.SIGINT, old)
        if bar is not None:
            bar.close()
    c = res.counts()
    print(f"study {st.name}: {plural(res.ran, 'run')} in {res.wall_s:.1f} s, {res.reused} kept "
          f"from before; " + ", ".join(f"{k} {v}" for k, v in sorted(c.items())))
    failed = res.table[res.table["status"] == "error"]
    for row in failed.head(5).itertuples():
        print(f"  failed: {row.config} seed {row.seed}: {row.error}")
    if len(failed) > 5:
        print(f"  ... {len(failed) - 5} more failed runs: see {res.study_dir / STUDY_TABLE}")
    print(f"  results  {res.study_dir}")
    return res


def study_bar(name: str, total: int, done: int, started: float, file=None):
    """The study's progress bar, made when its first run ends (``done`` runs kept from
    before): its clock starts at ``started`` (time.time() when the study started), so the
    first rate is that run over the time it took, not over the microseconds since the
    bar was made."""
    from tqdm import tqdm

    bar = tqdm(total=total, initial=done, unit="run", desc=name, file=file or sys.stderr,
               dynamic_ncols=True, mininterval=0.5)
    bar.start_t = bar.last_print_t = started
    return bar


def _kept_note(out: Path, args) -> str:
    """After Ctrl-C: how many runs the study folder keeps, and the command that goes on."""
    import pandas as pd

    from ..outputs import FINAL_STATUSES

    try:
        table = pd.read_parquet(out / STUDY_TABLE, columns=["status"])
    except (OSError, ValueError):  # stopped before its table: nothing is kept
        return f"no run finished; the same command starts again: {_again(args)}"
    kept = int(table["status"].isin(FINAL_STATUSES).sum())
    left = len(table) - kept
    return (f"{kept} of {len(table)} runs finished and are kept in {out}; the same command "
            f"runs the other {left}: {_again(args)}" if left else
            f"all {kept} runs finished and are kept in {out}")


def _again(args) -> str:
    import shlex

    return "hexbridge " + shlex.join(getattr(args, "argv", None) or [args.command, args.study])


def _cmd_study(args) -> int:
    if args.until_decided and args.seeds is not None:
        raise CliError("--until-decided: the seeds are the file's planned looks; give no "
                       "--seeds")
    st = _load(args)
    if args.until_decided:
        return _until_decided(st, args)
    res = _run(st, args)
    if st.kind == "calibration":
        _fit(res.study_dir)
    elif args.report:
        _report([res.study_dir], None, None)
    else:
        print(f"  report   hexbridge report {res.study_dir}")
    return 1 if (res.table["status"] == "error").any() else 0


def _until_decided(st, args) -> int:
    from ..api import run_until_decided
    from ..report.claims.report import write_claims_report

    if st.kind == "regimes":
        return _regimes_until_decided(st, args)
    if st.kind != "claims":
        raise CliError(f"--until-decided: for a claims file (kind = \"claims\") or a "
                       f"regime map (kind = \"regimes\"); {args.study} is a {st.kind} "
                       f"study")

    def on_look(n: int, verdicts) -> None:
        c = verdicts["verdict"].value_counts()
        print(f"look {n} seeds: " + ", ".join(f"{int(c.get(k, 0))} {k}" for k in
                                               ("holds", "fails", "undecided"))
              + f" (of {len(verdicts)} claim x form)")

    try:
        res, n, _verdicts = run_until_decided(st, run_look=lambda s: _run(s, args),
                                              on_look=on_look)
        rep = write_claims_report(res.study_dir, seeds=n)
    except (ReportError, ConfigError) as exc:
        raise CliError(str(exc)) from None
    print(f"claims report: {rep.html}")
    _print_refused(res.study_dir, rep.damaged)
    print(f"  {rep.look_note}")
    print(f"  looks   {rep.out / 'looks.csv'}")
    return 1 if (res.table["status"] == "error").any() else 0


def _regimes_until_decided(st, args) -> int:
    from ..api import run_until_decided
    from ..report.regimes import write_regimes_report

    def on_look(n: int, cells) -> None:
        c = cells["verdict"].value_counts()
        print(f"look {n} seeds: " + ", ".join(f"{int(c.get(k, 0))} {k}" for k in
                                               ("pays", "costs", "no difference",
                                                "undecided"))
              + f" (of {len(cells)} cells)")

    try:
        res, n, _cells = run_until_decided(st, run_look=lambda s: _run(s, args),
                                           on_look=on_look)
        rep = write_regimes_report(res.study_dir, seeds=n)
    except (ReportError, ConfigError) as exc:
        raise CliError(str(exc)) from None
    _print_regimes(rep)
    return 1 if (res.table["status"] == "error").any() else 0


def _print_regimes(rep, folder=None) -> None:
    print(f"regime map: {rep.html}")
    _print_refused(folder if folder is not None else rep.out.parent, rep.damaged)
    print(f"  {rep.look_note}")
    for a in rep.answers["answer"]:
        print(f"  {a}")
    for p in rep.tables:
        print(f"  table   {p}")
    looks = rep.out / "looks.csv"
    if looks.is_file():
        print(f"  looks   {looks}")


def _report(dirs, out, reference) -> None:
    """The report of study, audit, claims, capacity or calibration folders (the kind
    chosen by hexbridge.api.write_folder_report, as make_report does), and its lines."""
    from ..api import write_folder_report

    try:
        kind, rep = write_folder_report(dirs, out, reference=reference)
    except (ReportError, ConfigError) as exc:
        raise CliError(str(exc).replace("no reference", "no --reference")) from None
    {"study": _print_study, "regimes": _print_regimes, "audit": _print_audit,
     "claims": _print_claims,
     "capacity": _print_capacity, "calibration": _print_fit}[kind](rep, dirs[0])


def _print_study(rep, _folder) -> None:
    print(f"report: {rep.html}")
    for d in rep.studies:
        _print_refused(d.dir, d.damaged)
        if d.study_running and d.pending:
            print(f"  still running: {d.dir}: {d.pending} runs not finished yet "
                  f"({d.running} running now), left out of this report")
    for p in rep.tables:
        print(f"  table   {p}")
    print(f"  figures {len(rep.figures)} in {rep.out / 'figures'}")


def _print_refused(folder, damaged) -> None:
    """One line per finished run a report refused (hexbridge.outputs.refused_run)."""
    for line in damaged:
        print(f"  refused {folder}: run {line}")


def _print_audit(rep, folder) -> None:
    print(f"audit report: {rep.html}")
    _print_refused(folder, rep.damaged)
    print(f"  tables  {len(rep.tables)} CSV files in {rep.out}")
    print(f"  figures {len(rep.figures)} forest plots in {rep.out / 'figures'}")


def _print_claims(rep, folder) -> None:
    c = rep.verdicts["verdict"].value_counts()
    print(f"claims report: {rep.html}")
    _print_refused(folder, rep.damaged)
    print(f"  {rep.look_note}")
    print("  verdicts: " + ", ".join(f"{int(c.get(k, 0))} {k}" for k in
                                     ("holds", "fails", "undecided")))
    for p in rep.tables:
        print(f"  table   {p}")
    print(f"  figures {len(rep.figures)} forest plots in {rep.out / 'figures'}")


def _print_capacity(rep, folder) -> None:
    print(f"capacity report: {rep.html}")
    _print_refused(folder, rep.damaged)
    for b in rep.agreement.itertuples(index=False):
        print(f"  {b.config} / {b.demand}: best limit {b.best_limit:g}, MFD critical "
              f"accumulation {b.critical_accumulation:.1f}: agrees {b.agrees}")
    print(f"  tables  {len(rep.tables)} CSV files in {rep.out}")
    print(f"  figures {len(rep.figures)} in {rep.out / 'figures'}")


def _cmd_report(args) -> int:
    if _is_for_runs(args):  # a run folder: hexbridge/cli/report_run.py
        return _report_run(args)
    check_report_dirs(args.study_dirs)  # missing, a file, or a folder of another kind
    if len(args.study_dirs) > 2:
        raise CliError(f"at most two study folders, got {len(args.study_dirs)}")
    _report([Path(d) for d in args.study_dirs], args.out, args.reference)
    return 0


def _fit(study_dir: Path) -> None:
    from ..report import write_calibration

    try:
        cal = write_calibration(study_dir)
    except (CalibrationError, ConfigError) as exc:
        raise CliError(str(exc)) from None
    _print_fit(cal, study_dir)


def _print_fit(cal, folder) -> None:
    if cal.fit is not None:
        f = cal.fit
        print(f"calibration fit: k_t = {f.k_max:.4g} / (1 + exp(-(rho / {f.slope:.4g} - "
              f"{f.intercept:.4g})))  (rho in aircraft per sq mi)")
    else:
        print(f"calibration fit: none ({cal.fit_message})")
    _print_refused(folder, cal.damaged)
    for w in cal.warnings:
        print(f"  warning: {w}")
    print(f"  best k_t per volume  {cal.files['best']}")
    if "toml" in cal.files:
        print(f"  [kt] snippet         {cal.files['toml']}  (hexbridge run SCENARIO "
              f"--overrides {cal.files['toml']})")
    print(f"  figure               {cal.files['figure']}")
    print(f"  report               {cal.files['html']}")


def _cmd_calibrate(args) -> int:
    if args.fit_only:
        d = Path(args.study)
        if d.is_file():
            from ..study import default_study_dir, load_study

            try:
                st = load_study(d)
            except ConfigError as exc:
                raise CliError(str(exc)) from None
            d = Path(args.out) if args.out else default_study_dir(st)
        _fit(d)
        return 0
    st = _load(args)
    if st.kind != "calibration":
        raise CliError(f"{args.study}: not a calibration study (kind = \"calibration\"); "
                       f"use hexbridge study {args.study}")
    res = _run(st, args)
    _fit(res.study_dir)
    return 1 if (res.table["status"] == "error").any() else 0
