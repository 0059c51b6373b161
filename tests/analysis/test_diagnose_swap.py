"""The swap check after forward selection (diagnose/ranking.py, ``swap_check``).

Session 10's draw 7, case 09: tyre grip x0.929 + drag x0.78 + 4.7 m/s of wind. Forward
selection took engine x1.024 at the second step, where drag came out x0.874 (drops of 41 %
and 27 % of that step's SSE) before the wind was found at the third, and held it. Here the
joint fits are replaced by a table of SSEs for each set of causes, so the rule is tested on
its arithmetic: a rival takes a winner's place only with the lower AIC (same parameter count:
the lower SSE), only when it was a competitor at the winner's step (its drop at least
SWAP_SHARE of the winner's), and never when it was removed or the winner came as a pair."""
from __future__ import annotations

import numpy as np
import pytest

from lmp2drake.analysis.diagnose import ranking
from lmp2drake.analysis.diagnose.screening import Held
from lmp2drake.analysis.diagnose.surface import Point
from lmp2drake.analysis.effects import get_effect

N_EFF = 300


def _fit(name, theta, step, sse_prev, sse, **kw):
    return dict(name=name, effect=get_effect(name), theta=dict(theta), step=step,
                sse_prev=sse_prev, sse=sse, significant=True, k=len(theta), **kw)


def _case_09():
    grip = _fit("tyre_grip", {"tyre.mu_scale": 0.932}, 1, 30000.0, 1470.0)
    engine = _fit("engine_power", {"powertrain.torque_scale": 1.024}, 2, 1470.0, 861.0)
    drag = _fit("drag", {"aero.cd_scale": 0.874}, 2, 1470.0, 1072.0)     # 27 % against 41 %
    wind = _fit("wind", {"environment.wind_speed_mps": 4.9, "environment.wind_from_deg": 208.0},
                3, 861.0, 218.0)
    return grip, engine, drag, wind


@pytest.fixture
def joint_sse(monkeypatch):
    """joint_fit replaced by a table: the SSE of each set of causes (their names sorted); the
    point lands on the values given in ``landing`` (else where it started)."""
    table, landing, calls = {}, {}, []

    def joint_fit(base, jm, u0, iterations=None):
        names = tuple(sorted(e.name for e in jm.effects))
        calls.append(names)
        u = np.array(landing.get(names, u0), float)
        return Point(u, np.zeros(3), table[names], None, None), None

    monkeypatch.setattr(ranking, "joint_fit", joint_fit)
    return table, landing, calls


def _held(winners):
    return Held({}, {}, None, None, tuple(w["name"] for w in winners))


def test_a_rival_that_fits_better_takes_the_winners_place(joint_sse):
    table, landing, calls = joint_sse
    grip, engine, drag, wind = _case_09()
    table[("engine_power", "tyre_grip", "wind")] = 218.0
    table[("drag", "tyre_grip", "wind")] = 150.0
    # the joint fit with drag moves it from its step value to the truth's neighbourhood
    # (u of the wind is its velocity components, so the landing is given in u)
    from lmp2drake.analysis.diagnose.identifiability import JointModel
    jm = JointModel([grip["effect"], wind["effect"], drag["effect"]])
    u = jm.u_of([grip["theta"], wind["theta"], {"aero.cd_scale": 0.79}])
    landing[("drag", "tyre_grip", "wind")] = u
    log = []
    winners, held, sse, k = ranking.swap_check(None, [grip, engine, wind],
                                               [grip, engine, drag, wind], _held([grip, engine, wind]),
                                               218.0, 4, N_EFF, log=log)
    assert [w["name"] for w in winners] == ["tyre_grip", "drag", "wind"]   # in engine's place
    assert sse == 150.0 and k == 4
    assert drag["theta"]["aero.cd_scale"] == pytest.approx(0.79)
    assert engine["dropped"]["replaced_by"] == "drag" and drag["swapped_for"] == "engine_power"
    assert held.names == ("tyre_grip", "drag", "wind")
    assert log[0]["swapped"] and log[0]["winner"] == "engine_power" and log[0]["rival"] == "drag"
    # the AIC of the same parameter count is lower exactly when the SSE is
    assert log[0]["aic_rival"] < log[0]["aic_winner"]


def test_the_winner_stays_when_it_fits_better(joint_sse):
    table, landing, calls = joint_sse
    grip, engine, drag, wind = _case_09()
    table[("engine_power", "tyre_grip", "wind")] = 218.0
    table[("drag", "tyre_grip", "wind")] = 240.0
    log = []
    winners, held, sse, k = ranking.swap_check(None, [grip, engine, wind],
                                               [grip, engine, drag, wind], _held([grip, engine, wind]),
                                               218.0, 4, N_EFF, log=log)
    assert [w["name"] for w in winners] == ["tyre_grip", "engine_power", "wind"]
    assert sse == 218.0 and "dropped" not in engine
    assert log == [dict(log[0], swapped=False)] and log[0]["sse_rival"] == 240.0


def test_a_cause_that_took_under_half_the_drop_is_no_rival(joint_sse):
    """Drag's drop at step 2 cut to 250 against the engine's 609 (under half): no check runs,
    and no joint fit is spent."""
    table, landing, calls = joint_sse
    grip, engine, drag, wind = _case_09()
    drag["sse"] = drag["sse_prev"] - 250.0
    winners, *_ = ranking.swap_check(None, [grip, engine, wind], [grip, engine, drag, wind],
                                     _held([grip, engine, wind]), 218.0, 4, N_EFF)
    assert [w["name"] for w in winners] == ["tyre_grip", "engine_power", "wind"]
    assert calls == []


def test_removed_causes_and_pairs_are_not_swapped(joint_sse):
    table, landing, calls = joint_sse
    grip, engine, drag, wind = _case_09()
    drag["dropped"] = {"why": "no longer significant"}
    ranking.swap_check(None, [grip, engine, wind], [grip, engine, drag, wind],
                       _held([grip, engine, wind]), 218.0, 4, N_EFF)
    assert calls == []
    drag.pop("dropped")
    engine["pair_with"] = ["tyre_grip"]
    ranking.swap_check(None, [grip, engine, wind], [grip, engine, drag, wind],
                       _held([grip, engine, wind]), 218.0, 4, N_EFF)
    assert calls == []


def test_the_current_winners_are_refitted_before_the_comparison(joint_sse):
    """The last accepted cause is not refitted with the others in forward selection (at
    MAX_CAUSES); the comparison is against the winners refitted together, not their
    sequential SSE, so a rival is not favoured by its own joint fit."""
    table, landing, calls = joint_sse
    grip, engine, drag, wind = _case_09()
    table[("engine_power", "tyre_grip", "wind")] = 140.0      # the sequential 218 refitted
    table[("drag", "tyre_grip", "wind")] = 150.0
    winners, held, sse, k = ranking.swap_check(None, [grip, engine, wind],
                                               [grip, engine, drag, wind], _held([grip, engine, wind]),
                                               218.0, 4, N_EFF)
    assert [w["name"] for w in winners] == ["tyre_grip", "engine_power", "wind"]
    assert sse == 140.0
    assert ("engine_power", "tyre_grip", "wind") in calls
