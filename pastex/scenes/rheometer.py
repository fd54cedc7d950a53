"""Rheometer scene: periodic simple shear of a bidisperse suspension.

Seed chapters 2-4. A triclinic periodic box at fixed volume fraction is
sheared at constant rate with Lees-Edwards boundaries (``fix deform ... xy
erate ... remap v``); the tilt flips at +-0.5 (the seed's "mapped to -0.5").

Protocols
---------
steady
    shear at ``shear.rate`` for ``shear.strain``; averages over the part of
    the run after ``run.average_from`` (a fraction of the strain), and
    checks that the stresses in that window are steady (:func:`steadiness`).
reversal
    shear for ``strain_forward``, stop for the time of ``rest_strain`` at the
    old rate, then shear at ``-rate`` for ``strain_reverse`` (seed section
    4.2). At cessation and at reversal the particle velocities are set to the
    affine profile of the new rate and the spins to zero: the model has no
    one-body drag toward the affine flow, so without the reset the new rate
    only diffuses in from the periodic images over a strain of order
    St (L/d)^2/eta_r (``shear.reset_velocities = false`` skips the reset,
    to compare). Samples after the reversal are log-spaced from
    ``shear.reversal_resolution`` so the 1e-4 to 1e-3 strain transient is seen.

Each step: velocity-Verlet (``fix nve/sphere``) -> box deformation ->
pair forces (contacts + lubrication); every sample interval the stresses
averaged over the interval are read from LAMMPS (``fix ave/time``).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from pastex.case import Renamed, param, read_as_field
from pastex.engine.forcefield import integrator_command
from pastex.errors import InputError
from pastex.scenes.common import (ContactSection, DumpOutput, LubricationSection, TimeSection,
                                  block_mean, drift_against_noise, dump_commands,
                                  dump_stress_compute, finished_advice, lammps_log_path,
                                  thermo_commands)
from pastex.units import UnitsSection, add_si
from pastex.watchdog import WatchdogSection


@dataclass(frozen=True)
class RheometerParticles:
    """The suspension: bidisperse spheres at a fixed volume fraction (seed: d and 1.4d, 1:1 by volume)."""

    diameters: tuple[float, float] = param((1.0, 1.4), "d", "small and large diameters (the small one is the unit length d)", lo=0, lo_open=True)
    basis: str = param("volume", "-", "whether small_share counts volume or number", choices=("volume", "number"))
    small_share: float = param(0.5, "-", "share of small particles (by basis)", lo=0, hi=1)
    volume_fraction: float = param(0.55, "-", "solid volume fraction phi, below random close "
                                   "packing phi_rcp of the mixture (Desmond & Weeks 2014: 0.634 "
                                   "for equal spheres, 0.647 for the default mixture; "
                                   "docs/rheometer.md)", lo=0, hi=0.74, lo_open=True,
                                   hi_open=True, allowed="(0, phi_rcp)")
    count: int = param(500, "-", "number of particles", lo=10)

    def validate(self, prefix):
        if self.diameters[0] > self.diameters[1]:
            raise InputError(f"{prefix}.diameters must list the small diameter first, got "
                             f"{list(self.diameters)}")
        rcp = random_close_packing(self.diameters, self.small_share, self.basis)
        if self.volume_fraction >= rcp:
            raise InputError(f"{prefix}.volume_fraction = {self.volume_fraction!r} is out of "
                             f"range: it must be < {rcp:.3f}, random close packing of this "
                             f"mixture (diameters {list(self.diameters)}, small_share "
                             f"{self.small_share:g} by {self.basis}): no packing of rigid "
                             "spheres is that dense")


#: random close packing of equal spheres, and the polydispersity (delta) and
#: skewness (S delta^2) coefficients of Desmond & Weeks, Phys. Rev. E 90, 022204 (2014)
_RCP_EQUAL, _RCP_DELTA, _RCP_SKEW = 0.634, 0.0658, 0.0857


def random_close_packing(diameters, small_share: float, basis: str) -> float:
    """Random close packing fraction of a bidisperse mixture [-].

    The empirical fit of Desmond & Weeks (2014) to simulated packings,
    ``phi_rcp = 0.634 + 0.0658 delta + 0.0857 S delta^2``, with ``delta`` the
    standard deviation of the diameter over its mean and ``S`` the skewness
    of the diameter distribution (by number). Fitted for delta up to about
    0.4 (a size ratio of 2 at 1:1 by volume is delta = 0.28); beyond, an
    extrapolation, held below 0.74 (close-packed crystal).

    Parameters
    ----------
    diameters : (float, float)
        Small and large diameter [d].
    small_share : float
        Share of the small spheres [-], by ``basis``.
    basis : {"volume", "number"}
        What ``small_share`` counts.

    Returns
    -------
    float
        phi_rcp [-]: 0.634 for equal spheres.
    """
    d = np.asarray(diameters, float)
    share = np.array([small_share, 1.0 - small_share])
    x = share / d**3 if basis == "volume" else share
    if x.sum() <= 0:
        return _RCP_EQUAL
    x = x / x.sum()
    mean = float((x * d).sum())
    std = math.sqrt(float((x * (d - mean) ** 2).sum()))
    if std <= 1e-12 * mean:
        return _RCP_EQUAL
    delta = std / mean
    skew = float((x * (d - mean) ** 3).sum()) / std**3
    return min(0.74, _RCP_EQUAL + _RCP_DELTA * delta + _RCP_SKEW * skew * delta**2)


@dataclass(frozen=True)
class RheometerRun:
    """Averaging of the run (the keys the die's [run] has too)."""

    average_from: float = param(0.5, "-", "steady averages use strains after this fraction of "
                                "the run (steady) or of the forward phase (reversal)", lo=0,
                                hi=1, hi_open=True)


@dataclass(frozen=True)
class ShearSection:
    """Imposed simple shear and its protocol."""

    rate: float = param(0.1, "1/time", "shear rate gdot (positive)", lo=0, lo_open=True)
    protocol: str = param("steady", "-", "steady: constant rate; reversal: shear, stop, reverse (seed 4.2)", choices=("steady", "reversal"))
    strain: float = param(3.0, "-", "total strain of a steady run", lo=0, lo_open=True)
    strain_forward: float = param(6.0, "-", "reversal: strain sheared before stopping", lo=0, lo_open=True)
    rest_strain: float = param(2.0, "-", "reversal: rest duration, as strain at the forward rate", lo=0)
    strain_reverse: float = param(2.0, "-", "reversal: strain sheared after reversing", lo=0, lo_open=True)
    samples_per_strain: int = param(100, "-", "stress samples (interval averages) per unit strain", lo=1)
    reversal_resolution: float = param(1.0e-5, "-", "reversal: strain of the first sample interval after a rate change; intervals then double", lo=0, lo_open=True)
    reset_velocities: bool = param(True, "-", "reversal: at cessation and at reversal set the velocities to the affine profile of the new rate and the spins to zero; false: the particles keep theirs and the new rate enters through the Lees-Edwards images")


@dataclass(frozen=True)
class OutputSection(DumpOutput):
    """What a run writes besides summary.json and timeseries.csv."""

    dump_frames: int = param(0, "-", "LAMMPS dump frames over the run (OVITO), at equal step "
                             "intervals, one file per phase; 0: none", lo=0)


def _frames_of_interval(interval, data: dict):
    """``output.dump_frames`` for the deprecated ``output.dump_interval`` (strain
    between frames): the run's strain (forward, rest and reverse for the
    reversal) over it, rounded, at least 1; 0 for 0. A value that is not a
    number is passed on for the schema to refuse."""
    if isinstance(interval, bool) or not isinstance(interval, (int, float)):
        return interval
    if not math.isfinite(interval) or interval < 0:
        raise InputError(f"output.dump_interval = {interval!r} is out of range: it must be >= 0 "
                         "(deprecated: write output.dump_frames, frames over the run)")
    if interval == 0:
        return 0
    shear = data.get("shear", {})
    shear = shear if isinstance(shear, dict) else {}

    def strain(key):
        v = shear.get(key, ShearSection.__dataclass_fields__[key].default)
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else 0.0

    if shear.get("protocol", "steady") == "reversal":
        total = strain("strain_forward") + strain("rest_strain") + strain("strain_reverse")
    else:
        total = strain("strain")
    frames = total / interval
    return max(1, round(frames)) if math.isfinite(frames) and frames < 2**62 else 2**62


@dataclass(frozen=True)
class RheometerCase:
    """A rheometer case (``scene = "rheometer"``)."""

    scene_name: ClassVar[str] = "rheometer"
    #: spellings of earlier versions, still read (the summary warns about each)
    renamed: ClassVar[tuple] = (
        Renamed("particles", "paste"),
        Renamed("shear.average_from", "run.average_from"),
        Renamed("output.dump_interval", "output.dump_frames", convert=_frames_of_interval,
                how=" (frames over the run: the run's strain over the strain between "
                    "frames, rounded)"),
    )
    scene: str = param("rheometer", "-", "scene to run", choices=("rheometer",))
    seed: int = param(1, "-", "random seed of the initial configuration", lo=0)
    title: str = param("", "-", "free text copied to summary.json")
    #: read from and written as [paste], as the other scenes' particles are
    particles: RheometerParticles = field(default_factory=RheometerParticles,
                                          metadata={"table": "paste"})
    contact: ContactSection = field(default_factory=ContactSection)
    lubrication: LubricationSection = field(default_factory=LubricationSection)
    shear: ShearSection = field(default_factory=ShearSection)
    run: RheometerRun = field(default_factory=RheometerRun)
    time: TimeSection = field(default_factory=TimeSection)
    output: OutputSection = field(default_factory=OutputSection)
    watchdog: WatchdogSection = field(default_factory=WatchdogSection)
    units: UnitsSection = field(default_factory=UnitsSection)
    read_as: dict | None = read_as_field()


# ---------------------------------------------------------------------------
_PARTS = ("contact", "hydrodynamic", "kinetic", "pair_total")


@dataclass
class _Phase:
    name: str
    rate: float       # signed shear rate [1/time]
    steps: int
    intervals: list   # sample interval lengths [steps], summing to steps


def time_step_plan(case: RheometerCase):
    """The :class:`~pastex.engine.timestep.TimeStepPlan` of a rheometer case."""
    from pastex.engine.timestep import plan_time_step

    t = case.time
    return plan_time_step(case.particles.diameters, case.contact.model(),
                          case.lubrication.as_model(), case.shear.rate, t.stokes_max,
                          density=t.density, dt=t.dt, contact_resolution=t.contact_resolution,
                          lubrication_safety=t.lubrication_safety)


def _phases(case: RheometerCase, steps_per_strain: float) -> list[_Phase]:
    s = case.shear
    coarse = max(1, int(round(steps_per_strain / s.samples_per_strain)))

    def uniform(strain):
        return [coarse] * max(1, int(round(strain * steps_per_strain / coarse)))

    def logspaced(strain):
        # fix ave/time needs each interval to start on a multiple of its length:
        # lengths k, k, 2k, 4k, ... up to the largest k 2^m <= coarse do
        k = max(1, int(round(s.reversal_resolution * steps_per_strain)))
        top = k * 2 ** max(0, int(math.floor(math.log2(max(1, coarse // k)))))
        total = max(1, int(round(strain * steps_per_strain)))
        out, done = [], 0
        while done < total:
            out.append(k)
            done += k
            if k < top and done % (2 * k) == 0:
                k *= 2
        return out

    if s.protocol == "steady":
        iv = uniform(s.strain)
        return [_Phase("shear", s.rate, sum(iv), iv)]
    fw = uniform(s.strain_forward)
    phases = [_Phase("forward", s.rate, sum(fw), fw)]
    if s.rest_strain > 0:
        rest = logspaced(s.rest_strain)
        phases.append(_Phase("rest", 0.0, sum(rest), rest))
    rv = logspaced(s.strain_reverse)
    phases.append(_Phase("reverse", -s.rate, sum(rv), rv))
    return phases


def run(case: RheometerCase, out_dir: Path, quiet: bool = False) -> dict:
    """Run a rheometer case, writing its outputs into ``out_dir``.

    Returns
    -------
    dict
        The summary (also written to ``out_dir/summary.json``).
    """
    from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR

    from pastex.engine.engine import ParticleEngine
    from pastex.engine.packing import bidisperse_counts, build_packing
    from pastex.output import Progress, write_csv, write_json

    t_start = time.perf_counter()
    plan = time_step_plan(case)
    if not quiet:
        print(f"pastex rheometer: {plan.describe()}", flush=True)
        for w in plan.warnings:
            print(f"pastex rheometer: warning: {w}", flush=True)
    p = case.particles
    rng = np.random.default_rng(case.seed)
    counts = bidisperse_counts(p.count, p.diameters, p.small_share, p.basis)
    phases = _phases(case, plan.steps_per_strain)
    total_steps = sum(ph.steps for ph in phases)
    eng = ParticleEngine(log=lammps_log_path(out_dir, case.output))
    try:
        edge = build_packing(eng, counts, p.diameters, p.volume_fraction,
                             case.contact.stiffness, plan.density, rng)
        volume = edge**3
        phi = (counts[0] * p.diameters[0] ** 3 + counts[1] * p.diameters[1] ** 3) * math.pi / 6 / volume
        eng.set_force_field(case.contact.model(), case.lubrication.as_model(),
                            {1: p.diameters[0], 2: p.diameters[1]})
        comp = eng.stress_computes()
        eng.commands([f"timestep {plan.dt:.17g}",
                      integrator_command("pastex_nve", "all", case.lubrication.as_model()),
                      *thermo_commands(case.output, total_steps)])
        if case.output.dump_stress:
            eng.command(dump_stress_compute())
        prog = Progress(total_steps, "rheometer", quiet=quiet)
        watchdog = _watchdog(case, plan, eng, edge)
        rows = []
        strain = 0.0
        t_sim = 0.0
        done = 0
        parts = _PARTS + (("cohesion",) if "cohesion" in comp else ())
        clm = case.contact.critical_load > 0.0
        values = " ".join(f"c_{comp[k]}[*]" for k in parts)
        for n_phase, ph in enumerate(phases):
            eng.command("reset_timestep 0")
            if n_phase == 0 or case.shear.reset_velocities:
                # new rate: affine velocities and zero spins (see module docstring)
                eng.commands([f"velocity all ramp vx {-0.5 * ph.rate * edge:.17g} "
                              f"{0.5 * ph.rate * edge:.17g} y 0 {edge:.17g} sum no units box",
                              "velocity all set NULL 0 0 sum no units box",
                              "set group all omega 0 0 0"])
            if ph.rate != 0.0:
                eng.command(f"fix pastex_def all deform 1 xy erate {ph.rate:.17g} remap v flip yes")
            if case.output.dump_frames > 0:
                every = max(1, total_steps // case.output.dump_frames)
                eng.commands(dump_commands(every, out_dir / f"particles_{ph.name}.lammpstrj",
                                           case.output.dump_stress))
            phase_strain = 0.0
            for k in ph.intervals:
                eng.command(f"fix pastex_avg all ave/time 1 {k} {k} {values}")
                with watchdog.guard(done, t_sim):
                    eng.run(k)
                vec = np.array([eng.lmp.extract_fix("pastex_avg", LMP_STYLE_GLOBAL,
                                                    LMP_TYPE_VECTOR, i)
                                for i in range(6 * len(parts))])
                eng.command("unfix pastex_avg")
                dstrain = ph.rate * k * plan.dt
                t_sim += k * plan.dt
                done += k
                watchdog.check_engine(done, t_sim)
                if not np.all(np.isfinite(vec)):
                    raise watchdog.trip("non_finite", done, t_sim,
                                        f"the stress averaged over the sample ending at strain "
                                        f"{strain + dstrain:.4g} is not finite")
                strain += dstrain
                phase_strain += abs(dstrain)
                rows.append(_row(ph, strain, phase_strain, t_sim, vec, case.lubrication.viscosity,
                                 parts))
                if clm:
                    rows[-1].update(_contact_counts(eng))
                prog.update(done, f"strain {strain:.3g}")
            if ph.rate != 0.0:
                eng.command("unfix pastex_def")
            if case.output.dump_frames > 0:
                eng.command("undump pastex_dump")
        prog.close()
        n_particles = eng.natoms
        solver = eng.squeeze_solver("pastex_nve", case.lubrication.as_model())
    finally:
        eng.close()
    summary = summarize(case, plan, rows, phi, n_particles, total_steps)
    summary.update(solver)
    from pastex.engine.timestep import soft_warning

    soft = soft_warning(summary)
    summary["warnings"] = [soft] if soft else []
    if soft and not quiet:
        print(f"pastex rheometer: warning: {soft}", flush=True)
    # a result that measured nothing is said even with quiet (which silences progress)
    for w in window_warnings(case, summary):
        summary["warnings"].append(w)
        print(f"pastex rheometer: warning: {w}", file=sys.stderr, flush=True)
    summary["wall_time_s"] = time.perf_counter() - t_start
    write_csv(out_dir / "timeseries.csv", rows)
    add_si(case, summary)       # the si block, with [units] only
    write_json(out_dir / "summary.json", summary)
    return summary


def _watchdog(case: RheometerCase, plan, eng, edge: float):
    """The run's health checks (:mod:`pastex.watchdog`): no walls, and the drive's
    speed the largest of the affine profile, ``|rate| edge / 2``."""
    from pastex.engine.packing import bidisperse_counts
    from pastex.watchdog import Watchdog

    p = case.particles
    n1, n2 = bidisperse_counts(p.count, p.diameters, p.small_share, p.basis)
    mean_d = (n1 * p.diameters[0] + n2 * p.diameters[1]) / (n1 + n2)
    # no walls: LAMMPS loses atoms of a periodic box only when a step moves them too far
    fixes = {"overlap": "lower shear.rate"}
    return Watchdog("rheometer", plan.dt, mean_d, 0.5 * abs(case.shear.rate) * edge,
                    overlap_bound=case.watchdog.max_overlap, fixes=fixes, engine=eng)


def _contact_counts(eng) -> dict:
    """Contacts per particle, and the share of them pressed beyond the critical
    load (frictional), at the last force evaluation (pair style contact/clm/pastex)."""
    n = max(eng.natoms, 1)
    # per-rank counts of the pair style
    frictional = eng.sum_over_ranks(float(eng.lmp.extract_pair("nhistory")))
    touching = eng.sum_over_ranks(float(eng.lmp.extract_pair("ncontact")))
    return {"contacts_per_particle": 2.0 * touching / n,
            "frictional_contact_share": frictional / touching if touching else math.nan}


def _row(ph: _Phase, strain, phase_strain, t, vec, eta, names=_PARTS) -> dict:
    from pastex.engine.engine import merge_cohesion, voigt_to_tensor

    # names: the stress parts averaged in vec, 6 values each (cohesion last, if any)
    parts = merge_cohesion({name: voigt_to_tensor(vec[6 * i:6 * i + 6])
                            for i, name in enumerate(names)})
    total = parts["contact"] + parts["hydrodynamic"] + parts["kinetic"]
    row = {"phase": ph.name, "strain": strain, "phase_strain": phase_strain, "time": t,
           "shear_rate": ph.rate}
    for name in ("contact", "hydrodynamic", "kinetic"):
        row[f"{name}_shear_stress"] = parts[name][0, 1]
    row["shear_stress"] = total[0, 1]
    for name in ("contact", "hydrodynamic", "kinetic"):
        row[f"{name}_pressure"] = -np.trace(parts[name]) / 3.0
    row["pressure"] = -np.trace(total) / 3.0
    row["first_normal_difference"] = total[0, 0] - total[1, 1]
    row["pair_virial_residual"] = float(np.abs(parts["contact"] + parts["hydrodynamic"]
                                               - parts["pair_total"]).max())
    row["relative_viscosity"] = total[0, 1] / (eta * ph.rate) if ph.rate else math.nan
    return row


def summarize(case, plan, rows, phi, n_particles, steps) -> dict:
    """Steady-state averages (and reversal figures) from the time series."""
    s = case.shear
    steady_phase = "shear" if s.protocol == "steady" else "forward"
    r = [x for x in rows if x["phase"] == steady_phase]
    # the window by sample count, as the other scenes take theirs: by strain,
    # the sample ending at the start strain fell in or out with round-off
    # (two runs of one case with steps of other sizes counted 10 and 11)
    r = r[min(int(math.floor(case.run.average_from * len(r) + 1e-9)), len(r) - 1):] if r else r
    col = {k: np.array([x[k] for x in r]) for k in r[0]} if r else {}
    eta = case.lubrication.viscosity
    tau, tau_err = block_mean(col["shear_stress"])
    tau_c, _ = block_mean(col["contact_shear_stress"])
    tau_h, _ = block_mean(col["hydrodynamic_shear_stress"])
    pres, _ = block_mean(col["pressure"])
    steady, detail = steadiness(col["shear_stress"], col["pressure"])
    out = {
        "scene": "rheometer",
        "title": case.title,
        "protocol": s.protocol,
        "volume_fraction": phi,
        "shear_rate": s.rate,
        "stokes_number": plan.stokes_number,
        "reduced_shear_rate": plan.reduced_shear_rate,
        "viscous_number": eta * s.rate / pres if pres > 0 else math.nan,
        "relative_viscosity": tau / (eta * s.rate),
        "relative_viscosity_stderr": tau_err / (eta * s.rate),
        "contact_shear_fraction": tau_c / tau if tau else math.nan,
        "hydrodynamic_shear_stress": tau_h,
        "contact_shear_stress": tau_c,
        "shear_stress": tau,
        "stress_ratio": tau / pres if pres else math.nan,
        "particle_pressure": pres,
        "averaged_strain": [float(r[0]["phase_strain"]), float(r[-1]["phase_strain"])],
        "averaged_samples": len(r),
        "window_too_short": len(r) < WINDOW_SAMPLES,
        "steady": steady,
        "steady_detail": detail,
        "n_particles": n_particles,
        "steps": steps,
        "time_step": plan.dt,
        "time_step_limits": {"contact": plan.dt_contact, "lubrication": plan.dt_lubrication},
        "density": plan.density,
        "lubrication_model": case.lubrication.model,
        "lubrication_velocity": case.lubrication.velocity,
        "h_min": case.lubrication.h_min,
        "h_max": case.lubrication.h_max,
        "max_pair_virial_residual": float(max(x["pair_virial_residual"] for x in rows)),
    }
    if "frictional_contact_share" in col:
        # instantaneous at the end of each sample, averaged over the window
        out["contacts_per_particle"] = float(np.mean(col["contacts_per_particle"]))
        share = col["frictional_contact_share"]
        out["frictional_contact_share"] = float(np.mean(share[np.isfinite(share)])) \
            if np.isfinite(share).any() else math.nan
    out.update(hardness(case, plan, pres))
    if s.protocol == "reversal":
        out.update(_reversal_figures(rows, tau_h))
    return out


#: blocks of the window's statistics (standard errors and drift)
_BLOCKS = 8
#: the fewest samples in the averaging window: two per block
WINDOW_SAMPLES = 2 * _BLOCKS
#: relative drift of the window's stresses accepted whatever their noise [-]
DRIFT_TOLERANCE = 0.10


def steadiness(shear_stress, pressure):
    """Whether the averaging window is steady: its stresses drift less than their noise.

    The shear stress and the particle pressure each pass
    :func:`~pastex.scenes.common.drift_against_noise` (the extrusion's
    test): their means in the window's two halves differ by less than
    ``DRIFT_TOLERANCE`` of the mean or by less than twice the standard
    error of the difference (8 blocks per half at most). A window of fewer
    than ``WINDOW_SAMPLES`` samples is not steady: the block statistics of
    the averages need two samples per block.

    Parameters
    ----------
    shear_stress, pressure : array_like
        Interval-averaged sigma_xy and particle pressure P over the window
        [force/length^2].

    Returns
    -------
    steady : bool
    detail : str
        The relative changes between halves and their standard errors, or
        why the window cannot be judged.
    """
    n = len(shear_stress)
    if n < WINDOW_SAMPLES:
        return False, f"window too short ({n} samples, need {WINDOW_SAMPLES})"
    ok_tau, d_tau, se_tau = drift_against_noise(shear_stress, DRIFT_TOLERANCE, _BLOCKS)
    ok_p, d_p, se_p = drift_against_noise(pressure, DRIFT_TOLERANCE, _BLOCKS)
    return ok_tau and ok_p, (f"shear stress {d_tau:+.3f} +- {se_tau:.3f}, pressure {d_p:+.3f} "
                             f"+- {se_p:.3f} (relative change between halves +- standard error)")


def window_warnings(case, summary) -> list[str]:
    """Warnings about the averaging window: too short to average, or not steady."""
    s = case.shear
    window = "shear.strain" if s.protocol == "steady" else "shear.strain_forward"
    n = summary["averaged_samples"]
    if summary["window_too_short"]:
        return [f"the averaging window holds {n} stress sample{'s' if n != 1 else ''}, fewer "
                f"than the {WINDOW_SAMPLES} its block statistics need: relative_viscosity and "
                "the other averages are not measurements (no standard error, no steadiness "
                f"check); lengthen {window}, raise shear.samples_per_strain or lower "
                "run.average_from"]
    if not summary["steady"]:
        g0, g1 = summary["averaged_strain"]
        return [f"not steady: the stresses drift across the averaging window (strain "
                f"{g0:.3g} to {g1:.3g}; {summary['steady_detail']}); the averages are of a "
                f"transient: lengthen {window} or raise run.average_from"]
    return []


def hardness(case, plan, pressure: float) -> dict:
    """Contact overlap against h_min (:func:`pastex.engine.timestep.hardness`)."""
    from pastex.engine.timestep import hardness as _hardness

    return _hardness(min(case.particles.diameters), case.contact.stiffness,
                     case.lubrication.h_min, plan, pressure)


def _reversal_figures(rows, tau_h_steady: float) -> dict:
    """Hydrodynamic-stress transient after reversal (seed section 4.3.2)."""
    rv = [x for x in rows if x["phase"] == "reverse"]
    g = np.array([x["phase_strain"] for x in rv])
    # after reversal the rate is negative: compare magnitudes with the steady value
    th = -np.array([x["hydrodynamic_shear_stress"] for x in rv])
    tc = -np.array([x["contact_shear_stress"] for x in rv])
    ratio = th / tau_h_steady
    i_peak = int(np.argmax(ratio))
    recovered = np.flatnonzero(ratio >= 1.0)
    # the curve at the strains the seed discusses (fig. 4.1 inset), log-interpolated
    at = {}
    for target in (1e-5, 1e-4, 1e-3, 1e-2, 1e-1):
        if g.size and g[0] <= target <= g[-1]:
            at[f"reversal_hydrodynamic_ratio_at_{target:.0e}"] = float(
                np.interp(math.log(target), np.log(g), ratio))
    return {**at,
        "reversal_hydrodynamic_peak_ratio": float(ratio[i_peak]),
        "reversal_hydrodynamic_peak_strain": float(g[i_peak]),
        "reversal_hydrodynamic_recovery_strain": float(g[recovered[0]]) if recovered.size else math.nan,
        "reversal_first_sample_ratio": float(ratio[0]),
        "reversal_contact_stress_initial": float(tc[0]),
    }


#: particle-steps per second of the full model on one core (benchmarks/RESULTS.md):
#: the estimate when no probe is run
_SPEED_ESTIMATE = 2.0e6
#: production speed of the rheometer over the probe's box (the same system,
#: plus the stress averages and the samples; docs/scaling.md "Cost estimates")
RHEOMETER_FACTOR = 0.77


def wall_time_estimate(case: RheometerCase, plan, steps: int, probe: bool | None = None) -> dict:
    """Wall time of a run of ``case`` on this machine [s] (see :mod:`pastex.cost`)."""
    from pastex.cost import estimate, measured_speed
    from pastex.engine.packing import bidisperse_counts, particle_volume

    p = case.particles
    counts = bidisperse_counts(p.count, p.diameters, p.small_share, p.basis)
    speed = measured_speed(case.contact.model(), case.lubrication.as_model(), p.diameters,
                           counts[0] / sum(counts), p.volume_fraction, plan.density, plan.dt,
                           case.shear.rate, static=_SPEED_ESTIMATE, probe=probe)
    # build_packing: compression from phi 0.2, then relaxation runs of 1000
    edge = (particle_volume(counts, p.diameters) / p.volume_fraction) ** (1.0 / 3.0)
    squeeze = (p.volume_fraction / min(0.2, p.volume_fraction)) ** (1.0 / 3.0) - 1.0
    prep_steps = max(2000, 400 * squeeze * edge / p.diameters[0] * 10) + 1000
    return estimate(speed, p.count * prep_steps, p.count * steps, 1.0, RHEOMETER_FACTOR)


def advise(case: RheometerCase) -> dict:
    """What a run of ``case`` would use and cost, without running it."""
    from pastex.scenes.regime_advice import rheometer_regime

    plan = time_step_plan(case)
    s = case.shear
    strain = s.strain if s.protocol == "steady" else s.strain_forward + s.rest_strain + s.strain_reverse
    steps = math.ceil(strain * plan.steps_per_strain)
    eta = case.lubrication.viscosity
    return finished_advice({
        "scene": "rheometer",
        "stokes_number": plan.stokes_number,
        "reduced_shear_rate": plan.reduced_shear_rate,
        "eta_hat": plan.eta_hat,
        "density": plan.density,
        "time_step": plan.dt,
        "time_step_limited_by": plan.limited_by,
        "dt_contact": plan.dt_contact,
        "dt_lubrication": plan.dt_lubrication,
        "time_step_with_implicit_squeeze": plan.dt_implicit,
        "steps_per_strain": plan.steps_per_strain,
        "steps": steps,
        "particle_steps": steps * case.particles.count,
        **wall_time_estimate(case, plan, steps),
        "lubrication_model": case.lubrication.model,
        "lubrication_velocity": case.lubrication.velocity,
        "lubrication_viscosity": eta,
        "stiffness_free_up_to": hardness(case, plan, 0.0)["stiffness_free_up_to"],
        "regime": rheometer_regime(case, plan),
    }, plan.warnings)
