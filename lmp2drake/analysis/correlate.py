"""Correlation of a measured log with the simulation, aligned by distance.

- :func:`check_measured`: the bad-input rules (short log, NaN stretches, non-monotonic
  distance, GPS far from the track) and the missing-channel notes.
- :func:`distance_factor`: the lap-distance normalisation (MoTeC and GPS distances differ by
  9 % in the dissertation, section 2.4): a full lap is scaled to the track length; a partial
  lap with GPS is map-matched (:meth:`Track.project`) and scaled to the matched distance.
- :func:`model_lap`: the simulated lap of a car with ``--set`` overrides (``environment.
  elevation_scale`` falls back to scaling the track's elevation while the car has no
  ``environment`` section), in ``qss`` mode (our driver) or ``tracking`` mode (the driver
  follows the measured speed trace; needs ``simulate(..., profile=)``).
- :func:`align`: both logs on a common distance grid; :func:`aligned_noise` (the logger
  noise as it appears on that grid, estimated from the measured log alone);
  :func:`channel_stats` (RMS error, bias, and the RMS with the logger noise removed), :func:`corner_table` (entry/apex/exit speed, braking point, peak ay per corner) and
  :func:`headline` (distance in the measured lap time against the measured distance).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from lmp2drake.analysis.effects import CATALOGUE, key_exists
from lmp2drake.analysis.lapcheck import check_track
from lmp2drake.analysis.logger_model import LoggerParams, export_log, line_pressures
from lmp2drake.core.config import apply_overrides
from lmp2drake.core.errors import InputError
from lmp2drake.core.units import GRAVITY
from lmp2drake.lap.plots import DISPLAY
from lmp2drake.lap.scenario import LapScenario
from lmp2drake.lap.simulate import simulate
from lmp2drake.track.centreline import Track
from lmp2drake.core import atomic
from lmp2drake.vehicle.params import load_car

ALIGN_STEP_M = 2.0
MIN_DURATION_S = 10.0
MAX_NAN_S = 0.5
MAX_GPS_OFFSET_M = 30.0
COMPARE = ("speed_mps", "ax_mps2", "ay_mps2", "steering_wheel_angle_rad", "engine_rpm", "gear",
           "throttle", "brake")
REQUIRED = ("time_s", "distance_m", "speed_mps")


def check_measured(df: pd.DataFrame, track=None) -> list[str]:
    """Raise :class:`InputError` on unusable logs; return notes about missing channels."""
    src = df.attrs.get("source", "measured log")
    for c in REQUIRED:
        if c not in df:
            needs = [e.name for e in CATALOGUE if c in e.channels]
            raise InputError(f"{src}: {c}: expected the channel (needed for the distance "
                             f"alignment and by {', '.join(needs)}), found none")
    t = df["time_s"].to_numpy(float)
    if len(t) < 2 or t[-1] - t[0] < MIN_DURATION_S:
        raise InputError(f"{src}: duration: expected a log of at least {MIN_DURATION_S:g} s, "
                         f"found {t[-1] - t[0] if len(t) else 0:.2f} s")
    for c in df.columns:
        x = df[c].to_numpy(float)
        bad = ~np.isfinite(x)
        if bad.any() and c in REQUIRED + COMPARE:
            # longest NaN run in seconds
            edges = np.diff(np.concatenate([[0], bad.astype(int), [0]]))
            starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
            k = int(np.argmax(ends - starts))
            i0, i1 = starts[k], min(ends[k], len(t) - 1)
            dur = t[i1] - t[i0] if i1 > i0 else 0.0
            if c in REQUIRED or dur > MAX_NAN_S:
                raise InputError(f"{src}: {c}: expected finite values, found NaN from "
                                 f"t = {t[i0]:.2f} s to {t[i1]:.2f} s")
    d = df["distance_m"].to_numpy(float)
    back = np.nonzero(np.diff(d) < -0.5)[0]
    if len(back):
        i = back[0] + 1
        raise InputError(f"{src}: distance_m: expected a non-decreasing distance, found "
                         f"{d[i]:.1f} m after {d[i - 1]:.1f} m at t = {t[i]:.2f} s")
    notes = []
    for c in ("ax_mps2", "ay_mps2", "steering_wheel_angle_rad", "engine_rpm", "throttle", "brake"):
        if c not in df:
            needs = [e.name for e in CATALOGUE if c in e.channels]
            notes.append(f"{src}: channel {c} missing: causes that use it ({', '.join(needs) or 'none'}) "
                         f"are judged on the other channels, or not tried where it is the one they "
                         f"need (the diagnosis's unavailable causes)")
    if track is not None and "gps_lat_deg" in df:
        s, n = gps_on_track(df, track)
        if s is not None:
            off = float(np.nanmedian(np.abs(n)))
            if not math.isfinite(off) or off > MAX_GPS_OFFSET_M:
                raise InputError(f"{src}: GPS: expected positions on track {track.name!r}, found "
                                 f"them a median {off:.0f} m from its centreline (track mismatch)")
    return notes


def gps_origin(df: pd.DataFrame) -> tuple[float, float] | None:
    o = df.attrs.get("metadata", {}).get("Origin")
    if not o:
        return None
    try:
        la, lo = (float(x) for x in str(o).replace(",", " ").split()[:2])
    except ValueError:
        return None
    return la, lo


def gps_on_track(df: pd.DataFrame, track):
    """(s, n) of the GPS fixes on ``track`` (None, None without a GPS origin in the log)."""
    import pymap3d

    o = gps_origin(df)
    if o is None or "gps_lat_deg" not in df:
        return None, None
    lat = df["gps_lat_deg"].to_numpy(float)
    lon = df["gps_lon_deg"].to_numpy(float)
    ok = np.isfinite(lat) & np.isfinite(lon)
    e, nn, _ = pymap3d.geodetic2enu(lat[ok], lon[ok], np.zeros(ok.sum()), o[0], o[1], 0.0)
    s_, n_ = track.project(np.asarray(e), np.asarray(nn))
    s = np.full(len(lat), np.nan)
    n = np.full(len(lat), np.nan)
    s[ok], n[ok] = s_, n_
    return s, n


def distance_factor(df: pd.DataFrame, track, mode: str = "auto") -> tuple[float, str]:
    """(factor, how): multiply the logged distance by ``factor`` to get track distance."""
    d = df["distance_m"].to_numpy(float)
    total = d[-1] - d[0]
    if mode == "none" or total <= 0:
        return 1.0, "none (the logged odometer)"
    if mode in ("auto", "lap") and abs(total / track.length - 1.0) < 0.15 and \
            df["time_s"].iloc[-1] > 40.0:
        return track.length / total, f"full lap scaled to the track length {track.length:.1f} m"
    if mode in ("auto", "gps"):
        s, _ = gps_on_track(df, track)
        if s is not None and np.isfinite(s).sum() > 10:
            ok = np.isfinite(s)
            su = np.unwrap(s[ok] * 2 * np.pi / track.length) * track.length / (2 * np.pi)
            ds = su[-1] - su[0]
            dd = d[ok][-1] - d[ok][0]
            if dd > 0 and ds > 0:
                return ds / dd, "map-matched GPS distance"
    return 1.0, "none (the logged odometer)"


DRIVER_LIMIT_KEYS = ("drive", "brake", "corner_left", "corner_right")


def split_driver(overrides: Mapping[str, float]) -> tuple[dict, dict, dict]:
    """(car overrides, driver limit fractions, driver parameters) from one overrides dict:
    ``driver.<drive|brake|corner_left|corner_right>`` are :class:`DriverLimits` fractions,
    ``driver.corner`` sets both corner fractions, any other ``driver.<field>`` is a
    :class:`DriverParams` field (``driver.preview_time_s``)."""
    car, lim, par = {}, {}, {}
    for k, v in overrides.items():
        if k.startswith("driver."):
            name = k[len("driver."):]
            if name == "corner":
                lim["corner_left"] = lim["corner_right"] = v
            else:
                (lim if name in DRIVER_LIMIT_KEYS else par)[name] = v
        else:
            car[k] = v
    return car, lim, par


def model_lap(*, car: str, track, overrides: Mapping[str, float] | None = None,
              duration_s: float, profile=None, elevation_scale_default: float = 0.0,
              road: str = "smooth", road_seed: int = 0):
    """Simulate ``car`` (name/path) with ``overrides`` for ``duration_s``.

    ``environment.elevation_scale`` (default ``elevation_scale_default``: the diagnosis
    baseline is the flat model) scales the track's elevation when the car has no such key.
    ``driver.*`` keys set the driver (:func:`split_driver`: its limit fractions and e.g. the
    preview time, s); the rest are car keys. ``road``: ``smooth`` | ``flat`` | ``iri:<m/km>``,
    a rough road's realisation drawn with ``road_seed``.
    ``profile``: ``(s, v)`` on ``track.s`` for the tracking mode. Returns the SimResult; its
    log gains the brake line pressure per axle (``brake_pressure_front_Pa``/``_rear_Pa``,
    :func:`~lmp2drake.analysis.logger_model.line_pressures` of the car's brakes).
    """
    ov, lim, par = split_driver(dict(overrides or {}))
    scale = ov.get("environment.elevation_scale", elevation_scale_default)
    if key_exists("environment.elevation_scale"):
        ov["environment.elevation_scale"] = scale
        tr, elevation = track, True
    else:
        ov.pop("environment.elevation_scale", None)
        tr, elevation = scaled_elevation(track, scale), scale > 0
    # The diagnosis was calibrated on the centreline driver without the yaw-rate feedback
    # (a save at the limit makes its fits rough, docs/assumptions.d/driver.md).
    scenario = LapScenario(car=car, overrides=ov, duration_s=duration_s, elevation=elevation,
                           line="centreline", driver_params={"yaw_damping_s": 0.0, **par},
                           driver_limits=lim, road=road, seed=int(road_seed))
    res = simulate(scenario, track=tr, profile=profile)
    if res.log is not None and "brake" in res.log:
        pf, pr = line_pressures(res.log["brake"].to_numpy(float), load_car(car, ov).brakes)
        res.log["brake_pressure_front_Pa"] = pf
        res.log["brake_pressure_rear_Pa"] = pr
    return res


def scaled_elevation(track, scale: float):
    """A copy of ``track`` with z and grade multiplied by ``scale``."""
    if scale == 1.0:
        return track
    return Track(s=track.s, x=track.x, y=track.y, z=track.z * scale, heading=track.heading,
                 curvature=track.curvature, grade=track.grade * scale, width_left=track.width_left,
                 width_right=track.width_right, length=track.length, name=track.name,
                 meta=dict(track.meta, elevation_scale=scale))


def align(measured: pd.DataFrame, model: pd.DataFrame, *, factor_meas: float = 1.0,
          factor_model: float = 1.0, step_m: float = ALIGN_STEP_M) -> pd.DataFrame:
    """Both logs on a common distance grid (m from the start): ``meas_<c>``, ``model_<c>``."""
    dm = (measured["distance_m"].to_numpy(float) - measured["distance_m"].iloc[0]) * factor_meas
    ds = (model["distance_m"].to_numpy(float) - model["distance_m"].iloc[0]) * factor_model
    hi = min(dm[-1], ds[-1])
    s = np.arange(0.0, hi, step_m)
    out = {"s_m": s}

    def on(df, d, c):
        x = df[c].to_numpy(float)
        dd, idx = np.unique(d, return_index=True)
        return np.interp(s, dd, x[idx])

    for c in COMPARE + ("time_s",):
        if c in measured and c in model:
            out[f"meas_{c}"] = on(measured, dm, c)
            out[f"model_{c}"] = on(model, ds, c)
    return pd.DataFrame(out)


def noise_sigma(x: np.ndarray) -> float:
    """Sample-to-sample white noise of a logged channel, 1 sigma: the robust spread (MAD) of
    the second difference over sqrt(6). A smooth signal adds little at logger rates: on a
    simulated 20 Hz speed trace with 0.3 km/h noise it gives 0.0857 m/s for the true
    0.0832 m/s (``tests/analysis/test_correlate.py``)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size < 5:
        return 0.0
    d2 = np.diff(x, 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


def aligned_noise(measured: pd.DataFrame, al: pd.DataFrame) -> dict[str, float]:
    """Per channel, the 1-sigma logger noise in ``al``'s ``meas_<c>`` column (SI).

    :func:`align` interpolates the measured samples linearly, so white noise of sigma on the
    samples becomes sigma sqrt((1-u)^2 + u^2) at a grid point a fraction u between two samples;
    the mean of that over the grid (u from ``meas_time_s``) scales :func:`noise_sigma` of the
    measured channel. Nothing but the measured log is used.
    """
    if "meas_time_s" not in al or "time_s" not in measured or len(measured) < 5:
        return {}
    t = measured["time_s"].to_numpy(float)
    idx = np.interp(al["meas_time_s"].to_numpy(float), t, np.arange(len(t), dtype=float))
    u = idx - np.floor(idx)
    factor = math.sqrt(float(np.mean((1.0 - u) ** 2 + u ** 2))) if len(u) else 1.0
    return {c: noise_sigma(measured[c].to_numpy()) * factor
            for c in COMPARE if c in measured and f"meas_{c}" in al}


def channel_stats(al: pd.DataFrame, noise: Mapping[str, float] | None = None) -> dict[str, dict]:
    """Per channel: RMS error and bias (measured - model), SI.

    With ``noise`` (:func:`aligned_noise`), also ``noise_rms`` and ``rms_model`` =
    sqrt(max(rms^2 - noise_rms^2, 0)): the part of the RMS error that is the model's, since
    the logger's white noise is independent of it and no model can remove it.
    """
    out = {}
    for c in COMPARE:
        if f"meas_{c}" in al:
            r = al[f"meas_{c}"].to_numpy() - al[f"model_{c}"].to_numpy()
            rms = float(np.sqrt(np.mean(r * r)))
            out[c] = {"rms": rms, "bias": float(np.mean(r))}
            if noise is not None and c in noise:
                sn = float(noise[c])
                out[c]["noise_rms"] = sn
                out[c]["rms_model"] = math.sqrt(max(rms * rms - sn * sn, 0.0))
    return out


def corner_table(al: pd.DataFrame, track, offset_m: float = 0.0) -> list[dict]:
    """Per corner inside the aligned range: entry/apex/exit speed (km/h), braking point (m)
    and peak |ay| (g), measured and model."""
    s = al["s_m"].to_numpy()
    rows = []
    for c in track.corners():
        a, b, apex = (c["start_s_m"] - offset_m, c["end_s_m"] - offset_m, c["apex_s_m"] - offset_m)
        if a > b:       # wraps the start line
            continue
        if a < s[0] or b > s[-1]:
            continue
        row = {"turn": c["turn"], "apex_s_m": c["apex_s_m"]}
        for who in ("meas", "model"):
            v = al[f"{who}_speed_mps"].to_numpy()
            row[f"{who}_entry_kph"] = float(np.interp(a, s, v) * 3.6)
            row[f"{who}_apex_kph"] = float(v[(s >= a) & (s <= b)].min() * 3.6)
            row[f"{who}_exit_kph"] = float(np.interp(b, s, v) * 3.6)
            # braking point: last speed maximum in the 250 m before the apex
            w = (s >= apex - 250.0) & (s <= apex)
            row[f"{who}_braking_point_m"] = float(s[w][int(np.argmax(v[w]))]) if w.any() else math.nan
            if f"{who}_ay_mps2" in al:
                ay = al[f"{who}_ay_mps2"].to_numpy()
                row[f"{who}_peak_ay_g"] = float(np.abs(ay[(s >= a) & (s <= b)]).max() / GRAVITY)
        rows.append(row)
    return rows


def headline(measured: pd.DataFrame, model: pd.DataFrame) -> dict:
    """The dissertation's metric (section 4.4): distance in the measured lap time (m)."""
    t_end = float(measured["time_s"].iloc[-1] - measured["time_s"].iloc[0])
    d_meas = float(measured["distance_m"].iloc[-1] - measured["distance_m"].iloc[0])
    tm = model["time_s"].to_numpy(float) - model["time_s"].iloc[0]
    dm = model["distance_m"].to_numpy(float) - model["distance_m"].iloc[0]
    d_model = float(np.interp(t_end, tm, dm)) if tm[-1] >= t_end - 1e-6 else math.nan
    return {"time_s": t_end, "measured_distance_m": d_meas, "model_distance_m": d_model,
            "distance_error_m": d_model - d_meas,
            "distance_error_pct": 100.0 * (d_model - d_meas) / d_meas if d_meas > 0 else math.nan}


def plot_overlays(al: pd.DataFrame, out_dir: Path, *, labels=("measured", "model"),
                  extra: pd.DataFrame | None = None, extra_label: str = "extended") -> list[Path]:
    """Overlays against distance (Figures 4.4-4.9 style) and residual plots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    s = al["s_m"].to_numpy()
    for c in ("speed_mps", "ay_mps2", "ax_mps2", "gear", "engine_rpm", "steering_wheel_angle_rad"):
        if f"meas_{c}" not in al:
            continue
        k, label, stem, title = DISPLAY[c]
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True,
                                     gridspec_kw={"height_ratios": [2, 1]})
        a1.plot(s, al[f"meas_{c}"] * k, lw=1.0, label=labels[0])
        a1.plot(s, al[f"model_{c}"] * k, lw=1.0, label=labels[1])
        a2.plot(s, (al[f"meas_{c}"] - al[f"model_{c}"]) * k, lw=0.8, label=f"{labels[0]} - {labels[1]}")
        if extra is not None and f"model_{c}" in extra:
            se = extra["s_m"].to_numpy()
            a1.plot(se, extra[f"model_{c}"] * k, lw=1.0, ls="--", label=extra_label)
            a2.plot(se, (extra[f"meas_{c}"] - extra[f"model_{c}"]) * k, lw=0.8,
                    label=f"{labels[0]} - {extra_label}")
        a1.set_ylabel(label)
        a1.set_title(title)
        a1.legend(loc="best", fontsize=8)
        a2.axhline(0.0, color="k", lw=0.5)
        a2.set_ylabel("residual")
        a2.set_xlabel("distance [m]")
        a2.legend(loc="best", fontsize=8)
        fig.tight_layout()
        p = out_dir / f"overlay_{stem}.png"
        atomic.save_figure(fig, p, dpi=100)
        plt.close(fig)
        paths.append(p)
    return paths


def correlate(measured: pd.DataFrame, *, car: str, track, overrides=None, mode: str = "qss",
              normalise: str = "auto", out_dir=None, rate_hz: float | None = None) -> dict:
    """Simulate the lap and compare it with ``measured``; see the module docstring. A log
    driven the other way round ``track``, or not of it, is refused with one line before any
    simulation (:func:`lmp2drake.analysis.lapcheck.check_track`)."""
    notes = check_measured(measured, track)
    notes += check_track(measured, track)
    duration = float(measured["time_s"].iloc[-1] - measured["time_s"].iloc[0]) + 1.0
    factor, how = distance_factor(measured, track, normalise)
    profile = None
    if mode == "tracking":
        profile = measured_profile(measured, track, factor)
    elif mode != "qss":
        raise InputError(f"--mode {mode!r}: expected qss or tracking")
    ov = dict(overrides or {})
    res = model_lap(car=car, track=track, overrides={k: v for k, v in ov.items()
                                                    if not k.startswith("sensor.")},
                    duration_s=duration, profile=profile)
    rate = rate_hz or float(measured.attrs.get("rate_hz") or 20.0)
    lp = apply_overrides(LoggerParams(), {k: v for k, v in ov.items() if k.startswith("sensor.")}) \
        if any(k.startswith("sensor.") for k in ov) else LoggerParams()
    model = export_log(res.log, rate_hz=rate, noise=False, params=lp)
    # the model's odometer is the simulated distance; normalise it the same way
    f_model = 1.0 if factor == 1.0 else distance_factor(model, track, normalise)[0]
    al = align(measured, model, factor_meas=factor, factor_model=f_model)
    out = {"mode": mode, "mode_note": ("our driver on the QSS profile" if mode == "qss" else
                                       "the driver follows the measured speed trace"),
           "distance_normalisation": how, "distance_factor": factor,
           "status": res.status, "channels": channel_stats(al, aligned_noise(measured, al)),
           "corners": corner_table(al, track), "headline": headline(measured, res.log),
           "notes": notes + list(measured.attrs.get("warnings", []))}
    if out_dir is not None:
        out_dir = Path(out_dir)
        out["plots"] = [str(p) for p in plot_overlays(al, out_dir)]
        atomic.write_with(out_dir / "aligned.csv", lambda tmp: al.to_csv(tmp, index=False))
    return out


def measured_profile(measured: pd.DataFrame, track, factor: float = 1.0):
    """The measured speed on ``track.s`` (periodic fill with the mean speed outside the log)."""
    d = (measured["distance_m"].to_numpy(float) - measured["distance_m"].iloc[0]) * factor
    v = measured["speed_mps"].to_numpy(float)
    dd, idx = np.unique(d, return_index=True)
    vs = np.interp(track.s, dd, v[idx], left=v[0], right=v[-1])
    return track.s.copy(), np.maximum(vs, 0.0)
