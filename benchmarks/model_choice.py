"""Model choice, measured: the error of each simplification against its wall time.

The reference is a small die at the seed's Case A settings (``examples/
seed_die.toml``'s physics: mu_p = 1, mu_w = 0, eta_f = 0.05, kn = 1e4, full
lubrication with h_min = 0.001 d_ij and h_max = 0.05 d_ij, St <= 0.1, depth
5 d, billet phi_0 = 0.5, force drive F = 1) on the small die's outline (W0
24 d, barrel 36 d, W 8 d, die land 8 d), with the squeeze integrated
backward in time (``lubrication.squeeze = "implicit"``, docs/time-step.md:
the same forces, a contact-limited step 19x the explicit one at h_min 0.001
on a die; 0.02% in eta_r in steady shear, 1.5% in die velocity on the tiny
die). Every variant keeps that integrator, so each measures its physics
alone, and one, ``explicit``, measures the integrator. Each variant changes
one thing:

* ``chapter2``: the seed's chapter-2 lubrication (``model = "simple"``)
* ``depth3``: depth 3 d
* ``hmin0.005``, ``hmin0.02``: h_min 0.005 and 0.02 d_ij (with the squeeze
  explicit the step is lubrication-limited and these were the big savings;
  implicit, the step is the contact's and they save little)
* ``kn/4``: kn = 2.5e3
* ``st0.01``: St <= 0.01 (more complete than the reference: how far the
  seed's St is from the limit); ``st0.3``: St <= 0.3 (heavier particles, a
  step 1.7x longer)
* ``cheap``: h_min 0.02, depth 3, chapter-2 lubrication together
* ``affordable``: depth 3, kn/4 and h_min 0.02 together, the settings that
  bring the seed-size die's estimate 18.7x below its explicit-squeeze one
* ``lean``: depth 3, kn/4 and St 0.3 together, h_min kept at 0.001
* ``explicit``: the squeeze integrated with the other forces (the seed's
  integrator): the step lubrication-limited, ~5x the reference's cost

and, coupled (``[coupling] enabled = true``, implicit scheme), ``coupled``
at the default permeability (migration number Pi ~0.1), ``coupled_k100`` at
100x (Pi ~25) and ``coupled_k0.005`` at 1/200 (Pi ~6e-4, where ``pastex
advise`` recommends the uncoupled model; coupling interval 30) against the
uncoupled reference, ``cells1`` with 1 d pressure cells against
``coupled``'s 2 d.

Each run is a ``pastex run`` child, kept in ``--out`` (a killed run
continues from its latest checkpoint). A finished run's case and summary go
to ``benchmarks/model_choice_runs/NAME.json`` (``--store``), which is kept
with the code: a run whose case is stored is read, not rerun, so the study
can be split over machines and sessions that do not share ``--out``, a few
runs at a time (``--only``, ``--seeds``; ``--missing`` lists what is left
with ``pastex advise``'s estimate of each). A stored run made before a fix
that changed the runs (an older :data:`REVISION`) is run again when asked
for, and its record kept aside as ``NAME.rN.json``: until every variant is
rerun, each is compared with the reference runs of its own revision.
Error of a variant = (mean over seeds - reference mean) / reference mean of
the die velocity, the total pressure drop and the extrudate volume fraction,
with its 3-standard-error band (the two means' standard errors combined;
each the larger of its scatter over seeds and its runs' within-run errors
pooled, :func:`runs_mean_se`: a row of one seed has a band from its window);
cost = production wall time over the reference's, each scaled by its
machine's speed where every run involved has it stored (the median of three
``pastex advise`` probes of the reference's force field, before and after the
run; the store is filled on different machines), else as measured, and
``cost_basis`` says which. Writes ``docs/figures/model_choice.png`` and
``benchmarks/model_choice.json``; the last stdout line is JSON.

The run length matters: at 8 time units (the CI die's length) the
reference's paste had barely reached the die exit (0 and 4.4 d^3 extruded of
the 9.2 d^3 the averages need; die velocity 0.08 and 0.14 over seeds 1 and
2, not steady; 14 min a run with the other core busy): the averages must
span a die transit, L / V_die ~ 80 time units here, so the default is 160,
about 4.5 h a reference run on this machine with the squeeze explicit. Not
run in full yet.

Usage::

    python benchmarks/model_choice.py --out runs/model_choice [--seeds 1 2 3]
        [--workers 2] [--only hmin0.02 cheap ...] [--duration 160] [--missing]
        [--chart]
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from pastex.case import derived_case
from pastex.model_choice import verdict
from pastex.scenes.common import window_stderr

ROOT = Path(__file__).resolve().parent.parent
BASE = ROOT / "examples" / "small_die.toml"

#: the reference: the seed's Case A physics on the small die's outline
REFERENCE = {
    "die": {"preset": "small", "depth": 5.0, "wall_friction": 0.0},
    "paste": {"fill_fraction": 0.5},
    "contact": {"stiffness": 1.0e4, "friction": 1.0},
    "lubrication": {"viscosity": 0.05, "model": "full", "h_min": 0.001, "h_max": 0.05,
                    "squeeze": "implicit"},
    "drive": {"kind": "force", "force": 1.0},
    "time": {"stokes_max": 0.1},
    "coupling": {"enabled": False},
}

#: variant -> (the tables it changes, the run it is compared with)
VARIANTS = {
    "reference": ({}, None),
    "chapter2": ({"lubrication": {"model": "simple"}}, "reference"),
    "depth3": ({"die": {"depth": 3.0}}, "reference"),
    "hmin0.005": ({"lubrication": {"h_min": 0.005}}, "reference"),
    "hmin0.02": ({"lubrication": {"h_min": 0.02}}, "reference"),
    "kn/4": ({"contact": {"stiffness": 2.5e3}}, "reference"),
    "st0.01": ({"time": {"stokes_max": 0.01}}, "reference"),
    # heavier particles: the step ~ sqrt(m), 1.7x longer (the seed's St <= 0.1
    # argues inertia away; this measures what 0.3 keeps)
    "st0.3": ({"time": {"stokes_max": 0.3}}, "reference"),
    "cheap": ({"lubrication": {"h_min": 0.02, "model": "simple"}, "die": {"depth": 3.0}},
              "reference"),
    # the candidate for the seed-size die (pastex advise on examples/seed_die.toml
    # with these: 6.9e5 s, 18.7x below the 1.3e7 s of the explicit squeeze)
    "affordable": ({"die": {"depth": 3.0}, "contact": {"stiffness": 2.5e3},
                    "lubrication": {"h_min": 0.02}}, "reference"),
    # the seed-size die's other candidate, h_min kept: depth 3, kn/4, St 0.3
    # (pastex advise on examples/seed_die.toml with these: 14x below its
    # explicit-squeeze estimate in one side-by-side run)
    "lean": ({"die": {"depth": 3.0}, "contact": {"stiffness": 2.5e3},
              "time": {"stokes_max": 0.3}}, "reference"),
    "coupled": ({"coupling": {"enabled": True}}, "reference"),
    "coupled_k100": ({"coupling": {"enabled": True, "permeability_scale": 100.0}},
                     "reference"),
    # small Pi: k / 200 (Pi ~6e-4, below advise's 1e-3 for uncoupled), the
    # coupling interval 30, the one N the stability map holds at every k and
    # cell size (k ~2e-5 d^2 here; N = 10 oscillates there at 2 d cells). Its
    # seed 1 failed on 25 December at t = 139.9 (a sphere through the barrel
    # wall in one of the kinetic spikes at each refill; benchmarks/RESULTS.md)
    "coupled_k0.005": ({"coupling": {"enabled": True, "permeability_scale": 0.005,
                                     "interval": 30}}, "reference"),
    "cells1": ({"coupling": {"enabled": True, "cell_size": 1.0}}, "coupled"),
    # not a simplification of the physics: the reference's model with the
    # squeeze integrated with the other forces (lubrication-limited step)
    "explicit": ({"lubrication": {"squeeze": "explicit"}}, "reference"),
}
#: what each variant is to the reference: a simplification a user may choose
#: for speed (``pastex advise`` recommends among these), a more complete model
#: (how far the reference is from the limit), the integrator, or the coupling
KINDS = {"st0.01": "more complete", "explicit": "integrator", "coupled": "coupling",
         "coupled_k100": "coupling", "coupled_k0.005": "coupling", "cells1": "coupling"}
#: held while this process probes the machine: LAMMPS instances made in two
#: threads at once rejected a valid pair_style ('Illegal pair_style command')
_PROBING = threading.Lock()
#: where finished runs are kept with the code (case text and summary)
STORE = ROOT / "benchmarks" / "model_choice_runs"
#: the chart's verdicts as ``pastex advise`` reads them (pastex.model_choice)
ADVICE_DATA = ROOT / "pastex" / "data" / "model_choice.json"
TOLERANCE = 0.05
METRICS = ("die_velocity", "pressure_drop_total", "extrudate_volume_fraction")
#: bumped when a fix in pastex changes the trajectories of these runs; each
#: stored run keeps the revision it was made with (none stored: 1).
#: 2: the force drive's box refilled every drive.refill_period (it was
#: once an interval) and clear of the walls (it overlapped them); the first
#: runs of it (code of 0c34ec5) refilled a box less than one small sphere
#: short too (72dddef skips those): at most a sphere a refill apart
REVISION = 2
#: the figures whose averaging window is kept with each run (its per-interval
#: values from timeseries.csv) for the within-run standard error
WINDOW_METRICS = METRICS[:2]


def merged(base: dict, change: dict) -> dict:
    out = {k: dict(v) for k, v in base.items()}
    for table, keys in change.items():
        out.setdefault(table, {}).update(keys)
    return out


def case_text(variant: str, seed: int, duration: float) -> str:
    tables = merged(REFERENCE, VARIANTS[variant][0])
    tables.setdefault("run", {}).update({"duration": duration, "intervals": 16,
                                         "average_from": 0.5, "field_frames": 0})
    text = derived_case(BASE, **tables)
    lines = [ln for ln in text.splitlines() if not ln.startswith("seed =")]
    return f"seed = {seed}\n" + "\n".join(lines) + "\n"


def run_name(variant: str, seed: int) -> str:
    return f"{variant.replace('/', '_')}_s{seed}"


def stored(store: Path, name: str, text: str, revision: int | None = None) -> dict | None:
    """The stored summary of run ``name``, if its stored case is ``text``
    (and, given a ``revision``, it was made with that one)."""
    path = store / f"{name}.json"
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    if record["case"] != text or (revision is not None
                                  and record.get("revision", 1) != revision):
        return None
    # the machine's speed when the run was made, where it was measured
    speeds = (record.get("machine_speed") or {}).get("particle_steps_per_cpu_s")
    return {**record["summary"], "machine_speed": speeds, "revision": record.get("revision", 1),
            "window": record.get("window")}


def window_series(run_dir: Path) -> dict | None:
    """The averaging window's per-interval values of :data:`WINDOW_METRICS`
    in a finished run's ``timeseries.csv`` (the rows after the summary's
    ``averaged_time[0]``, the last row before the window; the file keeps 10
    significant digits, hence the relative margin); None without them."""
    import csv

    summary = json.loads((run_dir / "summary.json").read_text())
    start = (summary.get("averaged_time") or [None])[0]
    path = run_dir / "timeseries.csv"
    if start is None or not path.is_file():
        return None
    with path.open(newline="") as f:
        rows = [r for r in csv.DictReader(f)
                if float(r["time"]) > float(start) * (1.0 + 1e-7) + 1e-12]
    if not rows or any(m not in rows[0] for m in WINDOW_METRICS):
        return None
    return {m: [float(r[m]) if r[m] not in ("", None) else math.nan for r in rows]
            for m in WINDOW_METRICS}


def machine_speed(duration: float, probes: int = 3) -> float:
    """This machine's speed now: the median of ``probes`` timed probes of the
    reference's force field (``pastex advise``'s probe, CPU clock) [particle-
    steps/s]. Stored with each run, it lets runs made on different machines
    (the store is filled over sessions) be costed against each other."""
    import tomllib

    from pastex.api import load_case
    from pastex.cost import probed_speed
    from pastex.scenes.extrusion import speed_inputs, time_step_plan

    case = load_case(tomllib.loads(case_text("reference", 1, duration)))
    inputs = speed_inputs(case, time_step_plan(case))
    with _PROBING:      # one LAMMPS at a time in this process (--workers threads)
        return float(np.median([probed_speed(*inputs) for _ in range(probes)]))


def store_run(store: Path, name: str, text: str, summary: dict, speeds,
              revision: int = REVISION, window: dict | None = None) -> None:
    """Keep a finished run's case, summary, the machine's speeds (before
    and after it, :func:`machine_speed`), the :data:`REVISION` it was made
    with and its averaging window (:func:`window_series`) in the store,
    atomically."""
    store.mkdir(parents=True, exist_ok=True)
    path = store / f"{name}.json"
    if path.is_file():
        # a run of an older revision is kept aside (NAME.rN.json), not lost:
        # the variants made with it are compared with it
        old = json.loads(path.read_text())
        if old.get("revision", 1) != revision and old["case"] == text:
            path.replace(store / f"{name}.r{old.get('revision', 1)}.json")
    record = {"case": text, "summary": summary, "revision": revision}
    if speeds:
        record["machine_speed"] = {"particle_steps_per_cpu_s": [float(s) for s in speeds],
                                   "measured": time.strftime("%Y-%m-%dT%H:%M:%S")}
    if window:
        record["window"] = window
    write_record(store, name, record)


def write_record(store: Path, name: str, record: dict) -> None:
    """Write a run's record into the store atomically (write, then rename)."""
    tmp = store / f".{name}.json.tmp"
    tmp.write_text(json.dumps(record, indent=1) + "\n")
    tmp.replace(store / f"{name}.json")


def run_one(out: Path, store: Path, variant: str, seed: int, duration: float) -> dict:
    """One run (or its stored result)."""
    name = run_name(variant, seed)
    text = case_text(variant, seed, duration)
    known = stored(store, name, text, revision=REVISION)
    if known is not None:
        return known
    target = out / name
    marker = target / "case.toml.in"    # the case the finished run ran
    speeds = []                         # the machine's, before and after the run
    if not ((target / "summary.json").is_file() and marker.is_file()
            and marker.read_text() == text):
        case = out / f"{name}.toml"
        part = out / f"{name}.part"
        if case.is_file() and case.read_text() != text and part.exists():
            shutil.rmtree(part)     # a killed run of another case: not resumed
        case.write_text(text)
        speeds.append(machine_speed(duration))
        if not (part / "summary.json").exists():
            # --resume: a run killed (end of a session, a time limit) continues from
            # its latest checkpoint (every 10 min, docs/checkpoint.md), not from zero
            subprocess.run([sys.executable, "-m", "pastex", "run", str(case), "--out",
                            str(part), "--quiet", "--resume"], check=True)
        (part / "case.toml.in").write_text(text)
        if target.exists():
            shutil.rmtree(target)
        part.rename(target)
        print(f"{name}: done", file=sys.stderr, flush=True)
        speeds.append(machine_speed(duration))
    summary = json.loads((target / "summary.json").read_text())
    window = window_series(target)
    store_run(store, name, text, summary, speeds, window=window)
    return {**summary, "machine_speed": speeds or None, "revision": REVISION, "window": window}


def index_windows(store: Path, out: Path, names) -> None:
    """Keep with stored runs that have none the averaging window of their
    run in ``out`` (a run stored by an older version of this script), where
    that run's case and summary are the stored ones."""
    for name in names:
        path, run = store / f"{name}.json", out / name
        if not path.is_file():
            raise SystemExit(f"--index-windows: no stored run {name!r} in {store}")
        record = json.loads(path.read_text())
        marker, summary = run / "case.toml.in", run / "summary.json"
        if not (marker.is_file() and summary.is_file()
                and marker.read_text() == record["case"]
                and json.loads(summary.read_text()) == record["summary"]):
            raise SystemExit(f"--index-windows: {run} is not the stored run {name}")
        window = window_series(run)
        if window is None:
            raise SystemExit(f"--index-windows: {run} has no averaging window to keep")
        write_record(store, name, {**record, "window": window})
        print(f"{name}: window of {len(window[WINDOW_METRICS[0]])} intervals kept",
              file=sys.stderr)


def index_runs(store: Path, names, duration: float) -> None:
    """Keep this machine's speed, measured now, with stored runs that have
    none (runs made here by an older version of this script)."""
    records = {}
    for name in names:
        path = store / f"{name}.json"
        if not path.is_file():
            raise SystemExit(f"--index-runs: no stored run {name!r} in {store}")
        records[name] = json.loads(path.read_text())
        if records[name].get("machine_speed"):
            raise SystemExit(f"--index-runs: {name} has its machine's speed already")
    speed = machine_speed(duration)
    for name, record in records.items():
        store_run(store, name, record["case"], record["summary"], [speed],
                  revision=record.get("revision", 1))
        print(f"{name}: machine speed {speed:.3g} particle-steps/s", file=sys.stderr)


def missing(store: Path, jobs, duration: float) -> list[dict]:
    """The runs not in the store, each with ``pastex advise``'s estimate [s]."""
    import tomllib

    import pastex

    rows = []
    for variant, seed in jobs:
        name, text = run_name(variant, seed), case_text(variant, seed, duration)
        if stored(store, name, text, revision=REVISION) is None:
            advice = pastex.advise(tomllib.loads(text))
            rows.append({"run": name, "estimated_wall_time_s": advice.get("estimated_wall_time_s")})
    return rows


def mean_se(values) -> tuple[float, float]:
    x = np.array([v for v in values if v is not None and math.isfinite(v)], float)
    if x.size == 0:
        return math.nan, math.nan
    # one seed has no standard error: nan, so that no band is claimed
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else math.nan


def runs_mean_se(runs: list[dict], metric: str) -> tuple[float, float, str]:
    """Mean of ``metric`` over the runs (seeds), its standard error and where
    that error comes from.

    Two estimates: the scatter over seeds (:func:`mean_se`), and, where every
    run kept its window (:data:`WINDOW_METRICS`), the runs' within-run errors
    (:func:`pastex.scenes.common.window_stderr`) pooled, sqrt(sum se_i^2) / n. The larger is taken:
    the seeds' scatter also holds what the initial packings leave in a run
    (the billet's transit is ~10 runs long), the within-run error is the one
    a single seed has. Returns ``(mean, se, basis)``, basis "seeds",
    "within runs" or "none" (se nan).
    """
    mean, between = mean_se(s.get(metric) for s in runs)
    # the runs the mean is over (mean_se leaves out a run without the figure)
    runs = [s for s in runs if s.get(metric) is not None and math.isfinite(s[metric])]
    within = math.nan
    if metric in WINDOW_METRICS and runs and all(s.get("window") for s in runs):
        se = np.array([window_stderr(s["window"].get(metric)) for s in runs])
        if np.all(np.isfinite(se)):
            within = float(math.sqrt(float((se ** 2).sum())) / len(runs))
    if math.isfinite(between) and not within > between:
        return mean, between, "seeds"
    if math.isfinite(within):
        return mean, within, "within runs"
    return mean, math.nan, "none"


def cost(runs: list[dict], reference: list[dict]) -> dict:
    """Cost of ``runs`` over the ``reference``'s: production wall times, each
    scaled to one machine's speed where every run has its machine's speed
    stored (wall time x speed: the particle-steps the run's time was worth);
    else the wall times as measured (``cost_basis`` says which: the store is
    filled over sessions, and a session may run on another machine)."""
    both = runs + reference
    if all(s.get("machine_speed") for s in both):
        work = [s["production_wall_time_s"] * float(np.mean(s["machine_speed"])) for s in both]
        ratio = np.mean(work[:len(runs)]) / np.mean(work[len(runs):])
        return {"cost_vs_reference": float(ratio), "cost_basis": "machine speed"}
    t = np.mean([s["production_wall_time_s"] for s in runs])
    t_ref = np.mean([s["production_wall_time_s"] for s in reference])
    return {"cost_vs_reference": float(t / t_ref), "cost_basis": "wall time"}


def revisions(runs: list[dict]) -> list[int]:
    """The :data:`REVISION` s the runs were made with."""
    return sorted({int(s.get("revision", 1)) for s in runs})


def same_revision(results: dict, name: str, revs: list[int]) -> str:
    """The key of ``name``'s runs made with the revision(s) ``revs``: its
    current runs, or the ones kept aside (``NAME@rN``) when it was rerun
    after a fix; its current runs when none match (the row is mixed)."""
    if name in results and revisions(results[name]) == revs:
        return name
    if len(revs) == 1 and f"{name}@r{revs[0]}" in results:
        return f"{name}@r{revs[0]}"
    return name


def compare(results: dict, variant: str, against: str) -> dict:
    """A variant's errors against the runs it is compared with, and its
    cost against the reference's, both of the variant's revision where
    they were kept (a fix between them would be counted as its error)."""
    revs = revisions(results[variant])
    against_key = same_revision(results, against, revs)
    reference_key = same_revision(results, "reference", revs)
    row = {"variant": variant, "against": against}
    for m in METRICS:
        a, sa, basis_a = runs_mean_se(results[variant], m)
        b, sb, basis_b = runs_mean_se(results[against_key], m)
        row[f"{m}_error"] = (a - b) / b if b else math.nan
        # the error a / b - 1 to first order: (sa / b)^2 + (a sb / b^2)^2
        row[f"{m}_band"] = 3.0 * math.hypot(sa, a / b * sb) / abs(b) if b else math.nan
        # where each side's standard error comes from (runs_mean_se)
        row[f"{m}_band_basis"] = [basis_a, basis_b]
    t = np.mean([s["production_wall_time_s"] for s in results[variant]])
    row["wall_time_s"] = float(t)
    row.update(cost(results[variant], results[reference_key]))
    row["revision"] = revs
    row["against_revision"] = revisions(results[against_key])
    row["seeds"] = min(len(results[variant]), len(results[against_key]))
    # runs whose averaging window drifts (pastex's steadiness test): their
    # error is a transient's, not a steady state's
    row["steady_runs"] = sum(bool(s.get("steady")) for s in results[variant])
    row["runs"] = len(results[variant])
    # judged only with a band on both figures; one seed (a band from its
    # window alone: 3 degrees of freedom, no seed-to-seed part) may show a
    # variant beyond the tolerance, never within it (verdict)
    judged = [verdict(row, m, TOLERANCE) for m in METRICS[:2]]
    row["within_5_percent"] = (all(v == "within" for v in judged)
                               if all(math.isfinite(row[f"{m}_band"]) for m in METRICS[:2])
                               and row["seeds"] > 1 else
                               (False if "beyond" in judged else None))
    return row


def stored_results(store: Path, duration: float) -> dict:
    """Every run in the store of this benchmark's cases at ``duration``:
    ``{variant: [summary, ...]}`` in seed order, whatever seeds were run (a
    run whose stored case is not today's is left out). Runs of the newest
    revision a variant has are ``variant``; its runs of older ones, kept
    aside when they were rerun (``NAME_sK.rN.json``) or not rerun yet, are
    ``"variant@rN"`` (one run per seed and revision)."""
    out = {}
    for v in VARIANTS:
        prefix = run_name(v, 0)[:-1]            # "kn_4_s"
        by_revision: dict[int, dict[int, dict]] = {}
        for f in sorted(store.glob(f"{prefix}*.json")):
            seed, _, rev = f.stem[len(prefix):].partition(".r")
            if not seed.isdigit() or not (rev.isdigit() or not rev):
                continue
            x = stored(store, f.stem, case_text(v, int(seed), duration))
            if x is not None:
                by_revision.setdefault(int(x["revision"]), {}).setdefault(int(seed), x)
        for i, rev in enumerate(sorted(by_revision, reverse=True)):
            runs = [by_revision[rev][seed] for seed in sorted(by_revision[rev])]
            out[v if i == 0 else f"{v}@r{rev}"] = runs
    return out


def chart_rows(results: dict) -> list[dict]:
    """One row per variant with runs, against its comparison's runs."""
    def comparable(v):
        revs = revisions(results[v])
        return all(same_revision(results, name, revs) in results
                   for name in (VARIANTS[v][1], "reference"))

    return [compare(results, v, VARIANTS[v][1]) for v in VARIANTS
            if v in results and VARIANTS[v][1] is not None and comparable(v)]


def resolution(reference: list[dict]) -> dict:
    """The reference's own 3-standard-error band (:func:`runs_mean_se`: its
    seeds' scatter or, if larger, its runs' windows), relative to its mean,
    per metric: what a variant's error can be resolved to (its band is at
    least this over sqrt(2) with as many seeds)."""
    out = {}
    for m in METRICS[:2]:
        mean, se, _ = runs_mean_se(reference, m)
        out[m] = 3.0 * se / abs(mean) if mean and math.isfinite(se) else None
    return out


def advice_data(rows: list[dict], duration: float, reference: list[dict]) -> dict:
    """The chart as ``pastex advise`` reads it: each row with its changes and kind,
    figures without a value (no band: one seed and no window) as None, and the reference's
    own band (:func:`resolution`)."""
    def finite(x):
        return x if not isinstance(x, float) or math.isfinite(x) else None

    return {
        "reference_band": resolution(reference),
        "reference_seeds": len(reference),
        "measured_on": ("the small die's outline (W0 24 d, barrel 36 d, W 8 d, die land 8 d) "
                        "at the seed's Case A physics (mu_p 1, eta_f 0.05, kn 1e4, full "
                        "lubrication h_min 0.001 d_ij, St 0.1, depth 5 d, phi_0 0.5, force "
                        f"drive F = 1), {duration:g} time units, {len(reference)} seeds of "
                        "the reference"),
        "duration": duration,
        "tolerance": TOLERANCE,
        "metrics": list(METRICS[:2]),
        "reference": REFERENCE,
        "rows": [{**{k: finite(x) for k, x in r.items()},
                  "kind": KINDS.get(r["variant"], "simplification"),
                  "changes": VARIANTS[r["variant"]][0]} for r in rows],
    }


#: one marker per variant row with the 20 colours of tab20: no two rows look alike
MARKERS = "osD^v<>p*hXPd8H"


def chart(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, FormatStrFormatter, NullLocator

    legend_rows = math.ceil((len(rows) + 1) / 2)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6 + 0.2 * legend_rows), sharex=True)
    costs = [r["cost_vs_reference"] for r in rows] or [1.0]
    ticks = [t for t in (0.1, 0.2, 0.3, 0.5, 0.7, 1, 2, 3, 5, 10)
             if 0.7 * min(costs) <= t <= 1.4 * max(costs)]
    for ax, m, label in zip(axes, METRICS[:2], ("die velocity", "total pressure drop")):
        # one colour and marker per variant, the same in both panels (variants
        # of nearly one cost would hide each other's labels)
        # hollow: not every run of the variant was steady (a transient's error);
        # a row without a band (one seed, no window kept) has no bar, one of
        # one seed a bar from its window alone: the label says which
        for i, r in enumerate(rows):
            steady = r["steady_runs"] == r["runs"]
            notes = ([] if steady else
                     [f"unsteady: {r['runs'] - r['steady_runs']} of {r['runs']} runs"])
            if not math.isfinite(r[f"{m}_band"]):
                notes.append(f"{r['seeds']} seed{'s' if r['seeds'] > 1 else ''}, no bar")
            elif r["seeds"] < 2:
                notes.append("1 seed, bar within the run")
            if r["revision"] != [REVISION]:
                notes.append("before the refill fix" if r["revision"] == [1] else
                             f"revisions {r['revision']}")
            if r["against_revision"] != r["revision"]:
                notes.append(f"against revision {r['against_revision']}")
            ax.errorbar(r["cost_vs_reference"], 100 * r[f"{m}_error"],
                        yerr=100 * r[f"{m}_band"], fmt=MARKERS[i % len(MARKERS)], capsize=3,
                        color=plt.get_cmap("tab20")(i % 20), mfc=None if steady else "none",
                        label=r["variant"] + (f" ({'; '.join(notes)})" if notes else ""))
        ax.axhspan(-5, 5, color="0.9", zorder=0, label="within 5%")
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xscale("log")
        ax.set_xlim(0.7 * min(costs), 1.4 * max(costs))
        ax.xaxis.set_major_locator(FixedLocator(ticks))
        ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.xaxis.set_minor_locator(NullLocator())
        basis = {r["cost_basis"] for r in rows}
        ax.set_xlabel("production wall time / reference's [-]" + (
            "" if basis == {"machine speed"} else
            "\n(machines of unknown speed: wall times as measured)"))
        ax.set_ylabel(f"{label} error [%]")
        ax.set_title(f"{label} against the reference", fontsize=10)
    # one legend for both panels, below them (inside, it hid markers)
    handles, labels = axes[0].get_legend_handles_labels()
    # two columns: the labels carry their notes (steadiness, seeds, revision)
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle("Model choice on the small die at the seed's Case A settings\n"
                 "(mean over seeds; 3-SE bars, from the seeds' scatter or, if larger, the runs' "
                 "own windows; hollow: runs not steady)", fontsize=11)
    fig.tight_layout(rect=(0, 0.2 * legend_rows / (4.6 + 0.2 * legend_rows) + 0.01, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="directory the runs are kept in")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=160.0, help="run.duration [time]")
    ap.add_argument("--only", nargs="+", choices=list(VARIANTS), default=list(VARIANTS),
                    help="variants to run (with what they are compared against)")
    ap.add_argument("--store", type=Path, default=STORE,
                    help="where finished runs are kept (case and summary, one JSON each)")
    ap.add_argument("--missing", action="store_true",
                    help="list the runs not in the store with their estimates, run nothing")
    ap.add_argument("--chart", action="store_true",
                    help="rebuild the chart and its JSON from the store, run nothing")
    ap.add_argument("--index-runs", nargs="+", metavar="RUN",
                    help="measure this machine's speed now and keep it with these stored "
                    "runs (e.g. coupled_s1) that have none: only for runs made on this "
                    "machine, this session; run nothing")
    ap.add_argument("--index-windows", nargs="+", metavar="RUN",
                    help="keep with these stored runs (e.g. reference_s1) the averaging "
                    "window of their run in --out, for the within-run error; run nothing")
    args = ap.parse_args(argv)
    if args.index_runs:
        index_runs(args.store, args.index_runs, args.duration)
        return
    if args.index_windows:
        index_windows(args.store, args.out, args.index_windows)
        return
    wanted = set(args.only)
    for v in list(wanted):
        while VARIANTS[v][1] is not None:
            v = VARIANTS[v][1]
            wanted.add(v)
    jobs = [(v, s) for v in VARIANTS if v in wanted for s in args.seeds]
    if args.missing:
        rows = missing(args.store, jobs, args.duration)
        for r in rows:
            print(f"{r['run']}: {r['estimated_wall_time_s'] / 60:.0f} min estimated")
        print(json.dumps({"missing": rows, "estimated_cpu_time_s": sum(
            r["estimated_wall_time_s"] for r in rows)}))
        return
    failed = []
    if not args.chart:
        args.out.mkdir(parents=True, exist_ok=True)

        def attempt(job):
            # a failed run (exit 3, another run under way into its directory)
            # does not cancel the queue: the others run and are stored, and
            # the script names the failures and exits 1 after the chart
            try:
                run_one(args.out, args.store, job[0], job[1], args.duration)
            except (subprocess.CalledProcessError, OSError) as exc:
                print(f"{run_name(*job)}: failed ({exc}); the other runs go on",
                      file=sys.stderr, flush=True)
                failed.append(run_name(*job))

        with ThreadPoolExecutor(args.workers) as pool:
            list(pool.map(attempt, jobs))
    # the chart holds every stored run of these cases, not only the ones run now
    # (each finished run is stored: the store is the whole record)
    results = stored_results(args.store, args.duration)
    rows = chart_rows(results)
    # the reference most rows were compared with (its band is what they resolve
    # to; a reference partly rerun after a fix is not yet theirs)
    keys = [same_revision(results, "reference", r["revision"]) for r in rows]
    reference = results[max(set(keys), key=keys.count) if keys else "reference"]
    chart(rows, ROOT / "docs" / "figures" / "model_choice.png")
    if args.store.resolve() == STORE.resolve():
        # what pastex advise reads: only from the store kept with the code
        ADVICE_DATA.write_text(json.dumps(advice_data(rows, args.duration, reference),
                                          indent=1) + "\n")
    # what a fix did to the reference: its rerun against the runs kept aside
    fixes = [compare(results, "reference", key) | {"against": key}
             for key in results if key.startswith("reference@r")]
    line = {"rows": rows, "reference_seeds": len(reference),
            "reference_reruns": fixes,
            "duration": args.duration,
            "cheapest_within_5_percent": min(
                (r for r in rows if r["within_5_percent"] and r["against"] == "reference"
                 and KINDS.get(r["variant"], "simplification") == "simplification"),
                key=lambda r: r["cost_vs_reference"], default={}).get("variant")}
    (ROOT / "benchmarks" / "model_choice.json").write_text(json.dumps(line, indent=1))
    print(json.dumps(line))
    if failed:
        raise SystemExit(f"failed: {', '.join(sorted(failed))} (the chart holds the others)")


if __name__ == "__main__":
    main()
