"""GPS helpers: distance along the fixes, and WGS84 fixes in a track's world frame."""
from __future__ import annotations

import numpy as np
import pymap3d

EARTH_RADIUS_M = 6371e3     # mean radius, for the haversine distance


def gps_distance(lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    """Cumulative great-circle (haversine) distance along the fixes (m); NaN fixes add nothing."""
    la = np.radians(np.asarray(lat_deg, float))
    lo = np.radians(np.asarray(lon_deg, float))
    if la.size < 2:
        return np.zeros(la.size)
    a = np.sin(np.diff(la) / 2) ** 2 + np.cos(la[:-1]) * np.cos(la[1:]) * np.sin(np.diff(lo) / 2) ** 2
    d = 2 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(a, 0, 1)))
    return np.concatenate([[0.0], np.cumsum(np.nan_to_num(d))])


def track_origin(track) -> tuple[float, float, float] | None:
    """(lat0_deg, lon0_deg, rotation_rad) of a track built from WGS84 input, else None."""
    o = str(track.meta.get("origin_lat_lon_deg", "")).split()
    if len(o) != 2:
        return None
    try:
        return float(o[0]), float(o[1]), float(track.meta.get("rotation_rad", 0.0))
    except ValueError:
        return None


def to_track_frame(track, lat_deg: np.ndarray, lon_deg: np.ndarray):
    """WGS84 fixes -> (x, y) in the track's W frame (ENU at its origin, rotated as it was built)."""
    o = track_origin(track)
    if o is None:
        return None, None
    lat0, lon0, th = o
    e, n, _ = pymap3d.geodetic2enu(np.asarray(lat_deg, float), np.asarray(lon_deg, float),
                                   np.zeros(np.size(lat_deg)), lat0, lon0, 0.0)
    c, s = np.cos(th), np.sin(th)
    return c * np.asarray(e) + s * np.asarray(n), -s * np.asarray(e) + c * np.asarray(n)


def distance_to(lat_deg, lon_deg, lat0_deg: float, lon0_deg: float) -> np.ndarray:
    """Great-circle distance of each fix from one point (m)."""
    la = np.radians(np.asarray(lat_deg, float))
    lo = np.radians(np.asarray(lon_deg, float))
    la0, lo0 = np.radians(lat0_deg), np.radians(lon0_deg)
    a = np.sin((la - la0) / 2) ** 2 + np.cos(la) * np.cos(la0) * np.sin((lo - lo0) / 2) ** 2
    return 2 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(a, 0, 1)))


def log_to_track_frame(df, track):
    """(x, y) of a log's fixes in ``track``'s W frame, or (None, None).

    A simulated log (``Origin`` in its metadata, :mod:`lmp2drake.analysis.logger_model`) has W
    positions written as ENU about that origin; a real log is placed by the track's own origin
    and rotation.
    """
    if "gps_lat_deg" not in df:
        return None, None
    lat = df["gps_lat_deg"].to_numpy(float)
    lon = df["gps_lon_deg"].to_numpy(float)
    o = str(df.attrs.get("metadata", {}).get("Origin", "")).replace(",", " ").split()
    if len(o) >= 2:
        try:
            lat0, lon0 = float(o[0]), float(o[1])
        except ValueError:
            return None, None
        e, n, _ = pymap3d.geodetic2enu(lat, lon, np.zeros(len(lat)), lat0, lon0, 0.0)
        return np.asarray(e), np.asarray(n)
    return to_track_frame(track, lat, lon)


def finite_fixes(df, track, min_fixes: int = 10):
    """(x, y, mask) of a log's finite fixes in ``track``'s W frame (m; ``mask`` picks them
    from the log's rows), or None without GPS or with fewer than ``min_fixes`` of them."""
    x, y = log_to_track_frame(df, track)
    if x is None:
        return None
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < min_fixes:
        return None
    return x[ok], y[ok], ok
