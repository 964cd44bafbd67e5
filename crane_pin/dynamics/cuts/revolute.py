"""Revolute cut joint: d = 0, e_B . n1 = 0, e_B . n2 = 0 (5 rows)."""

from __future__ import annotations

import numpy as np

from .base import CutGeometry, CutJoint, cross3

__all__ = ["RevoluteCut"]


class RevoluteCut(CutJoint):
    """d = 0 and the axes aligned, e_B . n_k = 0.

    Velocity rows: J_B,lin - J_A,lin and (e_B x n_k)^T (J_B,ang - J_A,ang). Drift of the alignment rows (w: angular
    velocities, alpha: angular accelerations at a = 0):

        gamma_k = (alpha_B x e_B + w_B x (w_B x e_B)) . n_k + 2 (w_B x e_B) . (w_A x n_k)
                  + e_B . (alpha_A x n_k + w_A x (w_A x n_k))
    """

    rows = 5
    kind = "revolute"

    def residual(self, g: CutGeometry) -> np.ndarray:  # noqa: D102
        return np.array([g.d[0], g.d[1], g.d[2], g.e_b @ g.n1, g.e_b @ g.n2])

    def jacobian(self, g: CutGeometry, jac_a: np.ndarray, jac_b: np.ndarray) -> np.ndarray:  # noqa: D102
        out = np.empty((5, jac_a.shape[1]))
        out[:3] = jac_b[:3] - jac_a[:3]
        ang = jac_b[3:] - jac_a[3:]
        out[3] = cross3(g.e_b, g.n1) @ ang
        out[4] = cross3(g.e_b, g.n2) @ ang
        return out

    def gamma(  # noqa: D102
        self, g: CutGeometry, velocity_a: np.ndarray, velocity_b: np.ndarray, acceleration_a: np.ndarray,
        acceleration_b: np.ndarray,
    ) -> np.ndarray:
        out = np.empty(5)
        out[:3] = acceleration_b[:3] - acceleration_a[:3]
        w_a, w_b = velocity_a[3:], velocity_b[3:]
        w_e = cross3(w_b, g.e_b)
        turn_b = cross3(acceleration_b[3:], g.e_b) + cross3(w_b, w_e)
        for i, n in enumerate((g.n1, g.n2)):
            w_n = cross3(w_a, n)
            out[3 + i] = turn_b @ n + 2.0 * (w_e @ w_n) + g.e_b @ (cross3(acceleration_a[3:], n) + cross3(w_a, w_n))
        return out

    def unit_wrench(self, g: CutGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: D102
        force = np.zeros((5, 3))
        force[:3] = np.eye(3)
        moment = np.zeros((5, 3))
        moment[3] = cross3(g.e_b, g.n1)
        moment[4] = cross3(g.e_b, g.n2)
        return force, moment, np.zeros((5, 3))
