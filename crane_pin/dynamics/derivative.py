"""The reduced equations around the solve, and the derivative assembly: kernels over the states of a batch.

With T the velocity transfer (a selection of the free coordinates without loops) and tau = tau_joint + tau_friction:

    rhs_F = T^T (tau_joint - b)                         the reduced right-hand side (b: rnea at a_known)
    a = a_known + T a_F                                 the accelerations (without loops: a_F in the free rows)
    r = b + M (a - a_known) - tau                       the residual; the drive loads tau_P = r_P (- C_P^T lambda)
    x' = [J_exp(dq_F)^-1 v_F, a_F, z', s', 0, P_dissipated, P_drives, v_D]

J_exp is the identity but for free-flyer joints, whose 6 increments xi move with v = J_exp6(xi) dxi/dt (pinocchio's
Jexp6, as a kernel that repeats its operations one by one, so that it gives the same bits: :func:`exp6_jacobian`;
the kernel solves it as it is, by Gaussian elimination with partial pivoting as LAPACK's dgesv does: exact for
rotations below 2 pi). pinocchio 4.1's Jexp6 loses up to 1e-7 of its value for rotation increments near 1e-3 rad
(against its series to 50 digits); the corpus of x' holds that, so its formula is kept as it is.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SolverError
from .elements.drives import profile_values
from .jit import kernel
from .linalg import lu_solve_inplace

if TYPE_CHECKING:
    from .assembly import Assembly
    from .workspace import Evaluation

__all__ = ["Derivative", "exp6_jacobian", "exp_jacobians", "residual_state", "unpack_profiled", "unpack_states"]

_TAYLOR3 = float(np.finfo(float).eps ** 0.25)  # pinocchio's TaylorSeriesExpansion precision<3>: eps^(1/4)


# ---------------------------------------------------------------------------------------------------- kernels
@kernel
def solve_small(matrix: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> bool:
    """The solution of matrix out = rhs (n x n, n small): linalg.lu_solve_inplace on a copy of the matrix.

    Returns False if the matrix is singular.

    Args:
        matrix: (n, n), not modified.
        rhs: (n,).
        out: (n,), written.
    """
    lu = matrix.copy()
    for r in range(len(rhs)):
        out[r] = rhs[r]
    return lu_solve_inplace(lu, out)


@kernel
def _indices(index: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The index arrays packed in :attr:`Derivative.index`: free, prescribed, dependent, free-flyers (k, 2), offsets.

    index = [nF, nP, nD, k, offsets (11: StateLayout.offsets), free, prescribed, dependent, (v, x) of each
    free-flyer's first coordinate]; the returned arrays are views of it.
    """
    n_free, n_prescribed, n_dependent, n_flyers = index[0], index[1], index[2], index[3]
    start = 15
    free = index[start : start + n_free]
    start += n_free
    prescribed = index[start : start + n_prescribed]
    start += n_prescribed
    dependent = index[start : start + n_dependent]
    start += n_dependent
    flyers = index[start : start + 2 * n_flyers].reshape((n_flyers, 2))
    return free, prescribed, dependent, flyers, index[4:15]


@kernel
def unpack_states(states: np.ndarray, motion: np.ndarray, prescribed_reference: np.ndarray, index: np.ndarray,
                  dq: np.ndarray, v: np.ndarray, a_known: np.ndarray) -> None:
    """The increments, velocities and known accelerations of b states (the dependent ones: the states' guesses).

        dq_F = x[dq],  dq_P = q_dr(t) - q_ref,P,  dq_D = x[dq_D]
        v_F = x[v],    v_P = dq_dr/dt                                      (v_D: left as it is, the closure's)
        a_known = 0 but a_P = d2q_dr/dt2

    Args:
        states: x, (b, layout.size).
        motion: q_dr, dq_dr/dt, d2q_dr/dt2 of the prescribed drives, (3, b, nP).
        prescribed_reference: q_ref of the prescribed coordinates, (nP,).
        index: :attr:`Derivative.index`.
        dq: The record's increments (b, nv), written.
        v: The record's velocities (b, nv), written (but the dependent ones).
        a_known: The record's known accelerations (b, nv), written.
    """
    free, prescribed, dependent, _, offsets = _indices(index)
    n_free, dependent_start = offsets[0], offsets[9]
    for i in range(states.shape[0]):
        x = states[i]
        for k in range(len(free)):
            dq[i, free[k]] = x[k]
            v[i, free[k]] = x[n_free + k]
        for k in range(len(dependent)):
            dq[i, dependent[k]] = x[dependent_start + k]
        a_known[i, :] = 0.0
        for k in range(len(prescribed)):
            j = prescribed[k]
            dq[i, j] = motion[0, i, k] - prescribed_reference[k]
            v[i, j] = motion[1, i, k]
            a_known[i, j] = motion[2, i, k]


@kernel
def unpack_profiled(table: np.ndarray, times: np.ndarray, at_rest: bool, states: np.ndarray,
                    prescribed_reference: np.ndarray, index: np.ndarray, motion: np.ndarray, dq: np.ndarray,
                    v: np.ndarray, a_known: np.ndarray) -> None:
    """The prescribed motion of encoded profiles, then :func:`unpack_states`, in one call.

    motion (3, b, nP) is written by drives.profile_values from the profiles' table (Drives.prescribed_table.array).
    """
    profile_values(table, times, at_rest, motion)
    unpack_states(states, motion, prescribed_reference, index, dq, v, a_known)


@kernel
def reduced_rhs(joint_tau: np.ndarray, bias: np.ndarray, transfer: np.ndarray, index: np.ndarray, loops: bool,
                rhs: np.ndarray) -> None:
    """rhs_F = T^T (tau_joint - b), (b, nF) (without loops: the free rows of tau_joint - b) [N] or [N m]."""
    free = _indices(index)[0]
    for i in range(rhs.shape[0]):
        if loops:  # (the k sums side by side, each over j in order: no chain of dependent additions)
            for k in range(rhs.shape[1]):
                rhs[i, k] = 0.0
            for j in range(joint_tau.shape[1]):
                difference = joint_tau[i, j] - bias[i, j]
                for k in range(rhs.shape[1]):
                    rhs[i, k] += difference * transfer[i, j, k]
        else:
            for k in range(len(free)):
                rhs[i, k] = joint_tau[i, free[k]] - bias[i, free[k]]


@kernel
def residual_state(bias: np.ndarray, a: np.ndarray, a_known: np.ndarray, mass: np.ndarray, tau: np.ndarray,
                   step: np.ndarray, out: np.ndarray) -> None:
    """The residual of one state, r = b + M (a - a_known) - tau [N] or [N m], into out (nv,).

    Args:
        bias: rnea(q, v, a_known, f_ext), (nv,).
        a: The accelerations, (nv,).
        a_known: (nv,).
        mass: M, (nv, nv).
        tau: The generalized forces, (nv,).
        step: Scratch, (nv,): the sums of M (a - a_known).
        out: r, written.

    M (a - a_known) is summed over j in order for every row side by side (M is symmetric: its rows are read), so
    that no row's sum waits on its previous addition; a_j - a_known_j = 0 (the prescribed rows) adds exact zeros
    and is skipped.
    """
    nv = len(out)
    for c in range(nv):
        step[c] = 0.0
    for j in range(nv):
        difference = a[j] - a_known[j]
        if difference != 0.0:
            for c in range(nv):
                step[c] += difference * mass[j, c]
    for c in range(nv):
        out[c] = bias[c] + step[c] - tau[c]


@kernel
def accelerations_and_residual(a_known: np.ndarray, transfer: np.ndarray, index: np.ndarray, a_free: np.ndarray,
                               loops: bool, bias: np.ndarray, mass: np.ndarray, joint_tau: np.ndarray,
                               friction_tau: np.ndarray, a: np.ndarray, residual: np.ndarray,
                               drive_load: np.ndarray) -> bool:
    """The accelerations a = a_known + T a_F, the residual r = b + M (a - a_known) - tau and the drive loads r_P.

    tau = tau_joint + tau_friction. Without loops T selects the free coordinates: a = a_known but a_F at the free
    ones. a_free of no rows: a is given (inverse dynamics), only r and r_P are computed.

    Returns:
        Whether sum(a_F) is finite (else nothing is computed: the state diverged).
    """
    free, prescribed = _indices(index)[:2]
    solved = a_free.shape[0] > 0
    if solved:
        total = 0.0
        for i in range(a_free.shape[0]):
            for k in range(a_free.shape[1]):
                total += a_free[i, k]
        if not math.isfinite(total):
            return False
    b, nv = a.shape
    step, tau = np.empty(nv), np.empty(nv)
    for i in range(b):
        if solved:
            if loops:  # T a_F: the rows' sums side by side, each over k in order
                for j in range(nv):
                    step[j] = 0.0
                for k in range(a_free.shape[1]):
                    free_k = a_free[i, k]
                    for j in range(nv):
                        step[j] += transfer[i, j, k] * free_k
                for j in range(nv):
                    a[i, j] = a_known[i, j] + step[j]
            else:
                for j in range(nv):
                    a[i, j] = a_known[i, j]
                for k in range(len(free)):
                    a[i, free[k]] = a_free[i, k]
        for j in range(nv):
            tau[j] = joint_tau[i, j] + friction_tau[i, j]
        residual_state(bias[i], a[i], a_known[i], mass[i], tau, step, residual[i])
        for k in range(len(prescribed)):
            drive_load[i, k] = residual[i, prescribed[k]]
    return True


@kernel
def state_derivative(v: np.ndarray, a_free: np.ndarray, index: np.ndarray, exp_jacobian: np.ndarray,
                     bristle_rate: np.ndarray, slip_rate: np.ndarray, dissipated: np.ndarray,
                     drive_power: np.ndarray, xdot: np.ndarray) -> int:
    """The derivatives x' of b states (the module's equation), into xdot (b, layout.size).

    Args:
        v: The record's velocities, (b, nv).
        a_free: a_F, (b, nF).
        index: :attr:`Derivative.index`.
        exp_jacobian: J_exp6 of each free-flyer's increments, (b, k, 6, 6).
        bristle_rate: dz/dt, (b, nf) (or (0, 0)).
        slip_rate: The pads' slip rates, (b, n_slip) (or (0, 0)).
        dissipated: The dissipated power [W], (b,).
        drive_power: The drives' power [W], (b,).
        xdot: x', written.

    Returns:
        -1, or the first state whose free-flyer rate is singular.
    """
    free, _, dependent, flyers, offsets = _indices(index)
    n_free, z0, nz, s0, ns, n0, nn = offsets[0], offsets[1], offsets[2], offsets[3], offsets[4], offsets[5], offsets[6]
    at_dissipated, at_work, d0 = offsets[7], offsets[8], offsets[9]
    singular = -1
    for i in range(xdot.shape[0]):
        row = xdot[i]
        for k in range(n_free):
            row[k] = v[i, free[k]]
            row[n_free + k] = a_free[i, k]
        for m in range(flyers.shape[0]):
            first, position = flyers[m, 0], flyers[m, 1]
            good = solve_small(exp_jacobian[i, m], v[i, first : first + 6], row[position : position + 6])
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


@kernel
def exp6_jacobian(xi: np.ndarray, out: np.ndarray) -> None:
    """J_exp6(xi) of an SE(3) increment xi = [v, w] (6,) into out (6, 6), as pinocchio 4.1's Jexp6 computes it.

    With theta = |w|, J_exp3(w) = a I + b [w]x + c w w^T (a = sin theta / theta, b = -(1 - cos theta) / theta^2,
    c = (1 - a) / theta^2; their series below theta = eps^(1/4)), p = J_exp3^T v and

        J_exp6 = [[J_exp3, -J_exp3 J], [0, J_exp3]],
        J = [p]x / 2 + beta' (w.p) w w^T - (theta^2 beta' + 2 beta) p w^T + (w.p) beta I + beta w p^T,
        beta = 1/theta^2 - sin theta / (2 theta (1 - cos theta)),
        beta' = -2/theta^4 + (1 + sin theta / theta) / (2 theta^2 (1 - cos theta))

    (1/12 + theta^2/720 and 1/360 below the threshold). The operations follow pinocchio's one by one (Eigen's order
    of the sums included), so the result is the same to the bit (tests/test_exp_jacobian.py).
    """
    vx, vy, vz, wx, wy, wz = xi[0], xi[1], xi[2], xi[3], xi[4], xi[5]
    t2 = wx * wx + wy * wy + wz * wz
    t = math.sqrt(t2)
    if t < _TAYLOR3:
        beta, beta_dot = 1.0 / 12.0 + t2 / 720.0, 1.0 / 360.0
        a, b, c = 1.0 - t2 / 6.0, -1.0 / 2.0 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    else:
        t_inv = 1.0 / t
        t2_inv = t_inv * t_inv
        st, ct = math.sin(t), math.cos(t)
        inv_2_2ct = 1.0 / (2.0 * (1.0 - ct))
        beta = t2_inv - st * t_inv * inv_2_2ct
        beta_dot = -2.0 * t2_inv * t2_inv + (1.0 + st * t_inv) * t2_inv * inv_2_2ct
        a, b = st * t_inv, -(1.0 - ct) * t2_inv
        c = t2_inv * (1.0 - a)
    for r in range(6):
        for k in range(6):
            out[r, k] = 0.0
    j3 = out[3:, 3:]
    for r in range(3):
        j3[r, r] = a
    j3[0, 1] = -b * wz
    j3[1, 0] = -j3[0, 1]
    j3[0, 2] = b * wy
    j3[2, 0] = -j3[0, 2]
    j3[1, 2] = -b * wx
    j3[2, 1] = -j3[1, 2]
    w = (wx, wy, wz)
    for r in range(3):
        cw = c * w[r]
        for k in range(3):
            j3[r, k] += cw * w[k]
    p0 = j3[0, 0] * vx + j3[1, 0] * vy + j3[2, 0] * vz
    p1 = j3[0, 1] * vx + j3[1, 1] * vy + j3[2, 1] * vz
    p2 = j3[0, 2] * vx + j3[1, 2] * vy + j3[2, 2] * vz
    p = (p0, p1, p2)
    w_p = wx * p0 + wy * p1 + wz * p2
    k_ww, k_pw, k_i = beta_dot * w_p, t2 * beta_dot + 2.0 * beta, w_p * beta
    skew = ((0.0, -p2 * 0.5, p1 * 0.5), (p2 * 0.5, 0.0, -p0 * 0.5), (-p1 * 0.5, p0 * 0.5, 0.0))
    m = np.empty((3, 3))
    for r in range(3):
        for k in range(3):
            value = skew[r][k] + (k_ww * w[r]) * w[k] - (k_pw * p[r]) * w[k]
            if r == k:
                value += k_i
            m[r, k] = value + (beta * w[r]) * p[k]
    for r in range(3):
        for k in range(3):
            out[r, k] = j3[r, k]
            first, second, third = -j3[r, 0] * m[0, k], -j3[r, 1] * m[1, k], -j3[r, 2] * m[2, k]
            # (Eigen sums the last row of the 3x3 product from its end: the same bits as pinocchio)
            out[r, 3 + k] = (first + second) + third if r < 2 else first + (second + third)


@kernel
def exp_jacobians(dq: np.ndarray, index: np.ndarray, shared: np.ndarray, out: np.ndarray) -> None:
    """J_exp6 of every free-flyer's increments of b states into out, (b, k, 6, 6) (:func:`exp6_jacobian`).

    shared: per state what it shares with state 0 (RigidBody.kinematics; (0,): nothing): a state that shares its
    configuration (shared != 0) takes state 0's matrices.
    """
    flyers = _indices(index)[3]
    for i in range(dq.shape[0]):
        for m in range(flyers.shape[0]):
            if i > 0 and shared.shape[0] > 0 and shared[i] != 0:
                for r in range(6):
                    for k in range(6):
                        out[i, m, r, k] = out[0, m, r, k]
            else:
                first = flyers[m, 0]
                exp6_jacobian(dq[i, first : first + 6], out[i, m])


# ---------------------------------------------------------------------------------------------------- glue
class Derivative:
    """The packed index of the state and the reduced equations, and the calls of their kernels.

    The arrays these write are allocated once per batch size (valid until the next evaluation of that size, as
    the record is). The forward evaluation runs these kernels in its stages (stages.py).
    """

    def __init__(self, assembly: Assembly) -> None:
        """Index an assembly.

        Args:
            assembly: The built system.
        """
        self.assembly = asm = assembly
        self.layout = asm.layout
        self.loops = len(asm.loops) > 0
        free, prescribed, dependent = (np.asarray(i, dtype=np.int64).reshape(-1)
                                       for i in (asm.free, asm.prescribed, asm.dependent))
        flyers = np.array(asm.lie_blocks, dtype=np.int64).reshape(-1, 2)
        self.n_free, self.n_prescribed, self.n_flyers = len(free), len(prescribed), len(flyers)
        self.index = np.concatenate([[len(free), len(prescribed), len(dependent), len(flyers)], asm.layout.offsets,
                                     free, prescribed, dependent, flyers.reshape(-1)]).astype(np.int64)
        self.prescribed_reference = np.ascontiguousarray(asm.q_ref[asm.prescribed_q], dtype=float)
        self._none = np.zeros((0, 0))
        self._scratch: dict[int, dict[str, np.ndarray]] = {}

    def _arrays(self, b: int) -> dict[str, np.ndarray]:
        arrays = self._scratch.get(b)
        if arrays is None:
            nv = self.assembly.model.nv
            if len(self._scratch) > 8:
                self._scratch.clear()
            arrays = self._scratch[b] = {
                "a": np.empty((b, nv)), "residual": np.empty((b, nv)), "drive_load": np.empty((b, self.n_prescribed)),
                "motion": np.zeros((3, b, self.n_prescribed)),  # (unpack_profiled writes it)
            }
        return arrays

    def motion(self, b: int) -> np.ndarray:
        """The array (3, b, nP) of the prescribed motion that :meth:`unpack_profiled` writes (one per batch size)."""
        return self._arrays(b)["motion"]

    def unpack_profiled(self, record: Evaluation, table: np.ndarray) -> None:
        """The record's motion (its array, written) from the profiles' table, then dq, v and a_known.

        One call of :func:`unpack_profiled`.
        """
        unpack_profiled(table, record.times, record.at_rest, record.states, self.prescribed_reference, self.index,
                        record.motion, record.dq, record.v, record.a_known)

    def unpack(self, record: Evaluation) -> None:
        """The record's dq, v and a_known from its states and the prescribed motion (:func:`unpack_states`)."""
        unpack_states(record.states, np.ascontiguousarray(record.motion),  # (states: C-contiguous, Workspace.record)
                      self.prescribed_reference, self.index, record.dq, record.v, record.a_known)

    def accelerations(self, record: Evaluation, a_free: np.ndarray | None) -> np.ndarray:
        """record.a (a_known + T a_F; None: record.a as it is) and the residual r = b + M (a - a_known) - tau.

        Also the drive loads r_P into record.drive_load (without loops their values; with loops the caller
        subtracts C_P^T lambda).

        Returns:
            r, (b, nv).

        Raises:
            SolverError: If the accelerations are not finite (the state diverged).
        """
        arrays = self._arrays(record.batch)
        if a_free is not None:
            record.a_free = a_free = np.ascontiguousarray(a_free)
            record.a = arrays["a"]
        residual = arrays["residual"]
        record.drive_load = arrays["drive_load"]
        if not accelerations_and_residual(record.a_known, record.transfer, self.index,
                                          self._none if a_free is None else a_free, self.loops, record.bias,
                                          record.mass, record.joint_tau, record.friction_tau, record.a, residual,
                                          record.drive_load):
            raise self.diverged(record)
        return residual

    @staticmethod
    def diverged(record: Evaluation) -> SolverError:
        """The error of a record whose accelerations are not finite."""
        return SolverError(f"t={float(record.times[0]):.6g} s: the accelerations are not finite (the state diverged)")

    def singular_flyer(self, record: Evaluation, state: int) -> SolverError:
        """The error of a record whose free-flyer rate is singular in the given state."""
        first = next(int(idx) for idx, _ in self.assembly.lie_blocks)
        return SolverError(f"t={float(record.times[state]):.6g} s: the free-flyer rate of joint at v[{first}] is "
                           "singular (a rotation of a multiple of 2 pi in one state)")
