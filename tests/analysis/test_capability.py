"""The driver-aware comparison (issue 14 item 3) against hand calculations on synthetic laps.

A straight, a constant-radius corner and a straight: the car brakes at a known deceleration,
holds the corner at a known lateral acceleration, and picks up the throttle at a known point;
the steering follows delta_sw = ratio (L ay / v^2 + K ay)."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from lmp2drake.analysis.diagnose import capability as cap

L, RATIO, K = 2.9, 12.0, 0.004          # wheelbase m, steering ratio, understeer rad per m/s^2
R, AY = 60.0, 12.0                       # corner radius m, lateral acceleration m/s^2
V0, AX_BRAKE = 50.0, -12.0               # straight speed m/s, braking m/s^2
S_IN, S_OUT, S_END = 600.0, 700.0, 1200.0  # corner from/to, lap end (m)


def _track():
    s = np.arange(0.0, 2000.0, 1.0)
    k = np.where((s >= S_IN) & (s <= S_OUT), 1.0 / R, 0.0)
    return SimpleNamespace(s=s, curvature=k, length=2000.0)


def _lap(k_under=K, steer_noise=0.0, seed=0):
    """A raw log (distance_m, speed, ax, ay, steering, throttle, brake pressure, gear) on a 0.5 m
    spacing; the steering follows the understeer law with ``k_under`` (rad per m/s^2)."""
    rng = np.random.default_rng(seed)
    s = np.arange(0.0, S_END, 0.5)
    va = math.sqrt(AY * R)
    d_brake = (V0 ** 2 - va ** 2) / (2 * -AX_BRAKE)
    s_b = S_IN - d_brake
    s_t = S_OUT + 10.0                               # throttle pick-up point
    v2 = np.where(s < s_b, V0 ** 2, V0 ** 2 + 2 * AX_BRAKE * (s - s_b))
    v2 = np.where(s >= S_IN, va ** 2, v2)
    v2 = np.where(s >= s_t, va ** 2 + 2 * 6.0 * (s - s_t), v2)
    v = np.sqrt(np.minimum(v2, V0 ** 2))
    ax = np.gradient(v * v / 2.0, s)
    ax = np.where((s >= S_IN) & (s < s_t), 0.0, ax)     # constant speed through the corner
    ay = np.where((s >= S_IN) & (s <= S_OUT), v * v / R, 0.0)
    steer = RATIO * (L * ay / (v * v) + k_under * ay) + steer_noise * rng.standard_normal(len(s))
    thr = np.where(s >= s_t, 1.0, 0.0)
    brake = np.where(ax < -1.0, 5e6, 0.0)
    return pd.DataFrame({"distance_m": s, "speed_mps": v, "ax_mps2": ax, "ay_mps2": ay,
                         "steering_wheel_angle_rad": steer, "throttle": thr,
                         "brake_pressure_front_Pa": brake, "gear": np.full(len(s), 3.0)}), s_b, s_t


def test_corner_features_match_the_hand_calculation():
    log, s_b, s_t = _lap()
    f = cap.capability_features(log, _track(), wheelbase_m=L, steering_ratio=RATIO)
    assert len(f["corners"]) == 1
    c = f["corners"][0]
    va = math.sqrt(AY * R)                                   # 26.83 m/s
    assert c["radius_m"] == pytest.approx(R, rel=1e-6)
    assert c["direction"] == "left"
    assert c["apex_speed_mps"] == pytest.approx(va, rel=1e-3)
    # braking from 50 m/s at 12 m/s^2: (50^2 - 26.83^2) / 24 = 74.2 m before the corner
    assert c["brake_point_before_corner_m"] == pytest.approx((V0 ** 2 - va ** 2) / 24.0, abs=2.5)
    assert c["throttle_pickup_s_m"] == pytest.approx(s_t, abs=2.0)
    # in the corner the car is at the peak of its own envelope at that speed
    assert c["capability_used"] == pytest.approx(1.0, abs=0.02)
    assert c["peak_combined_mps2"] == pytest.approx(AY, rel=0.02)


def test_understeer_gradient_from_a_steady_state_sweep():
    """Constant 30 m/s, ay ramped slowly 3.5 -> 15 m/s^2 left and right: the excess over the
    kinematic angle is K ay, so the fitted slope is K."""
    n = 1200
    s = np.arange(n) * 2.0
    v = np.full(n, 30.0)
    a = np.concatenate([np.linspace(3.5, 15.0, n // 2), -np.linspace(3.5, 15.0, n // 2)])
    g = pd.DataFrame({"s_m": s, "speed_mps": v, "ay_mps2": a, "ax_mps2": np.zeros(n),
                      "steering_wheel_angle_rad": RATIO * (L * a / v ** 2 + K * a)})
    u = cap.understeer(g, L, RATIO)
    assert u["K_rad_per_mps2"] == pytest.approx(K, rel=1e-6)
    # per-bin mean excess = K |ay| at the bin's mean |ay|
    b = u["excess_by_ay_rad"]["5"]                    # |ay| in [10, 12)
    assert b["mean"] == pytest.approx(K * 11.0, rel=0.02)


def test_steering_response_separates_a_car_change_from_noise():
    """The same car with steering noise does not differ; a car needing 50 % more understeer
    steering does (by the hand-calculated mean excess)."""
    base, _, _ = _lap()
    tr = _track()
    fb = cap.capability_features(base, tr, wheelbase_m=L, steering_ratio=RATIO)
    same, _, _ = _lap(steer_noise=math.radians(0.5), seed=1)
    fs = cap.capability_features(same, tr, wheelbase_m=L, steering_ratio=RATIO)
    r = cap.compare_response("steering_left", fs["_grid"], fb["_grid"], L, RATIO)
    assert r["available"] and not r["differs"], r
    worse, _, _ = _lap(k_under=1.5 * K)
    fw = cap.capability_features(worse, tr, wheelbase_m=L, steering_ratio=RATIO)
    r = cap.compare_response("steering_left", fw["_grid"], fb["_grid"], L, RATIO)
    assert r["available"] and r["differs"], r
    assert r["mean_difference"] == pytest.approx(0.5 * K * AY, rel=0.05)   # 0.024 rad


def test_time_lost_per_corner_from_the_speed_traces():
    """Two constant speeds over 100 m: 100/20 - 100/25 = 1 s lost."""
    s = np.arange(0.0, 100.0, 2.0)
    m = pd.DataFrame({"s_m": s, "speed_mps": np.full(len(s), 20.0)})
    b = pd.DataFrame({"s_m": s, "speed_mps": np.full(len(s), 25.0)})
    out = cap.time_lost_per_corner(m, b, [{"name": "T1", "s_end_m": 200.0}])
    # the grid's first sample (s = 0) is the start: 49 steps of 2 m after it
    assert out[0]["time_lost_s"] == pytest.approx(49 * 2.0 * (1 / 20 - 1 / 25), rel=1e-9)


def _sweep(a_max, k_under):
    """A steady-state sweep at 30 m/s through one long left-hander: ay 3.5 -> ``a_max`` m/s^2,
    steering on the understeer law with ``k_under``."""
    n = 1200
    s = np.arange(n) * 2.0
    v = np.full(n, 30.0)
    a = np.linspace(3.5, a_max, n)
    return pd.DataFrame({"distance_m": s, "speed_mps": v, "ay_mps2": a, "ax_mps2": np.zeros(n),
                         "steering_wheel_angle_rad": RATIO * (L * a / v ** 2 + k_under * a)})


def test_driver_verdict_needs_the_car_unchanged_and_the_driver_different():
    s = np.arange(0.0, 3000.0, 1.0)
    tr = SimpleNamespace(s=s, curvature=np.where((s > 100) & (s < 2300), 1 / 60.0, 0.0), length=3000.0)
    kw = {"wheelbase_m": L, "steering_ratio": RATIO}
    fb = cap.capability_features(_sweep(15.0, K), tr, **kw)
    # the fitted grip cause's own lap: less grip, more steering near the limit (K x 1.5)
    grip = {"name": "tyre_grip", "target": "car",
            "features": cap.capability_features(_sweep(13.5, 1.5 * K), tr, **kw)}
    # a cautious driver: the same car (same steering law) to 90 % of the baseline's peak ay
    fs = cap.capability_features(_sweep(13.5, K), tr, **kw)
    v = cap.driver_verdict(fs, fb, [grip])
    assert v["driver_explains"], v
    assert [c["name"] for c in v["car_causes_contradicted"]] == ["tyre_grip"]
    assert v["mean_capability_used_vs_baseline"] == pytest.approx(0.9, abs=0.01)
    assert v["corners_most_time_left"][0]["corner"] == "T1"
    assert "summary" in v and v["summary"].startswith("explained by the driver's choices")
    # the car changed (more steering at the same ay, as the grip cause predicts): not the driver
    fw = cap.capability_features(_sweep(13.5, 1.5 * K), tr, **kw)
    v = cap.driver_verdict(fw, fb, [grip])
    assert not v["driver_explains"] and "steering_left" in v["car_responses_changed"]
    assert v["car_causes_standing"] == ["tyre_grip"]


def test_driver_section_lists_missing_channels_instead_of_failing():
    """A log without accelerations (a GPS-only logger) gets the comparison marked unavailable,
    naming the channels; the diagnosis goes on."""
    log, _, _ = _lap()
    base = SimpleNamespace(model=log, car="lmp2-2sds", track=_track())
    out = cap.driver_section(base, log.drop(columns=["ax_mps2", "ay_mps2"]), {"verdict": "explained"})
    assert out == {"driver": {"available": False, "missing_channels": ["ax_mps2", "ay_mps2"],
                              "note": "the driver-aware comparison needs these channels"}}


def test_the_driver_nuisance_is_gated_on_the_car_responses():
    """The gate of the driver's fractions: the same car to 90 % of the baseline's peak ay
    (steering on the same understeer law) is a suspected driver change; the same peak with
    50 % more understeer steering is a car change (steering_left differs), never the
    driver's; the baseline against itself is neither (the choices do not differ)."""
    s = np.arange(0.0, 3000.0, 1.0)
    tr = SimpleNamespace(s=s, curvature=np.where((s > 100) & (s < 2300), 1 / 60.0, 0.0),
                         length=3000.0)
    kw = {"wheelbase_m": L, "steering_ratio": RATIO}
    fb = cap.capability_features(_sweep(15.0, K), tr, **kw)
    cautious = cap.driver_suspected(cap.capability_features(_sweep(13.5, K), tr, **kw), fb)
    assert cautious["suspected"] and cautious["responses_changed"] == [], cautious
    assert cautious["capability_used_vs_model"] == pytest.approx(0.9, abs=0.01)
    car = cap.driver_suspected(cap.capability_features(_sweep(13.5, 1.5 * K), tr, **kw), fb)
    assert not car["suspected"] and "steering_left" in car["responses_changed"], car
    same = cap.driver_suspected(fb, fb)
    assert not same["suspected"] and same["capability_used_vs_model"] == pytest.approx(1.0)


def _baseline_and_cautious() -> tuple[dict, dict]:
    """Capability features of the baseline sweep (peak ay 15 m/s^2) and of a cautious driver
    in the same car (the same understeer law to 13.5 m/s^2, 90 % of the peak), on a 3 km lap
    with one 60 m corner from 100 to 2300 m."""
    s = np.arange(0.0, 3000.0, 1.0)
    tr = SimpleNamespace(s=s, curvature=np.where((s > 100) & (s < 2300), 1 / 60.0, 0.0),
                         length=3000.0)
    kw = {"wheelbase_m": L, "steering_ratio": RATIO}
    return (cap.capability_features(_sweep(15.0, K), tr, **kw),
            cap.capability_features(_sweep(13.5, K), tr, **kw))


def test_a_fitted_driver_with_no_car_cause_standing_is_the_driver_verdict():
    """The driver nuisance fitted and no car cause named: ``driver``. A car cause beside it
    that the responses cannot refute (its own lap changes no response) keeps the car's
    verdict: the comparison never clears a cause it cannot see."""
    fb, fs = _baseline_and_cautious()
    drv = {"name": "driver", "target": "driver", "values": {"driver.corner_left": 0.873}}
    v = cap.driver_verdict(fs, fb, [drv])
    assert v["driver_explains"] and v["driver_fitted"] == {"driver.corner_left": 0.873}, v
    unseen = {"name": "tyre_asymmetry", "target": "car", "features": fs}
    v = cap.driver_verdict(fs, fb, [drv, unseen], reference_features=fs)
    assert not v["driver_explains"] and v["car_causes_standing"] == ["tyre_asymmetry"], v


def test_choices_that_differ_with_nothing_named_are_not_the_driver_verdict():
    """The same cautious lap (90 % of the baseline's peak ay, the same car) with no cause named
    at all - no driver fit accepted, no car cause to refute: the choices differ, but nothing
    has explained the lap, so the verdict is not ``driver`` (session 9: rear grip x0.941 came
    out ``driver`` with the driver's own fit refused)."""
    fb, fs = _baseline_and_cautious()
    v = cap.driver_verdict(fs, fb, [])
    assert v["mean_capability_used_vs_baseline"] == pytest.approx(0.9, abs=0.01)
    assert v["car_responses_changed"] == [] and not v["driver_explains"], v


def _gate_base(monkeypatch, baseline_log):
    """A stand-in baseline for :func:`cap.driver_gate`: logs are their own exports."""
    from lmp2drake.analysis.diagnose import residuals

    s = np.arange(0.0, 3000.0, 1.0)
    tr = SimpleNamespace(s=s, curvature=np.where((s > 100) & (s < 2300), 1 / 60.0, 0.0),
                         length=3000.0)
    monkeypatch.setattr(residuals, "export_model", lambda base, log, sensor: log)
    monkeypatch.setattr(cap, "_geometry", lambda base: {"wheelbase_m": L, "steering_ratio": RATIO})
    return SimpleNamespace(model=baseline_log, sim_log=baseline_log, track=tr, car="lmp2-2sds",
                           measured=baseline_log, features={})


def test_the_driver_gate_judges_the_responses_against_the_baseline(monkeypatch):
    """Issue-14 table case 01 (mass + grade): once a car cause is held whose lap matches the
    measured car's responses, a gate judged against the held model would open and let the
    driver's fractions take what is left. Judged against the baseline it stays shut: the
    measured car (50 % more understeer steering) is a car change. The cautious driver on the
    baseline car opens it at every step."""
    base = _gate_base(monkeypatch, _sweep(15.0, K))
    car_changed = _sweep(13.5, 1.5 * K)
    held = SimpleNamespace(names=("mass",), sim_log=_sweep(15.0, 1.5 * K), sensor={})
    g = cap.driver_gate(base, car_changed)
    first = g(SimpleNamespace(names=(), sim_log=base.sim_log, sensor={}))
    later = g(held)
    assert not first["suspected"] and "steering_left" in first["responses_changed"], first
    assert not later["suspected"] and later["responses_against"] == "baseline", later
    assert later["choices_differ_from_held"], later       # the held model's choices do differ
    # what the held-model gate would have said: the responses match, so it would open
    old = cap.driver_suspected(cap.capability_features(car_changed, base.track,
                                                       wheelbase_m=L, steering_ratio=RATIO),
                               cap.capability_features(held.sim_log, base.track,
                                                       wheelbase_m=L, steering_ratio=RATIO))
    assert old["suspected"], old
    cautious = cap.driver_gate(base, _sweep(13.5, K))
    assert cautious(SimpleNamespace(names=(), sim_log=base.sim_log, sensor={}))["suspected"]
    assert cautious(held)["suspected"]


def test_a_driver_fit_must_move_the_drivers_choices(monkeypatch):
    """A fitted driver whose lap uses the same envelope, brake points and apex speeds as the
    held model's has fitted roughness, not a driver: ``moved`` False; one at 90 % of the peak
    ay (1.5 % is the tolerance) moved them."""
    base = _gate_base(monkeypatch, _sweep(15.0, K))
    held = SimpleNamespace(names=(), sim_log=_sweep(15.0, K), sensor={})
    same = cap.driver_choices_moved(base, held, _sweep(15.0 * 1.005, K))
    assert not same["moved"] and same["capability_used_vs_held"] == pytest.approx(1.005, abs=0.002)
    slower = cap.driver_choices_moved(base, held, _sweep(13.5, K))
    assert slower["moved"] and slower["capability_used_vs_held"] == pytest.approx(0.9, abs=0.01)


def test_a_driver_fit_that_accounts_for_the_measured_drivers_choices_moved_them(monkeypatch):
    """The measured driver uses 98 % of the held model's peak ay (past the 1.5 % tolerance). A
    fit at 99 % moves our driver's choices by less than the tolerance, but leaves the measured
    lap within it: it accounts for the measured driver, ``moved`` (session 8, the session-7
    held-out case 13). A fit that stays at the held model's envelope does not."""
    base = _gate_base(monkeypatch, _sweep(15.0, K))
    base.measured = _sweep(14.7, K)
    held = SimpleNamespace(names=(), sim_log=_sweep(15.0, K), sensor={})
    near = cap.driver_choices_moved(base, held, _sweep(14.85, K))
    assert near["capability_used_vs_held"] == pytest.approx(0.99, abs=0.003), near
    assert near["moved"] and near["accounts_for_measured_choices"], near
    same = cap.driver_choices_moved(base, held, _sweep(15.0 * 1.005, K))
    assert not same["moved"] and not same["accounts_for_measured_choices"], same


def test_a_named_car_cause_the_responses_refute_takes_the_named_verdict_with_it():
    """The cautious driver in the baseline car (90 % of its peak ay, the same understeer law),
    diagnosed as a grip loss (whose own lap steers 50 % more at the same ay) with a cause the
    responses cannot see beside it (its lap is the baseline's): the grip is refuted by the
    unchanged steering, the unseen cause stands, so the driver is not the verdict, and the
    named set found on top of the refuted cause cannot stand either: ``unexplained``
    (session 9's draw 6, case 15). An accelerometer bias named beside them moves the channels
    the responses are measured in, and the verdict stays the diagnosis's."""
    s = np.arange(0.0, 3000.0, 1.0)
    tr = SimpleNamespace(s=s, curvature=np.where((s > 100) & (s < 2300), 1 / 60.0, 0.0), length=3000.0)
    kw = {"wheelbase_m": L, "steering_ratio": RATIO}
    fb = cap.capability_features(_sweep(15.0, K), tr, **kw)
    fs = cap.capability_features(_sweep(13.5, K), tr, **kw)
    grip = {"name": "tyre_grip", "target": "car",
            "features": cap.capability_features(_sweep(13.5, 1.5 * K), tr, **kw)}
    unseen = {"name": "tyre_asymmetry", "target": "car", "features": fb}
    v = cap.driver_verdict(fs, fb, [grip, unseen])
    assert not v["driver_explains"] and v["car_causes_standing"] == ["tyre_asymmetry"], v
    assert [c["name"] for c in v["car_causes_contradicted"]] == ["tyre_grip"]
    why = cap.refuted_named_verdict("partially_explained", v)
    assert why is not None and "tyre_grip (its steering_left unchanged" in why, why
    assert cap.refuted_named_verdict("unexplained", v) is None
    bias = {"name": "accelerometer_bias", "target": "sensor"}
    vb = cap.driver_verdict(fs, fb, [grip, unseen, bias])
    assert vb["car_causes_contradicted"] and cap.refuted_named_verdict("explained", vb) is None
    # nothing refuted (the grip's lap is the measured car's): the verdict stays
    vt = cap.driver_verdict(fs, fb, [dict(grip, features=fs), unseen])
    assert vt["car_causes_contradicted"] == [] and cap.refuted_named_verdict("explained", vt) is None
