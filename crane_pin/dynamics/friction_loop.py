"""The friction-reaction loop: normal forces from the joint reactions, which depend on the friction.

The friction torque of element k is affine in its normal force, tau_k = -r_k (c_k N_k + sigma2 v_c,k) with
c = sigma0 z + sigma1 dz/dt, and the reactions are affine in the torques and accelerations. So:

- forward dynamics: only the friction of elements that move the free coordinates changes the accelerations (a
  prescribed joint's friction is taken by its drive); the accelerations are affine in the normal forces N_f of those
  elements, a = a_0 + D N_f, and so are all reactions (cut-joint reactions included), R = R_0 + B N_f;
- inverse dynamics (a known): the reactions depend on the friction only through the cut-joint reactions, R = R_0 +
  B N with every element active when there are loops, and not at all without loops.

1 + n_f reaction evaluations give R_0 and B exactly. The normal-force split is linear up to its norms, U = G(q) R
(:func:`~.elements.friction.projection_state`), so the fixed point N = Psi(U_0 + G B N_f) runs on these small arrays
from the frictionless start N_f = 0 (deterministic: f(t, x) stays pure) until max |N_k+1 - N_k| <= tol (max |N_k| +
1 N) (one state: tol (max |N_0| + 1 N), the frictionless normal forces N_0 setting the scale), with Newton's method
(analytic Jacobian) for the states where plain iteration does not contract. A state of a batch that has converged is
not iterated further. A trial state without a fixed point (an implicit solver's, far off the bristles' physical
range) gets a deterministic, finite answer: the normal forces of the frictionless reactions.

An evaluation runs a handful of kernels over the batch: :func:`forward_trials` (the bristles, the columns a_0, D
solved with the reduced mass matrix's factor, the trials' accelerations) or :func:`inverse_trials`, with loops
:func:`loop_trials` (the trials' multipliers, cut-joint wrenches and reactions), then the trials' reactions (in the
forward evaluation the exact increments of its bias rnea, reaction_increments.py inside stages.forward_stage; in
the inverse dynamics RigidBody.trial_reactions), then :func:`friction_solve` (the fixed point, the friction and the
free accelerations).
The forward evaluation calls them inside its stage kernels (stages.py). What they write goes into one float64 array
per batch size, carved into its fields by :func:`buffer_fields` (the same views for the kernels and for the record).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from .cuts.reactions import loop_wrench_state, multipliers_state
from .derivative import residual_state
from .elements.friction import (
    Bristles,
    bristle_state,
    friction_state,
    projection_state,
    projection_varies,
    split_derivative_state,
    split_state,
    unit_torque_value,
    viscous_torque_value,
)
from .jit import kernel
from .linalg import lu_solve_inplace
from .solve import cholesky_solve_state
from .state import EvaluationStats

if TYPE_CHECKING:
    from .assembly import Assembly
    from .rigid_body import RigidBody
    from .solve import ReducedSolve
    from .workspace import Evaluation

__all__ = ["FrictionLoop", "buffer_fields", "forward_trials", "inverse_trials", "loop_trials", "friction_solve"]

ITERATE, LAGGED = 0, 1  # friction_solve's modes: the fixed point on the trials' reactions, or N from the states
# The entries of a buffer's layout array (int64): its sizes, and where z and the lagged normal forces are in x
_B, _N, _NV, _N_FREE, _N_ACTIVE, _COUNT, _N_WRENCH, _N_CUT, _Z_START, _NORMAL_START = range(10)


# ------------------------------------------------------------------------------------------------ buffers
@kernel
def buffer_size(layout: np.ndarray) -> int:
    """Number of float64 entries of a buffer with this layout (the fields of :func:`buffer_fields`)."""
    b, n, nv, n_free = layout[_B], layout[_N], layout[_NV], layout[_N_FREE]
    n_active, count, n_wrench, n_cut = layout[_N_ACTIVE], layout[_COUNT], layout[_N_WRENCH], layout[_N_CUT]
    return (4 * b * n + b * n_free * (1 + n_active) + b * count * nv + b * count * n_wrench * 6 + b * count * nv
            + b * count * n_cut * 6 + 3 * b * n + b * nv + b * n_free + 4)


@kernel
def buffer_fields(flat: np.ndarray, layout: np.ndarray) -> tuple[np.ndarray, ...]:
    """The fields of a buffer, C-contiguous views of flat (b states, T = count trials each).

    Returns:
        bristles (4, b, n): v_c [m/s], dz/dt [m/s], sigma1(v_c) [s/m], c [-];
        solution (b, nF, 1 + n_active): [a_0, D];
        trial_a (b T, nv): the trials' accelerations;
        trial_wrench (b T, nW, 6): their element (and cut-joint) wrenches;
        trial_tau (b, T, nv): their joint forces (loops);
        cut_reactions (b, T, n_cut, 6): their cut-joint reactions (loops);
        out (3, b, n): N [N], tau_f [N m] or [N], F [N];
        friction_tau (b, nv): g^T tau_f;
        a_free (b, nF): the free accelerations;
        counts (4,): the fixed point's counts (:func:`friction_solve`).
    """
    b, n, nv, n_free = layout[_B], layout[_N], layout[_NV], layout[_N_FREE]
    n_active, count, n_wrench, n_cut = layout[_N_ACTIVE], layout[_COUNT], layout[_N_WRENCH], layout[_N_CUT]
    at, size = 0, 4 * b * n
    bristles = flat[at : at + size].reshape((4, b, n))
    at, size = at + size, b * n_free * (1 + n_active)
    solution = flat[at : at + size].reshape((b, n_free, 1 + n_active))
    at, size = at + size, b * count * nv
    trial_a = flat[at : at + size].reshape((b * count, nv))
    at, size = at + size, b * count * n_wrench * 6
    trial_wrench = flat[at : at + size].reshape((b * count, n_wrench, 6))
    at, size = at + size, b * count * nv
    trial_tau = flat[at : at + size].reshape((b, count, nv))
    at, size = at + size, b * count * n_cut * 6
    cut_reactions = flat[at : at + size].reshape((b, count, n_cut, 6))
    at, size = at + size, 3 * b * n
    out = flat[at : at + size].reshape((3, b, n))
    at, size = at + size, b * nv
    friction_tau = flat[at : at + size].reshape((b, nv))
    at, size = at + size, b * n_free
    a_free = flat[at : at + size].reshape((b, n_free))
    at = at + size
    counts = flat[at : at + 4]
    return bristles, solution, trial_a, trial_wrench, trial_tau, cut_reactions, out, friction_tau, a_free, counts


# ------------------------------------------------------------------------------------------------ trials
@kernel
def _copy(source: np.ndarray, target: np.ndarray) -> None:
    """Copy a 1-D array into target, element by element.

    (An array assignment would compile numba's string formatting for its error message: seconds of a cold start.)
    """
    for i in range(len(source)):
        target[i] = source[i]


@kernel
def _copy_rows(source: np.ndarray, target: np.ndarray) -> None:
    """Copy a 2-D array into target, element by element."""
    for i in range(source.shape[0]):
        for j in range(source.shape[1]):
            target[i, j] = source[i, j]


@kernel
def _contact_rates(params: np.ndarray, rows: np.ndarray, v: np.ndarray, z: np.ndarray, qdot: np.ndarray,
                   bristles: np.ndarray, s: int) -> None:
    """dq/dt = g v of the friction elements of state s, and their bristle kinematics into bristles[:, s]."""
    qdot[:] = 0.0
    for j in range(rows.shape[1]):
        vj = v[j]
        for k in range(rows.shape[0]):
            qdot[k] += rows[k, j] * vj
    bristle_state(params, qdot, z, bristles[0, s], bristles[1, s], bristles[2, s], bristles[3, s])


@kernel
def _base_torques(params: np.ndarray, rows: np.ndarray, joint_tau: np.ndarray, contact_velocity: np.ndarray,
                  base: np.ndarray, tau_base: np.ndarray) -> None:
    """The friction at N = 0, base = -r sigma2 v_c (n,), and the joint forces with it, tau + g^T base (nv,)."""
    tau_base[:] = 0.0
    for k in range(rows.shape[0]):
        base[k] = viscous_torque_value(params, k, contact_velocity[k])
        for j in range(rows.shape[1]):
            tau_base[j] += base[k] * rows[k, j]
    for j in range(rows.shape[1]):
        tau_base[j] = joint_tau[j] + tau_base[j]


@kernel
def forward_trials(params: np.ndarray, index: np.ndarray, layout: np.ndarray, states: np.ndarray, rows: np.ndarray,
                   v: np.ndarray, transfer: np.ndarray, rhs_free: np.ndarray, factor: np.ndarray, a_known: np.ndarray,
                   wrench: np.ndarray, joint_tau: np.ndarray, trials: bool, loops: bool, flat: np.ndarray) -> None:
    """The bristles, the free accelerations affine in the moving elements' normal forces, and the trials.

        a_F = a_0 + D N_m:  M_F [a_0, D] = [T^T (tau - b) + T^T g_m^T tau_f(0),  T^T g_m^T diag(d tau_f/dN)]
        trial 0: a = a_known + T a_0;  trial 1 + j: a = a_known + T (a_0 + D e_j)

    with g_m the velocity rows of the moving elements, tau_f(0) = -r sigma2 v_c and d tau_f/dN = -r c. Without loops
    every trial has its state's element wrenches; with loops its joint forces tau + g^T tau_f(0) (+ g_j^T d tau_f/dN
    for trial 1 + j), from which :func:`loop_trials` makes its multipliers.

    Args:
        params: JointFriction.params.
        index: The friction loop's index array (:func:`friction_solve`), its active elements the moving ones.
        layout: The buffer's layout (sizes, where z starts in x).
        states: x, (b, layout.size).
        rows: The friction elements' velocity rows g, (b, n, nv).
        v: Velocities, (b, nv).
        transfer: T, (b, nv, nF).
        rhs_free: T^T (tau - bias), (b, nF).
        factor: The Cholesky factors of T^T M T, (b, nF, nF).
        a_known: The known accelerations, (b, nv).
        wrench: The element wrenches, (b, nW, 6).
        joint_tau: The drives' joint forces, (b, nv).
        trials: Make the trials (False: the lagged loop's evaluation).
        loops: Whether there are loops.
        flat: The buffer: bristles, solution, trial_a, trial_wrench (without loops), trial_tau (with loops) written.
    """
    bristles, solution, trial_a, trial_wrench, trial_tau = buffer_fields(flat, layout)[:5]
    n, nm, z_start = params.shape[0], layout[_N_ACTIVE], layout[_Z_START]
    moving = index[2 * n : 2 * n + nm]
    nv, n_free = v.shape[1], rhs_free.shape[1]
    count = 1 + nm
    qdot, base, tau_base = np.empty(n), np.empty(n), np.empty(nv)
    unit, g_t, free = np.empty(nm), np.empty((n_free, nm)), np.empty(n_free)
    for s in range(states.shape[0]):
        _contact_rates(params, rows[s], v[s], states[s, z_start : z_start + n], qdot, bristles, s)
        _base_torques(params, rows[s], joint_tau[s], bristles[0, s], base, tau_base)
        g_t[:, :] = 0.0
        for j in range(nm):
            m = moving[j]
            unit[j] = unit_torque_value(params, m, bristles[3, s, m])
            for i in range(nv):
                r = rows[s, m, i]
                if r != 0.0:  # a joint's row is a unit vector: its zeros add exact zeros
                    for f in range(n_free):
                        g_t[f, j] += r * transfer[s, i, f]
        columns = solution[s]
        columns[:, 0] = 0.0
        for j in range(nm):
            base_j = base[moving[j]]
            for f in range(n_free):
                columns[f, 0] += g_t[f, j] * base_j
        for f in range(n_free):
            columns[f, 0] = rhs_free[s, f] + columns[f, 0]
            for j in range(nm):
                columns[f, 1 + j] = g_t[f, j] * unit[j]
        cholesky_solve_state(factor[s], columns)
        if not trials:
            continue
        for t in range(count):
            for f in range(n_free):
                free[f] = columns[f, 0] if t == 0 else columns[f, 0] + columns[f, t]
            a = trial_a[s * count + t]
            a[:] = 0.0
            for f in range(n_free):
                free_f = free[f]
                for i in range(nv):
                    a[i] += free_f * transfer[s, i, f]
            for i in range(nv):
                a[i] = a_known[s, i] + a[i]
            if loops and t == 0:
                _copy(tau_base, trial_tau[s, 0])
            elif loops:
                for i in range(nv):
                    trial_tau[s, t, i] = tau_base[i] + rows[s, moving[t - 1], i] * unit[t - 1]
            else:
                _copy_rows(wrench[s], trial_wrench[s * count + t])


@kernel
def inverse_trials(params: np.ndarray, layout: np.ndarray, states: np.ndarray, rows: np.ndarray, v: np.ndarray,
                   a: np.ndarray, wrench: np.ndarray, joint_tau: np.ndarray, loops: bool, flat: np.ndarray) -> None:
    """The bristles of a known motion, and its trials: every trial has the accelerations a.

    Without loops one trial (the friction does not change the reactions) with its state's element wrenches; with
    loops 1 + n, whose joint forces are tau + g^T tau_f(0) and, for trial 1 + k, + g_k^T d tau_f/dN (every element
    is active: its friction changes the multipliers).

    Args:
        params: JointFriction.params.
        layout: The buffer's layout (sizes, where z starts in x).
        states: x, (b, layout.size).
        rows: The friction elements' velocity rows g, (b, n, nv).
        v: Velocities, (b, nv).
        a: Accelerations, (b, nv).
        wrench: The element wrenches, (b, nW, 6).
        joint_tau: The drives' joint forces, (b, nv).
        loops: Whether there are loops.
        flat: The buffer: bristles, trial_a, trial_wrench (without loops), trial_tau (with loops) written.
    """
    bristles, _, trial_a, trial_wrench, trial_tau = buffer_fields(flat, layout)[:5]
    n, nv, count, z_start = params.shape[0], v.shape[1], layout[_COUNT], layout[_Z_START]
    qdot, base, tau_base = np.empty(n), np.empty(n), np.empty(nv)
    for s in range(states.shape[0]):
        _contact_rates(params, rows[s], v[s], states[s, z_start : z_start + n], qdot, bristles, s)
        for t in range(count):
            _copy(a[s], trial_a[s * count + t])
        if not loops:
            for t in range(count):
                _copy_rows(wrench[s], trial_wrench[s * count + t])
            continue
        _base_torques(params, rows[s], joint_tau[s], bristles[0, s], base, tau_base)
        _copy(tau_base, trial_tau[s, 0])
        for k in range(count - 1):
            unit = unit_torque_value(params, k, bristles[3, s, k])
            for i in range(nv):
                trial_tau[s, 1 + k, i] = tau_base[i] + rows[s, k, i] * unit


@kernel
def loop_trials(layout: np.ndarray, bias: np.ndarray, a_known: np.ndarray, mass: np.ndarray, dependent: np.ndarray,
                loop_solve: np.ndarray, loop_wrench_matrix: np.ndarray, wrench: np.ndarray,
                cut_reaction_matrix: np.ndarray, flat: np.ndarray) -> None:
    """The loops' multipliers of the trials, their wrenches and the cut-joint reactions.

        r = b + M (a - a_known) - tau,  lambda = C_D^-T r_D,  wrench = element wrenches + W lambda,
        cut reaction = Q lambda

    Args:
        layout: The buffer's layout.
        bias: rnea(q, v, a_known, f_ext), (b, nv).
        a_known: (b, nv).
        mass: M, (b, nv, nv).
        dependent: The dependent coordinates, (nD,).
        loop_solve: C_D^-1, (b, rows, rows).
        loop_wrench_matrix: W, joint wrenches per unit multiplier, (b, nW, 6, rows).
        wrench: The element wrenches, (b, nW, 6).
        cut_reaction_matrix: Q, cut-joint reactions per unit multiplier, (b, n_cut, 6, rows).
        flat: The buffer: the trials' accelerations and joint forces read, their wrenches and cut-joint reactions
            written.
    """
    fields = buffer_fields(flat, layout)
    trial_a, trial_wrench, trial_tau, cut_reactions = fields[2], fields[3], fields[4], fields[5]
    b, count, nv = trial_tau.shape[0], trial_tau.shape[1], trial_tau.shape[2]
    n_rows = loop_solve.shape[1]
    residual, step, multipliers = np.empty(nv), np.empty(nv), np.empty(n_rows)
    for s in range(b):
        for t in range(count):
            row = s * count + t
            residual_state(bias[s], trial_a[row], a_known[s], mass[s], trial_tau[s, t], step, residual)
            multipliers_state(residual, loop_solve[s], dependent, multipliers)
            loop_wrench_state(wrench[s], loop_wrench_matrix[s], multipliers, trial_wrench[row])
            for k in range(cut_reaction_matrix.shape[1]):
                for c in range(6):
                    acc = 0.0
                    for j in range(n_rows):
                        acc += multipliers[j] * cut_reaction_matrix[s, k, c, j]
                    cut_reactions[s, t, k, c] = acc


# ------------------------------------------------------------------------------------------------ fixed point
@kernel
def _max_nan(values: np.ndarray) -> float:
    """The largest of values as numpy's max gives it: NaN if any value is NaN."""
    out = values[0]
    for i in range(len(values)):
        x = values[i]
        if x != x:
            return x
        if x > out:
            out = x
    return out


@kernel
def _max_abs_difference(a: np.ndarray, b: np.ndarray) -> float:
    """The largest |a_i - b_i| over i, NaN if any is NaN."""
    out = 0.0
    for i in range(len(a)):
        x = abs(a[i] - b[i])
        if x != x:
            return x
        if x > out:
            out = x
    return out


@kernel
def _max_abs(values: np.ndarray) -> float:
    """The largest |values_i|, NaN if any is NaN."""
    out = 0.0
    for i in range(len(values)):
        x = abs(values[i])
        if x != x:
            return x
        if x > out:
            out = x
    return out


@kernel
def _split_at(params: np.ndarray, u0: np.ndarray, gain: np.ndarray, x: np.ndarray, u: np.ndarray,
              normal: np.ndarray) -> None:
    """Psi(U_0 + dU/dN_a x): the normal forces of every element at the active elements' x."""
    for k in range(u0.shape[0]):
        u[k, :] = 0.0
        for j in range(len(x)):
            x_j = x[j]
            for c in range(6):
                u[k, c] += gain[k, c, j] * x_j
        for c in range(6):
            u[k, c] = u0[k, c] + u[k, c]
    split_state(params, u, normal)


@kernel
def _gather(values: np.ndarray, index: np.ndarray, out: np.ndarray) -> None:
    """Gather: out_j = values_index_j."""
    for j in range(len(index)):
        out[j] = values[index[j]]


@kernel
def _iterate_state(params: np.ndarray, u0: np.ndarray, gain: np.ndarray, active: np.ndarray,
                   frictionless: np.ndarray, tol: float, max_iter: int, alone: bool, normal: np.ndarray,
                   x: np.ndarray, u: np.ndarray, updated: np.ndarray) -> tuple[int, float, bool]:
    """The fixed point of one state by plain iteration from the frictionless start N_0; N_k in normal.

    A state of a batch: change = max |N_k+1 - N_k| / (max |N_k| + 1 N); it stops when change <= tol, when (from
    the fourth iteration) the change does not halve, or at max_iter. A state alone (scipy's scalar call): change =
    max |N_k+1 - N_k| / (max N_0 + 1 N), the same stops.

    Returns:
        (iterations, the last change, whether Newton takes over: not converged).
    """
    _copy(frictionless, normal)
    scale = 1.0 / (_max_nan(normal) + 1.0)
    previous = np.inf if alone else 0.0
    iteration = 0
    while iteration < max_iter:
        iteration += 1
        _gather(normal, active, x)
        _split_at(params, u0, gain, x, u, updated)
        difference = _max_abs_difference(updated, normal)
        change = difference * scale if alone else difference / (_max_abs(normal) + 1.0)
        growing = change > 0.5 * previous
        _copy(updated, normal)
        previous = change
        if change <= tol:
            return iteration, change, False
        if growing and iteration >= 4:
            return iteration, change, True
    return iteration, previous, True


@kernel
def _newton_state(params: np.ndarray, u0: np.ndarray, gain: np.ndarray, active: np.ndarray, tol: float,
                  max_iter: int, normal: np.ndarray, residual: float, x: np.ndarray, u: np.ndarray,
                  updated: np.ndarray, derivative: np.ndarray, matrix: np.ndarray,
                  step: np.ndarray) -> tuple[int, float]:
    """Newton's method on G(N_a) = N_a - Psi_a(N_a) for one state, with dPsi/dN_a = dN/dU G B (analytic).

    It starts at the state's last iterate, and stops when converged, at a singular or not finite step, or after
    max_iter steps; each step that is taken is counted. normal holds Psi of the last step's N_a. Returns (steps,
    the last change max |Psi_a - N_a| / (max |Psi| + 1 N), or the given residual without a step).
    """
    m = len(active)
    _gather(normal, active, x)
    steps = 0
    for _ in range(max_iter):
        _split_at(params, u0, gain, x, u, updated)
        split_derivative_state(params, u, derivative)
        for i in range(m):
            k = active[i]
            step[i] = x[i] - updated[k]
            matrix[i, :] = 0.0
            for c in range(6):
                d = derivative[k, c]
                for j in range(m):
                    matrix[i, j] += d * gain[k, c, j]
            for j in range(m):
                matrix[i, j] = (1.0 if i == j else 0.0) - matrix[i, j]
        if not lu_solve_inplace(matrix, step):
            break
        finite = True
        for i in range(m):
            candidate = x[i] - step[i]
            if candidate < 0.0:
                candidate = 0.0
            step[i] = candidate
            finite = finite and math.isfinite(candidate)
        if not finite:
            break
        _copy(step, x)
        steps += 1
        _split_at(params, u0, gain, x, u, normal)
        _gather(normal, active, step)  # step is free until the next iteration
        residual = _max_abs_difference(step, x) / (_max_abs(normal) + 1.0)
        if residual <= tol:
            break
    return steps, residual


@kernel
def _project(projection: np.ndarray, k: int, vector: np.ndarray, out: np.ndarray) -> None:
    """G_k vector into out, for a 6-vector (six sums side by side, each over the columns in order)."""
    u0 = u1 = u2 = u3 = u4 = u5 = 0.0
    for c in range(6):
        x = vector[c]
        u0 += projection[k, 0, c] * x
        u1 += projection[k, 1, c] * x
        u2 += projection[k, 2, c] * x
        u3 += projection[k, 3, c] * x
        u4 += projection[k, 4, c] * x
        u5 += projection[k, 5, c] * x
    out[0], out[1], out[2], out[3], out[4], out[5] = u0, u1, u2, u3, u4, u5


@kernel
def _projected(params: np.ndarray, friction_q: np.ndarray, source: np.ndarray, q: np.ndarray,
               joint_reactions: np.ndarray, cut_reactions: np.ndarray, s: int, project: bool, qf: np.ndarray,
               projection: np.ndarray, reactions: np.ndarray, column: np.ndarray, u0: np.ndarray,
               gain: np.ndarray) -> None:
    """U_0 = G R_0 and dU/dN_a = G (R_1+j - R_0) of state s from its T trials' reactions.

    An element's reaction is a joint's data.f (source >= 0: its place among the friction joints) or a cut joint's
    reaction (source < 0: cut -source - 1). reactions (T, 6) and column (6,) are scratch. project: G(q) of state
    s into projection (else projection holds it: G does not depend on q, and an earlier state made it).
    """
    count = reactions.shape[0]
    if project:
        for k in range(len(friction_q)):
            qf[k] = q[s, friction_q[k]]
        projection_state(params, qf, projection)
    for k in range(len(friction_q)):
        origin = source[k]
        for t in range(count):
            for c in range(6):
                if origin >= 0:
                    reactions[t, c] = joint_reactions[s * count + t, origin, c]
                else:
                    reactions[t, c] = cut_reactions[s, t, -origin - 1, c]
        _project(projection, k, reactions[0], u0[k])
        for j in range(count - 1):
            for c in range(6):
                column[c] = reactions[1 + j, c] - reactions[0, c]
            _project(projection, k, column, column)
            for r in range(6):
                gain[k, r, j] = column[r]


@kernel
def friction_solve(params: np.ndarray, index: np.ndarray, layout: np.ndarray, n_active: int, mode: int,
                   accelerations: bool, tol: float, max_iter: int, q: np.ndarray, joint_reactions: np.ndarray,
                   states: np.ndarray, rows: np.ndarray, flat: np.ndarray) -> None:
    """The normal forces of b states, their friction and (forward) the free accelerations.

    ITERATE: N = Psi(U_0 + dU/dN_a N_a) by fixed-point iteration, Newton for the states that do not contract, the
    frictionless N_0 = Psi(U_0) for those without a fixed point (module docstring); LAGGED: N from the states. Then

        F = N c + sigma2 v_c,  tau_f = -r F,  friction_tau = g^T tau_f,  a_F = a_0 + D N_m

    Args:
        params: JointFriction.params.
        index: [friction_q (n): the elements' joint positions in q, source (n): their reactions (>= 0: in
            joint_reactions, < 0: cut -source - 1 of the cut-joint reactions), active (n_active)].
        layout: The buffer's layout (sizes, where the lagged normal forces start in x).
        n_active: Number of the active elements (forward: the moving ones, the columns of D), T = 1 + n_active.
        mode: ITERATE or LAGGED.
        accelerations: Compute a_free (forward).
        tol: The fixed point's tolerance (relative, module docstring).
        max_iter: Its iteration limit (and Newton's).
        q: Configurations, (b, nq).
        joint_reactions: The trials' data.f of the friction joints, (b T, nj, 6).
        states: x, (b, layout.size).
        rows: g, (b, n, nv).
        flat: The buffer: bristles, solution and the cut-joint reactions read; out, friction_tau, a_free and counts
            written. counts: [iterations, the largest count of a state, states without a fixed point, the largest
            change] of the call (the largest change NaN if a state's is).
    """
    fields = buffer_fields(flat, layout)
    bristles, solution, cut_reactions, out, friction_tau, a_free, counts = (
        fields[0], fields[1], fields[5], fields[6], fields[7], fields[8], fields[9])
    n, b = params.shape[0], bristles.shape[1]
    friction_q, source, active = index[:n], index[n : 2 * n], index[2 * n : 2 * n + n_active]
    normal = out[0]
    counts[:] = 0.0
    if mode == LAGGED:
        start = layout[_NORMAL_START]
        for s in range(b):
            for k in range(n):
                normal[s, k] = states[s, start + k]
    elif n:
        count = 1 + n_active
        scratch = np.empty(3 * n + 36 * n + 6 * count + 6 + 18 * n + 6 * n * n_active + n_active * (2 + n_active))
        qf, frictionless, updated = scratch[:n], scratch[n : 2 * n], scratch[2 * n : 3 * n]
        at = 3 * n
        projection, at = scratch[at : at + 36 * n].reshape((n, 6, 6)), at + 36 * n
        reactions, at = scratch[at : at + 6 * count].reshape((count, 6)), at + 6 * count
        column, at = scratch[at : at + 6], at + 6
        u0, at = scratch[at : at + 6 * n].reshape((n, 6)), at + 6 * n
        u, at = scratch[at : at + 6 * n].reshape((n, 6)), at + 6 * n
        derivative, at = scratch[at : at + 6 * n].reshape((n, 6)), at + 6 * n
        gain, at = scratch[at : at + 6 * n * n_active].reshape((n, 6, n_active)), at + 6 * n * n_active
        x, step, at = scratch[at : at + n_active], scratch[at + n_active : at + 2 * n_active], at + 2 * n_active
        matrix = scratch[at : at + n_active * n_active].reshape((n_active, n_active))
        batch_iterations = 0
        largest = 0.0
        alone = b == 1  # a bool variable, not a literal: one compiled _iterate_state serves both
        varies = projection_varies(params)  # (else G(0), made for the first state, serves them all)
        for s in range(b):
            _projected(params, friction_q, source, q, joint_reactions, cut_reactions, s, s == 0 or varies, qf,
                       projection, reactions, column, u0, gain)
            split_state(params, u0, frictionless)
            if n_active == 0:
                _copy(frictionless, normal[s])
                continue
            iterations, residual, stalled = _iterate_state(params, u0, gain, active, frictionless, tol, max_iter,
                                                           alone, normal[s], x, u, updated)
            counts[0] += iterations
            if alone and not stalled:
                counts[1], counts[3] = iterations, residual
                break
            if alone:  # one state alone runs its own iteration first; the batch's takes over if it does not converge
                iterations, residual, stalled = _iterate_state(params, u0, gain, active, frictionless, tol, max_iter,
                                                               not alone, normal[s], x, u, updated)
                counts[0] += iterations
            batch_iterations = max(batch_iterations, iterations)
            if stalled:
                steps, residual = _newton_state(params, u0, gain, active, tol, max_iter, normal[s], residual, x, u,
                                                updated, derivative, matrix, step)
                counts[0] += steps
                if residual > tol:
                    _copy(frictionless, normal[s])
                    counts[2] += 1.0
            if largest == largest and (residual > largest or residual != residual):
                largest = residual
            counts[1] = batch_iterations
            counts[3] = largest
    _finish(params, active, accelerations, bristles, rows, solution, out, friction_tau, a_free)


@kernel
def tally_counts(counts: np.ndarray, totals: np.ndarray) -> None:
    """Add a call's counts of :func:`friction_solve` to the totals (EvaluationStats.friction), if the fixed point ran.

    totals = [iterations (summed), the largest count of an evaluation, states without a fixed point (summed), the
    largest change (a NaN change is kept only if it came first, as Python's max keeps its first argument)].
    """
    if counts[1]:
        totals[0] += counts[0]
        if counts[1] > totals[1]:
            totals[1] = counts[1]
        totals[2] += counts[2]
        if counts[3] > totals[3]:
            totals[3] = counts[3]


@kernel
def _finish(params: np.ndarray, moving: np.ndarray, accelerations: bool, bristles: np.ndarray, rows: np.ndarray,
            solution: np.ndarray, out: np.ndarray, friction_tau: np.ndarray, a_free: np.ndarray) -> None:
    """The friction of the normal forces out[0] into out[1:], friction_tau = g^T tau_f and a_F = a_0 + D N_m."""
    n, nv = rows.shape[1], rows.shape[2]
    for s in range(out.shape[1]):
        friction_state(params, bristles[0, s], bristles[3, s], out[0, s], out[1, s], out[2, s])
        tau = friction_tau[s]
        tau[:] = 0.0
        for k in range(n):
            torque = out[1, s, k]
            for j in range(nv):
                tau[j] += torque * rows[s, k, j]
        if accelerations:
            a = a_free[s]
            a[:] = 0.0
            for j in range(len(moving)):
                normal = out[0, s, moving[j]]
                for f in range(len(a)):
                    a[f] += solution[s, f, 1 + j] * normal
            for f in range(len(a)):
                a[f] = solution[s, f, 0] + a[f]


# ------------------------------------------------------------------------------------------------ Python side
class _Buffers:
    """The one array that the kernels of one batch size write (forward or inverse), and views of its fields.

    Like the record's arrays (workspace.py), they hold an evaluation's results until the next evaluation of the same
    batch size.
    """

    def __init__(self, layout: np.ndarray) -> None:
        self.layout = layout
        self.flat = np.zeros(buffer_size(layout))
        (self.bristles, self.solution, self.trial_a, self.trial_wrench, self.trial_tau, self.cut_reactions, out,
         self.friction_tau, self.a_free, self.counts) = buffer_fields(self.flat, layout)
        self.record_bristles = Bristles(self.bristles[0], self.bristles[1], self.bristles[2], self.bristles[3])
        self.normal, self.torque, self.force = out[0], out[1], out[2]


class FrictionLoop:
    """Solves the normal forces and the friction of an evaluation record."""

    def __init__(self, assembly: Assembly, rigid: RigidBody, solve: ReducedSolve, stats: EvaluationStats) -> None:
        """Index the friction elements.

        Args:
            assembly: The built system.
            rigid: Its pinocchio passes.
            solve: Its reduced mass-matrix solve.
            stats: Counters to update.
        """
        self.assembly, self.rigid, self.solve, self.stats = assembly, rigid, solve, stats
        self.friction = friction = assembly.friction
        self.params = friction.params
        self.moving = np.asarray(assembly.friction_moving_index, dtype=np.int64)
        self.tol, self.max_iter = float(assembly.friction_tol), int(assembly.friction_max_iter)
        self.loops = rigid.loop_reactions
        self._loops = bool(self.loops.active)
        self.layout = assembly.layout
        self._trials_always = not self.layout.lagged  # the lagged loop's evaluations take N from the state
        n = friction.n
        # where each element's reaction is: a joint's data.f (its place among the friction joints) or a cut joint's
        source = np.zeros(n, dtype=np.int64)
        joints = np.asarray(assembly.joint_friction, dtype=np.int64)
        source[joints] = np.arange(len(joints))
        for c, (k, _) in enumerate(assembly.cut_friction):
            source[k] = -c - 1
        self._has_joints = len(joints) > 0
        self._has_elements = n > 0
        friction_q = np.asarray(assembly.friction_q, dtype=np.int64)
        self.forward_index = np.concatenate([friction_q, source, self.moving])
        self._inverse_index = np.concatenate([friction_q, source, np.arange(n, dtype=np.int64)])
        self._dependent = np.asarray(assembly.dependent, dtype=np.int64)
        self.no_reactions = np.zeros((0, 0, 6))
        self._forward: dict[int, _Buffers] = {}
        self._inverse: dict[int, _Buffers] = {}
        self._friction_joints = np.asarray(assembly.friction_joints, dtype=np.int64)

    def new_buffers(self, b: int, inverse: bool) -> _Buffers:
        """A new buffer of the kernels for batch size b (the forward stages keep their own: stages.ForwardPlan)."""
        asm, n = self.assembly, self.friction.n
        n_active = (n if self._loops else 0) if inverse else len(self.moving)
        n_free = 0 if inverse else asm.n_free
        layout = np.array([b, n, asm.model.nv, n_free, n_active, 1 + n_active, len(asm.wrench_joints),
                           len(asm.cut_friction), self.layout.z.start, self.layout.normal.start], dtype=np.int64)
        return _Buffers(layout)

    def _buffers(self, b: int, inverse: bool) -> _Buffers:
        """The kernels' buffer of batch size b, made on first use."""
        cache = self._inverse if inverse else self._forward
        buffers = cache.get(b)
        if buffers is None:
            if len(cache) > 8:  # a few batch sizes recur (1, the Jacobian's, the samples'); others are rare
                cache.clear()
            buffers = cache[b] = self.new_buffers(b, inverse)
        return buffers

    # ------------------------------------------------------------------------------------------------ reactions
    def _joint_reactions(self, record: Evaluation, a: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """data.f of the friction joints per trial, shape (b T, n_joint_friction, 6) (RigidBody.trial_reactions).

        Args:
            record: The evaluation (q, v).
            a: The trials' accelerations, (b T, nv), state by state.
            wrench: The trials' element and cut-joint wrenches, (b T, nW, 6).
        """
        if not self._has_joints:
            return self.no_reactions
        return self.rigid.trial_reactions(record, a, wrench, self._friction_joints, self._loops)

    # ------------------------------------------------------------------------------------------------ forward
    def trials(self, iterate: bool) -> bool:
        """Whether a forward evaluation solves the normal forces: iterate, or always with the iterated loop.

        Without friction elements there is nothing to solve (the stages' kernels run with n = 0: the one solve).
        """
        return self._has_elements and (iterate or self._trials_always)

    def trial_reactions(self, record: Evaluation, buffers: _Buffers) -> np.ndarray:
        """The trials' data.f of the friction joints after the forward trials, by an rnea of each state.

        For models whose motion subspaces are not constant (RigidBody.trial_reactions): otherwise the trials'
        reactions are increments of the bias rnea inside the forward stage (stages.forward_stage).
        """
        return self._joint_reactions(record, buffers.trial_a, buffers.trial_wrench)

    def finish(self, record: Evaluation, buffers: _Buffers) -> None:
        """After friction_solve: the normal forces, the friction and the bristles into the record."""
        record.__dict__.update(self.finished(buffers))

    @staticmethod
    def finished(buffers: _Buffers) -> dict[str, Any]:
        """The record's fields that hold friction_solve's results in the buffers (:meth:`finish`)."""
        return {"normal": buffers.normal, "friction_torque": buffers.torque, "friction_force": buffers.force,
                "friction_tau": buffers.friction_tau, "bristles": buffers.record_bristles}

    def _loop_trials(self, record: Evaluation, buffers: _Buffers) -> None:
        loop_trials(buffers.layout, record.bias, record.a_known, record.mass, self._dependent, record.loop_solve,
                    record.loop_wrench_matrix, record.wrench, record.cut_reaction_matrix, buffers.flat)

    # ------------------------------------------------------------------------------------------------ inverse
    def inverse(self, record: Evaluation, a: np.ndarray, reactions: np.ndarray | None = None) -> None:
        """The friction of a known motion (record.a_known = a, record.bias = rnea(q, v, a, f_ext)) in the record.

        Args:
            record: The evaluation.
            a: The accelerations, (b, nv).
            reactions: Without loops, the friction joints' reactions of that rnea, (b, nf, 6) (the friction does
                not change them); None: computed here.
        """
        buffers = self._inverse.get(record.batch) or self._buffers(record.batch, True)
        loops = self._loops
        inverse_trials(self.params, buffers.layout, record.states, record.friction_rows, record.v,
                       np.ascontiguousarray(a, dtype=float), record.wrench, record.joint_tau, loops, buffers.flat)
        record.bristles = buffers.record_bristles
        if reactions is None:
            if loops:
                self._loop_trials(record, buffers)
            trials = self._joint_reactions(record, buffers.trial_a, buffers.trial_wrench)
            n_active = self.friction.n if loops else 0
        else:
            trials, n_active = np.ascontiguousarray(reactions, dtype=float), 0
        self._normal_forces(record, buffers, trials, self._inverse_index, n_active, ITERATE, False)

    # ------------------------------------------------------------------------------------------------ fixed point
    def _normal_forces(self, record: Evaluation, buffers: _Buffers, reactions: np.ndarray, index: np.ndarray,
                       n_active: int, mode: int, accelerations: bool) -> None:
        """Solve N = Psi(R_0 + B N_active) for the normal forces of all friction elements, and their friction.

        Args:
            record: The evaluation (q, the states, the rows); the normal forces and the friction are written to it.
            buffers: The kernels' buffer (the bristles, the solution, the cut-joint reactions of the trials).
            reactions: The trials' data.f of the friction joints, (b T, nj, 6).
            index: The kernel's index array (friction_solve).
            n_active: Number of the active elements.
            mode: ITERATE or LAGGED.
            accelerations: Compute the free accelerations (forward).
        """
        friction_solve(self.params, index, buffers.layout, n_active, mode, accelerations, self.tol, self.max_iter,
                       record.q, reactions, record.states, record.friction_rows, buffers.flat)
        tally_counts(buffers.counts, self.stats.friction)
        self.finish(record, buffers)
