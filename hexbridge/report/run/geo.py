"""The run's pattern map on longitude/latitude axes, for a run over a geo-referenced
airspace (``grid.origin_lonlat``): the report's figure of what
:mod:`hexbridge.export.geojson` writes as GeoJSON."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...errors import ReportError
from ...export.geojson import _coords, _frame, run_scenario_of
from ...outputs import load_tables


def fig_pattern_lonlat(run_dir: str | Path, path: str | Path) -> Path:
    """The run's pattern map (as the study report draws it) on longitude/latitude axes:
    each used pair from its entry-edge midpoint to its exit-edge midpoint, width and
    colour growing with its count, the cells as hexagons. PNG at ``path``."""
    from matplotlib.collections import PolyCollection

    from ..figures import new_figure, save_figure
    from ..pattern import _curve, draw_pattern_lines

    d = Path(run_dir)
    sc = run_scenario_of(d)
    frame = _frame(sc, d)
    grid = sc.make_grid()
    tv = load_tables(d)["traversals"]
    fig = new_figure(7.0, 6.4)
    ax = fig.add_subplot()
    closed = {tuple(c) for c in sc.grid.closed}
    polys = [np.array(_coords(frame, grid.vertices[c])) for c in range(grid.n_cells)]
    faces = ["0.8" if tuple(map(int, grid.cells[c])) in closed else "white"
             for c in range(grid.n_cells)]
    ax.add_collection(PolyCollection(polys, facecolors=faces, edgecolors="0.65",
                                     linewidths=0.6))
    if len(tv):
        cnt = tv.groupby(["q", "r", "entry_edge", "exit_edge"]).size().rename("n") \
            .reset_index()
        segs = [np.array(_coords(frame, _curve(grid, grid.index[(int(r.q), int(r.r))],
                                               int(r.entry_edge), int(r.exit_edge))))
                for r in cnt.itertuples(index=False)]
        draw_pattern_lines(fig, ax, segs, cnt["n"].to_numpy(float))
    allv = np.concatenate(polys)
    pad = 0.02 * (allv.max(axis=0) - allv.min(axis=0))
    ax.set_xlim(allv[:, 0].min() - pad[0], allv[:, 0].max() + pad[0])
    ax.set_ylim(allv[:, 1].min() - pad[1], allv[:, 1].max() + pad[1])
    # equal ground distances: a degree of longitude is cos(lat) of one of latitude
    ax.set_aspect(1.0 / math.cos(math.radians(frame.origin[1])))
    ax.set_xlabel("longitude (deg)")
    ax.set_ylabel("latitude (deg)")
    lon, lat = frame.origin
    ax.set_title(f"{sc.name}, seed {sc.seed}: pattern map (centre {lon:.4f}, {lat:.4f})",
                 fontsize=10)
    return save_figure(fig, Path(path))


def geo_pattern_figure(run_dir: str | Path, path: str | Path) -> Path | None:
    """:func:`fig_pattern_lonlat` for the run report: None (and nothing imported) for a
    run without ``grid.origin_lonlat``, or when pyproj is not installed."""
    try:
        sc = run_scenario_of(run_dir)
    except ReportError:
        return None
    if not sc.grid.origin_lonlat:
        return None
    try:
        import pyproj  # noqa: F401 - the geo extra
    except ImportError:
        return None
    return fig_pattern_lonlat(run_dir, path)
