"""The compiled QSS loops (lmp2drake/driver/qss_kernel.py, issue 19: warm set-up).

- The table lookup of an MF tyre's peaks is ``np.interp`` to the last bit (numpy is the
  independent implementation), inside, outside and on the knots.
- Compiled and interpreted are the same numbers: the envelope and the profile computed with
  ``LMP2DRAKE_NO_JIT=1`` (the kernel run as plain Python, in a subprocess) equal the compiled
  ones bit for bit (no fast-math, the same operand order).
- What a DOE can and cannot reuse: the envelope depends on the springs (the quasi-static ride
  pitch under aero load sets the downforce) but not on the dampers or the anti-roll bars (no
  suspension dynamics in the envelope), so a profile cache per study worker would hit only
  for damper/ARB-only studies; the committed studies vary springs in every run.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lmp2drake.driver.qss_kernel import interp1
from lmp2drake.driver.speed_profile import DOE, GGVEnvelope, speed_profile
from lmp2drake.track.files import load_track
from lmp2drake.vehicle.model import VehicleModel
from lmp2drake.vehicle.params import load_car

ROOT = Path(__file__).resolve().parents[2]
TABLES = ("ay_max_table", "f_engine", "f_drive_tyre", "f_brake_torque", "f_brake_tyre",
          "f_resist", "pitch_deg")


def test_interp1_is_numpy_interp_bit_for_bit():
    rng = np.random.default_rng(3)
    xp = np.cumsum(rng.uniform(0.1, 2.0, 41))
    fp = rng.normal(0.0, 5e3, 41)
    x = np.concatenate([rng.uniform(xp[0] - 3.0, xp[-1] + 3.0, 2000), xp, [xp[0], xp[-1]]])
    got = np.array([interp1(float(v), xp, fp) for v in x])
    assert got.tobytes() == np.interp(x, xp, fp).tobytes()


def _envelope_and_profile(car: str, overrides: list[str]):
    veh = VehicleModel.build(load_car(car, overrides))
    env = GGVEnvelope.from_vehicle(veh)
    _, v = speed_profile(load_track("zwartkops"), env, DOE, step="heun_start")
    return env, v


_CHILD = """
import sys, numpy as np
from lmp2drake.core import jit
assert not jit.ENABLED
sys.path.insert(0, {here!r})
from test_qss_kernel import TABLES, _envelope_and_profile
env, v = _envelope_and_profile("lmp2-3sds", ["front.spring_N_per_mm=90"])
np.savez({out!r}, v=v, **{{k: getattr(env, k) for k in TABLES}})
"""


@pytest.mark.slow
def test_compiled_equals_interpreted_bit_for_bit(tmp_path):
    out = tmp_path / "plain.npz"
    env = dict(os.environ, LMP2DRAKE_NO_JIT="1", PYTHONPATH=str(ROOT))
    subprocess.run([sys.executable, "-c", _CHILD.format(here=str(Path(__file__).parent),
                                                        out=str(out))],
                   check=True, env=env, cwd=ROOT, timeout=900)
    plain = np.load(out)
    env_c, v_c = _envelope_and_profile("lmp2-3sds", ["front.spring_N_per_mm=90"])
    for k in TABLES:
        assert getattr(env_c, k).tobytes() == plain[k].tobytes(), k
    assert v_c.tobytes() == plain["v"].tobytes()


def test_envelope_depends_on_springs_not_on_dampers_or_arbs():
    base, v_base = _envelope_and_profile("lmp2-3sds", [])
    damped, v_damped = _envelope_and_profile(
        "lmp2-3sds", ["front.damper_scale=1.5", "rear.third_damper_Ns_per_mm=4", "rear.arb_Nm_per_deg=0"])
    for k in TABLES:
        assert getattr(damped, k).tobytes() == getattr(base, k).tobytes(), k
    assert v_damped.tobytes() == v_base.tobytes()
    # A softer front spring lets the aero load pitch the nose down more at speed (alpha_p
    # falls), which moves the downforce and the limits: a different envelope and profile.
    soft, v_soft = _envelope_and_profile("lmp2-3sds", ["front.spring_N_per_mm=69"])
    fast = base.v > 60.0
    assert np.all(soft.pitch_deg[fast] < base.pitch_deg[fast])
    assert not np.array_equal(soft.ay_max_table, base.ay_max_table)
    assert not np.array_equal(v_soft, v_base)
