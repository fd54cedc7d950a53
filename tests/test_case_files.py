"""Case files are validated once, at the edge, with messages naming the key."""

import pytest

from pastex.cli import main
from pastex.errors import InputError
from pastex.scenes import case_files_markdown, load_case
from pastex.scenes.rheometer import RheometerCase
from pathlib import Path


def rheo(**sections):
    data = {"scene": "rheometer"}
    data.update(sections)
    return data


@pytest.mark.parametrize("data, fragment", [
    (rheo(particles={"colour": 1}), "unknown key particles.colour"),
    (rheo(bogus=1), "unknown key 'bogus'"),
    (rheo(lubrication={"viscosity": -1.0}), "lubrication.viscosity = -1.0 is out of range"),
    (rheo(lubrication={"viscosity": "thick"}), "lubrication.viscosity must be a number"),
    (rheo(particles={"volume_fraction": 0.8}), "particles.volume_fraction = 0.8 is out of range"),
    (rheo(particles={"volume_fraction": 0.0}), "particles.volume_fraction = 0.0 is out of range"),
    (rheo(lubrication={"h_min": 0.05, "h_max": 0.05}), "lubrication.h_min = 0.05 must be smaller"),
    (rheo(lubrication={"model": "lammps_poly", "velocity": "centre"}), "lubrication.velocity"),
    (rheo(lubrication={"velocity": "center"}), "lubrication.velocity"),
    (rheo(particles={"count": 10.5}), "particles.count must be an integer"),
    (rheo(particles={"diameters": [1.4, 1.0]}), "particles.diameters must list the small"),
    (rheo(particles={"diameters": [1.0]}), "particles.diameters must have 2 entries"),
    (rheo(lubrication={"model": "exact"}), "lubrication.model = 'exact' is not one of"),
    (rheo(shear={"protocol": "oscillatory"}), "shear.protocol = 'oscillatory'"),
    (rheo(time={"dt": 0.0}), "time.dt = 0.0 is out of range"),
    ({"scene": "kiln"}, "scene = 'kiln' is not known"),
    ({}, "missing key 'scene'"),
])
def test_bad_case_names_the_key(data, fragment):
    with pytest.raises(InputError) as err:
        load_case(data=data)
    assert fragment in str(err.value)


def test_defaults_fill_in():
    _, case = load_case(data=rheo(particles={"count": 300}))
    assert isinstance(case, RheometerCase)
    assert case.particles.count == 300
    assert case.particles.diameters == (1.0, 1.4)
    assert case.lubrication.h_min == 1e-3 and case.lubrication.h_max == 0.05


def test_cli_bad_input_exit_2_and_nothing_written(tmp_path, capsys):
    case = tmp_path / "bad.toml"
    case.write_text('scene = "rheometer"\n[lubrication]\nviscosity = -2.0\n')
    out = tmp_path / "out"
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 2
    assert "lubrication.viscosity" in capsys.readouterr().err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.toml"]


def test_cli_unparsable_and_missing_file(tmp_path, capsys):
    bad = tmp_path / "broken.toml"
    bad.write_text("scene = \n")
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "not found" in capsys.readouterr().err


def test_dt_above_stability_limit_refused():
    mod, case = load_case(data=rheo(time={"dt": 1.0}))
    with pytest.raises(InputError) as err:
        mod.advise(case)
    assert "time.dt = 1 exceeds the stability limit" in str(err.value)


def test_case_reference_is_current():
    doc = Path(__file__).resolve().parents[1] / "docs" / "case-files.md"
    assert doc.read_text() == case_files_markdown(), (
        "docs/case-files.md is stale: run python -m pastex.scenes > docs/case-files.md")


def test_merged_tables_merges_sections_and_leaves_its_input_alone():
    from pastex.case import merged_tables
    from pastex.errors import InputError

    base = {"scene": "extrusion", "seed": 1, "paste": {"fill_fraction": 0.6, "basis": "volume"}}
    out = merged_tables(base, {"paste": {"fill_fraction": 0.55}, "seed": 3,
                               "coupling": {"enabled": True}})
    assert out == {"scene": "extrusion", "seed": 3, "coupling": {"enabled": True},
                   "paste": {"fill_fraction": 0.55, "basis": "volume"}}
    assert base["paste"]["fill_fraction"] == 0.6 and "coupling" not in base
    with pytest.raises(InputError, match="seed is a table here but a value"):
        merged_tables(base, {"seed": {"x": 1}})
