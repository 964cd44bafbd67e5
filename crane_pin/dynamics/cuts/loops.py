"""Cut-joint loop closures (PHYSICS.md section 6; seed 000: cut-joint technique, Lagrange multipliers).

A closed loop (a hydraulic cylinder: barrel, rod, and the rod eye on the boom) is cut at one joint. The cut joint
becomes equations Phi(q) = 0 between a frame A on link_a (at xyz_a, z axis = the loop axis) and a frame B on
link_b (at xyz_b, same orientation at closure); one class per cut type (spherical, revolute, planar) gives its rows.

The loops of a crane are planar, so a revolute cut has redundant rows; the rows that are independent at the start
configuration are kept (rank-revealing QR), and the coordinates that the loops fix (one per kept row) are chosen
among the free 1-DOF joints by QR with column pivoting: coordinate partitioning. The independent coordinates are
integrated; the dependent ones are solved by Newton's method in every evaluation, which keeps Phi at 1e-12.

The kernels: every cut of every loop of a batch of states is evaluated by one kernel per quantity (residuals,
Jacobians, drift, unit wrenches), which dispatches on the cut's type code in the table built once by :class:`Loops`
(one row per cut: code, first row, rows). The Newton iteration of the closure runs pinocchio's placement pass per
state in Python (forwardKinematics and a basic copy of oMi out of the data's views, data.J then made from oMi in the
kernel, :func:`world_jacobian`, where :func:`jacobian_table` found it equal to computeJointJacobians' bit for bit;
else computeJointJacobians and copies of oMi and data.J; pin.integrate only at the start, as the steps move 1-DOF
joints) and its cut frames (oMf = oMi M_f, as updateFramePlacements would), steps, residuals and convergence tests
in one kernel per iteration. The one-cut kernels that the batch
kernels call are in this module too.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import scipy.linalg

from ...errors import SolverError
from ...urdf_ext import LoopSpec
from ..data_views import DataViews
from ..jit import kernel
from ..linalg import lu_solve_inplace as _lu_solve
from ..points import axis_frame
from .base import CutFrames, CutGeometry, CutJoint
from .planar import PlanarCut
from .revolute import RevoluteCut
from .spherical import SphericalCut

__all__ = ["Loops", "CutFrames", "ClosureArrays", "Placements", "jacobian_table", "placement_pass", "solve_closure",
           "solve_closure_batch", "world_jacobian", "CUT_TYPES", "CUT_CODES", "CLOSURE_TOL"]

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
CLOSURE_TOL = 1e-12  # [m] or [rad]: the dependent coordinates are solved to this residual
RANK_TOL = 1e-9  # relative: rows (columns) with smaller pivots are redundant (unusable)
CUT_TYPES: dict[str, type[CutJoint]] = {"spherical": SphericalCut, "revolute": RevoluteCut, "planar": PlanarCut}

# The kernels' type codes (here, beside the kernels that read them: numba freezes them at compile time) and the
# columns of the cut table.
SPHERICAL, REVOLUTE, PLANAR = 0, 1, 2
CUT_CODES = {"spherical": SPHERICAL, "revolute": REVOLUTE, "planar": PLANAR}
CODE, FIRST_ROW, ROWS = 0, 1, 2
# The rows of a cut's axes (_cut_axes): A's normals, A's axis, B's axis, d = r_B - r_A.
N1, N2, E_A, E_B, GAP = 0, 1, 2, 3, 4
# The rows of a frame's motion (_frame_motion): velocity, angular velocity, acceleration, angular acceleration.
VEL, OMEGA, ACC, ALPHA = 0, 1, 2, 3
_NONE_3D, _NONE_2D = np.empty((0, 0, 0)), np.empty((0, 0))  # closure_step's least-squares outputs, when square
_NO_INDEX = np.zeros(0, dtype=np.int64)  # closure_step's q_index when q is integrated in Python
_NO_TABLES = (np.zeros((0, 3), dtype=np.int64), np.zeros((0, 6)))  # closure_step: data.J from the passes


# ------------------------------------------------------------------------------------------------ one cut
@kernel
def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """The dot product a . b of two 3-vectors."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def _cross(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """The cross product a x b of 3-vectors into out (which may not be a or b)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@kernel
def _max_abs(largest: float, value: float) -> float:
    """max(largest, |value|), nan if either is nan (as numpy's max)."""
    size = abs(value)
    if size > largest or size != size:
        return size
    return largest


@kernel
def _cut_axes(rotation_a: np.ndarray, translation_a: np.ndarray, rotation_b: np.ndarray,
              translation_b: np.ndarray, axes: np.ndarray) -> None:
    """The world geometry of one cut from its frames' placements: axes (5, 3) = n1, n2, e_A, e_B, d [m].

    n1, n2, e_A are A's x, y and z axes (the columns of its rotation), e_B is B's z axis, d = r_B - r_A.
    """
    for c in range(3):
        axes[N1, c] = rotation_a[c, 0]
        axes[N2, c] = rotation_a[c, 1]
        axes[E_A, c] = rotation_a[c, 2]
        axes[E_B, c] = rotation_b[c, 2]
        axes[GAP, c] = translation_b[c] - translation_a[c]


@kernel
def _cut_residual(code: int, axes: np.ndarray, out: np.ndarray) -> None:
    """Phi of one cut (out: its rows).

    spherical: d; revolute: d, e_B . n1, e_B . n2; planar: n1 . d, n2 . d [m] or [rad].
    """
    if code == PLANAR:
        out[0] = _dot(axes[N1], axes[GAP])
        out[1] = _dot(axes[N2], axes[GAP])
        return
    for c in range(3):
        out[c] = axes[GAP, c]
    if code == REVOLUTE:
        out[3] = _dot(axes[E_B], axes[N1])
        out[4] = _dot(axes[E_B], axes[N2])


@kernel
def _cut_jacobian(code: int, axes: np.ndarray, joint_jacobian: np.ndarray, translation_a: np.ndarray,
                  translation_b: np.ndarray, support_a: np.ndarray, support_b: np.ndarray, out: np.ndarray,
                  rotation_row: np.ndarray, work: np.ndarray) -> None:
    """C of one cut (out: its rows, (rows, nv)) and its rotation row e_A . (w_B - w_A) (nv,).

    The frames' world-aligned Jacobian columns from data.J (world axes, the velocity of the point at the world
    origin), on the columns that move the frame's joint: J_lin = J_O,lin + J_ang x r_frame, J_ang.

        spherical: J_B,lin - J_A,lin
        revolute:  J_B,lin - J_A,lin;  (e_B x n_k) . (J_B,ang - J_A,ang)
        planar:    n_k . (J_B,lin - J_A,lin) + (n_k x d) . J_A,ang

    Args:
        code: The cut's type code.
        axes: Its geometry (:func:`_cut_axes`).
        joint_jacobian: data.J, (6, nv).
        translation_a: A's position [m].
        translation_b: B's position [m].
        support_a: 1 on the columns that move A's joint, (nv,).
        support_b: The same for B.
        out: C's rows of the cut, (rows, nv).
        rotation_row: Out, (nv,).
        work: Scratch, (8, 3).
    """
    turn = work[0:2]  # revolute: e_B x n_k; planar: n_k x d
    for k in range(2):
        if code == REVOLUTE:
            _cross(axes[E_B], axes[N1 + k], turn[k])
        elif code == PLANAR:
            _cross(axes[N1 + k], axes[GAP], turn[k])
    omega_o, lin_a, lin_b, ang_a, ang_b, d_lin = work[2], work[3], work[4], work[5], work[6], work[7]
    for j in range(joint_jacobian.shape[1]):
        for c in range(3):
            omega_o[c] = joint_jacobian[3 + c, j]
        for side in range(2):
            on = support_a[j] if side == 0 else support_b[j]
            point = translation_a if side == 0 else translation_b
            lin = lin_a if side == 0 else lin_b
            ang = ang_a if side == 0 else ang_b
            if on:
                _cross(omega_o, point, lin)
                for c in range(3):
                    lin[c] += joint_jacobian[c, j]
                    ang[c] = omega_o[c]
            else:
                for c in range(3):
                    lin[c] = 0.0
                    ang[c] = 0.0
        for c in range(3):
            d_lin[c] = lin_b[c] - lin_a[c]
            omega_o[c] = ang_b[c] - ang_a[c]  # (the columns' relative rotation, from here on)
        rotation_row[j] = _dot(axes[E_A], omega_o)
        if code == PLANAR:
            for k in range(2):
                out[k, j] = _dot(axes[N1 + k], d_lin) + _dot(turn[k], ang_a)
            continue
        for c in range(3):
            out[c, j] = d_lin[c]
        if code == REVOLUTE:
            out[3, j] = _dot(turn[0], omega_o)
            out[4, j] = _dot(turn[1], omega_o)


@kernel
def _frame_motion(velocity: np.ndarray, acceleration: np.ndarray, rotation: np.ndarray, local: np.ndarray,
                  motion: np.ndarray, work: np.ndarray) -> None:
    """World velocity, angular velocity, classical acceleration and angular acceleration of a frame, motion (4, 3).

    From its joint's spatial velocity [v, w] and acceleration [a, alpha] at a = 0 (joint axes) and the frame's
    position r in the joint frame: v_r = v + w x r, a_r = a + alpha x r + w x v_r, turned into world axes by the
    joint's rotation R.

    Args:
        velocity: The joint's spatial velocity, (6,).
        acceleration: Its spatial acceleration at a = 0, (6,).
        rotation: Its world rotation, (3, 3).
        local: The frame's position r in the joint frame [m].
        motion: Out, (4, 3): v, w, a, alpha in world axes.
        work: Scratch, (4, 3).
    """
    omega, alpha, v_r, a_r = work[0], work[1], work[2], work[3]
    for c in range(3):
        omega[c] = velocity[3 + c]
        alpha[c] = acceleration[3 + c]
    _cross(omega, local, v_r)
    _cross(alpha, local, a_r)
    for c in range(3):
        v_r[c] += velocity[c]
        a_r[c] += acceleration[c]
    turn = motion[VEL]  # (scratch until the end): w x v_r
    _cross(omega, v_r, turn)
    for c in range(3):
        a_r[c] += turn[c]
    for r in range(3):
        motion[VEL, r] = rotation[r, 0] * v_r[0] + rotation[r, 1] * v_r[1] + rotation[r, 2] * v_r[2]
        motion[OMEGA, r] = rotation[r, 0] * omega[0] + rotation[r, 1] * omega[1] + rotation[r, 2] * omega[2]
        motion[ACC, r] = rotation[r, 0] * a_r[0] + rotation[r, 1] * a_r[1] + rotation[r, 2] * a_r[2]
        motion[ALPHA, r] = rotation[r, 0] * alpha[0] + rotation[r, 1] * alpha[1] + rotation[r, 2] * alpha[2]


@kernel
def _normal_drift(omega_a: np.ndarray, alpha_a: np.ndarray, normal: np.ndarray, w_n: np.ndarray,
                  turn: np.ndarray, work: np.ndarray) -> None:
    """The rotating normal's rate w_n = w_A x n and its drift turn = alpha_A x n + w_A x (w_A x n)."""
    _cross(omega_a, normal, w_n)
    _cross(alpha_a, normal, turn)
    _cross(omega_a, w_n, work)
    for c in range(3):
        turn[c] += work[c]


@kernel
def _cut_gamma(code: int, axes: np.ndarray, motion_a: np.ndarray, motion_b: np.ndarray, out: np.ndarray,
               work: np.ndarray) -> None:
    """Gamma = dC/dt v of one cut (out: its rows) from its frames' motions (4, 3) at a = 0.

        spherical:  a_B - a_A
        revolute:   a_B - a_A;  (alpha_B x e_B + w_B x (w_B x e_B)) . n_k + 2 (w_B x e_B) . (w_A x n_k)
                                + e_B . (alpha_A x n_k + w_A x (w_A x n_k))
        planar:     n_k . (a_B - a_A) + 2 (w_A x n_k) . (v_B - v_A) + (alpha_A x n_k + w_A x (w_A x n_k)) . d

    Args:
        code: The cut's type code.
        axes: Its geometry (:func:`_cut_axes`).
        motion_a: A's motion (:func:`_frame_motion`).
        motion_b: B's motion.
        out: Gamma's rows of the cut.
        work: Scratch, (6, 3).
    """
    d_acc, w_n, turn, w_e, turn_b, spare = work[0], work[1], work[2], work[3], work[4], work[5]
    for c in range(3):
        d_acc[c] = motion_b[ACC, c] - motion_a[ACC, c]
    if code == PLANAR:
        d_vel = turn_b
        for c in range(3):
            d_vel[c] = motion_b[VEL, c] - motion_a[VEL, c]
        for k in range(2):
            _normal_drift(motion_a[OMEGA], motion_a[ALPHA], axes[N1 + k], w_n, turn, spare)
            out[k] = _dot(axes[N1 + k], d_acc) + 2.0 * _dot(w_n, d_vel) + _dot(turn, axes[GAP])
        return
    for c in range(3):
        out[c] = d_acc[c]
    if code == REVOLUTE:
        _normal_drift(motion_b[OMEGA], motion_b[ALPHA], axes[E_B], w_e, turn_b, spare)  # B's axis turns too
        for k in range(2):
            _normal_drift(motion_a[OMEGA], motion_a[ALPHA], axes[N1 + k], w_n, turn, spare)
            out[3 + k] = (_dot(turn_b, axes[N1 + k]) + 2.0 * _dot(w_e, w_n) + _dot(axes[E_B], turn))


@kernel
def _cut_unit_wrench(code: int, axes: np.ndarray, force: np.ndarray, moment_b: np.ndarray,
                     moment_a: np.ndarray) -> None:
    """World force and moment on B per unit multiplier of each row of one cut, and the extra moment on A.

    (rows, 3) each: spherical rows a force along the world axes; revolute: those, then the moments e_B x n_k;
    planar: the forces n_k, and on A the moments n_k x d of the normals that turn with A (zero at closure).
    """
    rows = force.shape[0]
    for r in range(rows):
        for c in range(3):
            force[r, c] = 0.0
            moment_b[r, c] = 0.0
            moment_a[r, c] = 0.0
    if code == PLANAR:
        for k in range(2):
            for c in range(3):
                force[k, c] = axes[N1 + k, c]
            _cross(axes[N1 + k], axes[GAP], moment_a[k])
        return
    for c in range(3):
        force[c, c] = 1.0
    if code == REVOLUTE:
        _cross(axes[E_B], axes[N1], moment_b[3])
        _cross(axes[E_B], axes[N2], moment_b[4])


# ------------------------------------------------------------------------------------------------ batch kernels
# Each loops over the states of a batch (first axis b) and the cuts of the table; the frames of cut k are 2k (A)
# and 2k + 1 (B) of the placements.
@kernel
def cut_residuals(rotation: np.ndarray, translation: np.ndarray, table: np.ndarray, out: np.ndarray) -> None:
    """Phi of every cut of b states, out (b, n_rows) [m] or [rad], from the frames' placements (b, 2n, ...)."""
    axes = np.empty((5, 3))
    for i in range(rotation.shape[0]):
        for k in range(table.shape[0]):
            _cut_axes(rotation[i, 2 * k], translation[i, 2 * k], rotation[i, 2 * k + 1], translation[i, 2 * k + 1],
                      axes)
            start = table[k, FIRST_ROW]
            _cut_residual(table[k, CODE], axes, out[i, start : start + table[k, ROWS]])


@kernel
def cut_jacobians(rotation: np.ndarray, translation: np.ndarray, joint_jacobian: np.ndarray, table: np.ndarray,
                  support: np.ndarray, out: np.ndarray, rotation_rows: np.ndarray) -> None:
    """C of every cut of b states, out (b, n_rows, nv), and the cut joints' rotation rows (b, n_loops, nv).

    Args:
        rotation: The cut frames' world rotations, (b, 2n, 3, 3).
        translation: Their positions [m], (b, 2n, 3).
        joint_jacobian: data.J of each state, (b, 6, nv).
        table: The cut table (n, 3).
        support: Per frame, 1 on the columns of v that move its joint, (2n, nv).
        out: C.
        rotation_rows: e_A . (w_B - w_A) per unit v.
    """
    axes, work = np.empty((5, 3)), np.empty((8, 3))
    for i in range(rotation.shape[0]):
        for k in range(table.shape[0]):
            a, b = 2 * k, 2 * k + 1
            _cut_axes(rotation[i, a], translation[i, a], rotation[i, b], translation[i, b], axes)
            start = table[k, FIRST_ROW]
            _cut_jacobian(table[k, CODE], axes, joint_jacobian[i], translation[i, a], translation[i, b], support[a],
                          support[b], out[i, start : start + table[k, ROWS]], rotation_rows[i, k], work)


@kernel
def state_gammas(rotation: np.ndarray, translation: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray,
                 joint_rotation: np.ndarray, local: np.ndarray, table: np.ndarray, out: np.ndarray, axes: np.ndarray,
                 motion: np.ndarray, work: np.ndarray) -> None:
    """Gamma = dC/dt v of every cut of one state, out (n_rows,), after forwardKinematics(q, v, 0).

    Args:
        rotation: The cut frames' world rotations, (2n, 3, 3).
        translation: Their positions [m], (2n, 3).
        velocity: Spatial velocities [v, w] of the frames' joints (joint axes), (2n, 6).
        acceleration: Their spatial accelerations at a = 0, (2n, 6).
        joint_rotation: Their world rotations, (2n, 3, 3).
        local: The frames' positions in their joints' frames [m], (2n, 3).
        table: The cut table.
        out: Gamma.
        axes: Scratch, (5, 3).
        motion: Scratch, (2, 4, 3).
        work: Scratch, (6, 3).
    """
    for k in range(table.shape[0]):
        a, b = 2 * k, 2 * k + 1
        _cut_axes(rotation[a], translation[a], rotation[b], translation[b], axes)
        for side in range(2):
            f = a + side
            _frame_motion(velocity[f], acceleration[f], joint_rotation[f], local[f], motion[side], work)
        start = table[k, FIRST_ROW]
        _cut_gamma(table[k, CODE], axes, motion[0], motion[1], out[start : start + table[k, ROWS]], work)


@kernel
def cut_gammas(rotation: np.ndarray, translation: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray,
               joint_rotation: np.ndarray, local: np.ndarray, table: np.ndarray, out: np.ndarray) -> None:
    """Gamma of every cut of b states, out (b, n_rows) (:func:`state_gammas` with the states first)."""
    axes, motion, work = np.empty((5, 3)), np.empty((2, 4, 3)), np.empty((6, 3))
    for i in range(rotation.shape[0]):
        state_gammas(rotation[i], translation[i], velocity[i], acceleration[i], joint_rotation[i], local, table,
                     out[i], axes, motion, work)


@kernel
def cut_unit_wrenches(rotation: np.ndarray, translation: np.ndarray, table: np.ndarray, out: np.ndarray) -> None:
    """World force and moment on B per unit multiplier of every row and the extra moment on A, out (b, 3, n_rows, 3)."""
    axes = np.empty((5, 3))
    for i in range(rotation.shape[0]):
        for k in range(table.shape[0]):
            _cut_axes(rotation[i, 2 * k], translation[i, 2 * k], rotation[i, 2 * k + 1], translation[i, 2 * k + 1],
                      axes)
            start = table[k, FIRST_ROW]
            stop = start + table[k, ROWS]
            _cut_unit_wrench(table[k, CODE], axes, out[i, 0, start:stop], out[i, 1, start:stop], out[i, 2, start:stop])


@kernel
def cut_wrenches(rotation: np.ndarray, translation: np.ndarray, table: np.ndarray, kept: np.ndarray,
                 multipliers: np.ndarray, force: np.ndarray, moment: np.ndarray) -> None:
    """The cut joints' world force on B at r_B [N] and moment on B [N m] of b states, (b, n_loops, 3) each.

    F = sum_r lambda_r F_r and M = sum_r lambda_r M_r over the cut's kept rows r (multipliers (b, len(kept)) on the
    kept rows).
    """
    n_rows = table[table.shape[0] - 1, FIRST_ROW] + table[table.shape[0] - 1, ROWS] if table.shape[0] else 0
    full = np.zeros(n_rows)
    axes, unit = np.empty((5, 3)), np.empty((3, 5, 3))
    for i in range(rotation.shape[0]):
        for r in range(n_rows):
            full[r] = 0.0
        for r in range(len(kept)):
            full[kept[r]] = multipliers[i, r]
        for k in range(table.shape[0]):
            _cut_axes(rotation[i, 2 * k], translation[i, 2 * k], rotation[i, 2 * k + 1], translation[i, 2 * k + 1],
                      axes)
            start, rows = table[k, FIRST_ROW], table[k, ROWS]
            _cut_unit_wrench(table[k, CODE], axes, unit[0, :rows], unit[1, :rows], unit[2, :rows])
            for c in range(3):
                f = 0.0
                m = 0.0
                for r in range(rows):
                    f += full[start + r] * unit[0, r, c]
                    m += full[start + r] * unit[1, r, c]
                force[i, k, c] = f
                moment[i, k, c] = m


@kernel
def configuration_state(rotation: np.ndarray, translation: np.ndarray, joint_jacobian: np.ndarray, i: int,
                        table: np.ndarray, support: np.ndarray, kept: np.ndarray, dependent: np.ndarray,
                        jacobian_out: np.ndarray, solve_out: np.ndarray, rotation_rows: np.ndarray, full: np.ndarray,
                        block: np.ndarray, inverse: np.ndarray) -> float:
    """What the configuration of state i fixes of its loops: C (kept rows), C_D^-1 and the rotation rows.

    C_D is C's block of the kept rows on the dependent columns; its inverse is the solve of the identity (inf if
    C_D is exactly singular).

    Args:
        rotation: The cut frames' world rotations, (b, 2n, 3, 3).
        translation: Their positions [m], (b, 2n, 3).
        joint_jacobian: data.J of each state, (b, 6, nv).
        i: The state.
        table: The cut table (n, 3).
        support: Per frame, 1 on the columns of v that move its joint, (2n, nv).
        kept: The kept rows (m,).
        dependent: The dependent columns (m,).
        jacobian_out: C of the kept rows, (m, nv).
        solve_out: C_D^-1, (m, m).
        rotation_rows: Out: the cut joints' rotation rows, (1, n_loops, nv).
        full: Scratch, (1, n_rows, nv).
        block: Scratch, (m, m).
        inverse: Scratch, (m, m).

    Returns:
        max |C_D^-1| max |C_D|, an estimate of cond(C_D) (nan if C holds a nan).
    """
    nv, m = joint_jacobian.shape[2], len(kept)
    cut_jacobians(rotation[i : i + 1], translation[i : i + 1], joint_jacobian[i : i + 1], table, support, full,
                  rotation_rows)
    size = 0.0
    for r in range(m):
        for j in range(nv):
            jacobian_out[r, j] = full[0, kept[r], j]
        for c in range(m):
            block[r, c] = full[0, kept[r], dependent[c]]
            size = _max_abs(size, block[r, c])
            inverse[r, c] = 1.0 if r == c else 0.0
    if not _lu_solve(block, inverse):
        for r in range(m):
            for c in range(m):
                inverse[r, c] = np.inf
    largest = 0.0
    for r in range(m):
        for c in range(m):
            solve_out[r, c] = inverse[r, c]
            largest = _max_abs(largest, inverse[r, c])
    return largest * size


@kernel
def joint_placement(placement: np.ndarray, j: int, rotation: np.ndarray, translation: np.ndarray) -> None:
    """R and t [m] of joint j from an oMi buffer (nj, 12): the rotation column-major, then the translation."""
    for r in range(3):
        for c in range(3):
            rotation[r, c] = placement[j, 3 * c + r]
        translation[r] = placement[j, 9 + r]


@kernel
def cut_frames(placement: np.ndarray, joints: np.ndarray, rotation_local: np.ndarray, translation_local: np.ndarray,
               rotation: np.ndarray, translation: np.ndarray) -> None:
    """The cut frames' world placements of one state from its joints' (pinocchio's updateFramePlacements).

    oMf = oMi M_f: R_f = R_j R_l, r_f = R_j r_l + t_j, with (R_l, r_l) the frame's placement in its joint j.

    Args:
        placement: The state's oMi buffer, (nj, 12) (:attr:`DataViews.placement`).
        joints: The frames' joints, (2n,).
        rotation_local: The frames' rotations in their joints' frames, (2n, 3, 3).
        translation_local: Their positions there [m], (2n, 3).
        rotation: Out, (2n, 3, 3).
        translation: Out [m], (2n, 3).
    """
    for f in range(len(joints)):
        j = joints[f]
        for r in range(3):
            for c in range(3):
                rotation[f, r, c] = (placement[j, r] * rotation_local[f, 0, c] + placement[j, 3 + r]
                                     * rotation_local[f, 1, c] + placement[j, 6 + r] * rotation_local[f, 2, c])
            moved = (placement[j, r] * translation_local[f, 0] + placement[j, 3 + r] * translation_local[f, 1]
                     + placement[j, 6 + r] * translation_local[f, 2])
            translation[f, r] = moved + placement[j, 9 + r]


@kernel
def cut_frames_batch(placement: np.ndarray, rows: np.ndarray, joints: np.ndarray, rotation_local: np.ndarray,
                     translation_local: np.ndarray, rotation: np.ndarray, translation: np.ndarray) -> None:
    """:func:`cut_frames` of the states in rows: placement (b, nj, 12) into rotation (b, 2n, 3, 3), translation."""
    for k in range(len(rows)):
        i = rows[k]
        cut_frames(placement[i], joints, rotation_local, translation_local, rotation[i], translation[i])


@kernel
def world_jacobian(tree: np.ndarray, subspace: np.ndarray, placement: np.ndarray, out: np.ndarray) -> None:
    """data.J of computeJointJacobians from one state's oMi buffer: each joint's columns oMi.act(S) (world axes).

    Column k of joint i (R, p = oMi): J_ang = R S_ang, J_lin = R S_lin + p x J_ang, the velocity of the point at the
    world origin, summed as pinocchio's SE3 action sums them (:func:`jacobian_table` checks it bit for bit).

    Args:
        tree: TreeTables.tree (parent, idx_v, nv per joint).
        subspace: TreeTables.subspace, (nv, 6) [v, w] in the joints' axes.
        placement: The state's oMi buffer, (njoints, 12) (:attr:`DataViews.placement`).
        out: J, (6, nv), written.
    """
    for i in range(1, tree.shape[0]):
        r = placement[i]
        px, py, pz = r[9], r[10], r[11]
        for k in range(tree[i, 1], tree[i, 1] + tree[i, 2]):
            s = subspace[k]
            wx = r[0] * s[3] + r[3] * s[4] + r[6] * s[5]
            wy = r[1] * s[3] + r[4] * s[4] + r[7] * s[5]
            wz = r[2] * s[3] + r[5] * s[4] + r[8] * s[5]
            out[0, k] = (r[0] * s[0] + r[3] * s[1] + r[6] * s[2]) + (py * wz - pz * wy)
            out[1, k] = (r[1] * s[0] + r[4] * s[1] + r[7] * s[2]) + (pz * wx - px * wz)
            out[2, k] = (r[2] * s[0] + r[5] * s[1] + r[8] * s[2]) + (px * wy - py * wx)
            out[3, k] = wx
            out[4, k] = wy
            out[5, k] = wz


@kernel
def closure_step(placement: np.ndarray, joint_jacobian: np.ndarray, frame_joints: np.ndarray,
                 rotation_local: np.ndarray, translation_local: np.ndarray, table: np.ndarray, support: np.ndarray,
                 active: np.ndarray, rows: np.ndarray, columns: np.ndarray, q_index: np.ndarray, q_ref: np.ndarray,
                 tol: float, last: bool, iteration: int, dq: np.ndarray, q: np.ndarray, rotation: np.ndarray,
                 translation: np.ndarray, residual: np.ndarray, iterations: np.ndarray, going: np.ndarray,
                 going_jacobian: np.ndarray, going_residual: np.ndarray, tree: np.ndarray,
                 subspace: np.ndarray) -> int:
    """One Newton iteration of the closure of the active states: their residuals, then the steps of the open ones.

    For each active state i (its oMi buffer and data.J at i): the cut frames' placements into rotation[i] and
    translation[i] (:func:`cut_frames`), |Phi_rows|_max into residual[i] and the iteration into iterations[i]; if
    it is above tol (or not a number) and this is not the last iteration, the step
    dq[i, columns] -= C_rows,columns^-1 Phi_rows, and i goes on. With q_index (the columns' entries of q, whose
    integration is q = q_ref + dq: 1-DOF joints), q[i] follows the step here, so that the next placement pass needs
    no pin.integrate. A state whose C is exactly singular stops where it is. If C_rows,columns is not square (the
    assembly's closure on every row), the open states' C_rows,columns and Phi_rows go into going_jacobian and
    going_residual instead, for the minimum-norm least-squares step (:func:`_least_squares_steps`).

    Args:
        placement: The oMi buffer of each state, (b, nj, 12).
        joint_jacobian: data.J of each state, (b, 6, nv).
        frame_joints: The cut frames' joints, (2n,).
        rotation_local: The cut frames' rotations in their joints' frames, (2n, 3, 3).
        translation_local: Their positions there [m], (2n, 3).
        table: The cut table (n, 3).
        support: Per frame, 1 on the columns of v that move its joint, (2n, nv).
        active: The states of this iteration.
        rows: The equations.
        columns: The unknowns (entries of dq).
        q_index: The columns' entries of q (as many as columns), or none (q is integrated in Python).
        q_ref: The reference configuration (nq,).
        tol: Residual tolerance [m] or [rad].
        last: No steps (the iteration limit).
        iteration: This iteration's number.
        dq: Increments (b, nv), stepped in place.
        q: Configurations (b, nq), stepped in place at q_index.
        rotation: Out: the cut frames' world rotations, (b, 2n, 3, 3).
        translation: Out: their positions [m], (b, 2n, 3).
        residual: (b,).
        iterations: (b,).
        going: Out: the states that go on, in order (its first entries).
        going_jacobian: Out, if not square: their C_rows,columns, (b, m, n).
        going_residual: Out, if not square: their Phi_rows, (b, m).
        tree: TreeTables.tree, or (0, 3): joint_jacobian holds data.J of each state already.
        subspace: TreeTables.subspace: with tree, each active state's data.J is made here from its oMi buffer
            (:func:`world_jacobian`; the placement pass ran forwardKinematics only).

    Returns:
        How many states go on.
    """
    nv, n_loops = joint_jacobian.shape[2], table.shape[0]
    n_rows = table[n_loops - 1, FIRST_ROW] + table[n_loops - 1, ROWS] if n_loops else 0
    m, n = len(rows), len(columns)
    phi_full, full = np.empty((1, n_rows)), np.empty((1, n_rows, nv))
    rotation_rows = np.empty((1, n_loops, nv))
    phi, sub = np.empty((m, 1)), np.empty((m, n))
    square = m == n
    count = 0
    jacobians = tree.shape[0] > 0
    for a in range(len(active)):
        i = active[a]
        if jacobians:
            world_jacobian(tree, subspace, placement[i], joint_jacobian[i])
        cut_frames(placement[i], frame_joints, rotation_local, translation_local, rotation[i], translation[i])
        cut_residuals(rotation[i : i + 1], translation[i : i + 1], table, phi_full)
        size = 0.0
        for r in range(m):
            phi[r, 0] = phi_full[0, rows[r]]
            size = _max_abs(size, phi[r, 0])
        residual[i] = size
        iterations[i] = iteration
        if size <= tol or last:
            continue
        cut_jacobians(rotation[i : i + 1], translation[i : i + 1], joint_jacobian[i : i + 1], table, support, full,
                      rotation_rows)
        for r in range(m):
            for c in range(n):
                sub[r, c] = full[0, rows[r], columns[c]]
        if not square:
            for r in range(m):
                going_residual[count, r] = phi[r, 0]
                for c in range(n):
                    going_jacobian[count, r, c] = sub[r, c]
        elif _lu_solve(sub, phi):
            for c in range(n):
                dq[i, columns[c]] -= phi[c, 0]
            for c in range(len(q_index)):
                q[i, q_index[c]] = q_ref[q_index[c]] + dq[i, columns[c]]
        else:
            continue
        going[count] = i
        count += 1
    return count


# ------------------------------------------------------------------------------------------------ the loops
class Loops:
    """All loop closures of a model: residuals, Jacobians, gamma, and the cut-joint wrenches.

    Every method reads the frame placements of a Data through its :class:`DataViews` (after forwardKinematics and
    updateFramePlacements), the frame Jacobians from data.J after computeJointJacobians, and gamma from the joints'
    velocities and accelerations after forwardKinematics(q, v, 0). The kernels of this module evaluate them, from
    the table of the cuts (type code, first row, rows), the frames' supports and their local positions.
    """

    def __init__(self, model: pin.Model, frames: Sequence[CutFrames]) -> None:
        """Set up the closures on a model whose cut frames were added already.

        Args:
            model: The system's pinocchio model (with the cut frames).
            frames: One entry per loop.
        """
        self.model = model
        self.nq, self.nv, self.njoints = model.nq, model.nv, model.njoints
        self.loops = tuple(frames)
        self.cuts = tuple(CUT_TYPES[f.spec.type]() for f in self.loops)
        self.names = tuple(f.spec.name for f in self.loops)
        self.offsets = np.cumsum([0] + [cut.rows for cut in self.cuts]).astype(np.int64)
        self.n_rows = int(self.offsets[-1])
        self.kept = np.arange(self.n_rows, dtype=np.int64)  # independent rows (set by select_rows)
        n = len(self.loops)
        self.table = np.array([[CUT_CODES[cut.kind], self.offsets[k], cut.rows] for k, cut in enumerate(self.cuts)],
                              dtype=np.int64).reshape(n, 3)
        self._frame_ids = np.array([[f.frame_a, f.frame_b] for f in self.loops], dtype=np.int64).reshape(-1)
        self._joints = np.array([[f.joint_a, f.joint_b] for f in self.loops], dtype=np.int64).reshape(-1)
        self.local = np.array([[f.local_a, f.local_b] for f in self.loops], dtype=float).reshape(-1, 3)
        # the columns of v that move each frame (its joint's support): a frame's Jacobian is data.J on them
        self.support = np.zeros((2 * n, model.nv), dtype=np.int64)
        for k, joint in enumerate(self._joints):
            for j in model.supports[int(joint)][1:]:
                ref = model.joints[j]
                self.support[k, ref.idx_v : ref.idx_v + ref.nv] = 1
        # the cuts by type, for the assembly checks: (the type, its loops, the frames of its loops)
        self._groups = []
        for kind in dict.fromkeys(cut.kind for cut in self.cuts):
            index = np.array([k for k, cut in enumerate(self.cuts) if cut.kind == kind], dtype=int)
            frames_of = np.stack([2 * index, 2 * index + 1], axis=1).reshape(-1)
            self._groups.append((self.cuts[int(index[0])], index, frames_of))
        # the cut frames' placements in their joints' frames (oMf = oMi M_f, :func:`cut_frames`)
        placements = [model.frames[int(f)].placement for f in self._frame_ids]
        self.frame_rotation_local = np.array([p.rotation for p in placements], dtype=float).reshape(-1, 3, 3)
        self.frame_translation_local = np.array([p.translation for p in placements], dtype=float).reshape(-1, 3)
        # per column of v, its entry of q if integrate(q, v) = q + v there (1-DOF joints), else -1
        self._q_of_v = np.full(model.nv, -1, dtype=np.int64)
        for joint in model.joints[1:]:
            if joint.nq == 1 and joint.nv == 1:
                self._q_of_v[joint.idx_v] = joint.idx_q
        self._additive: dict[bytes, np.ndarray] = {}  # columns -> their entries of q (additive_q)
        self._index: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # b -> the closure's states and scratch

    def __len__(self) -> int:
        return len(self.loops)

    @staticmethod
    def add_frames(
        model: pin.Model, crane_links: dict[str, tuple[int, pin.SE3]], specs: Sequence[LoopSpec]
    ) -> list[CutFrames]:
        """Add the two cut frames of every loop to the model.

        Args:
            model: The system's model (modified: frames are appended).
            crane_links: Link name -> (joint index, placement of the link in the joint frame).
            specs: The loop tags.

        Returns:
            The frames of each loop.
        """
        out = []
        for spec in specs:
            ids, joints, locals_ = [], [], []
            rotation = axis_frame(spec.axis if spec.axis is not None else (0.0, 0.0, 1.0))
            for side, link, xyz in (("a", spec.link_a, spec.xyz_a), ("b", spec.link_b, spec.xyz_b)):
                joint, placement = crane_links[link]
                # z axis = the loop axis, given in link_a's frame (and, for a revolute cut, in link_b's too)
                local = placement * pin.SE3(rotation, np.asarray(xyz, dtype=float))
                frame = pin.Frame(f"loop:{spec.name}:{side}", joint, local, pin.FrameType.OP_FRAME)
                ids.append(model.addFrame(frame, False))
                joints.append(joint)
                locals_.append(np.array(local.translation))
            out.append(CutFrames(spec, ids[0], ids[1], joints[0], joints[1], locals_[0], locals_[1]))
        return out

    # ------------------------------------------------------------------------------------------- geometry
    # The batched methods take the cut frames' placements of b states, (b, 2n, 3, 3) and (b, 2n, 3) with A and B
    # of each loop in turn, and return arrays with the states first. The single-state methods read a Data.
    @staticmethod
    def geometry_batch(frame_rotation: np.ndarray, frame_translation: np.ndarray) -> CutGeometry:
        """The cuts' geometry of b states: their frames' placements (b, 2n, 3, 3) and (b, 2n, 3), C-contiguous."""
        return CutGeometry(np.ascontiguousarray(frame_rotation), np.ascontiguousarray(frame_translation))

    def residual_batch(self, geometries: CutGeometry) -> np.ndarray:
        """All closure equations Phi of b states, shape (b, n_rows)."""
        out = np.empty((len(geometries.rotation), self.n_rows))
        cut_residuals(geometries.rotation, geometries.translation, self.table, out)
        return out

    def jacobians_batch(self, geometries: CutGeometry, joint_jacobian: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """C of b states ((b, n_rows, nv)) and the cut joints' rotation rows e_A . (w_B - w_A) ((b, n_loops, nv)).

        The frames' world-aligned Jacobians from data.J (joint_jacobian, (b, 6, nv): world axes, the velocity of
        the point at the origin): J_lin = J_O,lin + J_ang x r_frame.
        """
        b, nv = len(geometries.rotation), self.nv
        out, rotation = np.empty((b, self.n_rows, nv)), np.empty((b, len(self.loops), nv))
        cut_jacobians(geometries.rotation, geometries.translation, np.ascontiguousarray(joint_jacobian), self.table,
                      self.support, out, rotation)
        return out, rotation

    def gamma_batch(self, geometries: CutGeometry, velocity: np.ndarray, acceleration: np.ndarray,
                    rotation: np.ndarray) -> np.ndarray:
        """Gamma = dC/dt v of b states, shape (b, n_rows), from the frames' joints after forwardKinematics(q, v, 0).

        Args:
            geometries: The cuts' geometry of the b states.
            velocity: Spatial velocities [v, w] of the frames' joints (:attr:`frame_joints`), (b, 2n, 6).
            acceleration: Their spatial accelerations at a = 0, (b, 2n, 6).
            rotation: Their world rotations, (b, 2n, 3, 3).
        """
        out = np.empty((len(velocity), self.n_rows))
        cut_gammas(geometries.rotation, geometries.translation, velocity, acceleration, rotation, self.local,
                   self.table, out)
        return out

    def unit_wrenches_batch(self, geometries: CutGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World force and moment on B per unit multiplier of every row, and the extra moment on A, (b, n_rows, 3)."""
        out = np.empty((len(geometries.rotation), 3, self.n_rows, 3))
        cut_unit_wrenches(geometries.rotation, geometries.translation, self.table, out)
        return out[:, 0], out[:, 1], out[:, 2]

    def wrenches_batch(self, geometries: CutGeometry, multipliers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World force on B at r_B [N] and moment on B [N m] of every loop of b states, each (b, n_loops, 3).

        Args:
            geometries: The cuts' geometry of the b states.
            multipliers: lambda on the kept rows, shape (b, len(kept)). A takes the opposite (plus, for planar
                rows, the moment (n x d) lambda of the rotating normals, which vanishes at closure).
        """
        b, n = len(geometries.rotation), len(self.loops)
        force, moment = np.empty((b, n, 3)), np.empty((b, n, 3))
        cut_wrenches(geometries.rotation, geometries.translation, self.table, self.kept,
                     np.ascontiguousarray(multipliers, dtype=float), force, moment)
        return force, moment

    def empty_placements(self, b: int) -> Placements:
        """Placements arrays for b states (:meth:`Placements.empty` of this model)."""
        n, nj = 2 * len(self.loops), self.njoints
        return Placements(np.empty((b, n, 3, 3)), np.empty((b, n, 3)), np.empty((b, 6, self.nv)), np.empty((b, nj, 12)))

    def closure_arrays(self, b: int) -> ClosureArrays:
        """The outputs of :func:`solve_closure_batch` for b states (new arrays)."""
        return ClosureArrays(np.empty((b, self.nq)), np.empty(b), np.empty(b, dtype=np.int64), self.empty_placements(b))

    def additive_q(self, columns: np.ndarray) -> np.ndarray:
        """The entries of q of the given columns of v if integrate(q_ref, dq) = q_ref + dq on all of them, else none.

        Then the closure's Newton steps move q directly (:func:`closure_step`): a 1-DOF joint's integration is the
        sum, so the result is the same.
        """
        key = columns.tobytes()
        index = self._additive.get(key)
        if index is None:
            found = self._q_of_v[columns]
            index = self._additive[key] = found if np.all(found >= 0) else np.zeros(0, dtype=np.int64)
        return index

    def batch_index(self, b: int) -> tuple[np.ndarray, np.ndarray]:
        """The states 0..b-1 (not to be written) and a scratch index of b entries (the closure's going states)."""
        index = self._index.get(b)
        if index is None:
            if len(self._index) > 8:
                self._index.clear()
            index = self._index[b] = (np.arange(b, dtype=np.int64), np.empty(b, dtype=np.int64))
        return index

    @property
    def frame_joints(self) -> np.ndarray:
        """The joints of the cut frames, A and B of each loop in turn, shape (2n,)."""
        return self._joints

    @property
    def frame_ids(self) -> np.ndarray:
        """The cut frames, A and B of each loop in turn, shape (2n,)."""
        return self._frame_ids

    def geometries(self, views: DataViews) -> CutGeometry:
        """The world geometry of every cut of the state in a Data (the loops first), from its frame placements."""
        ids = self._frame_ids
        return self.geometry_batch(views.frame_rotation[ids][None], views.frame_translation[ids][None])

    def residual(self, views: DataViews, geometries: CutGeometry | None = None) -> np.ndarray:
        """All closure equations Phi of the state in a Data, shape (n_rows,)."""
        return self.residual_batch(self.geometries(views) if geometries is None else geometries)[0]

    def position_error(self, views: DataViews) -> np.ndarray:
        """|r_B - r_A| of every loop [m], shape (n_loops,) (the closure error reported as loops/<name>/residual)."""
        d = self.geometries(views).d
        return np.sqrt((d * d).sum(axis=-1))

    def jacobians(self, data: pin.Data, geometries: CutGeometry) -> tuple[np.ndarray, np.ndarray]:
        """C ((n_rows, nv)) and the rotation rows ((n_loops, nv)) after computeJointJacobians, updateFramePlacements."""
        jac, rotation = self.jacobians_batch(geometries, data.J[None])
        return jac[0], rotation[0]

    def gamma(self, views: DataViews, geometries: CutGeometry) -> np.ndarray:
        """Gamma (all rows) after forwardKinematics(q, v, 0) and updateFramePlacements, shape (n_rows,)."""
        joints = self._joints
        return self.gamma_batch(geometries, views.v[joints][None], views.a[joints][None],
                                views.rotation[joints][None])[0]

    def assembly_errors(self, views: DataViews) -> list[tuple[float, str]]:
        """Per loop: the largest violation of what its type constrains and its direction (after the assembly)."""
        geometries = self.geometries(views)
        phi = self.residual_batch(geometries)[0]
        out: list[tuple[float, str]] = [(0.0, "")] * len(self.loops)
        for cut, index, frames_of in self._groups:
            part = CutGeometry(geometries.rotation[:, frames_of], geometries.translation[:, frames_of])
            rows = np.array([phi[self.offsets[k] : self.offsets[k + 1]] for k in index])
            for k, error in zip(index, cut.assembly_error(part, rows), strict=True):
                out[int(k)] = error
        return out

    # ------------------------------------------------------------------------------------------- partition
    def select_rows(self, jacobian: np.ndarray, columns: np.ndarray) -> None:
        """Keep the rows of C that are independent on the given columns (rank-revealing QR of C^T).

        Args:
            jacobian: C at the assembled configuration, shape (n_rows, nv).
            columns: Coordinates that may move (free and dependent ones).
        """
        sub = jacobian[:, columns]
        if sub.size == 0:
            self.kept = np.arange(0, dtype=np.int64)
            return
        _, r, perm = scipy.linalg.qr(sub.T, pivoting=True, mode="economic")
        diag = np.abs(np.diag(r))
        rank = int(np.sum(diag > RANK_TOL * max(diag[0], 1e-300)))
        self.kept = np.sort(perm[:rank]).astype(np.int64)

    def dependent_columns(self, jacobian: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """Coordinates the kept rows fix: QR with column pivoting of C_kept on the candidate columns.

        Raises:
            SolverError: If the loops cannot fix as many coordinates as they have independent rows.
        """
        sub = jacobian[np.ix_(self.kept, candidates)]
        _, r, perm = scipy.linalg.qr(sub, pivoting=True, mode="economic")
        diag = np.abs(np.diag(r))
        n = len(self.kept)
        if len(diag) < n or diag[n - 1] <= RANK_TOL * max(diag[0], 1e-300):
            raise SolverError(
                f"loops {', '.join(self.names)}: the closure equations do not determine {n} of the joint coordinates "
                "(a loop through prescribed joints only, or a singular configuration)"
            )
        return np.sort(candidates[perm[:n]]).astype(np.int64)


class Placements(NamedTuple):
    """What one placement pass (computeJointJacobians, the cut frames from oMi) leaves, for b states.

    Attributes:
        frame_rotation: The cut frames' world rotations, (b, 2n, 3, 3).
        frame_translation: Their world positions [m], (b, 2n, 3).
        jacobian: data.J, the joints' Jacobians in world axes, (b, 6, nv).
        placement: The oMi buffer of every joint (:attr:`DataViews.placement`), (b, njoints, 12).
    """

    frame_rotation: np.ndarray
    frame_translation: np.ndarray
    jacobian: np.ndarray
    placement: np.ndarray

    @staticmethod
    def empty(b: int, n_frames: int, model: pin.Model) -> Placements:
        """Arrays for b states."""
        return Placements(np.empty((b, n_frames, 3, 3)), np.empty((b, n_frames, 3)), np.empty((b, 6, model.nv)),
                          np.empty((b, model.njoints, 12)))


class ClosureArrays(NamedTuple):
    """The outputs of :func:`solve_closure_batch` for b states (a caller's scratch, or new arrays).

    Attributes:
        q: The closed configurations, (b, nq).
        residual: max |Phi| of the rows, (b,).
        iterations: Newton iterations, (b,).
        placements: The placement passes of the returned q.
    """

    q: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    placements: Placements


def placement_pass(model: pin.Model, data: pin.Data, views: DataViews, loops: Loops, q: np.ndarray,
                   out: Placements, rows: np.ndarray) -> None:
    """Per state: computeJointJacobians(q), then the cut frames from oMi (one kernel); the results into out at rows.

    Args:
        model: The model.
        data: Scratch data (holds the last state's kinematics on return; its frame placements are not updated).
        views: Views of data.
        loops: The closures (their frames).
        q: Configurations, (len(rows), nq).
        out: Where to write.
        rows: Indices into out.
    """
    jacobian, placement = data.J, views.placement
    for k, i in enumerate(rows.tolist()):
        pin.computeJointJacobians(model, data, q[k])
        out.placement[i] = placement
        out.jacobian[i] = jacobian
    cut_frames_batch(out.placement, np.asarray(rows, dtype=np.int64), loops.frame_joints, loops.frame_rotation_local,
                     loops.frame_translation_local, out.frame_rotation, out.frame_translation)


def solve_closure_batch(
    model: pin.Model,
    data: pin.Data,
    views: DataViews,
    loops: Loops,
    q_ref: np.ndarray,
    dq: np.ndarray,
    columns: np.ndarray,
    *,
    rows: np.ndarray | None = None,
    max_iter: int = 30,
    tol: float = CLOSURE_TOL,
    out: ClosureArrays | None = None,
    integrated: bool = False,
    tables: tuple[np.ndarray, np.ndarray] | None = None,
) -> ClosureArrays:
    """Newton's method on Phi(integrate(q_ref, dq)) = 0 for the entries dq[:, columns] of b states at once.

    Each iteration makes one placement pass per state that has not closed (computeJointJacobians, and a copy of
    oMi and data.J out of the views; with tables forwardKinematics and a copy of oMi), then one kernel takes data.J
    (with tables), the cut frames, the residuals and the steps of all of them (:func:`closure_step`; a
    least-squares step if the system is not square). A state whose Jacobian is singular stops where it is.

    Args:
        model: The model.
        data: Scratch data.
        views: Views of data.
        loops: The closures.
        q_ref: Reference configuration.
        dq: Increments, (b, nv), C-contiguous (modified in place on the given columns).
        columns: The unknowns (1-DOF joint coordinates).
        rows: The equations (default: the kept rows).
        max_iter: Iteration limit.
        tol: Residual tolerance [m] or [rad].
        out: Where to write (default: new arrays, :meth:`Loops.closure_arrays`).
        integrated: out's q already holds integrate(q_ref, dq) of the states (one kernel for the batch,
            :func:`~crane_pin.dynamics.rigid_body.open_configurations`): the first pass takes it (requires out).
        tables: (tree, subspace) of TreeTables when :func:`jacobian_table` found that :func:`world_jacobian`
            reproduces data.J bit for bit: each placement pass is then forwardKinematics(q) and a copy of oMi, and
            closure_step makes data.J from it (no Jacobian pass, no copy of data.J). Default: computeJointJacobians.

    Returns:
        q (b, nq); max |Phi| of the rows (b,) (above tol: not closed); iterations (b,); the placements of the
        returned q.
    """
    rows = loops.kept if rows is None else np.asarray(rows, dtype=np.int64)
    columns = np.asarray(columns, dtype=np.int64)
    b = len(dq)
    arrays = loops.closure_arrays(b) if out is None else out
    q, residual, iterations, placements = arrays
    active, going = loops.batch_index(b)
    square = len(rows) == len(columns)
    q_index = loops.additive_q(columns) if square else _NO_INDEX
    additive = len(q_index) == len(columns)
    going_jacobian, going_residual = (_NONE_3D, _NONE_2D) if square else (
        np.empty((b, len(rows), len(columns))), np.empty((b, len(rows))))
    jacobian, placement = data.J, views.placement
    frame_joints, rotation_local, translation_local = (loops.frame_joints, loops.frame_rotation_local,
                                                       loops.frame_translation_local)
    table, support = loops.table, loops.support
    tree, subspace = _NO_TABLES if tables is None else tables
    states: range | list[int] = range(b)
    for iteration in range(max_iter + 1):
        integrate = (iteration == 0 and not integrated) or (iteration > 0 and not additive)
        for i in states:
            if integrate:
                q[i] = pin.integrate(model, q_ref, dq[i])
            if tables is None:
                pin.computeJointJacobians(model, data, q[i])
                placements.jacobian[i] = jacobian
            else:
                pin.forwardKinematics(model, data, q[i])
            placements.placement[i] = placement
        count = closure_step(placements.placement, placements.jacobian, frame_joints, rotation_local,
                             translation_local, table, support, active, rows, columns, q_index, q_ref, tol,
                             iteration == max_iter, iteration, dq, q, placements.frame_rotation,
                             placements.frame_translation, residual, iterations, going, going_jacobian,
                             going_residual, tree, subspace)
        if count == 0:
            break
        active = going[:count].copy()
        states = active.tolist()
        if not square:
            dq[active[:, None], columns[None, :]] -= _least_squares_steps(going_jacobian[:count],
                                                                          going_residual[:count])
    return arrays


def jacobian_table(model: pin.Model, data: pin.Data, views: DataViews, tree: np.ndarray, subspace: np.ndarray,
                   configurations: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
    """(tree, subspace) for :func:`solve_closure_batch` if :func:`world_jacobian` reproduces pinocchio bit for bit.

    At each configuration: forwardKinematics leaves the oMi of computeJointJacobians, and the kernel's J from them
    equals data.J exactly (so that the closure, C and T are those of the Jacobian pass); else None.
    """
    jacobian = np.empty((6, model.nv))
    for q in configurations:
        pin.computeJointJacobians(model, data, q)
        placement, expected = views.placement.copy(), np.array(data.J)
        pin.forwardKinematics(model, data, q)
        if not np.array_equal(views.placement, placement):
            return None
        world_jacobian(tree, subspace, placement, jacobian)
        if not np.array_equal(jacobian, expected):
            return None
    return tree, subspace


def _least_squares_steps(jacobian: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """The minimum-norm least-squares Newton steps pinv(C) Phi of a stack, (g, n).

    numpy's pinv (an SVD) in Python: only the assembly's closure on every row takes it, once per build, and numba's
    pinv would add seconds to the first compilation of every install.
    """
    return (np.linalg.pinv(jacobian) @ residual[..., None])[..., 0]


def solve_closure(
    model: pin.Model,
    data: pin.Data,
    views: DataViews,
    loops: Loops,
    q_ref: np.ndarray,
    dq: np.ndarray,
    columns: np.ndarray,
    *,
    rows: np.ndarray | None = None,
    max_iter: int = 30,
    tol: float = CLOSURE_TOL,
) -> tuple[np.ndarray, float, int]:
    """Newton's method on Phi(integrate(q_ref, dq)) = 0 for the entries dq[columns] of one state.

    :func:`solve_closure_batch` for one state. On return, data holds the joint Jacobians and the frame placements
    of the returned q.

    Args:
        model: The model.
        data: Scratch data.
        views: Views of data.
        loops: The closures.
        q_ref: Reference configuration.
        dq: Increments, (nv,) (modified in place on the given columns).
        columns: The unknowns (1-DOF joint coordinates).
        rows: The equations (default: the kept rows).
        max_iter: Iteration limit.
        tol: Residual tolerance [m] or [rad].

    Returns:
        (q, max |Phi| of the rows, iterations); a residual above tol means it did not close (the iteration limit,
        or a singular closure Jacobian).
    """
    batch = np.array(dq, dtype=float)[None]
    q, residual, iterations, _ = solve_closure_batch(model, data, views, loops, q_ref, batch, columns, rows=rows,
                                                     max_iter=max_iter, tol=tol)
    pin.updateFramePlacements(model, data)  # (data is at the returned q: the last pass checked it)
    dq[:] = batch[0]
    return q[0], float(residual[0]), int(iterations[0])
