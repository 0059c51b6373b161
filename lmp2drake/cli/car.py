"""``lmp2drake car report|new|schema|sdf|check-sdf``: car models.

report: the plant's figures, measured on a virtual K&C rig. new: a commented car file to edit,
copied from a bundled car. schema: the JSON Schema of a car file (for editors and CI).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from lmp2drake.cli import add_json_flag, add_set_flag, emit, one_line_name, output_file, wrote
from lmp2drake.core.errors import InputError
from lmp2drake.core import atomic

# The vehicle modules (pydrake, numba, scipy) are imported inside the handlers, so --help is fast.


def register(subparsers) -> None:
    car = subparsers.add_parser("car", help="car models: report, new car file, schema, SDF")
    sub = car.add_subparsers(dest="car_command", metavar="ACTION")
    sub.required = True
    report = sub.add_parser("report", help="mass, rates, stiffnesses and static loads of a car")
    report.add_argument("--car", default="lmp2-3sds", help="bundled car name or parameter file")
    add_set_flag(report)
    add_json_flag(report)
    report.set_defaults(handler=_report)
    new = sub.add_parser("new", help="write a commented car file to edit, from a bundled car")
    new.add_argument("--from", dest="from_car", default="lmp2-2sds",
                     help="bundled car name or car file to start from")
    new.add_argument("--out", type=output_file, required=True, help="car file to write (.yaml)")
    new.add_argument("--name", type=one_line_name, default=None, help="the new car's name (default: the file's stem)")
    new.add_argument("--with-hardpoints", action="store_true",
                     help="also copy the hard-point files beside it (NAME-front.yaml, "
                          "NAME-rear.yaml) and point the car file at them, to edit the geometry")
    new.add_argument("--force", action="store_true", help="overwrite existing files")
    new.set_defaults(handler=_new)
    schema = sub.add_parser("schema", help="print the JSON Schema of a car file")
    schema.add_argument("--out", type=output_file, default=None, help="write it to this file instead of stdout")
    schema.set_defaults(handler=_schema)
    sdf = sub.add_parser("sdf", help="write the generated SDF of a car")
    sdf.add_argument("--car", default="lmp2-3sds")
    add_set_flag(sdf)
    sdf.add_argument("--out", type=output_file, required=True, help="output .sdf path")
    sdf.set_defaults(handler=_sdf)
    check = sub.add_parser("check-sdf", help="parse an SDF file with Drake and report errors")
    check.add_argument("path", help="SDF file or package://lmp2drake/sdf/<car>.sdf")
    check.set_defaults(handler=_check_sdf)


def _report(args) -> int:
    from lmp2drake.vehicle.model import VehicleModel
    from lmp2drake.vehicle.params import load_car
    from lmp2drake.vehicle.rig import car_report

    emit(car_report(VehicleModel.build(load_car(args.car, args.overrides))), args.json, _text)
    return 0


def _new(args) -> int:
    from lmp2drake.vehicle.car_file import car_template, hardpoint_files
    from lmp2drake.vehicle.params import load_car

    out = Path(args.out)
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise InputError(f"--out {out}: expected a .yaml file name, found {out.suffix or 'no suffix'!r}")
    copies = {}
    if args.with_hardpoints:
        sources = hardpoint_files(load_car(args.from_car))
        copies = {axle: (src, out.with_name(f"{out.stem}-{axle}.yaml")) for axle, src in sources.items()}
    for target in [out, *(dst for _, dst in copies.values())]:
        if target.exists() and not args.force:
            raise InputError(f"{target}: file exists (use --force to overwrite)")
    text = car_template(args.from_car, name=args.name or out.stem,
                        hardpoints={axle: dst.name for axle, (_, dst) in copies.items()})
    out.parent.mkdir(parents=True, exist_ok=True)
    for src, dst in copies.values():
        atomic.copy_file(src, dst)
    atomic.write_text(out, text)
    wrote([out, *(dst for _, dst in copies.values())])
    return 0


def _schema(args) -> int:
    from lmp2drake.vehicle.car_file import car_schema

    text = json.dumps(car_schema(), indent=2) + "\n"
    if args.out is None:
        sys.stdout.write(text)
        return 0
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic.write_text(out, text)
    wrote([out])
    return 0


def _text(r: dict) -> str:
    lines = [f"car {r['car']}", f"  mass                      {r['mass_kg']:.1f} kg"]
    for ax in ("front", "rear"):
        mr = r["motion_ratio"][ax]
        lines.append(f"  {ax:5s} wheel rate          {r['wheel_rate_N_per_m'][ax] / 1e3:8.2f} N/mm"
                     f"   MR spring {mr['spring']:.3f}  third {mr['third']:.3f}  ARB link {mr['arb']:.3f}")
        lines.append(f"  {ax:5s} heave stiffness     {r['heave_stiffness_N_per_m'][ax] / 1e3:8.2f} N/mm")
        lines.append(f"  {ax:5s} roll stiffness      {r['roll_stiffness_Nm_per_deg'][ax] / 1e3:8.3f} kNm/deg")
        lines.append(f"  {ax:5s} roll-centre height  {r['roll_centre_height_m'][ax] * 1e3:8.1f} mm")
    lines.append(f"  total roll stiffness      {r['roll_stiffness_Nm_per_deg']['total'] / 1e3:8.3f} kNm/deg"
                 f"  (at the ground, with tyres: {r['roll_stiffness_at_ground_Nm_per_deg'] / 1e3:.3f})")
    lines.append(f"  pitch stiffness           {r['pitch_stiffness_Nm_per_deg'] / 1e3:8.3f} kNm/deg"
                 f"  (at the ground, with tyres: {r['pitch_stiffness_at_ground_Nm_per_deg'] / 1e3:.3f})")
    lines.append(f"  anti-dive {r['anti_dive_pct']:.1f} %   anti-squat {r['anti_squat_pct']:.1f} %")
    loads = r["static_wheel_load_N"]
    lines.append("  static wheel loads        " + "  ".join(f"{k} {v:.0f} N" for k, v in loads.items()))
    return "\n".join(lines)


def _sdf(args) -> int:
    from lmp2drake.vehicle.model import VehicleModel
    from lmp2drake.vehicle.params import load_car

    sdf = VehicleModel.build(load_car(args.car, args.overrides)).sdf()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    atomic.write_text(args.out, sdf)
    wrote([args.out])
    return 0


def _check_sdf(args) -> int:
    from lmp2drake.vehicle.plant import load_sdf_file

    plant = load_sdf_file(args.path)
    print(f"{args.path}: ok ({plant.num_bodies()} bodies, {plant.num_positions()} positions)")
    return 0
