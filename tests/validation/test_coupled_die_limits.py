"""Coupled die limits (3 seeds each): very large k reproduces the uncoupled
baseline; very small k keeps the extrudate's composition equal to the billet's.

``PASTEX_VALIDATION_OUT=runs/validation python -m pytest -m validation
tests/validation/test_coupled_die_limits.py``; results in docs/validation.md.
"""

import csv
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from pastex.case import derived_case
from pastex.cli import main

pytestmark = pytest.mark.validation
ROOT = Path(__file__).resolve().parents[2]
SEEDS = (1, 2, 3)


def _case(seed, coupling):
    text = (ROOT / "examples" / "coupled_die.toml").read_text()
    text = text.replace("seed = 1", f"seed = {seed}")
    head, _, _ = text.partition("[coupling]")
    return head + "[coupling]\n" + coupling


def _run_cached(root, name, text):
    """Run case ``text`` into root/name unless its summary is there; (dir, summary)."""
    d = root / name
    if not (d / "summary.json").is_file():
        case = root / f"{name}.toml"
        case.parent.mkdir(parents=True, exist_ok=True)
        case.write_text(text)
        assert main(["run", str(case), "--out", str(d), "--quiet", "--overwrite"]) == 0
    return d, json.loads((d / "summary.json").read_text())


def _runs(tmp_path, name, coupling):
    root = Path(os.environ.get("PASTEX_VALIDATION_OUT", tmp_path))
    return [_run_cached(root, f"die_{name}_{seed}", _case(seed, coupling))[1] for seed in SEEDS]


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


#: the long billet of the small-k limit: W0 24 d, W 12 d, die land 8 d, depth
#: 2 d; a 72 d stroke extrudes 12 W. The implicit scheme with its strongest
#: filter of the pressure modes the particles cannot feel (unfelt_filter = 1):
#: at k x 0.01 without it (the default) cell-scale noise grows 40-fold and the run loses atoms.
LONG_BILLET = {"die": {"barrel_length": 97.0, "die_length": 8.0, "depth": 2.0},
               "drive": {"ram_velocity": 0.5, "ram_stroke": 72.0},
               "run": {"intervals": 72, "field_frames": 6},
               "time": {"stokes_max": 0.3},
               "coupling": {"enabled": True, "permeability_scale": 0.01, "unfelt_filter": 1}}
WINDOW_W = 10.0


def extrudate_window(run_dir, width, depth, skip, window):
    """Accumulated solid / (solid + fluid) through the outlet over an extruded-length window.

    Extruded length = extruded volume / (W depth) [d]; the window starts
    ``skip`` [d] after the start and must be at least ``window`` [d] long.
    """
    rows = list(csv.DictReader(open(Path(run_dir) / "coupling.csv")))
    solid = np.cumsum([float(r["solid_out"]) for r in rows])
    fluid = np.cumsum([float(r["fluid_out_outlet"]) for r in rows])
    length = (solid + fluid) / (width * depth)
    start = int(np.searchsorted(length, skip))
    if length[-1] - length[start] < window:
        raise AssertionError(f"only {length[-1] - length[start]:.1f} d extruded after the "
                             f"first {skip} d (need {window})")
    ds, df = solid[-1] - solid[start], fluid[-1] - fluid[start]
    return ds / (ds + df), float(length[-1])


def test_very_small_permeability_keeps_the_extrudate_composition(tmp_path):
    root = Path(os.environ.get("PASTEX_VALIDATION_OUT", tmp_path))
    width, depth = 12.0, LONG_BILLET["die"]["depth"]
    report = {"seeds": {}}
    diffs = []
    for seed in SEEDS:
        d, s = _run_cached(root, f"die_small_k_{seed}", derived_case(
            ROOT / "examples" / "coupled_die.toml", seed=seed, **LONG_BILLET))
        # the measure: accumulated from the start over >= 10 W; also
        # the same after the first 2 W (the die land's looser initial fill)
        phi_out, extruded = extrudate_window(d, width, depth, 0.0, WINDOW_W * width)
        phi_late, _ = extrudate_window(d, width, depth, 2.0 * width, 9.5 * width)
        phi_b = s["billet_volume_fraction_mapped"]
        diffs.append(phi_out - phi_b)
        report["seeds"][seed] = {"billet_mapped": phi_b, "extrudate": phi_out,
                                 "extrudate_after_2W": phi_late,
                                 "extrudate_whole_run": s["extrudate_volume_fraction_outlet"],
                                 "extruded_length": extruded,
                                 "fluid_balance_error_max_relative":
                                     s["fluid_balance_error_max_relative"],
                                 "ram_force_pore_share": s["ram_force_pore"] / s["ram_force"],
                                 "wall_time_s": s["wall_time_s"]}
        assert s["fluid_balance_error_max_relative"] < 1e-6
    mean, band = _band(diffs)
    report["difference"] = [mean, band]
    (root / "die_small_k.json").write_text(json.dumps(report, indent=1))
    assert abs(mean) <= 0.01, report
