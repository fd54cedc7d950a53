"""The averaging window's statistics shared by the scenes (pastex/scenes/common.py).

Synthetic series: no simulation runs here.
"""

import math

import numpy as np
import pytest

from pastex.scenes import extrusion, rheometer
from pastex.scenes.common import drift_against_noise, half_drift, window_stderr

#: the window of examples/rheometer.toml before it was lengthened (1000
#: particles, phi = 0.55, strain 0.15-0.3): the start-up transient, not a
#: steady state (issue 13, item 1)
EXAMPLE_SHEAR_STRESS = [1.65, 1.863, 2.084, 2.352, 2.672, 3.13, 3.57, 4.046, 4.658, 5.252,
                        6.011, 6.771, 7.641, 8.817, 11.066, 11.812]
EXAMPLE_PRESSURE = [1.801, 2.063, 2.333, 2.686, 3.093, 3.635, 4.23, 5.001, 6.042, 7.121, 8.439,
                    9.704, 10.936, 12.661, 16.338, 17.638]


def correlated_noise(rng, n, mean, relative, correlation):
    """A stationary AR(1) series: ``relative`` scatter about ``mean``, lag-1 correlation."""
    x = np.empty(n)
    x[0] = rng.normal()
    for i in range(1, n):
        x[i] = correlation * x[i - 1] + math.sqrt(1 - correlation**2) * rng.normal()
    return mean * (1.0 + relative * x)


def test_half_drift_is_the_extrusion_test():
    """The extrusion's steady test reads the shared function."""
    assert extrusion.half_drift is half_drift
    change, stderr = half_drift(np.r_[np.full(8, 1.0), np.full(8, 3.0)])
    assert change == 2.0 and stderr == 0.0


def test_drift_against_noise_passes_stationary_noise():
    """Stationary noise of 32 samples is steady in about 93% of draws (400 draws:
    standard error 0.013): independent samples scattering by 30%, or correlated
    ones (lag-1 correlation 0.5) by 10%. (Correlation beyond the 2-sample blocks
    shrinks the standard error: 30% correlated noise passes 83% of the time,
    docs/rheometer.md.)"""
    rng = np.random.default_rng(11)
    for relative, correlation in ((0.3, 0.0), (0.1, 0.5)):
        passed = [drift_against_noise(correlated_noise(rng, 32, 5.0, relative, correlation))[0]
                  for _ in range(400)]
        assert np.mean(passed) >= 0.88, (relative, correlation)
    # a quiet series is steady on the fixed bound alone
    steady, change, stderr = drift_against_noise(correlated_noise(rng, 32, 5.0, 0.01, 0.5))
    assert steady and abs(change) < 0.01 and stderr < 0.01


def test_drift_against_noise_flags_drift():
    rng = np.random.default_rng(12)
    # a quiet series that steps up by 15% halfway
    step = np.where(np.arange(32) < 16, 10.0, 11.5) + rng.normal(0.0, 0.05, 32)
    steady, change, _ = drift_against_noise(step)
    assert not steady and change == pytest.approx(0.15 / 1.075, abs=0.01)
    # a noisy series doubling across the window (about 5 standard errors of drift)
    rising = correlated_noise(rng, 32, 1.0, 0.15, 0.5) * np.linspace(1.0, 2.0, 32)
    assert not drift_against_noise(rising)[0]
    # falling counts as much as rising
    assert not drift_against_noise(step[::-1])[0]
    # too few samples for a standard error: not steady
    steady, _, stderr = drift_against_noise(step[:7])
    assert not steady and math.isnan(stderr)


def test_rheometer_steadiness_flags_the_old_example_window():
    steady, detail = rheometer.steadiness(EXAMPLE_SHEAR_STRESS, EXAMPLE_PRESSURE)
    assert not steady
    # the second half's mean is about twice the first's
    assert "shear stress +0.9" in detail and "pressure +1.1" in detail


def test_rheometer_steadiness_needs_both_stresses_and_enough_samples():
    rng = np.random.default_rng(13)
    tau = correlated_noise(rng, 40, 3.0, 0.05, 0.5)
    pressure = correlated_noise(rng, 40, 6.0, 0.05, 0.5)
    assert rheometer.steadiness(tau, pressure)[0]
    # the shear stress steady but the pressure still building up
    assert not rheometer.steadiness(tau, pressure * np.linspace(1.0, 1.5, 40))[0]
    assert not rheometer.steadiness(tau * np.linspace(1.0, 1.5, 40), pressure)[0]
    need = rheometer.WINDOW_SAMPLES
    assert need == 16
    assert rheometer.steadiness(tau[:need], pressure[:need])[0]
    steady, detail = rheometer.steadiness(tau[:need - 1], pressure[:need - 1])
    assert not steady and detail == "window too short (15 samples, need 16)"


def test_window_stderr_is_the_scatter_of_pairs():
    """The window's standard error: consecutive pairs averaged, their scatter over
    sqrt(pairs); an odd count puts three in the first block; too short: nan."""
    x = [0.05, 0.06, 0.10, 0.08, 0.07, 0.11, 0.07, 0.06]
    pairs = np.array([0.055, 0.09, 0.09, 0.065])
    assert window_stderr(x) == pytest.approx(pairs.std(ddof=1) / 2.0, rel=1e-12)
    odd = x + [0.09]
    blocks = np.array([np.mean(odd[:3]), np.mean(odd[3:5]), np.mean(odd[5:7]), np.mean(odd[7:])])
    assert window_stderr(odd) == pytest.approx(blocks.std(ddof=1) / 2.0, rel=1e-12)
    assert math.isnan(window_stderr(x[:3])) and math.isnan(window_stderr(None))
    assert math.isnan(window_stderr(x[:5] + [math.nan]))
    # against the true scatter of the mean of 16 AR(1) intervals: right for
    # independent intervals; at lag-1 correlation 0.5 (the coupled model-choice
    # runs' drifting pressure drop) ~30% low, single intervals ~40% low
    rng = np.random.default_rng(3)

    def ratio(correlation, estimate):
        means = [np.mean(correlated_noise(rng, 16, 1.0, 0.2, correlation)) for _ in range(3000)]
        ses = [estimate(correlated_noise(rng, 16, 1.0, 0.2, correlation)) for _ in range(3000)]
        return np.sqrt(np.mean(np.square(ses))) / np.std(means)

    def single(x):
        return np.std(x, ddof=1) / math.sqrt(len(x))

    assert 0.93 < ratio(0.0, window_stderr) < 1.07
    pairs, singles = ratio(0.5, window_stderr), ratio(0.5, single)
    assert 0.62 < pairs < 0.8 and singles < pairs - 0.08
