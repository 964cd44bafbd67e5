"""Planar cut joint: a revolute cut in a planar loop, n1 . d = 0, n2 . d = 0 (the 2 in-plane rows)."""

from __future__ import annotations

import numpy as np

from .base import CutGeometry, CutJoint, dot_rows

__all__ = ["PlanarCut"]


class PlanarCut(CutJoint):
    """The in-plane position rows of a revolute cut whose loop moves in the plane normal to e_A.

    Velocity rows n_k^T (J_B,lin - J_A,lin) + (n_k x d)^T J_A,ang; drift

        gamma_k = n_k . (a_B - a_A) + 2 (w_A x n_k) . (v_B - v_A) + (alpha_A x n_k + w_A x (w_A x n_k)) . d

    The row k's multiplier is a force n_k on B (its opposite on A) and, on A, the moment (n_k x d) of the normal
    that turns with A (zero at closure).

    The out-of-plane distance e_A . d and the axis alignment e_B . n_k are redundant while the loop moves in its
    plane, so they are not rows; they are checked once, at the assembly (:meth:`assembly_error`).
    """

    rows = 2
    kind = "planar"

    def assembly_error(self, g: CutGeometry, phi: np.ndarray) -> list[tuple[float, str]]:
        """Per cut: the in-plane rows, the out-of-plane distance e_A . d [m] and the axis misalignment e_B . n_k."""
        in_plane = np.abs(phi).max(axis=1)
        out_of_plane = np.abs(dot_rows(g.e_a, g.d))
        misalignment = np.maximum(np.abs(dot_rows(g.e_b, g.n1)), np.abs(dot_rows(g.e_b, g.n2)))
        out = []
        for k in range(len(phi)):
            errors = {"in-plane gap": float(in_plane[k]), "out-of-plane gap": float(out_of_plane[k]),
                      "axis misalignment": float(misalignment[k])}
            direction = max(errors, key=lambda key: errors[key])
            out.append((errors[direction], direction))
        return out
