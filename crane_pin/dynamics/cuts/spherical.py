"""Spherical cut joint: d = 0 (3 rows)."""

from __future__ import annotations

import numpy as np

from .base import CutGeometry, CutJoint

__all__ = ["SphericalCut"]


class SphericalCut(CutJoint):
    """d = r_B - r_A = 0; C = J_B,lin - J_A,lin; gamma = a_B - a_A (classical, at a = 0); a force on B."""

    rows = 3
    kind = "spherical"

    def residual(self, g: CutGeometry) -> np.ndarray:  # noqa: D102
        return g.d.copy()

    def jacobian(self, g: CutGeometry, jac_a: np.ndarray, jac_b: np.ndarray) -> np.ndarray:  # noqa: D102
        return jac_b[:3] - jac_a[:3]

    def gamma(  # noqa: D102
        self, g: CutGeometry, velocity_a: np.ndarray, velocity_b: np.ndarray, acceleration_a: np.ndarray,
        acceleration_b: np.ndarray,
    ) -> np.ndarray:
        return acceleration_b[:3] - acceleration_a[:3]

    def unit_wrench(self, g: CutGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: D102
        return np.eye(3), np.zeros((3, 3)), np.zeros((3, 3))
