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
    return mod, build_case(cls, data)
