"""Diagnosis stage 4: rank the fitted causes, pick the winners, give the verdict.

Forward selection with re-screening (:func:`forward_select`): every cause is screened
against the current model and the best fitted; it is accepted only when it is significant
itself (F-test of the extended model against the previous one at :data:`P_SIGNIFICANT` with
the effective sample count, residuals correlated over :data:`CORRELATION_M`, and a lower AIC
on the normalised SSE); the remaining causes are screened again on top of it, up to
:data:`MAX_CAUSES`. The winners are then refitted jointly (:func:`joint_refit`).
"""
from __future__ import annotations

import math

import numpy as np

import pandas as pd
from scipy.stats import f as fdist

from lmp2drake.analysis.correlate import aligned_noise
from lmp2drake.analysis.diagnose.fitting import fit_effect
from lmp2drake.analysis.diagnose.identifiability import (
    JointModel,
    finalise,
    joint_fit,
    nuisance_tolerance,
    set_thetas,
)
from lmp2drake.analysis.diagnose.residuals import (
    CORRELATION_M,
    EXPLAINED_FRACTION,
    MAX_CAUSES,
    MAX_FITTED,
    MAX_FITTED_LATER,
    OBJECTIVE,
    P_SIGNIFICANT,
    TOLERANCE,
    WORSE_FRACTION,
    Baseline,
    discrepancies,
    discrepancy_sse,
    drop_by_block,
    residual,
    residual_structure,
    where_gained,
)
from lmp2drake.analysis.diagnose.masked import (
    fit_masked,
    held_jacobian,
    masked_candidates,
    refit_held,
)
from lmp2drake.analysis.diagnose.pairs import (
    CREDIT_SHARE,
    conflicted_cause,
    pair_members,
    partner_search,
)
from lmp2drake.analysis.diagnose.road import road_forbids
from lmp2drake.analysis.diagnose.screening import Held, baseline_held, screen, significant_drop
from lmp2drake.analysis.diagnose.surface import Point, u_of
from lmp2drake.analysis.effects import CATALOGUE, DRIVER_NUISANCE, Effect, get_effect


def f_test(sse0: float, sse1: float, k: int, n_eff: int) -> float:
    """p-value of the F-test of ``k`` added parameters lowering the SSE from sse0 to sse1."""
    if sse1 <= 0 or n_eff <= k:
        return 0.0
    F = ((sse0 - sse1) / k) / (sse1 / (n_eff - k)) * (n_eff / max(n_eff, 1))
    return float(fdist.sf(F, k, n_eff - k)) if F > 0 else 1.0


def _scored(f: dict, e: Effect, sse0: float, n_eff: int) -> dict:
    """A fit of ``e`` with its parameter count, AIC and p-value against the baseline."""
    k = len(e.fitted)
    f["k"] = k
    f["aic"] = aic(f["sse"], k, n_eff)
    f["p_value"] = f_test(sse0, f["sse"], k, n_eff)
    f["effect"] = e
    return f


def aic(sse: float, k: int, n_eff: int) -> float:
    """AIC of a model with ``k`` fitted parameters on the effective sample count."""
    return n_eff * math.log(max(sse, 1e-12) / n_eff) + 2 * k


# A (docs/assumptions.d/diagnosis.md): a screened cause is fitted when its predicted drop is at
# least this share of the step's best, or would be significant by itself (session 10: the
# share alone left out rear grip x0.949's tyre_balance, predicted 564 against the best's 4770,
# in session 9's draw 6 case 03: a quadratic through probes at +-half the range under-predicts
# a balance change near the limit).
SHARE_OF_BEST = 0.2


def fit_candidates(base: Baseline, screened: list[dict], sse0: float, n_eff: int,
                   progress=None, held: Held | None = None, limit: int = MAX_FITTED) -> list[dict]:
    """Fit the plausible screened causes (predicted drop >= 20 % of the best, or enough to be
    significant on the held model by itself, :func:`.screening.significant_drop`; at most
    ``limit``) on top of the held causes, scored against the baseline and sorted by SSE."""
    say = progress or (lambda msg: None)
    top = [c for c in screened if c["predicted_sse_drop"] > 0.0]
    if top:
        cut = SHARE_OF_BEST * top[0]["predicted_sse_drop"]
        if held is not None:
            cut = min(cut, significant_drop(held))
        top = [c for c in top if c["predicted_sse_drop"] >= cut][:limit]
    fits = []
    for c in top:
        e = next(x for x in CATALOGUE if x.name == c["name"])
        say(f"fitting {e.name}" + (f" on top of {', '.join(held.names)}" if held and held.names else ""))
        f = fit_effect(base, e, c["theta"], points=c.get("points"),
                       car_fixed=held.car if held else None,
                       sensor_fixed=held.sensor if held else None,
                       starts=(c.get("start_gn"),))
        fits.append(_scored(f, e, sse0, n_eff))
    fits.sort(key=lambda f: f["sse"])
    return fits


# A (docs/assumptions.d/diagnosis.md): a cause is named only when it is big enough to act
# on: some parameter at least 2 % of its range from nominal (mu 0.012, Cd 0.012, torque
# 0.8 %, 2 kg, 0.2 m/s of wind, 0.4 % of odometer scale, 12 ms, 0.004 g). A long lap makes a
# smaller fit statistically significant without making it matter (a 0.015 % odometer scale
# accepted at p = 9e-4 beside a 9 % engine-power case, the issue-14 table's case 00).
MIN_RELEVANT_FRACTION = 0.02


def relevance(effect: Effect, theta: dict, tolerance: dict | None = None) -> float:
    """The largest distance of a fitted parameter from nominal beyond the model's own
    tolerance for it (``tolerance``: half-widths by key, :func:`.identifiability.nuisance_tolerance`:
    the +-0.5 % mass and +-1 % Cd a real car differs from its parameter file by, the calm
    day's 1.5 m/s of wind), as a share of its range (the wind: its speed over the speed
    range)."""
    tol = tolerance or {}
    return max(max(abs(theta[p.key] - p.nominal) - tol.get(p.key, 0.0), 0.0) / (p.hi - p.lo)
               for p in effect.fitted if p.unit != "deg")


# A (docs/assumptions.d/diagnosis.md): a cause is named only when its jointly refitted
# parameters exclude nominal by this many of their reported 1-sigma (the largest of the four
# estimates with the nuisances in quadrature, identifiability.finalise). The step's F-test
# counts a sample per 20 m; a small cause fitted in the rough valley of a bigger one passes it
# while the report's own interval contains nominal (the session-8 draw 4's case 08: drag
# 0.985 +- 0.015 beside 7 m/s of wind, p = 9e-6 at its step, z = 1.0).
Z_NAMED = 3.0


def detection_z(effect: Effect, cause: dict) -> float:
    """How many reported sigma a cause's fit lies from nominal: the largest |value -
    nominal| / sigma over its fitted parameters (not the wind's direction), ``cause`` as
    :func:`.identifiability.finalise` reports it (``parameters`` with ``value`` and
    ``sigma``); inf where a sigma is 0.

    A cause with a family of solutions (a trade-off: ``family`` with its ``direction``)
    has wide marginal sigmas along the family; nominal may still lie far off its line (the
    brakes' torque against their balance: the lap fixes the deceleration, not the split).
    Its z is then also the distance of nominal from the line, across it, in the sigma of the
    covariance in that direction (``correlation`` with the residual-correlation sigma and the
    nuisances' in quadrature)."""
    params = cause["parameters"]
    z = 0.0
    for p in effect.fitted:
        if p.unit == "deg":
            continue
        q = params[p.key]
        dev = abs(q["value"] - p.nominal)
        sig = q.get("sigma", 0.0)
        z = max(z, dev / sig if sig > 0 else (math.inf if dev > 0 else 0.0))
    fam = cause.get("family")
    if fam and len(effect.fitted) == 2 and cause.get("correlation"):
        d = np.array([fam["direction"][p.key] for p in effect.fitted], float)
        if np.linalg.norm(d) > 0:
            nrm = np.array([-d[1], d[0]]) / np.linalg.norm(d)
            sd = np.array([math.hypot(params[p.key].get("sigma_residual_correlation",
                                                        params[p.key].get("sigma_statistical", 0.0)),
                                      params[p.key].get("sigma_nuisance", 0.0))
                           for p in effect.fitted])
            cov = np.asarray(cause["correlation"], float) * np.outer(sd, sd)
            dev = np.array([params[p.key]["value"] - p.nominal for p in effect.fitted])
            var = float(nrm @ cov @ nrm)
            if var > 0:
                z = max(z, abs(float(nrm @ dev)) / math.sqrt(var))
    return z


def weakest_undetected(winners: list[dict], joint: dict) -> tuple[dict, float] | None:
    """The car or sensor winner with the smallest :func:`detection_z` under :data:`Z_NAMED`
    in the joint report ``joint`` (``causes`` in the winners' order), or None. The driver
    nuisance is not tested: it is not a cause, and its verdict has its own check."""
    weak = []
    for w, c in zip(winners, joint["causes"]):
        if w["effect"].target == "driver":
            continue
        z = detection_z(w["effect"], c)
        if z < Z_NAMED:
            weak.append((z, id(w), w))
    if not weak:
        return None
    z, _, w = min(weak)
    return w, z


# A (docs/assumptions.d/diagnosis.md): a car or logger cause is accepted only when its step's
# F-test also passes (at P_SIGNIFICANT) with the 200 m block of its largest gain left out. The
# step's test counts a sample per 20 m; a gain made in one place can be the lap's roughness
# there (a driver's discrete choice flipped by the fit), not a cause. Chosen on the other tyre
# set's wind extras in three seen cases: 1.1 and 1.0 m/s in session 8's 241227-04 and
# 181226-03 (p at the step 9e-6 and 2e-4; from their recorded blocks 0.32 and 0.015 without the
# best one), 1.6 m/s in the session-9 draw 5's case 13 (0.77; right on re-run with the rule);
# the right causes of the same re-runs kept p <= 2e-23 without their best block.
def p_without_best_block(blocks: list[dict], k: int, n_eff: float, k_prev: int = 0) -> float | None:
    """The step's F-test (``k`` added parameters on ``k_prev`` held, ``n_eff`` effective
    samples on the whole lap) with the block of the fit's largest SSE drop left out
    (``blocks``: :func:`.residuals.drop_by_block`), the effective count cut by that block's
    share of the grid. None with fewer than 3 blocks."""
    if not blocks or len(blocks) < 3:
        return None
    i = max(range(len(blocks)), key=lambda j: blocks[j]["sse_ref"] - blocks[j]["sse_fit"])
    n_tot = sum(b["n"] for b in blocks)
    ref = sum(b["sse_ref"] for b in blocks) - blocks[i]["sse_ref"]
    fit = sum(b["sse_fit"] for b in blocks) - blocks[i]["sse_fit"]
    ne = n_eff * (n_tot - blocks[i]["n"]) / max(n_tot, 1)
    if fit >= ref:
        return 1.0
    return f_test(ref, fit, k, int(ne) - k_prev)


def fit_driver(base: Baseline, held: Held, sse0: float, n_eff: int, progress=None) -> dict:
    """The driver nuisance (:data:`~lmp2drake.analysis.effects.DRIVER_NUISANCE`) fitted on top
    of the held causes: Gauss-Newton from our driver's fractions and preview (the held
    model's own lap, no screening probes), scored against the baseline."""
    say = progress or (lambda msg: None)
    e = DRIVER_NUISANCE
    say("fitting the driver's limit fractions and preview (nuisance)")
    theta0 = {p.key: p.nominal for p in e.fitted}
    r0 = residual(base, held.al)
    p0 = Point(u_of(e, theta0), r0, float(r0 @ r0), held.al, held.sim_log)
    f = fit_effect(base, e, theta0, points=[p0], car_fixed=held.car, sensor_fixed=held.sensor,
                   iterations=DRIVER_FIT_ITERATIONS)
    return _scored(f, e, sse0, n_eff)


# A (docs/assumptions.d/diagnosis.md): the driver's five parameters start at our driver,
# often 0.4 of their range (scaled units) from the truth; three Jacobians (the car causes'
# FIT_ITERATIONS) left the table's other driver (case 10) at corner_right 0.934 for 0.908,
# and the rest of its lap to two car causes.
DRIVER_FIT_ITERATIONS = 6


def forward_select(base: Baseline, sse0: float, n_eff: int, progress=None,
                   driver_gate=None, driver_check=None,
                   pair_log: list | None = None,
                   swap_log: list | None = None) -> tuple[list, list, list, list]:
    """(winners, every fit tried, screenings, driver gates) by forward selection with
    re-screening: screen every cause against the current model, fit the best, accept it
    only when it is significant itself (F-test of the extended model against the previous one at
    :data:`P_SIGNIFICANT` on the effective sample count, and a lower AIC; a car or logger
    cause also with its best 200 m block left out, :func:`p_without_best_block`) and relevant
    beyond the model tolerance (:func:`relevance`); then hold it (its
    fitted values in the overrides, or in the exports for a sensor cause) and screen the
    remaining causes again, after refitting every cause held so far together with the new
    one (:func:`.identifiability.joint_fit`, from their sequential values). Stops when
    nothing significant is left or at :data:`MAX_CAUSES` causes.

    ``driver_gate(held) -> dict`` (:func:`.capability.driver_gate`): where it says
    ``suspected`` (the measured car's responses match the baseline's, the driver's choices
    do not match the held model's), the driver nuisance (:func:`fit_driver`) is fitted beside
    the screened causes of that step and competes with them on the same test; once held it
    is not fitted again, and only logger causes are screened after it (:func:`.screening.screen`).
    ``driver_check(held, fitted_log) -> dict`` (:func:`.capability.driver_choices_moved`):
    a driver fit may be accepted only when it ``moved`` our driver's own choices beyond
    their tolerance. Each step's gate is returned (``driver gates``, with the step, the held
    causes and the check of the fit).

    At the first step a conflicted cause (:mod:`.pairs`) gets a partner search; the pair,
    fitted together, is accepted in place of the step's best single fit when it passes the
    same tests (all its parameters counted) with a lower SSE, and each of its two causes then
    passes the backward check beside the other. ``pair_log``: a list that gets each search's
    record. At the end each winner is checked against its step's rival (:func:`swap_check`;
    ``swap_log`` gets the records)."""
    say = progress or (lambda msg: None)
    pair_log = [] if pair_log is None else pair_log
    held = baseline_held(base)
    tol = nuisance_tolerance(base)
    sse_prev, k_prev = sse0, 0
    winners, tried, screenings, gates = [], [], [], []
    J_held = None       # the held causes' Jacobian at the held model (.masked)
    for step in range(MAX_CAUSES):
        if len(winners) >= MAX_CAUSES:      # a pair accepted at the first step counts two
            break
        say(f"screening (step {step + 1})")
        scr = screen(base, say, held)
        fits = fit_candidates(base, scr, sse0, n_eff, say, held,
                              MAX_FITTED if step == 0 else MAX_FITTED_LATER)
        if winners and DRIVER_NUISANCE.name not in held.names:
            # causes the held ones mask (.masked): fitted with the held causes free
            if J_held is None:
                J_held = held_jacobian(base, winners, held)
            masked = masked_candidates(scr, J_held, significant_drop(held))
            if masked:
                say("refit of the held causes alone (the masked causes' reference)")
                sse_ref, al_ref = refit_held(base, winners, held)
            for row, drops in masked:
                fm = fit_masked(base, winners, held, row, drops, say)
                fm["sse_ref"], fm["al_ref"] = min((sse_ref, al_ref), (fm["sse_without"], fm["al_without"]),
                                                  key=lambda x: x[0])
                fits.append(_scored(fm, get_effect(row["name"]), sse0, n_eff))
            fits.sort(key=lambda f: f["sse"])
        # the step's screening as reported (with the masked causes' linear drops, .masked)
        screenings.append([{k: c[k] for k in ("name", "predicted_sse_drop", "theta",
                                              "linear_drop_held_fixed", "linear_drop_held_free")
                            if k in c} for c in scr])
        if driver_gate is not None and DRIVER_NUISANCE.name not in held.names:
            gate = driver_gate(held)
            gates.append(dict(gate, step=step + 1, held=list(held.names)))
            if gate.get("suspected"):
                fd = fit_driver(base, held, sse0, n_eff, say)
                if driver_check is not None:
                    fd["choices_moved"] = driver_check(held, fd["sim_log"])
                    gates[-1]["fit_moved_choices"] = fd["choices_moved"]
                fits.append(fd)
                fits.sort(key=lambda f: f["sse"])
        for f in fits:
            f["step"] = step + 1
            f["held"] = list(held.names)
            ref = f.get("sse_ref", sse_prev)    # a masked fit: the held causes refitted alone
            f["sse_prev"] = ref
            f["sse_drop_by_block"] = drop_by_block(base, f.get("al_ref", held.al), f["al"])
            f["p_step_without_best_block"] = p_without_best_block(f["sse_drop_by_block"], f["k"],
                                                                  n_eff, k_prev)
            f["p_step"] = f_test(ref, f["sse"], f["k"], n_eff - k_prev)
            f["delta_aic_step"] = aic(f["sse"], k_prev + f["k"], n_eff) - aic(ref, k_prev, n_eff)
            f["relevance"] = relevance(f["effect"], f["theta"], tol)
            # a car or logger cause's gain must not come from one place (the driver's is
            # checked by the choices it moves): the step's test without its best block
            p_loo = f["p_step_without_best_block"]
            f["spread"] = f["effect"].target == "driver" or p_loo is None or p_loo < P_SIGNIFICANT
            f["significant"] = (f["p_step"] < P_SIGNIFICANT and f["delta_aic_step"] < 0.0
                                and f["relevance"] >= MIN_RELEVANT_FRACTION
                                and f["spread"]
                                and f.get("choices_moved", {}).get("moved", True))
        tried += fits
        best = next((f for f in fits if f["significant"]), None)
        if step == 0 and DRIVER_NUISANCE.name not in held.names and MAX_CAUSES >= 2:
            # two causes that explain the lap only together (.pairs): searched at the first
            # step, where nothing is held (later, .masked frees the held causes)
            pair = pair_step(base, scr, fits, held, sse0, sse_prev, k_prev, n_eff, tol, say)
            if pair is not None:
                pair_log.append(pair["record"])
                taken = pair["record"]["passed"] and (best is None or pair["point"].sse < best["sse"])
                pair["record"]["taken"] = bool(taken)
                if taken:
                    members = pair["members"]
                    say("accepted the pair " + " + ".join(m["name"] for m in members)
                        + f" (p = {pair['record']['p_step']:.2g})")
                    winners.extend(members)
                    tried += members    # listed among the causes even if the check removes one
                    pt = pair["point"]
                    sse_prev, k_prev = pt.sse, k_prev + pair["record"]["k"]
                    car, sensor = (dict(x) for x in pair["overrides"])
                    al, log = pt.al, pt.log
                    # each of the two must stay significant beside the other refitted alone
                    gone, state = backward_check(base, winners, car, sensor, (al, log, sse_prev),
                                                 k_prev, n_eff, say, tol, check_newest=True)
                    if gone:
                        car, sensor, (al, log, sse_prev), k_prev = state
                        winners = [w for w in winners if not _among(w, gone)]
                        pair["record"]["removed_by_backward_check"] = [w["name"] for w in gone]
                    J_held = None
                    held = Held(car, sensor, al, log, tuple(w["name"] for w in winners))
                    continue
        if best is None:
            break
        say(f"accepted {best['name']} (p = {best['p_step']:.2g}, dAIC = {best['delta_aic_step']:.1f})")
        if best.get("held_free"):
            # fitted with the held causes free: their new values are the extended model's
            set_thetas(winners, best["held_refitted"])
        winners.append(best)
        sse_prev, k_prev = best["sse"], k_prev + best["k"]
        car, sensor = dict(held.car), dict(held.sensor)
        (sensor if best["effect"].target == "sensor" else car).update(best["theta"])
        if best.get("held_free"):
            car, sensor = (dict(x) for x in best["overrides"])
        al, log = best["al"], best["sim_log"]
        J_held = best.get("jacobian")       # at the extended model, or None: computed when needed
        if len(winners) > 1 and step + 1 < MAX_CAUSES and not best.get("held_free"):
            # The causes held so far refitted with the new one before the next screening:
            # a cause fitted alone took part of a cause found later (mass + grade, the
            # issue-14 table's case 01: mass 71.5 kg for 59.4 held beside the grade left a
            # residual that drag, 0.984, was accepted for at the third step).
            say("refit of " + " + ".join(w["name"] for w in winners))
            jm = JointModel([w["effect"] for w in winners])
            pt, J = joint_fit(base, jm, jm.u_of([w["theta"] for w in winners]))
            if pt.sse < sse_prev:
                set_thetas(winners, jm.thetas(pt.u))
                car, sensor = jm.overrides(pt.u)
                al, log, sse_prev = pt.al, pt.log, pt.sse
            J_held = J      # joint_fit's Jacobian is at the point it returns (this model)
        if len(winners) > 1:
            # each held cause must still be significant beside the others, refitted without it
            gone, state = backward_check(base, winners, car, sensor, (al, log, sse_prev), k_prev,
                                         n_eff, say, tol)
            if gone:
                car, sensor, (al, log, sse_prev), k_prev = state
                winners = [w for w in winners if not _among(w, gone)]
                J_held = None
        held = Held(car, sensor, al, log, tuple(w["name"] for w in winners))
    if len(winners) > 1 and DRIVER_NUISANCE.name not in held.names:
        winners, held, sse_prev, k_prev = swap_check(base, winners, tried, held, sse_prev,
                                                     k_prev, n_eff, say, tol, swap_log)
    return winners, tried, screenings, gates


#: A (docs/assumptions.d/diagnosis.md): a car cause fitted at a winner's step is its rival
#: when its own drop at that step was at least this share of the winner's.
SWAP_SHARE = 0.5


def swap_check(base: Baseline, winners: list[dict], tried: list[dict], held: Held,
               sse_now: float, k_now: int, n_eff: int, progress=None,
               tolerance: dict | None = None, log: list | None = None):
    """Each car winner accepted alone (not a pair member) against its rival: the best
    significant car cause fitted at the same step that is not a winner and was not removed,
    with a drop at least :data:`SWAP_SHARE` of the winner's. The winners are refitted together
    with the rival in the winner's place (:func:`.identifiability.joint_fit`, from their
    values and the rival's step fit), and the rival takes the place when that model has the
    lower AIC than the winners refitted together as they are and stays relevant
    (:data:`MIN_RELEVANT_FRACTION`). Forward selection never looks back at a winner a later
    cause has made second best: draw 7's case 09 (tyre grip x0.929 + drag x0.78 + wind
    4.7 m/s) took engine x1.024 at the second step, where drag came out x0.874 (27 % drop
    against 41 %) before the wind was found, and held it to the end.

    Returns (winners, held model, SSE, parameter count) after the swaps; ``log`` gets one
    record per check (``winner``, ``rival``, the two SSEs and AICs, ``swapped``)."""
    say = progress or (lambda msg: None)
    log = [] if log is None else log
    refitted = False    # the winners refitted together as they are (once, when first needed)
    for w in list(winners):
        if w["effect"].target != "car" or w.get("pair_with") or not _among(w, winners):
            continue
        names = {x["name"] for x in winners}
        w_drop = w["sse_prev"] - w["sse"]
        rivals = [f for f in tried
                  if f["step"] == w["step"] and f is not w and f["significant"]
                  and f["effect"].target == "car" and f["name"] not in names
                  and not f.get("dropped") and f["sse_prev"] - f["sse"] >= SWAP_SHARE * w_drop]
        if not rivals:
            continue
        r = min(rivals, key=lambda f: f["sse"])
        rest = [x for x in winners if x is not w]
        jm = JointModel([x["effect"] for x in rest] + [r["effect"]])
        say(f"swap check: {r['name']} in place of {w['name']}")
        pt, _ = joint_fit(base, jm, jm.u_of([x["theta"] for x in rest] + [r["theta"]]))
        k_new = k_now - len(w["effect"].fitted) + len(r["effect"].fitted)
        if not refitted:
            jc = JointModel([x["effect"] for x in winners])
            cur_pt, _ = joint_fit(base, jc, jc.u_of([x["theta"] for x in winners]))
            if cur_pt.sse < sse_now:
                set_thetas(winners, jc.thetas(cur_pt.u))
                car, sensor = jc.overrides(cur_pt.u)
                held = Held(car, sensor, cur_pt.al, cur_pt.log, held.names)
                sse_now = cur_pt.sse
            refitted = True
        thetas = jm.thetas(pt.u)
        rel = relevance(r["effect"], thetas[-1], tolerance)
        a_new, a_now = aic(pt.sse, k_new, n_eff), aic(sse_now, k_now, n_eff)
        swapped = a_new < a_now and rel >= MIN_RELEVANT_FRACTION
        log.append({"winner": w["name"], "rival": r["name"], "step": w["step"],
                    "sse_winner": sse_now, "sse_rival": pt.sse, "aic_winner": a_now,
                    "aic_rival": a_new, "rival_theta": thetas[-1], "rival_relevance": rel,
                    "swapped": bool(swapped)})
        if not swapped:
            continue
        say(f"swapped {w['name']} for {r['name']} (SSE {sse_now:.1f} -> {pt.sse:.1f})")
        w["dropped"] = {"replaced_by": r["name"], "sse_with": sse_now, "sse_with_rival": pt.sse,
                        "why": (f"replaced by {r['name']}, fitted at the same step: the winners "
                                f"refitted together with it in its place have the lower AIC "
                                f"(SSE {pt.sse:.1f} against {sse_now:.1f})")}
        r["swapped_for"] = w["name"]
        set_thetas(rest + [r], thetas)
        winners = [r if x is w else x for x in winners]
        car, sensor = jm.overrides(pt.u)
        held = Held(car, sensor, pt.al, pt.log, tuple(x["name"] for x in winners))
        sse_now, k_now = pt.sse, k_new
    return winners, held, sse_now, k_now


def pair_step(base: Baseline, scr: list[dict], fits: list[dict], held: Held, sse0: float,
              sse_prev: float, k_prev: int, n_eff: int, tol: dict, progress=None) -> dict | None:
    """The step's pair (:mod:`.pairs`), or None when no screened cause is conflicted enough
    to search a partner for: ``{"record", "point", "overrides", "members"}``, ``record`` with
    the test results (the F-test and AIC of the pair against the previous model with all its
    parameters counted, the test without its best 200 m block, each cause's relevance) and
    ``passed`` (the forward selection adds ``taken``: passed and better than the step's best
    single fit)."""
    thr = significant_drop(held)
    conf = conflicted_cause(scr, len(base.al), thr)
    if conf is None:
        return None
    best_drop = max([f.get("sse_prev", sse_prev) - f["sse"] for f in fits] + [0.0])
    if conf["credit"] < CREDIT_SHARE * best_drop:
        return None
    pr = partner_search(base, conf, progress)
    if pr is None:
        return None
    pt = pr["point"]
    k = sum(len(e.fitted) for e in pr["effects"])
    p_step = f_test(sse_prev, pt.sse, k, n_eff - k_prev) if pt.sse < sse_prev else 1.0
    d_aic = aic(pt.sse, k_prev + k, n_eff) - aic(sse_prev, k_prev, n_eff)
    blocks = drop_by_block(base, held.al, pt.al)
    p_loo = p_without_best_block(blocks, k, n_eff, k_prev)
    rel = {e.name: relevance(e, th, tol) for e, th in zip(pr["effects"], pr["thetas"])}
    passed = (p_step < P_SIGNIFICANT and d_aic < 0.0 and min(rel.values()) >= MIN_RELEVANT_FRACTION
              and (p_loo is None or p_loo < P_SIGNIFICANT))
    record = {"conflicted": conf,
              "partner_screening": pr["partner_screening"],
              "causes": [e.name for e in pr["effects"]], "thetas": pr["thetas"], "k": k,
              "sse": pt.sse, "sse_before": sse_prev, "p_step": p_step, "delta_aic": d_aic,
              "p_without_best_block": p_loo, "relevance": rel, "passed": bool(passed)}
    shared = {"step": 1, "held": list(held.names), "sse_prev": sse_prev,
              "sse_drop_by_block": blocks, "p_step_without_best_block": p_loo,
              "p_step": p_step, "delta_aic_step": d_aic, "spread": True, "significant": True,
              "p_value": f_test(sse0, pt.sse, k, n_eff),
              "aic": aic(pt.sse, k, n_eff)}
    members = pair_members(pr, shared)
    for m in members:
        m["relevance"] = rel[m["name"]]
    return {"record": record, "point": pt, "overrides": pr["overrides"], "members": members}


def _among(f: dict, fits: list[dict]) -> bool:
    """``f`` is one of ``fits`` (by identity: two fits of a cause may compare equal)."""
    return any(f is x for x in fits)


def backward_check(base: Baseline, winners: list[dict], car: dict, sensor: dict, now: tuple,
                   k_now: int, n_eff: int, progress=None, tolerance: dict | None = None,
                   check_newest: bool = False):
    """Each held cause but the newest (accepted on its own test just now): removed when it is
    no longer relevant (:data:`MIN_RELEVANT_FRACTION` at its current value) or no longer
    significant beside the others: the F-test and AIC of the extended model against the
    others refitted together without it (:func:`.identifiability.joint_fit` from their
    values; the test of forward selection, backwards). A cause accepted early can stand in
    for two found later (the session-8 held-out draw's case 04, drag x1.169 + 24.5 kg: engine
    x0.986 at step 1, then mass 18.3 kg and drag 1.088 beside it, SSE 160; without the engine
    the two refit to 24.8 kg and 1.154, SSE 118). ``now``: (aligned frame, simulated log,
    SSE) of the extended model (``car``, ``sensor`` its overrides, ``k_now`` parameters);
    ``check_newest``: the newest as well (a pair accepted together, :func:`pair_step`).
    Returns (the removed winners, each with ``dropped``: why; the model without them as
    (car, sensor, (al, log, sse), k)); the others' values are updated in place to their
    refit without the removed ones."""
    say = progress or (lambda msg: None)
    gone = []
    al, log, sse = now
    for w in list(winners if check_newest else winners[:-1]):
        if _among(w, gone):
            continue
        rest = [x for x in winners if x is not w and not _among(x, gone)]
        k = len(w["effect"].fitted)
        rel = relevance(w["effect"], w["theta"], tolerance)
        jm = JointModel([x["effect"] for x in rest])
        say(f"backward check of {w['name']}: " + " + ".join(x["name"] for x in rest) + " without it")
        pt, _ = joint_fit(base, jm, jm.u_of([x["theta"] for x in rest]))
        p = f_test(pt.sse, sse, k, n_eff - (k_now - k)) if pt.sse > sse else 1.0
        d_aic = aic(sse, k_now, n_eff) - aic(pt.sse, k_now - k, n_eff)
        if rel >= MIN_RELEVANT_FRACTION and p < P_SIGNIFICANT and d_aic < 0.0:
            continue
        w["dropped"] = {"relevance": rel, "p_value": p, "delta_aic": d_aic,
                        "sse_with": sse, "sse_without": pt.sse,
                        "beside": [x["name"] for x in rest],
                        "why": (f"no longer significant beside {', '.join(x['name'] for x in rest)} "
                                f"refitted without it (relevance {rel:.3f}, p = {p:.2g})")}
        say(f"removed {w['name']}: beside {', '.join(x['name'] for x in rest)} refitted, "
            f"relevance {rel:.3f}, p = {p:.2g}")
        gone.append(w)
        set_thetas(rest, jm.thetas(pt.u))
        car, sensor = jm.overrides(pt.u)
        al, log, sse, k_now = pt.al, pt.log, pt.sse, k_now - k
    return gone, (car, sensor, (al, log, sse), k_now)


def joint_refit(base: Baseline, winners: list[dict], sse0: float, n_eff: int, progress=None):
    """The winners refitted together (:func:`.identifiability.finalise`): (the winners left,
    joint report, aligned frame, simulated log) of the extended model. A winner whose
    parameters do not exclude nominal by :data:`Z_NAMED` reported sigma
    (:func:`weakest_undetected`) is removed, the weakest first, with ``dropped`` saying why,
    and the others refitted without it."""
    say = progress or (lambda msg: None)
    winners = list(winners)
    if not winners:
        return winners, None, base.al, base.sim_log
    while True:
        joint = finalise(base, winners, n_eff, progress)
        weak = weakest_undetected(winners, joint)
        if weak is None:
            break
        w, z = weak
        c = next(c for c in joint["causes"] if c["name"] == w["name"])
        w["dropped"] = {"detection_z": z, "z_needed": Z_NAMED,
                        "parameters": {k: {"value": q["value"], "sigma": q["sigma"]}
                                       for k, q in c["parameters"].items()},
                        "beside": [x["name"] for x in winners if x is not w],
                        "why": (f"its parameters are within {Z_NAMED:g} of their reported "
                                f"1-sigma of nominal (z = {z:.2f}) in the joint refit")}
        say(f"removed {w['name']}: within {Z_NAMED:g} sigma of nominal (z = {z:.2f})")
        winners = [x for x in winners if x is not w]
        if not winners:
            return winners, None, base.al, base.sim_log
    pt = joint.pop("point")
    k = joint["k"]
    joint["p_value"] = f_test(sse0, joint["sse"], k, n_eff)
    joint["delta_aic"] = aic(joint["sse"], k, n_eff) - aic(sse0, 0, n_eff)
    joint["sse_drop_pct"] = 100.0 * (1.0 - joint["sse"] / sse0) if sse0 > 0 else 0.0
    joint["sse_before"] = sse0
    return winners, joint, pt.al, pt.log


def ranked_causes(base: Baseline, fits: list[dict], winners: list[dict], sse0: float,
                  n_eff: int, joint: dict | None = None) -> list[dict]:
    """Every fitted cause with its parameters and evidence, winners first (in the order they
    were accepted), then by the p-value of their own step. A cause fitted in several steps
    is listed once, with its last fit (a winner with the step that accepted it). The
    evidence is against the model the cause was tried on (``held``); a winner's parameters
    and uncertainty are those of the joint refit (``joint``)."""
    jc = {c["name"]: c for c in (joint or {}).get("causes", [])}
    latest = {}
    for f in fits:
        if not any(f["name"] == w["name"] for w in winners):
            latest[f["name"]] = f
    rows = list(winners) + sorted(latest.values(), key=lambda f: f["p_step"])
    causes = []
    for f in rows:
        e = f["effect"]
        win = any(f is w for w in winners)
        params = {}
        for i, p in enumerate(e.fitted):
            unc = f["uncertainty"][p.key]
            if win and e.name in jc:
                unc = jc[e.name]["parameters"][p.key]["sigma"]
            params[p.key] = {"value": f["theta"][p.key], "uncertainty": unc, "unit": p.unit,
                             "nominal": p.nominal, "range": [p.lo, p.hi]}
            if win and e.name in jc:
                jp = jc[e.name]["parameters"][p.key]
                for src, dst in (("sigma_profile", "uncertainty_profile"),
                                 ("sigma_family", "uncertainty_family"),
                                 ("sigma_residual_correlation", "uncertainty_residual_correlation"),
                                 ("sigma_statistical", "uncertainty_statistical"),
                                 ("sigma_nuisance", "uncertainty_nuisance")):
                    if src in jp:
                        params[p.key][dst] = jp[src]
        entry = {
            "name": e.name, "target": e.target,
            "mode": {"car": "qss driver, full simulation in the loop",
                     "driver": "the driver's limit fractions and preview (a nuisance, not a "
                               "car cause), full simulation in the loop"}.get(
                         e.target, "re-export of the simulated log"),
            "parameters": params,
            "correlation": jc[e.name]["correlation"] if win and e.name in jc else f.get("correlation", []),
            "acts_on": where_gained(base.al, f["al"]),
            "evidence": {"step": f["step"], "tested_on": f["held"],
                         "sse_before": f["sse_prev"], "sse_after": f["sse"],
                         "sse_drop_pct": 100.0 * (1.0 - f["sse"] / f["sse_prev"]) if f["sse_prev"] > 0 else 0.0,
                         "delta_aic": f["delta_aic_step"], "p_value": f["p_step"],
                         "p_value_vs_baseline": f["p_value"],
                         "significant": f["significant"], "winner": win,
                         "fitted_with_held_free": bool(f.get("held_free")),
                         "fitted_as_a_pair_with": f.get("pair_with"),
                         "took_the_place_of": f.get("swapped_for"),
                         "sse_drop_by_block": f.get("sse_drop_by_block"),
                         "p_value_without_best_block": f.get("p_step_without_best_block"),
                         "dropped": f.get("dropped"),
                         "signature": e.signature,
                         "simulations": len(f["history"]) if e.target != "sensor" else 0}}
        if win and e.name in jc:
            entry["identifiable"] = jc[e.name]["identifiable"]
            for key in ("family", "separating_channels"):
                if key in jc[e.name]:
                    entry[key] = jc[e.name][key]
        causes.append(entry)
    return causes


# A (docs/assumptions.d/diagnosis.md): the level of the test that a fit made a channel worse.
# Harm is tested at a laxer level than benefit (P_SIGNIFICANT): a cause that explains the lap
# must not make any channel worse. Chosen after the session-6 table: rear grip x0.938 (case 02)
# got wind at 4.2 m/s, which cut the steering's SSE by 25 % and raised ax's by 33 % (p = 0.005
# on this test) and speed's by 23 % (p = 0.017); no right answer of that table made a channel
# worse at all.
P_WORSE = 0.01


def worse_channels(errors: dict, k: int = 0, n_grid: int = 0, step_m: float = 2.0) -> list[dict]:
    """Objective channels the fit made worse, by either test: the model-part RMS rises by
    more than the channel's noise-level tolerance (the larger of the logger noise RMS and
    :data:`WORSE_FRACTION` of the tolerance), or the raw SSE of the channel rises
    significantly: the F-test of the rise for the ``k`` fitted parameters against the
    channel's residual variance per effective sample (``n_grid`` samples every ``step_m`` m,
    correlated over ``CORRELATION_M``) at :data:`P_WORSE`."""
    out = []
    n_ch = n_grid * step_m / CORRELATION_M
    for c in OBJECTIVE:
        b = errors.get("rms_model_before", {}).get(c)
        a = errors.get("rms_model_after", {}).get(c)
        if b is None or a is None:
            continue
        allow = max(errors.get("noise_rms", {}).get(c, 0.0), WORSE_FRACTION * TOLERANCE[c])
        rb = errors.get("rms_before", {}).get(c)
        ra = errors.get("rms_after", {}).get(c)
        p = None
        if k > 0 and n_ch > k + 1 and rb and ra and ra > rb:
            F = ((ra * ra - rb * rb) / k) / (ra * ra / (n_ch - k))
            p = float(fdist.sf(F, k, n_ch - k))
        if a - b > allow or (p is not None and p < P_WORSE):
            out.append({"channel": c, "rms_model_before": b, "rms_model_after": a,
                        "allowed_rise": allow, "rms_before": rb, "rms_after": ra,
                        "p_value_worse": p})
    return out


# A (docs/assumptions.d/diagnosis.md): a fitted parameter this close to a range end (share of
# the range) is at it: the fits clip to the range.
RANGE_END_FRACTION = 0.005


def at_range_end(winners: list[dict]) -> list[str]:
    """Why each car cause among ``winners`` fitted at an end of its range (not one that is
    its nominal, as zero wind) cannot be named: a fit held at its bound is no optimum, so its
    tests and its uncertainty do not hold, and the lap asks for more than the catalogue's
    range. The session-9 draw's case 16 (a triple of tyre_longitudinal, tyre_asymmetry and
    drag) named wind at its 10 m/s end as partially explaining; the session-7 held-out case
    13 (another driver) the same. No winner of a right answer in the session 7-9 tables was
    at a range end."""
    out = []
    for w in winners:
        e = w["effect"]
        if e.target != "car":
            continue
        for p in e.fitted:
            if p.unit == "deg":         # a direction: 0 and 360 deg are the same, no end
                continue
            v = w["theta"][p.key]
            tol = RANGE_END_FRACTION * (p.hi - p.lo)
            for end in (p.lo, p.hi):
                if end != p.nominal and abs(v - end) <= tol:
                    out.append(f"{e.name} fitted at the end of its range ({p.key} = {v:.4g} {p.unit}, "
                               f"range {p.lo:g}..{p.hi:g}): the lap asks for more than the catalogue's "
                               "range, and a fit held at its bound is no optimum")
    return out


def verdict(base: Baseline, measured: pd.DataFrame, disc: list[dict], winners: list[dict],
            al_after: pd.DataFrame, joint: dict | None, errors: dict,
            road: dict | None = None) -> dict:
    """``explained`` only when the winners remove at least :data:`EXPLAINED_FRACTION` of the
    SSE inside the discrepancies, their joint gain is significant (F-test against the
    baseline at :data:`P_SIGNIFICANT`), no objective channel is made worse
    (:func:`worse_channels`) and the residual left has no structure
    (:func:`.residuals.residual_structure`); ``partially_explained`` when the gain is
    significant and no channel is made worse but one of the others fails; else
    ``unexplained``. With where (segments,
    distance ranges), which channels and which signature the structure resembles.

    ``road`` (:func:`.road.road_check`): when the measured road is rougher than the model's
    and a road that rough changes the lap significantly, the verdict is ``unexplained``
    whatever the fit: the catalogue has no road roughness, and the causes fitted on the
    smooth road may stand in for it (the session-6 table's case 18)."""
    structure = residual_structure(al_after, base.track, aligned_noise(measured, al_after))
    out = {"residual_structure": structure}
    if not winners:
        out["verdict"] = "unexplained"
        out["why"] = ["no catalogue cause is significant"]
        return out
    disc_after = discrepancies(al_after, measured)
    sse_disc_before = discrepancy_sse(base.al, disc)
    sse_disc_after = discrepancy_sse(al_after, disc)
    why = []
    if sse_disc_after > (1.0 - EXPLAINED_FRACTION) * sse_disc_before:
        why.append(f"the winners remove {100 * (1 - sse_disc_after / max(sse_disc_before, 1e-12)):.0f} % "
                   f"of the SSE inside the discrepancies (needed {100 * EXPLAINED_FRACTION:.0f} %)")
    significant = joint is not None and joint["p_value"] < P_SIGNIFICANT
    if not significant:
        why.append("the joint gain is not significant")
    step = float(base.al["s_m"].iloc[1] - base.al["s_m"].iloc[0]) if len(base.al) > 1 else 2.0
    worse = worse_channels(errors, sum(len(w["effect"].fitted) for w in winners), len(base.al), step)
    # Conditions that forbid any named explanation, even a partial one (each also a reason
    # in ``why``). A fit that makes an objective channel worse explains nothing: it trades
    # one channel's structure against the others (session 6: rear grip x0.938, whose SSE is
    # a needle at the truth, got wind at 4 m/s, -17 % SSE from the hairpin's steering, with
    # speed 12 % and ax 18 % worse, and was called partially explained by it). A road
    # rougher than the model's that changes the lap: the causes fitted on the smooth road
    # may stand in for it.
    forbid = []
    for w in worse:
        pw = f", p = {w['p_value_worse']:.2g}" if w.get("p_value_worse") is not None else ""
        forbid.append(f"{w['channel']} made worse: model-part RMS {w['rms_model_before']:.3g} -> "
                      f"{w['rms_model_after']:.3g} (allowed rise {w['allowed_rise']:.3g}{pw})")
    rough = road_forbids(road)
    if rough:
        forbid.append(rough)
    forbid += at_range_end(winners)
    why += forbid
    # Localised or autocorrelated structure counts where the fit did not halve the residual
    # RMS there (over the whole lap for autocorrelation): what a right cause leaves behind is
    # the simulation's roughness (the driver's steering at the limit: 2 deg RMS in the
    # hairpin after a right grip fit, down from far more), what no cause touched is not
    # explained. Left/right and speed findings count as found.
    def _rms(al, c, a, b):
        s = al["s_m"].to_numpy()
        m = (s >= a) & (s < b)
        r = al[f"meas_{c}"].to_numpy()[m] - al[f"model_{c}"].to_numpy()[m]
        return float(np.sqrt(np.mean(r * r))) if m.any() else 0.0

    counted = []
    for f in structure["flags"]:
        if f["kind"] == "localised":
            segs = [g for g in f["segments"]
                    if _rms(al_after, f["channel"], g["s_start_m"], g["s_end_m"])
                    >= 0.5 * _rms(base.al, f["channel"], g["s_start_m"], g["s_end_m"])]
            if segs:
                counted.append(dict(f, segments=segs))
        elif f["kind"] == "autocorrelation":
            if _rms(al_after, f["channel"], -1.0, 1e12) >= 0.5 * _rms(base.al, f["channel"], -1.0, 1e12):
                counted.append(f)
        else:
            counted.append(f)
    structure["counted_flags"] = counted
    for f in counted:
        where = ""
        if f["kind"] == "localised":
            where = ": " + ", ".join(f"{g['segment']} ({g['s_start_m']:.0f}-{g['s_end_m']:.0f} m)"
                                     for g in f["segments"])
        why.append(f"structure left in {f['channel']}: {f['kind']}{where}")
    if not why:
        v = "explained"
    elif significant and sse_disc_after < sse_disc_before and not forbid:
        v = "partially_explained"
    else:
        v = "unexplained"
    out.update({"verdict": v, "why": why, "worse_channels": worse,
                "remaining_discrepancies": disc_after})
    return out
