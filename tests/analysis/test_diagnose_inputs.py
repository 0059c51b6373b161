"""Bad input to the diagnosis (issue 14): a lap of another length or direction than the track,
a log too short, a log without the channels a cause needs. Every check runs before any
simulation, so no test here simulates (kinematic laps, :mod:`kinematic_lap`, and a committed
simulated lap, ``tests/data/make_simulated_lap.py``); each states the line it expects."""
from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from lmp2drake.analysis.diagnose import screening
from lmp2drake.analysis.diagnose.inputs import (
    LAP_LENGTH_TOL,
    NEEDS,
    check_inputs,
    unavailable_causes,
)
from lmp2drake.analysis.diagnose.outputs import report_md
from lmp2drake.analysis.effects import CATALOGUE, get_effect
from lmp2drake.analysis.logs.motec import read_motec_csv
from lmp2drake.core.errors import InputError
from lmp2drake.track.files import load_track

from kinematic_lap import kinematic_lap

SIMULATED = Path(__file__).resolve().parents[1] / "data" / "simulated" / "zwartkops-2sds-lap-5hz.csv"
NO_GPS = ["gps_lat_deg", "gps_lon_deg"]


@pytest.fixture(scope="module")
def zw():
    return load_track("zwartkops")


@pytest.fixture(scope="module")
def kyalami():
    return load_track("kyalami")


def _refused(df, track) -> str:
    with pytest.raises(InputError) as exc:
        check_inputs(df, track)
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def played_backwards(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` run in reverse time: the same path the other way round, from the log's end (the
    line, for a full lap). Time reversal keeps the acceleration vector and flips the car's
    forward and left axes, so ax, ay and the steering change sign; the odometer counts up again."""
    out = df.iloc[::-1].reset_index(drop=True)
    out.attrs = dict(df.attrs)
    out["time_s"] = out["time_s"].iloc[0] - out["time_s"]
    out["distance_m"] = out["distance_m"].iloc[0] - out["distance_m"]
    for c in ("ax_mps2", "ay_mps2", "steering_wheel_angle_rad"):
        if c in out:
            out[c] = -out[c]
    return out


# ---- direction ---------------------------------------------------------------------------------

def test_a_lap_driven_the_other_way_is_refused_on_gps(zw):
    """Driven backwards the course is the track's heading + pi: the mean cosine is -1."""
    msg = _refused(kinematic_lap(zw, reverse=True), zw)
    assert re.search(r"GPS: driven in the opposite direction to track 'zwartkops' "
                     r"\(heading correlation -1\.00, expected > 0\.5\)", msg), msg
    assert msg.startswith("kinematic lap of zwartkops reversed: ")


def test_a_lap_driven_the_other_way_is_refused_on_ay_without_gps(zw):
    """Without GPS the logged ay follows -v^2 kappa of the track read backward from the line
    (correlation 1 on the kinematic lap) and not the forward reading."""
    msg = _refused(kinematic_lap(zw, reverse=True, gps=False), zw)
    m = re.search(r"ay_mps2: driven in the opposite direction to track 'zwartkops' \(ay "
                  r"correlation (\S+) with the track read backward, (\S+) forward\)", msg)
    assert m, msg
    assert float(m.group(1)) > 0.99 and float(m.group(2)) < 0.5


def test_an_ay_of_the_other_sign_is_named_as_such(zw):
    """ay logged positive to the right (a logger's own convention, unmapped) correlates -1
    with v^2 kappa forward: the line names the sign, not a reversed lap or another circuit."""
    df = kinematic_lap(zw, gps=False)
    df["ay_mps2"] = -df["ay_mps2"]
    msg = _refused(df, zw)
    assert "ay_mps2: expected ay positive to the left (docs/CONVENTIONS.md), found it " \
           "correlating -1.00 with the track's v^2 kappa" in msg, msg


@pytest.fixture(scope="module")
def simulated(zw):
    df = read_motec_csv(SIMULATED)
    # the lap from the line to the line (the file runs a little past it)
    assert df["distance_m"].iloc[-1] > zw.length
    lap = df[df["distance_m"] <= zw.length].reset_index(drop=True)
    lap.attrs = dict(df.attrs)
    return lap


def test_the_simulated_lap_passes_both_ways_of_checking(simulated, zw):
    """The simulated lap of Zwartkops (logger noise on) is a lap of Zwartkops driven its way:
    the GPS heading cosine near +1 and, without GPS, ay correlating with v^2 kappa forward."""
    notes, _ = check_inputs(simulated, zw)
    corr = float(re.search(r"heading correlation (\S+),", notes[0]).group(1))
    assert corr > 0.9, notes
    notes, _ = check_inputs(simulated.drop(columns=NO_GPS), zw)
    fwd = float(re.search(r"correlation (\S+) at odometer scale", notes[0]).group(1))
    assert fwd > 0.9, notes


def test_the_simulated_lap_played_backwards_is_refused(simulated, zw):
    """The same lap in reverse time is Zwartkops driven anticlockwise from the line: refused
    on GPS (heading cosine near -1) and, without GPS, on ay (the backward reading wins)."""
    rev = played_backwards(simulated)
    msg = _refused(rev, zw)
    corr = float(re.search(r"heading correlation (\S+),", msg).group(1))
    assert "driven in the opposite direction" in msg and corr < -0.9, msg
    msg = _refused(rev.drop(columns=NO_GPS), zw)
    assert "ay_mps2: driven in the opposite direction to track 'zwartkops'" in msg, msg


def test_correlate_refuses_the_lap_played_backwards_before_simulating(simulated, zw, monkeypatch):
    """``lmp2drake correlate`` runs the same lap-against-track checks (analysis/lapcheck.py):
    the simulated lap in reverse time is refused on GPS with the same line, and no lap is
    simulated (the model lap would raise here)."""
    from lmp2drake.analysis import correlate as corr_mod

    def no_simulation(**kw):
        raise AssertionError("correlate simulated a lap it should have refused")

    monkeypatch.setattr(corr_mod, "model_lap", no_simulation)
    with pytest.raises(InputError) as exc:
        corr_mod.correlate(played_backwards(simulated), car="lmp2-2sds", track=zw)
    msg = str(exc.value)
    assert "\n" not in msg and "GPS: driven in the opposite direction to track 'zwartkops'" in msg, msg


def test_gps_fixes_off_the_track_are_refused(simulated, zw):
    """The simulated lap's fixes are ENU about its own Origin (-25.8107, 28.1105); without that
    header they are read as a real log, placed by the track's origin and rotation, and lie a
    median 36 m from the centreline: not a lap of this track as logged."""
    df = simulated.copy()
    df.attrs = {k: v for k, v in simulated.attrs.items() if k != "metadata"}
    df.attrs["source"] = "sim.csv"
    msg = _refused(df, zw)
    m = re.fullmatch(r"sim\.csv: GPS: expected the fixes on track 'zwartkops', found (\d+) % of "
                     r"their path within 30 m of its centreline \(expected 50 % or more\)", msg)
    assert m and int(m.group(1)) < 50, msg


# ---- length and another circuit ------------------------------------------------------------

def _flying(df: pd.DataFrame) -> pd.DataFrame:
    df.attrs["lap"] = {"number": 1, "kind": "flying"}
    return df


def test_a_flying_lap_of_another_circuit_is_refused_by_its_length(zw, kyalami):
    """A flying lap of Kyalami (4455 m) given for Zwartkops (2386 m): 87 % too long."""
    msg = _refused(_flying(kinematic_lap(kyalami, gps=False)), zw)
    assert msg == ("kinematic lap of kyalami: lap distance 4455 m, expected the track's 2386 m "
                   "+- 15 % (track 'zwartkops': another circuit, or --lap picked a partial lap)")


def test_a_log_of_another_circuit_without_gps_is_refused_by_its_corners(zw, kyalami):
    """Half a lap of Kyalami (no lap markers, no GPS): its ay does not follow Zwartkops's
    corners at any odometer scale within +-15 % (correlation near 0.2 where a lap of Zwartkops
    gives over 0.9)."""
    msg = _refused(kinematic_lap(kyalami, gps=False, laps=0.5), zw)
    m = re.search(r"ay_mps2: expected the corners of track 'zwartkops' .* found (\S+) over "
                  r"(\d+) m of log: another circuit", msg)
    assert m, msg
    assert float(m.group(1)) < 0.5 and abs(float(m.group(2)) - 0.5 * kyalami.length) < 5.0


@pytest.mark.parametrize("scale", [1.0 - 0.1, 1.0 + 0.1])
@pytest.mark.parametrize("gps", [True, False])
def test_an_odometer_inside_the_distance_scale_cause_is_not_refused(zw, scale, gps):
    """distance_scale is a catalogue cause (the odometer off by up to +-10 %): a flying lap
    at either end of its range passes the length check, on GPS and on the curvature match."""
    e = get_effect("distance_scale")
    assert (e.params[0].lo, e.params[0].hi) == (0.9, 1.1)       # the range this test covers
    assert LAP_LENGTH_TOL > 0.1
    notes, _ = check_inputs(_flying(kinematic_lap(zw, odometer_scale=scale, gps=gps)), zw)
    assert "checked" in notes[0], notes


@pytest.mark.parametrize("scale, gps, flying, expect", [
    (0.84, True, False, r"distance_m: 2003 m logged over 2384 m of track 'zwartkops' map-matched "
                        r"from GPS, expected within \+- 15 %"),
    (0.84, True, True, r"lap distance 2003 m, expected the track's 2386 m \+- 15 %"),
    (1.16, False, True, r"lap distance 2766 m, expected the track's 2386 m \+- 15 %"),
])
def test_an_odometer_past_the_tolerance_is_refused(zw, scale, gps, flying, expect):
    """Past +-15 %: 0.84 x 2384 m = 2003 m against the map-matched 2384 m (any log with GPS)
    or the track's 2386 m (a flying lap); 1.16 x 2384 m = 2766 m."""
    df = kinematic_lap(zw, odometer_scale=scale, gps=gps)
    msg = _refused(_flying(df) if flying else df, zw)
    assert re.search(expect, msg), msg


def test_a_partial_lap_is_not_held_to_the_track_length(zw):
    """A 700 m start of a lap (the diagnosis's 25 s laps) is not a lap: no length check."""
    notes, _ = check_inputs(kinematic_lap(zw, laps=0.3, gps=False), zw)
    assert "checked on ay" in notes[0]


# ---- too short -------------------------------------------------------------------------------

def test_a_log_under_200_m_is_refused(zw):
    """150 m of track (the first 6 % of a lap) is under the 200 m minimum."""
    df = kinematic_lap(zw, laps=150.0 / zw.length)
    msg = _refused(df, zw)
    assert re.fullmatch(r"kinematic lap of zwartkops: distance_m: expected at least 200 m of "
                        r"track to diagnose, found 1(49|50) m", msg), msg


# ---- channels a cause needs --------------------------------------------------------------------

def test_every_catalogue_cause_declares_its_channels():
    assert sorted(NEEDS) == sorted(e.name for e in CATALOGUE)


def test_a_log_without_lateral_channels_skips_the_causes_that_need_them(zw):
    """No ay and no steering: tyre_asymmetry and tyre_balance cannot be judged; the
    accelerometer bias still has ax; brakes without line pressures are still tried."""
    df = kinematic_lap(zw).drop(columns=["ay_mps2"])
    u = {c["name"]: c["unavailable"] for c in unavailable_causes(df)}
    assert u["tyre_asymmetry"] == "needs channel ay_mps2 or steering_wheel_angle_rad"
    assert u["tyre_balance"] == "needs channel steering_wheel_angle_rad or ay_mps2"
    assert "accelerometer_bias" not in u and "brakes" not in u and "tyre_grip" not in u


def test_a_gps_only_log_lists_every_cause_that_needs_an_accelerometer(zw):
    df = kinematic_lap(zw).drop(columns=["ax_mps2", "ay_mps2"])
    u = {c["name"]: c["unavailable"] for c in unavailable_causes(df)}
    assert u == {"tyre_asymmetry": "needs channel ay_mps2 or steering_wheel_angle_rad",
                 "tyre_balance": "needs channel steering_wheel_angle_rad or ay_mps2",
                 "accelerometer_bias": "needs channel ax_mps2 or ay_mps2"}
    # a channel logged as all-NaN is not a channel
    df["ax_mps2"] = np.nan
    assert "accelerometer_bias" in {c["name"] for c in unavailable_causes(df)}


def test_screening_does_not_try_an_unavailable_cause(zw, monkeypatch):
    """The screening stage skips the causes the log cannot judge: with a GPS-only log the three
    causes above are never screened (the screening of the others is recorded, not simulated)."""
    tried = []
    monkeypatch.setattr(screening, "residual", lambda base, al: np.zeros(4))
    monkeypatch.setattr(screening, "_screen_car",
                        lambda base, e, held: tried.append(e.name) or ({}, 0.0, [], 0.0, 0.0))
    monkeypatch.setattr(screening, "sensor_search",
                        lambda base, e, log, s: tried.append(e.name) or ({}, 0.0))
    monkeypatch.setattr(screening, "export_columns",
                        lambda base, e, th, log, s: tried.append(e.name) or (None, None))
    monkeypatch.setattr(screening, "lstsq_step", lambda J, r, e, th: ({}, 0.0))
    df = kinematic_lap(zw).drop(columns=["ax_mps2", "ay_mps2"])
    base = SimpleNamespace(measured=df, al=None, sim_log=None, pool=None)
    screening.screen(base)
    skipped = {e.name for e in CATALOGUE} - set(tried)
    assert skipped == {"tyre_asymmetry", "tyre_balance", "accelerometer_bias"}


def test_report_and_cli_text_name_the_channel_an_unavailable_cause_needs(tmp_path):
    from lmp2drake.cli.diagnose import _text

    u = [{"name": "tyre_asymmetry", "unavailable": "needs channel ay_mps2 or steering_wheel_angle_rad",
          "missing_channels": [["ay_mps2", "steering_wheel_angle_rad"]]}]
    r = {"verdict": "no_significant_discrepancy", "mode": "qss", "mode_note": "", "discrepancies": [],
         "causes": [], "unavailable_causes": u, "rms_before": {}, "rms_after": {}, "gain_pct": {},
         "distance_error_before_m": 0.0, "distance_error_after_m": 0.0, "notes": []}
    md = report_md(r, tmp_path)
    assert "| tyre_asymmetry | needs channel ay_mps2 or steering_wheel_angle_rad |" in md
    assert "  unavailable tyre_asymmetry: needs channel ay_mps2 or steering_wheel_angle_rad" \
        in _text(r).splitlines()


def test_a_gps_log_without_an_odometer_is_checked_for_direction_only(zw):
    """``lapcheck.check_track`` called on a log without distance_m (a GPS-only file read
    as it is): the course still follows the track (cosine +1 on the kinematic lap) and the
    note says the length was not checked, instead of a KeyError; the same log driven the
    other way is still refused."""
    from lmp2drake.analysis.lapcheck import check_track

    notes = check_track(kinematic_lap(zw).drop(columns=["distance_m"]), zw)
    assert len(notes) == 1 and "heading correlation 1.00" in notes[0], notes
    assert notes[0].endswith("length not checked (no distance_m channel)")
    with pytest.raises(InputError, match="opposite direction"):
        check_track(kinematic_lap(zw, reverse=True).drop(columns=["distance_m"]), zw)
