"""``lmp2drake log info|export``: what a logged session holds (format, channels, laps), and a
simulated log as a logger would record it (MoTeC CSV or .vbo)."""
from __future__ import annotations

import json
from pathlib import Path

from lmp2drake.cli import SEED, add_json_flag, add_set_flag, checked, emit, number, output_file
from lmp2drake.cli.correlate import MAP_ITEM, parse_gate
from lmp2drake.core.errors import InputError

# The log and track modules (pandas, scipy, pydrake) are imported inside the handlers, so --help
# is fast.


def register(subparsers) -> None:
    p = subparsers.add_parser("log", help="measured/simulated logs: describe, split into laps, export")
    sub = p.add_subparsers(dest="log_command", metavar="SUBCOMMAND")
    sub.required = True
    i = sub.add_parser("info", help="format, logger, rate, duration, channels and laps of a log")
    i.add_argument("log", metavar="LOG", help="VBOX .vbo, MoTeC or AiM CSV export, plain CSV")
    i.add_argument("--map", action="append", default=[], metavar="LOGGER[unit]=ours", type=MAP_ITEM)
    i.add_argument("--track", default=None, help="track whose start line is the lap gate "
                   "when the log has no lap markers")
    i.add_argument("--gate", default=None, metavar="LAT,LON,HEADING_DEG", type=checked(parse_gate))
    add_json_flag(i)
    i.set_defaults(handler=_info)
    e = sub.add_parser("export", help="simulated log -> MoTeC CSV / VBOX .vbo via the logger model")
    e.add_argument("simlog", metavar="SIMLOG", help="log.parquet, log.csv or its folder (lmp2drake simulate)")
    e.add_argument("--format", default="motec-csv", choices=("motec-csv", "vbo"))
    e.add_argument("--rate-hz", type=number(1.0, 1000.0, unit="Hz"), default=20.0)
    e.add_argument("--noise", action="store_true", help="add logger noise and quantisation")
    e.add_argument("--seed", type=SEED, default=0)
    add_set_flag(e)
    e.add_argument("--out", type=output_file, required=True, help="output file")
    add_json_flag(e)
    e.set_defaults(handler=_export)


def _text(r: dict) -> str:
    lines = [f"{r['source']}: {r['logger']} ({r['format']}, {r['encoding']})",
             f"  {r['samples']} samples at {r['rate_hz']:.4g} Hz, {r['duration_s']:.2f} s, "
             f"{r['n_channels']} channels, top speed "
             + (f"{r['speed_max_mps'] * 3.6:.1f} km/h" if r["speed_max_mps"] else "n/a"),
             "  channel                          unit        ours"]
    lines += [f"  {c['name'][:32]:<32} {str(c['unit'])[:10]:<11} {c['ours'] or ''}" for c in r["channels"]]
    lines.append(f"  laps (from {r['laps_from']}):")
    lines.append("     #  kind      start_s   lap_time_s  distance_m")
    for lp in r["laps"]:
        lines.append(f"  {lp['number']:>4}  {lp['kind']:<8} {lp['start_s']:8.2f}   {lp['lap_time_s']:10.3f}  "
                     f"{lp['distance_m']:10.1f}{'  fastest' if lp['fastest'] else ''}")
    lines += [f"  warning: {w}" for w in r["warnings"]]
    return "\n".join(lines)


def _check_summary_pair(src: Path, attrs: dict) -> None:
    """A ``summary.json`` beside the log must name the log's run id (same simulate run)."""
    folder = src if src.is_dir() else src.parent
    summary = folder / "summary.json"
    if not summary.exists():
        return
    try:
        got = json.loads(summary.read_text()).get("run_id")
    except (ValueError, UnicodeDecodeError, AttributeError):
        raise InputError(f"{summary}: expected the run's JSON summary, found a malformed file") from None
    if got != attrs.get("run_id"):
        raise InputError(f"{summary}: expected run id {attrs.get('run_id')} of the log beside it, "
                         f"found {got} (the log and summary are from different runs)")


def _info(args) -> int:
    from lmp2drake.analysis.logs.channels import parse_mapping
    from lmp2drake.analysis.logs.read import log_info, read_measured
    from lmp2drake.track.files import load_track

    df = read_measured(args.log, parse_mapping(args.map))
    track = load_track(args.track) if args.track else None
    emit(log_info(df, gate=parse_gate(args.gate), track=track), args.json, _text)
    return 0


def _export(args) -> int:
    from lmp2drake.analysis.logger_model import export_log, logger_params, motec_metadata
    from lmp2drake.analysis.logs.motec import write_motec_csv
    from lmp2drake.analysis.logs.vbo import write_vbo_log
    from lmp2drake.lap.log import read_log

    src = Path(args.simlog)
    if not src.exists():
        raise InputError(f"{src}: cannot read file (no such file)")
    try:
        sim = read_log(src)
    except InputError:
        raise
    except (OSError, ValueError) as exc:
        raise InputError(f"{src}: expected a simulation log, found ({str(exc).splitlines()[0][:80]})") from None
    _check_summary_pair(src, sim.attrs)
    params = logger_params(args.overrides)
    df = export_log(sim, rate_hz=args.rate_hz, noise=args.noise, seed=args.seed, params=params)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.format == "motec-csv":
        write_motec_csv(df, out, metadata=motec_metadata(sim.attrs, params, args.rate_hz))
    else:
        write_vbo_log(df, out)
    emit({"out": str(out), "format": args.format, "rate_hz": args.rate_hz, "samples": len(df),
          "noise": args.noise, "sensor": vars(params.sensor)}, args.json)
    return 0
