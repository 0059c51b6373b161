"""Diagnosis stage 3: fit a cause with the simulation in the loop.

Car causes: Gauss-Newton / Levenberg-Marquardt steps on the residual vector with a
forward-difference Jacobian (:data:`FIT_STEP` of the range, at most :data:`FIT_ITERATIONS`
Jacobians). Sensor causes: grid + Brent (one parameter) or Gauss-Newton on re-exports of the
simulated log. The uncertainty comes from the linearised problem with the effective sample
count (residuals correlated over :data:`CORRELATION_M`).
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from scipy.optimize import minimize_scalar

from lmp2drake.analysis.diagnose.residuals import (
    FIT_ITERATIONS,
    FIT_STEP,
    FIT_TOL,
    Baseline,
    align_model,
    evaluate,
    export_model,
    prefetch,
    objective,
    residual,
)
from lmp2drake.analysis.diagnose.surface import (
    Point,
    car_point,
    gn_step,
    is_wind,
    jacobian,
    probe_points,
    theta_of,
    u_clip,
    u_of,
    u_scale,
)
from lmp2drake.analysis.effects import Effect


def fit_car(base: Baseline, effect: Effect, pts: list[Point], car_fixed, iterations: int,
            sensor_fixed=None) -> tuple:
    """Levenberg-Marquardt-like Gauss-Newton on the residual vector with the full simulation
    in the loop: from the best point so far, a forward-difference Jacobian (one simulation
    per parameter, :data:`FIT_STEP` of the range), a step inside a trust region (scaled
    units), halved on failure. ``iterations`` Jacobians at most."""
    scale = u_scale(effect)
    k = len(scale)
    radius = 0.25
    best = min(pts, key=lambda p: p.sse)
    J = None
    for _ in range(iterations):
        cols = []
        us = []
        for i in range(k):
            h = np.zeros(k)
            h[i] = FIT_STEP
            u = u_clip(effect, best.u + h * scale)
            if float(np.linalg.norm((u - best.u) / scale)) < 0.5 * FIT_STEP:
                u = u_clip(effect, best.u - h * scale)
            us.append(u)
        prefetch(base, [dict(car_fixed) | theta_of(effect, u) for u in us])
        for i, u in enumerate(us):
            q = car_point(base, effect, u, car_fixed, sensor_fixed)
            pts.append(q)
            cols.append((q.r - best.r) / ((u - best.u) / scale)[i])
        J = np.column_stack(cols)
        improved = False
        for _try in range(2):
            du, pred = gn_step(J, best.r, radius)
            u = u_clip(effect, best.u + du * scale)
            step = float(np.linalg.norm((u - best.u) / scale))
            if step < FIT_TOL or pred <= 1e-4 * best.sse:
                break
            new = car_point(base, effect, u, car_fixed, sensor_fixed)
            pts.append(new)
            if new.sse < best.sse:
                improved = True
                ratio = (best.sse - new.sse) / max(pred, 1e-12)
                best = new
                radius = max(2.0 * step, radius) if ratio > 0.5 else max(step, 0.02)
                break
            radius = 0.5 * step
        if not improved:
            break
    else:
        if k == 1 and J is not None:
            _parabolic_steps(base, effect, pts, car_fixed, sensor_fixed)
    best = min(pts, key=lambda p: p.sse)
    if J is None:
        J, best = jacobian(pts, scale)
    return best, J, pts


PARABOLIC_STEPS = 3     # A: line-search steps after a 1-parameter fit still moving at its end


def _parabolic_steps(base, effect, pts, car_fixed, sensor_fixed, steps: int = PARABOLIC_STEPS):
    """A 1-parameter fit whose Gauss-Newton steps were still improving after the last
    Jacobian (a narrow curved valley: the rear grip, each step a third of the way,
    docs/diagnosis.md): up to ``steps`` parabolic steps through the best point and its two
    nearest simulated neighbours, each at most :data:`FIT_STEP` of the range from the best,
    kept only when the simulated SSE is lower (a miss becomes a neighbour that brackets)."""
    span = FIT_STEP * float(u_scale(effect)[0])
    for _ in range(steps):
        best = min(pts, key=lambda p: p.sse)
        near = sorted((p for p in pts if p is not best and abs(p.u[0] - best.u[0]) > 1e-12),
                      key=lambda p: abs(p.u[0] - best.u[0]))[:2]
        if len(near) < 2:
            return
        x = np.array([best.u[0]] + [p.u[0] for p in near])
        y = np.array([best.sse] + [p.sse for p in near])
        a, b, _ = np.polyfit(x - x[0], y, 2)
        if a <= 0:
            return
        dx = float(np.clip(-b / (2 * a), -span, span))
        u = u_clip(effect, best.u + dx)
        if abs(u[0] - best.u[0]) < FIT_TOL * float(u_scale(effect)[0]) or any(
                abs(u[0] - p.u[0]) < 1e-9 for p in pts):
            return
        pts.append(car_point(base, effect, u, car_fixed, sensor_fixed))


def export_columns(base: Baseline, effect: Effect, theta, sim_log, fixed_sensor=None):
    """(-dr/dtheta by forward differences on re-exports of ``sim_log``, r at ``theta``); the
    held sensor causes ``fixed_sensor`` stay in every export."""
    fixed = dict(fixed_sensor or {})
    al0 = align_model(base.measured, export_model(base, sim_log, fixed | dict(theta)))
    r0 = residual(base, al0)
    cols = []
    for p in effect.fitted:
        h = 0.02 * (p.hi - p.lo)
        th = dict(theta)
        th[p.key] = theta[p.key] + h if theta[p.key] + h <= p.hi else theta[p.key] - h
        r1 = residual(base, align_model(base.measured, export_model(base, sim_log, fixed | th)))
        cols.append(-(r1 - r0) / (th[p.key] - theta[p.key]))
    return np.column_stack(cols), r0


def lstsq_step(J, r, effect, theta):
    a, *_ = np.linalg.lstsq(J, r, rcond=None)
    new = {}
    for p, da in zip(effect.fitted, a):
        new[p.key] = float(min(max(theta[p.key] + da, p.lo), p.hi))
    pred = float(np.sum(r * r) - np.sum((r - J @ a) ** 2))
    return new, pred


def sensor_search(base: Baseline, effect: Effect, sim_log, fixed_sensor=None) -> tuple[dict, float]:
    """1-D sensor cause: a grid over the range, then bounded Brent (each point a re-export)."""
    p = effect.fitted[0]
    fixed = dict(fixed_sensor or {})

    def f(x):
        return evaluate(base, {}, fixed | {p.key: float(x)}, sim_log)[1]


    grid = np.linspace(p.lo, p.hi, 25)
    vals = [f(x) for x in grid]
    i = int(np.argmin(vals))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-4 * (p.hi - p.lo)})
    x, fx = (float(r.x), float(r.fun)) if r.fun <= vals[i] else (float(grid[i]), float(vals[i]))
    return {p.key: x}, fx


def fit_effect(base: Baseline, effect: Effect, theta0: Mapping[str, float],
               car_fixed: Mapping[str, float] | None = None, points=None,
               sensor_fixed: Mapping[str, float] | None = None, starts=(),
               iterations: int = FIT_ITERATIONS) -> dict:
    """Fit ``effect`` with the simulation in the loop (sensor causes on re-exports), on top of
    the held causes (``car_fixed`` car overrides, ``sensor_fixed`` logger overrides).

    Car causes: Gauss-Newton on the full simulation (our driver on the QSS profile of the
    candidate car) from the best of the screening points (``points``, simulated about the
    same held causes), the screening estimate ``theta0`` and the other ``starts`` (thetas:
    the screening's Gauss-Newton step on the residual vectors), each start simulated once
    unless it lies within :data:`FIT_STEP` of a point already simulated;
    ``iterations`` Jacobians at most (default :data:`FIT_ITERATIONS`). The uncertainty here is the cheap one
    (the fit's last Jacobian); the winners get theirs from :mod:`.identifiability`."""
    car_fixed = dict(car_fixed or {})
    sensor_fixed = dict(sensor_fixed or {})
    theta = dict(theta0)
    history = []
    if effect.target == "sensor":
        sim_log = base.sim_log if not car_fixed else evaluate(base, car_fixed, {})[2]
        if len(effect.fitted) == 1:
            theta, _ = sensor_search(base, effect, sim_log, sensor_fixed)
        else:
            for _ in range(4):
                J, r = export_columns(base, effect, theta, sim_log, sensor_fixed)
                theta, _ = lstsq_step(J, r, effect, theta)
        al, sse, _ = evaluate(base, car_fixed, sensor_fixed | theta, sim_log)
        history.append((dict(theta), sse))
        best = (sse, dict(theta), al, sim_log)
        J, r = export_columns(base, effect, theta, sim_log, sensor_fixed)
        scale = np.ones(len(effect.fitted))
    else:
        if points is None:
            points = probe_points(base, effect, u_of(effect, theta), car_fixed,
                                  sensor_fixed=sensor_fixed)
        else:
            points = list(points)
            # the screening estimate itself
            u = u_of(effect, theta)
            if not any(np.allclose(u, p.u) for p in points):
                points.append(car_point(base, effect, u, car_fixed, sensor_fixed))
        sc = u_scale(effect)
        for th in starts:
            if th is None:
                continue
            u = u_of(effect, th)
            if all(float(np.linalg.norm((u - p.u) / sc)) > FIT_STEP for p in points):
                points.append(car_point(base, effect, u, car_fixed, sensor_fixed))
        pbest, Jd, points = fit_car(base, effect, points, car_fixed, iterations, sensor_fixed)
        history = [(theta_of(effect, p.u), p.sse) for p in points]
        theta = theta_of(effect, pbest.u)
        best = (pbest.sse, theta, pbest.al, pbest.log)
        scale = u_scale(effect)
        J, r = -Jd, pbest.r
    unc, corr = linear_uncertainty(effect, best[1], J, scale, best[0], n_effective(best[2]))
    theta = best[1]
    return {"name": effect.name, "theta": theta, "uncertainty": unc, "correlation": corr,
            "sse": best[0], "al": best[2], "sim_log": best[3], "history": history,
            "sensor": dict(theta) if effect.target == "sensor" else {},
            "car": dict(theta) if effect.target == "car" else {}}


def n_effective(al) -> int:
    """Effective sample count of the objective residual on ``al``'s grid: the sample count
    over all objective channels times the grid step over :data:`CORRELATION_M`."""
    return objective(al)[1]


def covariance(J: np.ndarray, sse: float, n_eff: int) -> np.ndarray:
    """Covariance of the scaled parameters: (J^T J)^-1 times the residual variance per
    effective sample, sse / (n_eff - k) (the residual is correlated over
    :data:`CORRELATION_M`, so the raw sample count would overstate the information)."""
    k = J.shape[1]
    s2 = float(sse) / max(n_eff - k, 1)
    return np.linalg.pinv(J.T @ J) * s2


def linear_uncertainty(effect: Effect, theta: Mapping[str, float], J: np.ndarray,
                       scale: np.ndarray, sse: float, n_eff: int) -> tuple[dict, list]:
    """(1-sigma per fitted key in its unit, correlation matrix in the order of
    ``effect.fitted``) from the Jacobian ``J`` of the residual in scaled units."""
    try:
        cov = covariance(J, sse, n_eff) * np.outer(scale, scale)
    except np.linalg.LinAlgError:
        return {p.key: math.nan for p in effect.fitted}, []
    sd_u = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd_u, sd_u)
    if is_wind(effect):
        sp = max(theta[effect.fitted[0].key], 1e-9)
        s = float(np.hypot(*sd_u) / math.sqrt(2.0))
        unc = {effect.fitted[0].key: s, effect.fitted[1].key: float(math.degrees(s / sp))}
    else:
        unc = {p.key: float(sd_u[i]) for i, p in enumerate(effect.fitted)}
    return unc, [[float(x) for x in row] for row in corr]
