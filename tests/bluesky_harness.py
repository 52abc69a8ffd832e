"""Fly a BlueSky scenario file in BlueSky itself and measure it against the run it was
exported from (tests/test_bluesky.py and benchmarks/bluesky_fidelity.py).

BlueSky (``pip install "hexbridge[bluesky]"``) is started once per process, headless
(``bluesky.init(mode="sim", detached=True, workdir=...)``); :func:`fly` loads a file
with ``IC``, sets the time step, steps until the last command has run and no aircraft
is left, and returns every aircraft's state at every step. :func:`closest_pass` finds
when an aircraft came nearest a point; tests/bluesky_lnav.py says when BlueSky's fly-by
turns bring it to the end of its route.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

_STARTED: dict[str, object] = {}
R_EARTH_M = 6371008.8


def start(workdir: Path):
    """BlueSky, initialised once per process in ``workdir``."""
    if "bs" not in _STARTED:
        import bluesky as bs

        workdir.mkdir(parents=True, exist_ok=True)
        bs.init(mode="sim", detached=True, workdir=str(workdir))
        _STARTED["bs"] = bs
    return _STARTED["bs"]


@dataclass
class Flown:
    """What BlueSky flew: per callsign at every step, the time (s), (lat, lon) in
    degrees, the TAS (m/s), the performance model's greatest acceleration ``axmax``
    (m/s^2) and the index of the active waypoint in the route last given (-1: none)."""

    t: dict[str, list[float]] = field(default_factory=dict)
    lat: dict[str, list[float]] = field(default_factory=dict)
    lon: dict[str, list[float]] = field(default_factory=dict)
    tas: dict[str, list[float]] = field(default_factory=dict)
    ax: dict[str, list[float]] = field(default_factory=dict)
    iwp: dict[str, list[int]] = field(default_factory=dict)
    end_t: float = 0.0
    left: list[str] = field(default_factory=list)
    steps: int = 0

    def track(self, cs: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return (np.asarray(self.t[cs]), np.asarray(self.lat[cs]), np.asarray(self.lon[cs]))

    def axmax(self, cs: str) -> float:
        """The median of its ``axmax`` (the acceleration BlueSky changes its speed at)."""
        return float(np.median(self.ax[cs]))


def last_time(scn: Path) -> float:
    """The time stamp of the file's last command (s)."""
    last = 0.0
    for line in scn.read_text(encoding="utf-8").splitlines():
        m = re.match(r"(\d+):(\d+):([\d.]+)>", line)
        if m:
            last = max(last, int(m[1]) * 3600 + int(m[2]) * 60 + float(m[3]))
    return last


def fly(bs, scn: Path, dt: float = 0.5, margin_s: float = 5.0) -> Flown:
    """Run ``scn`` in BlueSky at time step ``dt``; record every aircraft every step."""
    bs.stack.stack(f"IC {scn.resolve()}")
    bs.sim.step()  # IC resets the simulation
    bs.stack.stack(f"DT {dt}")
    t_end = last_time(scn) + margin_s
    out = Flown()
    while bs.sim.simt <= t_end:
        bs.sim.step()
        out.steps += 1
        t = float(bs.sim.simt)
        tr = bs.traf
        for k, cs in enumerate(tr.id):
            out.t.setdefault(cs, []).append(t)
            out.lat.setdefault(cs, []).append(float(tr.lat[k]))
            out.lon.setdefault(cs, []).append(float(tr.lon[k]))
            out.tas.setdefault(cs, []).append(float(tr.tas[k]))
            out.ax.setdefault(cs, []).append(float(tr.perf.axmax[k]))
            out.iwp.setdefault(cs, []).append(int(tr.ap.route[k].iactwp))
    out.end_t = float(bs.sim.simt)
    out.left = list(bs.traf.id)
    return out


def metres(lat1, lon1, lat2, lon2) -> np.ndarray:
    """Great-circle distance (m) on a sphere of the Earth's mean radius."""
    p1, p2 = np.radians(lat1), np.radians(lat2)
    dp, dl = p2 - p1, np.radians(np.asarray(lon2) - np.asarray(lon1))
    h = np.sin(dp / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dl / 2) ** 2
    return 2 * R_EARTH_M * np.arcsin(np.sqrt(np.clip(h, 0, 1)))


def waypoints(scn: Path) -> dict[str, list[tuple[float, float, float]]]:
    """Per callsign, the (time of the command, lat, lon) of its ADDWPT lines."""
    out: dict[str, list[tuple[float, float, float]]] = {}
    pat = re.compile(r"(\d+):(\d+):([\d.]+)>ADDWPT (\w+),([-\d.]+),([-\d.]+),")
    for line in scn.read_text(encoding="utf-8").splitlines():
        m = pat.match(line)
        if m:
            t = int(m[1]) * 3600 + int(m[2]) * 60 + float(m[3])
            out.setdefault(m[4], []).append((t, float(m[5]), float(m[6])))
    return out


def closest_pass(t: np.ndarray, lat: np.ndarray, lon: np.ndarray, wlat: float,
                 wlon: float, after: float = -math.inf) -> tuple[float, float]:
    """(distance m, time s) of the closest approach to (wlat, wlon) at or after
    ``after``: the nearest sample, refined along its local velocity."""
    sel = t >= after - 1e-9
    if not sel.any():
        return math.inf, math.nan
    t, lat, lon = t[sel], lat[sel], lon[sel]
    d = metres(lat, lon, wlat, wlon)
    k = int(np.argmin(d))
    if len(t) < 2:
        return float(d[k]), float(t[k])
    a, b = (k - 1, k) if k == len(t) - 1 else (k, k + 1)
    # local flat frame (m) around the waypoint
    cx = math.cos(math.radians(wlat)) * math.radians(1) * R_EARTH_M
    cy = math.radians(1) * R_EARTH_M
    pa = np.array([(lon[a] - wlon) * cx, (lat[a] - wlat) * cy])
    pb = np.array([(lon[b] - wlon) * cx, (lat[b] - wlat) * cy])
    v = (pb - pa) / (t[b] - t[a])
    vv = float(v @ v)
    if vv <= 0:
        return float(d[k]), float(t[k])
    s = -float(pa @ v) / vv  # time after t[a] of the closest point of the line
    s = min(max(s, -(t[b] - t[a])), 2 * (t[b] - t[a]))
    p = pa + s * v
    return float(np.hypot(*p)), float(t[a] + s)


def turns(lat: np.ndarray, lon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heading change (rad, 0..pi) at each interior point of a route and the lengths
    (m) of its legs."""
    cx = np.cos(np.radians(lat.mean())) * math.radians(1) * R_EARTH_M
    cy = math.radians(1) * R_EARTH_M
    p = np.column_stack([lon * cx, lat * cy])
    seg = np.diff(p, axis=0)
    legs = np.hypot(seg[:, 0], seg[:, 1])
    ang = np.arctan2(seg[:, 0], seg[:, 1])
    d = np.abs((np.diff(ang) + math.pi) % (2 * math.pi) - math.pi)
    return d, legs


@dataclass
class Compared:
    """One aircraft of a waypoint export, BlueSky against its traced turns
    (:func:`compare`): per waypoint of its route (the first excluded) the closest
    approach in BlueSky and in the trace (m), within the part of the flight that is due
    to pass it (NaN in the trace for a part it cannot trace: ``Traced.degenerate``);
    ``t_arr``, BlueSky's closest approach to the exit after the last hold
    (s), ``t_traced`` the trace's and ``cut_off`` whether the trace comes after the
    aircraft's ``DEL`` (BlueSky deletes it on the way); ``traced``, the last part's
    :class:`bluesky_lnav.Traced`; ``untraced``, the route index each untraced part
    starts at."""

    miss_bs: np.ndarray
    miss_traced: np.ndarray
    t_arr: float
    t_traced: float
    cut_off: bool
    traced: object
    untraced: list[int]


def compare(f: Flown, cs: str, lat: np.ndarray, lon: np.ndarray,
            holds: list[tuple[float, float, int]], entry_s: float, end_s: float,
            v_ms: float, alt_m: float, dt: float, flown: tuple | None = None) -> Compared:
    """Aircraft ``cs`` of ``f``, flying the route (``lat``, ``lon``) from ``entry_s``,
    held at route point k from start to end for each of ``holds``, deleted at ``end_s``:
    each part between holds (a new route from the held point, heading for the next)
    traced with :func:`bluesky_lnav.trace` and set beside BlueSky's. ``flown``: the
    points the file gives BlueSky for the route, (lat, lon, modes, index of each route
    point among them) (:func:`hexbridge.export.bluesky.flown_route`); default the
    route's own, all fly-by."""
    from bluesky_lnav import trace

    if flown is None:
        flown = (lat, lon, ["FLYBY"] * len(lat), np.arange(len(lat)))
    flat, flon, modes, idx = flown
    t, blat, blon = f.track(cs)
    starts = [(0, entry_s)] + [(k, h_end) for _s, h_end, k in holds]
    ends = [(k, h_start) for h_start, _e, k in holds] + [(len(lat) - 1, end_s)]
    miss_bs, miss_tr, untraced = [], [], []
    for n, ((k0, t0), (k1, t1)) in enumerate(zip(starts, ends, strict=True)):
        last = n == len(starts) - 1  # to the arrival; the others to their hold
        i0 = int(idx[k0])
        tr = trace(flat[i0:], flon[i0:], v_ms, alt_m, dt, f.axmax(cs),
                   until_s=math.inf if last else t1 - t0 + dt, modes=list(modes[i0:]))
        if tr.degenerate:
            untraced.append(k0)
        # up to the hold's start: a MOVE runs in the step after its time, so BlueSky's
        # sample at that time is the last one before it
        sel_bs = (t >= t0 - 1e-6) & (t <= t1 + 1e-6)
        sel_tr = tr.t <= t1 - t0 + 1e-6
        for j in range(k0 + 1, k1 + 1):
            miss_bs.append(closest_pass(t[sel_bs], blat[sel_bs], blon[sel_bs],
                                        lat[j], lon[j])[0])
            miss_tr.append(math.nan if tr.degenerate else closest_pass(
                tr.t[sel_tr], tr.lat[sel_tr], tr.lon[sel_tr], lat[j], lon[j])[0])
    t_arr = closest_pass(t, blat, blon, lat[-1], lon[-1], after=starts[-1][1])[1]
    t_traced = starts[-1][1] + tr.arrive_s
    return Compared(np.asarray(miss_bs), np.asarray(miss_tr), t_arr, t_traced,
                    t_traced > end_s + dt, tr, untraced)
