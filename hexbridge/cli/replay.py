"""The ``replay`` command of the CLI: a run folder's replay files (``run.sumocfg``,
``routes.rou.xml``) rebuilt from its tables, and optionally SUMO alone run on them."""

from __future__ import annotations

import argparse

from .common import CliError
from .kinds import check_run_dir


def add_commands(sub) -> None:
    rp = sub.add_parser("replay", help="write a run folder's run.sumocfg and routes.rou.xml "
                                       "from its tables (a lean study run has none), and "
                                       "with --sumo replay it in SUMO alone")
    rp.add_argument("run_dir", help="run folder (hexbridge run --out, or a study's "
                                    "runs/CONFIG-sSEED)")
    rp.add_argument("--sumo", action="store_true",
                    help="then run sumo -c run.sumocfg, writing RUN_DIR/replay-tripinfo.xml, "
                         "and compare its arrivals with the run's")
    rp.set_defaults(func=_cmd_replay)


def _cmd_replay(args: argparse.Namespace) -> int:
    from ..errors import FolderLocked, RunError
    from ..outputs import acquire
    from ..sumo.rebuild import REPLAY_TRIPINFO, arrival_drift, rebuild_replay, run_replay

    d = check_run_dir(args.run_dir, "replay")  # a file or another kind of folder
    try:
        with acquire(d, "hexbridge replay"):
            cfg, n = rebuild_replay(d)
    except (RunError, FolderLocked) as exc:
        raise CliError(str(exc)) from None
    except OSError as exc:
        raise CliError(f"{d}: cannot write the replay files ({exc.strerror})") from None
    print(f"wrote {cfg} and {d / 'routes.rou.xml'} ({n} vehicles): sumo -c {cfg}")
    if not args.sumo:
        return 0
    try:
        cpu = run_replay(cfg, {"tripinfo-output": d / REPLAY_TRIPINFO,
                               "tripinfo-output.write-unfinished": "true"})
        drift = arrival_drift(d, d / REPLAY_TRIPINFO)
    except RunError as exc:
        raise CliError(str(exc)) from None
    print(f"replayed in SUMO alone ({cpu:.2f} s CPU): {drift}")
    return 0
