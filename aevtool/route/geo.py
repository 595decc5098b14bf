"""Geodesic distances on the WGS84 ellipsoid (Karney's algorithm, geographiclib)."""
from __future__ import annotations

import numpy as np


def _geod():
    from geographiclib.geodesic import Geodesic

    return Geodesic.WGS84


def geodesic_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    from geographiclib.geodesic import Geodesic

    return _geod().Inverse(lat1, lon1, lat2, lon2, Geodesic.DISTANCE)["s12"]


def check_coordinates(lat, lon, what: str = "point") -> None:
    lat, lon = np.asarray(lat, float), np.asarray(lon, float)
    if lat.shape != lon.shape or lat.size < 1:
        raise ValueError(f"{what}: latitude and longitude arrays must have the same, non-zero length")
    bad = ~((lat >= -90) & (lat <= 90))
    if bad.any():
        raise ValueError(f"{what}: latitude {lat[bad][0]} is outside [-90, 90] degrees")
    bad = ~((lon >= -180) & (lon <= 180))
    if bad.any():
        raise ValueError(f"{what}: longitude {lon[bad][0]} is outside [-180, 180] degrees")


def cumulative_m(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Distance along a polyline from its first point, geodesic per segment."""
    from geographiclib.geodesic import Geodesic

    g, mask = _geod(), Geodesic.DISTANCE
    seg = [g.Inverse(a, b, c, d, mask)["s12"] for a, b, c, d in zip(lat[:-1], lon[:-1], lat[1:], lon[1:])]
    return np.concatenate([[0.0], np.cumsum(seg)])
