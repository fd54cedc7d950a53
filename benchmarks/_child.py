"""A ``pastex run`` child process of a benchmark: the case derived from an
example with some keys changed, run as a user runs it (no thread variables
set or cleared), its summary returned."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from pastex.case import derived_case


def run_case(example: Path, workdir: Path, tag: str, **tables) -> dict:
    """Run ``example`` with ``tables`` (section -> {key: value}) changed; its summary.

    The speed of the run, ``paste_particle_steps / production_wall_time_s``
    (setup and compaction left out), is added as ``speed`` [particle-steps/s].
    """
    case = workdir / f"{tag}.toml"
    case.write_text(derived_case(example, **tables))
    out = workdir / tag
    subprocess.run([sys.executable, "-m", "pastex", "run", str(case), "--out", str(out),
                    "--quiet"], check=True)
    s = json.loads((out / "summary.json").read_text())
    s["speed"] = s["paste_particle_steps"] / s["production_wall_time_s"]
    return s
