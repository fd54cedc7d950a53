"""Coupled die limits: very large k reproduces the uncoupled baseline (3 seeds).

``PASTEX_VALIDATION_OUT=runs/validation python -m pytest -m validation
tests/validation/test_coupled_die_limits.py``; results in docs/validation.md.
"""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from pastex.cli import main

pytestmark = pytest.mark.validation
ROOT = Path(__file__).resolve().parents[2]
SEEDS = (1, 2, 3)


def _case(seed, coupling):
    text = (ROOT / "examples" / "coupled_die.toml").read_text()
    text = text.replace("seed = 1", f"seed = {seed}")
    head, _, _ = text.partition("[coupling]")
    return head + "[coupling]\n" + coupling


def _runs(tmp_path, name, coupling):
    root = Path(os.environ.get("PASTEX_VALIDATION_OUT", tmp_path))
    out = []
    for seed in SEEDS:
        d = root / f"die_{name}_{seed}"
        if not (d / "summary.json").is_file():
            case = root / f"die_{name}_{seed}.toml"
            case.parent.mkdir(parents=True, exist_ok=True)
            case.write_text(_case(seed, coupling))
            assert main(["run", str(case), "--out", str(d), "--quiet", "--overwrite"]) == 0
        out.append(json.loads((d / "summary.json").read_text()))
    return out


def _band(values):
    v = np.asarray(values, float)
    return v.mean(), 3 * v.std(ddof=1) / math.sqrt(len(v))


def test_very_large_permeability_reproduces_the_baseline(tmp_path):
    base = _runs(tmp_path, "uncoupled", "enabled = false\n")
    big = _runs(tmp_path, "large_k", "enabled = true\ninterval = 10\ncell_size = 2.0\n"
                "permeability_scale = 1.0e4\n")
    report = {}
    for key in ("die_velocity", "pressure_drop_total", "pressure_drop_entry", "ram_pressure"):
        (m0, b0), (m1, b1) = _band([s[key] for s in base]), _band([s[key] for s in big])
        report[key] = {"uncoupled": [m0, b0], "coupled_large_k": [m1, b1]}
        assert abs(m1 - m0) <= math.hypot(b0, b1), (key, m0, b0, m1, b1)
    assert max(abs(s["ram_force_pore"]) / s["ram_force"] for s in big) < 0.01
    root = Path(os.environ.get("PASTEX_VALIDATION_OUT", tmp_path))
    (root / "die_large_k.json").write_text(json.dumps(report, indent=1))
