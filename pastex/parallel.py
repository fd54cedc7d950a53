"""Runs on several MPI ranks: one LAMMPS domain decomposition, replicated Python.

Under ``mpirun -np N python -m pastex run CASE --out DIR`` every rank runs
the same scene code. LAMMPS splits the particles among the ranks (domain
decomposition); whatever the Python side reads of them (positions,
velocities, per-atom averages) is gathered onto every rank in one order
(by atom ID), so that every rank takes the same decisions from the same
numbers: which particles leave, where new ones go, the pressure field and
the drag of each particle. What Python writes back into LAMMPS (radii, the
drag of ``fix external``) each rank writes for the atoms it owns, found by
ID. Only rank 0 writes the run's files; the other ranks write theirs into a
scratch directory that is removed when the run ends.

The few decisions that could differ between ranks (those that depend on
the wall clock) are taken on rank 0 and broadcast (:func:`agree`).

On one rank (no launcher) nothing here costs anything: :func:`world` is
None and the scenes read LAMMPS's arrays directly, as before.
"""

from __future__ import annotations

import functools
import sys
import types

import numpy as np


@functools.cache
def world():
    """The MPI communicator of a run launched on several ranks, else None."""
    from pastex.engine.lmp import launched_ranks, load_mpi

    if launched_ranks() <= 1:
        return None
    load_mpi()      # the MPI runtime mpi4py and LAMMPS share
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    return comm if comm.Get_size() > 1 else None


def import_fipy_serial():
    """Import FiPy as a serial library on every rank.

    In this design every rank solves the same (small) Darcy problem on the
    whole mesh, so FiPy must not see the MPI world: on import it counts the
    ranks of ``mpi4py.MPI.COMM_WORLD`` and, given more than one, refuses its
    serial SciPy solver suite (and every suite if PETSc and Trilinos are
    absent). Under a launcher the import is made with a stand-in ``mpi4py``
    that reports one rank; the real module is put back at once. FiPy reads
    the world's size in that one place only (``fipy.solvers``).
    """
    if "fipy" in sys.modules:
        return sys.modules["fipy"]
    from pastex.engine.lmp import launched_ranks

    if launched_ranks() <= 1:
        import fipy
        return fipy
    names = ("mpi4py", "mpi4py.MPI")
    saved = {name: sys.modules.get(name) for name in names}
    stand_in = types.ModuleType("mpi4py")
    stand_in.MPI = types.ModuleType("mpi4py.MPI")
    stand_in.MPI.COMM_WORLD = types.SimpleNamespace(size=1, Get_size=lambda: 1)
    sys.modules.update({"mpi4py": stand_in, "mpi4py.MPI": stand_in.MPI})
    try:
        import fipy
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = module
    return fipy


def size() -> int:
    """Number of MPI ranks of this run (1 without a launcher)."""
    comm = world()
    return 1 if comm is None else comm.Get_size()


def rank() -> int:
    """This process's rank (0 without a launcher)."""
    comm = world()
    return 0 if comm is None else comm.Get_rank()


def is_root() -> bool:
    """Whether this process writes the run's files (rank 0)."""
    return rank() == 0


def agree(value):
    """``value`` as rank 0 has it, on every rank (``value`` itself on one rank)."""
    comm = world()
    return value if comm is None else comm.bcast(value, root=0)


def root_decides(func, *args, **kwargs):
    """Call ``func`` on rank 0 only; its exception on every rank.

    For the checks before a run that read the file system: were each rank to
    check for itself, one could see a directory another had just made and
    stop alone, leaving the others waiting for it.

    Returns
    -------
    object
        ``func``'s result on rank 0, None on the other ranks.
    """
    comm = world()
    if comm is None:
        return func(*args, **kwargs)
    result, error = None, None
    if comm.Get_rank() == 0:
        try:
            result = func(*args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - every rank re-raises it
            error = exc
    error = comm.bcast(error, root=0)
    if error is not None:
        raise error
    return result


def gather_rows(comm, ids: np.ndarray, arrays: dict) -> dict:
    """Per-atom arrays of every rank, concatenated and sorted by atom ID.

    Parameters
    ----------
    comm : mpi4py communicator
    ids : numpy.ndarray of int, shape (n_local,)
        This rank's atom IDs.
    arrays : dict of str -> numpy.ndarray
        This rank's rows of each array (first axis n_local).

    Returns
    -------
    dict
        ``"id"`` and each array, every rank's rows, in ascending ID (the same
        on every rank).
    """
    mine = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
    parts = comm.allgather((np.ascontiguousarray(ids), mine))
    all_ids = np.concatenate([p[0] for p in parts])
    order = np.argsort(all_ids, kind="stable")
    out = {"id": all_ids[order]}
    for k in arrays:
        out[k] = np.concatenate([p[1][k] for p in parts])[order]
    return out


def rows_for(local_ids: np.ndarray, ids: np.ndarray):
    """Where this rank's atoms are among ``ids``: (local rows, rows of ``ids``).

    Parameters
    ----------
    local_ids : numpy.ndarray of int
        The IDs of this rank's atoms, in LAMMPS's local order.
    ids : numpy.ndarray of int
        The IDs values are given for (any order; unique).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Indices into the local atoms and the matching indices into ``ids``;
        local atoms not among ``ids`` are left out.
    """
    ids = np.asarray(ids)
    order = np.argsort(ids, kind="stable")
    pos = np.clip(np.searchsorted(ids[order], local_ids), 0, max(len(ids) - 1, 0))
    known = (ids[order][pos] == local_ids) if len(ids) else np.zeros(len(local_ids), bool)
    return np.flatnonzero(known), order[pos[known]]
