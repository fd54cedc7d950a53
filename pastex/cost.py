"""Wall-time estimates calibrated on this machine (``pastex advise``).

A scene's cost is its particle-steps over the speed of its force field. The
speed depends on the machine, its load and the model (contacts only,
lubrication, cohesion, the pairs within ``h_max``, the volume fraction), so
it is measured, not assumed: :func:`measured_speed` times a short run of the
case's own force field on a small periodic box of its paste at its volume
fraction, sheared at its rate with its time step (a few seconds), and keeps
the figure in a calibration file so that the next estimate of the same model
costs nothing. The scenes add what the box does not have (walls, the
measurements, the pressure solve) as factors fitted once on dies that are not
the shipped examples (docs/scaling.md, "Cost estimates").

The calibration file is ``speed.json`` in ``$PASTEX_CACHE_DIR`` (default
``$XDG_CACHE_HOME/pastex`` or ``~/.cache/pastex``, where the plugin is
compiled); ``PASTEX_PROBE=0`` (``pastex advise --no-probe``) turns the probe
off: then the stored figure if there is one, else the scene's static one.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pastex.errors import RunFailed

#: particles of the probe's box [-] (large enough for a bulk neighbour count)
PROBE_PARTICLES = 400
#: CPU time of the probe's timed part [s]
PROBE_SECONDS = 1.0
#: version of the probe: a stored figure of another version is measured again
PROBE_VERSION = 2
#: densest box the probe packs (frictionless compression relaxes reliably below it)
MAX_PROBE_FRACTION = 0.62
#: preparation speed over production speed assumed when nothing is measured
STATIC_PREPARATION_RATIO = 4.0
#: start-up of a run: imports, LAMMPS, the mesh [s]
STARTUP_SECONDS = 2.0
#: cost of a step with the implicit squeeze over an explicit one, for the fixed
#: speeds (measured at h_min = 0.001: 2.7x on the tiny die, 15.6 iterations a
#: step; 2.8x on a 300-sphere sheared box, 6.7; benchmarks/implicit_squeeze.py)
IMPLICIT_STEP_COST = 2.8


@dataclass(frozen=True)
class Speed:
    """A measured or assumed speed.

    Attributes
    ----------
    production : float
        Paste particle-steps per second of the production force field [1/s].
    preparation : float
        The same for the damped contact-only springs that make a packing [1/s].
    source : str
        "probe" (measured now), "stored" (measured before on this machine) or
        "static" (the scene's constant: no probe).
    """

    production: float
    preparation: float
    source: str


def _assumed(static: float, lubrication) -> Speed:
    """The scene's fixed speed, nothing measured (a step with the implicit
    squeeze costs :data:`IMPLICIT_STEP_COST` explicit ones)."""
    production = static
    if lubrication.squeeze == "implicit":
        production = static / IMPLICIT_STEP_COST
    return Speed(production, STATIC_PREPARATION_RATIO * static, "static")


def estimate(speed: Speed, preparation_steps: float, production_steps: float,
             preparation_factor: float, production_factor: float) -> dict:
    """A scene's wall-time estimate from its particle-steps and factors [s].

    Parameters
    ----------
    speed : Speed
        Of the case's force field (:func:`measured_speed`).
    preparation_steps, production_steps : float
        Particle-steps of the preparation and of the production [-].
    preparation_factor, production_factor : float
        The scene's speed over the probe's box's, for each [-].

    Returns
    -------
    dict
        ``estimated_wall_time_s`` [s] (with :data:`STARTUP_SECONDS`),
        ``estimated_preparation_s`` [s], ``measured_speed`` [particle-steps/s]
        (the probe's production speed) and ``speed_source``.
    """
    prep = preparation_steps / (speed.preparation * preparation_factor)
    prod = production_steps / (speed.production * production_factor)
    return {"estimated_wall_time_s": STARTUP_SECONDS + prep + prod,
            "estimated_preparation_s": prep, "measured_speed": speed.production,
            "speed_source": speed.source}


def cache_path() -> Path:
    """The calibration file, next to the compiled plugin [-]."""
    from pastex.engine.plugin import cache_dir

    return cache_dir() / "speed.json"


_STATIC = threading.local()


@contextlib.contextmanager
def _flag(name: str):
    """Set a thread-local flag of this module within the block."""
    before = getattr(_STATIC, name, False)
    setattr(_STATIC, name, True)
    try:
        yield
    finally:
        setattr(_STATIC, name, before)


def static_speeds():
    """Within: estimates from the scenes' fixed speeds only (no probe, no file).

    For the checks before a run (``pastex run`` and each sweep point advise
    their case for its limits): a probe there would cost seconds per point,
    and on several MPI ranks one rank finding a figure another has just
    stored would take them down different paths.
    """
    return _flag("on")


def no_probes():
    """Within: stored figures are used, but nothing is probed (``pastex advise --no-probe``)."""
    return _flag("no_probe")


def probing_enabled() -> bool:
    """Whether an estimate may run a probe (``PASTEX_PROBE`` is not 0, not within
    :func:`no_probes`)."""
    if getattr(_STATIC, "no_probe", False):
        return False
    return os.environ.get("PASTEX_PROBE", "1").strip().lower() not in ("0", "false", "no", "off")


def model_key(contact, lubrication, diameters, number_share, volume_fraction, dt, rate) -> str:
    """What the speed depends on, coarsely (one probe serves nearby cases).

    The contact and lubrication models' settings, the size ratio and share,
    the volume fraction to 0.02, the strain per step to a factor ~1.5 (it
    sets how often the neighbour lists are rebuilt), and the machine.
    """
    strain_per_step = max(rate * dt, 1e-12)
    parts = {
        "v": PROBE_VERSION, "host": platform.node(), "cpus": os.cpu_count(),
        "contact": repr(contact), "lubrication": repr(lubrication),
        "ratio": round(diameters[1] / diameters[0], 3), "share": round(number_share, 2),
        "phi": round(round(volume_fraction / 0.02) * 0.02, 4),
        "strain_step": round(math.log(strain_per_step) / math.log(1.5)),
    }
    return json.dumps(parts, sort_keys=True)


def _read_cache() -> dict:
    try:
        return json.loads(cache_path().read_text())
    except (OSError, ValueError):
        return {}


def _store(key: str, value: dict) -> None:
    """Add one figure to the calibration file (write, then rename: never half-written)."""
    path = cache_path()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        data = _read_cache()
        data[key] = value
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
        os.replace(tmp, path)
    except OSError:
        pass        # a read-only home: the estimate is still made, just not kept


def measured_speed(contact, lubrication, diameters, number_share, volume_fraction, density,
                   dt, rate, static: float, probe: bool | None = None) -> Speed:
    """Speed of a force field on this machine: stored, else probed, else ``static``.

    Parameters
    ----------
    contact, lubrication : ContactModel, LubricationModel
        The production force field (as the scene defines it).
    diameters : (float, float)
        Small and large diameters [d].
    number_share : float
        Share of small particles by number [-].
    volume_fraction : float
        Paste volume fraction of the probe's box [-] (clipped to 0.40-0.62).
    density : float
        Particle density [mass/d^3].
    dt : float
        Production time step [time].
    rate : float
        Shear rate of the probe's box [1/time] (the scene's characteristic
        rate).
    static : float
        The scene's speed when nothing is measured [particle-steps/s].
    probe : bool, optional
        Run a probe when nothing is stored (default: unless ``PASTEX_PROBE=0``).
    """
    if getattr(_STATIC, "on", False):
        return _assumed(static, lubrication)
    phi = _box_fraction(volume_fraction)
    key = model_key(contact, lubrication, diameters, number_share, phi, dt, rate)
    stored = _read_cache().get(key)
    if stored:
        return Speed(stored["production"], stored["preparation"], "stored")
    if not (probing_enabled() if probe is None else probe):
        return _assumed(static, lubrication)
    try:
        production, preparation = _probe(contact, lubrication, diameters, number_share, phi,
                                         density, dt, rate)
    except RunFailed:
        # (a box that would not pack or run: the estimate is still made, unmeasured)
        return _assumed(static, lubrication)
    _store(key, {"production": production, "preparation": preparation,
                 "measured": time.strftime("%Y-%m-%dT%H:%M:%S")})
    return Speed(production, preparation, "probe")


def probed_speed(contact, lubrication, diameters, number_share, volume_fraction, density,
                 dt, rate) -> float:
    """Production speed of a force field measured now by a fresh probe, nothing
    read from or kept in the calibration file [particle-steps/s]; the
    arguments as :func:`measured_speed`'s."""
    return _probe(contact, lubrication, diameters, number_share,
                  _box_fraction(volume_fraction), density, dt, rate)[0]


def _box_fraction(volume_fraction: float) -> float:
    """The probe box's volume fraction for a paste's [-]: clipped to 0.40-0.62."""
    return float(np.clip(volume_fraction, 0.40, MAX_PROBE_FRACTION))


def _timed_run(eng, particles: int, seconds: float) -> float:
    """Particle-steps per second of the engine's current model [1/s].

    Timed in the CPU time of the calling thread (where LAMMPS runs: the
    plugin has no OpenMP), not the wall clock: on a machine whose cores
    other work shares, the wall clock would store a figure as slow as the
    load made it (1.9x here with two runs on the two cores), and every later
    estimate of the model would keep it. On an idle machine the two clocks
    agree.
    """
    eng.run(20)                                 # neighbour lists, first contacts
    steps, elapsed = 50, 0.0
    while True:
        t0 = time.thread_time()
        eng.run(steps)
        elapsed = time.thread_time() - t0
        if elapsed >= 0.2 * seconds or steps >= 1_000_000:
            break
        steps = int(steps * max(2.0, 0.25 * seconds / max(elapsed, 1e-6)))
    # the timed part proper, sized from the trial
    n = max(steps, int(steps * seconds / max(elapsed, 1e-6)))
    t0 = time.thread_time()
    eng.run(n)
    return particles * n / max(time.thread_time() - t0, 1e-9)


def _probe(contact, lubrication, diameters, number_share, phi, density, dt, rate):
    """Time the production model and the preparation springs on a periodic box."""
    from pastex.engine.engine import ParticleEngine
    from pastex.engine.forcefield import integrator_command
    from pastex.engine.packing import build_packing

    n = PROBE_PARTICLES
    counts = (int(round(number_share * n)), n - int(round(number_share * n)))
    eng = ParticleEngine()
    try:
        edge = build_packing(eng, counts, diameters, phi, contact.stiffness, density,
                             np.random.default_rng(12345))
        m_small = density * math.pi * diameters[0] ** 3 / 6.0
        t_c = math.pi * math.sqrt(0.5 * m_small / contact.stiffness)
        damp = 2.0 * math.sqrt(contact.stiffness / (0.5 * m_small)) * 0.5 * m_small
        eng.commands(["pair_style granular",
                      f"pair_coeff * * hooke {contact.stiffness:.17g} {damp:.17g} "
                      "tangential linear_nohistory 0.0 0.0 damping viscoelastic",
                      f"timestep {t_c / 25.0:.17g}", "fix pastex_probe_nve all nve/sphere",
                      f"fix pastex_probe_drag all viscous {m_small / (20.0 * t_c):.17g}"])
        preparation = _timed_run(eng, n, 0.3 * PROBE_SECONDS)
        eng.commands(["unfix pastex_probe_drag", "velocity all set 0 0 0"])
        eng.set_force_field(contact, lubrication, {1: diameters[0], 2: diameters[1]})
        if lubrication.squeeze == "implicit":
            eng.commands(["unfix pastex_probe_nve",
                          integrator_command("pastex_probe_nve", "all", lubrication)])
        eng.commands([f"timestep {dt:.17g}",
                      f"velocity all ramp vx {-0.5 * rate * edge:.17g} {0.5 * rate * edge:.17g} "
                      f"y 0 {edge:.17g} sum no units box",
                      f"fix pastex_probe_def all deform 1 xy erate {rate:.17g} remap v flip yes"])
        production = _timed_run(eng, n, PROBE_SECONDS)
    finally:
        eng.close()
    return production, preparation
