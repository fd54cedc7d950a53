"""Run the cases of a study (many runs of one scene) into one directory, resumably.

The study scripts under ``examples/`` (the migration study, the flow curve)
name each run, build its case, and hand the list here: the runs already in
the directory are reused (each is one finished run directory with its
``summary.json`` and ``case.json``, written atomically by
:func:`pastex.sweep.run_point`), a run there of another case stops the
study, and the rest run on a pool of local processes, each reported as it
ends, a failed run reported without stopping the others.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import time
from pathlib import Path
from typing import Callable


def plain(case: dict) -> dict:
    """A case as compared for reuse by default: title and ``[output]`` aside."""
    return {k: v for k, v in case.items() if k not in ("title", "output")}


def finished(target: Path, case: dict, comparable: Callable[[dict], dict] = plain) -> bool:
    """Whether the run of ``case`` is in ``target``.

    Raises
    ------
    SystemExit
        ``target`` holds a finished run of another case.
    """
    target = Path(target)
    if not (target / "summary.json").is_file():
        return False
    stored = json.loads((target / "case.json").read_text())
    if comparable(stored) != comparable(case):
        raise SystemExit(f"{target} holds a run of another case (case.json differs from the "
                         "study's: the study was changed); use another --out, or move it away")
    return True


def _run(case: dict, target: str, comparable) -> float:
    """Run one case into ``target`` (0 s if another process of the study did meanwhile)."""
    from pastex.sweep import run_point

    if finished(Path(target), case, comparable):
        return 0.0
    t0 = time.perf_counter()
    run_point(case, target)
    return time.perf_counter() - t0


def run_missing(runs: dict, out: Path, workers: int, label: str,
                comparable: Callable[[dict], dict] = plain) -> dict:
    """Run the cases of ``runs`` (name -> case dict) not yet in ``out``.

    Parameters
    ----------
    runs : dict
        Run name (its directory under ``out``) -> case data, in the order to run.
    out : Path
        The study's directory.
    workers : int
        Local worker processes (one thread each).
    label : str
        How progress lines name the study.
    comparable : callable
        What of two cases must agree for a stored run to be reused.

    Returns
    -------
    dict
        Name -> error message of the runs that failed.
    """
    from pastex.sweep import _init_worker

    out = Path(out)
    todo = {n: c for n, c in runs.items() if not finished(out / n, c, comparable)}
    print(f"{label}: {len(runs) - len(todo)} of {len(runs)} runs done, "
          f"{len(todo)} to go on {workers} worker(s)", flush=True)
    failed = {}
    if not todo:
        return failed
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with cf.ProcessPoolExecutor(workers, initializer=_init_worker,
                                initargs=(os.getpid(),)) as pool:
        futures = {pool.submit(_run, case, str(out / name), comparable): name
                   for name, case in todo.items()}
        for i, fut in enumerate(cf.as_completed(futures), 1):
            name = futures[fut]
            try:
                wall = fut.result()
                print(f"  [{i}/{len(todo)}] {name}: {wall / 60:.1f} min "
                      f"(elapsed {(time.perf_counter() - t0) / 60:.1f} min)", flush=True)
            except Exception as err:          # keep the others going; report at the end
                failed[name] = str(err)
                print(f"  [{i}/{len(todo)}] {name} FAILED: {err}", flush=True)
    return failed
