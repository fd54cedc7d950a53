"""Terzaghi 1D consolidation of a drained layer, continuum, Darcy solver.

A layer of height H on an impermeable base, drained at the top, carries a
step load q from t = 0; the skeleton is elastic (E_oed) and the fluid is
incompressible (S = 0) or compressible (S > 0). The solver's pore pressure
p(z, t) and the average degree of consolidation U(T_v) are plotted against
the exact series (U = 0.5 at T_v ~ 0.197, U = 0.9 at T_v ~ 0.848).

Run: ``python examples/consolidation.py [--out DIR]`` -> DIR/consolidation.png
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pastex.solvers.terzaghi import (simulate_terzaghi,  # noqa: E402
                                     terzaghi_degree, terzaghi_pressure)


def main(out=".", storage=0.5, oedometric_modulus=1.0):
    """Run S = 0 and S = ``storage``, plot, return the max errors.

    Returns
    -------
    dict
        ``{S: (max p error / q, max U error)}`` over T_v in [0.01, 2], and
        ``"png"``: the written figure's path.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fig, (ax_u, ax_p) = plt.subplots(1, 2, figsize=(11, 4.5))
    tv_fine = np.logspace(-3, np.log10(2.0), 200)
    ax_u.semilogx(tv_fine, terzaghi_degree(tv_fine), "k-", lw=1,
                  label="exact series")
    errors = {}
    for s, style in ((0.0, "o"), (storage, "s")):
        run = simulate_terzaghi(storage=s,
                                oedometric_modulus=oedometric_modulus)
        errors[s] = run.max_error(0.01, 2.0)
        pick = np.unique(np.searchsorted(run.time_factor,
                                         np.logspace(-3, np.log10(2), 25)))
        pick = pick[pick < len(run.time_factor)]
        ax_u.semilogx(run.time_factor[pick], run.degree[pick], style,
                      mfc="none", label=f"solver, S E_oed = "
                      f"{s * oedometric_modulus:g}")
        if s > 0:
            continue
        for tv in (0.01, 0.05, 0.197, 0.5, 0.848):
            i = int(np.argmin(np.abs(run.time_factor - tv)))
            z = np.linspace(0, 1, 200)
            line, = ax_p.plot(terzaghi_pressure(z, run.time_factor[i],
                                                run.initial_pressure)
                              / run.load, z, "-", lw=1)
            ax_p.plot(run.pressure[i, ::4] / run.load, run.depth[::4], "o",
                      ms=3, color=line.get_color(),
                      label=f"T_v = {run.time_factor[i]:.3g}")
    ax_u.axhline(0.5, color="0.7", lw=0.5)
    ax_u.axvline(0.197, color="0.7", lw=0.5)
    ax_u.set_xlabel("T_v = c_v t / H^2")
    ax_u.set_ylabel("U")
    ax_u.set_title("average degree of consolidation")
    ax_u.legend()
    ax_p.invert_yaxis()
    ax_p.set_xlabel("p / q")
    ax_p.set_ylabel("z / H (depth below the drained top)")
    ax_p.set_title("pore pressure, S = 0 (lines: exact)")
    ax_p.legend(fontsize=8)
    fig.tight_layout()
    png = out / "consolidation.png"
    fig.savefig(png, dpi=120)
    plt.close(fig)
    for s, (pe, ue) in errors.items():
        print(f"S E_oed = {s * oedometric_modulus:g}: max |p - p_exact| = "
              f"{100 * pe:.2f}% of the load, max |U - U_exact| = {ue:.4f}")
    print(f"wrote {png}")
    return {**errors, "png": png}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=".", help="output directory")
    main(parser.parse_args().out)
