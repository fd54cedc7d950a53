"""Regression tests of the uncoupled extrusion baseline on a small die (seed ch. 6).

Small die (W0 = 24 d, barrel 36 d, W = 8 d, L = 8 d, depth 3 d), force drive,
seed Case C physics (mu_p = 0.1, mu_w = 0, eta_f = 0.05; Case D adds
mu_w = 0.1) with the seed's kn = 1e4 (hard: reduced rate <= 3e-4; with
kn = 2e3 the reduced rate reached 8e-4 at the highest drive and the
pressure-velocity slope fell to 0.78) and
h_min = 0.02 d_ij, h_max = 0.1 d_ij to keep a run near a minute or two.

Scatter: at the CI length (8 time units at F = 1) the die velocity averaged
over the second half of a run scatters by 15-20% between runs that should
agree (measured: the eta_f/10 run, whose equations map exactly onto the base
run by a time rescaling, came out 19% slower; kn and 2 kn differed by 16%):
the trajectories are chaotic and the averaging window spans less than one die
transit. So the comparisons with the seed's 15% tolerances are validation
runs (``-m validation``), 8 times longer; CI checks what one short run shows
robustly, determinism and input errors. With
mu_p = 1 (Case A) the paste compacted by the drive jams on this small die
within the CI budget (yield-stress behaviour, as the seed notes for
precompacted pastes), so the CI set uses the low-friction cases the seed also
reports linear. Runs are compared at equivalent times: the run length scales
as eta_f / F, the time a hard viscous paste needs to move the same distance.
Each run is shared by the tests that need it (module-scoped cache).
"""

import json
import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from pastex.cli import main
from pastex.scenes import extrusion, load_case

BASE_DURATION = 8.0   # [time] at F = 1, eta_f = 0.05 (CI runs)
LONG = 8.0            # validation runs are this many times longer


def case_data(force=1.0, viscosity=0.05, stiffness=1.0e4, wall_friction=0.0, seed=2,
              duration=None, intervals=16, long=False):
    if duration is None:
        duration = BASE_DURATION * (viscosity / 0.05) / force * (LONG if long else 1.0)
    if long:
        intervals *= 4
    return {
        "scene": "extrusion", "seed": seed,
        "die": {"preset": "small", "wall_friction": wall_friction},
        "paste": {"fill_fraction": 0.62},
        "contact": {"stiffness": stiffness, "friction": 0.1},
        "lubrication": {"viscosity": viscosity, "h_min": 0.02, "h_max": 0.1},
        "drive": {"kind": "force", "force": force},
        "run": {"duration": duration, "intervals": intervals, "average_from": 0.5,
                "field_frames": 2, "compaction_steps": 8000},
    }


_cache = {}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Run (once per module) or load a named case's summary.

    With ``PASTEX_VALIDATION_OUT`` set, the long runs (names starting with
    ``long``) are kept in ``$PASTEX_VALIDATION_OUT/extrusion_<name>/`` and a
    finished one is loaded instead of rerun (the directory appears only when
    the run has finished), so the validation set resumes and can be split
    over processes (``-k``).
    """
    root = os.environ.get("PASTEX_VALIDATION_OUT")

    def get(name, **kw):
        if name in _cache:
            return _cache[name]
        case = load_case(data=case_data(**kw))[1]
        keep = Path(root) / f"extrusion_{name}" if root and name.startswith("long") else None
        if keep is not None and (keep / "summary.json").exists():
            _cache[name] = json.loads((keep / "summary.json").read_text())
            return _cache[name]
        out = tmp_path_factory.mktemp(name)
        _cache[name] = extrusion.run(case, out, quiet=True)
        if keep is not None and not keep.exists():
            keep.parent.mkdir(parents=True, exist_ok=True)
            part = keep.with_name(keep.name + ".part")
            shutil.copytree(out, part, dirs_exist_ok=True)
            os.replace(part, keep)
        return _cache[name]
    return get


@pytest.mark.validation
def test_pressure_drop_linear_in_die_velocity(runs):
    """Seed fig. 6.13: log-log slope of pressure drop vs die velocity is 1."""
    levels = (0.5, 1.0, 2.0)
    s = [runs(f"longF{f}", force=f, long=True) for f in levels]
    v = np.array([x["die_velocity"] for x in s])
    p = np.array([x["pressure_drop_total"] for x in s])
    assert np.all(v > 0) and np.all(p > 0)
    slope = np.polyfit(np.log(v), np.log(p), 1)[0]
    assert abs(slope - 1.0) <= 0.2, f"slope {slope:.3f} (v = {v}, dP = {p})"
    # the hard-particle, viscous regime the seed requires
    for x in s:
        assert x["reduced_shear_rate"] < 1e-3 and x["stokes_number"] < 0.2


@pytest.mark.validation
def test_mass_conservation_at_steady_state(runs):
    """Seed fig. 6.4b: at steady state the solid volume flux through barrel and
    die is the same, phi_b V_b W0 = phi_d V_d W (10%), and V_die/V_barrel =
    W0/W (10%) where the paste does not dilate (phi_d = phi_b).

    Long (behind ``-m validation``): steady state on this die takes several
    die transits, L / V_die ~ 20 time units each; the CI runs (8 time units)
    are still draining the pre-filled die (flux ratio ~0.75 measured).
    """
    s = runs("longF1.0", force=1.0, long=True)
    assert s["steady"], s["steady_detail"]
    w0w = s["barrel_width"] / s["die_width"]
    flux_ratio = (s["barrel_volume_fraction"] * s["barrel_velocity"] * w0w
                  / (s["die_volume_fraction"] * s["die_velocity"]))
    assert flux_ratio == pytest.approx(1.0, rel=0.10)
    dilation = s["barrel_volume_fraction"] / s["die_volume_fraction"]
    assert s["die_velocity"] / s["barrel_velocity"] == pytest.approx(w0w * dilation, rel=0.10)
    assert s["die_velocity"] / s["barrel_velocity"] == pytest.approx(w0w, rel=0.10)


@pytest.mark.validation
def test_stiffness_independence(runs):
    """Seed cases A and F: kn and 2 kn give the same die velocity (hard particles)."""
    f = runs("longkn2", force=1.0, stiffness=2.0e4, long=True)
    a = runs("longF1.0", force=1.0, long=True)
    assert f["die_velocity"] == pytest.approx(a["die_velocity"], rel=0.15)


@pytest.mark.validation
def test_viscosity_collapse(runs):
    """Seed cases A and E: eta_f / 10 gives 10x the die velocity at the same drive
    (same viscous number); the mass is free, so both runs have the same St and
    reduced rate."""
    e = runs("longeta10", force=1.0, viscosity=0.005, long=True)
    a = runs("longF1.0", force=1.0, long=True)
    assert e["stokes_number"] == pytest.approx(a["stokes_number"], rel=0.3)
    assert e["die_velocity"] == pytest.approx(10 * a["die_velocity"], rel=0.15)


@pytest.mark.validation
def test_entry_drop_dominates_and_wall_friction_raises_barrel_drop(runs):
    """Seed section 6.3.2: the die-entry drop is the largest part; mu_w = 0.1
    raises the barrel drop per unit die velocity over mu_w = 0 (cases A, B)."""
    b = runs("longmuw", force=1.0, wall_friction=0.1, long=True)
    a = runs("longF1.0", force=1.0, long=True)
    assert a["pressure_drop_entry"] > a["pressure_drop_barrel"]
    assert a["pressure_drop_entry"] > a["pressure_drop_die"]
    assert (b["pressure_drop_barrel"] / b["die_velocity"]
            > a["pressure_drop_barrel"] / a["die_velocity"])


def test_short_run_flows_through_the_die(runs):
    """What one CI-length run shows robustly: the paste flows, faster in the
    die than in the barrel (contraction), the pressure falls along the
    extruder with the die entry carrying most of it (seed 6.3.2), in the hard,
    viscous regime, with the stress split into its parts."""
    s = runs("F1.0", force=1.0)
    assert s["die_velocity"] > 0 and s["barrel_velocity"] > 0
    assert s["die_velocity"] > 1.5 * s["barrel_velocity"]
    assert s["pressure_drop_total"] > 0
    assert s["pressure_drop_entry"] > 0.5 * s["pressure_drop_total"]
    assert s["pressure_drop_entry"] > abs(s["pressure_drop_barrel"])
    assert s["pressure_drop_entry"] > abs(s["pressure_drop_die"])
    assert s["reduced_shear_rate"] < 1e-3 and s["stokes_number"] < 0.2
    # hard on the lubrication scale too: overlaps P d^2/kn well below h_min d_ij
    assert s["overlap_over_h_min"] < 0.1
    # the run's warnings are kept in the summary (none for this run)
    assert isinstance(s["warnings"], list) and not any("soft" in w for w in s["warnings"])
    assert s["extrudate_flow_rate"] > 0
    assert s["hydrodynamic_split"] is True


def test_summary_keys_and_outputs(runs, tmp_path):
    s = runs("F1.0", force=1.0)
    for key in ("scene", "drive", "die_velocity", "barrel_velocity", "pressure_drop_total",
                "pressure_drop_barrel", "pressure_drop_entry", "pressure_drop_die",
                "static_zone_cells", "mean_volume_fraction", "extrudate_volume_fraction",
                "steady", "n_particles", "steps", "wall_time_s"):
        assert key in s
    assert 0.3 < s["mean_volume_fraction"] < 0.7
    assert s["hydrodynamic_split"] is True
    # the window's standard errors (8 intervals of 16; tests/test_coupled_die.py checks
    # them against the time series on the ram die): finite, and below the
    # figures' own size on this steady die
    for key in extrusion.WINDOW_STDERR:
        se = s[f"{key}_stderr"]
        assert se is not None and 0.0 < se < abs(s[key]), (key, se, s[key])


def _tiny(tmp_path, name, seed=4, duration=0.4):
    case = tmp_path / f"{name}.toml"
    d = case_data(seed=seed, duration=duration, intervals=4)
    lines = ['scene = "extrusion"', f"seed = {seed}"]
    for sec, vals in d.items():
        if isinstance(vals, dict):
            lines.append(f"[{sec}]")
            for k, v in vals.items():
                lines.append(f"{k} = {json.dumps(v)}")
    case.write_text("\n".join(lines) + "\n")
    return case


def test_determinism_same_case_same_summary(tmp_path):
    case = _tiny(tmp_path, "det")
    outs = []
    for k in range(2):
        out = tmp_path / f"out{k}"
        assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
        s = json.loads((out / "summary.json").read_text())
        s.pop("wall_time_s")
        s.pop("production_wall_time_s")   # timings are the only non-deterministic keys
        outs.append(s)
    assert outs[0] == outs[1]
    assert (tmp_path / "out0" / "fields" / "mean.vtu").exists()
    assert (tmp_path / "out0" / "timeseries.csv").read_text().startswith("time,particles")


@pytest.mark.parametrize("over, key", [
    ({"die": {"die_width": 30.0}}, "die.die_width"),
    ({"die": {"die_length": 0.0}}, "die.die_length"),
    ({"die": {"die_length": -3.0}}, "die.die_length"),
    ({"drive": {"force": -1.0}}, "drive.force"),
    ({"paste": {"fill_fraction": 0.66}}, "paste.fill_fraction"),
    ({"die": {"die_width": 4.0}}, "die.die_width"),
    ({"drive": {"kind": "ram", "ram_stroke": 20.0}}, "drive.ram_stroke"),
])
def test_bad_input_names_key_and_leaves_nothing(tmp_path, capsys, over, key):
    d = case_data()
    for sec, vals in over.items():
        d[sec].update(vals)
    lines = ['scene = "extrusion"']
    for sec, vals in d.items():
        if isinstance(vals, dict):
            lines.append(f"[{sec}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in vals.items()]
    case = tmp_path / "bad.toml"
    case.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 2
    assert key in capsys.readouterr().err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_steady_detector_separates_noise_from_drift():
    """Stationary noisy flow is steady; a drifting flow or particle count is not."""
    rng = np.random.default_rng(3)
    n = 32
    parts = np.full(n, 1800.0) + rng.normal(0.0, 5.0, n)
    # counting noise of ~6 particles leaving per interval: +-40% per interval
    flow = rng.poisson(6.0, n).astype(float)
    steady, detail = extrusion._steady(parts, flow)
    assert steady, detail
    # counting noise on a flow doubling across the window (a drift of ~4
    # standard errors between the halves; drifts within ~2 standard errors
    # of the noise cannot be told from it)
    rising = rng.poisson(np.linspace(20.0, 40.0, n)).astype(float)
    assert not extrusion._steady(parts, rising)[0]
    # a quiet flow that steps up by 15% halfway is a drift, not noise
    step = np.where(np.arange(n) < n // 2, 10.0, 11.5) + rng.normal(0.0, 0.05, n)
    assert not extrusion._steady(parts, step)[0]
    # particle count still falling (the extruder draining): not steady
    draining = np.linspace(1900.0, 1800.0, n)
    assert not extrusion._steady(draining, rng.poisson(6.0, n).astype(float))[0]
    assert not extrusion._steady(parts[:6], flow[:6])[0]


def test_a_run_too_short_to_average_is_flagged(tmp_path, capsys):
    # run.duration = 1e-300 (refused since) ran a few steps and reported steady: true with a
    # negative die velocity; now no paste out of the die in the window marks it
    case = _tiny(tmp_path, "short", duration=1e-3)
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["window_too_short"] is True and s["steady"] is False
    assert s["window_extruded_volume"] < 1.0
    assert any("too short" in w for w in s["warnings"])
    assert "too short" in capsys.readouterr().err


@pytest.mark.parametrize("share, diameters, fraction", [
    (0.5, (1.0, 1.5), 0.62), (0.5, (1.0, 1.4), 0.55), (0.3, (1.0, 2.0), 0.5)])
def test_random_fill_holds_the_composition_asked_for(share, diameters, fraction):
    """Random addition rejects large candidates more often (a larger excluded
    volume): drawn at the asked share, the small die's billet came out 0.73
    small by number for 0.5 asked. The fill (at the shrunk sizes the scenes
    use) must hold the share to 0.02 and the volume to one sphere."""
    from pastex.scenes.extrusion import random_fill

    rng = np.random.default_rng(4)
    shrink = (extrusion._RANDOM_FILL / fraction) ** (1.0 / 3.0)
    d = tuple(shrink * x for x in diameters)
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([30.0, 20.0, 3.0])
    target = shrink ** 3 * fraction
    pos, diam = random_fill(lo, hi, d, share, rng, target, 3.0)
    small = np.isclose(diam, d[0])
    assert abs(small.mean() - share) < 0.02, small.mean()
    volume = (np.pi / 6 * diam ** 3).sum()
    assert abs(volume - target * np.prod(hi - lo)) <= np.pi / 6 * d[1] ** 3


def test_refill_draws_what_the_refills_so_far_lack():
    from pastex.scenes.extrusion import ExtrusionRun

    run = ExtrusionRun.__new__(ExtrusionRun)      # only the attributes the share needs
    run.case = SimpleNamespace(paste=SimpleNamespace(basis="number", small_share=0.5,
                                                     diameters=(1.0, 1.5)))
    run.diam = (1.0, 1.5)
    run.refilled = [0, 0]
    assert run._refill_share(10.0) == pytest.approx(0.5)
    run.refilled = [30, 10]                        # large ones were rejected
    assert run._refill_share(10.0) < 0.5
    run.refilled = [10, 30]
    assert run._refill_share(10.0) > 0.5
    run.refilled = [40, 0]                         # only large ones missing
    assert run._refill_share(1.0) == 0.0


def test_a_refill_overlaps_neither_paste_nor_walls(tmp_path):
    """A refill of an emptied insertion box places every sphere clear of the
    paste, the barrel walls and the back plate: a large sphere centred half a
    small diameter from a wall overlapped its spheres by up to d/4, and the
    spring (kn = 1e4, undamped on walls; up to 0.5 kn (d/4)^2 ~ 300 energy
    units a sphere) kicked the paste at each refill (kinetic energy 10-40
    against ~1 between refills on the small die)."""
    from pastex.scenes.extrusion import ExtrusionRun
    from scipy.spatial import cKDTree

    d = case_data(seed=3, duration=0.4, intervals=4)
    d["run"]["compaction_steps"] = 500
    _, case = load_case(data=d)
    (tmp_path / "out").mkdir()
    run = ExtrusionRun(case, tmp_path / "out", quiet=True)
    run.setup()
    a, _ = run._paste_arrays()
    box = a["x"][:, 0] < run.x_back + case.insertion_length
    ids = " ".join(map(str, a["id"][box].tolist()))
    run.eng.command(f"group emptied id {ids}")
    run.eng.command("delete_atoms group emptied compress no")
    run.eng.command("group emptied delete")
    before = run.eng.atoms("id")["id"]
    n = run._refill()
    assert n > 0.25 * box.sum()           # the box is refilled (8 batches: ~phi 0.2)
    every = run.eng.atoms("id", "x", "radius", "type")
    new = ~np.isin(every["id"], before)
    assert new.sum() == n
    x, r = every["x"], every["radius"]
    # the walls' spheres are the larger images in z: a periodic tree
    span = np.ptp(x[:, :2], axis=0) + 10.0
    p = x - np.array([x[:, 0].min() - 1.0, x[:, 1].min() - 1.0, 0.0])
    p[:, 2] %= run.geom.depth
    tree = cKDTree(p, boxsize=[*span, run.geom.depth])
    pairs = tree.query_pairs(2 * r.max(), output_type="ndarray")
    pairs = pairs[new[pairs[:, 0]] | new[pairs[:, 1]]]
    dx = p[pairs[:, 0]] - p[pairs[:, 1]]
    dx[:, 2] -= run.geom.depth * np.round(dx[:, 2] / run.geom.depth)
    gap = np.linalg.norm(dx, axis=1) - r[pairs[:, 0]] - r[pairs[:, 1]]
    walls = (every["type"][pairs[:, 0]] > 2) | (every["type"][pairs[:, 1]] > 2)
    assert walls.any()                    # the test looks where it matters
    assert gap.min() >= 0.0, (gap.min(), gap[walls].min())


def test_the_box_is_refilled_at_the_refill_period():
    """Each snapshot's steps run in pieces of about drive.refill_period (the
    seed refills every step; once an interval left a void the new spheres
    fell into); the pieces add up to the snapshot, the ram drive runs whole."""
    d = case_data()
    _, case = load_case(data=d)
    dt, sub = 1.0e-4, 10000                            # a snapshot of 1 time unit
    default = extrusion.refill_chunks(case, sub, dt)
    assert sum(default) == sub and max(default) - min(default) <= 1
    period = 0.02 / extrusion.characteristic_rate(case)
    assert len(default) == max(1, round(sub * dt / period))
    d["drive"]["refill_period"] = 0.25
    _, case = load_case(data=d)
    assert extrusion.refill_chunks(case, sub, dt) == [2500] * 4
    d["drive"]["refill_period"] = 5.0                  # longer than a snapshot: one
    _, case = load_case(data=d)
    assert extrusion.refill_chunks(case, sub, dt) == [sub]
    d["drive"] = {"kind": "ram", "ram_velocity": 0.01}
    _, case = load_case(data=d)
    assert extrusion.refill_chunks(case, sub, dt) == [sub]


def test_the_insertion_box_keeps_its_paste_while_the_billet_compacts(tmp_path):
    """A loose billet (phi_0 0.5, below jamming) compacts under the drive
    and empties the back of the insertion box; refilled every
    drive.refill_period the box holds its paste, and the drive (F x spheres
    in the box) with it. Refilled once per interval it fell to 0.54 of its
    first count within 2 time units (148, 103, 86, 85) and each refill
    dropped a loose layer into free flight; now 0.89 (157, 140, 139, 140)."""
    import csv

    d = case_data(seed=2, duration=2.0, intervals=4)
    d["die"]["depth"] = 3.0
    d["paste"]["fill_fraction"] = 0.5
    d["run"].update(compaction_steps=2000, field_frames=0)
    case = tmp_path / "box.toml"
    case.write_text("\n".join(
        [f"scene = {json.dumps(d['scene'])}", f"seed = {d['seed']}"]
        + [line for sec, vals in d.items() if isinstance(vals, dict)
           for line in [f"[{sec}]"] + [f"{k} = {json.dumps(v)}" for k, v in vals.items()]]))
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    rows = list(csv.DictReader(open(out / "timeseries.csv")))
    drive = np.array([float(r["drive_force"]) for r in rows])
    assert sum(int(r["inserted"]) for r in rows) > 100           # the billet compacted
    assert drive.min() > 0.8 * drive[0], drive
    # the box's fill is reported, and its shortfall said: over these first 2
    # time units the compacting billet outruns the refill (0.41 -> 0.31 by
    # volume; 0.43 -> 0.37 with drive.refill_period = 0.02)
    held = np.array([float(r["insertion_box_volume_fraction"]) for r in rows])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["insertion_box_volume_fraction"] == pytest.approx(held[2:].mean())
    assert 0.2 < held.min() < 0.45
    assert any("insertion box held" in w for w in summary["warnings"])
