"""Bad coupling input stops with exit 2, names the key, and writes nothing."""

import pytest

from pastex.cli import main

BASE = """scene = "extrusion"
[die]
preset = "small"
die_width = 12.0
[drive]
kind = "ram"
ram_velocity = 0.05
ram_stroke = 4.0
[coupling]
enabled = true
"""


@pytest.mark.parametrize("extra, key", [
    ("interval = 0\n", "coupling.interval"),
    ("kernel_width = 1.0\n", "coupling.kernel_width"),
    ("cavitation_pressure = 0.5\n", "coupling.cavitation_pressure"),
    ("scheme = 'explicit'\n", "coupling.scheme"),
    ("permeability = 'constant'\n", "coupling.permeability_value"),
    ("cell_size = 7.0\n", "coupling.cell_size"),
    ("permeability_scale = 0.0\n", "coupling.permeability_scale"),
])
def test_bad_coupling_keys(tmp_path, capsys, extra, key):
    case = tmp_path / "bad.toml"
    case.write_text(BASE + extra)
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 2
    assert key in capsys.readouterr().err
    assert not out.exists()


def test_coupling_on_a_scene_without_mesh(tmp_path, capsys):
    case = tmp_path / "rheo.toml"
    case.write_text('scene = "rheometer"\n[coupling]\nenabled = true\n')
    assert main(["run", str(case), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "[coupling]" in err and "no fluid mesh" in err and "extrusion" in err


def test_advise_warns_when_lagged_is_beyond_its_limit(tmp_path, capsys):
    import json as _json
    from pathlib import Path

    from pastex.case import derived_case

    example = Path(__file__).resolve().parent.parent / "examples" / "coupled_small_die.toml"
    for scheme, interval, warned in (("lagged", 20, True), ("lagged", 10, False),
                                     ("implicit", 20, False)):
        case = tmp_path / f"{scheme}{interval}.toml"
        coupling = {"scheme": scheme, "interval": interval}
        case.write_text(derived_case(example, coupling=coupling))
        assert main(["advise", str(case), "--json"]) == 0
        advice = _json.loads(capsys.readouterr().out)
        # measured on this die (benchmarks/RESULTS.md): lagged stable at 10, not at 20
        assert 10 < advice["lagged_interval_limit"] < 20
        assert any("stability limit" in w for w in advice["warnings"]) is warned


def test_advise_recommends_the_unfelt_filter_at_very_small_k(tmp_path, capsys):
    import json as _json
    from pathlib import Path

    from pastex.case import derived_case

    example = Path(__file__).resolve().parent.parent / "examples" / "coupled_small_die.toml"
    for scale, filt, warned in ((0.01, 0, True), (0.01, 1, False), (1.0, 0, False)):
        case = tmp_path / f"k{scale}_{filt}.toml"
        coupling = {"permeability_scale": scale, "unfelt_filter": filt}
        case.write_text(derived_case(example, coupling=coupling))
        assert main(["advise", str(case), "--json"]) == 0
        advice = _json.loads(capsys.readouterr().out)
        # the lagged limit scales with k: ~16 steps at scale 1, ~0.16 at 0.01
        assert any("unfelt_filter = 1" in w for w in advice["warnings"]) is warned, (
            scale, filt, advice)


def test_advise_estimates_the_migration_number(tmp_path, capsys):
    import json as _json
    from pathlib import Path

    from pastex.case import derived_case

    example = Path(__file__).resolve().parent.parent / "examples" / "coupled_small_die.toml"
    pis = {}
    for scale in (1.0, 0.01):
        case = tmp_path / f"k{scale}.toml"
        case.write_text(derived_case(example, coupling={"permeability_scale": scale}))
        assert main(["advise", str(case), "--json"]) == 0
        a = _json.loads(capsys.readouterr().out)
        pis[scale] = a["migration_number_estimate"]
        assert a["migration_number_estimate"] == pytest.approx(
            a["migration_permeability_estimate"] * a["migration_pressure_estimate"]
            / (a["migration_viscosity_estimate"] * a["migration_velocity_estimate"]
               * a["migration_length_estimate"]), rel=1e-12)
    assert pis[0.01] == pytest.approx(0.01 * pis[1.0], rel=1e-12)     # Pi is linear in k


@pytest.mark.parametrize("enabled", [False, True])
def test_advise_recommends_the_model_by_the_migration_number(enabled):
    """Uncoupled below Pi = 1e-3, coupled above 0.1, either between; an
    uncoupled case the liquid would drain through is warned about."""
    from pathlib import Path

    import pastex
    from pastex.case import read_toml
    from pastex.scenes.extrusion import PI_COUPLED, PI_UNCOUPLED

    data = read_toml(Path(__file__).resolve().parent.parent / "examples"
                     / "coupled_small_die.toml")
    data["coupling"]["enabled"] = enabled
    data["coupling"]["permeability_scale"] = 1.0
    pi_1 = pastex.advise(data)["migration_number_estimate"]
    seen = {}
    for target in (0.3 * PI_UNCOUPLED, 0.01, 3.0 * PI_COUPLED):
        data["coupling"]["permeability_scale"] = target / pi_1
        a = pastex.advise(data)
        assert a["migration_number_estimate"] == pytest.approx(target, rel=1e-9)
        seen[target] = a["model_advice"]["recommended"]
        drains = [w for w in a["warnings"] if "the liquid will migrate" in w]
        assert len(drains) == (1 if target > PI_COUPLED and not enabled else 0), a["warnings"]
        assert f"{target:.2g}" in a["model_advice"]["reason"]
    assert list(seen.values()) == ["uncoupled", "either", "coupled"]
