"""Shared test fixtures."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

# advise's cost estimate without its timed probe of the force field (seconds
# per model; tests/test_cost.py runs the probe on purpose)
os.environ.setdefault("PASTEX_PROBE", "0")


@pytest.fixture
def calibration(tmp_path, monkeypatch):
    """A fresh calibration file with the probe on, as on a user's first advice
    (the plugin is found again in the new directory: it is linked from the
    usual one so that it is not compiled again)."""
    from pastex.engine import plugin

    real = plugin.cache_dir()
    for f in real.glob("*.so"):
        (tmp_path / f.name).symlink_to(f)
    monkeypatch.setenv("PASTEX_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("PASTEX_PROBE", "1")
    return tmp_path / "speed.json"


@pytest.fixture
def run_python():
    """Run a Python command line, under ``mpirun -np N`` when ``nprocs > 1``.

    The mpich wheel's ``mpirun`` (next to the interpreter) is preferred; the
    test is skipped when there is none. A non-zero exit fails the test with
    the end of stderr (``returncode`` names another expected exit code).
    """
    def run(args, nprocs=1, timeout=300, returncode=0, env=None):
        cmd = [sys.executable, *map(str, args)]
        if nprocs > 1:
            mpirun = Path(sys.prefix) / "bin" / "mpirun"
            mpirun = str(mpirun) if mpirun.exists() else shutil.which("mpirun")
            if mpirun is None:
                pytest.skip("no mpirun (install the mpich package)")
            cmd = [mpirun, "-np", str(nprocs), *cmd]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False,
                              env=env)
        assert proc.returncode == returncode, proc.stderr[-3000:]
        return proc
    return run


@pytest.fixture
def no_simulation(monkeypatch):
    """Every scene's ``run`` raises :class:`tests.scene_stubs.WouldRun`: a
    case that reaches it passed validation, and nothing is simulated."""
    from tests.scene_stubs import refuse_to_run

    refuse_to_run(monkeypatch)
