"""Die/velocity sweeps of the extrusion scene, written as a Benbow-Bridgwater CSV.

A sweep file (TOML) names an extrusion case (``case = "path.toml"`` or an
inline ``[case]`` table) with the ram drive and a ``[sweep]`` grid of die land
lengths and ram velocities (DESIGN section 7: dies of several L/W at shared
velocity levels, so each velocity gives a Bagley line). Each grid point is
the case with ``die.die_length``, ``drive.ram_velocity`` (and ``seed`` for a
replicate) overridden, run in its own worker process into
``DIR/points/L{L}_V{V}[_r{k}]/`` (written all-or-nothing, so a point
directory with a ``summary.json`` is a finished point). The sweep:

each point: build the case -> finished already? read its summary : run it in a
worker -> (when a point finishes) rewrite ``DIR/bb_data.csv`` atomically ->
print one progress line.

A second call with the same sweep reads the finished points and runs only
the missing (or failed) ones. ``bb_data.csv`` holds one row per finished
point in the columns ``pastex bb fit`` reads (``die_width [-]``,
``die_length [-]``, ``barrel_width [-]``, ``ram_velocity [-]``,
``pressure [-]``, ``replicate``) plus columns it ignores (the other pressure
measures, the measured die velocity, ``steady``, ``point_dir``...).
Lengths are in d, velocities in d/time and pressures in the case's stress
unit (all ``-`` to ``pastex bb fit``). A case with a ``[units]`` section
(docs/units.md) gets the same columns in SI instead (``die_width [m]``,
``ram_velocity [m/s]``, ``pressure [Pa]``...), so ``pastex bb fit`` reports
SI parameters; its levels may then be given as SI quantities too
(``ram_velocities = ["0.1 mm/s", "0.2 mm/s"]``).
"""

from __future__ import annotations

import contextlib
import copy
import csv
import io
import json
import logging
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pastex.errors import InputError, RunFailed

#: ``[sweep] pressure`` choice -> (how to get it from a summary, what it is)
PRESSURE_MEASURES = {
    "die_entry": "pressure -tr(sigma)/3 in the barrel-end region, upstream of the die entry "
                 "(summary pressure_drop_total - pressure_drop_barrel): the die's pressure "
                 "without the barrel friction",
    "die_entry_axial": "axial stress -sigma_xx in the barrel-end region (summary "
                       "axial_stress_drop_total - axial_stress_drop_barrel)",
    "ram": "ram force over the barrel cross-section (summary ram_pressure); includes the "
           "barrel wall friction",
}
DEFAULT_PRESSURE = "die_entry"

#: keys of the ``[sweep]`` table
SWEEP_KEYS = ("die_lengths", "ram_velocities", "workers", "replicates", "pressure", "coupling",
              "executor", "scheduler")

#: how long ``executor = "dask"`` waits for its scheduler [s]
DASK_CONNECT_TIMEOUT = 30.0

#: ``[sweep] executor`` values: where the points run
EXECUTORS = {"local": "worker processes on this machine (the default)",
             "dask": "the workers of a Dask distributed cluster (sweep.scheduler, or a local "
                     "cluster of sweep.workers processes)"}

#: ``[sweep] coupling`` value -> point-name suffix and CSV file of its rows
COUPLING_LABEL = {True: "coupled", False: "uncoupled"}

_FORCE_REFUSED = ("drive.kind = 'force': a sweep needs the ram drive (drive.kind = \"ram\"), "
                  "so every die shares the same velocity levels; a force-driven sweep gives "
                  "each die its own velocities and would need interpolation to common "
                  "velocities before Bagley lines")


@dataclass(frozen=True)
class SweepPoint:
    """One grid point of a sweep.

    Attributes
    ----------
    index : int
        Position in the grid (die length slowest, then velocity, then replicate).
    die_length : float
        Die land length L [d].
    ram_velocity : float
        Ram velocity [d/time].
    replicate : int
        Replicate number k (0-based) [-].
    seed : int
        Random seed of the run (case seed + k).
    name : str
        Directory name under ``DIR/points``.
    case_data : dict
        The full case as a TOML-like dict, every default filled in.
    coupled : bool or None
        The point's ``coupling.enabled`` when the sweep has a ``coupling``
        axis; None when it runs the case as written.
    """

    index: int
    die_length: float
    ram_velocity: float
    replicate: int
    seed: int
    name: str
    case_data: dict
    coupled: bool | None = None


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file.

    Attributes
    ----------
    case_data : dict
        The base extrusion case, every default filled in.
    die_lengths : tuple of float
        Die land lengths [d].
    ram_velocities : tuple of float
        Ram velocities [d/time].
    replicates : int
        Runs per grid point, seeds case seed + 0, 1, ... [-].
    workers : int
        Worker processes [-].
    pressure : str
        Which pressure goes into the ``pressure`` column (a key of
        :data:`PRESSURE_MEASURES`).
    points : tuple of SweepPoint
    source : str
        Where the sweep came from (for the CSV comments).
    warnings : tuple of str
    couplings : tuple of bool
        The ``coupling`` axis (``coupling.enabled`` of the points, each once);
        empty when the sweep runs the case as written.
    units : pastex.units.UnitSystem or None
        The case's SI units (its ``[units]`` section): the CSV is then in SI.
    executor : str
        Where the points run, a key of :data:`EXECUTORS`.
    scheduler : str or None
        Address of the Dask scheduler (``executor = "dask"``); None starts a
        local cluster of ``workers`` processes.
    """

    case_data: dict
    die_lengths: tuple
    ram_velocities: tuple
    replicates: int
    workers: int
    pressure: str
    points: tuple
    source: str = "sweep"
    warnings: tuple = ()
    couplings: tuple = ()
    units: object = None
    executor: str = "local"
    scheduler: str | None = None

    def csv_names(self) -> dict:
        """CSV file name of each coupling state (``{None: "bb_data.csv"}`` without the axis)."""
        if not self.couplings:
            return {None: "bb_data.csv"}
        return {c: f"bb_data_{COUPLING_LABEL[c]}.csv" for c in self.couplings}


# ---------------------------------------------------------------------------
# reading and validating


def _positive_list(key: str, value, units=None, unit: str = "-") -> tuple:
    """Positive levels, each once; with ``units`` (a UnitSystem) SI quantities are read too.

    ``unit`` is the levels' reduced unit (``d``, ``d/time``).
    """
    from pastex.units import QuantityReader

    if not isinstance(value, list):
        raise InputError(f"{key} must be a list of positive numbers, got "
                         f"{type(value).__name__} {value!r}")
    if not value:
        raise InputError(f"{key} is empty: give at least one value")
    reader = QuantityReader()
    reader.set_system(units)
    out = []
    for i, v in enumerate(value):
        if isinstance(v, str):
            converted = reader.convert(f"{key}[{i}]", v, unit)
            v = v if converted is None else converted
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{key}[{i}] = {v!r} must be a number")
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{key}[{i}] = {v!r} must be positive and finite")
        out.append(float(v))
    if len(set(out)) != len(out):
        raise InputError(f"{key} lists a value twice ({value}): each level once "
                         "(use [sweep] replicates for repeated runs)")
    return tuple(out)


def _positive_int(key: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(f"{key} = {value!r} must be a positive integer")
    return value


def _coupling_list(value) -> tuple:
    if not isinstance(value, list) or not value:
        raise InputError(f"sweep.coupling = {value!r} must be a non-empty list of booleans, "
                         "e.g. [false, true] for the uncoupled baseline and the coupled model "
                         "on the same dies")
    for i, v in enumerate(value):
        if not isinstance(v, bool):
            raise InputError(f"sweep.coupling[{i}] = {v!r} must be true or false "
                             "(coupling.enabled of the points)")
    if len(set(value)) != len(value):
        raise InputError(f"sweep.coupling lists a value twice ({value}): each state once")
    return tuple(value)


def point_name(die_length: float, ram_velocity: float, replicate: int | None = None,
               coupled: bool | None = None) -> str:
    """Directory name of a point: ``L{L}_V{V}[_r{k}][_coupled|_uncoupled]``."""
    name = f"L{die_length:g}_V{ram_velocity:g}"
    if replicate is not None:
        name = f"{name}_r{replicate}"
    return name if coupled is None else f"{name}_{COUPLING_LABEL[coupled]}"


def load_sweep(path=None, data: dict | None = None, workers: int | None = None,
               executor: str | None = None, scheduler: str | None = None) -> Sweep:
    """Read and validate a sweep file (or an already-parsed dict).

    Parameters
    ----------
    path : path-like, optional
        The sweep TOML; a relative ``case`` path is taken relative to it.
    data : dict, optional
        The parsed sweep instead of a file (a relative ``case`` path is then
        taken relative to the working directory).
    workers : int, optional
        Overrides ``[sweep] workers``.
    executor, scheduler : str, optional
        Override ``[sweep] executor`` and ``[sweep] scheduler``.

    Returns
    -------
    Sweep

    Raises
    ------
    InputError
        Naming the key at fault: a missing or doubled case, a force-drive
        case, empty or non-positive level lists, unknown keys, or a grid point
        whose case is invalid.
    """
    from pastex.case import read_toml, to_dict
    from pastex.cost import static_speeds
    from pastex.scenes import load_case
    from pastex.scenes.limits import preflight
    from pastex.units import case_system

    base = Path(".")
    source = "sweep"
    if data is None:
        if path is None:
            raise InputError("no sweep file given")
        data = read_toml(path)
        base = Path(path).resolve().parent
        source = str(path)
    unknown = [k for k in data if k not in ("case", "sweep", "override")]
    if unknown:
        raise InputError(f"unknown key {unknown[0]!r} in the sweep file; it accepts: case "
                         "(a case file path or an inline [case] table), [sweep], [override]")
    if "case" not in data:
        raise InputError("missing key 'case': give case = \"path/to/case.toml\" (relative to "
                         "the sweep file) or an inline [case] table")
    case_src = data["case"]
    if isinstance(case_src, str):
        case_path = Path(case_src)
        if not case_path.is_absolute():
            case_path = base / case_path
        if not case_path.is_file():
            raise InputError(f"case = {case_src!r}: file {str(case_path)!r} not found")
        case_raw = read_toml(case_path)
    elif isinstance(case_src, dict):
        case_raw = case_src
    else:
        raise InputError(f"case must be a file path or a [case] table, got "
                         f"{type(case_src).__name__} {case_src!r}")
    if "override" in data:
        case_raw = _overridden(case_raw, data["override"])
    if case_raw.get("scene") != "extrusion":
        raise InputError(f"case: scene = {case_raw.get('scene')!r}: a sweep runs the "
                         "extrusion scene (scene = \"extrusion\")")
    try:
        _, case = load_case(data=case_raw)
    except InputError as exc:
        raise InputError(f"case: {exc}") from None
    if case.drive.kind != "ram":
        raise InputError(f"case: {_FORCE_REFUSED}")
    case_data = to_dict(case)

    sweep = data.get("sweep")
    if not isinstance(sweep, dict):
        raise InputError("missing [sweep] table with die_lengths and ram_velocities")
    for key in sweep:
        if key not in SWEEP_KEYS:
            raise InputError(f"unknown key sweep.{key}; [sweep] accepts: {', '.join(SWEEP_KEYS)}")
    for key in ("die_lengths", "ram_velocities"):
        if key not in sweep:
            raise InputError(f"missing key sweep.{key}")
    system = case_system(case)
    die_lengths = _positive_list("sweep.die_lengths", sweep["die_lengths"], system, "d")
    velocities = _positive_list("sweep.ram_velocities", sweep["ram_velocities"], system,
                                "d/time")
    replicates = _positive_int("sweep.replicates", sweep.get("replicates", 1))
    couplings = _coupling_list(sweep["coupling"]) if "coupling" in sweep else ()
    if workers is not None:
        workers = _positive_int("--workers", workers)
    else:
        workers = _positive_int("sweep.workers", sweep.get("workers", os.cpu_count() or 1))
    executor, scheduler = _executor_choice(sweep, executor, scheduler)
    pressure = sweep.get("pressure", DEFAULT_PRESSURE)
    if pressure not in PRESSURE_MEASURES:
        raise InputError(f"sweep.pressure = {pressure!r} is not one of "
                         f"{', '.join(PRESSURE_MEASURES)}")

    warnings = []
    if len(die_lengths) < 2:
        warnings.append("sweep.die_lengths has one value: pastex bb fit needs two or more "
                        "die lengths to separate the entry and land terms")
    if len(velocities) < 2:
        warnings.append("sweep.ram_velocities has one value: pastex bb fit needs two or more "
                        "velocities")
    if case.run.duration is not None:
        warnings.append(f"case run.duration = {case.run.duration:g} is fixed: the ram then "
                        "travels a different distance at each velocity (leave it unset to run "
                        "each point over drive.ram_stroke)")

    points = []
    grid = [(c, i, length, j, velocity, k)
            for c in (couplings or (None,))
            for i, length in enumerate(die_lengths)
            for j, velocity in enumerate(velocities)
            for k in range(replicates)]
    for coupled, i, length, j, velocity, k in grid:
        d = copy.deepcopy(case_data)
        d["die"]["die_length"] = length
        d["drive"]["ram_velocity"] = velocity
        d["seed"] = case.seed + k
        if coupled is not None:
            set_coupling(d, coupled)
        try:
            mod, pcase = load_case(data=d)
            with static_speeds():       # no timed probe per point (pastex.cost)
                preflight(mod, pcase)   # the limits pastex run holds each point to
        except InputError as exc:
            where = "" if coupled is None else f"sweep.coupling = {coupled}, "
            raise InputError(f"{where}sweep.die_lengths[{i}] = {length:g}, "
                             f"sweep.ram_velocities[{j}] = {velocity:g}: {exc}") from None
        if (pcase.run.duration is not None
                and velocity * pcase.run.duration >= _max_stroke(pcase)):
            raise InputError(
                f"sweep.ram_velocities[{j}] = {velocity:g} with case run.duration = "
                f"{pcase.run.duration:g} moves the ram "
                f"{velocity * pcase.run.duration:g} d, into the entry region (at most "
                f"{_max_stroke(pcase):g} d): lower the velocity or the duration")
        name = point_name(length, velocity, k if replicates > 1 else None, coupled)
        points.append(SweepPoint(len(points), length, velocity, k, case.seed + k,
                                 name, to_dict(pcase), coupled))
    return Sweep(case_data, die_lengths, velocities, replicates, workers, pressure,
                 tuple(points), source, tuple(warnings), couplings, system, executor,
                 scheduler)


def sweep_advice(sweep: Sweep) -> dict:
    """What a sweep would cost, point by point, without running it (``pastex advise SWEEP``).

    Parameters
    ----------
    sweep : Sweep
        From :func:`load_sweep`.

    Returns
    -------
    dict
        ``kind`` ("sweep"), ``points`` and ``workers`` [-], ``executor``,
        ``parallel`` (the points running at once: the workers, and for local
        workers at most this machine's cores), ``point_estimates`` (per
        point its ``name``, ``steps`` and ``estimated_wall_time_s`` [s], in
        grid order), ``estimated_cpu_time_s`` [s] (their sum),
        ``estimated_wall_time_s`` [s] (the longest points first, each on the
        worker free first: how the pool hands them out), ``warnings`` (the
        sweep's, one when the wall time exceeds a day, and each point's,
        once, with the points it concerns) and ``null_reasons``.
    """
    import heapq

    from pastex.scenes import load_case
    from pastex.scenes.common import COST_WARNING_MARK, COST_WARNING_S
    from pastex.scenes.limits import preflight

    estimates, by_warning = [], {}
    for point in sweep.points:
        mod, pcase = load_case(data=point.case_data)
        advice = preflight(mod, pcase)
        estimates.append({"name": point.name, "steps": advice["steps"],
                          "estimated_wall_time_s": advice["estimated_wall_time_s"]})
        for w in advice.get("warnings", []):
            if COST_WARNING_MARK not in w:      # the sweep's own day warning below
                by_warning.setdefault(w, []).append(point.name)
    parallel = sweep.workers
    if sweep.executor == "local":
        parallel = max(1, min(sweep.workers, os.cpu_count() or 1))
    free = [0.0] * min(parallel, max(len(estimates), 1))
    for cost in sorted((e["estimated_wall_time_s"] for e in estimates), reverse=True):
        heapq.heapreplace(free, free[0] + cost)
    wall = max(free)
    cpu = float(sum(e["estimated_wall_time_s"] for e in estimates))
    warnings = list(sweep.warnings)
    if wall > COST_WARNING_S:
        warnings.append(f"the estimated wall time is {wall / 86400.0:.3g} days on {parallel} "
                        f"worker(s) {COST_WARNING_MARK}: fewer points or replicates, more "
                        f"workers (sweep.executor = \"dask\" on a cluster), or a cheaper "
                        f"model (pastex advise on the case)")
    for w, names in by_warning.items():
        where = names[0] if len(names) == 1 else f"{len(names)} points ({names[0]}, ...)"
        warnings.append(f"{where}: {w}")
    return {"kind": "sweep", "source": sweep.source, "points": len(estimates),
            "workers": sweep.workers, "executor": sweep.executor, "parallel": parallel,
            "point_estimates": estimates, "estimated_cpu_time_s": cpu,
            "estimated_wall_time_s": float(wall), "warnings": warnings, "null_reasons": {}}


def _executor_choice(sweep: dict, executor, scheduler) -> tuple[str, str | None]:
    """``(executor, scheduler)`` from the ``[sweep]`` table and the command line."""
    flag = executor is not None
    executor = executor if flag else sweep.get("executor", "local")
    executor_key = "--executor" if flag else "sweep.executor"
    if executor not in EXECUTORS:
        raise InputError(f"{executor_key} = {executor!r} is not one of: " + "; ".join(
            f"{k!r} ({v})" for k, v in EXECUTORS.items()))
    flag = scheduler is not None
    scheduler = scheduler if flag else sweep.get("scheduler")
    key = "--scheduler" if flag else "sweep.scheduler"
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise InputError(f"{key} must be the scheduler's address as a string, e.g. "
                             f"\"tcp://10.0.0.5:8786\", got {scheduler!r}")
        if executor != "dask":
            raise InputError(f"{key} = {scheduler!r} needs executor = \"dask\" "
                             "(sweep.executor or --executor dask)")
    if executor == "dask":
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise InputError(f"{executor_key} = 'dask' needs the "
                             "Dask distributed package: pip install \"pastex[dask]\" (or "
                             "dask distributed)") from None
    return executor, scheduler


def _overridden(case_raw: dict, override) -> dict:
    """The case with the sweep file's ``[override]`` keys put in (sections merged key by key)."""
    from pastex.case import merged_tables

    if not isinstance(override, dict):
        raise InputError(f"override must be a table ([override.SECTION] KEY = VALUE), got "
                         f"{type(override).__name__} {override!r}")
    try:
        return merged_tables(case_raw, override)
    except InputError as exc:
        raise InputError(f"override.{exc}") from None


def set_coupling(case_data: dict, coupled: bool) -> None:
    """Switch a case dict to the coupled model or to the uncoupled baseline, in place.

    The uncoupled baseline tracks its fluid passively (``coupling.track_fluid``:
    no pressure, no drag), so that it reports the extrudate composition too.
    """
    section = case_data.setdefault("coupling", {})
    section["enabled"] = bool(coupled)
    section["track_fluid"] = not coupled


def _max_stroke(case) -> float:
    g = case.die.geometry()
    return g.barrel_length - g.barrel_width


# ---------------------------------------------------------------------------
# one point (runs in a worker process)


def _init_worker(parent_pid: int) -> None:
    """One thread per worker (the workers already fill the cores), and exit with the sweep.

    A worker whose sweep process was killed would run its point to the end
    as an orphan; a daemon thread ends it within a few seconds instead.
    """
    import threading

    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")

    def watch():
        while os.getppid() == parent_pid:
            time.sleep(2.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="pastex-sweep-parent-watch").start()


def run_point(case_data: dict, point_dir: str) -> dict:
    """Run one point into ``point_dir`` (all-or-nothing) and return its summary.

    Parameters
    ----------
    case_data : dict
        The point's full extrusion case.
    point_dir : str
        Target directory; it appears only when the run finished.

    Returns
    -------
    dict
        The run's summary (as in ``summary.json``).
    """
    from pastex.output import RunDirectory
    from pastex.scenes import load_case

    from pastex.api import with_deprecations

    mod, case = load_case(data=case_data)
    with RunDirectory(point_dir, overwrite=True) as tmp:
        (tmp / "case.json").write_text(json.dumps(case_data, indent=2) + "\n")
        summary = mod.run(case, tmp, quiet=True)
        with_deprecations(case, summary, tmp)
    return summary


# ---------------------------------------------------------------------------
# the CSV


def point_pressure(summary: dict, measure: str) -> float:
    """The pressure ``measure`` (a key of :data:`PRESSURE_MEASURES`) of a summary [stress]."""
    def get(key):
        v = summary.get(key)
        return math.nan if v is None else float(v)

    # total - barrel is the barrel-end value itself; entry + die would need the
    # die-start region, which is empty for lands shorter than about W/2 + 1 d
    if measure == "die_entry":
        return get("pressure_drop_total") - get("pressure_drop_barrel")
    if measure == "die_entry_axial":
        return get("axial_stress_drop_total") - get("axial_stress_drop_barrel")
    if measure == "ram":
        return get("ram_pressure")
    raise InputError(f"unknown pressure measure {measure!r}")


#: the columns of ``bb_data.csv`` after the first six: name -> kind of quantity
#: (:data:`pastex.units.KINDS`; ``-`` dimensionless, None a label with no unit)
_EXTRA_COLUMNS = (
    ("point", None), ("seed", None), ("ram_pressure", "stress"),
    ("die_entry_pressure", "stress"), ("die_entry_axial_stress", "stress"),
    ("pressure_drop_total", "stress"), ("pressure_drop_barrel", "stress"),
    ("pressure_drop_entry", "stress"), ("pressure_drop_die", "stress"),
    ("die_velocity_measured", "velocity"), ("barrel_velocity", "velocity"),
    ("stokes_number", "-"), ("coupled", None), ("migration_number", "-"),
    ("billet_volume_fraction", "-"), ("extrudate_volume_fraction_outlet", "-"),
    ("steady", None), ("wall_time_s", None), ("point_dir", None),
)
#: the columns ``pastex bb fit`` reads: name -> kind of quantity
_BB_COLUMNS = (("die_width", "length"), ("die_length", "length"), ("barrel_width", "length"),
               ("ram_velocity", "velocity"), ("pressure", "stress"), ("replicate", None))


def column_name(name: str, kind: str | None, units=None) -> str:
    """A CSV header: ``name [-]`` in reduced units, ``name [Pa]`` (its SI unit) with ``units``."""
    from pastex.units import KINDS

    if kind is None:
        return name
    if kind == "-" or units is None:
        return f"{name} [-]"
    return f"{name} [{KINDS[kind][1]}]"


def csv_row(point: SweepPoint, summary: dict, measure: str, point_dir: str,
            units=None) -> dict:
    """One ``bb_data.csv`` row of a finished point.

    The first six columns are those ``pastex bb fit`` reads; the others it
    ignores. None of the extra names may be an alias of a bb column
    (``die_velocity`` is one, hence ``die_velocity_measured``). With
    ``units`` (the case's :class:`pastex.units.UnitSystem`) every dimensional
    column is in SI and says so in its header (``pressure [Pa]``); without,
    in the case's reduced units (``pressure [-]``).
    """
    def get(key):
        v = summary.get(key)
        return math.nan if v is None else v

    values = {
        "die_width": float(get("die_width")), "die_length": float(get("die_length")),
        "barrel_width": float(get("barrel_width")), "ram_velocity": float(point.ram_velocity),
        "pressure": point_pressure(summary, measure), "replicate": point.replicate,
        "point": point.name, "seed": point.seed, "ram_pressure": float(get("ram_pressure")),
        "die_entry_pressure": point_pressure(summary, "die_entry"),
        "die_entry_axial_stress": point_pressure(summary, "die_entry_axial"),
        "pressure_drop_total": float(get("pressure_drop_total")),
        "pressure_drop_barrel": float(get("pressure_drop_barrel")),
        "pressure_drop_entry": float(get("pressure_drop_entry")),
        "pressure_drop_die": float(get("pressure_drop_die")),
        "die_velocity_measured": float(get("die_velocity")),
        "barrel_velocity": float(get("barrel_velocity")),
        "stokes_number": float(get("stokes_number")),
        "coupled": bool(summary.get("coupling", False)),
        "migration_number": float(get("migration_number")),
        "billet_volume_fraction": float(get("billet_volume_fraction")),
        "extrudate_volume_fraction_outlet": float(get("extrudate_volume_fraction_outlet")),
        "steady": bool(summary.get("steady", False)),
        "wall_time_s": float(get("wall_time_s")),
        "point_dir": point_dir,
    }
    row = {}
    for name, kind in _BB_COLUMNS + _EXTRA_COLUMNS:
        value = values[name]
        if units is not None and kind not in (None, "-"):
            value = units.to_si(value, kind)
        row[column_name(name, kind, units)] = value
    return row


def _fmt(v) -> str:
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.10g}"
    return str(v)


def _units_note(units) -> str:
    """What the CSV's units are, for its first comment line."""
    if units is None:
        return "lengths [d], velocities [d/time], pressures [case stress unit]"
    return (f"SI units from the case's [units] (lengths [m], velocities [m/s], pressures [Pa]; "
            f"the run's units: d = {units.kind_size('length'):.6g} m, time "
            f"{units.kind_size('time'):.6g} s, stress {units.kind_size('stress'):.6g} Pa)")


def write_bb_csv(path, rows: list[dict], comments: list[str]) -> None:
    """Write the sweep CSV atomically (temporary file in the same directory, then rename).

    Parameters
    ----------
    path : path-like
        Target CSV.
    rows : list of dict
        Same-keyed rows (:func:`csv_row`).
    comments : list of str
        ``#`` lines written before the header (``pastex bb fit`` skips them).
    """
    path = Path(path)
    buf = io.StringIO()
    for c in comments:
        buf.write(f"# {c}\n")
    if rows:
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(list(rows[0]))
        for r in rows:
            w.writerow([_fmt(v) for v in r.values()])
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(buf.getvalue())
    os.replace(tmp, path)


# ---------------------------------------------------------------------------
# the sweep


@dataclass
class SweepResult:
    """What a sweep did.

    Attributes
    ----------
    csv_path : Path
        ``DIR/bb_data.csv`` (with a ``coupling`` axis: the first of ``csv_paths``).
    rows : list of dict
        The CSV rows (finished points with a usable pressure).
    ran, reused : list of str
        Points run in this call, and points read from an earlier one.
    failed : dict
        Point name -> why it failed.
    skipped : dict
        Point name -> why a finished point has no CSV row (no positive pressure).
    unsteady : list of str
        Finished points whose flow was not steady over the averaging window.
    csv_paths : list of Path
        Every CSV written: ``bb_data.csv``, or with a ``coupling`` axis one per
        state (``bb_data_uncoupled.csv``, ``bb_data_coupled.csv``), each fitted
        on its own.
    """

    csv_path: Path
    rows: list
    ran: list
    reused: list
    failed: dict
    skipped: dict
    unsteady: list
    csv_paths: list = None


def comparable_case(data: dict) -> dict | None:
    """A point's case as compared for reuse: read through the current schema
    (so a key added since with its default, such as ``[watchdog]``, is no
    difference), title and ``[output]`` aside (what a run writes besides its
    results does not change them); None if it no longer reads."""
    from pastex.case import to_dict
    from pastex.scenes import load_case

    try:
        full = json.loads(json.dumps(to_dict(load_case(data=data)[1])))
    except InputError:
        return None
    full.pop("title", None)
    full.pop("output", None)
    return full


def _same_case(stored: dict, wanted: dict) -> bool:
    if json.loads(json.dumps(stored)) == json.loads(json.dumps(wanted)):
        return True
    old = comparable_case(stored)
    return old is not None and old == comparable_case(wanted)


def _hms(seconds: float) -> str:
    from pastex.output import _hms as hms

    return hms(seconds)


@contextlib.contextmanager
def _pool(sweep: Sweep, workers: int, say):
    """The executor the points run on (a :class:`concurrent.futures.Executor`).

    ``local``: ``workers`` spawned processes on this machine. ``dask``: the
    workers of the cluster at ``sweep.scheduler``, or of a local cluster of
    ``workers`` single-threaded processes started here and stopped after the
    sweep. On a cluster every worker must see ``--out`` at the same path (a
    shared file system): each point writes its own directory, atomically.
    """
    import concurrent.futures as cf
    import multiprocessing as mp

    if sweep.executor == "local":
        pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                      initializer=_init_worker, initargs=(os.getpid(),))
        try:
            yield pool
        except BaseException:
            _stop_local_pool(pool)
            raise
        finally:
            pool.shutdown(wait=True)
        return
    from distributed import Client, LocalCluster

    with contextlib.ExitStack() as stack:
        if sweep.scheduler is None:
            for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
                os.environ.setdefault(var, "1")      # the spawned workers inherit it
            cluster = stack.enter_context(LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.ERROR))
            client = stack.enter_context(Client(cluster))
            say(f"dask: a local cluster of {workers} worker process(es)")
        else:
            try:
                client = stack.enter_context(Client(sweep.scheduler,
                                                    timeout=DASK_CONNECT_TIMEOUT))
            except (OSError, TimeoutError) as exc:
                raise RunFailed(f"sweep.scheduler = {sweep.scheduler!r}: cannot reach the Dask "
                                f"scheduler ({exc}); start it (dask scheduler, or dask-jobqueue"
                                " on a batch cluster) or check the address") from exc
            n = len(client.scheduler_info().get("workers", {}))
            say(f"dask: scheduler {sweep.scheduler}, {n} worker(s) connected")
        # pure=False: a point is a simulation with side effects (its
        # directory), never a cached result
        pool = client.get_executor(pure=False)
        try:
            yield pool
        finally:
            pool.shutdown(wait=False)


def _stop_local_pool(pool) -> None:
    """Stop a local pool now (an interrupt): the points not started are
    cancelled, the running ones killed (they write atomically, so nothing of
    theirs is left but a hidden directory, removed by :func:`run_sweep`).

    The pool cancels its own pending futures (``cancel_futures``): a future
    cancelled from outside would make the pool's manager thread fail on it
    when it finds its workers gone (Python 3.11's InvalidStateError).
    """
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.terminate()
    for proc in procs:
        proc.join(timeout=10.0)


def run_sweep(sweep: Sweep, out_dir, quiet: bool = False, log=None) -> SweepResult:
    """Run (or resume) a sweep into ``out_dir``.

    Each point runs in its own process (spawn start method: LAMMPS and MPI
    state must not be inherited through fork); ``sweep.workers`` at a time,
    or on the workers of a Dask cluster (``sweep.executor = "dask"``).
    A point whose ``points/NAME/summary.json`` exists is read, not rerun; its
    stored ``case.json`` must be the point's case (else InputError: the
    directory belongs to another sweep). ``bb_data.csv`` is rewritten
    atomically after every finished point.

    Parameters
    ----------
    sweep : Sweep
        From :func:`load_sweep`.
    out_dir : path-like
        Sweep directory (created; an existing one is resumed).
    quiet : bool
        No progress lines.
    log : file-like, optional
        Where progress lines go (default stderr).

    Returns
    -------
    SweepResult
        Failed points are recorded there (and as ``#`` lines in the CSV), not
        raised: the caller decides the exit code.
    """
    import concurrent.futures as cf

    from pastex.output import directory_error

    log = log or sys.stderr

    def say(msg):
        if not quiet:
            print(f"pastex sweep: {msg}", file=log, flush=True)

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} exists and is not a directory")
    points_dir = out / "points"
    try:
        points_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:      # a file on the way, no permission, a read-only disk
        raise directory_error(out, "--out", exc) from exc

    summaries: dict[str, dict] = {}
    todo = []
    for p in sweep.points:
        pdir = points_dir / p.name
        sfile = pdir / "summary.json"
        if sfile.is_file():
            cfile = pdir / "case.json"
            stored = json.loads(cfile.read_text()) if cfile.is_file() else None
            if stored is None or not _same_case(stored, p.case_data):
                raise InputError(f"{pdir} holds a run of a different case (case.json differs "
                                 "from this sweep's point): use another --out directory")
            summaries[p.name] = json.loads(sfile.read_text())
        else:
            todo.append(p)
    reused = list(summaries)
    spec = {"source": sweep.source, "case": sweep.case_data,
            "die_lengths": list(sweep.die_lengths), "ram_velocities": list(sweep.ram_velocities),
            "replicates": sweep.replicates, "pressure": sweep.pressure,
            "coupling": list(sweep.couplings),
            "points": [p.name for p in sweep.points]}
    (out / "sweep.json").write_text(json.dumps(spec, indent=2) + "\n")

    failed: dict[str, str] = {}
    csv_paths = {c: out / name for c, name in sweep.csv_names().items()}

    def rows_and_notes():
        rows, skipped, unsteady = [], {}, []
        for p in sweep.points:
            s = summaries.get(p.name)
            if s is None:
                continue
            row = csv_row(p, s, sweep.pressure, f"points/{p.name}", sweep.units)
            pressure = point_pressure(s, sweep.pressure)
            if not (math.isfinite(pressure) and pressure > 0):
                skipped[p.name] = (f"{sweep.pressure} pressure {pressure:.4g} is "
                                   "not positive (no flow through the die?)")
                continue
            if not row["steady"]:
                unsteady.append(p.name)
            rows.append((p, row))
        return rows, skipped, unsteady

    def write():
        rows, skipped, unsteady = rows_and_notes()
        for c, path in csv_paths.items():
            mine = [r for p, r in rows if p.coupled == c]
            names = {p.name for p in sweep.points if p.coupled == c}
            which = "" if c is None else f" ({COUPLING_LABEL[c]}: coupling.enabled = {c})"
            comments = [f"pastex sweep {sweep.source}{which}: {len(mine)} of {len(names)} points; "
                        + _units_note(sweep.units),
                        f"pressure = {sweep.pressure}: {PRESSURE_MEASURES[sweep.pressure]}",
                        f"fit: pastex bb fit {path.name} --model 4 (ram_velocity is converted "
                        "to the die-land velocity by W0/W)"]
            comments += [f"failed {n}: {m}" for n, m in failed.items() if n in names]
            comments += [f"skipped {n}: {m}" for n, m in skipped.items() if n in names]
            comments += [f"not steady {n}" for n in unsteady if n in names]
            write_bb_csv(path, mine, comments)
        return [r for _, r in rows], skipped, unsteady

    for w in sweep.warnings:
        say(f"warning: {w}")
    n_total = len(sweep.points)
    if reused:
        say(f"{len(reused)} of {n_total} points already finished in {points_dir}: not rerun")
    write()
    ran: list[str] = []
    if todo:
        workers = min(sweep.workers, len(todo))
        say(f"running {len(todo)} point(s) on {workers} worker(s)")
        t0 = time.perf_counter()
        done_count = len(reused)
        with _pool(sweep, workers, say) as pool:
            futures = {}
            # longest first (a slow ram costs more steps, a long land more
            # particles), so that no long point starts last and runs alone
            for p in sorted(todo, key=lambda q: (q.ram_velocity, -q.die_length, q.index)):
                fut = pool.submit(run_point, p.case_data, str(points_dir / p.name))
                futures[fut] = p
            try:
                for fut in cf.as_completed(futures):
                    p = futures[fut]
                    done_count += 1
                    try:
                        summaries[p.name] = fut.result()
                        ran.append(p.name)
                        status = "done"
                    except cf.process.BrokenProcessPool as exc:
                        failed[p.name] = f"worker process died ({exc})"
                        status = "FAILED"
                    except RunFailed as exc:
                        failed[p.name] = str(exc)
                        status = "FAILED"
                    except Exception as exc:  # a worker's LAMMPS error, reported per point
                        failed[p.name] = (f"worker process died ({exc})"
                                          if type(exc).__name__ == "KilledWorker"
                                          else f"{type(exc).__name__}: {exc}")
                        status = "FAILED"
                    write()
                    elapsed = time.perf_counter() - t0
                    finished_here = done_count - len(reused)
                    eta = elapsed * (n_total - done_count) / finished_here
                    if status == "done":
                        s = summaries[p.name]
                        pressure = point_pressure(s, sweep.pressure)
                        in_si = ("" if sweep.units is None else
                                 f" = {sweep.units.to_si(pressure, 'stress'):.4g} Pa")
                        note = (f"P = {pressure:.4g}{in_si}, "
                                f"{'steady' if s.get('steady') else 'NOT steady'}, "
                                f"run {_hms(float(s.get('wall_time_s') or 0.0))}")
                    else:
                        note = failed[p.name]
                    say(f"point {done_count}/{n_total} {p.name} {status} ({note}); "
                        f"elapsed {_hms(elapsed)}, ETA {_hms(eta)}")
            except KeyboardInterrupt:
                if sweep.executor == "local":
                    # stop now, not when the running points end, and leave
                    # no hidden directory of theirs behind
                    from pastex.output import _remove_abandoned

                    _stop_local_pool(pool)
                    for p in todo:
                        _remove_abandoned(points_dir / p.name, points_dir.resolve(), "--out")
                else:
                    for fut in futures:
                        fut.cancel()
                raise
    rows, skipped, unsteady = write()
    for n, m in skipped.items():
        say(f"warning: {n} has no CSV row: {m}")
    if unsteady:
        say(f"warning: not steady over the averaging window: {', '.join(unsteady)}")
    paths = list(csv_paths.values())
    return SweepResult(paths[0], rows, ran, reused, failed, skipped, unsteady, paths)
