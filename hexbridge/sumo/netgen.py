"""Translate the hex airspace into a SUMO network (plain XML + netconvert).

Structure (docs/model.md sections 1, 4 and 5):

* one junction per cell-edge midpoint, shared by the two cells of that edge:
  ``j{q}_{r}_{e}`` named after the cell whose edge index is 0..2 when both
  cells are in the grid, else after the grid cell;
* one SUMO edge per ordered pair ``(i, j)``, ``i != j``, of every cell:
  ``c{q}_{r}_{i}{j}`` from the midpoint of ``i`` to the midpoint of ``j``, with
  the exact midpoint distance as its length;
* the U-turn pair ``(i, i)`` of every interior edge ``i`` as two halves
  ``c{q}_{r}_{i}{i}a`` (midpoint -> via node ``u{q}_{r}_{i}a``) and
  ``c{q}_{r}_{i}{i}b`` (via node ``u{q}_{r}_{i}b`` -> midpoint) joined by the
  short link ``c{q}_{r}_{i}{i}m``; lengths ``2s - L_LINK/2``, ``L_LINK`` and
  ``2s - L_LINK/2`` sum to exactly ``4 s``. Two via nodes keep any two edges
  from being exact reverses (netconvert would take them for a turnaround);
* an entry stub ``in{q}_{r}_{e}`` and an exit stub ``out{q}_{r}_{e}`` at every
  boundary edge;
* hold-timeout edges ``h{q}_{r}_{j}{k}`` (fly on inside the cell from the held
  edge ``j`` to a new exit ``k``, docs/model.md section 5). They only admit vehicle class
  ``HOLD_VCLASS``; aircraft are ``AIRCRAFT_VCLASS``, so no ordinary route, SUMO's
  own routing included, can use them. The controller switches a held vehicle to
  the hold class for that move only.

Connections list every edge (netconvert guesses connections for unlisted edges) and
allow exactly the legal successions of docs/model.md section 4: leaving cell X through
``j`` enters the neighbour across ``j`` through ``(j + 3) % 6``; at a boundary
edge the only succession is the exit stub.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import NetgenError
from ..model.geometry import MILE_M, N_EDGES, HexGrid, opposite
from .edges import (
    AIRCRAFT_VCLASS,
    HOLD_VCLASS,
    entry_stub_id,
    exit_stub_id,
    hold_edge_id,
    pair_edge_id,
    uturn_edge_ids,
)

if TYPE_CHECKING:
    import pandas as pd

EDGE_SPEED_MS = 1000.0  # edges never limit the aircraft (an edge speed at least the aircraft speed)
STUB_M = 200.0  # length of entry and exit stubs outside the airspace
L_LINK = 1.0  # the U-turn's middle link between its two via nodes, metres
NET_FILE = "hex.net.xml"
EDGE_TABLE = "edges.parquet"
META_FILE = "netgen.json"
NETGEN_FORMAT = 1  # bump when the generated structure changes (invalidates caches)



@dataclass(frozen=True)
class EdgeSpec:
    id: str
    from_node: str
    to_node: str
    length_m: float
    kind: str  # pair | uturn_a | uturn_m | uturn_b | hold | in | out
    cell: int
    entry: int  # entry edge of the pair (held edge for hold, boundary edge for stubs)
    exit: int  # exit edge of the pair (new exit for hold, boundary edge for stubs)
    allow: str
    shape: tuple[tuple[float, float], ...] | None = None


def junction_id(grid: HexGrid, cell: int, e: int) -> str:
    """Id of the junction at the midpoint of edge ``e`` of ``cell`` (shared by both cells)."""
    nb = int(grid.neighbours[cell, e])
    if e >= 3 and nb >= 0:
        cell, e = nb, opposite(e)
    q, r = grid.coord(cell)
    return f"j{q}_{r}_{e}"


def _m(p: np.ndarray | tuple[float, float]) -> tuple[float, float]:
    return float(p[0]) * MILE_M, float(p[1]) * MILE_M


class NetworkSpec:
    """Nodes, edges and connections of the SUMO network of a grid (metres); with
    ``origin_lonlat`` the nodes file carries the projection (docs/model.md, Extensions)."""

    def __init__(self, grid: HexGrid, origin_lonlat: tuple[float, ...] = ()):
        self.grid = grid
        self.origin_lonlat = tuple(origin_lonlat)
        self.nodes: dict[str, tuple[float, float]] = {}
        self.edges: list[EdgeSpec] = []
        self.connections: dict[str, list[str]] = {}
        self._build()

    def _build(self) -> None:
        g = self.grid
        for c in range(g.n_cells):
            for e in range(N_EDGES):
                self.nodes.setdefault(junction_id(g, c, e), _m(g.midpoints[c, e]))
        # edges ending at the midpoint of edge j of cell c, and what follows them
        arriving: dict[tuple[int, int], list[str]] = {}
        held_from: dict[tuple[int, int], list[str]] = {}
        for c in range(g.n_cells):
            self._pair_edges(c, arriving)
            self._uturn_edges(c, arriving)
            self._hold_edges(c, arriving, held_from)
        self._stubs()
        self._connect(arriving, held_from)
        missing = {e.id for e in self.edges} - set(self.connections)
        if missing:  # pragma: no cover - construction invariant
            raise AssertionError(f"edges without connection entries: {sorted(missing)[:5]}")

    def _pair_edges(self, c: int, arriving: dict[tuple[int, int], list[str]]) -> None:
        """The pair edges (i -> j, i != j) of cell ``c``."""
        g = self.grid
        q, r = g.coord(c)
        both = f"{AIRCRAFT_VCLASS} {HOLD_VCLASS}"
        for i in range(N_EDGES):
            for j in range(N_EDGES):
                if i == j:
                    continue
                eid = pair_edge_id(q, r, i, j)
                self.edges.append(
                    EdgeSpec(eid, junction_id(g, c, i), junction_id(g, c, j),
                             float(g.U[i, j]) * MILE_M, "pair", c, i, j, both)
                )
                arriving.setdefault((c, j), []).append(eid)

    def _uturn_edges(self, c: int, arriving: dict[tuple[int, int], list[str]]) -> None:
        """The U-turns of cell ``c`` through its interior edges: two halves and a link."""
        g = self.grid
        q, r = g.coord(c)
        centre = g.centres[c]
        s_m = g.edge_miles * MILE_M
        both = f"{AIRCRAFT_VCLASS} {HOLD_VCLASS}"
        for i in range(N_EDGES):
            if g.neighbours[c, i] < 0:
                continue  # a U-turn through a boundary edge would leave the airspace
            a, mid, b = uturn_edge_ids(q, r, i)
            inward = centre - g.midpoints[c, i]
            inward = inward / np.linalg.norm(inward)
            side = np.array([-inward[1], inward[0]])
            depth = 0.5 * g.edge_miles
            va = g.midpoints[c, i] + depth * inward + 0.02 * g.edge_miles * side
            vb = g.midpoints[c, i] + depth * inward - 0.02 * g.edge_miles * side
            self.nodes[f"u{q}_{r}_{i}a"] = _m(va)
            self.nodes[f"u{q}_{r}_{i}b"] = _m(vb)
            half = 2.0 * s_m - L_LINK / 2.0
            ji = junction_id(g, c, i)
            self.edges += [
                EdgeSpec(a, ji, f"u{q}_{r}_{i}a", half, "uturn_a", c, i, i, both),
                EdgeSpec(mid, f"u{q}_{r}_{i}a", f"u{q}_{r}_{i}b", L_LINK, "uturn_m", c, i, i,
                         both),
                EdgeSpec(b, f"u{q}_{r}_{i}b", ji, half, "uturn_b", c, i, i, both),
            ]
            self.connections[a] = [mid]
            self.connections[mid] = [b]
            arriving.setdefault((c, i), []).append(b)

    def _hold_edges(self, c: int, arriving: dict[tuple[int, int], list[str]],
                    held_from: dict[tuple[int, int], list[str]]) -> None:
        """The hold-timeout edges of cell ``c``, from each interior edge to every other."""
        g = self.grid
        q, r = g.coord(c)
        centre = g.centres[c]
        for j in range(N_EDGES):
            if g.neighbours[c, j] < 0:
                continue  # nobody holds at a boundary edge: nothing lies beyond it
            for k in range(N_EDGES):
                if k == j:
                    continue
                hid = hold_edge_id(q, r, j, k)
                p0, p1 = g.midpoints[c, j], g.midpoints[c, k]
                bow = p0 + 0.5 * (p1 - p0) + 0.05 * (centre - (p0 + 0.5 * (p1 - p0)))
                self.edges.append(
                    EdgeSpec(hid, junction_id(g, c, j), junction_id(g, c, k),
                             float(g.U[j, k]) * MILE_M, "hold", c, j, k, HOLD_VCLASS,
                             shape=(_m(p0), _m(bow), _m(p1)))
                )
                held_from.setdefault((c, j), []).append(hid)
                arriving.setdefault((c, k), []).append(hid)

    def _stubs(self) -> None:
        """The entry and exit stubs of every boundary edge."""
        g = self.grid
        both = f"{AIRCRAFT_VCLASS} {HOLD_VCLASS}"
        for b in range(g.n_boundary):
            c, e = (int(x) for x in g.boundary[b])
            q, r = g.coord(c)
            mid = g.midpoints[c, e]
            outward = mid - g.centres[c]
            outward = outward / np.linalg.norm(outward)
            side = np.array([-outward[1], outward[0]])
            off = STUB_M / MILE_M
            self.nodes[f"si{q}_{r}_{e}"] = _m(mid + off * outward + 0.2 * off * side)
            self.nodes[f"so{q}_{r}_{e}"] = _m(mid + off * outward - 0.2 * off * side)
            iid, oid = entry_stub_id(q, r, e), exit_stub_id(q, r, e)
            self.edges.append(EdgeSpec(iid, f"si{q}_{r}_{e}", junction_id(g, c, e), STUB_M,
                                       "in", c, e, e, both))
            self.edges.append(EdgeSpec(oid, junction_id(g, c, e), f"so{q}_{r}_{e}", STUB_M,
                                       "out", c, e, e, both))
            # from the entry stub into the origin cell; never straight back out
            self.connections[iid] = [pair_edge_id(q, r, e, m) for m in range(N_EDGES) if m != e]
            self.connections[oid] = []

    def _connect(self, arriving: dict[tuple[int, int], list[str]],
                 held_from: dict[tuple[int, int], list[str]]) -> None:
        """The legal successions: leaving through j enters the neighbour through
        (j + 3) % 6 (or holds at j); at a boundary edge only the exit stub follows."""
        g = self.grid
        for c in range(g.n_cells):
            for j in range(N_EDGES):
                nb = int(g.neighbours[c, j])
                if nb < 0:
                    q, r = g.coord(c)
                    succ = [exit_stub_id(q, r, j)]
                else:
                    nq, nr = g.coord(nb)
                    jj = opposite(j)
                    succ = [pair_edge_id(nq, nr, jj, m) for m in range(N_EDGES)]
                    succ += held_from.get((c, j), [])
                for eid in arriving.get((c, j), []):
                    self.connections[eid] = list(succ)

    def edge_table(self) -> pd.DataFrame:
        """One row per SUMO edge: id, cell (q, r), entry, exit, kind, length, nodes."""
        import pandas as pd

        g = self.grid
        rows = [
            {
                "edge_id": e.id,
                "q": int(g.cells[e.cell, 0]),
                "r": int(g.cells[e.cell, 1]),
                "cell": e.cell,
                "entry": e.entry,
                "exit": e.exit,
                "kind": e.kind,
                "length_m": e.length_m,
                "from_node": e.from_node,
                "to_node": e.to_node,
            }
            for e in self.edges
        ]
        return pd.DataFrame(rows)

    # -- plain XML -----------------------------------------------------------
    def location_xml(self) -> str:
        """SUMO's ``<location>`` of a geo-referenced network: network metres + (E0, N0)
        are the UTM metres of the origin's zone (:class:`hexbridge.model.geo.GeoFrame`)."""
        from ..model.geo import GeoFrame

        frame = GeoFrame(self.origin_lonlat)
        xy = np.array(list(self.nodes.values()))
        x0, y0 = xy.min(axis=0)
        x1, y1 = xy.max(axis=0)
        lon, lat = frame.lonlat(np.array([x0, x1]) / MILE_M, np.array([y0, y1]) / MILE_M)
        ox, oy = frame.net_offset
        return (f'    <location netOffset="{ox:.4f},{oy:.4f}" '
                f'convBoundary="{x0:.2f},{y0:.2f},{x1:.2f},{y1:.2f}" '
                f'origBoundary="{lon.min():.6f},{lat.min():.6f},{lon.max():.6f},'
                f'{lat.max():.6f}" projParameter="{frame.proj}"/>\n')

    def node_xml(self) -> Iterator[str]:
        yield '<?xml version="1.0" encoding="UTF-8"?>\n<nodes>\n'
        if self.origin_lonlat:
            yield self.location_xml()
        for nid, (x, y) in self.nodes.items():
            yield f'    <node id="{nid}" x="{x:.4f}" y="{y:.4f}" type="unregulated"/>\n'
        yield "</nodes>\n"

    def edge_xml(self) -> Iterator[str]:
        yield '<?xml version="1.0" encoding="UTF-8"?>\n<edges>\n'
        for e in self.edges:
            shape = ""
            if e.shape is not None:
                shape = ' shape="' + " ".join(f"{x:.4f},{y:.4f}" for x, y in e.shape) + '"'
            yield (
                f'    <edge id="{e.id}" from="{e.from_node}" to="{e.to_node}" numLanes="1"'
                f' speed="{EDGE_SPEED_MS:.1f}" length="{e.length_m:.6f}"'
                f" allow={quoteattr(e.allow)}{shape}/>\n"
            )
        yield "</edges>\n"

    def connection_xml(self) -> Iterator[str]:
        yield '<?xml version="1.0" encoding="UTF-8"?>\n<connections>\n'
        for e in self.edges:
            succ = self.connections[e.id]
            if not succ:
                yield f'    <connection from="{e.id}"/>\n'
            for t in succ:
                yield f'    <connection from="{e.id}" to="{t}" fromLane="0" toLane="0"/>\n'
        yield "</connections>\n"


def netconvert_binary() -> str:
    """Path of netconvert, found the way SUMO's own tools do (sumolib.checkBinary)."""
    try:
        import sumolib
    except ImportError as exc:  # pragma: no cover - dependency of the package
        raise NetgenError(f"sumolib is not installed ({exc}); pip install hexbridge") from None
    path = sumolib.checkBinary("netconvert")
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        raise NetgenError(
            "netconvert not found: install the eclipse-sumo package or set SUMO_HOME"
        )
    return path


def netconvert_command(binary: str) -> list[str]:
    return [
        binary,
        "--node-files", "hex.nod.xml",
        "--edge-files", "hex.edg.xml",
        "--connection-files", "hex.con.xml",
        "--no-internal-links", "true",
        "--no-turnarounds", "true",
        "--offset.disable-normalization", "true",
        "--output-file", NET_FILE,
    ]


def _write_lines(path: Path, lines: Iterator[str]) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        fh.writelines(lines)


def generate_network(rings: int, edge_miles: float, out_dir: str | os.PathLike[str],
                     netconvert: str | None = None,
                     origin_lonlat: tuple[float, ...] = ()) -> Path:
    """Write the SUMO network of the grid into ``out_dir`` and return the ``.net.xml`` path.

    Files: ``hex.nod.xml``, ``hex.edg.xml``, ``hex.con.xml`` (plain XML inputs),
    ``hex.net.xml`` (netconvert's output), ``edges.parquet`` (edge id ->
    q, r, entry, exit, kind, length_m) and ``netgen.json`` (parameters).
    ``origin_lonlat`` = (lon, lat): the network carries the UTM projection with the
    centre of cell (0, 0) at that point (docs/model.md, Extensions; needs pyproj).
    Everything is built in a temporary folder beside ``out_dir`` and moved in
    only when netconvert succeeded, so a failure never leaves a network that
    looks complete.
    """
    grid = HexGrid(rings, edge_miles)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise NetgenError(f"--out {out}: exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".netgen-", dir=out))
    except OSError as exc:
        raise NetgenError(f"--out {out}: cannot write there ({exc.strerror})") from None
    try:
        binary = netconvert or netconvert_binary()
        spec = NetworkSpec(grid, tuple(origin_lonlat))
        _write_lines(tmp / "hex.nod.xml", spec.node_xml())
        _write_lines(tmp / "hex.edg.xml", spec.edge_xml())
        _write_lines(tmp / "hex.con.xml", spec.connection_xml())
        try:
            proc = subprocess.run(netconvert_command(binary), cwd=tmp, capture_output=True,
                                  text=True, timeout=600)
        except OSError as exc:
            raise NetgenError(f"netconvert could not be started: {exc}") from None
        if proc.returncode != 0 or not (tmp / NET_FILE).is_file():
            msg = " ".join(
                ln.strip() for ln in (proc.stderr or proc.stdout).splitlines() if ln.strip()
            )
            raise NetgenError(f"netconvert failed (exit {proc.returncode}): {msg[:500]}")
        (tmp / "netconvert.log").write_text(proc.stdout + proc.stderr, encoding="utf-8")
        spec.edge_table().to_parquet(tmp / EDGE_TABLE, index=False)
        meta = {"rings": grid.rings, "edge_miles": grid.edge_miles, "format": NETGEN_FORMAT,
                "stub_m": STUB_M, "edge_speed_ms": EDGE_SPEED_MS}
        if origin_lonlat:  # absent for a plain network (older caches stay valid)
            meta["origin_lonlat"] = [float(v) for v in origin_lonlat]
        (tmp / META_FILE).write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
        # the net file goes last: its presence is what marks the folder complete
        names = ["hex.nod.xml", "hex.edg.xml", "hex.con.xml", "netconvert.log", EDGE_TABLE,
                 META_FILE, NET_FILE]
        if (out / NET_FILE).exists():
            (out / NET_FILE).unlink()
        for name in names:
            os.replace(tmp / name, out / name)
    except OSError as exc:
        raise NetgenError(f"--out {out}: cannot write there ({exc.strerror})") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out / NET_FILE


def network_matches(out_dir: str | os.PathLike[str], rings: int, edge_miles: float,
                    origin_lonlat: tuple[float, ...] = ()) -> bool:
    """True if ``out_dir`` holds a complete network generated for these parameters."""
    out = Path(out_dir)
    try:
        meta = json.loads((out / META_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return (
        (out / NET_FILE).is_file()
        and (out / EDGE_TABLE).is_file()
        and meta.get("rings") == rings
        and math.isclose(float(meta.get("edge_miles", -1)), float(edge_miles))
        and meta.get("format") == NETGEN_FORMAT
        and [float(v) for v in meta.get("origin_lonlat", [])] == [float(v) for v in
                                                                 origin_lonlat]
    )
