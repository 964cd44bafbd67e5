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
from .cuts import solve_closure
from .cuts.reactions import LoopReactions
from .data_views import DataViews, force_vector_view

if TYPE_CHECKING:
    from .assembly import Assembly
    from .workspace import Evaluation

__all__ = ["RigidBody"]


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
    def kinematics(self, record: Evaluation, *, with_mass: bool = True, close: bool = True) -> None:
        """Per state: q (loops closed), the dependent velocities and known accelerations, T, the points' joints, M.

        With loops and ``close``, the dependent coordinates are solved by Newton's method from the state's dq_D,
        their velocities from C v = 0 and the dependent accelerations' known part -C_D^-1 (C_P a_P + gamma); T gets
        its dependent rows -C_D^-1 C_F. Without ``close`` (a given motion) q is taken as it is.

        Raises:
            SolverError: If the loops cannot close or are at a singular configuration.
        """
        asm, model, data, views = self.assembly, self.model, self.data, self.views
        loops, reactions = asm.loops, self.loop_reactions
        dependent, free, prescribed = asm.dependent, asm.free, asm.prescribed
        joints = self.point_joints
        for i in range(record.batch):
            if reactions.active:
                if close:
                    qi, residual, _ = solve_closure(model, data, views, loops, asm.q_ref, record.dq[i], dependent)
                    if not residual <= 1e-9:
                        raise SolverError(
                            f"t={float(record.times[i]):.6g} s: the loops {', '.join(loops.names)} cannot close "
                            f"(residual {residual:.3g}): the mechanism left its range"
                        )
                    record.q[i] = qi
                else:
                    qi = record.q[i]
                    pin.computeJointJacobians(model, data, qi)
                    pin.updateFramePlacements(model, data)
                reactions.state_geometry(i, record, data, views)
                jac, solve = record.loop_jacobian[i], record.loop_solve[i]
                v = record.v[i]
                if close:
                    v[dependent] = -solve @ (jac[:, free] @ v[free] + jac[:, prescribed] @ v[prescribed])
                pin.forwardKinematics(model, data, qi, v, self._zero_a)
                pin.updateFramePlacements(model, data)
                if close:
                    gamma = loops.gamma(data, loops.geometries(views))[loops.kept]
                    a = record.a_known[i]
                    a[dependent] = -solve @ (jac[:, prescribed] @ a[prescribed] + gamma)
                    record.transfer[i, dependent] = -solve @ jac[:, free]
            else:
                if close:
                    qi = pin.integrate(model, asm.q_ref, record.dq[i])
                    record.q[i] = qi
                else:
                    qi = record.q[i]
                pin.forwardKinematics(model, data, qi, record.v[i])
            record.rotation[i] = views.rotation[joints]
            record.translation[i] = views.translation[joints]
            record.joint_velocity[i] = views.v[joints]
            if with_mass:
                record.mass[i] = pin.crba(model, data, qi)
        if with_mass:  # crba fills the upper triangle
            upper = self._upper
            record.mass[:, upper[1], upper[0]] = record.mass[:, upper[0], upper[1]]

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
        model, data, fext, views = self.model, self.data, self.fext, self.views
        index = range(record.batch) if rows is None else rows
        out = np.empty((len(index), model.nv)) if joints is None else np.empty((len(index), len(joints), 6))
        q, v = record.q, record.v
        for k, i in enumerate(index):
            self._set_wrench(wrench[k])
            tau = pin.rnea(model, data, q[i], v[i], a[k], fext)
            if joints is None:
                out[k] = tau
            else:
                out[k] = views.f[joints]
        return out

    def output_pass(self, record: Evaluation, joints: np.ndarray, load_joints: list[int]) -> dict[str, np.ndarray]:
        """Per state: forwardKinematics(q, v, a), the joints' placements, velocities, accelerations and energies.

        The kinetic and potential energy of the model, and the kinetic energy of the load joints' bodies [J].

        Returns:
            rotation (b, m, 3, 3), translation (b, m, 3), velocity and acceleration (b, m, 6) of the joints, and
            kinetic, potential, load_kinetic (b,).
        """
        model, data, views = self.model, self.data, self.views
        b, m = record.batch, len(joints)
        out = {
            "rotation": np.empty((b, m, 3, 3)), "translation": np.empty((b, m, 3)), "velocity": np.empty((b, m, 6)),
            "acceleration": np.empty((b, m, 6)), "kinetic": np.empty(b), "potential": np.empty(b),
            "load_kinetic": np.zeros(b),
        }
        for i in range(b):
            pin.forwardKinematics(model, data, record.q[i], record.v[i], record.a[i])  # data.a without gravity
            out["rotation"][i] = views.rotation[joints]
            out["translation"][i] = views.translation[joints]
            out["velocity"][i] = views.v[joints]
            out["acceleration"][i] = views.a[joints]
            out["kinetic"][i] = pin.computeKineticEnergy(model, data)
            out["potential"][i] = pin.computePotentialEnergy(model, data)
            for j in load_joints:
                out["load_kinetic"][i] += 0.5 * model.inertias[j].vtiv(data.v[j])
        return out
