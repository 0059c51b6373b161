"""``lmp2drake correlate``: a measured log against the simulated lap, aligned by distance."""
from __future__ import annotations

import json
import math
from pathlib import Path

from lmp2drake.cli import (add_json_flag, add_set_flag, checked, emit, output_dir,
                           wrote_folder)
from lmp2drake.core.config import parse_override
from lmp2drake.core.errors import InputError
from lmp2drake.core.jsonable import jsonable
from lmp2drake.core import atomic

# Subsystem modules are imported inside the handlers: `lmp2drake --help` imports every CLI
# module, and loading every handler's subsystems (pydrake, numba, pandas, matplotlib) at the
# top doubles its start-up (measured 10-12 s against 5-6 s on the loaded shared machine).


def add_log_arguments(p) -> None:
    """``--map``, ``--lap`` and ``--gate``: every command that reads a measured log takes them."""
    p.add_argument("--map", action="append", default=[], metavar="LOGGER[unit]=ours",
                   type=MAP_ITEM, help="channel mapping override, e.g. --map 'Speed=speed_mps' or "
                        "--map 'SteeringWh[deg]=steering_wheel_angle_rad'")
    p.add_argument("--lap", default=None, metavar="N|fastest", type=checked(parse_lap),
                   help="use one lap of the session (see lmp2drake log info); default: the whole log")
    p.add_argument("--gate", default=None, metavar="LAT,LON,HEADING_DEG", type=checked(parse_gate),
                   help="start/finish gate for logs without lap markers (default: the track's start line)")


def parse_gate(text: str | None):
    """``"lat,lon,heading_deg"`` -> a tuple of floats, or None."""
    if text is None:
        return None
    try:
        lat, lon, hdg = (float(x) for x in text.split(","))
    except ValueError:
        raise InputError(f"--gate {text!r}: expected LAT,LON,HEADING_DEG (degrees)") from None
    if not all(math.isfinite(v) for v in (lat, lon, hdg)):
        raise InputError(f"--gate {text!r}: expected finite degrees, found {lat}, {lon}, {hdg}")
    if abs(lat) > 90 or abs(lon) > 180 or abs(hdg) > 360:
        raise InputError(f"--gate {text!r}: expected |lat| <= 90, |lon| <= 180 and "
                         f"|heading| <= 360, found {lat}, {lon}, {hdg}")
    return lat, lon, hdg


def parse_lap(text: str | None):
    """``--lap``: ``"fastest"`` or a lap number >= 0 (0 is the out-lap; ``log info`` lists them)."""
    if text is None or text == "fastest":
        return text
    try:
        number = int(text)
    except ValueError:
        raise InputError(f"--lap {text!r}: expected a lap number >= 0 or 'fastest'") from None
    if number < 0:
        raise InputError(f"--lap {text!r}: expected a lap number >= 0 or 'fastest'")
    return number


def _parse_mapping(items):
    from lmp2drake.analysis.logs.channels import parse_mapping   # pandas: only once a --map is given

    return parse_mapping(items)


MAP_ITEM = checked(lambda text: _parse_mapping([text]))


def load_measured(args, track):
    """Read ``args.measured`` (any format), check its circuit, take ``--lap``, give it a distance."""
    from lmp2drake.analysis.logs.channels import FAMILY, parse_mapping
    from lmp2drake.analysis.logs.distance import check_circuit, ensure_distance
    from lmp2drake.analysis.logs.laps import select_lap
    from lmp2drake.analysis.logs.read import read_measured

    m = read_measured(args.measured, parse_mapping(args.map))
    note = check_circuit(m, track)
    if args.lap is not None:
        m = select_lap(m, args.lap, gate=parse_gate(args.gate), track=track)
    m = ensure_distance(m, track)
    unused = [c for c in m.columns if c not in FAMILY]
    notes = [note] if note else []
    if unused:
        notes.append(f"{args.measured}: {len(unused)} logged channels the model does not have are "
                     f"ignored ({', '.join(map(str, unused[:8]))}{', ...' if len(unused) > 8 else ''})")
    m.attrs["notes"] = list(m.attrs.get("notes", [])) + notes
    return m


def add_measured_arguments(p) -> None:
    p.add_argument("measured", metavar="MEASURED", help="VBOX .vbo, MoTeC or AiM CSV export, or plain CSV with units")
    p.add_argument("--car", default="lmp2-2sds")
    p.add_argument("--track", default="zwartkops")
    add_log_arguments(p)
    add_set_flag(p)
    p.add_argument("--out", type=output_dir, required=True, help="output folder")
    add_json_flag(p)


def register(subparsers) -> None:
    p = subparsers.add_parser("correlate", help="compare a measured lap with the simulation")
    add_measured_arguments(p)
    p.add_argument("--mode", default="qss", choices=("qss", "tracking"),
                   help="qss: our driver; tracking: the driver follows the measured speed trace")
    p.add_argument("--normalise", default="auto", choices=("auto", "lap", "gps", "none"))
    p.set_defaults(handler=_correlate)


def check_model(args) -> None:
    """Refuse a bad ``--car`` or ``--set`` before a log is read or a file written."""
    from lmp2drake.vehicle.params import load_car

    overrides_dict(args.overrides)
    load_car(args.car, list(args.overrides))


def overrides_dict(items) -> dict:
    out = {}
    for it in items:
        k, v = parse_override(it)
        try:
            out[k] = float(v)
        except ValueError:
            raise InputError(f"--set {it!r}: expected a number") from None
    return out


def _correlate(args) -> int:
    import sys

    from lmp2drake.analysis.correlate import correlate
    from lmp2drake.track.files import load_track

    check_model(args)
    track = load_track(args.track)
    m = load_measured(args, track)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    r = correlate(m, car=args.car, track=track, overrides=overrides_dict(args.overrides),
                  mode=args.mode, normalise=args.normalise, out_dir=out)
    for n in r["notes"] + m.attrs.get("notes", []):
        sys.stderr.write(f"note: {n}\n")
    r["log"] = {"distance_source": m.attrs.get("distance_source"), "lap": m.attrs.get("lap")}
    atomic.write_text(out / "correlation.json", json.dumps(jsonable(r), indent=2) + "\n")
    emit(r, args.json)
    wrote_folder(out, args.json)
    return 0
