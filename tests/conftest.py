"""Shared pytest set-up. Tests are mirrored per subpackage (tests/<subpackage>/test_*.py);
the golden data they share lives in tests/data."""

import os

# Under pytest-xdist the suite's own workers already use the cores: a diagnosis there
# simulates in its own process (tests/analysis/test_diagnose_parallel.py asks for 2 workers).
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("LMP2DRAKE_DIAGNOSE_WORKERS", "1")
