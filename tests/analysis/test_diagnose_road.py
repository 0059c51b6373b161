"""The road check and the made-worse test of the diagnosis (issue 14 item 4)."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from lmp2drake.analysis.diagnose.ranking import P_WORSE, worse_channels
from lmp2drake.analysis.diagnose.road import NEEDS, Z_ROUGH, excess_vertical, road_check
from lmp2drake.core.units import GRAVITY

RATE = 20.0


def _az(T=25.0, extra_g=0.0, noise_g=0.02, seed=0):
    """(measured, model) vertical accelerations at 20 Hz: the model's own content (a 1 Hz
    heave of 0.05 g and a 4 Hz transient of 0.015 g), the measured one with white noise and a
    6 Hz vibration of RMS ``extra_g`` the model lacks."""
    t = np.arange(0.0, T, 1.0 / RATE)
    rng = np.random.default_rng(seed)
    own = GRAVITY * (1.0 + 0.05 * np.sin(2 * math.pi * 1.0 * t) + 0.015 * np.sin(2 * math.pi * 4.0 * t))
    meas = own + GRAVITY * (extra_g * math.sqrt(2.0) * np.sin(2 * math.pi * 6.0 * t + 0.3)
                            + rng.normal(0.0, noise_g, t.size))
    ax = GRAVITY * rng.normal(0.0, noise_g, t.size)            # the other accelerometers: noise only
    ay = GRAVITY * (0.3 * np.sin(0.5 * t) + rng.normal(0.0, noise_g, t.size))
    return (pd.DataFrame({"time_s": t, "az_mps2": meas, "ax_mps2": ax, "ay_mps2": ay}),
            pd.DataFrame({"time_s": t, "az_mps2": own}))


def test_the_excess_vertical_acceleration_is_what_the_model_lacks():
    """A 6 Hz vibration of 0.05 g RMS on top of the model's own content and 0.02 g of white
    noise comes out as 0.05 g of excess (the noise and the model's 4 Hz content removed);
    without it the excess is under the 4-sigma bound."""
    m, s = _az(extra_g=0.05)
    e = excess_vertical(m, s, RATE)
    assert e["excess_g"] == pytest.approx(0.05, rel=0.12)
    assert e["z"] > Z_ROUGH
    for seed in range(5):
        m0, s0 = _az(extra_g=0.0, seed=seed)
        assert excess_vertical(m0, s0, RATE)["z"] < Z_ROUGH


def test_a_log_without_vertical_acceleration_is_not_checked():
    class B:
        measured = pd.DataFrame({"time_s": [0.0, 0.05], "speed_mps": [1.0, 1.0]})
        model = pd.DataFrame({"time_s": [0.0, 0.05], "az_mps2": [9.8, 9.8]})
        rate_hz = 20.0

    r = road_check(B(), 100.0, 50)
    assert r == {"available": False, "needs": NEEDS, "rougher_than_model": False, "matters": False}
    B.measured = B.measured.assign(az_mps2=[9.8, 9.8])
    B.rate_hz = 5.0                       # Nyquist 2.5 Hz: under the band
    assert road_check(B(), 100.0, 50)["available"] is False


def test_a_channel_made_significantly_worse_is_named():
    """Hand calculation: 500 grid samples 2 m apart over a 20 m correlation length are 50
    effective samples; a raw RMS rising from 1.0 to 1.2 with 2 fitted parameters gives
    F = ((1.44 - 1) / 2) / (1.44 / 48) = 7.33, p = 0.0016 < 0.01; a rise to 1.05 gives
    F = 2.23, p = 0.12. The model-part rule alone (a rise over the noise, 0.07) passes both."""
    def errors(after):
        return {"rms_model_before": {"ax_mps2": 1.0}, "rms_model_after": {"ax_mps2": 1.0 + 0.5 * (after - 1)},
                "noise_rms": {"ax_mps2": 0.5}, "rms_before": {"ax_mps2": 1.0},
                "rms_after": {"ax_mps2": after}}

    w = worse_channels(errors(1.2), k=2, n_grid=500, step_m=2.0)
    assert [x["channel"] for x in w] == ["ax_mps2"]
    F = ((1.44 - 1.0) / 2) / (1.44 / 48)
    assert F == pytest.approx(7.333, abs=1e-3)
    assert w[0]["p_value_worse"] == pytest.approx(0.0016, abs=2e-4)
    assert w[0]["p_value_worse"] < P_WORSE
    assert worse_channels(errors(1.05), k=2, n_grid=500, step_m=2.0) == []
    assert worse_channels(errors(1.2)) == []           # without k: the model-part rule only


def test_a_rough_road_is_found_and_its_iri_estimated(tmp_path):
    """The truth lap on an IRI 2.0 m/km road (the scenario's realisation, seed 0) against the
    smooth baseline: the road check calls it rougher than the model's, estimates the IRI from
    another realisation (seed 7) within 20 % (the band power of ~1000 m of random road varies by
    about 8 % between realisations, 4 % in RMS, and the response is linear in the amplitude),
    and finds that it matters for the lap; the same car on the smooth road is not rougher.
    Four 25 s simulations."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from hidden_effects import CAR, _track, make_measured

    from lmp2drake.analysis.diagnose.residuals import objective, simulate_baseline
    from lmp2drake.analysis.logs.motec import read_motec_csv

    track = _track()
    rough = read_motec_csv(make_measured(tmp_path, {}, 5, 25.0, road="iri:2.0", name="rough"))
    base = simulate_baseline(rough, CAR, track, {}, None)
    sse0, n_eff = objective(base.al)
    r = road_check(base, sse0, n_eff)
    assert r["available"] and r["rougher_than_model"], r
    assert r["iri_estimate_m_per_km"] == pytest.approx(2.0, rel=0.2), r
    assert r["matters"], r
    smooth = read_motec_csv(make_measured(tmp_path, {}, 5, 25.0, name="smooth"))
    base.measured = smooth      # the same baseline lap: only the measured log changes
    r0 = road_check(base, sse0, n_eff)
    assert r0["available"] and not r0["rougher_than_model"], r0


def test_a_fitted_grade_is_not_read_as_road(tmp_path):
    """A smooth road with the track's elevation at 35 % (the session-7 table's case 01 has a
    grade of 0.347) against the flat baseline: the crests and dips add vertical acceleration
    in the band, so against the baseline the check calls the road rougher (z 10.5 on case
    01); against the model with the grade (what the diagnosis checks: the extended model) it
    does not."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from hidden_effects import CAR, _track, make_measured

    from lmp2drake.analysis.correlate import model_lap
    from lmp2drake.analysis.diagnose.residuals import align_model, export_model, objective, simulate_baseline
    from lmp2drake.analysis.logs.motec import read_motec_csv

    grade = {"environment.elevation_scale": 0.35}
    meas = read_motec_csv(make_measured(tmp_path, {"track_grade": {"environment.elevation_scale": 0.35}},
                                        8, 25.0, name="grade"))
    base = simulate_baseline(meas, CAR, _track(), {}, None)
    sse0, n_eff = objective(base.al)
    assert excess_vertical(base.measured, base.model, base.rate_hz)["z"] > Z_ROUGH
    ext = model_lap(car=CAR, track=_track(), overrides=grade, duration_s=base.duration_s).log
    al = align_model(meas, export_model(base, ext, {}))
    r = road_check(base, sse0, n_eff, sim_log=ext, car_ov=grade, al=al)
    assert r["available"] and r["against"] == "extended model"
    assert not r["rougher_than_model"], r


def test_a_failed_rough_road_lap_leaves_the_verdict_to_the_rest(tmp_path, monkeypatch):
    """A rough measured road (IRI 2.0) whose rough-road model lap fails: the check still
    reports the measured excess (rougher than the model's), records why it could not finish,
    and does not say the road matters, so the verdict is the rest of the diagnosis's; the
    diagnosis does not end. Two 25 s simulations."""
    import sys
    from pathlib import Path
    from types import SimpleNamespace

    sys.path.insert(0, str(Path(__file__).parent))
    from hidden_effects import CAR, _track, make_measured

    from lmp2drake.analysis.diagnose import road as road_mod
    from lmp2drake.analysis.diagnose.residuals import objective, simulate_baseline
    from lmp2drake.analysis.logs.motec import read_motec_csv

    rough = read_motec_csv(make_measured(tmp_path, {}, 5, 25.0, road="iri:2.0", name="rough"))
    base = simulate_baseline(rough, CAR, _track(), {}, None)
    sse0, n_eff = objective(base.al)
    monkeypatch.setattr(road_mod, "model_lap", lambda **kw: SimpleNamespace(
        status="failed", failure="the car left the track at 412 m", log=None))
    r = road_check(base, sse0, n_eff)
    assert r["available"] and r["rougher_than_model"], r
    assert not r["matters"]
    assert "IRI 1 m/km failed: the car left the track at 412 m" in r["failed"]
    assert "iri_estimate_m_per_km" not in r
