"""The Python API: load a case, ask what it would cost, run it (``docs/api.md``).

``pastex run`` and ``pastex advise`` call these functions, so a script and
the command line take one code path: the same validation, the same
all-or-nothing output directory with ``case.json`` and ``summary.json``.

A case can be given as a case file path (str or Path), a dict of its tables
(what ``tomllib`` reads from a case file) or a case object from
:func:`load_case`. Bad input raises :class:`pastex.InputError` naming the key
before anything is written; a run that started and could not finish raises
:class:`pastex.RunFailed`.

Heavy imports (LAMMPS, FiPy) happen inside the functions, so ``import
pastex`` stays instant.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

from pastex.errors import InputError, RunFailed


def load_case(case):
    """Read and validate a case.

    Parameters
    ----------
    case : str, Path, dict or case object
        A case file (TOML), the case's tables as a dict (``scene`` at the top
        level, one dict per table), or a case object (validated again, so a
        copy changed with :func:`dataclasses.replace` is checked too).

    Returns
    -------
    case object
        The validated, frozen case of its scene, every default filled in.

    Raises
    ------
    InputError
        A missing file, bad TOML, an unknown key, a wrong type or a value out
        of range; the message names the key.
    """
    return _scene_and_case(case)[1]


def advise(case) -> dict:
    """What a run of ``case`` would use and cost, without running it.

    Parameters
    ----------
    case : str, Path, dict or case object
        As for :func:`load_case`; or a sweep file (or its dict: a
        ``[sweep]`` table and no ``scene``), for the cost of the whole sweep
        (:func:`pastex.sweep.sweep_advice`).

    Returns
    -------
    dict
        The scene's time step [time] and the limit that sets it, the Stokes
        number [-], the step count ``steps`` (int), the cost estimate
        ``estimated_wall_time_s`` [s] where the scene has one, ``warnings``
        (a list of str) and ``null_reasons`` (why a value is None; every
        value is finite or None, so the dict is strict JSON). With a
        ``[units]`` section also ``si``: the units and each dimensional
        figure in SI (docs/units.md).

    Raises
    ------
    InputError
        As for :func:`load_case`, and a case beyond pastex's size limits (too
        many particles, steps or pressure cells: ``docs/case-files.md``).
    """
    from pastex.scenes.limits import preflight
    from pastex.units import advice_si

    from pastex.case import deprecations

    sweep = _as_sweep(case)
    if sweep is not None:
        from pastex.sweep import sweep_advice

        return sweep_advice(sweep)
    mod, case = _scene_and_case(case)
    advice = preflight(mod, case)
    advice["warnings"] = deprecations(case) + list(advice.get("warnings", []))
    si = advice_si(case, advice)     # with [units] only: the figures in SI too
    if si is not None:
        advice["si"] = si
    return advice


def _as_sweep(case):
    """The validated sweep when ``case`` is a sweep file or its dict (a ``[sweep]``
    table and no ``scene``), else None."""
    from pastex.sweep import load_sweep

    def is_sweep(data):
        return isinstance(data, dict) and "sweep" in data and "scene" not in data

    if isinstance(case, dict):
        return load_sweep(data=case) if is_sweep(case) else None
    if isinstance(case, (str, os.PathLike)) and Path(case).is_file():
        from pastex.case import read_toml

        try:
            data = read_toml(case)
        except InputError:
            return None             # the case reader says what is wrong with it
        return load_sweep(case) if is_sweep(data) else None
    return None


def run(case, out, *, overwrite: bool = False, quiet: bool = False,
        resume: bool = False) -> dict:
    """Run a case into the directory ``out``, as ``pastex run CASE --out OUT`` does.

    The run writes into a hidden directory beside ``out`` and renames it into
    place only when it finished: ``case.json`` (the case as run, every
    default filled in), ``summary.json``, ``timeseries.csv`` and the scene's
    field files, and LAMMPS's ``log.lammps`` unless ``output.lammps_log =
    false``. An interrupted run leaves nothing behind; a run that failed
    leaves ``out`` holding only its ``log.lammps``, ``case.json`` and
    ``failed.txt`` (the error), which the next run to ``out`` replaces.

    Parameters
    ----------
    case : str, Path, dict or case object
        As for :func:`load_case`.
    out : str or Path
        Output directory; it must not exist or be empty unless ``overwrite``.
    overwrite : bool
        Replace an existing ``out``.
    quiet : bool
        Print no progress (the run prints its step plan and an ETA on
        stderr otherwise).
    resume : bool
        Continue from the latest checkpoint of ``out`` (the die scene writes
        them, ``output.checkpoint_minutes``); without one, start afresh.
        A checkpoint of another case is refused (InputError).

    Returns
    -------
    dict
        The summary, as written to ``out/summary.json`` (where the file has
        null the dict has NaN).

    Raises
    ------
    InputError
        Bad case or ``out`` (the message names the key), or a case beyond the
        size limits :func:`advise` refuses, before anything runs.
    RunFailed
        The run started and could not finish (the message says why).
    """
    return _run(case, out, overwrite=overwrite, quiet=quiet, out_key="out", resume=resume)


def _run(case, out, *, overwrite, quiet, out_key, resume=False):
    """:func:`run`, with the name ``out`` has in error messages (``--out`` for the CLI).

    With ``resume`` the run continues from the latest checkpoint of ``out``
    (``docs/checkpoint.md``); without one it starts afresh (and says so).
    """
    from pastex import parallel
    from pastex.case import to_dict
    from pastex.cost import static_speeds
    from pastex.scenes.limits import preflight
    from pastex.watchdog import WatchdogTripped

    mod, case = _scene_and_case(case)
    with static_speeds():       # no timed probe before a run (pastex.cost)
        preflight(mod, case)    # what advise refuses (sizes, counters) is refused before a run
    target = _directory(out, out_key)
    case_dict = to_dict(case)
    resumes = getattr(mod, "CHECKPOINTS", False)
    output = getattr(case, "output", None)
    if parallel.size() > 1:
        started = parallel.root_decides(_start, target, case_dict, output, overwrite,
                                        out_key, resumes, resume)
        # a checkpoint holds every particle, whatever the ranks that wrote it:
        # every rank reads its Python state (LAMMPS's restart file rank 0 alone)
        resume_from = parallel.agree(started[0].resume_from if started else None)
        if not parallel.is_root():
            return _follow(mod, case, case_dict, output, resumes, resume_from)
        ckpt, directory = started
    else:
        ckpt, directory = _start(target, case_dict, output, overwrite, out_key, resumes,
                                 resume)
    try:
        with directory as tmp:
            ckpt.work = tmp
            if ckpt.resume_from is not None:
                ckpt.restore_output(tmp)
            # the case as run, every default filled in, for reproducibility
            (tmp / "case.json").write_text(json.dumps(case_dict, indent=2) + "\n")
            try:
                if resumes:
                    summary = mod.run(case, tmp, quiet=quiet, checkpoints=ckpt)
                else:
                    summary = mod.run(case, tmp, quiet=quiet)
            except WatchdogTripped as exc:
                # only healthy states are checkpointed: the last one is good
                note = ckpt.note() if resumes else ""
                if note:
                    exc.args = (f"{exc.args[0]}; {note}",) + exc.args[1:]
                raise
            with_deprecations(case, summary, tmp)
    except RunFailed as exc:
        if directory.failed_log is None:
            raise
        raise RunFailed(f"{exc} (LAMMPS's log of the run: {directory.failed_log})") from exc
    ckpt.clear()    # finished: its checkpoints are of no more use
    return summary


def _start(target, case_dict, output, overwrite, out_key, resumes, resume=False):
    """The checks on ``target`` and its checkpoints before a run; (checkpoints, directory)."""
    from pastex.checkpoint import warn
    from pastex.output import RunDirectory, is_failed_run

    ckpt = _checkpoints(target, case_dict, output, resume)
    if resume:
        if ckpt.resume_from is None:
            if target.is_dir() and any(target.iterdir()) and not is_failed_run(target):
                raise InputError(f"--resume: {out_key} {str(target)!r} holds a finished run "
                                 "and no checkpoint: nothing to resume")
            warn(f"--resume: no checkpoint of {str(target)!r}: starting afresh")
        ckpt.check_case(resumes)
    elif ckpt.latest() is not None:
        if not overwrite:
            raise InputError(f"{out_key} {str(target)!r} has a checkpoint of an unfinished run "
                             f"(step {ckpt.step_of(ckpt.latest())}, in {str(ckpt.store)!r}): "
                             "pass --resume to continue it or --overwrite to start afresh")
        ckpt.clear()
    directory = RunDirectory(target, overwrite=overwrite or ckpt.resume_from is not None,
                             key=out_key)
    return ckpt, directory


def _checkpoints(target, case_dict, output, resume=False):
    """The checkpoints of a run into ``target``, spaced as the case's ``[output]`` says."""
    from pastex.checkpoint import Checkpoints

    return Checkpoints(target, case_dict, every=getattr(output, "checkpoint_every", 0),
                       minutes=getattr(output, "checkpoint_minutes", 0.0), resume=resume)


def _follow(mod, case, case_dict, output, resumes, resume_from=None):
    """A run on an MPI rank other than 0: the same steps, its files in a scratch directory.

    Every rank runs the scene alike (:mod:`pastex.parallel`); rank 0 writes the
    run's directory, the others write theirs where it is removed at the end.
    A resumed run reads the Python state of rank 0's checkpoint ``resume_from``
    (read only; rank 0 removes it only after writing the next one, which
    needs every rank past the restart).
    """
    import contextlib
    import io
    import tempfile

    from pastex import parallel

    remove_stale_scratch()
    prefix = f"pastex-rank{parallel.rank()}-pid{os.getpid()}-"
    with tempfile.TemporaryDirectory(prefix=prefix) as scratch, \
            contextlib.redirect_stderr(io.StringIO()):    # rank 0 warns for all
        work = Path(scratch) / "run"
        work.mkdir()
        if not resumes:
            return mod.run(case, work, quiet=True)
        ckpt = _checkpoints(work, case_dict, output)
        ckpt.work = work
        ckpt.resume_from = resume_from
        return mod.run(case, work, quiet=True, checkpoints=ckpt)


def remove_stale_scratch(tmp=None) -> list[Path]:
    """Remove the scratch directories of ranks whose process has died.

    A rank's scratch (:func:`_follow`) is removed when its run ends, but not
    when the job is killed outright (``MPI_Abort`` after a failure on another
    rank, SIGKILL, a batch time limit); the next MPI run removes those whose
    process (the pid in the name) no longer exists.

    Parameters
    ----------
    tmp : path-like, optional
        The directory the scratch lives in (default: :func:`tempfile.gettempdir`).

    Returns
    -------
    list of Path
        The directories removed.
    """
    import re
    import shutil
    import tempfile

    removed = []
    for path in Path(tmp or tempfile.gettempdir()).glob("pastex-rank*-pid*-*"):
        m = re.fullmatch(r"pastex-rank\d+-pid(\d+)-.+", path.name)
        if m is None or not path.is_dir() or path.stat().st_uid != os.getuid():
            continue
        try:
            os.kill(int(m.group(1)), 0)
            continue                # alive (or not ours to signal): leave it
        except ProcessLookupError:
            pass
        except PermissionError:
            continue
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path)
    return removed


def with_deprecations(case, summary: dict, out_dir) -> None:
    """Put the deprecation warnings of ``case``'s spellings first in ``summary``'s warnings.

    Rewrites ``out_dir/summary.json`` and prints each warning on stderr (also
    when quiet, like every warning about what a run measured); does nothing
    when the case used no deprecated spelling.
    """
    import sys

    from pastex.case import deprecations
    from pastex.output import write_json

    notes = deprecations(case)
    if not notes:
        return
    summary["warnings"] = notes + list(summary.get("warnings", []))
    write_json(Path(out_dir) / "summary.json", summary)
    for note in notes:
        print(f"pastex: warning: {note}", file=sys.stderr, flush=True)


def _scene_and_case(case):
    """The scene module and the validated case object of any accepted form."""
    from pastex.case import spelled_dict
    from pastex.scenes import SCENES
    from pastex.scenes import load_case as load

    if isinstance(case, (str, os.PathLike)):
        return load(Path(case))
    if isinstance(case, dict):
        return load(data=case)
    if isinstance(case, tuple) and len(case) == 2:
        case = case[1]  # what pastex.scenes.load_case returns: (module, case)
    if (dataclasses.is_dataclass(case) and not isinstance(case, type)
            and getattr(case, "scene_name", None) in SCENES):
        # rebuilt from its tables: a case changed with dataclasses.replace is
        # validated like one read from a file (its tables named as its file
        # named them), warned about the deprecated spellings it was read with
        mod, rebuilt = load(data=spelled_dict(case))
        return mod, dataclasses.replace(rebuilt, read_as=case.read_as)
    raise InputError(f"case must be a case file path (str or Path), a dict of case tables or "
                     f"a case from pastex.load_case, got {type(case).__name__} {case!r:.80}")


def _directory(out, key: str) -> Path:
    if not isinstance(out, (str, os.PathLike)) or str(out) == "":
        raise InputError(f"{key} must be a directory path (str or Path), got "
                         f"{type(out).__name__} {out!r:.80}")
    return Path(out)
