"""The lap simulation: the car, its driver and the road, simulated and logged at 100 Hz.

``simulate(scenario)`` (a :class:`~lmp2drake.lap.scenario.LapScenario`) builds the diagram

    PreviewDriver --command--> [powertrain, CarForces] --> MultibodyPlant --state--> driver

with C++ ``VectorLogSink``s on the plant state, the wheel data, the driver command and the
powertrain outputs, integrates it with an error-controlled RK3 (docs/performance.md) and
returns a :class:`SimResult` whose ``log`` is a :mod:`lmp2drake.lap.log` DataFrame.

Failures are classified, never raised (a sweep records them): ``off_track`` (|lateral
offset| beyond the track half-width plus :data:`OFF_TRACK_MARGIN_M`), ``spin`` (heading
error to the track above :data:`SPIN_YAW_ERROR_DEG`), ``non_finite`` and ``solver`` (the
integrator or plant threw). Each is reported with time and distance. The same inputs and
seed give an identical log.

A fixed-duration run (``scenario.laps is None``) starts on the line at the rolling speed and
gear of Table 4.2 and runs ``duration_s``. A lap run (``scenario.laps = N``) is a flying start:
the car starts :data:`LEAD_IN_M` before the line at the QSS target speed there, in the gear the
driver's shift rule holds at that speed, and the run stops once the car has crossed the line
N + 1 times (the first crossing starts lap 1). Its time limit is :data:`LAP_TIME_LIMIT_FACTOR`
times the driver's QSS time for the lead-in and the N laps; a car that has not finished by
then is the failure ``incomplete``, with the distance it reached past the line.

**One diagram per worker.** The lap diagram is built once per process for each car
*structure* (:func:`lap_diagram_key`: the settable SDF of :mod:`lmp2drake.vehicle.plant`, i.e.
geometry, masses, inertias and tyre size, and the driver's and gearbox's update periods) and
kept in a small per-thread cache. A later run with the same structure re-binds it: the
:class:`~lmp2drake.vehicle.forces.system.CarForces` re-packs the car's set-up (springs,
dampers, third elements, tyres, aero, brakes, powertrain) and road, the driver takes the new
line, profile and settings, the context is reset to its defaults with the ARB stiffness set in
it, the logs are cleared and the same Simulator is initialised again with a fresh integrator. A re-used diagram gives
the log a freshly built one gives, bit for bit (tests/lap/test_warm_diagram.py). This is what
bounds a worker's memory: pydrake never frees a built diagram that holds a Python
``LeafSystem`` (RobotLocomotion/drake#22515, #24529), so a build per run grew a study worker
by 1.5 MB per run. Runs with ``meshcat`` are always built fresh (the visualizer is part of
the diagram).
"""
from __future__ import annotations

import gc
import hashlib
import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput

from lmp2drake.core import config
from lmp2drake.core.errors import InputError
from lmp2drake.core.rotation import rotation_from_quaternion_arrays, rotation_from_unit_quaternion
from lmp2drake.core.units import GRAVITY
from lmp2drake.driver.preview import DriverParams, PreviewDriver, driver_params_for
from lmp2drake.driver.speed_profile import (
    DOE,
    VALIDATION,
    DriverLimits,
    GGVEnvelope,
    profile_lap_time,
    speed_profile,
)
from lmp2drake.lap.log import CHANNELS
from lmp2drake.lap.recording import add_visualizer, draw_track, set_chase_camera, start_recording
from lmp2drake.lap.scenario import INITIAL_GEAR, INITIAL_SPEED_MPS, LapScenario  # noqa: F401
from lmp2drake.track.centreline import Track
from lmp2drake.track.files import load_track
from lmp2drake.track.racing_line import driving_line
from lmp2drake.track.road import Road
from lmp2drake.vehicle.diagram import (
    make_car_diagram,
    make_simulator,
    rebind_car_diagram,
    renew_integrator,
    set_car_parameters,
    set_static_state,
)
from lmp2drake.vehicle.model import VehicleModel
from lmp2drake.vehicle.params import load_car
from lmp2drake.vehicle.powertrain import kinematic_engine_rpm

OFF_TRACK_MARGIN_M = 2.0      # beyond the edge: the car's half width plus a kerb
SPIN_YAW_ERROR_DEG = 60.0     # heading error to the track direction that counts as a spin
CHECK_PERIOD_S = 0.5          # failure checks and progress updates
LOG_RATE_HZ = 100.0
FLOOR_REF_Z_M = 0.060         # ride-height reference: the floor's underside in V (docs/assumptions.md)
# RK3 target accuracy of the lap. With the step cap below, the cap sets almost every step from
# 1e-1 on (the error control still shortens a step where the set-up is stiff): 54.4k derivative
# evaluations on the 60 s DOE lap against 71.6k at 3e-2 (issue 19), for a DOE objective change
# of -0.8 mm mean, 0.6 mm spread, 2.3 mm at most over 8 LHS samples of the 3 SDS study, and
# 1.2 mm at most at the factors' extremes (bench/bench_integrators.py, docs/performance.md). A fixed 3.33 ms step saves as much on the
# nominal car but is 16 mm off on the stiffest corner of the 3 SDS design space.
LAP_ACCURACY = 1e-1
# RK3 step cap, as a fraction of the driver's update period: the 100 Hz driver, gearbox and
# logger events cut the integration into 10 ms intervals, and the error-controlled step is
# ~2.8-3.4 ms. A cap just above a third of the interval gives 3 steps per interval with no
# sliver step at its end and fewer rejected steps: 7 % fewer derivative evaluations on the
# DOE lap (71.6k vs 77.2k) for a 0.2 mm change in 60 s (docs/performance.md). A cap of exactly
# a third (3.33 ms) is worse than none: 3 x 3.33 ms leaves a sliver.
LAP_MAX_STEP_PERIODS = 0.34
# A (docs/assumptions.d/integration.md): the flying start's lead-in, the lap run's time limit.
LEAD_IN_M = 250.0
LAP_TIME_LIMIT_FACTOR = 1.5
LAP_TIME_LIMIT_MARGIN_S = 5.0
LINE_OVERRUN_M = 1.0          # past the last line crossing, so the log brackets it
# Wall-clock limit of one run (a classified "timeout"): a fixed allowance for the diagram
# build and the start-up transient plus a multiple of the simulated time (values and their
# measurement: docs/assumptions.d/reliability.md).
WALL_LIMIT_BASE_S = 60.0
WALL_LIMIT_PER_SIM_S = 3.0


def wall_limit_s(duration_s: float) -> float:
    """Wall-clock limit (s) of a run of ``duration_s`` simulated seconds."""
    return WALL_LIMIT_BASE_S + WALL_LIMIT_PER_SIM_S * float(duration_s)


@dataclass
class Failure:
    reason: str       # off_track | spin | non_finite | solver | incomplete | timeout
    time_s: float
    distance_m: float
    detail: str = ""


@dataclass
class SimResult:
    log: pd.DataFrame
    status: str                      # "ok" or the failure reason
    failure: Failure | None
    wall_s: float
    sim_time_s: float
    meta: dict = field(default_factory=dict)

    @property
    def realtime_factor(self) -> float:
        return self.sim_time_s / self.wall_s if self.wall_s > 0 else float("nan")


_ROAD_CACHE_SIZE = 4


def _track_key(track) -> tuple:
    h = hashlib.sha1()
    for arr in (track.x, track.y, track.z, track.width_left, track.width_right):
        h.update(arr.tobytes())
    return (track.name, track.length, h.hexdigest())


def make_road(track, spec: str, seed: int, *, elevation: bool = True):
    """``smooth`` | ``flat`` | ``iri:<m/km>`` -> a :class:`lmp2drake.track.road.Road`.

    Roads are cached per process by (track content, spec, seed, elevation): building a rough
    road (ISO 8608 synthesis calibrated to the IRI on every lane) takes about 1 s, and a DOE
    runs hundreds of laps on the same road.
    """
    key = (_track_key(track), str(spec).strip().lower(), int(seed), bool(elevation))
    cache = _ROAD_CACHE
    if key in cache:
        return cache[key]
    road = _make_road(track, spec, seed, elevation=elevation)
    if len(cache) >= _ROAD_CACHE_SIZE:
        cache.pop(next(iter(cache)))
    cache[key] = road
    return road


_ROAD_CACHE: dict = {}


def parse_road_spec(spec: str) -> tuple[str, float]:
    """``smooth`` | ``flat`` | ``iri:<m/km>`` -> (kind, IRI in m/km or 0); bad specs raise."""
    spec = str(spec).strip().lower()
    if spec in ("smooth", "flat"):
        return spec, 0.0
    if spec.startswith("iri:"):
        try:
            iri = float(spec[4:])
        except ValueError:
            raise InputError(f"--road {spec!r}: expected iri:<m/km>, e.g. iri:2.15") from None
        if not (math.isfinite(iri) and 0.0 < iri <= 20.0):
            raise InputError(f"--road {spec!r}: expected an IRI in (0, 20] m/km, found {iri}")
        return "iri", iri
    raise InputError(f"--road {spec!r}: expected smooth, flat or iri:<m/km>")


def _make_road(track, spec: str, seed: int, *, elevation: bool = True):
    kind, iri = parse_road_spec(spec)
    if kind == "smooth":
        return Road.smooth(track, elevation=elevation)
    if kind == "flat":
        return Road.flat()
    return Road.rough(track, iri, seed, elevation=elevation)


def with_elevation_scale(track, scale: float):
    """A copy of ``track`` whose elevation and grade are multiplied by ``scale``."""
    if scale == 1.0:
        return track
    return Track(s=track.s, x=track.x, y=track.y, z=track.z * scale, heading=track.heading,
                 curvature=track.curvature, grade=track.grade * scale,
                 width_left=track.width_left, width_right=track.width_right,
                 length=track.length, name=track.name,
                 meta=dict(track.meta) | {"elevation_scale": scale})


def simulate(scenario: LapScenario, *, vehicle: VehicleModel | None = None, track=None,
             road=None, profile=None, meshcat=None, progress=None,
             wall_limit: float | None = None) -> SimResult:
    """Simulate ``scenario`` (:class:`~lmp2drake.lap.scenario.LapScenario`); see the module docstring.

    Objects that a scenario names can be passed ready-made instead: ``vehicle`` (a
    :class:`~lmp2drake.vehicle.model.VehicleModel`; default built from ``scenario.car`` and
    ``scenario.overrides``), ``track`` (a :class:`~lmp2drake.track.centreline.Track`; default
    ``load_track(scenario.track)``), ``road`` (a road object; default :func:`make_road` of
    ``scenario.road``). ``profile``: ``(s, v_target)`` on ``track.s`` to track instead of the
    quasi-steady-state profile (the correlation's tracking mode). ``meshcat``: record the run
    (the visualizer is returned in ``meta["visualizer"]``). ``progress``: a callable ``(t_s)``
    called every :data:`CHECK_PERIOD_S`. ``wall_limit``: wall seconds after which the run
    stops as a ``timeout`` failure (default :func:`wall_limit_s` of the duration).

    ``meta["diagram"]`` says whether the run ``built`` its diagram or ``reused`` a cached one
    (module docstring); ``meta["phase_wall_s"]`` gives the wall seconds of its stages:
    ``prepare`` (car, track, road, speed profile), ``diagram`` (build or re-bind, initial
    state), ``integrate`` and ``log``; ``meta["phase_cpu_s"]`` the process CPU seconds of the
    same stages (what a bench on a shared machine compares).
    """
    scenario.validate("scenario")
    marks = [(time.perf_counter(), time.process_time())]
    if vehicle is None:
        vehicle = VehicleModel.build(load_car(scenario.car, scenario.overrides))
    lap = _prepare_lap(scenario, vehicle, load_track(scenario.track) if track is None else track,
                       road, profile)
    marks.append((time.perf_counter(), time.process_time()))
    built = _build_lap_diagram(vehicle, lap, scenario, meshcat)
    _set_initial_state(built, vehicle, lap, scenario)
    marks.append((time.perf_counter(), time.process_time()))
    if wall_limit is None:
        wall_limit = wall_limit_s(lap.start.time_limit_s)
    failure, wall = _integrate(built, lap, progress, wall_limit)
    marks.append((time.perf_counter(), time.process_time()))
    result = _result(built, vehicle, lap, scenario, failure, wall)
    marks.append((time.perf_counter(), time.process_time()))
    result.meta["diagram"] = "reused" if built.reused else "built"
    stages = ("prepare", "diagram", "integrate", "log")
    for key, j in (("phase_wall_s", 0), ("phase_cpu_s", 1)):
        result.meta[key] = {k: b[j] - a[j] for k, a, b in zip(stages, marks, marks[1:])}
    result.meta["phase_wall_s"]["integrate"] = wall
    return result


@dataclass
class _Start:
    """Where and how a run starts and ends: start s (m), speed (m/s), gear, time limit (s),
    and for a lap run the laps and the driver's QSS lap time (s)."""

    s_m: float
    speed_mps: float
    gear: int
    time_limit_s: float
    laps: int | None = None
    qss_lap_time_s: float = float("nan")
    track_s_m: float = 0.0    # the start's s on the centreline (s_m is on the driven line)


@dataclass
class _Lap:
    """The resolved environment of a run: track (elevation scaled), road, speed profile."""

    track: object
    road: object
    road_label: str
    elevation: bool
    profile: tuple        # (s, v_target) on line.s
    start: _Start
    line: object          # the Track the driver follows (the centreline or a racing line)


@dataclass
class _LapDiagram:
    """Handles into the built lap diagram."""

    diagram: object
    simulator: object
    car: object           # CarDiagram
    driver: object        # PreviewDriver
    sinks: dict
    visualizer: object | None
    reused: bool = False  # this run re-uses a cached diagram (it was not built for it)


def _prepare_lap(scenario: LapScenario, vehicle: VehicleModel, track, road, profile) -> _Lap:
    env = vehicle.car.environment
    track = with_elevation_scale(track, env.elevation_scale if scenario.elevation else 0.0)
    elevation = scenario.elevation and env.elevation_scale != 0.0
    road_obj = make_road(track, scenario.road, scenario.seed, elevation=elevation) if road is None else road
    if scenario.flying_laps and not track.closed:
        raise InputError(f"track {track.name!r}: laps: expected a closed "
                         f"circuit for a lap count, found an open (point-to-point) track")
    # A given profile is sampled on the centreline (the correlation's tracking mode).
    line = track if profile is not None else make_line(track, scenario.line)
    if profile is None:
        # The vehicle's own front and rear tyres (rear grip scale included). The second-order
        # step is used for lap runs; fixed-duration runs keep the first-order one so the
        # committed 62 s / 60 s studies reproduce bit for bit (docs/assumptions.d/driver.md).
        envelope = GGVEnvelope.from_vehicle(vehicle)
        profile = speed_profile(line, envelope, driver_limits(scenario),
                                step="heun" if scenario.flying_laps else "heun_start")
    label = scenario.road if road is None else type(road).__name__
    return _Lap(track=track, road=road_obj, road_label=label, elevation=elevation, profile=profile,
                start=_start(scenario, vehicle, line, profile, track), line=line)


def _start(scenario: LapScenario, vehicle: VehicleModel, track, profile, centreline) -> _Start:
    """The rolling line start (fixed duration) or the flying start's lead-in (laps)."""
    if not scenario.flying_laps:
        return _Start(0.0, scenario.initial_speed_mps, scenario.initial_gear, scenario.duration_s)
    s, v = np.asarray(profile[0], float), np.asarray(profile[1], float)
    L = track.length
    lead = min(LEAD_IN_M, 0.5 * L)
    s0 = L - lead
    v0 = float(np.interp(s0, np.append(s, L), np.append(v, v[0])))
    t_lap = profile_lap_time(s, v, L)
    limit = LAP_TIME_LIMIT_FACTOR * t_lap * (scenario.laps + lead / L) + LAP_TIME_LIMIT_MARGIN_S
    gear = _gear_at(vehicle, _driver_params(scenario), v0)
    p0 = track.interp(s0)
    s_c, _ = centreline.project(float(p0.x), float(p0.y))
    return _Start(s0, v0, gear, limit, laps=scenario.laps, qss_lap_time_s=t_lap, track_s_m=float(s_c))


def _gear_at(vehicle: VehicleModel, params: DriverParams, speed_mps: float) -> int:
    """The lowest gear whose engine speed at ``speed_mps`` is below the driver's up-shift rpm
    (the gear a car accelerating to that speed would hold)."""
    pt = vehicle.car.powertrain
    omega = speed_mps / vehicle.rolling_radius_m
    for g in range(1, pt.n_gears + 1):
        if kinematic_engine_rpm(pt, omega, g) <= params.shift_up_rpm:
            return g
    return pt.n_gears


def _driver_params(scenario: LapScenario) -> DriverParams:
    """The driver's parameters: its defaults (:func:`driver_params_for`) with the scenario's."""
    return config.apply_overrides(driver_params_for(scenario.driver), scenario.driver_params,
                                  source="scenario.driver_params")


_LINE_CACHE: dict = {}


def make_line(track, line: str):
    """The line the driver follows: ``centreline`` or ``racing``
    (:func:`lmp2drake.track.racing_line.racing_line`), cached per process by track content
    (the QP takes 1-3 s for Zwartkops, about 9 s for Kyalami)."""
    key = (_track_key(track), str(line).strip().lower())
    if key not in _LINE_CACHE:
        if len(_LINE_CACHE) >= _ROAD_CACHE_SIZE:
            _LINE_CACHE.pop(next(iter(_LINE_CACHE)))
        _LINE_CACHE[key] = driving_line(track, line)
    return _LINE_CACHE[key]


# Lap diagrams kept per thread (a diagram and its context serve one run at a time): one per
# car structure; a study or a diagnosis uses one or two.
_DIAGRAM_CACHE_SIZE = 2
_DIAGRAMS = threading.local()


def _diagram_cache() -> dict:
    cache = getattr(_DIAGRAMS, "cache", None)
    if cache is None:
        cache = _DIAGRAMS.cache = {}
    return cache


def clear_diagram_cache() -> None:
    """Forget this thread's cached lap diagrams (the next run builds afresh)."""
    _diagram_cache().clear()


def lap_diagram_key(vehicle: VehicleModel, scenario: LapScenario) -> tuple:
    """What a lap diagram's structure depends on: the settable SDF text (car geometry, masses,
    inertias, tyre size), the gearbox's and the driver's update periods (s)."""
    tyres = vehicle.tyres
    sdf = vehicle.sdf(tyres.radius_m, getattr(tyres, "width_m", 0.3), settable=True)
    return (hashlib.sha1(sdf.encode()).hexdigest(), vehicle.car.powertrain.shift_update_period_s,
            _driver_params(scenario).update_period_s)


def _build_lap_diagram(vehicle: VehicleModel, lap: _Lap, scenario: LapScenario,
                       meshcat) -> _LapDiagram:
    """The lap diagram for this run: the cached one of its structure, re-bound and reset
    (``reused`` set), or a new one (cached unless ``meshcat`` records the run)."""
    reused = False
    if meshcat is not None:
        built = _new_lap_diagram(vehicle, lap, scenario, meshcat)
    else:
        cache = _diagram_cache()
        key = lap_diagram_key(vehicle, scenario)
        built = cache.get(key)
        if built is None:
            built = _new_lap_diagram(vehicle, lap, scenario, None)
            if len(cache) >= _DIAGRAM_CACHE_SIZE:
                cache.pop(next(iter(cache)))
            cache[key] = built
        else:
            _rebind_lap_diagram(built, vehicle, lap, scenario)
            renew_integrator(built.simulator)
            reused = True
    built.reused = reused
    _reset_lap_diagram(built)
    return built


def _car_components(vehicle: VehicleModel, lap: _Lap) -> dict:
    """The keywords of make_car_diagram / rebind_car_diagram for this run's car and road."""
    car, env = vehicle.car, vehicle.car.environment
    return dict(road=lap.road, aero=car.aero, brakes=car.brakes, powertrain=car.powertrain,
                wind_speed_mps=env.wind_speed_mps, wind_from_deg=env.wind_from_deg)


def _rebind_lap_diagram(built: _LapDiagram, vehicle: VehicleModel, lap: _Lap,
                        scenario: LapScenario) -> None:
    built.car = rebind_car_diagram(built.car, vehicle, **_car_components(vehicle, lap))
    built.driver.rebind(built.car.model, lap.line, lap.profile, params=_driver_params(scenario),
                        powertrain=vehicle.car.powertrain,
                        rolling_radius_m=vehicle.rolling_radius_m)


def _reset_lap_diagram(built: _LapDiagram) -> None:
    """Context back to its defaults at t = 0 with this set-up's parameters, logs empty (the
    state is set by :func:`_set_initial_state`; the Simulator is initialised by the run)."""
    root = built.simulator.get_mutable_context()
    root.SetTime(0.0)
    built.diagram.SetDefaultContext(root)
    for sink in built.sinks.values():
        sink.FindMutableLog(root).Clear()
    set_car_parameters(root, built.car)


def _new_lap_diagram(vehicle: VehicleModel, lap: _Lap, scenario: LapScenario,
                     meshcat) -> _LapDiagram:
    car = vehicle.car
    builder = DiagramBuilder()
    cd = make_car_diagram(vehicle, builder=builder, connect_command=False, settable=True,
                          **_car_components(vehicle, lap))
    plant = cd.model.plant
    params = _driver_params(scenario)
    drv = builder.AddSystem(PreviewDriver(cd.model, lap.line, lap.profile, params=params,
                                          powertrain=car.powertrain,
                                          rolling_radius_m=vehicle.rolling_radius_m))
    builder.Connect(plant.get_state_output_port(), drv.get_plant_state_input_port())
    builder.Connect(drv.get_command_output_port(), cd.command_input)
    period = 1.0 / LOG_RATE_HZ
    # Only C++ ports are logged during the run (state ports); wheel data and engine speed are
    # computed from the logged states afterwards by the same kernel (logging the Python ports
    # at 100 Hz cost a fifth of the run).
    sinks = {
        "state": LogVectorOutput(plant.get_state_output_port(), builder, period),
        "command": LogVectorOutput(drv.get_command_output_port(), builder, period),
        "gearbox": LogVectorOutput(cd.powertrain.get_gearbox_state_output_port(), builder, period),
    }
    vis = None
    if meshcat is not None:
        vis = add_visualizer(builder, cd.model.scene_graph, meshcat)
        tr = lap.track
        draw_track(meshcat, tr, lap.road)
        set_chase_camera(meshcat, float(tr.x[0]), float(tr.y[0]),
                         float(lap.road.height(float(tr.x[0]), float(tr.y[0]))), float(tr.heading[0]))
    diagram = builder.Build()
    diagram.set_name(f"{car.name}_lap")
    sim = make_simulator(diagram, accuracy=LAP_ACCURACY,
                         max_step_s=LAP_MAX_STEP_PERIODS * drv.params.update_period_s)
    return _LapDiagram(diagram, sim, cd, drv, sinks, vis)


def _set_initial_state(built: _LapDiagram, vehicle: VehicleModel, lap: _Lap,
                       scenario: LapScenario) -> None:
    """Static ride on the road at the start (:class:`_Start`) of the driven line, rolling at its
    speed and gear (a racing line starts where it crosses the centreline's start normal)."""
    root = built.simulator.get_mutable_context()
    model = built.car.model
    pc = model.plant.GetMyMutableContextFromRoot(root)
    tr, st = lap.line, lap.start
    if st.s_m == 0.0:          # the line start of the fixed-duration runs, level, as always
        x0, y0, yaw0, grade0 = float(tr.x[0]), float(tr.y[0]), float(tr.heading[0]), 0.0
    else:                      # the flying start: pitched with the road (Kyalami: 3 %)
        p = tr.interp(st.s_m)
        x0, y0, yaw0, grade0 = float(p.x), float(p.y), float(p.heading), float(p.grade)
    tyre = vehicle.front_tyre
    set_static_state(pc, model, tyre_stiffness_N_per_m=tyre.vertical_stiffness_N_per_m,
                     tyre_radius_m=tyre.unloaded_radius_m, x_m=x0, y_m=y0,
                     yaw_rad=yaw0, z_road_m=float(lap.road.height(x0, y0)),
                     speed_mps=st.speed_mps, rolling_radius_m=vehicle.rolling_radius_m,
                     grade=grade0)
    pt = built.car.powertrain
    pt.SetGear(pt.GetMyMutableContextFromRoot(root), st.gear)
    drv = built.driver
    drv.set_initial_state(drv.GetMyMutableContextFromRoot(root), s_m=st.s_m, gear=st.gear)


class _LapCounter:
    """Distance (m) covered along the track since the start, from the projected s at each
    check; ``done`` once past the line for the last time (+ :data:`LINE_OVERRUN_M`)."""

    def __init__(self, track, start: _Start):
        self.length = track.length
        self.s_prev = start.track_s_m
        self.distance_m = 0.0
        self.to_line_m = (self.length - start.track_s_m) % self.length
        self.goal_m = self.to_line_m + start.laps * self.length + LINE_OVERRUN_M

    def update(self, s_m: float) -> bool:
        L = self.length
        self.distance_m += (s_m - self.s_prev + L / 2) % L - L / 2
        self.s_prev = s_m
        return self.distance_m >= self.goal_m

    def past_line_m(self) -> float:
        """Distance (m) past the first line crossing (0 before it)."""
        return max(self.distance_m - self.to_line_m, 0.0)


def _integrate(built: _LapDiagram, lap: _Lap, progress,
               wall_limit: float) -> tuple[Failure | None, float]:
    """Advance in :data:`CHECK_PERIOD_S` steps, checking for failures (and, for a lap run,
    counting the laps); (failure, wall s).

    A simulator monitor, called after every integration step, ends the run when the wall
    clock passes ``wall_limit`` s: a stalled integrator (steps shrinking to nothing inside one
    ``AdvanceTo``) then stops as a classified ``timeout`` instead of hanging."""
    track, duration_s = lap.track, lap.start.time_limit_s
    counter = _LapCounter(track, lap.start) if lap.start.laps is not None else None
    sim = built.simulator
    model = built.car.model
    plant = model.plant
    pc = plant.GetMyContextFromRoot(sim.get_context())
    if built.visualizer is not None:
        start_recording(built.visualizer)
    failure = None
    # The run allocates no long-lived Python objects; the cyclic collector's passes over the
    # interpreter's objects cost ~3 % of the run (perf), so it is paused for the run.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    t0 = time.perf_counter()
    deadline = t0 + wall_limit

    ok = EventStatus.Succeeded()      # made once: the monitor runs after every step

    def monitor(context):
        if time.perf_counter() > deadline:
            return EventStatus.ReachedTermination(None, "wall limit")
        return ok

    sim.set_monitor(monitor)
    t = 0.0
    try:
        sim.Initialize()
        while t < duration_s - 1e-9:
            t = min(t + CHECK_PERIOD_S, duration_s)
            sim.AdvanceTo(t)
            if time.perf_counter() > deadline:
                now = sim.get_context().get_time()
                failure = Failure("timeout", now, float("nan"),
                                  f"wall limit {wall_limit:.0f} s reached at t={now:.3g} s "
                                  f"of {duration_s:g} s simulated")
                break
            x = plant.GetPositionsAndVelocities(pc)
            if not np.all(np.isfinite(x)):
                failure = Failure("non_finite", t, float("nan"), "state is not finite")
                break
            failure = _check(track, x, model, t)
            if progress is not None:
                progress(t)
            if failure is not None:
                break
            if counter is not None and _count(counter, track, x, model):
                counter = None       # all laps done
                break
        if counter is not None and failure is None:
            failure = Failure("incomplete", t, counter.past_line_m(),
                              f"{lap.start.laps} lap(s) not completed within the {duration_s:.1f} s "
                              f"limit ({LAP_TIME_LIMIT_FACTOR:g} x the driver's QSS time)")
    except RuntimeError as exc:
        failure = Failure("solver", sim.get_context().get_time(), float("nan"),
                          " ".join(str(exc).split())[:300])
    finally:
        sim.clear_monitor()      # the closure holds the deadline only; drop it with the run
        if gc_was_enabled:
            gc.enable()
    return failure, time.perf_counter() - t0


def _count(counter: _LapCounter, track, x, model) -> bool:
    _, px, py = _yaw_and_pos(x, model)
    return counter.update(track.project(px, py)[0])


def _result(built: _LapDiagram, vehicle: VehicleModel, lap: _Lap, scenario: LapScenario,
            failure: Failure | None, wall: float) -> SimResult:
    sim = built.simulator
    integ = sim.get_integrator()
    stats = {"steps": integ.get_num_steps_taken(),
             "derivative_evaluations": integ.get_num_derivative_evaluations()}
    log = build_log(built.sinks, sim.get_context(), built.car.model, lap.track, lap.road,
                    built.driver, built.car.forces)
    if failure is not None and not math.isfinite(failure.distance_m) and len(log):
        failure.distance_m = float(log["distance_m"].iloc[-1])
    meta = {"car": vehicle.name, "track": getattr(lap.track, "name", ""), "seed": scenario.seed,
            "duration_s": scenario.duration_s, "driver": scenario.driver,
            "road": lap.road_label, "elevation": lap.elevation, "line": scenario.line,
            "yaw_feedback_s": built.driver.params.yaw_damping_s}
    if lap.start.laps is not None:
        meta |= {"laps": lap.start.laps, "start_s_m": lap.start.s_m,
                 "start_speed_mps": lap.start.speed_mps, "start_gear": lap.start.gear,
                 "time_limit_s": lap.start.time_limit_s,
                 "qss_driver_lap_time_s": lap.start.qss_lap_time_s}
    status = "ok" if failure is None else failure.reason
    log.attrs.update(meta | {"status": status})
    result = SimResult(log=log, status=status, failure=failure, wall_s=wall,
                       sim_time_s=float(sim.get_context().get_time()),
                       meta=meta | {"integrator_stats": stats})
    if built.visualizer is not None:
        result.meta["visualizer"] = built.visualizer
    return result


def driver_limits(scenario: LapScenario) -> DriverLimits:
    """The driver's limit fractions: the named driver's with ``scenario.driver_limits``."""
    lim = _limits(scenario.driver)
    if scenario.driver_limits:
        lim = config.apply_overrides(lim, scenario.driver_limits, source="scenario.driver_limits")
        lim.validate("scenario.driver_limits")
    return lim


def _limits(driver: str) -> DriverLimits:
    key = driver.strip().lower()
    if key == "validation":
        return VALIDATION
    if key == "doe":
        return DOE
    raise InputError(f"--driver {driver!r}: expected validation or doe")


def _yaw_and_pos(x, model):
    q0 = model.chassis_q0
    R = rotation_from_unit_quaternion(x[q0], x[q0 + 1], x[q0 + 2], x[q0 + 3])
    yaw = math.atan2(R[3], R[0])  # heading of the chassis x axis: atan2(R_WB[1,0], R_WB[0,0])
    return yaw, float(x[q0 + 4]), float(x[q0 + 5])


def _check(track, x, model, t) -> Failure | None:
    """Off-track or spin at the current state, else None."""
    yaw, px, py = _yaw_and_pos(x, model)
    s, n = track.project(px, py)
    p = track.interp(s)
    half = p.width_left if n > 0 else p.width_right
    if abs(n) > half + OFF_TRACK_MARGIN_M:
        return Failure("off_track", t, float(s), f"lateral offset {n:+.1f} m, half width {half:.1f} m")
    err = (yaw - p.heading + math.pi) % (2 * math.pi) - math.pi
    if abs(math.degrees(err)) > SPIN_YAW_ERROR_DEG:
        return Failure("spin", t, float(s), f"heading error {math.degrees(err):+.0f} deg")
    return None


def build_log(logs, root, model, track, road, drv, forces) -> pd.DataFrame:
    """The 100 Hz log from the sinks: derived channels computed from the logged state."""
    st = logs["state"].FindLog(root)
    # Copies: the logs live in the context, which the next run of a cached diagram clears.
    t = np.array(st.sample_times())
    if t.size == 0:
        return pd.DataFrame({k: [] for k in CHANNELS})
    X = np.array(st.data())
    C = np.array(logs["command"].FindLog(root).data())
    gear = np.array(logs["gearbox"].FindLog(root).data()[0])
    q0, v0 = model.chassis_q0, model.chassis_v0
    R = rotation_from_quaternion_arrays(X[q0], X[q0 + 1], X[q0 + 2], X[q0 + 3])
    # R_WB columns (body x, y, z in W).
    bx = np.array([R[0], R[3], R[6]])
    by = np.array([R[1], R[4], R[7]])
    bz = np.array([R[2], R[5], R[8]])
    p = X[q0 + 4:q0 + 7]
    w = X[v0:v0 + 3]
    v_cg, ax, ay, az = _accelerometer(model, t, bx, by, bz, w, X[v0 + 3:v0 + 6])
    s_arr, n_arr, dist = _track_coordinates(track, p)
    # Pitch (+ nose up) and roll (+ right side down), relative to the road grade under the car.
    pitch_world = np.arcsin(np.clip(bx[2], -1, 1))         # nose-up positive
    grade = np.interp(np.mod(s_arr, track.length), track.s, track.grade, period=track.length)
    rides = _ride_heights(model, road, p, bx, bz)
    W, rpm = forces.log_channels(X, C, gear)
    data = {
        "time_s": t, "distance_m": dist, "lateral_offset_m": n_arr,
        "x_m": p[0], "y_m": p[1], "z_m": p[2], "yaw_rad": np.arctan2(bx[1], bx[0]),
        "speed_mps": np.hypot(v_cg[0], v_cg[1]),
        "ax_mps2": ax, "ay_mps2": ay, "az_mps2": az,
        "yaw_rate_radps": np.sum(w * bz, axis=0),
        "steering_wheel_angle_rad": C[0] * drv.params.steering_ratio,
        "road_wheel_angle_rad": C[0], "throttle": C[1], "brake": C[3], "gear": gear,
        "engine_rpm": rpm,
        "pitch_rad": pitch_world - np.arctan(grade), "roll_rad": np.arctan2(by[2], bz[2]),
        "ride_height_front_m": rides[0], "ride_height_rear_m": rides[1],
    }
    data.update(_wheel_channels(W))
    return pd.DataFrame(data)


def _accelerometer(model, t, bx, by, bz, w, v):
    """CoG velocity (m/s, W) and what an accelerometer at the CoG reads (a - g, body axes, m/s^2)."""
    r_cg = np.array([-model.car.chassis.cog_behind_front_axle_m, 0.0, model.car.chassis.cog_height_m])
    r_W = bx * r_cg[0] + by * r_cg[1] + bz * r_cg[2]
    v_cg = v + np.cross(w.T, r_W.T).T
    a_cg = np.gradient(v_cg, t, axis=1) if t.size > 1 else np.zeros_like(v_cg)
    f = a_cg - np.array([[0.0], [0.0], [-GRAVITY]])
    return v_cg, np.sum(f * bx, axis=0), np.sum(f * by, axis=0), np.sum(f * bz, axis=0)


def _track_coordinates(track, p):
    """(s along the track, n to the left, distance unwrapped over laps) of positions ``p`` (m, W)."""
    if hasattr(track, "project_path"):
        s_arr, n_arr = track.project_path(p[0], p[1])
    else:
        s_list, n_list = [], []
        hint = None
        for k in range(p.shape[1]):
            s_k, n_k = track.project(float(p[0, k]), float(p[1, k]), hint)
            hint = s_k
            s_list.append(s_k)
            n_list.append(n_k)
        s_arr, n_arr = np.asarray(s_list), np.asarray(n_list)
    L = track.length
    ds = (np.diff(s_arr) + L / 2) % L - L / 2
    return s_arr, n_arr, np.concatenate([[0.0], np.cumsum(ds)]) + s_arr[0]


def _ride_heights(model, road, p, bx, bz):
    """Height (m) of the floor reference (FLOOR_REF_Z_M in V) above the road at each axle."""
    rides = []
    for x_ref in (0.0, -model.setup.wheelbase_m):
        pr = p + bx * x_ref + bz * FLOOR_REF_Z_M
        if hasattr(road, "height_each"):
            zr = road.height_each(pr[0], pr[1])
        else:
            zr = np.array([road.height(float(a), float(b)) for a, b in zip(pr[0], pr[1])])
        rides.append(pr[2] - zr)
    return rides


def _wheel_channels(W) -> dict:
    """Tyre loads (N), slip angles (rad) and slip ratios of the four wheels at each sample,
    from the wheel data ``W`` of ``CarForces.log_channels`` (kinematics and tyres only)."""
    data = {}
    for i, c in enumerate(("fl", "fr", "rl", "rr")):
        data[f"fz_{c}_N"] = W[5 * i]
        data[f"alpha_{c}_rad"] = W[5 * i + 1]
        data[f"kappa_{c}"] = W[5 * i + 2]
    return data
