"""Integrator comparison on the study objective (issue 19): which of Drake's integrators, at
which step, gives the DOE lap at the least cost for a stated accuracy?

Runs the 60 s DOE lap (3 SDS car, Zwartkops, IRI 2.15 road, DOE driver, centreline: what the
committed studies run) with each integrator set-up and prints the derivative evaluations,
steps, wall and process CPU time, and the study figures against a tight reference (RK3 at
target accuracy 1e-4): the DOE objective (distance in the duration, mm), RMS pitch and roll
and peak ay. One process, the runs one after another (the figures side by side).

Run: .venv/bin/python bench/bench_integrators.py [--duration-s 60] [--only NAME[,NAME]]
"""
from __future__ import annotations

import argparse
import json
import time

import lmp2drake.lap.simulate as lap_simulate
from lmp2drake.lap.metrics import distance_at_time, lap_summary
from lmp2drake.lap.scenario import LapScenario
from lmp2drake.track.files import load_track
from lmp2drake.vehicle.model import VehicleModel
from lmp2drake.vehicle.params import load_car

# name -> make_simulator overrides (the driver/gearbox/logger period is 10 ms)
SETUPS = {
    "rk3 1e-3 (reference)": dict(integrator="runge_kutta3", accuracy=1e-3),
    "rk3 3e-2 cap 3.4 ms (session 4)": dict(integrator="runge_kutta3", accuracy=3e-2, max_step_s=3.4e-3),
    "rk3 1e-1 cap 3.4 ms": dict(integrator="runge_kutta3", accuracy=1e-1, max_step_s=3.4e-3),
    "rk3 3e-1 cap 3.4 ms": dict(integrator="runge_kutta3", accuracy=3e-1, max_step_s=3.4e-3),
    "rk3 fixed 3.333 ms": dict(integrator="runge_kutta3", fixed_step=True, max_step_s=0.01 / 3),
    "rk3 fixed 5 ms": dict(integrator="runge_kutta3", fixed_step=True, max_step_s=0.005),
    "rk2 fixed 2.5 ms": dict(integrator="runge_kutta2", fixed_step=True, max_step_s=0.0025),
    "rk2 fixed 3.333 ms": dict(integrator="runge_kutta2", fixed_step=True, max_step_s=0.01 / 3),
    "bs3 3e-2 cap 3.4 ms": dict(integrator="bogacki_shampine3", accuracy=3e-2, max_step_s=3.4e-3),
    "semi-explicit euler fixed 1 ms": dict(integrator="semi_explicit_euler", fixed_step=True, max_step_s=0.001),
    "semi-explicit euler fixed 2 ms": dict(integrator="semi_explicit_euler", fixed_step=True, max_step_s=0.002),
    "implicit euler 3e-2 cap 10 ms": dict(integrator="implicit_euler", accuracy=3e-2, max_step_s=0.01),
}


def run(overrides: dict, duration: float, track, vehicle):
    orig = lap_simulate.make_simulator
    lap_simulate.make_simulator = lambda d, **kw: orig(d, **(kw | overrides))
    lap_simulate.clear_diagram_cache()
    try:
        c0 = time.process_time()
        r = lap_simulate.simulate(LapScenario(car="lmp2-3sds", duration_s=duration, driver="doe",
                                              road="iri:2.15", seed=1, line="centreline"),
                                  vehicle=vehicle, track=track)
        cpu = time.process_time() - c0
    finally:
        lap_simulate.make_simulator = orig
        lap_simulate.clear_diagram_cache()
    st = r.meta["integrator_stats"]
    s = lap_summary(r.log) if len(r.log) > 10 else {}
    return {"status": r.status, "steps": st["steps"], "evals": st["derivative_evaluations"],
            "wall_s": r.wall_s, "cpu_s": cpu,
            "distance_m": distance_at_time(r.log, duration) if r.status == "ok" else float("nan"),
            "rms_pitch_deg": s.get("rms_pitch_deg", float("nan")),
            "rms_roll_deg": s.get("rms_roll_deg", float("nan")),
            "ay_peak_g": s.get("ay_peak_g", float("nan"))}


def doe_price(names: list[str], n: int, study_path: str, track, extremes: bool = False) -> None:
    """The accuracy price on the DOE objective: n LHS samples of the study, each run with the
    first set-up (the reference) and the others; the offset from the reference per sample,
    its mean and spread, against the spread of the objective itself across the samples."""
    import numpy as np

    from lmp2drake.doe.definition import lhs_samples, load_study, make_task
    from lmp2drake.doe.runner import run_outputs

    study = load_study(study_path)
    track = load_track(study.track)
    unit = "ms" if study.objective == "lap_time_s" else "mm"
    _, x = lhs_samples(study)
    idx = np.linspace(0, len(x) - 1, n).astype(int)
    if extremes:   # every factor at its low end, at nominal, at its high end
        x = np.array([[f.from_unit(np.array([u]))[0] for f in study.factors]
                      for u in (0.0, 0.5, 1.0 - 1e-9)])
        idx = np.arange(3)
    obj = {m: [] for m in names}
    cpu = {m: 0.0 for m in names}
    for i in idx:
        sc = make_task(study, int(i), x[i])["scenario"]
        car = load_car(sc.car, sc.overrides)
        for m in names:
            orig = lap_simulate.make_simulator
            lap_simulate.make_simulator = lambda d, _o=SETUPS[m], **kw: orig(d, **(kw | _o))
            lap_simulate.clear_diagram_cache()
            try:
                c0 = time.process_time()
                r = lap_simulate.simulate(sc, vehicle=VehicleModel.build(car), track=track)
                cpu[m] += time.process_time() - c0
            finally:
                lap_simulate.make_simulator = orig
                lap_simulate.clear_diagram_cache()
            out = (run_outputs(r.log, car, sc.duration_s, objective=study.objective,
                               track=track) if r.status == "ok" else {})
            obj[m].append(out.get("objective", float("nan")))
        print(f"  sample {i}: " + ", ".join(f"{obj[m][-1]:.4f}" for m in names), flush=True)
    ref = np.asarray(obj[names[0]])
    print(f"\n{study.name}: {n} samples, objective {study.objective}; its spread across "
          f"them (std) {np.std(ref) * 1e3:.0f} {unit}, range {np.ptp(ref) * 1e3:.0f} {unit}")
    print(f"{'set-up':34} {'cpu s/run':>9} {'mean off ' + unit:>11} {'std off ' + unit:>10} "
          f"{'max |off| ' + unit:>12} {'rank corr':>9}")
    from scipy.stats import spearmanr
    for m in names:
        o = np.asarray(obj[m])
        d = (o - ref) * 1e3
        rc = spearmanr(ref, o).statistic if m != names[0] else 1.0
        print(f"{m:34} {cpu[m] / n:9.2f} {np.mean(d):11.1f} {np.std(d):10.1f} "
              f"{np.max(np.abs(d)):12.1f} {rc:9.4f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--only", default="", help="comma-separated substrings of the set-up names")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--doe", type=int, default=0,
                    help="instead: the price on the DOE objective over this many LHS samples "
                         "(reference: the first name of --only)")
    ap.add_argument("--study", default="studies/three_sds.yaml")
    ap.add_argument("--extremes", action="store_true",
                    help="with --doe: every factor at its low end, nominal and high end instead")
    a = ap.parse_args()
    track = load_track("zwartkops")
    if a.doe:
        names = [next(n for n in SETUPS if k in n) for k in a.only.split(",")]
        doe_price(names, a.doe, a.study, track, a.extremes)
        return
    vehicle = VehicleModel.build(load_car("lmp2-3sds"))
    names = [n for n in SETUPS if not a.only or n.startswith("rk3 1e-3")
             or any(k in n for k in a.only.split(","))]
    rows = {}
    for n in names:
        rows[n] = run(SETUPS[n], a.duration_s, track, vehicle)
        r = rows[n]
        print(f"  done {n}: {r['status']} {r['evals']} evals {r['wall_s']:.2f} s", flush=True)
    ref = rows[names[0]]
    print(f"\n{a.duration_s:.0f} s DOE lap; reference {names[0]}")
    print(f"{'set-up':34} {'evals':>7} {'steps':>7} {'wall s':>7} {'cpu s':>6} {'x rt':>5} "
          f"{'d dist mm':>9} {'pitch deg':>9} {'roll deg':>8} {'ay g':>6}")
    for n, r in rows.items():
        print(f"{n:34} {r['evals']:7d} {r['steps']:7d} {r['wall_s']:7.2f} {r['cpu_s']:6.2f} "
              f"{a.duration_s / r['wall_s']:5.1f} {1e3 * (r['distance_m'] - ref['distance_m']):9.1f} "
              f"{r['rms_pitch_deg']:9.4f} {r['rms_roll_deg']:8.4f} {r['ay_peak_g']:6.3f}  {r['status']}")
    if a.json:
        print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
