"""Run directories written all-or-nothing, and progress reporting.

A run writes into a hidden temporary directory beside the requested one and
renames it into place only when it finished; an interrupted run leaves
nothing behind, and a run that failed (:class:`pastex.errors.RunFailed`)
only its LAMMPS log, to say why: the directory then holds ``log.lammps``,
``case.json`` and ``failed.txt`` (the error), and the next run to it replaces
it without ``--overwrite``. A run killed outright (SIGKILL, a crash) cannot
clean up: the next run to the same directory removes what it left.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import socket
import stat
import sys
import tempfile
import time
from pathlib import Path

from pastex.errors import InputError, RunFailed

#: the files a failed run leaves in its directory (when its LAMMPS log was kept)
FAILED_RUN_FILES = ("log.lammps", "case.json")
#: the file that marks a failed run's directory, holding the error
FAILED = "failed.txt"


class RunDirectory:
    """Context manager for an output directory created atomically.

    The run writes into a hidden directory ``.NAME.XXXX`` beside ``target``,
    marked with its host and process; on success it gets the mode a new
    directory would have (or the replaced directory's, with ``overwrite``)
    and is renamed to ``target``. Before it is made, hidden directories of
    ``target`` left by runs of this host whose process is gone are removed; a
    live one (another run writing ``target``) is refused.

    Parameters
    ----------
    target : path
        Final directory.
    overwrite : bool
        Replace an existing non-empty ``target``.
    key : str
        How error messages name the directory (``--out`` on the command
        line, ``out`` for :func:`pastex.run`).
    """

    def __init__(self, target, overwrite: bool = False, key: str = "--out"):
        self.target = Path(target)
        self.overwrite = overwrite
        self.key = key
        #: the log a failed run left in ``target`` (None: none was kept)
        self.failed_log: Path | None = None
        again = "pass --overwrite" if key.startswith("--") else "pass overwrite=True"
        try:
            if self.target.exists() and not self.target.is_dir():
                raise InputError(f"{key} {str(self.target)!r} exists and is not a directory")
            if (self.target.is_dir() and any(self.target.iterdir()) and not overwrite
                    and not is_failed_run(self.target)):
                raise InputError(f"{key} {str(self.target)!r} already holds files: "
                                 f"choose another directory or {again}")
        except OSError as exc:
            raise InputError(f"{key} {str(self.target)!r} cannot be read: "
                             f"{exc.strerror or exc}") from None
        self.path: Path | None = None

    def __enter__(self) -> Path:
        self.path = hidden_directory(self.target, self.key)
        return self.path

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            if issubclass(exc_type, RunFailed):
                self._keep_failed(exc)
            shutil.rmtree(self.path, ignore_errors=True)
            return False
        (self.path / OWNER).unlink(missing_ok=True)
        os.chmod(self.path, finished_mode(self.target))
        if self.target.exists():
            shutil.rmtree(self.target)
        os.replace(self.path, self.target)
        return False

    def _keep_failed(self, exc) -> None:
        """Move a failed run's LAMMPS log (and case.json) into ``target``, with failed.txt.

        Only when the run kept a log and ``target`` is absent, empty or another
        failed run's: a finished run that ``overwrite`` would have replaced is
        left as it was. Never raises: the run's own error is what matters.
        """
        if not (self.path / FAILED_RUN_FILES[0]).is_file():
            return
        try:
            if (self.target.is_dir() and any(self.target.iterdir())
                    and not is_failed_run(self.target)):
                return
            for p in self.path.iterdir():
                if p.name in FAILED_RUN_FILES:
                    continue
                if p.is_dir():
                    shutil.rmtree(p)
                else:
                    p.unlink()
            (self.path / FAILED).write_text(f"this run failed: {exc}\n")
            os.chmod(self.path, finished_mode(self.target))
            if self.target.exists():
                shutil.rmtree(self.target)
            os.replace(self.path, self.target)
            self.failed_log = self.target / FAILED_RUN_FILES[0]
        except OSError:
            pass


def is_failed_run(path) -> bool:
    """Whether directory ``path`` holds only what a failed run leaves (:class:`RunDirectory`)."""
    path = Path(path)
    try:
        names = {p.name for p in path.iterdir()}
    except OSError:
        return False
    return FAILED in names and names <= {FAILED, *FAILED_RUN_FILES}


#: the file in a hidden working directory that says which process writes it
OWNER = ".pastex-owner"


def hidden_directory(target, key: str = "--out") -> Path:
    """Make the hidden working directory ``.NAME.XXXX`` of ``target``, beside it.

    The parents are made as needed; the directory holds :data:`OWNER`
    (host, pid and start time of this process). Hidden directories of
    ``target`` that a dead process of this host left (a SIGKILLed run) are
    removed first.

    Parameters
    ----------
    target : path
        The directory the work will be renamed to.
    key : str
        How error messages name ``target``.

    Returns
    -------
    Path
        The new directory (mode 0700 until :func:`finished_mode` is applied).

    Raises
    ------
    InputError
        A regular file on the way, no permission, a read-only disk, or a live
        run already writing ``target``.
    """
    target = Path(target)
    parent = target.resolve().parent
    path = None
    try:
        parent.mkdir(parents=True, exist_ok=True)
        _remove_abandoned(target, parent, key)
        path = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=parent))
        (path / OWNER).write_text(_process_tag() + "\n")
    except OSError as exc:
        if path is not None:
            shutil.rmtree(path, ignore_errors=True)
        raise directory_error(target, key, exc) from exc
    return path


def directory_error(target, key: str, exc: OSError) -> InputError:
    """The InputError for a directory ``target`` that could not be made or written.

    Parameters
    ----------
    target : path
        The directory asked for (``--out``).
    key : str
        How the message names it.
    exc : OSError
        What making or writing it raised.

    Returns
    -------
    InputError
        Naming ``key`` and the file in the way, or the directory that refused.
    """
    target = Path(target)
    parent = target.resolve().parent
    blocker = next((p for p in (target, *target.parents) if p.exists()), None)
    if blocker is not None and not blocker.is_dir():
        why = f"{str(blocker)!r} is a file, not a directory"
    else:
        why = f"cannot create a directory in {str(parent)!r}: {exc.strerror or exc}"
    return InputError(f"{key} {str(target)!r}: {why}")


def finished_mode(target) -> int:
    """Mode for a finished directory that replaces ``target``: the old one's, or a new one's.

    ``mkdtemp`` makes its directories 0700; renamed into place as they are,
    they would hide a run from the user's group.
    """
    target = Path(target)
    return stat.S_IMODE(target.stat().st_mode) if target.is_dir() else 0o777 & ~_umask()


def _remove_abandoned(target: Path, parent: Path, key: str) -> None:
    """Remove hidden directories of ``target`` whose process died; refuse a live one."""
    host = socket.gethostname()
    for hidden in parent.glob(f".{glob_escape(target.name)}.*"):
        try:
            tag = (hidden / OWNER).read_text().split()
        except OSError:
            continue    # no mark: not made by this code, not ours to judge
        if len(tag) < 2 or tag[0] != host:
            continue    # another machine's, on a shared disk: it may be running
        if _alive(tag[1:]):
            raise InputError(f"{key} {str(target)!r}: another run (process {tag[1]}) is under "
                             f"way into it ({str(hidden)!r}): wait for it to finish or choose "
                             "another directory")
        shutil.rmtree(hidden, ignore_errors=True)


def glob_escape(name: str) -> str:
    """``name`` with the glob wildcards ``*?[`` taken literally."""
    return "".join(f"[{c}]" if c in "*?[" else c for c in name)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _start_time(pid: int) -> str | None:
    """When process ``pid`` started (Linux ``/proc``; None elsewhere or if it is gone)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()[19]   # field 22; the name may hold spaces


def _process_tag() -> str:
    """``host pid [start time]`` of this process, as written into a hidden directory."""
    pid = os.getpid()
    start = _start_time(pid)
    return f"{socket.gethostname()} {pid}" + (f" {start}" if start else "")


def _alive(tag: list[str]) -> bool:
    """Whether the process of a ``pid [start time]`` tag still runs (the same one)."""
    try:
        pid = int(tag[0])
        os.kill(pid, 0)
    except (ValueError, ProcessLookupError):
        return False
    except PermissionError:     # someone else's process, alive
        pass
    # a recycled pid is another process: its start time differs
    return len(tag) < 2 or _start_time(pid) in (None, tag[1])


def json_ready(value):
    """``value`` for strict JSON: NaN/inf become None, numpy scalars Python numbers."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_ready(x) for k, x in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(x) for x in value]
    if hasattr(value, "item"):  # numpy scalar
        return json_ready(value.item())
    return value


def write_json(path, data: dict) -> None:
    """Write ``data`` as indented JSON (NaN/inf become null)."""
    Path(path).write_text(json.dumps(json_ready(data), indent=2, allow_nan=False) + "\n")


def write_csv(path, rows: list[dict]) -> None:
    """Write a list of same-keyed dicts as CSV."""
    if not rows:
        Path(path).write_text("")
        return
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in r.items()})


def write_pvd(path, frames) -> None:
    """Write a ParaView collection of ``(time, file name)`` frames.

    The file names are relative to the collection's directory; ParaView
    then plays the frames at their simulated times.
    """
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    lines += [f'    <DataSet timestep="{t:.10g}" group="" part="0" file="{name}"/>'
              for t, name in frames]
    lines += ["  </Collection>", "</VTKFile>"]
    Path(path).write_text("\n".join(lines) + "\n")


class Progress:
    """A one-line progress bar with ETA on stderr (silent when ``quiet``).

    Parameters
    ----------
    total : float
        Amount of work (steps, strain...).
    label : str
        Text before the bar.
    quiet : bool
        Print nothing.
    min_interval : float
        Seconds between redraws [s].
    """

    def __init__(self, total: float, label: str = "", quiet: bool = False,
                 min_interval: float = 0.5):
        self.total = float(total)
        self.label = label
        self.quiet = quiet
        self.min_interval = min_interval
        self.t0 = time.perf_counter()
        self._last = -math.inf
        self.tty = sys.stderr.isatty()

    def update(self, done: float, note: str = "") -> None:
        """Report ``done`` out of ``total``."""
        if self.quiet:
            return
        now = time.perf_counter()
        if now - self._last < (self.min_interval if self.tty else 10.0) and done < self.total:
            return
        self._last = now
        frac = min(1.0, done / self.total) if self.total > 0 else 1.0
        elapsed = now - self.t0
        eta = elapsed * (1 - frac) / frac if frac > 0 else math.inf
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        msg = (f"{self.label} [{bar}] {100 * frac:5.1f}% elapsed {_hms(elapsed)} "
               f"ETA {_hms(eta)} {note}")
        end = "\r" if self.tty and frac < 1.0 else "\n"
        print(msg.ljust(100), end=end, file=sys.stderr, flush=True)

    def close(self) -> None:
        """Finish the bar."""
        self.update(self.total)


def _hms(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    s = int(seconds)
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:02d}:{s % 60:02d}"
