"""Diagnosis stage 2: screen every available cause for a first magnitude.

Every available car cause is simulated (full simulation, our driver on the QSS profile of
the candidate car) half-way from nominal to each range end (the wind as its two velocity
components); a quadratic SSE surface through those points gives a first magnitude and the
predicted drop of the normalised SSE (capped at twice the drop seen at a probe). Sensor
causes re-export the baseline log. After each accepted cause (forward selection,
:mod:`.ranking`) every remaining cause is screened again against the extended model
(:class:`Held`: the accepted causes' values held in the overrides and the exports).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import f as fdist

from lmp2drake.analysis.diagnose.fitting import (
    export_columns,
    lstsq_step,
    sensor_search,
)
from lmp2drake.analysis.diagnose.inputs import cause_available
from lmp2drake.analysis.diagnose.residuals import (
    P_SIGNIFICANT,
    Baseline,
    objective,
    prefetch,
    residual,
)
from lmp2drake.analysis.diagnose.surface import (
    Point,
    car_point,
    cross_probe,
    gn_point,
    probe_overrides,
    probe_points,
    quad_min,
    theta_of,
    u_of,
    u_probes,
    u_clip,
    u_scale,
)
from lmp2drake.analysis.effects import CATALOGUE, DRIVER_NUISANCE, Effect, get_effect
from lmp2drake.core.errors import InputError


def _screen_car(base: Baseline, effect: Effect, held: "Held") -> tuple[dict, float, list[Point]]:
    """Probes on both sides of nominal (full simulations on top of the held causes), a
    quadratic SSE surface through them and its minimum in the range: first magnitude and
    predicted SSE drop."""
    theta0 = {p.key: p.nominal for p in effect.fitted}
    u0 = u_of(effect, theta0)
    r0 = residual(base, held.al)
    pts = probe_points(base, effect, u0, held.car,
                       Point(u0, r0, float(r0 @ r0), held.al, held.sim_log), held.sensor)
    theta, pred, quad, seen = _predict(effect, pts, u0)
    return theta, pred, pts, quad, seen


def _predict(effect: Effect, pts: list[Point], u0) -> tuple[dict, float, float, float]:
    """(first magnitude, predicted SSE drop, the quadratic's own drop, the drop seen at the
    best point) from the screening points ``pts`` (the first is ``u0``'s)."""
    p0 = pts[0]
    u1, f1 = quad_min(effect, pts, u_scale(effect), u0, 0.5)
    bestp = min(pts, key=lambda p: p.sse)
    if bestp.sse < f1:
        u1, f1 = bestp.u, bestp.sse
    # The quadratic extrapolates badly where one side of nominal changes the lap a lot more
    # than the other; the drop seen at a probe is a sure lower bound, so the prediction is
    # capped at twice it.
    seen = p0.sse - bestp.sse
    quad = p0.sse - max(f1, 0.0)
    return theta_of(effect, u1), min(quad, 2.0 * max(seen, 0.0)), quad, seen


def _prefetch_probes(base: Baseline, held: "Held") -> None:
    """Every car cause's probes at once on the worker pool, then the 2-parameter causes'
    cross-term probes (which depend on the first ones) at once."""
    if DRIVER_NUISANCE.name in held.names:
        return                      # no car cause is screened on top of the driver (ranking)
    cars = [e for e in CATALOGUE
            if e.target == "car" and cause_available(e, base.measured) and e.name not in held.names]
    u0s = {e.name: u_of(e, {p.key: p.nominal for p in e.fitted}) for e in cars}
    prefetch(base, [ov for e in cars for ov in probe_overrides(e, u0s[e.name], held.car)])
    cross = []
    r0 = residual(base, held.al)
    for e in (e for e in cars if len(e.fitted) == 2):
        u0 = u0s[e.name]
        try:
            pts = [Point(u0, r0, float(r0 @ r0), held.al, held.sim_log)]
            pts += [car_point(base, e, u, held.car, held.sensor)
                    for u in u_probes(e, u0)]
        except InputError:
            continue
        cross.append(dict(held.car) | theta_of(e, cross_probe(e, pts, u0)))
    prefetch(base, cross)


@dataclass
class Held:
    """The model the causes are screened against: the accepted causes' car and logger
    overrides, and its aligned frame and simulated log (the baseline when nothing is held)."""

    car: dict
    sensor: dict
    al: object
    sim_log: object
    names: tuple = ()


def baseline_held(base: Baseline) -> Held:
    return Held({}, {}, base.al, base.sim_log, ())


def screen(base: Baseline, progress=None, held: Held | None = None) -> list[dict]:
    """Predicted SSE drop and first magnitude of every available cause not yet held, against
    the held model (``held``; the baseline when None): car causes from full simulations on
    top of the held causes, sensor causes on re-exports of the held model's log."""
    say = progress or (lambda msg: None)
    held = held or baseline_held(base)
    sse0 = float(np.sum(residual(base, held.al) ** 2))
    if base.pool is not None:
        _prefetch_probes(base, held)
    out = []
    for e in CATALOGUE:
        # a cause without its model keys or the logged channels it needs is not tried
        # (listed as unavailable, :func:`.inputs.unavailable_causes`)
        if not cause_available(e, base.measured) or e.name in held.names:
            continue
        if e.target == "car" and DRIVER_NUISANCE.name in held.names:
            # The driver was let in because no car response differed from the baseline's
            # (capability.driver_gate), and a human is not our driver: a car cause fitted on
            # top of the fitted driver that the responses cannot see is the driver model's own
            # error as much as the car's (the table's other driver, case 10: tyre_asymmetry
            # -74 N and engine_power x1.03 beside drive 0.886 for 0.931). Only logger causes.
            continue
        theta0 = {p.key: p.nominal for p in e.fitted}
        pts, start, gn_drop = None, None, 0.0
        try:
            if e.target == "car":
                say(f"screening {e.name}")
                theta, pred, pts, quad, seen = _screen_car(base, e, held)
                # the fit's second start: the Gauss-Newton step on the probes' residual
                # vectors (surface.gn_start; the SSE surface can point the wrong side)
                if pts:
                    u_gn, gn_drop = gn_point(e, pts, u_scale(e), 0.5)
                    start = theta_of(e, u_gn)
            elif len(e.fitted) == 1:
                theta, sse1 = sensor_search(base, e, held.sim_log, held.sensor)
                pred = sse0 - sse1
            else:
                J, r = export_columns(base, e, theta0, held.sim_log, held.sensor)
                theta, pred = lstsq_step(J, r, e, theta0)
        except InputError as exc:
            out.append({"name": e.name, "predicted_sse_drop": 0.0, "theta": theta0,
                        "error": str(exc)})
            continue
        row = {"name": e.name, "predicted_sse_drop": pred, "theta": theta, "points": pts,
               "start_gn": start}
        if e.target == "car":
            row["quadratic_drop"], row["seen_drop"], row["gn_drop"] = quad, seen, gn_drop
        out.append(row)
    _verify_between_probes(base, held, out, say)
    out.sort(key=lambda c: -c["predicted_sse_drop"])
    return out


def significant_drop(held: Held) -> float:
    """The smallest SSE drop a one-parameter cause would need to be significant on the held
    model (the F-test at :data:`P_SIGNIFICANT` on its effective sample count)."""
    sse_h, n_h = objective(held.al)
    fc = float(fdist.isf(P_SIGNIFICANT, 1, max(n_h - 1, 1)))
    return fc * sse_h / (max(n_h - 1, 1) + fc)


#: A (docs/assumptions.d/diagnosis.md): a car cause whose probes are both worse than
#: nominal but whose quadratic puts a drop between them of at least this share of the best
#: prediction gets one more simulation there (see :func:`_verify_between_probes`).
VERIFY_SHARE = 0.2
#: A (docs/assumptions.d/diagnosis.md): the Gauss-Newton start of an overshot two-sided cause
#: is simulated beside the quadratic's minimum when the two are further apart than this (in
#: units of the parameter's range; 0.02 of the rear grip's 0.8-1.2).
GN_APART = 0.05


def _verify_between_probes(base: Baseline, held: Held, rows: list[dict], say) -> None:
    """One more screening simulation for each car cause whose probes (half-way to the range
    ends) all overshoot, so that no probe is better than nominal and the drop-seen cap gives
    it no credit: a small true magnitude with a steep response on each side (rear grip
    x0.938 against probes at 0.9 and 1.1, the issue-14 table's case 02) or on its one side
    (a grade at 0.35 of the real elevation against the one probe at 0.75: case 01).
    Two-sided causes get the simulation at the quadratic's minimum when it predicts at
    least :data:`VERIFY_SHARE` of the step's best prediction, and at the Gauss-Newton start
    on the probes' residual vectors (:func:`.surface.gn_point`) when its linear model
    predicts that much and it lies more than :data:`GN_APART` from the first: the SSE
    surface through overshooting probes can put its minimum on the wrong side of nominal
    (rear grip x0.943 against probes at 0.9 and 1.1, the session-10 draw 9's case 05: the
    quadratic's minimum at 1.031, the Gauss-Newton start at 0.954 with an SSE 6 % under
    nominal's). One-sided 1-parameter causes (nominal at a range end: the grade, the mass)
    get one half-way to their probe. The prediction is then made again from all the points
    (which the fit starts from)."""
    best = max((r["predicted_sse_drop"] for r in rows), default=0.0)
    if best <= 0.0:
        return
    needed = significant_drop(held)
    if best < needed:
        # no cause of the step promises a significant drop: nothing is left to find, and a
        # probe inside would only measure the lap's roughness (session 6's first table
        # verified every cause here and got drag x0.96-0.99 accepted beside right single causes)
        return
    floor = max(VERIFY_SHARE * best, needed)
    todo, two_sided_1d = [], []
    for r in rows:
        if r.get("seen_drop") is None or r["seen_drop"] > 0.0:
            continue
        e = get_effect(r["name"])
        u0 = r["points"][0].u
        if len(e.fitted) == 1 and len(r["points"]) == 2:
            todo.append((r, e, [u0 + 0.5 * (r["points"][1].u - u0)]))
            continue
        us = [u_of(e, r["theta"])] if r["quadratic_drop"] >= floor else []
        if r["start_gn"] is not None and r["gn_drop"] >= floor:
            ug = u_of(e, r["start_gn"])
            if not us or float(np.linalg.norm((ug - us[0]) / u_scale(e))) > GN_APART:
                us.append(ug)
        if us:
            todo.append((r, e, us))
            if len(e.fitted) == 1:
                two_sided_1d.append(r)
    if not todo:
        return
    for r, e in _simulate_more(base, held, todo, say, "more probe(s) inside the first ones"):
        r["theta"], r["predicted_sse_drop"], r["quadratic_drop"], r["seen_drop"] = _predict(
            e, r["points"], r["points"][0].u)
        r["verified"] = True
    _scan_narrow_valleys(base, held, [r for r in two_sided_1d if r["seen_drop"] > 0.0], say)


def _simulate_more(base: Baseline, held: Held, todo: list, say, what: str):
    """Simulate each ``(row, effect, [u, ...])`` of ``todo`` on top of the held causes (all at
    once on the worker pool) and add the points to the row; yields (row, effect)."""
    prefetch(base, [dict(held.car) | theta_of(e, u) for _, e, us in todo for u in us])
    for r, e, us in todo:
        say(f"screening {e.name}: {len(us)} {what}")
        r["points"] = list(r["points"]) + [car_point(base, e, u, held.car, held.sensor)
                                           for u in us]
        yield r, e


#: A (docs/assumptions.d/diagnosis.md): offsets (fractions of the parameter's range) of the
#: local scan about the best inside probe of an overshot two-sided 1-parameter cause.
SCAN_OFFSETS = (-0.025, -0.0125, 0.0125, 0.025)


def _scan_narrow_valleys(base: Baseline, held: Held, rows: list[dict], say) -> None:
    """A local scan about the best point of each overshot two-sided 1-parameter cause whose
    inside probes (:func:`_verify_between_probes`) found a point better than nominal: its
    valley is narrower than the probes resolve, and the fit's forward-difference step
    (``FIT_STEP``, 3 % of the range) straddles it. Rear grip x0.943 (the session-10 draw 9's
    case 05): SSE 3956 at nominal, 3721 at the Gauss-Newton start 0.954, 145 at 0.943 and
    2736 at 0.950: the steering-wheel angle near the limit turns on the balance. The fit
    from 0.954 went to 0.966. :data:`SCAN_OFFSETS` (+-0.005 and +-0.01 of the rear grip's
    range 0.8-1.2) reach it. The best point found is then the first magnitude and its drop
    the prediction (no quadratic: it extrapolates wildly through such a valley)."""
    todo = []
    for r in rows:
        e = get_effect(r["name"])
        bestp = min(r["points"], key=lambda p: p.sse)
        us = [u_clip(e, bestp.u + d * u_scale(e)) for d in SCAN_OFFSETS]
        us = [u for u in us if not any(np.allclose(u, p.u) for p in r["points"])]
        if us:
            todo.append((r, e, us))
    if not todo:
        return
    for r, e in _simulate_more(base, held, todo, say, "points of a local scan about its best probe"):
        pts = r["points"]
        # a quadratic through a valley this narrow extrapolates wildly (the hand-made lap of
        # tests/analysis/test_diagnose_valleys.py put it at the range end): the best point is
        # the first magnitude, and the drop seen there the prediction
        bestp = min(pts, key=lambda p: p.sse)
        r["theta"] = theta_of(e, bestp.u)
        r["seen_drop"] = r["predicted_sse_drop"] = pts[0].sse - bestp.sse
        r["scanned"] = True
