"""PNG plots of a run directory: ``pastex plot DIR [--frame N] [--out DIR2]``.

Rheometer runs: stress parts against strain (and the reversal transient).
Extrusion runs: maps of speed with streamlines, mean normal and axial stress,
volume fraction (time average, or one output frame with --frame), centreline
profiles and time series. Writes into DIR/plots/ unless --out is given and
prints the files written. See docs/plots.md.
"""

from __future__ import annotations


def add_arguments(parser):
    parser.add_argument("run_dir", metavar="DIR", help="run directory written by 'pastex run'")
    parser.add_argument("--frame", type=int, default=None, metavar="N",
                        help="extrusion: plot fields/fields_NNNN.vtu instead of the "
                        "time average fields/mean.vtu")
    parser.add_argument("--out", default=None, metavar="DIR2",
                        help="directory for the PNGs (default: DIR/plots)")


def run(args) -> int:
    import sys
    import warnings

    from pastex.plots import PlotSkipped, plot_run

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PlotSkipped)
        written = plot_run(args.run_dir, out_dir=args.out, frame=args.frame)
    for w in caught:
        if issubclass(w.category, PlotSkipped):
            print(f"pastex plot: {w.message}", file=sys.stderr)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    for path in written:
        print(path)
    return 0
