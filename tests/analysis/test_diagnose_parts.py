"""Parts of the diagnosis checked against hand calculations (no simulation): the brake line
pressures per axle, the covariance on the effective sample count, and the residual-structure
test on residuals whose structure is known."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from lmp2drake.analysis.diagnose.fitting import covariance
from lmp2drake.analysis.diagnose.residuals import TOLERANCE, residual_structure
from lmp2drake.analysis.logger_model import line_pressures
from lmp2drake.track.files import load_track
from lmp2drake.vehicle.brakes import BrakeParams


def test_line_pressures_by_hand():
    """Table 4.1: 850 Nm front, 500 Nm rear per wheel, each reached at 100 bar. Balance 0.7:
    full command is front-limited, rear per wheel 850 * 0.3/0.7 = 364.3 Nm -> 72.86 bar.
    Torque x0.78, balance 0.64 (front-limited, 0.64 > 500/1350): front 100 bar, rear
    850 * 0.36/0.64 / 500 * 100 = 95.63 bar (the pad factor cancels). Balance 0.5
    (rear-limited): rear 100 bar, front 500/850 * 100 = 58.82 bar. Half a command halves all."""
    pf, pr = line_pressures(np.array([1.0, 0.5]), BrakeParams())
    np.testing.assert_allclose(pf, [100e5, 50e5], rtol=1e-12)
    np.testing.assert_allclose(pr, [850 * 0.3 / 0.7 / 500 * 100e5, 0.5 * 850 * 0.3 / 0.7 / 500 * 100e5],
                               rtol=1e-12)
    pf, pr = line_pressures(np.array([1.0]), BrakeParams(torque_scale=0.78, front_balance=0.64))
    assert pf[0] == pytest.approx(100e5) and pr[0] == pytest.approx(95.625e5)
    pf, pr = line_pressures(np.array([1.0]), BrakeParams(front_balance=0.5))
    assert pr[0] == pytest.approx(100e5) and pf[0] == pytest.approx(500 / 850 * 100e5)


def test_covariance_is_the_least_squares_one_on_the_effective_count():
    """A straight line fitted to n samples of white noise: the covariance of the fit is
    (X^T X)^-1 sigma^2 with sigma^2 = SSE/(n - 2) (the textbook formula) when n_eff = n, and
    n/n_eff times it when only n_eff of the samples are independent."""
    rng = np.random.default_rng(3)
    n = 400
    x = np.linspace(0.0, 1.0, n)
    X = np.column_stack([np.ones(n), x])
    y = 0.3 + 2.0 * x + rng.normal(0.0, 0.1, n)
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    sse = float(np.sum((y - X @ beta) ** 2))
    textbook = np.linalg.inv(X.T @ X) * sse / (n - 2)
    np.testing.assert_allclose(covariance(-X, sse, n), textbook, rtol=1e-10)
    np.testing.assert_allclose(covariance(-X, sse, 40), textbook * (n - 2) / (40 - 2), rtol=1e-10)


def _frame(track, noise, extra=None):
    s = np.arange(0.0, 1200.0, 2.0)
    rng = np.random.default_rng(7)
    al = pd.DataFrame({"s_m": s})
    for c, sd in noise.items():
        al[f"meas_{c}"] = rng.normal(0.0, sd, len(s)) + (30.0 + 10 * np.sin(s / 200) if c == "speed_mps" else 0.0)
        al[f"model_{c}"] = 30.0 + 10 * np.sin(s / 200) if c == "speed_mps" else 0.0
    for c, f in (extra or {}).items():
        al[f"meas_{c}"] += f(s)
    return al


NOISE = {"speed_mps": 0.07, "ax_mps2": 0.17, "ay_mps2": 0.17, "steering_wheel_angle_rad": 0.0017}


def test_residual_structure_finds_what_was_put_in():
    """Logger-sized white noise alone: no finding. A steering offset of +-0.8 deg with the
    corner's hand (above half the 1 deg tolerance): a left/right finding. A 0.5 m/s speed
    error only in turn 2 (368-488 m on this track): localised there, nowhere else. A speed
    residual growing with speed by 0.03 per m/s over a 20 m/s range: a speed dependence."""
    tr = load_track("zwartkops")
    assert residual_structure(_frame(tr, NOISE), tr, NOISE)["flags"] == []
    k = lambda s: np.interp(s, tr.s, tr.curvature)  # noqa: E731
    lr = residual_structure(_frame(tr, NOISE, {"steering_wheel_angle_rad": lambda s: np.where(
        k(s) > 0.005, 1, np.where(k(s) < -0.005, -1, 0)) * math.radians(0.8)}), tr, NOISE)
    assert any(f["kind"] == "left_right" and f["channel"] == "steering_wheel_angle_rad" for f in lr["flags"])
    loc = residual_structure(_frame(tr, NOISE, {"speed_mps": lambda s: np.where((s > 380) & (s < 480), 0.5, 0.0)}),
                             tr, NOISE)
    segs = [g["segment"] for f in loc["flags"] if f["kind"] == "localised" for g in f["segments"]]
    assert segs == ["turn 2"], loc["flags"]
    assert 0.5 > 0.5 * TOLERANCE["speed_mps"]
    sp = residual_structure(_frame(tr, NOISE, {"speed_mps": lambda s: 0.03 * 10 * np.sin(s / 200)}), tr, NOISE)
    assert any(f["kind"] == "speed" for f in sp["flags"]), sp["flags"]


def _pt(u, r):
    from lmp2drake.analysis.diagnose.surface import Point

    r = np.asarray(r, float)
    return Point(np.array([u]), r, float(r @ r), None, None)


def test_screening_start_follows_the_residual_vectors_not_the_sse_surface():
    """Rear grip (range 0.8-1.2, scaled by 0.4), probes at 0.9 / 1.0 / 1.1, the measured car
    at 0.95. A speed-like sample r_A = 10 (u - 0.95) is linear; a steering-like sample is
    not monotone (-3, 2, 1 at the three probes, as the rear-grip lap's steering SSE was:
    docs/diagnosis.md). SSE 9.25 / 4.25 / 3.25: the parabola through them has its minimum
    at t = 3 / (2 * 2) = 0.75 probe steps, u = 1.075, the wrong side. The residual vectors:
    secants dR/du_scaled (-1, -5) / -0.25 and (1, -1) / 0.25, least squares J = (4, 8);
    Gauss-Newton du = -(J . r0) / (J . J) = -18 / 80 = -0.225 scaled, u = 1 - 0.09 = 0.91:
    the right side. A residual linear in u is solved exactly: the step lands on its zero."""
    from lmp2drake.analysis.diagnose.surface import gn_start, quad_min, u_scale
    from lmp2drake.analysis.effects import get_effect

    e = get_effect("tyre_balance")
    sc = u_scale(e)
    pts = [_pt(1.0, [0.5, 2.0]), _pt(1.1, [1.5, 1.0]), _pt(0.9, [-0.5, -3.0])]
    u_quad, _ = quad_min(e, pts, sc, np.array([1.0]), 0.5)
    assert u_quad[0] == pytest.approx(1.075, abs=1e-9)
    assert gn_start(e, pts, sc, 0.5)[0] == pytest.approx(0.91, abs=1e-12)
    lin = [_pt(u, [10.0 * (u - 0.95), -4.0 * (u - 0.95)]) for u in (1.0, 1.1, 0.9)]
    assert gn_start(e, lin, sc, 0.5)[0] == pytest.approx(0.95, abs=1e-12)


def test_the_residuals_own_effective_sample_count():
    """White noise has tau = 1 (n_eff = N); an AR(1) residual with rho = 0.9 per 2 m sample
    (a correlation length of about 20 m) has tau = (1 + rho) / (1 - rho) = 19, so two such
    channels of 20000 samples count as about 2 x 20000 / 19 = 2105 (within 15 %: the sum is
    truncated and the series finite)."""
    from lmp2drake.analysis.diagnose.identifiability import residual_effective_samples

    rng = np.random.default_rng(3)
    white = rng.normal(size=40000)
    assert residual_effective_samples(white, 2) == pytest.approx(40000, rel=0.1)
    e = rng.normal(size=(2, 20000))
    ar = np.zeros_like(e)
    for i in range(1, e.shape[1]):
        ar[:, i] = 0.9 * ar[:, i - 1] + e[:, i]
    assert residual_effective_samples(ar.ravel(), 2) == pytest.approx(2 * 20000 / 19, rel=0.15)
