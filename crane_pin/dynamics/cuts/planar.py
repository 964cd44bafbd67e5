"""Planar cut joint: a revolute cut in a planar loop, n1 . d = 0, n2 . d = 0 (the 2 in-plane rows)."""

from __future__ import annotations

import numpy as np

from .base import CutGeometry, CutJoint, cross3

__all__ = ["PlanarCut"]


class PlanarCut(CutJoint):
    """The in-plane position rows of a revolute cut whose loop moves in the plane normal to e_A.

    Velocity rows n_k^T (J_B,lin - J_A,lin) + (n_k x d)^T J_A,ang; drift

        gamma_k = n_k . (a_B - a_A) + 2 (w_A x n_k) . (v_B - v_A) + (alpha_A x n_k + w_A x (w_A x n_k)) . d

    The out-of-plane distance e_A . d and the axis alignment e_B . n_k are redundant while the loop moves in its
    plane, so they are not rows; they are checked once, at the assembly (:meth:`assembly_error`).
    """

    rows = 2
    kind = "planar"

    def residual(self, g: CutGeometry) -> np.ndarray:  # noqa: D102
        return np.array([g.n1 @ g.d, g.n2 @ g.d])

    def jacobian(self, g: CutGeometry, jac_a: np.ndarray, jac_b: np.ndarray) -> np.ndarray:  # noqa: D102
        lin = jac_b[:3] - jac_a[:3]
        out = np.empty((2, jac_a.shape[1]))
        out[0] = g.n1 @ lin + cross3(g.n1, g.d) @ jac_a[3:]
        out[1] = g.n2 @ lin + cross3(g.n2, g.d) @ jac_a[3:]
        return out

    def gamma(  # noqa: D102
        self, g: CutGeometry, velocity_a: np.ndarray, velocity_b: np.ndarray, acceleration_a: np.ndarray,
        acceleration_b: np.ndarray,
    ) -> np.ndarray:
        w_a = velocity_a[3:]
        d_dot = velocity_b[:3] - velocity_a[:3]
        d_acc = acceleration_b[:3] - acceleration_a[:3]
        out = np.empty(2)
        for i, n in enumerate((g.n1, g.n2)):
            w_n = cross3(w_a, n)
            out[i] = n @ d_acc + 2.0 * (w_n @ d_dot) + (cross3(acceleration_a[3:], n) + cross3(w_a, w_n)) @ g.d
        return out

    def unit_wrench(self, g: CutGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: D102
        return np.array([g.n1, g.n2]), np.zeros((2, 3)), np.array([cross3(g.n1, g.d), cross3(g.n2, g.d)])

    def assembly_error(self, g: CutGeometry) -> tuple[float, str]:
        """The in-plane rows, the out-of-plane distance e_A . d [m] and the axis misalignment e_B . n_k [rad]."""
        errors = {
            "in-plane gap": float(np.max(np.abs(self.residual(g)))),
            "out-of-plane gap": abs(float(g.e_a @ g.d)),
            "axis misalignment": max(abs(float(g.e_b @ g.n1)), abs(float(g.e_b @ g.n2))),
        }
        direction = max(errors, key=lambda key: errors[key])
        return errors[direction], direction
