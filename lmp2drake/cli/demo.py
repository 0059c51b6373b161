"""``lmp2drake demo``: the main job on the bundled defaults (what ``make demo`` runs).

Until the lap simulation lands (issue 6) it prints the car report of both cars and writes
them as JSON to ``--out``.
"""
from __future__ import annotations

import json
from pathlib import Path


def register(subparsers) -> None:
    demo = subparsers.add_parser("demo", help="run the main job on the bundled defaults")
    demo.add_argument("--out", default="out/demo", help="output folder")
    demo.set_defaults(handler=_demo)


def _demo(args) -> int:
    from ..car import load_car
    from ..rig import car_report
    from .car import _text

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in ("lmp2-2sds", "lmp2-3sds"):
        report = car_report(load_car(name))
        print(_text(report))
        print()
        (out / f"{name}-report.json").write_text(json.dumps(report, indent=2) + "\n")
    print(f"reports written to {out}/")
    return 0
