"""When BlueSky reaches the end of a route: its fly-by turns traced, turn by turn, as
its own code flies them (BlueSky 1.1.1, ``bluesky/traffic/autopilot.py``,
``activewpdata.py``, ``route.py``, ``traffic.py``), for the arrival check of
tests/test_bluesky.py and benchmarks/bluesky_fidelity.py.

What BlueSky does with ``ADDWPT``... ``LNAV ON`` (no wind, level flight):

* **Steering.** LNAV commands the track straight at the active waypoint (not back onto
  the leg), and the heading turns towards it at g tan(bank)/TAS (bank 25 deg by
  default), snapping to it once within one step: a circle of radius
  R = TAS^2 / (g tan 25 deg), 2.73 km at 217 kt.
* **Anticipation.** It switches to the next waypoint when within
  R tan(dpsi/2) of the active one, or once it has passed it (the bearing to it more
  than 90 deg off the leg's, or within 4 s of flight and flying away), where dpsi is
  the angle between the bearing *from the point where it switched to this waypoint*
  and the next leg (``calcturn`` on ``curlegdir``), not the angle between the two
  legs. After a turn it flies straight at the next waypoint from inside the corner,
  so the next anticipation angle differs from the route's too. An isolated turn (on
  the leg, the next leg at least R tan(dpsi/2) long) flies the arc tangent to both
  legs and saves 2 R tan(dpsi/2) - R dpsi of flight (:func:`isolated_cut_m`); where a
  turn's anticipation is longer than the leg before it (120 deg on a 3.5 km leg) the
  waypoint is switched at once, skipped, and a loop can follow.
* **Turns on the point.** A ``FLYOVER`` waypoint anticipates nothing: it is switched
  once passed. A ``TURNBANK 90`` waypoint (with its ``TURNSPD``, the aircraft's CAS)
  anticipates R = 0, and the turn towards it is flown at its bank, so the heading
  snaps to the bearing at once (``hexbridge.export.bluesky.flown_route`` writes both
  for a turn sharper than 105 degrees).
* **First turn after LNAV ON.** ``Route.direct`` leaves the active waypoint's turn
  speed at the TAS in m/s, which the first waypoint switch hands to
  ``oldturnspd``; until the track is within 2 deg of the bearing to the active
  waypoint (or the next switch) the autopilot flies that number as a CAS, at 3,000 ft
  116.7 m/s TAS instead of 111.8 m/s, accelerating at the performance model's
  ``axmax``. It happens once per route given (at the entry and after each hold).

:func:`trace` flies that law on a flat frame at BlueSky's time step from the route's
first point and returns when it passes the last.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G0 = 9.80665
R_BLUESKY_M = 6371000.0  # bluesky.tools.aero.Rearth
NM_M = 1852.0
BANK_DEG = 25.0  # BlueSky's default bank angle (autopilot bankdef)
ON_LEG_DEG = 2.0  # autopilot: "oncurrentleg" within 2 deg of the bearing
CLOSE_S = 4.0  # activewpdata.reached: within 4 s of flight and flying away
ON_WAYPOINT_M = 1.0  # closer than this, a bearing is the rounding's


def turn_radius_m(v_ms: float, bank_deg: float = BANK_DEG) -> float:
    """The radius of BlueSky's coordinated turn at ``v_ms``: v^2 / (g tan(bank))."""
    return v_ms**2 / (G0 * math.tan(math.radians(bank_deg)))


def isolated_cut_m(dpsi_rad: float, v_ms: float, bank_deg: float = BANK_DEG) -> float:
    """How much shorter the arc tangent to both legs of a turn of ``dpsi_rad`` is than
    the two legs to and from the corner: 2 R tan(dpsi/2) - R dpsi."""
    r = turn_radius_m(v_ms, bank_deg)
    return 2 * r * math.tan(dpsi_rad / 2) - r * dpsi_rad


def _off(a: float) -> float:
    """``a`` degrees into -180..180."""
    return (a + 180.0) % 360.0 - 180.0


@dataclass
class Traced:
    """:func:`trace`'s answer: ``arrive_s`` from the start to the closest approach of
    the last point; ``lead_s`` how much sooner that is than the polyline flown at the
    route's speed; ``saved_m`` per waypoint switch, the flight saved against the
    polyline from that switch to the next (the last: to the arrival); the path flown,
    ``t`` (s from the start), ``lat``, ``lon`` at every step; ``degenerate``: it switched
    to a waypoint it stood on (a U-turn's way back to a held midpoint after the U-turn
    point was skipped), whose bearing BlueSky takes from the rounding of its own
    copies of the two positions, so that the turn after it cannot be traced."""

    arrive_s: float
    lead_s: float
    saved_m: np.ndarray
    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    degenerate: bool = False


class _Flight:
    """One aircraft under LNAV on the route (``lat``, ``lon``), in BlueSky's own
    geometry (``geo.qdrdist`` for bearings and distances, its position update)."""

    def __init__(self, lat: np.ndarray, lon: np.ndarray, v_ms: float, v_first_ms: float,
                 bank_deg: float, modes: list[str] | None = None):
        from bluesky.tools import geo

        self.qdrdist = lambda la1, lo1, la2, lo2: (
            lambda q, d: (float(q) % 360.0, float(d) * NM_M))(*geo.qdrdist(la1, lo1, la2, lo2))
        self.wlat, self.wlon = np.asarray(lat, float), np.asarray(lon, float)
        self.v, self.v_first = v_ms, v_first_ms
        self.tanb = math.tan(math.radians(bank_deg))
        self.modes = list(modes) if modes is not None else ["FLYBY"] * len(lat)
        legs = [self.qdrdist(self.wlat[i], self.wlon[i], self.wlat[i + 1], self.wlon[i + 1])[1]
                for i in range(len(lat) - 1)]
        # polyline length from each point to the end
        self.togo = np.concatenate([np.cumsum(legs[::-1])[::-1], [0.0]])
        self.lat, self.lon = float(lat[0]), float(lon[0])
        self.hdg, self.tas = self.qdrdist(lat[0], lon[0], lat[1], lon[1])[0], v_ms
        self.k, self.flown, self.t = 1, 0.0, 0.0
        self.first_turn, self.armed = False, True
        self.activate()

    def to_active(self) -> tuple[float, float]:
        """(bearing deg, distance m) to the active waypoint."""
        return self.qdrdist(self.lat, self.lon, self.wlat[self.k], self.wlon[self.k])

    def activate(self) -> None:
        """Route.direct / wppassingcheck on a new active waypoint: the leg direction
        from here and the anticipation distance (calcturn)."""
        k, n = self.k, len(self.wlat)
        self.legdir = self.to_active()[0]
        nxt = (self.qdrdist(self.wlat[k], self.wlon[k], self.wlat[k + 1], self.wlon[k + 1])[0]
               if k + 1 < n else self.legdir)
        # a fly-over waypoint anticipates nothing; a TURNBANK one (90 deg) by R = 0
        r = self.tas**2 / (G0 * self.tanb) if self.modes[k] == "FLYBY" else 0.0
        self.turndist = abs(r * math.tan(math.radians(0.5 * abs(_off(self.legdir - nxt)))))

    def reached(self, qdr: float, dist: float) -> bool:
        close = dist / max(self.tas, 1e-4) < CLOSE_S and abs(_off(self.hdg - qdr)) > 90.0
        return close or abs(_off(qdr - self.legdir)) > 90.0 or dist < self.turndist

    def saved(self, dist: float) -> float:
        return self.togo[0] - (dist + self.togo[self.k]) - self.flown

    def step(self, dt: float, ax: float) -> None:
        """One time step: the autopilot's speed and track, then airspeed, heading and
        position as ``Traffic.update_airspeed`` and ``update_pos`` do them."""
        qdr = self.to_active()[0]
        on_leg = abs(_off(self.hdg - qdr)) < ON_LEG_DEG
        self.first_turn = self.first_turn and not on_leg
        v_sel = self.v_first if self.first_turn else self.v
        dv = v_sel - self.tas
        self.tas = v_sel if abs(dv) <= ax * dt else self.tas + math.copysign(ax * dt, dv)
        # the turn towards a TURNBANK waypoint is flown at its bank, 90 deg: at once
        rate = (math.inf if self.modes[self.k] == "TURNBANK" else
                math.degrees(G0 * self.tanb / self.tas))
        dh = _off(qdr - self.hdg)
        self.hdg = (self.hdg + math.copysign(rate * dt, dh)) % 360 if abs(dh) > rate * dt else qdr
        h = math.radians(self.hdg)
        self.lat += math.degrees(dt * self.tas * math.cos(h) / R_BLUESKY_M)
        self.lon += math.degrees(dt * self.tas * math.sin(h) / math.cos(math.radians(self.lat))
                                 / R_BLUESKY_M)
        self.flown += self.tas * dt
        self.t += dt


def trace(lat: np.ndarray, lon: np.ndarray, v_ms: float, alt_m: float, dt: float,
          ax_ms2: float, bank_deg: float = BANK_DEG, until_s: float = math.inf,
          modes: list[str] | None = None) -> Traced:
    """BlueSky's flight of the route (lat, lon) under LNAV from its first point, heading
    for the second at ``v_ms`` TAS at ``alt_m``, at time step ``dt``, its speed changes
    at ``ax_ms2`` (module docstring), to the arrival or ``until_s`` (then ``arrive_s``
    and ``lead_s`` are NaN). ``modes``: each point's waypoint mode
    (:func:`hexbridge.export.bluesky.flown_route`; default all ``FLYBY``)."""
    from bluesky.tools.aero import vcas2tas

    if len(lat) < 2:
        return Traced(0.0, 0.0, np.zeros(0), np.zeros(1), np.asarray(lat[:1]),
                      np.asarray(lon[:1]))
    f = _Flight(lat, lon, v_ms, float(vcas2tas(v_ms, alt_m)), bank_deg, modes)
    n = len(lat)
    saved: list[float] = []
    path = [(0.0, f.lat, f.lon)]
    degenerate = False
    t_max = min(10.0 * f.togo[0] / v_ms + 600.0, until_s)
    while f.t < t_max:
        qdr, dist = f.to_active()
        if f.reached(qdr, dist):
            if f.k == n - 1:
                break
            saved.append(f.saved(dist))
            f.k += 1
            f.first_turn, f.armed = f.armed, False
            f.activate()
            degenerate = degenerate or f.to_active()[1] < ON_WAYPOINT_M
        f.step(dt, ax_ms2)
        path.append((f.t, f.lat, f.lon))
    pt, plat, plon = (np.asarray(c) for c in zip(*path, strict=True))
    if f.t >= until_s:
        return Traced(math.nan, math.nan, np.asarray(saved), pt, plat, plon, degenerate)
    qdr, dist = f.to_active()
    ahead = dist * math.cos(math.radians(_off(qdr - f.hdg)))  # on to the closest point
    arrive = f.t + ahead / f.tas
    saved.append(f.togo[0] - f.flown - ahead)
    lead = f.togo[0] / v_ms - arrive
    return Traced(arrive, lead, np.diff(np.concatenate([[0.0], saved])), pt, plat, plon,
                  degenerate)
