"""Bad case files and output directories (issue 13): each class is an exit 2 naming the key
or the option, never a traceback, never anything half-written.

No simulation starts here: every scene's ``run`` is replaced by one that fails the test, so a
case that passes validation stops there (``pastex advise`` goes as far as a valid case can).
The property-based sweep over the same classes is ``tests/test_bad_input_fuzz.py``.
"""

import json
import os
import signal
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from pastex.cli import main
from pastex.errors import InputError
from pastex.output import RunDirectory
from pastex.scenes import limits

TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))

RHEO = 'scene = "rheometer"\n[particles]\ncount = 60\n'
DIE = 'scene = "extrusion"\n'
COLUMN = 'scene = "column"\n'


def cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    return code, out.out, out.err


# -- case files ------------------------------------------------------------------------------

BIG_INT = "9" * 400
DEEP = "[" * 5000 + "]" * 5000

CASE_CLASSES = [
    # (id, case file text or bytes, fragments the message must hold)
    ("non-UTF-8 bytes", RHEO.encode() + b'title = "caf\xe9"\n', ["not UTF-8", "line 4"]),
    ("int too large for a float", RHEO + f"[lubrication]\nviscosity = {BIG_INT}\n",
     ["lubrication.viscosity", "too large"]),
    ("int beyond 64 bits for an integer key", RHEO.replace("60", BIG_INT),
     ["particles.count", "64-bit"]),
    ("deep nesting in an unknown key", RHEO + f"nest = {DEEP}\n", ["nested too deeply"]),
    ("deep nesting under a known key", RHEO + "[shear]\nstrain = " + "[" * 300 + "]" * 300 + "\n",
     ["shear.strain must be a number"]),
    ("viscosity near the float minimum", RHEO + "[lubrication]\nviscosity = 1e-308\n",
     ["lubrication.viscosity = 1e-308", "1e-100"]),
    ("viscosity near the float maximum", RHEO + "[lubrication]\nviscosity = 1e308\n",
     ["lubrication.viscosity = 1e+308", "1e+100"]),
    ("h_min subnormal", RHEO + "[lubrication]\nh_min = 5e-324\n", ["lubrication.h_min"]),
    ("h_min tiny, die", DIE + "[lubrication]\nh_min = 1e-308\n", ["lubrication.h_min"]),
    ("stiffness tiny", RHEO + "[contact]\nstiffness = 1e-308\n", ["contact.stiffness"]),
    ("column density tiny", COLUMN + "[paste]\ndensity = 1e-308\n", ["paste.density"]),
    ("force drive tiny", DIE + "[drive]\nforce = 1e-308\n", ["drive.force"]),
    ("time step not representable",
     RHEO + "diameters = [1e-100, 1e-100]\n[lubrication]\nviscosity = 1e100\n"
     "[shear]\nrate = 1e-100\n",
     ["time step cannot be computed", "lubrication.viscosity = 1e+100"]),
    ("two billion particles", RHEO.replace("60", "2000000000"),
     ["particles.count", f"{limits.MAX_PARTICLES:,}"]),
    ("a die 1e25 deep", DIE + "[die]\ndepth = 1e25\n", ["die.depth", "particles"]),
    ("a wide column", COLUMN + "[column]\nwidth = 1e9\n", ["column.width", "particles"]),
    ("rheometer run beyond the step counter", RHEO + "[shear]\nstrain = 1e90\n",
     ["shear.strain", "2,147,483,647"]),
    ("die run beyond the step counter", DIE + "[run]\nduration = 1e50\n",
     ["run.duration", "2,147,483,647"]),
    ("compaction beyond the step counter", DIE + "[run]\ncompaction_steps = 3000000000\n",
     ["run.compaction_steps", "2,147,483,647"]),
    ("column jam beyond the step counter", COLUMN + "[run]\njam_steps = 3000000000\n",
     ["run.jam_steps"]),
    ("die snapshots beyond the step counter",
     DIE + "[run]\nintervals = 1000000\nsamples_per_interval = 10000\n",
     ["run.intervals = 1,000,000", "run.samples_per_interval = 10,000"]),
    ("a billion die intervals", DIE + "[run]\nintervals = 100000000\n",
     ["run.intervals", f"{limits.MAX_ROWS:,}"]),
    ("a billion rheometer samples",
     RHEO + "[shear]\nstrain = 100.0\nsamples_per_strain = 1000000000\n",
     ["shear.samples_per_strain = 1,000,000,000", "time-series rows"]),
    ("a billion column samples", COLUMN + "[run]\nsamples = 1000000000\n", ["run.samples"]),
    ("h_max = 1 d_ij (the pair style refuses it)", RHEO + "[lubrication]\nh_max = 1.0\n",
     ["lubrication.h_max = 1", "below 1"]),
    ("a pressure mesh of billions of cells",
     DIE + "[coupling]\nenabled = true\ncell_size = 0.0005\n",
     ["coupling.cell_size", "pressure cells"]),
]


@pytest.mark.parametrize("text, fragments", [c[1:] for c in CASE_CLASSES],
                         ids=[c[0] for c in CASE_CLASSES])
@pytest.mark.parametrize("command", ["advise", "run"])
def test_bad_case_exit_2_naming_the_key(tmp_path, capsys, no_simulation, command, text,
                                        fragments):
    case = tmp_path / "case.toml"
    case.write_bytes(text if isinstance(text, bytes) else text.encode())
    extra = ["--out", tmp_path / "out", "--quiet"] if command == "run" else ["--json"]
    code, out, err = cli(capsys, command, case, *extra)
    assert code == 2, err
    assert err.startswith(f"pastex {command}: error: ")
    for fragment in fragments:
        assert fragment in err
    assert len(err) < 2000                      # a nested value is not printed in full
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.toml"]


def test_limits_leave_the_examples_alone(capsys):
    """The largest shipped case (the seed die, 150 days) is far inside every limit."""
    code, out, _ = cli(capsys, "advise", TESTS.parent / "examples" / "seed_die.toml", "--json")
    advice = json.loads(out)
    assert code == 0 and advice["steps"] < limits.MAX_STEPS / 5
    assert advice["particles_estimate"] < limits.MAX_PARTICLES / 100


def test_column_advice_counts_its_particles():
    from pastex.api import advise

    advice = advise({"scene": "column"})
    assert isinstance(advice["particles_estimate"], int) and advice["particles_estimate"] > 100


# -- output directories ---------------------------------------------------------------------

@pytest.mark.parametrize("where", ["file/sub/out", "file/out"])
def test_out_under_a_regular_file(tmp_path, capsys, no_simulation, where):
    case = tmp_path / "case.toml"
    case.write_text(RHEO)
    (tmp_path / "file").write_text("not a directory")
    code, _, err = cli(capsys, "run", case, "--out", tmp_path / where, "--quiet")
    assert code == 2 and "--out" in err and "is a file, not a directory" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.toml", "file"]


def test_out_in_an_unwritable_place(tmp_path, capsys, no_simulation):
    case = tmp_path / "case.toml"
    case.write_text(RHEO)
    # /proc refuses new directories even to root
    code, _, err = cli(capsys, "run", case, "--out", "/proc/pastex-test/out", "--quiet")
    assert code == 2 and "--out '/proc/pastex-test/out'" in err and "cannot create" in err


def test_overwrite_keeps_the_directory_mode(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "old.txt").write_text("old")
    target.chmod(0o755)
    with RunDirectory(target, overwrite=True) as tmp:
        (tmp / "new.txt").write_text("new")
    assert stat.S_IMODE(target.stat().st_mode) == 0o755
    assert [p.name for p in target.iterdir()] == ["new.txt"]


def test_new_directory_gets_the_umask_mode(tmp_path):
    old = os.umask(0o022)
    try:
        with RunDirectory(tmp_path / "fresh") as tmp:
            (tmp / "a.txt").write_text("a")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "fresh").stat().st_mode) == 0o755
    assert [p.name for p in (tmp_path / "fresh").iterdir()] == ["a.txt"]


KILLED_RUN = """
import os, signal, sys
from pastex.output import RunDirectory
with RunDirectory(sys.argv[1]) as tmp:
    (tmp / "half.txt").write_text("half")
    os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_a_killed_runs_hidden_directory_is_cleaned_up(tmp_path):
    target = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", KILLED_RUN, str(target)], check=False)
    assert proc.returncode == -signal.SIGKILL
    left = [p for p in tmp_path.iterdir() if p.name.startswith(".out.")]
    assert len(left) == 1 and (left[0] / "half.txt").exists()
    # someone else's hidden directory of the same pattern (a bb fit's) is not ours to remove
    foreign = tmp_path / ".out.tmp-foreign"
    foreign.mkdir()
    with RunDirectory(target) as tmp:
        (tmp / "whole.txt").write_text("whole")
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.tmp-foreign", "out"]
    assert [p.name for p in target.iterdir()] == ["whole.txt"]


def test_a_live_runs_hidden_directory_is_left_alone(tmp_path):
    target = tmp_path / "out"
    with RunDirectory(target) as first:
        with pytest.raises(InputError, match="under way"):
            with RunDirectory(target):
                pass
        assert first.exists()
        (first / "a.txt").write_text("a")
    assert [p.name for p in target.iterdir()] == ["a.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


@pytest.mark.parametrize("where", ["file/sub", "/proc/pastex-test/plots"])
def test_plot_out_under_a_file_or_unwritable(tmp_path, capsys, where):
    run = tmp_path / "run"
    run.mkdir()
    (run / "summary.json").write_text('{"scene": "column"}\n')   # plots nothing before --out
    (tmp_path / "file").write_text("not a directory")
    out = where if where.startswith("/") else tmp_path / where
    code, _, err = cli(capsys, "plot", run, "--out", out)
    assert code == 2 and "--out" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "run"]


def test_sweep_out_under_a_file(tmp_path, capsys, no_simulation):
    from test_sweep import write_sweep

    sweep = write_sweep(tmp_path / "sweep.toml")
    (tmp_path / "file").write_text("not a directory")
    code, _, err = cli(capsys, "sweep", sweep, "--out", tmp_path / "file" / "out", "--quiet")
    assert code == 2 and f"{str(tmp_path / 'file')!r} is a file, not a directory" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "sweep.toml"]


def test_pressure_cell_limit_counts_the_die_mesh_exactly(monkeypatch):
    """The die's pressure-cell limit is checked on the mesh's own count (each
    segment ceil(length / h) cells), not an area over h^2: the limit set at the
    small die's count passes it, one below refuses it with that count."""
    from pastex.scenes import load_case
    from pastex.scenes.extrusion import pressure_cell_count

    mod, case = load_case("examples/coupled_small_die.toml")
    cells = pressure_cell_count(case)
    mesh = case.die.geometry().fluid_mesh(case.coupling.resolved_cell_size(case.die.cell_size))
    assert cells == sum(len(b.data) for b in mesh.cells if b.type == "quad")
    monkeypatch.setattr(limits, "MAX_PRESSURE_CELLS", cells)
    limits.preflight(mod, case)
    monkeypatch.setattr(limits, "MAX_PRESSURE_CELLS", cells - 1)
    with pytest.raises(InputError, match=f"gives {cells:,} pressure cells"):
        limits.preflight(mod, case)
