"""Diagnosis stage 1: the baseline, its aligned residuals and the discrepancies.

The baseline car is simulated for the measured duration and passed through the logger model
(no noise), so both logs are "logged" the same way; they are aligned by odometer distance.
Each residual channel is smoothed over :data:`SMOOTH_M` and flagged where it exceeds the
larger of the model tolerance :data:`TOLERANCE` and 3 sigma of the measurement noise.
:func:`evaluate` gives the aligned residual of the model with any car and sensor overrides
(simulations cached per set of car overrides). Units: SI; distances along the odometer (m).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np
import pandas as pd

from lmp2drake.analysis.correlate import align, model_lap, noise_sigma
from lmp2drake.analysis.logger_model import export_log, logger_params
from lmp2drake.core.units import GRAVITY

# A (docs/assumptions.d/diagnosis.md): model tolerance per channel (what the nuisances of a
# real car - +-0.5 % mass, +-1 % Cd, driver scatter - may leave) and the objective weights.
# Steering (at the wheel): 1 deg, ten times the string pot's noise (a clean lap leaves
# about a third of it after smoothing).
TOLERANCE = {"speed_mps": 0.25, "ax_mps2": 0.06 * GRAVITY, "ay_mps2": 0.06 * GRAVITY,
             "steering_wheel_angle_rad": math.radians(1.0)}
# A: a whole-lap offset (mean residual) larger than this is a discrepancy on its own
BIAS_TOLERANCE = {"ax_mps2": 0.015 * GRAVITY, "ay_mps2": 0.015 * GRAVITY}
OBJECTIVE = ("speed_mps", "ax_mps2", "ay_mps2", "steering_wheel_angle_rad")
# Channels that separate parameters the objective channels trade off (effects.SEPARATING_CHANNELS),
# in the objective only when the measured log has all of them. A: 10 bar (10 % of a full
# command; a brake onset shifted by 2 m at 50 m/s leaves more than that for a sample).
PRESSURES = ("brake_pressure_front_Pa", "brake_pressure_rear_Pa")
SEPARATING_TOLERANCE = {"brake_pressure_front_Pa": 10.0e5, "brake_pressure_rear_Pa": 10.0e5}
SMOOTH_M = 30.0
CORRELATION_M = 20.0
MIN_RUN_M = 10.0
MERGE_GAP_M = 20.0
MAX_FITTED = 4              # causes fitted in the first step of the forward selection
MAX_FITTED_LATER = 4        # ... and in each later step (after re-screening)
MAX_CAUSES = 3              # winners at most
FIT_ITERATIONS = 3          # Jacobians (k + 1 simulations or more each) per fit, at most
FIT_TOL = 2e-3              # stop when the step is below this fraction of the range
FIT_STEP = 0.03             # forward-difference step of the fit's Jacobian (fraction of the range)
P_SIGNIFICANT = 1e-3
EXPLAINED_FRACTION = 0.5
WORSE_FRACTION = 0.1         # A: a channel's model-part RMS may rise by this share of its tolerance (or its noise)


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
    cache: dict = field(default_factory=dict)
    pool: object = None     # a .parallel.SimPool, or None: every lap in this process
    # capability features (.capability) of the measured log and of the forward selection's
    # current held lap, computed once each: "measured" -> features, "held" -> (key, features,
    # the held lap's log, kept so that the key's id cannot be reused while the entry lives)
    features: dict = field(default_factory=dict)


def simulate_baseline(measured: pd.DataFrame, car: str, track, overrides: dict,
                      progress=None) -> Baseline:
    """The baseline: ``car`` simulated for the measured duration (+1 s), exported through the
    logger model without noise and aligned with ``measured`` by odometer distance."""
    say = progress or (lambda msg: None)
    duration = float(measured["time_s"].iloc[-1] - measured["time_s"].iloc[0]) + 1.0
    rate = float(measured.attrs.get("rate_hz") or 20.0)
    say("baseline simulation")
    res = model_lap(car=car, track=track, overrides=overrides, duration_s=duration)
    base = Baseline(measured, car, track, overrides, duration, rate, res.log, None, None)
    base.model = export_model(base, res.log, {})
    base.al = align_model(measured, base.model)
    base.evaluations.append({"overrides": {}, "status": res.status, "wall_s": res.wall_s})
    base.cache[_key({})] = res.log
    return base


def flag_runs(flag: np.ndarray, step_m: float, merge_m: float) -> list[list[int]]:
    """Index runs ``[a, b]`` (inclusive) of a boolean array sampled every ``step_m`` (m) where
    it is True, runs whose gap (m) is under ``merge_m`` merged into one."""
    f = np.concatenate(([False], np.asarray(flag, bool), [False]))
    d = np.diff(f.astype(np.int8))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    merged: list[list[int]] = []
    for a, b in zip(starts.tolist(), ends.tolist()):
        if merged and (a - merged[-1][1]) * step_m < merge_m:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    return merged


def smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return x
    k = np.ones(n) / n
    return np.convolve(np.pad(x, (n // 2, n - 1 - n // 2), mode="edge"), k, mode="valid")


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
        r = smooth(al[f"meas_{c}"].to_numpy() - al[f"model_{c}"].to_numpy(), n)
        sig = noise_sigma(measured[c].to_numpy()) if c in measured else 0.0
        thr = max(tol, 3.0 * sig / math.sqrt(m_samples))
        merged = flag_runs(np.abs(r) > thr, step, MERGE_GAP_M)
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


def objective_channels(al: pd.DataFrame) -> dict[str, float]:
    """The objective's channels on ``al`` and their tolerances (SI): :data:`OBJECTIVE`, and
    the brake line pressures front and rear when the measured log has both."""
    out = {c: TOLERANCE[c] for c in OBJECTIVE if f"meas_{c}" in al}
    if all(f"meas_{c}" in al for c in PRESSURES):
        out.update(SEPARATING_TOLERANCE)
    return out


def align_model(measured: pd.DataFrame, model: pd.DataFrame) -> pd.DataFrame:
    """:func:`lmp2drake.analysis.correlate.align` plus the brake line pressures when both
    logs have them (m, SI)."""
    al = align(measured, model)
    if len(al) and all(c in measured and c in model for c in PRESSURES):
        s = al["s_m"].to_numpy()
        for df, tag in ((measured, "meas"), (model, "model")):
            d = df["distance_m"].to_numpy(float) - float(df["distance_m"].iloc[0])
            dd, idx = np.unique(d, return_index=True)
            for c in PRESSURES:
                al[f"{tag}_{c}"] = np.interp(s, dd, df[c].to_numpy(float)[idx])
    return al


def objective(al: pd.DataFrame) -> tuple[float, int]:
    """(normalised SSE over the objective channels, effective sample count)."""
    sse = 0.0
    n = 0
    for c, tol in objective_channels(al).items():
        if f"meas_{c}" in al:
            r = (al[f"meas_{c}"].to_numpy() - al[f"model_{c}"].to_numpy()) / tol
            sse += float(np.sum(r * r))
            n += len(r)
    step = float(al["s_m"].iloc[1] - al["s_m"].iloc[0]) if len(al) > 1 else 1.0
    return sse, max(int(n * step / CORRELATION_M), 2)


def _logger(sensor_ov: Mapping[str, float]):
    return logger_params(dict(sensor_ov))


def export_model(base: Baseline, sim_log: pd.DataFrame, sensor_ov: Mapping[str, float]) -> pd.DataFrame:
    return export_log(sim_log, rate_hz=base.rate_hz, noise=False, params=_logger(sensor_ov))


def _on_grid(base: Baseline, al: pd.DataFrame, series) -> np.ndarray:
    """``series(al, channel)`` (SI) of each objective channel divided by its tolerance and
    interpolated onto the baseline's distance grid, concatenated in the objective's order
    (a frame that ends short holds its last value)."""
    s0 = base.al["s_m"].to_numpy()
    s = al["s_m"].to_numpy()
    parts = [np.interp(s0, s, series(al, c) / tol)
             for c, tol in objective_channels(base.al).items()
             if f"meas_{c}" in al and f"meas_{c}" in base.al]
    return np.concatenate(parts) if parts else np.zeros(0)


def residual(base: Baseline, al: pd.DataFrame) -> np.ndarray:
    """Tolerance-normalised residual (measured - model) of the objective channels on the
    baseline's distance grid (a model that ends short holds its last residual)."""
    return _on_grid(base, al, lambda a, c: a[f"meas_{c}"].to_numpy() - a[f"model_{c}"].to_numpy())


def model_difference(base: Baseline, al_a: pd.DataFrame, al_b: pd.DataFrame) -> np.ndarray:
    """Tolerance-normalised difference (model a - model b) of two aligned frames' model
    channels on the baseline's distance grid, in :func:`residual`'s layout: what one model
    change does to the lap, measured like the objective (``r_b - r_a``)."""
    return residual(base, al_b) - residual(base, al_a)


# A (docs/assumptions.d/diagnosis.md): the length of the blocks a step's SSE drop is
# reported in (a 25 s lap is 5-6 of them; a corner and its exit fit in one)
BLOCK_M = 200.0


def drop_by_block(base: Baseline, al_ref: pd.DataFrame, al_fit: pd.DataFrame,
                  block_m: float = BLOCK_M) -> list[dict]:
    """Where a fit lowered the objective against its reference: per block of ``block_m`` of
    the baseline's distance grid, the SSE (tolerance-normalised, all objective channels) of
    the reference and of the fit. ``[{"s_start_m", "s_end_m", "n" (grid samples), "sse_ref",
    "sse_fit"}]``."""
    r0, r1 = residual(base, al_ref), residual(base, al_fit)
    n = len(base.al)
    if n == 0 or len(r0) != len(r1) or len(r0) % n:
        return []
    e0 = (r0 ** 2).reshape(-1, n).sum(axis=0)
    e1 = (r1 ** 2).reshape(-1, n).sum(axis=0)
    s = base.al["s_m"].to_numpy(float)
    idx = np.floor((s - s[0]) / block_m).astype(int)
    out = []
    for b in range(int(idx.max()) + 1):
        m = idx == b
        if m.any():
            out.append({"s_start_m": float(s[m][0]), "s_end_m": float(s[m][-1]), "n": int(m.sum()),
                        "sse_ref": float(e0[m].sum()), "sse_fit": float(e1[m].sum())})
    return out


def _key(car_ov: Mapping[str, float]) -> tuple:
    return tuple(sorted((k, round(float(v), 9)) for k, v in car_ov.items()))


def prefetch(base: Baseline, car_ovs) -> int:
    """Simulate the sets of car overrides ``car_ovs`` not yet cached, at once on the
    baseline's worker pool (:mod:`.parallel`), into the cache :func:`evaluate` reads. Without
    a pool, or with fewer than two to run, nothing happens (``evaluate`` runs them in turn).
    A lap that raised in a worker is left out (``evaluate`` runs it again and raises). The
    evaluations are recorded in the order given, as ``evaluate`` would record them.
    Returns the number simulated."""
    if base.pool is None:
        return 0
    todo = {}
    for ov in car_ovs:
        k = _key(ov)
        if k not in base.cache and k not in todo:
            todo[k] = dict(ov)
    if len(todo) < 2:
        return 0
    runs = [dict(base.overrides) | ov for ov in todo.values()]
    done = 0
    for (k, ov), res in zip(todo.items(), base.pool.laps(base.car, runs, base.duration_s)):
        if isinstance(res, Exception):
            continue
        log, status, wall = res
        base.evaluations.append({"overrides": ov, "status": status, "wall_s": wall})
        base.cache[k] = log
        done += 1
    return done


def evaluate(base: Baseline, car_ov: Mapping[str, float], sensor_ov: Mapping[str, float],
             sim_log: pd.DataFrame | None = None):
    """(aligned frame, sse, sim_log) of the model with these overrides (simulates if needed;
    simulations are cached per set of car overrides)."""
    if sim_log is None:
        k = _key(car_ov)
        if k not in base.cache:
            ov = dict(base.overrides)
            ov.update(car_ov)
            res = model_lap(car=base.car, track=base.track, overrides=ov, duration_s=base.duration_s)
            base.evaluations.append({"overrides": dict(car_ov), "status": res.status,
                                     "wall_s": res.wall_s})
            base.cache[k] = res.log
        sim_log = base.cache[k]
    model = export_model(base, sim_log, sensor_ov)
    al = align_model(base.measured, model)
    r = residual(base, al)
    return al, float(r @ r), sim_log


def discrepancy_sse(al: pd.DataFrame, disc: list[dict]) -> float:
    s = al["s_m"].to_numpy()
    tot = 0.0
    for d in disc:
        c = d["channel"]
        m = (s >= d["s_start_m"]) & (s <= d["s_end_m"])
        r = (al[f"meas_{c}"].to_numpy()[m] - al[f"model_{c}"].to_numpy()[m]) / TOLERANCE[c]
        tot += float(np.sum(r * r))
    return tot


def where_gained(al_before: pd.DataFrame, al_after: pd.DataFrame) -> list[dict]:
    """Stretches where the fit reduced the smoothed speed residual the most."""
    s = al_before["s_m"].to_numpy()
    n = min(len(s), len(al_after))
    step = float(s[1] - s[0])
    k = max(int(round(SMOOTH_M / step)), 1)
    rb = smooth(np.abs(al_before["meas_speed_mps"] - al_before["model_speed_mps"]).to_numpy()[:n], k)
    ra = smooth(np.abs(al_after["meas_speed_mps"] - al_after["model_speed_mps"]).to_numpy()[:n], k)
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


def lateral_signature(al: pd.DataFrame, track) -> dict:
    """Mean steering (rad) and ay (m/s^2) residual (measured - model) in left-hand corners,
    right-hand corners and on the straights: a lateral tyre bias shows as opposite signs in
    left and right corners and an offset on the straights (``tyre_asymmetry``)."""
    s = al["s_m"].to_numpy()
    k = np.interp(s % track.length, track.s, track.curvature)
    zones = {"left": k > 0.005, "right": k < -0.005, "straight": np.abs(k) < 0.002}
    out = {}
    for c in ("steering_wheel_angle_rad", "ay_mps2"):
        if f"meas_{c}" not in al:
            continue
        r = al[f"meas_{c}"].to_numpy() - al[f"model_{c}"].to_numpy()
        out[c] = {z: (float(np.mean(r[m])) if m.any() else math.nan) for z, m in zones.items()}
    return out


# A (docs/assumptions.d/diagnosis.md): structure left in a residual counts when its size
# (beyond the logger noise, on 20 m block means) reaches this fraction of the channel's
# tolerance; a segment is "localised" when its RMS is LOCAL_RATIO times the rest's.
STRUCTURE_FRACTION = 1.0
LOCAL_RATIO = 3.0
LJUNG_BOX_LAGS = 10


def segments(track, s_end: float) -> list[tuple[str, float, float]]:
    """(name, start, end) in odometer metres over [0, s_end]: the track's corners ("turn N",
    radius < 150 m, :meth:`Track.corners`) and the straights between them ("straight
    before turn N"), lap after lap."""
    corners = track.corners()
    if not corners:
        return [("lap", 0.0, s_end)]
    out = []
    lap0 = 0.0
    while lap0 < s_end:
        prev = 0.0
        for c in corners:
            a, b = c["start_s_m"], c["end_s_m"]
            if b < a:           # a corner through the start line
                b += track.length
            if a > prev:
                out.append((f"straight before turn {c['turn']}", lap0 + prev, lap0 + a))
            out.append((f"turn {c['turn']}", lap0 + a, lap0 + b))
            prev = b
        if prev < track.length:
            out.append(("straight before turn 1", lap0 + prev, lap0 + track.length))
        lap0 += track.length
    return [(n, a, min(b, s_end)) for n, a, b in out if a < s_end]


def _blocks(x: np.ndarray, m: int) -> np.ndarray:
    nb = len(x) // m
    return x[:nb * m].reshape(nb, m).mean(axis=1) if nb else np.zeros(0)


def _ljung_box(x: np.ndarray, lags: int) -> float:
    """p-value of the Ljung-Box test of no autocorrelation up to ``lags`` in ``x``."""
    from scipy.stats import chi2

    n = len(x)
    h = min(lags, n // 4)
    if h < 1:
        return 1.0
    y = x - x.mean()
    d = float(y @ y)
    if d <= 0:
        return 1.0
    q = sum((float(y[:-k] @ y[k:]) / d) ** 2 / (n - k) for k in range(1, h + 1)) * n * (n + 2)
    return float(chi2.sf(q, h))


def residual_structure(al: pd.DataFrame, track, noise: Mapping[str, float]) -> dict:
    """Structure left in the residual (measured - model, SI) of each objective channel, on
    block means over :data:`CORRELATION_M` (the residual's correlation length; the block
    mean's noise is the logger noise over sqrt(block samples)):

    - ``autocorrelation``: Ljung-Box p < :data:`P_SIGNIFICANT` and the block-mean RMS beyond
      the noise above :data:`STRUCTURE_FRACTION` of the tolerance;
    - ``localised``: segments (:func:`segments`) whose RMS is over :data:`LOCAL_RATIO` times
      the rest's and above the same size;
    - ``left_right`` (steering, ay): the mean residual in left- and right-hand corners of
      opposite sign, each above half that size;
    - ``speed``: a regression of the residual on speed significant at P_SIGNIFICANT whose
      change over the speed range exceeds that size.

    Returns per channel the figures and ``flags`` (one dict per finding)."""
    from scipy.stats import t as tdist

    s = al["s_m"].to_numpy()
    step = float(s[1] - s[0]) if len(s) > 1 else 1.0
    m = max(int(round(CORRELATION_M / step)), 1)
    sb = _blocks(s, m)
    kb = np.interp(sb % track.length, track.s, track.curvature) if len(sb) else sb
    vb = _blocks(al["meas_speed_mps"].to_numpy(), m) if "meas_speed_mps" in al else None
    segs = segments(track, float(s[-1])) if len(s) else []
    out, flags = {}, []
    for c in OBJECTIVE:
        if f"meas_{c}" not in al:
            continue
        rb = _blocks(al[f"meas_{c}"].to_numpy() - al[f"model_{c}"].to_numpy(), m)
        if len(rb) < 8:
            continue
        tol = TOLERANCE[c]
        size = STRUCTURE_FRACTION * tol
        sig_b = float(noise.get(c, 0.0)) / math.sqrt(m)
        amp = math.sqrt(max(float(np.mean(rb * rb)) - sig_b ** 2, 0.0))
        p_lb = _ljung_box(rb, LJUNG_BOX_LAGS)
        ch = {"block_rms_beyond_noise": amp, "ljung_box_p": p_lb, "size_threshold": size}
        if p_lb < P_SIGNIFICANT and amp > size:
            flags.append({"kind": "autocorrelation", "channel": c, "rms": amp})
        loc = []
        for name, a, b in segs:
            inside = (sb >= a) & (sb < b)
            if inside.sum() < 1 or (~inside).sum() < 2:
                continue
            r_in = math.sqrt(max(float(np.mean(rb[inside] ** 2)) - sig_b ** 2, 0.0))
            r_out = math.sqrt(max(float(np.mean(rb[~inside] ** 2)) - sig_b ** 2, 0.0))
            if r_in > size and r_in > LOCAL_RATIO * r_out:
                loc.append({"segment": name, "s_start_m": a, "s_end_m": b, "rms": r_in,
                            "rms_rest": r_out})
        if loc:
            flags.append({"kind": "localised", "channel": c, "segments": loc})
        ch["localised"] = loc
        if c in ("steering_wheel_angle_rad", "ay_mps2"):
            left, right = rb[kb > 0.005], rb[kb < -0.005]
            if len(left) >= 2 and len(right) >= 2:
                ml, mr = float(left.mean()), float(right.mean())
                ch["left_right_mean"] = [ml, mr]
                if ml * mr < 0 and min(abs(ml), abs(mr)) > 0.5 * size:
                    flags.append({"kind": "left_right", "channel": c, "left": ml, "right": mr})
        if vb is not None and np.ptp(vb) > 1.0:
            X = np.column_stack([np.ones_like(vb), vb])
            coef, res, *_ = np.linalg.lstsq(X, rb, rcond=None)
            dof = max(len(rb) - 2, 1)
            s2 = float(np.sum((rb - X @ coef) ** 2)) / dof
            se = math.sqrt(s2 / max(float(np.sum((vb - vb.mean()) ** 2)), 1e-12))
            p_v = float(2 * tdist.sf(abs(coef[1]) / max(se, 1e-12), dof))
            change = abs(float(coef[1])) * float(np.ptp(vb))
            ch["speed_slope_per_mps"] = float(coef[1])
            ch["speed_p"] = p_v
            if p_v < P_SIGNIFICANT and change > size:
                flags.append({"kind": "speed", "channel": c, "slope_per_mps": float(coef[1]),
                              "change_over_range": change})
        out[c] = ch
    return {"channels": out, "flags": flags, "signatures": resembles(flags)}


def resembles(flags: list[dict]) -> list[str]:
    """The physical signatures the structure in ``flags`` resembles (words for the report)."""
    kinds = {f["kind"] for f in flags}
    out = []
    if "left_right" in kinds:
        out.append("a left/right difference: a lateral tyre bias or set-up pull")
    loc = [s["segment"] for f in flags if f["kind"] == "localised" for s in f["segments"]]
    if loc and all(n.startswith("turn") for n in loc):
        out.append("corners only: a front/rear balance change or tyre load sensitivity")
    elif loc and all(n.startswith("straight") for n in loc):
        out.append("straights only: drag, power or wind")
    if "speed" in kinds:
        out.append("a speed dependence: aero (downforce, drag) or tyre load sensitivity")
    if "autocorrelation" in kinds and not out:
        out.append("a smooth model error along the lap, not localised")
    return out
