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

Inputs:
- ``plant_state``: the plant state vector ``[q; v]``;
- ``command``: ``[steer_rad, drive_torque_rl_Nm, drive_torque_rr_Nm, brake_torque_scale]``
  (road-wheel steer angle, + = left; rear drive torques from the powertrain; brake command
  0..1).

Outputs:
- ``generalized_force``: ``nv`` vector for the plant's applied-generalized-force input;
- ``wheel_data``: per corner ``[fz, alpha, kappa, fx, fy]`` (N, rad, -, N, N), 20 values.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from .car import damper_force
from .plant import CarModel
from .suspension import poly_eval

WHEEL_DATA_FIELDS = ("fz_N", "alpha_rad", "kappa", "fx_N", "fy_N")


@dataclass
class SteeringServo:
    """PD servo that holds the steer joints at the commanded road-wheel angle.

    Gains give a ~12 Hz, well-damped mode with the wheel's diametral inertia; the tyre
    aligning moment deflects it by under 0.1 deg at 100 Nm.
    """

    kp_Nm_per_rad: float = 6.0e4
    kd_Nms_per_rad: float = 3.0e2


class LinearVerticalTyre:
    """Vertical-only tyre: a radial spring/damper with lift-off, no horizontal force.

    For the plant checks of issue 2 (static equilibrium, wheel rate, energy).
    """

    def __init__(self, radius_m: float, stiffness_N_per_m: float, damping_Ns_per_m: float = 0.0):
        self.radius_m = radius_m
        self.k = stiffness_N_per_m
        self.stiffness_N_per_m = stiffness_N_per_m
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

    def vertical(self, deflection_m: float, rate_mps: float) -> float:
        return self._vertical(self._p0, deflection_m, rate_mps)

    def rolling_radius(self, fz_N: float) -> float:
        return self._rolling(self._p0, fz_N)

    def horizontal(self, corner: int, fz_N: float, alpha_rad: float, kappa: float,
                   gamma_rad: float) -> tuple[float, float, float]:
        return self._forces(self._props[corner], fz_N, alpha_rad, kappa, gamma_rad)


class CarForces(LeafSystem):
    """All non-gravity forces on the car, as generalised forces. See the module docstring."""

    def __init__(self, model: CarModel, road, tyres, *, aero=None, steering: SteeringServo | None = None,
                 min_speed_mps: float = 1.0):
        super().__init__()
        self.set_name("car_forces")
        self._model = model
        self._road = road
        self._tyres = tyres
        self._aero = aero
        self._steer = steering or SteeringServo()
        self._vmin = min_speed_mps
        nx = model.nq + model.nv
        self._nq, self._nv = model.nq, model.nv
        self._state_port = self.DeclareVectorInputPort("plant_state", nx)
        self._command_port = self.DeclareVectorInputPort("command", 4)
        self._force_port = self.DeclareVectorOutputPort(
            "generalized_force", model.nv, self._CalcGeneralizedForce,
            prerequisites_of_calc={self.all_input_ports_ticket()})
        self._wheel_port = self.DeclareVectorOutputPort(
            "wheel_data", 20, self._CalcWheelData,
            prerequisites_of_calc={self.all_input_ports_ticket()})
        # Flatten the setup into plain tuples for the hot loop.
        s = model.setup
        self._corners = []
        for i, c in enumerate(s.corners):
            steer_q = model.steer_q[i] if i < 2 else -1
            steer_v = model.steer_v[i] - model.nq if i < 2 else -1
            self._corners.append((
                c.wheel_centre_V, c.travel_axis_V, model.travel_q[i], model.travel_v[i] - model.nq,
                steer_q, steer_v, model.spin_v[i] - model.nq, c.damper_ratio, c.damper_table,
                c.camber_poly, c.toe_poly, c.side, c.travel_axis_V[2]))
        self._axles = []
        for axle, (iL, iR) in ((s.front, (0, 1)), (s.rear, (2, 3))):
            self._axles.append((iL, iR, axle.axis_a_z, axle.third_rate_N_per_m,
                                axle.third_damping_Ns_per_m))
        self._c0v = model.chassis_v0 - model.nq
        self._last = None

    # -- ports --------------------------------------------------------------------------
    def plant_state_input_port(self):
        return self._state_port

    def command_input_port(self):
        return self._command_port

    def generalized_force_output_port(self):
        return self._force_port

    def wheel_data_output_port(self):
        return self._wheel_port

    # -- physics -------------------------------------------------------------------------
    def compute(self, x: list[float], cmd: list[float]):
        """Generalised forces (list of nv floats) and wheel data for state ``x``, command ``cmd``."""
        nq = self._nq
        qw, qx, qy, qz = x[0], x[1], x[2], x[3]
        inv = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw *= inv; qx *= inv; qy *= inv; qz *= inv
        # R_WB (rows).
        r00 = 1 - 2 * (qy * qy + qz * qz); r01 = 2 * (qx * qy - qw * qz); r02 = 2 * (qx * qz + qw * qy)
        r10 = 2 * (qx * qy + qw * qz); r11 = 1 - 2 * (qx * qx + qz * qz); r12 = 2 * (qy * qz - qw * qx)
        r20 = 2 * (qx * qz - qw * qy); r21 = 2 * (qy * qz + qw * qx); r22 = 1 - 2 * (qx * qx + qy * qy)
        px, py, pz = x[4], x[5], x[6]
        v = x[nq:]
        c0 = self._c0v
        wx, wy, wz = v[c0], v[c0 + 1], v[c0 + 2]
        vx, vy, vz = v[c0 + 3], v[c0 + 4], v[c0 + 5]
        tau = [0.0] * self._nv
        wheel = [0.0] * 20
        steer_cmd = cmd[0]
        drive = (0.0, 0.0, cmd[1], cmd[2])
        tyres = self._tyres
        road = self._road
        vmin = self._vmin
        for i, (wc, ax, iq, iv, sq, sv, ispin, dratio, dtable, cpoly, tpoly, side, a_z) in \
                enumerate(self._corners):
            q = x[iq]
            qd = v[iv]
            # Wheel centre in B and W.
            bx = wc[0] + ax[0] * q; by = wc[1] + ax[1] * q; bz = wc[2] + ax[2] * q
            rx = r00 * bx + r01 * by + r02 * bz
            ry = r10 * bx + r11 * by + r12 * bz
            rz = r20 * bx + r21 * by + r22 * bz
            cx, cy, cz = px + rx, py + ry, pz + rz
            # Velocity of the wheel centre in W.
            ax_w = r00 * ax[0] + r01 * ax[1] + r02 * ax[2]
            ay_w = r10 * ax[0] + r11 * ax[1] + r12 * ax[2]
            az_w = r20 * ax[0] + r21 * ax[1] + r22 * ax[2]
            ucx = vx + wy * rz - wz * ry + ax_w * qd
            ucy = vy + wz * rx - wx * rz + ay_w * qd
            ucz = vz + wx * ry - wy * rx + az_w * qd
            # Heading of the wheel plane in B: steer joint + kinematic toe (toe-in +).
            zt = a_z * q
            delta = x[sq] if sq >= 0 else 0.0
            psi = delta - side * poly_eval(tpoly, zt)
            cps, sps = math.cos(psi), math.sin(psi)
            # Wheel forward and spin axes in W.
            hx = r00 * cps + r01 * sps; hy = r10 * cps + r11 * sps; hz = r20 * cps + r21 * sps
            sx = -r00 * sps + r01 * cps; sy = -r10 * sps + r11 * cps; sz = -r20 * sps + r21 * cps
            h, nxr, nyr, nzr = road.height_and_normal(cx, cy)
            # Distance from the wheel centre to the road plane (through (cx, cy, h)) along n.
            dist = (cz - h) * nzr
            r0 = tyres.radius_m
            defl = r0 - dist
            spin_rate = v[ispin] + wx * sx + wy * sy + wz * sz
            fz = fx = fy = mz = 0.0
            alpha = kappa = 0.0
            if defl > 0.0:
                vn = ucx * nxr + ucy * nyr + ucz * nzr
                fz = tyres.vertical(defl, -vn)
            if fz > 0.0:
                # Tyre frame: xt = heading projected on the road plane, yt = n x xt.
                d = hx * nxr + hy * nyr + hz * nzr
                tx, ty, tz = hx - d * nxr, hy - d * nyr, hz - d * nzr
                tn = 1.0 / math.sqrt(tx * tx + ty * ty + tz * tz)
                tx *= tn; ty *= tn; tz *= tn
                yx = nyr * tz - nzr * ty; yy = nzr * tx - nxr * tz; yz = nxr * ty - nyr * tx
                vlong = ucx * tx + ucy * ty + ucz * tz
                vlat = ucx * yx + ucy * yy + ucz * yz
                re = tyres.rolling_radius(fz)
                denom = abs(vlong)
                if denom < vmin:
                    denom = vmin
                kappa = (spin_rate * re - vlong) / denom
                alpha = math.atan2(-vlat, denom)   # ISO: + when the wheel slides to the right
                # ISO inclination: + tilts the top to -y; negative camber (top inboard) is + on the left.
                gamma = -side * poly_eval(cpoly, zt)
                fx, fy, mz = tyres.horizontal(i, fz, alpha, kappa, gamma)
                # Contact point relative to the wheel centre: -(r0 - defl) n.
                rl = r0 - defl
                ox, oy, oz = -rl * nxr, -rl * nyr, -rl * nzr
                Fx = fx * tx + fy * yx + fz * nxr
                Fy = fx * ty + fy * yy + fz * nyr
                Fz = fx * tz + fy * yz + fz * nzr
                # Moment about the wheel centre: o x F + Mz n.
                mx = oy * Fz - oz * Fy + mz * nxr
                my = oz * Fx - ox * Fz + mz * nyr
                mzz = ox * Fy - oy * Fx + mz * nzr
                # Chassis: force at the contact point, moment about Bo.
                lx, ly, lz = rx + ox, ry + oy, rz + oz
                tau[c0] += ly * Fz - lz * Fy + mz * nxr
                tau[c0 + 1] += lz * Fx - lx * Fz + mz * nyr
                tau[c0 + 2] += lx * Fy - ly * Fx + mz * nzr
                tau[c0 + 3] += Fx
                tau[c0 + 4] += Fy
                tau[c0 + 5] += Fz
                tau[iv] += Fx * ax_w + Fy * ay_w + Fz * az_w
                if sv >= 0:
                    tau[sv] += mx * r02 + my * r12 + mzz * r22
                tau[ispin] += mx * sx + my * sy + mzz * sz
            # Corner damper.
            tau[iv] -= dratio * damper_force(dtable, dratio * qd)
            # Drive torque on the spin joint.
            tau[ispin] += drive[i]
            # Steering servo.
            if sv >= 0:
                tau[sv] += self._steer.kp_Nm_per_rad * (steer_cmd - delta) - self._steer.kd_Nms_per_rad * v[sv]
            j = 5 * i
            wheel[j] = fz; wheel[j + 1] = alpha; wheel[j + 2] = kappa; wheel[j + 3] = fx
            wheel[j + 4] = fy
        # Third (heave) elements.
        corners = self._corners
        for iL, iR, a_z, k3, c3 in self._axles:
            if k3 == 0.0 and c3 == 0.0:
                continue
            qL, qR = x[corners[iL][2]], x[corners[iR][2]]
            vL, vR = v[corners[iL][3]], v[corners[iR][3]]
            hgt = 0.5 * a_z * (qL + qR)
            hdot = 0.5 * a_z * (vL + vR)
            f = -0.5 * a_z * (k3 * hgt + c3 * hdot)
            tau[corners[iL][3]] += f
            tau[corners[iR][3]] += f
        return tau, wheel

    def _CalcGeneralizedForce(self, context, output):
        x = self._state_port.Eval(context).tolist()
        cmd = self._command_port.Eval(context).tolist()
        tau, _ = self.compute(x, cmd)
        output.set_value(tau)

    def _CalcWheelData(self, context, output):
        x = self._state_port.Eval(context).tolist()
        cmd = self._command_port.Eval(context).tolist()
        _, wheel = self.compute(x, cmd)
        output.set_value(wheel)
