"""The friction-reaction loop: normal forces from the joint reactions, which depend on the friction.

The friction torque of element k is affine in its normal force, tau_k = -r_k (c_k N_k + sigma2 v_c,k) with
c = sigma0 z + sigma1 dz/dt, and the reactions are affine in the torques and accelerations. So:

- forward dynamics: only the friction of elements that move the free coordinates changes the accelerations (a
  prescribed joint's friction is taken by its drive); the accelerations are affine in the normal forces N_f of those
  elements, a = a_0 + D N_f, and so are all reactions (cut-joint reactions included), R = R_0 + B N_f;
- inverse dynamics (a known): the reactions depend on the friction only through the cut-joint reactions, R = R_0 +
  B N with every element active when there are loops, and not at all without loops.

1 + n_f reaction evaluations give R_0 and B exactly. The normal-force split is linear up to its norms, U = G(q) R
(:meth:`JointFriction.projection`), so the fixed point N = Psi(U_0 + G B N_f) runs on these small arrays from the
frictionless start N_f = 0 (deterministic: f(t, x) stays pure) until max |N_k+1 - N_k| <= tol (max |N_k| + 1 N)
(one state: tol (max |N_0| + 1 N), the frictionless normal forces N_0 setting the scale),
with Newton's method (analytic Jacobian) for the states where plain iteration does not contract. A state of a batch
that has converged is not iterated further. A trial state without a fixed point (an implicit solver's, far off the
bristles' physical range) gets a deterministic, finite answer: the normal forces of the frictionless reactions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .state import EvaluationStats

if TYPE_CHECKING:
    from .assembly import Assembly
    from .rigid_body import RigidBody
    from .solve import ReducedSolve
    from .workspace import Evaluation

__all__ = ["FrictionLoop"]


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
        self.friction = assembly.friction
        self.moving = assembly.friction_moving_index
        self.tol, self.max_iter = assembly.friction_tol, assembly.friction_max_iter
        self.loops = rigid.loop_reactions
        self.layout = assembly.layout
        # every friction element on a joint (none on a cut joint): the rnea reactions are all of them, in order
        self._all_joints = not assembly.cut_friction and np.array_equal(assembly.joint_friction,
                                                                          np.arange(self.friction.n))
        self._state_rows: dict[tuple[int, int], np.ndarray] = {}  # (b, trials) -> the state of each trial
        # without loops the friction rows g and T (a selection) are constant: T^T g of the moving elements, once
        self._g_t = None if self.loops.active else (assembly.friction_rows[self.moving] @ assembly.selection).T

    # ------------------------------------------------------------------------------------------------ reactions
    def reactions(self, record: Evaluation, a: np.ndarray, tau: np.ndarray | None) -> np.ndarray:
        """Reaction wrenches of every friction element for trial accelerations and joint forces.

        Joints: data.f after rnea with the element and cut-joint wrenches; cut joints: their reaction lambda, in the
        cut frame's axes. With loops, the multipliers of a trial come from its residual M (a - a_known) + bias - tau.

        Args:
            record: The evaluation.
            a: Trial accelerations, shape (b, T, nv).
            tau: Trial joint forces (drives and friction), shape (b, T, nv); only loops need them (None without).

        Returns:
            Reactions [f, m], shape (b, T, nf, 6).
        """
        asm = self.assembly
        b, trials = a.shape[:2]
        if self.loops.active:
            assert tau is not None
            residual = record.bias[:, None] + ((a - record.a_known[:, None]) @ record.mass) - tau
            multipliers = (residual[..., asm.dependent] @ record.loop_solve)  # (b, T, rows)
            cut = (record.loop_wrench_matrix[:, None] @ multipliers[:, :, None, :, None])[..., 0]
            wrench = (record.wrench[:, None] + cut).reshape(b * trials, *record.wrench.shape[1:])
        else:  # every trial has the element wrenches of its state
            wrench = np.repeat(record.wrench, trials, axis=0)
        if self._all_joints:
            return self._joint_reactions(record, a, wrench).reshape(b, trials, -1, 6)
        out = np.zeros((b, trials, self.friction.n, 6))
        if self.loops.active:
            for c, (k, _) in enumerate(asm.cut_friction):
                out[:, :, k] = (multipliers @ record.cut_reaction_matrix[:, c].transpose(0, 2, 1))
        if len(asm.joint_friction):
            out[:, :, asm.joint_friction] = self._joint_reactions(record, a, wrench).reshape(b, trials, -1, 6)
        return out

    def _joint_reactions(self, record: Evaluation, a: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """data.f of the friction joints after rnea per trial, shape (b T, n_joint_friction, 6)."""
        b, trials = a.shape[:2]
        rows = self._state_rows.get((b, trials))
        if rows is None:
            if len(self._state_rows) > 8:
                self._state_rows.clear()
            rows = self._state_rows[b, trials] = np.repeat(np.arange(b), trials)
        return self.rigid.rnea(record, a.reshape(b * trials, -1), wrench, rows=rows,
                               joints=self.assembly.friction_joints)

    # ------------------------------------------------------------------------------------------------ forward
    def forward(self, record: Evaluation, iterate: bool = True) -> np.ndarray:
        """The free accelerations with friction, and the friction in the record.

        Args:
            record: An evaluation with the kinematics, forces, bias, factor and rhs_free.
            iterate: Solve the normal forces (False: take the lagged ones of the state).

        Returns:
            a_F, shape (b, nF).
        """
        friction, layout, moving = self.friction, self.layout, self.moving
        z = record.states[:, layout.z]
        rows = record.friction_rows
        bristles = friction.bristle((rows @ record.v[..., None])[..., 0], z)
        record.bristles = bristles
        unit = friction.unit_torque(bristles)[:, moving]  # of the moving elements
        base = friction.viscous_torque(bristles)  # the friction torque at N = 0
        rows_moving = rows[:, moving]
        g_t = self._g_t  # (b, nF, n_f) or (nF, n_f): T^T g of the moving elements
        if g_t is None:
            g_t = (rows_moving @ record.transfer).transpose(0, 2, 1)
        columns = np.concatenate([record.rhs_free[..., None] + g_t @ base[:, moving, None], g_t * unit[:, None, :]],
                                 axis=-1)
        solution = self.solve.solve(record.factor, columns)  # (b, nF, 1 + n_f)
        a_base, direction = solution[..., 0], solution[..., 1:]
        if layout.lagged and not iterate:
            normal = record.states[:, layout.normal].copy()
        else:
            trial_free = np.concatenate([a_base[:, None, :], a_base[:, None, :] + direction.transpose(0, 2, 1)], axis=1)
            trial_a = record.a_known[:, None, :] + trial_free @ record.transfer.transpose(0, 2, 1)
            trial_tau = None
            if self.loops.active:  # the multipliers of the trials need their joint forces
                tau_base = record.joint_tau + (base[:, None, :] @ rows)[:, 0, :]
                trial_tau = np.repeat(tau_base[:, None, :], 1 + len(moving), axis=1)
                trial_tau[:, 1:] += rows_moving * unit[..., None]
            reactions = self.reactions(record, trial_a, trial_tau)
            normal = self._normal_forces(record, reactions[:, 0], reactions[:, 1:] - reactions[:, :1], moving)
        self._friction(record, z, normal)
        return a_base + (direction @ normal[:, moving, None])[..., 0]

    def _friction(self, record: Evaluation, z: np.ndarray, normal: np.ndarray) -> None:
        assert record.bristles is not None
        record.normal = normal
        record.friction_torque, record.friction_force = self.friction.torques(record.bristles, z, normal)
        record.friction_tau = (record.friction_torque[:, None, :] @ record.friction_rows)[:, 0, :]

    # ------------------------------------------------------------------------------------------------ inverse
    def inverse(self, record: Evaluation, a: np.ndarray, reactions: np.ndarray | None = None) -> None:
        """The friction of a known motion (record.a_known = a, record.bias = rnea(q, v, a, f_ext)) in the record.

        Args:
            record: The evaluation.
            a: The accelerations, (b, nv).
            reactions: Without loops, the friction joints' reactions of that rnea, (b, nf, 6) (the friction does
                not change them); None: computed here.
        """
        asm, friction = self.assembly, self.friction
        z = record.states[:, asm.layout.z]
        rows = record.friction_rows
        bristles = friction.bristle((rows @ record.v[..., None])[..., 0], z)
        record.bristles = bristles
        active = np.arange(friction.n) if self.loops.active else np.zeros(0, dtype=int)
        trial_tau = None
        if self.loops.active:  # the multipliers of the trials need their joint forces
            unit = friction.unit_torque(bristles)
            tau_base = record.joint_tau + (friction.viscous_torque(bristles)[:, None, :] @ rows)[:, 0, :]
            trial_tau = np.repeat(tau_base[:, None, :], 1 + len(active), axis=1)
            trial_tau[:, 1:] += rows[:, active] * unit[:, active, None]
        if reactions is None:
            trials = self.reactions(record, np.repeat(a[:, None, :], 1 + len(active), axis=1), trial_tau)
        else:
            trials = reactions[:, None]
        normal = self._normal_forces(record, trials[:, 0], trials[:, 1:] - trials[:, :1], active)
        self._friction(record, z, normal)

    # ------------------------------------------------------------------------------------------------ fixed point
    def _normal_forces(self, record: Evaluation, base: np.ndarray, slopes: np.ndarray,
                       active: np.ndarray) -> np.ndarray:
        """Solve N = Psi(R_0 + B N_active) for the normal forces of all friction elements, shape (b, nf).

        Args:
            record: The evaluation (q).
            base: R_0, shape (b, nf, 6).
            slopes: B per unit normal force of each active element, shape (b, n_active, nf, 6).
            active: Indices of the active elements.
        """
        friction, stats, tol = self.friction, self.stats, self.tol
        projection = friction.fixed_projection  # (nf, 6, 6) or (b, nf, 6, 6)
        if projection is None:
            projection = friction.projection(record.q[:, self.assembly.friction_q])
        u0 = (projection @ base[..., None])[..., 0]  # (b, nf, 6)
        b, n_active = len(base), len(active)
        frictionless = friction.normal_from_projection(u0)
        if n_active == 0:
            return frictionless
        gain = projection @ slopes.transpose(0, 2, 3, 1)  # (b, nf, 6, n_active): dU/dN_active
        if b == 1:
            converged = self._single(u0, gain, active, frictionless)
            if converged is not None:
                return converged

        def split(values: np.ndarray, index: np.ndarray) -> np.ndarray:
            return friction.normal_from_projection(u0[index] + (gain[index] @ values[:, None, :, None])[..., 0])

        normal = frictionless.copy()
        active_states = np.ones(b, dtype=bool)  # still iterating by fixed point
        stalled = np.zeros(b, dtype=bool)  # handed over to Newton
        residual = np.zeros(b)
        iteration = 0
        while active_states.any() and iteration < self.max_iter:
            iteration += 1
            index = np.flatnonzero(active_states) if not active_states.all() else np.arange(b)
            updated = split(normal[index][:, active], index)
            change = np.max(np.abs(updated - normal[index]), axis=1) / (np.max(np.abs(normal[index]), axis=1) + 1.0)
            growing = change > 0.5 * residual[index]  # not contracting: this state goes to Newton
            normal[index] = updated
            residual[index] = change
            stats.friction_iterations += len(index)
            converged = change <= tol
            handover = ~converged & growing & (iteration >= 4)
            stalled[index[handover]] = True
            active_states[index[converged | handover]] = False
        stalled |= active_states  # the iteration limit
        if stalled.any():
            self._newton(normal, u0, gain, active, np.flatnonzero(stalled), residual)
            failed = residual > tol
            normal[failed] = frictionless[failed]
            stats.friction_unconverged += int(np.sum(failed))
        stats.friction_max_iterations = max(stats.friction_max_iterations, iteration)
        stats.friction_max_residual = max(stats.friction_max_residual, float(residual.max()))
        return normal

    def _single(self, u0: np.ndarray, gain: np.ndarray, active: np.ndarray, start: np.ndarray) -> np.ndarray | None:
        """The fixed point of one state on flat arrays (a dozen numpy calls per iteration).

        Returns:
            N, shape (1, nf); None if the iteration does not contract (the batch path's Newton takes over).
        """
        friction, stats, tol = self.friction, self.stats, self.tol
        u_flat = u0.reshape(-1)
        gain_flat = gain.reshape(-1, gain.shape[-1])
        normal = start[0]
        every = len(active) == len(normal)  # then N_active is N
        previous = np.inf
        scale = 1.0 / (float(normal.max()) + 1.0)  # N > 0: the frictionless normal forces set the scale
        iteration = 0
        while iteration < self.max_iter:
            iteration += 1
            updated = friction.normal_flat(u_flat + gain_flat @ (normal if every else normal[active]))
            change = float(np.abs(updated - normal).max()) * scale
            normal = updated
            if change <= tol:
                stats.friction_iterations += iteration
                stats.friction_max_iterations = max(stats.friction_max_iterations, iteration)
                stats.friction_max_residual = max(stats.friction_max_residual, change)
                return normal[None, :]
            if iteration >= 4 and change > 0.5 * previous:
                break
            previous = change
        stats.friction_iterations += iteration
        return None

    def _newton(self, normal: np.ndarray, u0: np.ndarray, gain: np.ndarray, active: np.ndarray, index: np.ndarray,
                residual: np.ndarray) -> None:
        """Newton's method on G(N_a) = N_a - Psi_a(N_a) per state, with dPsi/dN_a = dN/dU G B (analytic).

        A state leaves the iteration when it has converged, or when its step is singular or not finite.
        """
        friction, n_active = self.friction, len(active)
        x = normal[index][:, active].copy()
        going = np.ones(len(index), dtype=bool)
        identity = np.eye(n_active)
        for _ in range(self.max_iter):
            rows = np.flatnonzero(going)
            if not len(rows):
                break
            at = index[rows]
            u = u0[at] + (gain[at] @ x[rows][:, None, :, None])[..., 0]
            g = x[rows] - friction.normal_from_projection(u)[:, active]
            slope = (friction.normal_derivative(u)[:, active, None, :] @ gain[at][:, active])[:, :, 0, :]
            for r, row in enumerate(rows):
                try:
                    step = np.linalg.solve(identity - slope[r], g[r])
                except np.linalg.LinAlgError:
                    going[row] = False
                    continue
                candidate = np.maximum(x[row] - step, 0.0)
                if not np.all(np.isfinite(candidate)):
                    going[row] = False
                    continue
                x[row] = candidate
            rows = rows[going[rows]]
            if not len(rows):
                break
            self.stats.friction_iterations += len(rows)
            at = index[rows]
            updated = friction.normal_from_projection(u0[at] + (gain[at] @ x[rows][:, None, :, None])[..., 0])
            change = np.max(np.abs(updated[:, active] - x[rows]), axis=1) / (np.max(np.abs(updated), axis=1) + 1.0)
            normal[at] = updated
            residual[at] = change
            going[rows[change <= self.tol]] = False
