"""Planar cut joint: a revolute cut in a planar loop, n1 . d = 0, n2 . d = 0 (the 2 in-plane rows)."""

from __future__ import annotations

import numpy as np

from ..points import cross_rows
from .base import CutGeometry, CutJoint, CutMotion, cross_normals, dot_rows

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
        return dot_rows(g.normals, g.d[:, None, :])

    def jacobian(self, g: CutGeometry, lin_a: np.ndarray, ang_a: np.ndarray, lin_b: np.ndarray,  # noqa: D102
                 ang_b: np.ndarray) -> np.ndarray:
        normals = g.normals  # (k, 2, 3)
        lever = cross_rows(normals, g.d[:, None, :])  # n_k x d
        return normals @ (lin_b - lin_a).transpose(0, 2, 1) + lever @ ang_a.transpose(0, 2, 1)

    def gamma(self, g: CutGeometry, m: CutMotion) -> np.ndarray:  # noqa: D102
        normals = g.normals
        w_n = cross_normals(m.w_a, normals)  # (k, 2, 3)
        turn = cross_normals(m.alpha_a, normals) + cross_rows(m.w_a[:, None, :], w_n)
        return (dot_rows(normals, (m.acc_b - m.acc_a)[:, None, :]) + 2.0 * dot_rows(w_n, (m.v_b - m.v_a)[:, None, :])
                + dot_rows(turn, g.d[:, None, :]))

    def unit_wrench(self, g: CutGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: D102
        normals = g.normals
        return normals, np.zeros_like(normals), cross_rows(normals, g.d[:, None, :])

    def assembly_error(self, g: CutGeometry) -> list[tuple[float, str]]:
        """Per cut: the in-plane rows, the out-of-plane distance e_A . d [m] and the axis misalignment e_B . n_k."""
        in_plane = np.abs(self.residual(g)).max(axis=1)
        out_of_plane = np.abs(dot_rows(g.e_a, g.d))
        misalignment = np.maximum(np.abs(dot_rows(g.e_b, g.n1)), np.abs(dot_rows(g.e_b, g.n2)))
        out = []
        for k in range(len(g.d)):
            errors = {"in-plane gap": float(in_plane[k]), "out-of-plane gap": float(out_of_plane[k]),
                      "axis misalignment": float(misalignment[k])}
            direction = max(errors, key=lambda key: errors[key])
            out.append((errors[direction], direction))
        return out
