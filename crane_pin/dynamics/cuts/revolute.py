"""Revolute cut joint: d = 0, e_B . n1 = 0, e_B . n2 = 0 (5 rows)."""

from __future__ import annotations

import numpy as np

from ..points import cross_rows
from .base import CutGeometry, CutJoint, CutMotion, cross_normals, dot_rows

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
        out = np.empty((len(g.d), 5))
        out[:, :3] = g.d
        out[:, 3] = dot_rows(g.e_b, g.n1)
        out[:, 4] = dot_rows(g.e_b, g.n2)
        return out

    def jacobian(self, g: CutGeometry, lin_a: np.ndarray, ang_a: np.ndarray, lin_b: np.ndarray,  # noqa: D102
                 ang_b: np.ndarray) -> np.ndarray:
        out = np.empty((len(g.d), 5, lin_a.shape[1]))
        out[:, :3] = (lin_b - lin_a).transpose(0, 2, 1)
        turn = cross_rows(g.e_b[:, None, :], g.normals)  # (k, 2, 3): e_B x n_k
        out[:, 3:] = turn @ (ang_b - ang_a).transpose(0, 2, 1)
        return out

    def gamma(self, g: CutGeometry, m: CutMotion) -> np.ndarray:  # noqa: D102
        out = np.empty((len(g.d), 5))
        out[:, :3] = m.acc_b - m.acc_a
        normals = g.normals
        w_e = cross_rows(m.w_b, g.e_b)
        turn_b = cross_rows(m.alpha_b, g.e_b) + cross_rows(m.w_b, w_e)
        w_n = cross_normals(m.w_a, normals)
        turn_a = cross_normals(m.alpha_a, normals) + cross_rows(m.w_a[:, None, :], w_n)  # (k, 2, 3)
        out[:, 3:] = (dot_rows(turn_b[:, None, :], normals) + 2.0 * dot_rows(w_e[:, None, :], w_n)
                      + dot_rows(g.e_b[:, None, :], turn_a))
        return out

    def unit_wrench(self, g: CutGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: D102
        k = len(g.d)
        force = np.zeros((k, 5, 3))
        force[:, :3] = np.eye(3)
        moment = np.zeros((k, 5, 3))
        moment[:, 3:] = cross_rows(g.e_b[:, None, :], g.normals)
        return force, moment, np.zeros((k, 5, 3))
