"""A run stopped by SIGTERM leaves no output directory behind (exit 130)."""

import os
import signal
import subprocess
import sys
import time

import pytest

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
samples_per_strain = 400
"""


@pytest.mark.skipif(os.name != "posix", reason="POSIX signals")
def test_sigterm_removes_the_half_written_run(tmp_path):
    case = tmp_path / "long.toml"
    case.write_text(CASE)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "pastex", "run", str(case), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path)
    # wait until the run is under way: its temporary directory exists
    deadline = time.time() + 120
    while time.time() < deadline and not any(p.name.startswith(".out.") for p in tmp_path.iterdir()):
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml"]
