"""``lmp2drake powertrain report|plot``: engine curve, gear speeds and tractive force."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from lmp2drake.core import config
from lmp2drake.cli import add_json_flag, add_set_flag, emit, output_dir
from lmp2drake.core import atomic

# The vehicle modules (pydrake, numba) are imported inside the functions, so --help is fast.
if TYPE_CHECKING:
    from lmp2drake.vehicle.powertrain import PowertrainParams


def _params(args: argparse.Namespace) -> PowertrainParams:
    from lmp2drake.vehicle.powertrain import PowertrainParams

    params = config.load(PowertrainParams, args.params) if args.params else PowertrainParams()
    if args.overrides:
        params = config.apply_overrides(params, args.overrides)
    params.validate("powertrain")
    return params


def powertrain_report(params: PowertrainParams) -> dict:
    """Engine curve (idle to rev limit) and per-gear speed at the limit and peak tractive force."""
    from lmp2drake.vehicle.powertrain import (RPM_PER_RADPS, engine_torque, full_throttle_torque,
                                              gear_speed_at_limit_kph, overall_ratio,
                                              peak_tractive_force, road_speed_kph)

    points = [rpm for rpm in params.torque_curve_rpm if params.idle_rpm <= rpm <= params.rev_limit_rpm]
    curve = [{"rpm": rpm, "curve_Nm": full_throttle_torque(params, rpm),
              "torque_Nm": engine_torque(params, rpm, 1.0),
              "power_kW": engine_torque(params, rpm, 1.0) * rpm / RPM_PER_RADPS * 1e-3}
             for rpm in points]
    fine = [params.idle_rpm + i * 10.0 for i in
            range(int((params.rev_limit_rpm - params.idle_rpm) / 10.0) + 1)]
    torques = [engine_torque(params, rpm, 1.0) for rpm in fine]
    powers = [t * rpm / RPM_PER_RADPS for t, rpm in zip(torques, fine)]
    i_t = max(range(len(fine)), key=torques.__getitem__)
    i_p = max(range(len(fine)), key=powers.__getitem__)
    limits = gear_speed_at_limit_kph(params)
    peaks = [peak_tractive_force(params, g) for g in range(1, params.n_gears + 1)]
    return {
        "engine": {
            "idle_rpm": params.idle_rpm,
            "rev_limit_rpm": params.rev_limit_rpm,
            "peak_torque_Nm": torques[i_t],
            "peak_torque_rpm": fine[i_t],
            "peak_power_kW": powers[i_p] * 1e-3,
            "peak_power_hp": powers[i_p] / 745.7,
            "peak_power_rpm": fine[i_p],
            "closed_throttle_torque_at_limit_Nm": engine_torque(params, params.rev_limit_rpm - 1.0, 0.0),
            "curve": curve,
        },
        "differential": params.differential,
        "final_drive_ratio": params.final_drive_ratio,
        "tyre_radius_m": params.tyre_radius_m,
        "gear_speed_at_limit_kph": limits,
        "peak_tractive_force_N": [f for f, _ in peaks],
        "gears": [{"gear": g, "ratio": params.gear_ratios[g - 1],
                   "overall_ratio": overall_ratio(params, g),
                   "speed_at_8000rpm_kph": road_speed_kph(params, 8000.0, g),
                   "gear_speed_at_limit_kph": limits[g - 1],
                   "peak_tractive_force_N": peaks[g - 1][0],
                   "peak_tractive_force_at_kph": peaks[g - 1][1]}
                  for g in range(1, params.n_gears + 1)],
    }


def _text(result: dict) -> str:
    e = result["engine"]
    lines = [f"engine: peak {e['peak_torque_Nm']:.0f} Nm at {e['peak_torque_rpm']:.0f} rpm, "
             f"{e['peak_power_kW']:.0f} kW ({e['peak_power_hp']:.0f} hp) at "
             f"{e['peak_power_rpm']:.0f} rpm; idle {e['idle_rpm']:.0f}, limit {e['rev_limit_rpm']:.0f} rpm",
             "     rpm  curve_Nm  torque_Nm  power_kW   (torque_Nm: after the rev limiter)"]
    lines += [f"{p['rpm']:8.0f} {p['curve_Nm']:9.1f} {p['torque_Nm']:10.1f} {p['power_kW']:9.1f}"
              for p in e["curve"]]
    lines.append(f"differential: {result['differential']}, final drive {result['final_drive_ratio']}, "
                 f"tyre radius {result['tyre_radius_m']} m")
    lines.append("gear  ratio  overall  kph@8000  gear_speed_at_limit_kph  peak_tractive_force_N (at kph)")
    for g in result["gears"]:
        lines.append(f"{g['gear']:4d} {g['ratio']:6.2f} {g['overall_ratio']:8.3f} "
                     f"{g['speed_at_8000rpm_kph']:9.1f} {g['gear_speed_at_limit_kph']:24.1f} "
                     f"{g['peak_tractive_force_N']:22.0f} ({g['peak_tractive_force_at_kph']:.0f})")
    return "\n".join(lines)


def plot_powertrain(params: PowertrainParams, out_dir: Path) -> list[str]:
    """Engine torque/power curve and the tractive-force gear chart as PNGs; returns the paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from lmp2drake.vehicle.powertrain import RPM_PER_RADPS, engine_torque, overall_ratio

    out_dir.mkdir(parents=True, exist_ok=True)
    rpm = np.linspace(params.idle_rpm, params.rev_limit_rpm + 200.0, 400)
    wot = np.array([engine_torque(params, float(n), 1.0) for n in rpm])
    closed = np.array([engine_torque(params, float(n), 0.0) for n in rpm])
    power_kw = wot * rpm / RPM_PER_RADPS * 1e-3

    fig, ax = plt.subplots(figsize=(8, 5))
    ax.plot(rpm, wot, label="full-throttle torque")
    ax.plot(rpm, closed, "--", label="closed throttle (engine braking)")
    ax.set_xlabel("engine speed (rpm)")
    ax.set_ylabel("crank torque (N m)")
    ax.grid(True, alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(rpm, power_kw, color="C3", label="power")
    ax2.set_ylabel("power (kW)")
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [l.get_label() for l in lines], loc="lower center")
    ax.set_title("Assumed BC LMP2 engine curve (cf. Figures A.1/A.2)")
    fig.tight_layout()
    engine_path = out_dir / "engine_curve.png"
    atomic.save_figure(fig, engine_path, dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 5))
    for g in range(1, params.n_gears + 1):
        k = overall_ratio(params, g)
        v_kph = rpm / RPM_PER_RADPS / k * params.tyre_radius_m * 3.6
        force = wot * k * params.drivetrain_efficiency / params.tyre_radius_m
        ax.plot(v_kph, force * 1e-3, label=f"gear {g}")
    ax.set_xlabel("road speed (km/h)")
    ax.set_ylabel("full-throttle tractive force (kN)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title("Tractive force per gear (Table A.3 ratios, no traction limit)")
    fig.tight_layout()
    gear_path = out_dir / "gear_chart.png"
    atomic.save_figure(fig, gear_path, dpi=110)
    plt.close(fig)
    return [str(engine_path), str(gear_path)]


def _report(args: argparse.Namespace) -> int:
    emit(powertrain_report(_params(args)), args.json, _text)
    return 0


def _plot(args: argparse.Namespace) -> int:
    paths = plot_powertrain(_params(args), Path(args.out))
    emit({"plots": paths}, args.json, lambda r: "\n".join(r["plots"]))
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("powertrain", help="engine, gearbox and differential")
    sub = parser.add_subparsers(dest="powertrain_command", metavar="ACTION")
    sub.required = True
    for name, handler, text in (("report", _report, "engine curve, gear speeds, tractive force"),
                                ("plot", _plot, "plot the engine curve and gear chart")):
        p = sub.add_parser(name, help=text)
        p.add_argument("--params", default=None, help="PowertrainParams YAML/TOML file")
        add_set_flag(p)
        add_json_flag(p)
        if name == "plot":
            p.add_argument("--out", type=output_dir, required=True, help="output directory")
        p.set_defaults(handler=handler)
