"""Loop reactions: the cut-joint multipliers and the wrenches they put on the joints.

With coordinate partitioning, the multipliers of the kept closure rows follow from the residual r = rnea - tau of
the dependent rows (their generalized forces are C_D^T lambda), and they act on the links as a force (and moment) on
B at r_B, the opposite on A at r_A, plus, for planar rows, the moment (n_k x d) lambda_k of the normals that turn with
A. In the joint frame of a side: f = R^T F, m = R^T M + p x f.

    lambda = C_D^-T r_D,     drive loads tau_P = r_P - C_P^T lambda
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...errors import SolverError
from ..points import skew
from .base import CutGeometry
from .loops import Placements

if TYPE_CHECKING:
    from ..assembly import Assembly
    from ..workspace import Evaluation

__all__ = ["LoopReactions", "SINGULAR_CONDITION"]

SINGULAR_CONDITION = 1e10  # estimate of cond(C_D) above which the dependent joints are not determined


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
        # Both sides of every kept row, B then A: their joints, their points' skew matrices, and where the row's
        # wrench goes in (wrench joint, row); the world takes none (its rows are dropped).
        row_loop = np.repeat(np.arange(len(loops)), np.diff(loops.offsets))[kept]
        joints, local = [], []
        for joint_of, local_of in (("joint_b", "local_b"), ("joint_a", "local_a")):
            joints += [getattr(loops.loops[k], joint_of) for k in row_loop]
            local += [getattr(loops.loops[k], local_of) for k in row_loop]
        side_joints = np.array(joints, dtype=int)
        on_body = side_joints != 0
        self._side_joints = side_joints[on_body]
        self._side_skew = skew(np.array(local, dtype=float).reshape(-1, 3)[on_body])
        self._side_slot = np.array([assembly.wrench_slot.get(int(j), 0) for j in self._side_joints], dtype=int)
        self._side_row = np.tile(np.arange(len(row_loop)), 2)[on_body]
        self._on_body = on_body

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
        loops, asm = self.loops, self.assembly
        geometries = loops.geometry_batch(placements.frame_rotation, placements.frame_translation)
        full, rotation_rows = loops.jacobians_batch(geometries, placements.jacobian)
        jac = full[:, self.kept]
        block = jac[:, :, asm.dependent]
        try:
            solve = np.linalg.inv(block)
        except np.linalg.LinAlgError:
            solve = np.full_like(block, np.inf)
        condition = np.abs(solve).max(axis=(1, 2)) * np.abs(block).max(axis=(1, 2))
        singular = ~(condition < SINGULAR_CONDITION)
        if singular.any():
            raise SolverError(
                f"t={float(record.times[rows[int(np.argmax(singular))]]):.6g} s: the loops {', '.join(loops.names)} "
                "are at a singular configuration (a cylinder at dead centre): the dependent joints are not determined"
            )
        record.loop_jacobian[rows] = jac
        record.loop_solve[rows] = solve
        unit = loops.unit_wrenches_batch(geometries)
        record.loop_wrench_matrix[rows] = self._wrench_matrix(placements.joint_rotation, unit)
        for c, (k, loop) in enumerate(asm.cut_friction):
            record.friction_rows[rows, k] = rotation_rows[:, loop]
            record.cut_reaction_matrix[rows, c] = self._cut_reaction_matrix(placements.frame_rotation[:, 2 * loop],
                                                                            loop, unit)
        return geometries

    def _wrench_matrix(self, joint_rotation: np.ndarray, unit: tuple[np.ndarray, np.ndarray, np.ndarray]
                       ) -> np.ndarray:
        """Joint-frame wrenches per unit multiplier of each kept closure row, (b, nW, 6, rows).

        B takes the force F and moment M_B of a row at r_B; A takes -F at r_A and the moment M_A - M_B (M_A: the
        planar rows' n_k x d). In a side's joint frame: f = R^T F, m = R^T M + p x f. Each (joint, row) pair gets
        one side's wrench (the two sides of a cut are on different links), so they are placed, not summed.
        """
        kept = self.kept
        force, moment_b = unit[0][:, kept], unit[1][:, kept]  # (b, rows, 3)
        on_body = self._on_body
        forces = np.concatenate([force, -force], axis=1)[:, on_body]  # (b, sides, 3)
        moments = np.concatenate([moment_b, unit[2][:, kept] - moment_b], axis=1)[:, on_body]
        rotation = joint_rotation[:, self._side_joints]  # (b, sides, 3, 3)
        local = rotation.swapaxes(-1, -2) @ np.stack([forces, moments], axis=-1)  # R^T [F, M], (b, sides, 3, 2)
        f_local = local[..., 0]
        m_local = local[..., 1] + (self._side_skew @ f_local[..., None])[..., 0]
        out = np.zeros((len(force), len(self.assembly.wrench_joints), 6, len(kept)))
        out[:, self._side_slot, :, self._side_row] = np.concatenate([f_local, m_local], axis=-1).swapaxes(0, 1)
        return out

    def _cut_reaction_matrix(self, axes: np.ndarray, loop: int,
                             unit: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
        """Cut-joint wrench on B in the cut frame's axes (axes: (b, 3, 3)) per unit multiplier, shape (b, 6, kept)."""
        loops = self.loops
        full = np.zeros((len(axes), 6, loops.n_rows))
        rows = slice(int(loops.offsets[loop]), int(loops.offsets[loop + 1]))
        full[:, :3, rows] = (unit[0][:, rows] @ axes).swapaxes(1, 2)
        full[:, 3:, rows] = (unit[1][:, rows] @ axes).swapaxes(1, 2)
        return full[:, :, self.kept]

    def multipliers(self, record: Evaluation, residual: np.ndarray, rows: slice | np.ndarray) -> np.ndarray:
        """Lambda = C_D^-T r_D from the residual r = rnea - tau of the states in rows, shape (len(rows), kept)."""
        solve = record.loop_solve[rows]
        return (residual[:, None, self.assembly.dependent] @ solve)[:, 0, :]

    def wrench(self, record: Evaluation, multipliers: np.ndarray, rows: slice | np.ndarray) -> np.ndarray:
        """Element wrenches plus the cut-joint wrenches of the multipliers, (len(rows), nW, 6) in joint frames."""
        return record.wrench[rows] + (record.loop_wrench_matrix[rows] @ multipliers[:, None, :, None])[..., 0]

    def generalized(self, record: Evaluation, multipliers: np.ndarray) -> np.ndarray:
        """C^T lambda, shape (b, nv)."""
        return (multipliers[:, None, :] @ record.loop_jacobian)[:, 0, :]
