"""benchmarks/model_choice.py keeps finished runs with the code: a stored run
of the same case is read, not rerun; a changed case runs again; a killed run
of another case is not resumed. ``pastex run`` is replaced by a stand-in that
writes a summary and counts its calls (the runs themselves take hours)."""

import json
from pathlib import Path

import pytest

from tests.validation.examples import load_script


@pytest.fixture
def study(monkeypatch):
    mod = load_script("benchmarks/model_choice.py", "model_choice")
    calls = []

    def fake_run(cmd, check):
        case, out = Path(cmd[cmd.index("run") + 1]), Path(cmd[cmd.index("--out") + 1])
        calls.append((case.name, case.read_text()))
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").write_text(json.dumps({"die_velocity": 0.1 * len(calls)}))

    monkeypatch.setattr(mod.subprocess, "run", fake_run)
    # the machine's speed before and after each run (a real probe takes seconds)
    monkeypatch.setattr(mod, "machine_speed", lambda duration: 2.0e6)
    return mod, calls


def test_a_stored_run_is_read_and_a_changed_case_runs_again(study, tmp_path):
    mod, calls = study
    out, store = tmp_path / "runs", tmp_path / "store"
    out.mkdir()
    first = mod.run_one(out, store, "depth3", 1, 160.0)
    assert len(calls) == 1 and first == {"die_velocity": 0.1, "machine_speed": [2.0e6, 2.0e6],
                                         "revision": mod.REVISION, "window": None}
    record = json.loads((store / "depth3_s1.json").read_text())
    assert record["revision"] == mod.REVISION
    assert record["machine_speed"]["particle_steps_per_cpu_s"] == [2.0e6, 2.0e6]
    assert record["case"] == mod.case_text("depth3", 1, 160.0) == calls[0][1]
    assert 'depth = 3.0' in record["case"] and 'squeeze = "implicit"' in record["case"]
    # another session: no runs/ directory, the store alone
    again = mod.run_one(tmp_path / "elsewhere", store, "depth3", 1, 160.0)
    assert again == first and len(calls) == 1
    # the same variant run longer is another case: it runs, and replaces the record
    longer = mod.run_one(out, store, "depth3", 1, 200.0)
    assert len(calls) == 2 and longer["die_velocity"] == 0.2
    assert json.loads((store / "depth3_s1.json").read_text())["case"] == \
        mod.case_text("depth3", 1, 200.0)
    assert mod.stored(store, "depth3_s1", mod.case_text("depth3", 1, 160.0)) is None
    assert [r["run"] for r in mod.missing(store, [("depth3", 1)], 200.0)] == []


def test_a_killed_run_of_another_case_is_not_resumed(study, tmp_path):
    mod, calls = study
    out, store = tmp_path / "runs", tmp_path / "store"
    out.mkdir()
    # a run killed with an older case: its case file and a part directory
    (out / "reference_s2.toml").write_text("seed = 2\n# an older case\n")
    (out / "reference_s2.part").mkdir()
    (out / "reference_s2.part" / "checkpoint").write_text("old")
    mod.run_one(out, store, "reference", 2, 160.0)
    assert len(calls) == 1
    assert not (out / "reference_s2.part").exists()
    assert not (out / "reference_s2" / "checkpoint").exists()
    assert (out / "reference_s2" / "case.toml.in").read_text() == mod.case_text(
        "reference", 2, 160.0)


def test_the_reference_integrates_the_squeeze_implicitly_and_explicit_is_its_variant(study):
    mod, _ = study
    assert 'squeeze = "implicit"' in mod.case_text("reference", 1, 160.0)
    assert 'squeeze = "explicit"' in mod.case_text("explicit", 1, 160.0)
    assert mod.VARIANTS["explicit"][1] == "reference"
    for variant, (change, against) in mod.VARIANTS.items():
        if variant != "explicit":
            assert 'squeeze = "implicit"' in mod.case_text(variant, 1, 160.0), variant


def test_one_seed_claims_no_band_and_no_verdict(study):
    mod, _ = study

    def runs(*velocities, t=100.0):
        return [{"die_velocity": v, "pressure_drop_total": 2.0, "extrudate_volume_fraction": 0.6,
                 "production_wall_time_s": t} for v in velocities]

    one = mod.compare({"reference": runs(0.1), "hmin0.02": runs(0.101, t=50.0)},
                      "hmin0.02", "reference")
    assert one["die_velocity_error"] == pytest.approx(0.01)
    assert one["seeds"] == 1 and one["within_5_percent"] is None
    assert one["cost_vs_reference"] == pytest.approx(0.5)
    two = mod.compare({"reference": runs(0.1, 0.1005), "hmin0.02": runs(0.101, 0.1015)},
                      "hmin0.02", "reference")
    assert two["seeds"] == 2 and two["within_5_percent"] is True
    far = mod.compare({"reference": runs(0.1, 0.102), "hmin0.02": runs(0.11, 0.112)},
                      "hmin0.02", "reference")
    assert far["within_5_percent"] is False


def test_runs_of_machines_of_known_speed_are_costed_on_one_machine(study):
    mod, _ = study

    def runs(t, speed):
        return [{"die_velocity": 0.1, "pressure_drop_total": 2.0,
                 "extrudate_volume_fraction": 0.6, "production_wall_time_s": t,
                 "machine_speed": speed}]

    # the variant ran 2x longer on a machine half as fast: the same work
    slow = mod.compare({"reference": runs(100.0, [2.0e6, 2.0e6]),
                        "kn/4": runs(200.0, [1.0e6, 1.0e6])}, "kn/4", "reference")
    assert slow["cost_vs_reference"] == pytest.approx(1.0)
    assert slow["cost_basis"] == "machine speed"
    # one run of unknown machine: the wall times as measured, and said so
    raw = mod.compare({"reference": runs(100.0, None), "kn/4": runs(200.0, [1.0e6, 1.0e6])},
                      "kn/4", "reference")
    assert raw["cost_vs_reference"] == pytest.approx(2.0) and raw["cost_basis"] == "wall time"


def test_runs_stored_without_a_speed_are_indexed_once(study, tmp_path):
    mod, _ = study
    store = tmp_path / "store"
    # a record of an older script: no speed, no revision (it is revision 1)
    (store).mkdir()
    (store / "coupled_s1.json").write_text(json.dumps(
        {"case": "seed = 1\n", "summary": {"die_velocity": 0.1}}))
    old = mod.stored(store, "coupled_s1", "seed = 1\n")
    assert old["machine_speed"] is None and old["revision"] == 1
    mod.main(["--out", str(tmp_path / "runs"), "--store", str(store),
              "--index-runs", "coupled_s1"])
    indexed = mod.stored(store, "coupled_s1", "seed = 1\n")
    # indexing adds the speed and keeps the revision the run was made with
    assert indexed["machine_speed"] == [2.0e6] and indexed["revision"] == 1
    with pytest.raises(SystemExit, match="already"):
        mod.main(["--out", str(tmp_path / "runs"), "--store", str(store),
                  "--index-runs", "coupled_s1"])
    with pytest.raises(SystemExit, match="no stored run"):
        mod.main(["--out", str(tmp_path / "runs"), "--store", str(store),
                  "--index-runs", "cells1_s1"])


def test_a_variant_is_compared_with_the_reference_of_its_revision(study, tmp_path):
    """After a fix the reference is rerun and its older runs kept aside
    (reference_sK.r1.json): a variant made before the fix is compared with
    them, not with the rerun (the fix would count as the variant's error),
    and the rerun against them gives what the fix changed."""
    mod, _ = study
    store = tmp_path / "store"

    def keep(name, variant, seed, v, t, revision, suffix=""):
        mod.store_run(store, name + suffix, mod.case_text(variant, seed, 160.0),
                      {"die_velocity": v, "pressure_drop_total": 2.0,
                       "extrudate_volume_fraction": 0.6, "production_wall_time_s": t},
                      None, revision=revision)

    for seed, v in ((1, 0.10), (2, 0.12)):
        keep(f"reference_s{seed}", "reference", seed, v, 100.0, 1, ".r1")
        keep(f"reference_s{seed}", "reference", seed, v + 0.05, 300.0, 2)
        keep(f"depth3_s{seed}", "depth3", seed, v, 50.0, 1)
    results = mod.stored_results(store, 160.0)
    assert sorted(results) == ["depth3", "reference", "reference@r1"]
    assert mod.revisions(results["reference@r1"]) == [1]
    row = next(r for r in mod.chart_rows(results) if r["variant"] == "depth3")
    assert row["die_velocity_error"] == pytest.approx(0.0)
    assert row["cost_vs_reference"] == pytest.approx(0.5)       # against the r1 reference's
    assert row["revision"] == row["against_revision"] == [1]
    shift = mod.compare(results, "reference", "reference@r1")
    assert shift["die_velocity_error"] == pytest.approx(0.05 / 0.11)
    assert shift["against_revision"] == [1] and shift["revision"] == [2]
    # with nothing kept of its revision the row is mixed, and says so
    for seed in (1, 2):
        (store / f"reference_s{seed}.r1.json").unlink()
    mixed = mod.chart_rows(mod.stored_results(store, 160.0))[0]
    assert mixed["revision"] == [1] and mixed["against_revision"] == [2]


def test_a_run_of_an_older_revision_runs_again_and_is_kept_aside(study, tmp_path):
    mod, calls = study
    out, store = tmp_path / "runs", tmp_path / "store"
    out.mkdir()
    text = mod.case_text("reference", 1, 160.0)
    mod.store_run(store, "reference_s1", text, {"die_velocity": 0.5}, None, revision=1)
    again = mod.run_one(out, store, "reference", 1, 160.0)
    assert len(calls) == 1 and again["revision"] == mod.REVISION
    kept = json.loads((store / "reference_s1.r1.json").read_text())
    assert kept["summary"] == {"die_velocity": 0.5} and kept["revision"] == 1
    results = mod.stored_results(store, 160.0)
    assert results["reference@r1"][0]["die_velocity"] == 0.5
    assert results["reference"][0]["revision"] == mod.REVISION
    # read, not rerun, once it is of this revision
    mod.run_one(out, store, "reference", 1, 160.0)
    assert len(calls) == 1


def test_a_reference_rerun_in_part_splits_by_revision(study, tmp_path):
    """One reference seed rerun after a fix, the other not yet: the rerun
    seed is the reference, both old ones its revision-1 runs (the variants
    of revision 1 are compared with those), none counted twice."""
    mod, _ = study
    store = tmp_path / "store"
    for seed in (1, 2):
        mod.store_run(store, f"reference_s{seed}", mod.case_text("reference", seed, 160.0),
                      {"die_velocity": 0.1 * seed}, None, revision=1)
    mod.store_run(store, "reference_s1", mod.case_text("reference", 1, 160.0),
                  {"die_velocity": 0.5}, None, revision=2)
    results = mod.stored_results(store, 160.0)
    assert [s["die_velocity"] for s in results["reference"]] == [0.5]
    assert [s["die_velocity"] for s in results["reference@r1"]] == [0.1, 0.2]


def test_the_chart_is_rebuilt_from_the_store_without_running(study, tmp_path, monkeypatch):
    mod, calls = study
    store = tmp_path / "store"
    written = {}
    monkeypatch.setattr(mod, "chart", lambda rows, path: written.setdefault("rows", rows))
    monkeypatch.setattr(mod, "ROOT", tmp_path)
    (tmp_path / "benchmarks").mkdir()
    for seed in (1, 2):
        for v, dv in (("reference", 0.1), ("depth3", 0.11)):
            mod.store_run(store, mod.run_name(v, seed), mod.case_text(v, seed, 160.0),
                          {"die_velocity": dv * seed, "pressure_drop_total": 2.0,
                           "extrudate_volume_fraction": 0.6, "production_wall_time_s": 10.0},
                          None, revision=1)        # older than this revision: not rerun
    mod.main(["--out", str(tmp_path / "runs"), "--store", str(store), "--chart"])
    assert calls == [] and not (tmp_path / "runs").exists()
    assert [r["variant"] for r in written["rows"]] == ["depth3"]
    assert written["rows"][0]["die_velocity_error"] == pytest.approx(0.1)


def test_a_failed_run_does_not_cancel_the_others(study, tmp_path, monkeypatch):
    """One run failing (here: another run under way into its directory, exit 2)
    leaves the others to run and be stored; the script names it and exits 1."""
    import subprocess

    mod, calls = study
    store = tmp_path / "store"
    monkeypatch.setattr(mod, "chart", lambda rows, path: None)
    monkeypatch.setattr(mod, "ROOT", tmp_path)
    (tmp_path / "benchmarks").mkdir()
    honest = mod.subprocess.run

    def flaky(cmd, check):
        if "reference_s2.toml" in " ".join(map(str, cmd)):
            raise subprocess.CalledProcessError(2, cmd)
        honest(cmd, check)
        summary = Path(cmd[cmd.index("--out") + 1]) / "summary.json"
        summary.write_text(json.dumps({**json.loads(summary.read_text()),
                                       "pressure_drop_total": 2.0, "production_wall_time_s": 9.0,
                                       "extrudate_volume_fraction": 0.5}))

    monkeypatch.setattr(mod.subprocess, "run", flaky)
    with pytest.raises(SystemExit, match="failed: reference_s2"):
        mod.main(["--out", str(tmp_path / "runs"), "--store", str(store), "--seeds", "1", "2",
                  "--only", "depth3", "--workers", "1"])
    # the jobs after the failed one ran and were stored
    stored = sorted(p.stem for p in store.glob("*.json"))
    assert stored == ["depth3_s1", "depth3_s2", "reference_s1"]
    assert [c[0] for c in calls] == ["reference_s1.toml", "depth3_s1.toml", "depth3_s2.toml"]


def _window_run(run, text, die_velocity, pressure, start=79.95058832870417):
    """A finished run's directory: its case, a summary and a time series
    whose rows after ``start`` are the averaging window, its times written
    as pastex writes them (10 significant digits: the row at ``start`` is
    written 1.3e-9 above it)."""
    run.mkdir(parents=True)
    (run / "case.toml.in").write_text(text)
    summary = {"die_velocity": float(sum(die_velocity) / len(die_velocity)),
               "pressure_drop_total": float(sum(pressure) / len(pressure)),
               "averaged_time": [start, start + 10.0 * len(die_velocity)]}
    (run / "summary.json").write_text(json.dumps(summary))
    lines = ["time,die_velocity,pressure_drop_total",
             f"{start - 10.0:.10g},9.9,99.0", f"{start:.10g},9.9,99.0"]    # before the window
    lines += [f"{start + 10.0 * (i + 1):.10g},{v},{p}"
              for i, (v, p) in enumerate(zip(die_velocity, pressure))]
    (run / "timeseries.csv").write_text("\n".join(lines) + "\n")
    return summary


def test_the_window_gives_a_run_of_one_seed_its_band(study, tmp_path):
    """The within-run error: the scatter of the means of consecutive pairs of the
    window's intervals, pooled over seeds, and the larger of it and the seeds'
    scatter taken; a variant of one seed is judged with it."""
    mod, _ = study
    import numpy as np

    v = [0.05, 0.06, 0.10, 0.08, 0.07, 0.11, 0.07, 0.06]
    p = [2.05, 1.95, 1.99, 1.89, 1.91, 1.92, 1.98, 1.99]
    store, out = tmp_path / "store", tmp_path / "runs"
    text = mod.case_text("reference", 1, 160.0)
    summary = _window_run(out / "reference_s1", text, v, p)
    window = mod.window_series(out / "reference_s1")
    assert window == {"die_velocity": v, "pressure_drop_total": p}     # only the window's rows
    pairs = np.array(v).reshape(4, 2).mean(axis=1)
    assert mod.window_stderr(v) == pytest.approx(pairs.std(ddof=1) / 2.0, rel=1e-12)
    assert np.isnan(mod.window_stderr(v[:3])) and np.isnan(mod.window_stderr(None))
    # a run stored before windows were kept gets its window from its run directory
    mod.store_run(store, "reference_s1", text, summary, [2.0e6])
    assert mod.stored(store, "reference_s1", text)["window"] is None
    mod.index_windows(store, out, ["reference_s1"])
    one = mod.stored(store, "reference_s1", text)
    assert one["window"] == window and one["machine_speed"] == [2.0e6]
    # ...but not from a run that is not the stored one
    other = _window_run(out / "reference_s2", mod.case_text("reference", 2, 160.0), v, p)
    mod.store_run(store, "reference_s2", mod.case_text("reference", 2, 160.0),
                  {**other, "die_velocity": 1.0}, [2.0e6])
    with pytest.raises(SystemExit, match="is not the stored run"):
        mod.index_windows(store, out, ["reference_s2"])
    # one seed: the within-run error, named so
    mean, se, basis = mod.runs_mean_se([one], "die_velocity")
    assert (mean, basis) == (pytest.approx(np.mean(v)), "within runs")
    assert se == pytest.approx(mod.window_stderr(v))
    # the extrudate's phi has no window: no band from one seed
    assert mod.runs_mean_se([{**one, "extrudate_volume_fraction": 0.5}],
                            "extrudate_volume_fraction")[2] == "none"
    # two seeds: the larger of the seeds' scatter and the pooled within-run errors
    quiet = {**one, "window": {"die_velocity": [0.08] * 8, "pressure_drop_total": [2.0] * 8}}
    far = {**quiet, "die_velocity": 0.2}
    mean, se, basis = mod.runs_mean_se([one, far], "die_velocity")
    assert basis == "seeds" and se == pytest.approx(abs(0.2 - np.mean(v)) / 2.0)
    near = {**quiet, "die_velocity": float(np.mean(v)) + 1e-4}
    mean, se, basis = mod.runs_mean_se([one, near], "die_velocity")
    assert basis == "within runs" and se == pytest.approx(mod.window_stderr(v) / 2.0)
    # a variant of one seed against the reference of one: a band, and a verdict
    results = {"reference": [one], "depth3": [{**one, "die_velocity": float(np.mean(v)) * 1.5,
                                               "production_wall_time_s": 1.0}]}
    results["reference"][0]["production_wall_time_s"] = 2.0
    row = mod.compare(results, "depth3", "reference")
    # the error a / b - 1 = 0.5 to first order: (sa / b)^2 + (a sb / b^2)^2
    se = mod.window_stderr(v)
    assert row["die_velocity_band"] == pytest.approx(
        3.0 * np.hypot(se, 1.5 * se) / np.mean(v))
    assert row["die_velocity_band_basis"] == ["within runs", "within runs"]
    assert row["seeds"] == 1 and row["within_5_percent"] is None     # straddles: unresolved
    # one seed can show a variant beyond the tolerance...
    results["depth3"][0]["die_velocity"] = float(np.mean(v)) * 3.0
    assert mod.compare(results, "depth3", "reference")["within_5_percent"] is False
    # ...but never within it: its band has no seed-to-seed part
    results["depth3"][0]["die_velocity"] = float(np.mean(v))
    quiet_v = {"die_velocity": [0.075] * 8, "pressure_drop_total": [2.0] * 8}
    for runs in results.values():
        runs[0]["window"] = quiet_v
        runs[0]["pressure_drop_total"] = 2.0
    row = mod.compare(results, "depth3", "reference")
    assert row["die_velocity_band"] == 0.0 and row["pressure_drop_total_band"] == 0.0
    assert row["within_5_percent"] is None
    assert mod.verdict(row, "die_velocity", 0.05) == "unresolved"
    assert mod.verdict({**row, "seeds": 2}, "die_velocity", 0.05) == "within"
