"""A cause is named only beyond the model's own tolerance and beyond its reported uncertainty
(diagnose/ranking.py: relevance with the nuisances, Z_NAMED): figures by hand."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import lmp2drake.analysis.diagnose.ranking as ranking
from lmp2drake.analysis.diagnose.identifiability import nuisance_tolerance
from lmp2drake.analysis.diagnose.ranking import (
    MIN_RELEVANT_FRACTION,
    Z_NAMED,
    detection_z,
    joint_refit,
    relevance,
    weakest_undetected,
)
from lmp2drake.analysis.effects import DRIVER_NUISANCE, get_effect

DRAG, MASS, BRAKES = get_effect("drag"), get_effect("mass"), get_effect("brakes")


def test_nuisance_tolerance_is_half_a_percent_of_mass_and_one_of_drag():
    """The bundled car: chassis 960 kg (Table 2.1), Cd scale 1.0; an
    override of the chassis mass moves the tolerance with it."""
    tol = nuisance_tolerance(SimpleNamespace(car="lmp2-3sds", overrides={}))
    assert tol["chassis.added_mass_kg"] == pytest.approx(0.005 * 960.0)
    assert tol["aero.cd_scale"] == pytest.approx(0.01)
    tol = nuisance_tolerance(SimpleNamespace(car="lmp2-3sds", overrides={"chassis.mass_kg": 1000.0}))
    assert tol["chassis.added_mass_kg"] == pytest.approx(5.0)


def test_relevance_counts_only_what_lies_beyond_the_tolerance():
    """Drag 0.985 (the session-8 draw 4's case 08 beside a Cd nuisance of 0.992): 0.025 of the
    0.6 range from nominal, 0.0083 beyond the 1 % tolerance, under the 2 % floor; drag 0.97
    stays relevant (0.033). Added mass 6 kg: 0.06 of its 100 kg range, 0.012 beyond 4.8 kg."""
    tol = {"aero.cd_scale": 0.01, "chassis.added_mass_kg": 4.8}
    assert relevance(DRAG, {"aero.cd_scale": 0.985}) == pytest.approx(0.025)
    assert relevance(DRAG, {"aero.cd_scale": 0.985}, tol) == pytest.approx(0.005 / 0.6)
    assert relevance(DRAG, {"aero.cd_scale": 0.985}, tol) < MIN_RELEVANT_FRACTION
    assert relevance(DRAG, {"aero.cd_scale": 0.97}, tol) == pytest.approx(0.02 / 0.6)
    assert relevance(DRAG, {"aero.cd_scale": 1.005}, tol) == 0.0
    assert relevance(MASS, {"chassis.added_mass_kg": 6.0}, tol) == pytest.approx(0.012)


def _cause(values: dict, sigmas: dict, **extra) -> dict:
    return {"parameters": {k: {"value": v, "sigma": sigmas[k], "sigma_statistical": sigmas[k],
                               "sigma_residual_correlation": sigmas[k], "sigma_nuisance": 0.0}
                           for k, v in values.items()}, **extra}


def test_detection_z_is_the_distance_from_nominal_in_reported_sigma():
    assert detection_z(DRAG, _cause({"aero.cd_scale": 0.985}, {"aero.cd_scale": 0.015})) \
        == pytest.approx(1.0)
    assert detection_z(MASS, _cause({"chassis.added_mass_kg": 30.0},
                                    {"chassis.added_mass_kg": 2.0})) == pytest.approx(15.0)
    assert detection_z(DRAG, _cause({"aero.cd_scale": 0.9}, {"aero.cd_scale": 0.0})) == math.inf


def test_a_family_far_off_nominal_is_detected_one_through_it_is_not():
    """Brakes with a trade-off: marginal sigmas 0.2 (torque) and 0.15 (balance), the family
    along (0.2, -0.15) (torque up, balance down), sigma 0.01 across it with correlation
    -0.95. Fit (0.9, 0.6) for nominal (1.0, 0.7): marginal z 0.5 and 0.67, but nominal lies
    |n . dev| = |0.6 (-0.1) + 0.8 (-0.1)| = 0.14 across the line, whose sigma is
    sqrt(0.36 + 0.64 - 2 0.95 0.48) 0.01 = 0.00297: z = 47. A fit (0.9, 0.775) has nominal on
    its line (dev parallel to the direction): only the marginal z, 0.5, counts."""
    d = {"brakes.torque_scale": 0.2, "brakes.front_balance": -0.15}
    corr = [[1.0, -0.95], [-0.95, 1.0]]
    sig = {"brakes.torque_scale": 0.2, "brakes.front_balance": 0.15}
    off = _cause({"brakes.torque_scale": 0.9, "brakes.front_balance": 0.6}, sig,
                 family={"direction": d}, correlation=corr)
    for q in off["parameters"].values():
        q["sigma_residual_correlation"] = 0.01
    assert detection_z(BRAKES, off) == pytest.approx(0.14 / (0.01 * math.sqrt(1.0 - 0.912)), rel=1e-6)
    through = _cause({"brakes.torque_scale": 0.9, "brakes.front_balance": 0.775}, sig,
                     family={"direction": d}, correlation=corr)
    for q in through["parameters"].values():
        q["sigma_residual_correlation"] = 0.01
    assert detection_z(BRAKES, through) == pytest.approx(0.5)
    assert detection_z(BRAKES, through) < Z_NAMED < detection_z(BRAKES, off)


def _winner(effect):
    return {"name": effect.name, "effect": effect, "theta": {p.key: p.nominal for p in effect.fitted}}


def test_weakest_undetected_skips_the_driver_and_picks_the_smallest():
    drag, mass, drv = _winner(DRAG), _winner(MASS), _winner(DRIVER_NUISANCE)
    joint = {"causes": [
        _cause({"aero.cd_scale": 0.985}, {"aero.cd_scale": 0.015}),                 # z 1.0
        _cause({"chassis.added_mass_kg": 5.0}, {"chassis.added_mass_kg": 2.0}),     # z 2.5
        _cause({p.key: p.nominal for p in DRIVER_NUISANCE.fitted},
               {p.key: 1.0 for p in DRIVER_NUISANCE.fitted}),                       # z 0
    ]}
    w, z = weakest_undetected([drag, mass, drv], joint)
    assert w is drag and z == pytest.approx(1.0)
    joint["causes"][0] = _cause({"aero.cd_scale": 0.9}, {"aero.cd_scale": 0.015})
    w, z = weakest_undetected([drag, mass, drv], joint)
    assert w is mass and z == pytest.approx(2.5)
    joint["causes"][1] = _cause({"chassis.added_mass_kg": 30.0}, {"chassis.added_mass_kg": 2.0})
    assert weakest_undetected([drag, mass, drv], joint) is None


def test_joint_refit_removes_the_undetected_cause_and_refits_the_rest(monkeypatch):
    """Wind and drag named; the joint refit leaves drag at 0.985 +- 0.015 (z = 1): drag is
    removed with why, and the wind alone is refitted (a second finalise, on the wind only),
    whose report is the one returned."""
    wind, drag = _winner(get_effect("wind")), _winner(DRAG)
    calls = []
    point = SimpleNamespace(al="al-wind", log="log-wind")

    def fake_finalise(base, winners, n_eff, say=None):
        calls.append([w["name"] for w in winners])
        causes = [_cause({"environment.wind_speed_mps": 7.0, "environment.wind_from_deg": 300.0},
                         {"environment.wind_speed_mps": 0.14, "environment.wind_from_deg": 1.0})]
        if len(winners) == 2:
            causes.append(_cause({"aero.cd_scale": 0.985}, {"aero.cd_scale": 0.015}))
        for c, w in zip(causes, winners):
            c["name"] = w["name"]
        return {"causes": causes, "sse": 120.0, "k": 2, "point": point}

    monkeypatch.setattr(ranking, "finalise", fake_finalise)
    left, joint, al, log = joint_refit(SimpleNamespace(), [wind, drag], 400.0, 300)
    assert calls == [["wind", "drag"], ["wind"]]
    assert left == [wind] and (al, log) == ("al-wind", "log-wind")
    assert [c["name"] for c in joint["causes"]] == ["wind"]
    assert drag["dropped"]["detection_z"] == pytest.approx(1.0)
    assert drag["dropped"]["beside"] == ["wind"] and "z = 1.00" in drag["dropped"]["why"]
    assert joint["sse_drop_pct"] == pytest.approx(70.0)
    assert np.isfinite(joint["p_value"]) and joint["p_value"] < 1e-6


def test_drop_by_block_puts_the_gain_where_it_was_made():
    """A 500 m lap on a 2 m grid (250 samples), speed only (tolerance 0.25 m/s). The reference
    model is 0.5 m/s slow everywhere (residual 2 tolerances: SSE 4 per sample); the fit
    mends 200-400 m only. Blocks of 200 m: 0-198, 200-398, 400-498 m (100, 100, 50 samples),
    SSE 400/400/200 before, 400/0/200 after."""
    from lmp2drake.analysis.diagnose.residuals import drop_by_block
    import pandas as pd

    s = np.arange(250) * 2.0
    meas = np.full(250, 30.0)
    ref = pd.DataFrame({"s_m": s, "meas_speed_mps": meas, "model_speed_mps": meas - 0.5})
    fit_model = np.where((s >= 200) & (s < 400), 30.0, 29.5)
    fit = pd.DataFrame({"s_m": s, "meas_speed_mps": meas, "model_speed_mps": fit_model})
    base = SimpleNamespace(al=ref)
    blocks = drop_by_block(base, ref, fit)
    assert [(b["s_start_m"], b["s_end_m"]) for b in blocks] == [(0.0, 198.0), (200.0, 398.0), (400.0, 498.0)]
    assert [b["sse_ref"] for b in blocks] == pytest.approx([400.0, 400.0, 200.0])
    assert [b["sse_fit"] for b in blocks] == pytest.approx([400.0, 0.0, 200.0])
    assert [b["n"] for b in blocks] == [100, 100, 50]


def test_the_step_test_without_the_best_block_by_hand():
    """Three blocks of 100 samples on 30 effective samples (10 a block), one parameter.
    A gain made in one block (200 -> 50) leaves nothing without it: p = 1. A gain spread
    evenly (100 -> 80 in each) keeps 200 -> 160 on 20 effective samples without the best:
    F = 40 / (160 / 19) = 4.75 on (1, 19) degrees of freedom."""
    from scipy.stats import f as fdist

    from lmp2drake.analysis.diagnose.ranking import p_without_best_block

    one = [{"n": 100, "sse_ref": 100.0, "sse_fit": 100.0}, {"n": 100, "sse_ref": 100.0, "sse_fit": 100.0},
           {"n": 100, "sse_ref": 200.0, "sse_fit": 50.0}]
    assert p_without_best_block(one, 1, 30) == 1.0
    spread = [{"n": 100, "sse_ref": 100.0, "sse_fit": 80.0} for _ in range(3)]
    assert p_without_best_block(spread, 1, 30) == pytest.approx(fdist.sf(4.75, 1, 19), rel=1e-9)
    assert p_without_best_block(spread[:2], 1, 30) is None


def test_a_car_cause_at_its_range_end_forbids_naming_it():
    """Wind at 10 m/s (its range end) is refused; at 9.9 m/s (1 % of the range inside) it is
    not; zero wind is its nominal, not an end; a direction of 359.99 deg is no end either.
    Downforce x0.70 (the 0.7..1.3 range's end) is refused; a logger cause is not judged."""
    from lmp2drake.analysis.diagnose.ranking import at_range_end

    wind = get_effect("wind")
    w = {"effect": wind, "theta": {"environment.wind_speed_mps": 10.0, "environment.wind_from_deg": 359.99}}
    msgs = at_range_end([w])
    assert len(msgs) == 1 and msgs[0].startswith("wind fitted at the end of its range"), msgs
    w["theta"]["environment.wind_speed_mps"] = 9.9
    assert at_range_end([w]) == []
    w["theta"]["environment.wind_speed_mps"] = 0.0
    assert at_range_end([w]) == []
    df = get_effect("downforce")
    lo = df.fitted[0].lo
    assert len(at_range_end([{"effect": df, "theta": {df.fitted[0].key: lo}}])) == 1
    ts = get_effect("time_offset")
    assert at_range_end([{"effect": ts, "theta": {ts.fitted[0].key: ts.fitted[0].hi}}]) == []


def test_a_calm_days_wind_is_not_a_cause():
    """The baseline day is calm; a calm day has up to 1.5 m/s of unlogged wind (Beaufort 1).
    The tolerance carries it; 1.36 m/s (the other tyre set's wind in session 9's draw 6 case
    09) is within it, 1.6 m/s lies 0.1 m/s (0.01 of the 10 m/s range) beyond it, under the 2 %
    floor, 1.9 m/s is 0.04 beyond and named, 6.9 m/s (case 10's truth) 0.54."""
    wind = get_effect("wind")
    tol = nuisance_tolerance(SimpleNamespace(car="lmp2-3sds", overrides={}))
    assert tol["environment.wind_speed_mps"] == pytest.approx(1.5)
    rel = {v: relevance(wind, {"environment.wind_speed_mps": v, "environment.wind_from_deg": 170.0}, tol)
           for v in (1.36, 1.6, 1.9, 6.9)}
    assert rel[1.36] == 0.0
    assert rel[1.6] == pytest.approx(0.01) and rel[1.6] < MIN_RELEVANT_FRACTION
    assert rel[1.9] == pytest.approx(0.04) and rel[6.9] == pytest.approx(0.54)


def test_a_brake_torque_within_the_pads_spread_is_not_a_cause():
    """Pads' friction moves with temperature by several per cent; 2 % of the torque is a model
    tolerance. The session-11 slow test's stand-in, torque 0.9879 / balance 0.6965 beside
    engine x1.081 + 30.9 kg, lies within it (relevance 0, was 0.0202 over the 2 % floor);
    draw 10's brakes x0.81 lies 0.17 beyond it (0.283 of the 0.6 range); 0.96 is 0.02 beyond,
    0.033 of the range, named. The balance has no tolerance: 0.64 is 0.2 of its 0.3 range."""
    brakes = get_effect("brakes")
    tol = nuisance_tolerance(SimpleNamespace(car="lmp2-3sds", overrides={}))

    def rel(t, b=0.70):
        return relevance(brakes, {"brakes.torque_scale": t, "brakes.front_balance": b}, tol)

    assert rel(0.9879, 0.6965) == pytest.approx(0.0035 / 0.3) and rel(0.9879, 0.6965) < MIN_RELEVANT_FRACTION
    assert rel(0.81) == pytest.approx(0.17 / 0.6)
    assert rel(0.96) == pytest.approx(0.02 / 0.6) and rel(0.96) >= MIN_RELEVANT_FRACTION
    assert rel(1.0, 0.64) == pytest.approx(0.2)


def test_a_screened_cause_that_could_be_significant_alone_is_fitted(monkeypatch):
    """Session 9's draw 6 case 03 (rear grip x0.949): the screening predicted 4770 for
    tyre_longitudinal, 2318, 1846 and 564 for tyre_balance, 81 for the odometer. 20 % of the
    best is 954, which left tyre_balance out; on a held model where 320 would be significant by
    itself it is fitted too (the four largest, the limit), and the odometer's 81 is not."""
    fitted = []

    def fake_fit(base, e, theta, **kw):
        fitted.append(e.name)
        return {"sse": 1000.0, "theta": theta}

    monkeypatch.setattr(ranking, "fit_effect", fake_fit)
    monkeypatch.setattr(ranking, "significant_drop", lambda held: 320.0)
    scr = [{"name": n, "predicted_sse_drop": d, "theta": {}} for n, d in
           (("tyre_longitudinal", 4770.0), ("tyre_asymmetry", 2318.0), ("wind", 1846.0),
            ("tyre_balance", 564.0), ("distance_scale", 81.0))]
    held = SimpleNamespace(names=[], car={}, sensor={})
    ranking.fit_candidates(None, scr, 1e4, 300, held=held, limit=4)
    assert fitted == ["tyre_longitudinal", "tyre_asymmetry", "wind", "tyre_balance"]
    fitted.clear()
    ranking.fit_candidates(None, scr, 1e4, 300, held=None, limit=4)
    assert fitted == ["tyre_longitudinal", "tyre_asymmetry", "wind"]
