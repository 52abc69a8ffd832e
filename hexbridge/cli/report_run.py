"""``hexbridge report RUN_DIR``: the report of one run folder (the ``report`` command,
registered in :mod:`.study`, hands a run folder to :func:`report_run`)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from ..errors import ReportError
from .common import CliError


def add_arguments(rp) -> None:
    """The run report's options of ``hexbridge report``."""
    rp.add_argument("--animate", action="store_true",
                    help="run folder only: also an animation of the run (animation.gif; "
                         "slower, see docs)")


def is_for_runs(args) -> bool:
    """Whether ``hexbridge report``'s arguments are a run folder's (raises CliError for a
    run folder given with others, and for --animate without one)."""
    from ..report.run.report import is_run_dir

    runs = [is_run_dir(d) for d in args.study_dirs]
    if runs == [True]:
        return True
    if any(runs):
        raise CliError("a run folder is reported on its own: give one run folder, or one "
                       "or two study folders")
    if args.animate:
        raise CliError("--animate is for a run folder (written by hexbridge run)")
    return False


def report_run(args) -> int:
    from ..report.run.report import write_run_report

    if args.reference is not None:
        raise CliError("--reference is for study folders; a run folder has no configurations")
    run_dir = Path(args.study_dirs[0])
    bar = None
    if args.animate:
        from tqdm import tqdm

        bar = tqdm(unit="frame", desc="animation", file=sys.stderr, dynamic_ncols=True,
                   mininterval=0.5)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    t0 = time.perf_counter()
    try:
        rep = write_run_report(run_dir, args.out, animate=args.animate, progress=progress)
    except ReportError as exc:
        raise CliError(str(exc)) from None
    finally:
        if bar is not None:
            bar.close()
    print(f"report: {rep.html}")
    print(f"  figures {len(rep.figures)} in {rep.out / 'figures'}")
    if rep.animation is not None:
        print(f"  animation {rep.animation} ({rep.animation_s:.1f} s to make)")
    if rep.screenshots:
        print(f"  screenshots {len(rep.screenshots)} from {run_dir / 'screenshots'}")
    print(f"  {time.perf_counter() - t0:.1f} s")
    return 0
