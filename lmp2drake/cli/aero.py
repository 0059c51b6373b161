"""``lmp2drake aero report|plot``: the aero map of Appendix A at a speed and pitch."""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import TYPE_CHECKING

from lmp2drake.core import config
from lmp2drake.core.errors import InputError
from lmp2drake.core.units import KGF_N  # downforce quoted in kg, as section 2.2 does
from lmp2drake.cli import add_json_flag, add_set_flag, emit, number, output_dir
from lmp2drake.core import atomic

# The vehicle modules (pydrake, numba) are imported inside the functions, so --help is fast.
if TYPE_CHECKING:
    from lmp2drake.vehicle.aero import AeroParams
    from lmp2drake.vehicle.params import CarParams

PITCH_LIMIT_DEG = 15.0  # beyond this the map (fitted over -5..3 deg) has no meaning at all


def _finite(name: str, value: float, lo: float | None = None, hi: float | None = None) -> float:
    if not math.isfinite(value):
        raise InputError(f"{name}: expected a finite number, found {value}")
    if lo is not None and value < lo:
        raise InputError(f"{name}: expected a value >= {lo}, found {value}")
    if hi is not None and value > hi:
        raise InputError(f"{name}: expected a value <= {hi}, found {value}")
    return value


def static_pitch_deg(car: CarParams) -> float:
    """The car's static pitch alpha_p (deg, nose up +): both tyres on the road under the static
    loads, no aero load (:meth:`lmp2drake.vehicle.model.VehicleModel.static_pose`, as the lap
    starts)."""
    from lmp2drake.vehicle.aero import pitch_deg_from_pitch_y
    from lmp2drake.vehicle.model import VehicleModel

    _, theta = VehicleModel.build(car).static_pose()
    return pitch_deg_from_pitch_y(theta)


def _params(args: argparse.Namespace, car: CarParams) -> AeroParams:
    from lmp2drake.vehicle.aero import AeroParams

    params = config.load(AeroParams, args.params) if args.params else car.aero
    if args.overrides:
        params = config.apply_overrides(params, args.overrides)
    params.validate("aero")
    return params


def aero_report(params: AeroParams, speed_kph: float, pitch_deg: float, wind_kph: float = 0.0,
                wind_from_deg: float = 0.0) -> dict:
    """Aero loads for a car heading along +x at ``speed_kph``; the wind angle is from the heading."""
    from lmp2drake.vehicle.aero import (aero_coefficients, aero_loads, aero_wrench,
                                        relative_air_velocity)

    _finite("--speed-kph", speed_kph, 0.0, 1000.0)
    _finite("--pitch-deg", pitch_deg, -PITCH_LIMIT_DEG, PITCH_LIMIT_DEG)
    _finite("--wind-kph", wind_kph, 0.0, 500.0)
    _finite("--wind-from-deg", wind_from_deg, -360.0, 360.0)   # one turn either way
    vx, vy = relative_air_velocity((speed_kph / 3.6, 0.0), wind_kph / 3.6, wind_from_deg)
    area, cd, cl, cp = aero_coefficients(pitch_deg)
    drag, downforce, cop_x = aero_loads(params, vx, vy, pitch_deg)
    wrench = aero_wrench(params, vx, vy, pitch_deg)
    return {
        "speed_kph": speed_kph,
        "pitch_deg": pitch_deg,
        "air_speed_kph": math.hypot(vx, vy) * 3.6,
        "downforce_N": downforce,
        "downforce_kg": downforce / KGF_N,
        "drag_N": drag,
        "cl": cl,
        "cd": cd,
        "frontal_area_m2": area,
        "cop_shift_m": cp,
        "cop_x_m": cop_x,
        "pitch_moment_Nm": wrench[1],
        "in_fitted_range": -5.0 <= pitch_deg <= 3.0,
    }


def plot_aero_maps(out_dir: Path) -> list[str]:
    """Figures A.5-A.8 (area, CoP shift, Cl, Cd over pitch) as one PNG; returns the paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from lmp2drake.vehicle.aero import aero_maps

    out_dir.mkdir(parents=True, exist_ok=True)
    maps = aero_maps(np.linspace(-5.0, 3.0, 161))
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    panels = (("frontal_area_m2", "Frontal area AD (m$^2$)", "A.5"),
              ("cop_shift_m", "CoP shift Cp (m, + rearward)", "A.6"),
              ("cl", "Cl (-)", "A.7"), ("cd", "Cd (-)", "A.8"))
    for ax, (key, label, fig_no) in zip(axes.ravel(), panels):
        ax.plot(maps["pitch_deg"], maps[key])
        ax.set_ylabel(label)
        ax.set_title(f"cf. Figure {fig_no}", fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("pitch angle alpha_p (deg, nose up +)")
    fig.suptitle("BC LMP2 aero map, equations A.3-A.6 (reconstructed)")
    fig.tight_layout()
    path = out_dir / "aero_maps.png"
    atomic.save_figure(fig, path, dpi=110)
    plt.close(fig)
    return [str(path)]


def _report(args: argparse.Namespace) -> int:
    from lmp2drake.vehicle.params import load_car

    car = load_car(args.car)
    pitch_deg = static_pitch_deg(car) if args.pitch_deg is None else args.pitch_deg
    result = aero_report(_params(args, car), args.speed_kph, pitch_deg, args.wind_kph,
                         args.wind_from_deg)
    result["pitch_source"] = "static pitch of " + car.name if args.pitch_deg is None else "--pitch-deg"
    emit(result, args.json)
    return 0


def _plot(args: argparse.Namespace) -> int:
    paths = plot_aero_maps(Path(args.out))
    emit({"plots": paths}, args.json, lambda r: "\n".join(r["plots"]))
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("aero", help="aero map (Appendix A, eq. A.1-A.6)")
    sub = parser.add_subparsers(dest="aero_command", metavar="ACTION")
    sub.required = True

    report = sub.add_parser("report", help="drag, downforce and CoP at one speed and pitch")
    report.add_argument("--speed-kph", type=number(0.0, 1000.0, unit="km/h"), required=True, help="road speed, km/h")
    report.add_argument("--pitch-deg", type=number(-PITCH_LIMIT_DEG, PITCH_LIMIT_DEG, unit="deg"), default=None,
                        help="pitch alpha_p, deg, positive nose up (map fitted over -5..3); "
                             "default: the car's static pitch")
    report.add_argument("--car", default="lmp2-3sds",
                        help="bundled car name or car file: its aero parameters and static pitch")
    report.add_argument("--wind-kph", type=number(0.0, 500.0, unit="km/h"), default=0.0, help="wind speed, km/h")
    report.add_argument("--wind-from-deg", type=number(-360.0, 360.0, unit="deg"), default=0.0,
                        help="direction the wind blows from, deg counter-clockwise from the "
                             "car's heading (0 = headwind)")
    report.add_argument("--params", default=None,
                        help="AeroParams YAML/TOML file (default: the car file's aero section)")
    add_set_flag(report)
    add_json_flag(report)
    report.set_defaults(handler=_report)

    plot = sub.add_parser("plot", help="plot the aero maps (cf. Figures A.5-A.8)")
    plot.add_argument("--out", type=output_dir, required=True, help="output directory")
    add_json_flag(plot)
    plot.set_defaults(handler=_plot)
