"""Diagnosis stage 0: is the measured log a lap of this track, and which causes can it judge?

Runs before any simulation, on the log and the track alone (numpy, well under a second):

- **The lap against the track** (:mod:`lmp2drake.analysis.lapcheck`, which the correlation
  runs too): too short, driven the other way, of another length or another circuit.
- **Channels**: each catalogue cause declares the logged channels it needs (:data:`NEEDS`); a
  log without them skips the cause, listed as ``{"name", "unavailable": "needs channel X"}``.

Units: SI.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from lmp2drake.analysis.effects import CATALOGUE, Effect, key_exists
from lmp2drake.analysis.lapcheck import LAP_LENGTH_TOL, check_length, check_track  # noqa: F401

@dataclass(frozen=True)
class Needs:
    """The logged channels a cause needs beyond time, distance and speed (which every log
    has): ``any_of`` groups (one channel of each group must be logged) and ``optional``
    channels (used when logged)."""

    any_of: tuple[tuple[str, ...], ...] = ()
    optional: tuple[str, ...] = ()


_AX, _AY, _STEER, _RPM = "ax_mps2", "ay_mps2", "steering_wheel_angle_rad", "engine_rpm"
# Per cause: a channel is needed where the cause acts on nothing else that is logged, or
# where speed alone cannot tell it from another cause of the catalogue (docs/diagnosis.md).
NEEDS: dict[str, Needs] = {
    # speed lost on the climbs shows in speed; ax adds g sin(grade)
    "track_grade": Needs(optional=(_AX,)),
    # apex speeds scale with sqrt(mu); peak ay with mu
    "tyre_grip": Needs(optional=(_AY,)),
    # left against right corners: the lateral channels (the speed change is second order)
    "tyre_asymmetry": Needs(any_of=((_AY, _STEER),)),
    "tyre_longitudinal": Needs(optional=(_AX, "wheel_speed_fl_mps", "wheel_speed_fr_mps",
                                         "wheel_speed_rl_mps", "wheel_speed_rr_mps")),
    "downforce": Needs(optional=(_AY, "ride_height_front_m", "ride_height_rear_m")),
    "drag": Needs(optional=(_AX,)),
    "engine_power": Needs(optional=(_AX, _RPM)),
    "brakes": Needs(optional=(_AX, "brake_pressure_front_Pa", "brake_pressure_rear_Pa")),
    # rear grip against front: the understeer (steering for a given ay); without either
    # lateral channel it is a grip scale, which tyre_grip already is
    "tyre_balance": Needs(any_of=((_STEER, _AY),)),
    "mass": Needs(optional=(_AX,)),
    "wind": Needs(optional=(_AX, "air_speed_mps")),
    # a bias of the accelerometer: nothing to act on without one of its channels
    "accelerometer_bias": Needs(any_of=((_AX, _AY),)),
    # odometer against the integral of speed: both are always logged
    "distance_scale": Needs(),
    # GPS speed against the odometer; ax and rpm sharpen it
    "time_offset": Needs(optional=(_AX, _RPM)),
}


def needs_of(effect: Effect) -> Needs:
    """The declared :class:`Needs` of ``effect``; a cause without a declaration needs every
    channel it names (``Effect.channels``)."""
    if effect.name in NEEDS:
        return NEEDS[effect.name]
    return Needs(any_of=tuple((c,) for c in effect.channels))


def missing_channels(effect: Effect, measured: pd.DataFrame) -> list[tuple[str, ...]]:
    """The ``any_of`` groups of ``effect`` with no channel in ``measured`` (with finite data)."""
    def has(c: str) -> bool:
        return c in measured and bool(np.isfinite(measured[c].to_numpy(float)).any())
    return [g for g in needs_of(effect).any_of if not any(has(c) for c in g)]


def unavailable_causes(measured: pd.DataFrame) -> list[dict]:
    """Every catalogue cause the diagnosis cannot try on ``measured``, with the reason:
    ``{"name", "unavailable": "needs channel X" | "needs the model keys K", ...}``."""
    out = []
    for e in CATALOGUE:
        keys = [k for k in e.keys if not key_exists(k)]
        groups = missing_channels(e, measured)
        if groups:
            need = " and ".join(" or ".join(g) for g in groups)
            out.append({"name": e.name, "unavailable": f"needs channel {need}",
                        "missing_channels": [list(g) for g in groups]})
        elif keys:
            out.append({"name": e.name, "unavailable": f"needs the model keys {', '.join(keys)}",
                        "missing_keys": keys})
    return out


def cause_available(effect: Effect, measured: pd.DataFrame) -> bool:
    """Whether the diagnosis tries ``effect`` on ``measured``: its model keys exist and the
    log has the channels it needs."""
    return all(key_exists(k) for k in effect.keys) and not missing_channels(effect, measured)


def check_inputs(measured: pd.DataFrame, track) -> tuple[list[str], list[dict]]:
    """Stage 0 of the diagnosis (:mod:`.pipeline`): (notes, unavailable causes); raises
    :class:`InputError` (one line naming the file, what was expected and found) on a log too
    short, driven the other way or of another length than ``track``."""
    check_length(measured, track)
    notes = check_track(measured, track)
    return notes, unavailable_causes(measured)
