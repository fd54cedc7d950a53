"""Fixed-bed pressure drop through the square-entry die: mesh convergence.

Short die (W0/W = 4, L/W = 2) and long die (L/W = 20), uniform and graded
cells, against the Richardson-extrapolated limit and the series resistance
of barrel and land. The observed order is the one of a domain with
re-entrant corners (no manufactured solution; 4/3 expected for p ~ r^(2/3)).

Run: ``python benchmarks/darcy_pressure_drop.py``; the last line is JSON.
"""

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import json  # noqa: E402

from pastex.solvers.darcy import KozenyCarman  # noqa: E402
from pastex.solvers.fixed_bed import (die_pressure_drop,  # noqa: E402
                                      richardson, series_pressure_drop)

MU, FLOW, PHI = 1.3, 0.7, 0.55
MODEL = KozenyCarman(1.0)


def main():
    k = float(MODEL(PHI))
    sizes = [1.0, 0.5, 0.25, 0.125, 0.0625]
    result = {}
    for label, geometry in (("short", (8.0, 8.0, 2.0, 4.0)),
                            ("long", (8.0, 8.0, 2.0, 40.0))):
        series = series_pressure_drop(*geometry, k, MU, FLOW)
        for grading in (None, 3.0):
            tag = f"{label}_{'uniform' if grading is None else 'graded3'}"
            drops = [die_pressure_drop(*geometry, h, MODEL, MU, FLOW,
                                       volume_fraction=PHI, grading=grading)
                     for h in sizes]
            reference, order = richardson(drops)
            print(f"[{tag}] W0, L_b, W, L = {geometry}; series "
                  f"{series:.6g}, Richardson limit {reference:.6g} "
                  f"(+{100 * (reference / series - 1):.2f}% over series), "
                  f"observed order {order:.2f}")
            for h, d in zip(sizes, drops):
                print(f"    h = {h:7.4f}  dP = {d:.6g}  vs limit "
                      f"{100 * (d / reference - 1):+.3f}%  vs series "
                      f"{100 * (d / series - 1):+.3f}%")
            result[f"order_{tag}"] = round(order, 3)
            result[f"err_vs_limit_h0.25_{tag}"] = round(
                drops[2] / reference - 1, 5)
            result[f"limit_over_series_{tag}"] = round(reference / series, 5)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
