"""Loop reactions: the cut-joint multipliers and the wrenches they put on the joints.

With coordinate partitioning, the multipliers of the kept closure rows follow from the residual r = rnea - tau of
the dependent rows (their generalized forces are C_D^T lambda), and they act on the links as a force (and moment) on
B at r_B, the opposite on A at r_A, plus, for planar rows, the moment (n_k x d) lambda_k of the normals that turn with
A. In the joint frame of a side: f = R^T F, m = R^T M + p x f.

    lambda = C_D^-T r_D,     drive loads tau_P = r_P - C_P^T lambda

The kernels of this module loop over the states of a batch: what a configuration fixes of the record (C and C_D^-1
from loops.py's kernels, the joint wrenches per unit multiplier, the cut reaction matrices of the friction elements
on cut joints, T's dependent rows, the placements of the points' joints), in one kernel from the placement passes;
and the multipliers, the wrenches they add and the drive loads, in one kernel from the residual.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...errors import SolverError
from ..jit import kernel
from .loops import FIRST_ROW, ROWS, Placements, _max_abs, configuration_state, cut_unit_wrenches, joint_placement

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
def reaction_matrices_state(unit: np.ndarray, rotation_rows: np.ndarray, joint_rotation: np.ndarray,
                            frame_rotation: np.ndarray, kept: np.ndarray, sides: np.ndarray, side_local: np.ndarray,
                            cut_friction: np.ndarray, wrench_matrix: np.ndarray, friction_rows: np.ndarray,
                            cut_reaction_matrix: np.ndarray) -> None:
    """One state's joint wrenches per unit multiplier, its cut friction rows and their cut reaction matrices.

    A side takes the unit force F of its row and the moment M (B: M_B; A: -F and M_A - M_B, M_A the planar rows'
    n_k x d), in its joint's frame: f = R^T F, m = R^T M + p x f (p the frame's position in the joint frame) into
    wrench_matrix[slot, :, row]; each (joint, row) pair takes one side (the two sides of a cut are on different
    links). A friction element on a cut joint acts on its rotation row e_A . (w_B - w_A) and reads its reaction,
    the wrench on B in the axes of A: [A^T F, A^T M_B] per unit multiplier of its loop's rows.

    Args:
        unit: The unit wrenches of every row (force on B, moment on B, extra moment on A), (3, n_rows, 3).
        rotation_rows: The cut joints' rotation rows, (n_loops, nv).
        joint_rotation: The joints' world rotations, (njoints, 3, 3).
        frame_rotation: The cut frames' world rotations, (2 n_loops, 3, 3).
        kept: The kept rows.
        sides: The sides table (joint, wrench slot, kept row, A or B).
        side_local: The sides' frame positions in their joints' frames [m], (n_sides, 3).
        cut_friction: The cut-friction table (element, loop, first row, stop row).
        wrench_matrix: (nW, 6, kept) [N, N m per unit multiplier].
        friction_rows: (nf, nv), the cut friction elements' rows written.
        cut_reaction_matrix: (n_cut_friction, 6, kept).
    """
    force, moment, turned = np.empty(3), np.empty(3), np.empty((2, 3))
    for w in range(wrench_matrix.shape[0]):
        for e in range(6):
            for r in range(len(kept)):
                wrench_matrix[w, e, r] = 0.0
    for side in range(sides.shape[0]):
        joint, slot, r = sides[side, SIDE_JOINT], sides[side, SIDE_SLOT], sides[side, SIDE_ROW]
        row = kept[r]
        for c in range(3):
            if sides[side, SIDE_IS_A]:
                force[c] = -unit[0, row, c]
                moment[c] = unit[2, row, c] - unit[1, row, c]
            else:
                force[c] = unit[0, row, c]
                moment[c] = unit[1, row, c]
        rotation = joint_rotation[joint]
        for c in range(3):  # R^T F, R^T M
            turned[0, c] = rotation[0, c] * force[0] + rotation[1, c] * force[1] + rotation[2, c] * force[2]
            turned[1, c] = rotation[0, c] * moment[0] + rotation[1, c] * moment[1] + rotation[2, c] * moment[2]
        p, f = side_local[side], turned[0]
        wrench_matrix[slot, 0, r] = f[0]
        wrench_matrix[slot, 1, r] = f[1]
        wrench_matrix[slot, 2, r] = f[2]
        wrench_matrix[slot, 3, r] = turned[1, 0] + p[1] * f[2] - p[2] * f[1]
        wrench_matrix[slot, 4, r] = turned[1, 1] + p[2] * f[0] - p[0] * f[2]
        wrench_matrix[slot, 5, r] = turned[1, 2] + p[0] * f[1] - p[1] * f[0]
    for c in range(cut_friction.shape[0]):
        loop = cut_friction[c, FRICTION_LOOP]
        for j in range(rotation_rows.shape[1]):
            friction_rows[cut_friction[c, FRICTION_ELEMENT], j] = rotation_rows[loop, j]
        axes = frame_rotation[2 * loop]
        for r in range(len(kept)):
            row = kept[r]
            inside = cut_friction[c, FRICTION_FIRST_ROW] <= row and row < cut_friction[c, FRICTION_STOP_ROW]
            for e in range(3):
                if inside:
                    cut_reaction_matrix[c, e, r] = (axes[0, e] * unit[0, row, 0] + axes[1, e] * unit[0, row, 1]
                                                    + axes[2, e] * unit[0, row, 2])
                    cut_reaction_matrix[c, 3 + e, r] = (axes[0, e] * unit[1, row, 0] + axes[1, e] * unit[1, row, 1]
                                                        + axes[2, e] * unit[1, row, 2])
                else:
                    cut_reaction_matrix[c, e, r] = 0.0
                    cut_reaction_matrix[c, 3 + e, r] = 0.0


@kernel
def configuration_record(frame_rotation: np.ndarray, frame_translation: np.ndarray, joint_jacobian: np.ndarray,
                         placement: np.ndarray, table: np.ndarray, support: np.ndarray, kept: np.ndarray,
                         dependent: np.ndarray, free: np.ndarray, sides: np.ndarray, side_local: np.ndarray,
                         cut_friction: np.ndarray, point_joints: np.ndarray, states: np.ndarray, with_transfer: bool,
                         loop_jacobian: np.ndarray, loop_solve: np.ndarray, wrench_matrix: np.ndarray,
                         friction_rows: np.ndarray, cut_reaction_matrix: np.ndarray, transfer: np.ndarray,
                         rotation: np.ndarray, translation: np.ndarray, cut_rotation: np.ndarray,
                         cut_translation: np.ndarray) -> tuple[float, int]:
    """What the configurations of b states fix of the record, from their placement passes (loops.Placements).

    Per state i (into the record at states[i]): C of the kept rows and C_D^-1 (loops.configuration_state), the
    joint wrenches per unit multiplier, the cut friction rows and their reaction matrices
    (:func:`reaction_matrices_state`), with_transfer T's dependent rows T_D = -C_D^-1 C_F, the placements of the
    element points' joints and of the cut frames.

    Args:
        frame_rotation: The cut frames' world rotations, (b, 2n, 3, 3).
        frame_translation: Their positions [m], (b, 2n, 3).
        joint_jacobian: data.J of each state, (b, 6, nv).
        placement: The oMi buffer of each state, (b, njoints, 12).
        table: The cut table (n, 3).
        support: Per frame, 1 on the columns of v that move its joint, (2n, nv).
        kept: The kept rows (m,).
        dependent: The dependent columns (m,).
        free: The free columns (nF,).
        sides: The sides table.
        side_local: The sides' frame positions in their joints' frames [m].
        cut_friction: The cut-friction table.
        point_joints: The element points' joints.
        states: Where state i goes in the record's arrays.
        with_transfer: Write T_D (the loops are closed; a given motion has no T).
        loop_jacobian: (.., m, nv).
        loop_solve: (.., m, m).
        wrench_matrix: (.., nW, 6, m).
        friction_rows: (.., nf, nv).
        cut_reaction_matrix: (.., n_cut_friction, 6, m).
        transfer: T, (.., nv, nF).
        rotation: The points' joints' world rotations, (.., n_point_joints, 3, 3).
        translation: Their positions [m], (.., n_point_joints, 3).
        cut_rotation: The cut frames' world rotations, (.., 2n, 3, 3).
        cut_translation: Their positions [m], (.., 2n, 3).

    Returns:
        The largest estimate max |C_D^-1| max |C_D| of cond(C_D) (nan if one is nan) and the first state at which
        it is not below SINGULAR_CONDITION (-1: none).
    """
    b, nv, m, nj = frame_rotation.shape[0], joint_jacobian.shape[2], len(kept), placement.shape[1]
    n_loops = table.shape[0]
    n_rows = table[n_loops - 1, FIRST_ROW] + table[n_loops - 1, ROWS] if n_loops else 0
    full, rotation_rows = np.empty((1, n_rows, nv)), np.empty((1, n_loops, nv))
    block, inverse = np.empty((m, m)), np.empty((m, m))
    unit = np.empty((1, 3, n_rows, 3))
    joint_rotation, spare = np.empty((nj, 3, 3)), np.empty(3)
    worst, first = 0.0, -1
    for i in range(b):
        s = states[i]
        condition = configuration_state(frame_rotation, frame_translation, joint_jacobian, i, table, support, kept,
                                        dependent, loop_jacobian[s], loop_solve[s], rotation_rows, full, block,
                                        inverse)
        worst = _max_abs(worst, condition)
        if first < 0 and not condition < SINGULAR_CONDITION:
            first = i
        cut_unit_wrenches(frame_rotation[i : i + 1], frame_translation[i : i + 1], table, unit)
        for j in range(nj):
            joint_placement(placement[i], j, joint_rotation[j], spare)
        reaction_matrices_state(unit[0], rotation_rows[0], joint_rotation, frame_rotation[i], kept, sides,
                                side_local, cut_friction, wrench_matrix[s], friction_rows[s], cut_reaction_matrix[s])
        if with_transfer:
            for d in range(len(dependent)):
                for f in range(len(free)):
                    total = 0.0
                    for r in range(m):
                        total += loop_solve[s, d, r] * loop_jacobian[s, r, free[f]]
                    transfer[s, dependent[d], f] = -total
        for k in range(len(point_joints)):
            joint_placement(placement[i], point_joints[k], rotation[s, k], translation[s, k])
        cut_rotation[s] = frame_rotation[i]
        cut_translation[s] = frame_translation[i]
    return worst, first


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
def loop_reactions(residual: np.ndarray, solve: np.ndarray, dependent: np.ndarray, prescribed: np.ndarray,
                   wrench: np.ndarray, wrench_matrix: np.ndarray, jacobian: np.ndarray, multipliers: np.ndarray,
                   total_wrench: np.ndarray, drive_load: np.ndarray) -> None:
    """The loop reactions of b states from their residuals r = rnea - tau (b, nv).

    lambda = C_D^-T r_D (:func:`multipliers_state`) into multipliers (b, rows); the element plus cut-joint wrenches
    (:func:`loop_wrench_state`) into total_wrench (b, nW, 6); the drive loads tau_P = r_P - C_P^T lambda into
    drive_load (b, nP) [N] or [N m].

    Args:
        residual: r, (b, nv).
        solve: C_D^-1, (b, rows, rows).
        dependent: The dependent coordinates D.
        prescribed: The prescribed coordinates P.
        wrench: The element wrenches, (b, nW, 6).
        wrench_matrix: W, (b, nW, 6, rows).
        jacobian: C (kept rows), (b, rows, nv).
        multipliers: Out.
        total_wrench: Out.
        drive_load: Out.
    """
    for i in range(residual.shape[0]):
        multipliers_state(residual[i], solve[i], dependent, multipliers[i])
        loop_wrench_state(wrench[i], wrench_matrix[i], multipliers[i], total_wrench[i])
        for p in range(len(prescribed)):
            j = prescribed[p]
            value = 0.0
            for r in range(multipliers.shape[1]):
                value += multipliers[i, r] * jacobian[i, r, j]
            drive_load[i, p] = residual[i, j] - value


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
        self._free = np.asarray(assembly.free, dtype=np.int64)
        self._prescribed = np.asarray(assembly.prescribed, dtype=np.int64)
        self._point_joints = np.asarray(assembly.points.unique, dtype=np.int64)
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

    def configuration(self, record: Evaluation, rows: np.ndarray, placements: Placements, closed: bool) -> None:
        """C (kept rows), C_D^-1, the cut-joint wrenches per unit multiplier, T_D and the placements into the record.

        One kernel (:func:`configuration_record`) over the states in rows, from their placement passes.

        Args:
            record: The evaluation (written at rows).
            rows: The states.
            placements: Their placement passes (in the order of rows).
            closed: The loops were closed (T's dependent rows are written; a given motion has none).

        Raises:
            SolverError: At a singular configuration (a cylinder at dead centre).
        """
        loops = self.loops
        worst, first = configuration_record(
            placements.frame_rotation, placements.frame_translation, placements.jacobian, placements.placement,
            loops.table, loops.support, self.kept, self._dependent, self._free, self._sides, self._side_local,
            self._cut_friction, self._point_joints, rows, closed, record.loop_jacobian, record.loop_solve,
            record.loop_wrench_matrix, record.friction_rows, record.cut_reaction_matrix, record.transfer,
            record.rotation, record.translation, record.cut_rotation, record.cut_translation)
        if not worst < SINGULAR_CONDITION:
            raise SolverError(
                f"t={float(record.times[rows[max(first, 0)]]):.6g} s: the loops {', '.join(loops.names)} are at a "
                "singular configuration (a cylinder at dead centre): the dependent joints are not determined"
            )

    def reactions(self, record: Evaluation, residual: np.ndarray) -> None:
        """record.multipliers lambda = C_D^-T r_D, record.total_wrench and record.drive_load from r = rnea - tau.

        Args:
            record: The evaluation (its drive_load holds r_P on entry, tau_P = r_P - C_P^T lambda on return).
            residual: r, (b, nv).
        """
        b = record.batch
        record.multipliers = np.empty((b, len(self.kept)))
        record.total_wrench = np.empty(record.wrench.shape)
        loop_reactions(residual, record.loop_solve, self._dependent, self._prescribed,
                       np.ascontiguousarray(record.wrench), record.loop_wrench_matrix, record.loop_jacobian,
                       record.multipliers, record.total_wrench, record.drive_load)
