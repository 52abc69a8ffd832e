"""The geo-referenced airspace (docs/model.md, Extensions): ``grid.origin_lonlat = [lon, lat]``
puts the centre of cell (0, 0) at that point, x east and y north in miles of the UTM
zone of that point (a conformal projection; WGS84).

The SUMO network carries the same projection (``<location netOffset=...
projParameter=...>``): network (x, y) in metres plus (E0, N0), the origin's UTM
easting and northing, are UTM coordinates, so SUMO's geo outputs and sumolib's
``convertXY2LonLat`` give longitude and latitude.

pyproj is imported only here, and only when a frame is made: a scenario without
``origin_lonlat`` never needs it (``pip install "hexbridge[geo]"`` installs it).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import ConfigError
from .geometry import MILE_M


def utm_zone(lon: float, lat: float) -> tuple[int, bool]:
    """The UTM zone number of (lon, lat) and whether it is a southern-hemisphere zone
    (the standard 6-degree zones, with the Norway and Svalbard exceptions)."""
    zone = int(math.floor((lon + 180.0) / 6.0)) % 60 + 1
    if 56.0 <= lat < 64.0 and 3.0 <= lon < 12.0:
        zone = 32
    elif 72.0 <= lat < 84.0 and 0.0 <= lon < 42.0:
        zone = 31 + 2 * int((lon + 3.0) // 12.0) if lon >= 9.0 else 31
    return zone, lat < 0.0


def proj_string(lon: float, lat: float) -> str:
    """The PROJ string of the UTM zone of (lon, lat), as SUMO writes it."""
    zone, south = utm_zone(lon, lat)
    return (f"+proj=utm +zone={zone}{' +south' if south else ''} +ellps=WGS84 "
            f"+datum=WGS84 +units=m +no_defs")


def _pyproj() -> Any:
    try:
        import pyproj
    except ImportError:
        raise ConfigError('grid.origin_lonlat: needs pyproj; pip install "hexbridge[geo]"') \
            from None
    return pyproj


class GeoFrame:
    """Miles of the grid <-> longitude/latitude around ``origin`` = (lon, lat)."""

    def __init__(self, origin: tuple[float, ...] | list[float]):
        lon, lat = (float(v) for v in origin)
        self.origin = (lon, lat)
        self.proj = proj_string(lon, lat)
        pyproj = _pyproj()
        utm = pyproj.CRS.from_proj4(self.proj)
        self._to_geo = pyproj.Transformer.from_crs(utm, "EPSG:4326", always_xy=True)
        self._to_utm = pyproj.Transformer.from_crs("EPSG:4326", utm, always_xy=True)
        e0, n0 = self._to_utm.transform(lon, lat)
        self.easting, self.northing = float(e0), float(n0)

    @property
    def net_offset(self) -> tuple[float, float]:
        """SUMO's netOffset: added to UTM metres it gives network metres."""
        return -self.easting, -self.northing

    def lonlat(self, x_mi: Any, y_mi: Any) -> tuple[np.ndarray, np.ndarray]:
        """Longitude and latitude (degrees) of grid points in miles."""
        x = np.asarray(x_mi, dtype=np.float64) * MILE_M + self.easting
        y = np.asarray(y_mi, dtype=np.float64) * MILE_M + self.northing
        lon, lat = self._to_geo.transform(x, y)
        return np.asarray(lon), np.asarray(lat)

    def miles(self, lon: Any, lat: Any) -> tuple[np.ndarray, np.ndarray]:
        """Grid miles of longitude/latitude points."""
        e, n = self._to_utm.transform(np.asarray(lon, float), np.asarray(lat, float))
        return ((np.asarray(e) - self.easting) / MILE_M,
                (np.asarray(n) - self.northing) / MILE_M)


def great_circle_miles(lon1: float, lat1: float, lon2: float, lat2: float) -> float:
    """Geodesic distance on the WGS84 ellipsoid, in miles (pyproj's Geod)."""
    geod = _pyproj().Geod(ellps="WGS84")
    _a, _b, d = geod.inv(lon1, lat1, lon2, lat2)
    return float(d) / MILE_M
