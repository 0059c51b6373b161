"""Driver-aware comparison (issue 14 item 3): what the car can do against what the driver chose.

From one log (measured, or a simulated one after the logger model; either on the diagnosis's
2 m distance grid or raw, it is resampled here) :func:`capability_features` computes

* **the driver's use of the car** (a driver can choose these): the g-g-V envelope of the lap
  (peak combined acceleration per speed bin), apex speed against corner radius, peak braking
  against speed, and per corner the brake point, the throttle pick-up and the fraction of the
  envelope used;
* **the car's response** (a driver cannot fake these; each is a relation between a control and
  the car's answer at matched conditions):

  - *steering*: the steering-wheel angle needed for an ay at a speed. In steady cornering the
    road-wheel angle is ``delta = L ay / v^2 + K ay`` (L wheelbase, m; K understeer gradient,
    rad per m/s^2); the steering excess ``delta_sw / ratio - L ay / v^2`` against |ay| gives K
    from its slope, and a grip loss raises it near the limit, where the tyres saturate; a
    cautious driver who stays further from the limit does not;
  - *braking*: ax against the front brake pressure at a speed (ax = c0 + c1 v^2 - b p);
  - *drive*: ax against the throttle at a speed, per gear.

:func:`compare_capability` holds the measured car's responses against the baseline's at the
measured conditions (inside the baseline's range of each regressor), with a significance per
response (residuals correlated over ``CORRELATION_M``, as the diagnosis's objective), and the
driver's choices as differences per corner, with the time lost per corner from the speed traces.
:func:`driver_verdict` turns that into the ``driver`` verdict. Frames: ISO vehicle axes (ax +
forward, ay + left, steering + left); distances along the odometer from the log's start (m);
all SI (steering in rad at the wheel, pressures in Pa).
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np
import pandas as pd

from lmp2drake.analysis.diagnose.residuals import TOLERANCE, flag_runs, smooth
from lmp2drake.analysis.diagnose.road import road_forbids
from lmp2drake.analysis.logger_model import BRAKE_FULL_PRESSURE_PA
from lmp2drake.core.units import GRAVITY

GRID_M = 2.0                # the diagnosis's distance grid (correlate.ALIGN_STEP_M)
SPEED_BIN_MPS = 5.0
AY_BIN_MPS2 = 2.0
# A (docs/assumptions.d/diagnosis.md): a corner is where the track's |curvature| exceeds
# 1/150 m^-1 over at least 10 m (Zwartkops: turn 1, the hairpin, ...); corners closer than
# 20 m are one corner.
CORNER_CURVATURE = 1.0 / 150.0
CORNER_MIN_M = 10.0
CORNER_MERGE_M = 20.0
# A: braking starts where ax < -0.2 g (the brake point); the throttle is picked up where it
# passes 20 %; steady cornering: |ay| > 3 m/s^2 and |d ay / dt| < 8 m/s^3.
BRAKE_AX_MPS2 = -0.2 * GRAVITY
THROTTLE_PICKUP = 0.2
STEADY_AY_MPS2 = 3.0
STEADY_JERK_MPS3 = 8.0
BRAKE_MIN_PA = 10e5         # A: braking samples: front pressure above 10 bar, throttle < 5 %
DRIVE_MIN_THROTTLE = 0.2
DRIVE_MIN_SPEED_MPS = 30.0  # A: above 108 km/h the drive is power-limited (no TC cut)
SHIFT_GUARD_M = 12.0        # A: samples within 12 m of a gear change are left out
TRIM = 0.05                 # A: the differences' 5 % tails on each side are left out
CORRELATION_M = 20.0        # as residuals.CORRELATION_M: residuals correlated over 20 m
# A: a car response differs when its mean difference exceeds Z_SIGNIFICANT standard errors
# and a physical floor (steering 0.25 deg at the road wheel in the corners, 0.05 deg on the
# straights; ax 0.01 g).
Z_SIGNIFICANT = 4.0
FLOOR = {"steering": math.radians(0.25), "straight": math.radians(0.05),
         "braking": 0.01 * GRAVITY, "drive": 0.01 * GRAVITY}
STRAIGHT_AY_MPS2 = 1.0      # A: straight-line samples: |ay| < 1 m/s^2 above 20 m/s
STRAIGHT_MIN_SPEED_MPS = 20.0
# A: the driver's choices differ when the envelope used is 1.5 % lower (or higher) or a
# brake point moves by 5 m on average.
USAGE_DIFF = 0.015
BRAKE_POINT_DIFF_M = 5.0
# A: ... or the apex speeds by more than the speed channel's model tolerance on average
# (residuals.TOLERANCE, 0.25 m/s): the cautious driver (corners at 94/95 % instead of
# 97 %) changes the corners' peak acceleration by 1.2 % and the brake points by 3 m, but the
# apex speeds by 0.68 and 0.29 m/s (docs/diagnosis.md)
APEX_SPEED_DIFF_MPS = TOLERANCE["speed_mps"]
# which car response each catalogue car cause must change (sensor causes are the logger's)
# (steering: left- and right-hand corners apart, a lateral bias has opposite signs in them)
RESPONSES = ("steering_left", "steering_right", "steering_straight", "braking", "drive")
_ST = ("steering_left", "steering_right", "steering_straight")
RESPONSES_OF_CAUSE = {
    "tyre_grip": _ST + ("braking", "drive"), "tyre_asymmetry": _ST,
    "downforce": _ST + ("braking",), "tyre_longitudinal": ("braking", "drive"),
    "drag": ("drive", "braking"), "engine_power": ("drive",), "brakes": ("braking",),
    "mass": ("drive", "braking"), "wind": ("drive", "braking"),
    "track_grade": ("drive", "braking"), "tyre_balance": _ST}


# ---- resampling and corners -------------------------------------------------------------

def on_grid(log: pd.DataFrame, step_m: float = GRID_M, prefix: str = "meas_") -> pd.DataFrame:
    """``log`` on a distance grid (m from its first sample): the ``<prefix><c>`` columns of an
    aligned frame (``meas_`` or ``model_``, the diagnosis's grid) are taken as they are, a raw
    log (``distance_m``) is interpolated. Returns columns ``s_m`` and the channels without
    prefix."""
    if "s_m" in log and any(c.startswith(prefix) for c in log.columns):
        out = {"s_m": log["s_m"].to_numpy(float)}
        for c in log.columns:
            if c.startswith(prefix):
                out[c[len(prefix):]] = log[c].to_numpy(float)
        return pd.DataFrame(out)
    d = log["distance_m"].to_numpy(float) - float(log["distance_m"].iloc[0])
    dd, idx = np.unique(d, return_index=True)
    s = np.arange(0.0, dd[-1], step_m)
    out = {"s_m": s}
    for c in log.columns:
        if c == "distance_m":
            continue
        x = log[c].to_numpy()
        if np.issubdtype(x.dtype, np.number):
            out[c] = np.interp(s, dd, x.astype(float)[idx])
    return pd.DataFrame(out)


def corners(track, s_max: float) -> list[dict]:
    """Corners of ``track`` up to ``s_max`` (m of odometer from the start line): stretches with
    |curvature| > :data:`CORNER_CURVATURE`; ``radius_m`` is the tightest radius in it,
    ``direction`` ``left`` (+ curvature) or ``right``. Named T1, T2, ... in order."""
    s = np.arange(0.0, s_max, GRID_M)
    k = np.interp(s % track.length, track.s, track.curvature)
    runs = flag_runs(np.abs(k) > CORNER_CURVATURE, GRID_M, CORNER_MERGE_M)
    out = []
    for a, b in runs:
        if (b - a + 1) * GRID_M < CORNER_MIN_M:
            continue
        kk = k[a:b + 1]
        m = int(np.argmax(np.abs(kk)))
        out.append({"name": f"T{len(out) + 1}", "s_start_m": float(s[a]), "s_end_m": float(s[b]),
                    "radius_m": float(1.0 / abs(kk[m])),
                    "direction": "left" if kk[m] > 0 else "right"})
    return out


def _bins(v: np.ndarray, width: float) -> np.ndarray:
    return np.floor(v / width).astype(int)


# ---- features of one log ----------------------------------------------------------------

def capability_features(log: pd.DataFrame, track, *, wheelbase_m: float,
                        steering_ratio: float, prefix: str = "meas_") -> dict:
    """The capability and the driver's choices in one log (see the module docstring).

    ``log``: an aligned frame (``meas_*`` on ``s_m``) or a raw log with ``distance_m``,
    ``speed_mps``, ``ax_mps2``, ``ay_mps2`` and, when logged, ``steering_wheel_angle_rad``,
    ``throttle`` (0..1), ``brake_pressure_front_Pa``, ``gear``, ``time_s``. ``wheelbase_m``
    (m) and ``steering_ratio`` (steering wheel : road wheel) turn the steering into the
    understeer relation. Speeds m/s, accelerations m/s^2, distances m, angles rad."""
    g = on_grid(log, prefix=prefix)
    s = g["s_m"].to_numpy()
    v = np.maximum(g["speed_mps"].to_numpy(), 1.0)
    ax, ay = g["ax_mps2"].to_numpy(), g["ay_mps2"].to_numpy()
    n5 = max(int(round(10.0 / GRID_M)), 1)            # 10 m smoothing for the peaks
    a_comb = smooth(np.hypot(ax, ay), n5)
    vb = _bins(v, SPEED_BIN_MPS)
    env = {int(b): float(a_comb[vb == b].max()) for b in np.unique(vb)}
    ax_s = smooth(ax, n5)
    brk = {int(b): float(-ax_s[vb == b].min()) for b in np.unique(vb) if (ax_s[vb == b] < 0).any()}
    feats = {"s_max_m": float(s[-1]) if len(s) else 0.0,
             "envelope": {"speed_bin_mps": SPEED_BIN_MPS,
                          "peak_combined_mps2": {str(k): val for k, val in sorted(env.items())}},
             "peak_braking": {str(k): val for k, val in sorted(brk.items())},
             "corners": _corner_features(g, track, env, vb, a_comb)}
    feats["apex_speed_vs_radius"] = [{"corner": c["name"], "radius_m": c["radius_m"],
                                      "apex_speed_mps": c["apex_speed_mps"]}
                                     for c in feats["corners"]]
    feats["steering"] = (understeer(g, wheelbase_m, steering_ratio)
                         if "steering_wheel_angle_rad" in g else None)
    feats["_grid"] = g
    feats["_params"] = {"wheelbase_m": wheelbase_m, "steering_ratio": steering_ratio}
    return feats


def _corner_features(g, track, env, vb, a_comb) -> list[dict]:
    s = g["s_m"].to_numpy()
    v = g["speed_mps"].to_numpy()
    ax = smooth(g["ax_mps2"].to_numpy(), 3)
    thr = g["throttle"].to_numpy() if "throttle" in g else None
    out = []
    cs = corners(track, s[-1] if len(s) else 0.0)
    for i, c in enumerate(cs):
        m = (s >= c["s_start_m"]) & (s <= c["s_end_m"])
        if not m.any():
            continue
        idx = np.flatnonzero(m)
        ia = int(idx[np.argmin(v[m])])
        prev_end = cs[i - 1]["s_end_m"] if i else 0.0
        # brake point: the start of the braking run (ax < BRAKE_AX) that reaches the apex
        bp = None
        j = ia
        while j > 0 and s[j] > prev_end and ax[j] >= BRAKE_AX_MPS2:
            j -= 1
        if ax[j] < BRAKE_AX_MPS2:
            while j > 0 and s[j - 1] > prev_end and ax[j - 1] < BRAKE_AX_MPS2:
                j -= 1
            bp = float(s[j])
        pick = None
        if thr is not None:
            after = np.flatnonzero((s > s[ia]) & (thr > THROTTLE_PICKUP))
            nxt = cs[i + 1]["s_start_m"] if i + 1 < len(cs) else math.inf
            if after.size and s[after[0]] < nxt:
                pick = float(s[after[0]])
        used = [a_comb[k] / env[int(vb[k])] for k in idx if env.get(int(vb[k]), 0) > 0]
        out.append(dict(c, apex_s_m=float(s[ia]), apex_speed_mps=float(v[ia]),
                        brake_point_s_m=bp,
                        brake_point_before_corner_m=(c["s_start_m"] - bp) if bp is not None else None,
                        throttle_pickup_s_m=pick,
                        throttle_pickup_after_apex_m=(pick - float(s[ia])) if pick is not None else None,
                        peak_combined_mps2=float(a_comb[m].max()),
                        capability_used=float(max(used)) if used else None))
    return out


def steady_mask(g: pd.DataFrame) -> np.ndarray:
    """Quasi-steady cornering samples: |ay| > STEADY_AY, |d ay/dt| < STEADY_JERK."""
    s = g["s_m"].to_numpy()
    v = np.maximum(g["speed_mps"].to_numpy(), 1.0)
    ay = smooth(g["ay_mps2"].to_numpy(), 3)
    jerk = np.gradient(ay, s) * v if len(s) > 2 else np.zeros_like(ay)
    return (np.abs(ay) > STEADY_AY_MPS2) & (np.abs(jerk) < STEADY_JERK_MPS3)


def steer_excess(g: pd.DataFrame, wheelbase_m: float, steering_ratio: float) -> np.ndarray:
    """Road-wheel steering beyond the kinematic (Ackermann) angle, rad, signed with ay:
    ``sign(ay) (delta_sw / ratio - L ay / v^2)``; K |ay| in steady cornering."""
    v = np.maximum(g["speed_mps"].to_numpy(), 1.0)
    ay = g["ay_mps2"].to_numpy()
    d = g["steering_wheel_angle_rad"].to_numpy() / steering_ratio
    return np.sign(ay) * (d - wheelbase_m * ay / (v * v))


def understeer(g: pd.DataFrame, wheelbase_m: float, steering_ratio: float) -> dict:
    """The understeer gradient K (rad per m/s^2: the slope of the steering excess against |ay|
    in steady cornering, fitted through the origin below 60 % of the lap's peak |ay|) and the
    mean steering excess per |ay| bin (rad), with the sample counts."""
    m = steady_mask(g)
    ex = steer_excess(g, wheelbase_m, steering_ratio)[m]
    a = np.abs(g["ay_mps2"].to_numpy()[m])
    if a.size < 5:
        return {"K_rad_per_mps2": None, "excess_by_ay_rad": {}, "samples": int(a.size)}
    lin = a < 0.6 * a.max()
    K = float(np.sum(ex[lin] * a[lin]) / np.sum(a[lin] ** 2)) if lin.sum() >= 3 else None
    b = _bins(a, AY_BIN_MPS2)
    by = {str(int(k)): {"mean": float(ex[b == k].mean()), "n": int((b == k).sum())}
          for k in np.unique(b)}
    return {"K_rad_per_mps2": K, "excess_by_ay_rad": by, "ay_bin_mps2": AY_BIN_MPS2,
            "samples": int(a.size)}


# ---- car responses: measured against baseline at the measured conditions -------------------

def brake_pressure(g: pd.DataFrame):
    """Front brake pressure (Pa): the logged channel, else the brake command (0..1) times the
    logger model's full pressure; None when neither is logged."""
    if "brake_pressure_front_Pa" in g:
        return g["brake_pressure_front_Pa"].to_numpy(float)
    if "brake" in g:
        return g["brake"].to_numpy(float) * BRAKE_FULL_PRESSURE_PA
    return None


def _design(kind: str, g: pd.DataFrame, wheelbase_m: float, steering_ratio: float):
    """(mask, regressor matrix X, response y, range columns) of one car response."""
    v = g["speed_mps"].to_numpy()
    ax = g["ax_mps2"].to_numpy()
    if kind in ("steering_left", "steering_right"):
        if "steering_wheel_angle_rad" not in g:
            return None
        ay = g["ay_mps2"].to_numpy()
        m = steady_mask(g) & ((ay > 0) if kind == "steering_left" else (ay < 0))
        a = np.abs(g["ay_mps2"].to_numpy())
        y = steer_excess(g, wheelbase_m, steering_ratio)
        X = np.column_stack([a, a * a, a ** 3, a * v])
        return m, X, y, np.column_stack([a, v])
    if kind == "steering_straight":
        if "steering_wheel_angle_rad" not in g:
            return None
        m = ((np.abs(smooth(g["ay_mps2"].to_numpy(), 5)) < STRAIGHT_AY_MPS2)
             & (v > STRAIGHT_MIN_SPEED_MPS))
        y = g["steering_wheel_angle_rad"].to_numpy() / steering_ratio
        return m, np.ones((len(v), 1)), y, v[:, None]
    if kind == "braking":
        p = brake_pressure(g)
        if p is None:
            return None
        thr = g["throttle"].to_numpy() if "throttle" in g else np.zeros_like(p)
        m = (p > BRAKE_MIN_PA) & (thr < 0.05)
        pb = p / 1e6
        X = np.column_stack([np.ones_like(v), v * v, pb, pb * v])
        return m, X, ax, np.column_stack([pb, v])
    if kind == "drive":
        if "throttle" not in g or "gear" not in g:
            return None
        thr = g["throttle"].to_numpy()
        p = brake_pressure(g)
        p = 0 * v if p is None else p
        gear = np.round(g["gear"].to_numpy()).astype(int)
        # power-limited acceleration only: above DRIVE_MIN_SPEED the traction control and the
        # tyres do not limit the drive (docs/diagnosis.md)
        # and away from the gear shifts (the torque cut of a shift, +-SHIFT_GUARD_M)
        k = max(int(round(SHIFT_GUARD_M / GRID_M)), 1)
        shift = np.zeros(len(gear), bool)
        for i in np.flatnonzero(np.diff(gear) != 0):
            shift[max(i - k, 0):i + k + 2] = True
        m = (thr > DRIVE_MIN_THROTTLE) & (p < 2e5) & (v > DRIVE_MIN_SPEED_MPS) & ~shift
        return m, None, ax, np.column_stack([thr, v, gear])
    raise ValueError(kind)


def compare_response(kind: str, meas: pd.DataFrame, base: pd.DataFrame, wheelbase_m: float,
                     steering_ratio: float, weight=None) -> dict:
    """The measured car's response against the baseline's, at the measured conditions.

    A least-squares model of the response is fitted on the baseline log; its prediction at the
    measured log's samples inside the baseline's range of every regressor is subtracted from
    the measured response. The mean difference (SI: rad for steering, m/s^2 for braking and
    drive), its standard error (samples correlated over ``CORRELATION_M``) and ``differs``
    (|mean| > Z_SIGNIFICANT SE and > the physical floor). ``weight`` (steering): the measured
    samples' weight, default |ay|^2 (the limit is where a grip change shows)."""
    db, dm = _design(kind, base, wheelbase_m, steering_ratio), _design(kind, meas, wheelbase_m,
                                                                       steering_ratio)
    if db is None or dm is None:
        return {"available": False, "reason": "channel not logged"}
    mb, Xb, yb, rb = db
    mm, Xm, ym, rm = dm
    if kind == "drive":     # the same gear columns in both
        Xb, Xm = _drive_columns(base, meas, mb, mm)
    if mb.sum() < 20 or mm.sum() < 20:
        return {"available": False, "reason": f"too few samples ({int(mb.sum())} / {int(mm.sum())})"}
    coef, *_ = np.linalg.lstsq(Xb[mb], yb[mb], rcond=None)
    inside = mm & _in_range(kind, rb, mb, rm)
    if inside.sum() < 20:
        return {"available": False, "reason": f"too few measured samples in the baseline's range "
                                             f"({int(inside.sum())})"}
    d = ym[inside] - Xm[inside] @ coef
    w = np.ones_like(d) if weight is None else np.asarray(weight)[inside]
    if kind in ("steering_left", "steering_right") and weight is None:
        w = np.abs(meas["ay_mps2"].to_numpy())[inside] ** 2
    lo_d, hi_d = np.quantile(d, [TRIM, 1.0 - TRIM])
    keep = (d >= lo_d) & (d <= hi_d)
    d, w = d[keep], w[keep]
    mean = float(np.sum(w * d) / np.sum(w))
    resid_b = yb[mb] - Xb[mb] @ coef
    rb_lo, rb_hi = np.quantile(resid_b, [TRIM, 1.0 - TRIM])
    resid_b = resid_b[(resid_b >= rb_lo) & (resid_b <= rb_hi)]
    sd = float(np.sqrt(np.mean(resid_b ** 2) + np.var(d)))
    n_eff = max(d.size * GRID_M / CORRELATION_M, 1.0)
    se = sd / math.sqrt(n_eff)
    floor = FLOOR["straight" if kind == "steering_straight" else kind.split("_")[0]]
    differs = abs(mean) > Z_SIGNIFICANT * se and abs(mean) > floor
    return {"available": True, "mean_difference": mean, "standard_error": se,
            "z": mean / se if se > 0 else math.inf, "samples": int(inside.sum()),
            "floor": floor, "differs": bool(differs)}


def _in_range(kind: str, rb, mb, rm) -> np.ndarray:
    """Measured samples inside the baseline's range: of every regressor, and for the drive
    per (gear, 5 m/s speed bin) cell of the baseline with at least 5 samples, inside its
    throttle range."""
    lo, hi = rb[mb].min(axis=0), rb[mb].max(axis=0)
    ok = np.all((rm >= lo) & (rm <= hi), axis=1)
    if kind != "drive":
        return ok
    cells: dict = {}
    for thr, v, gear in rb[mb]:
        cells.setdefault((int(gear), int(v // SPEED_BIN_MPS)), []).append(thr)
    for i, (thr, v, gear) in enumerate(rm):
        c = cells.get((int(gear), int(v // SPEED_BIN_MPS)))
        ok[i] = ok[i] and c is not None and len(c) >= 5 and min(c) <= thr <= max(c)
    return ok


def _drive_columns(base, meas, mb, mm):
    def cols(g, gears):
        v, thr = g["speed_mps"].to_numpy(), g["throttle"].to_numpy()
        gear = np.round(g["gear"].to_numpy()).astype(int)
        c = []
        for gg in gears:
            e = (gear == gg).astype(float)
            c += [e, e * v, e * thr, e * thr * v, e * thr * v * v]
        c.append(v * v)
        return np.column_stack(c)
    gb = set(np.round(base["gear"].to_numpy()[mb]).astype(int))
    gears = sorted(gb)
    return cols(base, gears), cols(meas, gears)


def time_lost_per_corner(meas: pd.DataFrame, base: pd.DataFrame, corner_list: list[dict]) -> list[dict]:
    """Time (s) the measured lap loses against the baseline per corner, from the speed traces:
    the integral of ds/v_meas - ds/v_base from the end of the previous corner to the end of
    this one (so the braking zone before the corner and its exit count to it)."""
    s = meas["s_m"].to_numpy()
    n = min(len(s), len(base))
    s = s[:n]
    vm = np.maximum(meas["speed_mps"].to_numpy()[:n], 1.0)
    vb = np.maximum(base["speed_mps"].to_numpy()[:n], 1.0)
    dt = (1.0 / vm - 1.0 / vb) * GRID_M
    out, prev = [], 0.0
    for c in corner_list:
        m = (s > prev) & (s <= c["s_end_m"])
        if m.any():
            out.append({"corner": c["name"], "s_from_m": prev, "s_to_m": c["s_end_m"],
                        "time_lost_s": float(dt[m].sum())})
        prev = c["s_end_m"]
    return out


def compare_capability(measured: dict, baseline: dict) -> dict:
    """Measured features against the baseline's: the car's responses (:func:`compare_response`)
    and the driver's choices per corner (brake point, throttle pick-up, envelope used, apex
    speed, time lost)."""
    gm, gb = measured["_grid"], baseline["_grid"]
    L, R = measured["_params"]["wheelbase_m"], measured["_params"]["steering_ratio"]
    n = min(len(gm), len(gb))
    gm, gb = gm.iloc[:n].reset_index(drop=True), gb.iloc[:n].reset_index(drop=True)
    responses = {k: compare_response(k, gm, gb, L, R) for k in RESPONSES}
    cb = {c["name"]: c for c in baseline["corners"]}
    per_corner = []
    for c in measured["corners"]:
        b = cb.get(c["name"])
        if b is None:
            continue
        row = {"corner": c["name"], "radius_m": c["radius_m"], "direction": c["direction"]}
        for k in ("apex_speed_mps", "peak_combined_mps2", "brake_point_s_m", "throttle_pickup_s_m"):
            if c.get(k) is not None and b.get(k) is not None:
                row[f"{k}_diff"] = c[k] - b[k]
        if c.get("peak_combined_mps2") and b.get("peak_combined_mps2"):
            row["capability_used_vs_baseline"] = c["peak_combined_mps2"] / b["peak_combined_mps2"]
        per_corner.append(row)
    lost = {r["corner"]: r for r in time_lost_per_corner(gm, gb, measured["corners"])}
    for row in per_corner:
        if row["corner"] in lost:
            row["time_lost_s"] = lost[row["corner"]]["time_lost_s"]
    used = [r["capability_used_vs_baseline"] for r in per_corner if "capability_used_vs_baseline" in r]
    bps = [r["brake_point_s_m_diff"] for r in per_corner if "brake_point_s_m_diff" in r]
    apex = [abs(r["apex_speed_mps_diff"]) for r in per_corner if "apex_speed_mps_diff" in r]
    return {"responses": responses, "corners": per_corner,
            "mean_capability_used_vs_baseline": float(np.mean(used)) if used else None,
            "mean_brake_point_shift_m": float(np.mean(bps)) if bps else None,
            "mean_abs_apex_speed_diff_mps": float(np.mean(apex)) if apex else None}


def choices_differ(cmp: dict) -> bool:
    """Whether the driver's choices differ (:func:`compare_capability`'s output): the
    envelope used by more than :data:`USAGE_DIFF`, the brake points by more than
    :data:`BRAKE_POINT_DIFF_M` or the apex speeds by more than :data:`APEX_SPEED_DIFF_MPS`
    on average."""
    used, shift = cmp["mean_capability_used_vs_baseline"], cmp["mean_brake_point_shift_m"]
    apex = cmp.get("mean_abs_apex_speed_diff_mps")
    return bool((used is not None and abs(1.0 - used) > USAGE_DIFF)
                or (shift is not None and abs(shift) > BRAKE_POINT_DIFF_M)
                or (apex is not None and apex > APEX_SPEED_DIFF_MPS))


def _contradicted(c: Mapping, resp_meas: dict, baseline_features: dict, measured_features: dict,
                  reference_features: dict | None = None):
    """(contradicted, reasons) for a named car cause against the measured car responses.

    With the cause's own simulated features (``c["features"]``, the fitted cause in the
    model): contradicted when a response the cause changes (cause model against baseline)
    is unchanged in the measured car (measured against baseline) and the measured car differs
    from the cause model. Without them: when every response the cause must change
    (:data:`RESPONSES_OF_CAUSE`) is measured and unchanged. ``reference_features``: the lap
    the cause's own lap is compared with to see what it changes (default the baseline; with
    the driver nuisance fitted, the baseline car with that driver, so that the cause lap,
    which has the same driver, differs from it by the cause alone)."""
    ref = reference_features if reference_features is not None else baseline_features
    if c.get("features") is not None:
        reasons = []
        for k in RESPONSES:
            pred = compare_response(k, c["features"]["_grid"], ref["_grid"],
                                    *_lr(measured_features))
            vs = compare_response(k, measured_features["_grid"], c["features"]["_grid"],
                                  *_lr(measured_features))
            if (pred.get("available") and pred["differs"] and resp_meas.get(k, {}).get("available")
                    and not resp_meas[k]["differs"] and vs.get("available") and vs["differs"]):
                reasons.append({"response": k, "cause_predicts": pred["mean_difference"],
                                "measured": resp_meas[k]["mean_difference"],
                                "standard_error": resp_meas[k]["standard_error"]})
        return bool(reasons), reasons
    need = RESPONSES_OF_CAUSE.get(c["name"], ())
    measured_ok = bool(need) and all(resp_meas.get(k, {}).get("available") for k in need)
    ok = measured_ok and not any(resp_meas[k]["differs"] for k in need)
    return ok, [{"response": k, "measured": resp_meas[k]["mean_difference"]} for k in need] if ok else []


def _lr(features: dict) -> tuple[float, float]:
    return features["_params"]["wheelbase_m"], features["_params"]["steering_ratio"]


def driver_verdict(measured_features: dict, baseline_features: dict,
                   car_causes: list[Mapping], reference_features: dict | None = None) -> dict:
    """Whether the lap is explained by the driver's choices rather than the car.

    ``car_causes``: the diagnosis's named causes (dicts with ``name``, ``target`` and
    optionally ``features``: :func:`capability_features` of the fitted cause's own simulated
    lap; ``target`` ``driver``: the fitted driver nuisance, with its ``values``). The car is
    taken as unchanged when no car response (steering, braking, drive)
    differs from the baseline's; a named car cause is contradicted (:func:`_contradicted`)
    when the responses it changes are unchanged in the measured car. The verdict is
    ``driver`` when the car is unchanged, the driver's choices differ (envelope used or
    brake points), every named car cause is contradicted and there is one to contradict or
    the driver nuisance was accepted (named logger causes stay beside it; named alone, or
    nothing named, the diagnosis's verdict stays); the three corners where the
    driver left the most time are named (time lost per corner from the speed traces, s)."""
    cmp = compare_capability(measured_features, baseline_features)
    resp = cmp["responses"]
    car_changed = [k for k, r in resp.items() if r.get("available") and r["differs"]]
    standing, rejected, sensor, driver_fit = [], [], [], None
    for c in car_causes:
        if c.get("target") == "driver":
            driver_fit = c
            continue
        if c.get("target") != "car":
            sensor.append(c["name"])
            continue
        bad, why = _contradicted(c, resp, baseline_features, measured_features,
                                 reference_features)
        if bad:
            rejected.append({"name": c["name"], "because": why})
        else:
            standing.append(c["name"])
    used = cmp["mean_capability_used_vs_baseline"]
    shift = cmp["mean_brake_point_shift_m"]
    driver_differs = choices_differ(cmp)
    # a logger cause named beside the car causes is the logger's, whoever drove; named alone
    # (no car cause to refute) it keeps the diagnosis's verdict
    # ... and beside the fitted driver nuisance a logger cause is the logger's as well.
    # With nothing named at all the driver is not the verdict either: that the choices differ
    # is no explanation until a driver fit was accepted for it or a car cause was refuted
    # (session 9: rear grip x0.941 with no cause accepted came out `driver`, while the
    # driver's own fit had failed its test)
    is_driver = (driver_differs and not car_changed and not standing
                 and (bool(rejected) or driver_fit is not None))
    worst = sorted((r for r in cmp["corners"] if "time_lost_s" in r),
                   key=lambda r: -r["time_lost_s"])[:3]
    out = {"driver_explains": bool(is_driver), "car_responses": resp,
           "car_responses_changed": car_changed, "car_causes_contradicted": rejected,
           "car_causes_standing": standing, "sensor_causes": sensor,
           "driver_fitted": (dict(driver_fit.get("values", {})) if driver_fit is not None
                             else None),
           "driver_choices_differ": bool(driver_differs),
           "mean_capability_used_vs_baseline": used, "mean_brake_point_shift_m": shift,
           "mean_abs_apex_speed_diff_mps": cmp["mean_abs_apex_speed_diff_mps"],
           "understeer_gradient_rad_per_mps2": {
               "measured": (measured_features.get("steering") or {}).get("K_rad_per_mps2"),
               "baseline": (baseline_features.get("steering") or {}).get("K_rad_per_mps2")},
           "corners": cmp["corners"],
           "corners_most_time_left": [{"corner": r["corner"], "time_lost_s": r["time_lost_s"],
                                       "radius_m": r["radius_m"], "direction": r["direction"]}
                                      for r in worst]}
    if is_driver:
        out["summary"] = ("explained by the driver's choices, no car cause significant: the car's "
                          "steering, braking and drive responses match the baseline; the driver "
                          f"used {100 * (used or 1):.1f} % of the baseline's peak acceleration in "
                          "the corners; most time left in "
                          + ", ".join(f"{r['corner']} ({r['time_lost_s']:.2f} s)" for r in worst))
    return out


def driver_section(base, measured: pd.DataFrame, result: dict) -> dict:
    """The pipeline's hook: the ``driver`` entry of the diagnosis (:func:`driver_verdict` on
    the measured log, the baseline's logged model and each named car cause's own simulated
    lap, from the diagnosis's cache or one more simulation), and the verdict ``driver`` when
    it holds on a lap with discrepancies (the verdict before it: ``verdict_car_only``)."""
    from lmp2drake.analysis.diagnose.residuals import evaluate, export_model

    missing = [c for c in NEEDED if c not in measured or c not in base.model]
    if missing:
        return {"driver": {"available": False, "missing_channels": missing,
                           "note": "the driver-aware comparison needs these channels"}}
    kw = _geometry(base)
    fm = capability_features(measured, base.track, **kw)
    fb = capability_features(base.model, base.track, **kw)
    winners = [c for c in result.get("causes", []) if c.get("evidence", {}).get("winner")]
    driver_ov = {k: p["value"] for c in winners if c["target"] == "driver"
                 for k, p in c["parameters"].items()}
    ref = None
    if driver_ov:       # the baseline car with the fitted driver: what a cause lap adds to
        _, _, log = evaluate(base, driver_ov, {})
        ref = capability_features(export_model(base, log, {}), base.track, **kw)
    named = []
    for c in winners:
        entry = {"name": c["name"], "target": c["target"]}
        if c["target"] == "driver":
            entry["values"] = dict(driver_ov)
        elif c["target"] == "car":
            ov = dict(driver_ov)
            ov.update({k: p["value"] for k, p in c["parameters"].items()})
            try:
                _, _, log = evaluate(base, ov, {})
                entry["features"] = capability_features(export_model(base, log, {}), base.track, **kw)
            except Exception:       # a cause whose lap fails: judged by the response map
                entry["features"] = None
        named.append(entry)
    v = driver_verdict(fm, fb, named, ref)
    out = {"driver": v}
    rough = road_forbids(result.get("road"))
    if rough and v["driver_explains"]:
        # the driver fitted on the smooth road may stand in for the road as a car cause may
        v["driver_explains"] = False
        v.pop("summary", None)
        v["not_driver_because"] = rough
    if v["driver_explains"] and result.get("verdict") not in (None, "no_significant_discrepancy"):
        out["verdict_car_only"] = result["verdict"]
        out["verdict"] = "driver"
    elif (refuted := refuted_named_verdict(result.get("verdict"), v)) is not None:
        out["verdict_car_only"] = result["verdict"]
        out["verdict"] = "unexplained"
        out["why"] = list(result.get("why") or []) + [refuted]
    return out


def refuted_named_verdict(verdict: str | None, v: dict) -> str | None:
    """The reason a named verdict (``explained``, ``partially_explained``) cannot stand, or
    None: a named car cause the car's own responses refute (``v``: :func:`driver_verdict`;
    its simulated lap changes a response that the measured car shows unchanged), with no
    logger cause named beside it (a logger cause such as an accelerometer bias moves the
    channels the responses are measured in, so they refute nothing then).

    The causes after the refuted one were selected on top of it, so the whole set falls:
    the verdict becomes ``unexplained`` (session 9's draw 6, case 15: another driver, 63 kg
    of mass named first, the braking response predicted 0.31 m/s^2 slower and measured
    -0.003 +- 0.05)."""
    if verdict not in ("explained", "partially_explained") or v.get("driver_explains"):
        return None
    refuted = v.get("car_causes_contradicted") or []
    if not refuted or v.get("sensor_causes"):
        return None
    parts = []
    for r in refuted:
        resp = [b["response"] for b in r.get("because", [])]
        parts.append(f"{r['name']} (its {' and '.join(resp) or 'responses'} unchanged in the "
                     "measured car)")
    return ("named causes refuted by the car's own responses: " + "; ".join(parts)
            + ", so the causes selected with them are not named")


def _geometry(base) -> dict:
    """The wheelbase (m, the hardpoints') and our driver's steering ratio of the diagnosed car."""
    from lmp2drake.driver.preview import DriverParams
    from lmp2drake.vehicle.geometry import wheelbase_m
    from lmp2drake.vehicle.params import load_car

    car = load_car(base.car)
    return {"wheelbase_m": wheelbase_m(car.front.hardpoints, car.rear.hardpoints),
            "steering_ratio": DriverParams().steering_ratio}


def _held_features(base, held, kw) -> dict:
    """The capability features of the held model's lap, computed once per held lap (the
    gate and :func:`driver_choices_moved` both read them at the same step)."""
    from lmp2drake.analysis.diagnose.residuals import export_model

    key = (id(held.sim_log), tuple(sorted(held.sensor.items())))
    got = base.features.get("held")
    if got is None or got[0] != key:
        # one held model at a time: the forward selection's current one (its log is kept
        # beside the key, so that the id cannot be reused while the entry lives)
        base.features["held"] = (key, capability_features(
            export_model(base, held.sim_log, held.sensor), base.track, **kw), held.sim_log)
    return base.features["held"][1]


def driver_gate(base, measured: pd.DataFrame):
    """The gate of the driver nuisance (issue 14 item 3): a function of the forward
    selection's held model (``held``) that says ``suspected`` when the measured car's
    responses (:data:`RESPONSES`: steering for an ay, ax for a brake pressure, ax for a
    throttle) match the *baseline's* - none differs, at least one available - while the
    driver's choices do not (:func:`choices_differ`). A car cause changes a response; a
    driver changes only the choices, so only then may the driver's fractions take part of
    the lap.

    The responses are judged against the baseline, once, not against the held model: a
    held car cause that moves a response towards the measured car (added mass: braking
    and drive) would otherwise open the gate for the driver to take what the held cause
    left (the issue-14 table's case 01, mass + grade, named mass, driver and downforce).
    The choices are judged against the held model's lap (what is left for a driver to
    explain). No simulation: both laps are the forward selection's own."""
    from lmp2drake.analysis.diagnose.residuals import export_model

    if any(c not in measured or c not in base.model for c in NEEDED):
        return lambda held: {"suspected": False, "reason": "channels missing"}
    kw = _geometry(base)
    fm = capability_features(measured, base.track, **kw)
    at_baseline = driver_suspected(fm, capability_features(export_model(base, base.sim_log, {}),
                                                           base.track, **kw))

    def gate(held) -> dict:
        if not held.names:
            return dict(at_baseline, responses_against="baseline")
        now = driver_suspected(fm, _held_features(base, held, kw))
        out = dict(at_baseline, responses_against="baseline",
                   choices_differ_from_held=now["choices_differ"],
                   capability_used_vs_model=now["capability_used_vs_model"],
                   brake_point_shift_m=now["brake_point_shift_m"],
                   apex_speed_diff_mps=now["apex_speed_diff_mps"])
        out["suspected"] = bool(at_baseline["responses_available"]
                                and not at_baseline["responses_changed"]
                                and now["choices_differ"])
        return out
    return gate


def driver_choices_moved(base, held, fitted_log: pd.DataFrame) -> dict:
    """Whether a fitted driver nuisance moves our driver's own choices (:func:`choices_differ`:
    the envelope used, the brake points, the apex speeds): ``moved`` when the fitted
    driver's lap differs from the held model's beyond the tolerances, or when it accounts
    for the measured driver's choices (the measured lap's choices differ from the held
    model's and not from the fitted driver's). A driver fit that wins on the SSE without
    doing either has fitted the lap's roughness, or a car cause's transient, not a driver
    (the issue-14 table's case 02, rear grip x0.938: the fractions moved 1-2 % and took the
    lap before ``tyre_balance``; the measured apex speeds stayed 0.3 m/s from the fit's).
    The second way is for a driver whose choices differ from ours by little more than the
    tolerances (the session-7 held-out case 13: apex speeds 0.27 m/s from ours; the fit
    moved them 0.15 m/s, under the 0.25 m/s tolerance, and wind at its range end took the
    lap instead)."""
    from lmp2drake.analysis.diagnose.residuals import export_model

    kw = _geometry(base)
    ff = capability_features(export_model(base, fitted_log, held.sensor), base.track, **kw)
    fh = _held_features(base, held, kw)
    cmp = compare_capability(ff, fh)
    if "measured" not in base.features:
        base.features["measured"] = capability_features(base.measured, base.track, **kw)
    fm = base.features["measured"]
    to_fit, to_held = compare_capability(fm, ff), compare_capability(fm, fh)
    accounts = choices_differ(to_held) and not choices_differ(to_fit)
    return {"moved": bool(choices_differ(cmp) or accounts),
            "accounts_for_measured_choices": bool(accounts),
            "capability_used_vs_held": cmp["mean_capability_used_vs_baseline"],
            "brake_point_shift_m": cmp["mean_brake_point_shift_m"],
            "apex_speed_diff_mps": cmp["mean_abs_apex_speed_diff_mps"],
            "measured_vs_fit": {"capability_used": to_fit["mean_capability_used_vs_baseline"],
                                "brake_point_shift_m": to_fit["mean_brake_point_shift_m"],
                                "apex_speed_diff_mps": to_fit["mean_abs_apex_speed_diff_mps"]}}


def driver_suspected(measured_features: dict, model_features: dict) -> dict:
    """The gate's decision (:func:`driver_gate`) on two logs' features: ``suspected`` when no
    car response differs (at least one available) and the driver's choices do."""
    cmp = compare_capability(measured_features, model_features)
    resp = cmp["responses"]
    avail = [k for k, r in resp.items() if r.get("available")]
    changed = [k for k in avail if resp[k]["differs"]]
    used, shift = cmp["mean_capability_used_vs_baseline"], cmp["mean_brake_point_shift_m"]
    differ = choices_differ(cmp)
    return {"suspected": bool(avail and not changed and differ), "choices_differ": differ,
            "responses_available": avail, "responses_changed": changed,
            "z": {k: float(resp[k]["z"]) for k in avail},
            "capability_used_vs_model": used, "brake_point_shift_m": shift,
            "apex_speed_diff_mps": cmp["mean_abs_apex_speed_diff_mps"]}


#: channels the comparison needs at all (steering, throttle, brake and gear add responses)
NEEDED = ("distance_m", "speed_mps", "ax_mps2", "ay_mps2")
