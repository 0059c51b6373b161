"""Preview-driver cost: microseconds per 100 Hz update, and the speed-profile build time.

Rows:
- ``PreviewDriver.compute`` -- the control law alone on a state list (plain floats);
- ``EvalUniquePeriodicDiscreteUpdate`` -- the same through Drake (port Eval, state copies,
  the Python callback overhead);
- floor: ``Track.project`` with a hint, the one unavoidable geometric query per update.

Profile rows: envelope build (``GGVEnvelope.from_vehicle``, the kinematics already cached) and
one ``speed_profile`` on Zwartkops, the first call in the process (which includes the vehicle
build and loading the compiled kernels) beside the best of 5 in a warm process (what a study
worker pays per run, CPU s). A 60 s lap has 6000 driver updates.
"""
from __future__ import annotations

import time

import numpy as np

from lmp2drake.vehicle.model import VehicleModel
from lmp2drake.vehicle.aero import AeroParams
from lmp2drake.vehicle.brakes import BrakeParams
from lmp2drake.vehicle.params import load_car
from lmp2drake.tyres.sets import PacejkaTyreSet
from lmp2drake.vehicle.diagram import make_car_diagram, set_static_state
from lmp2drake.driver.preview import PreviewDriver
from lmp2drake.vehicle.geometry import car_geometry
from lmp2drake.vehicle.powertrain import PowertrainParams
from lmp2drake.track.roads_basic import FlatRoad
from lmp2drake.driver.speed_profile import VALIDATION, GGVEnvelope, speed_profile
from lmp2drake.tyres.tir import load_tyre
from lmp2drake.track.files import load_track


def best_us(fn, n: int, repeat: int = 5) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def best_cpu(fn, repeat: int = 5) -> float:
    """Best process CPU seconds of ``repeat`` calls of ``fn``."""
    best = float("inf")
    for _ in range(repeat):
        c0 = time.process_time()
        fn()
        best = min(best, time.process_time() - c0)
    return best


def main() -> None:
    car = load_car("lmp2-3sds")
    car_geometry(car)                      # kinematics cache (not the driver's cost)
    tp = load_tyre("modified")
    tyres = PacejkaTyreSet(tp)
    track = load_track("zwartkops")
    t0 = time.perf_counter()
    env = GGVEnvelope.from_vehicle(VehicleModel.build(car), tyre=tp)
    t_env = time.perf_counter() - t0
    t0 = time.perf_counter()
    profile = speed_profile(track, env, VALIDATION, v_start=44.44)
    t_prof = time.perf_counter() - t0
    vehicle = VehicleModel.build(car)
    w_env = best_cpu(lambda: GGVEnvelope.from_vehicle(vehicle, tyre=tp))
    w_prof = best_cpu(lambda: speed_profile(track, env, VALIDATION, v_start=44.44))

    cd = make_car_diagram(VehicleModel.build(car), road=FlatRoad(), tyres=tyres, aero=AeroParams(),
                          brakes=BrakeParams(), powertrain=PowertrainParams(),
                          connect_command=False)
    pc = cd.plant.CreateDefaultContext()
    p = track.interp(300.0)
    set_static_state(pc, cd.model, tyre_stiffness_N_per_m=tyres.stiffness_N_per_m,
                     tyre_radius_m=tyres.radius_m, x_m=p.x + 0.5, y_m=p.y, yaw_rad=p.heading,
                     speed_mps=40.0, rolling_radius_m=0.337)
    xs = cd.plant.GetPositionsAndVelocities(pc)
    drv = PreviewDriver(cd.model, track, profile, rolling_radius_m=0.337)
    ctx = drv.CreateDefaultContext()
    drv.set_initial_state(ctx, s_m=300.0)
    ctx.SetTime(1.0)
    drv.get_plant_state_input_port().FixValue(ctx, xs)
    x_list = xs.tolist()
    cmd = [0.0, 0.0, 4.0, 0.0]
    internals = drv.internals_view(ctx)[:].tolist()
    n = 20_000
    t_compute = best_us(lambda: drv.compute(x_list, 1.0, cmd, internals), n)
    times = iter(1.0 + 1e-6 * np.arange(10 * n))

    def event():     # a new time each call, so the cached update is recomputed
        ctx.SetTime(next(times))
        drv.EvalUniquePeriodicDiscreteUpdate(ctx)

    t_event = best_us(event, n)
    px, py, sh = float(p.x + 0.5), float(p.y), 299.5
    t_floor = best_us(lambda: track.project(px, py, sh), n)
    print("preview driver, one 100 Hz update (us):")
    print(f"  {'PreviewDriver.compute (control law)':44s} {t_compute:7.2f}   {t_compute / t_floor:5.1f} x floor")
    print(f"  {'EvalUniquePeriodicDiscreteUpdate (Drake)':44s} {t_event:7.2f}   {t_event / t_floor:5.1f} x floor")
    print(f"  {'floor: Track.project with hint':44s} {t_floor:7.2f}")
    print(f"  per 60 s lap (6000 updates): {6000 * t_event * 1e-6 * 1e3:.1f} ms")
    print("speed profile (Zwartkops, 2386 samples):")
    print(f"  {'':26s}{'first call, wall ms':>20s}{'warm, CPU ms':>14s}")
    print(f"  {'GGVEnvelope.from_vehicle':26s}{t_env * 1e3:20.1f}{w_env * 1e3:14.1f}")
    print(f"  {'speed_profile':26s}{t_prof * 1e3:20.1f}{w_prof * 1e3:14.1f}")


if __name__ == "__main__":
    main()
