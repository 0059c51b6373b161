"""The diagnosis's laps on worker processes (issue 19, lmp2drake.analysis.diagnose.parallel).

A lap is a deterministic function of its inputs, so a lap simulated in a worker process must
be the same, bit for bit, as the one the diagnosis would simulate in its own process; and a
set of overrides the simulation rejects must not be cached (the serial path raises it)."""
from __future__ import annotations

import pandas as pd
import pytest

from lmp2drake.analysis.correlate import model_lap
from lmp2drake.analysis.diagnose.parallel import SimPool, default_workers
from lmp2drake.analysis.diagnose.residuals import Baseline, _key, prefetch
from lmp2drake.core.errors import InputError
from lmp2drake.track.files import load_track

from hidden_effects import CAR

DURATION_S = 3.0


@pytest.fixture(scope="module")
def track():
    return load_track("zwartkops")


def _base(track, pool):
    return Baseline(measured=None, car=CAR, track=track, overrides={"chassis.added_mass_kg": 5.0},
                    duration_s=DURATION_S, rate_hz=20.0, sim_log=None, model=None, al=None,
                    pool=pool)


def test_worker_laps_equal_the_serial_laps_bit_for_bit(track):
    sets = [{"tyre.mu_scale": 0.9}, {"aero.cd_scale": 1.1}, {"tyre.mu_scale": 0.9}]
    with SimPool(2, track) as pool:
        base = _base(track, pool)
        assert prefetch(base, sets) == 2          # the repeated set is simulated once
    assert [e["overrides"] for e in base.evaluations] == sets[:2]   # in the order given
    for ov in sets[:2]:
        serial = model_lap(car=CAR, track=track, overrides=base.overrides | ov,
                           duration_s=DURATION_S).log
        pd.testing.assert_frame_equal(base.cache[_key(ov)], serial, check_exact=True)
    # the two set-ups differ: less grip and more drag both slow the car within 3 s
    a, b = (base.cache[_key(ov)] for ov in sets[:2])
    assert not a["speed_mps"].equals(b["speed_mps"])


def test_a_rejected_set_is_left_to_the_serial_path(track):
    with SimPool(2, track) as pool:
        base = _base(track, pool)
        n = prefetch(base, [{"tyre.mu_scale": 0.95}, {"tyre.mu_scale": -1.0}])
    assert n == 1 and _key({"tyre.mu_scale": -1.0}) not in base.cache
    with pytest.raises(InputError):
        model_lap(car=CAR, track=track, overrides={"tyre.mu_scale": -1.0}, duration_s=1.0)


def test_no_pool_or_a_single_lap_runs_nothing_ahead(track):
    assert prefetch(_base(track, None), [{"tyre.mu_scale": 0.9}, {"aero.cd_scale": 1.1}]) == 0


def test_workers_setting_is_checked(monkeypatch):
    monkeypatch.setenv("LMP2DRAKE_DIAGNOSE_WORKERS", "two")
    with pytest.raises(InputError, match="LMP2DRAKE_DIAGNOSE_WORKERS: expected a whole number"):
        default_workers()
    monkeypatch.setenv("LMP2DRAKE_DIAGNOSE_WORKERS", "3")
    assert default_workers() == 3
