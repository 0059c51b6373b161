"""Diagram assembly: the one place where the car plant and its force systems are wired.

``make_car_diagram`` builds plant + SceneGraph + the fused :class:`CarForces` system, with a
command source (constant, or a driver system supplied by the caller), and returns handles.
``set_static_state`` puts the car at rest (or rolling straight) on the road at its static
ride height.

Without a powertrain the command (4) is CarForces' own:
``[steer_rad, drive_torque_rl_Nm, drive_torque_rr_Nm, brake_cmd]``. With
``powertrain=PowertrainParams(...)`` the powertrain is folded into :class:`CarForces` and the
command becomes the DRIVER command ``[steer_rad, throttle 0..1, gear_request, brake_cmd]``
(``CarDiagram.command_input`` is the port a caller's driver connects to when
``connect_command=False``; ``CarDiagram.powertrain`` is the CarForces system, with
``SetGear`` and the ``engine_rpm`` / ``gear`` outputs).

Reflected engine inertia (``powertrain.reflected_inertia_kg_m2``) is NOT added to the rear
spin inertia: it depends on the gear (0.12 kg m^2 x (3.5/ratio)^2 = 12.7 kg m^2 in 1st,
1.6 kg m^2 in 6th, both wheels together) while the plant's inertias are fixed at
``Finalize``. It changes only transients (acceleration in low gears, by up to ~6% of the
car's translational inertia in 1st), not steady-state force balances; see
docs/assumptions.d/integration.md.

**Re-use.** With ``settable=True`` the plant is the settable plant of
:mod:`lmp2drake.vehicle.plant` (springs in :class:`CarForces`, ARB stiffness in the context):
:func:`rebind_car_diagram` then points a built diagram at another set-up of the same car
structure (springs, dampers, third elements, ARBs, tyres, aero, brakes, powertrain numbers,
road) without building anything, and :func:`set_car_parameters` writes the set-up's context
parameters. A lap diagram is built once per worker this way (:mod:`lmp2drake.lap.simulate`).
"""
from __future__ import annotations

import dataclasses
import math

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

from lmp2drake.vehicle.forces.system import CarForces, SteeringServo, connect_car_forces
from lmp2drake.vehicle.model import VehicleModel, static_pose
from lmp2drake.vehicle.plant import CarModel, add_car, set_plant_parameters, with_setup


@dataclass
class CarDiagram:
    diagram: object
    model: CarModel
    forces: CarForces
    command_source: object | None
    powertrain: object | None = None
    command_input: object | None = None   # the port the (driver) command feeds
    damper_strokes: object | None = None  # the Integrator holding the six damper strokes
    structure: str | None = None          # settable plants: the SDF text (no set-up numbers)

    @property
    def plant(self):
        return self.model.plant


def make_car_diagram(vehicle: VehicleModel, *, road, tyres=None, command=None, aero=None, brakes=None,
                     powertrain=None, wind_speed_mps: float = 0.0, wind_from_deg: float = 0.0,
                     rolling_resistance: float | None = None,
                     steering: SteeringServo | None = None, builder: DiagramBuilder | None = None,
                     connect_command: bool = True, settable: bool = False) -> CarDiagram:
    """Plant + SceneGraph + CarForces for ``vehicle``. ``command`` is a constant 4-vector.

    ``tyres``: the four-tyre set the forces evaluate (default the vehicle's own
    ``vehicle.tyres``; the rig passes a linear vertical spring).

    ``aero`` (:class:`~lmp2drake.vehicle.aero.AeroParams`), ``brakes``
    (:class:`~lmp2drake.vehicle.brakes.BrakeParams`), wind and ``rolling_resistance`` go to
    :class:`CarForces`; ``powertrain`` (:class:`~lmp2drake.vehicle.powertrain.PowertrainParams`)
    changes the command's meaning, see the module docstring. ``settable``: the re-usable
    diagram of the module docstring (its contexts need :func:`set_car_parameters`).
    """
    builder = builder or DiagramBuilder()
    tyres = vehicle.tyres if tyres is None else tyres
    car = vehicle.car
    size = (tyres.radius_m, getattr(tyres, "width_m", 0.3))
    model = add_car(builder, vehicle, tyre_radius_m=size[0], tyre_width_m=size[1],
                    settable=settable)
    structure = vehicle.sdf(*size, settable=True) if settable else None
    forces = builder.AddSystem(CarForces(
        model, road, tyres, aero=aero, brakes=brakes, powertrain=powertrain,
        wind_speed_mps=wind_speed_mps, wind_from_deg=wind_from_deg,
        rolling_resistance=rolling_resistance, steering=steering))
    plant = model.plant
    damper_strokes = connect_car_forces(builder, forces, plant)
    pt = forces if powertrain is not None else None
    command_input = forces.get_command_input_port()
    source = None
    if connect_command:
        source = builder.AddSystem(ConstantVectorSource(
            np.zeros(4) if command is None else np.asarray(command, float)))
        source.set_name("command")
        builder.Connect(source.get_output_port(), command_input)
        diagram = builder.Build()
        diagram.set_name(f"{car.name}_diagram")
        return CarDiagram(diagram, model, forces, source, pt, command_input, damper_strokes,
                          structure)
    return CarDiagram(None, model, forces, None, pt, command_input, damper_strokes, structure)


def rebind_car_diagram(cd: CarDiagram, vehicle: VehicleModel, *, road, tyres=None, aero=None,
                       brakes=None, powertrain=None, wind_speed_mps: float = 0.0,
                       wind_from_deg: float = 0.0, rolling_resistance: float | None = None,
                       steering: SteeringServo | None = None) -> CarDiagram:
    """``cd`` (built with ``settable=True``) pointed at ``vehicle`` and these components
    (the keywords of :func:`make_car_diagram`): its :class:`CarForces` re-packed, its
    :class:`CarModel` describing the new car. The diagram is the same object; its contexts
    need :func:`set_car_parameters` again. Raises ``ValueError`` when ``vehicle``'s structure
    (its settable SDF: geometry, masses, inertias, tyre size) or the components' presence
    differ from what ``cd`` was built with."""
    if cd.structure is None:
        raise ValueError("rebind_car_diagram: the diagram was not built with settable=True")
    tyres = vehicle.tyres if tyres is None else tyres
    if vehicle.sdf(tyres.radius_m, getattr(tyres, "width_m", 0.3), settable=True) != cd.structure:
        raise ValueError(f"rebind_car_diagram: car {vehicle.name!r} has another structure "
                         "(geometry, masses, inertias or tyre size) than the built diagram")
    model = with_setup(cd.model, vehicle.car, vehicle.setup)
    cd.forces.rebind(model, road, tyres, aero=aero, brakes=brakes, powertrain=powertrain,
                     wind_speed_mps=wind_speed_mps, wind_from_deg=wind_from_deg,
                     rolling_resistance=rolling_resistance, steering=steering)
    return dataclasses.replace(cd, model=model)


def set_car_parameters(root_context, cd: CarDiagram) -> None:
    """Write ``cd``'s set-up numbers that live in the context (the settable plant's ARB
    stiffness, :func:`lmp2drake.vehicle.plant.set_plant_parameters`) into ``root_context``."""
    plant = cd.model.plant
    set_plant_parameters(plant.GetMyMutableContextFromRoot(root_context), cd.model)


def set_static_state(plant_context, model: CarModel, *, tyre_stiffness_N_per_m: float,
                     tyre_radius_m: float, x_m: float = 0.0, y_m: float = 0.0, yaw_rad: float = 0.0,
                     z_road_m: float = 0.0, speed_mps: float = 0.0, rolling_radius_m=None,
                     grade: float = 0.0) -> None:
    """Static ride height, optionally rolling straight ahead at ``speed_mps``; on a road of
    ``grade`` (dz/ds, + uphill) the car is pitched with the road about the V origin."""
    plant = model.plant
    p_z, theta = static_pose(model.setup, tyre_stiffness_N_per_m, tyre_radius_m, z_road_m)
    if grade != 0.0:
        theta -= math.atan(grade)     # +y rotation is nose down; uphill is nose up
    R = RotationMatrix.MakeZRotation(yaw_rad) @ RotationMatrix.MakeYRotation(theta)
    plant.SetFreeBodyPose(plant_context, model.chassis, RigidTransform(R, [x_m, y_m, p_z]))
    v = np.zeros(plant.num_velocities())
    v_W = R.multiply(np.array([speed_mps, 0.0, 0.0]))
    c0 = model.chassis_v0 - model.nq
    v[c0 + 3:c0 + 6] = v_W
    re = rolling_radius_m or tyre_radius_m
    for iv in model.spin_v:
        v[iv - model.nq] = speed_mps / re
    plant.SetVelocities(plant_context, v)


def make_simulator(diagram, *, integrator: str = "runge_kutta3", max_step_s: float = 0.02,
                   accuracy: float = 1e-3, fixed_step: bool = False):
    """A Simulator with an explicit integrator (see docs/performance.md): error-controlled to
    ``accuracy`` with steps up to ``max_step_s`` (s), or, with ``fixed_step``, every step
    exactly ``max_step_s`` (shortened only to land on a discrete event)."""
    sim = Simulator(diagram)
    _set_integrator(sim, integrator, max_step_s, accuracy, fixed_step)
    return sim


def _set_integrator(sim, integrator: str, max_step_s: float, accuracy: float,
                    fixed_step: bool) -> None:
    ResetIntegratorFromFlags(sim, integrator, max_step_s)
    integ = sim.get_mutable_integrator()
    if fixed_step:
        if not integ.get_fixed_step_mode():   # integrators without error control always are
            integ.set_fixed_step_mode(True)
    elif integ.get_fixed_step_mode():
        raise ValueError(f"make_simulator: integrator {integrator!r} has no error control; "
                         "expected fixed_step=True")
    else:
        integ.set_target_accuracy(accuracy)


# Simulator flag names of the integrators, by class-name prefix (pybind names carry "_[float]")
_INTEGRATOR_FLAGS = {"RungeKutta2": "runge_kutta2", "RungeKutta3": "runge_kutta3",
                     "RungeKutta5": "runge_kutta5", "BogackiShampine3": "bogacki_shampine3",
                     "SemiExplicitEuler": "semi_explicit_euler", "ExplicitEuler": "explicit_euler",
                     "ImplicitEuler": "implicit_euler",
                     "VelocityImplicitEuler": "velocity_implicit_euler"}


def _integrator_name(integ) -> str:
    cls = type(integ).__name__
    for prefix in sorted(_INTEGRATOR_FLAGS, key=len, reverse=True):
        if cls.startswith(prefix + "Integrator"):
            return _INTEGRATOR_FLAGS[prefix]
    raise ValueError(f"renew_integrator: no flag name known for {cls}; pass integrator=")


def renew_integrator(sim, *, integrator: str | None = None) -> None:
    """Give ``sim`` a fresh integrator of the same kind (or ``integrator``) with the current
    one's maximum step, target accuracy and fixed-step mode. An error-controlled integrator
    keeps its step-size history through ``Simulator.Initialize()``, so a re-used Simulator
    repeats a fresh one's steps only with a fresh integrator (measured: 465 instead of 466
    steps in the first second of a lap)."""
    old = sim.get_integrator()
    fixed = old.get_fixed_step_mode()
    name = integrator or _integrator_name(old)
    _set_integrator(sim, name, old.get_maximum_step_size(),
                    1e-3 if fixed else old.get_target_accuracy(), fixed)
