"""Convergence of continuum Terzaghi consolidation with mesh and time step.

Max |p - p_exact| / q over T_v in [0.01, 2] (and the U error), for the
Darcy solver with S = 0 (skeleton storage taken implicitly through the
source slope) and S > 0 (S E_oed = 0.5). Space: cells over the layer at a
fine time step. Time: the step scale r (first step 5e-4 r, growth 1 + r,
largest step r / 2 in T_v; the default is r = 0.02) on a fine mesh.

Run: ``python benchmarks/darcy_terzaghi.py``; the last line is JSON.
"""

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import json  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from pastex.solvers.terzaghi import simulate_terzaghi  # noqa: E402


def run(n_cells, r, storage):
    return simulate_terzaghi(n_cells=n_cells, storage=storage,
                             first_step=5e-4 * r, growth=1.0 + r,
                             max_step=0.5 * r).max_error(0.01, 2.0)


def main():
    result = {}
    for storage in (0.0, 0.5):
        tag = "S0" if storage == 0 else "S0.5"
        t0 = time.perf_counter()
        default = run(100, 0.02, storage)
        print(f"[{tag}] default (100 cells, r = 0.02): max p error "
              f"{default[0]:.2e} q, max U error {default[1]:.2e} "
              f"({time.perf_counter() - t0:.2f} s)")
        cells = [10, 20, 40, 80]
        space = [run(n, 0.0025, storage) for n in cells]
        print(f"[{tag}] space, r = 0.0025:")
        for n, (pe, ue) in zip(cells, space):
            print(f"    {n:5d} cells  p {pe:.3e}  U {ue:.3e}")
        order_x = np.polyfit(np.log(1.0 / np.array(cells)),
                             np.log([e[0] for e in space]), 1)[0]
        steps = [0.04, 0.02, 0.01, 0.005]
        times = [run(200, r, storage) for r in steps]
        print(f"[{tag}] time, 200 cells:")
        for r, (pe, ue) in zip(steps, times):
            print(f"    r = {r:6.4f}  p {pe:.3e}  U {ue:.3e}")
        order_t = np.polyfit(np.log(steps), np.log([e[0] for e in times]),
                             1)[0]
        print(f"[{tag}] observed order: space {order_x:.2f}, time "
              f"{order_t:.2f}")
        result[f"max_p_error_default_{tag}"] = round(default[0], 5)
        result[f"max_U_error_default_{tag}"] = round(default[1], 5)
        result[f"order_space_{tag}"] = round(float(order_x), 3)
        result[f"order_time_{tag}"] = round(float(order_t), 3)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
