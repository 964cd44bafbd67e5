"""The names of the integrators (crane_pin/integrators.py), in a module without numpy.

The command line's parser lists them as the choices of ``--method``; importing the integrators there would import
numpy and make ``crane-pin --help`` 0.1 s slower.
"""

from __future__ import annotations

__all__ = ["METHODS", "SCIPY_METHODS"]

SCIPY_METHODS = {"dopri": "RK45", "dop853": "DOP853", "radau": "Radau", "bdf": "BDF", "lsoda": "LSODA"}
"""The adaptive methods: crane-pin's name -> the OdeSolver class (scipy.integrate's; bdf: crane_pin.bdf.BDF)."""
METHODS = ("rk4", *SCIPY_METHODS)
"""Every method a scenario's [solver] method or --method may name."""
