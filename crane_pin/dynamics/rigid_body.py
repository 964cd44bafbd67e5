"""The pinocchio passes, per state.

The configuration (loops closed), the kinematics of the element points, the mass matrix (CRBA), rnea with the
external wrenches, and the joint reactions from data.f.

Pinocchio runs one state at a time; everything else is numpy over the batch. The external wrenches go into one
pinocchio force vector through a view of its memory, and the joint reactions, placements and velocities are read
through :class:`~crane_pin.dynamics.data_views.DataViews` (no Python accessor per joint).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import SolverError
from .cuts.base import CutGeometry
from .cuts.loops import Placements, placement_pass, solve_closure_batch
from .cuts.reactions import LoopReactions
from .data_views import DataViews, force_vector_view

if TYPE_CHECKING:
    from .assembly import Assembly
    from .workspace import Evaluation

__all__ = ["RigidBody", "SAME_Q", "SAME_QV"]

SAME_Q, SAME_QV = 1, 2  # what a state of a batch shares with its first state (RigidBody.kinematics)
# The record fields that a state's configuration fixes, and those its velocity adds (the dependent rows of v and
# a_known, which the closure fills, are copied whole: the other rows are the same in the sharing states).
_CONFIGURATION = ("q", "dq", "transfer", "rotation", "translation", "loop_jacobian", "loop_solve",
                  "loop_wrench_matrix", "friction_rows", "cut_reaction_matrix", "cut_rotation", "cut_translation")
_VELOCITY = ("v", "a_known", "joint_velocity")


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
        self.wrench_joints = assembly.wrench_joints
        self.point_joints = assembly.points.unique
        self.loop_reactions = LoopReactions(assembly)
        self._upper = np.triu_indices(model.nv, 1)
        self._zero_a = np.zeros(model.nv)

    # ------------------------------------------------------------------------------------------------ kinematics
    def kinematics(self, record: Evaluation, *, with_mass: bool = True, close: bool = True,
                   shared: np.ndarray | None = None, loops: bool = True) -> None:
        """Per state: q (loops closed), the dependent velocities and known accelerations, T, the points' joints, M.

        With loops and ``close``, the dependent coordinates are solved by Newton's method from the state's dq_D,
        their velocities from C v = 0 and the dependent accelerations' known part -C_D^-1 (C_P a_P + gamma); T gets
        its dependent rows -C_D^-1 C_F. Without ``close`` (a given motion) q is taken as it is. The pinocchio
        passes run per state; the loops' geometry of all states is a few array expressions.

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

        Raises:
            SolverError: If the loops cannot close or are at a singular configuration.
        """
        b = record.batch
        if shared is None:
            kind = np.zeros(b, dtype=int)
            fresh = moving = np.arange(b)
        else:
            kind = np.asarray(shared, dtype=int).copy()
            kind[0] = 0
            fresh = np.flatnonzero(kind == 0)
            moving = np.flatnonzero(kind != SAME_QV)  # the states whose velocity terms are computed
        closing = loops and self.loop_reactions.active
        geometries = None  # the cuts' geometry of every state, when the closure has it (no sharing)
        if closing:
            fresh_geometries = self._configurations(record, fresh, close)
            if shared is None:
                geometries = fresh_geometries
        elif close:
            model, q_ref = self.model, self.assembly.q_ref
            for i in fresh:
                record.q[i] = pin.integrate(model, q_ref, record.dq[i])
        copied = shared is not None
        if copied:
            for i in np.flatnonzero(kind == SAME_Q):
                self._copy_state(record, int(i), _CONFIGURATION)
        self._velocity_pass(record, moving, kind == 0, with_mass, close, closing, geometries)
        if copied:
            for i in np.flatnonzero(kind == SAME_QV):  # (state 0 is complete now)
                self._copy_state(record, int(i), _CONFIGURATION + _VELOCITY)
            if with_mass:
                record.mass[kind != 0] = record.mass[0]
            upper = self._upper  # crba fills the upper triangle
            record.mass[:, upper[1], upper[0]] = record.mass[:, upper[0], upper[1]]

    def _configurations(self, record: Evaluation, rows: np.ndarray, close: bool) -> CutGeometry:
        """With loops: q (closed), C, C_D^-1, the cut-joint wrenches, T and the points' placements of the states.

        Returns:
            The cuts' geometry of the states.
        """
        asm, model, data, views, loops = self.assembly, self.model, self.data, self.views, self.assembly.loops
        if close:
            dq = record.dq[rows]
            q, residual, _, placements = solve_closure_batch(model, data, views, loops, asm.q_ref, dq, asm.dependent)
            open_ = ~(residual <= 1e-9)
            if open_.any():
                k = int(np.argmax(open_))
                raise SolverError(
                    f"t={float(record.times[rows[k]]):.6g} s: the loops {', '.join(loops.names)} cannot close "
                    f"(residual {residual[k]:.3g}): the mechanism left its range"
                )
            record.dq[rows] = dq
            record.q[rows] = q
        else:
            placements = Placements.empty(len(rows), 2 * len(loops), model)
            placement_pass(model, data, views, loops, record.q[rows], placements, np.arange(len(rows)))
        geometries = self.loop_reactions.geometry(record, rows, placements)
        if close:
            record.transfer[rows[:, None], asm.dependent[None, :]] = -record.loop_solve[rows] @ (
                record.loop_jacobian[rows][:, :, asm.free])
        record.rotation[rows] = placements.joint_rotation[:, self.point_joints]
        record.translation[rows] = placements.joint_translation[:, self.point_joints]
        record.cut_rotation[rows] = placements.frame_rotation
        record.cut_translation[rows] = placements.frame_translation
        return geometries

    def _velocity_pass(self, record: Evaluation, rows: np.ndarray, fresh: np.ndarray, with_mass: bool,
                       close: bool, loops_active: bool, geometries: CutGeometry | None = None) -> None:
        """Per state forwardKinematics(q, v (, 0)) and, for the fresh states (a mask), crba; with loops v_D, then a_D.

        Without loops (or with loops_active False: left open) the placements of the points' joints are read here
        too. With loops:
        v_D = -C_D^-1 (C_F v_F + C_P v_P) before the pass and a_D = -C_D^-1 (C_P a_P
        + gamma) after it.
        """
        asm, model, data, views = self.assembly, self.model, self.data, self.views
        joints = self.point_joints
        every = len(rows) == record.batch  # (then the rows' arrays are the record's own: no gathering)
        if loops_active and close and len(rows):
            jac = record.loop_jacobian if every else record.loop_jacobian[rows]
            solve = record.loop_solve if every else record.loop_solve[rows]
            record.v[:, asm.dependent] = 0.0  # then C v = C_F v_F + C_P v_P
            v = record.v if every else record.v[rows]
            dependent_v = -(solve @ (jac @ v[..., None]))[..., 0]
            if every:
                record.v[:, asm.dependent] = dependent_v
            else:
                record.v[rows[:, None], asm.dependent[None, :]] = dependent_v
        frame_joints = self.assembly.loops.frame_joints
        n_frames = len(frame_joints)
        velocity, acceleration = np.empty((len(rows), n_frames, 6)), np.empty((len(rows), n_frames, 6))
        rotation = np.empty((len(rows), n_frames, 3, 3))
        for k, i in enumerate(rows):
            qi, vi = record.q[i], record.v[i]
            if loops_active:
                pin.forwardKinematics(model, data, qi, vi, self._zero_a)
                velocity[k], acceleration[k] = views.v[frame_joints], views.a[frame_joints]
                rotation[k] = views.rotation[frame_joints]
            else:
                pin.forwardKinematics(model, data, qi, vi)
                record.rotation[i] = views.rotation[joints]
                record.translation[i] = views.translation[joints]
            record.joint_velocity[i] = views.v[joints]
            if with_mass and fresh[i]:
                record.mass[i] = pin.crba(model, data, qi)
        if loops_active and close and len(rows):
            loops = asm.loops
            if geometries is None or not every:
                geometries = loops.geometry_batch(record.cut_rotation[rows], record.cut_translation[rows])
            gamma = loops.gamma_batch(geometries, velocity, acceleration, rotation)[:, loops.kept]
            a = record.a_known if every else record.a_known[rows]  # zero but for the prescribed rows: C a = C_P a_P
            dependent_a = -(solve @ (jac @ a[..., None] + gamma[..., None]))[..., 0]
            if every:
                record.a_known[:, asm.dependent] = dependent_a
            else:
                record.a_known[rows[:, None], asm.dependent[None, :]] = dependent_a

    @staticmethod
    def _copy_state(record: Evaluation, i: int, fields: tuple[str, ...]) -> None:
        """Copy state 0's results of the given record fields into state i."""
        for name in fields:
            array = getattr(record, name)
            array[i] = array[0]

    # ------------------------------------------------------------------------------------------------ dynamics
    def _set_wrench(self, wrench: np.ndarray) -> None:
        self._fext_view[self.wrench_joints] = wrench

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
                  joints: np.ndarray | None = None, *, with_tau: bool = False
                  ) -> tuple[np.ndarray, np.ndarray | None]:
        """One rnea per state: the generalized forces (without joints, or with_tau) and the joints' data.f.

        Returns:
            (generalized forces (len(rows), nv), or an empty array when only reactions were asked for; reactions
            (len(rows), len(joints), 6) or None without joints).
        """
        model, data, fext, views = self.model, self.data, self.fext, self.views
        index = range(record.batch) if rows is None else rows
        want_tau = joints is None or with_tau
        tau = np.empty((len(index), model.nv) if want_tau else (0, model.nv))
        reactions = None if joints is None else np.empty((len(index), len(joints), 6))
        q, v = record.q, record.v
        for k, i in enumerate(index):
            self._set_wrench(wrench[k])
            generalized = pin.rnea(model, data, q[i], v[i], a[k], fext)
            if want_tau:
                tau[k] = generalized
            if reactions is not None:
                reactions[k] = views.f[joints]
        return tau, reactions

    def output_pass(self, record: Evaluation, reaction_joints: np.ndarray) -> dict[str, np.ndarray]:
        """Per state forwardKinematics(q, v, a) and rnea(q, v, a, f_ext) with the total wrenches.

        The placements, velocities and accelerations (without gravity) are read after forwardKinematics (rnea
        updates neither oMi nor a gravity-free data.a), the reactions data.f after rnea.

        Args:
            record: The evaluation (q, v, a, total_wrench).
            reaction_joints: Joints whose reactions data.f to return.

        Returns:
            reactions (b, r, 6) [f, m] in joint frames; rotation (b, nj, 3, 3), translation (b, nj, 3), velocity
            and acceleration (b, nj, 6) of every joint (joint frames).
        """
        model, data, fext, views = self.model, self.data, self.fext, self.views
        b, nj = record.batch, model.njoints
        out = {
            "reactions": np.empty((b, len(reaction_joints), 6)), "rotation": np.empty((b, nj, 3, 3)),
            "translation": np.empty((b, nj, 3)), "velocity": np.empty((b, nj, 6)), "acceleration": np.empty((b, nj, 6)),
        }
        q, v, a, wrench = record.q, record.v, record.a, record.total_wrench
        for i in range(b):
            pin.forwardKinematics(model, data, q[i], v[i], a[i])
            out["rotation"][i] = views.rotation
            out["translation"][i] = views.translation
            out["velocity"][i] = views.v
            out["acceleration"][i] = views.a
            self._set_wrench(wrench[i])
            pin.rnea(model, data, q[i], v[i], a[i], fext)
            out["reactions"][i] = views.f[reaction_joints]
        return out
