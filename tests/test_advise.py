"""``pastex advise``: warnings as a list, a long run warned about, integer steps, strict JSON."""

import json
from pathlib import Path

import pytest

from pastex.cli import main

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _refuse(name):
    raise ValueError(f"not strict JSON: {name}")


def advise_json(capsys, case) -> dict:
    assert main(["advise", str(case), "--json"]) == 0
    # bare Infinity, -Infinity and NaN are not JSON; parse_constant sees only those
    return json.loads(capsys.readouterr().out, parse_constant=_refuse)


@pytest.mark.parametrize("name", ["small_die.toml", "rheometer.toml", "coupled_small_die.toml"])
def test_warnings_are_a_list_and_steps_integers(capsys, name):
    advice = advise_json(capsys, EXAMPLES / name)
    assert advice["warnings"] == []        # none of these warns: an empty list, not "none"
    assert advice["null_reasons"] == {}
    for key in ("steps", "particle_steps"):
        assert isinstance(advice[key], int) and advice[key] > 0, key


def test_a_run_longer_than_a_day_is_warned_about(capsys):
    advice = advise_json(capsys, EXAMPLES / "seed_die.toml")
    assert advice["estimated_wall_time_s"] > 86400
    assert isinstance(advice["particles_estimate"], int)
    long_run = [w for w in advice["warnings"] if "more than a day" in w]
    assert len(long_run) == 1 and "days on one core" in long_run[0]
    assert "lubrication.h_min" in long_run[0]     # the seed die is lubrication-limited
    # the text output says it too, and shows the estimate in days
    assert main(["advise", str(EXAMPLES / "seed_die.toml")]) == 0
    text = capsys.readouterr().out
    assert "more than a day" in text and "days)" in text


def test_infinite_figures_are_null_with_a_reason(tmp_path, capsys):
    """Without lubrication the lubrication limit is infinite: null in JSON, and why."""
    case = tmp_path / "contacts_only.toml"
    case.write_text('scene = "rheometer"\n[particles]\ncount = 60\n[lubrication]\nmodel = "none"\n')
    advice = advise_json(capsys, case)
    assert advice["dt_lubrication"] is None
    assert "lubrication.model = 'none'" in advice["null_reasons"]["dt_lubrication"]
    assert advice["time_step_limited_by"] == "contact"
    assert isinstance(advice["steps"], int)
    assert main(["advise", str(case)]) == 0
    row = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("dt_lubrication"))
    assert "inf" not in row and "lubrication.model = 'none'" in row


def test_text_output_lists_warnings_one_per_line():
    from pastex.cli.advise import text

    lines = text({"steps": 12, "time_step": 1e-4, "warnings": ["first", "second"],
                  "null_reasons": {}}).splitlines()
    assert lines[0].split() == ["steps", "12"]
    assert lines[-2].split() == ["warnings", "first"] and lines[-1].strip() == "second"
    assert text({"steps": 1, "warnings": [], "null_reasons": {}}).splitlines()[-1].split() == [
        "warnings", "none"]


def test_column_advice_has_the_same_shape(tmp_path, capsys):
    case = tmp_path / "column.toml"
    case.write_text('scene = "column"\n')
    advice = advise_json(capsys, case)
    assert advice["warnings"] == [] and isinstance(advice["steps"], int)


def _sweep_file(tmp_path, workers: int) -> Path:
    sweep = tmp_path / f"sweep_w{workers}.toml"
    sweep.write_text(f'case = "{EXAMPLES / "migration_billet.toml"}"\n'
                     "[sweep]\ndie_lengths = [4.0, 8.0]\nram_velocities = [0.1, 0.3]\n"
                     f"workers = {workers}\n")
    return sweep


def test_a_sweep_file_is_advised_point_by_point(tmp_path, capsys):
    """``pastex advise SWEEP.toml``: each point's estimate is the case's own, the CPU
    time their sum, the wall time the pool's schedule of them."""
    import os

    import pastex

    one = advise_json(capsys, _sweep_file(tmp_path, 1))
    assert one["kind"] == "sweep" and one["points"] == 4
    names = [e["name"] for e in one["point_estimates"]]
    assert names == ["L4_V0.1", "L4_V0.3", "L8_V0.1", "L8_V0.3"]
    # a point's estimate is what advise says of that point's case run on its own
    case = pastex.load_case(EXAMPLES / "migration_billet.toml")
    import dataclasses
    alone = pastex.advise(dataclasses.replace(
        case, die=dataclasses.replace(case.die, die_length=8.0),
        drive=dataclasses.replace(case.drive, ram_velocity=0.1)))
    point = one["point_estimates"][2]
    assert point["steps"] == alone["steps"]
    assert point["estimated_wall_time_s"] == pytest.approx(alone["estimated_wall_time_s"])
    costs = [e["estimated_wall_time_s"] for e in one["point_estimates"]]
    assert one["estimated_cpu_time_s"] == pytest.approx(sum(costs))
    # the slow ram costs more: 3x the velocity, fewer steps for the same stroke
    assert costs[0] > costs[1] and costs[2] > costs[3]
    # one worker: the points one after another
    assert one["parallel"] == 1
    assert one["estimated_wall_time_s"] == pytest.approx(one["estimated_cpu_time_s"])
    two = advise_json(capsys, _sweep_file(tmp_path, 2))
    if (os.cpu_count() or 1) >= 2:
        # longest first on the worker free first: {L8_V0.1, L4_V0.3} and {L4_V0.1, L8_V0.3}
        c = sorted(costs, reverse=True)
        assert two["estimated_wall_time_s"] == pytest.approx(max(c[0] + c[3], c[1] + c[2]))
        assert max(costs) <= two["estimated_wall_time_s"] < sum(costs)
    # each point warning once, with the points it concerns (here all four)
    for w in alone["warnings"]:
        assert [x for x in two["warnings"] if x.endswith(w)] == [f"4 points (L4_V0.1, ...): {w}"]
    assert main(["advise", str(_sweep_file(tmp_path, 2))]) == 0
    text = capsys.readouterr().out
    assert "L8_V0.1" in text and "estimated_cpu_time_s" in text and "at once" in text


def test_a_sweep_s_own_warnings_and_bad_keys_reach_advise(tmp_path, capsys):
    sweep = tmp_path / "one_length.toml"
    sweep.write_text(f'case = "{EXAMPLES / "migration_billet.toml"}"\n'
                     "[sweep]\ndie_lengths = [8.0]\nram_velocities = [0.1, 0.3]\n")
    advice = advise_json(capsys, sweep)
    assert any("one value" in w and "die_lengths" in w for w in advice["warnings"])
    bad = tmp_path / "bad.toml"
    bad.write_text(f'case = "{EXAMPLES / "migration_billet.toml"}"\n'
                   "[sweep]\ndie_lengths = [8.0, -1]\nram_velocities = [0.1]\n")
    assert main(["advise", str(bad)]) == 2
    assert "sweep.die_lengths" in capsys.readouterr().err
