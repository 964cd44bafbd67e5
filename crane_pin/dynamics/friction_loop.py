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
:func:`loop_trials` (the trials' multipliers, cut-joint wrenches and reactions), then the trials' rnea in Python
(RigidBody.rnea), then :func:`friction_solve` (the fixed point, the friction and the free accelerations).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .elements.friction import (
    Bristles,
    bristle_state,
    friction_state,
    projection_state,
    split_derivative_state,
    split_state,
    unit_torque_value,
    viscous_torque_value,
)
from .jit import kernel
from .solve import cholesky_solve_state
from .state import EvaluationStats

if TYPE_CHECKING:
    from .assembly import Assembly
    from .rigid_body import RigidBody
    from .solve import ReducedSolve
    from .workspace import Evaluation

__all__ = ["FrictionLoop", "forward_trials", "inverse_trials", "loop_trials", "friction_solve"]

ITERATE, LAGGED = 0, 1  # friction_solve's modes: the fixed point on the trials' reactions, or N from the states


# ------------------------------------------------------------------------------------------------ trials
@kernel
def _contact_rates(params: np.ndarray, rows: np.ndarray, v: np.ndarray, z: np.ndarray, qdot: np.ndarray,
                   bristles: np.ndarray, s: int) -> None:
    """dq/dt = g v of the friction elements of state s, and their bristle kinematics into bristles[:, s]."""
    for k in range(rows.shape[0]):
        acc = 0.0
        for j in range(rows.shape[1]):
            acc += rows[k, j] * v[j]
        qdot[k] = acc
    bristle_state(params, qdot, z, bristles[0, s], bristles[1, s], bristles[2, s], bristles[3, s])


@kernel
def _base_torques(params: np.ndarray, rows: np.ndarray, joint_tau: np.ndarray, contact_velocity: np.ndarray,
                  base: np.ndarray, tau_base: np.ndarray) -> None:
    """The friction at N = 0, base = -r sigma2 v_c (n,), and the joint forces with it, tau + g^T base (nv,)."""
    for k in range(rows.shape[0]):
        base[k] = viscous_torque_value(params, k, contact_velocity[k])
    for j in range(rows.shape[1]):
        acc = 0.0
        for k in range(rows.shape[0]):
            acc += base[k] * rows[k, j]
        tau_base[j] = joint_tau[j] + acc


@kernel
def forward_trials(params: np.ndarray, moving: np.ndarray, states: np.ndarray, z_start: int, rows: np.ndarray,
                   v: np.ndarray, transfer: np.ndarray, rhs_free: np.ndarray, factor: np.ndarray, a_known: np.ndarray,
                   wrench: np.ndarray, joint_tau: np.ndarray, trials: bool, loops: bool, bristles: np.ndarray,
                   solution: np.ndarray, trial_a: np.ndarray, trial_wrench: np.ndarray, trial_tau: np.ndarray) -> None:
    """The bristles, the free accelerations affine in the moving elements' normal forces, and the trials.

        a_F = a_0 + D N_m:  M_F [a_0, D] = [T^T (tau - b) + T^T g_m^T tau_f(0),  T^T g_m^T diag(d tau_f/dN)]
        trial 0: a = a_known + T a_0;  trial 1 + j: a = a_known + T (a_0 + D e_j)

    with g_m the velocity rows of the moving elements, tau_f(0) = -r sigma2 v_c and d tau_f/dN = -r c. Without loops
    every trial has its state's element wrenches; with loops its joint forces tau + g^T tau_f(0) (+ g_j^T d tau_f/dN
    for trial 1 + j), from which :func:`loop_trials` makes its multipliers.

    Args:
        params: JointFriction.params.
        moving: The moving elements, (nm,).
        states: x, (b, layout.size).
        z_start: Where z starts in x.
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
        bristles: v_c, dz/dt, sigma1(v_c), c, (4, b, n), written.
        solution: [a_0, D], (b, nF, 1 + nm), written.
        trial_a: The trials' accelerations, (b (1 + nm), nv), written (with trials).
        trial_wrench: The trials' element wrenches, (b (1 + nm), nW, 6), written (with trials, without loops).
        trial_tau: The trials' joint forces, (b, 1 + nm, nv), written (with trials and loops).
    """
    n, nm = params.shape[0], len(moving)
    nv, n_free = v.shape[1], rhs_free.shape[1]
    count = 1 + nm
    qdot, base, tau_base = np.empty(n), np.empty(n), np.empty(nv)
    unit, g_t, free = np.empty(nm), np.empty((n_free, nm)), np.empty(n_free)
    for s in range(states.shape[0]):
        _contact_rates(params, rows[s], v[s], states[s, z_start : z_start + n], qdot, bristles, s)
        _base_torques(params, rows[s], joint_tau[s], bristles[0, s], base, tau_base)
        for j in range(nm):
            unit[j] = unit_torque_value(params, moving[j], bristles[3, s, moving[j]])
            for f in range(n_free):
                acc = 0.0
                for i in range(nv):
                    acc += rows[s, moving[j], i] * transfer[s, i, f]
                g_t[f, j] = acc
        columns = solution[s]
        for f in range(n_free):
            acc = 0.0
            for j in range(nm):
                acc += g_t[f, j] * base[moving[j]]
            columns[f, 0] = rhs_free[s, f] + acc
            for j in range(nm):
                columns[f, 1 + j] = g_t[f, j] * unit[j]
        cholesky_solve_state(factor[s], columns)
        if not trials:
            continue
        for t in range(count):
            for f in range(n_free):
                free[f] = columns[f, 0] if t == 0 else columns[f, 0] + columns[f, t]
            for i in range(nv):
                acc = 0.0
                for f in range(n_free):
                    acc += free[f] * transfer[s, i, f]
                trial_a[s * count + t, i] = a_known[s, i] + acc
            if loops and t == 0:
                trial_tau[s, 0] = tau_base
            elif loops:
                for i in range(nv):
                    trial_tau[s, t, i] = tau_base[i] + rows[s, moving[t - 1], i] * unit[t - 1]
            else:
                trial_wrench[s * count + t] = wrench[s]


@kernel
def inverse_trials(params: np.ndarray, states: np.ndarray, z_start: int, rows: np.ndarray, v: np.ndarray,
                   a: np.ndarray, wrench: np.ndarray, joint_tau: np.ndarray, loops: bool, bristles: np.ndarray,
                   trial_a: np.ndarray, trial_wrench: np.ndarray, trial_tau: np.ndarray) -> None:
    """The bristles of a known motion, and its trials: every trial has the accelerations a.

    Without loops one trial (the friction does not change the reactions) with its state's element wrenches; with
    loops 1 + n, whose joint forces are tau + g^T tau_f(0) and, for trial 1 + k, + g_k^T d tau_f/dN (every element
    is active: its friction changes the multipliers).

    Args:
        params: JointFriction.params.
        states: x, (b, layout.size) (z from z_start).
        z_start: Where z starts in x.
        rows: The friction elements' velocity rows g, (b, n, nv).
        v: Velocities, (b, nv).
        a: Accelerations, (b, nv).
        wrench: The element wrenches, (b, nW, 6).
        joint_tau: The drives' joint forces, (b, nv).
        loops: Whether there are loops.
        bristles: (4, b, n), written.
        trial_a: (b T, nv), written.
        trial_wrench: (b T, nW, 6), written without loops.
        trial_tau: (b, T, nv), written with loops.
    """
    n, nv = params.shape[0], v.shape[1]
    b = states.shape[0]
    count = trial_a.shape[0] // b
    qdot, base, tau_base = np.empty(n), np.empty(n), np.empty(nv)
    for s in range(b):
        _contact_rates(params, rows[s], v[s], states[s, z_start : z_start + n], qdot, bristles, s)
        for t in range(count):
            trial_a[s * count + t] = a[s]
        if not loops:
            for t in range(count):
                trial_wrench[s * count + t] = wrench[s]
            continue
        _base_torques(params, rows[s], joint_tau[s], bristles[0, s], base, tau_base)
        trial_tau[s, 0] = tau_base
        for k in range(count - 1):
            unit = unit_torque_value(params, k, bristles[3, s, k])
            for i in range(nv):
                trial_tau[s, 1 + k, i] = tau_base[i] + rows[s, k, i] * unit


@kernel
def loop_trials(bias: np.ndarray, trial_a: np.ndarray, a_known: np.ndarray, mass: np.ndarray, trial_tau: np.ndarray,
                dependent: np.ndarray, loop_solve: np.ndarray, loop_wrench_matrix: np.ndarray, wrench: np.ndarray,
                cut_reaction_matrix: np.ndarray, trial_wrench: np.ndarray, cut_reactions: np.ndarray) -> None:
    """The loops' multipliers of the trials, their wrenches and the cut-joint reactions.

        r = b + M (a - a_known) - tau,  lambda = C_D^-T r_D,  wrench = element wrenches + W lambda,
        cut reaction = Q lambda

    Args:
        bias: rnea(q, v, a_known, f_ext), (b, nv).
        trial_a: The trials' accelerations, (b T, nv).
        a_known: (b, nv).
        mass: M, (b, nv, nv).
        trial_tau: The trials' joint forces, (b, T, nv).
        dependent: The dependent coordinates, (nD,).
        loop_solve: C_D^-1, (b, rows, rows).
        loop_wrench_matrix: W, joint wrenches per unit multiplier, (b, nW, 6, rows).
        wrench: The element wrenches, (b, nW, 6).
        cut_reaction_matrix: Q, cut-joint reactions per unit multiplier, (b, n_cut, 6, rows).
        trial_wrench: (b T, nW, 6), written.
        cut_reactions: (b, T, n_cut, 6), written.
    """
    b, count, nv = trial_tau.shape[0], trial_tau.shape[1], trial_tau.shape[2]
    n_rows = loop_solve.shape[1]
    residual, multipliers = np.empty(nv), np.empty(n_rows)
    for s in range(b):
        for t in range(count):
            row = s * count + t
            for j in range(nv):
                acc = 0.0
                for i in range(nv):
                    acc += (trial_a[row, i] - a_known[s, i]) * mass[s, i, j]
                residual[j] = (bias[s, j] + acc) - trial_tau[s, t, j]
            for j in range(n_rows):
                acc = 0.0
                for i in range(len(dependent)):
                    acc += residual[dependent[i]] * loop_solve[s, i, j]
                multipliers[j] = acc
            for w in range(wrench.shape[1]):
                for c in range(6):
                    acc = 0.0
                    for j in range(n_rows):
                        acc += loop_wrench_matrix[s, w, c, j] * multipliers[j]
                    trial_wrench[row, w, c] = wrench[s, w, c] + acc
            for k in range(cut_reaction_matrix.shape[1]):
                for c in range(6):
                    acc = 0.0
                    for j in range(n_rows):
                        acc += multipliers[j] * cut_reaction_matrix[s, k, c, j]
                    cut_reactions[s, t, k, c] = acc


# ------------------------------------------------------------------------------------------------ fixed point
@kernel
def _max_nan(values: np.ndarray) -> float:
    """max(values) as numpy computes it: NaN if any value is NaN."""
    out = values[0]
    for i in range(len(values)):
        x = values[i]
        if x != x:
            return x
        if x > out:
            out = x
    return out


@kernel
def _max_abs_difference(a: np.ndarray, b: np.ndarray, index: np.ndarray, every: bool) -> float:
    """The largest |a_i - b_i| over i (every) or |a_index_i - b_i| (not every), NaN if any is NaN."""
    out = 0.0
    for i in range(len(a) if every else len(index)):
        x = abs(a[i] - b[i]) if every else abs(a[index[i]] - b[i])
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
        for c in range(6):
            acc = 0.0
            for j in range(len(x)):
                acc += gain[k, c, j] * x[j]
            u[k, c] = u0[k, c] + acc
    split_state(params, u, normal)


@kernel
def _gather(values: np.ndarray, index: np.ndarray, out: np.ndarray) -> None:
    """Gather: out_j = values_index_j."""
    for j in range(len(index)):
        out[j] = values[index[j]]


@kernel
def _solve_linear(matrix: np.ndarray, rhs: np.ndarray) -> bool:
    """Solve matrix x = rhs in place (rhs becomes x; matrix is overwritten), False if the matrix is singular.

    Gaussian elimination with partial pivoting, as LAPACK's dgesv: singular means a pivot that is exactly zero.
    """
    m = len(rhs)
    for j in range(m):
        pivot = j
        for i in range(j + 1, m):
            if abs(matrix[i, j]) > abs(matrix[pivot, j]):
                pivot = i
        if matrix[pivot, j] == 0.0:
            return False
        if pivot != j:
            for c in range(m):
                matrix[j, c], matrix[pivot, c] = matrix[pivot, c], matrix[j, c]
            rhs[j], rhs[pivot] = rhs[pivot], rhs[j]
        for i in range(j + 1, m):
            factor = matrix[i, j] / matrix[j, j]
            for c in range(j + 1, m):
                matrix[i, c] -= factor * matrix[j, c]
            rhs[i] -= factor * rhs[j]
    for i in range(m - 1, -1, -1):
        acc = rhs[i]
        for c in range(i + 1, m):
            acc -= matrix[i, c] * rhs[c]
        rhs[i] = acc / matrix[i, i]
    return True


@kernel
def _single_state(params: np.ndarray, u0: np.ndarray, gain: np.ndarray, active: np.ndarray,
                  frictionless: np.ndarray, tol: float, max_iter: int, normal: np.ndarray, x: np.ndarray,
                  u: np.ndarray, updated: np.ndarray, counts: np.ndarray) -> bool:
    """The fixed point of one state alone, scaled by its frictionless normal forces: N in normal, True if converged.

    change = max |N_k+1 - N_k| / (max N_0 + 1 N); it stops when change <= tol, or (not converged) when from the
    fourth iteration on the change does not halve. The iterations are counted either way; a converged state sets
    the call's largest iteration count and change (counts, as in :func:`friction_solve`).
    """
    normal[:] = frictionless
    scale = 1.0 / (_max_nan(normal) + 1.0)
    previous = np.inf
    iteration = 0
    while iteration < max_iter:
        iteration += 1
        _gather(normal, active, x)
        _split_at(params, u0, gain, x, u, updated)
        change = _max_abs_difference(updated, normal, active, True) * scale
        normal[:] = updated
        if change <= tol:
            counts[0] += iteration
            counts[1] = iteration
            counts[3] = change
            return True
        if iteration >= 4 and change > 0.5 * previous:
            break
        previous = change
    counts[0] += iteration
    return False


@kernel
def _iterate_state(params: np.ndarray, u0: np.ndarray, gain: np.ndarray, active: np.ndarray,
                   frictionless: np.ndarray, tol: float, max_iter: int, normal: np.ndarray, x: np.ndarray,
                   u: np.ndarray, updated: np.ndarray) -> tuple[int, float, bool]:
    """The fixed point of a state of a batch, from the frictionless start.

    change = max |N_k+1 - N_k| / (max |N_k| + 1 N); it stops when change <= tol, when (from the fourth iteration)
    the change does not halve, or at max_iter. Returns (iterations, the last change, whether Newton takes over).
    """
    normal[:] = frictionless
    residual = 0.0
    iteration = 0
    while iteration < max_iter:
        iteration += 1
        _gather(normal, active, x)
        _split_at(params, u0, gain, x, u, updated)
        change = _max_abs_difference(updated, normal, active, True) / (_max_abs(normal) + 1.0)
        growing = change > 0.5 * residual
        normal[:] = updated
        residual = change
        if change <= tol:
            return iteration, residual, False
        if growing and iteration >= 4:
            return iteration, residual, True
    return iteration, residual, True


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
            for j in range(m):
                acc = 0.0
                for c in range(6):
                    acc += derivative[k, c] * gain[k, c, j]
                matrix[i, j] = (1.0 if i == j else 0.0) - acc
        if not _solve_linear(matrix, step):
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
        x[:] = step
        steps += 1
        _split_at(params, u0, gain, x, u, normal)
        residual = _max_abs_difference(normal, x, active, False) / (_max_abs(normal) + 1.0)
        if residual <= tol:
            break
    return steps, residual


@kernel
def _projected(params: np.ndarray, friction_q: np.ndarray, source: np.ndarray, q: np.ndarray,
               joint_reactions: np.ndarray, cut_reactions: np.ndarray, s: int, qf: np.ndarray,
               projection: np.ndarray, reactions: np.ndarray, u0: np.ndarray, gain: np.ndarray) -> None:
    """U_0 = G R_0 and dU/dN_a = G (R_1+j - R_0) of state s from its T trials' reactions.

    An element's reaction is a joint's data.f (source >= 0: its place among the friction joints) or a cut joint's
    reaction (source < 0: cut -source - 1).
    """
    count = reactions.shape[0]
    for k in range(len(friction_q)):
        qf[k] = q[s, friction_q[k]]
        for t in range(count):
            for c in range(6):
                if source[k] >= 0:
                    reactions[t, k, c] = joint_reactions[s * count + t, source[k], c]
                else:
                    reactions[t, k, c] = cut_reactions[s, t, -source[k] - 1, c]
    projection_state(params, qf, projection)
    for k in range(len(friction_q)):
        for r in range(6):
            acc = 0.0
            for c in range(6):
                acc += projection[k, r, c] * reactions[0, k, c]
            u0[k, r] = acc
            for j in range(count - 1):
                acc = 0.0
                for c in range(6):
                    acc += projection[k, r, c] * (reactions[1 + j, k, c] - reactions[0, k, c])
                gain[k, r, j] = acc


@kernel
def friction_solve(params: np.ndarray, index: np.ndarray, n_active: int, mode: int, accelerations: bool,
                   tol: float, max_iter: int, normal_start: int, q: np.ndarray, joint_reactions: np.ndarray,
                   cut_reactions: np.ndarray, states: np.ndarray, bristles: np.ndarray, rows: np.ndarray,
                   solution: np.ndarray, out: np.ndarray, friction_tau: np.ndarray, a_free: np.ndarray,
                   counts: np.ndarray) -> None:
    """The normal forces of b states, their friction and (forward) the free accelerations.

    ITERATE: N = Psi(U_0 + dU/dN_a N_a) by fixed-point iteration, Newton for the states that do not contract, the
    frictionless N_0 = Psi(U_0) for those without a fixed point (module docstring); LAGGED: N from the states. Then

        F = N c + sigma2 v_c,  tau_f = -r F,  friction_tau = g^T tau_f,  a_F = a_0 + D N_m

    Args:
        params: JointFriction.params.
        index: [friction_q (n): the elements' joint positions in q, source (n): their reactions (>= 0: in
            joint_reactions, < 0: cut -source - 1 of cut_reactions), active (n_active)].
        n_active: Number of the active elements (the moving ones forward, with their columns of D).
        mode: ITERATE or LAGGED.
        accelerations: Compute a_free (forward).
        tol: The fixed point's tolerance (relative, module docstring).
        max_iter: Its iteration limit (and Newton's).
        normal_start: Where the lagged normal forces start in x.
        q: Configurations, (b, nq).
        joint_reactions: The trials' data.f of the friction joints, (b T, nj, 6).
        cut_reactions: The trials' cut-joint reactions, (b, T, n_cut, 6).
        states: x, (b, layout.size).
        bristles: (4, b, n).
        rows: g, (b, n, nv).
        solution: [a_0, D], (b, nF, 1 + nm).
        out: N [N], tau_f [N m] or [N], F [N], (3, b, n), written.
        friction_tau: (b, nv), written.
        a_free: (b, nF), written with accelerations.
        counts: [iterations, the largest count of a state, states without a fixed point, the largest change] of
            the call (the largest change NaN if a state's is), written.
    """
    n, b = params.shape[0], bristles.shape[1]
    friction_q, source, active = index[:n], index[n : 2 * n], index[2 * n : 2 * n + n_active]
    normal = out[0]
    counts[:] = 0.0
    if mode == LAGGED:
        for s in range(b):
            for k in range(n):
                normal[s, k] = states[s, normal_start + k]
    elif n:
        count = 1 + n_active
        qf, frictionless, updated = np.empty(n), np.empty(n), np.empty(n)
        projection, reactions = np.empty((n, 6, 6)), np.empty((count, n, 6))
        u0, u, derivative, gain = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6, n_active))
        x, step, matrix = np.empty(n_active), np.empty(n_active), np.empty((n_active, n_active))
        batch_iterations = 0
        largest = 0.0
        for s in range(b):
            _projected(params, friction_q, source, q, joint_reactions, cut_reactions, s, qf, projection, reactions,
                       u0, gain)
            split_state(params, u0, frictionless)
            if n_active == 0:
                normal[s] = frictionless
                continue
            if b == 1 and _single_state(params, u0, gain, active, frictionless, tol, max_iter, normal[s], x, u,
                                        updated, counts):
                break
            iterations, residual, stalled = _iterate_state(params, u0, gain, active, frictionless, tol, max_iter,
                                                           normal[s], x, u, updated)
            counts[0] += iterations
            batch_iterations = max(batch_iterations, iterations)
            if stalled:
                steps, residual = _newton_state(params, u0, gain, active, tol, max_iter, normal[s], residual, x, u,
                                                updated, derivative, matrix, step)
                counts[0] += steps
                if residual > tol:
                    normal[s] = frictionless
                    counts[2] += 1.0
            if largest == largest and (residual > largest or residual != residual):
                largest = residual
            counts[1] = batch_iterations
            counts[3] = largest
    _finish(params, active, accelerations, bristles, rows, solution, out, friction_tau, a_free)


@kernel
def _finish(params: np.ndarray, moving: np.ndarray, accelerations: bool, bristles: np.ndarray, rows: np.ndarray,
            solution: np.ndarray, out: np.ndarray, friction_tau: np.ndarray, a_free: np.ndarray) -> None:
    """The friction of the normal forces out[0] into out[1:], friction_tau and (accelerations) a_free."""
    n, nv = rows.shape[1], rows.shape[2]
    for s in range(out.shape[1]):
        friction_state(params, bristles[0, s], bristles[3, s], out[0, s], out[1, s], out[2, s])
        for j in range(nv):
            acc = 0.0
            for k in range(n):
                acc += out[1, s, k] * rows[s, k, j]
            friction_tau[s, j] = acc
        if accelerations:
            for f in range(a_free.shape[1]):
                acc = 0.0
                for j in range(len(moving)):
                    acc += solution[s, f, 1 + j] * out[0, s, moving[j]]
                a_free[s, f] = solution[s, f, 0] + acc


# ------------------------------------------------------------------------------------------------ Python side
class _Buffers:
    """The arrays the kernels of one batch size write (forward or inverse), allocated once.

    Like the record's arrays (workspace.py), they hold an evaluation's results until the next evaluation of the same
    batch size.
    """

    def __init__(self, b: int, n: int, nv: int, n_free: int, n_active: int, count: int, n_wrench: int,
                 n_cut: int) -> None:
        self.bristles = np.zeros((4, b, n))
        self.record_bristles = Bristles(*self.bristles)
        self.solution = np.zeros((b, n_free, 1 + n_active))
        self.trial_a = np.zeros((b * count, nv))
        self.trial_wrench = np.zeros((b * count, n_wrench, 6))
        self.trial_tau = np.zeros((b, count, nv))
        self.cut_reactions = np.zeros((b, count, n_cut, 6))
        self.out = np.zeros((3, b, n))
        self.friction_tau = np.zeros((b, nv))
        self.a_free = np.zeros((b, n_free))
        self.counts = np.zeros(4)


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
        self.layout = layout = assembly.layout
        self._z_start = layout.z.start
        self._normal_start = layout.normal.start
        n = friction.n
        # where each element's reaction is: a joint's data.f (its place among the friction joints) or a cut joint's
        source = np.zeros(n, dtype=np.int64)
        joints = np.asarray(assembly.joint_friction, dtype=np.int64)
        source[joints] = np.arange(len(joints))
        for c, (k, _) in enumerate(assembly.cut_friction):
            source[k] = -c - 1
        self._has_joints = len(joints) > 0
        friction_q = np.asarray(assembly.friction_q, dtype=np.int64)
        self._forward_index = np.concatenate([friction_q, source, self.moving])
        self._inverse_index = np.concatenate([friction_q, source, np.arange(n, dtype=np.int64)])
        self._dependent = np.asarray(assembly.dependent, dtype=np.int64)
        self._n_wrench = len(assembly.wrench_joints)
        self._n_cut = len(assembly.cut_friction)
        self._none3, self._none4 = np.zeros((0, 0, 6)), np.zeros((0, 0, 0, 6))
        self._buffers: dict[tuple[bool, int], _Buffers] = {}
        self._state_rows: dict[tuple[int, int], np.ndarray] = {}  # (b, trials) -> the state of each trial

    def _buffer(self, b: int, inverse: bool) -> _Buffers:
        """The kernels' arrays of batch size b."""
        buffers = self._buffers.get((inverse, b))
        if buffers is None:
            if len(self._buffers) > 8:
                self._buffers.clear()
            n = self.friction.n
            n_active = (n if self.loops.active else 0) if inverse else len(self.moving)
            buffers = self._buffers[inverse, b] = _Buffers(
                b, n, self.assembly.model.nv, self.assembly.n_free, n_active, 1 + n_active, self._n_wrench,
                self._n_cut)
        return buffers

    # ------------------------------------------------------------------------------------------------ reactions
    def _joint_reactions(self, record: Evaluation, a: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """data.f of the friction joints after rnea per trial, shape (b T, n_joint_friction, 6).

        Args:
            record: The evaluation (q, v).
            a: The trials' accelerations, (b T, nv), state by state.
            wrench: The trials' element and cut-joint wrenches, (b T, nW, 6).
        """
        if not self._has_joints:
            return self._none3
        b = record.batch
        trials = len(a) // b
        rows = self._state_rows.get((b, trials))
        if rows is None:
            if len(self._state_rows) > 8:
                self._state_rows.clear()
            rows = self._state_rows[b, trials] = np.repeat(np.arange(b), trials)
        return self.rigid.rnea(record, a, wrench, rows=rows, joints=self.assembly.friction_joints)

    # ------------------------------------------------------------------------------------------------ forward
    def forward(self, record: Evaluation, iterate: bool = True) -> np.ndarray:
        """The free accelerations with friction, and the friction in the record.

        Args:
            record: An evaluation with the kinematics, forces, bias, factor and rhs_free.
            iterate: Solve the normal forces (False: take the lagged ones of the state).

        Returns:
            a_F, shape (b, nF).
        """
        buffers = self._buffer(record.batch, False)
        trials = iterate or not self.layout.lagged
        loops = self.loops.active
        forward_trials(self.params, self.moving, record.states, self._z_start, record.friction_rows, record.v,
                       record.transfer, record.rhs_free, record.factor, record.a_known, record.wrench,
                       record.joint_tau, trials, loops, buffers.bristles, buffers.solution, buffers.trial_a,
                       buffers.trial_wrench, buffers.trial_tau)
        record.bristles = buffers.record_bristles
        reactions = self._none3
        if trials:
            if loops:
                self._loop_trials(record, buffers)
            reactions = self._joint_reactions(record, buffers.trial_a, buffers.trial_wrench)
        self._normal_forces(record, buffers, reactions, self._forward_index, len(self.moving),
                            ITERATE if trials else LAGGED, True)
        return buffers.a_free

    def _loop_trials(self, record: Evaluation, buffers: _Buffers) -> None:
        loop_trials(record.bias, buffers.trial_a, record.a_known, record.mass, buffers.trial_tau, self._dependent,
                    record.loop_solve, record.loop_wrench_matrix, record.wrench, record.cut_reaction_matrix,
                    buffers.trial_wrench, buffers.cut_reactions)

    # ------------------------------------------------------------------------------------------------ inverse
    def inverse(self, record: Evaluation, a: np.ndarray, reactions: np.ndarray | None = None) -> None:
        """The friction of a known motion (record.a_known = a, record.bias = rnea(q, v, a, f_ext)) in the record.

        Args:
            record: The evaluation.
            a: The accelerations, (b, nv).
            reactions: Without loops, the friction joints' reactions of that rnea, (b, nf, 6) (the friction does
                not change them); None: computed here.
        """
        buffers = self._buffer(record.batch, True)
        loops = self.loops.active
        inverse_trials(self.params, record.states, self._z_start, record.friction_rows, record.v,
                       np.ascontiguousarray(a, dtype=float), record.wrench, record.joint_tau, loops,
                       buffers.bristles, buffers.trial_a, buffers.trial_wrench, buffers.trial_tau)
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
            buffers: The kernels' arrays (the bristles, the solution, the cut-joint reactions of the trials).
            reactions: The trials' data.f of the friction joints, (b T, nj, 6).
            index: The kernel's index array (friction_solve).
            n_active: Number of the active elements.
            mode: ITERATE or LAGGED.
            accelerations: Compute the free accelerations (forward).
        """
        counts = buffers.counts
        friction_solve(self.params, index, n_active, mode, accelerations, self.tol, self.max_iter,
                       self._normal_start, record.q, reactions, buffers.cut_reactions, record.states,
                       buffers.bristles, record.friction_rows, buffers.solution, buffers.out, buffers.friction_tau,
                       buffers.a_free, counts)
        if counts[1]:  # the fixed point ran
            stats = self.stats
            stats.friction_iterations += int(counts[0])
            stats.friction_max_iterations = max(stats.friction_max_iterations, int(counts[1]))
            stats.friction_unconverged += int(counts[2])
            stats.friction_max_residual = max(stats.friction_max_residual, float(counts[3]))
        out = buffers.out
        record.normal, record.friction_torque, record.friction_force = out[0], out[1], out[2]
        record.friction_tau = buffers.friction_tau
