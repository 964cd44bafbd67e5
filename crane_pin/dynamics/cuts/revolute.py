"""Revolute cut joint: d = 0, e_B . n1 = 0, e_B . n2 = 0 (5 rows)."""

from __future__ import annotations

from .base import CutJoint

__all__ = ["RevoluteCut"]


class RevoluteCut(CutJoint):
    """d = 0 and the axes aligned, e_B . n_k = 0.

    Velocity rows: J_B,lin - J_A,lin and (e_B x n_k)^T (J_B,ang - J_A,ang). Drift of the position rows a_B - a_A,
    of the alignment rows (w: angular velocities, alpha: angular accelerations at a = 0):

        gamma_k = (alpha_B x e_B + w_B x (w_B x e_B)) . n_k + 2 (w_B x e_B) . (w_A x n_k)
                  + e_B . (alpha_A x n_k + w_A x (w_A x n_k))

    Wrenches: a position row is a force along its world axis on B; an alignment row k a moment e_B x n_k on B.
    """

    rows = 5
    kind = "revolute"
