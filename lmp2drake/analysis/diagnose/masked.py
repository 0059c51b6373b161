"""Diagnosis: a cause masked by a held one (issue 14 item 1, several causes at once).

The forward selection (:mod:`.ranking`) holds each accepted cause at its fitted value and
screens the others on top of it. A cause fitted alone takes part of another cause it
resembles on some channels: engine power x1.085 and 33 kg more mass (the session-7
held-out table's case 17) make the straights look like x1.058 of power, which the engine fit
took; on top of that held value more mass makes the straights worse again and screens with
no drop at all, although the two together explain the lap, and downforce and a time offset
were accepted in its place.

The screening's probes give each car cause's residual columns J_c (a least-squares secant
through the probes, in the cause's scaled space), and the held causes' Jacobian J_h at the
held model costs one simulation per held car parameter (none when the held causes were just
refitted together: that fit ends with it). The linearised SSE drop with the held causes
free, ``min |r + J_h a + J_c b|^2`` (the cause inside its range), against the drop with
them held, ``min |r + J_c b|^2``, says which causes the held ones mask: where freeing them
adds a drop that would be significant on its own (the F-test's drop for one parameter; the
drop with them free is then significant too).
The :data:`MAX_MASKED` most masked are fitted with the held causes free (a joint
Gauss-Newton fit from the linear estimate, :func:`.identifiability.joint_fit`) and compete
with the step's other fits on the same F-test and AIC, which count only the new cause's
parameters (the held ones are counted already: the models are nested), against the held
causes refitted together alone (:func:`refit_held`) or the fit's own held values without the
new cause, whichever is lower: the drop freeing the held causes gives without the new cause
is not the new cause's.
"""
from __future__ import annotations

import numpy as np

from lmp2drake.analysis.diagnose.fitting import linear_uncertainty, n_effective
from lmp2drake.analysis.diagnose.identifiability import (
    JointModel,
    joint_fit,
    joint_jacobian,
    joint_point,
)
from lmp2drake.analysis.diagnose.residuals import Baseline, residual
from lmp2drake.analysis.diagnose.surface import Point, theta_of, u_clip, u_of, u_scale
from lmp2drake.analysis.effects import get_effect

# A (docs/assumptions.d/diagnosis.md): at most two masked causes per step get the (costlier)
# fit with the held causes free.
MAX_MASKED = 2


def held_model(winners: list[dict]) -> tuple[JointModel, np.ndarray]:
    """The held causes as one parameter vector: (model, u at their current values)."""
    jm = JointModel([w["effect"] for w in winners])
    return jm, jm.u_of([w["theta"] for w in winners])


def held_jacobian(base: Baseline, winners: list[dict], held) -> np.ndarray:
    """dr/du (scaled by the ranges) of the held causes at the held model ``held``
    (:class:`.screening.Held`): one simulation per held car parameter, one re-export per
    logger parameter."""
    jm, u = held_model(winners)
    r = residual(base, held.al)
    return joint_jacobian(base, jm, Point(u, r, float(r @ r), held.al, held.sim_log))


def refit_held(base: Baseline, winners: list[dict], held) -> tuple[float, object]:
    """(SSE, aligned frame) of the held causes refitted together alone (from their values at
    ``held``, :func:`.identifiability.joint_fit`), or the held model's when that is not
    lower: what a fit with the held causes free is tested against, so that the drop a new
    cause is given credit for is not the held causes' own re-optimisation (on another seed of
    case 17, wind at 0.06 m/s fitted with engine and mass free took 41 % of the SSE)."""
    jh, uh = held_model(winners)
    pt, _ = joint_fit(base, jh, uh)
    sse_held = float(np.sum(residual(base, held.al) ** 2))
    return (pt.sse, pt.al) if pt.sse < sse_held else (sse_held, held.al)


def linear_drops(row: dict, J_held: np.ndarray) -> dict | None:
    """The linearised SSE drops of a screened car cause (``row`` of :func:`.screening.screen`,
    with its probe points; the first is the held model itself) with the held causes held
    and free: ``{"fixed", "free", "theta", "held_du"}`` (``theta``: the cause's value at the
    free optimum, inside its range; ``held_du``: the held causes' step, scaled units).
    None for a cause without probes (logger causes)."""
    pts = row.get("points")
    if not pts or len(pts) < 2:
        return None
    e = get_effect(row["name"])
    scale = u_scale(e)
    p0 = pts[0]
    dU = np.array([(p.u - p0.u) / scale for p in pts[1:]])
    dR = np.array([p.r - p0.r for p in pts[1:]])
    Jc = np.linalg.lstsq(dU, dR, rcond=None)[0].T
    r = p0.r
    sse = float(r @ r)
    b = np.linalg.lstsq(Jc, -r, rcond=None)[0]
    fixed = sse - float(np.sum((r + Jc @ b) ** 2))
    kh = J_held.shape[1]
    a = np.linalg.lstsq(np.hstack([J_held, Jc]), -r, rcond=None)[0]
    ah, ac = a[:kh], a[kh:]
    uc = u_clip(e, p0.u + ac * scale)
    ac_in = (uc - p0.u) / scale
    if not np.allclose(ac_in, ac):       # the cause at its range end: the held causes again
        ah = np.linalg.lstsq(J_held, -(r + Jc @ ac_in), rcond=None)[0]
    free = sse - float(np.sum((r + J_held @ ah + Jc @ ac_in) ** 2))
    return {"fixed": fixed, "free": free, "theta": theta_of(e, uc), "held_du": ah}


def masked_candidates(rows: list[dict], J_held: np.ndarray, needed: float) -> list[tuple[dict, dict]]:
    """(row, :func:`linear_drops`) of the screened causes the held ones mask: freeing the
    held causes adds at least ``needed`` (what a significant one-parameter drop is on the
    held model) to the larger of the drop with them held (linear) and the screening's
    prediction; the :data:`MAX_MASKED` with the largest such gain. Each row records its two
    linear drops."""
    found = []
    for row in rows:
        d = linear_drops(row, J_held)
        if d is None:
            continue
        row["linear_drop_held_fixed"], row["linear_drop_held_free"] = d["fixed"], d["free"]
        held_drop = max(d["fixed"], row["predicted_sse_drop"], 0.0)
        if d["free"] - held_drop >= needed:
            found.append((d["free"] - held_drop, row, d))
    found.sort(key=lambda x: -x[0])
    return [(row, d) for _, row, d in found[:MAX_MASKED]]


def fit_masked(base: Baseline, winners: list[dict], held, row: dict, drops: dict,
               progress=None) -> dict:
    """The screened cause ``row`` fitted with the held causes (``winners``, at the held
    model ``held``) free: a joint Gauss-Newton fit (:func:`.identifiability.joint_fit`) from
    the linear estimate (``drops``, :func:`linear_drops`) when its lap is better than the
    held model's, else from the held model with the cause at nominal. A fit dict like
    :func:`.fitting.fit_effect`'s for the new cause, with ``held_free`` set, the held causes'
    new values (``held_refitted``: thetas in the winners' order) and the extended model's
    ``overrides`` (car, logger). The uncertainty is the new cause's, conditional on the held
    causes' values (the winners get theirs from the final joint refit)."""
    say = progress or (lambda msg: None)
    e = get_effect(row["name"])
    say(f"fitting {e.name} with {', '.join(w['name'] for w in winners)} free (masked)")
    n0 = len(base.evaluations)
    jh, uh = held_model(winners)
    jm = JointModel(jh.effects + [e])
    uh1 = jh.clip(uh + drops["held_du"] * jh.scale())
    start = np.concatenate([uh1, u_of(e, drops["theta"])])
    origin = "linear estimate"
    if joint_point(base, jm, start).sse >= float(np.sum(residual(base, held.al) ** 2)):
        start = np.concatenate([uh, u_of(e, {p.key: p.nominal for p in e.fitted})])
        origin = "held model"
    pt, J = joint_fit(base, jm, start)
    thetas = jm.thetas(pt.u)
    th = thetas[-1]
    sl = jm.slices()[-1]
    unc, corr = linear_uncertainty(e, th, J[:, sl], u_scale(e), pt.sse, n_effective(pt.al))
    car, sensor = jm.overrides(pt.u)
    # the held causes refitted alone from their new values (without the new cause): the
    # lower of its SSE and the held causes refitted from their old values is what the new
    # cause is tested against, so that the start the new cause's fit gave the held causes
    # is not credited to it (the session-8 held-out draw: wind at 0.8-1.4 m/s and engine
    # x1.014 accepted at step 3 beside two held causes fitted with it)
    wo, _ = joint_fit(base, jh, pt.u[:len(uh)])
    return {"sse_without": wo.sse, "al_without": wo.al, "name": e.name, "theta": th, "uncertainty": unc, "correlation": corr,
            "sse": pt.sse, "al": pt.al, "sim_log": pt.log,
            "history": base.evaluations[n0:], "sensor": {}, "car": dict(th),
            "held_free": True, "held_refitted": thetas[:-1], "overrides": (car, sensor),
            "jacobian": J, "started_from": origin}
