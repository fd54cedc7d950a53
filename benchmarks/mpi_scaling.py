"""Two MPI ranks against one: a large die under ``pastex run`` and plain LAMMPS on a box.

What is compared, in one script run, interleaved (die 1, die 2, box 1, box 2,
repeated):

die
    ``pastex run`` (as a user runs it, ``mpirun -np N python -m pastex run``)
    of the small-die example scaled up to >= 20,000 paste particles (force
    drive, Case C physics, full lubrication). Speed = paste particle-steps
    per second of the production phase (``paste_particle_steps /
    production_wall_time_s``: the random fill and the compaction are left
    out). The production phase holds the Python work of every interval
    (gathered arrays, binning, outlet removal, refill, field files), which
    every rank repeats.
box
    the wheel's ``lmp`` binary on a periodic cube holding as many spheres as
    the die's paste, at its fill fraction, with the same pair styles (the
    contact springs and the pastex lubrication plugin), time step and
    ``nve/sphere``, the spheres given random velocities of the die's flow
    speed: LAMMPS with no Python and no walls, the ceiling of what two
    ranks give on this machine. Speed from LAMMPS's ``Loop time``.

``speedup_2_vs_1`` is the die's best 2-rank speed over its best 1-rank
speed; ``lammps_box_speedup_2_vs_1`` the same for the box; ``efficiency``
their ratio (goal >= 0.95). The peak resident memory of the first
one-rank die run per 10,000 paste particles is reported
(``memory_MiB_per_10k``; the walls, mesh, fields and the interpreter with
its libraries included; ``ru_maxrss`` of a child, so a later run's own peak
cannot be told from an earlier one's and two ranks' is not reported).

Usage::

    python benchmarks/mpi_scaling.py [--repeats 2] [--barrel-width 80]
                                     [--barrel-length 150] [--duration 0.4]
                                     [--squeeze implicit]

With ``--squeeze implicit`` the die integrates the squeeze backward in time
(``fix nve/implicit/pastex``, whose solve exchanges its vectors across the
ranks every iteration) and the box runs the same fix.

The machine has two cores: nothing else should run meanwhile. Progress goes
to stderr; the last stdout line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "small_die.toml"


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def mpirun() -> str:
    path = Path(sys.prefix) / "bin" / "mpirun"
    return str(path) if path.exists() else "mpirun"


def launch(cmd: list[str], nprocs: int, **kw) -> tuple[subprocess.CompletedProcess, float]:
    """Run ``cmd`` on ``nprocs`` ranks; (process, peak RSS of one rank [MiB])."""
    if nprocs > 1:
        cmd = [mpirun(), "-np", str(nprocs), *cmd]
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
    after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).splitlines()[-20:])
        raise SystemExit(f"{' '.join(cmd)} failed (exit {proc.returncode}):\n{tail}")
    # ru_maxrss [KiB] is the largest of any waited-for descendant so far
    return proc, max(after, before) / 1024.0


def die_case(work: Path, args) -> Path:
    from pastex.case import derived_case

    case = work / "die.toml"
    case.write_text(derived_case(
        EXAMPLE, title="benchmark: large die, force drive",
        die={"preset": "small", "barrel_width": args.barrel_width,
             "barrel_length": args.barrel_length, "die_width": args.barrel_width / 3.0,
             "die_length": 24.0, "depth": 3.0},
        run={"duration": args.duration, "intervals": 4, "field_frames": 1,
             "compaction_steps": args.compaction_steps},
        lubrication={"squeeze": args.squeeze}))
    return case


def run_die(case: Path, work: Path, tag: str, nprocs: int) -> dict:
    out = work / tag
    _, rss = launch([sys.executable, "-m", "pastex", "run", str(case), "--out", str(out),
                     "--quiet", "--overwrite"], nprocs)
    s = json.loads((out / "summary.json").read_text())
    return {"speed": s["paste_particle_steps"] / s["production_wall_time_s"],
            "production_wall_time_s": s["production_wall_time_s"],
            "wall_time_s": s["wall_time_s"], "steps": s["steps"],
            "n_particles": s["n_particles"], "time_step": s["time_step"],
            "paste_particle_steps": s["paste_particle_steps"], "peak_rss_MiB": rss}


def box_input(case_path: Path, n: int, dt: float, steps: int, work: Path) -> Path:
    """A data file of ``n`` spheres in a periodic cube and the ``lmp`` input that steps it."""
    import numpy as np

    from pastex.engine.engine import ParticleEngine
    from pastex.engine.forcefield import integrator_command, pair_commands
    from pastex.engine.packing import build_packing
    from pastex.engine import plugin
    from pastex.scenes import load_case
    from pastex.scenes.extrusion import time_step_plan

    _, case = load_case(case_path)
    d = tuple(case.paste.diameters)
    density = time_step_plan(case).density
    data = work / "box.data"
    if not data.exists():
        eng = ParticleEngine()
        build_packing(eng, (n // 2, n - n // 2), d, case.paste.fill_fraction,
                      case.contact.stiffness, density, np.random.default_rng(1))
        eng.command(f"write_data {data} nocoeff")
        eng.close()
    m = density * math.pi / 6.0 * 0.5 * (d[0] ** 3 + d[1] ** 3)
    v = 0.3                 # of the order of the die's flow speed [d/time]
    lines = ["units lj", "atom_style sphere", "atom_modify map array", "comm_modify vel yes",
             "newton on", "boundary p p p", f"read_data {data}",
             "neighbor 0.3 bin", "neigh_modify delay 0 every 1 check yes",
             *plugin.load_commands(),
             *pair_commands(case.contact.model(0.0), case.lubrication.as_model(),
                            {1: d[0], 2: d[1]}),
             f"timestep {dt:.17g}",
             integrator_command("pastex_nve", "all", case.lubrication.as_model()),
             f"velocity all create {m * v * v:.17g} 4928 dist gaussian",
             "thermo_style custom step", "thermo 0", f"run {steps}"]
    path = work / "in.box"
    path.write_text("\n".join(lines) + "\n")
    return path


def lmp_env() -> dict:
    env = dict(os.environ)
    # the lmp binary links libmpi.so.12, which the mpich wheel puts here
    lib = str(Path(sys.prefix) / "lib")
    env["LD_LIBRARY_PATH"] = lib + (":" + env["LD_LIBRARY_PATH"]
                                    if env.get("LD_LIBRARY_PATH") else "")
    return env


def run_box(path: Path, n: int, steps: int, nprocs: int) -> dict:
    from pastex.engine.lmp import lammps_prefix

    proc, rss = launch([str(lammps_prefix() / "lmp"), "-in", str(path), "-nocite",
                        "-log", "none"], nprocs, env=lmp_env(), cwd=path.parent)
    loop = float(re.findall(r"Loop time of ([0-9.eE+-]+)", proc.stdout)[-1])
    return {"speed": n * steps / loop, "loop_s": loop, "peak_rss_MiB": rss}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--barrel-width", type=float, default=80.0)
    ap.add_argument("--barrel-length", type=float, default=150.0)
    ap.add_argument("--duration", type=float, default=0.4,
                    help="production time of the die [time]")
    ap.add_argument("--compaction-steps", type=int, default=2000)
    ap.add_argument("--squeeze", choices=("explicit", "implicit"), default="explicit",
                    help="lubrication.squeeze of the die, and the box's integrator with it")
    args = ap.parse_args(argv)
    runs = {"die_1": [], "die_2": [], "box_1": [], "box_2": []}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        case = die_case(work, args)
        box = None
        for i in range(args.repeats):
            for nprocs in (1, 2):
                r = run_die(case, work, f"die{nprocs}_{i}", nprocs)
                runs[f"die_{nprocs}"].append(r)
                log(f"die, {nprocs} rank(s) #{i}: {r['n_particles']} particles, "
                    f"{r['speed']:.3e} particle-steps/s ({r['production_wall_time_s']:.1f} s)")
            die = runs["die_1"][0]
            n = int(round(die["paste_particle_steps"] / die["steps"]))
            if box is None:
                box = box_input(case, n, die["time_step"], die["steps"], work)
            for nprocs in (1, 2):
                r = run_box(box, n, die["steps"], nprocs)
                runs[f"box_{nprocs}"].append(r)
                log(f"box, {nprocs} rank(s) #{i}: {n} spheres, {r['speed']:.3e} "
                    f"particle-steps/s ({r['loop_s']:.1f} s)")
    best = {k: max(r["speed"] for r in v) for k, v in runs.items()}
    die_speedup = best["die_2"] / best["die_1"]
    box_speedup = best["box_2"] / best["box_1"]
    n_paste = runs["die_1"][0]["paste_particle_steps"] / runs["die_1"][0]["steps"]
    # the first run's peak is its own (ru_maxrss is the largest of any child so far)
    mem1 = runs["die_1"][0]["peak_rss_MiB"]
    out = {"benchmark": "mpi_scaling", "repeats": args.repeats, "squeeze": args.squeeze,
           "paste_particles": round(n_paste), "n_particles": runs["die_1"][0]["n_particles"],
           "steps": runs["die_1"][0]["steps"],
           "speedup_2_vs_1": die_speedup, "lammps_box_speedup_2_vs_1": box_speedup,
           "efficiency": die_speedup / box_speedup,
           "memory_MiB_per_10k": mem1 * 1e4 / n_paste, "memory_MiB_peak_1_rank": mem1,
           "seconds": time.perf_counter() - t0, "runs": runs}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
