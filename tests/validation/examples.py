"""Load a study script of ``examples/`` as a module for a validation test."""

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def load_example(name: str):
    """``examples/NAME.py`` as the module ``NAME``, registered in sys.modules so
    that its functions pickle by reference into the study's worker processes."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        del sys.modules[name]
        raise
    return mod


def load_script(relative: str, name: str):
    """The repository's script ``relative`` (e.g. ``benchmarks/model_choice.py``)
    as a fresh module ``name``, not registered: each call gets its own copy, so
    a test may patch it freely."""
    spec = importlib.util.spec_from_file_location(name, ROOT / relative)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
