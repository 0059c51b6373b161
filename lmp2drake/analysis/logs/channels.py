"""Our channel names and units, unit conversion and plausibility, text decoding and ``--map``.

Every reader returns a :class:`pandas.DataFrame` whose mapped channels carry
:mod:`lmp2drake.lap.log` names in SI (``time_s``, ``distance_m``, ``speed_mps``, ``ax_mps2``,
``ay_mps2``, ``steering_wheel_angle_rad``, ``engine_rpm``, ``gear``, ``throttle``, ``brake``,
``brake_pressure_front_Pa``, ``gps_lat_deg``, ``gps_lon_deg``, ``gps_distance_m``,
``heading_deg``, ``height_m``, ``lap_number``); every other numeric channel is kept under the
logger's own name in the logger's own unit. ``df.attrs`` carries ``source``, ``format``,
``logger``, ``encoding``, ``metadata`` (header rows), ``rate_hz``, ``units_in`` (channel -> the
unit found in the file), ``channels`` (one dict per logged channel: name, unit, ours),
``lap_markers_s`` / ``lap_gates`` (the logger's own lap markers, when it has them) and
``warnings`` (one line per unusual thing the reader accepted).
Sign conventions: ``ay`` + left (ISO, as the simulation), ``ax`` + forward, steering + left.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from lmp2drake.core.errors import InputError
from lmp2drake.core.units import GRAVITY
from lmp2drake.analysis.logs.gps import gps_distance

# A (docs/assumptions.d/diagnosis.md): line pressure at a full brake command (~100 bar).
BRAKE_FULL_PRESSURE_PA = 100.0e5

#: unit text (lower case) -> (family, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "s": ("time", 1.0), "sec": ("time", 1.0), "ms": ("time", 1e-3),
    "m": ("length", 1.0), "km": ("length", 1000.0), "mm": ("length", 1e-3), "cm": ("length", 1e-2),
    "ft": ("length", 0.3048),
    "km/h": ("speed", 1 / 3.6), "kph": ("speed", 1 / 3.6), "kmh": ("speed", 1 / 3.6),
    "m/s": ("speed", 1.0), "mph": ("speed", 0.44704),
    "g": ("accel", GRAVITY), "m/s/s": ("accel", 1.0), "m/s^2": ("accel", 1.0), "m/s2": ("accel", 1.0),
    "m/s²": ("accel", 1.0),
    "deg": ("angle", math.pi / 180), "rad": ("angle", 1.0), "°": ("angle", math.pi / 180),
    "degrees": ("angle", math.pi / 180),
    "rpm": ("rpm", 1.0), "krpm": ("rpm", 1000.0),
    "%": ("fraction", 0.01), "1": ("fraction", 1.0), "": ("none", 1.0), "-": ("none", 1.0),
    "#": ("none", 1.0),
    "bar": ("pressure", 1e5), "kpa": ("pressure", 1e3), "pa": ("pressure", 1.0),
    "psi": ("pressure", 6894.757),
}
#: our channel -> the unit family it must have
FAMILY: dict[str, str] = {
    "time_s": "time", "distance_m": "length", "gps_distance_m": "length", "speed_mps": "speed",
    "ax_mps2": "accel", "ay_mps2": "accel", "az_mps2": "accel", "steering_wheel_angle_rad": "angle",
    "engine_rpm": "rpm", "gear": "none", "throttle": "fraction", "brake": "fraction",
    "brake_pressure_front_Pa": "pressure", "brake_pressure_rear_Pa": "pressure", "gps_lat_deg": "angle_deg", "gps_lon_deg": "angle_deg",
    "heading_deg": "angle_deg", "height_m": "length", "lap_number": "none",
}
#: bounds of a plausible racing log after conversion to SI; beyond them the units row is wrong
PLAUSIBLE_MAX = {"speed_mps": 150.0, "ax_mps2": 10.0 * GRAVITY, "ay_mps2": 10.0 * GRAVITY,
                 "az_mps2": 10.0 * GRAVITY}


def family_ok(channel: str, unit: str) -> bool:
    """Whether ``unit`` (lower case) is of the family our ``channel`` needs."""
    fam = FAMILY.get(channel)
    if fam is None:
        return True
    if fam == "angle_deg":
        return unit in ("deg", "°", "degrees", "")
    found = UNITS.get(unit)
    if found is None:
        return False
    if fam in ("none", "fraction"):
        return found[0] in ("none", "fraction")
    return found[0] == fam


def to_si(channel: str, values: np.ndarray, unit: str) -> np.ndarray:
    """Logged values of our ``channel`` in ``unit`` -> SI (degrees stay degrees for GPS/heading)."""
    if FAMILY.get(channel) == "angle_deg":
        return values
    return values * UNITS[unit][1]


def normalise_unit(unit: str) -> str:
    """Unit text as loggers write it -> our key (``°_(Degree`` -> ``°``, ``Bar`` -> ``bar``)."""
    u = unit.strip().strip('"').lower()
    u = re.sub(r"_?\(degree.*$", "", u)
    return {"degree": "deg", "degs": "deg", "secs": "s", "g's": "g", "km/hr": "km/h",
            "m/sec": "m/s", "m/s/s": "m/s^2"}.get(u, u)


# ----------------------------------------------------------------------------------------
# --map
# ----------------------------------------------------------------------------------------
def parse_mapping(items) -> dict[str, str]:
    """``["Speed=speed_mps", "SteeringWh[deg]=steering_wheel_angle_rad"]`` (``--map``) -> dict.

    Keys are logger channel names, optionally with ``[unit]`` to give or override the unit;
    values must be our channel names.
    """
    out = {}
    for it in items or ():
        if "=" not in it:
            raise InputError(f"--map {it!r}: expected LOGGER_NAME=our_channel (or NAME[unit]=ours)")
        k, v = (s.strip() for s in it.rsplit("=", 1))
        if v not in FAMILY:
            raise InputError(f"--map {it!r}: expected one of our channels "
                             f"({', '.join(sorted(FAMILY))}), found {v!r}")
        unit = re.fullmatch(r"(.*?)\s*\[(.*)\]", k)
        if not (unit.group(1) if unit else k):
            raise InputError(f"--map {it!r}: expected a logger channel name before '='")
        if unit and not family_ok(v, normalise_unit(unit.group(2))):
            raise InputError(f"--map {it!r}: expected a unit of {FAMILY[v].replace('_deg', '')} "
                             f"for {v}, found {unit.group(2)!r}")
        out[k] = v
    return out


def split_mapping(mapping: Mapping[str, str] | None) -> tuple[dict[str, str], dict[str, str]]:
    """(logger name -> ours, logger name -> unit given in ``NAME[unit]``)."""
    names, units = {}, {}
    for k, v in (mapping or {}).items():
        m = re.fullmatch(r"(.*?)\s*\[(.*)\]", k)
        if m:
            names[m.group(1)] = v
            units[m.group(1)] = normalise_unit(m.group(2))
        else:
            names[k] = v
    return names, units


# ----------------------------------------------------------------------------------------
# Text
# ----------------------------------------------------------------------------------------
def decode_text(path: Path) -> tuple[str, str]:
    """(text, encoding) of a text log: UTF-8 (BOM allowed), else CP1252, else Latin-1."""
    src = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{src}: cannot read file ({exc.strerror})") from None
    if b"\x00" in raw:
        line = raw[: raw.index(b"\x00")].count(b"\n") + 1
        raise InputError(f"{src}:{line}: expected text, found a NUL byte (a binary file?)")
    for enc in ("utf-8-sig", "cp1252", "latin-1"):
        try:
            return raw.decode(enc), ("utf-8" if enc == "utf-8-sig" else enc)
        except UnicodeDecodeError:
            continue
    raise AssertionError("latin-1 decodes every byte")


def number(text: str, src: str, line: int, name: str) -> float:
    """A numeric cell; empty is NaN; anything else non-numeric is an InputError."""
    t = text.strip().strip('"').strip()
    if t == "":
        return math.nan
    try:
        return float(t)
    except ValueError:
        raise InputError(f"{src}:{line}: {name}: expected a number, found {t[:40]!r}") from None


# ----------------------------------------------------------------------------------------
# Unit plausibility (after conversion to SI)
# ----------------------------------------------------------------------------------------
def _distance_travelled(df: pd.DataFrame) -> float:
    """Distance (m) the distance channel covers, or NaN without a whole one."""
    if "distance_m" not in df:
        return float("nan")
    d = df["distance_m"].to_numpy(float)
    return float(d[-1] - d[0]) if np.isfinite(d).all() and len(d) > 1 else float("nan")


def check_units(df: pd.DataFrame, source: str) -> list[str]:
    """Correct, in place, units that are obviously mislabelled; return one line per fix.

    Rules (on the SI values, a racing lap): speed is checked against the distance channel
    when both are present (ratio 3.6 or 1/3.6), else against the GPS path, else by its peak (a lap peaking under 25 m/s
    "km/h" is m/s); accelerations peaking above 6 g are m/s^2 labelled g, and below 0.25 g
    (2.5 m/s^2 labelled m/s^2) are g; steering under 1.5 deg peak is rad labelled deg;
    rpm under 20 is krpm; throttle peaking at <= 1.0 % is a fraction labelled %.
    Values that stay beyond :data:`PLAUSIBLE_MAX` after that contradict the units row: an
    InputError.
    """
    fixes: list[str] = []
    units = df.attrs.get("units_in", {})

    def fix(ch, factor, why):
        df[ch] = df[ch] * factor
        fixes.append(f"{source}: {ch}: unit {units.get(ch, '?')!r} is implausible ({why}); "
                     f"scaled by {factor:g}")

    if "speed_mps" in df and len(df) > 10:
        _check_speed(df, units, fix)
    for ch in ("ax_mps2", "ay_mps2"):
        if ch in df and len(df) > 10 and np.isfinite(df[ch]).any():
            a = np.nanpercentile(np.abs(df[ch].to_numpy(float)), 99.5)
            if 6.0 * GRAVITY < a < 6.0 * GRAVITY * GRAVITY:
                fix(ch, 1 / GRAVITY, f"99.5th percentile {a / GRAVITY:.1f} g")
            elif 0 < a < 0.25 and units.get(ch) not in ("g",):
                fix(ch, GRAVITY, f"99.5th percentile {a:.2f} m/s^2")
    if "steering_wheel_angle_rad" in df and len(df) > 10:
        a = np.nanmax(np.abs(df["steering_wheel_angle_rad"].to_numpy(float)))
        if 0 < a < math.radians(1.5) and units.get("steering_wheel_angle_rad") in ("deg", "°"):
            fix("steering_wheel_angle_rad", 180 / math.pi, f"peak {math.degrees(a):.2f} deg")
    if "engine_rpm" in df and len(df) > 10:
        a = np.nanmax(df["engine_rpm"].to_numpy(float))
        if 0 < a < 20.0:
            fix("engine_rpm", 1000.0, f"peak {a:.1f} rpm")
    if "throttle" in df and len(df) > 10:
        a = np.nanmax(df["throttle"].to_numpy(float))
        if 0 < a <= 0.0101 and units.get("throttle") == "%":
            fix("throttle", 100.0, f"peak {a * 100:.2f} %")
    for ch, top in PLAUSIBLE_MAX.items():
        if ch in df and len(df) > 10 and np.isfinite(df[ch]).any():
            a = float(np.nanpercentile(np.abs(df[ch].to_numpy(float)), 99.5))
            if a > top:
                raise InputError(f"{source}: {ch}: the units row says {units.get(ch, '?')!r}, "
                                 f"expected values below {top:g} in SI, found a 99.5th percentile "
                                 f"of {a:.4g} (the units row contradicts the magnitudes)")
    return fixes


def _gps_path_m(df: pd.DataFrame) -> float:
    """Length (m) of the GPS trace (haversine, NaN fixes skipped), or NaN without a position."""
    if "gps_lat_deg" not in df or "gps_lon_deg" not in df:
        return float("nan")
    lat = df["gps_lat_deg"].to_numpy(float)
    lon = df["gps_lon_deg"].to_numpy(float)
    ok = np.isfinite(lat) & np.isfinite(lon)
    return float(gps_distance(lat[ok], lon[ok])[-1]) if ok.sum() >= 2 else float("nan")


def _check_speed(df: pd.DataFrame, units: dict, fix) -> None:
    """Speed against the distance channel, else against the GPS path (a slow or pit-lane
    session is read as labelled); by its peak only when the log has neither."""
    v = df["speed_mps"].to_numpy(float)
    vmax = np.nanmax(np.abs(v)) if np.isfinite(v).any() else 0.0
    if "time_s" in df:
        t = df["time_s"].to_numpy(float)
        for what, length in (("distance", _distance_travelled(df)), ("GPS", _gps_path_m(df))):
            if not (np.isfinite(length) and np.isfinite(t).all() and t[-1] > t[0]):
                continue
            v_d = length / (t[-1] - t[0])
            v_m = np.nanmean(v)
            if v_d > 1.0 and v_m > 0:
                r = v_m / v_d
                if 2.8 < r < 4.6:
                    fix("speed_mps", 1 / 3.6, f"mean {v_m:.1f} m/s against {v_d:.1f} m/s from {what}")
                elif 1 / 4.6 < r < 1 / 2.8:
                    fix("speed_mps", 3.6, f"mean {v_m:.1f} m/s against {v_d:.1f} m/s from {what}")
                return
    if vmax > 0:
        if vmax < 25.0 and units.get("speed_mps") in ("km/h", "kph", "kmh"):
            fix("speed_mps", 3.6, f"peak {vmax * 3.6:.0f} km/h is no racing lap")
        elif 130.0 < vmax < 130.0 * 3.6:
            fix("speed_mps", 1 / 3.6, f"peak {vmax:.0f} m/s")


def finish(df: pd.DataFrame, source: str) -> pd.DataFrame:
    """Derived channels, NaN-filled channels, unit checks, rate (s of median step)."""
    warnings = list(df.attrs.get("warnings", []))
    for ch in [c for c in df.columns if c in FAMILY and c != "time_s"]:
        if len(df) and not np.isfinite(df[ch].to_numpy(float)).any():
            if ch == "speed_mps":
                raise InputError(f"{source}: speed_mps: expected numbers, found the channel "
                                 f"empty or NaN in all {len(df)} rows")
            warnings.append(f"{source}: {ch}: every value is empty or NaN; channel dropped")
            del df[ch]
    pair = [c for c in ("gps_lat_deg", "gps_lon_deg") if c in df]
    if len(pair) == 1:                          # a latitude without a longitude is no position
        warnings.append(f"{source}: {pair[0]}: found without "
                        f"{({'gps_lat_deg', 'gps_lon_deg'} - set(pair)).pop()}; channel dropped")
        del df[pair[0]]
    warnings += check_lateral_sign(df, source)
    if "brake_pressure_front_Pa" in df and "brake" not in df:
        df["brake"] = np.clip(df["brake_pressure_front_Pa"] / BRAKE_FULL_PRESSURE_PA, 0.0, None)
    df.attrs["warnings"] = warnings + check_units(df, source)
    if "time_s" in df and len(df) > 1:
        dt = np.diff(df["time_s"].to_numpy(float))
        med = float(np.median(dt))
        df.attrs["rate_hz"] = 1.0 / med if med > 0 else float("nan")
    return df


def check_lateral_sign(df: pd.DataFrame, source: str) -> list[str]:
    """Make ``ay_mps2`` ISO (+ left) by comparing it with v * yaw rate from the GPS heading.

    Loggers differ (some log + right). With speed and a GPS heading (deg, clockwise from north)
    the ISO yaw rate is -d(heading)/dt; when ay correlates with v * r at below -0.5 the channel
    is negated, with a warning.
    """
    if not {"ay_mps2", "speed_mps", "heading_deg", "time_s"} <= set(df.columns) or len(df) < 50:
        return []
    t = df["time_s"].to_numpy(float)
    v = df["speed_mps"].to_numpy(float)
    hd = df["heading_deg"].to_numpy(float)
    ay = df["ay_mps2"].to_numpy(float)
    ok = np.isfinite(t) & np.isfinite(v) & np.isfinite(hd) & np.isfinite(ay) & (v > 5.0)
    if ok.sum() < 50:
        return []
    h = np.unwrap(np.radians(hd[ok]))
    r = -np.gradient(h, t[ok])
    ay_gps = v[ok] * r
    good = np.abs(ay_gps) < 4.0 * GRAVITY            # heading jumps at low speed are no turn
    if good.sum() < 50 or np.std(ay_gps[good]) < 0.5 or np.std(ay[ok][good]) < 0.5:
        return []
    c = float(np.corrcoef(ay[ok][good], ay_gps[good])[0, 1])
    if c < -0.5:
        df["ay_mps2"] = -df["ay_mps2"]
        return [f"{source}: ay_mps2: correlates at {c:.2f} with v * yaw rate from the GPS heading "
                f"(the logger's + is to the right); negated to ISO + left"]
    return []
