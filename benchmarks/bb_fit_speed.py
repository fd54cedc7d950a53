"""Speed of a 100-row Benbow-Bridgwater fit with a 1000-resample bootstrap.

Run on one core:

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 taskset -c 0 python benchmarks/bb_fit_speed.py

Prints a few lines, then one JSON line last: the fit without bootstrap, the fit
with the bootstrap (the figure that must stay under 5 s), the CLI with --out
(CSV reading, fit, bootstrap, JSON, CSV and three PNGs), and the vectorised
bootstrap against a loop of scipy least_squares fits over the same resamples.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pastex.bb import fit
from pastex.bb.fit import _levenberg_marquardt_batch, _Problem
from pastex.bb.synthetic import synthetic_data, synthetic_rows
from pastex.cli import main

TRUE = [0.2, 0.5, 0.6, 0.01, 0.03, 0.8]  # MPa, mm/s
UNITS = {"length": "mm", "velocity": "mm/s", "pressure": "MPa"}
DIES, LENGTHS = [1.0, 2.0], [0.0, 4.0, 8.0, 16.0, 32.0]
VELOCITIES = list(np.geomspace(0.3, 30.0, 10))
BOOTSTRAP = 1000
LOOP_RESAMPLES = 200


def best_of(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main_():
    data = synthetic_data("axisymmetric", TRUE, DIES, LENGTHS, VELOCITIES, 20.0, seed=1,
                          units=UNITS)
    assert data.rows == 100
    fit(data, bootstrap=10)  # warm imports
    t_fit, _ = best_of(lambda: fit(data, bootstrap=0))
    t_total, result = best_of(lambda: fit(data, bootstrap=BOOTSTRAP, seed=0))
    print(f"fit {t_fit:.3f} s, fit + {BOOTSTRAP} bootstrap {t_total:.3f} s, "
          f"scipy refits {result.bootstrap_info['refit_with_scipy']}")

    # vectorised batch vs one scipy least_squares per resample, same resamples
    p_ref = np.exp(np.mean(np.log(data.pressure)))
    v_ref = np.exp(np.mean(np.log(data.velocity)))
    problem = _Problem(data.velocity / v_ref, data.entry, data.land, data.pressure / p_ref, 6)
    theta = problem.solve()
    rng = np.random.default_rng(0)
    counts = rng.multinomial(100, np.full(100, 0.01), size=LOOP_RESAMPLES).astype(float)
    start = np.repeat(theta[None], LOOP_RESAMPLES, axis=0)
    t_batch, (batch, _) = best_of(lambda: _levenberg_marquardt_batch(problem, start, counts))
    t0 = time.perf_counter()
    loop = np.array([problem.solve(weights=w, starts=[theta]) for w in counts])
    t_loop = time.perf_counter() - t0
    agree = float(np.max(np.abs(batch - loop) / (np.abs(loop) + 1e-6)))
    print(f"{LOOP_RESAMPLES} resamples: batch {t_batch:.3f} s, scipy loop {t_loop:.3f} s, "
          f"max relative difference {agree:.2e}")

    rows = synthetic_rows("axisymmetric", TRUE, DIES, LENGTHS, VELOCITIES, 20.0, seed=1)
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "runs.csv"
        with csv.open("w") as fh:
            fh.write("die_diameter [mm],die_length [mm],velocity [mm/s],pressure [MPa],"
                     "barrel_diameter [mm]\n")
            for i in range(100):
                fh.write(",".join(f"{rows[k][i]:.9g}" for k in
                                  ("die_size", "die_length", "velocity", "pressure",
                                   "barrel_size")) + "\n")
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            code = main(["bb", "fit", str(csv), "--out", str(Path(tmp) / "out")])
        t_cli = time.perf_counter() - t0
        assert code == 0
    print(f"pastex bb fit --out (in-process, 1000 bootstrap, 3 PNGs) {t_cli:.3f} s")
    print(json.dumps({
        "rows": data.rows, "bootstrap": BOOTSTRAP, "seconds_fit": round(t_fit, 4),
        "seconds_total": round(t_total, 4), "seconds_cli_out": round(t_cli, 4),
        "loop_resamples": LOOP_RESAMPLES, "seconds_batch": round(t_batch, 4),
        "seconds_scipy_loop": round(t_loop, 4), "loop_over_batch": round(t_loop / t_batch, 1),
        "batch_vs_loop_max_rel_diff": agree,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main_())
