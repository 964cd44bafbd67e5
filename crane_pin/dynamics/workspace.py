"""The evaluation record: every intermediate result of one evaluation of the equations of motion.

An evaluation is a function of (t, x) alone. What it computes on the way (the configuration, the kinematics of the
element points, M and its factor, the element wrenches, the reactions, the normal forces, the friction, the
multipliers, the drive loads) is written into one :class:`Evaluation`, which is passed along: every output (the
derivative, energies, powers, reactions, samples) is computed from a record, never from "the last call".

The per-state arrays that the pinocchio passes fill are preallocated once per batch size in a :class:`Workspace`;
a record is valid until the next evaluation of the same batch size (like pinocchio's Data).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .elements import Bristles, DriveLoads, LineState, SupportForces

__all__ = ["Evaluation", "Workspace"]


_EMPTY = np.zeros(0)
_EMPTY.setflags(write=False)

_REQUIRED = (
    "times", "states", "motion", "dq", "q", "v", "a_known", "mass", "transfer", "rotation", "translation",
    "joint_velocity", "friction_rows", "loop_jacobian", "loop_solve", "loop_wrench_matrix", "cut_reaction_matrix",
    "cut_rotation", "cut_translation",
)
_COMPUTED = (
    "a", "point_velocity", "wrench", "joint_tau", "bias", "rhs_free", "normal", "friction_torque",
    "friction_force", "friction_tau", "multipliers", "total_wrench", "drive_load", "a_free", "xdot",
    "joint_reactions", "element_out",
)


class Evaluation:
    """One evaluation of a batch of b states (shapes with b first; nv, nq: pinocchio sizes; nF free coordinates).

    Attributes:
        times: (b,) [s].
        states: (b, layout.size).
        motion: (3, b, nP) position, velocity, acceleration of the prescribed drives.
        dq: (b, nv) configuration increments from q_ref (dependent ones: solved).
        q: (b, nq) configuration.
        v: (b, nv) velocities (dependent ones from C v = 0).
        a_known: (b, nv) the accelerations' known part: prescribed and, with loops, -C_D^-1 (C_P a_P + gamma).
        a: (b, nv) the accelerations, a_known + T a_F (after the solve).
        mass: (b, nv, nv) M, symmetric.
        transfer: (b, nv, nF) T.
        rotation, translation, joint_velocity: the element points' joints (b, m, 3, 3), (b, m, 3), (b, m, 6).
        point_velocity: (b, n_points, 3) world velocities of the element points.
        supports, lines: what the support and line elements computed.
        wrench: (b, nW, 6) element wrenches on the wrench joints, joint frames [f, m].
        drive: the flexible and force drives' loads; joint_tau (b, nv) their generalized forces.
        at_rest: The drives' references held at their values, their rates zero (the static equilibrium).
        bias: (b, nv) rnea(q, v, a_known, f_ext) = M a_known + h - J^T f_ext.
        factor: the reduced mass matrix T^T M T, factored (Cholesky), per state.
        rhs_free: (b, nF) T^T (tau - bias).
        bristles: the bristle kinematics; normal (b, nf) [N]; friction_torque, friction_force (b, nf).
        friction_tau: (b, nv) the friction as generalized forces.
        friction_rows: (b, nf, nv) the velocity rows g of the friction elements.
        loop_jacobian, loop_solve: (b, rows, nv) C (kept rows), (b, rows, rows) C_D^-1.
        loop_wrench_matrix: (b, nW, 6, rows) joint wrenches per unit multiplier.
        cut_reaction_matrix: (b, n_cut_friction, 6, rows) cut-joint reactions in the cut frames per unit multiplier.
        cut_rotation, cut_translation: (b, 2 n_loops, 3, 3), (b, 2 n_loops, 3) world placements of the cut frames.
        multipliers: (b, rows) lambda; total_wrench (b, nW, 6) element and cut-joint wrenches.
        drive_load: (b, nP) loads of the prescribed drives.
        a_free: (b, nF); xdot: (b, layout.size).
        joint_reactions: (b, njoints, 6) data.f of every joint (inverse dynamics without loops).
        element_out: (b, k) the point elements' outputs, which supports and lines view (forces.py).
        shared: (b,) what each state shares with state 0 (RigidBody.kinematics: a Jacobian's columns), or None.
        rnea_base: the bias rnea's liMi (or oMi: base_world) and data.f of each state, (b, nj, 12), (b, nj, 6),
            when the evaluation kept them (stages.ForwardStages.run), or None.
        base_world: (a property) whether rnea_base holds oMi rather than liMi: unforced is not None.
        unforced: the single pass's rnea(q, v, a_known, 0) of each state: tau (b, nv), the oMi buffer
            (b, nj, 12) and data.f (b, nj, 6), the base of the bias (stages.forward_stage); or None.
    """

    times: np.ndarray
    states: np.ndarray
    motion: np.ndarray
    dq: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a_known: np.ndarray
    mass: np.ndarray
    transfer: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    joint_velocity: np.ndarray
    friction_rows: np.ndarray
    loop_jacobian: np.ndarray
    loop_solve: np.ndarray
    loop_wrench_matrix: np.ndarray
    cut_reaction_matrix: np.ndarray
    cut_rotation: np.ndarray
    cut_translation: np.ndarray
    a: np.ndarray
    point_velocity: np.ndarray
    wrench: np.ndarray
    joint_tau: np.ndarray
    bias: np.ndarray
    rhs_free: np.ndarray
    normal: np.ndarray
    friction_torque: np.ndarray
    friction_force: np.ndarray
    friction_tau: np.ndarray
    multipliers: np.ndarray
    total_wrench: np.ndarray
    drive_load: np.ndarray
    a_free: np.ndarray
    xdot: np.ndarray
    joint_reactions: np.ndarray
    element_out: np.ndarray
    supports: SupportForces | None
    lines: LineState | None
    drive: DriveLoads | None
    bristles: Bristles | None
    factor: Any
    shared: np.ndarray | None
    rnea_base: tuple[np.ndarray, np.ndarray] | None
    unforced: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    at_rest: bool

    def __init__(self, arrays: dict[str, np.ndarray], at_rest: bool = False) -> None:
        """A record over the given arrays (the required fields); the computed ones start empty (class defaults)."""
        self.__dict__.update(arrays)
        self.at_rest = at_rest

    @property
    def batch(self) -> int:
        """Number of states b."""
        return len(self.times)

    @property
    def base_world(self) -> bool:
        """Whether rnea_base holds oMi rather than liMi: the single pass ran (its base is its crba's oMi)."""
        return self.unforced is not None


for _name in _COMPUTED:  # the computed fields start empty: class attributes until an evaluation sets them
    setattr(Evaluation, _name, _EMPTY)
for _name in ("supports", "lines", "drive", "bristles", "factor", "shared", "rnea_base", "unforced"):
    setattr(Evaluation, _name, None)


class Workspace:
    """Per batch size, the arrays that the per-state pinocchio passes fill, allocated once.

    Args:
        nq, nv, n_free, n_state: Sizes of q, v, the free coordinates and the state.
        n_point_joints: Joints of the element points.
        n_friction: Friction elements; friction_rows: their constant velocity rows (nf, nv).
        n_rows, n_wrench, n_cut_friction: Kept closure rows, wrench joints, friction elements on cut joints.
        selection: T without loops (nv, nF).
        n_cut_frames: Frames of the cut joints (2 per loop).
    """

    def __init__(self, nq: int, nv: int, n_point_joints: int, friction_rows: np.ndarray, n_rows: int,
                 n_wrench: int, n_cut_friction: int, selection: np.ndarray, n_cut_frames: int = 0) -> None:
        self.sizes = (nq, nv, n_point_joints, n_rows, n_wrench, n_cut_friction)
        self.n_cut_frames = n_cut_frames
        self.friction_rows = friction_rows
        self.selection = selection
        self._arrays: dict[int, dict[str, np.ndarray]] = {}
        self._frictionless: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def allocate(self, b: int) -> dict[str, np.ndarray]:
        """New arrays of batch size b (the forward stages keep their own: stages.ForwardPlan)."""
        nq, nv, m, rows, n_wrench, n_cut = self.sizes
        return {
            "dq": np.zeros((b, nv)), "q": np.zeros((b, nq)), "v": np.zeros((b, nv)),
            "a_known": np.zeros((b, nv)), "mass": np.zeros((b, nv, nv)),
            "transfer": np.repeat(self.selection[None], b, axis=0),
            "rotation": np.zeros((b, m, 3, 3)), "translation": np.zeros((b, m, 3)),
            "joint_velocity": np.zeros((b, m, 6)),
            "friction_rows": np.repeat(self.friction_rows[None], b, axis=0),
            "loop_jacobian": np.zeros((b, rows, nv)), "loop_solve": np.zeros((b, rows, rows)),
            "loop_wrench_matrix": np.zeros((b, n_wrench, 6, rows)),
            "cut_reaction_matrix": np.zeros((b, n_cut, 6, rows)),
            "cut_rotation": np.zeros((b, self.n_cut_frames, 3, 3)),
            "cut_translation": np.zeros((b, self.n_cut_frames, 3)),
        }

    def arrays(self, b: int) -> dict[str, np.ndarray]:
        """The preallocated arrays of batch size b (created on first use)."""
        arrays = self._arrays.get(b)
        if arrays is None:
            arrays = self.allocate(b)
            if len(self._arrays) > 8:  # a few batch sizes recur (1, the Jacobian's, the samples'); others are rare
                self._arrays.clear()
            self._arrays[b] = arrays
        return arrays

    def frictionless(self, record: Evaluation) -> None:
        """The friction fields of a record without friction elements (arrays of the batch size, allocated once).

        friction_tau = 0 (b, nv); normal, friction_torque, friction_force (b, 0).
        """
        arrays = self._frictionless.get(record.batch)
        if arrays is None:
            if len(self._frictionless) > 8:
                self._frictionless.clear()
            arrays = self._frictionless[record.batch] = (np.zeros_like(record.v), np.zeros((record.batch, 0)))
        else:
            arrays[0].fill(0.0)  # (a caller may have written into it)
        record.friction_tau = arrays[0]
        record.normal = record.friction_torque = record.friction_force = arrays[1]

    def record(self, times: np.ndarray, states: np.ndarray, motion: np.ndarray, at_rest: bool = False,
               arrays: dict[str, np.ndarray] | None = None) -> Evaluation:
        """A fresh record over the arrays of batch size len(times) (or over the given ones: :meth:`allocate`)."""
        if arrays is None:
            arrays = self.arrays(len(times))
        # C-contiguous states: the kernels that read them compile one specialization (and build_system warms it)
        arrays["times"], arrays["states"], arrays["motion"] = times, np.ascontiguousarray(states), motion
        return Evaluation(arrays, at_rest)
