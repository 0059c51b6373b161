"""The fused car force system: tyres, suspension elements, steering servo, and (optionally)
aero, powertrain and brakes, in one ``LeafSystem`` that writes the plant's
applied-generalized-force input.

Why one system: each Python callback costs about 13 us of overhead and reading body poses
through abstract ports about 21 us (``../shared/docs/drake-notes.md``). This system reads the
plant state vector once, computes the wheel kinematics by hand in plain floats, and maps
every force to generalised forces itself (``tau = J^T F`` for the serial chain chassis ->
travel -> steer -> spin), so nothing abstract crosses a port.

Generalised coordinates (see :class:`lmp2drake.vehicle.plant.CarModel`): chassis ``q = [quat R_WB,
p_WBo]``, ``v = [w_WB_W, v_WBo_W]``; per corner travel q (m along the inclined axis a_V),
front steer (rad about chassis z), spin (rad about the wheel axis, chassis y when unsteered).

Optional components (constructor keywords; each calls the plain function of its module, so
no formula is written twice):

- ``aero: AeroParams`` -- :func:`lmp2drake.vehicle.aero.aero_wrench` with the chassis velocity
  relative to the air (chassis-origin velocity in W minus the optional wind
  ``wind_speed_mps`` / ``wind_from_deg``, see :func:`lmp2drake.vehicle.aero.relative_air_velocity`,
  rotated into V) and the pitch of the chassis frame V RELATIVE TO THE WORLD horizontal
  (``alpha_p = -degrees(pitch_y)``, nose up +, with ``pitch_y = asin(-R_WB[2,0])``; on the
  flat road this is the pitch relative to the road; a road-slope correction is not made).
  The wrench acts about the aero reference point ``(cop_reference_x_m, 0, cop_reference_z_m)``
  of V; it is shifted to Bo and mapped to the floating joint (torque about Bo in W, force in W).
- ``brakes: BrakeParams`` -- :func:`lmp2drake.vehicle.brakes.brake_torques` from ``command[3]``
  (0..1) and the spin-joint rates, applied on the spin joints (tanh-regularised: no chatter
  at standstill).
- ``rolling_resistance: float`` (default: the tyre set's ``rolling_resistance_coeff``, 0.012
  for :class:`~lmp2drake.tyres.sets.PacejkaTyreSet`, 0 for
  :class:`~lmp2drake.tyres.sets.LinearVerticalTyre`; see
  docs/assumptions.d/integration.md) -- a moment ``-c_rr Fz r_e tanh(omega / 1 rad/s)`` on
  each spin joint (``omega`` = spin-joint rate).

- ``powertrain: PowertrainParams`` -- the engine, sequential gearbox and differential
  folded in (it saves a Python system, a selector and two multiplexers per derivative
  evaluation, about 12 us; docs/performance.md): the drive torque is
  :func:`lmp2drake.vehicle.powertrain.wheel_drive_torque` split by
  :func:`~lmp2drake.vehicle.powertrain.differential_split`; the gear and the shift's drive cut are
  discrete state updated by :func:`~lmp2drake.vehicle.powertrain.gearbox_update` every
  ``shift_update_period_s``. :class:`lmp2drake.vehicle.powertrain.PowertrainSystem` is the same
  model as a system of its own.

Dampers are Maxwell elements (see :mod:`lmp2drake.vehicle.suspension`) with six strokes
``[d_fl, d_fr, d_rl, d_rr, d3_front, d3_rear]``, the corner damper strokes (m, shaft axis)
and the third-damper strokes (m, heave coordinate). The strokes are NOT state of this
system: they are the continuous state of a C++ ``Integrator(6)`` that
:func:`connect_car_forces` wires beside it, fed with the stroke rates from the fused
``forces_and_damper_rates`` output. That leaves one Python callback per derivative
evaluation instead of two (an output and ``DoCalcTimeDerivatives``), ~5 us of the ~40 us of
an evaluation (docs/performance.md). The steering servo cancels the tyre
torque about the steer axis and holds the commanded angle with a PD law (an ideal steering
actuator; the aligning moment is still logged through ``wheel_data``).

The physics runs in the compiled kernel :mod:`lmp2drake.vehicle.forces.kernel` (performance
code behind a bench and a golden test); this module packs the car's constants into the arrays
it reads (layout: :mod:`lmp2drake.vehicle.forces.layout`) and wraps it as a system. The tyre
kinematics of one corner live in :func:`~lmp2drake.vehicle.forces.kernel.corner_kernel`
(plain-Python entry point :func:`corner_tyre`), shared with
:class:`lmp2drake.vehicle.forces.tyre_system.TyreSystem` (which outputs spatial forces instead).

The ports are listed in the :class:`CarForces` docstring.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

# Event results made once: the gear update returns one at 100 Hz (a fresh object costs a
# pybind construction each time; the Simulator copies the value).
_SUCCEEDED = EventStatus.Succeeded()
_DID_NOTHING = EventStatus.DidNothing()
from pydrake.systems.primitives import Demultiplexer, Integrator

from lmp2drake.core.errors import InputError
from lmp2drake.track.road import R_EXT, R_EXT_STRIDE, R_KIND, R_SIZE, ROAD_EXTERNAL
from lmp2drake.tyres.sets import LinearVerticalTyre, MFTyreSet, PacejkaTyreSet
from lmp2drake.vehicle.aero import AERO_SIZE, AeroParams, aero_array
from lmp2drake.vehicle.brakes import BRAKE_SIZE, BrakeParams, brake_array
from lmp2drake.vehicle.forces.kernel import (
    aero_generalized_k,
    car_forces_kernel,
    contact_xy_kernel,
    corner_kernel,
    damper_rates_kernel,
    forces_and_rates_kernel,
    log_channels_kernel,
)
from lmp2drake.vehicle.forces.layout import (
    AERO_GEN_SIZE,
    AERO_INFO_SIZE,
    AX_AZ,
    AX_C3,
    AX_IL,
    AX_IR,
    AX_K3,
    AX_KM3,
    AX_SIZE,
    C_A,
    C_AX,
    C_AZ,
    C_B,
    C_C,
    C_CPOLY,
    C_HASINV,
    C_IQ,
    C_ISPIN,
    C_IV,
    C_KM,
    C_KS,
    C_MF,
    C_MF_MIRROR,
    C_MUX,
    C_MUY,
    C_NDT,
    C_QREF,
    C_RATIO,
    C_SIDE,
    C_SIZE,
    C_SQ,
    C_SV,
    C_TPOLY,
    C_WC,
    CMD_GEAR_REQUEST,
    CMD_SIZE,
    CMD_THROTTLE,
    DT_FORCE,
    DT_RATE,
    DT_SIZE,
    G_AERO,
    G_AX,
    G_BRK,
    G_C,
    G_C0,
    G_CRR,
    G_HAS_AERO,
    G_HAS_BRK,
    G_HAS_PT,
    G_INV3K,
    G_K,
    G_KD,
    G_KP,
    G_NQ,
    G_NV,
    G_PT,
    G_R0,
    G_TYRE,
    G_VMIN,
    G_WD,
    G_WS,
    I_FL,
    I_FR,
    I_RL,
    I_RR,
    K_P,
    MF_SIZE,
    K_R,
    N_CORNERS,
    N_STROKES,
    P_AERO,
    P_BRAKE,
    P_DAMPER,
    P_DRIVE,
    P_ROLL,
    TYRE_MF,
    TYRE_PAC89,
    TYRE_VERTICAL_ONLY,
    WHEEL_DATA_FIELDS,
    WHEEL_DATA_SIZE,
    X_QUAT,
    out_size,
)
from lmp2drake.vehicle.plant import CarModel, sdf_number
from lmp2drake.vehicle.powertrain import (
    PowertrainParams,
    differential_split,
    engine_rpm,
    gearbox_update,
    powertrain_array,
    wheel_drive_torque,
)

__all__ = ["CarForces", "CornerConstants", "SteeringServo", "WHEEL_DATA_FIELDS", "connect_car_forces",
           "corner_row", "corner_tyre", "fill_external_road", "flatten_corners", "road_arrays",
           "tyre_globals", "tyre_props"]


@dataclass
class SteeringServo:
    """PD servo that holds the steer joints at the commanded road-wheel angle.

    The tyre torque about the steer axis is cancelled (feed-forward), so the gains only set
    the servo's own response: about 32 Hz, damping ratio 0.75, with the wheel's diametral
    inertia (0.5 kg m^2).
    """

    kp_Nm_per_rad: float = 2.0e4
    kd_Nms_per_rad: float = 1.5e2



# ---------------------------------------------------------------------------------------------
# Packing the constants (layout: lmp2drake.vehicle.forces.layout)
# ---------------------------------------------------------------------------------------------
class CornerConstants(NamedTuple):
    """The constants of one corner that the kernel reads (one row of ``CF`` once packed).

    Indices are into x (``travel_q``, ``steer_q``) or into v (``travel_v``, ``steer_v``,
    ``spin_v``); ``steer_q``/``steer_v`` are -1 on the rear.
    """

    wheel_centre_V: tuple          # wheel centre at design travel in V (m)
    travel_axis_V: tuple           # unit travel axis in V
    travel_q: int
    travel_v: int
    steer_q: int
    steer_v: int
    spin_v: int
    damper_ratio: float            # shaft m per travel m
    damper_table: object           # the damper's force/velocity table (unused by the kernel)
    camber_poly: tuple             # 4 coefficients: camber (rad, ISO) of vertical travel z (m)
    toe_poly: tuple                # 4 coefficients: toe-in (rad) of vertical travel z (m)
    side: float                    # +1 left, -1 right
    travel_axis_z: float           # z component of the travel axis


def corner_row(corner: CornerConstants, props=None, damper=None) -> np.ndarray:
    """One row of the corner table (layout ``C_*``) from a :class:`CornerConstants`.

    ``props``: the corner's Pac89 :class:`~lmp2drake.tyres.pac89.TyreProperties`, or for an MF
    tyre the pair ``(p, mirror)`` of :func:`tyre_props` (None: no horizontal tyre); ``damper``: ``(ratio, mount stiffness N/m, inverse table or None)``.
    """
    wc, ax, iq, iv, sq, sv, ispin, dratio, _dtable, cpoly, tpoly, side, a_z = corner
    row = np.zeros(C_SIZE)
    row[C_WC:C_WC + 3] = wc
    row[C_AX:C_AX + 3] = ax
    row[C_CPOLY:C_CPOLY + 4] = cpoly
    row[C_TPOLY:C_TPOLY + 4] = tpoly
    row[C_SIDE], row[C_AZ], row[C_RATIO] = side, a_z, dratio
    row[C_IQ], row[C_IV], row[C_SQ], row[C_SV], row[C_ISPIN] = iq, iv, sq, sv, ispin
    if damper is not None:
        _, km, inv = damper
        row[C_KM] = km
        row[C_HASINV] = 0.0 if inv is None else 1.0
        row[C_NDT] = 0 if inv is None else len(inv[0])
    if isinstance(props, tuple):   # MF: (coefficient vector, mirror)
        row[C_MF:C_MF + MF_SIZE] = props[0]
        row[C_MF_MIRROR] = 1.0 if props[1] else 0.0
    elif props is not None:
        row[C_A:C_B], row[C_B:C_C], row[C_C:C_MUX] = props.a, props.b, props.c
        row[C_MUX], row[C_MUY] = props.mu_x_scale, props.mu_y_scale
    return row


def tyre_globals(g: np.ndarray, tyres, vmin: float) -> None:
    """Write the tyre entries of the global vector ``g`` (``G_TYRE``, ``G_R0`` ... ``G_VMIN``).

    ``tyres``: a :class:`~lmp2drake.tyres.sets.PacejkaTyreSet` or
    :class:`~lmp2drake.tyres.sets.LinearVerticalTyre`; ``vmin``: the slip denominator floor (m/s).
    """
    if isinstance(tyres, PacejkaTyreSet):
        g[G_TYRE] = TYRE_PAC89
    elif isinstance(tyres, MFTyreSet):
        g[G_TYRE] = TYRE_MF
    elif isinstance(tyres, LinearVerticalTyre):
        g[G_TYRE] = TYRE_VERTICAL_ONLY
    else:
        raise TypeError(f"tyres: expected a PacejkaTyreSet, MFTyreSet or LinearVerticalTyre, found "
                        f"{type(tyres).__name__}")
    g[G_R0], g[G_K], g[G_C], g[G_INV3K] = tyres.radius_m, tyres.k, tyres.c, tyres.inv_3k
    g[G_VMIN] = vmin


def tyre_props(tyres, i: int):
    """The Pac89 properties of corner ``i`` of ``tyres``, ``(p, mirror)`` of an MF set, or None
    for a vertical-only tyre."""
    if isinstance(tyres, MFTyreSet):
        return tyres.params[i], tyres.mirror[i]
    return tyres.props[i] if isinstance(tyres, PacejkaTyreSet) else None


def road_arrays(road):
    """(rf, cells, lanes, seg, external) for ``road``: its kernel data, or a ROAD_EXTERNAL
    vector to be filled per call from ``road.height_and_normal`` (any other road object)."""
    if hasattr(road, "kernel_data"):
        rf, cells, lanes, seg = road.kernel_data()
        return rf, cells, lanes, seg, False
    rf = np.zeros(R_SIZE)
    rf[R_KIND] = ROAD_EXTERNAL
    return rf, np.full((1, 1), -1, np.int32), np.zeros((2, 2)), np.zeros((6, 1)), True


def fill_external_road(road, x, CF, g, rf) -> None:
    """Query a non-kernel road at the four wheel centres (the kernel then reads ``rf[R_EXT:]``)."""
    xy = np.empty(2 * N_CORNERS)
    contact_xy_kernel(x, CF, g, xy)
    for i in range(N_CORNERS):
        e = R_EXT + R_EXT_STRIDE * i
        rf[e:e + R_EXT_STRIDE] = road.height_and_normal(float(xy[2 * i]), float(xy[2 * i + 1]))


def corner_tyre(i: int, corner: CornerConstants, K, x, v, road, tyres, vmin: float):
    """Plain-Python entry point of :func:`~lmp2drake.vehicle.forces.kernel.corner_kernel` for
    one corner (same return tuple, layout ``CT_*``).

    ``corner`` is a :func:`flatten_corners` entry, ``K``
    :func:`~lmp2drake.vehicle.forces.kernel.chassis_kinematics`, ``x``
    the state and ``v`` its velocity part, ``road`` and ``tyres`` objects as for CarForces.
    """
    cf = corner_row(corner, tyre_props(tyres, i))
    g = np.zeros(G_PT)
    tyre_globals(g, tyres, vmin)
    rf, cells, lanes, seg, external = road_arrays(road)
    K = tuple(float(k) for k in K)
    x = np.asarray(x, dtype=float)
    if external:
        rf = rf.copy()
        q = x[int(cf[C_IQ])]
        b = (cf[C_WC:C_WC + 3] + cf[C_AX:C_AX + 3] * q)
        R = np.array(K[K_R:K_R + 9]).reshape(3, 3)
        c = np.array(K[K_P:K_P + 3]) + R @ b
        e = R_EXT + R_EXT_STRIDE * i
        rf[e:e + R_EXT_STRIDE] = road.height_and_normal(float(c[0]), float(c[1]))
    return corner_kernel(i, cf, g, K, x, np.asarray(v, dtype=float), rf, cells, lanes, seg)


def _cubic(coeffs) -> tuple[float, float, float, float]:
    """A polynomial (lowest power first) of degree <= 3 as exactly four coefficients."""
    if len(coeffs) > 4:
        raise ValueError(f"expected a polynomial of degree <= 3, found {len(coeffs)} coefficients")
    return tuple(float(c) for c in coeffs) + (0.0,) * (4 - len(coeffs))


def flatten_corners(model: CarModel) -> list[CornerConstants]:
    """The per-corner constants of ``model`` (fl, fr, rl, rr), v indices relative to v."""
    if model.chassis_q0 != X_QUAT:
        raise ValueError(f"CarModel: the chassis quaternion must start q (index {X_QUAT}), "
                         f"found chassis_q0 = {model.chassis_q0}")
    out = []
    for i, c in enumerate(model.setup.corners):
        steer_q = model.steer_q[i] if i < 2 else -1
        steer_v = model.steer_v[i] - model.nq if i < 2 else -1
        out.append(CornerConstants(
            c.wheel_centre_V, c.travel_axis_V, model.travel_q[i], model.travel_v[i] - model.nq,
            steer_q, steer_v, model.spin_v[i] - model.nq, c.damper_ratio, c.damper_table,
            _cubic(c.camber_poly), _cubic(c.toe_poly), c.side, c.travel_axis_V[2]))
    return out


class CarForces(LeafSystem):
    """All non-gravity forces on the car, as generalised forces. See the module docstring.

    On a settable plant (``model.settable``, :mod:`lmp2drake.vehicle.plant`) it applies the
    corner springs too; :meth:`rebind` points a built system at another set-up.

    Input ports:

    - ``plant_state`` (nq + nv): the plant state vector ``[q; v]`` (m, rad, m/s, rad/s);
    - ``command`` (4): without a powertrain ``[steer_rad, drive_torque_rl_Nm,
      drive_torque_rr_Nm, brake_cmd]``; with one, the driver's ``[steer_rad, throttle 0..1,
      gear_request, brake_cmd]`` (road-wheel steer angle, + = left; brake command 0..1, used
      when ``brakes`` is given);
    - ``damper_strokes`` (6): ``[d_fl, d_fr, d_rl, d_rr, d3_front, d3_rear]`` (m), see the
      module docstring.

    Output ports:

    - ``generalized_force`` (nv): for the plant's applied-generalized-force input (N, N m);
    - ``forces_and_damper_rates`` (nv + 6): ``[generalized_force (nv); d/dt damper_strokes
      (6, m/s)]``, the one port the simulation evaluates (split in C++ by
      :func:`connect_car_forces`);
    - ``wheel_data`` (20): per corner ``[fz, alpha, kappa, fx, fy]`` (N, rad, -, N, N),
      corners fl, fr, rl, rr (:data:`WHEEL_DATA_FIELDS`);
    - with a powertrain: ``engine_rpm`` (1, rpm), ``gear`` (1, the engaged gear 1..n) and
      ``gearbox_state`` (2, ``[gear, shift_end_time_s]``, the discrete state).
    """

    def __init__(self, model: CarModel, road, tyres, *, aero: AeroParams | None = None,
                 brakes: BrakeParams | None = None, powertrain: PowertrainParams | None = None,
                 wind_speed_mps: float = 0.0, wind_from_deg: float = 0.0,
                 rolling_resistance: float | None = None,
                 steering: SteeringServo | None = None, min_speed_mps: float = 1.0):
        super().__init__()
        self.set_name("car_forces")
        self._bind(model, road, tyres, aero=aero, brakes=brakes, powertrain=powertrain,
                   wind_speed_mps=wind_speed_mps, wind_from_deg=wind_from_deg,
                   rolling_resistance=rolling_resistance, steering=steering,
                   min_speed_mps=min_speed_mps)
        self._structure = self._structure_of(model, aero, brakes, powertrain)
        nx = model.nq + model.nv
        self._state_port = self.DeclareVectorInputPort("plant_state", nx)
        self._command_port = self.DeclareVectorInputPort("command", CMD_SIZE)
        self._damper_port = self.DeclareVectorInputPort("damper_strokes", N_STROKES)
        if powertrain is not None:
            self._gear_index = self.DeclareDiscreteState([float(powertrain.initial_gear), -1.0])
            self.DeclarePeriodicDiscreteUpdateEvent(powertrain.shift_update_period_s, 0.0,
                                                    self._UpdateGear)
        self._force_port = self.DeclareVectorOutputPort(
            "generalized_force", model.nv, self._CalcGeneralizedForce,
            prerequisites_of_calc={self.all_sources_ticket()})
        self._fused_port = self.DeclareVectorOutputPort(
            "forces_and_damper_rates", model.nv + N_STROKES, self._CalcForcesAndRates,
            prerequisites_of_calc={self.all_sources_ticket()})
        self._wheel_port = self.DeclareVectorOutputPort(
            "wheel_data", WHEEL_DATA_SIZE, self._CalcWheelData,
            prerequisites_of_calc={self.all_sources_ticket()})
        if powertrain is not None:
            self._rpm_port = self.DeclareVectorOutputPort(
                "engine_rpm", 1, self._CalcRpm, prerequisites_of_calc={self.all_sources_ticket()})
            self._gear_port = self.DeclareVectorOutputPort(
                "gear", 1, self._CalcGear, prerequisites_of_calc={self.xd_ticket()})
            # [gear, shift_end_time_s] straight from the state: no Python callback (for logging).
            self._gearbox_state_port = self.DeclareStateOutputPort("gearbox_state",
                                                                   self._gear_index)

    @staticmethod
    def _structure_of(model: CarModel, aero, brakes, powertrain) -> tuple:
        """What fixes this system's ports, state and events (everything else is re-bindable)."""
        return (model.nq, model.nv, model.settable, aero is None, brakes is None,
                None if powertrain is None else powertrain.shift_update_period_s)

    def _bind(self, model: CarModel, road, tyres, *, aero, brakes, powertrain, wind_speed_mps,
              wind_from_deg, rolling_resistance, steering, min_speed_mps) -> None:
        """Take the car, road and tyres (validated) and pack the kernel's arrays."""
        for name, p in (("aero", aero), ("brakes", brakes), ("powertrain", powertrain)):
            if p is not None:
                p.validate(f"CarForces.{name}")
        self._model = model
        self._road = road
        self._tyres = tyres
        self._aero = aero
        self._brakes = brakes
        self._pt = powertrain
        self._wind = (float(wind_speed_mps), float(wind_from_deg))
        if rolling_resistance is None:  # a tyre property; LinearVerticalTyre has none
            rolling_resistance = getattr(tyres, "rolling_resistance_coeff", 0.0)
        self._crr = float(rolling_resistance)
        steer = steering or SteeringServo()
        self._kp, self._kd = steer.kp_Nm_per_rad, steer.kd_Nms_per_rad
        self._vmin = min_speed_mps
        self._nq, self._nv = model.nq, model.nv
        s = model.setup
        self._corners = flatten_corners(model)
        self._dampers = [(c.damper_ratio, c.damper_mount_N_per_m, c.damper_inverse)
                         for c in s.corners]
        self._axles = []
        for axle, (iL, iR) in ((s.front, (I_FL, I_FR)), (s.rear, (I_RL, I_RR))):
            self._axles.append((iL, iR, axle.axis_a_z, axle.third_rate_N_per_m,
                                axle.third_damping_Ns_per_m, axle.third_mount_N_per_m))
        self._c0v = model.chassis_v0 - model.nq
        self._pack()

    def rebind(self, model: CarModel, road, tyres, *, aero: AeroParams | None = None,
               brakes: BrakeParams | None = None, powertrain: PowertrainParams | None = None,
               wind_speed_mps: float = 0.0, wind_from_deg: float = 0.0,
               rolling_resistance: float | None = None, steering: SteeringServo | None = None,
               min_speed_mps: float = 1.0) -> None:
        """Re-pack this system for another car set-up, road or tyres (same arguments as the
        constructor), keeping its ports, state and events: a built diagram then simulates the
        new set-up exactly as a freshly built one would. The structure (plant sizes, a
        settable plant, which of aero/brakes/powertrain are present, the shift period) must
        be the one it was built with; anything else raises ``ValueError``."""
        got = self._structure_of(model, aero, brakes, powertrain)
        if got != self._structure:
            raise ValueError(f"CarForces.rebind: structure {got} differs from the built "
                             f"{self._structure}")
        self._bind(model, road, tyres, aero=aero, brakes=brakes, powertrain=powertrain,
                   wind_speed_mps=wind_speed_mps, wind_from_deg=wind_from_deg,
                   rolling_resistance=rolling_resistance, steering=steering,
                   min_speed_mps=min_speed_mps)

    def _pack(self) -> None:
        """All constants as the arrays of :func:`car_forces_kernel` (once, at construction)."""
        model, tyres = self._model, self._tyres
        CF = np.array([corner_row(c, tyre_props(tyres, i), self._dampers[i])
                       for i, c in enumerate(self._corners)])
        if model.settable:   # the corner springs are this system's (plant module docstring)
            for i, c in enumerate(model.setup.corners):
                CF[i, C_KS] = sdf_number(c.spring_rate_q_N_per_m)
                CF[i, C_QREF] = sdf_number(c.spring_ref_q_m)
        ndt = max([len(d[2][0]) for d in self._dampers if d[2] is not None] + [2])
        DT = np.zeros((N_CORNERS, DT_SIZE, ndt))
        for i, (_, _, inv) in enumerate(self._dampers):
            if inv is not None:
                forces_N, rates_mps = inv
                DT[i, DT_FORCE, :len(forces_N)] = forces_N
                DT[i, DT_RATE, :len(rates_mps)] = rates_mps
        pt = powertrain_array(self._pt) if self._pt is not None else np.zeros(0)
        g = np.zeros(G_PT + len(pt))
        tyre_globals(g, tyres, self._vmin)
        g[G_CRR], g[G_KP], g[G_KD] = self._crr, self._kp, self._kd
        g[G_WS], g[G_WD] = self._wind
        g[G_HAS_PT] = self._pt is not None
        g[G_HAS_BRK] = self._brakes is not None
        g[G_HAS_AERO] = self._aero is not None
        g[G_NQ], g[G_C0], g[G_NV] = model.nq, self._c0v, model.nv
        for k, (iL, iR, a_z, k3, c3, km3) in enumerate(self._axles):
            b = G_AX + AX_SIZE * k
            g[b + AX_IL], g[b + AX_IR], g[b + AX_AZ] = iL, iR, a_z
            g[b + AX_K3], g[b + AX_C3], g[b + AX_KM3] = k3, c3, km3
        if self._aero is not None:
            g[G_AERO:G_AERO + AERO_SIZE] = aero_array(self._aero)
        if self._brakes is not None:
            g[G_BRK:G_BRK + BRAKE_SIZE] = brake_array(self._brakes)
        g[G_PT:] = pt
        self._CF, self._G, self._DT = CF, g, DT
        rf, cells, lanes, seg, external = road_arrays(self._road)
        self._rf = rf.copy() if external else rf
        self._road_arrays = (cells, lanes, seg)
        self._external_road = external
        self._nout = out_size(model.nv)
        self._out = np.zeros(self._nout)
        self._rates = np.zeros(N_STROKES)
        self._fused = np.zeros(model.nv + N_STROKES)
        self._no_dampers = np.zeros(N_STROKES)

    def _run(self, x, cmd, d, has_dampers: bool, gear: int, cut: bool, out) -> None:
        if self._external_road:
            fill_external_road(self._road, x, self._CF, self._G, self._rf)
        cells, lanes, seg = self._road_arrays
        car_forces_kernel(x, cmd, d, has_dampers, gear, cut, self._CF, self._G, self._rf, cells,
                          lanes, seg, out)

    # -- ports --------------------------------------------------------------------------
    def get_plant_state_input_port(self):
        return self._state_port

    def get_command_input_port(self):
        return self._command_port

    def get_damper_strokes_input_port(self):
        return self._damper_port

    def get_generalized_force_output_port(self):
        return self._force_port

    def get_forces_and_damper_rates_output_port(self):
        return self._fused_port

    def get_wheel_data_output_port(self):
        return self._wheel_port

    def get_engine_rpm_output_port(self):
        return self._rpm_port

    def get_gear_output_port(self):
        return self._gear_port

    def get_gearbox_state_output_port(self):
        return self._gearbox_state_port

    def engine_rpm_of(self, x, gear: int) -> float:
        """Engine rpm at plant state ``x`` in ``gear`` (what the ``engine_rpm`` port gives)."""
        v = x[self._nq:]
        w = 0.5 * (v[self._corners[I_RL].spin_v] + v[self._corners[I_RR].spin_v])
        return engine_rpm(self._pt, w, gear)

    def log_channels(self, X, C, gears) -> tuple[np.ndarray, np.ndarray | None]:
        """For logged states ``X`` (nq + nv rows, one column per sample), commands ``C`` (4
        rows) and engaged gears: the wheel data (20 rows, :data:`WHEEL_DATA_FIELDS` per corner:
        N, rad, -, N, N), each column what :meth:`compute` gives for that sample, and with a
        powertrain the engine rpm per sample (:meth:`engine_rpm_of`; else None). One compiled
        loop over the samples (a Python call per sample cost ~0.2 s per 60 s log)."""
        X = np.ascontiguousarray(X, dtype=float)
        C = np.ascontiguousarray(C, dtype=float)
        n = X.shape[1]
        W = np.empty((WHEEL_DATA_SIZE, n))
        rpm = np.empty(n)
        gear0 = self._pt.initial_gear if self._pt is not None else 1
        if self._external_road:   # the road is queried in Python per sample
            for k in range(n):
                W[:, k] = self.compute(X[:, k], C[:, k])[1]
            if self._pt is not None:
                rpm[:] = [self.engine_rpm_of(X[:, k], int(gears[k])) for k in range(n)]
        else:
            cells, lanes, seg = self._road_arrays
            log_channels_kernel(X, C, int(gear0), self._CF, self._G, self._rf, cells, lanes, seg,
                                np.asarray(gears, dtype=float), W, rpm)
        return W, (rpm if self._pt is not None else None)

    @property
    def corners(self) -> list[CornerConstants]:
        """The per-corner constants (fl, fr, rl, rr), see :func:`flatten_corners`."""
        return self._corners

    @property
    def nv(self) -> int:
        """Number of plant velocities (the size of ``generalized_force``)."""
        return self._nv

    # -- state ---------------------------------------------------------------------------
    def SetGear(self, context, gear: int) -> None:
        """Put the gearbox in ``gear`` with no shift in progress."""
        if not 1 <= gear <= self._pt.n_gears:
            raise InputError(f"CarForces: gear: expected 1..{self._pt.n_gears}, found {gear}")
        context.SetDiscreteState(self._gear_index, [float(gear), -1.0])

    def powertrain_state(self, context) -> tuple[int, bool]:
        """(gear, drive cut by a shift in progress) in ``context``."""
        return self._gear_cut(context)

    def damper_state(self, context) -> list[float]:
        """The six damper strokes (m) this system sees in ``context`` (its own context)."""
        return self._damper_port.Eval(context).tolist()

    # -- physics -------------------------------------------------------------------------
    def aero_generalized(self, K):
        """Aero ``(Mx, My, Mz about Bo, Fx, Fy, Fz)`` in W for chassis kinematics ``K``, and
        ``(drag_N, downforce_N, pitch_deg, v_air_x_V, v_air_y_V)``."""
        r = aero_generalized_k(self._G, tuple(float(k) for k in K))
        return r[0:AERO_GEN_SIZE], r[AERO_GEN_SIZE:AERO_GEN_SIZE + AERO_INFO_SIZE]

    def drive_torques(self, cmd, v, gear: int, cut: bool) -> tuple[float, float, float]:
        """(T_rl, T_rr, engine rpm) from the driver command and the rear spin rates."""
        p = self._pt
        w_rl, w_rr = v[self._corners[I_RL].spin_v], v[self._corners[I_RR].spin_v]
        w = 0.5 * (w_rl + w_rr)
        total = wheel_drive_torque(p, cmd[CMD_THROTTLE], w, gear, cut)
        t_rl, t_rr = differential_split(p, total, w_rl, w_rr)
        return t_rl, t_rr, engine_rpm(p, w, gear)

    def compute(self, x: list[float], cmd: list[float], parts: dict | None = None, *,
                dampers: list[float] | None = None, gear_state: tuple[int, bool] | None = None):
        """Generalised forces (list of nv floats) and wheel data for state ``x``, command ``cmd``.

        ``dampers``: the 6 damper strokes (m; in a diagram, the state of the Integrator that
        :func:`connect_car_forces` adds); None means the dampers carry no force (a static
        evaluation, as on the K&C rig). ``gear_state``: (gear, drive cut);
        None means the powertrain's initial gear, no shift. With ``parts`` (a dict), the
        spin-joint torques ``drive``, ``brake`` and ``rolling`` (4 each, N m), the aero
        generalised 6-vector ``aero`` and the damper forces ``damper`` (6, N) are stored in it.
        Runs :func:`car_forces_kernel`, the code the simulation runs.
        """
        if gear_state is None:
            gear_state = (self._pt.initial_gear, False) if self._pt is not None else (1, False)
        has_d = dampers is not None
        d = np.asarray(dampers, dtype=float) if has_d else self._no_dampers
        out = np.zeros(self._nout)
        self._run(np.asarray(x, dtype=float), np.asarray(cmd, dtype=float), d, has_d,
                  int(gear_state[0]), bool(gear_state[1]), out)
        nv = self._nv
        if parts is not None:
            pr = out[nv + WHEEL_DATA_SIZE:].tolist()
            parts["drive"] = pr[P_DRIVE:P_DRIVE + N_CORNERS]
            parts["brake"] = pr[P_BRAKE:P_BRAKE + N_CORNERS]
            parts["rolling"] = pr[P_ROLL:P_ROLL + N_CORNERS]
            parts["aero"] = pr[P_AERO:P_AERO + AERO_GEN_SIZE]
            parts["damper"] = pr[P_DAMPER:P_DAMPER + N_STROKES]
        return out[:nv].tolist(), out[nv:nv + WHEEL_DATA_SIZE].tolist()

    def damper_rates(self, x: list[float], dampers: list[float]) -> list[float]:
        """d/dt of the damper strokes: the inverse damper curve at the mount force."""
        out = np.zeros(N_STROKES)
        damper_rates_kernel(np.asarray(x, dtype=float), np.asarray(dampers, dtype=float),
                            self._CF, self._G, self._DT, out)
        return out.tolist()

    def _gear_cut(self, context):
        if self._pt is None:
            return 1, False
        gear, shift_end = context.get_discrete_state_vector().get_value().tolist()
        return int(gear), context.get_time() < shift_end

    def _context_inputs(self, context):
        """(plant state, command, damper strokes, gear, drive cut) of ``context``."""
        gear, cut = self._gear_cut(context)
        return (self._state_port.Eval(context), self._command_port.Eval(context),
                self._damper_port.Eval(context), gear, cut)

    def _context_compute(self, context):
        """Evaluate the kernel for ``context`` into the scratch vector (returned)."""
        x, cmd, d, gear, cut = self._context_inputs(context)
        self._run(x, cmd, d, True, gear, cut, self._out)
        return self._out

    def _CalcForcesAndRates(self, context, output):
        # The one Python callback of every derivative evaluation (issue 19): the reads of
        # _context_inputs inlined, each a single pybind call.
        if self._pt is None:
            gear, cut = 1, False
        else:
            g = context.get_discrete_state_vector().get_value()
            gear, cut = int(g[0]), context.get_time() < g[1]
        x = self._state_port.Eval(context)
        if self._external_road:
            fill_external_road(self._road, x, self._CF, self._G, self._rf)
        cells, lanes, seg = self._road_arrays
        forces_and_rates_kernel(x, self._command_port.Eval(context), self._damper_port.Eval(context),
                                gear, cut, self._CF, self._G, self._rf, cells, lanes,
                                seg, self._DT, self._out, self._rates, self._fused)
        output.SetFromVector(self._fused)

    def _UpdateGear(self, context, discrete_state):
        gear, shift_end = context.get_discrete_state(self._gear_index).get_value().tolist()
        request = self._command_port.Eval(context)[CMD_GEAR_REQUEST]
        new = gearbox_update(self._pt, int(gear), shift_end, request, context.get_time())
        if new is None:
            return _DID_NOTHING
        discrete_state.get_mutable_vector(self._gear_index).SetFromVector([float(new[0]), new[1]])
        return _SUCCEEDED

    def _CalcGeneralizedForce(self, context, output):
        output.SetFromVector(self._context_compute(context)[:self._nv])

    def _CalcWheelData(self, context, output):
        nv = self._nv
        output.SetFromVector(self._context_compute(context)[nv:nv + WHEEL_DATA_SIZE])

    def _CalcRpm(self, context, output):
        x = self._state_port.Eval(context).tolist()
        cmd = self._command_port.Eval(context).tolist()
        gear, cut = self.powertrain_state(context)
        output.SetAtIndex(0, self.drive_torques(cmd, x[self._nq:], gear, cut)[2])  # the rpm

    def _CalcGear(self, context, output):
        output.SetAtIndex(0, context.get_discrete_state(self._gear_index).get_value()[0])


def connect_car_forces(builder, forces: CarForces, plant):
    """Wire ``forces`` to ``plant`` in ``builder`` with its damper strokes as C++ state.

    Plant state -> ``forces``; ``forces_and_damper_rates`` -> a ``Demultiplexer`` whose first
    output drives the plant's applied-generalized-force input and whose second feeds an
    ``Integrator(6)``, the damper strokes, which feed back into ``damper_strokes``. The
    strokes start at 0: no force through the mounts at design travel. Returns the integrator.
    """
    nv = forces.nv
    split = builder.AddSystem(Demultiplexer([nv, N_STROKES]))
    split.set_name(f"{forces.get_name()}_split")
    strokes = builder.AddSystem(Integrator(N_STROKES))
    strokes.set_name(f"{forces.get_name()}_damper_strokes")
    builder.Connect(plant.get_state_output_port(), forces.get_plant_state_input_port())
    builder.Connect(forces.get_forces_and_damper_rates_output_port(), split.get_input_port(0))
    builder.Connect(split.get_output_port(0), plant.get_applied_generalized_force_input_port())
    builder.Connect(split.get_output_port(1), strokes.get_input_port())
    builder.Connect(strokes.get_output_port(), forces.get_damper_strokes_input_port())
    return strokes

