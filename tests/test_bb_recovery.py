"""Recovery of known Benbow-Bridgwater parameters from synthetic data with 2% scatter."""

import numpy as np
import pytest

from pastex.bb import fit
from pastex.bb import model as bbm
from pastex.bb.fit import _levenberg_marquardt_batch, _Problem
from pastex.bb.synthetic import synthetic_data, synthetic_rows
from pastex.bb.data import from_arrays

UNITS = {"length": "mm", "velocity": "mm/s", "pressure": "MPa"}

#: name -> (geometry, model, true parameters [MPa, mm/s], dies, lengths, velocities, barrel)
CASES = {
    "axisymmetric-6": ("axisymmetric", 6, [0.2, 0.5, 0.6, 0.01, 0.03, 0.8],
                       [2.0], [8.0, 16.0, 32.0], [0.5, 1.0, 2.0, 5.0, 10.0], 20.0),
    "planar-6": ("planar", 6, [0.3, 0.4, 0.5, 0.02, 0.05, 0.7],
                 [1.0], [2.0, 5.0, 10.0], [1.0, 3.0, 10.0, 25.0, 50.0], 10.0),
    "axisymmetric-4": ("axisymmetric", 4, [0.2, 0.05, 1.0, 0.01, 0.004, 1.0],
                       [2.0], [8.0, 16.0, 32.0], [0.5, 1.0, 2.0, 5.0, 10.0], 20.0),
    "planar-4": ("planar", 4, [0.3, 0.02, 1.0, 0.02, 0.003, 1.0],
                 [1.0], [2.0, 5.0, 10.0], [1.0, 3.0, 10.0, 25.0, 50.0], 10.0),
}


def case_data(name, seed):
    geometry, model, true, dies, lengths, velocities, barrel = CASES[name]
    data = synthetic_data(geometry, true, dies, lengths, velocities, barrel, noise=0.02,
                          seed=seed, units=UNITS)
    return data, model, np.array(true)


def coverage(name, replicates, bootstrap, first_seed=1000):
    """Fraction of replicates whose 95% intervals hold the truth, per parameter."""
    hits_cov = np.zeros(6)
    hits_boot = np.zeros(6)
    for k in range(replicates):
        data, model, true = case_data(name, first_seed + k)
        result = fit(data, model=model, bootstrap=bootstrap, seed=k)
        _, _, ci_cov, ci_boot = result.in_input_units()
        hits_cov += (ci_cov[:, 0] <= true) & (true <= ci_cov[:, 1])
        hits_boot += (ci_boot[:, 0] <= true) & (true <= ci_boot[:, 1])
    free = list(bbm.FREE[model])
    return hits_cov[free] / replicates, hits_boot[free] / replicates


@pytest.mark.parametrize("name", sorted(CASES))
def test_fixed_seed_recovery_within_three_standard_errors(name):
    data, model, true = case_data(name, seed=11)
    assert data.rows == 15  # 3 dies x 5 velocities
    result = fit(data, model=model, bootstrap=300, seed=0)
    values, se, ci_cov, ci_boot = result.in_input_units()
    for i in bbm.FREE[model]:
        assert np.isfinite(se[i]) and se[i] > 0
        assert abs(values[i] - true[i]) < 3 * se[i], (bbm.PARAMETER_NAMES[i], values[i], se[i])
    if model == 4:
        assert values[2] == 1.0 and values[5] == 1.0 and se[2] == 0.0
    assert result.r_squared > 0.99
    # the ln-P residual scatter estimates the 2% noise
    assert 0.01 < result.relative_noise < 0.035
    # the two-stage answer is reported and lands near the one-stage one
    ts = result.two_stage
    assert ts["available"]
    for i in bbm.FREE[model]:
        name_i = bbm.PARAMETER_NAMES[i]
        assert abs(ts["parameters"][name_i]["value"] - result.params[i]) < 4 * result.se[i]


@pytest.mark.parametrize("name", ["axisymmetric-6", "planar-4"])
def test_interval_coverage_on_a_few_replicates(name):
    cov, boot = coverage(name, replicates=12, bootstrap=200)
    assert np.all(cov >= 9 / 12), cov
    assert np.all(boot >= 9 / 12), boot


@pytest.mark.validation
@pytest.mark.parametrize("name", sorted(CASES))
def test_interval_coverage_100_replicates(name):
    cov, boot = coverage(name, replicates=100, bootstrap=1000)
    threshold = 0.85 if CASES[name][1] == 6 else 0.90
    print(f"\ncoverage {name}: covariance {np.round(cov, 2).tolist()} "
          f"bootstrap {np.round(boot, 2).tolist()}")
    assert np.all(cov >= threshold), cov
    assert np.all(boot >= threshold), boot


def test_parameters_do_not_depend_on_the_input_units():
    geometry, _, true, dies, lengths, velocities, barrel = CASES["axisymmetric-6"]
    rows = synthetic_rows(geometry, true, dies, lengths, velocities, barrel, seed=3)
    in_mm = from_arrays(geometry, rows["die_size"], rows["die_length"], rows["velocity"],
                        rows["pressure"], rows["barrel_size"], units=UNITS)
    in_si = from_arrays(geometry, rows["die_size"] * 1e-3, rows["die_length"] * 1e-3,
                        rows["velocity"] * 1e-3, rows["pressure"] * 1e6,
                        rows["barrel_size"] * 1e-3)
    a = fit(in_mm, bootstrap=50)
    b = fit(in_si, bootstrap=50)
    np.testing.assert_allclose(a.params, b.params, rtol=1e-6)
    np.testing.assert_allclose(a.se, b.se, rtol=1e-5)
    # SI alpha from the MPa, mm/s truth: alpha_si = alpha 1e6 / 1e-3^m
    assert a.params[1] == pytest.approx(a.in_input_units()[0][1] * 1e6 / 1e-3 ** a.params[2])


def test_ram_velocity_gives_the_same_fit_as_die_velocity():
    geometry, model, true, dies, lengths, velocities, barrel = CASES["planar-4"]
    rows = synthetic_rows(geometry, true, dies, lengths, velocities, barrel, seed=5)
    die = from_arrays(geometry, rows["die_size"], rows["die_length"], rows["velocity"],
                      rows["pressure"], rows["barrel_size"], units=UNITS)
    ram = from_arrays(geometry, rows["die_size"], rows["die_length"],
                      rows["velocity"] * rows["die_size"] / rows["barrel_size"],
                      rows["pressure"], rows["barrel_size"], velocity_kind="ram", units=UNITS)
    np.testing.assert_allclose(fit(ram, model=4, bootstrap=0).params,
                               fit(die, model=4, bootstrap=0).params, rtol=1e-8)


def test_bootstrap_is_seeded():
    data, model, _ = case_data("planar-6", seed=2)
    a = fit(data, model=model, bootstrap=100, seed=4)
    b = fit(data, model=model, bootstrap=100, seed=4)
    c = fit(data, model=model, bootstrap=100, seed=5)
    np.testing.assert_array_equal(a.ci_bootstrap, b.ci_bootstrap)
    assert not np.allclose(a.ci_bootstrap, c.ci_bootstrap)


def test_vectorised_bootstrap_matches_scipy_per_resample():
    data, model, _ = case_data("axisymmetric-6", seed=8)
    p_ref = np.exp(np.mean(np.log(data.pressure)))
    v_ref = np.exp(np.mean(np.log(data.velocity)))
    problem = _Problem(data.velocity / v_ref, data.entry, data.land, data.pressure / p_ref, model)
    theta = problem.solve()
    rng = np.random.default_rng(1)
    counts = rng.multinomial(data.rows, np.full(data.rows, 1 / data.rows), size=40).astype(float)
    counts = counts[problem.valid(counts)][:12]
    batch, converged = _levenberg_marquardt_batch(problem, np.repeat(theta[None], len(counts), 0),
                                                  counts)
    assert converged.all()
    for w, got in zip(counts, batch):
        ref = problem.solve(weights=w)
        cost = lambda th: float(w @ problem.residuals(th) ** 2)  # noqa: E731
        # same minimum: equal cost, parameters to optimiser tolerance
        assert cost(got) == pytest.approx(cost(ref), rel=1e-6, abs=1e-14)
        np.testing.assert_allclose(got, ref, rtol=2e-3, atol=1e-6)


def test_narrow_velocity_range_warns_about_correlation():
    geometry, _, true, dies, lengths, _, barrel = CASES["axisymmetric-6"]
    data = synthetic_data(geometry, true, dies, lengths, [1.0, 1.1, 1.2, 1.3, 1.4], barrel,
                          seed=1, units=UNITS)
    result = fit(data, model=6, bootstrap=0)
    assert any("correlated" in w and "sigma0" in w for w in result.warnings)
    i, j = 0, 1
    assert abs(result.correlation[i, j]) > 0.95


def test_general_geometry_reproduces_the_axisymmetric_fit(tmp_path):
    from pastex.bb import read_csv

    geometry, model, true, dies, lengths, velocities, barrel = CASES["axisymmetric-4"]
    rows = synthetic_rows(geometry, true, [1.5, 2.0], lengths, velocities, barrel, seed=9)
    round_ = tmp_path / "round.csv"
    general = tmp_path / "general.csv"
    table = list(zip(rows["die_size"], rows["die_length"], rows["velocity"], rows["pressure"]))
    round_.write_text("die_diameter [mm],die_length [mm],velocity [mm/s],pressure [MPa]\n"
                      + "".join(f"{d:.17g},{L:.17g},{v:.17g},{p:.17g}\n" for d, L, v, p in table))
    general.write_text("die_area [mm^2],die_perimeter [mm],barrel_area [mm^2],die_length [mm],"
                       "velocity [mm/s],pressure [MPa]\n"
                       + "".join(f"{np.pi * d**2 / 4:.17g},{np.pi * d:.17g},"
                                 f"{np.pi * barrel**2 / 4:.17g},{L:.17g},{v:.17g},{p:.17g}\n"
                                 for d, L, v, p in table))
    a = fit(read_csv(round_, barrel=barrel), model=4, bootstrap=0)
    b = fit(read_csv(general), model=4, bootstrap=0)
    assert b.geometry == "general"
    np.testing.assert_allclose(b.params, a.params, rtol=1e-7)
    # two die sizes: each velocity level has two Bagley lines sharing sigma and tau
    assert len(a.bagley_lines) == 10 and a.two_stage["available"]


def test_without_shared_velocities_only_the_one_stage_fit_is_given():
    geometry, model, true, dies, lengths, _, barrel = CASES["planar-4"]
    parts = [synthetic_rows(geometry, true, dies, [length], np.geomspace(1, 50, 5) * (1 + 0.1 * k),
                            barrel, seed=k) for k, length in enumerate(lengths)]
    rows = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    data = from_arrays(geometry, rows["die_size"], rows["die_length"], rows["velocity"],
                       rows["pressure"], rows["barrel_size"], units=UNITS)
    result = fit(data, model=4, bootstrap=100)
    assert not result.two_stage["available"]
    assert "same velocities" in result.two_stage["reason"]
    assert any(w.startswith("two-stage fit not available") for w in result.warnings)
    values, se, _, _ = result.in_input_units()
    for i in bbm.FREE[4]:
        assert abs(values[i] - true[i]) < 3 * se[i]
