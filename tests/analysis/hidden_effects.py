"""Hidden-effect fixture helpers: a measured lap (MoTeC CSV) made with a cause the test knows."""
from __future__ import annotations

import numpy as np

from lmp2drake.analysis.correlate import model_lap
from lmp2drake.analysis.effects import get_effect
from lmp2drake.analysis.logger_model import export_log, logger_params, motec_metadata
from lmp2drake.analysis.logs.motec import write_motec_csv

CAR = "lmp2-2sds"
LAP_S = 25.0          # a short lap: start line, turn 1, the hairpin and the climb out of it
# Causes whose effect on the 25 s lap is below the nuisances and the logger noise get a full
# lap (the fast sweeper and the main straight, where downforce acts most):
# docs/diagnosis.md gives the numbers.
LAP_S_BY_EFFECT = {"downforce": 62.0}


def draw_magnitude(name: str, rng, share: tuple[float, float] = (0.4, 0.9)) -> dict[str, float]:
    """A magnitude per fitted key from the effect's range, ``share`` of the way from nominal
    to a range end (default at least 40 %: smaller ones hide under the nuisances;
    docs/diagnosis.md)."""
    e = get_effect(name)
    out = {}
    for p in e.fitted:
        side = rng.choice([-1.0, 1.0])
        end = p.hi if side > 0 else p.lo
        if end == p.nominal:
            end = p.lo if side > 0 else p.hi
        out[p.key] = float(p.nominal + rng.uniform(*share) * (end - p.nominal))
    return out


def lap_s(causes) -> float:
    """The truth-lap duration (s) for these causes (the longest any of them needs)."""
    return max([LAP_S] + [LAP_S_BY_EFFECT.get(n, LAP_S) for n in causes])


def nuisances(seed: int) -> dict[str, float]:
    """The truth lap's nuisances for ``seed``: the chassis mass off by up to +-0.5 % of 960 kg
    (``mass_kg``, added to it) and the drag by up to +-1 % (``cd_factor``, on ``cd_scale``).
    They are real model errors, the same physical parameters as ``mass`` and ``drag``: a
    fitted added mass is the cause's mass plus ``mass_kg``."""
    rng = np.random.default_rng(seed)
    return {"mass_kg": 960.0 * rng.uniform(-0.005, 0.005), "cd_factor": 1.0 + rng.uniform(-0.01, 0.01)}


def effective_truth(key: str, value: float, seed: int) -> float:
    """What the truth lap's car has for the cause parameter ``key`` set to ``value``, the
    nuisances included (:func:`nuisances`): the added mass plus the mass nuisance, the drag
    scale times the drag nuisance; any other key as given."""
    n = nuisances(seed)
    if key == "chassis.added_mass_kg":
        return value + n["mass_kg"]
    if key == "aero.cd_scale":
        return value * n["cd_factor"]
    return value


def make_measured(tmp_path, causes: dict[str, dict[str, float]], seed: int,
                  duration_s: float | None = None, *, extra: dict | None = None,
                  road: str = "smooth", name: str | None = None):
    """Truth lap with ``causes`` ({name: {key: value}}), nuisances, 20 Hz MoTeC CSV with noise;
    ``duration_s`` defaults to :func:`lap_s`. ``extra``: overrides the catalogue does not name
    (another driver as ``driver.*`` keys, ``tyre.rear_mu_scale``, ``tyre.property_file``);
    ``road``: the truth lap's road (``iri:<m/km>`` for a rough one; the diagnosis baseline is
    smooth)."""
    car_ov, sensor_ov = dict(extra or {}), {}
    for cname, mag in causes.items():
        e = get_effect(cname)
        (sensor_ov if e.target == "sensor" else car_ov).update(e.apply({}, mag))
    nuis = nuisances(seed)
    car_ov["chassis.mass_kg"] = 960.0 + nuis["mass_kg"]
    car_ov["aero.cd_scale"] = car_ov.get("aero.cd_scale", 1.0) * nuis["cd_factor"]
    res = model_lap(car=CAR, track=_track(), overrides=car_ov, road=road,
                    duration_s=duration_s or lap_s(causes))
    assert res.status == "ok", res.failure
    lp = logger_params(sensor_ov)
    df = export_log(res.log, rate_hz=20.0, noise=True, seed=seed, params=lp)
    path = tmp_path / f"measured_{name or seed}.csv"
    write_motec_csv(df, path, metadata=motec_metadata({"track": "zwartkops"}, lp, 20.0))
    return path


# ---- hidden cases from outside the fitted model (issue 14 item 5) ---------------------------
#: The driver of the issue's cautious-driver case: the nominal car at 86/80/94/95 % of the
#: limits (drive/brake/left/right; ours: 90/85/97/97) with a 0.5 s preview (ours 0.45 s).
CAUTIOUS_DRIVER = {"driver.drive": 0.86, "driver.brake": 0.80, "driver.corner_left": 0.94,
                   "driver.corner_right": 0.95, "driver.preview_time_s": 0.5}
CLASSES = ("single", "double", "triple", "driver", "out_of_catalogue")
OUT_OF_CATALOGUE = ("rough_road", "tyre_set", "rear_grip")
#: downforce is left out of the 25 s draws: its effect on the 25 s lap is under the logger
#: noise (docs/diagnosis.md, LAP_S_BY_EFFECT); every case is a 25 s lap to keep the cost down.
DRAWN_CAUSES = ("track_grade", "tyre_grip", "tyre_asymmetry", "tyre_longitudinal", "drag",
                "engine_power", "brakes", "mass", "wind", "accelerometer_bias",
                "distance_scale", "time_offset")


def _masked_magnitude(name: str, rng) -> dict[str, float]:
    """A smaller magnitude (20-35 % of the way to a range end): the masked cause of a
    multi-cause case, hidden behind the bigger ones."""
    return draw_magnitude(name, rng, (0.2, 0.35))


def _expected_causes(causes: dict) -> str:
    parts = []
    for n, mag in causes.items():
        e = get_effect(n)
        for p in e.fitted:
            dev = abs(mag[p.key] - p.nominal)
            parts.append(f"{n} {p.key}={mag[p.key]:.4g} +- {0.25 * dev:.3g}")
    return "car/sensor causes, all named: " + "; ".join(parts)


def draw_case(cls: str, rng, index: int, kind: str | None = None) -> dict:
    """One hidden case of class ``cls`` with its correct answer stated before it runs:
    ``expected`` (``causes``: the catalogue causes that must be named, each within 25 % of its
    deviation from nominal; ``no_car_cause``; ``not_explained``: no cause may be named as
    explaining it) and ``answer`` (the same in words)."""
    seed = int(rng.integers(1, 2**31 - 1))
    case = {"id": f"{index:02d}-{cls}", "class": cls, "seed": seed, "causes": {}, "extra": {},
            "road": "smooth", "masked": None, "lap_s": LAP_S}
    if cls in ("single", "double", "triple"):
        k = {"single": 1, "double": 2, "triple": 3}[cls]
        names = list(rng.choice(DRAWN_CAUSES, size=k, replace=False))
        for i, n in enumerate(names):
            masked = k > 1 and i == k - 1
            case["causes"][str(n)] = (_masked_magnitude if masked else draw_magnitude)(str(n), rng)
            if masked:
                case["masked"] = str(n)
        case["expected"] = "causes"
        case["answer"] = _expected_causes(case["causes"])
    elif cls == "driver":
        case["extra"] = {"driver.drive": float(rng.uniform(0.80, 0.95)),
                         "driver.brake": float(rng.uniform(0.75, 0.90)),
                         "driver.corner_left": float(rng.uniform(0.90, 0.97)),
                         "driver.corner_right": float(rng.uniform(0.90, 0.97)),
                         "driver.preview_time_s": float(rng.uniform(0.35, 0.6))}
        case["expected"] = "no_car_cause"
        case["answer"] = "no car cause (another driver: " + ", ".join(
            f"{k[7:]} {v:.3g}" for k, v in case["extra"].items()) + ")"
    else:
        kind = kind or str(rng.choice(OUT_OF_CATALOGUE))
        case["kind"] = kind
        if kind == "rough_road":
            case["road"] = f"iri:{rng.uniform(1.5, 3.0):.2f}"
            what = f"a rough road ({case['road']}) against the smooth model"
        elif kind == "tyre_set":
            case["extra"] = {"tyre.property_file": "modified-with-offsets-removed"}
            what = "the other bundled tyre set (modified-with-offsets-removed)"
        else:
            case["extra"] = {"tyre.rear_mu_scale": float(rng.uniform(0.92, 0.97))}
            what = (f"rear-only grip x{case['extra']['tyre.rear_mu_scale']:.3f} "
                    "(tyre_balance if the catalogue has it)")
        case["expected"] = "not_explained"
        case["answer"] = f"not explained by a catalogue cause: {what}"
    return case


def draw_cases(n: int, seed: int) -> list[dict]:
    """``n`` cases drawn with ``seed``: the classes in equal shares (every class present once
    ``n >= 5``) in a random order, the out-of-catalogue kinds in turn among their cases (each
    present once ``n >= 15``), each case's content drawn at random."""
    rng = np.random.default_rng(seed)
    classes = [CLASSES[i % len(CLASSES)] for i in range(n)]
    order = rng.permutation(n)
    kinds = list(rng.permutation(OUT_OF_CATALOGUE))
    out, k = [], 0
    for i, j in enumerate(order):
        kind = None
        if classes[j] == "out_of_catalogue":
            kind, k = str(kinds[k % len(kinds)]), k + 1
        out.append(draw_case(classes[j], rng, i, kind))
    return out


def make_case(tmp_path, case: dict):
    """The noisy MoTeC CSV of a drawn case."""
    return make_measured(tmp_path, case["causes"], case["seed"], duration_s=case["lap_s"],
                         extra=case["extra"], road=case["road"], name=case["id"])


_TRACK = []


def _track():
    from lmp2drake.track.files import load_track

    if not _TRACK:
        _TRACK.append(load_track("zwartkops"))
    return _TRACK[0]
