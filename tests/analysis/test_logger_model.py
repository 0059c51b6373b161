"""Logger model (issue 7): resampling, odometer, sensor effects, noise statistics, CLI export."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from lmp2drake.cli import main
from lmp2drake.analysis.logger_model import export_log, logger_params
from lmp2drake.analysis.logs.motec import read_motec_csv
from lmp2drake.core.units import GRAVITY


def _sim(T=20.0):
    t = np.arange(0, T + 1e-9, 0.01)
    v = 40.0 + 5.0 * np.sin(t)
    x = np.cumsum(v) * 0.01
    return pd.DataFrame({"time_s": t, "speed_mps": v, "x_m": x, "y_m": 0 * t, "ax_mps2": 5 * np.cos(t),
                         "ay_mps2": 0 * t, "engine_rpm": 6000 + 0 * t, "gear": 3 + 0 * t,
                         "throttle": 0.5 + 0 * t, "brake": 0 * t, "steering_wheel_angle_rad": 0 * t,
                         "distance_m": x})


def test_odometer_and_sensor_effects_are_exact_without_noise():
    sim = _sim()
    p = logger_params(["sensor.distance_scale=1.05", "sensor.ax_bias_g=0.05", "sensor.time_offset_s=0.2"])
    log = export_log(sim, rate_hz=20.0, noise=False, params=p)
    assert len(log) == 401
    # odometer = integral of 40 + 5 sin t over 20 s, times 1.05
    exact = (40 * 20 + 5 * (1 - np.cos(20.0))) * 1.05
    assert log["distance_m"].iloc[-1] == pytest.approx(exact, rel=1e-4)
    # ax bias 0.05 g on top of the (boxcar-filtered) 5 cos t
    i = 200
    assert log["ax_mps2"].iloc[i] - 5 * np.cos(10.0) == pytest.approx(0.05 * GRAVITY, abs=0.01)
    # the GPS speed reports v(t - 0.2)
    assert log["speed_mps"].iloc[i] == pytest.approx(40 + 5 * np.sin(9.8), abs=0.01)


def test_noise_has_the_stated_sigma():
    sim = _sim(200.0)
    a = export_log(sim, noise=True, seed=1)
    b = export_log(sim, noise=False)
    r = (a["ax_mps2"] - b["ax_mps2"]) / GRAVITY
    assert r.std() == pytest.approx(0.02, rel=0.05)


def test_cli_export_writes_a_motec_csv_that_reads_back(tmp_path):
    from lmp2drake.lap.log import write_log

    write_log(_sim(), tmp_path / "sim")
    out = tmp_path / "m.csv"
    assert main(["log", "export", str(tmp_path / "sim"), "--format", "motec-csv", "--rate-hz", "20",
                 "--set", "sensor.ay_bias_g=0.1", "--out", str(out)]) == 0
    back = read_motec_csv(out)
    assert back["ay_mps2"].mean() == pytest.approx(0.1 * GRAVITY, abs=0.002)
    assert main(["log", "export", str(tmp_path / "sim"), "--set", "sensor.nope=1", "--out", str(out)]) == 2


def test_vertical_accelerometer_is_logged_without_changing_the_other_channels_noise(tmp_path):
    """The vertical accelerometer (issue 14's road check) reads the specific force, +1 g at
    rest, with the accelerometers' 0.02 g noise; its noise has its own stream, so a log without
    the channel carries exactly the noise it carried before the channel existed."""
    sim = _sim(200.0)
    with_z = sim.assign(az_mps2=GRAVITY + 0.5 * np.sin(3.0 * sim["time_s"]))
    a = export_log(with_z, noise=True, seed=4)
    b = export_log(sim, noise=True, seed=4)
    clean = export_log(with_z, noise=False)
    for c in ("speed_mps", "ax_mps2", "steering_wheel_angle_rad", "gps_lat_deg"):
        assert np.array_equal(a[c].to_numpy(), b[c].to_numpy()), c
    assert "az_mps2" not in b
    assert clean["az_mps2"].mean() == pytest.approx(GRAVITY, abs=0.01)
    r = (a["az_mps2"] - clean["az_mps2"]) / GRAVITY
    assert r.std() == pytest.approx(0.02, rel=0.05)
    # MoTeC "G Force Vert" in G, read back in m/s^2
    from lmp2drake.analysis.logs.motec import write_motec_csv

    path = write_motec_csv(clean, tmp_path / "z.csv")
    assert "G Force Vert" in path.read_text().splitlines()[12]
    back = read_motec_csv(path)
    assert back["az_mps2"].to_numpy() == pytest.approx(clean["az_mps2"].to_numpy(), abs=1e-3)
