"""The bad-input sweep over every subcommand (issue 18, item 8): each option of each command of
``lmp2drake --help`` is given the bad values of its type, one at a time, on an otherwise valid
command line. Expected for every case: exit status 2, exactly one line on stderr that names the
option, key or file, no traceback, and nothing written.

The cases are generated per option type:

- path read: missing, a directory, binary bytes, an empty file, a truncated YAML/CSV/XML;
- path written (file or folder): an existing folder where a file goes (or a file where a folder
  goes), a path under an existing file, an unwritable folder (``chattr +i``: the tests run as
  root, whom permissions do not stop);
- number: NaN, inf, 1e308, text, and -1 / 0 where the quantity is non-negative / positive;
- whole number: text, 1.5, -1 / 0 as above, a 31-digit number;
- choice: an unknown word; ``--set``: unknown key, a section, NaN, 1e308, no ``=``;
- names (car, track, tyre, study): an unknown name; specs (``--road``, ``--gate``, ``--lap``,
  ``--map``): malformed;
- a measured log that reads well but is no lap of the track (``diagnose``, issue 14): driven the
  other way (GPS, or ay without it; a simulated lap played backwards), a lap or a log of another
  circuit, 180 m of pit lane, a real log from another circuit.

Every case runs in-process through :func:`lmp2drake.cli.main`. Each command's base line is
valid (it exits 0), except ``study compare``'s: the committed stores carry no baseline logs,
so only its store and ``--out`` cases are meaningful (both are refused before the logs are
looked for). On the code before this sweep (main at 58b546a; the ``--name``, ``--scheduler``
and ``--plots`` cases on 8dcf42e) 407 of the 595 cases were clean: 100 usage errors took
several lines, 31 bad values succeeded, 21 refusals came after files were written, 20 bad
values were not refused (the command ran on, past 30 s), 6 messages did not name the option
and 10 ended in a traceback.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lmp2drake.cli import main

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests" / "analysis"))
from kinematic_lap import kinematic_lap  # noqa: E402
from synthetic_session import session, write_aim_session  # noqa: E402

STUDY = ("name: b\ncar: lmp2-2sds\nduration_s: 0.2\nruns: 2\nfactors:\n"
         "  - {name: a, key: front.spring_N_per_mm, nominal: 115.0, scale: 0.5}\n")

# -- the bad values of each option type -------------------------------------------------------
NUMBER = ["nan", "inf", "1e308", "-1e308", "fast"]      # bad for every number option
NON_NEGATIVE = NUMBER + ["-1"]
POSITIVE = NON_NEGATIVE + ["0"]
WHOLE = ["ten", "1.5", "1" + "0" * 30]
WHOLE_NON_NEGATIVE = WHOLE + ["-1"]
WHOLE_POSITIVE = WHOLE_NON_NEGATIVE + ["0"]


def _files(d: Path) -> dict:
    """The fixture files: bad ones of every kind, and one valid input of each kind."""
    f = {}
    (d / "afile").write_text("x\n")
    (d / "adir").mkdir()
    (d / "readonly").mkdir()
    for ext in ("yaml", "csv", "tir", "sdf", "vbo", "json"):
        (d / f"binary.{ext}").write_bytes(b"\x80\x81\xfe\xff\x00\x9c" * 40)
        (d / f"empty.{ext}").write_bytes(b"")
    (d / "truncated.yaml").write_text(STUDY[: STUDY.index("nominal") + 4])
    (d / "truncated.sdf").write_text('<?xml version="1.0"?>\n<sdf version="1.9">\n  <model name="c')
    (d / "truncated.tir").write_text("[MDI_HEADER]\nFILE_TYPE = 'tir'\n[MODEL]\nPROPERTY_FILE_FOR")
    (d / "truncated.json").write_text('{"points": [[0.0, 0.0], [1.0')
    (d / "good.yaml").write_text(STUDY)
    (d / "empty_store").mkdir()
    (d / "empty_store" / "study.sqlite").write_bytes(b"")
    (d / "garbled_store").mkdir()
    (d / "garbled_store" / "study.sqlite").write_bytes(b"SQLite format 3\x00" + b"\x13" * 3000)
    for name in ("two_sds", "three_sds"):
        shutil.copytree(REPO / "studies" / "results" / name, d / name)
    from lmp2drake.track.files import load_track
    df, cross = session(load_track("zwartkops"), 10.0)
    write_aim_session(df, d / "session.csv", cross)
    text = (d / "session.csv").read_text().splitlines()
    (d / "truncated.csv").write_text("\n".join(text[:30]) + "\n" + text[30][:9])
    _lap_files(d)
    assert main(["simulate", "--duration-s", "0.3", "--no-recording", "--no-plots",
                 "--track", "zwartkops", "--out", str(d / "sim")]) == 0
    assert main(["road", "make", "--iri", "2", "--length-m", "200", "--seed", "1",
                 "--out", str(d / "profile.csv")]) == 0
    assert main(["tyre", "simulate-tester", "--out", str(d / "tester.csv")]) == 0
    return f


def _lap_files(d: Path) -> None:
    """Measured logs that read well but are no lap of the track (issue 14, bad input): kinematic
    laps (tests/analysis/kinematic_lap.py) and the committed simulated lap played backwards."""
    import pandas as pd

    from lmp2drake.analysis.logs.motec import read_motec_csv, write_motec_csv
    from lmp2drake.track.files import load_track

    zw, ky = load_track("zwartkops"), load_track("kyalami")
    write_motec_csv(kinematic_lap(zw, reverse=True), d / "reversed.csv")
    write_motec_csv(kinematic_lap(zw, reverse=True, gps=False), d / "reversed_nogps.csv")
    laps = kinematic_lap(ky, laps=3.0, gps=False)          # beacon markers at each crossing
    marks = np.interp(ky.length * np.arange(1, 3), laps["distance_m"], laps["time_s"])
    write_motec_csv(laps, d / "kyalami.csv",
                    metadata={"Beacon Markers": ",".join(f"{x:.3f}" for x in marks)})
    t = np.linspace(0.0, 12.0, 241)                         # 12 s in the pit lane at 15 m/s
    write_motec_csv(pd.DataFrame({"time_s": t, "distance_m": 15.0 * t, "speed_mps": 15.0 + 0 * t,
                                  "ay_mps2": 0 * t}), d / "pitlane.csv")
    sim = read_motec_csv(REPO / "tests" / "data" / "simulated" / "zwartkops-2sds-lap-5hz.csv")
    sim = sim[sim["distance_m"] <= zw.length].iloc[::-1].reset_index(drop=True)
    sim["time_s"] = sim["time_s"].iloc[0] - sim["time_s"]
    sim["distance_m"] = sim["distance_m"].iloc[0] - sim["distance_m"]
    for c in ("ax_mps2", "ay_mps2", "steering_wheel_angle_rad"):
        sim[c] = -sim[c]
    write_motec_csv(sim, d / "simulated_backwards.csv", metadata={"Origin": sim.attrs["metadata"]["Origin"]})


def _lap_content(d: Path) -> list[tuple[str, str, list[str], str]]:
    """(label, log, extra words, expected text) of the logs that are no lap of the track."""
    r = REPO / "tests" / "data" / "real"
    return [("reversed lap", str(d / "reversed.csv"), [],
             "reversed.csv: GPS: driven in the opposite direction to track 'zwartkops' "
             "(heading correlation -1.00"),
            ("reversed lap without GPS", str(d / "reversed_nogps.csv"), [],
             "reversed_nogps.csv: ay_mps2: driven in the opposite direction to track 'zwartkops'"),
            ("simulated lap backwards", str(d / "simulated_backwards.csv"), [],
             "simulated_backwards.csv: GPS: driven in the opposite direction"),
            ("lap of another circuit", str(d / "kyalami.csv"), ["--lap", "1"],
             "kyalami.csv: lap distance 445"),          # 4455 m less the samples' spacing
            ("log of another circuit", str(d / "kyalami.csv"), [],
             "kyalami.csv: ay_mps2: expected the corners of track 'zwartkops'"),
            ("180 m", str(d / "pitlane.csv"), [],
             "pitlane.csv: distance_m: expected at least 200 m of track to diagnose, found 180 m"),
            ("real log of another circuit", str(r / "vbo-parser-rdam-fp1-run01-excerpt.vbo"), [],
             "another circuit")]


def _read_path(d: Path, ext: str, what: str = "file") -> list[tuple[str, str, str]]:
    """(label, value, expected text) of the bad paths to read."""
    cases = [("missing", str(d / f"nosuch.{ext}"), f"nosuch.{ext}"),
             ("directory", str(d / "adir"), "adir"),
             ("binary", str(d / f"binary.{ext}"), f"binary.{ext}"),
             ("empty", str(d / f"empty.{ext}"), f"empty.{ext}")]
    return cases + [("truncated", str(d / f"truncated.{ext}"), f"truncated.{ext}")]


def _write_file(d: Path, name: str) -> list[tuple[str, str, str]]:
    return [("a directory", str(d / "adir"), "adir"),
            ("under a file", str(d / "afile" / name), "afile"),
            ("unwritable", str(d / "readonly" / name), "readonly")]


def _write_dir(d: Path) -> list[tuple[str, str, str]]:
    return [("an existing file", str(d / "afile"), "afile"),
            ("under a file", str(d / "afile" / "sub"), "afile"),
            ("unwritable", str(d / "readonly" / "sub"), "readonly")]


def _store_dir(d: Path) -> list[tuple[str, str, str]]:
    return [("missing", str(d / "nosuch_study"), "nosuch_study"),
            ("a file", str(d / "afile"), "afile"),
            ("no store", str(d / "adir"), "adir"),
            ("0-byte store", str(d / "empty_store"), "empty_store"),
            ("garbled store", str(d / "garbled_store"), "garbled_store")]


CAR_SET = [("unknown key", "front.nosuch=1", "front.nosuch"),
           ("section", "front=1", "front"),
           ("nan", "front.spring_N_per_mm=nan", "front.spring_N_per_mm"),
           ("1e308", "chassis.mass_kg=1e308", "chassis.mass_kg"),
           ("no =", "front.spring_N_per_mm", "front.spring_N_per_mm")]
AERO_SET = [("unknown key", "nosuch=1", "nosuch"), ("nan", "cl_scale=nan", "cl_scale"),
            ("1e308", "cl_scale=1e308", "cl_scale"), ("no =", "cl_scale", "cl_scale")]
POWERTRAIN_SET = [("unknown key", "nosuch=1", "nosuch"),
                  ("section", "torque_curve_rpm=1", "torque_curve_rpm"),
                  ("nan", "final_drive_ratio=nan", "final_drive_ratio"),
                  ("1e308", "final_drive_ratio=1e308", "final_drive_ratio"),
                  ("no =", "final_drive_ratio", "final_drive_ratio")]
LOGGER_SET = [("unknown key", "sensor.nosuch=1", "sensor.nosuch"),
              ("section", "sensor=1", "sensor"),
              ("nan", "sensor.ay_bias_g=nan", "sensor.ay_bias_g"),
              ("1e308", "sensor.ay_bias_g=1e308", "sensor.ay_bias_g"),
              ("no =", "sensor.ay_bias_g", "sensor.ay_bias_g")]
GATE = ["nan,28.2,0", "-25.8", "91,28.2,0", "-25.8,28.2,inf", "a,b,c"]
LAP = ["-1", "1.5", "slowest", "99"]
MAP = ["Speed", "=speed_mps", "Speed[parsec]=speed_mps", "Speed=nosuch_channel"]


def _commands(d: Path) -> dict:
    """Per command: its valid command line and its options by type (from ``--help``)."""
    o = d / "out"          # never exists: a bad case must not create it
    sim, meas = str(d / "sim"), str(d / "session.csv")
    return {
        "aero report": dict(base=["aero", "report", "--speed-kph", "200"],
                            num={"--speed-kph": NON_NEGATIVE, "--pitch-deg": NUMBER,
                                 "--wind-kph": NON_NEGATIVE, "--wind-from-deg": NUMBER},
                            car="--car", read={"--params": "yaml"}, set=AERO_SET),
        "aero plot": dict(base=["aero", "plot", "--out", str(o)], out_dir="--out"),
        "car report": dict(base=["car", "report"], car="--car", set=CAR_SET),
        "car new": dict(base=["car", "new", "--out", str(o / "new.yaml")], car="--from",
                        out_file={"--out": "new.yaml"}, name="--name"),
        "car schema": dict(base=["car", "schema", "--out", str(o / "s.json")],
                           out_file={"--out": "s.json"}),
        "car sdf": dict(base=["car", "sdf", "--out", str(o / "c.sdf")], car="--car", set=CAR_SET,
                        out_file={"--out": "c.sdf"}),
        "car check-sdf": dict(base=["car", "check-sdf", "{}"], read={"{}": "sdf"}),
        "compare": dict(base=["compare", sim, sim, "--out", str(o)], out_dir="--out",
                        read={"{0}": "csv"}, map="--map"),
        "correlate": dict(base=["correlate", meas, "--out", str(o)], out_dir="--out", car="--car",
                          track="--track", read={"{0}": "csv"}, set=CAR_SET, map="--map",
                          gate="--gate", lap="--lap", choice=["--mode", "--normalise"]),
        "demo": dict(base=["demo", "--out", str(o)], out_dir="--out",
                     num={"--duration-s": POSITIVE}),
        "diagnose": dict(base=["diagnose", meas, "--out", str(o)], out_dir="--out", car="--car",
                         track="--track", read={"{0}": "csv"}, set=CAR_SET, map="--map",
                         gate="--gate", lap="--lap", content=_lap_content(d),
                         whole={"--workers": WHOLE_POSITIVE}),
        "lap qss": dict(base=["lap", "qss"], car="--car", track="--track", set=CAR_SET,
                        choice=["--limits"]),
        "log info": dict(base=["log", "info", meas], read={"{0}": "csv"}, map="--map",
                         track="--track", gate="--gate"),
        "log export": dict(base=["log", "export", sim, "--out", str(o / "x.csv")],
                           read={"{0}": "csv"}, out_file={"--out": "x.csv"},
                           num={"--rate-hz": POSITIVE}, whole={"--seed": WHOLE_NON_NEGATIVE},
                           set=LOGGER_SET, choice=["--format"]),
        "powertrain report": dict(base=["powertrain", "report"], read={"--params": "yaml"},
                                  set=POWERTRAIN_SET),
        "powertrain plot": dict(base=["powertrain", "plot", "--out", str(o)], out_dir="--out",
                                read={"--params": "yaml"}, set=POWERTRAIN_SET),
        "road iri": dict(base=["road", "iri", "{}"], read={"{}": "csv"}),
        "road make": dict(base=["road", "make", "--iri", "2", "--length-m", "100", "--seed", "1",
                                "--out", str(o / "r.csv")], out_file={"--out": "r.csv"},
                          num={"--iri": POSITIVE, "--length-m": POSITIVE, "--dx-m": POSITIVE},
                          whole={"--seed": WHOLE_NON_NEGATIVE}),
        "simulate": dict(base=["simulate", "--duration-s", "0.2", "--no-recording", "--no-plots",
                               "--out", str(o)], out_dir="--out", car="--car", track="--track",
                         set=CAR_SET, choice=["--driver", "--line"],
                         num={"--duration-s": POSITIVE, "--yaw-feedback-s": NON_NEGATIVE,
                              "--wall-limit-s": POSITIVE},
                         whole={"--seed": WHOLE_NON_NEGATIVE, "--laps": WHOLE_POSITIVE},
                         road="--road"),
        "study run": dict(base=["study", "run", str(d / "good.yaml"), "--out", str(o)],
                          out_dir="--out", read={"{0}": "yaml"}, study="{0}",
                          whole={"--runs": WHOLE_POSITIVE, "--workers": WHOLE_POSITIVE},
                          choice=["--executor"], scheduler="--scheduler"),
        "study status": dict(base=["study", "status", "{}"], store="{}"),
        "study optimise": dict(base=["study", "optimise", str(d / "two_sds")], store="{0}",
                               whole={"--workers": WHOLE_POSITIVE,
                                      "--noise-runs": WHOLE_NON_NEGATIVE},
                               choice=["--executor", "--surface"], scheduler="--scheduler"),
        "study compare": dict(base=["study", "compare", str(d / "two_sds"), str(d / "three_sds"),
                                    "--no-rig", "--out", str(o)], out_dir="--out",
                              store="{0}"),
        "study sensitivity": dict(base=["study", "sensitivity", str(d / "two_sds")], store="{0}",
                                  whole={"--n": WHOLE_POSITIVE}),
        "track build": dict(base=["track", "build", meas, "--lap", "1", "--out", str(o / "t.csv")],
                            read={"{0}": "csv"}, out_file={"--out": "t.csv"}, map="--map",
                            gate="--gate", lap="--lap",
                            num={"--lap-length-m": POSITIVE, "--width-left-m": POSITIVE,
                                 "--width-right-m": POSITIVE},
                            choice=["--smoothing", "--direction"], name="--name"),
        "track info": dict(base=["track", "info", "zwartkops"], track="{0}"),
        "track plot": dict(base=["track", "plot", "zwartkops", "--out", str(o / "t.png")],
                           track="{0}", out_file={"--out": "t.png"}),
        "tyre eval": dict(base=["tyre", "eval", "--fz-N", "4000"], tyre="--tir",
                          num={"--fz-N": NON_NEGATIVE, "--alpha-deg": NUMBER, "--kappa": NUMBER,
                               "--camber-deg": NUMBER, "--pressure-kPa": NON_NEGATIVE},
                          choice=["--side"]),
        "tyre plot": dict(base=["tyre", "plot", "--out", str(o)], tyre="--tir", out_dir="--out"),
        "tyre simulate-tester": dict(base=["tyre", "simulate-tester", "--out", str(o / "t.csv")],
                                     tyre="--tir", out_file={"--out": "t.csv"},
                                     num={"--worn-camber-deg": NUMBER},
                                     whole={"--seed": WHOLE_NON_NEGATIVE}),
        "tyre fit": dict(base=["tyre", "fit", str(d / "tester.csv"), "--out", str(o / "f.tir"),
                               "--no-plots"], read={"{0}": "csv"}, out_file={"--out": "f.tir"},
                         out_dir="--plots", choice=["--format"]),
        "effects list": dict(base=["effects", "list"]),
    }


def _put(base: list[str], n_words: int, opt: str, value: str) -> list[str]:
    """``base`` with ``opt`` set to ``value``; ``{}`` is a placeholder positional argument and
    ``{N}`` the N-th positional argument (they follow the ``n_words`` of the command's name)."""
    argv = list(base)
    if opt == "{}":
        return [value if a == "{}" else a for a in argv]
    if opt.startswith("{"):
        argv[n_words + int(opt[1:-1])] = value
        return argv
    if opt in argv:
        i = argv.index(opt)
        del argv[i:i + 2]
    # "--x=-1e308": a word that starts with "-" and is not a plain number is read as an option
    return argv + ([f"{opt}={value}"] if value.startswith("-") else [opt, value])


def sweep_cases(d: Path) -> dict[str, tuple[list[str], str]]:
    """Every case: id -> (argv, text the one error line must contain)."""
    cases = {}
    for cmd, spec in _commands(d).items():
        base = spec["base"]

        def add(label, opt, value, expect):
            cases[f"{cmd} {opt} {label}"] = (_put(base, len(cmd.split()), opt, value), expect)

        for opt, ext in spec.get("read", {}).items():
            for label, value, expect in _read_path(d, ext):
                add(label, opt, value, expect)
        for label, value, extra, expect in spec.get("content", []):
            cases[f"{cmd} {{0}} {label}"] = (_put(base, len(cmd.split()), "{0}", value) + extra,
                                             expect)
        for opt, name in spec.get("out_file", {}).items():
            for label, value, expect in _write_file(d, name):
                add(label, opt, value, expect)
        if "out_dir" in spec:
            for label, value, expect in _write_dir(d):
                add(label, spec["out_dir"], value, expect)
        if "store" in spec:
            for label, value, expect in _store_dir(d):
                add(label, spec["store"], value, expect)
        for opt, values in spec.get("num", {}).items():
            for v in values:
                add(v, opt, v, opt)
        for opt, values in spec.get("whole", {}).items():
            for v in values:
                add(v, opt, v, opt)
        for opt in spec.get("choice", []):
            add("unknown", opt, "nosuch", opt)
        if "set" in spec:
            for label, value, expect in spec["set"]:
                cases[f"{cmd} --set {label}"] = (base + ["--set", value], expect)
        if "car" in spec:
            add("unknown name", spec["car"], "nosuchcar", "nosuchcar")
            for label, value, expect in _read_path(d, "yaml"):
                add(f"file {label}", spec["car"], value, expect)
        if "track" in spec:
            add("unknown name", spec["track"], "nosuchtrack", "nosuchtrack")
            for label, value, expect in _read_path(d, "csv"):
                add(f"file {label}", spec["track"], value, expect)
        if "tyre" in spec:
            add("unknown name", spec["tyre"], "nosuchtyre", "nosuchtyre")
            for label, value, expect in _read_path(d, "tir"):
                add(f"file {label}", spec["tyre"], value, expect)
        if "study" in spec:
            add("unknown name", spec["study"], "nosuchstudy", "nosuchstudy")
        for v in GATE if "gate" in spec else []:
            add(v, spec["gate"], v, "--gate")
        for v in LAP if "lap" in spec else []:
            add(v, spec["lap"], v, "--lap")
        for v in MAP if "map" in spec else []:
            add(v, spec["map"], v, "--map")
        for v in (["iri:nan", "iri:-1", "iri:1e308", "bumpy"] if "road" in spec else []):
            add(v, spec["road"], v, "--road")
        for v in (["", "two\nlines", " ", "x" * 101] if "name" in spec else []):
            add(repr(v), spec["name"], v, "--name")
        if "scheduler" in spec:
            add("with --executor local", spec["scheduler"], "tcp://127.0.0.1:8786", "--scheduler")
            for v in ["not an address", "tcp://127.0.0.1:99999", "tcp://127.0.0.1"]:
                cases[f"{cmd} --scheduler {v}"] = (
                    _put(base, len(cmd.split()), spec["scheduler"], v) + ["--executor", "dask"],
                    "--scheduler")
        add("unknown option", "--nosuch-option", "1", "--nosuch-option")
    return cases


# The named wrong successes and tracebacks: each must be among the generated cases.
NAMED = ["road make --iri 1e308", "tyre simulate-tester --worn-camber-deg 1e308",
         "tyre eval --fz-N 1e308", "aero report --set 1e308", "study optimise --noise-runs -1",
         "study run --workers 0", "demo --duration-s -1", "simulate --seed -1",
         "road make --length-m 1e308", "study sensitivity --n 0", "study run {0} binary",
         "simulate --out an existing file", "simulate --set 1e308"]

_D = Path("/tmp/lmp2drake-sweep-ids")   # ids only: the real fixture folder is per session
IDS = sorted(sweep_cases(_D))


def _chattr(path: Path, flag: str) -> bool:
    try:
        return subprocess.run(["chattr", flag, str(path)], capture_output=True).returncode == 0
    except FileNotFoundError:
        return False


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    _files(d)
    immutable = _chattr(d / "readonly", "+i")
    yield d, immutable
    if immutable:
        _chattr(d / "readonly", "-i")


def _snapshot(d: Path) -> dict:
    return {str(p.relative_to(d)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in d.rglob("*") if p.is_file() or p.is_dir()}


def _subcommands(parser, prefix=()):
    import argparse
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield " ".join(prefix)
        return
    for name, sub in subs[0].choices.items():
        yield from _subcommands(sub, (*prefix, name))


def test_every_subcommand_and_option_is_in_the_sweep():
    """Each command of ``lmp2drake --help`` has a row, and each of its options with a value
    appears in some case (a new option without bad-input cases fails here)."""
    import argparse

    from lmp2drake.cli import build_parser

    parser = build_parser()
    table = _commands(_D)
    assert sorted(_subcommands(parser)) == sorted(table)
    for cmd in table:
        sub = parser
        for word in cmd.split():
            sub = next(a for a in sub._actions
                       if isinstance(a, argparse._SubParsersAction)).choices[word]
        argvs = [" ".join(map(str, argv)) for cid, (argv, _) in sweep_cases(_D).items()
                 if cid.startswith(cmd + " ")]
        for action in sub._actions:
            if action.option_strings and action.nargs != 0 and action.dest != "help":
                opt = max(action.option_strings, key=len)
                assert any(f"{o} " in a or f"{o}=" in a for a in argvs
                           for o in action.option_strings), f"{cmd} {opt}: no bad-input case"


def test_named_cases_are_in_the_sweep():
    for name in NAMED:
        assert name in IDS, name
    assert len(IDS) > 300


@pytest.mark.parametrize("case", IDS)
def test_bad_input_sweep(case, sweep_dir, capsys):
    d, immutable = sweep_dir
    argv, expect = sweep_cases(d)[case]
    if "unwritable" in case and not immutable:
        pytest.skip("chattr +i is not available here (root ignores permissions)")
    before = _snapshot(d)
    capsys.readouterr()
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:       # argparse's own errors
        rc = exc.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2, (rc, err)
    assert "Traceback" not in err
    assert len(lines) == 1 and lines[0].startswith("error: ") and expect in lines[0], err
    assert _snapshot(d) == before     # nothing written, nothing touched
