"""``fix nve/implicit/pastex``: the lubrication squeeze integrated backward in time.

What must hold (the plugin against NumPy, docs/time-step.md "Implicit squeeze"):

* one step solves the linear system it claims, m v' + dt sum_j c_ij ((v'_i -
  v'_j).n) n = m v + dt f_explicit, with c_ij the squeeze resistance of
  :func:`pastex.engine.lubrication.squeeze_resistance` at the start of the
  step: against a dense solve to 1e-10, newton pair on and off, with frozen
  (non-integrated) spheres entering by their known velocity, and across a
  sheared periodic boundary (fix deform remap v);
* the overdamped limit is exact at any step: a pair pushed together by a
  steady force approaches at F / c with dt c / m = 100, where the explicit
  step of the same dashpot diverges;
* the squeeze forces are internal: the total momentum changes by dt sum f only;
* the pair style and the fix refuse to run one without the other.
"""

from __future__ import annotations

import numpy as np
import pytest

from pastex.engine import lubrication as ref
from pastex.engine.forcefield import ContactModel, LubricationModel, pair_commands
from pastex.engine.lmp import new_lammps
from pastex.engine.plugin import load_commands

ETA = 0.7
H_MIN = 1e-3
H_MAX = 0.05
KN = 1e4


def _lattice(rng, n_side=4, spacing=1.012, jitter=0.003):
    """Spheres of diameters 1 and 1.02 on a cubic lattice with gaps of ~0.001-0.02:
    every neighbour pair lubricated, none in contact."""
    g = np.arange(n_side) * spacing
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    pts = pts + rng.uniform(-jitter, jitter, pts.shape) + 0.5
    diam = np.where(rng.random(len(pts)) < 0.5, 1.0, 1.002)
    return pts, diam, n_side * spacing


def _build(pts, diam, box, v0, dt, *, implicit=True, newton="on", frozen=(), tilt=0.0,
           shear_rate=0.0, fix_args="tol 1e-13", pair_extra=None, fix=True):
    lmp = new_lammps()
    n = len(pts)
    region = (f"region box prism 0 {box} 0 {box} 0 {box} {tilt} 0 0" if shear_rate
              else f"region box block 0 {box} 0 {box} 0 {box}")
    cmds = ["units lj", "atom_style sphere", "atom_modify map array", f"newton {newton}",
            "comm_modify vel yes", region, "create_box 1 box"]
    cmds += ["create_atoms 1 single {:.17g} {:.17g} {:.17g}".format(*p) for p in pts]
    for k in range(n):
        cmds.append(f"set atom {k + 1} diameter {diam[k]:.17g} density 1.0")
        cmds.append("set atom {} vx {:.17g} vy {:.17g} vz {:.17g}".format(k + 1, *v0[k]))
    cmds += load_commands()
    pc = pair_commands(ContactModel(KN, 0.0), LubricationModel(ETA, H_MIN, H_MAX, "full"),
                       {1: float(max(diam))})
    squeeze = pair_extra if pair_extra is not None else (" squeeze implicit" if implicit else "")
    cmds += [c + squeeze if c.startswith("pair_style") else c for c in pc]
    cmds += ["neighbor 0.3 bin", f"timestep {dt}"]
    ids = " ".join(str(k + 1) for k in frozen)
    cmds += [f"group frozen id {ids}" if frozen else "group frozen empty",
             "group mobile subtract all frozen"]
    if shear_rate:
        cmds.append(f"fix shear all deform 1 xy erate {shear_rate} remap v")
    if fix:
        style = f"nve/implicit/pastex {fix_args}" if implicit else "nve/sphere"
        cmds.append(f"fix integ mobile {style}")
    for c in cmds:
        lmp.command(c)
    return lmp


def _get(lmp, name, n):
    ids = np.asarray(lmp.numpy.extract_atom("id"))[:n]
    data = np.asarray(lmp.numpy.extract_atom(name))[:n]
    out = np.empty(data.shape)
    out[ids - 1] = data
    return out


def _dense_solve(pts, diam, box, mass, v0, f_exp, dt, frozen=(), cell=None, offsets=None):
    """The backward squeeze step, as one dense linear system (minimum image in ``cell``)."""
    n = len(pts)
    cell = np.eye(3) * box if cell is None else cell
    inv = np.linalg.inv(cell)
    free = np.array([k not in frozen for k in range(n)])
    a_mat = np.diag(np.repeat(mass, 3))
    b = (mass[:, None] * v0 + dt * f_exp)
    known = np.where(free[:, None], 0.0, v0)
    pairs = 0
    for i in range(n):
        for j in range(i + 1, n):
            if not (free[i] or free[j]):
                continue
            d = pts[i] - pts[j]
            s = d @ inv
            image = np.round(s)
            d = (s - image) @ cell
            r = np.linalg.norm(d)
            dij = diam[i] * diam[j] / (diam[i] + diam[j])
            h = r - 0.5 * (diam[i] + diam[j])
            if h >= H_MAX * dij:
                continue
            pairs += 1
            c = float(ref.squeeze_resistance(diam[i], diam[j], h, H_MIN, viscosity=ETA))
            nn = d / r
            kmat = dt * c * np.outer(nn, nn)
            # j's image velocity: the sheared image moves with the shear offset
            shift = offsets(image) if offsets is not None else np.zeros(3)
            g = known[i] - (known[j] + shift)
            if free[i]:
                b[i] -= kmat @ g
            if free[j]:
                b[j] += kmat @ g
            # (the shift of an unknown j's image is known: it went into b with g)
            for p, q, sign in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
                if free[p] and free[q]:
                    a_mat[3 * p:3 * p + 3, 3 * q:3 * q + 3] += sign * kmat
    idx = np.repeat(free, 3)
    v = v0.copy()
    v.reshape(-1)[idx] = np.linalg.solve(a_mat[np.ix_(idx, idx)], b.reshape(-1)[idx])
    return v, pairs


@pytest.mark.parametrize("newton", ["on", "off"])
def test_one_step_solves_the_backward_squeeze_system(newton):
    rng = np.random.default_rng(4)
    pts, diam, box = _lattice(rng)
    n = len(pts)
    v0 = rng.normal(0.0, 1.0, (n, 3))
    frozen = (0, 5, 17)
    v0[list(frozen)] = rng.normal(0.0, 0.3, (len(frozen), 3))
    dt = 2e-3
    lmp = _build(pts, diam, box, v0, dt, newton=newton, frozen=frozen)
    lmp.command("run 0")
    f_exp = _get(lmp, "f", n)
    mass = _get(lmp, "rmass", n)
    lmp.command("run 1")
    v1, x1 = _get(lmp, "v", n), _get(lmp, "x", n)
    iterations = lmp.numpy.extract_fix("integ", 0, 1, 0)
    residual = lmp.numpy.extract_fix("integ", 0, 1, 1)
    lmp.close()
    v_ref, pairs = _dense_solve(pts, diam, box, mass, v0, f_exp, dt, frozen)
    assert pairs > 2 * n                     # a connected network, not isolated pairs
    c_max = float(ref.squeeze_resistance(1.0, 1.0, 0.0, H_MIN, viscosity=ETA))
    assert dt * c_max / mass.min() > 5.0     # far beyond the explicit limit (~0.1 here)
    assert 1 < iterations < 100 and residual < 1e-12
    np.testing.assert_allclose(v1, v_ref, rtol=0, atol=1e-10 * np.abs(v_ref).max())
    free = [k for k in range(n) if k not in frozen]
    dx = x1[free] - (pts[free] + dt * v_ref[free])
    dx -= box * np.round(dx / box)
    assert np.abs(dx).max() < 1e-12
    np.testing.assert_array_equal(v1[list(frozen)], v0[list(frozen)])   # not integrated


def test_a_sheared_boundary_adds_the_shear_velocity_to_the_images():
    """Lees-Edwards (fix deform xy remap v): a pair across the sheared y boundary
    sees the image's velocity plus the shear offset, as LAMMPS's ghosts do."""
    rng = np.random.default_rng(5)
    pts, diam, box = _lattice(rng, n_side=3)
    n = len(pts)
    rate = 0.8
    v0 = rng.normal(0.0, 0.2, (n, 3))
    v0[:, 0] += rate * pts[:, 1]          # the affine shear flow plus noise
    dt = 2e-3
    lmp = _build(pts, diam, box, v0, dt, shear_rate=rate)
    # a few steps first: LAMMPS's ghosts carry the shear velocity from the first
    # step on (not in the forces of the set-up), then one step from that state
    lmp.command("run 5")
    x0, v0, f_exp = _get(lmp, "x", n), _get(lmp, "v", n), _get(lmp, "f", n)
    mass = _get(lmp, "rmass", n)
    lo, hi, xy, _, _, _, _ = lmp.extract_box()
    assert xy > 0.0
    lmp.command("run 1 pre no post no")
    v1 = _get(lmp, "v", n)
    lmp.close()
    cell = np.array([[hi[0] - lo[0], 0.0, 0.0], [xy, hi[1] - lo[1], 0.0],
                     [0.0, 0.0, hi[2] - lo[2]]])
    pts = x0

    def offsets(image):
        # j's image shifted by -image cells (d = x_i - x_j - image @ cell): its
        # velocity is v_j + image_y * (rate * box) along x
        return np.array([image[1] * rate * box, 0.0, 0.0])

    v_ref, pairs = _dense_solve(pts, diam, box, mass, v0, f_exp, dt, cell=cell,
                                offsets=offsets)
    # without the offset the answer differs by far more than the tolerance
    v_naive, _ = _dense_solve(pts, diam, box, mass, v0, f_exp, dt, cell=cell)
    assert np.abs(v_naive - v_ref).max() > 1e-3
    np.testing.assert_allclose(v1, v_ref, rtol=0, atol=1e-10 * np.abs(v_ref).max())


def test_the_overdamped_limit_is_exact_far_beyond_the_explicit_limit():
    """Two spheres at a gap below h_min (constant c) pushed together by +-F:
    backward Euler gives the approach velocity w_k = (F/c)(1 - (m_eff/(m_eff +
    dt c))^k), here with dt c / m_eff = 100, and the explicit step of the same
    dashpot diverges."""
    d = 1.0
    gap = 0.2 * H_MIN * 0.5 * d                 # below h_min d_ij: c is the floor value
    pts = np.array([[2.0, 2.0, 2.0], [2.0 + d + gap, 2.0, 2.0]])
    diam = np.array([d, d])
    c = float(ref.squeeze_resistance(d, d, 0.0, H_MIN, viscosity=ETA))
    mass = np.pi / 6.0 * d ** 3
    m_eff = 0.5 * mass
    dt = 100.0 * m_eff / c
    force = 1e-4 * c                            # approach ~1e-4 d per unit time
    results = {}
    for implicit in (True, False):
        lmp = _build(pts, diam, 6.0, np.zeros((2, 3)), dt, implicit=implicit)
        lmp.command("group one id 1")
        lmp.command("group two id 2")
        lmp.command(f"fix push1 one addforce {force:.17g} 0 0")
        lmp.command(f"fix push2 two addforce {-force:.17g} 0 0")
        lmp.command("thermo_modify lost ignore")
        lmp.command("run 0")
        rows = []
        for _ in range(4 if implicit else 2):
            lmp.command("run 1")
            v = _get(lmp, "v", 2)
            rows.append(v[0, 0] - v[1, 0])
        results[implicit] = np.array(rows)
        lmp.close()
    k = np.arange(1, 5)
    # the approach velocity tends to F/c: m_eff dw/dt = F - c w, backward in time
    expected = (force / c) * (1.0 - (m_eff / (m_eff + dt * c)) ** k)
    np.testing.assert_allclose(results[True], expected, rtol=1e-9)
    assert abs(results[True][-1] - force / c) < 1e-6 * force / c
    # explicit (velocity Verlet): the dashpot overshoots by ~dt c / m_eff per
    # step, the spheres collide within two steps
    assert abs(results[False][-1]) > 1e3 * force / c


def test_the_squeeze_conserves_momentum():
    rng = np.random.default_rng(6)
    pts, diam, box = _lattice(rng)
    n = len(pts)
    v0 = rng.normal(0.0, 1.0, (n, 3))
    lmp = _build(pts, diam, box, v0, 5e-3)
    lmp.command("run 0")
    mass = _get(lmp, "rmass", n)
    for _ in range(5):
        p0 = (mass[:, None] * _get(lmp, "v", n)).sum(0)
        f = _get(lmp, "f", n)
        lmp.command("run 1 pre no post no")
        p1 = (mass[:, None] * _get(lmp, "v", n)).sum(0)
        np.testing.assert_allclose(p1, p0 + 5e-3 * f.sum(0), rtol=0, atol=1e-12)
    lmp.close()


def test_pair_and_fix_refuse_to_run_one_without_the_other():
    rng = np.random.default_rng(7)
    pts, diam, box = _lattice(rng, n_side=2)
    v0 = np.zeros((len(pts), 3))
    lmp = _build(pts, diam, box, v0, 1e-3, implicit=True, fix=False)
    lmp.command("fix integ all nve/sphere")
    with pytest.raises(Exception, match="needs fix nve/implicit/pastex"):
        lmp.command("run 1")
    lmp.close()
    lmp = _build(pts, diam, box, v0, 1e-3, implicit=True, pair_extra="")
    with pytest.raises(Exception, match="squeeze implicit"):
        lmp.command("run 1")
    lmp.close()


def test_atoms_outside_the_group_keep_the_squeeze_force():
    """Walls and rams (not in the fix's group) feel the squeeze as before: their
    forces, by which pastex measures wall stresses and ram forces, are the same
    with the squeeze implicit as explicit; the group's lack exactly it."""
    rng = np.random.default_rng(8)
    pts, diam, box = _lattice(rng, n_side=3)
    n = len(pts)
    v0 = rng.normal(0.0, 1.0, (n, 3))
    frozen = (0, 4, 13)
    forces = {}
    for implicit in (True, False):
        lmp = _build(pts, diam, box, v0, 1e-3, implicit=implicit, frozen=frozen)
        lmp.command("run 0")
        forces[implicit] = _get(lmp, "f", n)
        lmp.close()
    frozen = list(frozen)
    np.testing.assert_allclose(forces[True][frozen], forces[False][frozen], rtol=1e-12,
                               atol=1e-12 * np.abs(forces[False]).max())
    mobile = [k for k in range(n) if k not in frozen]
    assert np.abs(forces[True][mobile] - forces[False][mobile]).max() > 1.0


def test_a_die_with_the_implicit_squeeze_extrudes_as_the_explicit_one(tmp_path):
    """The tiny force-driven die at h_min = 0.005 d_ij: the implicit squeeze
    takes the contact-limited step (3.8x the explicit one here; 19x at 0.001),
    walls and ram outside its group, and extrudes as the explicit run does:
    measured 1.7% apart in die velocity and 5% in pressure drop over this
    short, unsteady window (the two trajectories part like two seeds')."""
    import json

    import pastex
    from tests.die_cases import TINY_DIE

    base = (TINY_DIE.format(force=3.0).replace("h_min = 0.02", "h_min = 0.005")
            + "[run]\nduration = 2.5\nintervals = 8\nfield_frames = 0\n"
            "compaction_steps = 2000\n")
    summaries = {}
    for squeeze in ("explicit", "implicit"):
        case = tmp_path / f"{squeeze}.toml"
        case.write_text(base.replace("h_max = 0.1", f'h_max = 0.1\nsqueeze = "{squeeze}"'))
        advice = pastex.advise(case)
        pastex.run(case, tmp_path / squeeze, quiet=True)
        summaries[squeeze] = json.loads((tmp_path / squeeze / "summary.json").read_text())
        summaries[squeeze]["limited_by"] = advice["time_step_limited_by"]
    exp, imp = summaries["explicit"], summaries["implicit"]
    assert exp["limited_by"] == "lubrication" and imp["limited_by"] == "contact"
    assert imp["time_step"] > 3.5 * exp["time_step"]
    assert exp["steps"] > 3.5 * imp["steps"]
    assert imp["lubrication_squeeze"] == "implicit" and exp["squeeze_iterations_per_step"] is None
    assert 1.0 < imp["squeeze_iterations_per_step"] < 50.0
    assert imp["squeeze_solves_at_maxiter"] == 0
    assert imp["die_velocity"] == pytest.approx(exp["die_velocity"], rel=0.05)
    assert imp["pressure_drop_total"] == pytest.approx(exp["pressure_drop_total"], rel=0.1)
