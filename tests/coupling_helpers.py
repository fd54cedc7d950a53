"""Small LAMMPS particle beds for the coupler tests (real engine, no mocks)."""

import numpy as np

from pastex.engine.engine import ParticleEngine


def frozen_bed(positions, diameters, box_lo, box_hi, periodic="f f p", density=1.0, dt=1e-3):
    """A LAMMPS engine holding spheres that never move (no integrator, no forces)."""
    eng = ParticleEngine()
    lo, hi = np.asarray(box_lo, float), np.asarray(box_hi, float)
    eng.commands([f"boundary {periodic}",
                  "region pastex_b block " + " ".join(f"{a:.17g} {b:.17g}" for a, b in zip(lo, hi))
                  + " units box",
                  "create_box 2 pastex_b", "pair_style zero 1.0", "pair_coeff * *",
                  "neighbor 0.3 bin"])
    n = len(positions)
    eng.lmp.create_atoms(n, list(range(1, n + 1)), [1] * n, np.ravel(positions).tolist())
    r = eng.lmp.numpy.extract_atom("radius")
    r[:n] = 0.5 * np.asarray(diameters, float)
    eng.commands([f"set type 1 density {density:.17g}", "group pastex_paste type 1",
                  f"timestep {dt:.17g}"])
    return eng


def jittered_lattice(lo, hi, spacing, jitter, rng):
    """Sphere centres on a cubic lattice, each moved by up to ``jitter`` per axis.

    Spheres of diameter d do not overlap while spacing - 2 jitter >= d.
    """
    axes = [np.arange(a + 0.5 * spacing, b, spacing) for a, b in zip(lo, hi)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid + rng.uniform(-jitter, jitter, grid.shape)
