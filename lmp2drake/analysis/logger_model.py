"""The logger model: a simulated log turned into what the MoTeC M800 / VBOX would record.

:func:`export_log` takes a 100 Hz :mod:`lmp2drake.lap.log` DataFrame and returns the logged
channels (our SI names, see :mod:`lmp2drake.analysis.logs`) at ``rate_hz``:

- **resampling**: each channel is averaged over one logger period (a boxcar anti-alias
  filter) then sampled on the logger clock;
- **odometer** ``distance_m`` (MoTeC "Corr Dist"): the integral of the ground speed (wheel
  speed based, the path length, not the centreline s), times ``sensor.distance_scale``
  (tyre rolling-radius calibration);
- **GPS** (``gps_lat_deg``, ``gps_lon_deg``, ``gps_distance_m`` and the GPS ``speed_mps``
  "Ground Speed"): positions in W treated as local ENU about ``gps_origin``, with
  ``noise.gps_position_m`` white noise; the GPS channels lag the others by
  ``sensor.time_offset_s`` (they report the value of ``t - time_offset_s``);
- **vertical accelerometer** ``az_mps2`` (MoTeC "G Force Vert", the specific force along the
  body z axis, +1 g at rest), with the accelerometers' noise;
- **accelerometer** biases ``sensor.ax_bias_g`` / ``sensor.ay_bias_g`` (mounting tilt, zero);
- **noise and quantisation** per channel (:class:`NoiseParams`), drawn up front from
  ``numpy.random.default_rng(seed)``.
Brake command becomes front line pressure (:data:`lmp2drake.analysis.logs.BRAKE_FULL_PRESSURE_PA`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from lmp2drake.analysis.logs.channels import BRAKE_FULL_PRESSURE_PA
from lmp2drake.analysis.logs.gps import gps_distance
from lmp2drake.core import config
from lmp2drake.core.errors import InputError
from lmp2drake.core.units import GRAVITY
from lmp2drake.vehicle.brakes import (
    BRAKE_MAX_FRONT,
    BRAKE_MAX_REAR,
    BrakeParams,
    brake_array,
    full_command_torques_p,
)

_SIGNED = {"allow_negative": True}


@dataclass
class SensorParams:
    """Sensor effects (the log-export causes of the diagnosis catalogue)."""

    ax_bias_g: float = field(default=0.0, metadata={"allow_negative": True, "min": -1.0, "max": 1.0})
    ay_bias_g: float = field(default=0.0, metadata={"allow_negative": True, "min": -1.0, "max": 1.0})
    distance_scale: float = field(default=1.0, metadata={"min": 0.5, "max": 1.5})
    time_offset_s: float = field(default=0.0, metadata={"allow_negative": True, "min": -2.0, "max": 2.0})


@dataclass
class NoiseParams:
    """Logger noise (1-sigma, white) and resolution. A: docs/assumptions.d/diagnosis.md."""

    speed_kph: float = 0.3            # GPS speed (CDL3 / VB20 class, ~0.1 km/h spec, doubled)
    accel_g: float = 0.02             # MEMS accelerometer on the chassis, vibration included
    steering_deg: float = 0.1         # string pot, 0.1 % FS
    rpm: float = 10.0
    throttle_pct: float = 0.3
    brake_bar: float = 0.3
    gps_position_m: float = 0.3
    speed_step_kph: float = 0.01      # quantisation steps of the logged values
    accel_step_g: float = 0.001
    steering_step_deg: float = 0.05
    rpm_step: float = 1.0
    throttle_step_pct: float = 0.1
    brake_step_bar: float = 0.01


@dataclass
class LoggerParams:
    """Everything :func:`export_log` needs; ``--set sensor.*=`` / ``noise.*=`` overrides it."""

    sensor: SensorParams = field(default_factory=SensorParams)
    noise: NoiseParams = field(default_factory=NoiseParams)
    # A: the local W frame is read as ENU about this point (Zwartkops pit straight).
    gps_origin_lat_deg: float = field(default=-25.8107, metadata=_SIGNED)
    gps_origin_lon_deg: float = field(default=28.1105, metadata=_SIGNED)


def logger_params(overrides=()) -> LoggerParams:
    """:class:`LoggerParams` with ``--set`` overrides (``sensor.ax_bias_g=0.05``)."""
    p = LoggerParams()
    if overrides:
        p = config.apply_overrides(p, list(overrides) if not isinstance(overrides, dict) else overrides)
    return p


def _boxcar(t: np.ndarray, x: np.ndarray, width_s: float) -> np.ndarray:
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    n = max(int(round(width_s / dt)), 1)
    if n <= 1:
        return x
    k = np.ones(n) / n
    pad = np.pad(x, (n // 2, n - 1 - n // 2), mode="edge")
    return np.convolve(pad, k, mode="valid")


def _quant(x: np.ndarray, step: float) -> np.ndarray:
    return np.round(x / step) * step if step > 0 else x


def export_log(sim: pd.DataFrame, *, rate_hz: float = 20.0, noise: bool = True, seed: int = 0,
               params: LoggerParams | None = None) -> pd.DataFrame:
    """The logged channels (SI, our names) of simulation log ``sim``; see the module docstring."""
    p = params or LoggerParams()
    if not (math.isfinite(rate_hz) and 1.0 <= rate_hz <= 1000.0):
        raise InputError(f"--rate-hz: expected 1..1000 Hz, found {rate_hz}")
    for c in ("time_s", "speed_mps", "x_m", "y_m"):
        if c not in sim:
            raise InputError(f"simulation log: {c}: expected the channel, found "
                             f"{', '.join(list(sim.columns)[:8])}")
    if len(sim) < 2:
        raise InputError(f"simulation log: expected at least 2 samples, found {len(sim)}")
    ts = sim["time_s"].to_numpy(float)
    period = 1.0 / rate_hz
    t = np.arange(ts[0], ts[-1] + 1e-9, period)
    s = p.sensor
    rng = np.random.default_rng(seed)
    nz = p.noise

    def chan(name, lag=0.0, filt=True):
        x = sim[name].to_numpy(float)
        if filt:
            x = _boxcar(ts, x, period)
        return np.interp(t - lag, ts, x)

    def white(sigma):
        return rng.normal(0.0, sigma, t.size) if (noise and sigma > 0) else np.zeros(t.size)

    out: dict[str, np.ndarray] = {"time_s": t - t[0]}
    # odometer: integral of the (wheel) ground speed at the full rate, scaled
    v = sim["speed_mps"].to_numpy(float)
    odo = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(ts))])
    out["distance_m"] = np.interp(t, ts, odo) * s.distance_scale
    lag = s.time_offset_s
    out["speed_mps"] = _quant(chan("speed_mps", lag) + white(nz.speed_kph / 3.6),
                              nz.speed_step_kph / 3.6)
    for ch, bias in (("ax_mps2", s.ax_bias_g), ("ay_mps2", s.ay_bias_g)):
        if ch in sim:
            out[ch] = _quant(chan(ch) + bias * GRAVITY + white(nz.accel_g * GRAVITY), nz.accel_step_g * GRAVITY)
    if "az_mps2" in sim:
        # Vertical accelerometer (MoTeC "G Force Vert", +1 g at rest): its noise comes from a
        # stream of its own, so the other channels' noise is what it was before the channel
        # was added (issue 14: the rough-road check, diagnose.road).
        rng_z = np.random.default_rng([int(seed), 3])
        wz = rng_z.normal(0.0, nz.accel_g * GRAVITY, t.size) if (noise and nz.accel_g > 0) else 0.0
        out["az_mps2"] = _quant(chan("az_mps2") + wz, nz.accel_step_g * GRAVITY)
    if "steering_wheel_angle_rad" in sim:
        out["steering_wheel_angle_rad"] = _quant(
            chan("steering_wheel_angle_rad") + white(math.radians(nz.steering_deg)),
            math.radians(nz.steering_step_deg))
    if "engine_rpm" in sim:
        out["engine_rpm"] = _quant(chan("engine_rpm") + white(nz.rpm), nz.rpm_step)
    if "gear" in sim:
        out["gear"] = np.round(chan("gear", filt=False))
    if "throttle" in sim:
        out["throttle"] = np.clip(_quant(chan("throttle") + white(nz.throttle_pct / 100),
                                         nz.throttle_step_pct / 100), 0.0, 1.0)
    if "brake_pressure_rear_Pa" in sim and "brake_pressure_front_Pa" in sim:
        # the line pressure per axle (correlate.model_lap: line_pressures of the car's brakes)
        for ch in ("brake_pressure_front_Pa", "brake_pressure_rear_Pa"):
            bar = np.clip(_quant(chan(ch) / 1e5 + white(nz.brake_bar), nz.brake_step_bar), 0.0, None)
            out[ch] = bar * 1e5
        out["brake"] = out["brake_pressure_front_Pa"] / BRAKE_FULL_PRESSURE_PA
    elif "brake" in sim:
        bar = chan("brake") * BRAKE_FULL_PRESSURE_PA / 1e5
        bar = np.clip(_quant(bar + white(nz.brake_bar), nz.brake_step_bar), 0.0, None)
        out["brake_pressure_front_Pa"] = bar * 1e5
        out["brake"] = out["brake_pressure_front_Pa"] / BRAKE_FULL_PRESSURE_PA
    # GPS: positions (lagged, noisy) -> lat/lon and the distance along the fixes
    import pymap3d

    x = chan("x_m", lag, filt=False) + white(nz.gps_position_m)
    y = chan("y_m", lag, filt=False) + white(nz.gps_position_m)
    lat, lon, _ = pymap3d.enu2geodetic(x, y, np.zeros_like(x), p.gps_origin_lat_deg,
                                       p.gps_origin_lon_deg, 0.0)
    out["gps_lat_deg"] = np.asarray(lat)
    out["gps_lon_deg"] = np.asarray(lon)
    out["gps_distance_m"] = gps_distance(lat, lon)
    df = pd.DataFrame(out)
    df.attrs.update({
        "format": "logger-model", "rate_hz": rate_hz, "noise": bool(noise), "seed": int(seed),
        "metadata": {"Origin": f"{p.gps_origin_lat_deg:.7f} {p.gps_origin_lon_deg:.7f}"},
        "warnings": [],
    })
    return df


def line_pressures(command: np.ndarray, brakes: BrakeParams) -> tuple[np.ndarray, np.ndarray]:
    """Brake line pressure (Pa) of the front and rear axle for a brake command 0..1.

    Each axle's hydraulic gain is its Table 4.1 maximum per-wheel torque (times the pad factor
    ``torque_scale``) at :data:`BRAKE_FULL_PRESSURE_PA` (docs/assumptions.d/diagnosis.md), so
    the pressure is the axle's commanded per-wheel torque over that gain: with the nominal
    balance 0.7 the front reaches 100 bar and the rear 72.9 bar at a full command. Their
    ratio gives the balance, their level against the deceleration the torque scale."""
    p = brake_array(brakes)
    front, rear = full_command_torques_p(p)
    c = np.clip(np.asarray(command, float), 0.0, 1.0)
    pf = c * BRAKE_FULL_PRESSURE_PA * (front / p[BRAKE_MAX_FRONT] if p[BRAKE_MAX_FRONT] > 0 else 0.0)
    pr = c * BRAKE_FULL_PRESSURE_PA * (rear / p[BRAKE_MAX_REAR] if p[BRAKE_MAX_REAR] > 0 else 0.0)
    return pf, pr


def motec_metadata(sim_attrs: dict, params: LoggerParams, rate_hz: float) -> dict[str, str]:
    """MoTeC header rows for an exported simulated log (the GPS origin is kept for map-matching)."""
    return {"Venue": str(sim_attrs.get("track", "")), "Vehicle": str(sim_attrs.get("car", "")),
            "Driver": f"lmp2drake {sim_attrs.get('driver', '')}", "Device": "lmp2drake logger model",
            "Comment": "simulated", "Origin": f"{params.gps_origin_lat_deg:.7f} {params.gps_origin_lon_deg:.7f}"}
