"""Physical checks on plain values: numbers in, a problem text (or None) out.

They know no model, no scenario and no file: the parsers that call them (:mod:`crane_pin.urdf_ext` for URDF
``<inertial>``, :mod:`crane_pin.scenario` for ``[payload]`` and ``[load]``) put the file, the element and the value in
front of the problem. So this module sits below both parsers; :mod:`crane_pin.validation`, which checks a scenario
against its model, sits above them.

- :func:`inertia_problem`: an inertia tensor is that of a body (positive definite, principal moments satisfying the
  triangle inequality I_3 <= I_1 + I_2).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["inertia_problem", "TRIANGLE_TOLERANCE"]

TRIANGLE_TOLERANCE = 1e-9
"""Relative slack of the triangle inequality I_3 <= (I_1 + I_2) (1 + tol): decimal rounding of a thin rod's moments."""


def inertia_problem(inertia: Sequence[float]) -> str | None:
    """Why an inertia is not that of a body, or None if it is.

    A body's inertia about its centre of mass is positive definite, and its principal moments satisfy the triangle
    inequalities I_a <= I_b + I_c (each moment is an integral of r^2 - r_a^2, r_a^2 <= r_b^2 + r_c^2 ...).

    Args:
        inertia: (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2].

    Returns:
        A short problem text naming the principal moments, or None.
    """
    ixx, iyy, izz, ixy, ixz, iyz = (float(value) for value in inertia)
    matrix = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if not np.all(np.isfinite(matrix)):
        return "must be finite"
    moments = np.linalg.eigvalsh(matrix)  # ascending
    shown = ", ".join(f"{m:.6g}" for m in moments)
    if not moments[0] > 0.0:
        return f"not positive definite (principal moments {shown})"
    if moments[2] > (moments[0] + moments[1]) * (1.0 + TRIANGLE_TOLERANCE):
        return f"violates the triangle inequality I3 <= I1 + I2 of the principal moments ({shown})"
    return None
