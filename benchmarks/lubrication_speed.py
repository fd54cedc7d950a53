"""Speed of the lubrication pair styles in a dense sheared bidisperse box.

One dense periodic box (about 5000 spheres, d and 1.4 d at 1:1 by volume,
phi = 0.55) under steady shear (fix deform xy erate, remap v), one core, is
run three times from the same state with the same number of steps:

(a) contacts only (pair_style granular),
(b) contacts + pastex ``lubricate/pastex`` (``full``: squeeze, shear, pump
    with log terms),
(c) contacts + LAMMPS ``lubricate/poly`` with log terms (flaglog = 1).

Each run is warmed up first; the speed is particle-steps per second of the
timed part, measured in process CPU time (best of a few segments), so that
other processes on a shared machine do not distort the ratios. The last line
printed is one JSON object with the keys
``contacts_only``, ``pastex_lubrication``, ``lammps_lubricate_poly``
[particle-steps/s], ``ratio_vs_lubricate_poly`` = (b)/(c) and
``ratio_vs_contacts_only`` = (b)/(a), plus ``n_particles`` and ``steps``.

Usage::

    OMP_NUM_THREADS=1 python benchmarks/lubrication_speed.py [--particles 5000] [--steps 400]
        [--warmup 100] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from pastex.engine.forcefield import ContactModel, LubricationModel, pair_commands  # noqa: E402
from pastex.engine.lmp import new_lammps  # noqa: E402
from pastex.engine.plugin import load_commands  # noqa: E402

D_SMALL, D_LARGE = 1.0, 1.4
VOLUME_FRACTION = 0.55
STIFFNESS = 1.0e4          # kn [F/L]
FRICTION = 0.5             # mu_p [-]
# timed runs: overdamped flow as the rheometer runs it (rho = 1, d = 1):
# Stokes number rho gdot d^2/eta = 0.1, reduced rate gdot/sqrt(kn) = 1e-3,
# time step about the lubrication limit 0.5 m / (Z 6 pi eta A_sq(h_min))
VISCOSITY = 1.0            # eta_f [F T/L^2]
SHEAR_RATE = 0.1           # [1/T]
TIMESTEP = 2.0e-5          # [T]
# before timing, a fast inertial pre-shear builds a flowing contact network
PRESHEAR_VISCOSITY = 0.01  # [F T/L^2]
PRESHEAR_RATE = 0.5        # [1/T]
PRESHEAR_TIMESTEP = 5.0e-4  # [T]: t_c / 32
PRESHEAR_STRAIN = 0.25     # [-]


def packing(n_target: int, seed: int = 1):
    """Random bidisperse packing at phi = 0.55, relaxed with soft contacts.

    Returns
    -------
    box : float
        Edge of the cubic box [L].
    types, positions : ndarray
        Type (1 small, 2 large) and position [L] of each sphere.
    """
    # 1:1 by volume: n_small / n_large = (D_LARGE / D_SMALL)^3
    ratio = (D_LARGE / D_SMALL) ** 3
    n_large = int(round(n_target / (1.0 + ratio)))
    n_small = n_target - n_large
    vol = np.pi / 6.0 * (n_small * D_SMALL**3 + n_large * D_LARGE**3)
    box = (vol / VOLUME_FRACTION) ** (1.0 / 3.0)
    rng = np.random.default_rng(seed)
    types = np.concatenate([np.ones(n_small, int), np.full(n_large, 2)])
    positions = rng.uniform(0.0, box, size=(n_small + n_large, 3))

    # push overlaps apart: soft repulsion with a capped displacement per step
    lmp = new_lammps()
    cmds = ["units lj", "atom_style sphere", "atom_modify map array",
            "comm_modify vel yes", f"region box block 0 {box} 0 {box} 0 {box}",
            "create_box 2 box"]
    for c in cmds:
        lmp.command(c)
    n = len(types)
    lmp.create_atoms(n, list(range(1, n + 1)), types.tolist(), positions.ravel().tolist())
    for c in [f"set type 1 diameter {D_SMALL}", f"set type 2 diameter {D_LARGE}",
              "pair_style granular", "pair_coeff * * hooke 1000.0 0.5 tangential "
              "linear_nohistory 0.0 0.0 damping mass_velocity",
              "neighbor 0.3 bin", "fix relax all nve/limit 0.01", "fix drag all viscous 5.0",
              "timestep 0.01", "run 1500", "velocity all set 0 0 0",
              "timestep 0.002", "run 800"]:
        lmp.command(c)
    state = _extract(lmp, n)
    lmp.close()
    return box, types, state["x"]


def _extract(lmp, n):
    """Positions, velocities, spins ordered by atom id, and the box tilt."""
    ids = np.asarray(lmp.numpy.extract_atom("id"))[:n]
    order = np.argsort(ids)
    out = {name: np.asarray(lmp.numpy.extract_atom(name))[:n][order].copy()
           for name in ("x", "v", "omega")}
    out["xy"] = lmp.extract_box()[2]
    return out


def _setup(kind, box, types, state, viscosity=VISCOSITY, rate=SHEAR_RATE, dt=TIMESTEP):
    """A LAMMPS instance with the given state and pair setup, sheared."""
    lmp = new_lammps()
    n = len(types)
    xy = state.get("xy", 0.0)
    cmds = ["units lj", "atom_style sphere", "atom_modify map array",
            "comm_modify vel yes",
            f"region box prism 0 {box} 0 {box} 0 {box} {xy:.17g} 0 0", "create_box 2 box"]
    for c in cmds:
        lmp.command(c)
    positions = state["x"]
    vel = state.get("v")
    if vel is None:
        vel = np.zeros_like(positions)
        vel[:, 0] = rate * positions[:, 1]    # affine shear profile
    lmp.create_atoms(n, list(range(1, n + 1)), types.tolist(), positions.ravel().tolist(),
                     v=vel.ravel().tolist())
    if lmp.get_natoms() != n:
        raise RuntimeError(f"created {lmp.get_natoms()} of {n} atoms")
    cmds = [f"set type 1 diameter {D_SMALL} density 1.0",
            f"set type 2 diameter {D_LARGE} density 1.0"]
    if kind in ("full", "simple"):
        cmds += load_commands()
    cmds += pair_commands(ContactModel(STIFFNESS, FRICTION),
                          LubricationModel(viscosity, 1e-3, 0.05, kind),
                          {1: D_SMALL, 2: D_LARGE})
    cmds += ["neighbor 0.1 bin", "neigh_modify every 1 delay 0 check yes",
             f"timestep {dt}", "fix move all nve/sphere",
             f"fix shear all deform 1 xy erate {rate} remap v",
             "thermo 0"]
    for c in cmds:
        lmp.command(c)
    if "omega" in state:
        omega = state["omega"]
        lmp.numpy.extract_atom("omega")[:n] = omega
    return lmp


def preshear(box, types, positions):
    """Shear the packing with contacts and lubrication to strain PRESHEAR_STRAIN."""
    lmp = _setup("full", box, types, {"x": positions}, PRESHEAR_VISCOSITY, PRESHEAR_RATE,
                 PRESHEAR_TIMESTEP)
    steps = int(round(PRESHEAR_STRAIN / (PRESHEAR_RATE * PRESHEAR_TIMESTEP)))
    lmp.command(f"run {steps}")
    state = _extract(lmp, len(types))
    lmp.close()
    # start the timed runs from the affine profile of their own rate plus the
    # pre-shear fluctuations scaled down with the rate
    x = state["x"]
    fluct = state["v"].copy()
    fluct[:, 0] -= PRESHEAR_RATE * x[:, 1]
    state["v"] = fluct * (SHEAR_RATE / PRESHEAR_RATE)
    state["v"][:, 0] += SHEAR_RATE * x[:, 1]
    state["omega"] = state["omega"] * (SHEAR_RATE / PRESHEAR_RATE)
    return state


def run_case(kind: str, box: float, types, state, warmup: int, steps: int, repeats: int):
    """Particle-steps per second of one pair setup on the given state.

    After ``warmup`` untimed steps, ``repeats`` consecutive segments of
    ``steps`` steps are timed with the process CPU time (the machine is
    shared: wall time also counts the time other processes hold the core);
    the fastest segment counts. Wall times are printed alongside.
    """
    lmp = _setup(kind, box, types, state)
    n = len(types)
    lmp.command(f"run {warmup}")
    cpu, wall = [], []
    for _ in range(repeats):
        start_cpu, start_wall = time.process_time(), time.perf_counter()
        lmp.command(f"run {steps} pre no post no")
        cpu.append(time.process_time() - start_cpu)
        wall.append(time.perf_counter() - start_wall)
    newton = "off" if kind == "lammps_poly" else "on"
    lmp.close()
    rate = n * steps / min(cpu)
    print(f"{kind:>12s}: {rate:.3e} particle-steps/s (best of {repeats} x {steps} steps of "
          f"{n} particles; CPU {', '.join(f'{t:.2f}' for t in cpu)} s, wall "
          f"{', '.join(f'{t:.2f}' for t in wall)} s; newton pair {newton})", flush=True)
    return rate


def contacts_per_particle(box, types, state, gap=0.0):
    """Mean number of neighbours with h < gap d_ij (0: touching) per particle."""
    x, xy = state["x"], state["xy"]
    radius = np.where(types == 1, 0.5 * D_SMALL, 0.5 * D_LARGE)
    i, j = np.triu_indices(len(x), 1)
    count = 0
    for lo in range(0, len(i), 2_000_000):    # bounded memory
        a, b = i[lo:lo + 2_000_000], j[lo:lo + 2_000_000]
        d = x[a] - x[b]
        ky = np.round(d[:, 1] / box)
        d[:, 0] -= ky * xy
        d[:, 1] -= ky * box
        d[:, 0] -= np.round(d[:, 0] / box) * box
        d[:, 2] -= np.round(d[:, 2] / box) * box
        r = np.linalg.norm(d, axis=1)
        d_ij = 2 * radius[a] * radius[b] / (radius[a] + radius[b])
        count += np.sum(r - radius[a] - radius[b] < gap * d_ij)
    return 2.0 * count / len(x)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--particles", type=int, default=5000)
    parser.add_argument("--steps", type=int, default=400, help="timed steps per case")
    parser.add_argument("--warmup", type=int, default=100, help="untimed steps per case")
    parser.add_argument("--repeats", type=int, default=5, help="timed segments per case")
    args = parser.parse_args(argv)
    box, types, positions = packing(args.particles)
    print(f"box {box:.3f}, {np.sum(types == 1)} small + {np.sum(types == 2)} large, "
          f"phi = {VOLUME_FRACTION}", flush=True)
    start = time.perf_counter()
    state = preshear(box, types, positions)
    print(f"pre-sheared to strain {PRESHEAR_STRAIN} in {time.perf_counter() - start:.1f} s; "
          f"{contacts_per_particle(box, types, state):.2f} contacts and "
          f"{contacts_per_particle(box, types, state, 0.05):.2f} lubricated neighbours "
          "per particle", flush=True)
    rates = {}
    for key, kind in (("contacts_only", "none"), ("pastex_lubrication", "full"),
                      ("lammps_lubricate_poly", "lammps_poly")):
        rates[key] = run_case(kind, box, types, state, args.warmup, args.steps, args.repeats)
    rates["ratio_vs_lubricate_poly"] = rates["pastex_lubrication"] / rates["lammps_lubricate_poly"]
    rates["ratio_vs_contacts_only"] = rates["pastex_lubrication"] / rates["contacts_only"]
    rates["n_particles"] = len(types)
    rates["steps"] = args.steps
    print(json.dumps({k: float(f"{v:.4g}") for k, v in rates.items()}))


if __name__ == "__main__":
    main()
