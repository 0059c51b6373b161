"""Diagnosis: the parameter space of a car cause and local models of the SSE in it.

Car causes are fitted in a parameter space u where the response is close to linear (the wind
as its (x, y) velocity components; at zero wind its direction has no gradient), scaled by
each parameter's range. Each :class:`Point` is one full simulation; the probes, Jacobians and
quadratic surfaces here are what the screening and the fit step on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import pandas as pd

from lmp2drake.analysis.diagnose.residuals import Baseline, evaluate, residual
from lmp2drake.analysis.effects import Effect


# Car causes are fitted in a parameter space u where the response is close to linear: the
# wind as its (x, y) velocity components (at zero wind its direction has no gradient).
def is_wind(effect: Effect) -> bool:
    return any(p.unit == "deg" for p in effect.fitted)


def u_of(effect: Effect, theta: Mapping[str, float]) -> np.ndarray:
    if is_wind(effect):
        sp, dg = (theta[p.key] for p in effect.fitted)
        a = math.radians(dg)
        return np.array([sp * math.cos(a), sp * math.sin(a)])
    return np.array([theta[p.key] for p in effect.fitted], float)


def theta_of(effect: Effect, u: np.ndarray) -> dict[str, float]:
    if is_wind(effect):
        ps, pd_ = effect.fitted
        sp = float(min(math.hypot(u[0], u[1]), ps.hi))
        dg = math.degrees(math.atan2(u[1], u[0])) % 360.0 if sp > 0 else pd_.nominal
        return {ps.key: sp, pd_.key: dg}
    return {p.key: float(min(max(x, p.lo), p.hi)) for p, x in zip(effect.fitted, u)}


def u_clip(effect: Effect, u: np.ndarray) -> np.ndarray:
    if is_wind(effect):
        hi = effect.fitted[0].hi
        n = math.hypot(u[0], u[1])
        return u * (hi / n) if n > hi else u
    return np.array([min(max(x, p.lo), p.hi) for p, x in zip(effect.fitted, u)])


def u_scale(effect: Effect) -> np.ndarray:
    if is_wind(effect):
        return np.full(2, effect.fitted[0].hi)
    return np.array([p.hi - p.lo for p in effect.fitted], float)


def u_probes(effect: Effect, u0: np.ndarray) -> list[np.ndarray]:
    """Screening points about ``u0``: each component half-way to either range end (the wind:
    +-half its range in each velocity component)."""
    out = []
    if is_wind(effect):
        h = 0.5 * effect.fitted[0].hi
        for i in range(2):
            for sg in (1.0, -1.0):
                u = u0.copy()
                u[i] += sg * h
                out.append(u_clip(effect, u))
        return out
    for i, p in enumerate(effect.fitted):
        for end in (p.hi, p.lo):
            u = u0.copy()
            u[i] = u0[i] + 0.5 * (end - u0[i])
            if abs(u[i] - u0[i]) > 1e-9 * (p.hi - p.lo):
                out.append(u)
    return out


@dataclass
class Point:
    u: np.ndarray
    r: np.ndarray
    sse: float
    al: pd.DataFrame
    log: pd.DataFrame


def car_point(base: Baseline, effect: Effect, u: np.ndarray, car_fixed: Mapping[str, float],
              sensor_fixed: Mapping[str, float] | None = None) -> Point:
    """One full simulation of ``effect`` at ``u`` on top of the held causes (``car_fixed``
    car overrides, ``sensor_fixed`` logger overrides)."""
    ov = dict(car_fixed)
    ov.update(theta_of(effect, u))
    al, sse, log = evaluate(base, ov, dict(sensor_fixed or {}))
    return Point(np.asarray(u, float), residual(base, al), sse, al, log)


def jacobian(pts: list[Point], scale: np.ndarray) -> tuple[np.ndarray, Point]:
    """dr/du (scaled u) by least squares through the best point and its nearest others."""
    best = min(pts, key=lambda p: p.sse)
    k = len(scale)
    others = sorted((p for p in pts if p is not best),
                    key=lambda p: float(np.linalg.norm((p.u - best.u) / scale)))[:2 * k]
    dU = np.array([(p.u - best.u) / scale for p in others])
    dR = np.array([p.r - best.r for p in others])
    J, *_ = np.linalg.lstsq(dU, dR, rcond=None)
    return J.T, best


def gn_step(J: np.ndarray, r: np.ndarray, radius: float) -> tuple[np.ndarray, float]:
    """(scaled step, predicted SSE drop) minimising |r + J du| within ``radius``."""
    du, *_ = np.linalg.lstsq(J, -r, rcond=None)
    n = float(np.linalg.norm(du))
    if n > radius:
        du *= radius / n
    return du, float(r @ r - np.sum((r + J @ du) ** 2))


def _quad_terms(x: np.ndarray) -> np.ndarray:
    k = len(x)
    cross = [x[i] * x[j] for i in range(k) for j in range(i + 1, k)]
    return np.concatenate([[1.0], x, 0.5 * x * x, cross])


def quad_model(pts: list[Point], scale: np.ndarray, centre: np.ndarray):
    """A quadratic response surface of the SSE in scaled u about ``centre`` through the
    points nearest to it (weighted by distance): (value, gradient, Hessian)."""
    k = len(scale)
    ncoef = 1 + 2 * k + k * (k - 1) // 2
    X = [(p.u - centre) / scale for p in pts]
    d = np.array([float(np.linalg.norm(x)) for x in X])
    idx = np.argsort(d)[:max(ncoef + 2, ncoef)]
    if len(idx) < ncoef:
        return None
    rho = max(float(np.sort(d[idx])[min(ncoef - 1, len(idx) - 1)]), 1e-6)
    w = 1.0 / (1.0 + (d[idx] / rho) ** 2)
    A = np.array([_quad_terms(X[i]) for i in idx]) * w[:, None]
    y = np.array([pts[i].sse for i in idx]) * w
    c, *_ = np.linalg.lstsq(A, y, rcond=None)
    g = c[1:1 + k]
    H = np.diag(c[1 + k:1 + 2 * k])
    m = 1 + 2 * k
    for i in range(k):
        for j in range(i + 1, k):
            H[i, j] = H[j, i] = c[m]
            m += 1
    return float(c[0]), g, H


def quad_min(effect, pts, scale, centre, radius):
    """(u of the model minimum within ``radius`` of ``centre``, predicted SSE there)."""
    q = quad_model(pts, scale, centre)
    if q is None:
        return centre, min(p.sse for p in pts)
    f0, g, H = q
    k = len(scale)
    cands = []
    try:
        ev = np.linalg.eigvalsh(H)
        if ev.min() > 0:
            cands.append(np.linalg.solve(H, -g))
    except np.linalg.LinAlgError:
        pass
    # and the boundary of the trust region in a fan of directions (k <= 2)
    if k == 1:
        cands += [np.array([radius]), np.array([-radius])]
    else:
        cands += [radius * np.array([math.cos(a), math.sin(a)]) for a in np.linspace(0, 2 * math.pi, 36, endpoint=False)]
    best, fbest = centre, f0
    for x in cands:
        n = float(np.linalg.norm(x))
        if n > radius:
            x = x * (radius / n)
        u = u_clip(effect, centre + x * scale)
        xx = (u - centre) / scale
        f = f0 + float(g @ xx) + 0.5 * float(xx @ H @ xx)
        if f < fbest:
            best, fbest = u, f
    return best, fbest


def gn_start(effect: Effect, pts: list[Point], scale: np.ndarray, radius: float) -> np.ndarray:
    """u of a Gauss-Newton step on the residual VECTORS of the probes (a Jacobian by least
    squares through ``pts[0]``, the centre, and the others), from the centre within
    ``radius`` (scaled units). The SSE surface of :func:`quad_min` can put its minimum on the
    wrong side of nominal when one channel's SSE is not monotone in the parameter (the
    steering with the rear grip: docs/diagnosis.md); the residual vector keeps the sign of
    each sample's change, so this step points at the side the measured lap lies on."""
    return gn_point(effect, pts, scale, radius)[0]


def gn_point(effect: Effect, pts: list[Point], scale: np.ndarray,
             radius: float) -> tuple[np.ndarray, float]:
    """(u of :func:`gn_start`, the SSE drop its linear model predicts there)."""
    p0 = pts[0]
    others = pts[1:]
    if not others:
        return p0.u, 0.0
    dU = np.array([(p.u - p0.u) / scale for p in others])
    dR = np.array([p.r - p0.r for p in others])
    Jt, *_ = np.linalg.lstsq(dU, dR, rcond=None)
    du, drop = gn_step(Jt.T, p0.r, radius)
    return u_clip(effect, p0.u + du * scale), drop


def probe_points(base: Baseline, effect: Effect, u0, car_fixed, p0=None,
                 sensor_fixed=None) -> list[Point]:
    """The point ``u0`` and the probes about it (2-parameter causes: one more towards the
    better side of each component, for the cross term)."""
    pts = [p0 or car_point(base, effect, u0, car_fixed, sensor_fixed)]
    pts += [car_point(base, effect, u, car_fixed, sensor_fixed) for u in u_probes(effect, u0)]
    if len(u_scale(effect)) == 2:
        pts.append(car_point(base, effect, cross_probe(effect, pts, u0), car_fixed, sensor_fixed))
    return pts


def probe_overrides(effect: Effect, u0, car_fixed) -> list[dict]:
    """The car overrides of the probes about ``u0`` that need no earlier result (all but the
    cross-term probe): what :func:`.residuals.prefetch` can run at once."""
    return [dict(car_fixed) | theta_of(effect, u) for u in u_probes(effect, u0)]


def cross_probe(effect: Effect, pts: list[Point], u0) -> np.ndarray:
    """A 2-parameter cause's cross-term probe: towards the better side of each component
    (from the quadratic through ``pts``), as far out as the probes went."""
    scale = u_scale(effect)
    q = quad_model(pts, scale, u0)
    sg = -np.sign(q[1]) if q is not None else np.ones(2)
    sg[sg == 0] = 1.0
    h = np.array([max(abs(p.u[0] - u0[0]) for p in pts), max(abs(p.u[1] - u0[1]) for p in pts)])
    return u_clip(effect, u0 + sg * h)
