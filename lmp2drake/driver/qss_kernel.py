"""Compiled loops of the QSS speed profile: the g-g-V envelope's fixed points and the passes.

The physics is the one of :mod:`lmp2drake.driver.speed_profile` (its module docstring); this
module holds the loops that used to run there in plain Python, written once and compiled with
:func:`lmp2drake.core.jit.njit` (IEEE semantics, no fast-math: the envelope and the profile
are the same to the last bit as the interpreted loops they replace, and they still run as
plain Python with ``LMP2DRAKE_NO_JIT=1``). Every expression keeps the operand order of the
code it replaces, and ``min``/``max`` are written as Python's built-ins decide ties.

A tyre is passed as a tuple ``(kind, a, b, mu_y, mu_x, fz_N, fy_peak_N, fx_peak_N)``
(:func:`tyre_pack`): ``kind`` 0 is Pac89 (``a``/``b`` the coefficient vectors, ``mu_*`` the
peak scales), 1 a :class:`~lmp2drake.tyres.mf_peaks.PeakTable` (peaks interpolated over load,
as ``np.interp``). Units SI: N, m, m/s, m/s^2; pitch in deg (alpha_p, nose up +).
"""
from __future__ import annotations

import math

import numpy as np

from lmp2drake.core.jit import njit
from lmp2drake.tyres.mf_peaks import PeakTable
from lmp2drake.tyres.pac89 import _fx_factors, _fy_factors
from lmp2drake.vehicle.aero import aero_loads_p
from lmp2drake.vehicle.powertrain import wheel_drive_torque_p

_RAD_TO_DEG = 180.0 / math.pi     # what math.degrees multiplies by
_EMPTY = np.zeros(2)


def tyre_pack(props) -> tuple:
    """A Pac89 :class:`~lmp2drake.tyres.pac89.TyreProperties` or a
    :class:`~lmp2drake.tyres.mf_peaks.PeakTable` as the kernels' tyre tuple (module docstring)."""
    if isinstance(props, PeakTable):
        return (1, _EMPTY, _EMPTY, 1.0, 1.0, np.asarray(props.fz_N, float),
                np.asarray(props.fy_peak_N, float), np.asarray(props.fx_peak_N, float))
    return (0, np.asarray(props.a, float), np.asarray(props.b, float), float(props.mu_y_scale),
            float(props.mu_x_scale), _EMPTY, _EMPTY, _EMPTY)


@njit
def interp1(x, xp, fp):
    """``np.interp(x, xp, fp)`` for one float ``x`` (numpy's own steps, bit for bit)."""
    n = len(xp)
    if x < xp[0]:
        return fp[0]
    if x > xp[n - 1]:
        return fp[n - 1]
    lo = 0
    hi = n
    while lo < hi:        # j = the last index with xp[j] <= x
        mid = (lo + hi) // 2
        if x < xp[mid]:
            hi = mid
        else:
            lo = mid + 1
    j = lo - 1
    if j == n - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    y = slope * (x - xp[j]) + fp[j]
    if math.isnan(y):
        y = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(y) and fp[j] == fp[j + 1]:
            y = fp[j]
    return y


@njit
def peak_fy(tyre, fz_N):
    """Lateral peak (N) at load ``fz_N``: Pac89 ``D_y`` (camber-free) or the table's."""
    if fz_N <= 0.0:
        return 0.0
    if tyre[0] == 1:
        return interp1(fz_N, tyre[5], tyre[6])
    return _fy_factors(tyre[1], fz_N * 1e-3, 0.0, tyre[3])[2]


@njit
def peak_fx(tyre, fz_N):
    """Longitudinal peak (N) at load ``fz_N``: Pac89 ``D_x`` or the table's."""
    if fz_N <= 0.0:
        return 0.0
    if tyre[0] == 1:
        return interp1(fz_N, tyre[5], tyre[7])
    return _fx_factors(tyre[2], fz_N * 1e-3, tyre[4])[2]


@njit
def _min(a, b):
    return b if b < a else a      # Python's min(a, b)


@njit
def _max(a, b):
    return b if b > a else a      # Python's max(a, b)


@njit
def front_share(x_cop, x_front, x_rear):
    """Share of the downforce on the front axle for a centre of pressure at ``x_cop`` (m, V)."""
    return _min(_max((x_cop - x_rear) / (x_front - x_rear), 0.0), 1.0)


@njit
def ride_pitches(v, aero_p, pitch_static, c_f, c_r, x_front, x_rear, iterations):
    """Quasi-static alpha_p (deg) at each speed ``v`` (m/s): the fixed point aero load ->
    axle compression (per-wheel heave rates ``c_f``/``c_r``, N/m) -> pitch, from the static
    pitch (deg), relaxed by halves."""
    span = x_front - x_rear
    out = np.zeros(len(v))
    for i in range(len(v)):
        vi = v[i]
        p_i = pitch_static
        for _ in range(iterations):
            _, down, x_cop = aero_loads_p(aero_p, vi, 0.0, p_i)
            share_f = front_share(x_cop, x_front, x_rear)
            dz_f = 0.5 * down * share_f / c_f
            dz_r = 0.5 * down * (1.0 - share_f) / c_r
            p_new = pitch_static + _RAD_TO_DEG * ((dz_r - dz_f) / span)
            if abs(p_new - p_i) < 1e-7:
                break
            p_i = 0.5 * (p_i + p_new)
        out[i] = p_i
    return out


@njit
def lateral_capacity(axles, tyre, rear_tyre, fzf, fzr, iterations):
    """ay (m/s^2) where the weaker axle saturates (fixed point with lateral load transfer).
    ``axles``: (m_f, m_r, h, t_f, t_r) in kg and m."""
    m_f, m_r, h, t_f, t_r = axles
    ay = ay_new = 0.0
    for _ in range(iterations):
        dff = m_f * ay * h / t_f
        dfr = m_r * ay * h / t_r
        cap_f = peak_fy(tyre, fzf + dff) + peak_fy(tyre, fzf - dff)
        cap_r = peak_fy(rear_tyre, fzr + dfr) + peak_fy(rear_tyre, fzr - dfr)
        ay_new = _min(cap_f / m_f, cap_r / m_r)
        if abs(ay_new - ay) < 1e-9:
            break
        ay = ay_new
    return ay_new


@njit
def engine_force(pt_p, gear_ratios, final_drive, rev_limit_rpm, v, r_e):
    """Best full-throttle drive force (N) over the gears within the rev limit at ``v`` (m/s)."""
    omega = v / r_e
    best = 0.0
    for g in range(1, len(gear_ratios) + 1):
        rpm = omega * final_drive / gear_ratios[g - 1] * 60.0 / (2 * math.pi)
        if rpm > rev_limit_rpm:
            continue
        best = _max(best, wheel_drive_torque_p(pt_p, 1.0, omega, g, False) / r_e)
    return best


@njit
def drive_tyre_force(h, L, rear_tyre, fzr, iterations):
    """Traction limit (N) of the rear tyres with longitudinal load transfer."""
    F = F_new = 0.0
    for _ in range(iterations):
        F_new = 2.0 * peak_fx(rear_tyre, fzr + 0.5 * F * h / L)
        if abs(F_new - F) < 1e-6:
            break
        F = F_new
    return F_new


@njit
def brake_tyre_force(h, L, tyre, rear_tyre, fzf, fzr, front_torque_share, iterations):
    """Tyre-limited brake force (N) at a fixed balance: the first axle at its peak limits it."""
    F = F_new = 0.0
    for _ in range(iterations):
        dfz = 0.5 * F * h / L
        cap_f = 2.0 * peak_fx(tyre, fzf + dfz)
        cap_r = 2.0 * peak_fx(rear_tyre, fzr - dfz)
        if front_torque_share > 0.0:
            F_new = cap_f / front_torque_share
            if front_torque_share < 1.0:
                F_new = _min(F_new, cap_r / (1.0 - front_torque_share))
        else:
            F_new = cap_r / (1.0 - front_torque_share)
        if abs(F_new - F) < 1e-6:
            break
        F = F_new
    return F_new


@njit
def envelope_tables(v, pitches, aero_p, axle_geom, static_loads, mass_kg, tyre, rear_tyre,
                    pt_p, gear_ratios, final_drive, rev_limit_rpm, r_e, front_balance, crr,
                    gravity, iterations):
    """The envelope's force tables at the grid speeds ``v`` (m/s): (ay_max m/s^2, engine,
    rear-tyre drive, tyre-limited brake, drag + rolling resistance, all N).
    ``axle_geom``: (m_f, m_r, h, t_f, t_r, L, x_front, x_rear); ``static_loads``: (front, rear)
    per tyre, N."""
    m_f, m_r, h, t_f, t_r, L, x_front, x_rear = axle_geom
    fz_f0, fz_r0 = static_loads
    axles = (m_f, m_r, h, t_f, t_r)
    n = len(v)
    ay_max = np.zeros(n)
    f_eng = np.zeros(n)
    f_dt = np.zeros(n)
    f_btyre = np.zeros(n)
    f_res = np.zeros(n)
    for i in range(n):
        vi = v[i]
        drag, down, x_cop = aero_loads_p(aero_p, vi, 0.0, pitches[i])
        share_f = front_share(x_cop, x_front, x_rear)
        fzf = fz_f0 + 0.5 * down * share_f
        fzr = fz_r0 + 0.5 * down * (1.0 - share_f)
        ay_max[i] = lateral_capacity(axles, tyre, rear_tyre, fzf, fzr, iterations)
        f_eng[i] = engine_force(pt_p, gear_ratios, final_drive, rev_limit_rpm, vi, r_e)
        f_dt[i] = drive_tyre_force(h, L, rear_tyre, fzr, iterations)
        f_btyre[i] = brake_tyre_force(h, L, tyre, rear_tyre, fzf, fzr, front_balance, iterations)
        f_res[i] = drag + crr * (mass_kg * gravity + down)
    return ay_max, f_eng, f_dt, f_btyre, f_res


# --- the passes -----------------------------------------------------------------------------

@njit
def _lerp(t, j, w):
    return t[j] + (t[j + 1] - t[j]) * w


@njit
def _lookup(v, inv_dv, nv):
    """(index, weight) of speed ``v`` on the envelope grid (held at the last interval)."""
    x = v * inv_dv
    j = int(x)
    if j >= nv - 1:
        return nv - 2, 1.0
    return j, x - j


@njit
def _ellipse_share(i, v, j, w, ay_t, track, min_load):
    """Share of the friction ellipse left for ax at sample ``i`` and speed ``v``."""
    cos_g, kv_g, kap, fc = track[0], track[1], track[2], track[3]
    lam = cos_g[i] + v * v * kv_g[i]
    aym = _lerp(ay_t, j, w) * (lam if lam > min_load else min_load)
    e = (v * v * kap[i] / fc[i]) / aym if aym > 0.0 else 1.0
    return math.sqrt(1.0 - e * e) if e < 1.0 else 0.0


# ``tables``: the envelope's (ay_max, engine, drive tyre, brake torque, brake tyre, resistance)
# tables on its speed grid, 1 / grid step (s/m), mass (kg). ``track``: per sample
# (cos(atan(grade)), k_v / g (s^2/m^2), |curvature| (1/m), corner fraction, g sin(atan(grade))).
# ``limits``: (drive fraction, brake fraction, minimum normal-load factor).

@njit
def _accel(i, v, tables, track, limits):
    """Scaled drive acceleration (m/s^2) at sample ``i``, speed ``v``, minus g sin(grade)."""
    ay_t, fe_t, fdt_t, fr_t, m = tables[0], tables[1], tables[2], tables[5], tables[7]
    j, w = _lookup(v, tables[6], len(ay_t))
    el = _ellipse_share(i, v, j, w, ay_t, track, limits[2])
    a0 = (_min(_lerp(fe_t, j, w), _lerp(fdt_t, j, w)) - _lerp(fr_t, j, w)) / m
    return limits[0] * (a0 * el if a0 > 0.0 else a0) - track[4][i]


@njit
def _decel(i, v, tables, track, limits):
    """Scaled braking deceleration (m/s^2, positive) at sample ``i``, plus g sin(grade)."""
    ay_t, fbt_t, fbty_t, fr_t, m = tables[0], tables[3], tables[4], tables[5], tables[7]
    j, w = _lookup(v, tables[6], len(ay_t))
    el = _ellipse_share(i, v, j, w, ay_t, track, limits[2])
    fx = _min(_lerp(fbt_t, j, w), _lerp(fbty_t, j, w))
    return limits[1] * (fx + _lerp(fr_t, j, w)) / m * el + track[4][i]


@njit
def _heun(v2, a, b, braking, tables, track, limits, ds, end_sample):
    """Heun (RK2) step of d(v^2)/ds = 2 acc(v) from sample ``a`` towards ``b`` over ``ds``;
    the second stage at ``b`` (``end_sample``) or at ``a`` again; v^2 kept >= 0."""
    v0 = math.sqrt(_max(v2, 0.0))
    k1 = _decel(a, v0, tables, track, limits) if braking else _accel(a, v0, tables, track, limits)
    v2p = _max(v2 + 2.0 * ds * k1, 0.0)
    c = b if end_sample else a
    v1 = math.sqrt(v2p)
    k2 = _decel(c, v1, tables, track, limits) if braking else _accel(c, v1, tables, track, limits)
    return _max(v2 + ds * (k1 + k2), 0.0)


@njit
def _argmin(x):
    k = 0
    for i in range(1, len(x)):
        if x[i] < x[k]:
            k = i
    return k


@njit
def qss_passes(v2, tables, track, limits, ds, end_sample, i_start):
    """Forward and backward passes on ``v2`` (the apex speeds squared, m^2/s^2, modified in
    place and returned). Periodic (``i_start`` >= 0, the sample of the lowest apex speed): the
    forward pass starts there and goes round twice; otherwise (``i_start`` < 0) from sample 0
    (``v2[0]`` the start speed squared) to the end. The backward pass always wraps, from the
    lowest speed after the forward pass."""
    n = len(v2)
    if i_start >= 0:
        i0 = i_start
        steps = 2 * n
    else:
        i0 = 0
        steps = n - 1
    for j in range(steps):
        a = (i0 + j) % n
        b = (i0 + j + 1) % n
        nxt = _heun(v2[a], a, b, False, tables, track, limits, ds, end_sample)
        if nxt < v2[b]:
            v2[b] = nxt
    i0 = _argmin(v2)
    for j in range(2 * n):
        a = (i0 - j + 2 * n) % n
        b = (i0 - j - 1 + 2 * n) % n
        prv = _heun(v2[a], a, b, True, tables, track, limits, ds, end_sample)
        if prv < v2[b]:
            v2[b] = prv
    return v2
