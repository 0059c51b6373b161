"""``lmp2drake compare RUN_OR_LOG ... --out DIR``: runs and measured logs overlaid against distance.

Each argument is a ``simulate`` output folder (its ``log.parquet``) or a log file read by
:func:`lmp2drake.analysis.logs.read_measured` (MoTeC CSV, plain CSV, .vbo, .parquet). The
first is the reference of the time delta. Writes speed, throttle, brake, steering, ay and
time-delta PNGs into DIR; prints each run's distance and its time delta at the end of the
shortest run.
"""
from __future__ import annotations

from pathlib import Path

from lmp2drake.cli import add_json_flag, emit, output_dir
from lmp2drake.cli.correlate import MAP_ITEM
from lmp2drake.core.errors import InputError

# The log and plot modules (pandas, matplotlib, pydrake) are imported inside the handlers, so
# --help is fast.


def register(subparsers) -> None:
    p = subparsers.add_parser("compare", help="overlay runs and logs against distance, with time delta")
    p.add_argument("inputs", nargs="+", metavar="RUN_OR_LOG",
                   help="simulate output folder or log file; the first is the reference")
    p.add_argument("--map", action="append", default=[], metavar="LOGGER=channel", type=MAP_ITEM,
                   help="map a logger channel name to ours (repeatable)")
    p.add_argument("--out", type=output_dir, required=True, help="output folder")
    add_json_flag(p)
    p.set_defaults(handler=_compare)


def load_run_or_log(path: str | Path, mapping: dict | None = None):
    """A simulate folder's log, or a measured/simulated log file (DataFrame, SI channels)."""
    from lmp2drake.analysis.logs.read import read_measured
    from lmp2drake.lap.log import read_log

    p = Path(path)
    if p.is_dir():
        if not (p / "log.parquet").exists():
            raise InputError(f"{p}: expected a simulate output folder with log.parquet, found none")
        return read_log(p)
    if not p.exists():
        raise InputError(f"{p}: cannot read file (no such file)")
    return read_measured(p, mapping)


def _labels(paths: list[str]) -> list[str]:
    out = []
    for p in paths:
        base = Path(p).name if Path(p).is_dir() else Path(p).stem
        label, k = base, 2
        while label in out:
            label, k = f"{base} ({k})", k + 1
        out.append(label)
    return out


def _compare(args) -> int:
    import numpy as np

    from lmp2drake.analysis.logs.channels import parse_mapping
    from lmp2drake.lap.metrics import time_delta
    from lmp2drake.lap.plots import plot_compare

    if len(args.inputs) < 2:
        raise InputError(f"compare: RUN_OR_LOG: expected at least 2, found {len(args.inputs)}")
    mapping = parse_mapping(args.map)
    runs = {}
    for label, path in zip(_labels(args.inputs), args.inputs):
        df = load_run_or_log(path, mapping)
        for ch in ("time_s", "distance_m"):
            if ch not in df.columns:
                raise InputError(f"{path}: {ch}: expected a channel, found only {', '.join(df.columns)}")
        runs[label] = df
    paths = plot_compare(runs, args.out)
    ref_label = next(iter(runs))
    result = {"reference": ref_label, "out": str(args.out), "plots": [str(p) for p in paths],
              "runs": []}
    for label, df in runs.items():
        d = df["distance_m"].to_numpy(float)
        s, dt = time_delta(runs[ref_label], df)
        ok = np.isfinite(dt)
        result["runs"].append({"label": label, "distance_m": float(np.nanmax(d) - d[0]),
                               "duration_s": float(df["time_s"].iloc[-1] - df["time_s"].iloc[0]),
                               "compared_over_m": float(s[ok][-1]) if ok.any() else 0.0,
                               "time_delta_end_s": float(dt[ok][-1]) if ok.any() else float("nan")})
    emit(result, args.json)
    return 0
