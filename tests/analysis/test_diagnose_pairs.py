"""Two causes that explain a lap only together (diagnose/pairs.py): the per-channel reading of
the screening probes, against the figures of session 10's draw 7 case 00 (62 kg + a 120 N
lateral offset), by hand."""
from __future__ import annotations

import math

import numpy as np
import pytest

from lmp2drake.analysis.diagnose.pairs import (
    WORSE_SHARE,
    channel_sse,
    conflicted_cause,
    pair_members,
)
from lmp2drake.analysis.diagnose.surface import Point
from lmp2drake.analysis.effects import get_effect

N = 50      # grid samples per channel


def _r(per_channel) -> np.ndarray:
    """A residual whose channels (speed, ax, ay, steering) have these SSEs."""
    return np.concatenate([np.full(N, math.sqrt(s / N)) for s in per_channel])


def _pt(u, per_channel) -> Point:
    r = _r(per_channel)
    return Point(np.atleast_1d(np.asarray(u, float)), r, float(r @ r), None, None)


BASELINE = (2297.0, 1555.0, 729.0, 3381.0)     # case 00's baseline, by channel
MASS_ONLY = (137.0, 146.0, 1631.0, 8820.0)     # + 62 kg: speed and ax right, steering worse


def test_channel_sse_splits_the_residual_by_channel():
    assert channel_sse(_r(BASELINE), N) == pytest.approx(BASELINE)


def test_the_mass_that_fixes_speed_and_spoils_steering_is_conflicted():
    """Mass at its probe gains 2160 + 1409 = 3569 on speed and ax and loses 902 + 5439 = 6341
    on ay and steering: conflicted (6341 >= 0.5 x 3569). A drag probe that gains on every
    channel (2662 in all) is not, however large. Above a threshold of 4000 nothing is."""
    mass = {"name": "mass", "points": [_pt([0.0], BASELINE), _pt([50.0], MASS_ONLY)]}
    drag = {"name": "drag", "points": [_pt([0.0], BASELINE), _pt([0.9], (1000.0, 800.0, 500.0, 3000.0))]}
    c = conflicted_cause([drag, mass], N, 291.0)
    assert c["name"] == "mass"
    assert c["credit"] == pytest.approx(3569.0) and c["worse"] == pytest.approx(6341.0)
    assert c["worse"] >= WORSE_SHARE * c["credit"]
    assert c["theta"] == {"chassis.added_mass_kg": pytest.approx(50.0)}   # the probe, half-way to 100 kg
    assert conflicted_cause([drag, mass], N, 4000.0) is None
    # a probe that spoils less than half of what it gains is no conflict
    mild = {"name": "mass", "points": [_pt([0.0], BASELINE), _pt([50.0], (137.0, 146.0, 900.0, 4500.0))]}
    assert conflicted_cause([mild], N, 291.0) is None     # worse 171 + 1119 = 1290 < 1784.5


def test_a_pair_becomes_two_fits_that_share_its_test():
    """The accepted pair's two causes, each with its own parameters and values, the pair's
    SSE and test, and the other as its partner; the uncertainty waits for the joint refit."""
    mass, asym = get_effect("mass"), get_effect("tyre_asymmetry")
    pt = _pt([62.0, 120.0], (51.0, 89.0, 45.0, 22.0))
    pair = {"effects": [mass, asym], "point": pt,
            "thetas": [{"chassis.added_mass_kg": 62.0}, {"tyre.lateral_offset_N": 120.0}]}
    m = pair_members(pair, {"p_step": 1e-40, "step": 1})
    assert [x["name"] for x in m] == ["mass", "tyre_asymmetry"]
    assert m[0]["theta"] == {"chassis.added_mass_kg": 62.0} and m[0]["k"] == 1
    assert m[0]["pair_with"] == ["tyre_asymmetry"] and m[1]["pair_with"] == ["mass"]
    assert m[1]["sse"] == pytest.approx(207.0) and m[1]["p_step"] == 1e-40
    assert math.isnan(m[0]["uncertainty"]["chassis.added_mass_kg"])
    assert m[1]["car"] == {"tyre.lateral_offset_N": 120.0} and m[1]["sensor"] == {}


def test_the_report_says_what_became_of_a_pair_search():
    """Draw 8's case 13 (a rough road): the pair tyre_longitudinal + wind passed its tests,
    but the driver's fit had the lower SSE; the report must not call the pair accepted."""
    from lmp2drake.analysis.diagnose.outputs import _pair_outcome

    assert _pair_outcome({"passed": True, "taken": False}) == \
        "passed its tests, but a single cause fitted better"
    assert _pair_outcome({"passed": True, "taken": True}) == "taken"
    assert _pair_outcome({"passed": False}) == "refused by its tests"
