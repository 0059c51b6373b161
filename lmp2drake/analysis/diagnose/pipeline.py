"""The diagnosis pipeline: baseline, discrepancies, screening, fit, ranking, outputs.

Algorithm (docs/diagnosis.md); each stage has its own module:

0. **Inputs** (:mod:`.inputs`), before any simulation: a log under 200 m, driven the
   opposite way round the track or of another length (GPS map-matching, else ay against the
   track's curvature) is refused with one line; causes whose channels the log lacks are
   listed as unavailable (``{"name", "unavailable": "needs channel X"}``) and not tried.
1. **Discrepancies** (:mod:`.residuals`). The baseline car is simulated for the measured
   duration and passed through the logger model (:mod:`lmp2drake.analysis.logger_model`, no
   noise), so both logs are "logged" the same way; they are aligned by odometer distance. Each
   residual channel is smoothed over ``SMOOTH_M`` and flagged where it exceeds the larger of
   the model tolerance ``TOLERANCE`` and 3 sigma of the measurement noise (estimated from the
   measured channel's sample-to-sample scatter).
2. **Screening** (:mod:`.screening`, on the local surfaces of :mod:`.surface`). Every
   available car cause is simulated (full simulation, our driver on the QSS profile of the
   candidate car) half-way from nominal to each range end (the wind as its two velocity
   components); a quadratic SSE surface through those points gives a first magnitude and the
   predicted drop of the normalised SSE (capped at twice the drop seen at a probe). Sensor
   causes re-export the baseline log. The objective channels are speed, ax, ay and the
   steering-wheel angle (``OBJECTIVE``).
3. **Fit** (:mod:`.fitting`). The plausible causes (up to ``MAX_FITTED``) are fitted with the
   full simulation in the loop: Gauss-Newton / Levenberg-Marquardt steps on the residual
   vector with a forward-difference Jacobian (``FIT_STEP``, at most ``FIT_ITERATIONS``
   Jacobians), sensor causes by grid + Brent or Gauss-Newton on re-exports of the simulated
   log. Simulations are cached per set of car overrides.
4. **Forward selection** (:mod:`.ranking`). Stages 2-3 run again after each accepted
   cause, against the extended model (the accepted causes' values held). A cause is accepted
   only when it is significant itself: the F-test of the extended model against the
   previous one at ``P_SIGNIFICANT`` with the effective sample count (residuals are
   correlated over ``CORRELATION_M``) and a lower AIC, the same test still passing with the
   200 m block of its largest gain left out (a car or logger cause), and a distance from
   nominal beyond the model tolerance (2 % of its range; mass and drag counted beyond the
   +-0.5 % / +-1 % nuisances). Stops when nothing significant is left
   or at ``MAX_CAUSES``. From the second step, a car cause the held ones mask (its
   linearised drop with the held causes free beyond its drop with them held by a drop that
   would be significant, :mod:`.masked`) is also fitted with the held causes free; after a refit each held cause
   must still be significant beside the others (``ranking.backward_check``). Where the capability gate (:func:`.capability.driver_gate`) finds
   the measured car's responses equal to the current model's and the driver's choices not,
   the driver's limit fractions and preview (``effects.DRIVER_NUISANCE``) are fitted beside
   that step's causes and compete on the same test.
5. **Joint refit and uncertainty** (:mod:`.identifiability`). The winners are refitted
   together from their sequential values; a fresh Jacobian there gives each parameter's
   1-sigma (the largest of the covariance scaled by the residual variance per effective
   sample, the same on the residual's own effective sample count, the profile and the
   family's half-width; the nuisances' shift in quadrature), each cause's
   correlation matrix and a profile check; a trade-off (|correlation| > 0.9 or a flat
   profile) is reported as ``identifiable: false`` with the family of solutions and the
   channels that would separate them. A winner whose parameters lie within ``Z_NAMED`` (3)
   reported sigma of nominal is removed and the rest refitted without it.
5b. **Road** (:mod:`.road`). The measured vertical acceleration against the extended model's: a
   road rougher than the model's smooth one that changes the lap significantly makes the
   verdict ``unexplained`` (the catalogue has no road roughness). So does a car cause
   fitted at an end of its range (``ranking.at_range_end``).
6. **Outputs** (:mod:`.outputs`): RMS before/after per channel of the jointly refitted
   model and the distance error.
7. **Driver** (:mod:`.capability`). The car's responses a driver cannot fake (steering for
   an ay at a speed, ax for a brake pressure, ax for a throttle) measured against the
   baseline's and against each named car cause's own lap; the driver's choices per corner.
   When the car is unchanged and every named car cause is contradicted (or the driver
   nuisance was accepted and no car cause stands beside it), the verdict is ``driver``, with
   the corners where the driver left the most time.
"""
from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path
from typing import Mapping

import pandas as pd

from lmp2drake.analysis.correlate import check_measured
from lmp2drake.analysis.diagnose.capability import (
    driver_choices_moved,
    driver_gate,
    driver_section,
)
from lmp2drake.analysis.diagnose.inputs import check_inputs
from lmp2drake.analysis.diagnose.outputs import error_summary, write_outputs
from lmp2drake.analysis.diagnose.parallel import SimPool, default_workers
from lmp2drake.analysis.diagnose.ranking import (
    forward_select,
    joint_refit,
    ranked_causes,
    verdict,
)
from lmp2drake.analysis.diagnose.residuals import discrepancies, objective, simulate_baseline
from lmp2drake.analysis.diagnose.road import road_check
from lmp2drake.core.errors import InputError

MODE_NOTE = ("our driver on the QSS profile of each candidate car, full simulation "
             "for every car cause (screening and fit); sensor causes on re-exports "
             "of the simulated log; the measured lap is compared after the same "
             "logger model, aligned by odometer")


def diagnose(measured: pd.DataFrame, *, car: str, track, overrides: Mapping[str, float] | None = None,
             out_dir=None, progress=None, workers: int | None = None) -> dict:
    """The diagnosis of ``measured``; writes ``diagnosis.json``, ``report.md``, plots and the
    extended parameter file into ``out_dir`` when given. Returns the diagnosis dict.

    ``workers``: processes that simulate the laps known in advance (screening probes,
    Jacobian columns; :mod:`.parallel`); default one per core (at most 4), 1 = all in this
    process. The result does not depend on it."""
    workers = default_workers() if workers is None else workers
    if workers < 1 or workers != int(workers):
        raise InputError(f"diagnose: workers: expected an integer >= 1, found {workers!r}")
    with SimPool(int(workers), track) if workers > 1 else nullcontext() as pool:
        return _diagnose(measured, car, track, overrides, out_dir, progress, pool)


def _diagnose(measured, car, track, overrides, out_dir, progress, pool) -> dict:
    say = progress or (lambda msg: None)
    notes = check_measured(measured, track)
    track_notes, unavailable = check_inputs(measured, track)    # before any simulation
    notes += track_notes
    ov = dict(overrides or {})
    base = simulate_baseline(measured, car, track, ov, say)
    base.pool = pool
    sse0, n_eff = objective(base.al)
    disc = discrepancies(base.al, measured)
    result = {"verdict": "no_significant_discrepancy", "discrepancies": disc, "causes": [],
              "screening": [], "unavailable_causes": unavailable, "notes": notes,
              "baseline_sse": sse0, "n_effective": n_eff, "mode": "qss", "mode_note": MODE_NOTE}
    winners, al_after, sim_after = [], base.al, base.sim_log
    if disc:
        pairs, swaps = [], []
        winners, fits, screenings, gates = forward_select(base, sse0, n_eff, say,
                                                          driver_gate=driver_gate(base, measured),
                                                          driver_check=lambda held, log:
                                                          driver_choices_moved(base, held, log),
                                                          pair_log=pairs, swap_log=swaps)
        result["driver_gate"] = gates
        result["pair_searches"] = pairs
        result["swap_checks"] = swaps
        result["screening"] = screenings[0]
        result["screening_steps"] = screenings
        winners, joint, al_after, sim_after = joint_refit(base, winners, sse0, n_eff, say)
        result["causes"] = ranked_causes(base, fits, winners, sse0, n_eff, joint)
        result["joint_fit"] = joint
    result.update(error_summary(base, winners, al_after, sim_after))
    road = None
    if disc:    # against the extended model: a fitted grade's crests are not road (road.py)
        ext = result["extended_overrides"]
        road = road_check(base, sse0, n_eff, say, sim_after,
                          dict(ext["car"]) | dict(result.get("driver_nuisance") or {}),
                          ext["sensor"], al_after)
    result["road"] = road
    if disc:
        result.update(verdict(base, measured, disc, winners, al_after, result["joint_fit"], result,
                              road))
    result.update(driver_section(base, measured, result))   # issue 14 item 3: capability.py
    if out_dir is not None:
        write_outputs(result, base, al_after, Path(out_dir), ov)
    return result
