"""From points to a grade profile: resample by geodesic distance, smooth the elevation, differentiate.

Filter: a Gaussian in distance with sigma = 5 DEM cells (150 m for SRTM1, 450 m for SRTM3) unless
given. SRTM's relative noise of a few metres differentiated over 10-30 m steps gives the +-40-60 %
"grades" that no road has; averaging over about ten cells leaves a grade noise near 1-2 % while
keeping climbs of a few hundred metres. The report states the raw and the filtered extremes and
flags grades beyond ROAD_GRADE_LIMIT.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geo import check_coordinates, cumulative_m

ROAD_GRADE_LIMIT = 0.15      # steeper than almost any paved through-road
DEFAULT_SPACING_M = 10.0
SIGMA_CELLS = 5.0


@dataclass
class Profile:
    distance_m: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    elevation_m: np.ndarray       # smoothed
    grade: np.ndarray
    speed_limit_mps: np.ndarray
    raw_elevation_m: np.ndarray
    info: dict = field(default_factory=dict)


def resample(lat: np.ndarray, lon: np.ndarray, spacing_m: float, distance_m: np.ndarray | None = None):
    """Points every `spacing_m` along the polyline (positions interpolated within segments).
    Returns (s, lat, lon, segment index of each point, original cumulative distance)."""
    lat, lon = np.asarray(lat, float), np.asarray(lon, float)
    check_coordinates(lat, lon, "route")
    if len(lat) < 2:
        raise ValueError("a route needs at least two points")
    if not spacing_m > 0:
        raise ValueError(f"spacing_m = {spacing_m} must be > 0")
    cum = cumulative_m(lat, lon) if distance_m is None else np.asarray(distance_m, float)
    if np.any(np.diff(cum) < 0):
        raise ValueError("distances along the route must not decrease")
    keep = np.concatenate([[True], np.diff(cum) > 1e-6])
    lat, lon, cum = lat[keep], lon[keep], cum[keep]
    if cum[-1] <= 0 or len(cum) < 2:
        raise ValueError("the route has zero length (all points coincide)")
    n = max(int(np.floor(cum[-1] / spacing_m)), 1)
    s = np.append(np.arange(n + 1) * spacing_m, cum[-1]) if cum[-1] - n * spacing_m > 1e-6 else np.arange(n + 1) * spacing_m
    seg = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(cum) - 2)
    w = (s - cum[seg]) / (cum[seg + 1] - cum[seg])
    rl = lat[seg] + w * (lat[seg + 1] - lat[seg])
    rn = lon[seg] + w * (lon[seg + 1] - lon[seg])
    return s, rl, rn, seg, keep


def smooth(elevation: np.ndarray, spacing_m: float, sigma_m: float) -> np.ndarray:
    from scipy.ndimage import gaussian_filter1d

    if sigma_m <= 0:
        return np.asarray(elevation, float).copy()
    return gaussian_filter1d(np.asarray(elevation, float), sigma_m / spacing_m, mode="nearest")


def grade_of(distance_m: np.ndarray, elevation_m: np.ndarray) -> np.ndarray:
    return np.gradient(elevation_m, distance_m)


def statistics(p: Profile) -> dict:
    d = np.diff(p.elevation_m)
    raw_grade = np.diff(p.raw_elevation_m) / np.diff(p.distance_m)
    steep = np.abs(p.grade) > ROAD_GRADE_LIMIT
    return {
        "length_m": float(p.distance_m[-1]), "points": int(len(p.distance_m)),
        "ascent_m": float(d[d > 0].sum()), "descent_m": float(-d[d < 0].sum()),
        "elevation_min_m": float(p.elevation_m.min()), "elevation_max_m": float(p.elevation_m.max()),
        "grade_min": float(p.grade.min()), "grade_max": float(p.grade.max()),
        "raw_grade_min": float(raw_grade.min()), "raw_grade_max": float(raw_grade.max()),
        "grade_beyond_limit_m": float(steep.sum() * np.median(np.diff(p.distance_m))),
        "grade_limit": ROAD_GRADE_LIMIT,
        "speed_limit_min_mps": float(p.speed_limit_mps.min()), "speed_limit_max_mps": float(p.speed_limit_mps.max()),
    }


def build_profile(lat, lon, elevation_fn, speed_fn, spacing_m: float = DEFAULT_SPACING_M,
                  sigma_m: float | None = None, cell_m: float | None = None, distance_m=None) -> Profile:
    """Resample, sample the elevation (elevation_fn(lat, lon, distance_m) -> (metres, info)), smooth,
    differentiate.
    speed_fn(segment indices of the kept points) -> m/s per resampled point."""
    from .elevation import fill_missing

    s, rl, rn, seg, keep = resample(lat, lon, spacing_m, distance_m)
    raw, info = elevation_fn(rl, rn, s)
    raw, filled = fill_missing(raw)
    cell = cell_m or info.get("cell_m") or 30.0
    sigma = SIGMA_CELLS * cell if sigma_m is None else sigma_m
    z = smooth(raw, spacing_m, sigma)
    p = Profile(s, rl, rn, z, grade_of(s, z), np.asarray(speed_fn(seg, keep), float), raw,
                {**info, "filled_points": filled, "spacing_m": spacing_m, "smoothing": {
                    "filter": "gaussian in distance", "sigma_m": sigma, "sigma_cells": sigma / cell, "cell_m": cell}})
    return p
