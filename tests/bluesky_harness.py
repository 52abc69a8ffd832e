"""Fly a BlueSky scenario file in BlueSky itself and measure it against the run it was
exported from (tests/test_bluesky.py and benchmarks/bluesky_fidelity.py).

BlueSky (``pip install "hexbridge[bluesky]"``) is started once per process, headless
(``bluesky.init(mode="sim", detached=True, workdir=...)``); :func:`fly` loads a file
with ``IC``, sets the time step, steps until the last command has run and no aircraft
is left, and returns every aircraft's positions at every step.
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
    """What BlueSky flew: per callsign, times (s) and (lat, lon) in degrees."""

    t: dict[str, list[float]] = field(default_factory=dict)
    lat: dict[str, list[float]] = field(default_factory=dict)
    lon: dict[str, list[float]] = field(default_factory=dict)
    end_t: float = 0.0
    left: list[str] = field(default_factory=list)
    steps: int = 0

    def track(self, cs: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return (np.asarray(self.t[cs]), np.asarray(self.lat[cs]), np.asarray(self.lon[cs]))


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
        for k, cs in enumerate(bs.traf.id):
            out.t.setdefault(cs, []).append(t)
            out.lat.setdefault(cs, []).append(float(bs.traf.lat[k]))
            out.lon.setdefault(cs, []).append(float(bs.traf.lon[k]))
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


G0 = 9.80665
BANK_DEG = 25.0  # BlueSky's default bank angle (autopilot bankdef)


def turn_radius_m(v_ms: float, bank_deg: float = BANK_DEG) -> float:
    """The radius of BlueSky's coordinated turn at ``v_ms``: v^2 / (g tan(bank))."""
    return v_ms**2 / (G0 * math.tan(math.radians(bank_deg)))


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


def flyby_lead_s(lat: np.ndarray, lon: np.ndarray, v_ms: float) -> float:
    """How much earlier a fly-by flight of the route reaches its end than one that
    flies through every point: each turn of dpsi cuts 2 R tan(dpsi/2) of straight legs
    and flies an arc of R dpsi instead (never more than the two legs it joins)."""
    if len(lat) < 3:
        return 0.0
    d, legs = turns(lat, lon)
    r = turn_radius_m(v_ms)
    cut = 2 * r * np.tan(np.minimum(d, math.radians(179.0)) / 2) - r * d
    return float(np.minimum(cut, legs[:-1] + legs[1:]).sum() / v_ms)


def miss_tolerance_m(lat: np.ndarray, lon: np.ndarray, v_ms: float, dt: float
                     ) -> np.ndarray:
    """Per point of a route (the first excluded), how far a fly-by turn passes from it:
    R (1/cos(dpsi/2) - 1) for the turn at it or at the point before (after a sharp
    turn the aircraft is still off the line), plus a step of flight."""
    n = len(lat)
    dpsi = np.zeros(n)
    if n >= 3:
        dpsi[1:-1] = turns(lat, lon)[0]
    worst = np.maximum(dpsi, np.concatenate([[0.0], dpsi[:-1]]))
    worst = np.minimum(worst, math.radians(170.0))
    r = turn_radius_m(v_ms)
    return (r * (1 / np.cos(worst / 2) - 1) + v_ms * dt)[1:]
