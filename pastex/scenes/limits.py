"""Size limits of a case, checked before anything runs (``pastex advise`` and ``pastex run``).

A case can pass every key's range and still ask for more than the machine or
LAMMPS can do: a die 1e25 d deep, two billion particles, a run longer than
LAMMPS counts in one ``run N`` command. :func:`preflight` computes the
scene's advice (the time step and the step count, no simulation) and refuses
such a case with the keys that set the size, before an output directory is
made or LAMMPS is started. The limits are documented in
``docs/case-files.md``.
"""

from __future__ import annotations

import dataclasses
import math

from pastex.errors import InputError, PastexError

#: most particles (paste and wall spheres) in one run: far above the largest validated
#: case (the seed die, about 80,000), well below LAMMPS's 32-bit atom ids (2^31 - 1)
MAX_PARTICLES = 10_000_000
#: most time steps of one run, and of each of its LAMMPS ``run N`` commands: LAMMPS reads
#: N as a 32-bit integer
MAX_STEPS = 2**31 - 1
#: most cells of a pore-pressure mesh
MAX_PRESSURE_CELLS = 4_000_000
#: most time-series rows (sampling intervals) of one run: each is kept in memory
MAX_ROWS = 10_000_000

#: scene -> the keys that set its particle count
SIZE_KEYS = {
    "rheometer": ("particles.count",),
    "extrusion": ("die.barrel_length", "die.barrel_width", "die.die_length", "die.die_width",
                  "die.depth"),
    "column": ("column.width", "column.depth", "column.height"),
    "channel": ("channel.length", "channel.height", "channel.depth"),
}
#: scene -> the keys that set its run length (with the time step)
LENGTH_KEYS = {
    "rheometer": ("shear.strain", "shear.rate"),
    "rheometer reversal": ("shear.strain_forward", "shear.rest_strain", "shear.strain_reverse",
                           "shear.rate"),
    "extrusion": ("run.duration", "drive.ram_stroke", "drive.ram_velocity"),
    "column": ("run.duration",),
    "channel": ("run.duration", "run.strain", "run.rate_estimate", "drive.force"),
}
#: scene -> integer keys that are step counts of LAMMPS runs of their own
STEP_KEYS = {
    "extrusion": ("run.compaction_steps",),
    "column": ("run.jam_steps", "run.settle_steps"),
    "channel": ("run.compaction_steps",),
}


def preflight(mod, case) -> dict:
    """The scene's advice on ``case``, refusing what cannot run.

    Parameters
    ----------
    mod : module
        The scene module (its ``advise(case)`` gives the time step and the
        step count).
    case : case object
        A validated case of that scene.

    Returns
    -------
    dict
        ``mod.advise(case)``.

    Raises
    ------
    InputError
        The advice overflows double precision (the message lists the case's
        most extreme values), or the case exceeds :data:`MAX_PARTICLES`,
        :data:`MAX_STEPS`, :data:`MAX_ROWS` or :data:`MAX_PRESSURE_CELLS` (the
        message names the keys that set the size).
    """
    try:
        advice = mod.advise(case)
    except PastexError:
        raise
    except (ZeroDivisionError, OverflowError) as exc:
        raise InputError(f"the case's numbers leave double precision ({exc}); its values "
                         f"farthest from 1: {_extremes(case)}: bring them nearer 1 (d = 1, "
                         "eta_f ~ 1, kn ~ 1e4)") from None
    scene = case.scene_name
    _check_particles(scene, case, advice)
    _check_steps(scene, case, advice)
    _check_rows(scene, case, advice)
    _check_pressure_cells(scene, case)
    return advice


def _value(case, key: str):
    obj = case
    for part in key.split("."):
        obj = getattr(obj, part)
    return obj


def _listed(case, keys, advice=None) -> str:
    """``key = value`` of each key; an unset die size or run length with what it resolves to."""
    from pastex.case import key_as_read

    shown, preset = [], False
    for attr in keys:
        value = _value(case, attr)
        key = key_as_read(case, attr)   # as the case spells it
        if value is None and key.startswith("die."):
            shown.append(f"{key} = {getattr(case.die.geometry(), key[len('die.'):]):g}")
            preset = True
        elif value is None and key == "run.duration" and advice and "duration" in advice:
            shown.append(f"run.duration (not set: {advice['duration']:.3g} from the drive)")
        elif value is None:
            shown.append(f"{key} (not set)")
        else:
            shown.append(f"{key} = {value:g}" if isinstance(value, (int, float))
                         else f"{key} = {value!r}")
    return ", ".join(shown) + (f"; unset sizes from die.preset = {case.die.preset!r}"
                               if preset else "")


def _time_step_keys(case, advice: dict) -> tuple:
    """The keys that set the time step: the case's own, or those of its limiting bound."""
    time = getattr(case, "time", None)
    if time is not None and time.dt is not None:
        return ("time.dt",)
    if advice.get("time_step_limited_by") == "lubrication":
        return ("lubrication.h_min", "lubrication.viscosity")
    return ("contact.stiffness",)


def _check_particles(scene: str, case, advice: dict) -> None:
    n = advice.get("particles_estimate")
    if n is None and hasattr(case, "particles"):
        n = case.particles.count
    if n is None or n <= MAX_PARTICLES:
        return
    from pastex.case import key_as_read

    keys = SIZE_KEYS.get(scene, ())
    named = [key_as_read(case, k) for k in keys]
    raise InputError(f"the case would have about {n:,.3g} particles ({_listed(case, keys)}), "
                     f"more than pastex runs ({MAX_PARTICLES:,}): make "
                     f"{' or '.join(named) or 'the system'} smaller")


def _check_steps(scene: str, case, advice: dict) -> None:
    for key in STEP_KEYS.get(scene, ()):
        steps = _value(case, key)
        if steps > MAX_STEPS:
            raise InputError(f"{key} = {steps:,} is more steps than one LAMMPS run counts "
                             f"({MAX_STEPS:,} = 2^31 - 1): lower it")
    steps = advice.get("steps")
    if steps is None or steps <= MAX_STEPS:
        return
    if scene == "rheometer" and case.shear.protocol == "reversal":
        scene = "rheometer reversal"
    keys = LENGTH_KEYS.get(scene, ())
    raise InputError(f"the run would take {steps:,.3g} steps ({_listed(case, keys, advice)}, "
                     f"at the time step {advice['time_step']:.3g} set by "
                     f"{_listed(case, _time_step_keys(case, advice))}), more than pastex runs "
                     f"({MAX_STEPS:,} = 2^31 - 1, what one LAMMPS run counts): shorten the run "
                     "or lengthen the time step (docs/time-step.md)")


def _check_rows(scene: str, case, advice: dict) -> None:
    """Time-series rows in memory; the die's intervals also set a floor on its steps."""
    if scene == "extrusion":
        r = case.run
        if r.intervals * r.samples_per_interval > MAX_STEPS:
            raise InputError(f"run.intervals = {r.intervals:,} with run.samples_per_interval = "
                             f"{r.samples_per_interval:,} takes at least "
                             f"{r.intervals * r.samples_per_interval:,.3g} steps (one per "
                             f"snapshot), more than pastex runs ({MAX_STEPS:,}): lower them")
        rows, keys = r.intervals, "run.intervals"
    elif scene == "rheometer":
        s = case.shear
        strain = (s.strain if s.protocol == "steady"
                  else s.strain_forward + s.rest_strain + s.strain_reverse)
        # a sample interval is at least one step
        rows = min(strain * s.samples_per_strain, advice.get("steps") or math.inf)
        keys = f"shear.samples_per_strain = {s.samples_per_strain:,} over a strain of {strain:g}"
    elif scene in ("column", "channel"):
        rows, keys = case.run.samples, "run.samples"
    else:
        return
    if rows > MAX_ROWS:
        raise InputError(f"{keys} gives {rows:,.3g} time-series rows, more than pastex keeps "
                         f"({MAX_ROWS:,}): sample less often")


def _check_pressure_cells(scene: str, case) -> None:
    coupling = getattr(case, "coupling", None)
    if coupling is None or not (coupling.enabled or getattr(coupling, "track_fluid", False)):
        return
    if scene == "extrusion":
        from pastex.scenes.extrusion import pressure_cell_count

        h = coupling.resolved_cell_size(case.die.cell_size)
        # counted as the die's mesh lays them out (its segments' ceil(length / h))
        cells = pressure_cell_count(case)
        count = f"{cells:,}"
        sizes = SIZE_KEYS["extrusion"][:-1]
    elif scene == "column":
        from pastex.scenes.column import COLUMN_CELL

        h = coupling.resolved_cell_size(COLUMN_CELL)
        # (the column's mesh ends at the bed's face, known once the bed is built)
        cells = case.column.width * case.column.height / (h * h)
        count = f"about {cells:,.3g}"
        sizes = ("column.width", "column.height")
    else:
        return
    if cells <= MAX_PRESSURE_CELLS:
        return
    raise InputError(f"coupling.cell_size = {h:g} d gives {count} pressure cells "
                     f"over the fluid domain ({_listed(case, sizes)}), more than pastex solves "
                     f"({MAX_PRESSURE_CELLS:,}): raise coupling.cell_size or make the domain "
                     "smaller")


def _extremes(case, count: int = 3) -> str:
    """The case's ``count`` numbers farthest from 1 (in decades), as ``key = value``."""
    found = []

    def walk(obj, prefix):
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            key = f"{prefix}{f.name}"
            if dataclasses.is_dataclass(value):
                walk(value, f"{key}.")
            elif isinstance(value, tuple):
                found.extend((f"{key}[{i}]", v) for i, v in enumerate(value)
                             if isinstance(v, (int, float)) and not isinstance(v, bool))
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                found.append((key, value))

    walk(case, "")
    ranked = sorted((kv for kv in found if kv[1]), key=lambda kv: -abs(math.log10(abs(kv[1]))))
    return ", ".join(f"{k} = {v:g}" for k, v in ranked[:count])
