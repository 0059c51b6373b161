"""Distance for correlation: the logger's odometer, else GPS speed integrated and map-matched.

Also the circuit check: a log whose GPS lies far from the track's origin is of another circuit.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from lmp2drake.core.errors import InputError
from lmp2drake.analysis.logs.gps import distance_to, finite_fixes, track_origin

MAX_CIRCUIT_KM = 5.0            # a log whose median fix is further from the track origin is elsewhere
MAX_MATCH_OFFSET_M = 30.0       # fixes further from the centreline are not used for map-matching


def check_circuit(df: pd.DataFrame, track) -> str | None:
    """Refuse a log of another circuit (its median GPS fix > MAX_CIRCUIT_KM from the track origin).

    Returns a note, or None when the log or the track has no position to compare.
    """
    o = track_origin(track)
    if o is None or "gps_lat_deg" not in df:
        return None
    lat = df["gps_lat_deg"].to_numpy(float)
    lon = df["gps_lon_deg"].to_numpy(float)
    ok = np.isfinite(lat) & np.isfinite(lon)
    if not ok.any():
        return None
    d = float(np.median(distance_to(lat[ok], lon[ok], o[0], o[1])))
    src = df.attrs.get("source", "measured log")
    if d > MAX_CIRCUIT_KM * 1e3:
        raise InputError(f"{src}: GPS: expected a log of track {track.name!r} (origin {o[0]:.5f}, "
                         f"{o[1]:.5f}), found its median fix {d / 1e3:.1f} km away "
                         f"(at {np.median(lat[ok]):.5f}, {np.median(lon[ok]):.5f}): another circuit")
    return f"{src}: GPS median fix {d:.0f} m from the origin of track {track.name!r}"


def integrated_distance(df: pd.DataFrame) -> np.ndarray:
    """Trapezoidal integral of speed (m) from the first sample."""
    t = df["time_s"].to_numpy(float)
    v = np.nan_to_num(df["speed_mps"].to_numpy(float))
    return np.r_[0.0, np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))]


def map_matched_factor(df: pd.DataFrame, track, d: np.ndarray) -> float | None:
    """Scale that makes ``d`` (m) cover the distance the GPS fixes travel along ``track``."""
    fixes = finite_fixes(df, track)
    if fixes is None:
        return None
    x, y, ok = fixes
    s, n = track.project(x, y)
    near = np.abs(n) < MAX_MATCH_OFFSET_M
    if near.sum() < 10:
        return None
    su = np.unwrap(s[near] * 2 * np.pi / track.length) * track.length / (2 * np.pi)
    dd = d[ok][near]
    if su[-1] - su[0] <= 0 or dd[-1] - dd[0] <= 0:
        return None
    return float((su[-1] - su[0]) / (dd[-1] - dd[0]))


def ensure_distance(df: pd.DataFrame, track=None) -> pd.DataFrame:
    """``df`` with a ``distance_m`` channel and ``attrs["distance_source"]`` saying where it came from.

    The odometer when the log has one; else GPS speed integrated, scaled by map-matching the
    fixes to ``track`` when it can; else the distance along the GPS fixes. A log with none of
    speed, odometer and GPS is refused.
    """
    src = df.attrs.get("source", "measured log")
    notes = list(df.attrs.get("notes", []))
    if "distance_m" in df and np.isfinite(df["distance_m"]).all():
        df.attrs["distance_source"] = "the logger's odometer"
        return df
    has_gps = "gps_lat_deg" in df and np.isfinite(df["gps_lat_deg"]).any()
    if "speed_mps" in df and np.isfinite(df["speed_mps"]).any():
        d = integrated_distance(df)
        f = map_matched_factor(df, track, d) if track is not None and has_gps else None
        if f is not None and 0.8 < f < 1.25:
            df["distance_m"] = d * f
            how = f"speed integrated and scaled by {f:.4f} to the map-matched GPS distance on {track.name!r}"
        else:
            df["distance_m"] = d
            how = "speed integrated (not map-matched: " + (
                "no GPS)" if not has_gps else "no track origin or too few fixes on the track)" if f is None else f"the map-matched factor {f:.3f} is implausible)")
    elif has_gps:
        df["distance_m"] = df["gps_distance_m"].to_numpy(float)
        how = "along the GPS fixes (no speed channel)"
    else:
        raise InputError(f"{src}: distance: expected an odometer, a speed channel or GPS fixes, "
                         f"found none of them (channels {', '.join(map(str, df.columns[:10]))})")
    df.attrs["distance_source"] = how
    df.attrs["notes"] = notes + [f"{src}: distance_m {how}"]
    return df
