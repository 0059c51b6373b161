"""Start-up of the command line: wall time of ``lmp2drake --help``, ``lmp2drake diagnose --help``
and ``lmp2drake track --help``, each a fresh interpreter (this one's), 5 runs each.

What --help costs is the imports: every command module is imported to build the parser, so a
subsystem (pydrake, pandas, matplotlib, scipy) imported at a module's top is paid here. Prints
the median and the fastest run of each command. Run: .venv/bin/python bench/bench_cli_help.py
"""
from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time

RUNS = 5
COMMANDS = ([], ["diagnose"], ["track"])
MAIN = "import sys; from lmp2drake.cli import main; sys.exit(main(sys.argv[1:]))"


def wall_s(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", MAIN, *argv], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    print(f"load average at start {os.getloadavg()[0]:.2f}; {RUNS} runs each")
    for command in COMMANDS:
        times = [wall_s([*command, "--help"]) for _ in range(RUNS)]
        label = " ".join(["lmp2drake", *command, "--help"])
        print(f"{label:<28} median {statistics.median(times):6.3f} s   min {min(times):6.3f} s")


if __name__ == "__main__":
    main()
