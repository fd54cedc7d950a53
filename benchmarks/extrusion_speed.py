"""Extrusion driver overhead: pastex's small-die extrusion against plain LAMMPS.

What is compared (one core each, in one script run, interleaved A B C A B C ...):

A  pastex
    ``ExtrusionRun.execute()`` of the small-die force-drive case, the code
    ``pastex run`` calls, with the setup (random fill and compaction) done
    beforehand and not timed: the production loop with its Python work
    (per-atom arrays out of LAMMPS, binning into cells, outlet removal,
    refill, time series, field files, summary).
B  plain LAMMPS, idiomatic input
    the same state (``write_data`` at the end of A's setup), the same pair
    style and coefficients, fixes, per-atom stress computes averaged by
    ``fix ave/atom`` at A's sampling, the same time step and number of steps,
    run by the wheel's ``lmp`` binary: one ``run`` per interval, then outlet
    deletion (``delete_atoms`` of the paste past the exit) and refill of the insertion box
    towards the fill fraction (``create_atoms random`` with an overlap test,
    half of the new spheres made large). No binning (that is the
    measurement A does in Python).
C  plain LAMMPS, replay
    every LAMMPS command A issued during production (recorded), replayed by
    ``lmp`` from the same state: identical physics step for step, no Python.
    A / C isolates the cost of Python itself; A / B adds the cost of A's
    choices (one ``run`` per sample, i.e. 5 LAMMPS run setups per interval,
    against 1 in B).

Speed = paste particle-steps / s: the sum over intervals of (paste particles
at the start of the interval x steps of the interval); the frozen wall
spheres (about 1.8 per paste particle here) are not counted. Times are CPU
seconds (``time.process_time`` for A, ``RUSAGE_CHILDREN`` for B and C) of the
production phase: for B and C the CPU time of the same input stopped before
its first ``run`` (start-up, plugin load, read_data) is subtracted. Wall
times are reported alongside. ``ratio_vs_lmp`` = A / B from the best
(smallest) CPU time of each; ``ratio_vs_lmp_replay`` = A / C. On a loaded
machine repeats of the same run differ by 10-20%, more than the Python
cost, so A's CPU time outside LAMMPS commands (numpy, ``extract_*``, files;
every ``ParticleEngine.command`` is timed) is reported too
(``pastex_python_cpu_s``, ``pastex_python_share``).

``--memory`` adds (``--memory-only``: only) the peak resident memory (VmHWM)
of a ``pastex run`` of the seed-size die in a child process, with short
compaction and run (``--seed-compaction-steps``, 4 intervals of
``--seed-interval-steps`` steps): the particle count is the seed die's, the
step counts are not.

Usage::

    python benchmarks/extrusion_speed.py [--repeats 3] [--intervals 4] [--memory]

Progress goes to stderr; the last stdout line is one JSON object.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
import resource  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

#: the small-die case of examples/small_die.toml (Case A physics), shortened
SMALL_DIE = {
    "scene": "extrusion",
    "title": "benchmark: small die, force drive",
    "seed": 1,
    "die": {"preset": "small", "wall_friction": 0.0},
    "paste": {"diameters": [1.0, 1.5], "basis": "number", "small_share": 0.5,
              "fill_fraction": 0.5},
    "contact": {"stiffness": 1.0e4, "friction": 1.0},
    "lubrication": {"viscosity": 0.05, "model": "full", "h_min": 0.02, "h_max": 0.1},
    "drive": {"kind": "force", "force": 1.0},
    "run": {"compaction_steps": 2000, "intervals": 4, "field_frames": 10},
}
#: simulated time per interval, as in examples/small_die.toml (16 over 40 intervals)
INTERVAL_TIME = 0.4

_PASTE_TYPES = (1, 2)
_WALL_TYPES = (3, 4)


def log(msg: str) -> None:
    print(f"[extrusion_speed] {msg}", file=sys.stderr, flush=True)


def case_data(intervals: int) -> dict:
    data = json.loads(json.dumps(SMALL_DIE))
    data["run"]["intervals"] = intervals
    data["run"]["duration"] = INTERVAL_TIME * intervals
    return data


def lmp_binary() -> Path:
    from pastex.engine.lmp import lammps_prefix

    return lammps_prefix() / "lmp"


def lmp_env() -> dict:
    env = dict(os.environ)
    # the lmp binary links libmpi.so.12, which the mpich wheel puts here
    lib = str(Path(sys.prefix) / "lib")
    old = env.get("LD_LIBRARY_PATH")
    env["LD_LIBRARY_PATH"] = lib + (":" + old if old else "")
    return env


# ---------------------------------------------------------------------------
# A: pastex


class _Recorder:
    """Wraps ``ParticleEngine.command`` to keep every command of the production phase.

    ``_create`` sets the radii of inserted spheres through the numpy view of
    LAMMPS's arrays, not by a command: before its ``set atom a*b density``
    the radii are read back and written as ``set atom i diameter`` lines, so
    that a replay inserts the same spheres.
    """

    def __init__(self, eng):
        self.eng = eng
        self.inner = eng.command
        self.lines: list[str] = []
        self.cpu_in_lammps = 0.0  # CPU s spent inside LAMMPS commands (run, group, ...)
        eng.command = self

    def __call__(self, cmd: str) -> None:
        m = re.match(r"set atom (\d+)\*(\d+) density", cmd)
        if m:
            first, last = int(m.group(1)), int(m.group(2))
            n = self.eng.lmp.extract_setting("nlocal")
            ids = self.eng.lmp.numpy.extract_atom("id")[:n]
            radius = self.eng.lmp.numpy.extract_atom("radius")[:n]
            for i, r in zip(ids.tolist(), radius.tolist()):
                if first <= i <= last:
                    self.lines.append(f"set atom {i} diameter {2.0 * r:.17g}")
        self.lines.append(cmd)
        cpu0 = time.process_time()
        try:
            self.inner(cmd)
        finally:
            self.cpu_in_lammps += time.process_time() - cpu0


def pastex_setup(case, out: Path):
    from pastex.scenes.extrusion import ExtrusionRun

    out.mkdir(parents=True, exist_ok=True)
    run = ExtrusionRun(case, out, quiet=True)
    run.setup()
    return run


def pastex_production(case, out: Path) -> dict:
    """Set up (untimed), then time ``execute()`` with its setup step skipped."""
    run = pastex_setup(case, out)
    n_paste0 = int(sum(run.eng.lmp.numpy.extract_atom("type")[:run.eng.natoms] <= 2))
    rec = _Recorder(run.eng)
    run.setup = lambda: None  # done above: execute() then times production only
    cpu0, wall0 = time.process_time(), time.perf_counter()
    summary = run.execute()
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    import csv

    with open(out / "timeseries.csv") as fh:
        counts = [n_paste0] + [int(r["particles"]) for r in csv.DictReader(fh)]
    steps = int(summary["steps"])
    per_interval = steps // case.run.intervals
    result = {"cpu_s": cpu, "wall_s": wall, "steps": steps,
              "particle_steps": per_interval * sum(counts[:-1]),
              "counts": counts, "commands": rec.lines,
              # CPU of execute() outside LAMMPS commands: numpy, extract_*, files
              "python_cpu_s": cpu - rec.cpu_in_lammps}
    return result


# ---------------------------------------------------------------------------
# B and C: plain LAMMPS


def preamble(run, data_file: Path) -> list[str]:
    """Input lines that rebuild A's production model from the data file."""
    from pastex.engine import plugin
    from pastex.engine.forcefield import pair_commands
    from pastex.engine.plugin import HYDRO_STRESS_COMPUTE

    case, g = run.case, run.geom
    d = run.diam
    lines = ["units lj", "atom_style sphere", "atom_modify map array", "comm_modify vel yes",
             "newton on", "boundary f f p", f"read_data {data_file}",
             "neighbor 0.3 bin", "neigh_modify delay 0 every 1 check yes"]
    lines += plugin.load_commands()
    lines += pair_commands(case.contact.model(case.die.wall_friction), case.lubrication.as_model(),
                           {1: d[0], 2: d[1], 3: g.wall_diameter, 4: g.wall_diameter},
                           wall_types=_WALL_TYPES)
    lines += [
        "group pastex_paste type 1 2",
        "group pastex_walls type 3 4",
        "group pastex_ram type 4",
        "thermo_style custom step", "thermo 0",
        f"timestep {run.plan.dt:.17g}",
        "fix pastex_nve pastex_paste nve/sphere",
        "compute pastex_sa pastex_paste stress/atom NULL pair",
        f"compute pastex_sh pastex_paste {HYDRO_STRESS_COMPUTE}",
        f"region pastex_ins block {run.xlo:.17g} {run.x_back + case.insertion_length:.17g} "
        "INF INF INF INF units box",
        f"fix pastex_drive pastex_paste addforce {case.drive.force:.17g} 0.0 0.0 region pastex_ins",
    ]
    return lines


def native_input(run, data_file: Path, ave_atom: str, sub: int) -> list[str]:
    """B: an idiomatic LAMMPS input with A's physics, sampling and run length."""
    case, g = run.case, run.geom
    d_small, d_large = run.diam
    L, x0, h0 = case.insertion_length, run.x_back, 0.5 * g.barrel_width
    rho = run.plan.density
    # mean sphere volume of the 1:1 mix and the refill target of the box
    v_mean = 3.141592653589793 / 6.0 * 0.5 * (d_small ** 3 + d_large ** 3)
    target = case.paste.fill_fraction * L * g.barrel_width * g.depth
    steps = sub * case.run.samples_per_interval
    lines = preamble(run, data_file)
    lines += [
        ave_atom,
        f"region pastex_out block {g.x_exit + 0.5:.17g} INF INF INF INF INF units box",
        f"region pastex_fill block {x0 + 0.5:.17g} {x0 + L:.17g} {-h0 + 0.5:.17g} "
        f"{h0 - 0.5:.17g} INF INF units box",
        f"variable deficit equal {target:.17g}-mass(pastex_paste,pastex_ins)/{rho:.17g}",
        f"variable nins equal ternary(v_deficit>0,floor(v_deficit/{v_mean:.17g}),0)",
        'print "PASTEX_COUNT $(count(pastex_paste))"',
        "variable k loop ${nint}",
        "label pastex_interval",
        f"run {steps}",
        # outlet: paste past the die exit leaves (the walls stay)
        "group pastex_past region pastex_out",
        "group pastex_gone intersect pastex_past pastex_paste",
        "delete_atoms group pastex_gone compress yes",
        "group pastex_past delete", "group pastex_gone delete",
        "variable n0 equal $(atoms)",
        "variable vbx equal $(vcm(pastex_paste,x,pastex_ins))",
        "variable vby equal $(vcm(pastex_paste,y,pastex_ins))",
        "create_atoms 1 random ${nins} $(v_k+12345) pastex_fill "
        f"overlap {d_large:.17g} maxtry 20 units box",
        "group pastex_new id > ${n0}",
        "set group pastex_new type/fraction 2 0.5 $(v_k+777)",
        f"set group pastex_new diameter {d_small:.17g}",
        "group pastex_large type 2",
        "group pastex_new_large intersect pastex_new pastex_large",
        f"set group pastex_new_large diameter {d_large:.17g}",
        f"set group pastex_new density {rho:.17g}",
        "velocity pastex_new set ${vbx} ${vby} 0 sum no units box",
        "group pastex_paste type 1 2",
        "group pastex_new delete", "group pastex_large delete", "group pastex_new_large delete",
        'print "PASTEX_COUNT $(count(pastex_paste))"',
        "next k",
        "jump SELF pastex_interval",
    ]
    return lines


def replay_input(run, data_file: Path, commands: list[str]) -> list[str]:
    """C: A's production commands, in order, after the same preamble."""
    lines = preamble(run, data_file)
    lines.append('if "${nint} == 0" then quit')
    lines += commands
    lines.append('print "PASTEX_COUNT $(count(pastex_paste))"')
    return lines


def run_lmp(lines: list[str], work: Path, name: str, nint: int) -> dict:
    """Run ``lmp`` on an input; CPU (children rusage) and wall seconds."""
    path = work / f"in.{name}"
    # the zero-interval variant of an input stops before its first run
    if "quit" not in "\n".join(lines):
        lines = lines[:]
        lines.insert(lines.index("variable k loop ${nint}"), 'if "${nint} == 0" then quit')
    path.write_text("\n".join(lines) + "\n")
    cmd = [str(lmp_binary()), "-in", str(path), "-var", "nint", str(nint),
           "-nocite", "-log", "none"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=lmp_env(), cwd=work)
    wall = time.perf_counter() - wall0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).splitlines()[-15:])
        raise SystemExit(f"lmp failed on {path} (exit {proc.returncode}):\n{tail}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    loop = sum(float(x) for x in re.findall(r"Loop time of ([0-9.eE+-]+)", proc.stdout))
    counts = [int(x) for x in re.findall(r"PASTEX_COUNT (\d+)", proc.stdout)]
    loops = re.findall(r"Loop time of [0-9.eE+-]+ on \d+ procs for (\d+) steps", proc.stdout)
    steps = sum(int(x) for x in loops)
    return {"cpu_s": cpu, "wall_s": wall, "loop_s": loop, "counts": counts, "steps": steps}


# ---------------------------------------------------------------------------
# memory of the seed-size die


def seed_case_data(compaction_steps: int, interval_steps: int) -> dict:
    from pastex.scenes import load_case
    from pastex.scenes.extrusion import time_step_plan

    data = json.loads(json.dumps(SMALL_DIE))
    data["title"] = "benchmark: seed-size die, memory"
    data["die"]["preset"] = "seed"
    data["run"] = {"compaction_steps": compaction_steps, "intervals": 4, "field_frames": 4}
    _, case = load_case(data=data)
    data["run"]["duration"] = 4 * interval_steps * time_step_plan(case).dt
    return data


def _toml(data: dict) -> str:
    def val(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)

    top = [f"{k} = {val(v)}" for k, v in data.items() if not isinstance(v, dict)]
    tables = [f"\n[{k}]\n" + "\n".join(f"{kk} = {val(vv)}" for kk, vv in v.items())
              for k, v in data.items() if isinstance(v, dict)]
    return "\n".join(top) + "\n" + "\n".join(tables) + "\n"


def memory_child(case_file: str, out: str) -> None:
    """In a fresh process: ``pastex run`` the case, print VmHWM and particle count."""
    from pastex.cli import main

    t0 = time.perf_counter()
    rc = main(["run", case_file, "--out", out, "--quiet"])
    hwm = next(int(line.split()[1]) for line in open("/proc/self/status")
               if line.startswith("VmHWM:"))
    summary = json.loads((Path(out) / "summary.json").read_text()) if rc == 0 else {}
    print(json.dumps({"rc": rc, "vmhwm_kib": hwm,
                      "maxrss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                      "n_particles": summary.get("n_particles"), "steps": summary.get("steps"),
                      "wall_s": time.perf_counter() - t0}))


def measure_memory(args, work: Path) -> dict:
    data = seed_case_data(args.seed_compaction_steps, args.seed_interval_steps)
    case_file = work / "seed_die.toml"
    case_file.write_text(_toml(data))
    log(f"memory: pastex run of the seed-size die ({case_file}) in a child process")
    proc = subprocess.run([sys.executable, __file__, "--memory-child", str(case_file),
                           str(work / "seed_out")], capture_output=True, text=True)
    if proc.returncode != 0 or not proc.stdout.strip():
        raise SystemExit(f"memory child failed:\n{proc.stderr[-3000:]}")
    m = json.loads(proc.stdout.strip().splitlines()[-1])
    if m["rc"] != 0:
        raise SystemExit(f"pastex run of the seed die failed:\n{proc.stderr[-3000:]}")
    log(f"memory: peak RSS {m['vmhwm_kib'] / 1024:.0f} MiB, {m['n_particles']} paste particles "
        f"at the end, {m['steps']} production steps, {m['wall_s']:.0f} s")
    return {"peak_rss_mib_seed_die": round(m["vmhwm_kib"] / 1024, 1),
            "seed_die_n_particles": m["n_particles"], "seed_die_steps": m["steps"],
            "seed_die_compaction_steps": args.seed_compaction_steps,
            "seed_die_wall_s": round(m["wall_s"], 1)}


# ---------------------------------------------------------------------------


def speed(args, work: Path) -> dict:
    from pastex.scenes import load_case

    _, case = load_case(data=case_data(args.intervals))
    log(f"small die: setup for the data file, {args.intervals} intervals of "
        f"{INTERVAL_TIME} time units")
    run = pastex_setup(case, work / "setup")
    data_file = work / "state.data"
    run.eng.command(f"write_data {data_file} nocoeff")
    n_atoms = run.eng.natoms
    run.eng.close()

    a_runs, b_runs, c_runs = [], [], []
    native = replay = None
    for rep in range(args.repeats):
        a = pastex_production(case, work / f"pastex_{rep}")
        a_runs.append(a)
        log(f"A pastex   #{rep}: {a['cpu_s']:.2f} s CPU, {a['wall_s']:.2f} s wall, "
            f"of which {a['python_cpu_s']:.3f} s outside LAMMPS commands, "
            f"{a['steps']} steps, paste {a['counts'][0]} -> {a['counts'][-1]}")
        if rep == 0:
            ave = next(c for c in a["commands"] if c.startswith("fix pastex_saavg"))
            sub = int(ave.split()[6])
            native = native_input(run, data_file, ave, sub)
            replay = replay_input(run, data_file, a["commands"])
            b0 = run_lmp(native, work, "native", 0)
            c0 = run_lmp(replay, work, "replay", 0)
            log(f"lmp start-up (read_data, plugin): {b0['cpu_s']:.2f} s CPU (native), "
                f"{c0['cpu_s']:.2f} s CPU (replay)")
        b = run_lmp(native, work, "native", args.intervals)
        b.update(cpu_s=b["cpu_s"] - b0["cpu_s"], wall_s=b["wall_s"] - b0["wall_s"])
        b["particle_steps"] = (b["steps"] // args.intervals) * sum(b["counts"][:-1])
        b_runs.append(b)
        log(f"B lmp      #{rep}: {b['cpu_s']:.2f} s CPU, {b['wall_s']:.2f} s wall, "
            f"loop {b['loop_s']:.2f} s, {b['steps']} steps, "
            f"paste {b['counts'][0]} -> {b['counts'][-1]}")
        c = run_lmp(replay, work, "replay", args.intervals)
        c.update(cpu_s=c["cpu_s"] - c0["cpu_s"], wall_s=c["wall_s"] - c0["wall_s"])
        c["particle_steps"] = a_runs[0]["particle_steps"]
        if c["counts"] != a_runs[0]["counts"][-1:]:
            log(f"warning: the replay ends with {c['counts']} paste particles, pastex with "
                f"{a_runs[0]['counts'][-1]}")
        c_runs.append(c)
        log(f"C replay   #{rep}: {c['cpu_s']:.2f} s CPU, {c['wall_s']:.2f} s wall, "
            f"loop {c['loop_s']:.2f} s, {c['steps']} steps")

    def best(runs, key="cpu_s"):
        r = min(runs, key=lambda r: r[key])
        return r["particle_steps"] / r[key]

    def median(runs, key="cpu_s"):
        v = sorted(r["particle_steps"] / r[key] for r in runs)
        return v[len(v) // 2]

    a_best, b_best, c_best = best(a_runs), best(b_runs), best(c_runs)
    a_cpu = min(r["cpu_s"] for r in a_runs)
    c_cpu = min(r["cpu_s"] for r in c_runs)
    return {
        "pastex_particle_steps_per_s": round(a_best),
        "lmp_particle_steps_per_s": round(b_best),
        "lmp_replay_particle_steps_per_s": round(c_best),
        "ratio_vs_lmp": round(a_best / b_best, 3),
        "ratio_vs_lmp_replay": round(a_best / c_best, 3),
        "ratio_vs_lmp_median": round(median(a_runs) / median(b_runs), 3),
        "ratio_vs_lmp_wall": round(best(a_runs, "wall_s") / best(b_runs, "wall_s"), 3),
        "pastex_cpu_minus_replay_s_per_interval": round((a_cpu - c_cpu) / args.intervals, 3),
        "pastex_python_cpu_s": [round(r["python_cpu_s"], 3) for r in a_runs],
        "pastex_python_share": round(min(r["python_cpu_s"] / r["cpu_s"] for r in a_runs), 4),
        "n_particles": a_runs[0]["counts"][0],
        "n_atoms_with_walls": n_atoms,
        "steps": a_runs[0]["steps"],
        "steps_per_interval": a_runs[0]["steps"] // args.intervals,
        "lmp_steps": b_runs[0]["steps"],
        "pastex_cpu_s": [round(r["cpu_s"], 3) for r in a_runs],
        "lmp_cpu_s": [round(r["cpu_s"], 3) for r in b_runs],
        "lmp_replay_cpu_s": [round(r["cpu_s"], 3) for r in c_runs],
        "pastex_wall_s": [round(r["wall_s"], 3) for r in a_runs],
        "lmp_wall_s": [round(r["wall_s"], 3) for r in b_runs],
        "lmp_particle_steps": b_runs[0]["particle_steps"],
        "pastex_particle_steps": a_runs[0]["particle_steps"],
        "timing": "CPU s of the production phase, best of repeats",
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3, help="interleaved repeats of A, B, C")
    p.add_argument("--intervals", type=int, default=4, help="sampling intervals (>= 4)")
    p.add_argument("--memory", action="store_true", help="also the seed-die memory peak")
    p.add_argument("--memory-only", action="store_true", help="only the seed-die memory peak")
    p.add_argument("--seed-compaction-steps", type=int, default=500)
    p.add_argument("--seed-interval-steps", type=int, default=50)
    p.add_argument("--keep", default=None, help="keep the work directory here")
    p.add_argument("--memory-child", nargs=2, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.memory_child:
        memory_child(*args.memory_child)
        return 0
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="pastex_xspeed_"))
    work.mkdir(parents=True, exist_ok=True)
    out = {}
    try:
        if not args.memory_only:
            out.update(speed(args, work))
        if args.memory or args.memory_only:
            out.update(measure_memory(args, work))
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
