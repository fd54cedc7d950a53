"""pastex.solvers."""

# Lazy exports (PEP 562): importing pastex.solvers must not pull in FiPy, so
# that the CLI's --help stays instant.
_EXPORTS = {
    "DarcySolver": "pastex.solvers.darcy",
    "FixedPressure": "pastex.solvers.darcy",
    "NoFlux": "pastex.solvers.darcy",
    "PrescribedFlux": "pastex.solvers.darcy",
    "PermeabilityClampWarning": "pastex.solvers.darcy",
    "KozenyCarman": "pastex.solvers.permeability",
    "ConstantPermeability": "pastex.solvers.permeability",
}


def __getattr__(name):
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'pastex.solvers' has no attribute {name!r}")
