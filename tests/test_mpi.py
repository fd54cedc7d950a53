"""``mpirun -np 2 python -m pastex run``: the scenes on two MPI ranks.

LAMMPS splits the particles between the ranks; the Python side is replicated
(:mod:`pastex.parallel`). What must hold:

* a smooth (lubrication-dominated) shear flow follows the one-rank
  trajectory to round-off: the two runs' stresses agree to 1e-4 after
  thousands of steps (only the order of floating-point sums differs);
* the coupled die (LAMMPS + the Darcy solve + the drag handed back by ID)
  conserves the fluid to round-off on two ranks and gives the one-rank ram
  force and outflow to 1% (a granular packing amplifies round-off, so the
  runs drift apart slowly; 1% is ten times their difference);
* the column and channel scenes run and keep their balances;
* rank 0 alone writes the run's files, and the others leave no scratch;
* a two-rank run killed inside a checkpoint write resumes on two ranks from
  the checkpoint before, with the rows written before it unchanged;
* commands other than ``run`` refuse several ranks with exit 2 and one
  message.
"""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

RHEOMETER = """scene = "rheometer"
seed = 7
[paste]
diameters = [1.0, 1.4]
basis = "volume"
small_share = 0.5
volume_fraction = 0.5
count = 300
[contact]
stiffness = 2.0e7
friction = 1.0
[lubrication]
viscosity = 1.0
model = "full"
h_min = 0.001
h_max = 0.05
[shear]
rate = 0.1
strain = 0.15
samples_per_strain = 100
[run]
average_from = 0.0
[time]
stokes_max = 0.1
"""


def _env(tmp_path):
    """The pastex under test first on the path; scratch under ``tmp_path``."""
    scratch = tmp_path / "scratch"
    scratch.mkdir(exist_ok=True)
    return {**os.environ, "TMPDIR": str(scratch), "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}


def _pastex_run(run_python, tmp_path, case: Path, name: str, nprocs: int) -> dict:
    out = tmp_path / name
    run_python(["-m", "pastex", "run", case, "--out", out, "--quiet"], nprocs,
               timeout=600, env=_env(tmp_path))
    return json.loads((out / "summary.json").read_text())


def _files(directory: Path) -> list[str]:
    return sorted(str(p.relative_to(directory)) for p in directory.rglob("*"))


def _relative(a, b):
    return abs(a - b) / max(abs(a), abs(b))


@pytest.mark.parametrize("squeeze, critical_load", [("explicit", 0.0), ("implicit", 0.0),
                                                    ("explicit", 0.5)])
def test_shear_flow_on_two_ranks_follows_the_one_rank_run(run_python, tmp_path, squeeze,
                                                          critical_load):
    """Also with the squeeze implicit: its solve's pairs across the ranks'
    boundary, and its dot products, are exchanged (fix nve/implicit/pastex);
    and with critical-load friction, whose contact history is gathered where
    the lists are rebuilt (pair contact/clm/pastex)."""
    case = tmp_path / "shear.toml"
    case.write_text(RHEOMETER.replace('model = "full"', f'model = "full"\nsqueeze = "{squeeze}"')
                    .replace("friction = 1.0", f"friction = 1.0\ncritical_load = {critical_load}"))
    one = _pastex_run(run_python, tmp_path, case, "one", 1)
    two = _pastex_run(run_python, tmp_path, case, "two", 2)
    assert two["steps"] == one["steps"] > 10000
    keys = ["relative_viscosity", "particle_pressure", "contact_shear_stress"]
    if critical_load:
        keys.append("frictional_contact_share")
        assert 0.1 < one["frictional_contact_share"] < 0.99
    for key in keys:
        assert _relative(two[key], one[key]) < 1e-4, (key, one[key], two[key])
    # rank 0 wrote the same files; rank 1 wrote nothing there and left no scratch
    assert _files(tmp_path / "two") == _files(tmp_path / "one")
    assert list((tmp_path / "scratch").iterdir()) == []


def test_coupled_die_on_two_ranks_conserves_the_fluid(run_python, tmp_path):
    case = ROOT / "examples" / "coupled_small_die.toml"
    one = _pastex_run(run_python, tmp_path, case, "one", 1)
    two = _pastex_run(run_python, tmp_path, case, "two", 2)
    assert two["steps"] == one["steps"]
    assert two["coupling_steps"] == one["coupling_steps"] > 100
    assert two["fluid_balance_error_max_relative"] < 1e-12
    fluid = two["fluid_initial"]
    assert abs(two["fluid_remaining"] + two["fluid_out_total"] - fluid) < 1e-9 * fluid
    assert abs(two["solid_remaining"] + two["solid_out_total"] - two["solid_initial"]) \
        < 1e-9 * two["solid_initial"]
    for key in ("ram_force", "ram_force_pore", "fluid_out_total", "solid_out_total"):
        assert _relative(two[key], one[key]) < 1e-2, (key, one[key], two[key])
    assert abs(two["extrudate_volume_fraction_outlet"]
               - one["extrudate_volume_fraction_outlet"]) < 1e-3
    assert _files(tmp_path / "two") == _files(tmp_path / "one")
    assert list((tmp_path / "scratch").iterdir()) == []


def test_column_and_channel_on_two_ranks(run_python, tmp_path):
    sys.path.insert(0, str(ROOT))
    from tests.column_cases import column_case

    column = tmp_path / "column.toml"
    column.write_text(column_case(8, 4, 16, 3.0, 20, True, modulus=50.0))
    col = _pastex_run(run_python, tmp_path, column, "column", 2)
    assert col["fluid_balance_error_max_relative"] < 1e-12
    assert col["final_settlement"] > 0.0
    channel = tmp_path / "channel.toml"
    text = (ROOT / "examples" / "channel.toml").read_text()
    for old, new in (("duration = 600.0", "duration = 20.0"), ("samples = 60", "samples = 4"),
                     ("length = 60.0", "length = 30.0"), ("height = 20.0", "height = 12.0"),
                     ("depth = 5.0", "depth = 3.0")):
        assert old in text
        text = text.replace(old, new)
    channel.write_text(text)
    ch = _pastex_run(run_python, tmp_path, channel, "channel", 2)
    assert ch["paste_particles_final"] == ch["paste_particles_initial"]
    # the wall holds the ram's push (one-rank run of this case: 0.987)
    assert abs(ch["force_balance"] - 1.0) < 0.1
    assert list((tmp_path / "scratch").iterdir()) == []


@pytest.mark.parametrize("argv, says", [
    (["bb", "fit", "{tmp}/nothing.csv"],
     "pastex bb: error: only pastex run runs on several MPI ranks (this was launched on 2)"),
    (["plot", "{tmp}/out"],
     "pastex plot: error: only pastex run runs on several MPI ranks (this was launched on 2)"),
])
def test_what_cannot_run_on_two_ranks_says_so_once(run_python, tmp_path, argv, says):
    (tmp_path / "case.toml").write_text(RHEOMETER)
    argv = [a.format(tmp=tmp_path) for a in argv]
    proc = run_python(["-m", "pastex", *argv], 2, timeout=120, returncode=2, env=_env(tmp_path))
    assert proc.stderr.count(says) == 1, proc.stderr
    assert not (tmp_path / "out").exists()


def test_a_two_rank_run_killed_in_a_checkpoint_write_resumes_on_two_ranks(run_python,
                                                                          tmp_path):
    sys.path.insert(0, str(ROOT))
    from pastex.checkpoint import DIE_ENV, PREFIX, Checkpoints, store_path
    from tests.test_checkpoint import write_case

    case = write_case(tmp_path / "die.toml", every=2)
    reference = _pastex_run(run_python, tmp_path, case, "reference", 2)
    out = tmp_path / "killed"
    mpirun = Path(sys.prefix) / "bin" / "mpirun"
    cmd = [str(mpirun), "-np", "2", sys.executable, "-m", "pastex", "run", str(case),
           "--out", str(out), "--quiet"]
    # killed inside its second checkpoint write: the first stays the latest
    killed = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                            env={**_env(tmp_path), DIE_ENV: "2"})
    assert killed.returncode != 0
    assert not (out / "summary.json").exists()
    store = store_path(out)
    kept = [p for p in store.iterdir() if p.name.startswith(PREFIX)]
    assert len(kept) == 1, list(store.iterdir())
    step = Checkpoints.step_of(kept[0])
    assert 0 < step < reference["steps"]
    resumed = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=300,
                             env=_env(tmp_path))
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["checkpoints"]["resumed_from_step"] == step
    assert summary["steps"] == reference["steps"]
    assert not store.exists()       # finished: its checkpoints are gone

    def rows(path):
        with open(path) as fh:
            return [{k: v for k, v in r.items() if not k.endswith("_time_s")}
                    for r in csv.DictReader(fh)]

    before, after = rows(tmp_path / "reference" / "timeseries.csv"), rows(out / "timeseries.csv")
    assert len(after) == len(before) == 8
    # the two intervals before the checkpoint: the same run on the same two ranks
    assert after[:2] == before[:2]
    assert [r["time"] for r in after] == [r["time"] for r in before]


def test_scratch_of_a_dead_rank_is_removed_by_the_next_run(tmp_path):
    """MPI_Abort or SIGKILL leaves a rank's scratch behind; the next run's ranks
    remove the directories whose process is gone, and nothing else."""
    from pastex.api import remove_stale_scratch

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f"pastex-rank1-pid{dead.pid}-abcd"
    (stale / "run").mkdir(parents=True)
    (stale / "run" / "log.lammps").write_text("x")
    alive = tmp_path / f"pastex-rank1-pid{os.getpid()}-efgh"
    alive.mkdir()
    other = tmp_path / "pastex-rank1-unrelated"
    other.mkdir()
    assert remove_stale_scratch(tmp_path) == [stale]
    assert not stale.exists() and alive.exists() and other.exists()
