"""MoTeC i2 CSV exports: read as i2 writes them, and write simulated logs i2 opens.

An i2 export starts with metadata rows of paired cells (``"Log Date","19/02/2014","","",
"Origin Time","0.000","s"``), a ``Beacon Markers`` row of lap-end times (s) when the log has
beacons, a blank row, the channel row (``Time`` first for a time-based export, ``Distance`` for
a distance-based one), the units row, a blank row and the data. Units are converted to SI once
(:func:`lmp2drake.analysis.logs.channels.to_si`).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from lmp2drake.core.errors import InputError
from lmp2drake.analysis.logs.channels import (FAMILY, UNITS, finish)
from lmp2drake.analysis.logs.table import build_frame, read_csv_export, unique_names
from lmp2drake.core import atomic

#: MoTeC channel name -> our channel name (i2's default names for the M800 / CDL3 kit).
MOTEC_DEFAULT_MAPPING: dict[str, str] = {
    "Time": "time_s",
    "Ground Speed": "speed_mps",
    "G Force Lat": "ay_mps2",
    "G Force Long": "ax_mps2",
    "G Force Vert": "az_mps2",
    "Steering Angle": "steering_wheel_angle_rad",
    "Engine RPM": "engine_rpm",
    "Gear": "gear",
    "Throttle Pos": "throttle",
    "Brake Pressure Front": "brake_pressure_front_Pa",
    "Brake Pressure Rear": "brake_pressure_rear_Pa",
    "Corr Dist": "distance_m",
    "Distance": "distance_m",           # i2's own distance channel (the distance-based export)
    "Vehicle Speed": "speed_mps",
    "GPS Latitude": "gps_lat_deg",
    "GPS Longitude": "gps_lon_deg",
    "GPS Distance": "gps_distance_m",
    "Lap Number": "lap_number",
}
#: our channel -> the unit we write in MoTeC CSV
MOTEC_WRITE_UNITS: dict[str, str] = {
    "time_s": "s", "speed_mps": "km/h", "ay_mps2": "G", "ax_mps2": "G", "az_mps2": "G",
    "steering_wheel_angle_rad": "deg", "engine_rpm": "rpm", "gear": "", "throttle": "%",
    "brake_pressure_front_Pa": "bar", "brake_pressure_rear_Pa": "bar", "distance_m": "m", "gps_lat_deg": "deg",
    "gps_lon_deg": "deg", "gps_distance_m": "m",
}


def is_motec(head: str) -> bool:
    """Whether the first line of a CSV is i2's ``"Format","MoTeC CSV File"``."""
    first = head.lstrip().splitlines()[0] if head.strip() else ""
    cells = [c.strip().strip('"').lower() for c in first.split(",")]
    return len(cells) > 1 and cells[0] == "format" and "motec" in cells[1]


def _metadata(rec: list[str], meta: dict[str, str]) -> None:
    """i2 metadata pairs: cells (0, 1[, 2 unit]) and (4, 5[, 6 unit])."""
    cells = [c.strip() for c in rec]
    for k in (0, 4):
        if len(cells) > k + 1 and cells[k]:
            v = cells[k + 1]
            meta[cells[k]] = v
    if cells and cells[0] == "Beacon Markers":
        meta[cells[0]] = " ".join(c for c in cells[1:] if c)


def read_motec_csv(path: str | Path, mapping: Mapping[str, str] | None = None) -> pd.DataFrame:
    """A MoTeC i2 CSV export; ``mapping`` (``--map``) is merged over :data:`MOTEC_DEFAULT_MAPPING`.

    Channels not mapped are kept under their i2 names; beacon markers become ``lap_markers_s``.
    """
    path = Path(path)
    src, text, enc, m, unit_override, records = read_csv_export(
        path, mapping, MOTEC_DEFAULT_MAPPING, is_motec,
        'a MoTeC CSV header ("Format","MoTeC CSV File")')
    starts = {k for k, v in m.items() if v in ("time_s", "distance_m")} | {"Time", "Distance"}
    meta: dict[str, str] = {}
    header_i = None
    for i, rec in enumerate(records):
        if rec and rec[0].strip() in starts and len(rec) > 1 and i > 0 and \
                not any(c.strip() for c in rec[1:2] if _is_number(c)):
            header_i = i
            break
        if rec and rec[0].strip():
            _metadata(rec, meta)
    if header_i is None:
        raise InputError(f"{src}: channel row: expected a row starting with \"Time\" or "
                         f"\"Distance\", found none")
    warnings: list[str] = []
    names = unique_names([c.strip() for c in records[header_i]], src, header_i + 1, warnings)
    j = header_i + 1
    while j < len(records) and not any(c.strip() for c in records[j]):
        j += 1
    if j >= len(records):
        raise InputError(f"{src}:{header_i + 2}: units row: expected one, found the end of the file")
    units = [c.strip() for c in records[j]]
    rows = [(k + 1, rec) for k, rec in enumerate(records[j + 1:], start=j) if any(c.strip() for c in rec)]
    df = build_frame(src, names, units, rows, m, unit_override, header_line=header_i + 1,
                     units_line=j + 1, warnings=warnings)
    rate = _rate(meta, src)
    df.attrs.update({"format": "motec-csv", "logger": "MoTeC i2 CSV export", "encoding": enc,
                     "metadata": meta, "warnings": warnings, "rate_header_hz": rate})
    markers = _markers(meta.get("Beacon Markers", ""), src)
    if markers:
        df.attrs["lap_markers_s"] = markers
    return finish(df, src)


def _is_number(c: str) -> bool:
    try:
        float(c.strip().strip('"'))
        return True
    except ValueError:
        return False


def _rate(meta: dict[str, str], src: str) -> float | None:
    if "Sample Rate" not in meta or not meta["Sample Rate"]:
        return None
    try:
        return float(meta["Sample Rate"].split(",")[0])
    except ValueError:
        raise InputError(f"{src}: Sample Rate: expected a number in Hz, found "
                         f"{meta['Sample Rate']!r}") from None


def _markers(text: str, src: str) -> list[float]:
    out = []
    for tok in text.replace(",", " ").split():
        try:
            out.append(float(tok))
        except ValueError:
            raise InputError(f"{src}: Beacon Markers: expected times in s, found {tok!r}") from None
    return out


def _q(x) -> str:
    return '"' + str(x).replace('"', "'") + '"'


def write_motec_csv(df: pd.DataFrame, path: str | Path, *, metadata: Mapping[str, str] | None = None,
                    channels: Mapping[str, str] | None = None) -> Path:
    """Write ``df`` (our SI channels) as a MoTeC i2 CSV export; units as :data:`MOTEC_WRITE_UNITS`.

    ``channels`` maps our names to MoTeC names (default: the inverse of the default mapping).
    """
    path = Path(path)
    inv: dict[str, str] = {}
    for k, v in MOTEC_DEFAULT_MAPPING.items():       # the first (M800/CDL3) name of each channel
        inv.setdefault(v, k)
    if channels:
        inv.update(channels)
    cols = [c for c in MOTEC_WRITE_UNITS if c in df.columns]
    if "time_s" not in cols:
        raise InputError(f"{path}: time_s: expected a time channel to write, found none")
    t = df["time_s"].to_numpy(float)
    rate = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    meta = {"Format": "MoTeC CSV File", "Venue": "", "Vehicle": "", "Driver": "", "Device": "",
            "Comment": "", "Log Date": "", "Log Time": "",
            "Sample Rate": f"{rate:.3f}", "Duration": f"{t[-1] - t[0]:.3f}" if len(t) else "0"}
    meta.update(metadata or {})
    lines = []
    for k, v in meta.items():
        unit = {"Sample Rate": ',"Hz"', "Duration": ',"s"'}.get(k, "")
        lines.append(f"{_q(k)},{_q(v)}{unit}")
    lines += ["", ""]
    lines.append(",".join(_q(inv[c]) for c in cols))
    lines.append(",".join(_q(MOTEC_WRITE_UNITS[c]) for c in cols))
    lines += ["", ""]
    conv = []
    for c in cols:
        u = MOTEC_WRITE_UNITS[c]
        conv.append(1.0 if FAMILY.get(c) == "angle_deg" or u == "" else 1.0 / UNITS[u.lower()][1])
    data = np.column_stack([df[c].to_numpy(float) * f for c, f in zip(cols, conv)])
    fmts = ["%.3f" if c == "time_s" else "%.8f" if c.startswith("gps_l") else "%.0f" if c == "gear"
            else "%.5g" for c in cols]
    for row in data:
        lines.append(",".join('""' if not math.isfinite(v) else '"' + (f % v) + '"'
                              for f, v in zip(fmts, row)))
    atomic.write_text(path, "\n".join(lines) + "\n")
    return path
