"""Scenes: each pairs a case schema with a ``run(case, out_dir)`` function.

``pastex run`` reads ``scene = "..."`` from the case file and dispatches here.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from pastex.case import build_case, read_toml
from pastex.errors import InputError

#: scene name -> (module, case class name)
SCENES = {
    "rheometer": ("pastex.scenes.rheometer", "RheometerCase"),
    "extrusion": ("pastex.scenes.extrusion", "ExtrusionCase"),
    "column": ("pastex.scenes.column", "ColumnCase"),
    "channel": ("pastex.scenes.channel", "ChannelCase"),
}

#: the built-in case ``pastex run`` uses when given no file
DEFAULT_CASE = Path(__file__).resolve().parent.parent / "data" / "default.toml"


def scene_module(name: str):
    """The module of scene ``name``."""
    if name not in SCENES:
        raise InputError(f"scene = {name!r} is not known; choose one of {', '.join(SCENES)}")
    return importlib.import_module(SCENES[name][0])


def load_case(path=None, data: dict | None = None):
    """Read and validate a case file (or an already-parsed dict).

    Returns
    -------
    (module, case)
        The scene module and the validated, frozen case object.
    """
    if data is None:
        data = read_toml(DEFAULT_CASE if path is None else path)
    if "scene" not in data:
        raise InputError(f"missing key 'scene' (one of {', '.join(SCENES)})")
    if not isinstance(data["scene"], str):
        raise InputError(f"scene must be a string, got {data['scene']!r}")
    mod = scene_module(data["scene"])
    cls = getattr(mod, SCENES[data["scene"]][1])
    if "coupling" in data and "coupling" not in cls.__dataclass_fields__:
        coupled = [n for n, (m, c) in SCENES.items()
                   if "coupling" in getattr(importlib.import_module(m), c).__dataclass_fields__]
        raise InputError(f"[coupling]: scene {data['scene']!r} has no fluid mesh to couple "
                         f"the pore pressure on; the coupling runs on: {', '.join(coupled)}")
    return mod, build_case(cls, data)


_DOC_HEAD = """# Case files

A case is a TOML file. Its top-level key `scene` names what to run; the other
keys are grouped in tables. Every key is optional unless marked *required*:
the default is used when it is absent. Unknown keys, wrong types and values
out of range stop the run before anything is written, with a message naming
the key (exit code 2).

Limits that hold for every key and scene (also exit code 2, by key):

* A number other than 0 must lie within {tiny:g} <= |x| <= {huge:g} (no case
  needs more, and products of a few such numbers stay inside double
  precision); integers must fit in 64 bits, as TOML defines them. The file
  must be UTF-8.
* A run has at most {particles:,} particles (paste and wall spheres; the
  message names the keys that set the count), at most {steps:,} = 2^31 - 1
  time steps (what one LAMMPS `run N` counts; the die's compaction and the
  column's jamming and settling steps are each held to it too; the die takes
  at least one step per snapshot, `run.intervals` x `run.samples_per_interval`),
  at most {rows:,} time-series rows and, when coupled, at most {cells:,}
  pore-pressure cells. `pastex advise` refuses the same cases, so a case it
  accepts passes these checks in `pastex run`.
* The time step and the particle density must come out finite: a combination
  of extreme values that leaves double precision is refused with its inputs.
* With the pastex lubrication models (`full`, `simple`) `lubrication.h_max`
  must be below 1 (units of d_ij): the pair style's expansions need it.

Units: pastex uses one internal unit system, LAMMPS `units lj` with the small
particle diameter d = 1; viscosities, stiffnesses and rates are in the units
the case gives (typically eta_f = 1, kn = 1e4). `d_ij` is the reduced
diameter d_i d_j / (d_i + d_j) of a pair; `derived` means the value is
computed from physics (see `docs/time-step.md`). An optional `[units]`
table (every scene, at the end of each list below) gives d, eta_f and kn in
SI: any key with a unit other than `-` and `d_ij` may then be written as an
SI quantity (`ram_velocity = "0.5 mm/s"`, `rate = "100 1/s"`), and
summary.json adds an `si` block (`docs/units.md`).

This file is generated from the schemas in `pastex/scenes/` by
`python -m pastex.scenes > docs/case-files.md`; a test checks that it is
current.
"""


def case_files_markdown() -> str:
    """The whole ``docs/case-files.md`` text, generated from the scene schemas."""
    from pastex.case import NUMBER_RANGE, document
    from pastex.scenes import limits

    parts = [_DOC_HEAD.format(tiny=NUMBER_RANGE[0], huge=NUMBER_RANGE[1],
                              particles=limits.MAX_PARTICLES, steps=limits.MAX_STEPS,
                              cells=limits.MAX_PRESSURE_CELLS, rows=limits.MAX_ROWS)]
    for name, (modname, clsname) in SCENES.items():
        cls = getattr(importlib.import_module(modname), clsname)
        parts += [f"## Scene `{name}`", "", (cls.__doc__ or "").strip(), "",
                  document(cls)]
    return "\n".join(parts).rstrip() + "\n"
