"""Column cases shared by the CI-sized and the validation Terzaghi tests."""

import json

from pastex.cli import main


def column_case(width, depth, height, duration, samples, coupled, modulus=None,
                interval=2, scheme="lagged", damping_time=0.02, seed=1,
                permeability_scale=1.0, cell_size=2.0):
    lines = ['scene = "column"', f"seed = {seed}", "[column]", f"width = {width}",
             f"depth = {depth}", f"height = {height}", "preload = 2.0", "load = 2.0",
             f"damping_time = {damping_time}"]
    if modulus is not None:
        lines.append(f"oedometric_modulus = {modulus!r}")
    lines += ["[run]", f"duration = {duration}", f"samples = {samples}",
              "jam_steps = 60000", "settle_steps = 5000",
              "[coupling]", f"enabled = {'true' if coupled else 'false'}",
              f"interval = {interval}", f'scheme = "{scheme}"',
              f"permeability_scale = {permeability_scale}", f"cell_size = {cell_size}"]
    return "\n".join(lines) + "\n"


def run_column(tmp, name, text):
    case = tmp / f"{name}.toml"
    case.write_text(text)
    out = tmp / name
    assert main(["run", str(case), "--out", str(out), "--quiet"]) == 0
    return out, json.loads((out / "summary.json").read_text())


def drained_then_coupled(tmp, width, depth, height, duration, samples, **kw):
    """E_oed from a drained run, then the coupled run on the same packing."""
    drained_dir, drained = run_column(tmp, "drained", column_case(
        width, depth, height, 5.0, 100, False, damping_time=kw.get("damping_time", 0.02),
        seed=kw.get("seed", 1)))
    modulus = drained["oedometric_modulus_apparent"]
    coupled_dir, coupled = run_column(tmp, "coupled", column_case(
        width, depth, height, duration, samples, True, modulus=modulus, **kw))
    return drained_dir, drained, coupled_dir, coupled
