"""The International Standard Atmosphere (ISA, ICAO Doc 7488) in the troposphere, and
the conversion of a true airspeed to the calibrated airspeed BlueSky's commands take.

A hexbridge aircraft flies at its ``speed_mph`` over the ground (no wind): that is its
true airspeed (TAS). BlueSky's ``CRE``, ``ADDWPT`` and ``MOVE`` take a speed as a CAS
in knots (with ``CASMACHTHR 0`` never as a Mach number) and fly the TAS of that CAS at
the aircraft's altitude. The conversion is the compressible one (the impact pressure
of the TAS at the altitude's pressure and temperature, read back at sea level):
250 mph = 217.2 kt TAS is 208.1 kt CAS at 3,000 ft.
"""

from __future__ import annotations

import math

MPH_KT = 1609.344 / 1852.0  # knots per mile per hour
FT_M = 0.3048
KT_MS = 1852.0 / 3600.0

T0 = 288.15  # K, sea-level temperature
P0 = 101325.0  # Pa, sea-level pressure
LAPSE = 0.0065  # K/m, troposphere lapse rate
R_AIR = 287.05287  # J/(kg K)
G0 = 9.80665  # m/s^2
GAMMA = 1.4
TROPOPAUSE_M = 11000.0


def isa(alt_m: float) -> tuple[float, float]:
    """(temperature K, pressure Pa) of the ISA at ``alt_m`` metres (troposphere only)."""
    if not 0.0 <= alt_m <= TROPOPAUSE_M:
        raise ValueError(f"altitude {alt_m:g} m: the ISA here covers 0 to {TROPOPAUSE_M:g} m")
    t = T0 - LAPSE * alt_m
    return t, P0 * (t / T0) ** (G0 / (LAPSE * R_AIR))


def tas_to_cas(tas_ms: float, alt_m: float) -> float:
    """The calibrated airspeed (m/s) of a true airspeed ``tas_ms`` at ``alt_m``."""
    t, p = isa(alt_m)
    a = math.sqrt(GAMMA * R_AIR * t)
    a0 = math.sqrt(GAMMA * R_AIR * T0)
    k = (GAMMA - 1.0) / 2.0
    e = GAMMA / (GAMMA - 1.0)
    qc = p * ((1.0 + k * (tas_ms / a) ** 2) ** e - 1.0)
    return a0 * math.sqrt(((qc / P0 + 1.0) ** (1.0 / e) - 1.0) / k)


def cas_kt_of_mph(speed_mph: float, alt_ft: float) -> float:
    """The CAS in knots of a true airspeed in mph at ``alt_ft`` feet."""
    return tas_to_cas(speed_mph * MPH_KT * KT_MS, alt_ft * FT_M) / KT_MS
