"""Bench: a full diagnosis of a 62 s lap with the whole catalogue (targets: <= 600 s on 2
cores, issue 7; <= 120 s, issue 19).

The measured lap is the 2 SDS car with tyre.mu_scale = 0.9 hidden, nuisances (+0.3 % mass,
-0.5 % Cd) and 20 Hz logger noise. Prints the wall time of the truth lap, the diagnosis and
its simulations: how many, their summed integration wall (on all workers) against the
diagnosis's elapsed wall, i.e. what the worker pool saved. Run:
.venv/bin/python bench/bench_diagnose.py [--workers 2]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from lmp2drake.analysis.correlate import model_lap
from lmp2drake.analysis.diagnose import diagnose
from lmp2drake.analysis.logger_model import export_log, logger_params, motec_metadata
from lmp2drake.analysis.logs.motec import read_motec_csv, write_motec_csv
from lmp2drake.track.files import load_track

TARGET_S = 600.0
TARGET_19_S = 120.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    print(f"load average at start {os.getloadavg()[0]:.2f}; {a.workers} worker(s)")
    tr = load_track("zwartkops")
    t0 = time.perf_counter()
    res = model_lap(car="lmp2-2sds", track=tr, duration_s=62.0,
                    overrides={"tyre.mu_scale": 0.9, "chassis.mass_kg": 962.9, "aero.cd_scale": 0.995})
    t_truth = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        lp = logger_params()
        p = write_motec_csv(export_log(res.log, rate_hz=20, noise=True, seed=1, params=lp),
                            Path(tmp) / "m.csv", metadata=motec_metadata(res.log.attrs, lp, 20))
        t0 = time.perf_counter()
        c0 = time.process_time()
        d = diagnose(read_motec_csv(p), car="lmp2-2sds", track=tr, out_dir=Path(tmp) / "diag",
                     workers=a.workers)
        t_diag = time.perf_counter() - t0
        c_diag = time.process_time() - c0
    print(f"truth lap (62 s simulated): {t_truth:7.1f} s wall")
    print(f"diagnosis, whole catalogue: {t_diag:7.1f} s wall (targets <= {TARGET_S:.0f} s, "
          f"issue 7; <= {TARGET_19_S:.0f} s, issue 19)")
    print(f"  {d['simulations']} simulations, {d['simulation_wall_s']:.1f} s of simulation wall "
          f"summed over the workers ({d['simulation_wall_s'] / t_diag:.2f}x the elapsed wall); "
          f"{c_diag:.1f} CPU s in the main process")
    print(f"verdict {d['verdict']}, winners {d['winners']}, fitted {d['extended_overrides']}, "
          f"speed gain {d['gain_pct']['speed_mps']:.0f} % on the model part "
          f"(raw {d['gain_pct_raw']['speed_mps']:.0f} %; logger noise {d['noise_rms']['speed_mps']:.3f} m/s)")


if __name__ == "__main__":
    main()
