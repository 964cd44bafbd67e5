"""Spherical cut joint: d = 0 (3 rows)."""

from __future__ import annotations

import numpy as np

from .base import CutGeometry, CutJoint, CutMotion

__all__ = ["SphericalCut"]

_EYE = np.eye(3)


class SphericalCut(CutJoint):
    """d = r_B - r_A = 0; C = J_B,lin - J_A,lin; gamma = a_B - a_A (classical, at a = 0); a force on B."""

    rows = 3
    kind = "spherical"

    def residual(self, g: CutGeometry) -> np.ndarray:  # noqa: D102
        return g.d.copy()

    def jacobian(self, g: CutGeometry, lin_a: np.ndarray, ang_a: np.ndarray, lin_b: np.ndarray,  # noqa: D102
                 ang_b: np.ndarray) -> np.ndarray:
        return (lin_b - lin_a).transpose(0, 2, 1)

    def gamma(self, g: CutGeometry, m: CutMotion) -> np.ndarray:  # noqa: D102
        return m.acc_b - m.acc_a

    def unit_wrench(self, g: CutGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: D102
        k = len(g.d)
        zero = np.zeros((k, 3, 3))
        return np.broadcast_to(_EYE, (k, 3, 3)).copy(), zero, zero.copy()
