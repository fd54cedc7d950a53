"""Benbow-Bridgwater parameter extraction and prediction (DESIGN section 7).

Python API::

    from pastex import bb
    data = bb.read_csv("runs.csv", geometry="planar", barrel=10.0)
    result = bb.fit(data, model=4, bootstrap=1000, seed=0)
    result.to_dict()["parameters"]["beta"]
    bb.predict(result.to_dict(), die_size=1.0, die_length=8.0, velocity=[0.1, 0.2])

See ``docs/benbow-bridgwater.md`` for the equations, the CSV columns and the units.
"""

from pastex.bb.data import BBData, from_arrays, read_csv  # noqa: F401
from pastex.bb.fit import BBFitResult, fit  # noqa: F401
from pastex.bb.model import GEOMETRIES, PARAMETER_NAMES, pressure  # noqa: F401
