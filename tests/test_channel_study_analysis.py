"""The channel study's analysis (examples/channel_study.py) on records of known answer.

The validation study (tests/validation/test_channel_study.py) judges the
seed's chapter-5 statements by :func:`analyse`; here each of its figures is
checked on synthetic profiles and summaries whose collapse, flow exponent and
band-width slope are known exactly, so a wrong analysis cannot pass the study.
"""

import numpy as np
import pytest

from tests.validation.examples import load_example

study = load_example("channel_study")

HALF = 6.5                                   # wall faces at y = +-6.5 d
Y = np.arange(-7.5, 7.6, 1.0)                # slab centres, two inside the walls


def _record(force, seed, shape, q, band, phi_wall=0.60, phi_centre=0.64, steady=True):
    distance = HALF - np.abs(Y)
    inside = distance > 0
    u_c = 0.01 * force
    velocity = np.where(inside, u_c * shape(np.clip(distance, 0.0, None)), np.nan)
    phi = np.where(inside, np.interp(distance, [0.5, HALF], [phi_wall, phi_centre]), 0.05)
    summary = {"pressure_drop": force / 52.0, "solid_flow_rate": q, "band_width": band,
               "wall_volume_fraction": phi_wall, "centre_volume_fraction": phi_centre,
               "centreline_velocity": u_c, "force_balance": 1.0, "volume_fraction": 0.62,
               "steady": steady, "steady_detail": "" if steady else "drift 3 SE",
               "width": 2 * HALF}
    return {"force": force, "seed": seed, "summary": summary, "distance": distance, "y": Y,
            "velocity": velocity, "phi": phi, "wall_time_s": 10.0}


def _plug(distance):
    return np.minimum(distance / 3.0, 1.0)


def _parabola(distance):
    return 1.0 - ((HALF - distance) / HALF) ** 2


def _records(shapes=None, exponent=1.0, band=lambda dp, seed: 3.0, **kw):
    shapes = shapes or {}
    out = []
    for force in study.FORCES:
        for seed in study.SEEDS:
            dp = force / 52.0
            out.append(_record(force, seed, shapes.get(force, _plug),
                               q=0.4 * dp ** exponent * (1 + 0.01 * (seed - 2)),
                               band=band(dp, seed), **kw))
    return out


def test_profiles_of_one_shape_collapse_exactly_and_of_two_shapes_do_not():
    assert study.analyse(_records())["profile_collapse_rms"] == pytest.approx(0.0, abs=1e-12)
    mixed = study.analyse(_records(shapes={600.0: _parabola}))["profile_collapse_rms"]
    assert mixed > 0.05


def test_flow_exponent_is_the_power_of_the_pressure_drop():
    for n in (1.0, 1.5, 0.5):
        assert study.analyse(_records(exponent=n))["flow_exponent"] == pytest.approx(n, rel=1e-9)


def test_band_width_slope_and_change_over_the_range():
    out = study.analyse(_records(band=lambda dp, seed: 2.0 + 0.1 * dp))
    assert out["band_width_slope"] == pytest.approx(0.1, rel=1e-9)
    span = (max(study.FORCES) - min(study.FORCES)) / 52.0
    assert out["band_width_change"] == pytest.approx(0.1 * span, rel=1e-9)
    # a constant band with seed scatter: no change beyond its error
    flat = study.analyse(_records(band=lambda dp, seed: 3.0 + 0.2 * (seed - 2)))
    assert abs(flat["band_width_change"]) < 1e-9 < flat["band_width_change_stderr"]


def test_wall_phi_and_unsteady_runs_are_reported():
    out = study.analyse(_records())
    assert out["phi_lower_at_walls"] and out["unsteady_runs"] == []
    recs = _records()
    recs[4] = _record(300.0, 2, _plug, q=1.0, band=3.0, phi_wall=0.66, steady=False)
    out = study.analyse(recs)
    assert not out["phi_lower_at_walls"]
    assert out["unsteady_runs"] == ["F300 seed 2: drift 3 SE"]


def test_figure_and_report(tmp_path):
    recs = _records(exponent=1.2)
    out = study.analyse(recs)
    path = study.plot_study(recs, out, tmp_path / "study.png")
    assert path.stat().st_size > 20_000
    text = study.report(out)
    assert "n = 1.200" in text and "unsteady runs: none" in text
