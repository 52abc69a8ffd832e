"""The ``run`` command of the CLI: one scenario in SUMO, with a progress bar and a
summary (printed here only)."""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from pathlib import Path

from ..errors import FolderLocked, NetgenError, RunError, SumoError
from ..sumo.gui import (
    DEFAULT_EVERY_S,
    SCREENSHOT_DIR,
    check_delay,
    check_every,
    is_screenshot,
)
from .common import CliError, seed_int
from .kinds import check_file_for


def add_commands(sub) -> None:
    r = sub.add_parser("run", help="run one scenario in SUMO with the hexbridge controller")
    r.add_argument("scenario", help="scenario TOML file (e.g. scenarios/paper.toml)")
    r.add_argument("--seed", type=seed_int, default=None,
                   help="override the scenario's seed (an integer >= 0)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set kt.mode=fixed (repeatable)")
    r.add_argument("--out", default=None, help="run folder (default runs/<scenario>-s<seed>); "
                   "an earlier run there is replaced, any other non-empty folder refused")
    r.add_argument("--overrides", action="append", default=[], metavar="FILE",
                   help="a TOML file of sections whose keys override the scenario's, e.g. "
                        "the kt-fit.toml of hexbridge calibrate (applied before --set)")
    r.add_argument("--force", action="store_true",
                   help="write into a non-empty folder that holds no hexbridge run")
    r.add_argument("--gui", action="store_true",
                   help="run through traci in sumo-gui (needs a display; started at once, "
                        "closed at the end)")
    r.add_argument("--gui-delay", default=None, metavar="MS",
                   help="with --gui: wait MS milliseconds after every simulation step, to "
                        "watch the traffic move (default 0)")
    r.add_argument("--screenshot", nargs="?", const=True, default=None, metavar="DIR",
                   help="with --gui: save PNG pictures of the sumo-gui view into DIR "
                        "(default RUN_DIR/screenshots), named t<seconds>s.png")
    r.add_argument("--every", default=None, metavar="S",
                   help=f"with --screenshot: one picture every S seconds of simulated time "
                        f"(default {DEFAULT_EVERY_S:g})")
    r.add_argument("--net", default=None, metavar="DIR",
                   help="use the network in DIR (from hexbridge netgen) instead of the cache")
    r.add_argument("--check-invariants", action="store_true",
                   help="check the model's invariants: while running (capacity, "
                        "conservation, holds stand still, k_t density), in SUMO (no "
                        "teleports) and on the tables at the end (conservation, continuity, "
                        "capacity, decisions, holding, entries, flight, timeseries, pattern "
                        "map, k_t, optimal decisions); the summary and run.json list them")
    r.add_argument("--stepping", choices=("event", "every"), default="event",
                   help=argparse.SUPPRESS)
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_run)


def _float(text: str | None, default: float) -> float | str:
    """``text`` as a number (a word stays a word, for the check's one-line error)."""
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        return text


def _gui_options(args) -> dict:
    """run_scenario's sumo-gui keywords from --gui-delay, --screenshot and --every."""
    if not args.gui:
        for opt, value in (("--screenshot", args.screenshot), ("--gui-delay", args.gui_delay)):
            if value is not None:
                raise CliError(f"{opt}: needs --gui (it is a sumo-gui option); run with "
                               f"--gui under a display, e.g. xvfb-run -a hexbridge run ... "
                               f"--gui {opt}")
    if args.every is not None and args.screenshot is None:
        raise CliError("--every: needs --screenshot (it is the interval between pictures)")
    try:
        delay = check_delay(_float(args.gui_delay, 0.0))
        every = check_every(_float(args.every, DEFAULT_EVERY_S))
    except ValueError as exc:
        raise CliError(str(exc)) from None
    return {"gui_delay_ms": delay, "screenshots": args.screenshot,
            "screenshot_every_s": every}


def load_cli_scenario(path: str, sets: list[str], seed: int | None,
                      files: list[str] | tuple[str, ...] = ()):
    from ..model.config import ConfigError, load_overrides, load_scenario, parse_override

    check_file_for(path, "run", "scenario")  # a study file: say so, and which command
    try:
        overrides: dict = {}
        for f in files:  # --overrides FILE, before any --set
            overrides.update(load_overrides(f))
        overrides.update(parse_override(s) for s in sets)
        if seed is not None and seed < 0:
            raise ConfigError(f"--seed: must be an integer >= 0, got {seed}")
        return load_scenario(path, overrides, seed=seed)
    except ConfigError as exc:
        raise CliError(str(exc)) from None


def _cmd_run(args) -> int:
    from ..outputs import FINAL_STATUSES
    from ..sim.run import default_run_dir, run_scenario

    gui_opts = _gui_options(args)
    sc = load_cli_scenario(args.scenario, args.set, args.seed, args.overrides)
    out = Path(args.out) if args.out else default_run_dir(sc)
    earlier = _earlier_run(out, sc)
    bar = None
    shown = 0  # the arrivals the bar shows
    drawn_at = 0.0  # when it was last drawn (time.monotonic)
    latest_t = 0.0  # the simulated time of the latest call

    def progress(t: float, arrived: int, total: int) -> None:
        """Called at every step the run advances SUMO to: the bar is drawn when an
        aircraft arrived or every half second, not at every call."""
        nonlocal bar, shown, drawn_at, latest_t
        if bar is None:  # made once the run really runs: no empty bar before an error
            from tqdm import tqdm

            bar = tqdm(total=total, unit="ac", desc=f"{sc.name} s{sc.seed}", file=sys.stderr,
                       dynamic_ncols=True, mininterval=0.5)
        latest_t = t
        now = time.monotonic()
        if arrived == shown and now - drawn_at < 0.5 and bar.total == total:
            return
        drawn_at = now
        bar.total = total
        bar.set_postfix_str(f"t={t:,.0f}s", refresh=False)
        if arrived != shown:
            bar.update(arrived - shown)
            shown = arrived
        else:
            bar.refresh()

    old = signal.getsignal(signal.SIGINT)
    t0 = time.perf_counter()
    try:
        res, out = run_scenario(sc, out, gui=args.gui, check_invariants=args.check_invariants,
                                stepping=args.stepping,
                                progress=None if args.no_progress else progress, net_dir=args.net,
                                force=args.force, **gui_opts)
        latest_t = res.end_s  # the bar closes at the run's end
    except (SumoError, RunError, NetgenError, FolderLocked) as exc:
        raise CliError(str(exc)) from None
    finally:
        signal.signal(signal.SIGINT, old)
        if bar is not None:
            bar.set_postfix_str(f"t={latest_t:,.0f}s", refresh=False)
            bar.close()
    wall = time.perf_counter() - t0
    ac = res.aircraft
    arrived = [a for a in ac if a["status"] == "arrived"]
    mean_travel = sum(a["travel_s"] for a in arrived) / len(arrived) if arrived else math.nan
    entered = [a for a in ac if not math.isnan(a["entry_s"])]
    mean_delay = (sum(a["entry_delay_s"] for a in entered) / len(entered)) if entered else math.nan
    ent = res.timeseries[-1]["entropy"] if res.timeseries else math.nan
    by_status: dict[str, int] = {}
    for a in ac:
        by_status[a["status"]] = by_status.get(a["status"], 0) + 1
    print(f"run {sc.name} seed {sc.seed}: {res.status}" + (f" ({res.message})" if res.message
                                                          and res.status != "complete" else ""))
    print(f"  aircraft        {len(arrived)}/{len(ac)} arrived  "
          + "  ".join(f"{k}={v}" for k, v in sorted(by_status.items())))
    print(f"  mean travel     {mean_travel:.1f} s (arrived aircraft)")
    print(f"  mean entry delay {mean_delay:.1f} s (entered aircraft)")
    print(f"  final entropy   {ent:.3f} bits (cumulative map)")
    print(f"  wall time       {wall:.2f} s in run_scenario (folder, SUMO, tables, replay "
          f"files); "
          f"{res.wall_s:.2f} s of it the simulation loop (run.json wall_s); "
          f"sim end t={res.end_s:,.0f} s")
    _print_invariants(out)
    if args.screenshot is not None:
        folder = out / SCREENSHOT_DIR if args.screenshot is True else Path(args.screenshot)
        n = sum(1 for p in folder.iterdir() if is_screenshot(p.name)) if folder.is_dir() else 0
        print(f"  screenshots     {n} in {folder}")
    print(f"  results         {out}")
    _print_replaced(out, earlier)
    return 0 if res.status in FINAL_STATUSES else 130


def _print_replaced(out: Path, earlier: str | None) -> None:
    """The summary's line of the earlier run the folder held (:func:`_earlier_run`)."""
    if earlier is not None:
        print(f"  replaced        the earlier run in {out} ({earlier}); --out DIR keeps a run "
              f"beside another")


def _flat(data: dict, prefix: str = "") -> dict:
    flat: dict = {}
    for k, v in data.items():
        if isinstance(v, dict):
            flat.update(_flat(v, f"{prefix}{k}."))
        else:
            flat[f"{prefix}{k}"] = v
    return flat


def _earlier_run(out: Path, sc) -> str | None:
    """None when ``out`` holds no run, else what the run there was against ``sc``: the
    keys that differ (``kt.mode fixed, now adaptive``) or ``the same settings``."""
    from ..model.config import ConfigError, load_toml
    from ..outputs import RESOLVED_CONFIG, RUN_MARKER

    if not ((out / RUN_MARKER).is_file() or (out / RESOLVED_CONFIG).is_file()):
        return None
    try:
        old = load_toml(out / RESOLVED_CONFIG)
    except ConfigError:  # missing or damaged: the run there is replaced all the same
        return f"its {RESOLVED_CONFIG} unreadable"
    for record in ("versions", "network", "policy"):  # what the run recorded, not settings
        old.pop(record, None)
    before, now = _flat(old), _flat(sc.to_dict())
    diff = [k for k in sorted(set(before) | set(now)) if before.get(k) != now.get(k)]
    if not diff:
        return "the same settings"
    shown = ", ".join(f"{k} {before.get(k, 'unset')}, now {now.get(k, 'unset')}"
                      for k in diff[:3])
    return shown + (f" and {len(diff) - 3} more keys" if len(diff) > 3 else "")


def _print_invariants(out: Path) -> None:
    """The summary's line of the invariants checked (``run.json``'s ``invariants``, there
    with --check-invariants): which ran, and that they passed."""
    from ..outputs import read_marker

    inv = (read_marker(out) or {}).get("invariants")
    if not inv:
        return
    n = len(inv["while_running"]) + len(inv["sumo"]) + len(inv["tables"])
    print(f"  invariants      all {n} passed: while running "
          f"{', '.join(inv['while_running'])}; SUMO {', '.join(inv['sumo'])}; on the tables "
          f"{', '.join(inv['tables'])}")
