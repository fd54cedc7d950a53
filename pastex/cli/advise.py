"""Dimensionless numbers, time step and cost of a case: ``pastex advise CASE.toml``.

Prints what the run would use (density, time step and which limit sets it,
Stokes number, reduced rate), the step count and the estimated wall time,
the flow's place on the seed's regime map with its stress estimate
(``regime``, docs/rheology.md), and warnings (a list; one when the estimate
exceeds a day), without running anything but a few seconds' timed probe
of the case's force field on a small box, once per model and machine
(``pastex.cost``; ``--no-probe`` skips it). ``--json`` prints strict JSON: a
figure without a finite value (the lubrication limit when there is no
lubrication) is null, and ``null_reasons`` says why. The same from Python:
``pastex.advise``.
"""

from __future__ import annotations

import contextlib
import json


def add_arguments(parser):
    parser.add_argument("case", nargs="?",
                        help="case file (TOML), or a sweep file for the whole sweep's cost; "
                        "default: built-in demo")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.add_argument("--no-probe", action="store_true",
                        help="no timed probe of the force field: the cost estimate from a "
                        "stored calibration, else from the scene's fixed speed")


def run(args) -> int:
    from pastex.api import advise
    from pastex.scenes import DEFAULT_CASE

    from pastex.cost import no_probes

    with no_probes() if args.no_probe else contextlib.nullcontext():
        advice = advise(args.case if args.case is not None else DEFAULT_CASE)
    if args.json:
        print(json.dumps(advice, indent=2, allow_nan=False))
    elif advice.get("kind") == "sweep":
        print(sweep_text(advice))
    else:
        print(text(advice))
    return 0


def sweep_text(advice: dict) -> str:
    """A sweep's advice: one line per point, then the totals and warnings."""
    width = max(len(e["name"]) for e in advice["point_estimates"])
    lines = [f"{'point':<{width}}  {'steps':>10}  estimated wall time"]
    for e in advice["point_estimates"]:
        lines.append(f"{e['name']:<{width}}  {e['steps']:>10d}  "
                     f"{_duration(e['estimated_wall_time_s'])}")
    cpu, wall = advice["estimated_cpu_time_s"], advice["estimated_wall_time_s"]
    lines += ["",
              f"points                  {advice['points']} on {advice['workers']} "
              f"{advice['executor']} worker(s), {advice['parallel']} at once",
              f"estimated_cpu_time_s    {cpu:.4g}  ({_duration(cpu)}, the points one "
              "after another)",
              f"estimated_wall_time_s   {wall:.4g}  ({_duration(wall)})"]
    warnings = advice.get("warnings") or ["none"]
    lines.append(f"warnings                {warnings[0]}")
    lines += [f"{'':<24}{w}" for w in warnings[1:]]
    return "\n".join(lines)


def text(advice: dict) -> str:
    """The advice as aligned ``key  value`` lines, warnings one per line.

    A nested table (``regime``) is shown as ``regime.key`` lines, its list of
    notes one per line.
    """
    reasons = dict(advice.get("null_reasons", {}))
    figures = {}
    for k, v in advice.items():
        if k in ("warnings", "null_reasons"):
            continue
        if isinstance(v, dict):
            reasons.update({f"{k}.{sub}": why for sub, why in v.get("null_reasons", {}).items()})
            figures.update({f"{k}.{sub}": x for sub, x in v.items() if sub != "null_reasons"})
        else:
            figures[k] = v
    width = max(len(k) for k in (*figures, "warnings"))
    lines = []
    for key, value in figures.items():
        if isinstance(value, list):
            items = [str(x) for x in value] or ["none"]
            lines.append(f"{key:<{width}}  {items[0]}")
            lines += [f"{'':<{width}}  {x}" for x in items[1:]]
            continue
        if value is None:
            shown = f"-  ({reasons.get(key, 'undefined')})"
        elif isinstance(value, float):
            shown = f"{value:.4g}"
        else:
            shown = str(value)
        if key == "estimated_wall_time_s" and value is not None and value >= 60.0:
            shown += f"  ({_duration(value)})"
        lines.append(f"{key:<{width}}  {shown}")
    warnings = advice.get("warnings") or ["none"]
    lines.append(f"{'warnings':<{width}}  {warnings[0]}")
    lines += [f"{'':<{width}}  {w}" for w in warnings[1:]]
    return "\n".join(lines)


def _duration(seconds: float) -> str:
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"
