"""Two-particle checks of the lubrication plugin and the contact model.

LAMMPS (pair_style hybrid/overlay granular lubricate/pastex, built by
pastex.engine.forcefield) against the NumPy reference of
pastex.engine.lubrication: forces and torques to 1e-10 relative, Newton's
third law, independence of which particle LAMMPS calls i, the virial split,
and LAMMPS's own lubricate/poly breaking the symmetry for unequal radii
(lammps issue #1933).
"""

from __future__ import annotations

import numpy as np
import pytest

from pastex.engine import lubrication as ref
from pastex.engine.forcefield import ContactModel, LubricationModel, pair_commands
from pastex.engine.lmp import new_lammps
from pastex.engine.plugin import load_commands

ETA = 1.3            # fluid viscosity [F T / L^2]
H_MIN = 1e-3         # [d_ij]
H_MAX = 0.05         # [d_ij]
KN = 2.0e4           # normal stiffness [F / L]
MU = 0.4             # friction coefficient [-]
KT = 2.0 / 7.0 * KN  # tangential stiffness [F / L]
DT = 1e-4            # time step of the one-step friction runs [T]
BOX = 8.0            # half-width of the periodic box [L]
RTOL = 1e-10

# a fixed, not axis-aligned line of centres
N_HAT = np.array([0.48, -0.6, 0.64]) / np.linalg.norm([0.48, -0.6, 0.64])


def _tangent(n):
    t = np.cross(n, [0.0, 0.0, 1.0])
    return t / np.linalg.norm(t)


T_HAT = _tangent(N_HAT)
B_HAT = np.cross(N_HAT, T_HAT)


def run_pair(a, x, v, w, kind="full", swap=False, steps=0, extra=(), newton="on",
             one_type=False, contact_style="auto", velocity="surface"):
    """Forces and torques of two spheres from LAMMPS.

    Parameters
    ----------
    a, x, v, w : sequences of two radii / 3-vectors
        Radii, positions, velocities, angular velocities of spheres 0 and 1.
    kind : str
        Lubrication kind of :class:`LubricationModel`.
    swap : bool
        Create sphere 1 first, so that LAMMPS's pair loop sees the pair the
        other way round.
    steps : int
        Steps to run (0: forces from setup; 1 with no integrator: the
        tangential contact history grows by v_t dt once).
    extra : sequence of str
        Commands issued before the run (computes).
    one_type : bool
        Put both spheres in type 1 even if their radii differ, so that the
        plugin computes the coefficients per pair instead of from its table.
    contact_style : str
        Pair style of the contacts (:class:`ContactModel` ``style``).
    velocity : str
        Relative velocity of the shear term (:class:`LubricationModel`).

    Returns
    -------
    dict
        ``f`` and ``t`` (2, 3) arrays for spheres 0 and 1, and the LAMMPS
        instance under ``lmp`` (closed by the caller).
    """
    lmp = new_lammps()
    order = [1, 0] if swap else [0, 1]
    if one_type:
        types = {1: 2.0 * max(a)}
    else:
        types = {1: 2.0 * a[0], 2: 2.0 * a[1]} if a[0] != a[1] else {1: 2.0 * a[0]}
    cmds = [
        "units lj", "atom_style sphere", "atom_modify map array",
        f"newton {newton}", "comm_modify vel yes",
        f"region box block {-BOX} {BOX} {-BOX} {BOX} {-BOX} {BOX}",
        f"create_box {len(types)} box",
    ]
    for k in order:
        t = 1 if (len(types) == 1 or k == 0) else 2
        cmds.append("create_atoms {} single {:.17g} {:.17g} {:.17g}".format(t, *x[k]))
    for atom_id, k in enumerate(order, start=1):
        cmds.append(f"set atom {atom_id} diameter {2.0 * a[k]:.17g} density 1.0")
        cmds.append("set atom {} vx {:.17g} vy {:.17g} vz {:.17g}".format(atom_id, *v[k]))
        cmds.append("set atom {} omega {:.17g} {:.17g} {:.17g}".format(atom_id, *w[k]))
    cmds += load_commands()
    cmds += pair_commands(ContactModel(KN, MU, style=contact_style),
                          LubricationModel(ETA, H_MIN, H_MAX, kind, velocity), types)
    cmds += ["neighbor 0.2 bin", f"timestep {DT}", *extra, f"run {steps}"]
    for c in cmds:
        lmp.command(c)
    ids = np.asarray(lmp.numpy.extract_atom("id"))[:2]
    f = np.asarray(lmp.numpy.extract_atom("f"))[:2]
    t = np.asarray(lmp.numpy.extract_atom("torque"))[:2]
    # atom id -> sphere index
    sphere = [order[i - 1] for i in ids]
    out_f = np.zeros((2, 3))
    out_t = np.zeros((2, 3))
    out_f[sphere] = f
    out_t[sphere] = t
    return {"f": out_f, "t": out_t, "lmp": lmp}


def reference(a, x, v, w, kind="full", contact_steps=0, contact_style="granular",
              velocity="surface"):
    """Forces and torques on spheres 0 and 1 from the NumPy reference."""
    lever = "radius" if contact_style == "gran/hooke/history" else "contact"
    f_l, t_li, t_lj = ref.lubrication_forces(x[0], x[1], v[0], v[1], w[0], w[1],
                                             a[0], a[1], ETA, H_MIN, H_MAX, kind, velocity)
    f_c, t_ci, t_cj, _ = ref.contact_forces(x[0], x[1], v[0], v[1], w[0], w[1], a[0], a[1],
                                            KN, KT, MU, dt=DT * contact_steps, lever=lever)
    f_i = (f_l + f_c)[0]
    return np.array([f_i, -f_i]), np.array([(t_li + t_ci)[0], (t_lj + t_cj)[0]])


def configuration(beta, gap, motion, a0=0.5):
    """Radii, positions, velocities, spins of a test pair.

    ``gap`` is in units of d_ij; ``motion`` names the relative motion.
    """
    a = (a0, beta * a0)
    d_ij = 2.0 * a[0] * a[1] / (a[0] + a[1])
    r = a[0] + a[1] + gap * d_ij
    x0 = np.array([0.3, -0.2, 0.1])
    x = (x0 + 0.5 * r * N_HAT, x0 - 0.5 * r * N_HAT)    # n = (x_0 - x_1)/r = N_HAT
    zero = np.zeros(3)
    v = [zero, zero]
    w = [zero, zero]
    if motion == "approach":
        v = [-0.7 * N_HAT, 0.4 * N_HAT]
    elif motion == "separate":
        v = [0.3 * N_HAT, -0.2 * N_HAT]
    elif motion == "slide":
        v = [0.5 * T_HAT, -0.25 * B_HAT]
    elif motion == "rotate":
        w = [0.8 * T_HAT + 0.3 * N_HAT, -0.6 * B_HAT]
    elif motion == "roll":            # rolling without slip: the pump mode alone
        w = [0.9 * B_HAT, -0.9 * B_HAT / beta]
    elif motion == "corotate":        # same spin: surfaces shear past each other
        w = [0.9 * B_HAT, 0.9 * B_HAT]
    elif motion == "combined":
        v = [np.array([0.31, -0.72, 0.15]), np.array([-0.4, 0.22, 0.5])]
        w = [np.array([0.6, 0.1, -0.9]), np.array([-0.3, 0.8, 0.25])]
    else:
        raise ValueError(motion)
    return a, x, v, w


def rel_err(got, want, scale=0.0):
    """max |got - want| over max(|want|, scale): torques that vanish by
    symmetry are compared on the scale of force x radius."""
    scale = max(np.max(np.abs(want)), scale, 1e-300)
    return np.max(np.abs(got - want)) / scale


def check(out, f_ref, t_ref, a, rtol=RTOL):
    """Forces and torques of a LAMMPS run against the reference."""
    # a pair's forces and torques share one scale (force = torque / radius):
    # pure rolling has round-off forces and finite torques
    scale_f = max(np.max(np.abs(f_ref)), np.max(np.abs(t_ref)) / max(a))
    err_f = rel_err(out["f"], f_ref, scale_f)
    err_t = rel_err(out["t"], t_ref, scale_f * max(a))
    assert err_f < rtol, f"force error {err_f:.3g}"
    assert err_t < rtol, f"torque error {err_t:.3g}"
    return err_f, err_t


MOTIONS = ("approach", "separate", "slide", "rotate", "roll", "corotate", "combined")
GAPS = (0.0005, 0.002, 0.01, 0.03, 0.049)    # [d_ij]: below h_min, then inside


KINDS = ("full", "simple", "jeffrey")


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("beta", [1.0, 1.5])
@pytest.mark.parametrize("gap", GAPS)
@pytest.mark.parametrize("motion", MOTIONS)
def test_lubrication_matches_reference(kind, beta, gap, motion):
    a, x, v, w = configuration(beta, gap, motion)
    out = run_pair(a, x, v, w, kind)
    out["lmp"].close()
    f_ref, t_ref = reference(a, x, v, w, kind)
    if kind == "simple" and motion == "roll":
        # rolling without slip moves no surface past the other, and the
        # simple model has no pump: nothing but round-off
        assert np.max(np.abs(out["f"])) < 1e-12 and np.max(np.abs(out["t"])) < 1e-12
        assert np.max(np.abs(f_ref)) < 1e-12 and np.max(np.abs(t_ref)) < 1e-12
        return
    assert max(np.max(np.abs(f_ref)), np.max(np.abs(t_ref))) > 1e-3
    check(out, f_ref, t_ref, a)
    # Newton's third law to round-off
    assert np.max(np.abs(out["f"][0] + out["f"][1])) <= 1e-14 * np.max(np.abs(out["f"]))


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("beta", [1.0, 1.5])
@pytest.mark.parametrize("gap", (0.0005, 0.01, 0.049))
@pytest.mark.parametrize("motion", ("slide", "rotate", "corotate", "combined"))
def test_centre_velocity_matches_reference(kind, beta, gap, motion):
    """``velocity centre`` (seed eqs. 2.2b, 4.1a as printed): the shear term
    sees v_i - v_j only; spins act through the pump and the torques alone."""
    a, x, v, w = configuration(beta, gap, motion)
    out = run_pair(a, x, v, w, kind, velocity="centre")
    out["lmp"].close()
    f_ref, t_ref = reference(a, x, v, w, kind, velocity="centre")
    if motion == "corotate" or (kind == "simple" and motion == "rotate"):
        # no translation, and no pump (equal spins, or the simple model):
        # nothing at all, where the surface velocity would shear the film
        assert np.max(np.abs(out["f"])) < 1e-12 and np.max(np.abs(out["t"])) < 1e-12
        assert np.max(np.abs(f_ref)) < 1e-12 and np.max(np.abs(t_ref)) < 1e-12
        return
    assert max(np.max(np.abs(f_ref)), np.max(np.abs(t_ref))) > 1e-3
    check(out, f_ref, t_ref, a)
    if motion == "rotate":
        # spins alone move no centre: no force at all
        assert np.max(np.abs(out["f"])) < 1e-14 * np.max(np.abs(out["t"]))
    assert np.max(np.abs(out["f"][0] + out["f"][1])) <= 1e-14 * np.max(np.abs(out["f"]))


@pytest.mark.parametrize("beta", [1.0, 1.5])
def test_rigid_rotation_of_a_pair_is_force_free_only_with_surface_velocity(beta):
    """A pair turning as one rigid body (orbit and spins at the same rate)
    shears no fluid film: with the surface velocity the force is the
    O(h) residue of the gap, with centre velocities it is a full shear force."""
    a, x, v, w = configuration(beta, 0.01, "slide")
    omega = 0.7 * B_HAT
    centre = 0.5 * (x[0] + x[1])
    v = [np.cross(omega, x[k] - centre) for k in (0, 1)]
    w = [omega, omega]
    forces = {}
    for velocity in ("surface", "centre"):
        out = run_pair(a, x, v, w, "full", velocity=velocity)
        out["lmp"].close()
        forces[velocity] = np.linalg.norm(out["f"][0])
    d_ij = 2.0 * a[0] * a[1] / (a[0] + a[1])
    # what is left: the film's own thickness h = 0.01 d_ij turning with the pair
    assert forces["surface"] < 0.02 * d_ij / (a[0] + a[1]) * forces["centre"]
    assert forces["centre"] > 1e-2


def test_velocity_option_needs_the_plugin():
    with pytest.raises(ValueError, match="velocity"):
        LubricationModel(ETA, H_MIN, H_MAX, "lammps_poly", "centre")
    with pytest.raises(ValueError, match="velocity"):
        LubricationModel(ETA, H_MIN, H_MAX, "full", "center")


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("gap", [0.0005, 0.02, 0.049, 0.0501])
def test_radii_within_one_type(kind, gap):
    """Radii that differ from the type's largest use the per-pair path."""
    a, x, v, w = configuration(1.5, gap, "combined")
    out = run_pair(a, x, v, w, kind, one_type=True)
    out["lmp"].close()
    f_ref, t_ref = reference(a, x, v, w, kind)
    if gap > H_MAX:
        assert np.all(out["f"] == 0.0) and np.all(f_ref == 0.0)
    else:
        check(out, f_ref, t_ref, a)


@pytest.mark.parametrize("beta", [1.0, 1.5])
@pytest.mark.parametrize("kind", KINDS)
def test_no_force_beyond_h_max(beta, kind):
    a, x, v, w = configuration(beta, 0.051, "combined")
    out = run_pair(a, x, v, w, kind)
    out["lmp"].close()
    assert np.all(out["f"] == 0.0)
    assert np.all(out["t"] == 0.0)
    # the same pair just inside feels the full force
    a, x, v, w = configuration(beta, 0.0499, "combined")
    out = run_pair(a, x, v, w, kind)
    out["lmp"].close()
    assert np.max(np.abs(out["f"])) > 0.1


def test_below_h_min_is_clamped():
    """Every gap below h_min d_ij gives the force of h_min d_ij (seed eq. 3.10)."""
    forces = []
    for gap in (0.001, 0.0004, -0.002):
        a, x, v, w = configuration(1.5, gap, "combined")
        f_l, _, _ = ref.lubrication_forces(x[0], x[1], v[0], v[1], w[0], w[1], a[0], a[1],
                                           ETA, H_MIN, H_MAX, "full")
        forces.append(f_l[0])
    # the direction n is the same; only the clamp decides the magnitude
    np.testing.assert_allclose(forces[1], forces[0], rtol=1e-12)
    np.testing.assert_allclose(forces[2], forces[0], rtol=1e-12)


@pytest.mark.parametrize("kind", KINDS)
def test_independent_of_pair_order_unequal_radii(kind):
    """The force on each sphere does not depend on which one LAMMPS calls i."""
    a, x, v, w = configuration(1.5, 0.004, "combined")
    one = run_pair(a, x, v, w, kind)
    two = run_pair(a, x, v, w, kind, swap=True)
    one["lmp"].close()
    two["lmp"].close()
    assert rel_err(two["f"], one["f"]) < 1e-14
    assert rel_err(two["t"], one["t"], np.max(np.abs(one["f"])) * max(a)) < 1e-14
    assert np.max(np.abs(one["f"].sum(axis=0))) <= 1e-14 * np.max(np.abs(one["f"]))


def test_lammps_lubricate_poly_is_not_antisymmetric():
    """lubricate/poly (flaglog 1) gives F_ij != -F_ji for unequal radii (#1933).

    The measured residual |F_0 + F_1| / |F_0| is about 2% for this pair; the
    plugin's is round-off. For equal radii lubricate/poly is symmetric.
    """
    a, x, v, w = configuration(1.5, 0.004, "approach")
    poly = run_pair(a, x, v, w, "lammps_poly")
    ours = run_pair(a, x, v, w, "full")
    poly["lmp"].close()
    ours["lmp"].close()
    asym_poly = np.linalg.norm(poly["f"].sum(axis=0)) / np.linalg.norm(poly["f"][0])
    asym_ours = np.linalg.norm(ours["f"].sum(axis=0)) / np.linalg.norm(ours["f"][0])
    assert asym_poly > 1e-3
    assert asym_ours < 1e-14
    a, x, v, w = configuration(1.0, 0.004, "approach")
    poly_eq = run_pair(a, x, v, w, "lammps_poly")
    poly_eq["lmp"].close()
    asym_eq = np.linalg.norm(poly_eq["f"].sum(axis=0)) / np.linalg.norm(poly_eq["f"][0])
    assert asym_eq < 1e-12


@pytest.mark.parametrize("motion", ["approach", "slide", "rotate", "roll", "corotate",
                                    "combined"])
def test_equal_spheres_full_against_lammps_lubricate_poly(motion):
    """Equal radii: xi = h/a, and 'full' has LAMMPS's forces exactly.

    The torques differ only by the pump: LAMMPS 22 Jul 2025 uses Kim &
    Karrila's eq. 9.27, A_pu = a^3 [2b/(5(1+b)) ln(a/h) + 2(8+6b+33b^2)/
    (125(1+b)^2) (h/a) ln(a/h)] (changed in 2016 from the form the seed
    prints), on top of the contact-point torque of the tangential force.
    """
    a, x, v, w = configuration(1.0, 0.004, motion)
    poly = run_pair(a, x, v, w, "lammps_poly")
    ours = run_pair(a, x, v, w, "full")
    poly["lmp"].close()
    ours["lmp"].close()
    assert rel_err(ours["f"], poly["f"]) < 1e-12
    # rebuild LAMMPS's torque from ours: swap the pump
    rad = a[0]
    d_ij = rad
    h = 0.004 * d_ij
    hs = h / rad
    b = 1.0
    log_inv = np.log(1.0 / hs)
    pump_lammps = rad**3 * (2 * b / (5 * (1 + b)) * log_inv
                            + 2 * (8 + 6 * b + 33 * b * b) / (125 * (1 + b) ** 2) * hs * log_inv)
    res = ref.resistances(rad, rad, h, H_MIN, H_MAX, "full")
    dw = np.asarray(w[0]) - np.asarray(w[1])
    dw_t = dw - np.dot(dw, N_HAT) * N_HAT
    swap = 8 * np.pi * ETA * (pump_lammps - res.pump_i[()]) * dw_t
    expect = ours["t"] - np.array([swap, -swap])
    assert rel_err(poly["t"], expect, np.max(np.abs(poly["f"])) * rad) < 1e-12
    if motion in ("approach", "slide", "corotate"):
        assert np.all(dw_t == 0.0)


def test_leading_squeeze_term_is_the_seeds():
    """6 pi eta A_sq -> 6 pi eta beta^2/(1+beta)^2 a_i^2 / h as h -> 0."""
    d_i, d_j = 1.0, 1.5
    a_i = 0.5 * d_i
    beta = d_j / d_i
    for h in (1e-7, 1e-9):
        got = ref.squeeze_resistance(d_i, d_j, h, 1e-12, viscosity=ETA)
        want = 6 * np.pi * ETA * beta**2 / (1 + beta) ** 2 * a_i**2 / h
        assert abs(got / want - 1.0) < 20 * h / a_i * np.log(a_i / h) + 1e-12
    # symmetric under i <-> j, and the simple model has the same leading term
    np.testing.assert_allclose(ref.squeeze_resistance(d_j, d_i, 1e-3, 1e-3),
                               ref.squeeze_resistance(d_i, d_j, 1e-3, 1e-3), rtol=1e-14)
    h = 1e-9
    np.testing.assert_allclose(ref.squeeze_resistance(d_i, d_j, h, 1e-12, "simple"),
                               ref.squeeze_resistance(d_i, d_j, h, 1e-12, "full"), rtol=1e-6)


def test_reference_symmetry_of_resistances():
    """A_sq and A_sh are symmetric in the radii; the pump is evaluated per side."""
    a_i = np.array([0.5, 0.5, 0.3])
    a_j = np.array([0.5, 0.75, 1.1])
    h = np.array([1e-3, 4e-3, 2e-2])
    one = ref.resistances(a_i, a_j, h, H_MIN, H_MAX, "full")
    two = ref.resistances(a_j, a_i, h, H_MIN, H_MAX, "full")
    np.testing.assert_allclose(one.squeeze, two.squeeze, rtol=1e-14)
    np.testing.assert_allclose(one.shear, two.shear, rtol=1e-14)
    np.testing.assert_allclose(one.pump_i, two.pump_j, rtol=1e-14)
    # the simple model's tangential term is the full model's ln(1/xi) term
    simple = ref.resistances(a_i, a_j, h, H_MIN, H_MAX, "simple")
    d_ij = 2 * a_i * a_j / (a_i + a_j)
    xi = 2 * np.maximum(h, H_MIN * d_ij) / (a_i + a_j)
    beta = a_j / a_i
    log_term = a_i * 4 * beta * (2 + beta + 2 * beta**2) / (15 * (1 + beta) ** 3) * np.log(1 / xi)
    np.testing.assert_allclose(simple.shear, log_term, rtol=1e-13)


def resistance_matrix(a_i, a_j, gap, kind):
    """12 x 12 matrix M with (F_i, T_i, F_j, T_j) = M (v_i, w_i, v_j, w_j).

    From the reference, which is linear in the velocities; n = z, the gap
    is in units of (a_i + a_j)/2 (that is, it is xi).
    """
    n = np.array([0.0, 0.0, 1.0])
    r = a_i + a_j + 0.5 * gap * (a_i + a_j)
    x_i, x_j = r * n, np.zeros(3)
    m = np.zeros((12, 12))
    for k in range(12):
        u = np.zeros(12)
        u[k] = 1.0
        f_i, t_i, t_j = ref.lubrication_forces(x_i, x_j, u[0:3], u[6:9], u[3:6], u[9:12],
                                               a_i, a_j, 1.0, 1e-12, 0.5, kind)
        m[:, k] = np.concatenate([f_i[0], t_i[0], -f_i[0], t_j[0]])
    return m


def log_coefficient(a_i, a_j, kind):
    """d M / d ln(1/xi) near contact [per ln(1/xi)]."""
    xi_1, xi_2 = 1e-6, 1e-7
    return (resistance_matrix(a_i, a_j, xi_2, kind)
            - resistance_matrix(a_i, a_j, xi_1, kind)) / np.log(xi_1 / xi_2)


@pytest.mark.parametrize("beta", [1.0, 1.5, 3.0])
def test_jeffrey_model_reproduces_jeffrey_onishi_log_terms(beta):
    """The ln(1/xi) terms of the jeffrey model are Jeffrey & Onishi's (1984).

    Tangential motion along x, rotation about y (n = z). Per ln(1/xi):
    F_i from v_i: -6 pi a_i g2(Y^A_11); F_i from w_i: 4 pi a_i^2 |g2(Y^B_11)|;
    T_i from w_i: -8 pi a_i^3 g2(Y^C_11); T_i from w_j: -pi (a_i + a_j)^3 g4(Y^C_12),
    with g2(Y^A) = 4b(2+b+2b^2)/(15(1+b)^3), g2(Y^B) = -b(4+b)/(5(1+b)^2),
    g2(Y^C_11) = 2b/(5(1+b)), g4(Y^C_12) = 4b^2/(5(1+b)^4) (eta = 1).
    The matrix is symmetric (reciprocal theorem).
    """
    a_i, a_j, b = 1.0, beta, beta
    m = log_coefficient(a_i, a_j, "jeffrey")
    g2a = 4 * b * (2 + b + 2 * b**2) / (15 * (1 + b) ** 3)
    g2b = b * (4 + b) / (5 * (1 + b) ** 2)
    g2c = 2 * b / (5 * (1 + b))
    g4c = 4 * b**2 / (5 * (1 + b) ** 4)
    vx_i, wy_i, wy_j, fx_i, ty_i = 0, 4, 10, 0, 4
    assert m[fx_i, vx_i] == pytest.approx(-6 * np.pi * a_i * g2a, rel=1e-4)
    assert abs(m[fx_i, wy_i]) == pytest.approx(4 * np.pi * a_i**2 * g2b, rel=1e-4)
    assert m[ty_i, wy_i] == pytest.approx(-8 * np.pi * a_i**3 * g2c, rel=1e-4)
    assert m[ty_i, wy_j] == pytest.approx(-np.pi * (a_i + a_j) ** 3 * g4c, rel=1e-4)
    full = resistance_matrix(a_i, a_j, 1e-3, "jeffrey")
    np.testing.assert_allclose(full, full.T, atol=1e-12 * np.max(np.abs(full)))


def test_seed_pump_overestimates_rotation_and_breaks_reciprocity():
    """The seed's (and LAMMPS's) pump, kept as ``full``: measured deviations.

    Equal spheres: the self-rotation log term is 2.0 pi a^3 against Jeffrey &
    Onishi's 1.6 pi a^3 (counter-rotation, the pump mode: 2.0 against 1.2);
    unequal spheres: the resistance matrix is not symmetric.
    """
    m = log_coefficient(1.0, 1.0, "full")
    assert m[4, 4] == pytest.approx(-2.0 * np.pi, rel=1e-4)
    assert m[4, 4] - m[4, 10] == pytest.approx(-2.0 * np.pi, rel=1e-4)
    jo = log_coefficient(1.0, 1.0, "jeffrey")
    assert jo[4, 4] == pytest.approx(-1.6 * np.pi, rel=1e-4)
    assert jo[4, 4] - jo[4, 10] == pytest.approx(-1.2 * np.pi, rel=1e-4)
    # translation and squeeze are the same in both
    np.testing.assert_allclose(m[:3, :3], jo[:3, :3], rtol=1e-12)
    unequal = resistance_matrix(1.0, 1.5, 1e-3, "full")
    asym = np.max(np.abs(unequal - unequal.T)) / np.max(np.abs(unequal))
    assert asym > 1e-3
    equal = resistance_matrix(1.0, 1.0, 1e-3, "full")
    np.testing.assert_allclose(equal, equal.T, atol=1e-12 * np.max(np.abs(equal)))


# ---------------------------------------------------------------- contacts

CONTACT_STYLES = ["granular", "gran/hooke/history"]


@pytest.mark.parametrize("style", CONTACT_STYLES)
@pytest.mark.parametrize("beta", [1.0, 1.5])
@pytest.mark.parametrize("spin", [0.02, 200.0])    # below / above the friction cap
def test_contact_with_friction_matches_reference(beta, spin, style):
    """Overlapping pair sliding by rotation; one step builds the tangential spring.

    No integrator runs, so positions and velocities stay fixed and the
    tangential displacement after one step is exactly v_t,rel dt.
    """
    a, x, _, _ = configuration(beta, -0.004, "approach")
    zero = np.zeros(3)
    v = [zero, zero]
    w = [spin * B_HAT + 0.2 * N_HAT, -0.5 * spin * T_HAT]
    out = run_pair(a, x, v, w, "full", steps=1, contact_style=style)
    out["lmp"].close()
    f_ref, t_ref = reference(a, x, v, w, "full", contact_steps=1, contact_style=style)
    check(out, f_ref, t_ref, a)
    # is the cap active as intended?
    f_c, _, _, _ = ref.contact_forces(x[0], x[1], v[0], v[1], w[0], w[1], a[0], a[1],
                                      KN, KT, MU, dt=DT)
    f_n = np.dot(f_c[0], N_HAT)
    f_t = np.linalg.norm(f_c[0] - f_n * N_HAT)
    if spin > 1.0:
        assert f_t == pytest.approx(MU * f_n, rel=1e-12)
    else:
        assert 0.0 < f_t < 0.5 * MU * f_n


@pytest.mark.parametrize("style", CONTACT_STYLES)
@pytest.mark.parametrize("beta", [1.0, 1.5])
def test_contact_normal_force_at_setup(beta, style):
    a, x, v, w = configuration(beta, -0.003, "approach")
    out = run_pair(a, x, v, w, "full", contact_style=style)
    out["lmp"].close()
    f_ref, t_ref = reference(a, x, v, w, "full", contact_style=style)
    check(out, f_ref, t_ref, a)


# ------------------------------------------------------------------ virial

@pytest.mark.parametrize("style", CONTACT_STYLES)
def test_virial_split_matches_hand_sum(style):
    """pressure of lubricate/pastex and the contacts = (1/V) r_ij F_ij; sum = total."""
    a, x, v, w = configuration(1.5, -0.004, "combined")
    extra = ["compute plub all pressure NULL pair/hybrid lubricate/pastex",
             f"compute pcon all pressure NULL pair/hybrid {style}",
             "compute ptot all pressure NULL virial",
             "compute sa all stress/atom NULL pair",
             "thermo_style custom step c_plub[1] c_pcon[1] c_ptot[1]"]
    out = run_pair(a, x, v, w, "full", extra=extra, contact_style=style)
    lmp = out["lmp"]
    p_lub = np.asarray(lmp.numpy.extract_compute("plub", 0, 1)).copy()
    p_con = np.asarray(lmp.numpy.extract_compute("pcon", 0, 1)).copy()
    p_tot = np.asarray(lmp.numpy.extract_compute("ptot", 0, 1)).copy()
    s_atom = np.asarray(lmp.numpy.extract_compute("sa", 1, 2))[:2].copy()
    lmp.close()
    volume = (2 * BOX) ** 3
    r_ij = np.asarray(x[0]) - np.asarray(x[1])
    f_l, _, _ = ref.lubrication_forces(x[0], x[1], v[0], v[1], w[0], w[1], a[0], a[1],
                                       ETA, H_MIN, H_MAX, "full")
    f_c, _, _, _ = ref.contact_forces(x[0], x[1], v[0], v[1], w[0], w[1], a[0], a[1],
                                      KN, KT, MU)
    order = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]

    def voigt(sigma):
        return np.array([sigma[i, j] for i, j in order])

    sig_lub = ref.pair_stress(r_ij, f_l, volume)
    sig_con = ref.pair_stress(r_ij, f_c, volume)
    # LAMMPS pressure tensor = -sigma
    np.testing.assert_allclose(p_lub, -voigt(sig_lub), rtol=1e-10,
                               atol=1e-12 * np.max(np.abs(sig_lub)))
    np.testing.assert_allclose(p_con, -voigt(sig_con), rtol=1e-10,
                               atol=1e-12 * np.max(np.abs(sig_con)))
    np.testing.assert_allclose(p_lub + p_con, p_tot, rtol=1e-12,
                               atol=1e-14 * np.max(np.abs(p_tot)))
    assert np.max(np.abs(p_lub)) > 1e-3 * np.max(np.abs(p_con))
    # per-atom stress (pressure x volume units, opposite sign): sums to -P V
    np.testing.assert_allclose(s_atom.sum(axis=0), -p_tot * volume, rtol=1e-10,
                               atol=1e-12 * np.max(np.abs(p_tot)) * volume)
    np.testing.assert_allclose(s_atom[0], s_atom[1], rtol=1e-10)


# ------------------------------------------- many pairs, Lees-Edwards, MPI

MANY_SCRIPT = r'''
"""Lubrication of a random periodic triclinic box under fix deform remap v."""
import sys
import numpy as np
from pastex.engine.lmp import load_mpi, new_lammps
load_mpi()
from mpi4py import MPI  # noqa: E402
from pastex.engine.plugin import load_commands  # noqa: E402

out, newton, kind = sys.argv[1], sys.argv[2], sys.argv[3]
comm = MPI.COMM_WORLD
rng = np.random.default_rng(7)
lx, ly, lz, xy = 7.0, 6.0, 6.5, 0.9
n_dimers = 40
lmp = new_lammps(comm=comm)
cmds = ["units lj", "atom_style sphere", "atom_modify map array", f"newton {newton}",
        "comm_modify vel yes",
        f"region box prism 0 {lx} 0 {ly} 0 {lz} {xy} 0 0", "create_box 2 box"]
k = 0
for _ in range(n_dimers):
    # a dimer at a random gap in (-0.01, 0.06) d_ij: most pairs lubricate
    t1, t2 = rng.integers(1, 3, size=2)
    a1, a2 = 0.5 * (1.0, 1.4)[t1 - 1], 0.5 * (1.0, 1.4)[t2 - 1]
    d_ij = 2 * a1 * a2 / (a1 + a2)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    r = a1 + a2 + rng.uniform(-0.01, 0.06) * d_ij
    c = rng.uniform(0, 1, size=3) * [lx, ly, lz]
    for t, a, pos in ((t1, a1, c + 0.5 * r * n), (t2, a2, c - 0.5 * r * n)):
        k += 1
        cmds.append("create_atoms {} single {:.17g} {:.17g} {:.17g} remap yes".format(t, *pos))
        cmds.append(f"set atom {k} diameter {2 * a:.17g} density 1.0")
        vel = rng.normal(size=3)
        om = rng.normal(size=3)
        cmds.append("set atom {} vx {:.17g} vy {:.17g} vz {:.17g}".format(k, *vel))
        cmds.append("set atom {} omega {:.17g} {:.17g} {:.17g}".format(k, *om))
cmds += load_commands()
cmds += [f"pair_style lubricate/pastex 1.3 0.001 0.05 {kind}", "pair_coeff * *",
         "neighbor 0.3 bin", "fix shear all deform 1 xy erate 0.7 remap v",
         "compute p all pressure NULL pair", "thermo_style custom step c_p[4]",
         # one step without an integrator: atoms stay put, the ghosts' velocities
         # carry the shear offset (at setup of a 'run 0' fix deform has no rate)
         "timestep 0.001", "run 1"]
xy0 = xy
for c in cmds:
    lmp.command(c)
data = {}
for name, count in (("x", 3), ("v", 3), ("omega", 3), ("f", 3), ("torque", 3),
                    ("radius", 1)):
    dtype = 1
    data[name] = np.array(lmp.gather_atoms(name, dtype, count)).reshape(-1, count)
p = lmp.numpy.extract_compute("p", 0, 1)
if comm.rank == 0:
    box = lmp.extract_box()
    # forces of step 1 are computed in the box before fix deform moves it
    np.savez(out, box_lo=box[0], box_hi=box[1], xy=np.array([xy0]),
             pressure=np.array(p), **data)
lmp.close()
'''


def _run_many(run_python, tmp_path, nprocs, newton, kind):
    script = tmp_path / "many.py"
    script.write_text(MANY_SCRIPT)
    out = tmp_path / f"many_{nprocs}_{newton}_{kind}.npz"
    run_python([script, out, newton, kind], nprocs)
    return dict(np.load(out))


def _many_reference(d, kind, rate=0.7):
    """Brute-force all pairs with the minimum image of the sheared box."""
    lo, hi, xy = d["box_lo"], d["box_hi"], float(d["xy"][0])
    lx, ly, lz = hi - lo
    x, v, w, rad = d["x"], d["v"], d["omega"], d["radius"][:, 0]
    n = len(x)
    i, j, dx, vj = ref.sheared_box_pairs(x, v, (lx, ly, lz), xy, rate)
    xi_pos = x[j] + dx
    f_i, t_i, t_j = ref.lubrication_forces(xi_pos, x[j], v[i], vj, w[i], w[j], rad[i], rad[j],
                                           1.3, H_MIN, H_MAX, kind)
    force = np.zeros((n, 3))
    torque = np.zeros((n, 3))
    np.add.at(force, i, f_i)
    np.add.at(force, j, -f_i)
    np.add.at(torque, i, t_i)
    np.add.at(torque, j, t_j)
    volume = lx * ly * lz
    sigma = ref.pair_stress(dx, f_i, volume)
    n_active = int(np.sum(np.any(f_i != 0.0, axis=1)))
    return force, torque, sigma, n_active


@pytest.mark.parametrize("newton,kind", [("on", "full"), ("off", "full"), ("on", "simple")])
def test_many_pairs_lees_edwards_serial(run_python, tmp_path, newton, kind):
    d = _run_many(run_python, tmp_path, 1, newton, kind)
    force, torque, sigma, n_active = _many_reference(d, kind)
    assert n_active >= 30
    scale = np.max(np.abs(force))
    assert np.max(np.abs(d["f"] - force)) < RTOL * scale
    assert np.max(np.abs(d["torque"] - torque)) < RTOL * scale
    # total force of pair forces vanishes; pressure xy from the hand sum
    assert np.max(np.abs(d["f"].sum(axis=0))) < 1e-12 * scale
    np.testing.assert_allclose(d["pressure"][3], -sigma[0, 1], rtol=1e-9)


@pytest.mark.parametrize("newton", ["on", "off"])
def test_many_pairs_two_processes(run_python, tmp_path, newton):
    """mpirun -np 2 gives the serial forces (ghost pairs, reverse comm)."""
    one = _run_many(run_python, tmp_path, 1, newton, "full")
    two = _run_many(run_python, tmp_path, 2, newton, "full")
    scale = np.max(np.abs(one["f"]))
    np.testing.assert_array_equal(one["x"], two["x"])
    assert np.max(np.abs(one["f"] - two["f"])) < 1e-12 * scale
    assert np.max(np.abs(one["torque"] - two["torque"])) < 1e-12 * scale
    np.testing.assert_allclose(one["pressure"], two["pressure"], rtol=1e-10,
                               atol=1e-13 * np.max(np.abs(one["pressure"])))


@pytest.mark.parametrize("setting,message", [
    ("comm_modify vel no", "comm_modify vel yes"),
    ("pair_style lubricate/pastex 1.0 0.001 0.05 fast", "must be 'full', 'simple' or 'jeffrey'"),
    ("pair_style lubricate/pastex 1.0 0.05 0.01 full", "h_max must be > h_min"),
    ("pair_style lubricate/pastex -1.0 0.001 0.05 full", "eta_f must be > 0"),
])
def test_bad_setup_is_refused_with_a_message(setting, message):
    lmp = new_lammps()
    cmds = ["units lj", "atom_style sphere", "comm_modify vel yes",
            "region box block -3 3 -3 3 -3 3", "create_box 1 box",
            "create_atoms 1 single 0 0 0", "create_atoms 1 single 1.01 0 0",
            *load_commands(), "pair_style lubricate/pastex 1.0 0.001 0.05 full",
            "pair_coeff * *"]
    if setting.startswith("pair_style"):
        cmds[-2] = setting
    else:
        cmds.append(setting)
    try:
        with pytest.raises(Exception, match=message.replace("(", r"\(")):
            for c in [*cmds, "run 0"]:
                lmp.command(c)
    finally:
        lmp.close()


def test_atom_style_without_spin_is_refused():
    lmp = new_lammps()
    try:
        with pytest.raises(Exception, match="atom_style sphere"):
            for c in ["units lj", "atom_style atomic", "comm_modify vel yes",
                      "region box block -3 3 -3 3 -3 3", "create_box 1 box",
                      "create_atoms 1 single 0 0 0", "mass 1 1.0", *load_commands(),
                      "pair_style lubricate/pastex 1.0 0.001 0.05 full", "pair_coeff * *",
                      "run 0"]:
                lmp.command(c)
    finally:
        lmp.close()
