"""Write ``tests/data/simulated/zwartkops-2sds-lap-5hz.csv``: one simulated lap as a logger logs it.

The 2 SDS car (``lmp2-2sds``, nominal) on flat Zwartkops from the line for 63.5 s (a flying
start; one lap and a little over the line; the diagnosis baseline's set-up,
:func:`lmp2drake.analysis.correlate.model_lap`),
exported through the logger model with its noise (seed 14) at 5 Hz to keep the file small, as a
MoTeC CSV of the channels the bad-input tests need (time, distance, speed, ax, ay, steering,
GPS). The tests read it as a measured log and play it backwards (no simulation in the tests).

Usage (about 2 minutes)::

    PYTHONPATH=. python tests/data/make_simulated_lap.py
"""
from __future__ import annotations

from pathlib import Path

from lmp2drake.analysis.correlate import model_lap
from lmp2drake.analysis.logger_model import export_log, logger_params, motec_metadata
from lmp2drake.analysis.logs.motec import write_motec_csv
from lmp2drake.track.files import load_track

OUT = Path(__file__).resolve().parent / "simulated" / "zwartkops-2sds-lap-5hz.csv"
CHANNELS = ("time_s", "distance_m", "speed_mps", "ax_mps2", "ay_mps2", "steering_wheel_angle_rad",
            "gps_lat_deg", "gps_lon_deg")


def main() -> None:
    res = model_lap(car="lmp2-2sds", track=load_track("zwartkops"), duration_s=63.5)
    assert res.status == "ok", res.failure
    lp = logger_params({})
    df = export_log(res.log, rate_hz=5.0, noise=True, seed=14, params=lp)
    df = df[[c for c in CHANNELS if c in df]]
    OUT.parent.mkdir(exist_ok=True)
    write_motec_csv(df, OUT, metadata=motec_metadata({"track": "zwartkops", "car": "lmp2-2sds"},
                                                     lp, 5.0))
    print(OUT, len(df), "rows")


if __name__ == "__main__":
    main()
