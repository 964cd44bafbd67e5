"""The reduced equations around the solve, and the derivative assembly: kernels over the states of a batch.

With T the velocity transfer (a selection of the free coordinates without loops) and tau = tau_joint + tau_friction:

    rhs_F = T^T (tau_joint - b)                         the reduced right-hand side (b: rnea at a_known)
    a = a_known + T a_F                                 the accelerations (without loops: a_F in the free rows)
    r = b + M (a - a_known) - tau                       the residual; the drive loads tau_P = r_P (- C_P^T lambda)
    x' = [J_exp(dq_F)^-1 v_F, a_F, z', s', 0, P_dissipated, P_drives, v_D]

J_exp is the identity but for free-flyer joints, whose 6 increments xi move with v = J_exp6(xi) dxi/dt (pinocchio's
Jexp6, called per state from Python; the kernel solves it as it is, by Gaussian elimination with partial pivoting
as LAPACK's dgesv does: exact for rotations below 2 pi). pinocchio 4.1's Jexp6 loses up to 1e-7 of its value for
rotation increments near 1e-3 rad (against its series to 50 digits); the corpus of x' holds that, so it is kept.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import SolverError
from .jit import kernel

if TYPE_CHECKING:
    from .assembly import Assembly
    from .workspace import Evaluation

__all__ = ["Derivative"]


# ---------------------------------------------------------------------------------------------------- kernels
@kernel
def solve_small(matrix: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> bool:
    """The solution of matrix out = rhs (n x n, n small): Gaussian elimination with partial pivoting.

    Returns False if the matrix is singular.

    Args:
        matrix: (n, n), not modified.
        rhs: (n,).
        out: (n,), written.
    """
    n = len(rhs)
    lu = matrix.copy()
    for r in range(n):
        out[r] = rhs[r]
    for c in range(n):
        pivot = c
        for r in range(c + 1, n):
            if abs(lu[r, c]) > abs(lu[pivot, c]):
                pivot = r
        if lu[pivot, c] == 0.0:
            return False
        if pivot != c:
            for k in range(n):
                lu[c, k], lu[pivot, k] = lu[pivot, k], lu[c, k]
            out[c], out[pivot] = out[pivot], out[c]
        for r in range(c + 1, n):
            factor = lu[r, c] / lu[c, c]
            if factor != 0.0:
                for k in range(c + 1, n):
                    lu[r, k] -= factor * lu[c, k]
                out[r] -= factor * out[c]
    for r in range(n - 1, -1, -1):
        total = out[r]
        for k in range(r + 1, n):
            total -= lu[r, k] * out[k]
        out[r] = total / lu[r, r]
    return True


@kernel
def reduced_rhs(joint_tau: np.ndarray, bias: np.ndarray, transfer: np.ndarray, free: np.ndarray, loops: bool,
                rhs: np.ndarray) -> None:
    """rhs_F = T^T (tau_joint - b), (b, nF) (without loops: the free rows of tau_joint - b) [N] or [N m]."""
    for i in range(rhs.shape[0]):
        if loops:
            for k in range(rhs.shape[1]):
                total = 0.0
                for j in range(joint_tau.shape[1]):
                    total += (joint_tau[i, j] - bias[i, j]) * transfer[i, j, k]
                rhs[i, k] = total
        else:
            for k in range(len(free)):
                rhs[i, k] = joint_tau[i, free[k]] - bias[i, free[k]]


@kernel
def accelerations_and_residual(a_known: np.ndarray, transfer: np.ndarray, free: np.ndarray, a_free: np.ndarray,
                               loops: bool, solved: bool, bias: np.ndarray, mass: np.ndarray,
                               joint_tau: np.ndarray, friction_tau: np.ndarray, prescribed: np.ndarray,
                               a: np.ndarray, residual: np.ndarray, drive_load: np.ndarray) -> bool:
    """The accelerations a = a_known + T a_F (if solved), the residual r = b + M (a - a_known) - tau, tau_P = r_P.

    tau = tau_joint + tau_friction. Without loops T selects the free coordinates: a = a_known but a_free at free.

    Returns:
        Whether sum(a_F) is finite (else a, r are not computed: the state diverged).
    """
    if solved:
        total = 0.0
        for i in range(a_free.shape[0]):
            for k in range(a_free.shape[1]):
                total += a_free[i, k]
        if not math.isfinite(total):
            return False
    b, nv = a.shape
    step = np.empty(nv)
    for i in range(b):
        if solved:
            for j in range(nv):
                if loops:
                    value = 0.0
                    for k in range(a_free.shape[1]):
                        value += transfer[i, j, k] * a_free[i, k]
                    a[i, j] = a_known[i, j] + value
                else:
                    a[i, j] = a_known[i, j]
            if not loops:
                for k in range(len(free)):
                    a[i, free[k]] = a_free[i, k]
        for j in range(nv):
            step[j] = a[i, j] - a_known[i, j]
        for c in range(nv):
            value = 0.0
            for j in range(nv):
                value += step[j] * mass[i, j, c]
            residual[i, c] = bias[i, c] + value - (joint_tau[i, c] + friction_tau[i, c])
        for k in range(len(prescribed)):
            drive_load[i, k] = residual[i, prescribed[k]]
    return True


@kernel
def state_derivative(v: np.ndarray, a_free: np.ndarray, free: np.ndarray, dependent: np.ndarray,
                     free_flyers: np.ndarray, exp_jacobian: np.ndarray, bristle_rate: np.ndarray, slip_rate: np.ndarray,
                     dissipated: np.ndarray, drive_power: np.ndarray, offsets: np.ndarray, xdot: np.ndarray) -> int:
    """The derivatives x' of b states (the module's equation), into xdot (b, layout.size).

    Args:
        v: The record's velocities, (b, nv).
        a_free: a_F, (b, nF).
        free: Indices in v of the free coordinates.
        dependent: Indices in v of the loops' dependent coordinates.
        free_flyers: (k, 2): each free-flyer joint's first index in v and in x.
        exp_jacobian: J_exp6 of each free-flyer's increments, (b, k, 6, 6).
        bristle_rate: dz/dt, (b, nf) (or (0, 0)).
        slip_rate: The pads' slip rates, (b, n_slip) (or (0, 0)).
        dissipated: The dissipated power [W], (b,).
        drive_power: The drives' power [W], (b,).
        offsets: :attr:`StateLayout.offsets`.
        xdot: x', written.

    Returns:
        -1, or the first state whose free-flyer rate is singular.
    """
    n_free, z0, nz, s0, ns, n0, nn = offsets[0], offsets[1], offsets[2], offsets[3], offsets[4], offsets[5], offsets[6]
    at_dissipated, at_work, d0 = offsets[7], offsets[8], offsets[9]
    singular = -1
    for i in range(xdot.shape[0]):
        row = xdot[i]
        for k in range(n_free):
            row[k] = v[i, free[k]]
            row[n_free + k] = a_free[i, k]
        for m in range(free_flyers.shape[0]):
            index, position = free_flyers[m, 0], free_flyers[m, 1]
            good = solve_small(exp_jacobian[i, m], v[i, index : index + 6], row[position : position + 6])
            if not good and singular < 0:
                singular = i
        for k in range(nz):
            row[z0 + k] = bristle_rate[i, k]
        for k in range(ns):
            row[s0 + k] = slip_rate[i, k]
        for k in range(nn):
            row[n0 + k] = 0.0
        row[at_dissipated] = dissipated[i]
        row[at_work] = drive_power[i]
        for k in range(len(dependent)):
            row[d0 + k] = v[i, dependent[k]]
    return singular


# ---------------------------------------------------------------------------------------------------- glue
class Derivative:
    """The index arrays of the reduced equations and the state layout, and the calls of their kernels."""

    def __init__(self, assembly: Assembly) -> None:
        """Index an assembly.

        Args:
            assembly: The built system.
        """
        self.assembly = asm = assembly
        self.layout = asm.layout
        self.offsets = asm.layout.offsets
        self.free = np.asarray(asm.free, dtype=np.int64)
        self.dependent = np.asarray(asm.dependent, dtype=np.int64)
        self.prescribed = np.asarray(asm.prescribed, dtype=np.int64)
        self.loops = len(asm.loops) > 0
        self.free_flyers = np.array(asm.lie_blocks, dtype=np.int64).reshape(-1, 2)
        self._none = np.zeros((0, 0))

    def rhs(self, record: Evaluation) -> None:
        """record.rhs_free = T^T (tau_joint - b), (b, nF)."""
        record.rhs_free = np.empty((record.batch, len(self.free)))
        reduced_rhs(record.joint_tau, record.bias, record.transfer, self.free, self.loops, record.rhs_free)

    def accelerations(self, record: Evaluation, a_free: np.ndarray | None) -> np.ndarray:
        """record.a (a_known + T a_F; None: record.a as it is) and the residual r = b + M (a - a_known) - tau.

        Also the drive loads r_P into record.drive_load (without loops their values; with loops the caller
        subtracts C_P^T lambda).

        Returns:
            r, (b, nv).

        Raises:
            SolverError: If the accelerations are not finite (the state diverged).
        """
        b, nv = record.batch, record.a_known.shape[1]
        solved = a_free is not None
        if a_free is not None:
            record.a_free = a_free
            record.a = np.empty((b, nv))
        residual = np.empty((b, nv))
        record.drive_load = np.empty((b, len(self.prescribed)))
        if not accelerations_and_residual(record.a_known, record.transfer, self.free,
                                          a_free if a_free is not None else self._none, self.loops, solved,
                                          record.bias, record.mass, record.joint_tau, record.friction_tau,
                                          self.prescribed, record.a, residual, record.drive_load):
            raise SolverError(f"t={float(record.times[0]):.6g} s: the accelerations are not finite "
                              "(the state diverged)")
        return residual

    def xdot(self, record: Evaluation, dissipated: np.ndarray, drive_power: np.ndarray) -> np.ndarray:
        """The derivatives x' of the record's states, (b, layout.size) (a new array).

        Args:
            record: The evaluation (a_F, the bristles and supports).
            dissipated: Power taken out by dampers and friction [W], (b,).
            drive_power: Power the drives and winches deliver [W], (b,).

        Raises:
            SolverError: If a free-flyer rate is singular (a rotation of a multiple of 2 pi).
        """
        layout, b = self.layout, record.batch
        xdot = np.empty((b, layout.size))
        bristle_rate = self._none
        if layout.n_friction:
            assert record.bristles is not None
            bristle_rate = np.ascontiguousarray(record.bristles.rate)
        slip_rate = self._none
        if layout.n_slip:
            assert record.supports is not None
            slip_rate = np.ascontiguousarray(record.supports.slip_rate.reshape(b, -1))
        singular = state_derivative(record.v, np.ascontiguousarray(record.a_free), self.free, self.dependent,
                                    self.free_flyers, self._exp_jacobians(record), bristle_rate, slip_rate,
                                    np.ascontiguousarray(dissipated, dtype=float),
                                    np.ascontiguousarray(drive_power, dtype=float), self.offsets, xdot)
        if singular >= 0:
            index = next(int(idx) for idx, _ in self.assembly.lie_blocks)
            raise SolverError(f"t={float(record.times[singular]):.6g} s: the free-flyer rate of joint at v[{index}] "
                              "is singular (a rotation of a multiple of 2 pi in one state)")
        return xdot

    def _exp_jacobians(self, record: Evaluation) -> np.ndarray:
        """J_exp6 of every free-flyer's increments of the states, (b, k, 6, 6) (pinocchio, per state)."""
        b, dq = record.batch, record.dq
        out = np.empty((b, len(self.free_flyers), 6, 6))
        for m, (index, _) in enumerate(self.assembly.lie_blocks):
            for i in range(b):
                out[i, m] = pin.Jexp6(dq[i, index : index + 6])
        return out
