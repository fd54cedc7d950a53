"""Command-line interface: ``pastex SUBCOMMAND ...``.

Each subcommand is a small module in this package with ``add_arguments(parser)``
and ``run(args) -> int``; heavy imports happen inside ``run`` so ``--help`` is
instant. Exit codes: 0 success, 2 bad input, 3 run failed.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys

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
    previous = _terminate_as_interrupt()
    try:
        return int(args._run(args) or 0)
    except PastexError as exc:
        print(f"pastex {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"pastex {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _terminate_as_interrupt():
    """Turn SIGTERM (``kill``, a batch system's time limit) into KeyboardInterrupt.

    The run then unwinds like Ctrl-C: the half-written output directory is
    removed and no partial results are left behind. The handler runs when
    LAMMPS returns control to Python (between the run's sub-intervals).
    Returns the previous handler, or None when not in the main thread.
    """
    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (e.g. main() called from a worker thread)
        return None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
