"""The stages of a forward evaluation: the concerns' kernels composed between two pinocchio passes.

An evaluation of b states calls pinocchio from Python (per state integrate, forwardKinematics and crba; rnea for
the bias, whose placements and data.f are kept: the friction trials' reactions are their exact increments,
reaction_increments.py, and need no rnea of their own; without loops one pass per state, crba and an rnea without
the external wrenches, whose increments give the bias), and kernels between those passes.
A kernel's call costs its dispatch (numba unboxes every argument: 0.07-0.1 us each, 1.8 us for 15 arrays) and the
Python that gathers its arguments, which cost as much as the arithmetic of these small systems (nv = 13-23). So the
kernels that follow each other with no pinocchio pass between them run as one stage kernel, over the arrays of one
batch size allocated once (:class:`ForwardPlan`):

    forward_stage     after the element forces (without loops: the single pass's wrench increments give the bias,
                      reaction_increments.wrench_increments; with loops after the bias rnea): reduced_stage, the
                      trials' reactions as increments of the bias rnea (reaction_increments.py; models whose motion
                      subspaces are not constant stop here for an rnea per trial), solved_stage and, without
                      loops (no loop reactions between), derivative_stage
    reduced_stage     M_F = L L^T (solve.py), rhs_F = T^T (tau - b) (derivative.py), the bristles and the free
                      accelerations a_F = a_0 + D N_m with the friction trials (friction_loop.forward_trials; with
                      loops the trials' multipliers, loop_trials)
    solved_stage      after the trials' reactions: the normal forces and the friction (friction_loop.friction_solve),
                      a = a_known + T a_F, the residual r and the drive loads (derivative.py)
    derivative_stage  after the loop reactions: the free-flyers' J_exp6 (derivative.exp_jacobians), the dissipated
                      and delivered powers (forces.py, the elements' sums; friction) and x' (state_derivative)

Without friction elements the same kernels run with n = 0: the "trials" are the one solve M_F a_F = rhs_F, and the
friction arrays are empty. Each stage is one code path for one state, a Jacobian's columns and Radau's stage batches.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from .derivative import accelerations_and_residual, exp_jacobians, reduced_rhs, state_derivative
from .elements.drives import delivered_power
from .elements.friction import friction_powers
from .forces import DISSIPATION, PATCH, SLIP_RATE, WINCH_POWER, element_column, element_sum, point_element_forces
from .friction_loop import (
    ITERATE,
    LAGGED,
    buffer_fields,
    forward_trials,
    friction_solve,
    loop_trials,
    tally_counts,
)
from .jit import kernel
from .packed import PACKED, Pack, f1, f2, f3, f4, i1, i2, pack, u1, u2
from .reaction_increments import reaction_increments, wrench_increments
from .rigid_body import open_reads, state_copies
from .solve import ReducedSolve, reduced_cholesky

if TYPE_CHECKING:
    from .assembly import Assembly
    from .derivative import Derivative
    from .forces import ElementForces, _Outputs
    from .friction_loop import FrictionLoop, _Buffers
    from .rigid_body import RigidBody
    from .workspace import Evaluation, Workspace

__all__ = ["ForwardPlan", "derivative_stage", "forward_stage", "reduced_stage", "solved_stage"]


# ---------------------------------------------------------------------------------------------------- kernels
REDUCED, SOLVED, DERIVED, NOT_DEFINITE, DIVERGED, SINGULAR = range(6)  # how forward_stage ended (its first result)


@kernel
def forward_stage(mass: np.ndarray, transfer: np.ndarray, free: np.ndarray, derivative_index: np.ndarray,
                  loops: bool, joint_tau: np.ndarray, bias: np.ndarray, factor: np.ndarray, rhs_free: np.ndarray,
                  params: np.ndarray, friction_index: np.ndarray, layout: np.ndarray, rows: np.ndarray,
                  v: np.ndarray, a_known: np.ndarray, wrench: np.ndarray, trials: bool,
                  flat: np.ndarray, dependent: np.ndarray, loop_solve: np.ndarray, loop_wrench_matrix: np.ndarray,
                  cut_reaction_matrix: np.ndarray, single: bool, keep: bool, unforced_tau: np.ndarray,
                  unforced_forces: np.ndarray, increments: bool, tree: np.ndarray, subspace: np.ndarray,
                  inertia: np.ndarray, wrench_joints: np.ndarray, base_placement: np.ndarray,
                  base_forces: np.ndarray, world: bool, friction_joints: np.ndarray, composed: np.ndarray,
                  trial_out: np.ndarray, no_reactions: np.ndarray, n_active: int, mode: int, tol: float,
                  max_iter: int, q: np.ndarray, totals: np.ndarray, a: np.ndarray, residual: np.ndarray,
                  drive_load: np.ndarray, derivative: bool, dq: np.ndarray, exp_jacobian: np.ndarray,
                  element_out: np.ndarray, element_index: np.ndarray, drive_loads: bool,
                  drive_dissipation: np.ndarray, drive_power: np.ndarray, dissipated: np.ndarray,
                  delivered: np.ndarray, power: np.ndarray, states: np.ndarray, shared: np.ndarray,
                  motion: np.ndarray, xdot: np.ndarray) -> tuple[int, int, int]:
    """From the bias (or, single, the single pass's rnea without wrenches) to a, r, r_P and x' (module docstring).

    single: the bias rnea(q, v, a_known, f_ext) and (keep) its data.f into base_forces as the wrenches' exact
    increments of rnea(q, v, a_known, 0) (unforced_tau, unforced_forces; reaction_increments.wrench_increments, on
    the oMi of base_placement); else bias holds it already (RigidBody.rnea_pass, which kept base_placement and
    base_forces). Then :func:`reduced_stage`, and with increments (constant motion subspaces: RigidBody.increments)
    the trials' reactions of the friction joints as increments of that rnea (reaction_increments, into trial_out)
    and :func:`solved_stage`; without increments, the trials' reactions need an rnea each and the kernel stops
    after the trials (REDUCED). Then with derivative (no loops: no loop reactions come between)
    :func:`derivative_stage` into xdot. The arguments are those of the stages, the record's states, shared columns,
    motion and x' last (ForwardStages binds the others once per plan: they are the plan's arrays).

    Returns:
        (REDUCED, -1, 0), (SOLVED, -1, 0) or with derivative (DERIVED, -1, 0), (NOT_DEFINITE, state, pivot) of the
        first state whose M_F is not positive definite, (DIVERGED, -1, 0) when a_F is not finite (a, r and r_P are
        then not computed), or (SINGULAR, state, 0) of the first state whose free-flyer rate is singular.
    """
    if single:
        wrench_increments(tree, subspace, base_placement, wrench, wrench_joints, unforced_tau, unforced_forces, keep,
                          bias, base_forces)
    state, pivot = reduced_stage(mass, transfer, free, derivative_index, loops, joint_tau, bias, factor, rhs_free,
                                 params, friction_index, layout, states, rows, v, a_known, wrench, trials, flat,
                                 dependent, loop_solve, loop_wrench_matrix, cut_reaction_matrix, shared)
    if state >= 0:
        return NOT_DEFINITE, state, pivot
    reactions = no_reactions
    if trials and friction_joints.shape[0] > 0:
        if not increments:
            return REDUCED, -1, 0
        fields = buffer_fields(flat, layout)
        trial_a = fields[2]
        reaction_increments(tree, subspace, inertia, base_placement, base_forces, trial_a, fields[3], wrench_joints,
                            loops, friction_joints, trial_a.shape[0] // mass.shape[0], trial_out, a_known, wrench, 0,
                            composed, world)
        reactions = trial_out
    if solved_stage(params, friction_index, layout, n_active, mode, tol, max_iter, q, reactions, states, rows, flat,
                    totals, a_known, transfer, derivative_index, loops, bias, mass, joint_tau, a, residual,
                    drive_load):
        if not derivative:
            return SOLVED, -1, 0
        singular = derivative_stage(v, dq, derivative_index, exp_jacobian, flat, layout, element_out, element_index,
                                    drive_loads, drive_dissipation, drive_power, drive_load, dissipated, delivered,
                                    power, shared, motion, xdot)
        return (DERIVED, -1, 0) if singular < 0 else (SINGULAR, singular, 0)
    return DIVERGED, -1, 0


# The kinds of forward_stage's bound arguments, in its order (packed.py): forward_bound unpacks them.
FORWARD_KINDS = (
    "f3", "f3", "i1", "i1", "b_", "f2", "f2", "f3", "f2", "f2", "i1", "i1", "f3", "f2", "f2", "f3", "b_", "f1", "i1",
    "f3", "f4", "f4", "b_", "b_", "f2", "f3", "b_", "i2", "f2", "f2", "i1", "f3", "f3", "b_", "i1", "f3", "f3", "f3",
    "n_", "n_", "x_", "n_", "f2", "f1", "f2", "f2", "f2", "b_", "f2", "f4", "f2", "i1", "b_", "f1", "f1", "f1", "f1",
    "f1",
    # the prologue's (forward_bound): its flags, open_reads' but with_mass and M, point_element_forces' but the
    # states, the rotations, translations, velocities (open_reads') and the wrenches (forward_stage's)
    "b_", "b_", "i1", "u1", "f3", "f3", "i1", "f4", "f3", "f3", "i1", "f1", "f2", "u2",
    # and of one state the single pass's copies out of the Data (rigid_body.state_copies): its flag, the views
    "b_", "f2", "f2", "f2", "f1", "f2",
)


@kernel
def forward_bound(addresses: np.ndarray, shapes: np.ndarray, integers: np.ndarray, numbers: np.ndarray,
                  states: np.ndarray, shared: np.ndarray, motion: np.ndarray, xdot: np.ndarray) -> tuple[int, int, int]:
    """:func:`forward_stage` with its bound arguments packed (packed.pack of FORWARD_KINDS): one dispatch of 8.

    With the prologue (the single pass without shared states, ForwardStages.run), first the kernels that the
    pass and the element forces left to it, which no pinocchio call separates from forward_stage: of one state
    the copies out of pinocchio's Data (rigid_body.state_copies), the points' joints and M's mirror
    (rigid_body.open_reads) and, with point elements, their forces and wrenches (forces.point_element_forces).
    """
    A, S, I = addresses, shapes, integers  # noqa: N806, E741 (the pack's three arrays, read 72 times)
    if I[11] != 0:
        if I[13] != 0:  # (into M, the pass's oMi and data.v, and the unforced rnea's tau and data.f)
            state_copies(f2(A, S, 58), f2(A, S, 59), f2(A, S, 60), f1(A, S, 61), f2(A, S, 62), f3(A, S, 0),
                         f3(A, S, 48), f3(A, S, 49), f2(A, S, 20), f3(A, S, 21), 0, True)
        rotation, translation, joint_velocity = f4(A, S, 51), f3(A, S, 52), f3(A, S, 53)
        open_reads(i1(A, S, 46), u1(A, S, 47), True, f3(A, S, 48), f3(A, S, 49), i1(A, S, 50), rotation,
                   translation, joint_velocity, f3(A, S, 0))
        if I[12] != 0:
            point_element_forces(rotation, translation, joint_velocity, states, i1(A, S, 54), f1(A, S, 55),
                                 f2(A, S, 56), u2(A, S, 57), f3(A, S, 14), False)
    return forward_stage(
        f3(A, S, 0), f3(A, S, 1), i1(A, S, 2), i1(A, S, 3), I[0] != 0, f2(A, S, 4), f2(A, S, 5), f3(A, S, 6),
        f2(A, S, 7), f2(A, S, 8), i1(A, S, 9), i1(A, S, 10), f3(A, S, 11), f2(A, S, 12), f2(A, S, 13), f3(A, S, 14),
        I[1] != 0, f1(A, S, 15), i1(A, S, 16), f3(A, S, 17), f4(A, S, 18), f4(A, S, 19), I[2] != 0, I[3] != 0,
        f2(A, S, 20), f3(A, S, 21), I[4] != 0, i2(A, S, 22), f2(A, S, 23), f2(A, S, 24), i1(A, S, 25), f3(A, S, 26),
        f3(A, S, 27), I[5] != 0, i1(A, S, 28), f3(A, S, 29), f3(A, S, 30), f3(A, S, 31), I[6], I[7], numbers[0],
        I[8], f2(A, S, 32), f1(A, S, 33), f2(A, S, 34), f2(A, S, 35), f2(A, S, 36), I[9] != 0, f2(A, S, 37),
        f4(A, S, 38), f2(A, S, 39), i1(A, S, 40), I[10] != 0, f1(A, S, 41), f1(A, S, 42), f1(A, S, 43),
        f1(A, S, 44), f1(A, S, 45), states, shared, motion, xdot)


@kernel
def reduced_stage(mass: np.ndarray, transfer: np.ndarray, free: np.ndarray, derivative_index: np.ndarray,
                  loops: bool, joint_tau: np.ndarray, bias: np.ndarray, factor: np.ndarray, rhs_free: np.ndarray,
                  params: np.ndarray, friction_index: np.ndarray, layout: np.ndarray, states: np.ndarray,
                  rows: np.ndarray, v: np.ndarray, a_known: np.ndarray, wrench: np.ndarray, trials: bool,
                  flat: np.ndarray, dependent: np.ndarray, loop_solve: np.ndarray, loop_wrench_matrix: np.ndarray,
                  cut_reaction_matrix: np.ndarray, shared: np.ndarray) -> tuple[int, int]:
    """The reduced factor and right-hand side, and the friction trials (module docstring).

    shared: per state what it shares with state 0, or (0,) (a state with state 0's configuration takes its factor).

    Returns:
        (state, pivot) of the first state whose M_F is not positive definite (nothing else is computed), or (-1, 0).
    """
    state, pivot = reduced_cholesky(mass, transfer, free, loops, shared, factor)
    if state >= 0:
        return state, pivot
    reduced_rhs(joint_tau, bias, transfer, derivative_index, loops, rhs_free)
    forward_trials(params, friction_index, layout, states, rows, v, transfer, rhs_free, factor, a_known, wrench,
                   joint_tau, trials, loops, flat)
    if trials and loops:
        loop_trials(layout, bias, a_known, mass, dependent, loop_solve, loop_wrench_matrix, wrench,
                    cut_reaction_matrix, flat)
    return -1, 0


@kernel
def solved_stage(params: np.ndarray, friction_index: np.ndarray, layout: np.ndarray, n_active: int, mode: int,
                 tol: float, max_iter: int, q: np.ndarray, joint_reactions: np.ndarray, states: np.ndarray,
                 rows: np.ndarray, flat: np.ndarray, totals: np.ndarray, a_known: np.ndarray, transfer: np.ndarray,
                 derivative_index: np.ndarray, loops: bool, bias: np.ndarray, mass: np.ndarray,
                 joint_tau: np.ndarray, a: np.ndarray, residual: np.ndarray, drive_load: np.ndarray) -> bool:
    """The normal forces, the friction and a_F, then a, the residual r and the drive loads r_P (module docstring).

    The fixed point's counts are added to totals (EvaluationStats.friction).

    Returns:
        Whether a_F is finite (else a, r and r_P are not computed: the state diverged).
    """
    friction_solve(params, friction_index, layout, n_active, mode, True, tol, max_iter, q, joint_reactions, states,
                   rows, flat)
    fields = buffer_fields(flat, layout)
    tally_counts(fields[9], totals)
    return accelerations_and_residual(a_known, transfer, derivative_index, fields[8], loops, bias, mass, joint_tau,
                                      fields[7], a, residual, drive_load)


@kernel
def derivative_stage(v: np.ndarray, dq: np.ndarray, derivative_index: np.ndarray, exp_jacobian: np.ndarray,
                     flat: np.ndarray, layout: np.ndarray, element_out: np.ndarray, element_index: np.ndarray,
                     drive_loads: bool, drive_dissipation: np.ndarray, drive_power: np.ndarray,
                     prescribed_load: np.ndarray, dissipated: np.ndarray, delivered: np.ndarray, power: np.ndarray,
                     shared: np.ndarray, motion: np.ndarray, xdot: np.ndarray) -> int:
    """The free-flyers' J_exp6, the powers of b states and their x' (derivative.state_derivative) into xdot.

        P_dissipated = P_supports + P_lines (+ P_drives) + sum_k F_k v_c,k       (forces.element_sum; the friction)
        P_delivered = sum_P tau_P dq_dr,P/dt + P_drives + P_winches              (drives.delivered_power)

    Args:
        v: The record's velocities, (b, nv).
        dq: The record's increments, (b, nv).
        derivative_index: Derivative.index.
        exp_jacobian: J_exp6 of each free-flyer's increments, (b, k, 6, 6), written.
        flat: The friction loop's buffer (bristles, friction forces, a_F).
        layout: Its layout.
        element_out: The point elements' outputs (forces.py), (b, END).
        element_index: ElementForces.index.
        drive_loads: Whether flexible or force drives or damped joints act.
        drive_dissipation: Their dissipated power [W], (b,).
        drive_power: Their delivered power [W], (b,).
        prescribed_load: The prescribed drives' loads [N] or [N m], (b, nP).
        dissipated: The dissipated power [W], (b,), written.
        delivered: The delivered power [W], (b,), written.
        power: Scratch, (b,).
        shared: What each state shares with state 0 (record.shared), or (0,) (derivative.exp_jacobians).
        motion: The prescribed drives' motion, (3, b, nP).
        xdot: x', (b, layout.size), written.

    Returns:
        -1, or the first state whose free-flyer rate is singular.
    """
    exp_jacobians(dq, derivative_index, shared, exp_jacobian)
    fields = buffer_fields(flat, layout)
    bristles, friction_out, a_free = fields[0], fields[6], fields[8]
    element_sum(element_out, element_index, DISSIPATION, drive_dissipation, drive_loads, dissipated)
    if bristles.shape[2]:
        friction_powers(friction_out[2], bristles[0], power)
        for i in range(len(power)):
            dissipated[i] = dissipated[i] + power[i]
    element_column(element_out, element_index, WINCH_POWER, power)
    delivered_power(prescribed_load, motion, drive_power, power, delivered)
    slip_rate = element_out[:, element_index[SLIP_RATE] : element_index[PATCH]]
    return state_derivative(v, a_free, derivative_index, exp_jacobian, bristles[1], slip_rate, dissipated, delivered,
                            xdot)


# The kinds of derivative_stage's bound arguments (packed.py): derivative_bound unpacks them.
DERIVATIVE_KINDS = ("f2", "f2", "i1", "f4", "f1", "i1", "f2", "i1", "b_", "f1", "f1", "f2", "f1", "f1", "f1")


@kernel
def derivative_bound(addresses: np.ndarray, shapes: np.ndarray, integers: np.ndarray, shared: np.ndarray,
                     motion: np.ndarray, xdot: np.ndarray) -> int:
    """:func:`derivative_stage` with its bound arguments packed (packed.pack of DERIVATIVE_KINDS)."""
    A, S = addresses, shapes  # noqa: N806 (the pack's arrays)
    return derivative_stage(f2(A, S, 0), f2(A, S, 1), i1(A, S, 2), f4(A, S, 3), f1(A, S, 4), i1(A, S, 5),
                            f2(A, S, 6), i1(A, S, 7), integers[0] != 0, f1(A, S, 8), f1(A, S, 9), f2(A, S, 10),
                            f1(A, S, 11), f1(A, S, 12), f1(A, S, 13), shared, motion, xdot)


# ---------------------------------------------------------------------------------------------------- arrays
class ForwardPlan:
    """The arrays of the forward evaluations of one batch size b, allocated once, and the stages' constants.

    The record's arrays (Workspace.allocate), the point elements' outputs, the friction loop's buffer and the
    reduced equations' arrays: the forward path writes only these (a record is valid until the next evaluation of
    the same batch size).
    """

    def __init__(self, assembly: Assembly, workspace: Workspace, forces: ElementForces, friction_loop: FrictionLoop,
                 derivative: Derivative, b: int) -> None:
        nv, n_free = assembly.model.nv, assembly.n_free
        self.arrays = workspace.allocate(b)
        self.elements: _Outputs = forces.new_outputs(b)
        self.friction: _Buffers = friction_loop.new_buffers(b, False)
        self.bias, self.a, self.residual = np.empty((b, nv)), np.empty((b, nv)), np.empty((b, nv))
        self.factor, self.rhs_free = np.zeros((b, n_free, n_free)), np.empty((b, n_free))
        self.drive_load = np.empty((b, len(assembly.drives.prescribed)))
        self.exp_jacobian = np.empty((b, derivative.n_flyers, 6, 6))
        self.dissipated, self.delivered, self.power = np.empty(b), np.empty(b), np.empty(b)
        nj, trials = assembly.model.njoints, 1 + len(friction_loop.moving)
        self.base = (np.empty((b, nj, 12)), np.empty((b, nj, 6)))  # the bias rnea's liMi and data.f per state
        self.trial_out = np.empty((b * trials, len(assembly.friction_joints), 6))  # the trials' reactions
        self.composed = np.empty((b, nj, 12))  # the oMi that the trials' increments compose (or copy)
        # (trials, keep, derivative, prologue) -> the arguments
        self.bound: dict[tuple[bool, bool, bool, bool], _Bound] = {}




class _Bound(NamedTuple):
    """The stage kernels' arguments of one plan, gathered once (ForwardStages._arguments), and what they hold."""

    unforced: tuple[np.ndarray, np.ndarray, np.ndarray] | None  # the single pass's buffers they were gathered with
    mass: np.ndarray  # the record's M they were gathered with (the plan's)
    base: tuple[np.ndarray, np.ndarray] | None  # record.rnea_base
    fields: dict[str, Any]  # the record's fields of the results: the plan's arrays (and the friction loop's)
    forward: Any  # forward_stage's but the states (a tuple)
    solved: tuple[Any, Any]  # solved_stage's before the reactions and states, and after (tuples)
    derivative: Any  # derivative_stage's but shared, motion and x' (a tuple)
    packed_forward: Pack | None  # forward's packed (forward_bound; None with NUMBA_DISABLE_JIT)
    packed_derivative: Pack | None  # derivative's packed (derivative_bound)
    prologue: tuple[Any, Any, Any]  # open_reads', state_copies' (one state) and point_element_forces' (but two)


class _Constants:
    """What the stage kernels read of the system, bound once: the tree tables, the joints, and empty stand-ins."""

    def __init__(self, rigid: RigidBody, assembly: Assembly) -> None:
        tables, nv = rigid.tables, assembly.model.nv
        self.tree = np.zeros((0, 3), dtype=np.int64) if tables is None else tables.tree
        self.subspace = np.zeros((0, 6)) if tables is None else tables.subspace
        self.inertia = np.zeros((0, 10)) if tables is None else tables.inertia
        self.wrench_joints = rigid.wrench_joints
        self.friction_joints = np.asarray(assembly.friction_joints, dtype=np.int64)
        self.no_tau, self.no_forces = np.zeros((0, nv)), np.zeros((0, 0, 6))  # (no single pass)
        self.not_shared = np.zeros(0, dtype=np.int64)  # (record.shared None)


class ForwardStages:
    """The forward evaluation of a record from its kinematics and element forces on: the stages and the passes.

    Args:
        assembly: The built system.
        rigid: Its pinocchio passes.
        forces: Its element forces.
        friction_loop: Its friction loop.
        derivative: Its reduced equations and derivative assembly.
        workspace: Its record arrays.
    """

    def __init__(self, assembly: Assembly, rigid: RigidBody, forces: ElementForces, friction_loop: FrictionLoop,
                 derivative: Derivative, workspace: Workspace) -> None:
        self.assembly, self.rigid, self.forces = assembly, rigid, forces
        self.friction_loop, self.derivative, self.workspace = friction_loop, derivative, workspace
        self.loop_reactions = rigid.loop_reactions
        self._loops = bool(self.loop_reactions.active)
        self._free = np.asarray(assembly.free, dtype=np.int64)
        self._dependent = np.asarray(assembly.dependent, dtype=np.int64)
        self._prescribed = np.asarray(assembly.prescribed, dtype=np.int64)
        self._n_moving = len(friction_loop.moving)
        self._increments = rigid.increments
        self._constants = _Constants(rigid, assembly)
        self._not_shared = self._constants.not_shared
        self._size = assembly.layout.size
        self._no_xdot = np.zeros((0, self._size))  # (no derivative)
        self._totals = friction_loop.stats.friction
        self._plans: dict[int, ForwardPlan] = {}

    def plan(self, b: int) -> ForwardPlan:
        """The arrays of batch size b (made on first use)."""
        plan = self._plans.get(b)
        if plan is None:
            if len(self._plans) > 8:  # a few batch sizes recur (1, the Jacobian's, the samples'); others are rare
                self._plans.clear()
            plan = self._plans[b] = ForwardPlan(self.assembly, self.workspace, self.forces, self.friction_loop,
                                                self.derivative, b)
        return plan

    def run(self, record: Evaluation, plan: ForwardPlan, iterate: bool, derivative: bool,
            prologue: bool = False) -> None:
        """The bias, the reduced solve with the friction, the accelerations and reactions and (derivative) x'.

        Without loops (the single pass, record.unforced) no pinocchio call sits between the element forces and x':
        one :func:`forward_stage`, which ends with :func:`derivative_stage`. With loops the bias is an rnea per
        state first (RigidBody.rnea_pass), and derivative_stage follows the loop reactions (a kernel of its own);
        without constant motion subspaces, the trials' reactions are an rnea each (between forward_stage and
        :func:`solved_stage`). The kernels' arguments but the states (the shared columns, the
        prescribed motion, x') are the plan's arrays and the system's constants: they are gathered once per plan
        (:meth:`_arguments`).

        Args:
            record: The evaluation over the plan's arrays (System.forward), with its kinematics and element forces.
            plan: The arrays of its batch size.
            iterate: Solve the friction loop even with the lagged loop (FrictionLoop.trials).
            derivative: Compute x' (record.xdot).
            prologue: The single pass ran without its reads and the element forces without the point elements'
                kernel (RigidBody.kinematics reads=False, ElementForces.apply points=False): the stage kernel runs
                them first (:func:`forward_bound`).

        Raises:
            SolverError: If a reduced mass matrix is not positive definite, the accelerations are not finite, or a
                free-flyer rate is singular.
        """
        trials = self.friction_loop.trials(iterate)
        # the trials' and (for the outputs: no derivative) the output pass's reactions as increments of the bias rnea
        keep = self._increments and (trials or not derivative)
        unforced = record.unforced
        if unforced is None:  # with loops: the bias rnea (the kernel adds no increments)
            self.rigid.rnea_pass(record, record.a_known, record.wrench, out=plan.bias,
                                 keep=plan.base if keep else None)
        key = (trials, keep, derivative, prologue)
        bound = plan.bound.get(key)
        if bound is None or bound.unforced is not unforced or bound.mass is not record.mass:
            bound = plan.bound[key] = self._arguments(record, plan, trials, keep, derivative, prologue)
        record.__dict__.update(bound.fields)  # (the plan's arrays that hold the results: written below)
        shared = record.shared
        shared = self._not_shared if shared is None else shared
        # (a new array: an integrator keeps it)
        xdot = np.empty((record.batch, self._size)) if derivative else self._no_xdot
        packed = bound.packed_forward
        if packed is not None:
            code, state, pivot = forward_bound(packed.addresses, packed.shapes, packed.integers, packed.numbers,
                                               record.states, shared, record.motion, xdot)
        else:  # (NUMBA_DISABLE_JIT: the arguments themselves; mypy cannot count a bound tuple's arguments)
            if prologue:
                reads, copies, points = bound.prologue
                if copies is not None:
                    state_copies(*copies, 0, True)  # type: ignore[call-arg]
                open_reads(*reads)
                if self.forces.points.n:
                    point_element_forces(*points[:3], record.states, *points[3:], False)  # type: ignore[call-arg]
            code, state, pivot = forward_stage(*bound.forward, record.states, shared,  # type: ignore[call-arg]
                                               record.motion, xdot)
        if code == NOT_DEFINITE:
            ReducedSolve.check(state, pivot, record.times)
        if code == REDUCED:  # the trials' reactions by an rnea each
            reactions = self.friction_loop.trial_reactions(record, plan.friction)
            if not solved_stage(*bound.solved[0], reactions, record.states, *bound.solved[1]):  # type: ignore[call-arg]
                code = DIVERGED
        if code == DIVERGED:
            raise self.derivative.diverged(record)
        if code == SINGULAR:
            raise self.derivative.singular_flyer(record, state)
        if self._loops:
            self.loop_reactions.reactions(record, plan.residual)
        if not derivative:
            return
        if code != DERIVED:  # (after the loop reactions, which change the drive loads)
            packed = bound.packed_derivative
            if packed is not None:
                singular = derivative_bound(packed.addresses, packed.shapes, packed.integers, shared, record.motion,
                                            xdot)
            else:
                singular = derivative_stage(*bound.derivative, shared, record.motion, xdot)  # type: ignore[call-arg]
            if singular >= 0:
                raise self.derivative.singular_flyer(record, singular)
        record.xdot = xdot

    def _arguments(self, record: Evaluation, plan: ForwardPlan, trials: bool, keep: bool, derivative: bool,
                   prologue: bool) -> _Bound:
        """The stage kernels' arguments of a plan's records but the states, the shared columns, motion and x'."""
        friction_loop, buffers, consts, derivative_index = self.friction_loop, plan.friction, self._constants, \
            self.derivative.index
        loops, mass, transfer, a_known, q = self._loops, record.mass, record.transfer, record.a_known, record.q
        rows, joint_tau, wrench = record.friction_rows, record.joint_tau, record.wrench
        params, friction_index, layout, flat = friction_loop.params, friction_loop.forward_index, buffers.layout, \
            buffers.flat
        unforced = record.unforced
        if unforced is not None:  # the single pass's rnea without the wrenches: the kernel adds their increments
            tau, placement, forces = unforced
            base = (placement, plan.base[1])
        else:
            tau, forces, base = consts.no_tau, consts.no_forces, plan.base
        mode, tol, max_iter, n_moving = ITERATE if trials else LAGGED, friction_loop.tol, friction_loop.max_iter, \
            self._n_moving
        drive = record.drive
        assert drive is not None
        derivative_arguments = (record.v, record.dq, derivative_index, plan.exp_jacobian, flat, layout,
                                record.element_out, self.forces.index, self.forces.drive_loads, drive.dissipation,
                                drive.power, plan.drive_load, plan.dissipated, plan.delivered, plan.power)
        forward = (
            mass, transfer, self._free, derivative_index, loops, joint_tau, plan.bias, plan.factor, plan.rhs_free,
            params, friction_index, layout, rows, record.v, a_known, wrench, trials, flat, self._dependent,
            record.loop_solve, record.loop_wrench_matrix, record.cut_reaction_matrix, unforced is not None, keep,
            tau, forces, self._increments, consts.tree, consts.subspace, consts.inertia, consts.wrench_joints,
            base[0], base[1], unforced is not None, consts.friction_joints, plan.composed, plan.trial_out,
            friction_loop.no_reactions, n_moving, mode, tol, max_iter, q, self._totals, plan.a, plan.residual,
            plan.drive_load, derivative and not loops, record.dq, plan.exp_jacobian, record.element_out,
            self.forces.index, self.forces.drive_loads, drive.dissipation, drive.power, plan.dissipated,
            plan.delivered, plan.power)
        solved = ((params, friction_index, layout, n_moving, mode, tol, max_iter, q),
                  (rows, flat, self._totals, a_known, transfer, derivative_index, loops, plan.bias, mass, joint_tau,
                   plan.a, plan.residual, plan.drive_load))
        reads, copies, one_state = self.rigid.reads_arguments(record)
        points = self.forces.point_arguments(record, plan.elements)
        packed = (prologue, prologue and self.forces.points.n > 0, *reads[:2], *reads[3:6], *reads[6:9],
                  *points[3:7], one_state, *copies[:5])
        fields = {"bias": plan.bias, "rnea_base": base if keep else None, "factor": plan.factor,
                  "rhs_free": plan.rhs_free, "a": plan.a, "a_free": plan.friction.a_free, "drive_load": plan.drive_load,
                  **friction_loop.finished(buffers)}
        if not loops:  # (reactions)
            fields["total_wrench"] = wrench
        return _Bound(unforced, mass, base if keep else None, fields, forward, solved, derivative_arguments,
                      pack(FORWARD_KINDS, forward + packed) if PACKED else None,
                      pack(DERIVATIVE_KINDS, derivative_arguments) if PACKED else None,
                      (reads, copies if one_state else None, points))

    def reactions(self, record: Evaluation, residual: np.ndarray) -> None:
        """With loops the multipliers, the total wrenches and the drive loads r_P - C_P^T lambda; else the wrenches.

        Args:
            record: The evaluation with its accelerations and drive loads r_P.
            residual: r = b + M (a - a_known) - tau, (b, nv).
        """
        loops = self.loop_reactions
        if loops.active:  # (one kernel: cuts/reactions.py loop_reactions)
            loops.reactions(record, residual)
        else:
            record.total_wrench = record.wrench
