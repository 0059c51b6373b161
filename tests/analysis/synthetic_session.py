"""A kinematic session on the committed Zwartkops centreline, written as each logger writes it.

The car drives the centreline (n = 0) at v(s) = clip(sqrt(1.4 g / |k|), 15, 52) m/s smoothed
over 60 m, times a per-lap factor. An out-lap starts from 2 m/s 300 m before the line, three
flying laps follow (factors 1.00, 1.03, 0.98: lap 2 is the fastest), then an in-lap slows to
3 m/s 500 m after the last crossing. Positions are placed in WGS84 with the track's own origin
and rotation, so they lie on the real circuit. The crossing times are known exactly.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pymap3d

from lmp2drake.core.units import GRAVITY

from kinematic_lap import kinematic_speed

FACTORS = (1.00, 1.03, 0.98)


def session(track, rate_hz: float = 20.0):
    """(frame of our SI channels, crossing times (s)) of the session on ``track``."""
    L = track.length
    s_grid, v_track = kinematic_speed(track)

    def v_of(s, lap_factor):
        return np.interp(np.mod(s, L), s_grid, v_track, period=L) * lap_factor

    # time as a function of distance: t(s) = integral of ds / v(s) on a 5 cm grid
    n_laps = len(FACTORS)
    out_s = np.arange(-300.0, L * n_laps + 500.0, 0.05)
    lap = np.floor(out_s / L).astype(int)
    v = v_of(out_s, 1.0)
    for k, f in enumerate(FACTORS):
        v = np.where(lap == k, v_of(out_s, f), v)
    v = np.where(lap < 0, np.minimum(v, np.sqrt(2.0 ** 2 + 2 * 3.0 * (out_s + 300.0))), v)  # out of the pits
    frac = (out_s - L * n_laps) / 500.0
    v = np.where(lap >= n_laps, np.maximum(3.0, v * (1.0 - frac)), v)                        # into the pits
    out_t = np.r_[0.0, np.cumsum(0.5 * (1 / v[1:] + 1 / v[:-1]) * np.diff(out_s))]
    crossings = list(np.interp(L * np.arange(n_laps + 1), out_s, out_t))
    ts = np.arange(0.0, out_t[-1], 1.0 / rate_hz)
    ss = np.interp(ts, out_t, out_s)
    v = np.gradient(ss, ts)
    p = track.interp(ss)
    lat0, lon0 = (float(x) for x in track.meta["origin_lat_lon_deg"].split())
    th = float(track.meta["rotation_rad"])
    e = np.cos(th) * p.x - np.sin(th) * p.y
    n = np.sin(th) * p.x + np.cos(th) * p.y
    lat, lon, h = pymap3d.enu2geodetic(e, n, p.z, lat0, lon0, 1440.0)
    heading_deg = np.mod(90.0 - np.degrees(p.heading + th), 360.0)      # compass, clockwise
    df = pd.DataFrame({"time_s": ts, "speed_mps": v, "gps_lat_deg": np.asarray(lat),
                       "gps_lon_deg": np.asarray(lon), "height_m": np.asarray(h),
                       "heading_deg": heading_deg, "ay_mps2": v * v * p.curvature,
                       "ax_mps2": np.gradient(v, ts), "distance_m": ss - ss[0]})
    return df, np.array(crossings[: len(FACTORS) + 1])


def _hhmmss(t_of_day: np.ndarray) -> list[str]:
    t = np.mod(t_of_day, 86400.0)
    hh, rem = np.divmod(t, 3600.0)
    mm, ss = np.divmod(rem, 60.0)
    return [f"{int(a):02d}{int(b):02d}{c:06.3f}" for a, b, c in zip(hh, mm, ss)]


def write_vbox_session(df: pd.DataFrame, path, *, start_utc_s: float = 86400.0 - 30.0,
                       gate=None, encoding: str = "latin-1", units_layout: str = "per-line",
                       duplicate: bool = True) -> None:
    """The session as a VBOX HD2-style file: Latin-1, ``[laptiming]`` when ``gate`` is given
    ((lat1, lon1, lat2, lon2) deg), starting ``start_utc_s`` after midnight (default 30 s before
    midnight, so it rolls over), units only for the non-standard channels, one a line, and a
    CAN channel logged twice under one name."""
    cols = ["sats", "time", "lat", "long", "velocity", "heading", "height", "longacc", "latacc",
            "Temp", "SteeringWh", "BrakePress"] + (["SteeringWh"] if duplicate else [])
    units = ["°C", "°_(Degree", "Bar"] + (["°_(Degree"] if duplicate else [])
    lines = ["File created on 17/12/2026 @ 23:59:30", "", "[header]", "satellites", "time",
             "latitude", "longitude", "velocity kmh", "heading", "height", "long accel g",
             "lat accel g", "Temp", "SteeringWh", "BrakePress"] + (["SteeringWh"] if duplicate else []) + [
        "", "[channel units]"]
    lines += units if units_layout == "per-line" else [" ".join(u.replace(" ", "") for u in
                                                                ["count", "hhmmss.dd", "min", "min", "kmh", "deg", "m", "g", "g"] + units)]
    lines += ["", "[comments]", "VBOX HD2 synthetic session", "Log Rate (Hz) : 20.00",
              "Serial Number : 000000", ""]
    if gate is not None:
        la1, lo1, la2, lo2 = gate
        lines += ["[laptiming]", f"Start  {-lo1 * 60:+.6f} {la1 * 60:+.6f} {-lo2 * 60:+.6f} "
                                 f"{la2 * 60:+.6f} ¬ Start / Finish", ""]
    lines += ["[session data]", "name Zwartkops", "", "[column names]", " ".join(cols), "", "[data]"]
    times = _hhmmss(start_utc_s + df["time_s"].to_numpy())
    steer = np.degrees(np.arctan(2.7 * df["ay_mps2"] / np.maximum(df["speed_mps"], 1.0) ** 2)) * 14.0
    for i in range(len(df)):
        r = df.iloc[i]
        vals = [f"{12:03d}", times[i], f"{r.gps_lat_deg * 60:+.8f}", f"{-r.gps_lon_deg * 60:+.8f}",
                f"{r.speed_mps * 3.6:07.3f}", f"{r.heading_deg:06.2f}", f"{r.height_m:+09.2f}",
                f"{r.ax_mps2 / GRAVITY:+.4f}", f"{r.ay_mps2 / GRAVITY:+.4f}", "+2.5E+01",
                f"{steer.iloc[i]:+.3E}", "+1.0E+00"] + ([f"{steer.iloc[i]:+.3E}"] if duplicate else [])
        lines.append(" ".join(vals))
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode(encoding))


def write_aim_session(df: pd.DataFrame, path, markers) -> None:
    """The session as an AiM RaceStudio CSV export with Beacon Markers (the last one the end)."""
    dur = float(df["time_s"].iloc[-1])
    m = list(markers) + [dur]
    seg = np.diff(np.r_[0.0, m])
    rows = ['"Format","AiM CSV File"', '"Session","Zwartkops"', '"Vehicle","synthetic"',
            '"Racer",""', '"Date","Thursday, December 17, 2026"', '"Time","11:49 AM"',
            '"Sample Rate","20"', f'"Duration","{dur:.3f}"', '"Segment","Session"',
            '"Beacon Markers",' + ",".join(f'"{x:.3f}"' for x in m),
            '"Segment Times",' + ",".join(f'"{int(x // 60)}:{x % 60:06.3f}"' for x in seg), "",
            '"Time","GPS Speed","GPS Nsat","GPS Latitude","GPS Longitude","GPS Heading","LateralAcc","InlineAcc","LoggerTemp","Distance on GPS Speed"',
            '"s","km/h"," ","deg","deg","deg","g","g","°C","m"', ""]
    for r in df.itertuples():
        rows.append(",".join(f'"{x}"' for x in (
            f"{r.time_s:.3f}", f"{r.speed_mps * 3.6:.4f}", "9", f"{r.gps_lat_deg:.8f}",
            f"{r.gps_lon_deg:.8f}", f"{r.heading_deg:.2f}", f"{-r.ay_mps2 / GRAVITY:.3f}",
            f"{r.ax_mps2 / GRAVITY:.3f}", "25.0", f"{r.distance_m:.2f}")))
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
