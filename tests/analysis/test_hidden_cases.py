"""Hidden cases from outside the fitted model (issue 14 item 5): the generator, and the
cautious driver the diagnosis must not blame on the car."""
from __future__ import annotations

import json
import math

import pytest

from lmp2drake.analysis.correlate import split_driver
from lmp2drake.analysis.diagnose import diagnose
from lmp2drake.analysis.effects import get_effect
from lmp2drake.analysis.logs.motec import read_motec_csv
from lmp2drake.lap.scenario import LapScenario
from lmp2drake.lap.simulate import driver_limits
from lmp2drake.track.files import load_track

from hidden_effects import (CAR, CAUTIOUS_DRIVER, CLASSES, DRAWN_CAUSES, OUT_OF_CATALOGUE,
                            draw_cases, make_measured)


def test_case_draws_are_reproducible_and_cover_every_class():
    a, b = draw_cases(20, 142026), draw_cases(20, 142026)
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
    assert json.dumps(draw_cases(20, 7), sort_keys=True) != json.dumps(a, sort_keys=True)
    # equal shares of the five classes, every out-of-catalogue kind present
    assert {c["class"]: sum(x["class"] == c["class"] for x in a) for c in a} == {k: 4 for k in CLASSES}
    assert {c["kind"] for c in a if c["class"] == "out_of_catalogue"} == set(OUT_OF_CATALOGUE)
    for c in a:
        assert c["answer"], c                     # the correct answer is stated before the run
        k = {"single": 1, "double": 2, "triple": 3}.get(c["class"])
        if k:
            assert len(c["causes"]) == k and set(c["causes"]) <= set(DRAWN_CAUSES)
            assert (c["masked"] is None) == (k == 1)
            for name, mag in c["causes"].items():
                e = get_effect(name)
                assert e.apply({}, mag)           # inside the catalogue's range
                # the masked cause at 20-35 % of the way to a range end, the others 40-90 %
                for p in e.fitted:
                    end_dist = max(abs(p.hi - p.nominal), abs(p.lo - p.nominal))
                    frac = abs(mag[p.key] - p.nominal) / end_dist
                    assert frac <= 0.9 + 1e-9
                    if name == c["masked"]:
                        assert frac <= 0.35 + 1e-9
        elif c["class"] == "driver":
            assert c["expected"] == "no_car_cause" and not c["causes"]
            lim = driver_limits(LapScenario(driver_limits=split_driver(c["extra"])[1]))
            assert all(0.7 < getattr(lim, f) <= 1.0 for f in ("drive", "brake", "corner_left",
                                                              "corner_right"))
        else:
            assert c["expected"] == "not_explained" and not c["causes"]


def test_driver_limits_reach_the_scenario():
    """driver.* overrides become the scenario's limit fractions and driver parameters."""
    car, lim, par = split_driver({"tyre.mu_scale": 0.9, **CAUTIOUS_DRIVER})
    assert car == {"tyre.mu_scale": 0.9} and par == {"preview_time_s": 0.5}
    got = driver_limits(LapScenario(driver_limits=lim))
    assert (got.drive, got.brake, got.corner_left, got.corner_right) == (0.86, 0.80, 0.94, 0.95)
    # ours, untouched: Table 4.1
    ours = driver_limits(LapScenario())
    assert (ours.drive, ours.brake, ours.corner_left, ours.corner_right) == (0.90, 0.85, 0.97, 0.97)


@pytest.mark.slow
def test_cautious_driver_is_not_blamed_on_the_car(tmp_path):
    """Correct answer, stated before the run: no car cause; the verdict ``driver`` (the nominal
    car at 86/80/94/95 % of the limits with a 0.5 s preview, issue 14 item 3). Measured once
    (docs/diagnosis.md): the capability gate opens, the driver nuisance is accepted at step 1
    (0.858/0.800/0.941/0.950/0.50 s), no car cause after it: ``driver``."""
    path = make_measured(tmp_path, {}, seed=31, extra=CAUTIOUS_DRIVER, name="cautious")
    d = diagnose(read_motec_csv(path), car=CAR, track=load_track("zwartkops"))
    dv = d["driver"]
    print("verdict", d["verdict"], d.get("verdict_car_only"), "causes",
          [(c["name"], c["evidence"]["winner"]) for c in d["causes"]],
          "responses", {k: r.get("z") for k, r in dv["car_responses"].items()},
          "used", dv["mean_capability_used_vs_baseline"], dv["corners_most_time_left"])
    assert d["verdict"] == "driver", (d["verdict"], dv["car_causes_standing"], dv["car_responses"])
    assert not [c for c in d["causes"] if c["evidence"]["winner"] and c["target"] == "car"]
    assert not dv["car_responses_changed"]
    assert dv["corners_most_time_left"] and all(
        c["time_lost_s"] > 0 and math.isfinite(c["time_lost_s"]) for c in dv["corners_most_time_left"][:1])
    assert dv["summary"].startswith("explained by the driver's choices, no car cause significant")


@pytest.mark.slow
def test_a_rough_road_is_not_explained_by_a_catalogue_cause(tmp_path):
    """Correct answer, stated before the run: ``unexplained``, with the road named as the
    reason (the nominal car on an IRI 2.5 m/km road against the smooth model; the catalogue
    has no road roughness). The road check finds it from the vertical accelerometer and
    estimates the IRI within 25 %; whatever the catalogue fits to the lap, no cause is named
    as explaining it."""
    path = make_measured(tmp_path, {}, seed=44, road="iri:2.5", name="rough")
    d = diagnose(read_motec_csv(path), car=CAR, track=load_track("zwartkops"))
    road = d["road"]
    print("verdict", d["verdict"], "road", road, "why", d.get("why"))
    assert road["rougher_than_model"] and road["matters"], road
    assert road["iri_estimate_m_per_km"] == pytest.approx(2.5, rel=0.25), road
    assert d["verdict"] == "unexplained", d["verdict"]
    assert any(w.startswith("the road is rougher than the model's") for w in d["why"]), d["why"]
