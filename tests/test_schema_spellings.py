"""One schema language across scenes: one spelling per concept, the old ones
still read with a deprecation warning, documented ranges that are the refused ones."""

import json
import tomllib
from pathlib import Path

import pytest

import pastex
from pastex.case import deprecations, to_dict
from pastex.cli import main
from pastex.scenes import SCENES, case_files_markdown
from pastex.scenes.rheometer import random_close_packing

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

TINY = {"scene": "rheometer", "paste": {"count": 60, "volume_fraction": 0.4},
        "lubrication": {"h_min": 0.01},
        "shear": {"rate": 0.1, "strain": 0.2, "samples_per_strain": 20},
        "time": {"stokes_max": 0.05}}


def old(**tables):
    """TINY with tables replaced (``None`` drops one)."""
    case = {**TINY, **tables}
    return {k: v for k, v in case.items() if v is not None}


def toml(case: dict) -> str:
    from pastex.case import to_toml

    return to_toml(case)


# -- each deprecated spelling reads as the new one, with its warning ------------------

def test_particles_is_read_as_paste():
    new = pastex.load_case(TINY)
    was = pastex.load_case(old(paste=None, particles=TINY["paste"]))
    assert was == new and was.particles.count == 60
    assert deprecations(new) == []
    (note,) = deprecations(was)
    assert "[particles] is now [paste]" in note and note.startswith("deprecated")
    assert "particles" not in to_dict(was) and to_dict(was)["paste"]["count"] == 60


def test_shear_average_from_is_read_as_run_average_from():
    was = pastex.load_case(old(shear={**TINY["shear"], "average_from": 0.3}))
    assert was.run.average_from == 0.3
    assert was == pastex.load_case(old(run={"average_from": 0.3}))
    assert any("shear.average_from is now run.average_from" in n for n in deprecations(was))
    assert "average_from" not in to_dict(was)["shear"]


@pytest.mark.parametrize("shear, interval, frames", [
    ({"strain": 0.2}, 0.05, 4),
    ({"strain": 0.2}, 0.03, 7),                  # 6.67 frames, rounded
    ({"strain": 0.2}, 5.0, 1),                   # longer than the run: one frame
    ({"protocol": "reversal", "strain_forward": 1.0, "rest_strain": 0.5,
      "strain_reverse": 0.5}, 0.1, 20),          # forward, rest and reverse
    ({"strain": 0.2}, 0.0, 0),
])
def test_dump_interval_is_read_as_dump_frames(shear, interval, frames):
    was = pastex.load_case(old(shear={**TINY["shear"], **shear},
                               output={"dump_interval": interval}))
    assert was.output.dump_frames == frames
    assert any("output.dump_interval is now output.dump_frames" in n
               for n in deprecations(was))


def test_a_run_warns_about_each_deprecated_spelling(tmp_path, capsys):
    case = old(paste=None, particles=TINY["paste"],
               shear={**TINY["shear"], "average_from": 0.3},
               output={"dump_interval": 0.1})
    path = tmp_path / "old.toml"
    path.write_text(toml(case))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    notes = [w for w in summary["warnings"] if w.startswith("deprecated")]
    assert len(notes) == 3 and all(n in err for n in notes)
    for spelling in ("[particles]", "shear.average_from", "output.dump_interval"):
        assert sum(spelling in n for n in notes) == 1, spelling
    stored = json.loads((out / "case.json").read_text())
    assert "particles" not in stored and stored["run"]["average_from"] == 0.3
    assert stored["output"]["dump_frames"] == 2
    # the stored case reads back without a warning, as the case that ran
    assert deprecations(pastex.load_case(stored)) == []
    assert pastex.load_case(stored) == pastex.load_case(case)
    assert (out / "particles_shear.lammpstrj").is_file()


def test_advise_and_a_copied_case_warn_too():
    case = pastex.load_case(old(paste=None, particles=TINY["paste"]))
    assert any("[particles]" in w for w in pastex.advise(case)["warnings"])
    import dataclasses

    copy = dataclasses.replace(case, title="copy")
    assert deprecations(copy) == deprecations(case)
    assert not any("[particles]" in w for w in pastex.advise(TINY)["warnings"])


def test_the_old_example_spelling_reads_as_the_shipped_example():
    text = (EXAMPLES / "rheometer.toml").read_text()
    data = tomllib.loads(text)
    assert "particles" not in data and "average_from" not in data["shear"]
    earlier = {**data, "particles": data["paste"],
               "shear": {**data["shear"], "average_from": data["run"]["average_from"]}}
    del earlier["paste"], earlier["run"]
    assert pastex.load_case(earlier) == pastex.load_case(EXAMPLES / "rheometer.toml")


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("*.toml")))
def test_the_examples_use_no_deprecated_spelling(name):
    data = tomllib.loads((EXAMPLES / name).read_text())
    if "scene" not in data:           # a sweep file: its base case is another file
        pytest.skip("not a case file")
    assert deprecations(pastex.load_case(EXAMPLES / name)) == []


# -- both spellings at once, and refusals by key --------------------------------------

def run_exit(tmp_path, capsys, case) -> tuple[int, str]:
    path = tmp_path / "case.toml"
    path.write_text(toml(case))
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert not (tmp_path / "out").exists()
    return code, capsys.readouterr().err


@pytest.mark.parametrize("case, words", [
    (old(particles=TINY["paste"]), ["[particles]", "[paste]"]),
    (old(shear={**TINY["shear"], "average_from": 0.3}, run={"average_from": 0.2}),
     ["shear.average_from", "run.average_from"]),
    (old(output={"dump_interval": 0.1, "dump_frames": 2}),
     ["output.dump_interval", "output.dump_frames"]),
])
def test_both_spellings_at_once_are_refused(tmp_path, capsys, case, words):
    code, err = run_exit(tmp_path, capsys, case)
    assert code == 2 and all(w in err for w in words), err


@pytest.mark.parametrize("case, key", [
    (old(shear={**TINY["shear"], "average_from": 1.0}), "shear.average_from"),
    (old(output={"dump_interval": -0.1}), "output.dump_interval"),
    (old(output={"dump_interval": "often"}), "output.dump_interval"),
    (old(paste=None, particles={"volume_fraction": 0.7}), "particles.volume_fraction"),
])
def test_a_bad_value_under_an_old_spelling_is_named_as_written(tmp_path, capsys, case, key):
    code, err = run_exit(tmp_path, capsys, case)
    assert code == 2 and key in err, err


@pytest.mark.parametrize("paste, refused", [
    ({"volume_fraction": 0.7}, True),                                   # the case
    ({"volume_fraction": 0.646}, False),                                # default mixture: 0.647
    ({"volume_fraction": 0.647}, True),
    ({"volume_fraction": 0.64, "diameters": [1.0, 1.0]}, True),         # equal spheres: 0.634
    ({"volume_fraction": 0.633, "diameters": [1.0, 1.0]}, False),
    ({"volume_fraction": 0.66, "diameters": [1.0, 2.0]}, False),        # wider: 0.670
    ({"volume_fraction": 0.64, "small_share": 1.0}, True),              # one size only
])
def test_a_rheometer_phi_above_rcp_is_refused(tmp_path, capsys, paste, refused):
    case = old(paste={**TINY["paste"], **paste})
    path = tmp_path / "case.toml"
    path.write_text(toml(case))
    code = main(["advise", str(path)])
    err = capsys.readouterr().err
    if refused:
        assert code == 2 and "paste.volume_fraction" in err and "random close packing" in err
    else:
        assert code == 0, err


@pytest.mark.parametrize("fill, refused", [(0.64, True), (0.66, True), (0.639, False)])
def test_the_die_fill_fraction_range_is_the_refused_one(tmp_path, capsys, fill, refused):
    path = tmp_path / "die.toml"
    path.write_text(toml({"scene": "extrusion", "paste": {"fill_fraction": fill}}))
    code = main(["advise", str(path)])
    err = capsys.readouterr().err
    if refused:
        assert code == 2 and "paste.fill_fraction" in err and "< 0.64" in err, err
    else:
        assert code == 0, err


def test_the_reference_states_the_refused_ranges():
    doc = case_files_markdown()
    assert "| `fill_fraction` | - | `0.5` | (0, 0.64) |" in doc
    assert "| `volume_fraction` | - | `0.55` | (0, phi_rcp) |" in doc
    # every scene names its particles [paste]
    assert "#### `[particles]`" not in doc and doc.count("#### `[paste]`") == len(SCENES)
    assert "`particles` is `paste`" in doc and "`shear.average_from` is `run.average_from`" in doc
    assert "dump_interval` |" not in doc


def test_random_close_packing_of_mixtures():
    assert random_close_packing((1.0, 1.0), 0.5, "volume") == pytest.approx(0.634)
    assert random_close_packing((1.0, 1.4), 1.0, "volume") == pytest.approx(0.634)
    seed = random_close_packing((1.0, 1.4), 0.5, "volume")
    assert seed == pytest.approx(0.6468, abs=2e-4)
    # the same mixture by number: 1:1 by volume is 2.744:1 by number
    assert random_close_packing((1.0, 1.4), 2.744 / 3.744, "number") == pytest.approx(seed)
    wider = [random_close_packing((1.0, r), 0.5, "volume") for r in (1.2, 1.4, 2.0, 3.0)]
    assert wider == sorted(wider) and wider[-1] <= 0.74


@pytest.mark.parametrize("drive, refused", [
    ({"kind": "force", "force": 0.0}, True), ({"kind": "ram", "force": 0.0}, False)])
def test_the_drive_force_range_is_the_refused_one(tmp_path, capsys, drive, refused):
    path = tmp_path / "die.toml"
    path.write_text(toml({"scene": "extrusion", "drive": drive}))
    code = main(["advise", str(path)])
    err = capsys.readouterr().err
    assert (code == 2 and "drive.force" in err) if refused else code == 0, err
    assert "| `force` | force | `1.0` | (0, inf); [0, inf) with the ram drive |" in (
        case_files_markdown())
