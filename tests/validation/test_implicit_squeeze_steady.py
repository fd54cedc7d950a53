"""The implicit squeeze in steady shear: the same rheology as the explicit step.

``PASTEX_VALIDATION_OUT=runs python -m pytest -m validation
tests/validation/test_implicit_squeeze_steady.py`` runs (or reuses, in
runs/implicit_squeeze_steady) 2 seeds x {explicit, implicit} of the box of
``benchmarks/implicit_squeeze.py`` (300 spheres, phi 0.54, mu_p 0.2, kn 1e4,
h_min 0.001 d_ij, St 0.01) sheared to a strain of 1, averaged over its
second half: about 40 min of CPU, most of it the explicit runs. The
results are in docs/validation.md ("Implicit squeeze, steady shear").

What must hold: per seed, the implicit run's eta_r and contact share of
the shear stress within 3 standard errors (the two runs' combined) and 5%
of the explicit run's, and the mean over seeds within 3%; the implicit runs
at least 2x cheaper in CPU time.
"""

import json
import math
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

pytestmark = pytest.mark.validation

SEEDS = (1, 2)
STRAIN = 1.0


def _case(squeeze: str, seed: int) -> str:
    from implicit_squeeze import RHEOMETER

    return (RHEOMETER.format(squeeze=squeeze).replace("seed = 3", f"seed = {seed}")
            .replace("strain = 0.2", f"strain = {STRAIN}"))


def _run(out: Path, squeeze: str, seed: int) -> dict:
    target = out / f"{squeeze}_s{seed}"
    if not (target / "summary.json").exists():
        case = out / f"{squeeze}_s{seed}.toml"
        case.write_text(_case(squeeze, seed))
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([sys.executable, "-m", "pastex", "run", str(case), "--out",
                        str(target), "--quiet", "--overwrite"], check=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        (target / "cpu_seconds.txt").write_text(f"{after.ru_utime - before.ru_utime:.2f}\n")
    s = json.loads((target / "summary.json").read_text())
    s["cpu_seconds"] = float((target / "cpu_seconds.txt").read_text())
    return s


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = Path(os.environ.get("PASTEX_VALIDATION_OUT", tmp_path_factory.mktemp("v")))
    out = root / "implicit_squeeze_steady"
    out.mkdir(parents=True, exist_ok=True)
    return {(q, s): _run(out, q, s) for q in ("explicit", "implicit") for s in SEEDS}


def _share(s):
    return s["contact_shear_stress"] / s["shear_stress"]


@pytest.mark.parametrize("seed", SEEDS)
def test_each_seed_gives_the_explicit_rheology(runs, seed):
    e, i = runs["explicit", seed], runs["implicit", seed]
    se = math.hypot(e["relative_viscosity_stderr"], i["relative_viscosity_stderr"])
    diff = i["relative_viscosity"] - e["relative_viscosity"]
    assert abs(diff) <= 3.0 * se, (e["relative_viscosity"], i["relative_viscosity"], se)
    assert abs(diff) <= 0.05 * e["relative_viscosity"]
    assert abs(_share(i) - _share(e)) <= 0.05 * _share(e), (_share(e), _share(i))


def test_the_seed_mean_within_three_percent_at_half_the_cost(runs):
    mean = {q: sum(runs[q, s]["relative_viscosity"] for s in SEEDS) / len(SEEDS)
            for q in ("explicit", "implicit")}
    assert mean["implicit"] == pytest.approx(mean["explicit"], rel=0.03)
    cpu = {q: sum(runs[q, s]["cpu_seconds"] for s in SEEDS) for q in ("explicit", "implicit")}
    assert cpu["explicit"] >= 2.0 * cpu["implicit"], cpu
