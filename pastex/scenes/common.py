"""What the scenes share: the contact, lubrication and time sections, window statistics, advice."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pastex.case import param
from pastex.engine.forcefield import (LUBRICATION_KINDS, PLUGIN_KINDS, SQUEEZE_KINDS,
                                      VELOCITY_KINDS, ContactModel, LubricationModel)
from pastex.errors import InputError


@dataclass(frozen=True)
class ContactSection:
    """Contact springs (seed eqs. 2.3, 4.3): Hookean normal spring, tangential spring kt = 2/7 kn with a Coulomb cap, no damping."""

    stiffness: float = param(1.0e4, "force/length", "normal spring constant kn", lo=0, lo_open=True)
    friction: float = param(1.0, "-", "particle-particle Coulomb friction mu_p", lo=0)
    cohesion: float = param(0.0, "force", "pull-off force F_a between touching particles "
                            "(0: none); it falls linearly to zero over cohesion_range. Walls "
                            "and the ram do not stick", lo=0)
    cohesion_range: float = param(0.05, "d_ij", "gap over which the cohesion falls to zero",
                                  lo=0, lo_open=True, hi=1, hi_open=True)
    critical_load: float = param(0.0, "force", "critical load F_CL of the friction (seed eq. "
                                 "3.12): contacts whose normal force kn delta is at or below "
                                 "it are frictionless (0: friction on every contact). Walls "
                                 "too (docs/critical-load.md)", lo=0)

    def model(self, wall_friction: float | None = None) -> ContactModel:
        return ContactModel(stiffness=self.stiffness, friction=self.friction,
                            wall_friction=wall_friction, cohesion=self.cohesion,
                            cohesion_range=self.cohesion_range,
                            critical_load=self.critical_load)


@dataclass(frozen=True)
class LubricationSection:
    """Pairwise lubrication (seed eqs. 2.2, 3.8-3.10)."""

    viscosity: float = param(1.0, "force time/length^2", "fluid viscosity eta_f", lo=0, lo_open=True)
    model: str = param("full", "-", "full: Kim & Karrila squeeze+shear+pump (seed eq. 3.9); "
                       "simple: chapter-2 form (eq. 2.2); lammps_poly: LAMMPS lubricate/poly "
                       "(comparison only); none: contacts only", choices=LUBRICATION_KINDS)
    h_min: float = param(1.0e-3, "d_ij", "inner cutoff: gaps below it use h_min "
                         "(d_ij = d_i d_j/(d_i + d_j))", lo=0, lo_open=True)
    h_max: float = param(0.05, "d_ij", "outer cutoff: no lubrication beyond it", lo=0, lo_open=True)
    velocity: str = param("surface", "-", "relative velocity of the shear term: surface: at the "
                          "closest points, spins included (frame invariant); centre: v_i - v_j "
                          "as printed in seed eqs. 2.2b and 4.1a (plugin models only)",
                          choices=VELOCITY_KINDS)
    squeeze: str = param("explicit", "-", "time integration of the normal squeeze term: "
                         "explicit: with the other forces (the step is then limited by the "
                         "squeeze at h_min); implicit: backward in time, by a linear solve "
                         "per step, which lifts that limit (docs/time-step.md, plugin models "
                         "only)", choices=SQUEEZE_KINDS)

    def validate(self, prefix):
        if self.squeeze != "explicit" and self.model not in PLUGIN_KINDS:
            raise InputError(f"{prefix}.squeeze = {self.squeeze!r} needs a pastex model "
                             f"({', '.join(PLUGIN_KINDS)}), not {prefix}.model = {self.model!r}")
        if self.velocity != "surface" and self.model not in PLUGIN_KINDS:
            raise InputError(f"{prefix}.velocity = {self.velocity!r} needs a pastex model "
                             f"({', '.join(PLUGIN_KINDS)}), not {prefix}.model = {self.model!r}")
        if self.h_min >= self.h_max:
            raise InputError(f"{prefix}.h_min = {self.h_min} must be smaller than "
                             f"{prefix}.h_max = {self.h_max}")

    def as_model(self) -> LubricationModel:
        return LubricationModel(viscosity=self.viscosity, h_min=self.h_min,
                                h_max=self.h_max, kind=self.model, velocity=self.velocity,
                                squeeze=self.squeeze)


@dataclass(frozen=True)
class TimeSection:
    """Time step and particle mass; both derived from physics unless given (DESIGN section 2)."""

    stokes_max: float = param(0.01, "-", "upper bound on St = rho gdot d^2/eta_f; sets the "
                              "particle density when density is not given", lo=0, lo_open=True)
    density: float | None = param(None, "mass/d^3", "particle density rho (default: the "
                                  "largest that keeps St <= stokes_max)", lo=0, lo_open=True,
                                  optional=True)
    dt: float | None = param(None, "time", "time step (default: the stability limit; a "
                             "larger value is refused)", lo=0, lo_open=True, optional=True)
    contact_resolution: float = param(25.0, "-", "steps per contact time t_c = pi sqrt(m_eff/kn)",
                                      lo=5.0)
    lubrication_safety: float = param(0.5, "-", "fraction of the Gershgorin lubrication bound used",
                                      lo=0, lo_open=True, hi=1.0)


#: LAMMPS's log in a run directory
LAMMPS_LOG = "log.lammps"
#: the columns of log.lammps's thermo lines (LAMMPS thermo_style custom keywords)
THERMO_COLUMNS = ("step", "time", "atoms", "ke", "press", "pxy", "spcpu")
#: the per-atom columns of every LAMMPS dump
DUMP_COLUMNS = "id type radius x y z vx vy vz omegax omegay omegaz"
#: the compute behind a dump's stress columns, and the columns' names
DUMP_STRESS_COMPUTE = "pastex_dump_sa"
DUMP_STRESS_COLUMNS = ("sxx", "syy", "szz", "sxy", "sxz", "syz")


@dataclass(frozen=True)
class LogOutput:
    """LAMMPS's own log of the run (the keys every scene's [output] has)."""

    lammps_log: bool = param(True, "-", "keep LAMMPS's own log (log.lammps: its commands "
                             "and thermo lines) in the output directory; a run that failed "
                             "leaves it there too, with case.json and failed.txt")
    thermo_lines: int = param(500, "-", "thermo lines in log.lammps over the whole run (step, "
                              "time, atoms, kinetic energy, pressure, pxy, steps per CPU "
                              "second), besides the first and last step LAMMPS prints at "
                              "each run command; 0: those only", lo=0)


@dataclass(frozen=True)
class DumpOutput(LogOutput):
    """The log and the option of per-atom stress in the LAMMPS dumps (die and rheometer)."""

    dump_stress: bool = param(False, "-", "the dumps carry the per-atom pair stress (contact + "
                              "lubrication) times the particle's volume, columns sxx syy szz "
                              "sxy sxz syz [force length], tension positive (LAMMPS compute "
                              "stress/atom NULL pair); needs dump_frames > 0")

    def validate(self, prefix):
        if self.dump_stress and not self.dump_frames > 0:
            raise InputError(f"{prefix}.dump_stress = true needs dumps: set "
                             f"{prefix}.dump_frames > 0")


def lammps_log_path(out_dir, output: LogOutput) -> Path | None:
    """Where the run's LAMMPS log goes: ``out_dir/log.lammps``, or None when not kept."""
    return Path(out_dir) / LAMMPS_LOG if output.lammps_log else None


def thermo_interval(output: LogOutput, steps: int) -> int:
    """Steps between thermo lines for about ``output.thermo_lines`` over ``steps`` steps.

    Parameters
    ----------
    output : LogOutput
        The case's [output] section.
    steps : int
        Time steps of the whole run [-].

    Returns
    -------
    int
        The interval [steps], at least 1; 0 (LAMMPS: only each run's first and
        last step) when ``thermo_lines`` is 0 or the log is not kept.
    """
    if not output.lammps_log or output.thermo_lines == 0:
        return 0
    return max(1, math.ceil(max(1, int(steps)) / output.thermo_lines))


def thermo_commands(output: LogOutput, steps: int) -> list[str]:
    """LAMMPS commands that set the thermo lines of a run of ``steps`` steps (see
    :func:`thermo_interval`); each line is flushed to the log as it is written."""
    return [f"thermo_style custom {' '.join(THERMO_COLUMNS)}",
            "thermo_modify norm no flush yes",
            f"thermo {thermo_interval(output, steps)}"]


def dump_commands(every: int, path, stress: bool) -> list[str]:
    """LAMMPS commands of the dump ``pastex_dump`` of every atom, every ``every`` steps.

    Parameters
    ----------
    every : int
        Steps between frames [-].
    path : path
        The dump file (LAMMPS text dump, for OVITO).
    stress : bool
        Add the per-atom pair stress times volume, columns ``sxx syy szz sxy
        sxz syz`` [force length] (:data:`DUMP_STRESS_COMPUTE`, which the scene
        defines with :func:`dump_stress_compute`).

    Returns
    -------
    list of str
    """
    cols = DUMP_COLUMNS
    cmds = []
    if stress:
        cols += "".join(f" c_{DUMP_STRESS_COMPUTE}[{i}]" for i in range(1, 7))
    cmds.append(f"dump pastex_dump all custom {int(every)} {path} {cols}")
    if stress:
        cmds.append("dump_modify pastex_dump" + "".join(
            f" colname c_{DUMP_STRESS_COMPUTE}[{i}] {name}"
            for i, name in enumerate(DUMP_STRESS_COLUMNS, 1)))
    return cmds


def dump_stress_compute() -> str:
    """The compute of the dumps' stress columns: LAMMPS ``stress/atom NULL pair``,
    contact plus lubrication, the per-atom stress times the atom's volume with
    tension positive (pastex's sign), evaluated only on the steps a frame is written."""
    return f"compute {DUMP_STRESS_COMPUTE} all stress/atom NULL pair"


def block_mean(x, blocks: int = 8):
    """Mean of a time series and its standard error from ``blocks`` block averages.

    Returns ``(mean, nan)`` when the series has fewer than two samples per block.
    """
    x = np.asarray(x, float)
    if x.size < 2 * blocks:
        return float(x.mean()), math.nan
    b = np.array([c.mean() for c in np.array_split(x, blocks)])
    return float(x.mean()), float(b.std(ddof=1) / math.sqrt(blocks))


def window_stderr(x) -> float:
    """Standard error of a window's mean from its per-interval values.

    The scatter of the means of consecutive pairs of intervals (blocks of
    two, :func:`block_mean`, so that neighbouring intervals' correlation does
    not shrink it; an odd count puts three in one block).

    Parameters
    ----------
    x : array_like
        The window's per-interval values [any unit].

    Returns
    -------
    float
        The standard error [unit of x]; nan with fewer than four values or a
        non-finite one.
    """
    x = np.asarray(x if x is not None else [], float)
    if x.size < 4 or not np.all(np.isfinite(x)):
        return math.nan
    return block_mean(x, x.size // 2)[1]


def half_drift(x, blocks: int = 8):
    """Change of the mean between a window's halves and its standard error.

    Each half is cut into up to ``blocks`` consecutive blocks of at least two
    samples; the scatter of the block means gives the standard error of each
    half's mean (blocks, not single samples, so that correlation between
    neighbouring samples does not shrink it).

    Parameters
    ----------
    x : array_like
        The series over the window, equally spaced samples [any unit].
    blocks : int
        Most blocks per half.

    Returns
    -------
    change : float
        Mean of the second half minus mean of the first [unit of x].
    stderr : float
        Its standard error [unit of x]; nan when a half has fewer than four
        samples.
    """
    x = np.asarray(x, float)
    h = len(x) // 2
    k = max(2, min(blocks, h // 2))
    mean_a, se_a = block_mean(x[:h], k)
    mean_b, se_b = block_mean(x[len(x) - h:], k)
    return mean_b - mean_a, math.hypot(se_a, se_b)


def drift_against_noise(x, tolerance: float = 0.10, blocks: int = 8):
    """Whether a series is stationary over its window: drift against noise.

    Steady means the mean changes between the window's two halves
    (:func:`half_drift`) by less than ``tolerance`` of the window's mean, or
    by less than twice the standard error of that change: a drift smaller
    than about two standard errors cannot be told from the noise, and a
    fixed bound alone would call a stationary but noisy series unsteady
    much of the time (docs/extrusion.md).

    Parameters
    ----------
    x : array_like
        The series over the window, equally spaced samples [any unit].
    tolerance : float
        Relative change accepted whatever the noise [-].
    blocks : int
        Most blocks per half for the standard error.

    Returns
    -------
    steady : bool
        False also when the change or its error is not finite (too few
        samples, a non-finite sample).
    change : float
        The change between the halves relative to the mean's magnitude [-].
    stderr : float
        Its standard error, relative to the same [-].
    """
    x = np.asarray(x, float)
    scale = max(abs(float(x.mean())), 1e-300) if x.size else 1.0
    change, stderr = half_drift(x, blocks)
    change, stderr = change / scale, stderr / scale
    steady = (math.isfinite(change) and math.isfinite(stderr)
              and abs(change) < max(tolerance, 2.0 * stderr))
    return bool(steady), change, stderr


#: a cost estimate above this is warned about [s]
COST_WARNING_S = 86400.0
#: the words that mark the warning of an estimate above COST_WARNING_S
COST_WARNING_MARK = "(more than a day)"

#: why an advice figure can be infinite, by key
_UNBOUNDED = {"dt_lubrication": "lubrication.model = 'none': no lubrication limit on the "
              "time step"}


def finished_advice(advice: dict, warnings) -> dict:
    """A scene's advice made strict JSON, its warnings a list, a long run warned about.

    Parameters
    ----------
    advice : dict
        The scene's figures (numbers, strings, bools).
    warnings : sequence of str
        The scene's warnings.

    Returns
    -------
    dict
        ``advice`` with every float finite or None, ``warnings`` (list of
        str, with one more when ``estimated_wall_time_s`` [s] exceeds a day)
        and ``null_reasons`` (why a figure is None, by key; empty when every
        figure is defined). JSON has no infinity: a figure without a bound
        (``dt_lubrication`` without lubrication) is None with its reason.
    """
    out, reasons = {}, {}
    for key, value in advice.items():
        if isinstance(value, float) and not math.isfinite(value):
            reasons[key] = _UNBOUNDED.get(key, f"not a finite number ({value})")
            value = None
        out[key] = value
    warnings = list(warnings)
    cost = out.get("estimated_wall_time_s")
    if cost is not None and cost > COST_WARNING_S:
        cure = ("shorten the run or make the system smaller"
                + (", or set lubrication.squeeze = \"implicit\" (the squeeze then no "
                   "longer limits the step) or raise lubrication.h_min (the step is "
                   "lubrication-limited: docs/time-step.md)"
                   if out.get("time_step_limited_by") == "lubrication" else ""))
        warnings.append(f"the estimated wall time is {cost / 86400.0:.3g} days on one core "
                        f"{COST_WARNING_MARK}: {cure}")
    return {**out, "warnings": warnings, "null_reasons": reasons}
