"""Regenerate examples/bb_synthetic.csv: planar slot-die data from known parameters.

True parameters (6-parameter Benbow-Bridgwater, planar, in MPa and mm/s):
sigma0 = 0.30 MPa, alpha = 0.40 MPa (mm/s)^-0.5, m = 0.5,
tau0 = 0.010 MPa, beta = 0.020 MPa (mm/s)^-0.8, n = 0.8;
barrel width W0 = 20 mm, dies W = 2 and 4 mm, L = 4, 8, 16, 32 mm,
die velocities 1 to 50 mm/s, 2% multiplicative scatter (seed 7). The file is
written in SI with the units in the header.

Try:  pastex bb fit examples/bb_synthetic.csv --out /tmp/bb_example
"""

from pathlib import Path

import numpy as np

from pastex.bb.model import convert_parameters
from pastex.bb.synthetic import synthetic_rows

TRUE_MPA_MM_S = np.array([0.30, 0.40, 0.5, 0.010, 0.020, 0.8])


def main(path=Path(__file__).with_name("bb_synthetic.csv")):
    # MPa, mm/s -> Pa, m/s: P_new = P / 1e-6 MPa, V_new = V / 1e3 mm/s
    true_si = convert_parameters(TRUE_MPA_MM_S, 1e-6, 1e3)[0]
    rows = synthetic_rows("planar", true_si, [2e-3, 4e-3], [4e-3, 8e-3, 16e-3, 32e-3],
                          [1e-3, 3e-3, 10e-3, 25e-3, 50e-3], barrel=20e-3, noise=0.02, seed=7)
    with open(path, "w") as fh:
        fh.write("# synthetic planar slot-die data, see examples/bb_synthetic.py\n")
        fh.write("die_width [m],die_length [m],velocity [m/s],pressure [Pa],"
                 "barrel_width [m],replicate\n")
        for i in range(rows["pressure"].size):
            cells = [rows[k][i] for k in ("die_size", "die_length", "velocity", "pressure",
                                          "barrel_size")]
            fh.write(",".join(f"{c:.6g}" for c in cells) + ",1\n")
    return path


if __name__ == "__main__":
    print(main())
