"""compute stress/atom/lubricate/pastex: the hydrodynamic per-atom stress.

A dense bidisperse rock-salt lattice (d = 1 and 1.4, jittered so that some
neighbour pairs touch, some lubricate and some are beyond h_max) under
``pair_style hybrid/overlay granular lubricate/pastex``, static (no
integrator: every step has the same forces). Checked against the NumPy
reference of pastex.engine.lubrication, each pair's -r_ij (x) F_ij split
half to each atom: per atom to 1e-10, summed against ``compute pressure NULL
pair/hybrid lubricate/pastex``, contact = ``stress/atom NULL pair`` minus the
compute against a contacts-only run, with newton on and off, through
``fix ave/atom`` every step and on scattered steps, with atoms deleted and
added between runs (also beyond the atom arrays' first allocation), and
``mpirun -np 2`` against one process.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pastex.engine import lubrication as ref
from pastex.engine.forcefield import ContactModel, LubricationModel, pair_commands
from pastex.engine.lmp import new_lammps
from pastex.engine.plugin import HYDRO_STRESS_COMPUTE, load_commands

ETA = 1.3            # fluid viscosity [F T / L^2]
H_MIN = 1e-3         # [d_ij]
H_MAX = 0.05         # [d_ij]
KN = 2.0e4           # normal stiffness [F / L]
MU = 0.4             # friction coefficient [-]
DIAMETERS = {1: 1.0, 2: 1.4}
# nearest neighbours (d = 1 next to d = 1.4) at a mean gap of 0.015 = 0.026
# d_ij, jittered by up to 0.02 per coordinate: contacts, lubricated and free
SPACING = 1.215
JITTER = 0.02
RTOL = 1e-10
# column order of compute stress/atom
VOIGT = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
SMALL = (6, 4, 6)    # 144 spheres


def lattice(shape, seed=3):
    """Jittered rock-salt lattice of the two sizes in a periodic box.

    Returns
    -------
    dict
        ``x`` (N, 3), ``type`` (N,), ``v``, ``omega`` (N, 3), ``index`` (N, 3)
        lattice indices, ``box`` (3,) edge lengths [L].
    """
    rng = np.random.default_rng(seed)
    index = np.indices(shape).reshape(3, -1).T
    n = len(index)
    x = (index + 0.5) * SPACING + rng.uniform(-JITTER, JITTER, size=(n, 3))
    return {"x": x, "type": 1 + index.sum(axis=1) % 2, "v": rng.normal(size=(n, 3)),
            "omega": rng.normal(size=(n, 3)), "index": index,
            "box": np.asarray(shape, dtype=float) * SPACING}


def write_data(path, conf, select):
    """A LAMMPS data file (atom_style sphere) of the selected spheres."""
    idx = np.flatnonzero(select)
    box = conf["box"]
    lines = ["pastex lattice", "", f"{len(idx)} atoms", "2 atom types", "",
             f"0 {box[0]:.17g} xlo xhi", f"0 {box[1]:.17g} ylo yhi",
             f"0 {box[2]:.17g} zlo zhi", "", "Atoms # sphere", ""]
    for k, i in enumerate(idx, start=1):
        t = conf["type"][i]
        lines.append("{} {} {:.17g} 1.0 {:.17g} {:.17g} {:.17g}".format(
            k, t, DIAMETERS[t], *conf["x"][i]))
    lines += ["", "Velocities", ""]
    for k, i in enumerate(idx, start=1):
        lines.append("{} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g}".format(
            k, *conf["v"][i], *conf["omega"][i]))
    Path(path).write_text("\n".join(lines) + "\n")


def setup_commands(data, newton, kind="full"):
    """Commands up to the computes: box, atoms, the plugin, pair styles."""
    return ["units lj", "atom_style sphere", "atom_modify map array", f"newton {newton}",
            "comm_modify vel yes", f"read_data {data}", *load_commands(),
            *pair_commands(ContactModel(KN, MU), LubricationModel(ETA, H_MIN, H_MAX, kind),
                           DIAMETERS),
            "neighbor 0.3 bin", "timestep 1e-4"]


def gather(lmp, comm=None, computes=(), fixes=()):
    """Per-atom data of all processors, sorted by atom id (None off rank 0)."""
    nlocal = lmp.extract_global("nlocal")
    local = {"id": np.array(lmp.numpy.extract_atom("id")[:nlocal])}
    for name in ("x", "v", "omega"):
        local[name] = np.array(lmp.numpy.extract_atom(name)[:nlocal])
    local["radius"] = np.array(lmp.numpy.extract_atom("radius")[:nlocal])
    for name in computes:
        local[name] = np.array(lmp.numpy.extract_compute(name, 1, 2)[:nlocal])
    for name in fixes:
        local[name] = np.array(lmp.numpy.extract_fix(name, 1, 2)[:nlocal])
    if comm is not None:
        parts = comm.gather(local, root=0)
        if comm.rank != 0:
            return None
        local = {k: np.concatenate([p[k] for p in parts]) for k in local}
    order = np.argsort(local["id"])
    return {k: v[order] for k, v in local.items()}


def reference_stress(d, box):
    """Hydrodynamic per-atom stress from the NumPy reference.

    Every pair within reach, minimum image in the periodic box; the pair's
    -r_ij (x) F_ij (r_ij = x_i - x_j, F_ij the force on i) goes half to each
    atom, in the columns of compute stress/atom [pressure x volume].

    Returns
    -------
    stress : ndarray, shape (N, 6)
    counts : dict
        Numbers of lubricated pairs and of touching pairs.
    """
    x, rad = d["x"], d["radius"]
    wrapped = np.mod(x, box)
    reach = 2 * max(DIAMETERS.values()) * 0.5 * (1.0 + H_MAX) + 0.01
    pairs = cKDTree(wrapped, boxsize=box).query_pairs(reach, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    dx = wrapped[i] - wrapped[j]
    dx -= box * np.round(dx / box)
    f, _, _ = ref.lubrication_forces(wrapped[j] + dx, wrapped[j], d["v"][i], d["v"][j],
                                     d["omega"][i], d["omega"][j], rad[i], rad[j],
                                     ETA, H_MIN, H_MAX, "full")
    pair = np.stack([-0.5 * dx[:, a] * f[:, b] for a, b in VOIGT], axis=1)
    stress = np.zeros((len(x), 6))
    np.add.at(stress, i, pair)
    np.add.at(stress, j, pair)
    gap = np.linalg.norm(dx, axis=1) - rad[i] - rad[j]
    counts = {"lubricated": int(np.sum(np.any(f != 0.0, axis=1))),
              "touching": int(np.sum(gap < 0.0))}
    return stress, counts


def assert_per_atom(got, want, rtol=RTOL):
    """Row by row to rtol of the row's largest entry; zero rows exactly zero."""
    scale = np.max(np.abs(want), axis=1)
    err = np.max(np.abs(got - want), axis=1)
    assert np.all(err[scale == 0.0] == 0.0), "stress on atoms without lubricated pairs"
    ok = scale > 0.0
    worst = np.max(err[ok] / scale[ok])
    assert worst < rtol, f"per-atom stress off by {worst:.3g} relative"
    return worst


def staged_run(lmp, comm, data_a, data_b, newton, delete_every=3):
    """The compute through run 0, fix ave/atom and a change of atoms.

    Stage 0: ``run 0``, the compute, stress/atom and the lubrication
    pressure. Stage 1: ``fix ave/atom 1 5 5`` (every step) over 5 steps.
    Stage 2: every ``delete_every``-th atom deleted, the spheres of
    ``data_b`` appended, ``fix ave/atom 2 3 10`` (steps 6, 8, 10 only) over
    10 steps. Returns the data of each stage on rank 0 (None elsewhere).
    """
    for c in [*setup_commands(data_a, newton),
              f"compute h all {HYDRO_STRESS_COMPUTE}",
              "compute s all stress/atom NULL pair",
              "compute p all pressure NULL pair/hybrid lubricate/pastex",
              "thermo_style custom step c_p[1] c_p[4]", "run 0"]:
        lmp.command(c)
    out = {"stage0": gather(lmp, comm, computes=("h", "s")),
           "pressure": np.array(lmp.numpy.extract_compute("p", 0, 1))}
    lo, hi = lmp.extract_box()[:2]
    out["volume"] = float(np.prod(np.array(hi) - np.array(lo)))
    for c in ["fix a all ave/atom 1 5 5 c_h[*]", "run 5"]:
        lmp.command(c)
    out["stage1"] = gather(lmp, comm, fixes=("a",))
    # compress no: renumbering the remaining atoms would depend on the
    # processor count, and the MPI test compares atoms by id
    for c in ["unfix a", f"group gone id 1:{lmp.get_natoms()}:{delete_every}",
              "delete_atoms group gone compress no", f"read_data {data_b} add append",
              "fix b all ave/atom 2 3 10 c_h[*]", "run 10"]:
        lmp.command(c)
    out["stage2"] = gather(lmp, comm, fixes=("b",))
    out["natoms"] = np.array([lmp.get_natoms()])
    out["nmax"] = np.array([lmp.extract_global("nmax")])
    return None if comm is not None and comm.rank != 0 else out


def split_data(tmp_path, shape, first):
    """Data files of a lattice: the spheres with z index < first, and the rest."""
    conf = lattice(shape)
    below = conf["index"][:, 2] < first
    a, b = tmp_path / "a.data", tmp_path / "b.data"
    write_data(a, conf, below)
    write_data(b, conf, ~below)
    return conf, a, b


def check_stages(out, box):
    """Every stage against the reference."""
    s0 = out["stage0"]
    want0, counts = reference_stress(s0, box)
    assert counts["lubricated"] >= 20 and counts["touching"] >= 5, counts
    worst = assert_per_atom(s0["h"], want0)
    # summed: -V times the pressure of the sub-style
    p = out["pressure"]
    np.testing.assert_allclose(s0["h"].sum(axis=0), -out["volume"] * p, rtol=RTOL,
                               atol=1e-12 * out["volume"] * np.max(np.abs(p)))
    # every step the same forces: the averages are the instantaneous values
    s1 = out["stage1"]
    np.testing.assert_array_equal(s1["id"], s0["id"])
    assert_per_atom(s1["a"], want0)
    s2 = out["stage2"]
    want2, _ = reference_stress(s2, box)
    assert_per_atom(s2["b"], want2)
    return worst


# ---------------------------------------------------------------- serial


@pytest.fixture(scope="module", params=["on", "off"])
def small_run(request, tmp_path_factory):
    tmp = tmp_path_factory.mktemp(f"hydro_{request.param}")
    conf, a, b = split_data(tmp, SMALL, first=4)
    lmp = new_lammps()
    try:
        out = staged_run(lmp, None, a, b, request.param)
    finally:
        lmp.close()
    return {"out": out, "conf": conf, "data": (a, b), "newton": request.param}


def test_compute_is_registered():
    lmp = new_lammps()
    try:
        for c in load_commands():
            lmp.command(c)
        assert HYDRO_STRESS_COMPUTE == "stress/atom/lubricate/pastex"
        assert lmp.has_style("compute", HYDRO_STRESS_COMPUTE)
    finally:
        lmp.close()


def test_per_atom_stress_matches_reference(small_run):
    """Each atom: half of -r_ij (x) F_ij of each of its lubricated pairs."""
    out = small_run["out"]
    s0 = out["stage0"]
    want, counts = reference_stress(s0, small_run["conf"]["box"])
    assert len(s0["id"]) == 96
    assert counts["lubricated"] >= 20 and counts["touching"] >= 5, counts
    assert_per_atom(s0["h"], want)


def test_sum_is_minus_volume_times_substyle_pressure(small_run):
    out = small_run["out"]
    p = out["pressure"]
    total = out["stage0"]["h"].sum(axis=0)
    np.testing.assert_allclose(total, -out["volume"] * p, rtol=RTOL,
                               atol=1e-12 * out["volume"] * np.max(np.abs(p)))
    assert np.all(np.abs(total[:3]) > 0.0)


def test_total_minus_hydrodynamic_is_contact(small_run):
    """stress/atom NULL pair minus the compute = stress/atom of contacts alone."""
    a, _ = small_run["data"]
    lmp = new_lammps()
    try:
        for c in [*setup_commands(a, small_run["newton"], kind="none"),
                  "compute s all stress/atom NULL pair", "run 0"]:
            lmp.command(c)
        contact = gather(lmp, computes=("s",))
    finally:
        lmp.close()
    s0 = small_run["out"]["stage0"]
    np.testing.assert_array_equal(contact["id"], s0["id"])
    got = s0["s"] - s0["h"]
    scale = np.maximum(np.max(np.abs(s0["s"]), axis=1), np.max(np.abs(s0["h"]), axis=1))
    assert np.all(np.max(np.abs(got - contact["s"]), axis=1) <= RTOL * scale)
    assert np.max(np.abs(contact["s"])) > 0.0 and np.max(np.abs(s0["h"])) > 0.0


def test_fix_ave_atom_every_step_and_scattered_with_atoms_changed(small_run):
    """ave/atom 1 5 5, then atoms deleted and added, then ave/atom 2 3 10."""
    out = small_run["out"]
    box = small_run["conf"]["box"]
    assert out["natoms"][0] == 96 - 32 + 48
    check_stages(out, box)


def test_newton_on_and_off_agree(tmp_path):
    """Ghost shares sent home (newton on) = both sides computed (newton off)."""
    _, a, _ = split_data(tmp_path, SMALL, first=6)
    result = {}
    for newton in ("on", "off"):
        lmp = new_lammps()
        try:
            for c in [*setup_commands(a, newton), f"compute h all {HYDRO_STRESS_COMPUTE}",
                      "run 0"]:
                lmp.command(c)
            result[newton] = gather(lmp, computes=("h",))["h"]
        finally:
            lmp.close()
    scale = np.max(np.abs(result["on"]))
    assert np.max(np.abs(result["on"] - result["off"])) < 1e-13 * scale


def test_arrays_grow_beyond_first_allocation(tmp_path):
    """Atoms appended past LAMMPS's first per-atom allocation (16384 rows)."""
    shape = (26, 26, 26)
    conf, a, b = split_data(tmp_path, shape, first=3)
    lmp = new_lammps()
    try:
        out = staged_run(lmp, None, a, b, "on", delete_every=7)
    finally:
        lmp.close()
    n_first = 26 * 26 * 3
    assert out["nmax"][0] > 16384
    assert out["natoms"][0] == 26 ** 3 - ((n_first - 1) // 7 + 1)
    check_stages(out, conf["box"])


def test_instance_of_a_twice_used_style(tmp_path):
    """nsub picks one of two lubricate/pastex sub-styles (full and simple)."""
    _, a, _ = split_data(tmp_path, SMALL, first=6)
    lub = f"lubricate/pastex {ETA} {H_MIN} {H_MAX}"
    lmp = new_lammps()
    try:
        cmds = [c for c in setup_commands(a, "on") if not c.startswith("pair_")]
        cmds += [f"pair_style hybrid/overlay granular {lub} full {lub} simple",
                 f"pair_coeff * * granular {ContactModel(KN, MU).granular_coeff(MU)}",
                 "pair_coeff * * lubricate/pastex 1", "pair_coeff * * lubricate/pastex 2",
                 f"compute h1 all {HYDRO_STRESS_COMPUTE} 1",
                 f"compute h2 all {HYDRO_STRESS_COMPUTE} 2", "run 0"]
        for c in cmds:
            lmp.command(c)
        d = gather(lmp, computes=("h1", "h2"))
    finally:
        lmp.close()
    want, _ = reference_stress(d, lattice(SMALL)["box"])
    assert_per_atom(d["h1"], want)
    assert np.max(np.abs(d["h2"] - d["h1"])) > 1e-3 * np.max(np.abs(d["h1"]))


def test_group_zeroes_other_atoms(tmp_path):
    conf, a, _ = split_data(tmp_path, SMALL, first=6)
    lmp = new_lammps()
    try:
        for c in [*setup_commands(a, "on"), "group big type 2",
                  f"compute h all {HYDRO_STRESS_COMPUTE}",
                  f"compute hb big {HYDRO_STRESS_COMPUTE}", "run 0"]:
            lmp.command(c)
        d = gather(lmp, computes=("h", "hb"))
        types = np.array(lmp.numpy.extract_atom("type")[:len(d["id"])])
        ids = np.array(lmp.numpy.extract_atom("id")[:len(d["id"])])
    finally:
        lmp.close()
    big = types[np.argsort(ids)] == 2
    np.testing.assert_array_equal(d["hb"][big], d["h"][big])
    assert np.all(d["hb"][~big] == 0.0) and np.any(d["h"][~big] != 0.0)


# ---------------------------------------------------------------- errors


GRANULAR = "hooke 2e4 0.0 tangential linear_history 5714 0.0 0.4 damping mass_velocity"
LUB = "lubricate/pastex 1.3 0.001 0.05"


@pytest.mark.parametrize("pair,message", [
    (f"pair_style granular\npair_coeff * * {GRANULAR}", "requires pair style lubricate/pastex"),
    ("", "but no pair style is defined"),
    (f"pair_style hybrid/overlay granular {LUB} full {LUB} simple\n"
     f"pair_coeff * * granular {GRANULAR}\npair_coeff * * lubricate/pastex 1\n"
     "pair_coeff * * lubricate/pastex 2", "used more than once"),
    (f"pair_style hybrid/scaled 1.0 granular 0.5 {LUB} full\n"
     f"pair_coeff * * granular {GRANULAR}\npair_coeff * * lubricate/pastex",
     "does not support pair_style hybrid/scaled"),
    (f"pair_style hybrid/overlay granular {LUB} full\npair_coeff * * granular {GRANULAR}\n"
     "pair_coeff * * lubricate/pastex\npair_modify pair lubricate/pastex compute no",
     "switched off"),
])
def test_missing_pair_style_is_named(tmp_path, pair, message):
    conf, a, _ = split_data(tmp_path, SMALL, first=6)
    lmp = new_lammps()
    cmds = ["units lj", "atom_style sphere", "comm_modify vel yes", f"read_data {a}",
            *load_commands(), *pair.splitlines(), f"compute h all {HYDRO_STRESS_COMPUTE}",
            "fix a all ave/atom 1 1 1 c_h[1]"]
    try:
        for c in cmds:
            lmp.command(c)
        with pytest.raises(Exception, match=message):
            lmp.command("run 0")
    finally:
        lmp.close()


def test_stale_per_atom_virial_is_refused(tmp_path):
    """Asked after atoms were deleted, before any new force computation."""
    conf, a, _ = split_data(tmp_path, SMALL, first=6)
    lmp = new_lammps()
    try:
        for c in [*setup_commands(a, "on"), f"compute h all {HYDRO_STRESS_COMPUTE}",
                  "run 3", "group gone id 1:20", "delete_atoms group gone"]:
            lmp.command(c)
        with pytest.raises(Exception, match="not that of the current step and atoms"):
            lmp.numpy.extract_compute("h", 1, 2)
    finally:
        lmp.close()


# ---------------------------------------------------------------- MPI

MPI_SCRIPT = r'''
import sys
sys.path.insert(0, sys.argv[1])
import numpy as np
from pastex.engine.lmp import load_mpi, new_lammps
load_mpi()
from mpi4py import MPI  # noqa: E402
from test_hydro_stress_atom import staged_run  # noqa: E402

out_path, newton, data_a, data_b = sys.argv[2:6]
comm = MPI.COMM_WORLD
lmp = new_lammps(comm=comm)
out = staged_run(lmp, comm, data_a, data_b, newton)
lmp.close()
if comm.rank == 0:
    flat = {}
    for key, value in out.items():
        if isinstance(value, dict):
            flat.update({f"{key}/{k}": v for k, v in value.items()})
        else:
            flat[key] = np.atleast_1d(value)
    np.savez(out_path, **flat)
'''


def _run_mpi(run_python, tmp_path, nprocs, newton, a, b):
    script = tmp_path / "hydro_mpi.py"
    script.write_text(MPI_SCRIPT)
    out = tmp_path / f"hydro_{nprocs}_{newton}.npz"
    run_python([script, Path(__file__).resolve().parent, out, newton, a, b], nprocs)
    flat = dict(np.load(out))
    nested = {}
    for key, value in flat.items():
        stage, _, name = key.partition("/")
        if name:
            nested.setdefault(stage, {})[name] = value
        else:
            nested[key] = value
    nested["volume"] = float(nested["volume"][0])
    return nested


@pytest.mark.parametrize("newton", ["on", "off"])
def test_two_processes_equal_serial(run_python, tmp_path, newton):
    """mpirun -np 2: the same per-atom values as one process, every stage."""
    conf, a, b = split_data(tmp_path, SMALL, first=4)
    one = _run_mpi(run_python, tmp_path, 1, newton, a, b)
    two = _run_mpi(run_python, tmp_path, 2, newton, a, b)
    for stage, col in (("stage0", "h"), ("stage1", "a"), ("stage2", "b")):
        np.testing.assert_array_equal(one[stage]["id"], two[stage]["id"])
        scale = np.max(np.abs(one[stage][col]))
        assert np.max(np.abs(one[stage][col] - two[stage][col])) < 1e-12 * scale, stage
    check_stages(two, conf["box"])
