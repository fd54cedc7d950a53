"""``pastex advise``'s model choice comes from the measured chart: the shipped
chart is the stored runs' (recomputed here, not hand-edited), the cheapest
simplification within 5% is recommended and none when none is shown within,
and a case is told which measured simplifications it already makes."""

import json

import pytest

import pastex
from pastex import model_choice
from tests.validation.examples import load_script


def _benchmark():
    return load_script("benchmarks/model_choice.py", "model_choice_bench")


def _row(variant, changes, dv, dv_band, dp, dp_band, cost, kind="simplification"):
    return {"variant": variant, "against": "reference", "kind": kind, "changes": changes,
            "die_velocity_error": dv, "die_velocity_band": dv_band,
            "pressure_drop_total_error": dp, "pressure_drop_total_band": dp_band,
            "cost_vs_reference": cost, "seeds": 2}


@pytest.fixture
def fake_chart(monkeypatch):
    bench = _benchmark()

    def install(rows, reference_band=None, reference_seeds=2):
        data = {"measured_on": "a test die", "tolerance": 0.05,
                "metrics": ["die_velocity", "pressure_drop_total"],
                "reference": bench.REFERENCE, "rows": rows,
                "reference_band": reference_band or {}, "reference_seeds": reference_seeds}
        monkeypatch.setattr(model_choice, "chart", lambda: data)
    return install


def _case(**tables):
    base = {"scene": "extrusion", "die": {"preset": "small", "depth": 5.0},
            "lubrication": {"viscosity": 0.05, "squeeze": "implicit"},
            "contact": {"stiffness": 1.0e4, "friction": 1.0}}
    for table, keys in tables.items():
        base.setdefault(table, {}).update(keys)
        for key in [k for k, v in keys.items() if v is None]:
            del base[table][key]        # unset: the default
    return pastex.load_case(base)


def test_the_shipped_chart_is_the_stored_runs():
    """(A stored run whose case is no longer the benchmark's is not the chart's:
    a change to the benchmark's cases fails here until the chart is rebuilt.)"""
    bench = _benchmark()
    shipped = model_choice.chart()
    assert shipped is not None and shipped["tolerance"] == 0.05
    results = bench.stored_results(bench.STORE, shipped["duration"])
    rows = bench.chart_rows(results)
    keys = [bench.same_revision(results, "reference", r["revision"]) for r in rows]
    reference = results[max(set(keys), key=keys.count)]
    assert len(reference) >= 2
    expected = bench.advice_data(rows, shipped["duration"], reference)
    assert json.loads(json.dumps(expected)) == shipped
    # (runs kept aside when their variant was rerun, "NAME@rN", are no rows)
    assert {r["variant"] for r in shipped["rows"]} == \
        {v for v in results if "@" not in v} - {"reference"}


def test_every_shipped_variant_is_a_case_the_advice_can_read():
    shipped = model_choice.chart()
    for row in shipped["rows"]:
        case = pastex.load_case({"scene": "extrusion", **_benchmark().merged(
            shipped["reference"], row["changes"])})
        values = model_choice.case_values(case)
        for table, keys in row["changes"].items():
            for key, v in keys.items():
                if row["kind"] == "coupling":
                    continue        # judged by the migration number, not here
                assert values[table][key] == v


def test_the_cheapest_within_the_tolerance_is_recommended(fake_chart):
    fake_chart([
        _row("depth3", {"die": {"depth": 3.0}}, 0.02, 0.02, -0.01, 0.01, 0.6),
        _row("kn/4", {"contact": {"stiffness": 2.5e3}}, 0.01, 0.03, 0.0, 0.02, 0.4),
        # cheaper, but beyond 5% once its band counts
        _row("hmin0.02", {"lubrication": {"h_min": 0.02}}, 0.03, 0.04, 0.0, 0.01, 0.3),
        # cheaper still and exact, but not a simplification a user chooses for speed
        _row("explicit", {"lubrication": {"squeeze": "explicit"}}, 0.0, 0.01, 0.0, 0.01,
             0.1, kind="integrator"),
    ])
    out = model_choice.advice(_case())
    assert out["recommended"] == "kn/4"
    # depth3 within too (dearer); hmin0.02's band straddles 5% on die velocity
    assert [x.split(":")[0] for x in out["not_ruled_out"]] == ["hmin0.02"]
    assert "0.4 of the cost (2 seeds)" in out["reason"]
    assert out["case_makes"] == []


def test_a_cost_from_unmatched_machines_says_so(fake_chart):
    row = _row("kn/4", {"contact": {"stiffness": 2.5e3}}, 0.01, 0.03, 0.0, 0.02, 0.4)
    fake_chart([{**row, "cost_basis": "wall time"}])
    assert "0.4 of the cost (2 seeds, machines not matched)" in \
        model_choice.advice(_case())["reason"]
    fake_chart([{**row, "cost_basis": "machine speed"}])
    assert "0.4 of the cost (2 seeds)" in model_choice.advice(_case())["reason"]


def test_none_is_recommended_when_none_is_shown_within(fake_chart):
    fake_chart([
        _row("hmin0.02", {"lubrication": {"h_min": 0.02}}, 0.70, 0.46, -0.11, 0.03, 0.59),
        _row("affordable", {"die": {"depth": 3.0}, "contact": {"stiffness": 2.5e3},
                            "lubrication": {"h_min": 0.02}}, 0.90, 0.45, -0.12, 0.02, 0.29),
        # within on its mean, but one seed gives no band: not shown within
        _row("kn/4", {"contact": {"stiffness": 2.5e3}}, 0.0, None, 0.0, None, 0.5),
    ], reference_band={"die_velocity": 0.31, "pressure_drop_total": 0.016})
    out = model_choice.advice(_case())
    assert out["recommended"] is None and "recommended" in out["null_reasons"]
    assert "none of the 3" in out["reason"] and "nearest: hmin0.02" in out["reason"]
    # hmin0.02 and affordable are shown beyond on both; kn/4 has no band
    assert [x.split(":")[0] for x in out["not_ruled_out"]] == ["kn/4"]
    assert out["not_ruled_out"][0].endswith(
        "die velocity unresolved, pressure drop unresolved")
    # the figure the reference cannot resolve is named, the one it can is not
    assert "+- 31% in die velocity" in out["reason"]
    assert "in pressure drop" not in out["reason"]
    # and how many seeds would resolve it: one seed's scatter 0.31 sqrt(2) / 3,
    # 3 sqrt(2) of it over sqrt(n) <= 5%: n >= 2 (0.31 sqrt(2) / 0.05)^2 = 153.8
    assert "(~154 a side at the chart's run length)" in out["reason"]
    assert model_choice.seeds_to_resolve(0.016, 2, 0.05) == 2     # never fewer than two
    advice = pastex.advise(_case())
    assert advice["model_choice"]["recommended"] is None


def test_a_case_is_told_the_simplifications_it_makes(fake_chart):
    fake_chart([
        _row("depth3", {"die": {"depth": 3.0}}, 0.05, 0.02, 0.0, 0.01, 0.6),
        _row("hmin0.005", {"lubrication": {"h_min": 0.005}}, 0.2, 0.1, -0.05, 0.01, 0.8),
        _row("hmin0.02", {"lubrication": {"h_min": 0.02}}, 0.7, 0.46, -0.11, 0.03, 0.59),
        _row("chapter2", {"lubrication": {"model": "simple"}}, 0.1, 0.1, 0.1, 0.1, 0.9),
        _row("kn/4", {"contact": {"stiffness": 2.5e3}}, 0.1, 0.1, 0.1, 0.1, 0.5),
        _row("affordable", {"die": {"depth": 3.0}, "contact": {"stiffness": 2.5e3},
                            "lubrication": {"h_min": 0.02}}, 0.90, 0.45, -0.12, 0.02, 0.29),
    ])

    def made(**tables):
        return [line.split(":")[0] for line in model_choice.advice(_case(**tables))["case_makes"]]

    # between the reference and a variant: not that variant
    assert made(lubrication={"h_min": 0.002}) == []
    # h_min 0.01 goes as far as 0.005, not as far as 0.02
    assert made(lubrication={"h_min": 0.01}) == ["hmin0.005"]
    # 0.03 goes beyond both; 0.02's error says more than 0.005's
    assert made(lubrication={"h_min": 0.03}) == ["hmin0.02"]
    # the preset's depth (3 d on the small die) counts when the case sets none
    assert made(die={"depth": None}) == ["depth3"]
    # all of 'affordable' at once: the combination is reported, not its parts
    assert made(die={"depth": 3.0}, contact={"stiffness": 2.0e3},
                lubrication={"h_min": 0.02}) == ["affordable"]
    # a choice by name counts only when equal, and stiffer than the reference is no saving
    assert made(lubrication={"model": "simple"}, contact={"stiffness": 2.0e4}) == ["chapter2"]
    # an h_min error measured with the full model is not another model's
    assert made(lubrication={"model": "simple", "h_min": 0.03}) == ["chapter2"]
    assert made(lubrication={"model": "none", "squeeze": "explicit"}) == []


def test_an_explicit_squeeze_is_told_the_chart_s_costs_are_implicit(fake_chart):
    fake_chart([_row("hmin0.02", {"lubrication": {"h_min": 0.02}}, 0.7, 0.46, -0.11, 0.03,
                     0.59)])
    assert "squeeze" not in model_choice.advice(_case())["reason"]
    explicit = model_choice.advice(_case(lubrication={"squeeze": "explicit"}))["reason"]
    assert "lubrication.squeeze = 'implicit'" in explicit and "'explicit'" in explicit
