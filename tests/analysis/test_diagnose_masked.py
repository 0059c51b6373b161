"""Causes masked by a held one (diagnose/masked.py): the linearised drops by hand."""
from __future__ import annotations

import numpy as np
import pytest

from lmp2drake.analysis.diagnose.masked import linear_drops, masked_candidates
from lmp2drake.analysis.diagnose.surface import Point

# Scaled units (fractions of a parameter's range). The held cause moves the residual along
# J_h = (1, 0, 0) per unit, added mass (range 0-100 kg) along j_c = (1, 0, 1): on the first
# sample the two look alike (the straights), only the third tells them apart (braking).
J_H = np.array([[1.0], [0.0], [0.0]])
J_C = np.array([1.0, 0.0, 1.0])


def _row(du_h: float, du_c: float) -> dict:
    """The screening row of ``mass`` when the truth lies ``du_h`` (held cause) and ``du_c``
    (mass) from the held model: r0 = -(J_h du_h + j_c du_c), which the held cause's own fit
    leaves orthogonal to J_h when du_h = -du_c; its probe half-way to 100 kg."""
    r0 = -(J_H[:, 0] * du_h + J_C * du_c)
    p0 = Point(np.array([0.0]), r0, float(r0 @ r0), None, None)
    r1 = r0 + J_C * 0.5
    p1 = Point(np.array([50.0]), r1, float(r1 @ r1), None, None)
    return {"name": "mass", "points": [p0, p1], "predicted_sse_drop": 0.0}


def test_a_masked_mass_is_found_with_the_held_cause_free():
    """Truth: the held cause 0.3 too far, 30 kg of mass (r0 = (0, 0, -0.3), SSE 0.09). With
    the held cause held, mass alone can take (j_c . r0)^2 / |j_c|^2 = 0.09 / 2 = 0.045; with it
    free, all 0.09, at mass 0.3 of the range (30 kg) and the held cause moved back by 0.3."""
    d = linear_drops(_row(-0.3, 0.3), J_H)
    assert d["fixed"] == pytest.approx(0.045)
    assert d["free"] == pytest.approx(0.09)
    assert d["theta"]["chassis.added_mass_kg"] == pytest.approx(30.0)
    assert d["held_du"][0] == pytest.approx(-0.3)
    rows = [_row(-0.3, 0.3)]
    # freeing the held cause adds 0.045: masked where a significant drop is 0.04, not 0.05
    assert [r["name"] for r, _ in masked_candidates(rows, J_H, needed=0.04)] == ["mass"]
    assert masked_candidates(rows, J_H, needed=0.05) == []
    assert rows[0]["linear_drop_held_free"] == pytest.approx(0.09)


def test_a_mass_below_its_range_is_held_at_the_range_end():
    """Truth: -30 kg (outside the range 0-100 kg): the cause stays at 0 kg, and the held cause
    alone, already at its optimum (J_h . r0 = 0), gains nothing: the free drop is 0."""
    d = linear_drops(_row(0.3, -0.3), J_H)
    assert d["theta"]["chassis.added_mass_kg"] == pytest.approx(0.0)
    assert d["free"] == pytest.approx(0.0, abs=1e-12)
    assert masked_candidates([_row(0.3, -0.3)], J_H, needed=0.0) == []
