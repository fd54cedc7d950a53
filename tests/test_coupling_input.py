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
