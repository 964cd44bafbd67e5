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
from ..data_views import DataViews
from ..points import cross_rows

if TYPE_CHECKING:
    import pinocchio as pin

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
        self.loops = assembly.loops
        self.kept = assembly.loops.kept
        self.active = len(assembly.loops) > 0

    def state_geometry(self, i: int, record: Evaluation, data: pin.Data, views: DataViews) -> None:
        """C (kept rows), C_D^-1 and the unit cut-joint wrenches of state i, from data at its q.

        Needs data after computeJointJacobians and updateFramePlacements at the state's q.

        Raises:
            SolverError: At a singular configuration (a cylinder at dead centre).
        """
        loops, asm = self.loops, self.assembly
        geometries = loops.geometries(views)
        full, rotation_rows = loops.jacobians(data, geometries)
        jac = full[self.kept]
        block = jac[:, asm.dependent]
        try:
            solve = np.linalg.inv(block)
        except np.linalg.LinAlgError:
            solve = np.full_like(block, np.inf)
        if not np.abs(solve).max() * np.abs(block).max() < SINGULAR_CONDITION:
            raise SolverError(
                f"t={float(record.times[i]):.6g} s: the loops {', '.join(loops.names)} are at a singular "
                "configuration (a cylinder at dead centre): the dependent joints are not determined"
            )
        record.loop_jacobian[i] = jac
        record.loop_solve[i] = solve
        unit = loops.unit_wrenches(geometries)
        record.loop_wrench_matrix[i] = self._wrench_matrix(views, unit)
        for c, (k, loop) in enumerate(asm.cut_friction):
            record.friction_rows[i, k] = rotation_rows[loop]
            record.cut_reaction_matrix[i, c] = self._cut_reaction_matrix(views, loop, unit[loop])

    def _wrench_matrix(self, views: DataViews, unit: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> np.ndarray:
        """Joint-frame wrenches per unit multiplier of each kept closure row, (nW, 6, rows)."""
        loops, slot = self.loops, self.assembly.wrench_slot
        out = np.zeros((len(self.assembly.wrench_joints), 6, loops.n_rows))
        for k, (loop, (force, moment, extra)) in enumerate(zip(loops.loops, unit, strict=True)):
            rows = slice(int(loops.offsets[k]), int(loops.offsets[k + 1]))
            for joint, local, sign, torque in (
                (loop.joint_b, loop.local_b, 1.0, moment),
                (loop.joint_a, loop.local_a, -1.0, extra - moment),
            ):
                if joint == 0:
                    continue
                rotation = views.rotation[joint]
                f_local = sign * (force @ rotation)  # rows of R^T F
                out[slot[joint], :3, rows] += f_local.T
                out[slot[joint], 3:, rows] += (torque @ rotation + cross_rows(local, f_local)).T
        return out[:, :, self.kept]

    def _cut_reaction_matrix(self, views: DataViews, loop: int,
                             unit: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
        """Cut-joint wrench on B in the cut frame's axes per unit multiplier of the kept rows, shape (6, kept)."""
        loops = self.loops
        axes = views.frame_rotation[loops.loops[loop].frame_a]
        full = np.zeros((6, loops.n_rows))
        rows = slice(int(loops.offsets[loop]), int(loops.offsets[loop + 1]))
        force, moment, _ = unit
        full[:3, rows] = (force @ axes).T
        full[3:, rows] = (moment @ axes).T
        return full[:, self.kept]

    def multipliers(self, record: Evaluation, residual: np.ndarray, rows: slice | np.ndarray) -> np.ndarray:
        """lambda = C_D^-T r_D from the residual r = rnea - tau of the states in rows, shape (len(rows), kept)."""
        solve = record.loop_solve[rows]
        return (residual[:, None, self.assembly.dependent] @ solve)[:, 0, :]

    def wrench(self, record: Evaluation, multipliers: np.ndarray, rows: slice | np.ndarray) -> np.ndarray:
        """Element wrenches plus the cut-joint wrenches of the multipliers, (len(rows), nW, 6) in joint frames."""
        return record.wrench[rows] + (record.loop_wrench_matrix[rows] @ multipliers[:, None, :, None])[..., 0]

    def generalized(self, record: Evaluation, multipliers: np.ndarray) -> np.ndarray:
        """C^T lambda, shape (b, nv)."""
        return (multipliers[:, None, :] @ record.loop_jacobian)[:, 0, :]
