"""Permeability models k(phi) for the Darcy pore-pressure solver.

A model is any object with ``__call__(volume_fraction) -> k`` [length^2]
(vectorised over cells) and a ``default_range`` (kmin, kmax) [length^2] used
to clamp k when the solver is not given one. Two are provided.
"""

import numpy as np

from pastex.errors import InputError

__all__ = ["KozenyCarman", "ConstantPermeability"]


class KozenyCarman:
    """Kozeny-Carman permeability ``k = d_s^2 (1 - phi)^3 / (180 phi^2)``.

    Parameters
    ----------
    sauter_diameter : float
        Sauter mean particle diameter d_s [length].

    Notes
    -----
    ``default_range`` is (1e-6, 10) d_s^2: k reaches the upper end at
    phi ~ 0.013 (nearly empty cells) and the lower end at phi ~ 0.91 (beyond
    any sphere packing), so clamping only catches cells the particle mapping
    has made unphysical, and it keeps the matrix condition number bounded
    (1e7 at most).
    """

    def __init__(self, sauter_diameter):
        if not (np.isfinite(sauter_diameter) and sauter_diameter > 0):
            raise InputError(f"KozenyCarman: sauter_diameter must be a "
                             f"positive length, got {sauter_diameter!r}")
        self.sauter_diameter = float(sauter_diameter)

    @property
    def default_range(self):
        """(kmin, kmax) [length^2] = (1e-6, 10) d_s^2."""
        d2 = self.sauter_diameter ** 2
        return (1e-6 * d2, 10.0 * d2)

    def __call__(self, volume_fraction):
        """Permeability [length^2] of cells at solid ``volume_fraction``."""
        phi = np.asarray(volume_fraction, dtype=float)
        d2 = self.sauter_diameter ** 2
        return d2 * (1.0 - phi) ** 3 / (180.0 * phi ** 2)

    def __repr__(self):
        return f"KozenyCarman(sauter_diameter={self.sauter_diameter!r})"


class ConstantPermeability:
    """The same permeability everywhere, whatever the volume fraction.

    Parameters
    ----------
    permeability : float
        k [length^2], > 0.
    """

    def __init__(self, permeability):
        if not (np.isfinite(permeability) and permeability > 0):
            raise InputError(f"ConstantPermeability: permeability must be "
                             f"positive and finite, got {permeability!r}")
        self.permeability = float(permeability)

    @property
    def default_range(self):
        """No clamping: (0, inf)."""
        return (0.0, np.inf)

    def __call__(self, volume_fraction):
        """k [length^2] broadcast to the shape of ``volume_fraction``."""
        return np.full(np.shape(volume_fraction), self.permeability)

    def __repr__(self):
        return f"ConstantPermeability({self.permeability!r})"
