"""Command-line interface: ``pastex SUBCOMMAND ...``.

Each subcommand is a small module in this package with ``add_arguments(parser)``
and ``run(args) -> int``; heavy imports happen inside ``run`` so ``--help`` is
instant. Exit codes: 0 success, 2 bad input, 3 run failed.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading

from pastex.errors import PastexError

#: subcommand name -> (module, one-line help)
SUBCOMMANDS = {
    "run": ("pastex.cli.run", "run a case file (or the built-in demo)"),
    "advise": ("pastex.cli.advise", "dimensionless numbers, time step and cost of a case"),
    "plot": ("pastex.cli.plot", "PNG plots of a run directory"),
    "bb": ("pastex.cli.bb", "Benbow-Bridgwater parameter extraction and prediction"),
    "sweep": ("pastex.cli.sweep", "run an extrusion case over a grid of dies and velocities"),
}


def build_parser() -> argparse.ArgumentParser:
    from pastex import __version__

    parser = argparse.ArgumentParser(
        prog="pastex",
        description="Particle simulations of paste extrusion of dense suspensions.",
    )
    parser.add_argument("--version", action="version", version=f"pastex {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (modname, help_) in SUBCOMMANDS.items():
        try:
            mod = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                continue  # subcommand not built yet
            raise
        p = sub.add_parser(name, help=help_, description=(mod.__doc__ or help_).strip())
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    from pastex import parallel

    if parallel.size() > 1 and args.command != "run":
        # every rank decides alike, before any of them writes a file
        if parallel.is_root():
            print(f"pastex {args.command}: error: only pastex run runs on several MPI ranks "
                  f"(this was launched on {parallel.size()}): run {args.command} without "
                  "mpirun; for many runs at once use pastex sweep (local processes or a Dask "
                  "cluster)", file=sys.stderr)
        return 2
    previous = _terminate_as_interrupt()
    stop_watching = _stop_lammps_on_signals() if previous is not None else None
    try:
        return int(args._run(args) or 0)
    except PastexError as exc:
        if parallel.is_root():     # every rank meets the same error: one says it
            print(f"pastex {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except Exception:
        if parallel.size() > 1:
            # a failure of one rank alone would leave the others waiting in
            # LAMMPS for ever: say what it was, then end every rank
            import traceback

            traceback.print_exc()
            parallel.world().Abort(3)
        raise
    except KeyboardInterrupt:
        from pastex.checkpoint import interrupted_note

        print(f"pastex {args.command}: interrupted{interrupted_note()}", file=sys.stderr)
        return 130
    finally:
        if stop_watching is not None:
            stop_watching()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _terminate_as_interrupt():
    """Turn SIGTERM (``kill``, a batch system's time limit) into KeyboardInterrupt.

    The run then unwinds like Ctrl-C: the half-written output directory is
    removed and no partial results are left behind. The handler runs when
    LAMMPS returns control to Python, which :func:`_stop_lammps_on_signals`
    makes happen within a time step. Returns the previous handler, or None
    when not in the main thread.
    """
    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (e.g. main() called from a worker thread)
        return None


def _stop_lammps_on_signals():
    """End a LAMMPS run under way when SIGTERM or SIGINT arrives; returns the undo.

    Python runs a signal's handler only when the main thread returns to the
    interpreter, which it does not while LAMMPS steps through a long ``run``
    (a minute or more). Python's C-level handler also writes the signal's
    number to the wakeup file descriptor (:func:`signal.set_wakeup_fd`) at
    once; a thread waiting on it tells every open LAMMPS instance to stop at
    its next step (:func:`pastex.engine.engine.stop_runs`, LAMMPS's forced
    timeout), so the handler's KeyboardInterrupt follows within a step. The
    thread costs nothing while it waits, and LAMMPS checks the timeout flag
    on every step in any case. Call only from the main thread.

    Returns
    -------
    callable
        Restores the previous wakeup descriptor and ends the thread.
    """
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    try:
        previous_fd = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    except ValueError:      # not the main thread
        os.close(read_fd)
        os.close(write_fd)
        return lambda: None
    stopping = (signal.SIGTERM, signal.SIGINT)

    def watch():
        try:
            while True:
                data = os.read(read_fd, 64)
                if not data:        # the write end is closed: the command is over
                    return
                engine = sys.modules.get("pastex.engine.engine")
                if engine is not None and any(b in stopping for b in data):
                    engine.stop_runs()
        finally:
            os.close(read_fd)

    threading.Thread(target=watch, daemon=True, name="pastex-stop-lammps").start()

    def undo():
        signal.set_wakeup_fd(previous_fd)
        os.close(write_fd)

    return undo


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
