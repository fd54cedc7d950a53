"""Loading LAMMPS from the PyPI wheel.

The ``lammps`` wheel links ``libmpi.so.12`` but does not ship it; the
``mpich`` wheel installs it under ``<prefix>/lib``. We load it with
``RTLD_GLOBAL`` before importing :mod:`lammps` so that a user never has to
set ``LD_LIBRARY_PATH``.
"""

from __future__ import annotations

import ctypes
import functools
import os
import sys
from pathlib import Path

from pastex.errors import RunFailed


def _mpi_library_candidates() -> list[Path]:
    names = ("libmpi.so.12", "libmpi.so")
    prefixes = [sys.prefix, sys.base_prefix, sys.exec_prefix]
    out = []
    for prefix in dict.fromkeys(prefixes):
        for name in names:
            out.append(Path(prefix) / "lib" / name)
    return out


@functools.cache
def load_mpi() -> Path | None:
    """Load the MPI runtime the LAMMPS wheel needs, once per process.

    Returns
    -------
    pathlib.Path or None
        The library loaded, or None when one was already resolvable by the
        dynamic linker (for example through ``LD_LIBRARY_PATH``).
    """
    for path in _mpi_library_candidates():
        if path.exists():
            ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
            return path
    try:
        ctypes.CDLL("libmpi.so.12", mode=ctypes.RTLD_GLOBAL)
        return None
    except OSError as exc:
        raise RunFailed(
            "cannot load libmpi.so.12, which the LAMMPS wheel needs: "
            "install the 'mpich' package into this environment "
            "(pip install mpich)"
        ) from exc


def lammps_module():
    """Return the :mod:`lammps` module with its MPI runtime loaded."""
    load_mpi()
    import lammps  # noqa: PLC0415  (import after the MPI library is loaded)

    return lammps


#: variables an MPI launcher sets to the number of ranks (MPICH/Hydra, PMIx, Open MPI)
RANK_COUNT_VARIABLES = ("PMI_SIZE", "PMIX_SIZE", "OMPI_COMM_WORLD_SIZE")


def launched_ranks() -> int:
    """The number of MPI ranks this process was launched with (1 without a launcher).

    Read from the launcher's environment, before MPI or LAMMPS start, so that
    every rank takes the same decision without a collective call.
    """
    for var in RANK_COUNT_VARIABLES:
        value = os.environ.get(var, "")
        if value.strip().isdigit():
            return max(1, int(value))
    return 1


def new_lammps(log: str | os.PathLike | None = None, screen: bool = False,
               comm=None):
    """Create a LAMMPS instance.

    Parameters
    ----------
    log : path or None
        LAMMPS log file; None disables it.
    screen : bool
        Echo LAMMPS output to the terminal.
    comm : mpi4py communicator or None
        Communicator to run on (None: LAMMPS's default, MPI_COMM_WORLD).
    """
    lammps = lammps_module()
    args = ["-nocite", "-log", str(log) if log else "none"]
    if not screen:
        args += ["-screen", "none"]
    if comm is None:
        return lammps.lammps(cmdargs=args)
    return lammps.lammps(cmdargs=args, comm=comm)


def lammps_version() -> int:
    """LAMMPS version as the integer YYYYMMDD."""
    lmp = new_lammps()
    try:
        return int(lmp.version())
    finally:
        lmp.close()


def lammps_prefix() -> Path:
    """Directory of the installed :mod:`lammps` package (headers, lmp binary)."""
    import importlib.util

    spec = importlib.util.find_spec("lammps")
    if spec is None or spec.origin is None:
        raise RunFailed("the 'lammps' package is not installed (pip install lammps)")
    return Path(spec.origin).parent
