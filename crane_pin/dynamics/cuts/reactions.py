"""Loop reactions: the cut-joint multipliers and the wrenches they put on the joints.

With coordinate partitioning, the multipliers of the kept closure rows follow from the residual r = rnea - tau of
the dependent rows (their generalized forces are C_D^T lambda), and they act on the links as a force (and moment) on
B at r_B, the opposite on A at r_A, plus, for planar rows, the moment (n_k x d) lambda_k of the normals that turn with
A. In the joint frame of a side: f = R^T F, m = R^T M + p x f.

    lambda = C_D^-T r_D,     drive loads tau_P = r_P - C_P^T lambda

The kernels of this module loop over the states of a batch: the joint wrenches per unit multiplier and the cut
reaction matrices of the friction elements on cut joints (from the unit wrenches of loops.py's kernels), the
multipliers, the wrenches they add and their generalized forces.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...errors import SolverError
from ..jit import kernel
from .base import CutGeometry
from .loops import Placements

if TYPE_CHECKING:
    from ..assembly import Assembly
    from ..workspace import Evaluation

__all__ = ["LoopReactions", "SINGULAR_CONDITION", "loop_wrench_state", "multipliers_state"]

SINGULAR_CONDITION = 1e10  # estimate of cond(C_D) above which the dependent joints are not determined
# The columns of the sides table (one row per side of a kept row that is on a body, B sides first, then A sides)
# and of the cut-friction table (one row per friction element on a cut joint).
SIDE_JOINT, SIDE_SLOT, SIDE_ROW, SIDE_IS_A = 0, 1, 2, 3
FRICTION_ELEMENT, FRICTION_LOOP, FRICTION_FIRST_ROW, FRICTION_STOP_ROW = 0, 1, 2, 3


@kernel
def loop_reaction_matrices(unit: np.ndarray, rotation_rows: np.ndarray, joint_rotation: np.ndarray,
                           frame_rotation: np.ndarray, kept: np.ndarray, sides: np.ndarray, side_local: np.ndarray,
                           cut_friction: np.ndarray, states: np.ndarray, wrench_matrix: np.ndarray,
                           friction_rows: np.ndarray, cut_reaction_matrix: np.ndarray) -> None:
    """Per state: the joint wrenches per unit multiplier, the cut friction rows and their cut reaction matrices.

    A side takes the unit force F of its row and the moment M (B: M_B; A: -F and M_A - M_B, M_A the planar rows'
    n_k x d), in its joint's frame: f = R^T F, m = R^T M + p x f (p the frame's position in the joint frame) into
    wrench_matrix[state, slot, :, row]; each (joint, row) pair takes one side (the two sides of a cut are on
    different links). A friction element on a cut joint acts on its rotation row e_A . (w_B - w_A) and reads its
    reaction, the wrench on B in the axes of A: [A^T F, A^T M_B] per unit multiplier of its loop's rows.

    Args:
        unit: The unit wrenches of every row (force on B, moment on B, extra moment on A), (b, 3, n_rows, 3).
        rotation_rows: The cut joints' rotation rows, (b, n_loops, nv).
        joint_rotation: The joints' world rotations, (b, njoints, 3, 3).
        frame_rotation: The cut frames' world rotations, (b, 2 n_loops, 3, 3).
        kept: The kept rows.
        sides: The sides table (joint, wrench slot, kept row, A or B).
        side_local: The sides' frame positions in their joints' frames [m], (n_sides, 3).
        cut_friction: The cut-friction table (element, loop, first row, stop row).
        states: Where state i goes in the outputs.
        wrench_matrix: (.., nW, 6, kept) [N, N m per unit multiplier], written at states.
        friction_rows: (.., nf, nv), the cut friction elements' rows written at states.
        cut_reaction_matrix: (.., n_cut_friction, 6, kept), written at states.
    """
    force, moment, turned = np.empty(3), np.empty(3), np.empty((2, 3))
    for i in range(unit.shape[0]):
        s = states[i]
        for w in range(wrench_matrix.shape[1]):
            for e in range(6):
                for r in range(len(kept)):
                    wrench_matrix[s, w, e, r] = 0.0
        for side in range(sides.shape[0]):
            joint, slot, r = sides[side, SIDE_JOINT], sides[side, SIDE_SLOT], sides[side, SIDE_ROW]
            row = kept[r]
            for c in range(3):
                if sides[side, SIDE_IS_A]:
                    force[c] = -unit[i, 0, row, c]
                    moment[c] = unit[i, 2, row, c] - unit[i, 1, row, c]
                else:
                    force[c] = unit[i, 0, row, c]
                    moment[c] = unit[i, 1, row, c]
            rotation = joint_rotation[i, joint]
            for c in range(3):  # R^T F, R^T M
                turned[0, c] = rotation[0, c] * force[0] + rotation[1, c] * force[1] + rotation[2, c] * force[2]
                turned[1, c] = rotation[0, c] * moment[0] + rotation[1, c] * moment[1] + rotation[2, c] * moment[2]
            p, f = side_local[side], turned[0]
            wrench_matrix[s, slot, 0, r] = f[0]
            wrench_matrix[s, slot, 1, r] = f[1]
            wrench_matrix[s, slot, 2, r] = f[2]
            wrench_matrix[s, slot, 3, r] = turned[1, 0] + p[1] * f[2] - p[2] * f[1]
            wrench_matrix[s, slot, 4, r] = turned[1, 1] + p[2] * f[0] - p[0] * f[2]
            wrench_matrix[s, slot, 5, r] = turned[1, 2] + p[0] * f[1] - p[1] * f[0]
        for c in range(cut_friction.shape[0]):
            loop = cut_friction[c, FRICTION_LOOP]
            for j in range(rotation_rows.shape[2]):
                friction_rows[s, cut_friction[c, FRICTION_ELEMENT], j] = rotation_rows[i, loop, j]
            axes = frame_rotation[i, 2 * loop]
            for r in range(len(kept)):
                row = kept[r]
                inside = cut_friction[c, FRICTION_FIRST_ROW] <= row and row < cut_friction[c, FRICTION_STOP_ROW]
                for e in range(3):
                    if inside:
                        cut_reaction_matrix[s, c, e, r] = (axes[0, e] * unit[i, 0, row, 0] + axes[1, e]
                                                           * unit[i, 0, row, 1] + axes[2, e] * unit[i, 0, row, 2])
                        cut_reaction_matrix[s, c, 3 + e, r] = (axes[0, e] * unit[i, 1, row, 0] + axes[1, e]
                                                               * unit[i, 1, row, 1] + axes[2, e] * unit[i, 1, row, 2])
                    else:
                        cut_reaction_matrix[s, c, e, r] = 0.0
                        cut_reaction_matrix[s, c, 3 + e, r] = 0.0


@kernel
def multipliers_state(residual: np.ndarray, solve: np.ndarray, dependent: np.ndarray, out: np.ndarray) -> None:
    """The multipliers of one state, lambda = C_D^-T r_D: out[r] = sum_j r[D_j] (C_D^-1)[j, r] [N] or [N m].

    Args:
        residual: r, (nv,).
        solve: C_D^-1, (nD, rows).
        dependent: The dependent coordinates D, (nD,).
        out: lambda, (rows,), written.
    """
    for r in range(len(out)):
        value = 0.0
        for j in range(len(dependent)):
            value += residual[dependent[j]] * solve[j, r]
        out[r] = value


@kernel
def loop_wrench_state(wrench: np.ndarray, wrench_matrix: np.ndarray, multipliers: np.ndarray, out: np.ndarray) -> None:
    """The element wrenches plus the cut-joint wrenches of one state, out = wrench + W lambda, (nW, 6) [N, N m].

    Args:
        wrench: The element wrenches, (nW, 6).
        wrench_matrix: W, joint wrenches per unit multiplier, (nW, 6, rows).
        multipliers: lambda, (rows,).
        out: (nW, 6), written.
    """
    for w in range(out.shape[0]):
        for c in range(6):
            value = 0.0
            for r in range(len(multipliers)):
                value += wrench_matrix[w, c, r] * multipliers[r]
            out[w, c] = wrench[w, c] + value


@kernel
def loop_multipliers(residual: np.ndarray, solve: np.ndarray, dependent: np.ndarray, out: np.ndarray) -> None:
    """The multipliers lambda = C_D^-T r_D of b states (:func:`multipliers_state`), out (b, rows) [N] or [N m]."""
    for i in range(out.shape[0]):
        multipliers_state(residual[i], solve[i], dependent, out[i])


@kernel
def loop_wrenches(wrench: np.ndarray, wrench_matrix: np.ndarray, multipliers: np.ndarray, out: np.ndarray) -> None:
    """The element plus cut-joint wrenches of b states (:func:`loop_wrench_state`), out (b, nW, 6) [N, N m]."""
    for i in range(out.shape[0]):
        loop_wrench_state(wrench[i], wrench_matrix[i], multipliers[i], out[i])


@kernel
def loop_generalized(jacobian: np.ndarray, multipliers: np.ndarray, out: np.ndarray) -> None:
    """C^T lambda of b states, out (b, nv) [N] or [N m]."""
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            value = 0.0
            for r in range(multipliers.shape[1]):
                value += multipliers[i, r] * jacobian[i, r, j]
            out[i, j] = value


class LoopReactions:
    """The loops' per-state geometry (C, C_D^-1, unit wrenches) and the reactions of the multipliers."""

    def __init__(self, assembly: Assembly) -> None:
        """Index the loops of an assembly.

        Args:
            assembly: The built system.
        """
        self.assembly = assembly
        self.loops = loops = assembly.loops
        self.kept = kept = assembly.loops.kept
        self.active = len(assembly.loops) > 0
        self._dependent = np.asarray(assembly.dependent, dtype=np.int64)
        # Both sides of every kept row, B then A: their joints, their frames' positions, and where the row's
        # wrench goes in (wrench joint, row); the world takes none (its rows are dropped).
        row_loop = np.repeat(np.arange(len(loops)), np.diff(loops.offsets))[kept]
        sides, local = [], []
        for is_a, (joint_of, local_of) in enumerate((("joint_b", "local_b"), ("joint_a", "local_a"))):
            for r, k in enumerate(row_loop):
                joint = int(getattr(loops.loops[k], joint_of))
                if joint != 0:
                    sides.append((joint, assembly.wrench_slot.get(joint, 0), r, is_a))
                    local.append(getattr(loops.loops[k], local_of))
        self._sides = np.array(sides, dtype=np.int64).reshape(-1, 4)
        self._side_local = np.array(local, dtype=float).reshape(-1, 3)
        self._cut_friction = np.array(
            [(k, loop, loops.offsets[loop], loops.offsets[loop + 1]) for k, loop in assembly.cut_friction],
            dtype=np.int64).reshape(-1, 4)

    def geometry(self, record: Evaluation, rows: np.ndarray, placements: Placements) -> CutGeometry:
        """C (kept rows), C_D^-1 and the unit cut-joint wrenches of the states in rows, from their placements.

        Args:
            record: The evaluation (written at rows).
            rows: The states.
            placements: Their placement passes (in the order of rows).

        Returns:
            The cuts' geometry of the states.

        Raises:
            SolverError: At a singular configuration (a cylinder at dead centre).
        """
        loops = self.loops
        geometries = loops.geometry_batch(placements.frame_rotation, placements.frame_translation)
        rotation_rows, unit, condition, worst = loops.configuration_terms(
            geometries, placements.jacobian, self._dependent, rows, record.loop_jacobian, record.loop_solve)
        if not worst < SINGULAR_CONDITION:
            singular = ~(condition < SINGULAR_CONDITION)
            raise SolverError(
                f"t={float(record.times[rows[int(np.argmax(singular))]]):.6g} s: the loops {', '.join(loops.names)} "
                "are at a singular configuration (a cylinder at dead centre): the dependent joints are not determined"
            )
        loop_reaction_matrices(unit, rotation_rows, placements.joint_rotation, placements.frame_rotation, self.kept,
                               self._sides, self._side_local, self._cut_friction, rows, record.loop_wrench_matrix,
                               record.friction_rows, record.cut_reaction_matrix)
        return geometries

    def multipliers(self, record: Evaluation, residual: np.ndarray, rows: slice | np.ndarray) -> np.ndarray:
        """Lambda = C_D^-T r_D from the residual r = rnea - tau of the states in rows, shape (len(rows), kept)."""
        solve = record.loop_solve[rows]
        out = np.empty((len(solve), len(self.kept)))
        loop_multipliers(np.ascontiguousarray(residual), solve, self._dependent, out)
        return out

    def wrench(self, record: Evaluation, multipliers: np.ndarray, rows: slice | np.ndarray) -> np.ndarray:
        """Element wrenches plus the cut-joint wrenches of the multipliers, (len(rows), nW, 6) in joint frames."""
        wrench = record.wrench[rows]
        out = np.empty(wrench.shape)
        loop_wrenches(np.ascontiguousarray(wrench), record.loop_wrench_matrix[rows], multipliers, out)
        return out

    def generalized(self, record: Evaluation, multipliers: np.ndarray) -> np.ndarray:
        """C^T lambda, shape (b, nv)."""
        out = np.empty((len(multipliers), record.loop_jacobian.shape[2]))
        loop_generalized(record.loop_jacobian, multipliers, out)
        return out
