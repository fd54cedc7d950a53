"""The demo die on one and on two MPI ranks: the same flow, statistically.

``python -m pytest -m validation tests/validation/test_mpi_statistics.py``
runs the built-in small-die demo (force drive, 12 time units, ~2000 paste
spheres) under ``pastex run`` and under ``mpirun -np 2 python -m pastex run``
(about 2 + 1.5 minutes). A dense granular flow amplifies the round-off by
which two ranks' force sums differ from one's (docs/scaling.md), so the two
runs are two samples of one flow: their window means must agree within 3
standard errors (block means of the averaging window, the run's second
half; the two errors added in quadrature) and their counters and geometry
exactly. Measured 2026-12-23: docs/validation.md, MPI.
"""

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.validation
ROOT = Path(__file__).resolve().parents[2]

#: time-series columns compared (the drive's pressure, the flow it gives, the die's phi)
COLUMNS = ("pressure_drop_total", "die_velocity", "barrel_velocity", "flow_rate",
           "die_volume_fraction")
#: summary keys that depend on the case alone
EXACT = ("steps", "time_step", "duration", "density", "die_width", "die_length",
         "barrel_width", "barrel_length", "depth", "h_min")


def window_mean_and_error(path: Path, column: str, blocks: int = 4):
    """Mean of the second half of a time-series column and its block standard error."""
    with open(path) as fh:
        x = np.array([float(r[column]) for r in csv.DictReader(fh)])
    w = x[len(x) // 2:]
    means = np.array([b.mean() for b in np.array_split(w, blocks)])
    return float(w.mean()), float(means.std(ddof=1) / np.sqrt(blocks))


def demo(run_python, out: Path, nprocs: int) -> dict:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    run_python(["-m", "pastex", "run", "--out", out, "--quiet"], nprocs, timeout=1800, env=env)
    return json.loads((out / "summary.json").read_text())


def test_demo_on_two_ranks_is_a_sample_of_the_one_rank_flow(run_python, tmp_path):
    one = demo(run_python, tmp_path / "one", 1)
    two = demo(run_python, tmp_path / "two", 2)
    for key in EXACT:
        if key in one:
            assert two[key] == one[key], key
    lines = []
    for column in COLUMNS:
        m1, e1 = window_mean_and_error(tmp_path / "one" / "timeseries.csv", column)
        m2, e2 = window_mean_and_error(tmp_path / "two" / "timeseries.csv", column)
        z = (m2 - m1) / np.hypot(e1, e2)
        lines.append(f"{column}: {m1:.4g} +- {e1:.2g} | {m2:.4g} +- {e2:.2g} | {z:+.2f}")
        assert abs(z) < 3.0, lines[-1]
    print("\n".join(lines))
