"""``lmp2drake diagnose``: name what the model gets wrong against a measured lap."""
from __future__ import annotations

import sys
from pathlib import Path

from lmp2drake.cli import emit, wrote_folder
from lmp2drake.cli._types import whole
from lmp2drake.cli.correlate import add_measured_arguments, check_model, load_measured, overrides_dict

# Subsystem modules are imported inside the handlers: `lmp2drake --help` imports every CLI
# module, and loading every handler's subsystems (pydrake, numba, pandas, matplotlib) at the
# top doubles its start-up (measured 10-12 s against 5-6 s on the loaded shared machine).


def register(subparsers) -> None:
    p = subparsers.add_parser("diagnose", help="find the cause of the discrepancies in a catalogue")
    add_measured_arguments(p)
    p.add_argument("--workers", type=whole(1, 64), default=None,
                   help="processes simulating the laps known in advance (screening probes, "
                        "Jacobian columns); default one per core, at most 4; the result does "
                        "not depend on it")
    p.set_defaults(handler=_diagnose)


def _text(r: dict) -> str:
    lines = [f"verdict: {r['verdict']}"]
    for d in r["discrepancies"][:10]:
        lines.append(f"  discrepancy {d['channel']}: s = {d['s_start_m']:.0f}..{d['s_end_m']:.0f} m, "
                     f"size {d['size']:+.3g}")
    for c in r["causes"][:5]:
        ps = ", ".join(f"{k}={v['value']:.4g}+-{v['uncertainty']:.2g}" for k, v in c["parameters"].items())
        lines.append(f"  cause {c['name']}: {ps} (step {c['evidence'].get('step', 1)}, "
                     f"p = {c['evidence']['p_value']:.2g}"
                     f"{', winner' if c['evidence']['winner'] else ''})")
        if (c["evidence"].get("dropped") or {}).get("why"):
            lines.append(f"    removed: {c['evidence']['dropped']['why']}")
        if c.get("identifiable") is False:
            rng = c.get("family", {}).get("range", {})
            lines.append("    not identifiable from this lap: "
                         + ", ".join(f"{k} {v[0]:.4g}..{v[1]:.4g}" for k, v in rng.items())
                         + " along one line; separated by "
                         + (", ".join(c.get("separating_channels", [])) or "no named channel"))
    for u in r.get("unavailable_causes", []):
        lines.append(f"  unavailable {u['name']}: {u['unavailable']}")
    for w in r.get("why", []):
        lines.append(f"  why: {w}")
    for ch, g in r["gain_pct"].items():
        lines.append(f"  {ch}: rms {r['rms_before'][ch]:.4g} -> {r['rms_after'][ch]:.4g} ({g:.0f} %)")
    lines.append(f"  extended model: {r.get('extended_model', '')}")
    return "\n".join(lines)


def _diagnose(args) -> int:
    from lmp2drake.analysis.diagnose import diagnose
    from lmp2drake.track.files import load_track

    check_model(args)
    track = load_track(args.track)
    m = load_measured(args, track)
    for w in m.attrs.get("warnings", []):
        sys.stderr.write(f"warning: {w}\n")
    r = diagnose(m, car=args.car, track=track, overrides=overrides_dict(args.overrides),
                 out_dir=Path(args.out), workers=args.workers,
                 progress=(lambda msg: sys.stderr.write(f"{msg}\n")) if sys.stderr.isatty() else None)
    for n in r["notes"] + m.attrs.get("notes", []):
        sys.stderr.write(f"note: {n}\n")
    emit(r, args.json, _text)
    wrote_folder(args.out, args.json)
    return 0
