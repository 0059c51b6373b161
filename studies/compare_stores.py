"""Two stores of the same study design, run by run: how far the objectives moved (mm).

For a study re-run after a code change (issue 19: the lap's integrator accuracy): the same
LHS samples (the study file's seed) in both stores, so run k of one is run k of the other.
Prints the count of runs completed in both, the mean, RMS and largest change of the
objective and the runs that failed in only one, and ``--json`` the same as one object.

Run: ``.venv/bin/python studies/compare_stores.py OLD_DIR NEW_DIR [--json]``
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from lmp2drake.core.errors import InputError
from lmp2drake.doe.store import Store


def compare(old_dir: str, new_dir: str) -> dict:
    frames = []
    for d in (old_dir, new_dir):
        with Store(d, read_only=True) as s:
            frames.append((s.results(), s.get_meta("definition_hash")))
    (a, ha), (b, hb) = frames
    if ha != hb:
        raise InputError(f"{new_dir}: definition_hash: expected {ha!r} as in {old_dir}, "
                         f"found {hb!r} (not the same study design)")
    a = a.set_index("run_id")
    b = b.set_index("run_id")
    both = a.index.intersection(b.index)
    ok = [r for r in both if a.at[r, "status"] == "ok" and b.at[r, "status"] == "ok"]
    d = np.array([b.at[r, "objective"] - a.at[r, "objective"] for r in ok], float)
    worst = int(ok[int(np.argmax(np.abs(d)))]) if len(d) else None
    return {"old": old_dir, "new": new_dir, "runs_compared": len(ok),
            "failed_only_in_old": [int(r) for r in both
                                   if a.at[r, "status"] != "ok" and b.at[r, "status"] == "ok"],
            "failed_only_in_new": [int(r) for r in both
                                   if b.at[r, "status"] != "ok" and a.at[r, "status"] == "ok"],
            "mean_diff_mm": float(1e3 * d.mean()) if len(d) else None,
            "rms_diff_mm": float(1e3 * np.sqrt(np.mean(d * d))) if len(d) else None,
            "max_abs_diff_mm": float(1e3 * np.abs(d).max()) if len(d) else None,
            "worst_run": worst,
            "best_objective_old_m": float(a.loc[ok, "objective"].max()) if ok else None,
            "best_objective_new_m": float(b.loc[ok, "objective"].max()) if ok else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    try:
        r = compare(a.old, a.new)
    except InputError as exc:
        print(f"compare_stores: {exc}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(r, indent=1))
    else:
        print(f"{r['runs_compared']} runs in both: objective change mean {r['mean_diff_mm']:+.2f} mm, "
              f"RMS {r['rms_diff_mm']:.2f} mm, largest {r['max_abs_diff_mm']:.2f} mm (run "
              f"{r['worst_run']}); best run {r['best_objective_old_m']:.3f} -> "
              f"{r['best_objective_new_m']:.3f} m; failed only in old {r['failed_only_in_old']}, "
              f"only in new {r['failed_only_in_new']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
