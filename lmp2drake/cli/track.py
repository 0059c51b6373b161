"""``lmp2drake track build|info|plot``: tracks from GPS logs."""
from __future__ import annotations

import argparse
from pathlib import Path

from lmp2drake.core.errors import InputError
from lmp2drake.cli import add_json_flag, checked, emit, one_line_name, number, output_file
from lmp2drake.cli.correlate import MAP_ITEM, parse_gate, parse_lap
from lmp2drake.core import atomic

# Subsystem modules are imported inside the handlers: `lmp2drake --help` imports every CLI
# module, and loading every handler's subsystems (pydrake, numba, pandas, matplotlib) at the
# top doubles its start-up (measured 10-12 s against 5-6 s on the loaded shared machine).


def register(subparsers) -> None:
    p = subparsers.add_parser("track", help="build, describe and plot tracks from GPS logs")
    sub = p.add_subparsers(dest="track_command", metavar="ACTION")
    sub.required = True

    b = sub.add_parser("build", help="INPUT (a log: .vbo, MoTeC/AiM CSV; or GPS .json, .gpx, "
                                     "TUMFTM .csv) -> track CSV at 1 m")
    b.add_argument("input", metavar="INPUT")
    b.add_argument("--lap", "--laps", dest="lap", default=None, metavar="N|fastest|N,M,...|all-flying",
                   type=checked(_lap_spec),
                   help="build from the GPS of one lap of a logged session, or the average of "
                        "several (a list, or every flying lap) resampled by distance fraction "
                        "(default: every fix)")
    b.add_argument("--gate", default=None, metavar="LAT,LON,HEADING_DEG", type=checked(parse_gate),
                   help="start/finish gate for a log without lap markers")
    b.add_argument("--map", action="append", default=[], metavar="LOGGER[unit]=ours", type=MAP_ITEM)
    b.add_argument("--out", type=output_file, required=True, help="output track CSV, e.g. tracks/NAME.csv")
    b.add_argument("--lap-length-m", type=number(0.0, 1e5, lo_open=True, unit="m"), default=None,
                   help="scale x, y to this lap length (m); default: keep the GPS length")
    b.add_argument("--smoothing", choices=("spline", "jacobi"), default="spline",
                   help="periodic smoothing spline (default) or the dissertation's 10 Jacobi passes")
    b.add_argument("--direction", choices=("as-recorded", "clockwise", "counter-clockwise"),
                   default="as-recorded", help="driving direction; reverses the points if needed")
    b.add_argument("--open", action="store_true", help="accept a lap whose ends are > 50 m apart")
    b.add_argument("--width-left-m", type=number(0.0, 50.0, lo_open=True, unit="m"), default=None, help="half width left (m)")
    b.add_argument("--width-right-m", type=number(0.0, 50.0, lo_open=True, unit="m"), default=None, help="half width right (m)")
    b.add_argument("--name", type=one_line_name, default=None, help="track name for the header")
    add_json_flag(b)
    b.set_defaults(handler=_build)

    i = sub.add_parser("info", help="length, direction, elevation, grade and corners")
    i.add_argument("track", metavar="TRACK", help="track CSV or bundled name (e.g. zwartkops)")
    add_json_flag(i)
    i.set_defaults(handler=_info)

    pl = sub.add_parser("plot", help="plan view and elevation against distance (PNG)")
    pl.add_argument("track", metavar="TRACK", help="track CSV or bundled name")
    pl.add_argument("--out", type=output_file, default=None, help="PNG path (default: out/<name>.png)")
    pl.set_defaults(handler=_plot)


def _is_log(path: Path) -> bool:
    from lmp2drake.analysis.logs.aim import is_aim
    from lmp2drake.analysis.logs.channels import decode_text
    from lmp2drake.analysis.logs.motec import is_motec
    from lmp2drake.analysis.logs.racechrono import is_racechrono
    from lmp2drake.analysis.logs.trackaddict import is_trackaddict

    if path.suffix.lower() == ".vbo":
        return True
    if path.suffix.lower() == ".csv" and path.exists():
        head = decode_text(path)[0][:400]
        return is_motec(head) or is_aim(head) or is_racechrono(head) or is_trackaddict(head)
    return False


def _gps_length(df) -> float:
    """Length (m) of a lap along its GPS fixes."""
    from lmp2drake.analysis.logs.gps import gps_distance

    if "gps_lat_deg" not in df:
        return float("nan")
    return float(gps_distance(df["gps_lat_deg"], df["gps_lon_deg"])[-1])


def _lap_spec(text: str):
    """The syntax of ``--lap`` here: one lap (``parse_lap``), ``all-flying`` or ``N,M,...``
    (two or more different lap numbers >= 0); whether the laps exist is checked on the log."""
    spec = str(text).strip()
    if spec == "all-flying":
        return spec
    if "," not in spec:
        return parse_lap(spec)
    try:
        laps = [int(x) for x in spec.split(",") if x.strip()]
    except ValueError:
        raise InputError(f"--lap {spec!r}: expected lap numbers separated by commas (e.g. 2,3,4)") from None
    if len(laps) < 2 or len(set(laps)) != len(laps) or min(laps) < 0:
        raise InputError(f"--lap {spec!r}: expected two or more different laps >= 0 to average, "
                         f"found {laps}")
    return laps


def _lap_list(df, spec: str, gate) -> list[int] | None:
    """The laps of ``--lap N,M,...`` or ``--lap all-flying``; None for one lap (N or fastest)."""
    from lmp2drake.analysis.logs.laps import find_laps

    spec = str(spec).strip()
    if spec == "all-flying":
        laps, how = find_laps(df, gate=gate)
        flying = [lp.number for lp in laps if lp.kind == "flying"]
        if len(flying) < 2:
            raise InputError(f"{df.attrs.get('source', 'log')}: --lap all-flying: expected two or "
                             f"more flying laps to average, found {len(flying)} (laps from {how})")
        return flying
    if "," not in spec:
        return None
    try:
        out = [int(x) for x in spec.split(",") if x.strip()]
    except ValueError:
        raise InputError(f"--lap {spec!r}: expected lap numbers separated by commas (e.g. 2,3,4)") from None
    if len(out) < 2 or len(set(out)) != len(out):
        raise InputError(f"--lap {spec!r}: expected two or more different laps to average, found {out}")
    return out


def _build(args: argparse.Namespace) -> int:
    import numpy as np

    from lmp2drake.analysis.logs.channels import parse_mapping
    from lmp2drake.analysis.logs.curvature import curvature_check
    from lmp2drake.analysis.logs.laps import select_lap
    from lmp2drake.analysis.logs.read import read_measured
    from lmp2drake.analysis.logs.trace import average_lap_traces, trace_from_log
    from lmp2drake.track.build import build_track
    from lmp2drake.track.files import write_track
    from lmp2drake.track.readers import read_trace

    lap_info = {}
    df = None
    if _is_log(Path(args.input)):
        df = read_measured(args.input, parse_mapping(args.map))
        name = args.name or Path(args.out).stem
        several = _lap_list(df, args.lap, parse_gate(args.gate)) if args.lap is not None else None
        if several is not None:
            dfs = [select_lap(df, k, gate=parse_gate(args.gate)) for k in several]
            trace, avg = average_lap_traces(dfs, name=name)
            d = [_gps_length(x) for x in dfs]
            lap_info = {"laps": several, "lap_times_s": [x.attrs["lap"]["lap_time_s"] for x in dfs],
                        "laps_from": dfs[0].attrs["lap"]["laps_from"],
                        "lap_gps_distance_m": float(np.mean(d)), "lap_gps_distances_m": d,
                        "average": avg}
            df = dfs[0]
        else:
            if args.lap is not None:
                df = select_lap(df, args.lap, gate=parse_gate(args.gate))
                lap = df.attrs["lap"]
                lap_info = {"lap": lap["number"], "lap_time_s": lap["lap_time_s"],
                            "laps_from": lap["laps_from"], "lap_gps_distance_m": _gps_length(df),
                            "lap_distance_m": lap["distance_m"]}
            trace = trace_from_log(df, name=name)
    else:
        trace = read_trace(args.input)
    track = build_track(trace, lap_length_m=args.lap_length_m, smoothing=args.smoothing,
                        direction=args.direction, open_loop=args.open, width_left_m=args.width_left_m,
                        width_right_m=args.width_right_m, name=args.name or Path(args.out).stem)
    out = write_track(track, args.out)
    info = track.info()
    r = {"out": str(out), "length_m": track.length, "direction": info["direction"],
         "elevation_range_m": info["elevation_range_m"], "n_corners": info["n_corners"],
         "samples": len(track)} | lap_info
    if lap_info.get("lap_gps_distance_m"):
        r["length_vs_lap_gps_pct"] = 100.0 * (track.length / lap_info["lap_gps_distance_m"] - 1.0)
    if df is not None:
        r["curvature_check"] = curvature_check(df, track)
    emit(r, args.json)
    return 0


def _info(args: argparse.Namespace) -> int:
    from lmp2drake.track.files import load_track

    info = load_track(args.track).info()
    if args.json:
        emit(info, True)
        return 0

    def text(r: dict) -> str:
        lines = [f"name               {r['name']}",
                 f"length_m           {r['length_m']:.1f}",
                 f"direction          {r['direction']}",
                 f"elevation_range_m  {r['elevation_range_m']:.1f} ({r['elevation_min_m']:+.1f} to "
                 f"{r['elevation_max_m']:+.1f} m relative to the start line)",
                 f"max_grade_pct      {r['max_grade_pct']:.1f}",
                 f"n_corners          {r['n_corners']}  ({r['corner_definition']})",
                 "turn  hand   apex_s_m  min_radius_m"]
        lines += [f"{c['turn']:>4}  {c['hand']:<5}  {c['apex_s_m']:8.0f}  {c['min_radius_m']:12.1f}"
                  for c in r["corners"]]
        return "\n".join(lines)

    emit(info, False, text)
    return 0


def _plot(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from lmp2drake.track.files import load_track

    t = load_track(args.track)
    out = Path(args.out or f"out/{t.name or 'track'}.png")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [1.2, 1]})
    for sign, w in ((1, t.width_left), (-1, t.width_right)):
        a1.plot(t.x - sign * np.sin(t.heading) * w, t.y + sign * np.cos(t.heading) * w, "0.6", lw=0.8)
    a1.plot(t.x, t.y, "k-", lw=1.0, label="centreline")
    a1.plot(t.x[0], t.y[0], "go", label="start (heading +x)")
    for c in t.corners():
        k = int(round(c["apex_s_m"] / t.ds)) % len(t)
        a1.annotate(str(c["turn"]), (t.x[k], t.y[k]), color="C3", fontsize=9)
    a1.set_aspect("equal")
    a1.set_xlabel("x (m)")
    a1.set_ylabel("y (m)")
    a1.set_title(f"{t.name}: plan view, {t.length:.0f} m, "
                 f"{'clockwise' if t.clockwise else 'counter-clockwise'}")
    a1.legend(loc="best", fontsize=8)
    a2.plot(t.s, t.z, "k-")
    for c in t.corners():
        a2.axvline(c["apex_s_m"], color="C3", lw=0.5)
        a2.text(c["apex_s_m"], t.z.max(), str(c["turn"]), color="C3", fontsize=8)
    a2.set_xlabel("distance travelled s (m)")
    a2.set_ylabel("elevation relative to start (m)")
    a2.set_title("elevation (compare dissertation Figure B.4)")
    a2.grid(True, lw=0.3)
    fig.tight_layout()
    atomic.save_figure(fig, out, dpi=120)
    plt.close(fig)
    emit({"out": str(out)}, False)
    return 0
