"""The channel scene (seed ch. 5), CI-sized: flow, momentum balance, symmetry, recycling.

Two runs of a 20 d x 12 d x 3 d channel (about 580 spheres, frictionless paste,
lubrication h_min 0.05 d_ij for a cheap time step) at two ram forces, each
~25 s on one core. The full study (seed sizes, >= 3 realisations, several
pressure drops) is ``examples/channel_study.py`` behind the validation marker.
"""

import json
import math

import numpy as np
import pytest

import pastex
from pastex.cli import main
from pastex.scenes.channel import band_width, profile_measures

FORCES = (100.0, 300.0)
#: run length of each force's CI channel [time]
DURATIONS = (250.0, 120.0)


def channel_case(force, duration, seed=1, **sections):
    lines = ['scene = "channel"', f"seed = {seed}",
             "[channel]", "length = 20.0", "height = 12.0", "depth = 3.0",
             "wall_thickness = 2.0", "clearance = 1.5",
             "[contact]", "friction = 0.0",
             "[lubrication]", "h_min = 0.05", "h_max = 0.2",
             "[drive]", f"force = {force}",
             "[run]", f"duration = {duration}", "samples = 40", "compaction_steps = 5000"]
    for name, table in sections.items():
        lines.append(f"[{name}]")
        lines += [f"{k} = {v!r}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("channel")
    out = {}
    for force, duration in zip(FORCES, DURATIONS):
        case = tmp / f"f{force:g}.toml"
        case.write_text(channel_case(force, duration))
        run_dir = tmp / f"f{force:g}"
        assert main(["run", str(case), "--out", str(run_dir), "--quiet"]) == 0
        out[force] = (run_dir, json.loads((run_dir / "summary.json").read_text()))
    return out


def test_flow_is_in_plus_x_and_grows_with_the_force(runs):
    (_, low), (_, high) = runs[FORCES[0]], runs[FORCES[1]]
    for s in (low, high):
        assert s["ram_velocity"] > 3 * s["ram_velocity_stderr"] > 0
        assert s["solid_flow_rate"] > 3 * s["solid_flow_rate_stderr"] > 0
        assert s["centreline_velocity"] > 0
    # frictionless paste in the viscous regime: Q ~ F_app (seed fig. 5.2a);
    # tripling the force must more than double the flow rate
    assert high["solid_flow_rate"] > 2.0 * low["solid_flow_rate"]
    assert high["mass_flow_rate"] == pytest.approx(high["solid_flow_rate"] * high["density"])


def test_ram_force_is_carried_by_the_walls(runs):
    """Steady state: the paste's momentum is constant, so the force on the walls
    balances the applied force (the ram's contact force too: it does not accelerate).

    The tolerance: 3 block standard errors of the window's wall force, at least 5%
    (measured 0.97 +- 0.07 and 1.00 +- 0.02 at F = 100 and 300)."""
    for force in FORCES:
        _, s = runs[force]
        tol = max(0.05, 3 * s["wall_force_stderr"] / force)
        assert s["force_balance"] == pytest.approx(1.0, abs=tol), (force, s["force_balance"])
        assert -s["ram_contact_force"] == pytest.approx(force, rel=0.05)
        assert s["wall_shear_stress"] == pytest.approx(s["wall_shear_stress_expected"],
                                                       abs=tol * s["wall_shear_stress_expected"])


def test_shear_stress_profile_and_axial_stress_gradient_agree(runs):
    """Two local measures of the wall stress in the profile window.

    Across y, sigma_xy(y) from the per-atom stresses is linear, -tau_w y/(W/2);
    along x, the axial stress -sigma_xx falls by 2 tau_w / W per unit length.
    Both are local to the window (the dense paste ahead of the ram), so they
    may exceed the length-averaged tau_w of the wall forces (the loose zone
    behind the ram carries less): measured 0.98 and 1.03 against 0.81 at
    F = 100, 2.67 and 2.93 against 2.46 at F = 300 (pair stresses only)."""
    for force in FORCES:
        _, s = runs[force]
        local = s["wall_shear_stress_from_profile"]
        assert local == pytest.approx(s["wall_shear_stress_from_gradient"], rel=0.2)
        assert 0.9 * s["wall_shear_stress"] < local < 1.5 * s["wall_shear_stress"]


def test_velocity_profile_is_symmetric_with_bands_at_the_walls(runs):
    for force in FORCES:
        run_dir, s = runs[force]
        prof = np.genfromtxt(run_dir / "profiles.csv", delimiter=",", names=True)
        inside = prof["distance_from_wall"] > 0
        u = prof["velocity_x"][inside] / s["centreline_velocity"]
        # slowest next to the walls, fastest in the middle
        assert u[0] < 0.7 and u[-1] < 0.7
        assert np.nanmax(u) < 1.2
        assert s["velocity_asymmetry"] < 0.3
        assert abs(s["band_width_lower"] - s["band_width_upper"]) < 2.0
        assert 0 < s["band_width"] < 0.5 * s["width"]


def test_scaled_profiles_collapse_and_the_band_keeps_its_width(runs):
    """Seed section 5.3.2: u/u_c does not depend on the pressure drop, nor does the
    band width (measured: rms difference 0.039 of u/u_c, bands 2.36 and 2.30 d)."""
    scaled = []
    for force in FORCES:
        run_dir, s = runs[force]
        prof = np.genfromtxt(run_dir / "profiles.csv", delimiter=",", names=True)
        inside = prof["distance_from_wall"] > 0
        scaled.append(prof["velocity_x"][inside] / s["centreline_velocity"])
    assert np.sqrt(np.mean((scaled[0] - scaled[1]) ** 2)) < 0.1
    (_, low), (_, high) = runs[FORCES[0]], runs[FORCES[1]]
    assert high["band_width"] == pytest.approx(low["band_width"], abs=0.5)
    # and the volume fraction is lower next to the walls than at the centre
    for s in (low, high):
        assert s["wall_volume_fraction"] < s["centre_volume_fraction"] - 0.05


def test_paste_is_conserved_and_recycles_past_the_ram(runs):
    for force in FORCES:
        run_dir, s = runs[force]
        assert s["paste_particles_final"] == s["paste_particles_initial"]
        rows = np.genfromtxt(run_dir / "timeseries.csv", delimiter=",", names=True)
        assert np.all(rows["paste_particles"] == s["paste_particles_initial"])
        # the paste passes the ram through the clearance: in the ram's frame
        # the near-wall paste moves back past it
        assert s["recycled_particles"] > 0
        assert s["ram_travel"] > 1.0


def test_plot_draws_the_profiles(runs, tmp_path):
    run_dir, _ = runs[FORCES[1]]
    assert main(["plot", str(run_dir), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "profiles.png").stat().st_size > 1000
    assert (tmp_path / "timeseries.png").stat().st_size > 1000


def test_band_width_of_a_known_profile():
    # u = 1 - exp(-s/2): u reaches 0.9 of its plateau at s = 2 ln 10 = 4.605
    s = np.arange(0.5, 20.0, 0.25)
    u = 1.0 - np.exp(-s / 2.0)
    assert band_width(s, u, 1.0, 0.9) == pytest.approx(2 * math.log(10), abs=0.01)
    assert math.isnan(band_width(s, u, 0.0, 0.9))
    assert math.isnan(band_width(s, 0.5 * u, 1.0, 0.9))


def test_profile_measures_of_a_symmetric_profile():
    y = np.arange(-4.5, 5.0, 1.0)
    dist = 5.0 - np.abs(y)
    u = 1.0 - np.exp(-dist)
    phi = 0.6 - 0.1 * np.exp(-dist)
    m = profile_measures(y, dist, phi, u, 0.9, 1.0)
    assert m["velocity_asymmetry"] == pytest.approx(0.0, abs=1e-12)
    assert m["band_width_lower"] == pytest.approx(m["band_width_upper"])
    assert m["wall_volume_fraction"] < m["centre_volume_fraction"]
    skewed = profile_measures(y, dist, phi, u * (1 + 0.1 * y / 5), 0.9, 1.0)
    assert skewed["velocity_asymmetry"] > 0.05


@pytest.mark.parametrize("table, fragment", [
    ({"channel": {"length": -40.0}}, "channel.length = -40.0 is out of range"),
    ({"channel": {"clearance": 6.0}}, "channel.clearance = 6 is too big"),
    ({"channel": {"height": 10.0, "wall_thickness": 3.0}}, "channel.height = 10"),
    ({"channel": {"profile_window": [0.6, 0.2]}}, "channel.profile_window"),
    ({"drive": {"force": 0.0}}, "drive.force = 0.0 is out of range"),
    ({"paste": {"fill_fraction": 0.63}}, "paste.fill_fraction"),
    ({"channel": {"colour": 1}}, "unknown key channel.colour"),
])
def test_bad_input_is_exit_2_naming_the_key(tmp_path, capsys, no_simulation, table, fragment):
    lines = ['scene = "channel"']
    for name, keys in table.items():
        lines.append(f"[{name}]")
        lines += [f"{k} = {v!r}" for k, v in keys.items()]
    case = tmp_path / "bad.toml"
    case.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 2
    assert fragment in capsys.readouterr().err
    assert not out.exists()


def test_advise_gives_the_cost(capsys):
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "channel.toml"
    assert main(["advise", str(example), "--json"]) == 0
    advice = json.loads(capsys.readouterr().out)
    assert advice["scene"] == "channel"
    assert advice["steps"] > 0 and advice["particles_estimate"] > 1000
    assert advice["pressure_drop"] > 0


def test_every_summary_number_has_a_dimension(runs):
    """With [units] each number is converted or listed as the same in both
    systems (pastex.units): none may be of unknown dimension."""
    from pastex.units import kind_of

    _, s = runs[FORCES[0]]
    unknown = [k for k, v in s.items()
               if not isinstance(v, (str, bool)) and k != "warnings" and kind_of(k) is None]
    assert unknown == []
    assert kind_of("axial_stress_gradient") == "stress_gradient"
    assert kind_of("mass_flow_rate") == "mass_rate"


def test_runs_about_as_long_as_advise_estimates(runs, tmp_path, calibration):
    """advise prices the channel at the compacted paste (the ram packs the 0.55
    fill to about phi_J(0)) and by its moving spheres (the frozen walls' own
    pairs are excluded). The shipped example is held to 30% by
    benchmarks/advise_calibration.py; these short CI channels, whose start-up
    weighs more, to 50% of their wall time. A fresh calibration file: the probe
    runs here, as on a user's first advice."""
    for force, duration in zip(FORCES, DURATIONS):
        case = tmp_path / f"f{force:g}.toml"
        case.write_text(channel_case(force, duration))
        estimate = pastex.advise(case)["estimated_wall_time_s"]
        measured = runs[force][1]["wall_time_s"]
        assert abs(estimate / measured - 1.0) < 0.5, (force, estimate, measured)
