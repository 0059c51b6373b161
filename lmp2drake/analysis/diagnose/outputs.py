"""Diagnosis stage 5: the errors before and after, and the files written.

RMS before/after per channel (and its model part, the logger's white noise removed), the
distance error, the extended car and logger files, the overlay plots, ``diagnosis.json``
and ``report.md``.
"""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import yaml

from lmp2drake.analysis.correlate import aligned_noise, channel_stats, headline, plot_overlays
from lmp2drake.analysis.diagnose.residuals import Baseline, export_model, lateral_signature
from lmp2drake.analysis.effects import key_exists
from lmp2drake.core.config import to_dict
from lmp2drake.core.jsonable import jsonable
from lmp2drake.vehicle.params import load_car
from lmp2drake.core import atomic


def error_summary(base: Baseline, winners: list[dict], al_after: pd.DataFrame,
                  sim_after: pd.DataFrame) -> dict:
    """The lateral signature, the RMS error per channel before and after the winners (raw and
    its model part), the gains (%), the distance error, the winners' overrides and the
    simulation count."""
    measured, track = base.measured, base.track
    result = {}
    noise = aligned_noise(measured, base.al)
    before = channel_stats(base.al, noise)
    after = channel_stats(al_after, noise)
    result["lateral_signature"] = {"baseline": lateral_signature(base.al, track),
                                   "extended": lateral_signature(al_after, track)}
    result["rms_before"] = {c: v["rms"] for c, v in before.items()}
    result["rms_after"] = {c: after[c]["rms"] for c in before if c in after}
    # The gain is measured on the model's part of the RMS error: the logger's white noise
    # (estimated from the measured log alone, correlate.aligned_noise) is removed from both.
    result["noise_rms"] = {c: v.get("noise_rms", 0.0) for c, v in before.items()}
    result["rms_model_before"] = {c: v.get("rms_model", v["rms"]) for c, v in before.items()}
    result["rms_model_after"] = {c: after[c].get("rms_model", after[c]["rms"])
                                 for c in before if c in after}

    def _gain(b: float, a: float) -> float:
        return 100.0 * (1.0 - a / b) if b > 0 else 0.0

    result["gain_pct"] = {c: _gain(result["rms_model_before"][c], result["rms_model_after"][c])
                          for c in result["rms_after"]}
    result["gain_pct_raw"] = {c: _gain(result["rms_before"][c], result["rms_after"][c])
                              for c in result["rms_after"]}
    sensor_w, car_w, driver_w = {}, {}, {}
    for w in winners:
        {"sensor": sensor_w, "driver": driver_w}.get(w["effect"].target, car_w).update(w["theta"])
    h_before = headline(measured, base.model)
    h_after = headline(measured, export_model(base, sim_after, sensor_w))
    result["distance_error_before_m"] = h_before["distance_error_m"]
    result["distance_error_after_m"] = h_after["distance_error_m"]
    result["winners"] = [w["name"] for w in winners]
    result["extended_overrides"] = {"car": car_w, "sensor": sensor_w}
    if driver_w:        # the driver nuisance: not the car's, kept out of extended_car.yaml
        result["driver_nuisance"] = driver_w
    result["simulations"] = len(base.evaluations)
    result["simulation_wall_s"] = float(sum(e["wall_s"] for e in base.evaluations))
    return result


def write_outputs(result: dict, base: Baseline, al_after, out: Path, ov: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    car_ov = dict(ov)
    car_ov.update(result["extended_overrides"]["car"])
    note = ""
    if "environment.elevation_scale" in car_ov and not key_exists("environment.elevation_scale"):
        scale = car_ov.pop("environment.elevation_scale")
        note = (f"# environment.elevation_scale = {scale:.3f}: the car model has no such key yet; "
                f"simulate with the track's elevation (omit --no-elevation)\n")
    car = load_car(base.car, car_ov)
    path = out / "extended_car.yaml"
    header = (f"# Extended model from lmp2drake diagnose (winners: {', '.join(result['winners']) or 'none'})\n"
              f"# overrides on {base.car}: {json.dumps(result['extended_overrides'])}\n" + note)
    atomic.write_text(path, header + yaml.safe_dump(to_dict(car), sort_keys=False))
    result["extended_model"] = str(path)
    if result["extended_overrides"]["sensor"]:
        lp = out / "extended_logger.yaml"
        atomic.write_text(lp, "# sensor corrections for lmp2drake log export --set\n" +
                      yaml.safe_dump({"sensor": result["extended_overrides"]["sensor"]}))
        result["extended_logger"] = str(lp)
    plots = plot_overlays(base.al, out / "plots", labels=("measured", "baseline"),
                          extra=al_after if result["winners"] else None,
                          extra_label="extended")
    result["plots"] = [str(p) for p in plots]
    atomic.write_text(out / "diagnosis.json", json.dumps(jsonable(result), indent=2) + "\n")
    atomic.write_text(out / "report.md", report_md(result, out))


def report_md(r: dict, out: Path) -> str:
    lines = [f"# Diagnosis: {r['verdict']}", "", f"Mode: {r['mode']} ({r['mode_note']}).", ""]
    if r["discrepancies"]:
        lines += ["## Significant discrepancies", "", "| channel | s start (m) | s end (m) | size (SI) | threshold |",
                  "|---|---|---|---|---|"]
        lines += [f"| {d['channel']} | {d['s_start_m']:.0f} | {d['s_end_m']:.0f} | {d['size']:+.3f} | "
                  f"{d['threshold']:.3f} |" for d in r["discrepancies"]]
        lines.append("")
    if r["causes"]:
        lines += ["## Causes (ranked)", "", "| cause | parameters | SSE drop | dAIC | p | winner |",
                  "|---|---|---|---|---|---|"]
        for c in r["causes"]:
            ps = ", ".join(f"{k} = {v['value']:.4g} +- {v['uncertainty']:.2g} {v['unit']}"
                           for k, v in c["parameters"].items())
            ev = c["evidence"]
            removed = (ev.get("dropped") or {}).get("why")
            won = "yes" if ev["winner"] else (f"removed: {removed}" if removed else "")
            if ev.get("fitted_as_a_pair_with"):
                won += f" (fitted as a pair with {', '.join(ev['fitted_as_a_pair_with'])})"
            if ev.get("took_the_place_of"):
                won += f" (in place of {ev['took_the_place_of']}, swap check)"
            lines.append(f"| {c['name']} | {ps} | {ev['sse_drop_pct']:.0f} % | {ev['delta_aic']:.1f} | "
                         f"{ev['p_value']:.2g} | {won} |")
        lines.append("")
    for ps in r.get("pair_searches") or []:
        c = ps["conflicted"]
        lines += [f"Pair search: {c['name']} cut the SSE of some channels by {c['credit']:.4g} and "
                  f"raised the others' by {c['worse']:.4g}; fitted with "
                  f"{ps['causes'][-1]}: SSE {ps['sse_before']:.4g} -> {ps['sse']:.4g}, p {ps['p_step']:.2g}"
                  f", {_pair_outcome(ps)}.", ""]
    for sw in r.get("swap_checks") or []:
        lines += [f"Swap check: {sw['rival']} in place of {sw['winner']} (both fitted at step "
                  f"{sw['step']}): SSE {sw['sse_winner']:.4g} with {sw['winner']}, "
                  f"{sw['sse_rival']:.4g} with {sw['rival']}; "
                  + ("swapped." if sw["swapped"] else f"{sw['winner']} kept."), ""]
    if r.get("joint_fit"):
        j = r["joint_fit"]
        lines += [f"Joint refit of the winners: SSE {j['sse_before']:.4g} -> {j['sse']:.4g} "
                  f"({j['sse_drop_pct']:.0f} %), dAIC {j['delta_aic']:.1f}, p {j['p_value']:.2g}.", ""]
        for c in j["causes"]:
            if not c["identifiable"]:
                fam = c.get("family", {})
                lines.append(f"- {c['name']} is not identifiable from this lap: "
                             + (", ".join(f"{k} in {v[0]:.4g}..{v[1]:.4g}" for k, v in fam.get("range", {}).items())
                                + " fit within Delta chi2 = 1 along one line; " if fam else "")
                             + "channels that would separate them: "
                             + (", ".join(c.get("separating_channels", [])) or "none named"))
        lines.append("")
    if r.get("why"):
        lines += ["## Why this verdict", ""] + [f"- {w}" for w in r["why"]]
        sig = r.get("residual_structure", {}).get("signatures", [])
        if sig:
            lines.append("- the structure left resembles: " + "; ".join(sig))
        lines.append("")
    road = r.get("road")
    if road:
        lines += ["## Road", ""]
        if not road.get("available"):
            lines.append(f"Not checked: needs {road['needs']}.")
        else:
            lines.append(f"Vertical acceleration in {road['band_hz'][0]:g}-{road['band_hz'][1]:g} Hz: "
                         f"measured {road['measured_g']:.3f} g RMS, model {road['model_g']:.3f} g, "
                         f"logger noise {road['noise_g']:.3f} g; excess {road['excess_g']:.3f} g "
                         f"(z = {road['z']:.1f}).")
            if road.get("iri_estimate_m_per_km") is not None:
                lines.append(f"The road is rougher than the model's: IRI about "
                             f"{road['iri_estimate_m_per_km']:.1f} m/km, whose effect on the lap has "
                             f"p = {road['effect_p_value']:.2g}"
                             + (" (it matters)." if road["matters"] else " (it does not matter)."))
            if road.get("failed"):
                lines.append(f"The road is rougher than the model's, but the check could not "
                             f"finish ({road['failed']}): its effect on the lap is not known and "
                             "the verdict does not account for it.")
        lines.append("")
    if r["unavailable_causes"]:
        lines += ["## Causes not tried", "", "| cause | unavailable |", "|---|---|"]
        lines += [f"| {u['name']} | {u['unavailable']} |" for u in r["unavailable_causes"]]
        lines.append("")
    lines += ["## RMS error per channel (SI)", "",
              "RMS of measured - model on the distance grid; 'model part' removes the logger's "
              "white noise (estimated from the measured log alone: second differences, "
              "scaled for the interpolation) in quadrature; the gain is on the model part.", "",
              "| channel | before | after | logger noise | model part before | model part after "
              "| gain | raw gain |", "|---|---|---|---|---|---|---|---|"]
    nan = float("nan")
    for c, b in r["rms_before"].items():
        lines.append(f"| {c} | {b:.4g} | {r['rms_after'].get(c, nan):.4g} | "
                     f"{r.get('noise_rms', {}).get(c, nan):.3g} | "
                     f"{r.get('rms_model_before', {}).get(c, nan):.4g} | "
                     f"{r.get('rms_model_after', {}).get(c, nan):.4g} | "
                     f"{r['gain_pct'].get(c, nan):.0f} % | {r.get('gain_pct_raw', {}).get(c, nan):.0f} % |")
    lines += ["", f"Distance in the measured time: error {r['distance_error_before_m']:+.1f} m before, "
                  f"{r['distance_error_after_m']:+.1f} m after.", ""]
    for p in r.get("plots", []):
        lines.append(f"![{Path(p).stem}]({Path(p).relative_to(out)})")
    for n in r["notes"]:
        lines.append(f"- note: {n}")
    return "\n".join(lines) + "\n"


def _pair_outcome(ps: dict) -> str:
    """What became of a pair search (:func:`.ranking.pair_step`)."""
    if not ps.get("passed"):
        return "refused by its tests"
    return "taken" if ps.get("taken") else "passed its tests, but a single cause fitted better"
