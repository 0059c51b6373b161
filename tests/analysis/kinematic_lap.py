"""One kinematic lap of a track from its start line, forward or driven the opposite way round.

No simulation: the car follows the centreline (n = 0) at v(s) = clip(sqrt(1.4 g / |kappa|),
15, 52) m/s smoothed over 60 m (as :mod:`synthetic_session`), so ay = v^2 kappa in the car's
frame (left positive, docs/CONVENTIONS.md). Reversed, the car runs from the line backwards,
s = L - d, its heading is the track's plus pi and its left is the track's right: ay = -v^2
kappa(s). GPS fixes are placed in WGS84 by the track's own origin and rotation (a real log).
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pymap3d

from lmp2drake.core.units import GRAVITY


def kinematic_speed(track) -> tuple[np.ndarray, np.ndarray]:
    """(s on a 1 m grid, speed m/s): 1.4 g of lateral acceleration on the track's curvature,
    15-52 m/s, smoothed over 61 m around the lap (a plausible, driver-free speed trace)."""
    L = track.length
    s_grid = np.arange(0.0, L, 1.0)
    k = np.abs(track.interp(s_grid).curvature)
    v_track = np.clip(np.sqrt(1.4 * GRAVITY / np.maximum(k, 1e-6)), 15.0, 52.0)
    w = np.ones(61) / 61.0
    return s_grid, np.convolve(np.r_[v_track[-30:], v_track, v_track[:30]], w, mode="valid")


def kinematic_lap(track, *, reverse: bool = False, laps: float = 1.0, rate_hz: float = 20.0,
                  odometer_scale: float = 1.0, gps: bool = True) -> pd.DataFrame:
    """Our SI channels of ``laps`` laps of ``track`` from the line; ``odometer_scale``
    multiplies the logged distance (a miscalibrated odometer); ``gps=False`` drops the fixes."""
    L = track.length
    s_grid, v_track = kinematic_speed(track)
    d = np.arange(0.0, L * laps, 0.05)                       # distance driven (m)
    s = np.mod(L - d, L) if reverse else np.mod(d, L)
    v = np.interp(s, s_grid, v_track, period=L)
    t = np.r_[0.0, np.cumsum(0.5 * (1 / v[1:] + 1 / v[:-1]) * np.diff(d))]
    ts = np.arange(0.0, t[-1], 1.0 / rate_hz)
    dd = np.interp(ts, t, d)
    ss = np.mod(L - dd, L) if reverse else np.mod(dd, L)
    p = track.interp(ss)
    vv = np.interp(ss, s_grid, v_track, period=L)
    ay = vv * vv * p.curvature * (-1.0 if reverse else 1.0)
    out = {"time_s": ts, "distance_m": dd * odometer_scale, "speed_mps": vv, "ay_mps2": ay,
           "ax_mps2": np.gradient(vv, ts)}
    if gps:
        lat0, lon0 = (float(x) for x in track.meta["origin_lat_lon_deg"].split())
        th = float(track.meta["rotation_rad"])
        e = np.cos(th) * p.x - np.sin(th) * p.y
        n = np.sin(th) * p.x + np.cos(th) * p.y
        lat, lon, _ = pymap3d.enu2geodetic(e, n, np.zeros_like(e), lat0, lon0, 0.0)
        out["gps_lat_deg"], out["gps_lon_deg"] = np.asarray(lat), np.asarray(lon)
    df = pd.DataFrame(out)
    df.attrs["source"] = f"kinematic lap of {track.name}{' reversed' if reverse else ''}"
    return df
