"""Bidisperse particle assemblies: composition, random placement, compression.

Dense random packings are made the usual DEM way: non-overlapping random
placement in a dilute periodic box, then a slow isotropic compression to the
target volume fraction with damped frictionless contacts (no lubrication),
then relaxation until overlaps are negligible.
"""

from __future__ import annotations

import math

import numpy as np

from pastex.errors import InputError, RunFailed


def bidisperse_counts(n_particles: int, diameters, small_share: float, basis: str):
    """Numbers of small and large particles.

    Parameters
    ----------
    n_particles : int
        Total number of particles (approximate when ``basis`` is volume).
    diameters : (float, float)
        Small and large diameters [d].
    small_share : float
        Share of small particles by ``basis`` [-] (0.5 for 1:1).
    basis : {"volume", "number"}
        Whether the share is of volume or of number.

    Returns
    -------
    (int, int)
    """
    d1, d2 = diameters
    if basis == "number":
        frac_number = small_share
    else:
        # n1 d1^3 : n2 d2^3 = s : (1 - s)
        w1, w2 = small_share / d1**3, (1.0 - small_share) / d2**3
        frac_number = w1 / (w1 + w2)
    n1 = int(round(n_particles * frac_number))
    return n1, n_particles - n1


def number_share(diameters, small_share: float, basis: str) -> float:
    """Share of small particles by number [-] (``small_share`` itself on a number basis).

    On a volume basis, the share of :func:`bidisperse_counts` of 10,000
    particles (what the scenes have always drawn with).
    """
    if basis == "number":
        return small_share
    n1, n2 = bidisperse_counts(10000, diameters, small_share, basis)
    return n1 / (n1 + n2)


def particle_volume(counts, diameters) -> float:
    """Total solid volume [d^3]."""
    return float(sum(n * math.pi * d**3 / 6.0 for n, d in zip(counts, diameters)))


def random_placement(diameters: np.ndarray, box: np.ndarray, rng: np.random.Generator,
                     max_tries: int = 2000) -> np.ndarray:
    """Place spheres without overlap at random in a periodic box (largest first).

    Parameters
    ----------
    diameters : (N,) array
        Diameters [d], placed in descending order.
    box : (3,) array
        Periodic box lengths [d].
    rng : numpy Generator
    max_tries : int
        Attempts per sphere before giving up.

    Returns
    -------
    (N, 3) array of positions in [0, box).
    """
    order = np.argsort(-diameters, kind="stable")
    n = len(diameters)
    pos = np.empty((n, 3))
    placed_r = np.empty(n)
    # batches of candidates are vectorised against all placed spheres
    for k, idx in enumerate(order):
        r = 0.5 * diameters[idx]
        for _ in range(max_tries // 16):
            cand = rng.random((16, 3)) * box
            if k == 0:
                pos[0] = cand[0]
                break
            d = cand[:, None, :] - pos[None, :k, :]
            d -= box * np.round(d / box)
            gap = np.sqrt((d * d).sum(-1)) - (r + placed_r[None, :k])
            ok = np.flatnonzero((gap > 0).all(axis=1))
            if ok.size:
                pos[k] = cand[ok[0]]
                break
        else:
            raise RunFailed("random placement failed: the initial box is too dense")
        placed_r[k] = r
    out = np.empty_like(pos)
    out[order] = pos
    return out


def build_packing(engine, counts, diameters, volume_fraction: float, stiffness: float,
                  density: float, rng: np.random.Generator, initial_fraction: float = 0.2,
                  triclinic: bool = True, overlap_tolerance: float = 1e-3):
    """Create a periodic box of bidisperse spheres at ``volume_fraction``.

    Parameters
    ----------
    engine : ParticleEngine
        Fresh engine (no box yet).
    counts : (int, int)
        Numbers of small (type 1) and large (type 2) particles.
    diameters : (float, float)
        Their diameters [d].
    volume_fraction : float
        Target solid volume fraction phi [-].
    stiffness : float
        Contact stiffness kn used while compressing [force/length].
    density : float
        Particle density [mass/d^3].
    rng : numpy Generator
    initial_fraction : float
        phi of the random placement before compression [-].
    triclinic : bool
        Make a (zero-tilt) triclinic box so it can be sheared later.
    overlap_tolerance : float
        Largest overlap accepted at the end, in units of the small diameter [-].

    Returns
    -------
    float
        Box edge length L [d].
    """
    if not 0.0 < volume_fraction < 0.74:
        raise InputError(f"particles.volume_fraction = {volume_fraction} must lie in (0, 0.74)")
    vp = particle_volume(counts, diameters)
    edge = (vp / volume_fraction) ** (1.0 / 3.0)
    phi0 = min(initial_fraction, volume_fraction)
    edge0 = (vp / phi0) ** (1.0 / 3.0)
    diam = np.concatenate([np.full(counts[0], diameters[0]), np.full(counts[1], diameters[1])])
    types = np.concatenate([np.ones(counts[0], int), np.full(counts[1], 2)])
    pos = random_placement(diam, np.full(3, edge0), rng)

    e = engine
    shape = (f"prism 0 {edge0:.17g} 0 {edge0:.17g} 0 {edge0:.17g} 0 0 0" if triclinic
             else f"block 0 {edge0:.17g} 0 {edge0:.17g} 0 {edge0:.17g}")
    e.commands([f"region pastex_box {shape} units box", "create_box 2 pastex_box"])
    n = len(diam)
    e.lmp.create_atoms(n, list(range(1, n + 1)), types.tolist(), pos.ravel().tolist())
    e.commands([
        f"set type 1 diameter {diameters[0]:.17g}",
        f"set type 2 diameter {diameters[1]:.17g}",
        f"set type * density {density:.17g}",
        "neighbor 0.3 bin",
        "neigh_modify delay 0 every 1 check yes",
    ])
    # damped frictionless springs for compression only (production redefines pairs)
    m_small = density * math.pi * diameters[0] ** 3 / 6.0
    t_c = math.pi * math.sqrt(0.5 * m_small / stiffness)
    dt = t_c / 25.0
    gamma = 1.0 / (20.0 * t_c)  # background drag: kills kinetic energy quickly
    damp = 2.0 * math.sqrt(stiffness / (0.5 * m_small))  # ~critical normal damping
    e.commands([
        "pair_style granular",
        f"pair_coeff * * hooke {stiffness:.17g} {damp * 0.5 * m_small:.17g} "
        "tangential linear_nohistory 0.0 0.0 damping viscoelastic",
        f"timestep {dt:.17g}",
        "fix pastex_prep_nve all nve/sphere",
        f"fix pastex_prep_drag all viscous {gamma * m_small:.17g}",
    ])
    # compress over many contact times so that overlaps stay small
    n_compress = int(max(2000, 400 * (edge0 / edge - 1.0) * edge / diameters[0] * 10))
    e.command(f"fix pastex_prep_def all deform 1 x final 0 {edge:.17g} y final 0 {edge:.17g} "
              f"z final 0 {edge:.17g} remap x")
    e.run(n_compress)
    e.command("unfix pastex_prep_def")
    tol = overlap_tolerance * diameters[0]
    for _ in range(20):
        e.run(1000)
        if e.max_overlap() < tol:
            break
    else:
        raise RunFailed(f"packing did not relax: largest overlap {e.max_overlap():.3g} d "
                        f"at phi = {volume_fraction} (too close to jamming?)")
    e.commands(["unfix pastex_prep_drag", "unfix pastex_prep_nve",
                "velocity all set 0 0 0", "set group all omega 0 0 0"])
    return edge
