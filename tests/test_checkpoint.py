"""Checkpoint and resume (issue 12, item 2; docs/checkpoint.md).

A tiny die (force drive, ~230 paste particles, a few seconds) run
uninterrupted, and the same case killed (SIGKILL at a seeded random moment,
or inside a checkpoint write) and resumed with ``pastex run --resume``: the
continuation is exact, so the summaries are identical but for the timing and
checkpoint-bookkeeping keys, and the time series, profiles and dumps alike.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import pastex
from pastex.checkpoint import DIE_ENV, PREFIX, store_path
from pastex.cli import main
from tests.die_cases import TINY_DIE

#: the tree under test (the subprocess imports it, not an installed pastex)
ROOT = Path(__file__).resolve().parents[1]

#: the die of tests/test_watchdogs.py, driven harder and run longer, so that
#: paste leaves the die (removal) and the insertion box is refilled (the RNG)
DIE = TINY_DIE + """[run]
duration = 5.0
intervals = 8
samples_per_interval = 2
field_frames = 2
compaction_steps = 200
[output]
checkpoint_every = {every}
checkpoint_minutes = 0
dump_frames = 8
"""

#: keys that measure the machine, not the run
TIMING = ("wall_time_s", "production_wall_time_s", "checkpoints")


def write_case(path, force=3.0, every=1):
    path.write_text(DIE.format(force=force, every=every))
    return path


def env(**extra):
    return {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]), **extra}


def cli(tmp_path, case, out, *flags, extra_env=None, wait=True):
    cmd = [sys.executable, "-m", "pastex", "run", str(case), "--out", str(out), "--quiet",
           *flags]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path, env=env(**(extra_env or {})))
    if not wait:
        return proc
    out, err = proc.communicate(timeout=300)
    return proc.returncode, err


def comparable(summary: dict) -> dict:
    """The summary without the keys that measure the machine."""
    return {k: v for k, v in summary.items()
            if k not in TIMING and not k.endswith("_time_s")}


def csv_rows(path):
    """A CSV file's rows without the timing columns (``*_time_s``)."""
    import csv

    with open(path) as fh:
        return [{k: v for k, v in r.items() if not k.endswith("_time_s")}
                for r in csv.DictReader(fh)]


def uninterrupted(tmp_path_factory, every):
    tmp = tmp_path_factory.mktemp(f"every{every}")
    out = tmp / "out"
    summary = pastex.run(write_case(tmp / "die.toml", every=every), out, quiet=True)
    # paste left the die (removal) and the insertion box was refilled (the RNG)
    assert summary["particle_volume_removed"] > 0
    assert "inserted,0," not in (out / "timeseries.csv").read_text().splitlines()[0]
    return summary, out, summary["production_wall_time_s"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run of the case (a checkpoint after every interval):
    (summary, out dir, production wall time [s])."""
    ref = uninterrupted(tmp_path_factory, 1)
    assert ref[0]["checkpoints"]["written"] == 7
    return ref


def killed_in_a_write_and_resumed(tmp_path, text, name):
    """Run case ``text`` whole, then again killed inside its third checkpoint
    write and resumed: (the whole run's directory, the resumed one's, the
    resume's stderr)."""
    case = tmp_path / f"{name}.toml"
    case.write_text(text)
    whole = tmp_path / "whole"
    code, err = cli(tmp_path, case, whole)
    assert code == 0, err
    out = tmp_path / "out"
    code, err = cli(tmp_path, case, out, extra_env={DIE_ENV: "3"})
    assert code == 9, err
    code, err = cli(tmp_path, case, out, "--resume")
    assert code == 0, err
    return whole, out, err


def assert_same_run(out, reference_out):
    """Identical summaries (timing keys aside), time series and profiles."""
    got = json.loads((out / "summary.json").read_text())
    want = json.loads((reference_out / "summary.json").read_text())
    assert comparable(got) == comparable(want)
    for name in ("timeseries.csv", "profiles.csv", "coupling.csv"):
        if (reference_out / name).exists() or (out / name).exists():
            assert csv_rows(out / name) == csv_rows(reference_out / name), name
    # the dump: the frames up to the checkpoint copied back, the rest appended
    assert (out / "particles.lammpstrj").read_bytes() == \
        (reference_out / "particles.lammpstrj").read_bytes()
    assert sorted(p.name for p in (out / "fields").iterdir()) == \
        sorted(p.name for p in (reference_out / "fields").iterdir())
    return got


def wait_for_a_checkpoint(proc, store, timeout=120.0):
    """Wait until the running ``proc`` has written its first checkpoint into ``store``."""
    deadline = time.monotonic() + timeout
    while not (store.is_dir() and any(p.name.startswith(PREFIX) for p in store.iterdir())):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no checkpoint written"
        time.sleep(0.05)


def assert_nothing_half_written(tmp_path, out):
    """After a kill: no output directory, no summary or time series anywhere."""
    assert not out.exists()
    for name in ("summary.json", "timeseries.csv", "profiles.csv"):
        assert not list(tmp_path.rglob(name)), name


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_resume_after_sigkill_at_a_random_moment_is_exact(tmp_path, reference):
    ref, ref_out, production = reference
    case = write_case(tmp_path / "die.toml")
    out = tmp_path / "out"
    store = store_path(out)
    proc = cli(tmp_path, case, out, wait=False)
    wait_for_a_checkpoint(proc, store)
    # somewhere in the rest of the production (7 intervals of 8 are left)
    delay = np.random.default_rng(12).uniform(0.05, 0.6) * production
    time.sleep(delay)
    assert proc.poll() is None, "the run ended before the kill: lengthen the case"
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert_nothing_half_written(tmp_path, out)
    code, err = cli(tmp_path, case, out, "--resume")
    assert code == 0, err
    got = assert_same_run(out, ref_out)
    assert got["checkpoints"]["resumed_from_step"] > 0
    assert not store.exists()     # a finished run leaves no checkpoint behind


def test_kill_inside_a_checkpoint_write_resumes_from_the_previous_one(tmp_path, reference):
    _, ref_out, _ = reference
    case = write_case(tmp_path / "die.toml")
    out = tmp_path / "out"
    # the third write dies after LAMMPS's restart file, before the rest
    code, err = cli(tmp_path, case, out, extra_env={DIE_ENV: "3"})
    assert code == 9, err
    store = store_path(out)
    names = sorted(p.name for p in store.iterdir())
    assert len(names) == 2 and names[0].startswith(PREFIX) and names[1].startswith("tmp.")
    assert sorted(p.name for p in (store / names[1]).iterdir()) == ["restart.lammps"]
    assert_nothing_half_written(tmp_path, out)
    code, err = cli(tmp_path, case, out, "--resume")
    assert code == 0, err
    got = assert_same_run(out, ref_out)
    assert got["checkpoints"]["resumed_from_step"] == int(names[0][len(PREFIX):])
    assert not store.exists()


def test_resume_of_another_case_and_a_fresh_run_over_a_checkpoint_are_refused(tmp_path):
    case = write_case(tmp_path / "die.toml")
    out = tmp_path / "out"
    code, err = cli(tmp_path, case, out, extra_env={DIE_ENV: "2"})   # one checkpoint kept
    assert code == 9, err
    changed = write_case(tmp_path / "changed.toml", force=2.0)
    code, err = cli(tmp_path, changed, out, "--resume")
    assert code == 2, err
    assert "--resume: the case differs" in err and "drive.force" in err
    code, err = cli(tmp_path, case, out)
    assert code == 2, err
    assert "has a checkpoint of an unfinished run" in err and "--resume" in err
    # what only says how checkpoints are written may change
    from pastex.checkpoint import Checkpoints

    other = pastex.load_case(write_case(tmp_path / "every2.toml", every=2))
    from pastex.case import to_dict

    Checkpoints(out, to_dict(other), resume=True).check_case(True)


def test_resume_without_a_checkpoint_starts_afresh(tmp_path, capsys, no_simulation):
    from tests.scene_stubs import WouldRun

    case = write_case(tmp_path / "die.toml")
    with pytest.raises(WouldRun):
        main(["run", str(case), "--out", str(tmp_path / "out"), "--resume", "--quiet"])
    err = capsys.readouterr().err
    assert "no checkpoint" in err and "starting afresh" in err


def test_watchdog_failure_keeps_the_last_good_checkpoint(tmp_path, reference, monkeypatch):
    """A NaN injected in the fifth interval: exit 3 naming the last good checkpoint,
    which is of a healthy state (the resume, without the NaN, is the reference run)."""
    from pastex.scenes.extrusion import ExtrusionRun

    _, ref_out, _ = reference
    snapshot = ExtrusionRun._snapshot
    per_interval = []

    def poisoned(self, binners, step):
        per_interval.append(step)
        if len(per_interval) == 9:      # the first sample of the fifth interval
            n = self.eng.lmp.extract_setting("nlocal")
            paste = np.flatnonzero(self.eng.lmp.numpy.extract_atom("type")[:n] <= 2)
            self.eng.lmp.numpy.extract_atom("v")[paste[0], 0] = np.nan
        return snapshot(self, binners, step)

    monkeypatch.setattr(ExtrusionRun, "_snapshot", poisoned)
    case = write_case(tmp_path / "die.toml")
    out = tmp_path / "out"
    code = main(["run", str(case), "--out", str(out), "--quiet"])
    assert code == 3
    text = (out / "failed.txt").read_text()
    good = per_interval[7]      # the end of the fourth interval
    assert f"the last good checkpoint is at step {good}; --resume continues" in text
    monkeypatch.undo()
    code, err = cli(tmp_path, case, out, "--resume")
    assert code == 0, err
    assert_same_run(out, ref_out)


def test_checkpoints_perturb_the_trajectory_only_statistically(tmp_path_factory, reference):
    """The same case without checkpoints: a checkpoint perturbs the contact history at
    round-off (docs/checkpoint.md), so the two runs agree statistically: geometry and
    counters fixed by the case identical, time averages within 3 standard errors."""
    ref, ref_out, _ = reference
    off, off_out, _ = uninterrupted(tmp_path_factory, 0)
    assert off["checkpoints"]["written"] == 0
    for key in ("barrel_width", "barrel_length", "die_width", "die_length", "depth", "steps",
                "time_step", "duration", "particle_volume_initial", "insertion_box"):
        assert off[key] == ref[key], key

    assert_statistically_same(ref_out, off_out)


def assert_statistically_same(out_a, out_b, first=4):
    """Time averages over the rows from ``first`` on within 3 standard errors."""
    a, b = csv_rows(out_a / "timeseries.csv")[first:], csv_rows(out_b / "timeseries.csv")[first:]
    for key in ("flow_rate", "drive_force", "die_velocity", "barrel_velocity", "particles"):
        x = np.array([float(r[key]) for r in a])
        y = np.array([float(r[key]) for r in b])
        se = np.hypot(x.std(ddof=1), y.std(ddof=1)) / np.sqrt(len(x))
        assert abs(x.mean() - y.mean()) <= 3.0 * se + 1e-12, key


def test_ram_drive_resumes_exactly(tmp_path):
    """The ram (LAMMPS fix move, its origin kept in the restart file) goes on from
    where it was: a kill inside the third write, the resume identical to the
    uninterrupted run."""
    text = DIE.format(force=3.0, every=1).replace(
        'kind = "force"', 'kind = "ram"\nram_velocity = 0.5').replace(
        "duration = 2.5", "duration = 1.5")
    whole, out, err = killed_in_a_write_and_resumed(tmp_path, text, "ram")
    got = assert_same_run(out, whole)
    assert got["ram_force"] > 0 and got["checkpoints"]["resumed_from_step"] > 0


def test_coupled_die_resumes_exactly(tmp_path):
    """The pore-pressure coupler's state (its arrays, the Darcy solver's fields,
    the drag in the fix external array) is saved too: the coupled ram die killed
    inside its third checkpoint write and resumed is the uninterrupted run (the
    solver's timing columns aside)."""
    text = DIE.format(force=3.0, every=1).replace(
        'kind = "force"', 'kind = "ram"\nram_velocity = 0.5').replace(
        "duration = 2.5", "duration = 1.0") + "[coupling]\nenabled = true\n"
    whole, out, err = killed_in_a_write_and_resumed(tmp_path, text, "coupled")
    got = assert_same_run(out, whole)
    assert got["coupling"] and got["checkpoints"]["resumed_from_step"] > 0
    assert any(float(r["pore_pressure_drop_total"] or 0) != 0
               for r in csv_rows(out / "timeseries.csv"))


def test_coupled_force_die_resumes_exactly(tmp_path):
    """The force drive's feed face (its totals, and the positions one coupling
    interval back that the solid fed is measured from) is saved too: the coupled
    force die killed inside a checkpoint write and resumed is the uninterrupted
    run."""
    text = DIE.format(force=3.0, every=1).replace("duration = 5.0", "duration = 2.0") + \
        "[coupling]\nenabled = true\npermeability_scale = 100.0\n"
    whole, out, err = killed_in_a_write_and_resumed(tmp_path, text, "coupled_force")
    got = assert_same_run(out, whole)
    assert got["coupling"] and got["checkpoints"]["resumed_from_step"] > 0
    assert got["solid_fed_total"] > 0 and got["feed_face_x"] > got["insertion_box"][1]


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_sigterm_keeps_the_checkpoint_and_says_how_to_resume(tmp_path, reference):
    """SIGTERM (a batch system's time limit): exit 130 as before, no output left, the
    checkpoint kept, and the message names it and --resume."""
    _, ref_out, _ = reference
    case = write_case(tmp_path / "die.toml")
    out = tmp_path / "out"
    proc = cli(tmp_path, case, out, wait=False)
    wait_for_a_checkpoint(proc, store_path(out))
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted; the last checkpoint is at step" in err and "--resume" in err
    assert_nothing_half_written(tmp_path, out)
    code, err = cli(tmp_path, case, out, "--resume")
    assert code == 0, err
    assert_same_run(out, ref_out)


def test_critical_load_friction_resumes_statistically(tmp_path):
    """contact/clm/pastex keeps its tangential history out of restart files: the
    resume warns, the rows up to the checkpoint are the uninterrupted run's, the
    geometry and step counts too, and the time averages agree within 3 standard
    errors."""
    text = DIE.format(force=3.0, every=1).replace(
        "friction = 0.1", "friction = 0.1\ncritical_load = 0.5").replace(
        "depth = 1.5", "depth = 3.0").replace("duration = 2.5", "duration = 1.5")
    whole, out, err = killed_in_a_write_and_resumed(tmp_path, text, "clm")
    assert "contact/clm/pastex keeps its tangential history out of" in err
    got = json.loads((out / "summary.json").read_text())
    want = json.loads((whole / "summary.json").read_text())
    for key in ("barrel_width", "die_width", "depth", "steps", "time_step", "duration",
                "particle_volume_initial"):
        assert got[key] == want[key], key
    # the checkpoint resumed from was written after the second interval
    assert csv_rows(out / "timeseries.csv")[:2] == csv_rows(whole / "timeseries.csv")[:2]
    assert_statistically_same(out, whole, first=2)
