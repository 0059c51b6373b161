"""The road check (issue 14 item 4): is the measured road rougher than the model's?

The diagnosis baseline runs on the smooth road, and the catalogue has no road-roughness cause:
on a rough road the nearest catalogue cause takes what the road did to the lap (the session-6
table's case 18, IRI 2.36: ``tyre_asymmetry`` +62 N, SSE -66 %, called explained). The
vertical accelerometer (MoTeC "G Force Vert", ``az_mps2``) sees the road directly, so the
check needs no fit:

1. **Excess vertical acceleration.** In the band :data:`BAND_HZ` (above the body's heave and
   pitch under the driver's inputs, below the logger's Nyquist) the measured ``az`` carries
   the model's own content, the logger's white noise and whatever the road adds. The excess
   power is ``var_meas - var_model - noise``, where ``noise`` is the white-noise share of the
   band (``bandwidth / Nyquist`` times the variance of the accelerometers' white noise). The
   noise is the smallest of the three accelerometers' second-difference estimates
   (:func:`~lmp2drake.analysis.correlate.noise_sigma`): a rough road inflates each of them,
   the vertical one most and the longitudinal one least (without any noise, at IRI 2 m/km:
   az 0.080 g, ay 0.046 g, ax 0.019 g). It counts when it exceeds
   :data:`Z_ROUGH` standard errors of the measured band power (``2 B T`` independent samples
   in a band ``B`` over ``T`` s).
2. **How rough.** The car's vertical response is nearly linear in the road's amplitude, and
   the IRI is too, so one lap of the model on a road of IRI 1 m/km (:data:`CALIBRATION_IRI`;
   another realisation than any truth lap's, :data:`ROAD_SEED`) gives a first estimate, IRI
   = sqrt(excess / excess at IRI 1), and the lap at that estimate a second, by the power law
   through the two laps (the response is slightly sub-linear: 0.052 g at IRI 1, 0.099 g at 2).
3. **Does it matter?** The lap at the first estimate (within a few % of the second) has its
   objective channels compared with the smooth baseline's (normalised like the SSE):
   the road matters when a cause with that effect on the lap would itself be significant (the
   F-test of the forward selection for one parameter, against the baseline SSE).

The check runs after the joint refit, against the extended model (the winners' values in
its laps): a fitted grade's crests and dips add vertical acceleration in the band too (the
first version ran against the baseline and called the grade of the session-7 table's case 01
a rough road, z = 10.5). When the road matters the verdict can be neither ``explained`` nor
``partially_explained``: the causes fitted on the smooth road may stand in for it
(``ranking.verdict``).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import signal
from scipy.stats import f as fdist

from lmp2drake.analysis.correlate import model_lap, noise_sigma
from lmp2drake.analysis.diagnose.residuals import (
    P_SIGNIFICANT,
    Baseline,
    align_model,
    export_model,
    model_difference,
)
from lmp2drake.core.units import GRAVITY

# A (docs/assumptions.d/diagnosis.md): the band of the check, Hz. The body's heave and pitch
# under the driver's inputs and the aero load stay under 3 Hz; a rough road excites the body
# and the wheel hop above it. The model's own content there on the smooth road is 0.016 g
# RMS on the 25 s Zwartkops lap (its transients).
BAND_HZ = (3.0, 9.0)
Z_ROUGH = 4.0               # A: standard errors of the band power for "rougher than the model"
CALIBRATION_IRI = 1.0       # m/km
ROAD_SEED = 7               # A: a realisation no truth lap uses (those use the scenario's 0)
NEEDS = "az_mps2 (vertical acceleration, MoTeC 'G Force Vert'), logged at 20 Hz or more"


def band_power(az: np.ndarray, rate_hz: float, band=BAND_HZ) -> float:
    """Variance (m^2/s^4) of ``az`` in ``band`` (4th-order Butterworth, forward-backward)."""
    sos = signal.butter(4, list(band), btype="band", fs=rate_hz, output="sos")
    x = np.asarray(az, float)
    x = x[np.isfinite(x)]
    return float(np.var(signal.sosfiltfilt(sos, x - x.mean())))


def _band(rate_hz: float):
    hi = min(BAND_HZ[1], 0.45 * rate_hz)
    return (BAND_HZ[0], hi) if hi > BAND_HZ[0] + 1.0 else None


def accelerometer_noise(measured: pd.DataFrame) -> float:
    """White noise of the accelerometers (m/s^2, 1 sigma): the smallest of the
    second-difference estimates of ``ax``, ``ay`` and ``az`` (the ones the log has)."""
    est = [noise_sigma(measured[c].to_numpy(float)) for c in ("ax_mps2", "ay_mps2", "az_mps2")
           if c in measured]
    return float(np.min(est)) if est else 0.0


def excess_vertical(measured: pd.DataFrame, model: pd.DataFrame, rate_hz: float) -> dict:
    """The measured vertical acceleration's band power beyond the model's and the logger
    noise's (:func:`accelerometer_noise`): ``excess_g`` (RMS, g), its z against the measured
    band power's standard error, and the parts (RMS, g)."""
    band = _band(rate_hz)
    zm = measured["az_mps2"].to_numpy(float)
    zs = model["az_mps2"].to_numpy(float)
    var_m, var_s = band_power(zm, rate_hz, band), band_power(zs, rate_hz, band)
    nyq = 0.5 * rate_hz
    var_n = (band[1] - band[0]) / nyq * accelerometer_noise(measured) ** 2
    excess = var_m - var_s - var_n
    duration = len(zm) / rate_hz
    se = var_m * math.sqrt(2.0 / max(2.0 * (band[1] - band[0]) * duration, 1.0))
    return {"band_hz": list(band), "measured_g": math.sqrt(var_m) / GRAVITY,
            "model_g": math.sqrt(var_s) / GRAVITY, "noise_g": math.sqrt(var_n) / GRAVITY,
            "excess_g": math.sqrt(max(excess, 0.0)) / GRAVITY, "excess_var_m2ps4": excess,
            "z": excess / se if se > 0 else 0.0}


class RoadLapFailed(RuntimeError):
    """A model lap on a rough road failed: the road check is recorded as failed."""


def _rough_lap(base: Baseline, iri: float, car_ov: dict) -> pd.DataFrame:
    res = model_lap(car=base.car, track=base.track, overrides=dict(base.overrides) | dict(car_ov),
                    duration_s=base.duration_s, road=f"iri:{iri:.4g}", road_seed=ROAD_SEED)
    if res.status != "ok":
        raise RoadLapFailed(f"the model lap on a road of IRI {iri:.3g} m/km failed: {res.failure}")
    return res.log


def road_effect_sse(base: Baseline, rough_model: pd.DataFrame, al: pd.DataFrame | None = None) -> float:
    """Normalised SSE of the rough-road model lap against the smooth model's (``al``, an
    aligned frame, default the baseline's), over the objective channels on the baseline's
    grid (:func:`.residuals.model_difference`)."""
    d = model_difference(base, base.al if al is None else al,
                         align_model(base.measured, rough_model))
    return float(d @ d)


def road_check(base: Baseline, sse0: float, n_eff: int, progress=None, sim_log=None,
               car_ov: dict | None = None, sensor_ov: dict | None = None,
               al: pd.DataFrame | None = None) -> dict:
    """The road check of the module docstring against the model ``sim_log`` (the extended
    model's lap: ``car_ov``, ``sensor_ov`` its overrides, ``al`` its aligned frame; default
    the baseline), so that what a fitted cause does to the vertical acceleration (a grade's
    crests and dips) is not read as road: ``{"available", "rougher_than_model", "matters",
    "iri_estimate_m_per_km", ...}``; ``available: False`` with ``needs`` when the log has no
    vertical acceleration or is logged under 20 Hz."""
    say = progress or (lambda msg: None)
    car_ov, sensor_ov = dict(car_ov or {}), dict(sensor_ov or {})
    model = base.model if sim_log is None else export_model(base, sim_log, sensor_ov)
    if ("az_mps2" not in base.measured or "az_mps2" not in model
            or not np.isfinite(base.measured["az_mps2"].to_numpy(float)).any()
            or _band(base.rate_hz) is None):
        return {"available": False, "needs": NEEDS, "rougher_than_model": False, "matters": False}
    out = {"available": True, "against": "extended model" if car_ov or sensor_ov else "baseline"}
    out.update(excess_vertical(base.measured, model, base.rate_hz))
    out["rougher_than_model"] = bool(out["z"] > Z_ROUGH)
    out["matters"] = False
    if not out["rougher_than_model"]:
        return out
    say("road check: the laps on a rough road")
    band = out["band_hz"]
    var_model = band_power(model["az_mps2"].to_numpy(float), base.rate_hz, band)

    def excess_of(log: pd.DataFrame):
        exp = export_model(base, log, sensor_ov)
        return band_power(exp["az_mps2"].to_numpy(float), base.rate_hz, band) - var_model, exp

    try:
        var_cal, _ = excess_of(_rough_lap(base, CALIBRATION_IRI, car_ov))
        if var_cal <= 0 or out["excess_var_m2ps4"] <= 0:
            return out
        iri1 = float(min(max(CALIBRATION_IRI * math.sqrt(out["excess_var_m2ps4"] / var_cal), 0.05),
                         20.0))
        var1, rough = excess_of(_rough_lap(base, iri1, car_ov))
    except RoadLapFailed as exc:
        # the measured excess stands, its effect on the lap is not known: the verdict is left
        # to the rest of the diagnosis and the report says the check could not finish
        out["failed"] = str(exc)
        say(f"road check: {exc}")
        return out
    iri = iri1
    if var1 > 0 and abs(iri1 - CALIBRATION_IRI) > 1e-3:
        # the power law excess_rms ~ IRI^b through the two laps
        b = math.log(math.sqrt(var1 / var_cal)) / math.log(iri1 / CALIBRATION_IRI)
        if 0.3 < b < 3.0:
            iri = iri1 * (out["excess_var_m2ps4"] / var1) ** (0.5 / b)
    out["iri_estimate_m_per_km"] = float(min(max(iri, 0.05), 20.0))
    out["iri_simulated_m_per_km"] = iri1
    eff = road_effect_sse(base, rough, al)
    out["effect_sse"] = eff
    # the F-test of one added parameter whose effect on the lap is this SSE, against the
    # baseline's residual variance per effective sample
    F = eff / max(sse0 / max(n_eff - 1, 1), 1e-12)
    out["effect_p_value"] = float(fdist.sf(F, 1, max(n_eff - 1, 1)))
    out["matters"] = bool(out["effect_p_value"] < P_SIGNIFICANT)
    return out


def road_forbids(road: dict | None) -> str | None:
    """Why no named explanation (car causes or the driver) may stand, when the road check
    (:func:`road_check`) found the measured road rougher than the model's and a road that
    rough changes the lap significantly: the catalogue has no road roughness, so what was
    fitted on the smooth road may stand in for it. None otherwise. Read by
    :func:`.ranking.verdict` (a veto) and :func:`.capability.driver_section` (no ``driver``)."""
    if not (road and road.get("matters")):
        return None
    return (f"the road is rougher than the model's: vertical acceleration "
            f"{road['excess_g']:.3f} g RMS beyond the model's in {road['band_hz'][0]:g}-"
            f"{road['band_hz'][1]:g} Hz (IRI about {road['iri_estimate_m_per_km']:.1f} m/km), "
            f"which changes the lap significantly (p = {road['effect_p_value']:.1g}); the "
            "catalogue has no road roughness, so the causes fitted on the smooth road may "
            "stand in for it")
