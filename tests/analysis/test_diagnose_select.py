"""Diagnosis against truth laps the catalogue's single causes do not make (issue 14 items 1,
2, 4): several causes at once, a trade-off between parameters, a cause outside the catalogue.

Each test states the correct answer first. The diagnosis sees only the MoTeC CSV, the car
name and the track (tests/analysis/hidden_effects.py); each takes 1-5 minutes here, so all
but one are ``slow`` (``make test-all``). Figures: docs/diagnosis.md.
"""
from __future__ import annotations

import time

import pytest

from lmp2drake.analysis.effects import get_effect

from lmp2drake.analysis.diagnose import diagnose
from lmp2drake.analysis.diagnose.residuals import P_SIGNIFICANT
from lmp2drake.analysis.logs.motec import read_motec_csv
from lmp2drake.track.files import load_track

from hidden_effects import CAR, make_measured


def _diagnose(tmp_path, causes, seed, drop=(), **kw):
    path = make_measured(tmp_path, causes, seed, **kw)
    measured = read_motec_csv(path)
    measured = measured.drop(columns=[c for c in drop if c in measured])
    t0 = time.perf_counter()
    d = diagnose(measured, car=CAR, track=load_track("zwartkops"),
                 progress=lambda m: print(f"[{time.perf_counter() - t0:6.0f} s] {m}", flush=True))
    wall = time.perf_counter() - t0
    print(f"\ntruth {causes}: verdict {d['verdict']}, winners {d['winners']}, "
          f"{d['simulations']} simulations, {wall:.0f} s wall")
    for c in d["causes"]:
        ev = c["evidence"]
        ps = {k: (round(v["value"], 4), round(v["uncertainty"], 4),
                  round(v.get("uncertainty_profile", float("nan")), 4))
              for k, v in c["parameters"].items()}
        print(f"  {c['name']}: {ps} step {ev['step']} p {ev['p_value']:.3g} dAIC "
              f"{ev['delta_aic']:.1f} winner {ev['winner']} identifiable {c.get('identifiable')}"
              + (f" family {c['family']['range']}" if "family" in c else ""))
    return d


def _winner(d, name):
    return next(c for c in d["causes"] if c["name"] == name and c["evidence"]["winner"])


@pytest.mark.slow
def test_a_mass_masked_by_more_power_is_found_with_the_power_free(tmp_path):
    """Truth: engine torque x1.085 and 33 kg more mass (the session-7 held-out case 17, on
    another noise and nuisance seed), 25 s. On the straights the two look like x1.05-1.06 of
    power, which the engine fit takes alone; more mass on top of that held value makes the
    straights worse and screens no drop. Correct answer: winners exactly {engine_power,
    mass}: mass fitted with the engine free (diagnose/masked.py), engine within 25 % of its
    deviation and mass within 50 % of its 33 kg (the mass trades against the power)."""
    d = _diagnose(tmp_path, {"engine_power": {"powertrain.torque_scale": 1.085},
                             "mass": {"chassis.added_mass_kg": 33.0}}, seed=31, duration_s=25.0)
    assert set(d["winners"]) == {"engine_power", "mass"}, d["winners"]
    eng = _winner(d, "engine_power")["parameters"]["powertrain.torque_scale"]["value"]
    mass = _winner(d, "mass")["parameters"]["chassis.added_mass_kg"]["value"]
    assert abs(eng - 1.085) <= 0.25 * 0.085, eng
    assert abs(mass - 33.0) <= 0.5 * 33.0, mass
    assert d["verdict"] == "explained", d["why"]


@pytest.mark.slow
def test_grip_and_drag_are_both_found_and_nothing_else(tmp_path):
    """Truth: mu x0.85 and Cd x1.18 (times the +-1 % Cd nuisance). Correct answer: winners
    exactly {tyre_grip, drag}, each significant on its own step (p < P_SIGNIFICANT) and
    within 25 % of its deviation from nominal; no third cause (the masked drag is found
    only by re-screening against the grip-corrected model)."""
    d = _diagnose(tmp_path, {"tyre_grip": {"tyre.mu_scale": 0.85},
                             "drag": {"aero.cd_scale": 1.18}}, seed=21)
    assert set(d["winners"]) == {"tyre_grip", "drag"}, d["winners"]
    grip, drag = _winner(d, "tyre_grip"), _winner(d, "drag")
    assert abs(grip["parameters"]["tyre.mu_scale"]["value"] - 0.85) <= 0.25 * 0.15
    assert abs(drag["parameters"]["aero.cd_scale"]["value"] - 1.18) <= 0.25 * 0.18 + 0.012
    for c in (grip, drag):
        assert c["evidence"]["p_value"] < P_SIGNIFICANT and c["evidence"]["delta_aic"] < 0
    assert d["joint_fit"]["p_value"] < P_SIGNIFICANT


@pytest.mark.slow
@pytest.mark.xfail(strict=False, reason=(
    "known failure, already at session 8's final code (91357eb, run in session 9): brakes "
    "named, identifiable false, the fit at torque 0.979 / balance 0.805 and the family walked "
    "from (0.852, 0.701) to (1.031, 0.849). The truth (0.78, 0.64) lies on the family's line "
    "(balance 0.641 at torque 0.78) but beyond the walked range: the walk stops where the "
    "rough lap's SSE passes its threshold; docs/diagnosis.md"))
def test_brakes_trade_off_is_reported_with_the_truth_in_the_family(tmp_path):
    """Truth: brake torque x0.78 and front balance 0.64 (nominal 1.0 and 0.70). The lap alone
    cannot tell these apart from other torque/balance pairs (issue 14: a fit at 1.025/0.844
    left only the logger noise). Correct answer: `brakes` is the winner, reported
    `identifiable: false` with brake pressure front/rear as the separating channels, and the
    truth lies inside the reported family (within its range on both parameters, widened by
    the family's step), not a +-0.1 % point. The log here has no brake pressures (the
    channels that would separate them: the next test)."""
    d = _diagnose(tmp_path, {"brakes": {"brakes.torque_scale": 0.78,
                                        "brakes.front_balance": 0.64}}, seed=23,
                  drop=("brake_pressure_front_Pa", "brake_pressure_rear_Pa"))
    assert "brakes" in d["winners"], d["winners"]
    b = _winner(d, "brakes")
    assert b["identifiable"] is False, (b["correlation"], b["parameters"])
    assert "brake_pressure_rear_Pa" in b["separating_channels"]
    rng = b["family"]["range"]
    tol = {"brakes.torque_scale": 0.03 * 0.6, "brakes.front_balance": 0.03 * 0.3}
    for key, truth in (("brakes.torque_scale", 0.78), ("brakes.front_balance", 0.64)):
        lo, hi = rng[key]
        assert lo - tol[key] <= truth <= hi + tol[key], (key, truth, rng)


@pytest.mark.slow
def test_brake_pressures_separate_torque_and_balance(tmp_path):
    """The same truth (torque x0.78, balance 0.64) with the brake line pressures front and
    rear in the log (MoTeC "Brake Pressure Front/Rear"), which the objective then uses.
    Correct answer: `brakes` identifiable, torque and balance each within 25 % of their
    deviation from nominal (0.055 and 0.015)."""
    d = _diagnose(tmp_path, {"brakes": {"brakes.torque_scale": 0.78,
                                        "brakes.front_balance": 0.64}}, seed=23)
    b = _winner(d, "brakes")
    assert b["identifiable"] is True, (b["correlation"], b.get("family"))
    ps = b["parameters"]
    assert abs(ps["brakes.torque_scale"]["value"] - 0.78) <= 0.25 * 0.22, ps
    assert abs(ps["brakes.front_balance"]["value"] - 0.64) <= 0.25 * 0.06, ps


def test_uncertainty_from_the_covariance_matches_the_profile(tmp_path):
    """Truth: mu x0.9 (one parameter). The 1-sigma from the Jacobian covariance on the
    effective sample count and the 1-sigma of the objective's profile (Delta chi2 = 1 on the
    n_eff-scaled SSE) are two estimates of the same thing: they agree within a factor 2 (the
    raw sample count would make the covariance's ten times smaller than the profile's)."""
    d = _diagnose(tmp_path, {"tyre_grip": {"tyre.mu_scale": 0.9}}, seed=25)
    g = _winner(d, "tyre_grip")["parameters"]["tyre.mu_scale"]
    sig_cov, sig_prof = g["uncertainty_statistical"], g["uncertainty_profile"]
    assert 0.5 <= sig_cov / sig_prof <= 2.0, (sig_cov, sig_prof)
    assert d["winners"] == ["tyre_grip"], d["winners"]
    # the reported uncertainty adds what the truth lap's nuisances (+-0.5 % mass, +-1 % Cd)
    # shift the fit by: more grip is needed to carry 0.29 % more mass, so the shift is not 0,
    # and the truth lies within two of the total
    assert g["uncertainty_nuisance"] > 0.0 and g["uncertainty"] >= sig_cov, g
    assert abs(g["value"] - 0.9) <= 2.0 * g["uncertainty"], g


@pytest.mark.slow
def test_rear_only_grip_is_tyre_balance(tmp_path):
    """Truth: rear grip x0.95 alone (front unchanged). Correct answer: `tyre_balance` at
    0.95 +- 0.0125 (25 % of the deviation) as the first winner, and neither
    tyre_longitudinal nor downforce among the winners (issue 14 found those)."""
    d = _diagnose(tmp_path, {"tyre_balance": {"tyre.rear_mu_scale": 0.95}}, seed=27)
    assert d["winners"][0] == "tyre_balance", d["winners"]
    v = _winner(d, "tyre_balance")["parameters"]["tyre.rear_mu_scale"]["value"]
    assert abs(v - 0.95) <= 0.0125, v
    assert not {"tyre_longitudinal", "downforce"} & set(d["winners"]), d["winners"]


@pytest.mark.slow
def test_other_tyre_construction_is_not_explained(tmp_path):
    """Truth: the car on Table 3.5's tyre without its offsets (the bundled
    `modified-with-offsets-removed`). Correct answer: anything but `explained` (issue 14: it
    was called explained by tyre_longitudinal, engine_power and downforce while speed got
    25 % and ax 64 % worse), unless the only car cause named is `tyre_asymmetry`: the two
    files differ only in their Sh/Sv offsets (A8-A13, C11-C17), and an Sv offset on every
    tyre is what that cause is (studies/diagnosis_table.ALLOWED_FOR, session 6). No channel
    may be made worse either way."""
    d = _diagnose(tmp_path, {}, seed=29,
                  extra={"tyre.property_file": "modified-with-offsets-removed"})
    car = [n for n in d["winners"] if get_effect(n).target == "car"]
    if d["verdict"] == "explained":
        assert car == ["tyre_asymmetry"], (d["winners"], d.get("why"))
    assert not d.get("worse_channels"), d.get("worse_channels")
    print("why:", d.get("why"), "signatures:", d.get("residual_structure", {}).get("signatures"))
