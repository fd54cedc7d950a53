"""A run stopped by SIGTERM ends within seconds, even inside one long LAMMPS
``run``, and leaves no output directory behind (exit 130)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

#: the tree under test (the subprocess imports it, not an installed pastex)
ROOT = Path(__file__).resolve().parents[1]

CASE = """scene = "rheometer"
seed = 3
[particles]
count = 200
volume_fraction = 0.5
[contact]
stiffness = 1.0e4
friction = 0.5
[lubrication]
viscosity = 1.0
h_min = 0.01
[shear]
rate = 0.1
strain = 50.0
samples_per_strain = {samples}
"""

#: the thermo header of the production runs in log.lammps: the particles are stepping
STEPPING = "Step          Time"


def start(tmp_path, samples):
    case = tmp_path / "long.toml"
    case.write_text(CASE.format(samples=samples))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    return subprocess.Popen([sys.executable, "-m", "pastex", "run", str(case), "--out",
                             str(tmp_path / "out")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env)


def wait_for_stepping(proc, tmp_path, timeout=120.0):
    """Wait until the run's log (in its hidden directory) shows production steps."""
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        for hidden in tmp_path.glob(".out.*"):
            log = hidden / "log.lammps"
            if log.is_file() and STEPPING in log.read_text(errors="replace"):
                return
        time.sleep(0.2)
    raise AssertionError(f"the run did not start stepping: {proc.communicate()}")


def terminate(proc, timeout):
    """SIGTERM to ``proc``; its stderr and the seconds it took to exit 130."""
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise AssertionError(f"SIGTERM not acted on within {timeout} s")
    assert proc.returncode == 130, err
    return err, time.monotonic() - t0


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_sigterm_removes_the_half_written_run(tmp_path):
    proc = start(tmp_path, samples=400)
    wait_for_stepping(proc, tmp_path)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml"]


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_sigterm_stops_a_long_lammps_run_within_seconds(tmp_path):
    # one stress sample per unit strain: each LAMMPS run is 1/(rate dt) steps
    proc = start(tmp_path, samples=1)
    wait_for_stepping(proc, tmp_path)
    time.sleep(2.0)
    hidden = next(tmp_path.glob(".out.*"))
    # the LAMMPS run under way: over a million steps, minutes on one core
    runs = [line.split() for line in (hidden / "log.lammps").read_text().splitlines()
            if line.startswith("run ")]
    assert int(runs[-1][1]) > 1_000_000
    err, waited = terminate(proc, 30)
    assert "interrupted" in err
    assert waited < 10.0, f"{waited:.1f} s from SIGTERM to exit"
    # no half-written output: neither the directory nor its hidden twin
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml"]


def test_stop_runs_ends_a_run_from_another_thread():
    import threading

    import numpy as np

    from pastex.engine import engine as engine_module
    from pastex.engine.engine import ParticleEngine, stop_runs
    from pastex.engine.forcefield import ContactModel, LubricationModel
    from pastex.engine.packing import bidisperse_counts, build_packing

    eng = ParticleEngine()
    counts = bidisperse_counts(50, (1.0, 1.4), 0.5, "number")
    build_packing(eng, counts, (1.0, 1.4), 0.4, 1e4, 1.0, np.random.default_rng(1))
    eng.set_force_field(ContactModel(1e4, 0.5, None),
                        LubricationModel(1.0, 0.01, 0.05, "full", "surface"), {1: 1.0, 2: 1.4})
    eng.commands(["timestep 0.001", "fix nve all nve/sphere"])
    first = eng.lmp.extract_global("ntimestep")
    timer = threading.Timer(0.5, stop_runs)
    timer.start()
    t0 = time.monotonic()
    eng.run(100_000_000)        # hours, were it not stopped
    assert time.monotonic() - t0 < 5.0
    stopped = eng.lmp.extract_global("ntimestep")
    assert first < stopped < first + 100_000_000
    eng.run(1000)               # every later run of the engine stops at once
    assert eng.lmp.extract_global("ntimestep") == stopped
    eng.close()
    assert not eng.stop_run() and eng not in engine_module._LIVE


SWEEP = """[sweep]
die_lengths = [4.0]
ram_velocities = [0.001, 0.002]
workers = 1
[case]
scene = "extrusion"
seed = 3
[case.die]
preset = "small"
barrel_length = 30.0
[case.paste]
fill_fraction = 0.58
[case.contact]
stiffness = 1.0e3
friction = 1.0
[case.lubrication]
viscosity = 0.05
h_min = 0.02
h_max = 0.1
[case.drive]
kind = "ram"
ram_stroke = 1.0
[case.run]
compaction_steps = 3000
"""


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_sigterm_stops_a_sweep_without_waiting_for_its_points(tmp_path):
    """SIGTERM to ``pastex sweep`` ends it within seconds, with the running
    point killed (a 1 d stroke at 0.001 d/time: an hour) and the pending one never
    started, no hidden point directory left and no traceback."""
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    proc = subprocess.Popen([sys.executable, "-m", "pastex", "sweep", str(sweep), "--out",
                             str(tmp_path / "out")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env)
    points = tmp_path / "out" / "points"
    deadline = time.time() + 120.0
    while time.time() < deadline and proc.poll() is None and not list(points.glob(".*")):
        time.sleep(0.2)
    assert list(points.glob(".*")), proc.communicate()
    time.sleep(3.0)             # the worker is packing or stepping
    err, waited = terminate(proc, 60)
    assert "interrupted" in err and "Traceback" not in err, err
    assert waited < 20.0, f"{waited:.1f} s from SIGTERM to exit"
    assert list(points.iterdir()) == [], list(points.iterdir())
