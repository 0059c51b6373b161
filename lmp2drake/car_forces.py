"""The fused car force system: tyres, suspension elements, steering servo, and (optionally)
aero, powertrain and brakes, in one ``LeafSystem`` that writes the plant's
applied-generalized-force input.

Why one system: each Python callback costs about 13 us of overhead and reading body poses
through abstract ports about 21 us (``../shared/docs/drake-notes.md``). This system reads the
plant state vector once, computes the wheel kinematics by hand in plain floats, and maps
every force to generalised forces itself (``tau = J^T F`` for the serial chain chassis ->
travel -> steer -> spin), so nothing abstract crosses a port.

Generalised coordinates (see :class:`lmp2drake.plant.CarModel`): chassis ``q = [quat R_WB,
p_WBo]``, ``v = [w_WB_W, v_WBo_W]``; per corner travel q (m along the inclined axis a_V),
front steer (rad about chassis z), spin (rad about the wheel axis, chassis y when unsteered).

Optional components (constructor keywords; each calls the plain function of its module, so
no formula is written twice):

- ``aero: AeroParams`` -- :func:`lmp2drake.aero.aero_wrench` with the chassis velocity
  relative to the air (chassis-origin velocity in W minus the optional wind
  ``wind_speed_mps`` / ``wind_from_deg``, see :func:`lmp2drake.aero.relative_air_velocity`,
  rotated into V) and the pitch of the chassis frame V RELATIVE TO THE WORLD horizontal
  (``alpha_p = -degrees(pitch_y)``, nose up +, with ``pitch_y = asin(-R_WB[2,0])``; on the
  flat road this is the pitch relative to the road; a road-slope correction is not made).
  The wrench acts about the aero reference point ``(cop_reference_x_m, 0, cop_reference_z_m)``
  of V; it is shifted to Bo and mapped to the floating joint (torque about Bo in W, force in W).
- ``brakes: BrakeParams`` -- :func:`lmp2drake.brakes.brake_torques` from ``command[3]``
  (0..1) and the spin-joint rates, applied on the spin joints (tanh-regularised: no chatter
  at standstill).
- ``rolling_resistance: float`` (default: the tyre set's ``rolling_resistance_coeff``, 0.012
  for :class:`PacejkaTyreSet`, 0 for :class:`LinearVerticalTyre`; see
  docs/assumptions.d/integration.md) -- a moment ``-c_rr Fz r_e tanh(omega / 1 rad/s)`` on
  each spin joint (``omega`` = spin-joint rate).

- ``powertrain: PowertrainParams`` -- the engine, sequential gearbox and differential
  folded in (it saves a Python system, a selector and two multiplexers per derivative
  evaluation, about 12 us; docs/performance.md): the drive torque is
  :func:`lmp2drake.powertrain.wheel_drive_torque` split by
  :func:`~lmp2drake.powertrain.differential_split`; the gear and the shift's drive cut are
  discrete state updated by :func:`~lmp2drake.powertrain.gearbox_update` every
  ``shift_update_period_s``. :class:`lmp2drake.powertrain.PowertrainSystem` is the same
  model as a system of its own.

Dampers are Maxwell elements (see :mod:`lmp2drake.suspension`): continuous state
``[d_fl, d_fr, d_rl, d_rr, d3_front, d3_rear]``, the corner damper strokes (m, shaft axis)
and the third-damper strokes (m, heave coordinate). The steering servo cancels the tyre
torque about the steer axis and holds the commanded angle with a PD law (an ideal steering
actuator; the aligning moment is still logged through ``wheel_data``).

The tyre kinematics of one corner live in :func:`corner_tyre`, shared with
:class:`lmp2drake.tyre_system.TyreSystem` (which outputs spatial forces instead).

Inputs:
- ``plant_state``: the plant state vector ``[q; v]``;
- ``command``: without a powertrain ``[steer_rad, drive_torque_rl_Nm, drive_torque_rr_Nm,
  brake_cmd]``; with one, the driver's ``[steer_rad, throttle 0..1, gear_request, brake_cmd]``
  (road-wheel steer angle, + = left; brake command 0..1, used when ``brakes`` is given).

Outputs:
- ``generalized_force``: ``nv`` vector for the plant's applied-generalized-force input;
- ``wheel_data``: per corner ``[fz, alpha, kappa, fx, fy]`` (N, rad, -, N, N), 20 values;
- with a powertrain, ``engine_rpm`` (1) and ``gear`` (1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from .aero import AeroParams, aero_wrench, relative_air_velocity
from .brakes import BrakeParams, brake_torques
from .car import damper_force
from .plant import CarModel
from .powertrain import (PowertrainParams, differential_split, engine_rpm, gearbox_update,
                         wheel_drive_torque)

WHEEL_DATA_FIELDS = ("fz_N", "alpha_rad", "kappa", "fx_N", "fy_N")
# A (docs/assumptions.d/integration.md): rolling-resistance coefficient of a racing slick.
ROLLING_RESISTANCE_COEFF = 0.012
ROLLING_SPIN_SCALE_RADPS = 1.0  # A: tanh regularisation of the rolling moment's sign


@dataclass
class SteeringServo:
    """PD servo that holds the steer joints at the commanded road-wheel angle.

    The tyre torque about the steer axis is cancelled (feed-forward), so the gains only set
    the servo's own response: about 32 Hz, damping ratio 0.75, with the wheel's diametral
    inertia (0.5 kg m^2).
    """

    kp_Nm_per_rad: float = 2.0e4
    kd_Nms_per_rad: float = 1.5e2


class LinearVerticalTyre:
    """Vertical-only tyre: a radial spring/damper with lift-off, no horizontal force.

    For the plant checks of issue 2 (static equilibrium, wheel rate, energy).
    """

    def __init__(self, radius_m: float, stiffness_N_per_m: float, damping_Ns_per_m: float = 0.0):
        self.radius_m = radius_m
        self.k = stiffness_N_per_m
        self.stiffness_N_per_m = stiffness_N_per_m
        self.inv_3k = 0.0  # rolling radius = unloaded radius
        self.c = damping_Ns_per_m

    def vertical(self, deflection_m: float, rate_mps: float) -> float:
        if deflection_m <= 0.0:
            return 0.0
        f = self.k * deflection_m + self.c * rate_mps
        return f if f > 0.0 else 0.0

    def rolling_radius(self, fz_N: float) -> float:
        return self.radius_m

    def horizontal(self, corner: int, fz_N: float, alpha_rad: float, kappa: float,
                   gamma_rad: float) -> tuple[float, float, float]:
        return 0.0, 0.0, 0.0


class PacejkaTyreSet:
    """Four Pac89 tyres: the left-hand property file on fl/rl, its ADAMS mirror on fr/rr."""

    def __init__(self, front_left, rear_left=None):
        from . import tyres as _tyres

        rear_left = rear_left or front_left
        self._props = (front_left, front_left.mirrored(), rear_left, rear_left.mirrored())
        self._forces = _tyres.tyre_forces_si
        self._vertical = _tyres.vertical_force
        self._rolling = _tyres.effective_rolling_radius
        self.radius_m = front_left.unloaded_radius_m
        self.stiffness_N_per_m = front_left.vertical_stiffness_N_per_m
        self._p0 = front_left
        self.rolling_resistance_coeff = ROLLING_RESISTANCE_COEFF
        # Inlined in corner_tyre (must equal tyres.vertical_force / effective_rolling_radius).
        self.k = front_left.vertical_stiffness_N_per_m
        self.c = front_left.vertical_damping_Ns_per_m
        self.inv_3k = 1.0 / (3.0 * self.k)

    def vertical(self, deflection_m: float, rate_mps: float) -> float:
        return self._vertical(self._p0, deflection_m, rate_mps)

    def rolling_radius(self, fz_N: float) -> float:
        return self._rolling(self._p0, fz_N)

    def horizontal(self, corner: int, fz_N: float, alpha_rad: float, kappa: float,
                   gamma_rad: float) -> tuple[float, float, float]:
        return self._forces(self._props[corner], fz_N, alpha_rad, kappa, gamma_rad)


def chassis_kinematics(x, nq: int, c0: int):
    """Chassis pose and velocity from the state list ``x`` as one flat tuple of 18 floats.

    ``(r00, r01, r02, r10, r11, r12, r20, r21, r22, px, py, pz, wx, wy, wz, vx, vy, vz)``:
    R_WB row by row (normalised quaternion), p_WBo, w_WB_W and v_WBo_W.
    """
    qw, qx, qy, qz = x[0], x[1], x[2], x[3]
    inv = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw *= inv; qx *= inv; qy *= inv; qz *= inv
    j = nq + c0
    return (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy),
            2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx),
            2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy),
            x[4], x[5], x[6], x[j], x[j + 1], x[j + 2], x[j + 3], x[j + 4], x[j + 5])


def corner_tyre(i: int, corner, K, x, v, road, tyres, vmin: float):
    """Tyre kinematics and forces of corner ``i`` (the single implementation).

    ``corner`` is the flattened corner tuple of :class:`CarForces`, ``K`` the output of
    :func:`chassis_kinematics`, ``x`` the state list and ``v`` its velocity part.
    Returns ``(fz, alpha, kappa, fx, fy, mz, F_W(3), M_W(3), o_W(3), r_W(3), a_W(3), s_W(3),
    delta, q, qd, r_e)``: ISO wheel-frame forces; the contact force in W; its moment about the
    wheel centre (contact lever ``o`` x F + Mz n) in W; the contact point relative to the wheel
    centre; the wheel centre relative to Bo; the travel axis and the spin-joint axis in W; steer
    angle, travel, travel rate and effective rolling radius (0 when airborne).
    """
    (r00, r01, r02, r10, r11, r12, r20, r21, r22, px, py, pz, wx, wy, wz, vx, vy, vz) = K
    wc, ax, iq, iv, sq, sv, ispin, dratio, dtable, cpoly, tpoly, side, a_z = corner
    q = x[iq]
    qd = v[iv]
    bx = wc[0] + ax[0] * q; by = wc[1] + ax[1] * q; bz = wc[2] + ax[2] * q
    rx = r00 * bx + r01 * by + r02 * bz
    ry = r10 * bx + r11 * by + r12 * bz
    rz = r20 * bx + r21 * by + r22 * bz
    cx, cy, cz = px + rx, py + ry, pz + rz
    ax_w = r00 * ax[0] + r01 * ax[1] + r02 * ax[2]
    ay_w = r10 * ax[0] + r11 * ax[1] + r12 * ax[2]
    az_w = r20 * ax[0] + r21 * ax[1] + r22 * ax[2]
    ucx = vx + wy * rz - wz * ry + ax_w * qd
    ucy = vy + wz * rx - wx * rz + ay_w * qd
    ucz = vz + wx * ry - wy * rx + az_w * qd
    # Heading of the wheel plane in B: steer joint + kinematic toe (toe-in +).
    zt = a_z * q
    delta = x[sq] if sq >= 0 else 0.0
    t0, t1, t2, t3 = tpoly
    psi = delta - side * (t0 + zt * (t1 + zt * (t2 + zt * t3)))
    cps, sps = math.cos(psi), math.sin(psi)
    hx = r00 * cps + r01 * sps; hy = r10 * cps + r11 * sps; hz = r20 * cps + r21 * sps
    # Spin axis of the plant's spin joint in W: chassis y turned by the steer joint only (the
    # kinematic toe is a tyre-heading effect, not a plant rotation).
    if sq >= 0:
        cd_, sd_ = math.cos(delta), math.sin(delta)
        sx = -r00 * sd_ + r01 * cd_; sy = -r10 * sd_ + r11 * cd_; sz = -r20 * sd_ + r21 * cd_
    else:
        sx, sy, sz = r01, r11, r21
    h, nxr, nyr, nzr = road.height_and_normal(cx, cy)
    dist = (cz - h) * nzr
    r0 = tyres.radius_m
    defl = r0 - dist
    fz = fx = fy = mz = 0.0
    alpha = kappa = re = 0.0
    Fx = Fy = Fz = mx = my = mzz = ox = oy = oz = 0.0
    if defl > 0.0:
        vn = ucx * nxr + ucy * nyr + ucz * nzr
        fz = tyres.k * defl - tyres.c * vn   # radial spring-damper, no pull (tyres.vertical)
        if fz < 0.0:
            fz = 0.0
    if fz > 0.0:
        spin_rate = v[ispin] + wx * sx + wy * sy + wz * sz
        d = hx * nxr + hy * nyr + hz * nzr
        tx, ty, tz = hx - d * nxr, hy - d * nyr, hz - d * nzr
        tn = 1.0 / math.sqrt(tx * tx + ty * ty + tz * tz)
        tx *= tn; ty *= tn; tz *= tn
        yx = nyr * tz - nzr * ty; yy = nzr * tx - nxr * tz; yz = nxr * ty - nyr * tx
        vlong = ucx * tx + ucy * ty + ucz * tz
        vlat = ucx * yx + ucy * yy + ucz * yz
        re = r0 - fz * tyres.inv_3k   # effective rolling radius (tyres.rolling_radius)
        denom = abs(vlong)
        if denom < vmin:
            denom = vmin
        kappa = (spin_rate * re - vlong) / denom
        alpha = math.atan2(-vlat, denom)   # ISO: + when the wheel slides to the right
        # ISO inclination: + tilts the top to -y; negative camber (top inboard) is + on the left.
        c0_, c1_, c2_, c3_ = cpoly
        gamma = -side * (c0_ + zt * (c1_ + zt * (c2_ + zt * c3_)))
        fx, fy, mz = tyres.horizontal(i, fz, alpha, kappa, gamma)
        rl = r0 - defl
        ox, oy, oz = -rl * nxr, -rl * nyr, -rl * nzr
        Fx = fx * tx + fy * yx + fz * nxr
        Fy = fx * ty + fy * yy + fz * nyr
        Fz = fx * tz + fy * yz + fz * nzr
        mx = oy * Fz - oz * Fy + mz * nxr
        my = oz * Fx - ox * Fz + mz * nyr
        mzz = ox * Fy - oy * Fx + mz * nzr
    return (fz, alpha, kappa, fx, fy, mz, Fx, Fy, Fz, mx, my, mzz, ox, oy, oz, rx, ry, rz,
            ax_w, ay_w, az_w, sx, sy, sz, delta, q, qd, re)


def _cubic(coeffs) -> tuple[float, float, float, float]:
    """A polynomial (lowest power first) of degree <= 3 as exactly four coefficients."""
    if len(coeffs) > 4:
        raise ValueError(f"expected a polynomial of degree <= 3, found {len(coeffs)} coefficients")
    return tuple(float(c) for c in coeffs) + (0.0,) * (4 - len(coeffs))


def flatten_corners(model: CarModel):
    """The per-corner constants of ``model`` as the tuples :func:`corner_tyre` reads."""
    out = []
    for i, c in enumerate(model.setup.corners):
        steer_q = model.steer_q[i] if i < 2 else -1
        steer_v = model.steer_v[i] - model.nq if i < 2 else -1
        out.append((
            c.wheel_centre_V, c.travel_axis_V, model.travel_q[i], model.travel_v[i] - model.nq,
            steer_q, steer_v, model.spin_v[i] - model.nq, c.damper_ratio, c.damper_table,
            _cubic(c.camber_poly), _cubic(c.toe_poly), c.side, c.travel_axis_V[2]))
    return out


class CarForces(LeafSystem):
    """All non-gravity forces on the car, as generalised forces. See the module docstring."""

    def __init__(self, model: CarModel, road, tyres, *, aero: AeroParams | None = None,
                 brakes: BrakeParams | None = None, powertrain: PowertrainParams | None = None,
                 wind_speed_mps: float = 0.0, wind_from_deg: float = 0.0,
                 rolling_resistance: float | None = None,
                 steering: SteeringServo | None = None, min_speed_mps: float = 1.0):
        super().__init__()
        self.set_name("car_forces")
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
        nx = model.nq + model.nv
        self._nq, self._nv = model.nq, model.nv
        self._state_port = self.DeclareVectorInputPort("plant_state", nx)
        self._command_port = self.DeclareVectorInputPort("command", 4)
        self._damper_index = self.DeclareContinuousState(6)
        if powertrain is not None:
            self._gear_index = self.DeclareDiscreteState([float(powertrain.initial_gear), -1.0])
            self.DeclarePeriodicDiscreteUpdateEvent(powertrain.shift_update_period_s, 0.0,
                                                    self._UpdateGear)
        self._force_port = self.DeclareVectorOutputPort(
            "generalized_force", model.nv, self._CalcGeneralizedForce,
            prerequisites_of_calc={self.all_sources_ticket()})
        self._wheel_port = self.DeclareVectorOutputPort(
            "wheel_data", 20, self._CalcWheelData,
            prerequisites_of_calc={self.all_sources_ticket()})
        if powertrain is not None:
            self._rpm_port = self.DeclareVectorOutputPort(
                "engine_rpm", 1, self._CalcRpm, prerequisites_of_calc={self.all_sources_ticket()})
            self._gear_port = self.DeclareVectorOutputPort(
                "gear", 1, self._CalcGear, prerequisites_of_calc={self.xd_ticket()})
        s = model.setup
        self._corners = flatten_corners(model)
        self._dampers = [(c.damper_ratio, c.damper_mount_N_per_m, c.damper_inverse)
                         for c in s.corners]
        self._axles = []
        for axle, (iL, iR) in ((s.front, (0, 1)), (s.rear, (2, 3))):
            self._axles.append((iL, iR, axle.axis_a_z, axle.third_rate_N_per_m,
                                axle.third_damping_Ns_per_m, axle.third_mount_N_per_m))
        self._c0v = model.chassis_v0 - model.nq

    # -- ports --------------------------------------------------------------------------
    def plant_state_input_port(self):
        return self._state_port

    def command_input_port(self):
        return self._command_port

    def generalized_force_output_port(self):
        return self._force_port

    def wheel_data_output_port(self):
        return self._wheel_port

    def get_engine_rpm_output_port(self):
        return self._rpm_port

    def get_gear_output_port(self):
        return self._gear_port

    @property
    def corners(self):
        return self._corners

    # -- state ---------------------------------------------------------------------------
    def SetGear(self, context, gear: int) -> None:
        """Put the gearbox in ``gear`` with no shift in progress."""
        from .errors import InputError

        if not 1 <= gear <= self._pt.n_gears:
            raise InputError(f"CarForces: gear: expected 1..{self._pt.n_gears}, found {gear}")
        context.SetDiscreteState(self._gear_index, [float(gear), -1.0])

    def powertrain_state(self, context) -> tuple[int, bool]:
        """(gear, drive cut by a shift in progress) in ``context``."""
        gear, shift_end = context.get_discrete_state(self._gear_index).get_value().tolist()
        return int(gear), context.get_time() < shift_end

    def damper_state(self, context) -> list[float]:
        return context.get_continuous_state_vector().CopyToVector().tolist()

    def set_damper_state_at_rest(self, context, x) -> None:
        """Damper strokes that put no force through the mounts at plant state ``x``."""
        d = [0.0] * 6
        for i, (ratio, _, _) in enumerate(self._dampers):
            d[i] = ratio * x[self._corners[i][2]]
        for k, (iL, iR, a_z, _, _, _) in enumerate(self._axles):
            d[4 + k] = 0.5 * a_z * (x[self._corners[iL][2]] + x[self._corners[iR][2]])
        context.SetContinuousState(d)

    # -- physics -------------------------------------------------------------------------
    def aero_generalized(self, K):
        """Aero ``(Mx, My, Mz about Bo, Fx, Fy, Fz)`` in W for chassis kinematics ``K``, and
        ``(drag_N, downforce_N, pitch_deg, v_air_x_V, v_air_y_V)``."""
        p = self._aero
        (r00, r01, r02, r10, r11, r12, r20, r21, r22, _, _, _, wx, wy, wz, vx, vy, vz) = K
        ws, wd = self._wind
        if ws != 0.0:
            vx, vy = relative_air_velocity((vx, vy), ws, wd)
        # Air-relative velocity of the chassis origin in V (R^T v).
        ux = r00 * vx + r10 * vy + r20 * vz
        uy = r01 * vx + r11 * vy + r21 * vz
        # Pitch about +y_V relative to the world horizontal: R_WB[2,0] = -sin(pitch_y).
        s = -r20
        pitch_y = math.asin(s if -1.0 < s < 1.0 else math.copysign(1.0, s))
        pitch_deg = -math.degrees(pitch_y)
        Mx, My, Mz, Fx, Fy, Fz = aero_wrench(p, ux, uy, pitch_deg)
        # To W, then shift the moment from the reference point to Bo: M_Bo = M + r x F.
        FX = r00 * Fx + r01 * Fy + r02 * Fz
        FY = r10 * Fx + r11 * Fy + r12 * Fz
        FZ = r20 * Fx + r21 * Fy + r22 * Fz
        MX = r00 * Mx + r01 * My + r02 * Mz
        MY = r10 * Mx + r11 * My + r12 * Mz
        MZ = r20 * Mx + r21 * My + r22 * Mz
        bx, bz = p.cop_reference_x_m, p.cop_reference_z_m
        lx = r00 * bx + r02 * bz; ly = r10 * bx + r12 * bz; lz = r20 * bx + r22 * bz
        MX += ly * FZ - lz * FY
        MY += lz * FX - lx * FZ
        MZ += lx * FY - ly * FX
        return (MX, MY, MZ, FX, FY, FZ), (math.hypot(Fx, Fy), -Fz, pitch_deg, ux, uy)

    def drive_torques(self, cmd, v, gear: int, cut: bool) -> tuple[float, float, float]:
        """(T_rl, T_rr, engine rpm) from the driver command and the rear spin rates."""
        p = self._pt
        w_rl, w_rr = v[self._corners[2][6]], v[self._corners[3][6]]
        w = 0.5 * (w_rl + w_rr)
        total = wheel_drive_torque(p, cmd[1], w, gear, cut)
        t_rl, t_rr = differential_split(p, total, w_rl, w_rr)
        return t_rl, t_rr, engine_rpm(p, w, gear)

    def compute(self, x: list[float], cmd: list[float], parts: dict | None = None, *,
                dampers: list[float] | None = None, gear_state: tuple[int, bool] | None = None):
        """Generalised forces (list of nv floats) and wheel data for state ``x``, command ``cmd``.

        ``dampers``: the 6 damper strokes (continuous state); None means the dampers carry no
        force (a static evaluation, as on the K&C rig). ``gear_state``: (gear, drive cut);
        None means the powertrain's initial gear, no shift. With ``parts`` (a dict), the
        spin-joint torques ``drive``, ``brake`` and ``rolling`` (4 each, N m), the aero
        generalised 6-vector ``aero`` and the damper forces ``damper`` (6, N) are stored in it.
        """
        nq = self._nq
        c0 = self._c0v
        K = chassis_kinematics(x, nq, c0)
        r02, r12, r22 = K[2], K[5], K[8]
        v = x[nq:]
        tau = [0.0] * self._nv
        wheel = [0.0] * 20
        steer_cmd = cmd[0]
        if self._pt is not None:
            gear, cut = gear_state if gear_state is not None else (self._pt.initial_gear, False)
            t_rl, t_rr, _ = self.drive_torques(cmd, v, gear, cut)
            drive = (0.0, 0.0, t_rl, t_rr)
        else:
            drive = (0.0, 0.0, cmd[1], cmd[2])
        tyres = self._tyres
        road = self._road
        vmin = self._vmin
        crr = self._crr
        kp, kd = self._kp, self._kd
        brk = (brake_torques(self._brakes, cmd[3], [v[c[6]] for c in self._corners])
               if self._brakes is not None else None)
        roll = [0.0] * 4
        fdamp = [0.0] * 6
        for i, corner in enumerate(self._corners):
            iv, sv, ispin = corner[3], corner[5], corner[6]
            (fz, alpha, kappa, fx, fy, mz, Fx, Fy, Fz, mx, my, mzz, ox, oy, oz, rx, ry, rz,
             ax_w, ay_w, az_w, sx, sy, sz, delta, q, qd, re) = corner_tyre(
                i, corner, K, x, v, road, tyres, vmin)
            steer_tyre = 0.0
            if fz > 0.0:
                # Chassis: moment about Bo = r x F + (moment about the wheel centre).
                tau[c0] += ry * Fz - rz * Fy + mx
                tau[c0 + 1] += rz * Fx - rx * Fz + my
                tau[c0 + 2] += rx * Fy - ry * Fx + mzz
                tau[c0 + 3] += Fx
                tau[c0 + 4] += Fy
                tau[c0 + 5] += Fz
                tau[iv] += Fx * ax_w + Fy * ay_w + Fz * az_w
                if sv >= 0:
                    steer_tyre = mx * r02 + my * r12 + mzz * r22
                    tau[sv] += steer_tyre
                tau[ispin] += mx * sx + my * sy + mzz * sz
                if crr:
                    roll[i] = -crr * fz * re * math.tanh(v[ispin] / ROLLING_SPIN_SCALE_RADPS)
                    tau[ispin] += roll[i]
            # Corner damper through its mount: F = k_m (x_shaft - d).
            if dampers is not None:
                ratio, km, inv = self._dampers[i]
                if inv is not None:
                    f = km * (ratio * q - dampers[i])
                    fdamp[i] = f
                    tau[iv] -= ratio * f
            tau[ispin] += drive[i]
            if brk is not None:
                tau[ispin] += brk[i]
            if sv >= 0:  # ideal steering actuator: cancel the tyre torque, PD on the angle
                tau[sv] += kp * (steer_cmd - delta) - kd * v[sv] - steer_tyre
            j = 5 * i
            wheel[j] = fz; wheel[j + 1] = alpha; wheel[j + 2] = kappa; wheel[j + 3] = fx
            wheel[j + 4] = fy
        corners = self._corners
        for k, (iL, iR, a_z, k3, c3, km3) in enumerate(self._axles):
            if k3 == 0.0 and c3 == 0.0:
                continue
            jL, jR = corners[iL][3], corners[iR][3]
            hgt = 0.5 * a_z * (x[corners[iL][2]] + x[corners[iR][2]])
            f = k3 * hgt
            if c3 > 0.0 and dampers is not None:
                fd = km3 * (hgt - dampers[4 + k])
                fdamp[4 + k] = fd
                f += fd
            f *= -0.5 * a_z
            tau[jL] += f
            tau[jR] += f
        aero_g = None
        if self._aero is not None:
            aero_g, _ = self.aero_generalized(K)
            for k in range(6):
                tau[c0 + k] += aero_g[k]
        if parts is not None:
            parts["drive"] = list(drive)
            parts["brake"] = list(brk) if brk is not None else [0.0] * 4
            parts["rolling"] = roll
            parts["aero"] = list(aero_g) if aero_g is not None else [0.0] * 6
            parts["damper"] = fdamp
        return tau, wheel

    def damper_rates(self, x: list[float], dampers: list[float]) -> list[float]:
        """d/dt of the damper strokes: the inverse damper curve at the mount force."""
        nq = self._nq
        out = [0.0] * 6
        corners = self._corners
        for i, (ratio, km, inv) in enumerate(self._dampers):
            if inv is None:  # no damper: the stroke follows the shaft, no force
                out[i] = ratio * x[nq + corners[i][3]]
            else:
                out[i] = damper_force(inv, km * (ratio * x[corners[i][2]] - dampers[i]))
        for k, (iL, iR, a_z, k3, c3, km3) in enumerate(self._axles):
            if c3 > 0.0:
                hgt = 0.5 * a_z * (x[corners[iL][2]] + x[corners[iR][2]])
                out[4 + k] = km3 * (hgt - dampers[4 + k]) / c3
            else:
                out[4 + k] = 0.5 * a_z * (x[nq + corners[iL][3]] + x[nq + corners[iR][3]])
        return out

    def _context_compute(self, context):
        x = self._state_port.Eval(context).tolist()
        cmd = self._command_port.Eval(context).tolist()
        d = context.get_continuous_state_vector().CopyToVector().tolist()
        gs = self.powertrain_state(context) if self._pt is not None else None
        return self.compute(x, cmd, dampers=d, gear_state=gs)

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = self._state_port.Eval(context).tolist()
        d = context.get_continuous_state_vector().CopyToVector().tolist()
        derivatives.get_mutable_vector().SetFromVector(self.damper_rates(x, d))

    def _UpdateGear(self, context, discrete_state):
        from pydrake.systems.framework import EventStatus

        gear, shift_end = context.get_discrete_state(self._gear_index).get_value().tolist()
        request = self._command_port.Eval(context)[2]
        new = gearbox_update(self._pt, int(gear), shift_end, request, context.get_time())
        if new is None:
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._gear_index).SetFromVector([float(new[0]), new[1]])
        return EventStatus.Succeeded()

    def _CalcGeneralizedForce(self, context, output):
        tau, _ = self._context_compute(context)
        output.set_value(tau)

    def _CalcWheelData(self, context, output):
        _, wheel = self._context_compute(context)
        output.set_value(wheel)

    def _CalcRpm(self, context, output):
        x = self._state_port.Eval(context).tolist()
        cmd = self._command_port.Eval(context).tolist()
        gear, cut = self.powertrain_state(context)
        output.SetAtIndex(0, self.drive_torques(cmd, x[self._nq:], gear, cut)[2])

    def _CalcGear(self, context, output):
        output.SetAtIndex(0, context.get_discrete_state(self._gear_index).get_value()[0])
