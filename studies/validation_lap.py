"""The validation lap (dissertation chapters 2 and 4, issue 6).

The 2 SDS car on smooth Zwartkops with the validation driver (Table 4.1) for 62 s, with the
real elevation on and off, compared with the measured lap of section 2.4. Writes
``docs/validation.md`` (the table the README quotes) and the runs' summaries and plots.

Run: .venv/bin/python studies/validation_lap.py [--out out/validation]
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from lmp2drake.car import REPO_ROOT, load_car
from lmp2drake.metrics import lap_summary
from lmp2drake.plots import plot_gg, plot_lap
from lmp2drake.simulate import simulate
from lmp2drake.track import load_track

# Section 2.4 and Figures 2.4-2.7 / 4.4-4.9 of the dissertation.
MEASURED = {"lap_time_s": 61.99, "motec_distance_m": 2203.0, "gps_distance_m": 2408.2,
            "v_max_kph": 209.6, "v_min_kph": 43.3, "ay_peak_g": 1.5, "ax_peak_drive_g": 0.5,
            "ax_peak_brake_g": 1.0}
TARGETS = {"distance": 0.02, "v_max_kph": 0.05, "v_min_kph": 0.10, "peaks_g": 0.15}


def run(out: Path, elevation: bool):
    r = simulate(car=load_car("lmp2-2sds"), track=load_track("zwartkops"), duration_s=62.0,
                 driver="validation", road="smooth", seed=0, elevation=elevation)
    tag = "elevation" if elevation else "flat"
    d = out / tag
    d.mkdir(parents=True, exist_ok=True)
    summary = {"status": r.status, "failure": None if r.failure is None else vars(r.failure),
               "wall_s": r.wall_s, "realtime_factor": r.realtime_factor} | lap_summary(r.log)
    (d / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if len(r.log):
        plot_lap(r.log, d)
        plot_gg(r.log, d / "gg.png")
    return summary


def table(track_length_m: float, runs: dict) -> str:
    rows = ["| figure | measured (section 2.4) | target | lmp2drake, elevation | lmp2drake, flat |",
            "|---|---|---|---|---|"]

    def cell(s, key, fmt):
        return "failed" if key not in s else fmt.format(s[key])

    e, f = runs["elevation"], runs["flat"]
    rows.append(f"| distance in 62 s | the lap, {track_length_m:.0f} m (our track) | within 2 % | "
                f"{cell(e, 'distance_m', '{:.0f} m')} | {cell(f, 'distance_m', '{:.0f} m')} |")
    for key, label, unit, tol in (("v_max_kph", "v max", "km/h", "5 %"),
                                  ("v_min_kph", "v min (turn 2)", "km/h", "10 %")):
        rows.append(f"| {label} | {MEASURED[key]} {unit} | {tol} | {cell(e, key, '{:.1f}')} | "
                    f"{cell(f, key, '{:.1f}')} |")
    for key, label in (("ay_peak_g", "peak ay"), ("ax_peak_drive_g", "peak drive ax"),
                       ("ax_peak_brake_g", "peak brake ax")):
        rows.append(f"| {label} | {MEASURED[key]} g | 0.15 g | {cell(e, key, '{:.2f} g')} | "
                    f"{cell(f, key, '{:.2f} g')} |")
    for tag, s in runs.items():
        rows.append(f"| status ({tag}) | | | {s['status']} | |" if tag == "elevation" else
                    f"| status ({tag}) | | | | {s['status']} |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="out/validation")
    args = ap.parse_args()
    out = Path(args.out)
    runs = {"elevation": run(out, True), "flat": run(out, False)}
    length = load_track("zwartkops").length
    md = table(length, runs)
    (out / "validation.json").write_text(json.dumps(runs, indent=2) + "\n")
    print(md)
    (REPO_ROOT / "docs" / "validation_table.md").write_text(md + "\n")


if __name__ == "__main__":
    main()
