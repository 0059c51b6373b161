"""Is a measured log a lap of this track, driven its way round? (issue 14, bad input)

The checks of a log against a track, on the log and the track alone (numpy, well under a
second), before any simulation; the diagnosis (stage 0, :mod:`.diagnose.inputs`) and the
correlation (:func:`.correlate.correlate`) both run them:

- **Too short**: under :data:`MIN_TRACK_M` of logged distance (the duration floor is
  :data:`lmp2drake.analysis.correlate.MIN_DURATION_S`, checked before).
- **Direction**: with GPS, the length-weighted mean cosine between the course of the fixes
  and the track's heading at their map-matched point (+1 driven the track's way, -1 the
  opposite way); without GPS, the logged ay against ``v^2 kappa`` of the track read forward and
  backward from the line (:func:`curvature_match`).
- **Length**: a flying lap (``--lap``) whose logged distance is off the track's length by
  more than :data:`LAP_LENGTH_TOL`; with GPS, any log whose odometer differs from the
  map-matched distance by more than that; without GPS, a log whose ay does not follow the
  track's corners at any odometer scale inside the tolerance (another circuit).

Units: SI; distances along the odometer from the log's first sample (m), taken as the
track's start line (s = 0); headings in the track's W frame (rad).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from lmp2drake.analysis.logs.gps import finite_fixes
from lmp2drake.core.errors import InputError

# A (docs/assumptions.d/diagnosis_inputs.md): the shortest stretch a cause can be judged on:
# 10 effective samples at the residuals' 20 m correlation length.
MIN_TRACK_M = 200.0
# A: +-15 % = the distance_scale cause's +-10 % odometer range (effects.CATALOGUE), plus up
# to 5 % for a racing line shorter than the centreline and the GPS centreline's own error.
LAP_LENGTH_TOL = 0.15
# A: a mean heading cosine below -0.5 (the course within 60 deg of the track's opposite
# direction on average) is a lap driven the other way.
HEADING_REVERSED = -0.5
# A: ... and above +0.5 one driven the track's way; in between the fixes do not follow it.
HEADING_FOLLOWS = 0.5
# A: at least half of the fixes' path (by length, so the slow pit lane counts little) lies
# within MATCH_OFFSET_M of the centreline on a log of this track.
MIN_ON_TRACK = 0.5
# A: fixes further than this from the centreline do not count for the direction (pit lane).
MATCH_OFFSET_M = 30.0
# A: the curvature match (no GPS): smoothing length of ay and v^2 kappa, grid step, the
# correlation that counts as "follows the corners", and the margin by which the reverse reading
# must beat the forward one to call the lap reversed.
SIGNATURE_SMOOTH_M = 30.0
SIGNATURE_STEP_M = 2.0
SIGNATURE_MATCH = 0.5
SIGNATURE_MARGIN = 0.3
SIGNATURE_SCALES = 31       # odometer scales tried across 1 +- LAP_LENGTH_TOL


def _src(df: pd.DataFrame) -> str:
    return str(df.attrs.get("source", "measured log"))


def check_length(measured: pd.DataFrame, track) -> None:
    """Refuse a log under :data:`MIN_TRACK_M` of logged distance, and a flying lap (picked
    with ``--lap``) whose distance is off the track's length by more than :data:`LAP_LENGTH_TOL`."""
    d = measured["distance_m"].to_numpy(float)
    total = float(d[-1] - d[0])
    if total < MIN_TRACK_M:
        raise InputError(f"{_src(measured)}: distance_m: expected at least {MIN_TRACK_M:.0f} m of "
                         f"track to diagnose, found {total:.0f} m")
    lap = measured.attrs.get("lap") or {}
    if lap.get("kind") == "flying" and abs(total / track.length - 1.0) > LAP_LENGTH_TOL:
        raise InputError(f"{_src(measured)}: lap distance {total:.0f} m, expected the track's "
                         f"{track.length:.0f} m +- {100 * LAP_LENGTH_TOL:.0f} % "
                         f"(track {track.name!r}: another circuit, or --lap picked a partial lap)")


def heading_correlation(measured: pd.DataFrame, track) -> tuple[float, float, float, float] | None:
    """(mean heading cosine, map-matched distance (m), odometer over the same fixes (m), share
    of the fixes' path within :data:`MATCH_OFFSET_M` of the centreline) of the log's GPS fixes
    on ``track``; None without a GPS path of :data:`MIN_TRACK_M` / 2. The odometer is NaN
    when the log has no ``distance_m``.

    The cosine is between each step's course and the track's heading at the step's midpoint,
    weighted by the step length: +1 on a lap driven the track's way, -1 the opposite way."""
    fixes = finite_fixes(measured, track)
    if fixes is None:
        return None
    x, y, ok = fixes
    # without an odometer (a GPS-only file read without distance_m) the length is not checked
    odo = (measured["distance_m"].to_numpy(float)[ok] if "distance_m" in measured
           else np.full(int(np.count_nonzero(ok)), np.nan))
    s, n = track.project(x, y)
    dx, dy = np.diff(x), np.diff(y)
    step = np.hypot(dx, dy)
    moving = step > 0.05
    near = (np.abs(n[1:]) < MATCH_OFFSET_M) & (np.abs(n[:-1]) < MATCH_OFFSET_M) & moving
    if step[moving].sum() < MIN_TRACK_M / 2:
        return None
    share = float(step[near].sum() / step[moving].sum())
    if share == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    # the midpoint's s, across the wrap at the line
    ds = np.mod(s[1:] - s[:-1] + track.length / 2, track.length) - track.length / 2
    h = track.interp(track.wrap(s[:-1] + ds / 2)).heading
    cos = (dx * np.cos(h) + dy * np.sin(h)) / np.maximum(step, 1e-9)
    w = step * near
    corr = float(np.sum(w * cos) / np.sum(w))
    matched = float(np.sum(np.abs(ds) * near))
    odo_steps = np.abs(np.diff(odo))
    return corr, matched, float(np.sum(odo_steps * near)), share


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return x
    k = np.ones(n) / n
    return np.convolve(np.pad(x, n // 2, mode="edge"), k, mode="same")[n // 2: n // 2 + len(x)]


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    den = float(np.sqrt(np.sum(a * a) * np.sum(b * b)))
    return float(np.sum(a * b) / den) if den > 0 else 0.0


def curvature_match(measured: pd.DataFrame, track) -> tuple[float, float, float, float] | None:
    """(forward correlation, reverse correlation, odometer scale of the better one, forward
    correlation of -ay: an ay logged positive to the right) of the
    logged ay against the ay the track's centreline implies at the logged speed, ``v^2 kappa``,
    read forward from the line (s = k d) and backward (s = L - k d, where the car's left is the
    track's right: ``-v^2 kappa``), each at the best odometer scale k in 1 +- :data:`LAP_LENGTH_TOL`.
    None without an ay channel or with under :data:`MIN_TRACK_M` of log."""
    if "ay_mps2" not in measured:
        return None
    d = measured["distance_m"].to_numpy(float)
    d = d - d[0]
    ay = measured["ay_mps2"].to_numpy(float)
    v = measured["speed_mps"].to_numpy(float)
    ok = np.isfinite(ay) & np.isfinite(v) & np.isfinite(d)
    if ok.sum() < 10 or d[ok][-1] < MIN_TRACK_M:
        return None
    du, idx = np.unique(d[ok], return_index=True)
    grid = np.arange(0.0, du[-1], SIGNATURE_STEP_M)
    n = max(int(round(SIGNATURE_SMOOTH_M / SIGNATURE_STEP_M)), 1)
    ay_g = _smooth(np.interp(grid, du, ay[ok][idx]), n)
    v2 = np.interp(grid, du, v[ok][idx]) ** 2
    best = {"f": (-np.inf, 1.0), "r": (-np.inf, 1.0), "flipped": (-np.inf, 1.0)}
    for k in np.linspace(1.0 - LAP_LENGTH_TOL, 1.0 + LAP_LENGTH_TOL, SIGNATURE_SCALES):
        for way, s in (("f", k * grid), ("r", track.length - k * grid)):
            kappa = track.interp(track.wrap(s)).curvature
            pred = _smooth(v2 * (kappa if way == "f" else -kappa), n)
            c = _corr(ay_g, pred)
            if c > best[way][0]:
                best[way] = (c, float(k))
            if way == "f" and -c > best["flipped"][0]:
                best["flipped"] = (-c, float(k))
    (cf, kf), (cr, kr) = best["f"], best["r"]
    return cf, cr, (kf if cf >= cr else kr), best["flipped"][0]


def check_track(measured: pd.DataFrame, track) -> list[str]:
    """Refuse a log driven the opposite way round ``track`` or not of ``track`` (its length);
    return notes on what was checked. GPS when the log has fixes on the track, the curvature
    match of ay otherwise."""
    src = _src(measured)
    g = heading_correlation(measured, track)
    if g is not None:
        corr, matched, odo, share = g
        if share < MIN_ON_TRACK:
            raise InputError(f"{src}: GPS: expected the fixes on track {track.name!r}, found "
                             f"{100 * share:.0f} % of their path within {MATCH_OFFSET_M:.0f} m of its "
                             f"centreline (expected {100 * MIN_ON_TRACK:.0f} % or more)")
        if corr < HEADING_REVERSED:
            raise InputError(f"{src}: GPS: driven in the opposite direction to track {track.name!r} "
                             f"(heading correlation {corr:.2f}, expected > {HEADING_FOLLOWS:g})")
        if corr < HEADING_FOLLOWS:
            raise InputError(f"{src}: GPS: expected the course of track {track.name!r} (heading "
                             f"correlation > {HEADING_FOLLOWS:g}), found {corr:.2f}")
        if not np.isfinite(odo):
            return [f"{src}: direction checked on GPS (heading correlation {corr:.2f}); length "
                    f"not checked (no distance_m channel)"]
        if matched > 0 and abs(odo / matched - 1.0) > LAP_LENGTH_TOL:
            raise InputError(f"{src}: distance_m: {odo:.0f} m logged over {matched:.0f} m of "
                             f"track {track.name!r} map-matched from GPS, expected within "
                             f"+- {100 * LAP_LENGTH_TOL:.0f} %")
        return [f"{src}: direction and length checked on GPS (heading correlation {corr:.2f}, "
                f"odometer {odo:.0f} m over {matched:.0f} m map-matched)"]
    m = curvature_match(measured, track)
    if m is None:
        return [f"{src}: direction not checked (no GPS on the track and no ay channel)"]
    cf, cr, k, flipped = m
    d = measured["distance_m"].to_numpy(float)
    total = float(d[-1] - d[0])
    if cr > SIGNATURE_MATCH and cr - cf > SIGNATURE_MARGIN:
        raise InputError(f"{src}: ay_mps2: driven in the opposite direction to track "
                         f"{track.name!r} (ay correlation {cr:.2f} with the track read backward, "
                         f"{cf:.2f} forward)")
    if flipped > SIGNATURE_MATCH and flipped - max(cf, cr) > SIGNATURE_MARGIN:
        raise InputError(f"{src}: ay_mps2: expected ay positive to the left (docs/CONVENTIONS.md), "
                         f"found it correlating {-flipped:.2f} with the track's v^2 kappa: its sign "
                         f"is flipped (map it with --map)")
    if cf < SIGNATURE_MATCH:
        raise InputError(f"{src}: ay_mps2: expected the corners of track {track.name!r} "
                         f"(ay against v^2 kappa, correlation > {SIGNATURE_MATCH:g} at an odometer "
                         f"scale within +- {100 * LAP_LENGTH_TOL:.0f} %), found {max(cf, cr):.2f} "
                         f"over {total:.0f} m of log: another circuit, or the log does not start "
                         f"at the line")
    return [f"{src}: direction and length checked on ay against the track's curvature "
            f"(correlation {cf:.2f} at odometer scale {k:.3f}; backward {cr:.2f})"]
