"""The pinocchio passes, per state.

The configuration (loops closed), the kinematics of the element points, the mass matrix (CRBA), rnea with the
external wrenches, and the joint reactions from data.f.

Pinocchio runs one state at a time, called from Python; after each call what the record needs is copied out of
pinocchio's Data through the zero-copy views of :class:`~crane_pin.dynamics.data_views.DataViews` into arrays of the
batch (a whole buffer copied costs less than a kernel's call), and kernels read them over the batch.

Without loops the forward evaluation makes one pass per state (:meth:`RigidBody.kinematics` with ``bias``):
crba(q, WORLD), which also writes oMi, and rnea(q, v, a_known) without the external wrenches, whose data.v are the
joints' velocities. q comes before it from the increments over the batch where the step is arithmetic
(:func:`open_configurations`), the points' placements and velocities and M after it (:func:`open_reads`), and,
after the element forces, the bias rnea(q, v, a_known, f_ext) and its data.f as the wrenches' exact increments
(stages.forward_stage, :func:`.reaction_increments.wrench_increments`). With loops, the closure's placement
passes leave oMi; the joints' velocities and accelerations at a = 0 follow from it by the tree's recursion, and the
closure's terms, the loops' dependent rates and a_known are kernels over the batch (:func:`loop_motion_terms`); then
per state crba and rnea(q, v, a_known) without the external wrenches, the same base of the bias as without loops.
Joints whose motion subspace depends on q (none shipped) keep forwardKinematics(q, v, 0) per state, and the bias is
then an rnea with the external wrenches per state (:meth:`RigidBody.rnea_pass`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pinocchio as pin

from ..errors import SolverError
from .cuts.loops import (
    FIRST_ROW,
    ROWS,
    ClosureArrays,
    Placements,
    jacobian_table,
    joint_placement,
    placement_pass,
    solve_closure_batch,
    state_gammas,
)
from .cuts.reactions import LoopReactions
from .data_views import DataViews, force_vector_view
from .jit import kernel
from .packed import PACKED, Pack, f1, f2, f3, pack
from .reaction_increments import (
    TreeTables,
    constant_subspaces,
    joint_motions,
    random_configurations,
    reaction_increments,
    sample_increments,
)

if TYPE_CHECKING:
    from .assembly import Assembly
    from .workspace import Evaluation

__all__ = ["RigidBody", "SAME_Q", "SAME_QV", "integration_table", "open_configurations"]

SAME_Q, SAME_QV = 1, 2  # what a state of a batch shares with its first state (RigidBody.kinematics)
_WORLD = pin.Convention.WORLD  # (crba placing the joints: the single pass)
# The record fields that a state's configuration fixes, and those its velocity adds (the dependent rows of v and
# a_known, which the closure fills, are copied whole: the other rows are the same in the sharing states). Without
# loops only the fields the passes write: the others are constant, or the states' own (dq, v, a_known).
_CONFIGURATION = ("q", "dq", "transfer", "rotation", "translation", "loop_jacobian", "loop_solve",
                  "loop_wrench_matrix", "friction_rows", "cut_reaction_matrix", "cut_rotation", "cut_translation")
_VELOCITY = ("v", "a_known", "joint_velocity")
_OPEN_CONFIGURATION = ("q", "rotation", "translation")
_OPEN_VELOCITY = ("joint_velocity",)


# ---------------------------------------------------------------------------------------------------- kernels
VECTOR, UNBOUNDED = 0, 1  # how pin.integrate steps a joint (integration_table)


@kernel
def open_configurations(table: np.ndarray, q_ref: np.ndarray, dq: np.ndarray, rows: np.ndarray,
                        fresh: np.ndarray, q: np.ndarray) -> None:
    """Q = integrate(q_ref, dq) of the fresh states in rows, state 0's q for the others (before the passes).

    Per joint (table rows [kind, idx_q, idx_v, nq]): VECTOR q = q_ref + dq; UNBOUNDED (cos, sin) rotated by dq,
    normalized to first order.
    """
    for k in range(len(rows)):
        i = rows[k]
        if not fresh[i]:
            for r in range(q.shape[1]):
                q[i, r] = q[0, r]
            continue
        for m in range(table.shape[0]):
            kind, iq, iv, nq = table[m, 0], table[m, 1], table[m, 2], table[m, 3]
            if kind == VECTOR:
                for r in range(nq):
                    q[i, iq + r] = q_ref[iq + r] + dq[i, iv + r]
            else:
                c, s, angle = q_ref[iq], q_ref[iq + 1], dq[i, iv]
                cos, sin = np.cos(angle), np.sin(angle)
                c1, s1 = c * cos - s * sin, s * cos + c * sin
                scale = (3.0 - (c1 * c1 + s1 * s1)) / 2.0
                q[i, iq], q[i, iq + 1] = c1 * scale, s1 * scale


@kernel
def open_reads(rows: np.ndarray, fresh: np.ndarray, with_mass: bool, placement: np.ndarray, velocity: np.ndarray,
               joints: np.ndarray, rotation: np.ndarray, translation: np.ndarray, joint_velocity: np.ndarray,
               mass: np.ndarray) -> None:
    """After the passes, the record's reads of the states in rows: the points' joints, M symmetric.

    rotation[i, k], translation[i, k] = R_j, t_j of j = joints[k] from the oMi copy placement[i] (of a state that
    is not fresh: placement[0], state 0's configuration) and joint_velocity[i, k] = v_j [v, w] from the data.v copy
    velocity[i]; with_mass: mass[i] of a fresh state holds crba's upper triangle transposed, M[r, c] (r <= c) =
    mass[i, c, r], and is mirrored.
    """
    nv = mass.shape[1]
    for k in range(len(rows)):
        i = rows[k]
        source = placement[i] if fresh[i] else placement[0]
        for m in range(len(joints)):
            j = joints[m]
            joint_placement(source, j, rotation[i, m], translation[i, m])
            for r in range(6):
                joint_velocity[i, m, r] = velocity[i, j, r]
        if with_mass and fresh[i]:
            for c in range(nv):
                for r in range(c):
                    mass[i, r, c] = mass[i, c, r]


@kernel
def state_copies(mass_transposed: np.ndarray, placement_view: np.ndarray, velocity_view: np.ndarray,
                 tau_view: np.ndarray, forces_view: np.ndarray, mass: np.ndarray, placement: np.ndarray,
                 velocity: np.ndarray, tau: np.ndarray, forces: np.ndarray, row: int, configuration: bool) -> None:
    """The single pass's copies out of pinocchio's Data for the state in ``row``, after its crba and rnea.

    With ``configuration`` (a fresh state: its crba ran) mass[row] = data.M transposed (crba's upper triangle:
    open_reads mirrors it) and placement[row] = oMi (rnea leaves both as crba left them); always velocity[row] =
    data.v, tau[row] = data.tau, forces[row] = data.f, from the views of data_views.py. Of one state without its
    reads the stage kernel runs it (stages.forward_bound); of a batch :meth:`RigidBody._open_pass`, per state
    (:func:`state_copies_bound`).
    """
    if configuration:
        mass[row] = mass_transposed
        placement[row] = placement_view
    velocity[row] = velocity_view
    tau[row] = tau_view
    forces[row] = forces_view


# The kinds of state_copies' arrays (packed.py), in its order: the Data's five views, the batch's five arrays.
STATE_COPIES_KINDS = ("f2", "f2", "f2", "f1", "f2", "f3", "f3", "f3", "f2", "f3")


@kernel
def state_copies_bound(addresses: np.ndarray, shapes: np.ndarray, row: int, configuration: bool) -> None:
    """:func:`state_copies` with its arrays packed (packed.pack of STATE_COPIES_KINDS): one dispatch of 4."""
    A, S = addresses, shapes  # noqa: N806 (the pack's two arrays)
    state_copies(f2(A, S, 0), f2(A, S, 1), f2(A, S, 2), f1(A, S, 3), f2(A, S, 4), f3(A, S, 5), f3(A, S, 6),
                 f3(A, S, 7), f2(A, S, 8), f3(A, S, 9), row, configuration)


@kernel
def _dependent_values(values: np.ndarray, jacobian: np.ndarray, solve: np.ndarray, dependent: np.ndarray,
                      gamma: np.ndarray, with_gamma: bool, constraint: np.ndarray) -> None:
    """One state's dependent rows x_D = -C_D^-1 (C x + gamma) of values (nv,) (:func:`solve_dependent`)."""
    n_rows, nv = jacobian.shape[0], jacobian.shape[1]
    for d in range(len(dependent)):
        values[dependent[d]] = 0.0
    for r in range(n_rows):  # (the rows' sums side by side, each over c in order)
        constraint[r] = 0.0
    for c in range(nv):
        value = values[c]
        for r in range(n_rows):
            constraint[r] += jacobian[r, c] * value
    if with_gamma:
        for r in range(n_rows):
            constraint[r] = constraint[r] + gamma[r]
    for d in range(len(dependent)):
        total = 0.0
        for r in range(n_rows):
            total += solve[d, r] * constraint[r]
        values[dependent[d]] = -total


@kernel
def solve_dependent(values: np.ndarray, rows: np.ndarray, jacobian: np.ndarray, solve: np.ndarray,
                    dependent: np.ndarray, gamma: np.ndarray) -> None:
    """The dependent rows of velocities or known accelerations from the closure: x_D = -C_D^-1 (C x + gamma).

    C x is taken with x_D = 0 (C_F v_F + C_P v_P, or C_P a_P); gamma (len(rows), rows) for the accelerations,
    (0, 0) for the velocities (none).

    Args:
        values: v or a_known, (b, nv), written at the dependent columns of the rows.
        rows: The states.
        jacobian: C (kept rows), (b, n_rows, nv).
        solve: C_D^-1, (b, n_rows, n_rows).
        dependent: The dependent coordinates (n_rows of them).
        gamma: dC/dt v, (len(rows), n_rows), or (0, 0).
    """
    constraint = np.empty(jacobian.shape[1])
    with_gamma = gamma.shape[0] > 0
    for k in range(len(rows)):
        i = rows[k]
        _dependent_values(values[i], jacobian[i], solve[i], dependent, gamma[k] if with_gamma else constraint,
                          with_gamma, constraint)


@kernel
def loop_velocity_terms(rows: np.ndarray, with_mass: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray,
                        placement: np.ndarray, cut_rotation: np.ndarray, cut_translation: np.ndarray,
                        frame_joints: np.ndarray, local: np.ndarray, table: np.ndarray, kept: np.ndarray,
                        point_joints: np.ndarray, dependent: np.ndarray, closing: bool, loop_jacobian: np.ndarray,
                        loop_solve: np.ndarray, joint_velocity: np.ndarray, mass: np.ndarray,
                        a_known: np.ndarray) -> None:
    """With loops, after forwardKinematics(q, v, 0) (and crba) of the states in rows: what their velocities fix.

    State i = rows[k] (the k-th of the pass in velocity, acceleration and placement, copies of data.v, data.a and
    the oMi buffer): the points' joints' velocities; with_mass[k]: M symmetric (mass[i] holds crba's upper
    triangle transposed); closing: gamma of the cuts (loops.state_gammas) and the dependent known accelerations
    a_D = -C_D^-1 (C_P a_P + gamma).

    Args:
        rows: The states.
        with_mass: Per state of the pass, whether crba ran.
        velocity: data.v of each state of the pass, (k, njoints, 6).
        acceleration: data.a at a = 0, (k, njoints, 6).
        placement: The oMi buffer, (k, njoints, 12).
        cut_rotation: The cut frames' world rotations, (b, 2n, 3, 3).
        cut_translation: Their positions [m], (b, 2n, 3).
        frame_joints: The cut frames' joints, (2n,).
        local: The frames' positions in their joints' frames [m], (2n, 3).
        table: The cut table.
        kept: The kept rows.
        point_joints: The element points' joints.
        dependent: The dependent coordinates.
        closing: The loops are closed (a given motion: no a_D).
        loop_jacobian: C (kept rows), (b, m, nv).
        loop_solve: C_D^-1, (b, m, m).
        joint_velocity: Out, (b, n_point_joints, 6).
        mass: M, (b, nv, nv), symmetrized at the states with mass.
        a_known: Out at the dependent columns, (b, nv).
    """
    n_frames, n_loops, nv = len(frame_joints), table.shape[0], mass.shape[1]
    n_rows = table[n_loops - 1, FIRST_ROW] + table[n_loops - 1, ROWS] if n_loops else 0
    frame_velocity, frame_acceleration = np.empty((n_frames, 6)), np.empty((n_frames, 6))
    frame_joint_rotation, spare = np.empty((n_frames, 3, 3)), np.empty(3)
    gamma, kept_gamma, constraint = np.empty(n_rows), np.empty(len(kept)), np.empty(len(kept))
    axes, motion, work = np.empty((5, 3)), np.empty((2, 4, 3)), np.empty((6, 3))
    for k in range(len(rows)):
        i = rows[k]
        for m in range(len(point_joints)):
            j = point_joints[m]
            for r in range(6):
                joint_velocity[i, m, r] = velocity[k, j, r]
        if with_mass[k]:
            for c in range(nv):
                for r in range(c):
                    mass[i, r, c] = mass[i, c, r]
        if closing:
            for f in range(n_frames):
                j = frame_joints[f]
                for r in range(6):
                    frame_velocity[f, r] = velocity[k, j, r]
                    frame_acceleration[f, r] = acceleration[k, j, r]
                joint_placement(placement[k], j, frame_joint_rotation[f], spare)
            state_gammas(cut_rotation[i], cut_translation[i], frame_velocity, frame_acceleration,
                         frame_joint_rotation, local, table, gamma, axes, motion, work)
            for r in range(len(kept)):
                kept_gamma[r] = gamma[kept[r]]
            _dependent_values(a_known[i], loop_jacobian[i], loop_solve[i], dependent, kept_gamma, True, constraint)


@kernel
def loop_motion_terms(tree: np.ndarray, subspace: np.ndarray, origin: np.ndarray, closed: np.ndarray,
                      state_placement: np.ndarray, v: np.ndarray, zero_a: np.ndarray, own: np.ndarray,
                      link: np.ndarray, rows: np.ndarray, with_mass: np.ndarray, velocity: np.ndarray,
                      acceleration: np.ndarray, placement: np.ndarray, cut_rotation: np.ndarray,
                      cut_translation: np.ndarray, frame_joints: np.ndarray, local: np.ndarray, table: np.ndarray,
                      kept: np.ndarray, point_joints: np.ndarray, dependent: np.ndarray, closing: bool,
                      loop_jacobian: np.ndarray, loop_solve: np.ndarray, joint_velocity: np.ndarray, mass: np.ndarray,
                      a_known: np.ndarray) -> None:
    """With loops and constant motion subspaces: forwardKinematics(q, v, 0)'s data.v, data.a from the closure's oMi.

    State i = rows[k]: its oMi is closed[origin[i]] (the placement pass of its configuration, in the order of the
    closure's states), copied into placement[k] and state_placement[i]; its joints' velocities and accelerations at
    a = 0 follow the tree's recursion (:func:`.reaction_increments.joint_motions`, from oMi) into velocity[k] and
    acceleration[k]: no pinocchio pass. Then :func:`loop_velocity_terms` (the points' joints' velocities, M
    mirrored, gamma and a_D), so that a_known is known before the state's rnea.

    Args:
        tree: TreeTables.tree.
        subspace: TreeTables.subspace.
        origin: Per state of the batch, its row in closed, (b,).
        closed: The oMi buffers of the closure's states, (c, njoints, 12).
        state_placement: Out: oMi of each state of the batch, (b, njoints, 12).
        v: Velocities, (b, nv).
        zero_a: Zeros, (nv,).
        own: Scratch, (6,).
        link: Scratch, (12,).
        rows: The states.
        with_mass: Per state of the pass, whether crba ran (its M is mirrored).
        velocity: Out: data.v of each state of the pass, (k, njoints, 6).
        acceleration: Out: data.a at a = 0, (k, njoints, 6).
        placement: Out: the oMi buffer of each state of the pass, (k, njoints, 12).
        cut_rotation: See :func:`loop_velocity_terms`.
        cut_translation: See :func:`loop_velocity_terms`.
        frame_joints: See :func:`loop_velocity_terms`.
        local: See :func:`loop_velocity_terms`.
        table: See :func:`loop_velocity_terms`.
        kept: See :func:`loop_velocity_terms`.
        point_joints: See :func:`loop_velocity_terms`.
        dependent: See :func:`loop_velocity_terms`.
        closing: See :func:`loop_velocity_terms`.
        loop_jacobian: See :func:`loop_velocity_terms`.
        loop_solve: See :func:`loop_velocity_terms`.
        joint_velocity: See :func:`loop_velocity_terms`.
        mass: See :func:`loop_velocity_terms`.
        a_known: See :func:`loop_velocity_terms`.
    """
    for k in range(len(rows)):
        i = rows[k]
        placement[k] = closed[origin[i]]
        state_placement[i] = placement[k]
        joint_motions(tree, subspace, placement[k], True, v[i], zero_a, velocity[k], acceleration[k], own, link)
    loop_velocity_terms(rows, with_mass, velocity, acceleration, placement, cut_rotation, cut_translation,
                        frame_joints, local, table, kept, point_joints, dependent, closing, loop_jacobian, loop_solve,
                        joint_velocity, mass, a_known)


def integration_table(model: pin.Model, trials: int = 3, seed: int = 0) -> np.ndarray | None:
    """Per joint [kind, idx_q, idx_v, nq] of :func:`open_configurations`, checked against pin.integrate.

    Returns:
        None if a joint is of another kind (free-flyer, spherical, planar...: their steps are exponentials, which
        pin.integrate does to the bit that other paths, inverse._held, reproduce) or the kernel does not reproduce
        pin.integrate to 1e-12 at random configurations and increments.
    """
    rows = []
    for joint in list(model.joints)[1:]:
        name, nq, nv = joint.shortname(), joint.nq, joint.nv
        if name.startswith("JointModelRUB") and (nq, nv) == (2, 1):
            kind = UNBOUNDED
        elif nq == nv:
            kind = VECTOR
        else:
            return None
        rows.append((kind, joint.idx_q, joint.idx_v, nq))
    table = np.array(rows, dtype=np.int64).reshape(-1, 4)
    q_ref = random_configurations(model, 1, seed)[0]
    rng = np.random.default_rng(seed)
    every = np.ones(trials, dtype=np.bool_)
    dq = np.vstack([rng.standard_normal((trials - 1, model.nv)), 1e-6 * rng.standard_normal(model.nv)])
    q = np.empty((trials, model.nq))
    open_configurations(table, q_ref, dq, np.arange(trials, dtype=np.int64), every, q)
    expected = np.array([pin.integrate(model, q_ref, step) for step in dq])
    return table if np.abs(q - expected).max(initial=0.0) <= 1e-12 else None


class _OpenBuffers(NamedTuple):
    """The open pass's copies of b states: oMi, data.v, and the rnea without external wrenches (tau, data.f)."""

    placement: np.ndarray  # (b, njoints, 12)
    velocity: np.ndarray  # (b, njoints, 6)
    tau: np.ndarray  # (b, nv)
    forces: np.ndarray  # (b, njoints, 6)
    fresh: np.ndarray  # (b,) bool: every state fresh (shared is None)
    unforced: tuple[np.ndarray, np.ndarray, np.ndarray]  # (tau, placement, forces): record.unforced


class _LoopBuffers(NamedTuple):
    """The loop passes' scratch for b states: the closure's outputs, and copies of data.v, data.a, oMi."""

    closure: ClosureArrays
    velocity: np.ndarray  # (b, njoints, 6)
    acceleration: np.ndarray  # (b, njoints, 6)
    placement: np.ndarray  # (b, njoints, 12)
    with_mass: np.ndarray  # (b,)


# ---------------------------------------------------------------------------------------------------- passes
class RigidBody:
    """Owns the pinocchio Data of a system and runs its passes over an evaluation record."""

    def __init__(self, assembly: Assembly) -> None:
        """Allocate the data, its views and the external force vector.

        Args:
            assembly: The built system.
        """
        self.assembly = assembly
        model = self.model = assembly.model
        self.data = model.createData()
        self.views = DataViews(model, self.data)
        self.fext = pin.StdVec_Force()
        for _ in range(model.njoints):
            self.fext.append(pin.Force.Zero())
        self._fext_view = force_vector_view(self.fext, model.njoints)  # contiguous, as DataViews checked for data.f
        self.wrench_joints = np.asarray(assembly.wrench_joints, dtype=np.int64)
        self.point_joints = np.asarray(assembly.points.unique, dtype=np.int64)
        self.loop_reactions = LoopReactions(assembly)
        self._frame_joints = np.asarray(assembly.loops.frame_joints, dtype=np.int64)
        self._dependent = np.asarray(assembly.dependent, dtype=np.int64)
        self._zero_a = np.zeros(model.nv)
        self._own, self._link = np.empty(6), np.empty(12)  # (loop_motion_terms' scratch)
        self._no_gamma = np.zeros((0, 0))
        joints = self.wrench_joints
        span = (int(joints.min()), int(joints.max()) + 1) if len(joints) else (0, 0)
        self._wrench_span = (*span, bool(np.array_equal(joints, np.arange(*span))))
        self._fext_rows = slice(*span) if self._wrench_span[2] else self.wrench_joints  # (_wrench_source)
        self._every: dict[int, np.ndarray] = {}  # b -> arange(b)
        subspace = constant_subspaces(model)
        self._tables = None if subspace is None else TreeTables(model, subspace)  # None: one rnea per trial
        self._trial_buffers: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._buffers: dict[int, _LoopBuffers] = {}  # b -> the loop passes' scratch
        self._closed: Placements | None = None  # the placement passes of the last configurations (_velocity_pass)
        self._open: dict[int, _OpenBuffers] = {}  # b -> the open pass's copies
        # b -> (record.mass, the open buffers, state_copies' pack and arrays)
        self._copies: dict[int, tuple[np.ndarray, _OpenBuffers, Pack | None, tuple[Any, ...]]] = {}
        self._integration = integration_table(model)  # None: pin.integrate per state
        # the closure's placement passes without a Jacobian pass: data.J made from oMi (loops.world_jacobian)
        self._closure_tables = None if self._tables is None or not len(assembly.loops) else jacobian_table(
            model, self.data, self.views, self._tables.tree, self._tables.subspace, random_configurations(model, 3, 1))
        # without (closed) loops, one pinocchio pass per state gives the kinematics, M and the bias rnea
        self.single_pass = self._tables is not None and not self.loop_reactions.active

    def _rows(self, b: int) -> np.ndarray:
        rows = self._every.get(b)
        if rows is None:
            if len(self._every) > 8:
                self._every.clear()
            rows = self._every[b] = np.arange(b, dtype=np.int64)
        return rows

    # ------------------------------------------------------------------------------------------------ kinematics
    def kinematics(self, record: Evaluation, *, with_mass: bool = True, close: bool = True,
                   shared: np.ndarray | None = None, loops: bool = True, velocity: bool = True,
                   bias: bool = False, reads: bool = True) -> None:
        """Per state: q (loops closed), the dependent velocities and known accelerations, T, the points' joints, M.

        With loops and ``close``, the dependent coordinates are solved by Newton's method from the state's dq_D,
        their velocities from C v = 0 and the dependent accelerations' known part -C_D^-1 (C_P a_P + gamma); T gets
        its dependent rows -C_D^-1 C_F. Without ``close`` (a given motion) q is taken as it is.

        Args:
            record: The evaluation.
            with_mass: Compute M (CRBA).
            close: Close the loops (False: q is given).
            shared: Per state, what it shares with state 0 (the finite-difference columns of a Jacobian):
                ``SAME_Q`` (the configuration: the closure, C, T, M and the placements are copied, the velocity
                terms recomputed), ``SAME_QV`` (configuration and velocity: everything is copied), or 0.
            loops: False: leave the loops open (q from the state's increments as they are, the dependent velocities
                as they are in the record): for what depends on none of the dependent coordinates (the pads of a
                truck whose cylinders are on the crane), at the cost of the points' kinematics only.
            velocity: False: with closed loops, the configuration only (q, C, T, the placements; the velocity pass
                with v_D, the points' velocities and a_D is left out).
            bias: The forward evaluation's pass: with the single pass (:attr:`single_pass`) and with_mass, also
                rnea(q, v, a_known) without external wrenches per state, the base of the bias (stages.forward_stage)
                (record.unforced; else None, and the bias is an rnea of its own, :meth:`rnea_pass`).
            reads: False, without shared states and closed loops: the points' joints and M's mirror are left to
                the caller, whose stage kernel reads them first (:meth:`reads_arguments`, stages.forward_bound).

        Raises:
            SolverError: If the loops cannot close or are at a singular configuration.
        """
        b = record.batch
        closing = loops and self.loop_reactions.active
        if shared is None and not closing:  # (the common case, without the sharing's bookkeeping)
            if b == 1 and not reads and close and with_mass and bias and self.single_pass:
                self._one_state_pass(record)
            else:
                self._open_pass(record, self._rows(b), None, with_mass, close, bias, reads)
            return
        if shared is None:
            fresh = moving = self._rows(b)
            kind = None
        else:
            kind = np.asarray(shared, dtype=np.int64).copy()
            kind[0] = 0
            fresh = np.flatnonzero(kind == 0)
            moving = np.flatnonzero(kind != SAME_QV)  # the states whose velocity terms are computed
        if closing:
            self._configurations(record, fresh, close)
        if kind is not None and closing:  # (without the closure, the pass reads the placements of every state)
            self._copy_states(record, np.flatnonzero(kind == SAME_Q), _CONFIGURATION)
        if velocity or not closing:
            self._velocity_pass(record, moving, None if kind is None else kind == 0, with_mass, close, closing,
                                bias)
        if kind is not None:  # (state 0 is complete now)
            same_qv = np.flatnonzero(kind == SAME_QV)
            self._copy_states(record, same_qv,
                              _CONFIGURATION + _VELOCITY if closing else _OPEN_CONFIGURATION + _OPEN_VELOCITY)
            if record.unforced is not None:  # (and the single pass's placements and rnea)
                tau, placement, forces = record.unforced
                self._copy_rows(np.flatnonzero(kind != 0), [placement])
                self._copy_rows(same_qv, [tau, forces])
            if with_mass:
                self._copy_states(record, np.flatnonzero(kind != 0), ("mass",))

    def _loop_buffers(self, b: int) -> _LoopBuffers:
        """The loop passes' scratch for b states (allocated once per batch size)."""
        buffers = self._buffers.get(b)
        if buffers is None:
            if len(self._buffers) > 8:
                self._buffers.clear()
            nj = self.model.njoints
            buffers = self._buffers[b] = _LoopBuffers(self.assembly.loops.closure_arrays(b), np.empty((b, nj, 6)),
                                                      np.empty((b, nj, 6)), np.empty((b, nj, 12)),
                                                      np.zeros(b, dtype=np.bool_))
        return buffers

    def _configurations(self, record: Evaluation, rows: np.ndarray, close: bool) -> None:
        """With loops: q (closed), C, C_D^-1, the cut-joint wrenches, T and the points' placements of the states."""
        if close:
            placements = self._close(record, rows)
        else:
            placements = self._loop_buffers(len(rows)).closure.placements
            placement_pass(self.model, self.data, self.views, self.assembly.loops, record.q[rows], placements,
                           self._rows(len(rows)))
        self.loop_reactions.configuration(record, rows, placements, close)
        self._closed = placements

    def _close(self, record: Evaluation, rows: np.ndarray) -> Placements:
        """The closure of the states in rows: record.dq and record.q closed in place; the placements of those q.

        q = integrate(q_ref, dq) of the batch's first pass is one kernel (:func:`open_configurations`) when the
        integration table covers the joints and there are several states.

        Raises:
            SolverError: If a state's loops do not close.
        """
        asm, loops = self.assembly, self.assembly.loops
        closure = self._loop_buffers(len(rows)).closure
        every = len(rows) == record.batch  # (then the closure solves the record's own increments in place)
        dq = record.dq if every else record.dq[rows]
        table = self._integration
        integrated = table is not None and len(rows) > 1  # (one state: pin.integrate costs less than a call)
        if table is not None and integrated:
            open_configurations(table, asm.q_ref, dq, self._rows(len(rows)), self._open_buffers(len(rows)).fresh,
                                closure.q)
        q, residual, _, placements = solve_closure_batch(self.model, self.data, self.views, loops, asm.q_ref, dq,
                                                         asm.dependent, out=closure, integrated=integrated,
                                                         tables=self._closure_tables)
        if len(residual) and not residual.max() <= 1e-9:  # (nan is not)
            k = int(np.argmax(~(residual <= 1e-9)))
            raise SolverError(
                f"t={float(record.times[rows[k]]):.6g} s: the loops {', '.join(loops.names)} cannot close "
                f"(residual {residual[k]:.3g}): the mechanism left its range"
            )
        if every:
            record.q[:] = q
        else:
            record.dq[rows] = dq
            record.q[rows] = q
        return placements

    def open_configurations(self, record: Evaluation) -> None:
        """The configurations q = integrate(q_ref, dq) of the record's states, and nothing else.

        The loops are left open: the switching functions of a crane without pads (its joint limits and free-flyer
        charts) need no kinematics.
        """
        model, q_ref, q, dq = self.model, self.assembly.q_ref, record.q, record.dq
        for i in range(record.batch):
            q[i] = pin.integrate(model, q_ref, dq[i])

    def placements(self, record: Evaluation) -> np.ndarray:
        """The joints' world placements oMi of the record's states, the loops closed, (b, njoints, 12).

        Laid out as :attr:`DataViews.placement` (R column-major, then t). With loops, the closure's last placement
        pass (at the returned q), without C, T and the reactions' configuration terms; without, the open pass's
        (forwardKinematics per state). A view of scratch arrays, valid until the next evaluation of that size.

        Raises:
            SolverError: If a state's loops do not close.
        """
        b = record.batch
        if self.loop_reactions.active:
            return self._close(record, self._rows(b)).placement
        self.kinematics(record, with_mass=False, velocity=False)
        return self._open_buffers(b).placement

    def _velocity_pass(self, record: Evaluation, rows: np.ndarray, fresh: np.ndarray | None, with_mass: bool,
                       close: bool, loops_active: bool, bias: bool = False) -> None:
        """The velocity terms of the states in rows, and M of the fresh ones (a mask, None: all).

        Without loops (or with loops_active False: left open) q = integrate(q_ref, dq) of the fresh states when
        ``close``, and the placements of the points' joints are read here too (:meth:`_open_pass`). With loops:
        v_D = -C_D^-1 (C_F v_F + C_P v_P) first; then the points' joints' velocities, M, and a_D = -C_D^-1 (C_P a_P +
        gamma) from data.v and data.a at a = 0 (:func:`loop_velocity_terms`). With constant motion subspaces these
        come from the closure's oMi by the tree's recursion (:func:`loop_motion_terms`), crba per fresh state before
        it and, with ``bias`` and with_mass, the rnea(q, v, a_known) without external wrenches per state after it:
        the single pass's base (record.unforced; stages.forward_stage adds the wrenches' increments), so that the
        bias needs no rnea with the wrenches. Else per state forwardKinematics(q, v, 0) (and crba) and basic copies
        of data.v, data.a and oMi.
        """
        if not loops_active:
            self._open_pass(record, rows, fresh, with_mass, close, bias)
            return
        model, data, views, loops = self.model, self.data, self.views, self.assembly.loops
        closing = close and len(rows) > 0
        if closing:
            solve_dependent(record.v, rows, record.loop_jacobian, record.loop_solve, self._dependent, self._no_gamma)
        buffers = self._loop_buffers(len(rows))
        velocity, acceleration, placement, masses = (buffers.velocity, buffers.acceleration, buffers.placement,
                                                     buffers.with_mass)
        q, v, zero_a, mass, a_known = record.q, record.v, self._zero_a, record.mass, record.a_known
        view_v, view_a, view_placement, mass_t = views.v, views.a, views.placement, views.mass_transposed
        tables, closed = self._tables, self._closed
        record.unforced = None
        if tables is None or closed is None:
            for k, i in enumerate(rows.tolist()):
                pin.forwardKinematics(model, data, q[i], v[i], zero_a)
                mass_now = with_mass and (fresh is None or bool(fresh[i]))
                if mass_now:
                    pin.crba(model, data, q[i])
                    mass[i] = mass_t  # (crba's upper triangle, transposed: the kernel mirrors it)
                masses[k] = mass_now
                velocity[k] = view_v
                acceleration[k] = view_a
                placement[k] = view_placement
            loop_velocity_terms(rows, masses, velocity, acceleration, placement, record.cut_rotation,
                                record.cut_translation, self._frame_joints, loops.local, loops.table, loops.kept,
                                self.point_joints, self._dependent, closing, record.loop_jacobian,
                                record.loop_solve, record.joint_velocity, mass, a_known)
            return
        index = rows.tolist()
        for k, i in enumerate(index):
            mass_now = with_mass and (fresh is None or bool(fresh[i]))
            if mass_now:
                pin.crba(model, data, q[i])
                mass[i] = mass_t
            masses[k] = mass_now
        if fresh is None:  # (the closure's states are the batch's, in order)
            origin = self._rows(record.batch)
        else:  # a state that is not fresh has state 0's configuration, the closure's first
            origin = np.where(fresh, np.cumsum(fresh) - 1, 0)
        single = bias and with_mass
        unforced = self._open_buffers(record.batch)
        loop_motion_terms(tables.tree, tables.subspace, origin, closed.placement, unforced.placement, v, zero_a,
                          self._own, self._link, rows, masses, velocity, acceleration, placement, record.cut_rotation,
                          record.cut_translation, self._frame_joints, loops.local, loops.table, loops.kept,
                          self.point_joints, self._dependent, closing, record.loop_jacobian, record.loop_solve,
                          record.joint_velocity, mass, a_known)
        if single:
            tau, forces, view_tau, view_f = unforced.tau, unforced.forces, views.tau, views.f
            for i in index:
                pin.rnea(model, data, q[i], v[i], a_known[i])
                tau[i] = view_tau
                forces[i] = view_f
            record.unforced = unforced.unforced  # (one tuple per batch size: stages binds it)

    def _open_buffers(self, b: int) -> _OpenBuffers:
        """The open pass's copies for b states (allocated once per batch size)."""
        buffers = self._open.get(b)
        if buffers is None:
            if len(self._open) > 8:
                self._open.clear()
            nj, nv = self.model.njoints, self.model.nv
            placement, tau, forces = np.zeros((b, nj, 12)), np.zeros((b, nv)), np.zeros((b, nj, 6))
            buffers = self._open[b] = _OpenBuffers(placement, np.zeros((b, nj, 6)), tau, forces,
                                                   np.ones(b, dtype=np.bool_), (tau, placement, forces))
        return buffers

    def reads_arguments(self, record: Evaluation) -> tuple[tuple[Any, ...], tuple[Any, ...], bool]:
        """What a single pass with reads=False leaves to the caller's stage kernel (stages.forward_bound).

        Returns:
            The arguments of :func:`open_reads` for the record's states, all fresh; the arguments of
            :func:`state_copies`; and whether the pass leaves those copies out of the Data too (one state).
        """
        b, views = record.batch, self.views
        buffers = self._open_buffers(b)
        reads = (self._rows(b), buffers.fresh, True, buffers.placement, buffers.velocity, self.point_joints,
                 record.rotation, record.translation, record.joint_velocity, record.mass)
        copies = (views.mass_transposed, views.placement, views.v, views.tau, views.f, record.mass, buffers.placement,
                  buffers.velocity, buffers.tau, buffers.forces)
        return reads, copies, b == 1

    def _copy_arguments(self, record: Evaluation, buffers: _OpenBuffers) -> tuple[Pack | None, tuple[Any, ...]]:
        """The arrays of :func:`state_copies` for the record's batch, and their pack (None: NUMBA_DISABLE_JIT).

        Packed once per batch size (and again when the record's M or the open buffers are new arrays).
        """
        b = record.batch
        held = self._copies.get(b)
        if held is None or held[0] is not record.mass or held[1] is not buffers:
            if len(self._copies) > 8:
                self._copies.clear()
            views = self.views
            arrays = (views.mass_transposed, views.placement, views.v, views.tau, views.f, record.mass,
                      buffers.placement, buffers.velocity, buffers.tau, buffers.forces)
            held = self._copies[b] = (record.mass, buffers, pack(STATE_COPIES_KINDS, arrays) if PACKED else None,
                                      arrays)
        return held[2], held[3]

    def _one_state_pass(self, record: Evaluation) -> None:
        """:meth:`_open_pass` of one state in the single pass without its reads and copies: the pinocchio calls.

        q = integrate(q_ref, dq), crba(q, WORLD) and rnea(q, v, a_known) without external wrenches; the stage
        kernel copies M, oMi, data.v, tau and data.f out of the Data and reads them (:meth:`reads_arguments`).
        """
        model, data, q = self.model, self.data, record.q[0]
        q[:] = pin.integrate(model, self.assembly.q_ref, record.dq[0])
        pin.crba(model, data, q, _WORLD)
        pin.rnea(model, data, q, record.v[0], record.a_known[0])
        record.unforced = self._open_buffers(1).unforced

    def _open_pass(self, record: Evaluation, rows: np.ndarray, fresh: np.ndarray | None, with_mass: bool,
                   close: bool, bias: bool, reads: bool = True) -> None:
        """Without (closed) loops: q = integrate(q_ref, dq), one pinocchio pass per state, then the reads.

        q of the fresh states from their increments over the batch (:func:`open_configurations`; pin.integrate
        per state for one state, or for joints it does not cover). Per state, with ``bias`` and the single pass
        (:attr:`single_pass`, with_mass): crba(q, WORLD), which also places the joints (oMi), and rnea(q, v,
        a_known) without external wrenches, whose data.v are forwardKinematics(q, v)'s and whose tau and data.f are
        kept for the bias (record.unforced; stages.forward_stage); else forwardKinematics(q, v) and crba. Each pass
        copies oMi, data.v (and data.M, tau, data.f) into arrays of the batch; one kernel then reads the points' joints
        and mirrors M (:func:`open_reads`; without ``reads``, the caller's stage kernel does, and of one state in
        the single pass also the copies: :func:`state_copies`, :meth:`reads_arguments`). A state that shares state
        0's configuration (not fresh) takes its q and no crba (its placements and M are copied afterwards,
        :meth:`kinematics`).
        """
        model, data, views, q_ref = self.model, self.data, self.views, self.assembly.q_ref
        buffers = self._open_buffers(record.batch)
        mask = buffers.fresh if fresh is None else fresh
        q, dq, v, a_known, mass = record.q, record.dq, record.v, record.a_known, record.mass
        table = self._integration
        stepped = close and table is not None and len(rows) > 1  # (one state: pin.integrate costs less than a call)
        if table is not None and stepped:
            open_configurations(table, q_ref, dq, rows, mask, q)
        single = bias and with_mass and self.single_pass
        placement, velocity = buffers.placement, buffers.velocity
        view_placement, view_v, mass_t = views.placement, views.v, views.mass_transposed
        world = pin.Convention.WORLD
        copies = reads or not single or len(rows) > 1  # (else the stage kernel copies: reads_arguments)
        if single and copies:
            copy_pack, copy_arrays = self._copy_arguments(record, buffers)
        for i in rows.tolist():  # (Python ints: numpy scalars index the rows more slowly)
            new = fresh is None or bool(fresh[i])
            if stepped:
                q_i = q[i]
            elif not new:  # the configuration of state 0 (done first)
                q[i] = q_i = q[0]
            elif close:
                q[i] = q_i = pin.integrate(model, q_ref, dq[i])
            else:
                q_i = q[i]
            if single:
                if new:
                    pin.crba(model, data, q_i, world)
                pin.rnea(model, data, q_i, v[i], a_known[i])
                if not copies:
                    continue
                if copy_pack is not None:  # (one kernel call: five numpy copies cost 1.2 us a state)
                    state_copies_bound(copy_pack.addresses, copy_pack.shapes, i, new)
                else:
                    state_copies(*copy_arrays, i, new)  # type: ignore[call-arg]
                continue
            else:
                pin.forwardKinematics(model, data, q_i, v[i])
                if new:
                    placement[i] = view_placement
                    if with_mass:
                        pin.crba(model, data, q_i)
                        mass[i] = mass_t
            velocity[i] = view_v
        if reads:
            open_reads(rows, mask, with_mass, placement, velocity, self.point_joints, record.rotation,
                       record.translation, record.joint_velocity, mass)
        record.unforced = buffers.unforced if single else None  # (one tuple per batch size: stages binds it)

    @staticmethod
    def _copy_states(record: Evaluation, rows: np.ndarray, fields: tuple[str, ...]) -> None:
        """Copy state 0's results of the given record fields into the states in rows (one numpy call a field).

        Rows in a run (a Jacobian's velocity or bristle columns) are copied as a slice: a basic copy.
        """
        RigidBody._copy_rows(rows, [getattr(record, name) for name in fields])

    @staticmethod
    def _copy_rows(rows: np.ndarray, arrays: list[np.ndarray]) -> None:
        """Copy row 0 of each array into the rows (a slice when they are in a run: a basic copy)."""
        if len(rows):
            first, last = int(rows[0]), int(rows[-1])
            target = slice(first, last + 1) if last - first + 1 == len(rows) else rows
            for array in arrays:
                array[target] = array[0]

    # ------------------------------------------------------------------------------------------------ dynamics
    def rnea(self, record: Evaluation, a: np.ndarray, wrench: np.ndarray, rows: np.ndarray | None = None,
             joints: np.ndarray | None = None) -> np.ndarray:
        """The generalized forces of pinocchio's rnea with fext for the states in rows; with joints, their data.f.

        Args:
            record: The evaluation (q, v).
            a: Accelerations, shape (len(rows), nv).
            wrench: External wrenches on the wrench joints, (len(rows), nW, 6).
            rows: States of the batch (default: all).
            joints: Joints whose reactions to return.

        Returns:
            Generalized forces (len(rows), nv), or reactions (len(rows), len(joints), 6) [f, m] in joint frames.
        """
        tau, reactions = self.rnea_pass(record, a, wrench, rows, joints)
        return tau if reactions is None else reactions

    def rnea_pass(self, record: Evaluation, a: np.ndarray, wrench: np.ndarray, rows: np.ndarray | None = None,
                  joints: np.ndarray | None = None, *, with_tau: bool = False, out: np.ndarray | None = None,
                  keep: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """One rnea per state: the generalized forces (without joints, or with_tau) and the joints' data.f.

        out: where to write the generalized forces (default: a new array). keep: where to keep each state's liMi
        and data.f, (b, njoints, 12) and (b, njoints, 6): the base of the trials' increments (stages.forward_stage)
        and of :meth:`output_pass`.

        Returns:
            (generalized forces (len(rows), nv), or an empty array when only reactions were asked for; reactions
            (len(rows), len(joints), 6) or None without joints).
        """
        model, data, fext, views = self.model, self.data, self.fext, self.views
        n = record.batch if rows is None else len(rows)
        want_tau = joints is None or with_tau
        tau = out if out is not None else np.empty((n, model.nv) if want_tau else (0, model.nv))
        forces = None if joints is None else np.empty((n, model.njoints, 6))
        fext_rows, source = self._wrench_source(wrench)
        fext_view, f, tau_data = self._fext_view, views.f, views.tau
        q, v = record.q, record.v
        index = None if rows is None else rows.tolist()
        relative = views.relative
        for k in range(n):  # (indexing: iterating numpy rows through zip costs microseconds)
            i = k if index is None else index[k]
            fext_view[fext_rows] = source[k]  # one basic copy each way around rnea: its buffers are the views' memory
            pin.rnea(model, data, q[i], v[i], a[k], fext)
            if want_tau:
                tau[k] = tau_data
            if forces is not None:
                forces[k] = f
            if keep is not None:
                keep[0][k] = relative
                keep[1][k] = f
        return tau, None if forces is None else forces[:, joints]

    @property
    def increments(self) -> bool:
        """Whether the trials' reactions are increments of one rnea (:mod:`.reaction_increments`)."""
        return self._tables is not None

    @property
    def tables(self) -> TreeTables | None:
        """The increments' tables of the model (:mod:`.reaction_increments`), or None (:attr:`increments`)."""
        return self._tables

    def trial_reactions(self, record: Evaluation, a: np.ndarray, wrench: np.ndarray, joints: np.ndarray,
                        varying_wrench: bool) -> np.ndarray:
        """data.f of the joints for the trials of each state: rnea of trial 0, the others as its increments.

        The trials of a state share its q and v (:mod:`.reaction_increments`); without constant motion subspaces,
        one rnea per trial.

        Args:
            record: The evaluation (q, v).
            a: The trials' accelerations, (b T, nv), state by state.
            wrench: The trials' wrenches on the wrench joints, (b T, nW, 6).
            joints: The joints whose reactions to return.
            varying_wrench: Whether the trials' wrenches differ (loops).

        Returns:
            Reactions (b T, len(joints), 6) [f, m] in joint frames.
        """
        b = record.batch
        trials = len(a) // b
        tables = self._tables
        if tables is None:
            rows = np.repeat(np.arange(b), trials)
            return self.rnea(record, a, wrench, rows=rows, joints=joints)
        key = (b, trials)
        buffers = self._trial_buffers.get(key)
        if buffers is None:
            if len(self._trial_buffers) > 8:
                self._trial_buffers.clear()
            nj = self.model.njoints
            buffers = self._trial_buffers[key] = (np.empty((b, nj, 12)), np.empty((b, nj, 6)),
                                                  np.empty((b * trials, len(joints), 6)))
        placement, first_forces, out = buffers
        model, data, fext, views = self.model, self.data, self.fext, self.views
        fext_rows, source = self._wrench_source(wrench)
        fext_view, f, relative = self._fext_view, views.f, views.relative
        q, v = record.q, record.v
        for s in range(b):
            first = s * trials
            fext_view[fext_rows] = source[first]
            pin.rnea(model, data, q[s], v[s], a[first], fext)
            placement[s] = relative  # liMi of this state (rnea does not update oMi)
            first_forces[s] = f
        reaction_increments(tables.tree, tables.subspace, tables.inertia, placement, first_forces, a, wrench,
                            self.wrench_joints, varying_wrench, joints, trials, out, a, wrench, 1, placement, False)
        return out

    def _wrench_source(self, wrench: np.ndarray) -> tuple[slice | np.ndarray, np.ndarray]:
        """The rows of the external force vector to write each state's wrenches into, and the wrenches.

        The wrench joints lo..hi-1 in a row (the points of one body): a slice (a basic copy per state); else the
        joints themselves (a scatter per state; the vector's other rows stay zero, as nothing writes them).
        """
        return self._fext_rows, wrench

    def output_pass(self, record: Evaluation, reaction_joints: np.ndarray) -> dict[str, np.ndarray]:
        """The joints' placements, velocities, accelerations and the reactions of the true motion a, per state.

        The reactions are those of rnea(q, v, a, f_ext) with the total wrenches. When the evaluation kept its bias
        rnea (record.rnea_base: rnea(q, v, a_known, f_ext) with the element wrenches; its liMi, or the single pass's
        oMi, and data.f), all of them come from one kernel over the batch, with no pinocchio call
        (:func:`.sample_increments`): oMi composed from liMi, the joints' velocities and accelerations by their
        recursion from liMi (as
        forwardKinematics(q, v, a) computes them), the reactions as the exact increments from (a_known, element
        wrenches) to (a, total wrenches). Else per state forwardKinematics(q, v, a) and rnea.

        Args:
            record: The evaluation (q, v, a, total_wrench).
            reaction_joints: Joints whose reactions data.f to return.

        Returns:
            reactions (b, r, 6) [f, m] in joint frames; placement (b, nj, 12) (oMi buffers, laid out as
            :attr:`DataViews.placement`), velocity and acceleration (b, nj, 6) of every joint (joint frames; the
            accelerations without gravity, as forwardKinematics leaves data.a).
        """
        base, tables = record.rnea_base, self._tables
        if base is None or tables is None:
            return self._output_rnea_pass(record, reaction_joints)
        b, nj = record.batch, self.model.njoints
        placement, velocity, acceleration = np.empty((b, nj, 12)), np.empty((b, nj, 6)), np.empty((b, nj, 6))
        reactions = np.empty((b, len(reaction_joints), 6))
        sample_increments(tables.tree, tables.subspace, tables.inertia, base[0], base[1], record.a,
                          record.total_wrench, self.wrench_joints, self.loop_reactions.active,
                          np.asarray(reaction_joints, dtype=np.int64), reactions, record.a_known, record.wrench,
                          placement, record.base_world, record.v, velocity, acceleration)
        return {"reactions": reactions, "placement": placement, "velocity": velocity, "acceleration": acceleration}

    def _output_rnea_pass(self, record: Evaluation, reaction_joints: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`output_pass` without a kept bias rnea: per state forwardKinematics(q, v, a) and rnea."""
        model, data, fext, views = self.model, self.data, self.fext, self.views
        b, nj = record.batch, model.njoints
        placement, velocity, acceleration = np.empty((b, nj, 12)), np.empty((b, nj, 6)), np.empty((b, nj, 6))
        forces = np.empty((b, nj, 6))
        fext_rows, source = self._wrench_source(record.total_wrench)
        fext_view, f = self._fext_view, views.f
        q, v, a = record.q, record.v, record.a
        for i in range(b):
            pin.forwardKinematics(model, data, q[i], v[i], a[i])
            placement[i] = views.placement
            velocity[i] = views.v
            acceleration[i] = views.a
            fext_view[fext_rows] = source[i]
            pin.rnea(model, data, q[i], v[i], a[i], fext)
            forces[i] = f
        return {"reactions": forces[:, reaction_joints], "placement": placement, "velocity": velocity,
                "acceleration": acceleration}
