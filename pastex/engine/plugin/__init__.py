"""Build and load the pastex LAMMPS plugin (pair styles ``lubricate/pastex``,
``cohesion/pastex`` and ``contact/clm/pastex``, compute ``stress/atom/lubricate/pastex``),
which also carries the C entry point of the coupler's kernel weights (:func:`native_library`).

The C++ sources next to this file are compiled on first use with the system
C++ compiler against the headers shipped in the ``lammps`` wheel and the
``mpi.h`` of the ``mpich`` wheel. The shared library is cached in
``$PASTEX_CACHE_DIR`` (default ``$XDG_CACHE_HOME/pastex`` or
``~/.cache/pastex``) under a name keyed on a hash of the sources, the LAMMPS
version, the compiler and its flags, so that a changed source, a new LAMMPS
wheel or another compiler rebuilds it and nothing else does.

Typical use, before ``pair_style``::

    for cmd in load_commands():
        lmp.command(cmd)

Environment
-----------
PASTEX_CACHE_DIR
    Cache directory for the compiled plugin.
CXX
    C++ compiler to use (default: the first of ``g++``, ``c++``, ``clang++``
    found on ``PATH``).
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import importlib.metadata
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from pastex.errors import RunFailed

#: pair style name registered by the plugin
PAIR_STYLE = "lubricate/pastex"
#: pair style of the short-range cohesion (a pull-off force within a gap)
COHESION_PAIR_STYLE = "cohesion/pastex"
#: pair style of the contacts with critical-load friction (Coulomb only above F_CL)
CLM_PAIR_STYLE = "contact/clm/pastex"
#: per-atom compute registered by the plugin: ``compute ID group
#: stress/atom/lubricate/pastex [nsub]`` gives the lubricate/pastex part of
#: ``compute stress/atom NULL pair`` (6 columns xx yy zz xy xz yz, same sign
#: and units), so that the contact part is the difference of the two
HYDRO_STRESS_COMPUTE = "stress/atom/lubricate/pastex"

#: C++ sources of the plugin, compiled together
SOURCES = ("pair_lubricate_pastex.cpp", "pair_cohesion_pastex.cpp",
           "pair_contact_clm_pastex.cpp",
           "compute_stress_atom_lubricate_pastex.cpp",
           "fix_nve_implicit_pastex.cpp",
           "lubricate_pastex_plugin.cpp", "kernel_weights_pastex.cpp")
#: headers the sources include (part of the cache key)
HEADERS = ("pair_lubricate_pastex.h", "pair_cohesion_pastex.h",
           "pair_contact_clm_pastex.h",
           "compute_stress_atom_lubricate_pastex.h", "fix_nve_implicit_pastex.h",
           "pastex_radii.h")

#: compiler flags (part of the cache key); no -march=native, so a cache on a
#: shared file system stays valid on every machine that reads it
CXXFLAGS = ("-O3", "-std=c++17", "-fPIC", "-shared", "-DNDEBUG")

_SOURCE_DIR = Path(__file__).resolve().parent


def source_dir() -> Path:
    """Directory holding the plugin's C++ sources."""
    return _SOURCE_DIR


def cache_dir() -> Path:
    """Directory where compiled plugins are kept (created on demand)."""
    env = os.environ.get("PASTEX_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "pastex"


def find_compiler() -> list[str]:
    """The C++ compiler command, from ``$CXX`` or the usual names on PATH.

    Raises
    ------
    RunFailed
        If no C++ compiler is found.
    """
    env = os.environ.get("CXX")
    if env:
        cmd = shlex.split(env)
        if cmd and shutil.which(cmd[0]):
            return cmd
        raise RunFailed(f"the C++ compiler CXX={env!r} was not found; "
                        "set CXX to a working C++17 compiler or unset it")
    for name in ("g++", "c++", "clang++"):
        path = shutil.which(name)
        if path:
            return [path]
    raise RunFailed(
        "no C++ compiler found (tried $CXX, g++, c++, clang++): pastex builds its "
        "LAMMPS lubrication plugin on first use and needs one; install g++ "
        "(e.g. 'apt-get install g++') or set CXX")


@functools.cache
def _compiler_version(compiler: tuple[str, ...]) -> str:
    try:
        out = subprocess.run([*compiler, "--version"], capture_output=True, text=True,
                             timeout=60, check=False)
    except OSError as exc:
        raise RunFailed(f"cannot run the C++ compiler {compiler[0]!r}: {exc}") from exc
    return out.stdout.strip().splitlines()[0] if out.stdout.strip() else compiler[0]


def _lammps_paths() -> tuple[Path, Path, Path]:
    """(include dir of LAMMPS, dir of mpi.h, liblammps.so)."""
    from pastex.engine.lmp import lammps_prefix  # noqa: PLC0415

    prefix = lammps_prefix()
    include = prefix / "include" / "lammps"
    if not (include / "pair.h").exists():
        raise RunFailed(f"the lammps package at {prefix} ships no headers "
                        f"({include}/pair.h is missing): install the lammps wheel "
                        "of 22 Jul 2025 or newer, which includes them")
    mpi_dirs = [Path(p) / "include" for p in dict.fromkeys(
        (sys.prefix, sys.base_prefix, sys.exec_prefix))]
    mpi_dir = next((d for d in mpi_dirs if (d / "mpi.h").exists()), None)
    if mpi_dir is None:
        raise RunFailed("mpi.h not found under " + ", ".join(map(str, mpi_dirs))
                        + ": install the 'mpich' package into this environment")
    lib = prefix / "liblammps.so"
    if not lib.exists():
        raise RunFailed(f"{lib} not found: the lammps package is incomplete")
    return include, mpi_dir, lib


def _lammps_version(lib: Path) -> str:
    try:
        version = importlib.metadata.version("lammps")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    stat = lib.stat()
    # the library's size and time stamp catch a rebuilt wheel of one version
    return f"{version}:{stat.st_size}:{int(stat.st_mtime)}"


def build_key(compiler: list[str] | None = None) -> str:
    """Hash of everything the compiled plugin depends on.

    Parameters
    ----------
    compiler : list of str, optional
        Compiler command; default :func:`find_compiler`.

    Returns
    -------
    str
        16 hexadecimal digits.
    """
    compiler = compiler or find_compiler()
    _, _, lib = _lammps_paths()
    digest = hashlib.sha256()
    for name in (*SOURCES, *HEADERS):
        digest.update(name.encode())
        digest.update((source_dir() / name).read_bytes())
    digest.update(_lammps_version(lib).encode())
    digest.update(_compiler_version(tuple(compiler)).encode())
    digest.update(" ".join(CXXFLAGS).encode())
    return digest.hexdigest()[:16]


def plugin_path(key: str | None = None) -> Path:
    """Where the plugin for ``key`` (default: the current sources) lives."""
    return cache_dir() / f"lubricate_pastex-{key or build_key()}.so"


@contextlib.contextmanager
def _file_lock(path: Path):
    """Exclusive advisory lock, so that concurrent processes build once."""
    with open(path, "a+b") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _compile(compiler: list[str], target: Path) -> None:
    include, mpi_dir, lib = _lammps_paths()
    fd, tmp_name = tempfile.mkstemp(prefix=target.stem + ".", suffix=".tmp.so",
                                    dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    cmd = [*compiler, *CXXFLAGS, f"-I{include}", f"-I{mpi_dir}",
           *(str(source_dir() / s) for s in SOURCES),
           "-o", str(tmp),
           # resolve the LAMMPS symbols against the wheel's library, which the
           # lammps module has already loaded when the plugin is opened
           str(lib), f"-Wl,-rpath,{lib.parent}"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        tmp.unlink(missing_ok=True)
        raise RunFailed(f"compiling the pastex LAMMPS plugin failed: {exc}") from exc
    if proc.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise RunFailed(
            "compiling the pastex LAMMPS plugin failed "
            f"(exit {proc.returncode}).\ncommand: {shlex.join(cmd)}\n"
            f"compiler output:\n{proc.stderr.strip() or proc.stdout.strip()}")
    # mkstemp made the file private; a shared cache must be readable by all
    os.chmod(tmp, 0o755)
    os.replace(tmp, target)    # atomic: readers see no half-written library


def ensure_plugin() -> Path:
    """Compile the plugin if the cache has no build for the current sources.

    Returns
    -------
    pathlib.Path
        The shared library to pass to LAMMPS's ``plugin load``.

    Raises
    ------
    RunFailed
        No C++ compiler, missing headers, or a compilation error (the message
        includes the compiler's output).
    """
    compiler = find_compiler()
    target = plugin_path(build_key(compiler))
    if target.exists():
        return target
    directory = target.parent
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunFailed(f"cannot create the plugin cache {directory}: {exc}; "
                        "set PASTEX_CACHE_DIR to a writable directory") from exc
    with _file_lock(directory / ".build.lock"):
        if not target.exists():    # another process may have built it meanwhile
            _compile(compiler, target)
    return target


def load_commands() -> list[str]:
    """LAMMPS commands that load the plugin; issue them before ``pair_style``.

    Building on first use happens here. Loading the plugin twice into one
    LAMMPS instance is harmless: LAMMPS keeps the first and ignores the second
    (so a process that rebuilt the plugin after a source change keeps running
    the library it loaded first).
    """
    path = str(ensure_plugin())
    return [f'plugin load "{path}"' if " " in path else f"plugin load {path}"]


@functools.cache
def native_library():
    """The compiled plugin opened with ctypes, for its plain C entry points.

    ``pastex_kernel_weights`` (``kernel_weights_pastex.cpp``): the particle ->
    mesh kernel weights of :class:`pastex.coupling.mapping.KernelMap`.
    """
    import ctypes

    import numpy as np

    from pastex.engine.lmp import lammps_module

    lammps_module()      # liblammps.so (and the MPI library it needs) first
    lib = ctypes.CDLL(str(ensure_plugin()))
    f64 = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    i64 = np.ctypeslib.ndpointer(np.int64, flags="C_CONTIGUOUS")
    n = ctypes.c_int64
    lib.pastex_kernel_weights.restype = ctypes.c_int
    lib.pastex_kernel_weights.argtypes = [n, f64, f64, f64, n, f64, n, i64, ctypes.c_double,
                                          ctypes.c_double, n, n, i64, f64, f64, f64]
    return lib
