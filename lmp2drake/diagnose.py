"""Diagnosis: find what the model gets wrong against a measured lap, name the cause, fit it.

Algorithm (docs/diagnosis.md):

1. **Discrepancies.** The baseline car is simulated for the measured duration and passed
   through the logger model (:mod:`lmp2drake.logger_model`, no noise), so both logs are
   "logged" the same way; they are aligned by odometer distance. Each residual channel is
   smoothed over :data:`SMOOTH_M` and flagged where it exceeds the larger of the model
   tolerance :data:`TOLERANCE` and 3 sigma of the measurement noise (estimated from the
   measured channel's sample-to-sample scatter).
2. **Screening.** Every available cause predicts how the residual changes with its
   parameters: physical causes through the QSS lap model (:mod:`lmp2drake.speed_profile`,
   the speed trace; ``track_grade`` by the QSS with the grade on/off), sensor causes by
   re-exporting the baseline log. A linear least-squares fit of the residual on those
   columns gives a first magnitude and the predicted drop of the normalised SSE.
3. **Fit.** The plausible causes (up to :data:`MAX_FITTED`) are fitted with the full
   simulation in the loop: Gauss-Newton steps whose Jacobian comes from the QSS model and
   whose residual comes from the simulation (:data:`FIT_ITERATIONS` simulations each);
   sensor causes by Gauss-Newton on re-exports of the simulated log.
4. **Ranking.** AIC on the normalised SSE with an effective sample count (residuals are
   correlated over :data:`CORRELATION_M`), and an F-test against the baseline at
   :data:`P_SIGNIFICANT`.
5. **Re-simulation** with the winner, or the two winners combined when adding the second is
   itself significant; RMS before/after per channel and the distance error.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from .correlate import (align, channel_stats, check_measured, headline, model_lap,
                        plot_overlays, scaled_elevation)
from .effects import CATALOGUE, Effect, effect_available
from .errors import InputError
from .logs import G

# A (docs/assumptions.d/diagnosis.md): model tolerance per channel (what the nuisances of a
# real car - +-0.5 % mass, +-1 % Cd, driver scatter - may leave) and the objective weights.
TOLERANCE = {"speed_mps": 0.25, "ax_mps2": 0.06 * G, "ay_mps2": 0.06 * G}
# A: a whole-lap offset (mean residual) larger than this is a discrepancy on its own
BIAS_TOLERANCE = {"ax_mps2": 0.015 * G, "ay_mps2": 0.015 * G}
OBJECTIVE = ("speed_mps", "ax_mps2", "ay_mps2")
SMOOTH_M = 30.0
CORRELATION_M = 20.0
MIN_RUN_M = 10.0
MERGE_GAP_M = 20.0
MAX_FITTED = 3
FIT_ITERATIONS = 2
P_SIGNIFICANT = 1e-3
EXPLAINED_FRACTION = 0.5


@dataclass
class Baseline:
    measured: pd.DataFrame
    car: str
    track: object
    overrides: dict
    duration_s: float
    rate_hz: float
    sim_log: pd.DataFrame
    model: pd.DataFrame
    al: pd.DataFrame
    evaluations: list = field(default_factory=list)


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return x
    k = np.ones(n) / n
    return np.convolve(np.pad(x, (n // 2, n - 1 - n // 2), mode="edge"), k, mode="valid")


def noise_sigma(x: np.ndarray) -> float:
    """Sample-to-sample noise (robust: MAD of the second difference / sqrt(6))."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size < 5:
        return 0.0
    d2 = np.diff(x, 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


def discrepancies(al: pd.DataFrame, measured: pd.DataFrame) -> list[dict]:
    """Stretches where a smoothed residual exceeds max(tolerance, 3 sigma noise)."""
    s = al["s_m"].to_numpy()
    step = float(s[1] - s[0]) if len(s) > 1 else 1.0
    n = max(int(round(SMOOTH_M / step)), 1)
    rate = float(measured.attrs.get("rate_hz") or 20.0)
    v_mean = max(float(measured["speed_mps"].mean()), 1.0)
    m_samples = max(SMOOTH_M / v_mean * rate, 1.0)
    out = []
    for c, tol in TOLERANCE.items():
        if f"meas_{c}" not in al:
            continue
        r = _smooth(al[f"meas_{c}"].to_numpy() - al[f"model_{c}"].to_numpy(), n)
        sig = noise_sigma(measured[c].to_numpy()) if c in measured else 0.0
        thr = max(tol, 3.0 * sig / math.sqrt(m_samples))
        flag = np.abs(r) > thr
        runs = []
        i = 0
        while i < len(flag):
            if flag[i]:
                j = i
                while j + 1 < len(flag) and flag[j + 1]:
                    j += 1
                runs.append([i, j])
                i = j + 1
            else:
                i += 1
        merged = []
        for a, b in runs:
            if merged and (a - merged[-1][1]) * step < MERGE_GAP_M:
                merged[-1][1] = b
            else:
                merged.append([a, b])
        for a, b in merged:
            if (b - a + 1) * step < MIN_RUN_M:
                continue
            k = a + int(np.argmax(np.abs(r[a:b + 1])))
            out.append({"channel": c, "s_start_m": float(s[a]), "s_end_m": float(s[b]),
                        "size": float(r[k]), "threshold": float(thr),
                        "noise_sigma": float(sig)})
        if c in BIAS_TOLERANCE and len(s):
            rm = float(np.mean(al[f"meas_{c}"].to_numpy() - al[f"model_{c}"].to_numpy()))
            if abs(rm) > BIAS_TOLERANCE[c]:
                out.append({"channel": c, "s_start_m": float(s[0]), "s_end_m": float(s[-1]),
                            "size": rm, "threshold": BIAS_TOLERANCE[c], "noise_sigma": float(sig),
                            "kind": "whole-lap offset"})
    return out


def objective(al: pd.DataFrame) -> tuple[float, int]:
    """(normalised SSE over the objective channels, effective sample count)."""
    sse = 0.0
    n = 0
    for c in OBJECTIVE:
        if f"meas_{c}" in al:
            r = (al[f"meas_{c}"].to_numpy() - al[f"model_{c}"].to_numpy()) / TOLERANCE[c]
            sse += float(np.sum(r * r))
            n += len(r)
    step = float(al["s_m"].iloc[1] - al["s_m"].iloc[0]) if len(al) > 1 else 1.0
    return sse, max(int(n * step / CORRELATION_M), 2)


def _residual_vector(al: pd.DataFrame, channels=OBJECTIVE) -> np.ndarray:
    parts = [(al[f"meas_{c}"].to_numpy() - al[f"model_{c}"].to_numpy()) / TOLERANCE[c]
             for c in channels if f"meas_{c}" in al]
    return np.concatenate(parts) if parts else np.zeros(0)


# ----------------------------------------------------------------------------------------
# Evaluation helpers
# ----------------------------------------------------------------------------------------
def _logger(sensor_ov: Mapping[str, float]):
    from .logger_model import logger_params

    return logger_params(dict(sensor_ov))


def export_model(base: Baseline, sim_log: pd.DataFrame, sensor_ov: Mapping[str, float]) -> pd.DataFrame:
    from .logger_model import export_log

    return export_log(sim_log, rate_hz=base.rate_hz, noise=False, params=_logger(sensor_ov))


def evaluate(base: Baseline, car_ov: Mapping[str, float], sensor_ov: Mapping[str, float],
             sim_log: pd.DataFrame | None = None):
    """(aligned frame, sse, sim_log) of the model with these overrides (simulates if needed)."""
    if sim_log is None:
        ov = dict(base.overrides)
        ov.update(car_ov)
        res = model_lap(car=base.car, track=base.track, overrides=ov, duration_s=base.duration_s)
        sim_log = res.log
        base.evaluations.append({"overrides": dict(car_ov), "status": res.status,
                                 "wall_s": res.wall_s})
    model = export_model(base, sim_log, sensor_ov)
    al = align(base.measured, model)
    return al, objective(al)[0], sim_log


def qss_speed(base: Baseline, car_ov: Mapping[str, float]) -> np.ndarray:
    """QSS target speed (m/s) on ``track.s`` of the car with overrides (elevation fallback)."""
    from .car import load_car
    from .effects import key_exists
    from .simulate import _limits
    from .speed_profile import GGVEnvelope, speed_profile

    ov = dict(base.overrides)
    ov.update(car_ov)
    scale = ov.get("environment.elevation_scale", 0.0)
    track = base.track
    if not key_exists("environment.elevation_scale"):
        ov.pop("environment.elevation_scale", None)
    track = scaled_elevation(track, scale)
    car = load_car(base.car, ov)
    env = GGVEnvelope.from_car(car)
    return speed_profile(track, env, _limits("validation"))[1]


def _on_grid(base: Baseline, v_track: np.ndarray, s_grid: np.ndarray) -> np.ndarray:
    tr = base.track
    return np.interp(s_grid % tr.length, np.append(tr.s, tr.length), np.append(v_track, v_track[0]))


def _test_value(p) -> float:
    span = (p.hi - p.nominal) if p.hi > p.nominal else (p.lo - p.nominal)
    if p.unit == "deg":
        return p.nominal + 90.0
    return p.nominal + 0.5 * span


# ----------------------------------------------------------------------------------------
# Screening and fitting
# ----------------------------------------------------------------------------------------
def _qss_columns(base: Baseline, effect: Effect, theta: Mapping[str, float], s_grid, car_fixed):
    """Jacobian columns (speed / tolerance per unit parameter) from the QSS model at theta."""
    ov0 = dict(car_fixed)
    ov0.update(theta)
    v0 = _on_grid(base, qss_speed(base, ov0), s_grid)
    cols = []
    for p in effect.fitted:
        d = _test_value(p) - p.nominal
        h = 0.5 * d if abs(theta[p.key] + 0.5 * d - p.nominal) <= abs(p.hi - p.lo) else -0.5 * d
        val = min(max(theta[p.key] + h, p.lo), p.hi)
        if val == theta[p.key]:
            val = min(max(theta[p.key] - h, p.lo), p.hi)
        ov = dict(ov0)
        ov[p.key] = val
        v1 = _on_grid(base, qss_speed(base, ov), s_grid)
        cols.append((v1 - v0) / (val - theta[p.key]) / TOLERANCE["speed_mps"])
    return np.column_stack(cols)


def _export_columns(base: Baseline, effect: Effect, theta, sim_log, al_channels):
    al0 = align(base.measured, export_model(base, sim_log, theta))
    r0 = _residual_vector(al0, al_channels)
    cols = []
    for p in effect.fitted:
        h = 0.02 * (p.hi - p.lo)
        th = dict(theta)
        th[p.key] = theta[p.key] + h if theta[p.key] + h <= p.hi else theta[p.key] - h
        al1 = align(base.measured, export_model(base, sim_log, th))
        r1 = _residual_vector(al1, al_channels)
        n = min(len(r0), len(r1))
        cols.append(-(r1[:n] - r0[:n]) / (th[p.key] - theta[p.key]))
    n = min(len(c) for c in cols)
    return np.column_stack([c[:n] for c in cols]), r0[:n]


def _lstsq_step(J, r, effect, theta):
    a, *_ = np.linalg.lstsq(J, r, rcond=None)
    new = {}
    for p, da in zip(effect.fitted, a):
        new[p.key] = float(min(max(theta[p.key] + da, p.lo), p.hi))
        if p.unit == "deg":
            new[p.key] = float(theta[p.key] + da) % 360.0
    pred = float(np.sum(r * r) - np.sum((r - J @ a) ** 2))
    return new, pred


def _sensor_search(base: Baseline, effect: Effect, sim_log, fixed_sensor=None) -> tuple[dict, float]:
    """1-D sensor cause: a grid over the range, then bounded Brent (each point a re-export)."""
    from scipy.optimize import minimize_scalar

    p = effect.fitted[0]
    fixed = dict(fixed_sensor or {})

    def f(x):
        return evaluate(base, {}, fixed | {p.key: float(x)}, sim_log)[1]

    grid = np.linspace(p.lo, p.hi, 25)
    vals = [f(x) for x in grid]
    i = int(np.argmin(vals))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-4 * (p.hi - p.lo)})
    x, fx = (float(r.x), float(r.fun)) if r.fun <= vals[i] else (float(grid[i]), float(vals[i]))
    return {p.key: x}, fx


def screen(base: Baseline) -> list[dict]:
    """Predicted SSE drop and first magnitude of every available cause (cheap models)."""
    s_grid = base.al["s_m"].to_numpy()
    r_v = (base.al["meas_speed_mps"] - base.al["model_speed_mps"]).to_numpy() / TOLERANCE["speed_mps"]
    out = []
    for e in CATALOGUE:
        if not effect_available(e):
            continue
        theta0 = {p.key: p.nominal for p in e.fitted}
        try:
            if e.target == "car":
                J = _qss_columns(base, e, theta0, s_grid, {})
                theta, pred = _lstsq_step(J, r_v, e, theta0)
            elif len(e.fitted) == 1:
                theta, sse1 = _sensor_search(base, e, base.sim_log)
                pred = objective(base.al)[0] - sse1
            else:
                J, r = _export_columns(base, e, theta0, base.sim_log, OBJECTIVE)
                theta, pred = _lstsq_step(J, r, e, theta0)
        except InputError as exc:
            out.append({"name": e.name, "predicted_sse_drop": 0.0, "theta": theta0,
                        "error": str(exc)})
            continue
        out.append({"name": e.name, "predicted_sse_drop": pred, "theta": theta})
    out.sort(key=lambda c: -c["predicted_sse_drop"])
    return out


def fit_effect(base: Baseline, effect: Effect, theta0: Mapping[str, float],
               car_fixed: Mapping[str, float] | None = None) -> dict:
    """Fit ``effect`` with the simulation in the loop (sensor causes on re-exports)."""
    car_fixed = dict(car_fixed or {})
    theta = dict(theta0)
    history = []
    if effect.target == "sensor":
        sim_log = base.sim_log if not car_fixed else evaluate(base, car_fixed, {})[2]
        if len(effect.fitted) == 1:
            theta, _ = _sensor_search(base, effect, sim_log)
        else:
            for _ in range(4):
                J, r = _export_columns(base, effect, theta, sim_log, OBJECTIVE)
                theta, _ = _lstsq_step(J, r, effect, theta)
        al, sse, _ = evaluate(base, car_fixed, theta, sim_log)
        history.append((dict(theta), sse))
        best = (sse, dict(theta), al, sim_log)
        J, r = _export_columns(base, effect, theta, sim_log, OBJECTIVE)
    else:
        best = None
        for it in range(FIT_ITERATIONS):
            ov = dict(car_fixed)
            ov.update(theta)
            al, sse, sim_log = evaluate(base, ov, {})
            history.append((dict(theta), sse))
            if best is None or sse < best[0]:
                best = (sse, dict(theta), al, sim_log)
            if it == FIT_ITERATIONS - 1:
                break
            r = _residual_vector(al, ("speed_mps",))
            J = _qss_columns(base, effect, theta, al["s_m"].to_numpy(), car_fixed)
            n = min(len(r), J.shape[0])
            theta, _ = _lstsq_step(J[:n], r[:n], effect, theta)
        sse, theta, al, sim_log = best
        r = _residual_vector(al, ("speed_mps",))
        J = _qss_columns(base, effect, theta, al["s_m"].to_numpy(), car_fixed)
        n = min(len(r), J.shape[0])
        J, r = J[:n], r[:n]
    # uncertainty from the linearised problem with the effective sample count
    step = float(al["s_m"].iloc[1] - al["s_m"].iloc[0]) if len(al) > 1 else 1.0
    k = len(effect.fitted)
    s2 = float(np.sum(r * r)) / max(len(r) - k, 1)
    try:
        cov = np.linalg.inv(J.T @ J) * s2 * max(CORRELATION_M / step, 1.0)
        unc = {p.key: float(math.sqrt(max(cov[i, i], 0.0))) for i, p in enumerate(effect.fitted)}
    except np.linalg.LinAlgError:
        unc = {p.key: math.nan for p in effect.fitted}
    return {"name": effect.name, "theta": theta, "uncertainty": unc, "sse": best[0],
            "al": best[2], "sim_log": best[3], "history": history,
            "sensor": dict(theta) if effect.target == "sensor" else {},
            "car": dict(theta) if effect.target == "car" else {}}


def _f_test(sse0: float, sse1: float, k: int, n_eff: int) -> float:
    from scipy.stats import f as fdist

    if sse1 <= 0 or n_eff <= k:
        return 0.0
    F = ((sse0 - sse1) / k) / (sse1 / (n_eff - k)) * (n_eff / max(n_eff, 1))
    return float(fdist.sf(F, k, n_eff - k)) if F > 0 else 1.0


def _where(al_before: pd.DataFrame, al_after: pd.DataFrame) -> list[dict]:
    """Stretches where the fit reduced the smoothed speed residual the most."""
    s = al_before["s_m"].to_numpy()
    n = min(len(s), len(al_after))
    step = float(s[1] - s[0])
    k = max(int(round(SMOOTH_M / step)), 1)
    rb = _smooth(np.abs(al_before["meas_speed_mps"] - al_before["model_speed_mps"]).to_numpy()[:n], k)
    ra = _smooth(np.abs(al_after["meas_speed_mps"] - al_after["model_speed_mps"]).to_numpy()[:n], k)
    gain = rb - ra
    thr = 0.5 * TOLERANCE["speed_mps"]
    out, i = [], 0
    while i < n:
        if gain[i] > thr:
            j = i
            while j + 1 < n and gain[j + 1] > thr:
                j += 1
            if (j - i + 1) * step >= MIN_RUN_M:
                out.append({"s_start_m": float(s[i]), "s_end_m": float(s[j]),
                            "speed_gain_mps": float(gain[i:j + 1].max())})
            i = j + 1
        else:
            i += 1
    return out[:10]


def diagnose(measured: pd.DataFrame, *, car: str, track, overrides: Mapping[str, float] | None = None,
             out_dir=None, progress=None) -> dict:
    """The diagnosis of ``measured``; writes ``diagnosis.json``, ``report.md``, plots and the
    extended parameter file into ``out_dir`` when given. Returns the diagnosis dict."""
    say = progress or (lambda msg: None)
    notes = check_measured(measured, track)
    duration = float(measured["time_s"].iloc[-1] - measured["time_s"].iloc[0]) + 1.0
    rate = float(measured.attrs.get("rate_hz") or 20.0)
    ov = dict(overrides or {})
    say("baseline simulation")
    res = model_lap(car=car, track=track, overrides=ov, duration_s=duration)
    base = Baseline(measured, car, track, ov, duration, rate, res.log, None, None)
    base.model = export_model(base, res.log, {})
    base.al = align(measured, base.model)
    base.evaluations.append({"overrides": {}, "status": res.status, "wall_s": res.wall_s})
    sse0, n_eff = objective(base.al)
    disc = discrepancies(base.al, measured)
    from .effects import key_exists

    unavailable = [{"name": e.name, "missing_keys": [k for k in e.keys if not key_exists(k)]}
                   for e in CATALOGUE if not effect_available(e)]
    result = {"verdict": "no_significant_discrepancy", "discrepancies": disc, "causes": [],
              "screening": [], "unavailable_causes": unavailable, "notes": notes,
              "baseline_sse": sse0, "n_effective": n_eff, "mode": "qss",
              "mode_note": "our driver on the QSS profile of each candidate car; the measured "
                           "lap is compared after the same logger model, aligned by odometer"}
    winners: list[dict] = []
    al_after = base.al
    sim_after = res.log
    if disc:
        say("screening")
        scr = screen(base)
        result["screening"] = [{"name": c["name"], "predicted_sse_drop": c["predicted_sse_drop"],
                                "theta": c["theta"]} for c in scr]
        top = [c for c in scr if c["predicted_sse_drop"] > 0.0]
        if top:
            cut = 0.2 * top[0]["predicted_sse_drop"]
            top = [c for c in top if c["predicted_sse_drop"] >= cut][:MAX_FITTED]
        fits = []
        for c in top:
            e = next(x for x in CATALOGUE if x.name == c["name"])
            say(f"fitting {e.name}")
            f = fit_effect(base, e, c["theta"])
            k = len(e.fitted)
            f["k"] = k
            f["aic"] = n_eff * math.log(max(f["sse"], 1e-12) / n_eff) + 2 * k
            f["p_value"] = _f_test(sse0, f["sse"], k, n_eff)
            f["effect"] = e
            fits.append(f)
        fits.sort(key=lambda f: f["aic"])
        aic0 = n_eff * math.log(max(sse0, 1e-12) / n_eff)
        sig = [f for f in fits if f["p_value"] < P_SIGNIFICANT and f["sse"] < sse0]
        if sig:
            winners = [sig[0]]
            al_after, sim_after = sig[0]["al"], sig[0]["sim_log"]
            best_sse = sig[0]["sse"]
            if len(sig) > 1:
                a, b = sig[0], sig[1]
                say(f"combining {a['name']} + {b['name']}")
                refit = b
                if a["effect"].target == "sensor" and b["effect"].target == "sensor":
                    comb = {"theta": b["theta"], "sensor": b["sensor"]}
                    al_c, sse_c, sim_c = evaluate(base, {}, a["sensor"] | b["sensor"], base.sim_log)
                elif b["effect"].target == "sensor":
                    comb = fit_effect(base, b["effect"], b["theta"], car_fixed=a["car"])
                    al_c, sse_c, sim_c = comb["al"], comb["sse"], comb["sim_log"]
                elif a["effect"].target == "sensor":
                    refit = a
                    comb = fit_effect(base, a["effect"], a["theta"], car_fixed=b["car"])
                    al_c, sse_c, sim_c = comb["al"], comb["sse"], comb["sim_log"]
                else:
                    comb = fit_effect(base, b["effect"], b["theta"], car_fixed=a["car"])
                    al_c, sse_c, sim_c = comb["al"], comb["sse"], comb["sim_log"]
                p_add = _f_test(best_sse, sse_c, b["k"], n_eff)
                if p_add < P_SIGNIFICANT and sse_c < best_sse:
                    refit["theta"] = dict(comb["theta"])
                    for w in (a, b):
                        w["sensor" if w["effect"].target == "sensor" else "car"] = dict(w["theta"])
                    winners = [a, b]
                    al_after, sim_after, best_sse = al_c, sim_c, sse_c
        for f in fits:
            e = f["effect"]
            result["causes"].append({
                "name": e.name, "target": e.target,
                "parameters": {p.key: {"value": f["theta"][p.key], "uncertainty": f["uncertainty"][p.key],
                                       "unit": p.unit, "nominal": p.nominal, "range": [p.lo, p.hi]}
                               for p in e.fitted},
                "acts_on": _where(base.al, f["al"]),
                "evidence": {"sse_before": sse0, "sse_after": f["sse"],
                             "sse_drop_pct": 100.0 * (1.0 - f["sse"] / sse0) if sse0 > 0 else 0.0,
                             "aic": f["aic"], "delta_aic": f["aic"] - aic0, "p_value": f["p_value"],
                             "significant": f in sig, "winner": any(f is w for w in winners),
                             "signature": e.signature,
                             "simulations": sum(1 for _ in f["history"]) if e.target == "car" else 0}})
        # winners first, then by AIC
        result["causes"].sort(key=lambda c: (not c["evidence"]["winner"], c["evidence"]["aic"]))
        if winners:
            disc_after = discrepancies(al_after, measured)
            sse_disc_before = _disc_sse(base.al, disc)
            sse_disc_after = _disc_sse(al_after, disc)
            explained = sse_disc_after <= (1.0 - EXPLAINED_FRACTION) * sse_disc_before
            result["verdict"] = "explained" if explained else "unexplained"
            result["remaining_discrepancies"] = disc_after
        else:
            result["verdict"] = "unexplained"
    before = channel_stats(base.al)
    after = channel_stats(al_after)
    result["rms_before"] = {c: v["rms"] for c, v in before.items()}
    result["rms_after"] = {c: after[c]["rms"] for c in before if c in after}
    result["gain_pct"] = {c: (100.0 * (1.0 - result["rms_after"][c] / result["rms_before"][c])
                              if result["rms_before"][c] > 0 else 0.0) for c in result["rms_after"]}
    sensor_w = {}
    car_w = {}
    for w in winners:
        (sensor_w if w["effect"].target == "sensor" else car_w).update(w["theta"])
    h_before = headline(measured, base.model)
    h_after = headline(measured, export_model(base, sim_after, sensor_w))
    result["distance_error_before_m"] = h_before["distance_error_m"]
    result["distance_error_after_m"] = h_after["distance_error_m"]
    result["winners"] = [w["name"] for w in winners]
    result["extended_overrides"] = {"car": car_w, "sensor": sensor_w}
    result["simulations"] = len(base.evaluations)
    result["simulation_wall_s"] = float(sum(e["wall_s"] for e in base.evaluations))
    if out_dir is not None:
        _write_outputs(result, base, al_after, Path(out_dir), ov)
    return result


def _disc_sse(al: pd.DataFrame, disc: list[dict]) -> float:
    s = al["s_m"].to_numpy()
    tot = 0.0
    for d in disc:
        c = d["channel"]
        m = (s >= d["s_start_m"]) & (s <= d["s_end_m"])
        r = (al[f"meas_{c}"].to_numpy()[m] - al[f"model_{c}"].to_numpy()[m]) / TOLERANCE[c]
        tot += float(np.sum(r * r))
    return tot


def _write_outputs(result: dict, base: Baseline, al_after, out: Path, ov: dict) -> None:
    import yaml

    from .car import load_car
    from .config import to_dict
    from .effects import key_exists

    out.mkdir(parents=True, exist_ok=True)
    car_ov = dict(ov)
    car_ov.update(result["extended_overrides"]["car"])
    note = ""
    if "environment.elevation_scale" in car_ov and not key_exists("environment.elevation_scale"):
        scale = car_ov.pop("environment.elevation_scale")
        note = (f"# environment.elevation_scale = {scale:.3f}: the car model has no such key yet; "
                f"simulate with the track's elevation (omit --no-elevation)\n")
    car = load_car(base.car, car_ov)
    path = out / "extended_car.yaml"
    header = (f"# Extended model from lmp2drake diagnose (winners: {', '.join(result['winners']) or 'none'})\n"
              f"# overrides on {base.car}: {json.dumps(result['extended_overrides'])}\n" + note)
    path.write_text(header + yaml.safe_dump(to_dict(car), sort_keys=False))
    result["extended_model"] = str(path)
    if result["extended_overrides"]["sensor"]:
        lp = out / "extended_logger.yaml"
        lp.write_text("# sensor corrections for lmp2drake log export --set\n" +
                      yaml.safe_dump({"sensor": result["extended_overrides"]["sensor"]}))
        result["extended_logger"] = str(lp)
    plots = plot_overlays(base.al, out / "plots", labels=("measured", "baseline"),
                          extra=al_after if result["winners"] else None,
                          extra_label="extended")
    result["plots"] = [str(p) for p in plots]
    from .cli import _jsonable

    (out / "diagnosis.json").write_text(json.dumps(_jsonable(result), indent=2) + "\n")
    (out / "report.md").write_text(report_md(result, out))


def report_md(r: dict, out: Path) -> str:
    lines = [f"# Diagnosis: {r['verdict']}", "", f"Mode: {r['mode']} ({r['mode_note']}).", ""]
    if r["discrepancies"]:
        lines += ["## Significant discrepancies", "", "| channel | s start (m) | s end (m) | size (SI) | threshold |",
                  "|---|---|---|---|---|"]
        lines += [f"| {d['channel']} | {d['s_start_m']:.0f} | {d['s_end_m']:.0f} | {d['size']:+.3f} | "
                  f"{d['threshold']:.3f} |" for d in r["discrepancies"]]
        lines.append("")
    if r["causes"]:
        lines += ["## Causes (ranked)", "", "| cause | parameters | SSE drop | dAIC | p | winner |",
                  "|---|---|---|---|---|---|"]
        for c in r["causes"]:
            ps = ", ".join(f"{k} = {v['value']:.4g} +- {v['uncertainty']:.2g} {v['unit']}"
                           for k, v in c["parameters"].items())
            ev = c["evidence"]
            lines.append(f"| {c['name']} | {ps} | {ev['sse_drop_pct']:.0f} % | {ev['delta_aic']:.1f} | "
                         f"{ev['p_value']:.2g} | {'yes' if ev['winner'] else ''} |")
        lines.append("")
    if r["unavailable_causes"]:
        lines += ["Causes not tried (keys not in the model yet): " +
                  ", ".join(f"{u['name']} ({', '.join(u['missing_keys'])})" for u in r["unavailable_causes"]), ""]
    lines += ["## RMS error per channel", "", "| channel | before | after | gain |", "|---|---|---|---|"]
    for c, b in r["rms_before"].items():
        lines.append(f"| {c} | {b:.4g} | {r['rms_after'].get(c, float('nan')):.4g} | "
                     f"{r['gain_pct'].get(c, float('nan')):.0f} % |")
    lines += ["", f"Distance in the measured time: error {r['distance_error_before_m']:+.1f} m before, "
                  f"{r['distance_error_after_m']:+.1f} m after.", ""]
    for p in r.get("plots", []):
        lines.append(f"![{Path(p).stem}]({Path(p).relative_to(out)})")
    for n in r["notes"]:
        lines.append(f"- note: {n}")
    return "\n".join(lines) + "\n"
