"""GeoJSON of a run over a geo-referenced airspace (docs/model.md, Extensions,
``grid.origin_lonlat``), and its pattern map drawn on longitude/latitude axes.

:func:`write_geojson` writes three files (RFC 7946: WGS84 longitude, latitude):

* ``cells.geojson``: one Polygon per cell with ``q``, ``r``, ``closed``,
  ``traversals`` (the cell's cumulative count), ``holds`` and ``hold_s`` (holds
  in the cell and their total time), ``entropy`` (the cell's entropy in bits, on the
  cumulative map);
* ``patternmap.geojson``: one LineString per used (cell, entry edge, exit edge)
  pair, from the entry-edge midpoint to the exit-edge midpoint (a U-turn goes into
  the cell and back), with ``q``, ``r``, ``entry_edge``, ``exit_edge``, ``count``;
* ``tracks.geojson``: one LineString per aircraft that entered: the cell-edge
  midpoints it flew through in order (origin, the edges it held at before a hold
  timeout, every exit), with ``aircraft_id``, ``class``, ``behaviour``, ``status``,
  ``entry_s``, ``exit_s``, ``travel_s``.

Reads the run folder only (tables and ``config.resolved.toml``); the projection is
:class:`hexbridge.model.geo.GeoFrame` (pyproj, the ``geo`` extra).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ConfigError, ReportError
from ..model import entropy as entropy_mod
from ..model.config import Scenario, load_toml, scenario_from_dict
from ..model.geometry import N_EDGES, HexGrid
from ..outputs import RESOLVED_CONFIG, atomic_write_text, load_tables

GEOJSON_FILES = ("cells.geojson", "patternmap.geojson", "tracks.geojson")


def run_scenario_of(run_dir: str | Path) -> Scenario:
    """The scenario a run folder was run with (its ``config.resolved.toml``)."""
    d = Path(run_dir)
    if not (d / RESOLVED_CONFIG).is_file():
        raise ReportError(f"{d}: not a run folder (no {RESOLVED_CONFIG})")
    try:
        data = load_toml(d / RESOLVED_CONFIG)
        data.pop("versions", None)
        data.pop("network", None)
        data.pop("policy", None)  # the policy's record (docs/policies.md)
        return scenario_from_dict(data)
    except ConfigError as exc:
        raise ReportError(f"{d}: {exc}") from None


def _frame(sc: Scenario, run_dir: Path) -> Any:
    if not sc.grid.origin_lonlat:
        raise ReportError(f"{run_dir}: the run's airspace is not geo-referenced (no "
                          f"grid.origin_lonlat); GeoJSON needs longitude and latitude")
    from ..model.geo import GeoFrame

    try:
        return GeoFrame(sc.grid.origin_lonlat)
    except ConfigError as exc:
        raise ReportError(str(exc)) from None


def _coords(frame: Any, pts: np.ndarray) -> list[list[float]]:
    lon, lat = frame.lonlat(pts[:, 0], pts[:, 1])
    return [[round(float(a), 8), round(float(b), 8)] for a, b in zip(lon, lat, strict=True)]


def _collection(features: list[dict[str, Any]]) -> dict[str, Any]:
    return {"type": "FeatureCollection", "features": features}


def _feature(geometry: dict[str, Any], props: dict[str, Any]) -> dict[str, Any]:
    clean = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
             for k, v in props.items()}
    return {"type": "Feature", "geometry": geometry, "properties": clean}


def uturn_point(grid: HexGrid, c: int, e: int) -> np.ndarray:
    """The point a U-turn through edge ``e`` of cell ``c`` turns at (half an edge length
    inward from the edge's midpoint, as the SUMO network's U-turn)."""
    mid = grid.midpoints[c, e]
    inward = grid.centres[c] - mid
    return mid + 0.5 * grid.edge_miles * inward / np.linalg.norm(inward)


def cells_layer(grid: HexGrid, frame: Any, sc: Scenario, tv: pd.DataFrame,
                holds: pd.DataFrame) -> dict[str, Any]:
    T = np.zeros((grid.n_cells, N_EDGES, N_EDGES))
    if len(tv):
        np.add.at(T, (tv["cell"].to_numpy(int), tv["entry_edge"].to_numpy(int),
                      tv["exit_edge"].to_numpy(int)), 1.0)
    H = entropy_mod.cell_entropy(T)
    n_holds = np.zeros(grid.n_cells, dtype=int)
    hold_s = np.zeros(grid.n_cells)
    if len(holds):
        np.add.at(n_holds, holds["cell"].to_numpy(int), 1)
        np.add.at(hold_s, holds["cell"].to_numpy(int),
                  (holds["end_s"] - holds["start_s"]).to_numpy(float))
    closed = {tuple(c) for c in sc.grid.closed}
    feats = []
    for c in range(grid.n_cells):
        q, r = grid.coord(c)
        ring = _coords(frame, grid.vertices[c])
        ring.append(ring[0])
        feats.append(_feature({"type": "Polygon", "coordinates": [ring]}, {
            "q": q, "r": r, "closed": (q, r) in closed, "traversals": int(T[c].sum()),
            "holds": int(n_holds[c]), "hold_s": float(hold_s[c]), "entropy": float(H[c])}))
    return _collection(feats)


def pattern_layer(grid: HexGrid, frame: Any, tv: pd.DataFrame) -> dict[str, Any]:
    feats = []
    if len(tv):
        counts = tv.groupby(["cell", "entry_edge", "exit_edge"]).size()
        for (c, i, j), n in counts.items():
            c, i, j = int(c), int(i), int(j)
            pts = [grid.midpoints[c, i], grid.midpoints[c, j]]
            if i == j:
                pts.insert(1, uturn_point(grid, c, i))
            q, r = grid.coord(c)
            feats.append(_feature({"type": "LineString",
                                   "coordinates": _coords(frame, np.array(pts))},
                                  {"q": q, "r": r, "entry_edge": i, "exit_edge": j,
                                   "count": int(n)}))
    return _collection(feats)


def track_points(grid: HexGrid, a: dict[str, Any], tv: pd.DataFrame, holds: pd.DataFrame
                 ) -> np.ndarray:
    """The cell-edge midpoints (miles) aircraft ``a`` (an aircraft-table row) flew
    through, in order; a U-turn adds its turning point."""
    c0 = grid.index[(int(a["origin_q"]), int(a["origin_r"]))]
    pts = [grid.midpoints[c0, int(a["origin_edge"])]]
    hl = list(holds.itertuples(index=False))
    for x in tv.itertuples(index=False):
        c, i, j = int(x.cell), int(x.entry_edge), int(x.exit_edge)
        last = i
        # holds ended by a timeout in this crossing: it flew to their edge, then on
        for h in hl:
            e = int(h.held_edge)
            if (int(h.cell) == c and x.enter_s - 1e-6 <= h.start_s <= x.exit_s + 1e-6
                    and e != j and e != last):
                if last == e:  # pragma: no cover - excluded above
                    continue
                pts.append(grid.midpoints[c, e])
                last = e
        if last == j:  # a U-turn back through the edge it came in by
            pts.append(uturn_point(grid, c, j))
        pts.append(grid.midpoints[c, j])
    return np.array(pts)


def tracks_layer(grid: HexGrid, frame: Any, ac: pd.DataFrame, tv: pd.DataFrame,
                 holds: pd.DataFrame) -> dict[str, Any]:
    tv_by = {k: g.sort_values(["exit_s", "seq"]) for k, g in tv.groupby("aircraft_id")}
    h_by = ({k: g.sort_values("start_s") for k, g in holds.groupby("aircraft_id")}
            if len(holds) else {})
    feats = []
    for a in ac.to_dict("records"):
        if not math.isfinite(float(a["entry_s"])):
            continue
        pts = track_points(grid, a, tv_by.get(a["aircraft_id"], tv.iloc[:0]),
                           h_by.get(a["aircraft_id"], holds.iloc[:0]))
        if len(pts) < 2:  # entered, not yet out of its origin cell: a point
            geom = {"type": "Point", "coordinates": _coords(frame, pts)[0]}
        else:
            geom = {"type": "LineString", "coordinates": _coords(frame, pts)}
        feats.append(_feature(geom, {
            "aircraft_id": a["aircraft_id"], "class": a.get("class"),
            "behaviour": a.get("behaviour"), "status": a["status"],
            "entry_s": float(a["entry_s"]), "exit_s": float(a["exit_s"]),
            "travel_s": float(a["travel_s"])}))
    return _collection(feats)


def write_geojson(run_dir: str | Path, out: str | Path | None = None) -> list[Path]:
    """The three GeoJSON files of a run (module docstring) in ``out`` (default
    ``RUN_DIR/geojson``); returns their paths. ReportError for a run that is not
    geo-referenced or not a run folder."""
    d = Path(run_dir)
    sc = run_scenario_of(d)
    frame = _frame(sc, d)
    grid = sc.make_grid()
    try:
        t = load_tables(d)
    except (FileNotFoundError, OSError, ValueError) as exc:
        raise ReportError(f"{d}: {exc}") from None
    tv, holds, ac = t["traversals"], t["holds"], t["aircraft"]
    for df in (tv, holds):
        if len(df) and "cell" not in df.columns:
            df["cell"] = [grid.index[(int(q), int(r))] for q, r in zip(df["q"], df["r"],
                                                                     strict=True)]
    outd = Path(out) if out is not None else d / "geojson"
    layers = (cells_layer(grid, frame, sc, tv, holds), pattern_layer(grid, frame, tv),
              tracks_layer(grid, frame, ac, tv, holds))
    paths = []
    for name, layer in zip(GEOJSON_FILES, layers, strict=True):
        p = outd / name
        try:
            atomic_write_text(p, json.dumps(layer, separators=(",", ":")) + "\n")
        except OSError as exc:
            raise ReportError(f"--out {outd}: cannot write {name} ({exc.strerror})") from None
        paths.append(p)
    return paths
