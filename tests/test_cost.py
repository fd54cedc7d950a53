"""advise's wall-time estimate: the timed probe, its calibration file, a tiny die against it.

The goal (within 30% of each shipped example's wall time) is measured by
``benchmarks/advise_calibration.py`` (benchmarks/RESULTS.md); here the
mechanism, and a tiny die against its own estimate.
"""

import json
import time
from pathlib import Path

import pytest

import pastex
from pastex import cost
from pastex.api import load_case
from tests.die_cases import TINY_DIE


def _die(tmp_path, force=3.0, duration=5.0):
    case = tmp_path / "die.toml"
    case.write_text(TINY_DIE.format(force=force) + f"[run]\nduration = {duration}\n"
                    "intervals = 8\nfield_frames = 0\ncompaction_steps = 2000\n")
    return case


def test_probe_is_measured_once_and_stored(tmp_path, calibration):
    case = _die(tmp_path)
    first = pastex.advise(case)
    assert first["speed_source"] == "probe"
    stored = json.loads(calibration.read_text())
    assert len(stored) == 1
    (entry,) = stored.values()
    # contacts alone (the preparation) run faster than contacts with lubrication
    assert 0 < entry["production"] < entry["preparation"]
    assert first["measured_speed"] == entry["production"]
    t0 = time.perf_counter()
    again = pastex.advise(case)
    assert time.perf_counter() - t0 < 1.0
    assert again["speed_source"] == "stored"
    assert again["estimated_wall_time_s"] == first["estimated_wall_time_s"]
    assert not list(calibration.parent.glob("*.tmp"))     # written, then renamed


def test_another_model_is_probed_again(tmp_path, calibration):
    pastex.advise(_die(tmp_path))
    other = tmp_path / "other.toml"
    other.write_text(_die(tmp_path).read_text().replace("h_max = 0.1", "h_max = 0.3"))
    assert pastex.advise(other)["speed_source"] == "probe"
    assert len(json.loads(calibration.read_text())) == 2


def test_no_probe_gives_the_static_estimate(tmp_path, calibration, monkeypatch):
    monkeypatch.setenv("PASTEX_PROBE", "0")
    a = pastex.advise(_die(tmp_path))
    assert a["speed_source"] == "static"
    assert not calibration.exists()


def test_advise_no_probe_flag_probes_nothing_and_leaves_the_environment(
        tmp_path, calibration, capsys):
    import os

    from pastex.cli import main

    assert main(["advise", str(_die(tmp_path)), "--json", "--no-probe"]) == 0
    assert json.loads(capsys.readouterr().out)["speed_source"] == "static"
    assert not calibration.exists()
    assert os.environ["PASTEX_PROBE"] == "1"     # the flag lasts for that call only
    assert pastex.advise(_die(tmp_path))["speed_source"] == "probe"


def test_cost_grows_with_the_run(tmp_path, calibration):
    short = pastex.advise(_die(tmp_path, duration=5.0))
    long = pastex.advise(_die(tmp_path, duration=50.0))
    prod_short = short["estimated_wall_time_s"] - short["estimated_preparation_s"]
    prod_long = long["estimated_wall_time_s"] - long["estimated_preparation_s"]
    # production ~ steps (the start-up is the same)
    assert prod_long - prod_short == pytest.approx(9 * (prod_short - 2.0), rel=0.01)
    assert long["estimated_preparation_s"] == short["estimated_preparation_s"]


def test_tiny_die_runs_about_as_long_as_estimated(tmp_path, calibration):
    # the shipped examples are held to 30% by the benchmark; this ~10 s die,
    # whose fixed costs weigh more, to 50%
    case = _die(tmp_path, duration=10.0)
    estimate = pastex.advise(case)["estimated_wall_time_s"]
    t0 = time.perf_counter()
    pastex.run(case, tmp_path / "out", quiet=True)
    measured = time.perf_counter() - t0
    assert abs(estimate / measured - 1.0) < 0.5, (estimate, measured)


def test_estimate_key_rounds_the_volume_fraction():
    case = load_case("examples/small_die.toml")
    args = (case.contact.model(), case.lubrication.as_model(), (1.0, 1.5), 0.5)
    a = cost.model_key(*args, 0.602, 1e-3, 0.1)
    assert a == cost.model_key(*args, 0.608, 1e-3, 0.1)
    assert a != cost.model_key(*args, 0.55, 1e-3, 0.1)


def test_a_probe_that_fails_leaves_the_static_estimate(tmp_path, calibration, monkeypatch):
    from pastex.errors import RunFailed

    def refuse(*args):
        raise RunFailed("packing did not relax")

    monkeypatch.setattr(cost, "_probe", refuse)
    a = pastex.advise(_die(tmp_path))
    assert a["speed_source"] == "static" and a["estimated_wall_time_s"] > 0
    assert not calibration.exists()         # nothing stored: the next advise tries again


def test_a_probe_on_a_busy_machine_stores_the_figure_of_an_idle_one(tmp_path, calibration):
    """Other work on the cores (here twice as many busy processes as cores)
    must not slow the stored figure down with them: the probe counts its
    own CPU time (the wall clock would give ~0.4 of the idle figure)."""
    import os
    import subprocess
    import sys

    case = _die(tmp_path)
    idle = pastex.advise(case)["measured_speed"]
    calibration.unlink()
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(2 * (os.cpu_count() or 1))]
    try:
        time.sleep(0.5)
        busy = pastex.advise(case)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    assert busy["speed_source"] == "probe"
    # shared caches and memory still cost a little (0.83 with two runs on two cores)
    assert busy["measured_speed"] > 0.65 * idle, (busy["measured_speed"], idle)


def test_finer_pressure_cells_cost_what_the_migration_billet_measured(tmp_path, monkeypatch):
    """The coupling's cost grows with the pressure mesh: the migration
    billet's slowest cohesive ram (seed 1, V = 0.005, 2400 time units) took
    808 s on 1 d cells against 493 s on 2 d cells, 1.64x, run as the study
    runs them (docs/scaling.md, "The coupling's cost"; the fixed coupled
    factor before gave 1.05x). The estimates' ratio must be within 15% of
    it; one model, so one speed, prices both."""
    import importlib.util

    from pastex.scenes.extrusion import pressure_cell_count, wall_time_estimate

    monkeypatch.setenv("PASTEX_CACHE_DIR", str(tmp_path))       # the static speed
    spec = importlib.util.spec_from_file_location(
        "migration_study", Path(pastex.__file__).parent.parent / "examples" / "migration_study.py")
    study = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(study)
    est, cells = {}, {}
    for h in (2.0, 1.0):
        case = load_case(study.case_data("cohesive", 0.005, "coupled", 1, cell_size=h))
        cells[h] = pressure_cell_count(case)
        mesh = case.die.geometry().fluid_mesh(h)
        assert cells[h] == sum(len(b.data) for b in mesh.cells if b.type == "quad")
        est[h] = wall_time_estimate(case, probe=False)["estimated_wall_time_s"]
    assert cells == {2.0: 246, 1.0: 960}          # the meshes the runs reported
    assert est[1.0] / est[2.0] == pytest.approx(808.0 / 493.0, rel=0.15)
