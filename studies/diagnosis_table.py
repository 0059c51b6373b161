"""The diagnosis on hidden cases from outside the fitted model (issue 14): a table over N cases.

Cases are drawn by ``tests/analysis/hidden_effects.draw_cases`` with the fixed seed :data:`SEED`
(written here once, not tuned): single, double and triple catalogue causes (the last one of a
multi-cause case masked: 20-35 % of the way to its range end), another driver, and effects the
catalogue does not name (a rough road, the other bundled tyre set, rear-only grip). Each case
states its correct answer before it runs. Every truth lap is 25 s (the start, turn 1, the
hairpin and the climb), to keep the cost down; downforce, which needs the 62 s lap, is not drawn.

Each finished case is written at once to ``OUT/cases/<id>.json`` (a re-run skips it: the run
is resumable, a completed case is never lost); ``table.md`` and ``table.json`` are rewritten
from every finished case after each one. One process; a progress bar on stderr.

Run: ``PYTHONPATH=. .venv/bin/python studies/diagnosis_table.py [--n 20] [--label before] [--out DIR]``
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "analysis"))

from tqdm import tqdm  # noqa: E402

from hidden_effects import CAR, draw_cases, effective_truth, make_case  # noqa: E402
from lmp2drake.analysis.diagnose import diagnose  # noqa: E402
from lmp2drake.analysis.effects import get_effect  # noqa: E402
from lmp2drake.analysis.logs.motec import read_motec_csv  # noqa: E402
from lmp2drake.track.files import load_track  # noqa: E402

SEED = 14_2026          # issue 14; fixed once, not tuned
HELD_OUT_SEED = 18_1226  # session 7: a second draw, stated before it ran, after the changes its table drove
HELD_OUT_SEED_2 = 24_1226  # session 8: a third draw, stated before it ran, after session 8's first changes
HELD_OUT_SEED_3 = 24_1227  # session 8: a fourth, after the changes that draw's cases 01 and 04 drove
HELD_OUT_SEED_4 = 24_1228  # session 9: a fifth, after the nuisance-aware relevance and the Z_NAMED removal
HELD_OUT_SEED_5 = 24_1229  # session 9: a sixth, after the gain-from-one-place and range-end rules (draw 5 drove them)
HELD_OUT_SEED_6 = 24_1230  # session 10: a seventh, after the calm-day wind, the refuted-cause verdict and the significance cut on screening (draw 6 drove them)
HELD_OUT_SEED_7 = 24_1231  # session 10: an eighth, after the pair search (draw 7's case 00 drove it)
HELD_OUT_SEED_8 = 25_0101  # session 10: a ninth, at draw 8's code (only the pair record's passed/taken fields added): the repeat
HELD_OUT_SEED_9 = 25_0102  # session 11: a tenth, after the Gauss-Newton start and local scan in screening and the swap check (draws 7-9 drove them)
HELD_OUT_SEED_10 = 25_0103  # session 11: an eleventh, at draw 10's code: the repeat
HELD_OUT_SEED_11 = 25_0104  # session 11: a twelfth, at the final code (the brake-torque tolerance added after draws 10-11)
N_DEFAULT = 20
OUT_DEFAULT = ROOT / "studies" / "results" / "diagnosis_table"
MAGNITUDE_TOL = 0.25    # of the deviation from nominal (the in-model tests' criterion)
NAMED_VERDICTS = ("explained", "partially_explained")
# The catalogue names of out-of-catalogue cases. The other bundled tyre set differs from
# Table 3.5's only by its offsets (A8-A13, C11-C17 zeroed: Sh = Sv = 0), and a lateral force
# offset added to every tyre's Sv is what `tyre_asymmetry` is (tyres.sets.PacejkaTyreSet),
# so that name is right for it (added in session 6, after session 5's table had scored it a
# false attribution; docs/diagnosis.md gives both scores).
ALLOWED_FOR = {"rear_grip": {"tyre_balance"}, "tyre_set": {"tyre_asymmetry"}}


def _named(d: dict) -> list[dict]:
    """Causes the diagnosis names as explaining the lap (winners under an explained verdict)."""
    if d.get("verdict") not in NAMED_VERDICTS:
        return []
    return [c for c in d.get("causes", []) if c.get("evidence", {}).get("winner")]


def score(case: dict, d: dict) -> dict:
    """The case's result against its stated answer."""
    named = _named(d)
    names = [c["name"] for c in named]
    truth = set(case["causes"])
    allowed = truth | ALLOWED_FOR.get(case.get("kind", ""), set())
    wrong = [n for n in names if n not in allowed]
    if case["expected"] == "causes":
        correct = set(names) == truth
    elif case["expected"] == "no_car_cause":
        correct = not any(c["target"] == "car" for c in named)
        wrong = [c["name"] for c in named if c["target"] == "car"]
    else:
        correct = not wrong
    mags, cover = [], []
    for c in named:
        if c["name"] not in truth:
            continue
        e = get_effect(c["name"])
        for p in e.fitted:
            # the truth lap's own value: the cause plus the mass / drag nuisance (session 7;
            # before, the cause alone, which counted a right total mass as a miss)
            t = effective_truth(p.key, case["causes"][c["name"]][p.key], case["seed"])
            par = c["parameters"][p.key]
            dev = abs(t - p.nominal)
            err = abs(par["value"] - t)
            mags.append({"cause": c["name"], "key": p.key, "truth": t, "fitted": par["value"],
                         "error_of_deviation": err / dev if dev > 0 else math.nan})
            u = par.get("uncertainty")
            if u is not None and math.isfinite(u):
                cover.append({"key": p.key, "inside_1u": err <= u, "inside_2u": err <= 2 * u,
                              "uncertainty": u})
    return {"correct": bool(correct), "false_attribution": bool(wrong), "wrong_causes": wrong,
            "named": names, "verdict": d.get("verdict"), "magnitudes": mags,
            "magnitudes_within_tol": all(m["error_of_deviation"] <= MAGNITUDE_TOL for m in mags)
            if mags else None, "coverage": cover}


def run_case(case: dict, track) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        path = make_case(Path(tmp), case)
        measured = read_motec_csv(path)
        t0 = time.perf_counter()
        d = diagnose(measured, car=CAR, track=track)
        wall = time.perf_counter() - t0
    rec = {"case": case, "wall_s": wall, "score": score(case, d),
           "diagnosis": {"verdict": d.get("verdict"), "driver": d.get("driver"),
                         "causes": [{"name": c["name"], "target": c["target"],
                                     "parameters": c["parameters"],
                                     "winner": c["evidence"]["winner"],
                                     "p_value": c["evidence"]["p_value"],
                                     "sse_drop_pct": c["evidence"]["sse_drop_pct"],
                                     "step": c["evidence"].get("step"),
                                     "delta_aic": c["evidence"].get("delta_aic"),
                                     "tested_on": c["evidence"].get("tested_on"),
                                     "held_free": c["evidence"].get("fitted_with_held_free"),
                                     "dropped": c["evidence"].get("dropped"),
                                     "sse_drop_by_block": c["evidence"].get("sse_drop_by_block"),
                                     "p_without_best_block": c["evidence"].get("p_value_without_best_block"),
                                     "identifiable": c.get("identifiable"),
                                     "family": c.get("family")}
                                    for c in d.get("causes", [])],
                         "gain_pct": d.get("gain_pct"), "rms_before": d.get("rms_before"),
                         "rms_after": d.get("rms_after"),
                         "simulations": d.get("simulations"),
                         "n_effective": d.get("n_effective"),
                         "why": d.get("why"), "worse_channels": d.get("worse_channels"),
                         "road": d.get("road"),
                         # what the forward selection saw: each step's gate and screening
                         "driver_gate": d.get("driver_gate"),
                         "pair_searches": d.get("pair_searches"),
                         "swap_checks": d.get("swap_checks"),
                         "screening_steps": [[{k: c[k] for k in (
                                                  "name", "predicted_sse_drop",
                                                  "linear_drop_held_fixed",
                                                  "linear_drop_held_free") if k in c}
                                              for c in step]
                                             for step in d.get("screening_steps") or []]}}
    return rec


def driver_blamed(r: dict) -> bool:
    """A `driver` verdict on a case whose car or logger differs from the baseline's."""
    return r["score"]["verdict"] == "driver" and r["case"]["expected"] != "no_car_cause"


def _pct(k: int, n: int) -> str:
    return f"{100.0 * k / n:.0f} % ({k}/{n})" if n else "n/a"


def table(records: list[dict], label: str, commit: str, n_planned: int,
          seed: int = SEED) -> tuple[str, dict]:
    n = len(records)
    correct = sum(r["score"]["correct"] for r in records)
    false = sum(r["score"]["false_attribution"] for r in records)
    # stricter (session 10): a `driver` verdict on a lap whose car or logger was changed blames
    # the driver for it; the stated answers let it pass on an out-of-catalogue case
    blamed = [r for r in records if driver_blamed(r)]
    strict = sum(r["score"]["false_attribution"] or driver_blamed(r) for r in records)
    mags = [m["error_of_deviation"] for r in records for m in r["score"]["magnitudes"]]
    cov = [c for r in records for c in r["score"]["coverage"]]
    walls = sorted(r["wall_s"] for r in records)
    by_class: dict[str, list] = {}
    for r in records:
        by_class.setdefault(r["case"]["class"], []).append(r)
    summary = {"label": label, "commit": commit, "seed": seed, "cases_done": n,
               "cases_planned": n_planned, "lap_s": 25.0,
               "share_named_correctly": correct / n if n else None,
               "share_false_attribution": false / n if n else None,
               "driver_blamed_for_a_car_change": [r["case"]["id"] for r in blamed],
               "share_false_attribution_strict": strict / n if n else None,
               "magnitude_error_of_deviation": {"n": len(mags),
                                                "median": _median(mags),
                                                "max": max(mags) if mags else None,
                                                "within_25pct": sum(m <= MAGNITUDE_TOL for m in mags)},
               "coverage": ({"n": len(cov), "inside_1u": sum(c["inside_1u"] for c in cov),
                             "inside_2u": sum(c["inside_2u"] for c in cov)} if cov else "n/a"),
               "wall_s": {"median": _median(walls), "max": walls[-1] if walls else None,
                          "total": sum(walls)},
               "by_class": {k: {"n": len(v), "correct": sum(r["score"]["correct"] for r in v),
                                "false_attribution": sum(r["score"]["false_attribution"] for r in v)}
                            for k, v in sorted(by_class.items())}}
    lines = [f"# Diagnosis on hidden cases ({label})", "",
             f"Commit {commit}, seed {seed}, {n} of {n_planned} cases done, 25 s truth laps "
             "(studies/diagnosis_table.py).", "",
             "| figure | value |", "|---|---|",
             f"| named correctly | {_pct(correct, n)} |",
             f"| false attribution (a wrong cause named as explaining) | {_pct(false, n)} |",
             f"| ... stricter: also a `driver` verdict on a changed car or logger | {_pct(strict, n)}"
             f"{' (' + ', '.join(r['case']['id'] for r in blamed) + ')' if blamed else ''} |",
             f"| magnitude error, of the deviation from nominal: median / max | "
             f"{_fmt(_median(mags))} / {_fmt(max(mags) if mags else None)} ({len(mags)} parameters, "
             f"{summary['magnitude_error_of_deviation']['within_25pct']} within 25 %) |",
             "| coverage (truth inside the reported uncertainty: 1 u / 2 u) | " +
             (f"{_pct(summary['coverage']['inside_1u'], len(cov))} / "
              f"{_pct(summary['coverage']['inside_2u'], len(cov))} |" if cov else "n/a |"),
             f"| time per diagnosis: median / max | {_fmt(_median(walls))} s / "
             f"{_fmt(walls[-1] if walls else None)} s |", "",
             "| class | cases | correct | false attribution |", "|---|---|---|---|"]
    for k, v in summary["by_class"].items():
        lines.append(f"| {k} | {v['n']} | {v['correct']} | {v['false_attribution']} |")
    lines += ["", "| case | correct answer (stated before the run) | verdict | named | correct | "
              "false attr. | magnitude errors | wall s |", "|---|---|---|---|---|---|---|---|"]
    for r in records:
        s = r["score"]
        me = ", ".join(f"{m['key']} {100 * m['error_of_deviation']:.0f} %" for m in s["magnitudes"])
        lines.append(f"| {r['case']['id']} | {r['case']['answer']} | {s['verdict']} | "
                     f"{', '.join(s['named']) or '-'} | {'yes' if s['correct'] else 'no'} | "
                     f"{'yes' if s['false_attribution'] else 'no'} | {me or '-'} | {r['wall_s']:.0f} |")
    return "\n".join(lines) + "\n", summary


def _median(x):
    if not x:
        return None
    y = sorted(x)
    m = len(y) // 2
    return y[m] if len(y) % 2 else 0.5 * (y[m - 1] + y[m])


def _fmt(v):
    return "n/a" if v is None else f"{v:.3g}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=N_DEFAULT)
    ap.add_argument("--label", default="current", help="names the run and its folder")
    ap.add_argument("--commit", default=None, help="the code's commit (default: git HEAD)")
    ap.add_argument("--table-only", action="store_true",
                    help="rewrite table.md/table.json from the finished cases, run nothing")
    ap.add_argument("--out", type=Path, default=None,
                    help="default: studies/results/diagnosis_table/<label>")
    ap.add_argument("--shard", default="0/1",
                    help="K/N: run only the cases whose index is K mod N (N processes share "
                         "one folder; each case is written by one of them)")
    ap.add_argument("--seed", type=int, default=SEED,
                    help=f"the draw's seed (default {SEED}, the table's; another gives held-out cases)")
    ap.add_argument("--cases", default=None,
                    help="comma-separated case numbers (e.g. 01,02,10): run only these")
    a = ap.parse_args(argv)
    a.out = a.out or OUT_DEFAULT / "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in a.label)
    if a.n < 1:
        print("diagnosis_table: --n: expected >= 1", file=sys.stderr)
        return 2
    try:
        shard_k, shard_n = (int(x) for x in a.shard.split("/"))
        if not 0 <= shard_k < shard_n:
            raise ValueError
    except ValueError:
        print(f"diagnosis_table: --shard: expected K/N with 0 <= K < N, found {a.shard!r}",
              file=sys.stderr)
        return 2
    cases_dir = a.out / "cases"
    cases_dir.mkdir(parents=True, exist_ok=True)
    commit = a.commit or subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                        capture_output=True, text=True).stdout.strip() or "unknown"
    if a.table_only:
        _write_table(a, cases_dir, commit)
        return 0
    cases = draw_cases(a.n, a.seed)
    (a.out / "cases.json").write_text(json.dumps(cases, indent=1))
    track = load_track("zwartkops")
    mine = [c for i, c in enumerate(cases) if i % shard_n == shard_k]
    if a.cases:
        try:
            want = {int(x) for x in a.cases.split(",")}
        except ValueError:
            print(f"diagnosis_table: --cases: expected numbers like 01,02,10, found {a.cases!r}",
                  file=sys.stderr)
            return 2
        mine = [c for c in mine if int(c["id"].split("-")[0]) in want]
    bar = tqdm(mine, desc="diagnosis cases", unit="case", file=sys.stderr)
    for case in bar:
        f = cases_dir / f"{case['id']}.json"
        bar.set_postfix_str(case["id"])
        if f.exists():
            continue
        try:
            rec = run_case(case, track)
        except Exception as exc:  # a failed case is recorded, the run goes on
            rec = {"case": case, "wall_s": math.nan, "error": f"{type(exc).__name__}: {exc}"}
        rec["commit"] = commit
        tmp = f.with_suffix(".tmp")
        tmp.write_text(json.dumps(rec, indent=1, default=float))
        tmp.replace(f)
        _write_table(a, cases_dir, commit)
    return 0


def _write_table(a, cases_dir: Path, commit: str) -> None:
    """table.md and table.json from every finished case (scored afresh from the stored
    diagnosis, so a change of the scoring needs no re-run)."""
    done = [json.loads(p.read_text()) for p in sorted(cases_dir.glob("*.json"))]
    ok = [r for r in done if "score" in r]
    for r in ok:
        dg = r["diagnosis"]
        r["score"] = score(r["case"], {"verdict": dg["verdict"], "causes": [
            dict(c, evidence={"winner": c["winner"]}) for c in dg["causes"]]})
    md, summary = table(ok, a.label, commit, a.n, a.seed)
    summary["failed_cases"] = [r["case"]["id"] for r in done if "score" not in r]
    (a.out / "table.md").write_text(md)
    (a.out / "table.json").write_text(json.dumps({"summary": summary, "cases": ok},
                                                 indent=1, default=float))


if __name__ == "__main__":
    raise SystemExit(main())
