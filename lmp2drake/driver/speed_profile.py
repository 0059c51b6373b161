"""Quasi-steady-state (QSS) speed profile: the car's g-g-V envelope and the classic three passes.

The envelope (:class:`GGVEnvelope`) is the car's own capability at each speed, built from the
same plain functions the simulation uses (Pac89 peak factors, aero map, engine curve, brake
torques), with no suspension dynamics:

- **Axle loads** per tyre: static (:func:`lmp2drake.vehicle.suspension.static_axle_loads`) plus the
  downforce split by the centre of pressure between the axles (``aero_loads`` at ONE
  representative pitch, by default the static pitch of :func:`lmp2drake.vehicle.model.static_pose`:
  the ride-height changes under aero load are not modelled here).
- **Lateral** ``ay_max(v)``: each axle must supply ``m_axle ay`` (``m_axle`` = static axle load
  / g, so the CoG position is respected). Its capacity is the sum of the two tyres' Pac89 peaks
  ``D_y(Fz)`` with the lateral load transfer ``dFz = m_axle ay h / track`` (rigid chassis; the
  roll-stiffness distribution taken equal to the weight distribution). ``ay_max`` is the
  largest ``ay`` both axles can hold: the axle that saturates first sets it.
- **Drive** ``ax_drive(v)``: ``min(F_engine, F_rear_tyres) - drag - rolling``, over ``m``.
  ``F_engine`` is the full-throttle tractive force in the best gear whose engine speed lies
  between idle and the rev limit (:func:`lmp2drake.vehicle.powertrain.wheel_drive_torque` / r_e);
  ``F_rear_tyres`` the two rear peaks ``D_x`` with the longitudinal load transfer
  ``F h / L``.
- **Brake** ``ax_brake(v)`` (a positive deceleration): ``min(F_brake_torque, F_tyres) + drag +
  rolling``, over ``m``. ``F_brake_torque`` is the full-command torque over r_e
  (:func:`lmp2drake.vehicle.brakes.brake_force_N`); ``F_tyres`` is the largest total the fixed brake
  balance allows before the first axle's peak ``D_x`` (with load transfer) is reached. Engine
  braking is left out (conservative).
- **Combined** (friction ellipse on the net accelerations, the classic g-g-V form): at
  lateral use ``e = ay / ay_max(v)`` the net drive acceleration (when positive) and the
  braking deceleration shrink by ``sqrt(1 - e^2)``. At the apex (``e = 1``) the speed is
  held: the power to overcome drag there is taken to cost no grip, so the apex speed is the
  pure-lateral ``v^2 |k| = ay_max(v)``.

Grade enters the passes as ``g sin(atan(grade))`` (``grade = dz/ds``). The normal load is
scaled by ``lam = cos(atan(grade)) + v^2 k_v / g`` (``k_v = d(grade)/ds``, negative over a
crest): the lateral limit used at a sample is ``lam ay_max(v)`` (apex speeds and the
ellipse); the longitudinal maxima are not scaled (the drive is mostly power limited and the
brakes torque limited).

**Limit scaling** (:class:`DriverLimits`, SmartDriver-like fractions of the capability): the
envelope is scaled along each half-axis. With ``f_c`` = ``corner_left`` where the track
curvature is > 0 (turning left) and ``corner_right`` where it is < 0, and ``f_d``/``f_b`` the
drive/brake fractions::

    ay_lim(v)      = f_c * ay_max(v)
    ax_lim(v, ay)  = f_d * ax_drive(v, ay / f_c)         (accelerating, net of drag/rolling)
    ab_lim(v, ay)  = f_b * ax_brake(v, ay / f_c)         (braking, including drag/rolling)

so the scaled ellipse has half-axes ``f_c ay_max`` and ``f_d ax_drive`` / ``f_b ax_brake``, and
at the apex of a corner (``ay = ay_lim``) no longitudinal acceleration is left.

The envelope's fixed points and the passes run compiled, written once in
:mod:`lmp2drake.driver.qss_kernel` (bit for bit the interpreted loops they replaced).

Units SI; speeds m/s, accelerations m/s^2 (positive numbers), distances m along the track.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
import numpy as np

from lmp2drake.core.errors import InputError
from lmp2drake.core.units import GRAVITY
from lmp2drake.driver import qss_kernel
from lmp2drake.tyres.mf_file import MFTyre
from lmp2drake.tyres.mf_peaks import peak_table
from lmp2drake.tyres.pac89 import TyreProperties, effective_rolling_radius
from lmp2drake.tyres.sets import ROLLING_RESISTANCE_COEFF
from lmp2drake.vehicle.aero import AeroParams, aero_array
from lmp2drake.vehicle.brakes import BrakeParams, brake_force_N
from lmp2drake.vehicle.model import VehicleModel, static_pose
from lmp2drake.vehicle.powertrain import PowertrainParams, powertrain_array

# A (docs/assumptions.d/driver.md): speed grid of the envelope tables.
ENVELOPE_V_MAX_MPS = 110.0
ENVELOPE_DV_MPS = 0.25
_LOAD_TRANSFER_ITERATIONS = 30
# A: vertical curvature of the track averaged over 20 m (the grade is already smoothed);
# the normal-load factor is kept >= 0.2 (a crest taken flat out never unloads the car fully).
VERTICAL_CURVATURE_SMOOTH_M = 20.0
MIN_LOAD_FACTOR = 0.2


@dataclass
class DriverLimits:
    """SmartDriver-like limits as fractions (0..1] of the car's capability."""

    drive: float = field(default=1.0, metadata={"max": 1.0})
    brake: float = field(default=1.0, metadata={"max": 1.0})
    corner_left: float = field(default=1.0, metadata={"max": 1.0})
    corner_right: float = field(default=1.0, metadata={"max": 1.0})

    def validate(self, source: str = "limits") -> None:
        for key in ("drive", "brake", "corner_left", "corner_right"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 < v <= 1.0):
                raise InputError(f"{source}: {key}: expected a fraction in (0, 1], found {v!r}")


#: Table 4.1 (tuned SmartDriver parameters for the validation lap).
VALIDATION = DriverLimits(drive=0.90, brake=0.85, corner_left=0.97, corner_right=0.97)
#: Section 5.1 (the stable set used for every DOE run).
DOE = DriverLimits(drive=0.55, brake=0.70, corner_left=0.70, corner_right=0.70)


@dataclass(frozen=True)
class _AxleData:
    """What the envelope needs of the car: masses, static loads (per tyre, N), lengths (m)."""

    mass_kg: float
    m_f: float
    m_r: float
    fz_f0: float
    fz_r0: float
    h: float
    L: float
    t_f: float
    t_r: float
    x_front: float
    x_rear: float

    @classmethod
    def of(cls, vehicle: VehicleModel) -> "_AxleData":
        setup = vehicle.setup
        fz_f0, fz_r0 = vehicle.static_loads_N
        return cls(mass_kg=vehicle.car.total_mass_kg, m_f=2.0 * fz_f0 / GRAVITY,
                   m_r=2.0 * fz_r0 / GRAVITY, fz_f0=fz_f0, fz_r0=fz_r0,
                   h=vehicle.car.chassis.cog_height_m, L=setup.wheelbase_m,
                   t_f=setup.front.track_m, t_r=setup.rear.track_m,
                   x_front=setup.corners[0].wheel_centre_V[0],
                   x_rear=setup.corners[2].wheel_centre_V[0])


def _ride_pitch_deg(vehicle: VehicleModel, tyre, aero, v, pitch_deg: float | None) -> np.ndarray:
    """alpha_p (deg, nose up +) at each grid speed: fixed, or the quasi-static ride attitude.

    Per-wheel vertical rate in heave = corner wheel rate + half the axle's third-spring rate,
    in series with the tyre; a fixed point of aero load -> axle compression -> pitch.
    """
    if pitch_deg is not None:
        return np.full(len(v), float(pitch_deg))
    setup = vehicle.setup
    axles = _AxleData.of(vehicle)
    kt = tyre.vertical_stiffness_N_per_m
    k_w = [ax.wheel_rate_N_per_m + 0.5 * ax.third_rate_N_per_m for ax in (setup.front, setup.rear)]
    c_f, c_r = (1.0 / (1.0 / k + 1.0 / kt) for k in k_w)
    _, theta = static_pose(setup, kt, tyre.unloaded_radius_m)
    pitch_static = -math.degrees(theta)
    return qss_kernel.ride_pitches(np.asarray(v, float), aero_array(aero), pitch_static, c_f, c_r,
                                   axles.x_front, axles.x_rear, _LOAD_TRANSFER_ITERATIONS)


class GGVEnvelope:
    """The car's g-g-V envelope tabulated on a speed grid (see the module docstring).

    Build with :meth:`from_vehicle`. Query with :meth:`ay_max`, :meth:`ax_drive`,
    :meth:`ax_brake` (scalars or arrays, m/s^2, positive) and the per-speed force tables.
    """

    def __init__(self, *, v, mass_kg, ay_max, f_engine, f_drive_tyre, f_brake_torque,
                 f_brake_tyre, f_resist, description: dict | None = None):
        self.v = np.asarray(v, float)
        self.mass_kg = float(mass_kg)
        self.ay_max_table = np.asarray(ay_max, float)
        self.f_engine = np.asarray(f_engine, float)
        self.f_drive_tyre = np.asarray(f_drive_tyre, float)
        self.f_brake_torque = np.asarray(f_brake_torque, float)
        self.f_brake_tyre = np.asarray(f_brake_tyre, float)
        self.f_resist = np.asarray(f_resist, float)
        self.description = dict(description or {})
        #: alpha_p (deg, nose up +) used for the aero map at each grid speed
        self.pitch_deg = np.asarray(self.description.get("pitch_deg", np.zeros(len(self.v))), float)
        ax = (np.minimum(self.f_engine, self.f_drive_tyre) - self.f_resist) / self.mass_kg
        # Top speed: the first grid speed where the net drive acceleration is no longer > 0.
        neg = np.nonzero(ax[1:] <= 0.0)[0]
        if len(neg):
            i = neg[0] + 1
            a0, a1 = ax[i - 1], ax[i]
            self.v_top = float(self.v[i - 1] + (self.v[i] - self.v[i - 1]) * a0 / (a0 - a1))
        else:
            self.v_top = float(self.v[-1])

    # --- construction ---------------------------------------------------------------------
    @classmethod
    def from_vehicle(cls, vehicle: VehicleModel, *, tyre: TyreProperties | None = None,
                     rear_tyre: TyreProperties | None = None, aero: AeroParams | None = None,
                     powertrain: PowertrainParams | None = None, brakes: BrakeParams | None = None,
                     pitch_deg: float | None = None,
                     rolling_resistance: float | None = None) -> "GGVEnvelope":
        """Envelope of ``vehicle`` (:class:`~lmp2drake.vehicle.model.VehicleModel`).

        ``tyre`` / ``rear_tyre``: :class:`~lmp2drake.tyres.pac89.TyreProperties` (or MF
        :class:`~lmp2drake.tyres.mf_file.MFTyre`: peaks found over slip) of the front
        and rear tyres (default the vehicle's own, with its grip scales; ``rear_tyre``
        defaults to ``tyre`` when only ``tyre`` is given); ``aero``/``powertrain``/``brakes``:
        parameter dataclasses (default the car's own); ``pitch_deg``: a fixed alpha_p for the
        aero map (deg, nose up +; default: the quasi-static ride attitude at each speed, see
        the module docstring); ``rolling_resistance``: coefficient (default
        :data:`lmp2drake.tyres.sets.ROLLING_RESISTANCE_COEFF`).
        """
        car = vehicle.car
        if tyre is None:
            tyre = vehicle.front_tyre
            rear_tyre = rear_tyre if rear_tyre is not None else vehicle.rear_tyre
        rear_tyre = rear_tyre if rear_tyre is not None else tyre
        aero = aero if aero is not None else car.aero
        pt = powertrain if powertrain is not None else car.powertrain
        brakes = brakes if brakes is not None else car.brakes
        crr = ROLLING_RESISTANCE_COEFF if rolling_resistance is None else float(rolling_resistance)
        aero.validate("GGVEnvelope.aero")
        pt.validate("GGVEnvelope.powertrain")
        brakes.validate("GGVEnvelope.brakes")
        axles = _AxleData.of(vehicle)
        if isinstance(rear_tyre, MFTyre):
            r_e = rear_tyre.effective_rolling_radius(axles.fz_r0)
        else:
            r_e = effective_rolling_radius(rear_tyre, axles.fz_r0)
        v = np.arange(0.0, ENVELOPE_V_MAX_MPS + 0.5 * ENVELOPE_DV_MPS, ENVELOPE_DV_MPS)
        pitches = _ride_pitch_deg(vehicle, tyre, aero, v, pitch_deg)
        # MF tyres: the peaks over slip, tabulated once per tyre (lmp2drake.tyres.mf_peaks).
        if isinstance(tyre, MFTyre):
            tyre = peak_table(tyre)
        if isinstance(rear_tyre, MFTyre):
            rear_tyre = peak_table(rear_tyre)
        geom = (axles.m_f, axles.m_r, axles.h, axles.t_f, axles.t_r, axles.L, axles.x_front,
                axles.x_rear)
        ay_max, f_eng, f_dt, f_btyre, f_res = qss_kernel.envelope_tables(
            v, pitches, aero_array(aero), geom, (axles.fz_f0, axles.fz_r0), axles.mass_kg,
            qss_kernel.tyre_pack(tyre), qss_kernel.tyre_pack(rear_tyre), powertrain_array(pt),
            np.asarray(pt.gear_ratios, float), float(pt.final_drive_ratio),
            float(pt.rev_limit_rpm), r_e, float(brakes.front_balance), crr, GRAVITY,
            _LOAD_TRANSFER_ITERATIONS)
        f_bt = np.full(len(v), brake_force_N(brakes, 1.0, r_e))
        desc = {"pitch_deg": pitches, "rolling_radius_m": r_e, "mass_kg": axles.mass_kg,
                "axle_mass_kg": (axles.m_f, axles.m_r), "static_tyre_load_N": (axles.fz_f0, axles.fz_r0),
                "cog_height_m": axles.h, "wheelbase_m": axles.L, "track_m": (axles.t_f, axles.t_r)}
        return cls(v=v, mass_kg=axles.mass_kg, ay_max=ay_max, f_engine=f_eng, f_drive_tyre=f_dt,
                   f_brake_torque=f_bt, f_brake_tyre=f_btyre, f_resist=f_res, description=desc)

    # --- queries ----------------------------------------------------------------------------
    def _at(self, table, v):
        return np.interp(v, self.v, table)

    def ay_max(self, v):
        """Peak steady lateral acceleration (m/s^2) at speed ``v`` (m/s)."""
        return self._at(self.ay_max_table, v)

    def _ellipse(self, v, ay):
        e = np.clip(np.abs(ay) / np.maximum(self.ay_max(v), 1e-9), 0.0, 1.0)
        return np.sqrt(1.0 - e * e)

    def ax_drive(self, v, ay=0.0):
        """Net forward acceleration (m/s^2) at full throttle, speed ``v``, lateral use ``ay``.

        Negative above the top speed (drag exceeds the drive force)."""
        a = (np.minimum(self._at(self.f_engine, v), self._at(self.f_drive_tyre, v))
             - self._at(self.f_resist, v)) / self.mass_kg
        return np.where(a > 0.0, a * self._ellipse(v, ay), a)

    def ax_brake(self, v, ay=0.0):
        """Deceleration (m/s^2, positive) at full brake, speed ``v``, lateral use ``ay``."""
        fb = np.minimum(self._at(self.f_brake_torque, v), self._at(self.f_brake_tyre, v))
        return (fb + self._at(self.f_resist, v)) / self.mass_kg * self._ellipse(v, ay)


def _corner_fraction(curvature: np.ndarray, limits: DriverLimits) -> np.ndarray:
    return np.where(curvature >= 0.0, limits.corner_left, limits.corner_right)


def vertical_load_factor(track, smooth_m: float = VERTICAL_CURVATURE_SMOOTH_M):
    """(cos(atan(grade)), vertical curvature d(grade)/ds in 1/m) per sample; the normal load
    factor at speed v is ``cos + v^2 k_v / g`` (crest: k_v < 0, less grip). k_v is the
    periodic central difference of the grade, averaged over ``smooth_m``."""
    grade = np.asarray(track.grade, float)
    ds = float(track.ds)
    kv = (np.roll(grade, -1) - np.roll(grade, 1)) / (2.0 * ds)
    w = max(1, int(round(smooth_m / ds)))
    if w > 1:
        kern = np.ones(w) / w
        kv = np.convolve(np.concatenate([kv[-w:], kv, kv[:w]]), kern, mode="same")[w:-w]
    return np.cos(np.arctan(grade)), kv


def apex_speeds(envelope: GGVEnvelope, curvature, limits: DriverLimits, cos_grade=None,
                vertical_curvature=None) -> np.ndarray:
    """Curvature-limited speeds (m/s): the largest v with ``v^2 |k| <= f_c lam(v) ay_max(v)``,
    ``lam = cos_grade + v^2 k_v / g`` (1 without the optional arrays), capped at the envelope's
    top speed; by bisection."""
    k = np.abs(np.asarray(curvature, float))
    fc = _corner_fraction(np.asarray(curvature, float), limits)
    cg = np.ones(k.shape) if cos_grade is None else np.asarray(cos_grade, float)
    kv = np.zeros(k.shape) if vertical_curvature is None else np.asarray(vertical_curvature, float)

    def lam(v, c, q):
        return np.maximum(c + v * v * q / GRAVITY, MIN_LOAD_FACTOR)

    v_top = envelope.v_top
    out = np.full(k.shape, v_top)
    need = fc * lam(v_top, cg, kv) * envelope.ay_max(v_top) < v_top * v_top * k
    if np.any(need):
        lo = np.zeros(int(need.sum()))
        hi = np.full(lo.shape, v_top)
        kk, ff, cc, qq = k[need], fc[need], cg[need], kv[need]
        for _ in range(50):      # bisection on g(v) = f lam ay_max(v) - v^2 k
            mid = 0.5 * (lo + hi)
            ok = ff * lam(mid, cc, qq) * envelope.ay_max(mid) >= mid * mid * kk
            lo = np.where(ok, mid, lo)
            hi = np.where(ok, hi, mid)
        out[need] = lo
    return out


#: Heun stages of the passes: ``heun`` evaluates the second stage with the end sample's
#: curvature and grade (second order in ds); ``heun_start`` uses the start sample's in both
#: stages (first order: 59.750 / 59.688 / 59.658 s at 1 / 0.5 / 0.25 m on Zwartkops, issue 15),
#: kept so the fixed-duration runs of the committed studies reproduce bit for bit.
STEPS = ("heun", "heun_start")


def speed_profile(track, envelope: GGVEnvelope, limits: DriverLimits, *,
                  v_start: float | None = None, step: str = "heun") -> tuple[np.ndarray, np.ndarray]:
    """QSS target speed (m/s) at every track sample: ``(s, v_target)`` on ``track.s``.

    Apex pass (curvature limit), forward pass (scaled drive envelope minus ``g sin`` of the
    grade) and backward pass (scaled brake envelope plus ``g sin`` of the grade), each an RK2
    integration of ``d(v^2)/ds = 2 a`` over the track's ~1 m samples. Periodic (a flying lap)
    unless ``v_start`` is given, in which case the forward pass starts from ``v_start`` at
    ``s = 0`` while the backward pass still wraps (the lap continues). ``step``: one of
    :data:`STEPS` (``heun``, second order, unless a committed result must reproduce).
    """
    limits.validate("speed_profile.limits")
    if step not in STEPS:
        raise InputError(f"speed_profile: step: expected one of {', '.join(STEPS)}, found {step!r}")
    end_sample = step == "heun"
    kappa = np.asarray(track.curvature, float)
    grade = np.asarray(track.grade, float)
    ds = float(track.ds)
    fc = _corner_fraction(kappa, limits)
    cos_g, kv = vertical_load_factor(track)
    v_apex = apex_speeds(envelope, kappa, limits, cos_g, kv)
    g_sin = GRAVITY * np.sin(np.arctan(grade))
    vg = envelope.v
    tables = (envelope.ay_max_table, envelope.f_engine, envelope.f_drive_tyre,
              envelope.f_brake_torque, envelope.f_brake_tyre, envelope.f_resist,
              1.0 / (vg[1] - vg[0]), envelope.mass_kg)
    track_arrays = (cos_g, kv / GRAVITY, np.abs(kappa), np.asarray(fc, float), g_sin)
    v2 = v_apex * v_apex
    # Forward pass. Periodic: start where the apex speed is lowest (that point is limited by
    # curvature in the final profile) and go round twice so the wrap is consistent.
    # The backward pass always wraps (braking for turn 1 of the next lap is needed at the end).
    if v_start is None:
        i_start = int(np.argmin(v_apex))
    else:
        if not (math.isfinite(v_start) and v_start >= 0.0):
            raise InputError(f"speed_profile: v_start: expected a finite speed >= 0 m/s, "
                             f"found {v_start!r}")
        v2[0] = float(v_start) ** 2
        i_start = -1
    v2 = qss_kernel.qss_passes(v2, tables, track_arrays, (float(limits.drive),
                               float(limits.brake), MIN_LOAD_FACTOR), ds, end_sample, i_start)
    return np.asarray(track.s, float).copy(), np.sqrt(np.asarray(v2))


def profile_lap_time(s, v, length: float) -> float:
    """Time (s) to cover one lap at the profile speed, ``sum ds / v_mean`` per interval."""
    s = np.asarray(s, float)
    v = np.asarray(v, float)
    ds = np.diff(np.append(s, length))
    v_mean = 0.5 * (v + np.roll(v, -1))
    return float(np.sum(ds / np.maximum(v_mean, 1e-6)))


def profile_distance_in(s, v, length: float, duration_s: float, v_start_index: int = 0) -> float:
    """Distance (m) covered in ``duration_s`` following the profile from sample 0 (laps wrap)."""
    s = np.asarray(s, float)
    v = np.asarray(v, float)
    ds = np.diff(np.append(s, length))
    v_mean = 0.5 * (v + np.roll(v, -1))
    dt = ds / np.maximum(v_mean, 1e-6)
    t = 0.0
    dist = 0.0
    n = len(s)
    i = v_start_index
    while True:
        if t + dt[i] >= duration_s:
            return dist + ds[i] * (duration_s - t) / dt[i]
        t += dt[i]
        dist += ds[i]
        i = (i + 1) % n
