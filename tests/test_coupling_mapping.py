"""Particle -> mesh kernel mapping: conservation, smoothness, bounds."""

import numpy as np
import pytest

from pastex.coupling.mapping import KernelMap, hat_cdf
from pastex.errors import InputError
from pastex.geometries.die import PRESETS, SquareEntryDie
from pastex.geometries.die_mesh import rectangle_mesh


@pytest.fixture(scope="module")
def die():
    g = SquareEntryDie(**PRESETS["small"])
    return g, KernelMap(g.fluid_mesh(1.0), 2.0, depth=g.depth,
                        open_region=lambda x, y: x > g.x_exit)


def test_hat_kernel_integrates_to_one():
    u = np.linspace(-1.5, 1.5, 7)
    assert hat_cdf(-1.0) == 0.0 and hat_cdf(1.0) == 1.0 and hat_cdf(0.0) == 0.5
    assert np.all(np.diff(hat_cdf(u)) >= 0)


def test_solid_volume_kept_at_walls_and_lost_only_through_the_exit(die):
    g, km = die
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(0.5, g.x_exit + 1.5, 20000),
                           rng.uniform(-11.5, 11.5, 20000)])
    pts = pts[g.inside(pts) | (pts[:, 0] > g.x_exit) & (np.abs(pts[:, 1]) < 3.5)]
    share = km.weights(pts).share_in_domain()
    inner = pts[:, 0] < g.x_exit - km.half_width
    # every particle away from the exit keeps its whole volume in the domain
    assert np.allclose(share[inner], 1.0, rtol=0, atol=1e-12)
    # across the exit the share falls smoothly from 1 to 0 (the hat's CDF)
    near = ~inner
    expected = hat_cdf((g.x_exit - pts[near, 0]) / km.half_width)
    assert np.allclose(share[near], expected, atol=1e-12)


def test_weights_are_smooth_across_faces(die):
    _, km = die
    x = np.column_stack([np.linspace(10.0, 12.0, 401), np.full(401, 0.3)])
    w = km.weights(x).matrix.toarray()
    jump = np.abs(np.diff(w, axis=1)).max()
    assert jump < 0.01           # 0.005 d steps: no cell jumps by a bin's worth
    second = np.abs(np.diff(w, 2, axis=1)).max()
    assert second < 1e-4         # C1: first differences change smoothly


def test_dense_packing_never_exceeds_one(die):
    """A hexagonal close-packed layer (phi_area 0.907 per plane) maps below 1."""
    g, km = die
    a = 1.0
    rows = []
    for j, y in enumerate(np.arange(-11.5, 11.6, a * np.sqrt(3) / 2)):
        xs = np.arange(0.5 + 0.5 * (j % 2), g.x_entry - 0.5, a)
        rows.append(np.column_stack([xs, np.full(len(xs), y)]))
    pts = np.concatenate(rows)
    # three layers in depth 3: spheres of d = 1 stacked (simple stacking in z)
    vol = np.full(len(pts), 3 * np.pi / 6)
    phi = km.weights(pts).spread(vol) / km.cell_volumes
    assert phi.max() < 0.75 and phi.max() > 0.5


def test_periodic_wrap_conserves():
    km = KernelMap(rectangle_mesh(10.0, 6.0, 5, 3), 3.0, periodic_x=True)
    pts = np.array([[0.1, 3.0], [9.95, 1.0], [-0.3, 2.0], [10.4, 4.0]])
    w = km.weights(pts)
    assert np.allclose(w.share_in_domain(), 1.0, atol=1e-12)
    # a particle just left of x = 10 puts mass in the first column of cells
    first = km.centers[:, 0] < 2.0
    assert w.matrix.toarray()[first, 1].sum() > 0.1


def test_inactive_cells_hand_their_share_to_active_ones(die):
    g, km = die
    active = km.centers[:, 0] > 5.0
    pts = np.array([[5.4, 0.0], [7.0, 3.0]])
    w = km.weights(pts, active=active)
    assert np.allclose(w.share_in_domain(), 1.0, atol=1e-12)
    assert w.matrix.toarray()[~active].sum() == 0.0


def test_the_wall_scale_cap_keeps_every_sphere_in_front_of_the_ram_whole(die):
    # spheres in front of the ram face (centres up to half a cell inside the
    # inactive cells behind the first active one), also in the barrel's
    # corners with the centre on the side wall: their whole volume is mapped
    g, km = die
    h0 = 0.5 * g.barrel_width
    rng = np.random.default_rng(11)
    for face in rng.uniform(2.0, 20.0, 40):
        active = km.centers[:, 0] > face
        pts = np.column_stack([rng.uniform(face, face + 2.0, 200), rng.uniform(-h0, h0, 200)])
        pts[:40, 1] = np.where(pts[:40, 1] > 0, h0, -h0)
        pts[:20, 0] = face
        for native in (True, False):
            share = km.weights(pts, active=active, native=native).share_in_domain()
            assert np.allclose(share, 1.0, rtol=0, atol=1e-12)


def test_a_sphere_outside_the_die_comes_into_the_mesh_gradually(die):
    # an extruded sphere that wandered back beside the die land's outer wall
    # (centre in the wall region): as it approaches the wall its kernel's tail
    # reaches the die land's cells; its mapped share grows from nothing
    # instead of jumping to the whole sphere the moment the tail touches
    # (the jump made pressure bursts of 1000 in two migration runs)
    g, km = die
    half = 0.5 * g.die_width
    y = np.linspace(half + 1.3, half + 0.5, 161)
    pts = np.column_stack([np.full(len(y), g.x_exit - 3.0), y])
    for native in (True, False):
        w = km.weights(pts, native=native)
        share = w.share_in_domain()
        far = y >= half + km.half_width
        assert np.all(share[far] == 0.0) and np.all(w.unmapped[far])
        assert np.abs(np.diff(share)).max() < 0.05         # 0.005 d steps
        assert np.all(np.diff(share) >= -1e-12) and share[-1] > 0.5


def test_an_open_feed_zone_holds_none_of_its_paste_in_the_domain(die):
    # the force drive's feed: inactive cells behind x = 6 are open, the walls
    # beside them too, so a particle's share in the domain is the hat's CDF
    # across the face wherever it is in y (also against a side wall, whose
    # ghost must not hand a sliver's worth of volume to the first active cell)
    g, km = die
    face = 6.0
    active = km.centers[:, 0] > face
    h0 = 0.5 * g.barrel_width
    y = np.array([0.0, 3.3, h0 - 0.5, -h0 + 0.2, h0 - 0.05])
    for x in np.linspace(face - 1.5, face + 1.5, 31):
        pts = np.column_stack([np.full(len(y), x), y])
        for native in (True, False):
            w = km.weights(pts, active=active, inactive="open", native=native)
            assert np.allclose(w.share_in_domain(), hat_cdf((x - face) / km.half_width),
                               atol=1e-12)
            assert w.matrix.toarray()[~active].sum() == 0.0 and not w.unmapped.any()
    # the die exit stays open and the other walls hold: a particle at the
    # barrel's side wall well in front of the face keeps all its volume
    w = km.weights(np.array([[12.0, h0 - 0.2]]), active=active, inactive="open")
    assert w.share_in_domain()[0] == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ValueError, match="inactive"):
        km.weights(pts, active=active, inactive="ghost")


def test_kernel_narrower_than_particles_is_refused():
    km = KernelMap(rectangle_mesh(10.0, 6.0, 10, 6), 1.0)
    with pytest.raises(InputError, match="kernel_width"):
        km.check_kernel(1.5)


@pytest.mark.parametrize("kind", ["die", "periodic", "wide"])
def test_compiled_kernel_matches_the_numpy_reference(die, kind):
    # the coupler's weights come from kernel_weights_pastex.cpp; the NumPy
    # implementation is the reference: same matrix action to round-off,
    # including particles on nodes, behind the ram, beyond walls and exit
    rng = np.random.default_rng(7)
    if kind == "die":
        g, km = die
        lo = [g.x_entry - 30.0, -0.5 * g.barrel_width - 1]
        hi = [g.x_exit + 2.0, 0.5 * g.barrel_width + 1]
        active = km.centers[:, 0] > g.x_entry - 20.0
    elif kind == "periodic":
        km = KernelMap(rectangle_mesh(8.0, 12.0, 4, 6), 4.0, depth=4.0, periodic_x=True)
        lo, hi, active = [-9.0, -0.5], [17.0, 12.5], km.centers[:, 1] < 9.0
    else:
        km = KernelMap(rectangle_mesh(10.0, 6.0, 10, 6), 5.5, depth=1.0,
                       open_region=lambda x, y: x > 10.0)
        lo, hi, active = [-1.0, -1.0], [13.0, 7.0], None
    x = rng.uniform(lo, hi, (3000, 2))
    x[:100] = np.round(x[:100])                  # on nodes
    a, b = km.weights(x, active), km.weights(x, active, native=False)
    v = rng.uniform(0.5, 1.5, len(x))
    g_cell = rng.normal(size=(km.n_cells, 2))
    assert np.allclose(a.spread(v), b.spread(v), rtol=0, atol=1e-12)
    assert np.allclose(a.gather(g_cell), b.gather(g_cell), rtol=0, atol=1e-12)
    assert np.array_equal(a.unmapped, b.unmapped)
