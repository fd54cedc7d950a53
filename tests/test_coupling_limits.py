"""Coupler identities on real LAMMPS beds: drag = boundary force, harmonic k, balances."""

import math

import numpy as np
import pytest

from pastex.coupling.coupler import MovingBoundary, PoreCoupler
from pastex.coupling.section import CouplingSection
from pastex.geometries.die_mesh import rectangle_mesh
from pastex.solvers.darcy import FixedPressure, SeepageFace
from tests.coupling_helpers import frozen_bed, jittered_lattice

L, W, DEPTH = 20.0, 8.0, 3.0


def _coupler(eng, mesh, boundaries, scheme="lagged", interval=5, kernel_width=2.0,
             section=None, **kw):
    """A coupler on a test bed; ``section``: more [coupling] keys."""
    settings = CouplingSection(enabled=True, scheme=scheme, interval=interval, **(section or {}))
    return PoreCoupler(eng, mesh, settings, viscosity=1.0, density=1.0, dt=1e-3, depth=DEPTH,
                       kernel_width=kernel_width, sauter=1.0, boundaries=boundaries, **kw)


@pytest.mark.parametrize("scheme", ["lagged", "implicit"])
def test_fixed_bed_drag_equals_boundary_pressure_force(scheme):
    rng = np.random.default_rng(7)
    pos = jittered_lattice([0.1, -W / 2 + 0.1, 0.0], [L - 0.1, W / 2 - 0.1, DEPTH], 1.3, 0.15, rng)
    eng = frozen_bed(pos, np.ones(len(pos)), [-2, -W / 2 - 2, 0], [L + 2, W / 2 + 2, DEPTH])
    dp = 2.5
    c = _coupler(eng, rectangle_mesh(L, W, 20, 8, origin=(0.0, -W / 2)),
                 {"left": FixedPressure(dp), "right": FixedPressure(0.0)}, scheme=scheme)
    for _ in range(4):        # the implicit scheme converges on a frozen bed
        c.advance(5)
    row = c.rows[-1]
    s = c.solver
    pf = s.face_pressure()
    ext = s._ext_active
    boundary_force = -DEPTH * (pf[ext, None] * s.face_areas[ext, None] * s.face_normals[ext]).sum(0)
    drag = np.array([row["drag_x"], row["drag_y"]])
    # the identity, and in a straight channel the pressure drop times the section
    assert np.allclose(drag, boundary_force, rtol=1e-8, atol=1e-8 * dp * W * DEPTH)
    assert row["drag_x"] == pytest.approx(dp * W * DEPTH, rel=1e-8)
    f = eng.lmp.numpy.fix_external_get_force("pastex_pore")
    assert f[:, 0].sum() == pytest.approx(row["drag_x"], rel=1e-12)
    eng.close()


def test_drag_equals_boundary_force_with_a_drained_piston_inside_a_cell():
    # a drained ram face at x = 2.7 inside the cell [2, 4]: the drag still
    # equals the pressure force on the boundary (the pressure drop times the
    # section), which needs the drag over the whole cell (phi = V_s/V_cell)
    rng = np.random.default_rng(3)
    x_ram = 2.7
    pos = jittered_lattice([x_ram + 0.55, -W / 2 + 0.1, 0.0], [L - 0.1, W / 2 - 0.1, DEPTH],
                           1.3, 0.15, rng)
    eng = frozen_bed(pos, np.ones(len(pos)), [-2, -W / 2 - 2, 0], [L + 2, W / 2 + 2, DEPTH])
    dp = 2.5
    ram = MovingBoundary(0, +1, lambda: x_ram, drained=True, area=W * DEPTH)
    c = _coupler(eng, rectangle_mesh(L, W, 10, 4, origin=(0.0, -W / 2)),
                 {"right": FixedPressure(dp)}, moving=ram)
    for _ in range(3):
        c.advance(5)
    row = c.rows[-1]
    s = c.solver
    pf = s.face_pressure()
    faces = np.concatenate([s._ext_active, s._ram_faces])
    normals = s.face_normals[faces] * np.concatenate(
        [np.ones(len(s._ext_active)), s._ram_sign])[:, None]
    boundary_force = -DEPTH * (pf[faces, None] * s.face_areas[faces, None] * normals).sum(0)
    drag = np.array([row["drag_x"], row["drag_y"]])
    assert np.allclose(drag, boundary_force, rtol=1e-8, atol=1e-8 * dp * W * DEPTH)
    assert row["drag_x"] == pytest.approx(-dp * W * DEPTH, rel=1e-8)
    eng.close()


def test_layered_bed_permeability_is_the_harmonic_mean():
    """Packing varying along the flow only: k_eff = harmonic mean of k(phi_mapped)."""
    lx, ly = 6.0, 20.0
    xs, ys, zs = np.arange(0.5, lx, 1.0), np.arange(0.5, ly, 1.0), np.arange(0.5, DEPTH, 1.0)
    X, Y, Z = np.meshgrid(xs, ys, zs, indexing="ij")
    pos = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    diam = 0.75 + 0.2 * np.sin(2 * math.pi * pos[:, 1] / ly)       # denser, then looser
    eng = frozen_bed(pos, diam, [0, -2, 0], [lx, ly + 2, DEPTH], periodic="p f p")
    dp = 1.0
    c = _coupler(eng, rectangle_mesh(lx, ly, 6, 20), {"bottom": FixedPressure(dp),
                                                      "top": FixedPressure(0.0)},
                 periodic_x=True)
    c.advance(10)
    T = c.interval * c.dt
    q = c.rows[-1]["fluid_out_top"] / T
    k_eff = q * 1.0 * ly / (dp * lx * DEPTH)
    k = c.solver.cell_permeability(c.volume_fraction)
    column = c.map.centers[:, 0] < 1.0
    harmonic = column.sum() / np.sum(1.0 / k[column])
    assert np.ptp(c.volume_fraction[column]) > 0.05
    assert k_eff == pytest.approx(harmonic, rel=0.01)
    eng.close()


def test_moving_ram_closes_fluid_and_solid_balances():
    """Paste pushed by an impermeable ram through a channel with an open exit.

    The particles translate and compact (prescribed motion); the ram face
    crosses several cell centres. Every coupling step closes the fluid
    balance to 1e-6 of the pore volume, the solid balance exactly.
    """
    rng = np.random.default_rng(5)
    pos = jittered_lattice([2.1, -W / 2 + 0.1, 0.0], [L - 0.1, W / 2 - 0.1, DEPTH], 1.3, 0.15, rng)
    eng = frozen_bed(pos, np.ones(len(pos)), [-2, -W / 2 - 2, 0], [L + 8, W / 2 + 2, DEPTH])
    v_ram = 0.5
    eng.commands(["variable pastex_vx atom 0.5-0.01*(x-2.0)",
                  "variable pastex_vy atom -0.01*y",
                  "fix pastex_mv pastex_paste move variable NULL NULL NULL v_pastex_vx "
                  "v_pastex_vy NULL"])
    ram = MovingBoundary(0, +1, lambda: 2.0 + v_ram * c._steps * c.dt, area=W * DEPTH)
    c = _coupler(eng, rectangle_mesh(L, W, 10, 4, origin=(0.0, -W / 2)),
                 {"right": FixedPressure(0.0)}, scheme="implicit", interval=100,
                 open_boundaries=("right",), open_region=lambda x, y: x > L, moving=ram)
    mapped = []
    for _ in range(40):
        c.advance(100)
        a = c._particles()
        mapped.append((c.map.weights(a["x"], c.solver.active).spread(a["volume"]).sum(),
                       a["volume"].sum()))
    rows = c.rows
    assert rows[-1]["time"] > 3.5 and rows[-1]["fluid_out_right"] > 0
    assert max(abs(r["balance_error_relative"]) for r in rows) < 1e-6
    assert abs(rows[-1]["cumulative_balance_error"]) < 1e-6 * rows[-1]["pore_volume"]
    # solid: in the domain plus what left equals what there is
    for r, (inside, total) in zip(rows, mapped[1:]):   # the first step only records
        assert r["solid_volume"] == pytest.approx(inside, rel=1e-12)
    assert rows[0]["solid_volume"] - rows[-1]["solid_volume"] == pytest.approx(
        sum(r["solid_out"] for r in rows[1:]), rel=1e-10)
    assert c.solver.active.sum() < c.map.n_cells      # the ram has deactivated cells
    eng.close()


#: the ram's (and the plug's entry) speed and start of :func:`_plug` [d/time, d]
PLUG_U, PLUG_X0 = 0.5, 2.0


def _plug(stretch):
    """A plug of nearly impermeable paste (k x 1e-3) moved by a prescribed
    stretching flow u = U (1 + a (x - x0)) behind a ram, through a channel of
    10 x 4 cells whose exit is a seepage face; cavitation pressure -1."""
    rng = np.random.default_rng(5)
    x0, u = PLUG_X0, PLUG_U
    pos = jittered_lattice([x0 + 0.1, -W / 2 + 0.1, 0.0], [L + 6, W / 2 - 0.1, DEPTH], 1.1, 0.04,
                           rng)
    eng = frozen_bed(pos, np.ones(len(pos)), [-2, -W / 2 - 2, 0], [L + 40, W / 2 + 2, DEPTH])
    eng.commands([f"variable pastex_vx atom {u}*(1+{stretch}*(x-{x0}))",
                  "fix pastex_mv pastex_paste move variable NULL NULL NULL v_pastex_vx NULL NULL"])
    ram = MovingBoundary(0, +1, lambda: x0 + u * c._steps * c.dt, area=W * DEPTH)
    c = _coupler(eng, rectangle_mesh(L, W, 10, 4, origin=(0.0, -W / 2)),
                 {"right": SeepageFace(0.0)}, scheme="implicit", interval=100, kernel_width=4.0,
                 section={"cavitation_pressure": -1.0, "permeability_scale": 1e-3},
                 open_boundaries=("right",), open_region=lambda x, y: x > L, moving=ram)
    return eng, c


@pytest.mark.parametrize("stretch", [0.0, 0.02])
def test_cavitating_paste_leaves_a_seepage_exit_with_its_liquid(stretch):
    """A dilating plug (prescribed stretching flow, div u_s = U a) of nearly
    impermeable paste pushed by a ram through a channel whose exit is a
    seepage face: the liquid cannot reach the dilating pores, so they fill
    with vapour at the cavitation pressure, the exit stays closed (no Darcy
    outflow) and the liquid has to travel with the solid. What leaves then
    carries the billet's liquid per unit solid: measured within 2.2% (drier:
    the face estimate of the carried liquid in pinned cells, docs/coupling.md
    step 5; 0.6% for a rigid plug) at 10 and 20 cells along the channel;
    bound 3%. The vapour it carries falls short of the material's dilation.
    """
    eng, c = _plug(stretch)
    u = PLUG_U
    c.advance(100)
    liquid_per_solid = (c._avail - c._vs)[c.solver.active].sum() / c._vs.sum()
    c.advance(6000)
    out = c.extruded["right"]
    assert out["solid"] > 25.0                          # about a quarter of the plug left
    assert min(r["pore_pressure_min"] for r in c.rows) == pytest.approx(-1.0)
    darcy_out = sum(r["fluid_out_darcy"] for r in c.rows)
    if stretch:
        # dilation everywhere: vapour made, the exit closed throughout
        assert c.totals["cavitated"] > 0.05 * out["fluid"]
        assert darcy_out == pytest.approx(0.0, abs=1e-9)
        # every material element has grown by exp(U a t): the solid leaving at
        # t carries (exp(U a t) - 1) / phi_0 of vapour per unit volume. The
        # model extrudes 65% of that (the rest stays in the cells by the
        # exit); liquid carried with (1 - phi) instead of (1 - phi - gas)
        # gives 34%
        phi0 = 1.0 / (1.0 + liquid_per_solid)
        expected = sum(r["solid_out"] * math.expm1(u * stretch * r["time"]) / phi0
                       for r in c.rows)
        assert 0.5 * expected < out["gas"] < 1.1 * expected
    else:
        # a rigid plug: only the mapping's noise seeps (1.5% measured)
        assert darcy_out < 0.03 * out["fluid"]
    assert out["fluid"] / out["solid"] == pytest.approx(liquid_per_solid, rel=0.03)
    assert max(abs(r["balance_error_relative"]) for r in c.rows) < 1e-6
    eng.close()


def test_a_ram_outrunning_the_coupling_says_where_and_when():
    """A ram face crossing a whole pressure cell (2 d) between coupling steps
    (40 d/time x 0.1 time = 4 d) stops the run, saying where the face went,
    at which step, and what to do."""
    from pastex.errors import RunFailed

    rng = np.random.default_rng(5)
    pos = jittered_lattice([2.1, -W / 2 + 0.1, 0.0], [L - 0.1, W / 2 - 0.1, DEPTH], 1.3, 0.15, rng)
    eng = frozen_bed(pos, np.ones(len(pos)), [-2, -W / 2 - 2, 0], [L + 8, W / 2 + 2, DEPTH])
    v_ram = 40.0
    ram = MovingBoundary(0, +1, lambda: 2.0 + v_ram * c._steps * c.dt, area=W * DEPTH)
    c = _coupler(eng, rectangle_mesh(L, W, 10, 4, origin=(0.0, -W / 2)),
                 {"right": FixedPressure(0.0)}, scheme="implicit", interval=100,
                 open_boundaries=("right",), open_region=lambda x, y: x > L, moving=ram)
    with pytest.raises(RunFailed) as err:
        for _ in range(5):
            c.advance(100)
    eng.close()
    message = str(err.value)
    assert "from 6 d to 10 d" in message, message
    assert "step ending at 200, time 0.2" in message, message
    assert "shorten coupling.interval" in message


def test_the_corrector_remembers_the_pressure_change_it_applied_after_the_cavitation_cap():
    """The implicit corrector's next residual takes back half the source
    change its last correction was to cause (A_G dp_(n-1), docs/coupling.md
    "The corrector and the cavitation cap"). Where the corrected pressure
    fell below the cavitation pressure and was capped, the change that acted
    is the capped one: remembering the uncapped dp made the next step put the
    difference back as a pressure rise (a cohesive billet at the slowest ram
    on 1 d cells swung from -1 to +2000 and burst). On a dilating plug that
    cavitates, whose correction is capped in some cells at some steps, the
    remembered effect must be A_G times the applied change at every step."""
    eng, c = _plug(0.02)
    seen = {}
    correct = c._correct

    def spy(inverse_phi, active, p_star, p_old, source, T):
        p, felt = correct(inverse_phi, active, p_star, p_old, source, T)
        seen.update(p=p.copy(), felt=felt, p_old=np.where(active, p_old, 0.0))
        return p, felt

    c._correct = spy
    capped = 0
    for _ in range(30):
        c.advance(100)
        if not seen:
            continue
        capped += int((seen["p"][c.solver.active] < -1.0 - 1e-9).sum())
        expected = seen["felt"] @ (c.pressure - seen["p_old"])
        assert np.allclose(c._effect_prev, expected, rtol=1e-12,
                           atol=1e-12 * np.abs(expected).max())
        seen.clear()
    assert capped > 0                   # the cap acted: the check above means something
    eng.close()


def test_the_corrector_s_mobility_is_the_mapped_response_of_free_spheres_to_a_uniform_gradient():
    """The implicit corrector expects a cell's mapped solid velocity to change
    by (T/rho_p) g / phi_eff under a pressure gradient g held for T, 1/phi_eff
    being :meth:`PoreCoupler._response_fraction`. Measured: free spheres (no
    contacts) of a bed that ends inside the mesh (1 d cells, 4 d kernel), pushed by the drag of a
    uniform gradient for 50 steps; their mapped velocity change matches the
    prediction in every cell holding solid, also the cells past the bed's end
    that only its spheres' kernel tails reach, where 1/phi of the cell (what
    the corrector used before) is off by more than 5x (8x in the farthest)."""
    rng = np.random.default_rng(11)
    pos = jittered_lattice([0.1, -W / 2 + 0.1, 0.0], [12.0, W / 2 - 0.1, DEPTH], 1.1, 0.04, rng)
    eng = frozen_bed(pos, np.ones(len(pos)), [-2, -W / 2 - 2, 0], [L + 2, W / 2 + 2, DEPTH])
    eng.commands(["fix pastex_nve pastex_paste nve"])
    c = _coupler(eng, rectangle_mesh(L, W, 20, 8, origin=(0.0, -W / 2)),
                 {"right": FixedPressure(0.0)}, scheme="implicit", kernel_width=4.0)
    a = c._particles()
    active = np.ones(c.map.n_cells, bool)
    w = c._weights(a["x"], active)
    vs = w.spread(a["volume"])
    held = vs > 0
    phi_cell = vs / c.map.cell_volumes
    g = np.array([0.7, -0.2])
    c._grad_over_phi = np.where(held[:, None], g[None, :] / np.where(held, phi_cell, 1.0)[:, None],
                                0.0)
    c._set_forces(a, w)
    steps = 50
    eng.run(steps)
    v = eng.atoms("id", "v")
    order = np.argsort(v["id"])
    dv = v["v"][order[np.searchsorted(v["id"][order], a["id"])], :2]     # from rest
    measured = w.spread(a["volume"][:, None] * dv)[held] / vs[held, None]
    inverse = c._response_fraction(a, w, vs, active)
    predicted = -(steps * c.dt / c.density) * inverse[held, None] * g[None, :]
    assert np.allclose(measured, predicted, rtol=1e-9, atol=1e-12)
    # the cells past the bed: 1/phi of the cell is far from what the spheres do
    old = 1.0 / phi_cell[held]
    assert (old / inverse[held]).max() > 5.0
    eng.close()
