"""A run's trajectories on the columns of the ``traffic`` library (``traffic.core.
Traffic``, OpenSky-style): one row per aircraft per sample, ``trajectories.parquet``.

Positions come from SUMO's own ``fcd.xml`` when the run wrote it (``output.fcd =
true``): longitude/latitude as SUMO wrote them for a geo-referenced network, network
metres converted through the grid's projection otherwise (``--origin-lonlat``). Only
the samples in the airspace are kept (from ``entry_s`` to ``exit_s``, or to the run
end), not the entry and exit stubs. Without ``fcd.xml`` the positions are rebuilt
from the ``traversals`` and ``holds`` tables (:mod:`hexbridge.export.flightpath`) at a
chosen interval. The columns are listed in docs/tables.md.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ConfigError, ReportError
from ..model.config import Scenario
from ..model.geometry import MILE_M, HexGrid
from ..outputs import atomic_path, load_tables
from . import flightpath
from .atmosphere import MPH_KT
from .geojson import run_scenario_of

DEFAULT_T0 = "2025-01-01T00:00Z"
DEFAULT_ALT_FT = 3000.0
EARTH_R_M = 6371008.8
COLUMNS = ("timestamp", "icao24", "callsign", "flight_id", "latitude", "longitude",
           "altitude", "groundspeed", "track", "aircraft_id", "cell_q", "cell_r", "holding",
           "k_t")


def callsign(aircraft_id: str) -> str:
    """The BlueSky callsign of an aircraft id: upper case (BlueSky upper-cases every
    id), letters and digits only, starting with a letter, at most 7 characters (an
    ICAO flight-plan callsign): ``a00012`` -> ``A00012``."""
    cs = str(aircraft_id).upper()
    if not re.fullmatch(r"[A-Z][A-Z0-9]{0,6}", cs):
        raise ReportError(f"aircraft_id {aircraft_id!r}: not a valid callsign (a letter, "
                          f"then at most 6 letters or digits)")
    return cs


def icao24(aircraft_id: str) -> str:
    """A 24-bit address (six hex digits) from the aircraft's creation index."""
    digits = re.sub(r"\D", "", str(aircraft_id))
    return f"{int(digits) % (1 << 24):06x}" if digits else "000000"


@dataclass
class RunGeo:
    """What the exporters read of a run folder: its scenario, grid, tables and the
    projection (``grid.origin_lonlat``, or the origin given instead)."""

    run_dir: Path
    scenario: Scenario
    grid: HexGrid
    tables: dict[str, pd.DataFrame]
    frame: Any
    end_s: float


def parse_origin(text: str) -> tuple[float, float]:
    """``LON,LAT`` of ``--origin-lonlat``; ReportError naming the option otherwise."""
    parts = text.split(",")
    try:
        lon, lat = (float(p) for p in parts)
    except ValueError:
        raise ReportError(f"--origin-lonlat: must be LON,LAT in degrees, got {text!r}") \
            from None
    if not (-180.0 <= lon <= 180.0 and -80.0 <= lat <= 84.0):
        raise ReportError(f"--origin-lonlat: longitude must be in -180..180 and latitude "
                          f"in -80..84 (UTM), got {text!r}")
    return lon, lat


def load_run(run_dir: str | Path, origin: tuple[float, float] | None = None) -> RunGeo:
    """The run folder with its projection; ReportError for a run that is not
    geo-referenced when no ``origin`` is given."""
    import json

    d = Path(run_dir)
    sc = run_scenario_of(d)
    lonlat = tuple(sc.grid.origin_lonlat) or origin
    if not lonlat:
        raise ReportError(f"{d}: the run's airspace is not geo-referenced (no "
                          f"grid.origin_lonlat); give --origin-lonlat LON,LAT")
    if sc.grid.origin_lonlat and origin is not None and tuple(origin) != tuple(lonlat):
        raise ReportError(f"--origin-lonlat: the run is geo-referenced at "
                          f"{lonlat[0]:g},{lonlat[1]:g}; leave the option out")
    from ..model.geo import GeoFrame

    try:
        frame = GeoFrame(lonlat)
        tables = load_tables(d)
        info = json.loads((d / "run.json").read_text(encoding="utf-8"))
    except ConfigError as exc:
        raise ReportError(str(exc)) from None
    except (FileNotFoundError, OSError, ValueError) as exc:
        raise ReportError(f"{d}: {exc}") from None
    grid = sc.make_grid()
    return RunGeo(d, sc, grid, tables, frame, float(info.get("end_s", math.nan)))


def bearing_deg(lon1: Any, lat1: Any, lon2: Any, lat2: Any) -> np.ndarray:
    """Initial great-circle bearing (degrees from true north, 0-360) from 1 to 2."""
    p1, p2 = np.radians(lat1), np.radians(lat2)
    dl = np.radians(np.asarray(lon2) - np.asarray(lon1))
    y = np.sin(dl) * np.cos(p2)
    x = np.cos(p1) * np.sin(p2) - np.sin(p1) * np.cos(p2) * np.cos(dl)
    return np.degrees(np.arctan2(y, x)) % 360.0


def true_track(frame: Any, xy: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """True track (deg) at grid points ``xy`` (miles) of grid directions ``dirs``."""
    norm = np.linalg.norm(dirs, axis=1)
    unit = dirs / np.where(norm > 0, norm, 1.0)[:, None]
    ahead = xy + unit * (100.0 / MILE_M)
    lon0, lat0 = frame.lonlat(xy[:, 0], xy[:, 1])
    lon1, lat1 = frame.lonlat(ahead[:, 0], ahead[:, 1])
    return bearing_deg(lon0, lat0, lon1, lat1)


def _tv_by(rg: RunGeo) -> tuple[dict[str, pd.DataFrame], dict[str, pd.DataFrame]]:
    tv, holds = rg.tables["traversals"], rg.tables["holds"]
    tv_by = {k: g.sort_values(["exit_s", "seq"]) for k, g in tv.groupby("aircraft_id")}
    h_by = ({k: g.sort_values("start_s") for k, g in holds.groupby("aircraft_id")}
            if len(holds) else {})
    return tv_by, h_by


def aircraft_knots(rg: RunGeo) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The knots (:func:`flightpath.knots`) of every aircraft that entered."""
    tv_by, h_by = _tv_by(rg)
    tv0, h0 = rg.tables["traversals"].iloc[:0], rg.tables["holds"].iloc[:0]
    out = {}
    for a in rg.tables["aircraft"].to_dict("records"):
        kt, kp = flightpath.knots(rg.grid, a, tv_by.get(a["aircraft_id"], tv0),
                                  h_by.get(a["aircraft_id"], h0))
        if len(kt):
            out[a["aircraft_id"]] = (kt, kp)
    return out


def _cells_at(grid: HexGrid, a: dict[str, Any], tv: pd.DataFrame, t: np.ndarray
              ) -> np.ndarray:
    """(q, r) of the cell the aircraft is in at each time ``t`` (the next cell from
    the moment it crosses into it)."""
    c0 = grid.index[(int(a["origin_q"]), int(a["origin_r"]))]
    starts, cells = [float(a["entry_s"])], [c0]
    for x in tv.itertuples(index=False):
        c = grid.index[(int(x.q), int(x.r))]
        nb = int(grid.neighbours[c, int(x.exit_edge)])
        if nb >= 0:
            starts.append(float(x.exit_s))
            cells.append(nb)
    k = np.clip(np.searchsorted(np.asarray(starts), t, side="right") - 1, 0, None)
    return grid.cells[np.asarray(cells)[k]]


def _state_columns(rg: RunGeo, a: dict[str, Any], tv: pd.DataFrame, holds: pd.DataFrame,
                   kt_rows: pd.DataFrame | None, t: np.ndarray) -> dict[str, np.ndarray]:
    qr = _cells_at(rg.grid, a, tv, t)
    holding = np.zeros(len(t), dtype=bool)
    for h in holds.itertuples(index=False):
        holding |= (t >= h.start_s - flightpath.EPS_S) & (t < h.end_s - flightpath.EPS_S)
    k_t = np.full(len(t), np.nan)
    if kt_rows is not None and len(kt_rows):
        ts = kt_rows["t_s"].to_numpy(float)
        k = np.searchsorted(ts, t + flightpath.EPS_S, side="right") - 1
        k_t = np.where(k >= 0, kt_rows["k_t"].to_numpy(float)[np.clip(k, 0, None)], np.nan)
    return {"cell_q": qr[:, 0].astype(np.int64), "cell_r": qr[:, 1].astype(np.int64),
            "holding": holding, "k_t": k_t}


def _rebuilt(rg: RunGeo, sample_s: float) -> list[pd.DataFrame]:
    """Per aircraft: t, x, y (miles), vx, vy (miles/s) every ``sample_s``."""
    out = []
    for aid, (kt, kp) in aircraft_knots(rg).items():
        t = flightpath.sample_times(float(kt[0]), float(kt[-1]), sample_s)
        xy = flightpath.positions(kt, kp, t)
        v = flightpath.velocities(kt, kp, t)
        out.append(pd.DataFrame({"aircraft_id": aid, "t_s": t, "x": xy[:, 0], "y": xy[:, 1],
                                 "vx": v[:, 0], "vy": v[:, 1]}))
    return out


def read_fcd(path: Path) -> pd.DataFrame:
    """SUMO's fcd output as a table: t_s, aircraft_id, x, y (as written: metres, or
    longitude/latitude with ``fcd-output.geo``), angle (deg), speed (m/s), lane."""
    cols: dict[str, list[Any]] = {k: [] for k in
                                  ("t_s", "aircraft_id", "x", "y", "angle", "speed", "lane")}
    t = math.nan
    try:
        for _ev, el in ET.iterparse(path, events=("start",)):
            if el.tag == "timestep":
                t = float(el.get("time"))
            elif el.tag == "vehicle":
                cols["t_s"].append(t)
                cols["aircraft_id"].append(el.get("id"))
                for k in ("x", "y", "angle", "speed"):
                    cols[k].append(float(el.get(k)))
                cols["lane"].append(el.get("lane"))
    except ET.ParseError as exc:
        raise ReportError(f"{path}: not a complete fcd file ({exc})") from None
    return pd.DataFrame(cols)


def _fcd_samples(rg: RunGeo, fcd: pd.DataFrame, geo: bool) -> list[pd.DataFrame]:
    """Per aircraft: the fcd rows in the airspace, with x, y (miles), vx, vy. A
    geo-referenced run's fcd holds longitude/latitude (``fcd-output.geo``), any other
    network metres. SUMO
    stamps a state with the time of the step that led to it; hexbridge's tables with
    the time after that step (an aircraft stands at its origin midpoint at ``entry_s``,
    SUMO's fcd shows it there at ``entry_s - flight.step_s``): the times are shifted
    by one step onto the tables' clock."""
    ac = rg.tables["aircraft"].set_index("aircraft_id")
    fcd = fcd.assign(t_s=fcd["t_s"] + rg.scenario.flight.step_s)
    out = []
    for aid, g in fcd.groupby("aircraft_id", sort=False):
        if aid not in ac.index or not math.isfinite(float(ac.at[aid, "entry_s"])):
            continue
        t0 = float(ac.at[aid, "entry_s"])
        t1 = float(ac.at[aid, "exit_s"])
        t1 = t1 if math.isfinite(t1) else rg.end_s
        g = g[(g["t_s"] >= t0 - flightpath.EPS_S) & (g["t_s"] <= t1 + flightpath.EPS_S)]
        if not len(g):
            continue
        if geo:
            x, y = rg.frame.miles(g["x"].to_numpy(), g["y"].to_numpy())
        else:
            x, y = g["x"].to_numpy() / MILE_M, g["y"].to_numpy() / MILE_M
        a = np.radians(g["angle"].to_numpy())  # SUMO: degrees clockwise from grid north
        sp = g["speed"].to_numpy() / MILE_M
        out.append(pd.DataFrame({"aircraft_id": aid, "t_s": g["t_s"].to_numpy(), "x": x,
                                 "y": y, "vx": sp * np.sin(a), "vy": sp * np.cos(a)}))
    return out


def _finish(rg: RunGeo, parts: list[pd.DataFrame], t0: pd.Timestamp,
            alt_ft: float) -> pd.DataFrame:
    """The traffic columns of the per-aircraft samples."""
    if not parts:
        return empty_trajectories()
    df = pd.concat(parts, ignore_index=True)
    xy = df[["x", "y"]].to_numpy()
    v = df[["vx", "vy"]].to_numpy()
    lon, lat = rg.frame.lonlat(xy[:, 0], xy[:, 1])
    track = true_track(rg.frame, xy, v)
    moving = np.linalg.norm(v, axis=1) > 0
    df["track"] = np.where(moving, track, np.nan)
    df["track"] = df.groupby("aircraft_id")["track"].transform(lambda s: s.ffill().bfill())
    df["groundspeed"] = np.linalg.norm(v, axis=1) * 3600.0 * MPH_KT
    df["latitude"], df["longitude"] = lat, lon
    df["altitude"] = float(alt_ft)
    states = _states(rg, df)
    ids = df["aircraft_id"].astype(str)
    uniq = ids.unique()
    addr = dict(zip(uniq, map(icao24, uniq), strict=True))
    calls = dict(zip(uniq, map(callsign, uniq), strict=True))
    out = pd.DataFrame({
        "timestamp": t0 + pd.to_timedelta(df["t_s"].to_numpy(), unit="s"),
        "icao24": ids.map(addr), "callsign": ids.map(calls), "flight_id": ids,
        "latitude": df["latitude"], "longitude": df["longitude"],
        "altitude": df["altitude"], "groundspeed": df["groundspeed"],
        "track": df["track"].fillna(0.0), "aircraft_id": ids})
    for k in ("cell_q", "cell_r", "holding", "k_t"):
        out[k] = states[k]
    return out.reset_index(drop=True)


def _states(rg: RunGeo, df: pd.DataFrame) -> dict[str, np.ndarray]:
    ac = {a["aircraft_id"]: a for a in rg.tables["aircraft"].to_dict("records")}
    tv_by, h_by = _tv_by(rg)
    kt = rg.tables["kt"]
    kt_by = {k: g.sort_values("t_s") for k, g in kt.groupby("aircraft_id")} if len(kt) else {}
    tv0, h0 = rg.tables["traversals"].iloc[:0], rg.tables["holds"].iloc[:0]
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("cell_q", "cell_r", "holding", "k_t")}
    order = []
    for aid, g in df.groupby("aircraft_id", sort=False):
        st = _state_columns(rg, ac[aid], tv_by.get(aid, tv0), h_by.get(aid, h0),
                            kt_by.get(aid), g["t_s"].to_numpy())
        order.append(g.index.to_numpy())
        for k in cols:
            cols[k].append(st[k])
    idx = np.concatenate(order)
    res = {}
    for k, parts in cols.items():
        arr = np.empty(len(df), dtype=parts[0].dtype)
        arr[idx] = np.concatenate(parts)
        res[k] = arr
    return res


def empty_trajectories() -> pd.DataFrame:
    return pd.DataFrame({
        "timestamp": pd.Series([], dtype="datetime64[ns, UTC]"),
        **{k: pd.Series([], dtype=object) for k in ("icao24", "callsign", "flight_id")},
        **{k: pd.Series([], dtype=float) for k in ("latitude", "longitude", "altitude",
                                                   "groundspeed", "track")},
        "aircraft_id": pd.Series([], dtype=object),
        "cell_q": pd.Series([], dtype=np.int64), "cell_r": pd.Series([], dtype=np.int64),
        "holding": pd.Series([], dtype=bool), "k_t": pd.Series([], dtype=float)})


def parse_t0(text: str) -> pd.Timestamp:
    """``--t0``: an ISO 8601 time; without a zone it is UTC."""
    try:
        t0 = pd.Timestamp(text)
    except (ValueError, TypeError):
        raise ReportError(f"--t0: must be an ISO 8601 time such as {DEFAULT_T0}, "
                          f"got {text!r}") from None
    return t0.tz_localize("UTC") if t0.tzinfo is None else t0.tz_convert("UTC")


def trajectories(rg: RunGeo, *, t0: str = DEFAULT_T0, sample_s: float | None = None,
                 alt_ft: float = DEFAULT_ALT_FT, source: str = "auto") -> pd.DataFrame:
    """The run's trajectories (module docstring). ``source``: ``fcd`` (SUMO's fcd.xml;
    ReportError without it), ``tables`` (rebuilt every ``sample_s``, default
    ``flight.step_s``) or ``auto`` (fcd when the run has it, unless ``sample_s`` asks
    for another interval)."""
    if sample_s is not None and not (math.isfinite(sample_s) and sample_s > 0):
        raise ReportError(f"--sample-s: must be a positive number of seconds, got {sample_s}")
    fcd_path = rg.run_dir / "fcd.xml"
    if source == "auto":
        source = "fcd" if fcd_path.is_file() and sample_s is None else "tables"
    if source == "fcd":
        if not fcd_path.is_file():
            raise ReportError(f"{rg.run_dir}: no fcd.xml (run with output.fcd = true)")
        parts = _fcd_samples(rg, read_fcd(fcd_path), bool(rg.scenario.grid.origin_lonlat))
    else:
        parts = _rebuilt(rg, sample_s if sample_s is not None else rg.scenario.flight.step_s)
    return _finish(rg, parts, parse_t0(t0), alt_ft)


def write_trajectories(rg: RunGeo, df: pd.DataFrame, csv: bool = False) -> list[Path]:
    """``trajectories.parquet`` (and ``trajectories.csv``) in the run folder."""
    paths = [rg.run_dir / "trajectories.parquet"]
    try:
        with atomic_path(paths[0]) as tmp:
            df.to_parquet(tmp, index=False)
        if csv:
            paths.append(rg.run_dir / "trajectories.csv")
            with atomic_path(paths[1]) as tmp:
                df.to_csv(tmp, index=False, date_format="%Y-%m-%dT%H:%M:%S.%fZ")
    except OSError as exc:
        raise ReportError(f"{rg.run_dir}: cannot write the trajectories ({exc.strerror})") \
            from None
    return paths
