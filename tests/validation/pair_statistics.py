"""Pair statistics of a rheometer dump (``output.dump_interval`` > 0).

    python tests/validation/pair_statistics.py DUMP --rate GDOT --h-min H --h-max H
        [--viscosity ETA] [--model full]

Over the second half of the frames: the hydrodynamic shear stress recomputed
with the NumPy reference (pastex.engine.lubrication) and split into its
squeeze (normal) and shear (tangential) parts and into closing and opening
pairs, and its yx component (r_y F_x) beside the xy one (r_x F_y); the
mechanical coordination number Zc (pairs with h < 0) and Zhmin
(h < h_min d_ij); the mean |relative normal velocity| and the mean relative
tangential velocity (centre and surface) of the lubricated pairs (seed 4.3.1).
Periodic images from pastex.engine.lubrication.sheared_box_pairs (an image
across the sheared boundary moves with gdot L_y: Lees-Edwards, ``remap v``).
"""

import argparse

import numpy as np

from pastex.engine import lubrication as ref


def frames(path):
    """(box bounds rows, atom array) of each frame of a LAMMPS custom dump."""
    with open(path) as f:
        while f.readline():
            f.readline()                      # timestep
            f.readline()
            n = int(f.readline())
            f.readline()
            bounds = [list(map(float, f.readline().split())) for _ in range(3)]
            f.readline()
            yield bounds, np.loadtxt([f.readline() for _ in range(n)], ndmin=2)


def frame_statistics(bounds, d, rate, eta, h_min, h_max, model):
    tilt = bounds[0][2] if len(bounds[0]) > 2 else 0.0
    lx = (bounds[0][1] - max(0.0, tilt)) - (bounds[0][0] - min(0.0, tilt))
    ly, lz = bounds[1][1] - bounds[1][0], bounds[2][1] - bounds[2][0]
    a, x, v, w = d[:, 2], d[:, 3:6], d[:, 6:9], d[:, 9:12]
    i, j, r_ij, v_j = ref.sheared_box_pairs(x, v, (lx, ly, lz), tilt, rate)
    r = np.linalg.norm(r_ij, axis=1)
    d_ij = 2 * a[i] * a[j] / (a[i] + a[j])
    h = r - a[i] - a[j]
    m = h < h_max * d_ij
    i, j, r_ij, v_j, r, h, d_ij = i[m], j[m], r_ij[m], v_j[m], r[m], h[m], d_ij[m]
    f, _, _ = ref.lubrication_forces(r_ij, np.zeros_like(r_ij), v[i], v_j, w[i], w[j],
                                     a[i], a[j], eta, h_min, h_max, model)
    n = r_ij / r[:, None]
    f_n = np.sum(f * n, axis=1)[:, None] * n
    volume = lx * ly * lz

    def shear(force):
        return -np.sum(r_ij[:, 0] * force[:, 1]) / volume

    dv = v[i] - v_j
    dv_n = np.sum(dv * n, axis=1)
    dv_t = np.linalg.norm(dv - dv_n[:, None] * n, axis=1)
    dv_s = dv - np.cross(w[i], a[i][:, None] * n) - np.cross(w[j], a[j][:, None] * n)
    dv_st = np.linalg.norm(dv_s - np.sum(dv_s * n, axis=1)[:, None] * n, axis=1)
    closing = (dv_n < 0)[:, None]
    return {"sigma_h": shear(f), "sigma_h_yx": -np.sum(r_ij[:, 1] * f[:, 0]) / volume,
            "normal": shear(f_n), "tangential": shear(f - f_n),
            "closing": shear(f * closing), "opening": shear(f * ~closing),
            "Zc": 2 * np.sum(h < 0) / len(a), "Zhmin": 2 * np.sum(h < h_min * d_ij) / len(a),
            "mean_abs_vn": np.mean(np.abs(dv_n)), "mean_vt_centre": np.mean(dv_t),
            "mean_vt_surface": np.mean(dv_st), "mean_gap": np.mean(h[h > 0])}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dump")
    ap.add_argument("--rate", type=float, required=True)
    ap.add_argument("--h-min", type=float, required=True)
    ap.add_argument("--h-max", type=float, required=True)
    ap.add_argument("--viscosity", type=float, default=1.0)
    ap.add_argument("--model", default="full")
    args = ap.parse_args()
    stats = [frame_statistics(b, d, args.rate, args.viscosity, args.h_min, args.h_max, args.model)
             for b, d in frames(args.dump)]
    stats = stats[len(stats) // 2:]
    for key in stats[0]:
        print(f"{key:16s} {np.mean([s[key] for s in stats]):.4g}")


if __name__ == "__main__":
    main()
