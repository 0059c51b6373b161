"""Screening a cause whose SSE valley is narrower than its probes (diagnose/screening.py).

Session 10's draw 9, case 05: rear grip x0.943, probed at 0.9 and 1.1. Both probes were worse
than nominal (SSE 19084 and 7450 against 3956), the quadratic through them put its minimum
on the wrong side (1.031), and the cause was screened at no drop; the lap was called
``tyre_longitudinal``. The residual VECTORS of the probes still point the right way.

Here a lap is built by hand with the same shape on two channels of ``N`` samples each:
- a smooth channel, linear in the rear grip, zero at 0.951 (it says which side to look);
- a steering-like channel with a narrow well at 0.943 (half-width 0.003) on a floor of 10,
  plus 500 (u - 1)^2, which makes both probes worse than nominal.
The screening must find the well to within the local scan's spacing (0.005) and credit it
with a drop; the quadratic alone must not (the old behaviour, which this guards)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from lmp2drake.analysis.diagnose import screening
from lmp2drake.analysis.diagnose.surface import Point, gn_point, quad_min, u_scale
from lmp2drake.analysis.effects import get_effect

N = 10
WELL, SMOOTH_ZERO, WIDTH = 0.943, 0.951, 0.003
EFFECT = get_effect("tyre_balance")


def _r(u: float) -> np.ndarray:
    smooth = 150.0 * (u - SMOOTH_ZERO)
    well = 10.0 * (1.0 - math.exp(-((u - WELL) / WIDTH) ** 2)) + 500.0 * (u - 1.0) ** 2
    return np.concatenate([np.full(N, smooth), np.full(N, well)])


def _pt(u: float) -> Point:
    r = _r(float(np.atleast_1d(u)[0]))
    return Point(np.atleast_1d(np.asarray(u, float)), r, float(r @ r), None, None)


def _sse(u: float) -> float:
    return _pt(u).sse


@pytest.fixture
def patched(monkeypatch):
    """The screening's simulations replaced by the hand-made lap; the significance floor
    of a one-parameter drop set to 1 (the held model's objective is not simulated here)."""
    calls = []

    def car_point(base, effect, u, car_fixed, sensor_fixed=None):
        calls.append(float(np.atleast_1d(u)[0]))
        return _pt(float(np.atleast_1d(u)[0]))

    monkeypatch.setattr(screening, "car_point", car_point)
    monkeypatch.setattr(screening, "prefetch", lambda base, overrides: None)
    monkeypatch.setattr(screening, "significant_drop", lambda held: 1.0)
    return calls


def _row() -> dict:
    """The cause as the first screening leaves it: nominal and the two probes."""
    pts = [_pt(1.0), _pt(0.9), _pt(1.1)]
    theta, pred, quad, seen = screening._predict(EFFECT, pts, pts[0].u)
    u_gn, gn_drop = gn_point(EFFECT, pts, u_scale(EFFECT), 0.5)
    return {"name": EFFECT.name, "predicted_sse_drop": pred, "theta": theta, "points": pts,
            "start_gn": {"tyre.rear_mu_scale": float(u_gn[0])}, "quadratic_drop": quad,
            "seen_drop": seen, "gn_drop": gn_drop}


def test_the_hand_made_lap_has_the_shape_of_case_05():
    """Both probes worse than nominal, the true value far better than all three."""
    assert _sse(0.9) > _sse(1.0) and _sse(1.1) > _sse(1.0)
    assert _sse(WELL) < 0.1 * _sse(1.0)
    # the fit's forward-difference step (3 % of the 0.4 range = 0.012) straddles the well:
    # a step of it from the true value keeps most of nominal's SSE
    assert _sse(WELL + 0.012) > 0.5 * _sse(1.0)


def test_the_quadratic_alone_credits_no_drop():
    row = _row()
    assert row["seen_drop"] == 0.0 and row["predicted_sse_drop"] == 0.0   # nominal is the best point
    u_q, _ = quad_min(EFFECT, row["points"], u_scale(EFFECT), row["points"][0].u, 0.5)
    assert _sse(float(u_q[0])) > 0.5 * _sse(1.0)       # its minimum is not near the well


def test_the_residual_vectors_point_at_the_smooth_channels_zero():
    """The secant Jacobian of the smooth channel is 150 per unit of rear grip and the well's
    channel changes alike at both probes (slope 0): the Gauss-Newton step lands on 0.951."""
    row = _row()
    assert row["start_gn"]["tyre.rear_mu_scale"] == pytest.approx(SMOOTH_ZERO, abs=1e-6)
    # its linear model removes the smooth channel: N x (150 x 0.049)^2
    assert row["gn_drop"] == pytest.approx(N * (150.0 * (1.0 - SMOOTH_ZERO)) ** 2, rel=1e-6)


def test_screening_simulates_the_gauss_newton_start_and_scans_about_it(patched):
    """The step's best prediction is 2000, so an inside probe needs a predicted drop of 400
    (VERIFY_SHARE): the quadratic's (347, at 0.969) does not get one, the Gauss-Newton
    start's (540, at 0.951) does. 0.951 beats nominal (SSE 1253 against 1540), so a scan at
    +-0.005 and +-0.01 about it follows and finds the well (306 at 0.941, 41 at 0.943)."""
    row = _row()
    other = {"name": "distance_scale", "predicted_sse_drop": 2000.0, "theta": {},
             "seen_drop": None}
    screening._verify_between_probes(None, screening.Held({}, {}, None, None), [row, other],
                                     lambda msg: None)
    assert patched[0] == pytest.approx(SMOOTH_ZERO, abs=1e-9)
    assert sorted(patched[1:]) == pytest.approx([0.941, 0.946, 0.956, 0.961], abs=1e-9)
    assert row["verified"] and row["scanned"]
    assert abs(row["theta"]["tyre.rear_mu_scale"] - WELL) <= 0.005
    # credited with at least half the drop to the well
    assert row["predicted_sse_drop"] >= 0.5 * (_sse(1.0) - _sse(WELL))


def test_without_the_gauss_newton_start_the_well_is_missed(patched, monkeypatch):
    """The same screening with the Gauss-Newton start's drop hidden (the session-10 rule):
    nothing is simulated inside and the cause keeps no credit."""
    row = _row()
    row["gn_drop"] = 0.0
    other = {"name": "distance_scale", "predicted_sse_drop": 2000.0, "theta": {},
             "seen_drop": None}
    screening._verify_between_probes(None, screening.Held({}, {}, None, None), [row, other],
                                     lambda msg: None)
    assert patched == [] and row["predicted_sse_drop"] == 0.0
