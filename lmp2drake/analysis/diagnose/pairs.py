"""Diagnosis: two causes that only explain the lap together (issue 14 item 1, interactions).

The forward selection (:mod:`.ranking`) adds one cause per step, the one whose own fit cuts
the SSE most. Some pairs do nothing one at a time: 62 kg more mass with a 120 N lateral force
offset on every tyre (session 10's draw 7, case 00) gives an SSE of 207 against the
baseline's 7977, while the mass alone gives 10735 and the offset alone 7972. The mass alone
fixes the speed and ax (SSE 2297 -> 137 and 1555 -> 146) and makes the steering worse
(3381 -> 8820): the lateral offset shows in the steering only once the speeds are right.
Neither is fitted, and a wrong cause that fixes part of every channel is accepted instead.

The screening's probes show it per channel. A cause whose probe cuts some channels' SSE by a
lot (its *credit*: the sum of the channels' drops) while it makes others worse by at least
:data:`WORSE_SHARE` of that is *conflicted*: something else must fix the channels it spoils.
When the most credited conflicted cause could account for as much of the lap as the step's
best single fit (credit at least :data:`CREDIT_SHARE` of that fit's drop), it is held at that
probe, every other cause is screened on top of it, and the pair with the best partner is
fitted together (:func:`.identifiability.joint_fit`). The
pair competes with the step's single fits on the same F-test and AIC for its parameters, its
best 200 m block left out as well; once accepted, each of its two causes must stay
significant beside the other refitted without it (the backward check, :mod:`.ranking`).
"""
from __future__ import annotations

import math

import numpy as np

from lmp2drake.analysis.diagnose.identifiability import JointModel, joint_fit
from lmp2drake.analysis.diagnose.residuals import Baseline, evaluate
from lmp2drake.analysis.diagnose.screening import Held, screen
from lmp2drake.analysis.diagnose.surface import theta_of
from lmp2drake.analysis.effects import DRIVER_NUISANCE, get_effect

# A (docs/assumptions.d/diagnosis.md): a probe is conflicted when the channels it makes worse
# add up to at least this share of what it gains on the others.
WORSE_SHARE = 0.5
# A: ... and its credit must reach this share of the step's best single fit's drop for the
# partner search (a screening round and a joint fit, 30-45 simulations) to be worth it.
CREDIT_SHARE = 0.5
# Gauss-Newton Jacobians of the pair's joint fit (it starts at a screening probe).
PAIR_ITERATIONS = 3


def channel_sse(r: np.ndarray, n_grid: int) -> np.ndarray:
    """The SSE of each objective channel in the residual ``r`` (:func:`.residuals.residual`:
    the channels concatenated, ``n_grid`` samples each)."""
    return (np.asarray(r, float).reshape(-1, n_grid) ** 2).sum(axis=1)


def conflicted_cause(screened: list[dict], n_grid: int, threshold: float) -> dict | None:
    """The car cause whose screening probe gains most on the channels it improves (credit,
    normalised SSE) while it makes the others worse by at least :data:`WORSE_SHARE` of that,
    among those with a credit of at least ``threshold`` (the drop that would be significant
    by itself): ``{"name", "theta", "credit", "worse"}`` (``theta``: the probe's values), or
    None."""
    best = None
    for row in screened:
        pts = row.get("points")
        if not pts or len(pts) < 2:
            continue
        e = get_effect(row["name"])
        c0 = channel_sse(pts[0].r, n_grid)
        for p in pts[1:]:
            d = c0 - channel_sse(p.r, n_grid)
            credit, worse = float(d[d > 0].sum()), float(-d[d < 0].sum())
            if credit >= threshold and worse >= WORSE_SHARE * credit and (
                    best is None or credit > best["credit"]):
                best = {"name": e.name, "theta": theta_of(e, np.asarray(p.u, float)),
                        "credit": credit, "worse": worse}
    return best


def partner_search(base: Baseline, conflicted: dict, progress=None) -> dict | None:
    """On the baseline (nothing held: the first step), hold the conflicted cause at its probe,
    screen every other cause on top of it, and fit the pair with the best partner together.
    Returns ``{"effects", "thetas", "overrides", "point", "partner_screening"}`` (``thetas``
    in the order of ``effects``: the conflicted cause's, the partner's), or None when no cause
    gains on top of it."""
    say = progress or (lambda msg: None)
    e = get_effect(conflicted["name"])
    say(f"{e.name} fixes some channels and spoils others: screening a partner on top of it")
    car, sensor = {}, {}
    (sensor if e.target == "sensor" else car).update(conflicted["theta"])
    al, _, log = evaluate(base, car, sensor)
    scr = [r for r in screen(base, say, Held(car, sensor, al, log, (e.name,)))
           if r["name"] != DRIVER_NUISANCE.name and r["predicted_sse_drop"] > 0.0]
    if not scr:
        return None
    partner = scr[0]
    pe = get_effect(partner["name"])
    jm = JointModel([e, pe])
    say(f"fitting the pair {e.name} + {pe.name}")
    pt, _ = joint_fit(base, jm, jm.u_of([conflicted["theta"], partner["theta"]]),
                      iterations=PAIR_ITERATIONS)
    return {"effects": jm.effects, "thetas": jm.thetas(pt.u), "overrides": jm.overrides(pt.u),
            "point": pt,
            "partner_screening": [{"name": r["name"], "predicted_sse_drop": r["predicted_sse_drop"]}
                                  for r in scr[:6]]}


def pair_members(pair: dict, shared: dict) -> list[dict]:
    """The pair's two causes as forward-selection fits (the fields the ranking and the
    report read), each with the pair's ``shared`` test results; their uncertainty comes from
    the joint refit at the end (NaN until then)."""
    pt = pair["point"]
    out = []
    for e, th in zip(pair["effects"], pair["thetas"]):
        out.append(dict(shared, name=e.name, effect=e, theta=dict(th),
                        uncertainty={p.key: math.nan for p in e.fitted}, correlation=[],
                        sse=pt.sse, al=pt.al, sim_log=pt.log, history=[], k=len(e.fitted),
                        sensor=dict(th) if e.target == "sensor" else {},
                        car=dict(th) if e.target == "car" else {},
                        pair_with=[x.name for x in pair["effects"] if x is not e]))
    return out
