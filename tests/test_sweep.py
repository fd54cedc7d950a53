"""``pastex sweep``: a ram-driven die/velocity grid in parallel, resumable, read by bb fit.

The runs are tiny (a 0.2 d ram stroke, 4 intervals, 3000 compaction steps on
a shortened small die): their pressures are transients, not Benbow-Bridgwater
data, but they exercise the real scene, the worker processes and the CSV.
"""

import json
import shutil

import numpy as np
import pytest

from pastex import bb
from pastex.cli import main
from pastex.errors import InputError
from pastex.sweep import load_sweep, point_name, run_sweep

CASE = {
    "scene": "extrusion", "seed": 3,
    "die": {"preset": "small", "barrel_length": 30.0},
    "paste": {"fill_fraction": 0.58},
    "contact": {"stiffness": 1.0e3, "friction": 1.0},
    "lubrication": {"viscosity": 0.05, "h_min": 0.02, "h_max": 0.1},
    "drive": {"kind": "ram", "ram_stroke": 0.2},
    "run": {"intervals": 4, "samples_per_interval": 2, "field_frames": 0,
            "compaction_steps": 3000},
}
LENGTHS = [4.0, 8.0]
VELOCITIES = [0.05, 0.1]


def toml_value(v):
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return repr(v)


def case_lines(case, prefix=""):
    lines = [f"{k} = {toml_value(v)}" for k, v in case.items() if not isinstance(v, dict)]
    for sec, vals in case.items():
        if isinstance(vals, dict):
            lines.append(f"[{prefix}{sec}]")
            lines += [f"{k} = {toml_value(v)}" for k, v in vals.items()]
    return lines


def write_sweep(path, sweep=None, case=None, case_file=None):
    """A sweep file: ``[sweep]`` plus an inline ``[case]`` (or ``case = case_file``)."""
    sweep = {"die_lengths": LENGTHS, "ram_velocities": VELOCITIES, "workers": 2} \
        if sweep is None else sweep
    lines = [f"case = {json.dumps(case_file)}"] if case_file else []
    lines += ["[sweep]"] + [f"{k} = {toml_value(v)}" for k, v in sweep.items()]
    if not case_file:
        lines += ["[case]"] + case_lines(CASE if case is None else case, prefix="case.")
    path.write_text("\n".join(lines) + "\n")
    return path


def data_rows(csv_path):
    lines = [ln for ln in csv_path.read_text().splitlines() if ln and not ln.startswith("#")]
    header = lines[0].split(",")
    return [dict(zip(header, ln.split(","))) for ln in lines[1:]]


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The 2 x 2 sweep run once through the CLI on 2 workers."""
    tmp = tmp_path_factory.mktemp("sweep")
    sweep_file = write_sweep(tmp / "sweep.toml")
    out = tmp / "out"
    code = main(["sweep", str(sweep_file), "--out", str(out), "--quiet"])
    return sweep_file, out, code


def test_one_row_per_point_read_by_bb(swept):
    sweep_file, out, code = swept
    assert code == 0
    csv_path = out / "bb_data.csv"
    rows = data_rows(csv_path)
    assert len(rows) == len(LENGTHS) * len(VELOCITIES)
    names = {r["point"] for r in rows}
    assert names == {point_name(L, V) for L in LENGTHS for V in VELOCITIES}
    for r in rows:
        assert (out / r["point_dir"] / "summary.json").is_file()
        summary = json.loads((out / r["point_dir"] / "summary.json").read_text())
        assert float(r["die_length [-]"]) == summary["die_length"]
        assert float(r["ram_velocity [-]"]) == summary["ram_velocity"]
        # default pressure: barrel-end pressure, total drop minus barrel drop
        assert float(r["pressure [-]"]) == pytest.approx(
            summary["pressure_drop_total"] - summary["pressure_drop_barrel"], rel=1e-8)
        assert float(r["ram_pressure [-]"]) == pytest.approx(summary["ram_pressure"], rel=1e-8)
        case = json.loads((out / r["point_dir"] / "case.json").read_text())
        assert case["die"]["die_length"] == float(r["die_length [-]"])
        assert case["drive"]["ram_velocity"] == float(r["ram_velocity [-]"])
    data = bb.read_csv(csv_path)
    assert data.geometry == "planar" and data.velocity_kind == "ram"
    assert data.rows == len(rows)
    # ram velocity -> die-land velocity by W0 / W = 3
    assert np.allclose(np.sort(np.unique(data.velocity)), 3.0 * np.array(VELOCITIES))
    assert np.allclose(np.sort(np.unique(data.die_length)), LENGTHS)
    assert np.all(data.pressure > 0)
    # bb fit ignores the sweep's extra columns with a warning, nothing else
    ignored = [w for w in data.warnings if w.startswith("ignored columns")]
    assert ignored and "point_dir" in ignored[0] and "steady" in ignored[0]


def test_second_call_reruns_nothing_and_a_removed_point_is_rerun(swept, capsys):
    sweep_file, out, code = swept
    assert code == 0
    summaries = sorted((out / "points").glob("*/summary.json"))
    assert len(summaries) == 4
    mtimes = {p: p.stat().st_mtime_ns for p in summaries}
    csv_before = data_rows(out / "bb_data.csv")

    sweep = load_sweep(sweep_file)
    result = run_sweep(sweep, out, quiet=True)
    assert result.ran == [] and sorted(result.reused) == sorted(p.name for p in sweep.points)
    assert {p: p.stat().st_mtime_ns for p in summaries} == mtimes
    assert data_rows(out / "bb_data.csv") == csv_before

    # an interrupted sweep: the missing point alone is run on the next call
    gone = point_name(LENGTHS[1], VELOCITIES[0])
    shutil.rmtree(out / "points" / gone)
    assert len(data_rows(out / "bb_data.csv")) == 4  # the CSV is rewritten only on a call
    assert main(["sweep", str(sweep_file), "--out", str(out), "--workers", "1"]) == 0
    err = capsys.readouterr().err
    assert "3 of 4 points already finished" in err
    assert f"point 4/4 {gone} done" in err and "ETA" in err
    for p, t in mtimes.items():
        if p.parent.name != gone:
            assert p.stat().st_mtime_ns == t
    assert len(data_rows(out / "bb_data.csv")) == 4
    assert not list((out / "points").glob(".*"))  # no temporary directories left


def test_points_of_an_older_pastex_are_reused(swept, tmp_path, capsys):
    """A point whose case.json predates keys added since with their defaults
    ([watchdog], the checkpoint keys of [output]) is the same case: reused."""
    sweep_file, out, code = swept
    work = tmp_path / "older"
    shutil.copytree(out, work)
    for cfile in (work / "points").glob("*/case.json"):
        stored = json.loads(cfile.read_text())
        assert stored.pop("watchdog") == {"max_overlap": 0.25}
        for key in ("checkpoint_minutes", "checkpoint_every"):
            stored["output"].pop(key)
        cfile.write_text(json.dumps(stored))
    result = run_sweep(load_sweep(sweep_file), work, quiet=True)
    assert result.ran == [] and len(result.reused) == 4
    # a changed value of a key the old file lacks is still a different case
    changed = write_sweep(tmp_path / "changed.toml", case=dict(CASE, watchdog={"max_overlap": 0.1}))
    assert main(["sweep", str(changed), "--out", str(work), "--quiet"]) == 2
    assert "holds a run of a different case" in capsys.readouterr().err


def test_resuming_with_another_case_is_refused(swept, tmp_path, capsys):
    sweep_file, out, code = swept
    other = dict(CASE, lubrication=dict(CASE["lubrication"], viscosity=0.1))
    changed = write_sweep(tmp_path / "changed.toml", case=other)
    assert main(["sweep", str(changed), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "holds a run of a different case" in err and "error" in err
    assert "Traceback" not in err


def test_grid_overrides_replicates_and_case_path(tmp_path):
    (tmp_path / "cases").mkdir()
    (tmp_path / "cases" / "ram.toml").write_text("\n".join(case_lines(CASE)) + "\n")
    sweep_file = write_sweep(tmp_path / "sweep.toml", case_file="cases/ram.toml",
                             sweep={"die_lengths": [4, 6.5], "ram_velocities": [0.02, 0.1, 0.2],
                                    "replicates": 2, "pressure": "ram"})
    sweep = load_sweep(sweep_file, workers=3)
    assert sweep.workers == 3 and sweep.pressure == "ram"
    assert len(sweep.points) == 2 * 3 * 2
    p = sweep.points[-1]
    assert (p.name, p.die_length, p.ram_velocity, p.replicate, p.seed) == \
        ("L6.5_V0.2_r1", 6.5, 0.2, 1, 4)
    assert p.case_data["die"]["die_length"] == 6.5
    assert p.case_data["drive"]["ram_velocity"] == 0.2
    assert p.case_data["seed"] == 4
    assert p.case_data["lubrication"]["viscosity"] == 0.05
    assert len({q.name for q in sweep.points}) == len(sweep.points)


@pytest.mark.parametrize("sweep, case, key", [
    ({"die_lengths": [], "ram_velocities": [0.1]}, None, "sweep.die_lengths is empty"),
    ({"die_lengths": [4.0], "ram_velocities": [0.1, -0.2]}, None, "sweep.ram_velocities[1]"),
    ({"die_lengths": [0.0, 4.0], "ram_velocities": [0.1]}, None, "sweep.die_lengths[0]"),
    ({"die_lengths": [4.0, 4.0], "ram_velocities": [0.1]}, None, "sweep.die_lengths lists"),
    ({"die_lengths": 4.0, "ram_velocities": [0.1]}, None, "sweep.die_lengths must be a list"),
    ({"ram_velocities": [0.1]}, None, "missing key sweep.die_lengths"),
    ({"die_lengths": [4.0], "ram_velocities": [0.1], "workers": 0}, None, "sweep.workers"),
    ({"die_lengths": [4.0], "ram_velocities": [0.1], "replicates": 1.5}, None,
     "sweep.replicates"),
    ({"die_lengths": [4.0], "ram_velocities": [0.1], "pressure": "exit"}, None,
     "sweep.pressure"),
    ({"die_lengths": [4.0], "ram_velocities": [0.1], "velocities": [1]}, None,
     "unknown key sweep.velocities"),
    ({"die_lengths": [4.0], "ram_velocities": [0.1], "coupling": True}, None,
     "sweep.coupling = True must be a non-empty list"),
    ({"die_lengths": [4.0], "ram_velocities": [0.1], "coupling": [True, 1]}, None,
     "sweep.coupling[1] = 1 must be true or false"),
    ({"die_lengths": [4.0], "ram_velocities": [0.1], "coupling": [True, True]}, None,
     "sweep.coupling lists a value twice"),
    ({"die_lengths": [4.0], "ram_velocities": [0.1], "executor": "slurm"}, None,
     "sweep.executor = 'slurm' is not one of"),
    ({"die_lengths": [4.0], "ram_velocities": [0.1], "scheduler": "tcp://h:8786"}, None,
     "needs executor = \"dask\""),
    ({"die_lengths": [4.0], "ram_velocities": [0.1], "executor": "dask", "scheduler": 8786},
     None, "sweep.scheduler must be the scheduler's address"),
    (None, dict(CASE, drive={"kind": "force", "force": 1.0}), "drive.kind = 'force'"),
    (None, dict(CASE, paste={"fill_fraction": 0.7}), "case: paste.fill_fraction"),
    (None, dict(CASE, scene="rheometer"), "case: scene = 'rheometer'"),
])
def test_bad_sweep_exits_2_naming_the_key(tmp_path, capsys, sweep, case, key):
    sweep_file = write_sweep(tmp_path / "bad.toml", sweep=sweep, case=case)
    out = tmp_path / "out"
    assert main(["sweep", str(sweep_file), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert key in err, err
    assert "Traceback" not in err
    assert not out.exists()  # refused before anything is written


def test_force_drive_refusal_gives_the_reason(tmp_path, capsys):
    sweep_file = write_sweep(tmp_path / "force.toml",
                             case=dict(CASE, drive={"kind": "force", "force": 1.0}))
    assert main(["sweep", str(sweep_file), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "ram drive" in err and "interpolation to common velocities" in err


def test_missing_case_and_bad_files(tmp_path, capsys):
    no_case = tmp_path / "nocase.toml"
    no_case.write_text("[sweep]\ndie_lengths = [4.0]\nram_velocities = [0.1]\n")
    assert main(["sweep", str(no_case), "--out", str(tmp_path / "o")]) == 2
    assert "missing key 'case'" in capsys.readouterr().err
    missing = write_sweep(tmp_path / "missing.toml", case_file="nowhere.toml")
    assert main(["sweep", str(missing), "--out", str(tmp_path / "o")]) == 2
    assert "case = 'nowhere.toml'" in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "absent.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "not found" in capsys.readouterr().err
    # a ram duration that would drive the ram into the entry region at the fastest level
    long = dict(CASE, run=dict(CASE["run"], duration=100.0))
    assert main(["sweep", str(write_sweep(tmp_path / "long.toml", case=long)),
                 "--out", str(tmp_path / "o")]) == 2
    assert "sweep.ram_velocities[1]" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_coupling_axis_and_overrides_build_both_models_on_the_same_dies(tmp_path):
    (tmp_path / "ram.toml").write_text("\n".join(case_lines(CASE)) + "\n")
    sweep_file = write_sweep(tmp_path / "sweep.toml", case_file="ram.toml",
                             sweep={"die_lengths": [4, 8], "ram_velocities": [0.05, 0.1],
                                    "coupling": [False, True]})
    with sweep_file.open("a") as f:
        f.write("[override.coupling]\npermeability_scale = 10.0\noutlet = \"seepage\"\n")
    sweep = load_sweep(sweep_file)
    assert sweep.couplings == (False, True) and len(sweep.points) == 8
    assert sweep.csv_names() == {False: "bb_data_uncoupled.csv", True: "bb_data_coupled.csv"}
    by_name = {p.name: p for p in sweep.points}
    off, on = by_name["L8_V0.05_uncoupled"], by_name["L8_V0.05_coupled"]
    assert (off.coupled, on.coupled) == (False, True)
    # the same die, velocity, seed and overridden coupling settings; only the switch differs
    c_off, c_on = off.case_data["coupling"], on.case_data["coupling"]
    assert (c_off["enabled"], c_off["track_fluid"]) == (False, True)
    assert (c_on["enabled"], c_on["track_fluid"]) == (True, False)
    for c in (c_off, c_on):
        assert c["permeability_scale"] == 10.0 and c["outlet"] == "seepage"
    strip = {k: v for k, v in off.case_data.items() if k != "coupling"}
    assert strip == {k: v for k, v in on.case_data.items() if k != "coupling"}
    # a bad override is named like a bad case key
    bad = write_sweep(tmp_path / "bad.toml", case_file="ram.toml")
    with bad.open("a") as f:
        f.write("[override.coupling]\npermeability_scale = -1.0\n")
    with pytest.raises(InputError, match="coupling.permeability_scale"):
        load_sweep(bad)


def test_coupled_and_uncoupled_points_go_to_their_own_csv(tmp_path):
    sweep_file = write_sweep(tmp_path / "sweep.toml",
                             sweep={"die_lengths": [4.0], "ram_velocities": [0.1],
                                    "coupling": [False, True], "workers": 2})
    out = tmp_path / "out"
    assert main(["sweep", str(sweep_file), "--out", str(out), "--quiet"]) == 0
    assert not (out / "bb_data.csv").exists()
    for label, coupled in (("uncoupled", False), ("coupled", True)):
        rows = data_rows(out / f"bb_data_{label}.csv")
        assert [r["point"] for r in rows] == [f"L4_V0.1_{label}"]
        assert rows[0]["coupled"] == str(coupled)
        summary = json.loads((out / rows[0]["point_dir"] / "summary.json").read_text())
        assert summary["coupling"] is coupled
        assert summary.get("fluid_tracked", coupled) is True  # the baseline tracks its fluid
        pi = float(rows[0]["migration_number [-]"])
        assert np.isfinite(pi) == coupled
        assert bb.read_csv(out / f"bb_data_{label}.csv").rows == 1


def test_dask_local_cluster_runs_the_points_as_the_local_pool_does(swept, tmp_path, capsys):
    """``executor = "dask"`` on a local cluster of 2 workers: the same points
    (same cases and seeds) give the same CSV rows as the process pool, and a
    second call reruns nothing."""
    pytest.importorskip("distributed")
    sweep_file, out_local, code = swept
    assert code == 0
    sweep_file = write_sweep(tmp_path / "dask.toml",
                             sweep={"die_lengths": LENGTHS, "ram_velocities": VELOCITIES[:1],
                                    "workers": 2, "executor": "dask"})
    out = tmp_path / "out"
    assert main(["sweep", str(sweep_file), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "dask: a local cluster of 2 worker process(es)" in err, err
    assert "point 2/2" in err
    local = {r["point"]: r for r in data_rows(out_local / "bb_data.csv")}
    rows = data_rows(out / "bb_data.csv")
    assert {r["point"] for r in rows} == {point_name(L, VELOCITIES[0]) for L in LENGTHS}
    for r in rows:      # serial LAMMPS runs are deterministic: the same numbers
        theirs = local[r["point"]]
        for column in ("pressure [-]", "ram_pressure [-]", "die_velocity_measured [-]"):
            np.testing.assert_equal(float(r[column]), float(theirs[column]), column)
    result = run_sweep(load_sweep(sweep_file), out, quiet=True)
    assert result.ran == [] and len(result.reused) == 2
    assert not list((out / "points").glob(".*"))


def test_dask_scheduler_that_cannot_be_reached_exits_3_saying_so(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    import pastex.sweep

    monkeypatch.setattr(pastex.sweep, "DASK_CONNECT_TIMEOUT", 2.0)
    sweep_file = write_sweep(tmp_path / "dask.toml",
                             sweep={"die_lengths": LENGTHS, "ram_velocities": VELOCITIES[:1]})
    code = main(["sweep", str(sweep_file), "--out", str(tmp_path / "out"),
                 "--executor", "dask", "--scheduler", "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert code == 3, err
    assert "cannot reach the Dask scheduler" in err and "tcp://127.0.0.1:9" in err
    assert "Traceback" not in err
