"""The seed-size die's cost under each measured simplification, side by side.

``pastex advise`` on ``examples/seed_die.toml`` (the seed's Case A die, W0
100 d, barrel 300 d, W 20 d, land 160 d, depth 5 d: ~72,000 paste spheres)
as shipped (the seed's settings, the squeeze explicit), with the squeeze
implicit, and with the implicit squeeze plus each simplification of the
model-choice chart (``benchmarks/model_choice.py``, whose reference
integrates the squeeze implicitly), each with the chart's verdict on it.
All estimates in one run, so their ratios share the machine's state; the
probe of each model is timed on its thread's CPU clock (``pastex.cost``).
Issue 12 asks for settings within 5% of the seed's on pressure drop and
die velocity that bring the estimate >= 20x below the 1.3e7 s it gave when
filed.

    python benchmarks/seed_die_estimate.py

The last stdout line is JSON.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import tomllib
from pathlib import Path

import pastex
from pastex import model_choice

ROOT = Path(__file__).resolve().parent.parent
SEED_DIE = ROOT / "examples" / "seed_die.toml"
#: the estimate at the seed's settings when issue 12 was filed [s]
FILED_ESTIMATE = 1.3e7


def _variants():
    spec = importlib.util.spec_from_file_location("model_choice_bench",
                                                  ROOT / "benchmarks" / "model_choice.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.VARIANTS, mod.KINDS


def with_changes(base: dict, *changes: dict) -> dict:
    out = copy.deepcopy(base)
    for change in changes:
        for table, keys in change.items():
            out.setdefault(table, {}).update(keys)
    return out


def main() -> None:
    base = tomllib.loads(SEED_DIE.read_text())
    variants, kinds = _variants()
    implicit = {"lubrication": {"squeeze": "implicit"}}
    data = model_choice.chart() or {}
    verdicts = {r["variant"]: r for r in data.get("rows", [])}
    tol = data.get("tolerance", 0.05)
    cases = {"seed settings": base, "implicit squeeze": with_changes(base, implicit)}
    for name, (change, against) in variants.items():
        if against == "reference" and kinds.get(name, "simplification") == "simplification":
            cases[f"implicit + {name}"] = with_changes(base, implicit, change)
    rows = []
    for name, case in cases.items():
        advice = pastex.advise(case)
        variant = name.removeprefix("implicit + ") if name.startswith("implicit + ") else None
        chart_row = verdicts.get(variant)
        rows.append({
            "settings": name,
            "estimated_wall_time_s": advice["estimated_wall_time_s"],
            "particles": advice["particles_estimate"], "time_step": advice["time_step"],
            "time_step_limited_by": advice["time_step_limited_by"],
            "verdict": (None if chart_row is None else {
                m: model_choice.verdict(chart_row, m, tol) for m in ("die_velocity",
                                                                     "pressure_drop_total")}),
        })
    seed = rows[0]["estimated_wall_time_s"]
    width = max(len(r["settings"]) for r in rows)
    print(f"{'settings':<{width}}  {'estimate [s]':>12}  {'/ seed':>7}  {'/ 1.3e7':>7}  "
          f"{'dt':>9}  limit        chart (die velocity, pressure drop)")
    for r in rows:
        t = r["estimated_wall_time_s"]
        r["speedup_vs_seed_settings"] = seed / t
        r["speedup_vs_filed"] = FILED_ESTIMATE / t
        v = r["verdict"]
        shown = "-" if v is None else f"{v['die_velocity']}, {v['pressure_drop_total']}"
        if v is None and r["settings"].startswith("implicit + "):
            shown = "not measured"
        print(f"{r['settings']:<{width}}  {t:12.3g}  {seed / t:7.2f}  {FILED_ESTIMATE / t:7.1f}  "
              f"{r['time_step']:9.3g}  {r['time_step_limited_by']:<11}  {shown}")
    print(json.dumps({"rows": rows, "filed_estimate_s": FILED_ESTIMATE}))


if __name__ == "__main__":
    main()
