"""pastex: particle simulations of paste extrusion of dense suspensions.

LAMMPS resolves contacts and pairwise lubrication between particles; a FiPy
Darcy solver on a meshed extruder domain carries the pore pressure.
"""

__version__ = "0.1.0"

from pastex.errors import InputError, PastexError, RunFailed  # noqa: F401
