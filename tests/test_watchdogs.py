"""Watchdogs (issue 12, item 3): a run that goes wrong stops with exit 3 and says
what happened, at which step and time, and the likely fix.

Each watchdog is provoked on purpose on a tiny case (a huge time step, a huge
drive, an injected NaN, a diverging pressure solve, a particle pushed through
a wall); the checks themselves are tested on synthetic arrays.
"""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pastex.cli import main
from pastex.errors import LammpsUnstable, PressureDiverged
from pastex.output import FAILED
from pastex.watchdog import (OVERLAP_BOUND, STEP_TRAVEL_BOUND, Box, Watchdog, WatchdogTripped,
                             max_overlap)
from tests.die_cases import TINY_DIE

#: the tree under test (the subprocess imports it, not an installed pastex)
ROOT = Path(__file__).resolve().parents[1]

#: the short shear of tests/test_timestep.py
RHEOMETER = """scene = "rheometer"
seed = 5
[paste]
count = 150
volume_fraction = 0.55
[lubrication]
h_min = 1e-3
[shear]
strain = 0.02
samples_per_strain = 200
[time]
stokes_max = 0.05
"""

#: a die of ~200 paste particles, force drive, run for a short time (seconds);
#: run.duration scales as 1/F: the time the paste needs to move as far
DIE = TINY_DIE + """[run]
duration = {duration}
intervals = 4
samples_per_interval = 2
field_frames = 0
compaction_steps = 200
"""


def die(force=1.0, duration=None):
    """The tiny die's case at drive.force = ``force`` [force] (run.duration 0.8/F [time])."""
    return DIE.format(force=force, duration=0.8 / force if duration is None else duration)


#: a coupled column of a few dozen particles
COLUMN = """scene = "column"
seed = 1
[column]
width = 4.0
depth = 2.0
height = 8.0
damping_time = 0.02
[run]
duration = 0.2
samples = 4
jam_steps = 3000
settle_steps = 0
[coupling]
enabled = {coupled}
interval = 5
"""


def _run(tmp_path, text, capsys, name="case"):
    """``pastex run`` in this process: (exit code, stderr, out dir)."""
    case = tmp_path / f"{name}.toml"
    case.write_text(text)
    out = tmp_path / "out"
    code = main(["run", str(case), "--out", str(out), "--quiet"])
    return code, capsys.readouterr().err, out


def _assert_failed_run(out, kind, *words):
    """The failed run's directory holds the log, case and a failed.txt naming ``kind``."""
    assert sorted(p.name for p in out.iterdir()) == ["case.json", FAILED, "log.lammps"]
    text = (out / FAILED).read_text()
    assert f"watchdog ({kind})" in text
    assert re.search(r"at step \d+ \(t = [0-9.e+-]+\)", text), text
    for w in words:
        assert w in text, (w, text)


# -- the checks on synthetic arrays --------------------------------------------------


def _state(n=8, seed=0, spacing=2.0):
    rng = np.random.default_rng(seed)
    x = np.column_stack([np.arange(n) * spacing, np.zeros(n), np.zeros(n)]) + 0.5
    return {"x": x, "v": rng.normal(0.0, 0.1, (n, 3)), "omega": np.zeros((n, 3)),
            "radius": np.full(n, 0.5), "mass": np.full(n, 0.5), "ids": np.arange(1, n + 1),
            "moving": np.ones(n, bool),
            "box": Box(np.zeros(3), np.array([n * spacing, 4.0, 4.0]),
                       periodic=np.array([False, True, True]))}


def _dog(**kw):
    return Watchdog("test", kw.pop("dt", 1e-3), 1.0, kw.pop("speed", 1.0), **kw)


def test_a_healthy_state_passes_and_is_recorded():
    dog = _dog()
    h = dog.check(10, 0.01, **_state())
    assert h.healthy and h.max_overlap == 0.0
    assert dog.healthy_at(10) and not dog.healthy_at(5)
    assert dog.last_healthy is h


def test_non_finite_position_is_named_with_step_time_and_fix():
    s = _state()
    s["x"][3, 1] = np.nan
    dog = _dog()
    with pytest.raises(WatchdogTripped) as info:
        dog.check(120, 0.25, **s)
    e = info.value
    assert (e.kind, e.step, e.time) == ("non_finite", 120, 0.25)
    assert "position" in str(e) and "atom 4" in str(e) and "time.dt" in str(e)
    assert "step 120" in str(e) and "t = 0.25" in str(e)
    assert not dog.healthy_at(120)


def test_a_particle_too_fast_for_its_contacts_is_runaway():
    s = _state()
    s["v"][2] = [0.06 / 1e-3, 0.0, 0.0]          # 0.06 d per step
    with pytest.raises(WatchdogTripped, match="moves 0.06 mean diameters per step") as info:
        _dog(speed=1e3).check(5, 0.005, **s)
    assert info.value.kind == "kinetic" and "time.dt" in info.value.fix
    s["v"][2] = [0.5 * STEP_TRAVEL_BOUND / 1e-3, 0.0, 0.0]
    _dog(speed=1e3).check(5, 0.005, **s)


def test_kinetic_energy_far_above_the_drive_scale_is_runaway():
    s = _state()
    s["v"][:] = 1.0                               # |v| = sqrt(3) for every particle
    _dog(speed=1.0).check(1, 0.001, **s)          # 3x the scale m v_s^2/2: healthy
    with pytest.raises(WatchdogTripped, match="mean kinetic energy per particle") as info:
        _dog(speed=1e-3).check(1, 0.001, **s)     # 3e6 x the scale
    assert info.value.kind == "kinetic"


def test_overlap_beyond_the_bound_names_the_pair_and_the_fix():
    s = _state(spacing=1.0)
    s["x"][4, 0] -= 0.08                          # atoms 4, 5 overlap by 0.08 d
    assert _dog().check(7, 0.007, **s).max_overlap == pytest.approx(0.08)    # default bound
    dog = _dog(overlap_bound=0.05, fixes={"overlap": "lower drive.ram_velocity"})
    with pytest.raises(WatchdogTripped) as info:
        dog.check(7, 0.007, **s)
    e = str(info.value)
    assert "atoms 4 and 5" in e and "0.08 mean diameters" in e
    assert "drive.ram_velocity" in e and "watchdog.max_overlap" in e
    s["x"][4, 0] -= OVERLAP_BOUND
    with pytest.raises(WatchdogTripped, match="bound 0.25 = watchdog.max_overlap"):
        _dog().check(8, 0.008, **s)


def test_overlap_of_two_wall_spheres_is_not_counted():
    s = _state(spacing=1.0)
    s["x"][4, 0] -= 0.3
    s["moving"][3:5] = False
    assert _dog().check(1, 0.0, **s).max_overlap == 0.0


def test_overlap_across_periodic_and_tilted_faces():
    # two spheres of radius 0.5 across the periodic x faces, 0.9 apart
    x = np.array([[0.2, 2.0, 2.0], [9.3, 2.0, 2.0]])
    r = np.full(2, 0.5)
    box = Box(np.zeros(3), np.full(3, 10.0), periodic=np.ones(3, bool))
    assert max_overlap(x, r, box)[0] == pytest.approx(0.1)
    # the same pair in a box not periodic in x: no contact
    box = Box(np.zeros(3), np.full(3, 10.0), periodic=np.array([False, True, True]))
    assert max_overlap(x, r, box)[0] == 0.0
    # a Lees-Edwards box tilted by xy = 3: the image of a sphere at the top
    # face, 0.9 above one at the bottom, sits shifted by the tilt in x
    box = Box(np.zeros(3), np.full(3, 10.0), tilt=np.array([3.0, 0.0, 0.0]),
              periodic=np.ones(3, bool))
    x = np.array([[5.0, 0.2, 5.0], [8.0, 9.3, 5.0]])
    assert max_overlap(x, r, box)[0] == pytest.approx(0.1)
    x[1, 0] = 5.0               # without the tilt shift they would touch; with it, far apart
    assert max_overlap(x, r, box)[0] == 0.0
    # the corner: images shifted along two directions at once
    box = Box(np.zeros(3), np.full(3, 10.0), periodic=np.ones(3, bool))
    x = np.array([[0.1, 0.1, 5.0], [9.6, 9.6, 5.0]])
    assert max_overlap(x, r, box)[0] == pytest.approx(1.0 - np.hypot(0.5, 0.5))


def test_particles_outside_their_walls_are_lost():
    def escaped(x, previous):
        return {"base": x[:, 1] < -1.0, "was_inside": (previous[:, 0] < 5) & (x[:, 0] > 5)}

    s = _state()
    dog = _dog(escaped=escaped)
    dog.check(1, 0.0, **s)
    s["x"][2, 1] = -3.0
    with pytest.raises(WatchdogTripped, match=r"1 particle\(s\) through the base \(atom 3"):
        dog.check(2, 0.1, **s)
    # the history-based wall: a particle that crossed x = 5 since the last check
    s = _state()
    dog = _dog(escaped=escaped)
    dog.check(1, 0.0, **s)
    s["x"][1, 0] = 5.5
    with pytest.raises(WatchdogTripped, match="through the was_inside"):
        dog.check(2, 0.1, **s)


def test_the_guard_translates_lammps_and_pressure_failures():
    dog = _dog(fixes={"pressure": "shorten coupling.interval"})
    with pytest.raises(WatchdogTripped,
                       match=r"particles lost at step 40 .*Lost atoms: original 9") as info:
        with dog.guard(40, 0.04):
            raise LammpsUnstable("x", "Lost atoms: original 9 current 8", kind="lost")
    assert info.value.kind == "lost"
    with pytest.raises(WatchdogTripped, match=r"pore-pressure solve diverged at step 7") as info:
        with dog.guard(7, 0.007):
            raise PressureDiverged("Darcy CG did not converge")
    assert "coupling.interval" in str(info.value) and "Darcy CG" in str(info.value)


# -- provoked in real runs ------------------------------------------------------------------


def test_a_healthy_short_run_passes_every_check(tmp_path, capsys, monkeypatch):
    import pastex.watchdog as wd

    made = []
    init = wd.Watchdog.__init__

    def keep(self, *a, **k):
        init(self, *a, **k)
        made.append(self)

    monkeypatch.setattr(wd.Watchdog, "__init__", keep)
    code, err, out = _run(tmp_path, die(), capsys)
    assert code == 0, err
    (dog,) = made
    assert len(dog.history) == 4 and all(h.healthy for h in dog.history)
    assert dog.healthy_at(dog.history[-1].step)
    assert max(h.max_overlap for h in dog.history) < 0.02      # measured: 0.001


def test_huge_time_step_stops_with_exit_3(tmp_path, capsys, monkeypatch):
    """256 times the lubrication bound (as tests/test_timestep.py): the run blows up."""
    import pastex.engine.timestep as ts

    orig = ts.lubrication_time_step
    monkeypatch.setattr(ts, "lubrication_time_step", lambda *a, **k: 256.0 * orig(*a, **k))
    code, err, out = _run(tmp_path, RHEOMETER, capsys)
    assert code == 3, err
    assert "watchdog" in err and "time.dt" in err
    text = (out / FAILED).read_text()
    kind = re.search(r"watchdog \((\w+)\)", text).group(1)
    # it blows up within tens of steps: LAMMPS loses atoms before a sample ends
    assert kind in ("non_finite", "kinetic", "overlap", "unstable", "lost")
    _assert_failed_run(out, kind, "rheometer", "Likely fix: lower time.dt")


def test_injected_nan_stops_with_exit_3(tmp_path, capsys, monkeypatch):
    """One velocity set to NaN in LAMMPS's memory after the second sample's check:
    the next sample's check (or LAMMPS itself) stops the run."""
    import pastex.watchdog as wd

    check = wd.Watchdog.check_engine
    steps = []

    def then_poison(self, step, time, x_of=None):
        health = check(self, step, time, x_of)
        steps.append(step)
        if len(steps) == 2:
            self.engine.lmp.numpy.extract_atom("v")[5, 1] = np.nan
        return health

    monkeypatch.setattr(wd.Watchdog, "check_engine", then_poison)
    code, err, out = _run(tmp_path, RHEOMETER, capsys)
    assert code == 3, err
    _assert_failed_run(out, "non_finite", "non-finite", "time.dt", "rheometer")
    step = int(re.search(r"at step (\d+)", (out / FAILED).read_text()).group(1))
    assert steps[1] < step <= steps[1] + (steps[1] - steps[0])


def test_diverging_pressure_solve_stops_with_exit_3(tmp_path, capsys, monkeypatch):
    from pastex.solvers.darcy import DarcySolver

    solve = DarcySolver._solve_linear
    calls = []

    def diverging(self, matrix, rhs):
        calls.append(1)
        p = solve(self, matrix, rhs)
        return p if len(calls) < 20 else np.full_like(p, np.inf)

    monkeypatch.setattr(DarcySolver, "_solve_linear", diverging)
    code, err, out = _run(tmp_path, COLUMN.format(coupled="true"), capsys)
    assert code == 3, err
    _assert_failed_run(out, "pressure", "non-finite pressures", "coupling.interval", "column")
    step = int(re.search(r"at step (\d+)", (out / FAILED).read_text()).group(1))
    assert step > 0 and step % 5 == 0      # a coupling step (interval 5)


def test_a_particle_through_the_base_is_lost(tmp_path, capsys, monkeypatch):
    from pastex.scenes import column

    advance = []
    init = column.ColumnSimulation._watchdog

    def pushed(self):
        dog = init(self)
        check = dog.check_engine

        def check_engine(step, time, x_of=None):
            advance.append(step)
            if len(advance) == 2:       # one paste particle below the base spheres
                a = self.eng.atoms("type")
                k = int(np.flatnonzero(np.isin(a["type"], column._PASTE))[0])
                self.eng.lmp.numpy.extract_atom("x")[k, 1] = -1.5
            return check(step, time, x_of)

        dog.check_engine = check_engine
        return dog

    monkeypatch.setattr(column.ColumnSimulation, "_watchdog", pushed)
    code, err, out = _run(tmp_path, COLUMN.format(coupled="false"), capsys)
    assert code == 3, err
    _assert_failed_run(out, "lost", "through the base", "column.load")


def test_lammps_losing_atoms_is_reported_as_lost(tmp_path, capsys, monkeypatch):
    """An atom past the column's fixed y boundary: LAMMPS's "Lost atoms", translated."""
    from pastex.scenes import column

    init = column.ColumnSimulation._watchdog

    def thrown(self):
        a = self.eng.atoms("type")
        k = int(np.flatnonzero(np.isin(a["type"], column._PASTE))[0])
        self.eng.lmp.numpy.extract_atom("x")[k, 1] = -50.0
        return init(self)

    monkeypatch.setattr(column.ColumnSimulation, "_watchdog", thrown)
    code, err, out = _run(tmp_path, COLUMN.format(coupled="false"), capsys)
    assert code == 3, err
    _assert_failed_run(out, "lost", "LAMMPS stopped the run as unstable (Lost atoms: original")


def test_huge_drive_stops_the_cli_with_exit_3(tmp_path):
    """Through ``python -m pastex run`` in a subprocess: a body force 1e4 times the
    demo's presses the paste in the insertion box into overlaps of ~0.29 mean
    diameters within a thousandth of a time unit."""
    case = tmp_path / "hard.toml"
    case.write_text(die(force=1.0e4, duration=8e-4))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    proc = subprocess.run([sys.executable, "-m", "pastex", "run", str(case), "--out",
                           str(tmp_path / "out"), "--quiet"], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=300)
    assert proc.returncode == 3, proc.stderr
    assert "pastex run: error: watchdog (overlap)" in proc.stderr
    assert "Likely fix: lower drive.force" in proc.stderr
    _assert_failed_run(tmp_path / "out", "overlap", "mean diameters", "watchdog.max_overlap",
                       "contact.stiffness")
    assert json.loads((tmp_path / "out" / "case.json").read_text())["drive"]["force"] == 1.0e4


# -- across processes (sweeps and studies run points in worker processes) -------------------


def test_every_run_failure_survives_a_pickle_round_trip():
    """A worker hands its run's failure to the parent by pickle: one that cannot be
    rebuilt there broke the whole process pool (every other run of a study was
    reported "terminated abruptly"), as WatchdogTripped did before it had
    ``__reduce__``."""
    import pickle

    from pastex.errors import InputError, RunFailed

    errors = [WatchdogTripped("kinetic", 707200, 1358.71, "the mean kinetic energy is high",
                              "lower drive.ram_velocity", scene="die"),
              LammpsUnstable("lost atoms", lammps_message="Lost atoms: 3", kind="lost"),
              PressureDiverged("the pressure solve diverged"), RunFailed("why"),
              InputError("die.width: must be > 0")]
    for err in errors:
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err)
        assert vars(back) == vars(err)


def test_a_study_reports_a_tripped_run_and_finishes_the_others(tmp_path):
    """Through the study's process pool (:func:`pastex.study.run_missing`, as
    the migration study and sweeps run): the huge-drive run trips its
    watchdog, the message comes back whole, the other runs finish."""
    import tomllib

    from pastex.study import run_missing

    bad = tomllib.loads(die(force=1.0e4, duration=8e-4))
    good = tomllib.loads(die(force=1.0, duration=0.2))
    failed = run_missing({"bad": bad, "good": good}, tmp_path, 2, "test")
    assert list(failed) == ["bad"]
    assert failed["bad"].startswith("watchdog (overlap)") and "Likely fix" in failed["bad"]
    assert (tmp_path / "good" / "summary.json").is_file()
    assert not (tmp_path / "bad" / "summary.json").exists()
