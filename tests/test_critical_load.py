"""Critical-load friction (pair style contact/clm/pastex of the pastex plugin).

Seed eq. 3.12 (Seto et al. 2013, Mari et al. 2014): Coulomb friction acts only
on contacts whose normal force exceeds F_CL. Two spheres of unequal radii, in
both pair orders, collide obliquely while spinning, so that the contact
slides, its tangential spring grows, reaches the Coulomb cap and turns with
the line of centres; the run is integrated (fix nve/sphere) and every step
dumped. Checked:

* with F_CL = 0 the forces, torques and trajectory equal those of the LAMMPS
  style each variant replaces (``granular`` and ``gran/hooke/history``);
* the NumPy reference (pastex.engine.lubrication.contact_forces), driven by
  the dumped states, gives every step's forces and torques to 1e-10, with
  and without a critical load;
* below F_CL the sliding contact has no tangential force; above it the
  spring starts from zero when friction switches on; with F_CL above every
  normal force the run is that of mu = 0;
* Newton's third law, and the torque balance about the contact point;
* a sheared periodic box of lubricated spheres follows the same trajectory
  with F_CL = 0 as with the LAMMPS styles;
* more than one MPI rank, and newton pair off, are refused with a message.
"""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import numpy as np
import pytest

import pastex
from pastex.engine import lubrication as ref
from pastex.engine.forcefield import (CLM_PAIR_STYLE, ContactModel, LubricationModel,
                                      pair_commands)
from pastex.engine.lmp import new_lammps
from pastex.engine.plugin import load_commands
from pastex.errors import InputError

KN = 2.0e4           # normal stiffness [F / L]
KT = 2.0 / 7.0 * KN  # tangential stiffness [F / L]
MU = 0.4             # friction coefficient [-]
DT = 1.0e-4          # time step [T]
STEPS = 200          # the collision lasts ~140 steps
BOX = 8.0            # half-width of the periodic box [L]
RTOL = 1e-10

N_HAT = np.array([0.48, -0.6, 0.64]) / np.linalg.norm([0.48, -0.6, 0.64])
T_HAT = np.cross(N_HAT, [0.0, 0.0, 1.0]) / np.linalg.norm(np.cross(N_HAT, [0.0, 0.0, 1.0]))
B_HAT = np.cross(N_HAT, T_HAT)

A = (0.5, 0.75)      # radii [L]
# just touching, approaching along n while sliding and spinning
_R0 = A[0] + A[1] - 1e-4
X0 = (0.5 * _R0 * N_HAT, -0.5 * _R0 * N_HAT)
V0 = (-0.5 * N_HAT + 1.0 * T_HAT, 0.5 * N_HAT - 0.6 * B_HAT)
W0 = (0.2 * B_HAT, 0.9 * T_HAT)

#: plugin variant -> (LAMMPS style it reproduces, lever of the reference, turn of the reference)
VARIANTS = {"granular": ("granular", "contact", "rotate"),
            "hooke": ("gran/hooke/history", "radius", "project")}


def clm_commands(critical_load, variant, mu=MU):
    """pair_style contact/clm/pastex with the test's coefficients."""
    _, lever, turn = VARIANTS[variant]
    return [f"pair_style {CLM_PAIR_STYLE} {KN:.17g} {KT:.17g} {mu:.17g} "
            f"{critical_load:.17g} lever {lever} turn {turn}", "pair_coeff * *"]


def lammps_commands(style, mu=MU):
    """The LAMMPS contact style pastex uses today, as pair_commands writes it."""
    types = {1: 2.0 * A[0], 2: 2.0 * A[1]}
    return pair_commands(ContactModel(KN, mu, style=style), LubricationModel(1.0, kind="none"),
                         types)


def collide(pair, swap=False, steps=STEPS, tmp_path=None, newton="on", probe=None):
    """Integrate the colliding pair; every step's state, forces and torques.

    Parameters
    ----------
    pair : list of str
        pair_style and pair_coeff commands.
    swap : bool
        Create sphere 1 first (atom ID 1), so that the pair loop sees the
        pair the other way round.
    steps : int
        Steps to run.
    tmp_path : pathlib.Path
        Directory of the dump file.
    newton : str
        ``newton`` setting.
    probe : callable, optional
        Called with the LAMMPS instance after every step (then one step per
        ``run``, which repeats the setup evaluation in between).

    Returns
    -------
    dict of ndarray
        ``x, v, w, f, t`` of shape (steps + 1, 2, 3) for spheres 0 and 1
        (step 0 is the setup) and ``m`` (2,), the masses.
    """
    dump = tmp_path / f"dump_{np.random.default_rng().integers(1 << 62)}.txt"
    lmp = new_lammps()
    order = [1, 0] if swap else [0, 1]
    cmds = ["units lj", "atom_style sphere", "atom_modify map array", f"newton {newton}",
            "comm_modify vel yes", f"region box block {-BOX} {BOX} {-BOX} {BOX} {-BOX} {BOX}",
            "create_box 2 box"]
    for k in order:
        cmds.append("create_atoms {} single {:.17g} {:.17g} {:.17g}".format(k + 1, *X0[k]))
    for atom_id, k in enumerate(order, start=1):
        cmds.append(f"set atom {atom_id} diameter {2.0 * A[k]:.17g} density 1.0")
        cmds.append("set atom {} vx {:.17g} vy {:.17g} vz {:.17g}".format(atom_id, *V0[k]))
        cmds.append("set atom {} omega {:.17g} {:.17g} {:.17g}".format(atom_id, *W0[k]))
    cmds += [*load_commands(), *pair, "neighbor 0.2 bin", f"timestep {DT}",
             "fix nve all nve/sphere",
             f"dump d all custom 1 {dump} id x y z vx vy vz omegax omegay omegaz "
             "fx fy fz tqx tqy tqz mass",
             "dump_modify d format float %.17g sort id"]
    try:
        for c in cmds:
            lmp.command(c)
        if probe is None:
            lmp.command(f"run {steps}")
        else:
            for _ in range(steps):
                lmp.command("run 1")
                probe(lmp)
    finally:
        lmp.close()
    lines = dump.read_text().splitlines()
    frames = []
    for k, line in enumerate(lines):
        if line.startswith("ITEM: ATOMS"):
            block = np.array([[float(s) for s in lines[k + 1 + m].split()] for m in range(2)])
            data = np.zeros((2, block.shape[1] - 1))
            for row in block:
                data[order[int(row[0]) - 1]] = row[1:]
            frames.append(data)
    d = np.array(frames)
    assert len(d) == steps + 1
    return {"x": d[:, :, 0:3], "v": d[:, :, 3:6], "w": d[:, :, 6:9], "f": d[:, :, 9:12],
            "t": d[:, :, 12:15], "m": d[0, :, 15]}


def geometry(run):
    """Unit normal n (from 1 to 0), overlap delta and normal force F_n of every step."""
    rij = run["x"][:, 0] - run["x"][:, 1]
    r = np.linalg.norm(rij, axis=1)
    n = rij / r[:, None]
    delta = A[0] + A[1] - r
    return n, delta, KN * np.maximum(delta, 0.0)


def tangential(run):
    """Tangential part of the force on sphere 0, per step (steps + 1, 3)."""
    n, _, _ = geometry(run)
    f = run["f"][:, 0]
    return f - np.sum(f * n, axis=1)[:, None] * n


def reference_run(run, variant, critical_load, mu=MU):
    """The NumPy reference driven by the dumped states: forces and torques of every step.

    The pair force of step k is computed at x(k) with the half-step
    velocities of velocity Verlet, v(k) - dt f(k) / (2 m) (and the spin
    likewise with the inertia 2/5 m a^2); step 0 is the setup, which does
    not update the history.
    """
    _, lever, turn = VARIANTS[variant]
    m = run["m"]
    inertia = 0.4 * m * np.asarray(A) ** 2
    history = None
    f_out, t_out = [], []
    for k in range(len(run["x"])):
        x, v, w = run["x"][k], run["v"][k], run["w"][k]
        if k > 0:
            v = v - 0.5 * DT * run["f"][k] / m[:, None]
            w = w - 0.5 * DT * run["t"][k] / inertia[:, None]
        f_i, t_i, t_j, history = ref.contact_forces(
            x[0], x[1], v[0], v[1], w[0], w[1], A[0], A[1], KN, KT, mu, history, DT,
            lever=lever, critical_load=critical_load, turn=turn, update=k > 0)
        f_out.append([f_i[0], -f_i[0]])
        t_out.append([t_i[0], t_j[0]])
    return np.array(f_out), np.array(t_out)


def max_rel(got, want):
    """Largest difference over the largest magnitude of ``want``."""
    return np.max(np.abs(got - want)) / np.max(np.abs(want))


@pytest.fixture(scope="module")
def dumps(tmp_path_factory):
    """Runs shared by the tests: (variant, F_CL or a LAMMPS style, swap) -> run."""
    tmp = tmp_path_factory.mktemp("clm")
    cache = {}

    def get(variant, what, swap=False):
        key = (variant, what, swap)
        if key not in cache:
            if what == "lammps":
                pair = lammps_commands(VARIANTS[variant][0])
            elif what == "lammps_mu0":
                pair = lammps_commands(VARIANTS[variant][0], mu=0.0)
            else:
                pair = clm_commands(what, variant)
            cache[key] = collide(pair, swap=swap, tmp_path=tmp)
        return cache[key]
    return get


# the largest normal force of the collision is ~93: F_CL = 40 makes the
# contact frictionless on loading until ~step 15 and again on unloading
F_CL_MID = 40.0


def test_the_collision_exercises_the_friction(dumps):
    """The test collision slides, stretches the spring to the cap and turns it."""
    run = dumps("granular", "lammps")
    n, delta, f_n = geometry(run)
    touching = delta > 0
    assert 100 < touching.sum() < STEPS                   # in contact, then apart
    f_t = np.linalg.norm(tangential(run), axis=1)
    capped = touching & np.isclose(f_t, MU * f_n, rtol=1e-9)
    assert capped.sum() > 10                              # the Coulomb cap is reached
    k_cap = np.argmax(capped)
    assert np.all(np.diff(f_t[1:k_cap]) > 0)              # the spring grows before
    assert k_cap > 5
    # the line of centres turns by more than 0.005 rad during the contact
    assert np.arccos(np.clip(n[1] @ n[touching][-1], -1, 1)) > 0.005
    assert np.max(f_n) > 2 * F_CL_MID


@pytest.mark.parametrize("swap", [False, True])
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_zero_critical_load_reproduces_the_lammps_style(dumps, variant, swap):
    ours = dumps(variant, 0.0, swap)
    theirs = dumps(variant, "lammps", swap)
    scale = np.max(np.abs(theirs["f"]))
    assert np.max(np.abs(ours["f"] - theirs["f"])) < RTOL * scale
    assert np.max(np.abs(ours["t"] - theirs["t"])) < RTOL * scale * max(A)
    assert np.max(np.abs(ours["x"] - theirs["x"])) < RTOL * max(A)
    assert np.max(np.abs(ours["w"] - theirs["w"])) < RTOL * np.max(np.abs(theirs["w"]))


@pytest.mark.parametrize("swap", [False, True])
@pytest.mark.parametrize("critical_load", [0.0, F_CL_MID])
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_reference_gives_every_step(dumps, variant, critical_load, swap):
    run = dumps(variant, critical_load, swap)
    f_ref, t_ref = reference_run(run, variant, critical_load)
    scale = np.max(np.abs(f_ref))
    assert np.max(np.abs(run["f"] - f_ref)) < RTOL * scale
    assert np.max(np.abs(run["t"] - t_ref)) < RTOL * scale * max(A)
    # the tangential force is a good part of the force: the check sees it
    assert np.max(np.abs(t_ref)) > 0.1 * scale * min(A)


@pytest.mark.parametrize("swap", [False, True])
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_no_friction_at_or_below_the_critical_load(dumps, variant, swap):
    run = dumps(variant, F_CL_MID, swap)
    n, delta, f_n = geometry(run)
    touching = delta > 0
    below = touching & (f_n <= F_CL_MID)
    above = touching & (f_n > F_CL_MID)
    assert below.sum() > 10 and above.sum() > 50
    # the surfaces slide past each other while frictionless
    slip = []
    for k in np.flatnonzero(below):
        v, w = run["v"][k], run["w"][k]
        dv = v[0] - v[1] - np.cross(A[0] * w[0] + A[1] * w[1], n[k])
        slip.append(np.linalg.norm(dv - (dv @ n[k]) * n[k]))
    assert min(slip) > 0.1
    f_t = np.linalg.norm(tangential(run), axis=1)
    scale = np.max(np.abs(run["f"]))
    assert np.max(f_t[below]) < 1e-14 * scale
    assert np.all(run["t"][below] == 0.0)
    assert np.min(f_t[above]) > 1e-3 * scale


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_critical_load_above_every_normal_force_is_frictionless(dumps, variant):
    ours = dumps(variant, 1e3)
    theirs = dumps(variant, "lammps_mu0")
    scale = np.max(np.abs(theirs["f"]))
    assert np.max(np.abs(ours["f"] - theirs["f"])) < RTOL * scale
    assert np.all(ours["t"] == 0.0)
    frictional = dumps(variant, "lammps")
    assert np.max(np.abs(frictional["x"] - theirs["x"])) > 1e-4


@pytest.mark.parametrize("swap", [False, True])
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_friction_switching_on_starts_from_an_unstretched_spring(dumps, variant, swap):
    """The first step above F_CL has the tangential force of one increment,
    kt |v_tr| dt, where the run without a critical load has built up more."""
    run = dumps(variant, F_CL_MID, swap)
    n, delta, f_n = geometry(run)
    k_on = int(np.argmax((delta > 0) & (f_n > F_CL_MID)))
    assert k_on > 5 and f_n[k_on - 1] <= F_CL_MID
    m = run["m"]
    inertia = 0.4 * m * np.asarray(A) ** 2
    v = run["v"][k_on] - 0.5 * DT * run["f"][k_on] / m[:, None]
    w = run["w"][k_on] - 0.5 * DT * run["t"][k_on] / inertia[:, None]
    dv = v[0] - v[1] - np.cross(A[0] * w[0] + A[1] * w[1], n[k_on])
    v_tr = dv - (dv @ n[k_on]) * n[k_on]
    f_t = tangential(run)[k_on]
    np.testing.assert_allclose(f_t, -KT * v_tr * DT, rtol=1e-9)
    assert np.linalg.norm(f_t) < MU * f_n[k_on]            # below the cap
    plain = np.linalg.norm(tangential(dumps(variant, 0.0, swap))[k_on])
    assert plain > 5 * np.linalg.norm(f_t)


@pytest.mark.parametrize("critical_load", [0.0, F_CL_MID])
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_newton_third_law_and_torque_balance(dumps, variant, critical_load):
    """F_0 = -F_1 exactly; about the contact point the torques balance
    (granular: lever arms a - delta/2 meet there); with the radii as lever
    arms (hooke, as gran/hooke/history) the residual is -delta n x F_t."""
    run = dumps(variant, critical_load, True)
    n, delta, _ = geometry(run)
    touching = delta > 0
    f = run["f"]
    assert np.all(f[:, 0] + f[:, 1] == 0.0)
    f_t = tangential(run)
    scale = np.max(np.abs(f)) * max(A)
    # contact point: the same from both centres
    c = run["x"][:, 0] - (A[0] - 0.5 * delta)[:, None] * n
    c_other = run["x"][:, 1] + (A[1] - 0.5 * delta)[:, None] * n
    np.testing.assert_allclose(c[touching], c_other[touching], atol=1e-14)
    total = (run["t"][:, 0] + run["t"][:, 1] + np.cross(run["x"][:, 0] - c, f[:, 0])
             + np.cross(run["x"][:, 1] - c, f[:, 1]))
    if variant == "granular":
        expect = np.zeros_like(total)
    else:
        expect = -delta[:, None] * np.cross(n, f_t)
        assert np.max(np.abs(expect[touching])) > 1e-4 * scale
    assert np.max(np.abs(total[touching] - expect[touching])) < 1e-12 * scale


# ------------------------------------------------- many particles, sheared

def _sheared_box(contact, steps, seed=11, rate=0.5):
    """A lubricated, sheared periodic box of 64 bidisperse spheres at phi 0.55.

    Returns positions, velocities and spins at ``steps[k]`` (sorted by atom
    ID), each with ``rank``, the MPI rank that owns each atom then, and the
    stress parts at the end.
    """
    from pastex.engine.engine import ParticleEngine
    from pastex.engine.packing import build_packing

    rng = np.random.default_rng(seed)
    diameters = (1.0, 1.4)
    with ParticleEngine() as eng:
        build_packing(eng, (32, 32), diameters, 0.55, 1.0e4, 1.0, rng)
        eng.set_force_field(contact, LubricationModel(0.1, h_min=0.01, kind="full"),
                            {1: diameters[0], 2: diameters[1]})
        eng.commands(["timestep 2e-4", "velocity all create 1.0 5 loop geom",
                      "fix nve all nve/sphere", f"fix shear all deform 1 xy erate {rate} remap v"])
        frames = []
        done = 0
        for target in steps:
            eng.run(target - done, setup=done == 0)
            done = target
            a = eng.atoms("id", "x", "v", "omega")
            order = np.argsort(a["id"])
            frames.append({k: a[k][order] for k in ("x", "v", "omega")})
            frames[-1]["rank"] = _owners(eng)
        stress = eng.stress()
    return frames, stress


def _owners(eng):
    """The rank owning each atom, in ID order."""
    from pastex.parallel import gather_rows

    n = eng.lmp.extract_setting("nlocal")
    if eng.comm is None:
        return np.zeros(n, dtype=int)
    ids = np.array(eng.lmp.numpy.extract_atom("id")[:n])
    return gather_rows(eng.comm, ids, {"rank": np.full(n, eng.comm.Get_rank())})["rank"]


@pytest.mark.parametrize("style", ["gran/hooke/history", "granular"])
def test_many_particles_follow_the_lammps_trajectory(style):
    steps = (50, 300)
    base = ContactModel(1.0e4, 0.5, style=style)
    # a critical load below every contact force is the plain model
    clm = ContactModel(1.0e4, 0.5, style=style, critical_load=1e-300)
    assert clm.pair_style() == CLM_PAIR_STYLE
    theirs, s_theirs = _sheared_box(base, steps)
    ours, s_ours = _sheared_box(clm, steps)
    smooth, _ = _sheared_box(ContactModel(1.0e4, 0.0, style=style), steps)
    for k, n_steps in enumerate(steps):
        span = np.max(np.abs(theirs[k]["v"]))
        dx = np.max(np.abs(ours[k]["x"] - theirs[k]["x"]))
        dv = np.max(np.abs(ours[k]["v"] - theirs[k]["v"])) / span
        dw = (np.max(np.abs(ours[k]["omega"] - theirs[k]["omega"]))
              / np.max(np.abs(theirs[k]["omega"])))
        if n_steps == 50:
            assert max(dx, dv, dw) < 1e-10, (dx, dv, dw)
        else:
            assert max(dx, dv, dw) < 1e-8, (dx, dv, dw)
        # friction matters over these steps: mu = 0 moves the particles apart
        friction_effect = np.max(np.abs(smooth[k]["omega"] - theirs[k]["omega"]))
        assert friction_effect > 1e3 * np.max(np.abs(ours[k]["omega"] - theirs[k]["omega"]))
    # the stress parts: the contact part is the plugin style's, and they add up
    for part in ("contact", "hydrodynamic", "pair_total"):
        np.testing.assert_allclose(s_ours[part], s_theirs[part], rtol=1e-6,
                                   atol=1e-6 * np.max(np.abs(s_theirs[part])))
    np.testing.assert_allclose(s_ours["contact"] + s_ours["hydrodynamic"], s_ours["pair_total"],
                               rtol=1e-10, atol=1e-12 * np.max(np.abs(s_ours["pair_total"])))
    assert np.max(np.abs(s_ours["contact"])) > 0.0


# ------------------------------------------------------------- two ranks

TWO_RANKS = textwrap.dedent('''
    import sys
    sys.path.insert(0, sys.argv[2])    # the pastex under test, not an installed one
    import numpy as np
    from pastex import parallel
    from pastex.engine.forcefield import ContactModel
    from tests.test_critical_load import RATE_TWO_RANKS, STEPS_TWO_RANKS, _sheared_box

    frames = {}
    for name, contact in [
            ("theirs", ContactModel(1.0e4, 0.5, style="granular")),
            ("ours", ContactModel(1.0e4, 0.5, style="granular", critical_load=1e-300)),
            ("smooth", ContactModel(1.0e4, 0.0, style="granular"))]:
        frames[name], _ = _sheared_box(contact, STEPS_TWO_RANKS, rate=RATE_TWO_RANKS)
    if parallel.rank() == 0:
        np.savez(sys.argv[1], **{f"{name}_{k}_{key}": frame[key]
                                 for name, fr in frames.items()
                                 for k, frame in enumerate(fr) for key in frame})
''')

#: steps and shear rate of the two-rank comparison: atoms change rank
STEPS_TWO_RANKS = (50, 500, 3000)
RATE_TWO_RANKS = 5.0


def test_two_ranks_share_the_history_and_follow_the_lammps_style(run_python, tmp_path):
    """On two ranks the history moves with the contact: where the lists are
    rebuilt every rank's map is gathered on every rank, and the sweep keeps
    what each computes. With F_CL below every contact force the run is
    LAMMPS's own ``granular`` style (whose history fix migrates with the
    atoms) on the same two ranks."""
    script = tmp_path / "two_ranks.py"
    script.write_text(TWO_RANKS)
    out = tmp_path / "frames.npz"
    root = Path(pastex.__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    run_python([script, out, root], 2, timeout=600, env=env)
    two = np.load(out)
    for k, n_steps in enumerate(STEPS_TWO_RANKS):
        theirs = {key: two[f"theirs_{k}_{key}"] for key in ("x", "v", "omega")}
        ours = {key: two[f"ours_{k}_{key}"] for key in ("x", "v", "omega")}
        smooth = two[f"smooth_{k}_omega"]
        dw = np.max(np.abs(ours["omega"] - theirs["omega"]))
        dx = np.max(np.abs(ours["x"] - theirs["x"]))
        # friction matters: dropping the history of one contact would show
        friction_effect = np.max(np.abs(smooth - theirs["omega"]))
        assert dw < 1e-6 * friction_effect, (n_steps, dw, friction_effect)
        assert dx < 1e-8, (n_steps, dx)
    # atoms changed rank on the way (pairs change rank also without that:
    # without the gathering the spins are 1.1 off after 50 steps)
    assert np.count_nonzero(two["ours_2_rank"] != two["ours_0_rank"]) > 0


# -------------------------------------------------------- what is refused


@pytest.mark.parametrize("setting,message", [
    ("newton off", "requires newton pair on"),
    ("comm_modify vel no", "comm_modify vel yes"),
    ("pair_style contact/clm/pastex 1e4 2e3 0.5 -1", "F_CL must be >= 0"),
    ("pair_style contact/clm/pastex 1e4 2e3 0.5 1 turn twist", "turn must be"),
    ("pair_style contact/clm/pastex 1e4 2e3 0.5 1 lever centre", "lever must be"),
    ("pair_style contact/clm/pastex 1e4 2e3 0.5 1 variant hooke", "expected lever or turn"),
    ("pair_style contact/clm/pastex 1e4 2e3 0.5", "Illegal pair_style"),
])
def test_bad_setup_is_refused_with_a_message(setting, message):
    lmp = new_lammps()
    cmds = ["units lj", "atom_style sphere", "comm_modify vel yes",
            "region box block -3 3 -3 3 -3 3", "create_box 1 box",
            "create_atoms 1 single 0 0 0", "create_atoms 1 single 0.99 0 0",
            "set type 1 diameter 1.0 density 1.0", *load_commands(),
            "pair_style contact/clm/pastex 1e4 2e3 0.5 1.0", "pair_coeff * *"]
    if setting.startswith("pair_style"):
        cmds[-2] = setting
    else:
        cmds.insert(3, setting)
    try:
        with pytest.raises(Exception, match=message):
            for c in [*cmds, "run 0"]:
                lmp.command(c)
    finally:
        lmp.close()


def test_force_field_commands_with_a_critical_load():
    """The plugin style replaces the contact sub-style; walls get mu_w; the
    variant follows the LAMMPS style it replaces; lammps_poly is refused."""
    types = {1: 1.0, 2: 1.5, 3: 1.0}
    cmds = pair_commands(ContactModel(KN, 0.5, critical_load=2.0), LubricationModel(1.0), types)
    (style,) = [c for c in cmds if c.startswith("pair_style")]
    words = style.split()
    assert words[:3] == ["pair_style", "hybrid/overlay", CLM_PAIR_STYLE]
    k = words.index(CLM_PAIR_STYLE)
    assert [float(s) for s in words[k + 1:k + 5]] == pytest.approx([KN, KT, 0.5, 2.0])
    assert words[k + 5:k + 9] == ["lever", "radius", "turn", "project"]
    assert "lubricate/pastex" in words
    walls = pair_commands(ContactModel(KN, 0.5, wall_friction=0.1, critical_load=2.0),
                          LubricationModel(1.0), types, wall_types=(3,))
    (wstyle,) = [c for c in walls if c.startswith("pair_style")]
    assert "lever contact turn rotate lubricate/pastex" in wstyle
    coeffs = {tuple(c.split()[1:3]): float(c.split()[-1]) for c in walls
              if c.startswith("pair_coeff") and CLM_PAIR_STYLE in c}
    assert coeffs == {("1", "1"): 0.5, ("1", "2"): 0.5, ("1", "3"): 0.1, ("2", "2"): 0.5,
                      ("2", "3"): 0.1, ("3", "3"): 0.5}
    alone = pair_commands(ContactModel(KN, 0.5, critical_load=2.0),
                          LubricationModel(1.0, kind="none"), types)
    assert alone[0].split()[:2] == ["pair_style", CLM_PAIR_STYLE]
    with pytest.raises(InputError, match="lammps_poly"):
        pair_commands(ContactModel(KN, 0.5, critical_load=2.0),
                      LubricationModel(1.0, kind="lammps_poly"), types)
    with pytest.raises(ValueError, match="critical load"):
        ContactModel(KN, 0.5, critical_load=-1.0)
    assert ContactModel(KN, 0.5).pair_style() == "gran/hooke/history"


def test_case_key():
    from pastex.scenes import load_case

    _, case = load_case(data={"scene": "rheometer", "contact": {"critical_load": 0.3}})
    model = case.contact.model()
    assert model.critical_load == 0.3 and model.pair_style() == CLM_PAIR_STYLE
    _, plain = load_case(data={"scene": "rheometer"})
    assert plain.contact.model().critical_load == 0.0
    with pytest.raises(InputError, match="critical_load"):
        load_case(data={"scene": "rheometer", "contact": {"critical_load": -1.0}})


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_the_check_sees_how_the_spring_turns(dumps, variant):
    """The other variant's turning of the stored displacement (rescaled or
    only projected) misses the run by far more than the tolerance."""
    run = dumps(variant, F_CL_MID)
    lammps_style, lever, turn = VARIANTS[variant]
    other = {"rotate": "project", "project": "rotate"}[turn]
    VARIANTS[variant] = (lammps_style, lever, other)
    try:
        f_other, _ = reference_run(run, variant, F_CL_MID)
    finally:
        VARIANTS[variant] = (lammps_style, lever, turn)
    assert max_rel(run["f"], f_other) > 100 * RTOL


def test_advise_says_the_regime_estimate_is_frictional():
    from pastex.scenes import load_case

    mod, case = load_case(data={"scene": "rheometer", "contact": {"critical_load": 0.5}})
    notes = mod.advise(case)["regime"]["notes"]
    assert any("contact.critical_load = 0.5" in n for n in notes), notes
    mod, case = load_case(data={"scene": "rheometer"})
    assert not any("critical_load" in n for n in mod.advise(case)["regime"]["notes"])


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_the_history_holds_only_frictional_contacts(variant, tmp_path):
    """The stored contacts (pair extract "nhistory"): none while the pair is
    frictionless or apart, one while it is pressed harder than F_CL."""
    stored = []
    run = collide(clm_commands(F_CL_MID, variant), tmp_path=tmp_path,
                  probe=lambda lmp: stored.append(lmp.extract_pair("nhistory")))
    _, delta, f_n = geometry(run)
    frictional = (delta > 0) & (f_n > F_CL_MID)
    assert stored == [1.0 if on else 0.0 for on in frictional[1:]]
    assert 0 < sum(stored) < len(stored)
    assert frictional[-1] == 0 and delta[-1] < 0       # apart at the end


def test_wall_pairs_use_the_wall_friction(tmp_path):
    """Sphere 1 of a wall type: its pair takes mu_w, as in pair_style granular."""
    types = {1: 2.0 * A[0], 2: 2.0 * A[1]}
    lub = LubricationModel(1.0, kind="none")

    def pair(mu_w, critical_load):
        model = ContactModel(KN, MU, wall_friction=mu_w, critical_load=critical_load)
        return pair_commands(model, lub, types, wall_types=(2,))

    ours = collide(pair(0.1, 1e-300), tmp_path=tmp_path)
    theirs = collide(pair(0.1, 0.0), tmp_path=tmp_path)
    assert any(c.startswith("pair_style granular") for c in pair(0.1, 0.0))
    scale = np.max(np.abs(theirs["f"]))
    assert np.max(np.abs(ours["f"] - theirs["f"])) < RTOL * scale
    assert np.max(np.abs(ours["t"] - theirs["t"])) < RTOL * scale * max(A)
    # the wall friction is what the pair feels: mu_p would give other forces
    paste = collide(clm_commands(1e-300, "granular"), tmp_path=tmp_path)
    assert np.max(np.abs(paste["f"] - ours["f"])) > 1e-3 * scale


def test_contact_counts_are_the_overlapping_and_the_frictional_pairs():
    """The pair style's counters (extract "ncontact", "nhistory") against a
    count from the positions: every overlapping pair of the sheared 64-sphere
    box (minimum image of the tilted periodic box) and those with kn delta >
    F_CL, at the last force evaluation (the rheometer reports their ratio)."""
    from pastex.engine.engine import ParticleEngine
    from pastex.engine.packing import build_packing

    kn, f_cl = 1.0e4, 20.0
    rng = np.random.default_rng(11)
    diameters = (1.0, 1.4)
    with ParticleEngine() as eng:
        build_packing(eng, (32, 32), diameters, 0.55, kn, 1.0, rng)
        eng.set_force_field(ContactModel(kn, 0.5, critical_load=f_cl),
                            LubricationModel(0.1, h_min=0.01, kind="full"),
                            {1: diameters[0], 2: diameters[1]})
        eng.commands(["timestep 2e-4", "velocity all create 1.0 5 loop geom",
                      "fix nve all nve/sphere", "fix shear all deform 1 xy erate 0.5 remap v"])
        eng.run(300)
        touching = eng.lmp.extract_pair("ncontact")
        frictional = eng.lmp.extract_pair("nhistory")
        a = eng.atoms("x", "radius")
        lo, hi, xy, xz, yz = eng.box()
    edge = np.asarray(hi) - np.asarray(lo)
    cell = np.array([[edge[0], 0.0, 0.0], [xy, edge[1], 0.0], [xz, yz, edge[2]]])
    i, j = np.triu_indices(len(a["x"]), 1)
    sep = a["x"][i] - a["x"][j]
    shifts = np.array([(p, q, r) for p in (-1, 0, 1) for q in (-1, 0, 1)
                       for r in (-1, 0, 1)]) @ cell
    dist = np.linalg.norm(sep[:, None, :] + shifts[None, :, :], axis=2).min(axis=1)
    delta = a["radius"][i] + a["radius"][j] - dist
    assert touching == np.count_nonzero(delta > 0.0)
    assert frictional == np.count_nonzero(kn * delta > f_cl)
    assert 0 < frictional < touching, (frictional, touching)
