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

Units: pastex uses one internal unit system, LAMMPS `units lj` with the small
particle diameter d = 1; viscosities, stiffnesses and rates are in the units
the case gives (typically eta_f = 1, kn = 1e4). `d_ij` is the reduced
diameter d_i d_j / (d_i + d_j) of a pair; `derived` means the value is
computed from physics (see `docs/time-step.md`).

This file is generated from the schemas in `pastex/scenes/` by
`python -m pastex.scenes > docs/case-files.md`; a test checks that it is
current.
"""


def case_files_markdown() -> str:
    """The whole ``docs/case-files.md`` text, generated from the scene schemas."""
    from pastex.case import document

    parts = [_DOC_HEAD]
    for name, (modname, clsname) in SCENES.items():
        cls = getattr(importlib.import_module(modname), clsname)
        parts += [f"## Scene `{name}`", "", (cls.__doc__ or "").strip(), "",
                  document(cls)]
    return "\n".join(parts).rstrip() + "\n"
