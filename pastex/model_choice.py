"""The model-choice chart's verdicts, as ``pastex advise`` gives them for a die case.

``benchmarks/model_choice.py`` measures, on a small die at the seed's Case A
physics, the error of each simplification (chapter-2 lubrication, depth 3 d,
a larger h_min, kn / 4, several at once) against the most complete model on
die velocity and total pressure drop, with a 3-standard-error band (the
larger of the scatter over seeds and the runs' own within-run errors, so
that a variant of one seed has one too), and its wall time. It writes the chart's rows to
``pastex/data/model_choice.json``; this module reads them and says, for a
die case,

* which measured simplifications the case already makes (a case at least as
  far from the reference as a variant, on every key the variant changes) and
  what each cost in accuracy where it was measured, and
* the cheapest measured simplification shown within the tolerance (5%:
  |error| + band on both figures), or, when none is, why not and which came
  nearest.

The thresholds are the chart's, measured on one die and one paste
(docs/scaling.md, "Model choice"): another paste or die may move them, and
the advice says where they were measured.
"""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

DATA = Path(__file__).resolve().parent / "data" / "model_choice.json"


@functools.lru_cache(maxsize=1)
def chart() -> dict | None:
    """The chart's rows and where they were measured (None if not shipped)."""
    if not DATA.is_file():
        return None
    return json.loads(DATA.read_text())


def case_values(case) -> dict:
    """The keys the chart's variants change, as ``case`` resolves them.

    Parameters
    ----------
    case : ExtrusionCase

    Returns
    -------
    dict
        ``{table: {key: value}}`` with the die's depth [d] as its geometry
        resolves it (a preset's when unset).
    """
    return {
        "die": {"depth": case.die.geometry().depth},
        "contact": {"stiffness": case.contact.stiffness},
        "lubrication": {"model": case.lubrication.model, "h_min": case.lubrication.h_min,
                        "squeeze": case.lubrication.squeeze},
        "time": {"stokes_max": case.time.stokes_max},
    }


def _reaches(value, variant, reference) -> bool:
    """Whether ``value`` is at least as far from ``reference`` as ``variant``
    is, on the same side (equal for a choice such as a model's name)."""
    if isinstance(variant, str) or isinstance(reference, str) or variant == reference:
        return value == variant
    return (value - reference) * math.copysign(1.0, variant - reference) \
        >= abs(variant - reference) * (1.0 - 1e-9)


#: choices a measured error is conditional on: a case whose lubrication is
#: another model than the row's (the reference's unless the row changes it)
#: is not told the row's h_min error, measured with that model
_CONTEXT = (("lubrication", "model"),)


def _made(values: dict, row: dict, reference: dict) -> bool:
    changes = row["changes"]
    if not changes:
        return False
    for table, key in _CONTEXT:
        if key not in changes.get(table, {}) and values[table][key] != reference[table][key]:
            return False
    return all(key in values.get(table, {}) and key in reference.get(table, {})
               and _reaches(values[table][key], v, reference[table][key])
               for table, keys in changes.items() for key, v in keys.items())


def _covers(a: dict, b: dict, reference: dict) -> bool:
    """Whether variant ``a`` makes every change of variant ``b``, at least as far."""
    return all(key in a["changes"].get(table, {})
               and _reaches(a["changes"][table][key], v, reference[table][key])
               for table, keys in b["changes"].items() for key, v in keys.items())


def _figure(row: dict, metric: str) -> str:
    err, band = row.get(f"{metric}_error"), row.get(f"{metric}_band")
    if err is None:
        return "not measured"
    shown = f"{100 * err:+.1f}%"
    if band is None:
        return shown + " (no band)"
    # a band from the runs' windows alone (one seed): said so
    alone = row.get(f"{metric}_band_basis") == ["within runs", "within runs"] and \
        row.get("seeds", 2) < 2
    return shown + f" +- {100 * band:.1f}%" + (" (within the run)" if alone else "")


def _bound(row: dict, metrics) -> float:
    """The row's largest |error| + band over ``metrics`` (inf without a band):
    how near a row not shown within comes."""
    out = 0.0
    for m in metrics:
        err, band = row.get(f"{m}_error"), row.get(f"{m}_band")
        if err is None or band is None:
            return math.inf
        out = max(out, abs(err) + band)
    return out


def verdict(row: dict, metric: str, tol: float) -> str:
    """"within" (|error| + band <= tol), "beyond" (|error| - band > tol) or
    "unresolved" (the band straddles the tolerance, or there is no band).

    A row of one seed has at most its window's band (3 degrees of freedom,
    nothing of the seed-to-seed part): it can be shown beyond the tolerance,
    never within it ("unresolved" instead).
    """
    err, band = row.get(f"{metric}_error"), row.get(f"{metric}_band")
    if err is None or band is None:
        return "unresolved"
    if abs(err) + band <= tol:
        return "within" if row.get("seeds", 2) > 1 else "unresolved"
    return "beyond" if abs(err) - band > tol else "unresolved"


def seeds_to_resolve(band: float, seeds: int, tol: float) -> int:
    """Seeds a side that would show a variant of no error within ``tol``.

    ``band`` is the reference's own 3-standard-error band over ``seeds``
    seeds (relative); one seed's scatter is then band sqrt(seeds) / 3, and a
    difference of two n-seed means has the band 3 sqrt(2) of that over
    sqrt(n): n >= 2 (band sqrt(seeds) / tol)^2 [-].
    """
    return max(2, math.ceil(2.0 * (band * math.sqrt(seeds) / tol) ** 2))


#: the chart's figures as the advice names them
NAMES = {"die_velocity": "die velocity", "pressure_drop_total": "pressure drop"}


def describe(row: dict, metrics) -> str:
    """One line: a variant's errors and cost where the chart measured them."""
    figures = ", ".join(f"{NAMES.get(m, m)} {_figure(row, m)}" for m in metrics)
    # wall times of runs whose machines' speeds were not stored: perhaps two machines
    unmatched = ", machines not matched" if row.get("cost_basis") == "wall time" else ""
    return (f"{row['variant']}: {figures} at {row['cost_vs_reference']:.2g} of the cost "
            f"({row['seeds']} seed{'s' if row['seeds'] != 1 else ''}{unmatched})")


def advice(case) -> dict | None:
    """The ``model_choice`` entry of a die case's advice (None without a chart).

    Parameters
    ----------
    case : ExtrusionCase

    Returns
    -------
    dict
        ``tolerance`` [-] (relative, on die velocity and pressure drop),
        ``recommended`` (the cheapest simplification shown within it, or
        None), ``reason``, ``case_makes`` (one line per measured
        simplification the case already makes, with its measured errors),
        ``not_ruled_out`` (the simplifications neither shown within nor shown
        beyond the tolerance on every figure, cheapest first: what more seeds
        could settle) and ``measured_on`` (the die and physics of the chart).
    """
    data = chart()
    if data is None:
        return None
    tol, metrics, reference = data["tolerance"], data["metrics"], data["reference"]
    rows = [r for r in data["rows"]
            if r["kind"] == "simplification" and r["against"] == "reference"]
    within = sorted((r for r in rows if all(verdict(r, m, tol) == "within" for m in metrics)),
                    key=lambda r: r["cost_vs_reference"])
    if within:
        best = within[0]
        recommended = best["variant"]
        reason = (f"the cheapest measured simplification within {100 * tol:g}% on die velocity "
                  f"and pressure drop (error + 3-SE band): {describe(best, metrics)}")
    else:
        recommended = None
        nearest = min(rows, key=lambda r: _bound(r, metrics), default=None)
        reason = (f"none of the {len(rows)} measured simplifications is shown within "
                  f"{100 * tol:g}% on die velocity and pressure drop (error + 3-SE band); "
                  "keep the reference's settings for figures that must hold to "
                  f"{100 * tol:g}%")
        if nearest is not None:
            reason += f"; nearest: {describe(nearest, metrics)}"
        coarse = {m: b for m, b in data.get("reference_band", {}).items()
                  if b is not None and b > 0.5 * tol}
        if coarse:
            reason += ("; the reference itself is known only to " + ", ".join(
                f"+- {100 * b:.0f}% in {NAMES.get(m, m)}" for m, b in coarse.items())
                + " (its seeds' scatter or its runs' windows, the larger), too coarse to "
                f"show any variant within {100 * tol:g}% there without many more seeds")
            n_ref = data.get("reference_seeds")
            if n_ref:
                need = max(seeds_to_resolve(b, n_ref, tol) for b in coarse.values())
                reason += f" (~{need} a side at the chart's run length)"
    # neither shown within nor shown beyond: what more seeds could settle
    open_rows = sorted((r for r in rows if r not in within
                        and all(verdict(r, m, tol) != "beyond" for m in metrics)),
                       key=lambda r: r["cost_vs_reference"])
    values = case_values(case)
    made = [r for r in rows if _made(values, r, reference)]
    # a variant another made variant covers says less (depth3 under affordable)
    made = [r for r in made if not any(o is not r and _covers(o, r, reference)
                                       and not _covers(r, o, reference) for o in made)]
    squeeze = reference["lubrication"].get("squeeze")
    if squeeze and values["lubrication"]["squeeze"] != squeeze:
        reason += (f"; the chart's costs are with lubrication.squeeze = {squeeze!r}: with the "
                   f"case's {values['lubrication']['squeeze']!r} the step is "
                   "lubrication-limited and a larger h_min saves more than the chart says "
                   "(docs/time-step.md)")
    out = {"tolerance": tol, "recommended": recommended, "reason": reason,
           "case_makes": [describe(r, metrics) for r in made],
           "not_ruled_out": [describe(r, metrics) + ": " + ", ".join(
               f"{NAMES.get(m, m)} {verdict(r, m, tol)}" for m in metrics) for r in open_rows],
           "measured_on": data["measured_on"]}
    if recommended is None:
        out["null_reasons"] = {"recommended": f"no measured simplification within "
                                              f"{100 * tol:g}% (see reason)"}
    return out
