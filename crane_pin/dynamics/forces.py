"""The applied forces of an evaluation, and their energies and powers from the same record.

The point elements (supports, springs, ropes, slings) become joint wrenches; the flexible and force drives and the
URDF joint damping become generalized forces. Every point element takes the world positions and velocities of its
rows of the system's point set and returns its world forces at them; the forces of all points become the wrenches on
their joints in one expression (:meth:`PointSet.wrenches`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .assembly import Assembly
    from .workspace import Evaluation

__all__ = ["ElementForces"]


class ElementForces:
    """The point elements and drives of an assembly, evaluated over a record."""

    def __init__(self, assembly: Assembly) -> None:
        """Index the elements.

        Args:
            assembly: The built system.
        """
        self.assembly = assembly
        self.points = assembly.points
        self.supports, self.lines, self.drives = assembly.supports, assembly.lines, assembly.drives
        self.support_rows, self.line_rows = assembly.support_rows.rows, assembly.line_rows.rows
        self.n_wrench = len(assembly.wrench_joints)
        self.slip = assembly.layout.slip
        self.damped = assembly.damped
        self.damping = assembly.joint_damping[assembly.damped]
        self.nv = assembly.model.nv
        # the point wrenches are the wrench joints' wrenches as they are (no other wrench joint, none on the world)
        self._wrench_direct = (len(assembly.point_slots) == self.n_wrench
                               and np.array_equal(assembly.point_slots, np.arange(self.n_wrench))
                               and bool(np.all(assembly.point_on_body)))
        supports = assembly.support_rows  # the support forces are all the point forces
        self._supports_only = bool(len(self.supports)) and (supports.start, supports.stop) == (0, assembly.points.n)

    def apply(self, record: Evaluation) -> None:
        """Element forces -> record.supports, record.lines, record.wrench; drives -> record.drive, joint_tau."""
        asm, points, b = self.assembly, self.points, record.batch
        if points.n:
            rotation, position, velocity = self._point_kinematics(record)
            if self._supports_only:
                self._support_forces(record, position, velocity)
                assert record.supports is not None
                force = record.supports.force
            else:
                force = np.empty((b, points.n, 3))
                if len(self.supports):
                    self._support_forces(record, position, velocity)
                    assert record.supports is not None
                    force[:, self.support_rows] = record.supports.force
                if len(self.lines):
                    rows = self.line_rows
                    record.lines = self.lines.forces(record.times, position[:, rows], velocity[:, rows])
                    force[:, rows] = record.lines.force
            point_wrench = points.wrenches_at(rotation, force)
            if self._wrench_direct:
                record.wrench = point_wrench
            else:
                record.wrench = np.zeros((b, self.n_wrench, 6))
                record.wrench[:, asm.point_slots] = point_wrench[:, asm.point_on_body]
        else:
            record.wrench = np.zeros((b, self.n_wrench, 6))
        record.drive = self.drives.loads(record.times, record.q, record.v, at_rest=record.at_rest)
        record.joint_tau = self.drives.joint_torques(record.drive, self.nv)
        if len(self.damped):  # URDF <dynamics damping>: tau = -c dq/dt
            record.joint_tau[:, self.damped] -= self.damping * record.v[:, self.damped]

    def support_forces(self, record: Evaluation) -> None:
        """The support forces alone -> record.supports (the switching functions of the pads need no more)."""
        _, position, velocity = self._point_kinematics(record)
        self._support_forces(record, position, velocity)

    def _point_kinematics(self, record: Evaluation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The points' joint rotations (b, n, 3, 3), world positions and velocities (b, n, 3) (also kept)."""
        points = self.points
        rotation = points.point_rotations(record.rotation)
        position = points.positions_at(rotation, record.translation)
        velocity = points.velocities_at(rotation, record.joint_velocity)
        record.point_velocity = velocity
        return rotation, position, velocity

    def _support_forces(self, record: Evaluation, position: np.ndarray, velocity: np.ndarray) -> None:
        """record.supports from all points' positions and velocities (the support rows are taken)."""
        slip = record.states[:, self.slip].reshape(record.batch, -1, 2) if self.supports.n_pads else None
        if self._supports_only:
            record.supports = self.supports.forces(position, velocity, slip)
        else:
            rows = self.support_rows
            record.supports = self.supports.forces(position[:, rows], velocity[:, rows], slip)

    def elastic_energy(self, record: Evaluation) -> np.ndarray:
        """Energy in the springs of the drives, supports, springs and ropes [J], shape (b,)."""
        assert record.drive is not None
        energy = self.drives.elastic_energy(record.drive)
        if record.supports is not None:
            energy = energy + self.supports.elastic_energy(record.supports)
        if record.lines is not None:
            energy = energy + self.lines.elastic_energy(record.lines)
        return energy

    def dissipation(self, record: Evaluation) -> np.ndarray:
        """Power taken out by the dampers of the drives, supports, springs and ropes [W], shape (b,)."""
        assert record.drive is not None
        parts = [self.drives.dissipation(record.drive)] if self.drives.flexible else []
        if len(self.damped):
            v = record.v[:, self.damped]
            parts.append(np.einsum("bk,bk,k->b", v, v, self.damping))
        if record.supports is not None:
            parts.append(self.supports.dissipation(record.supports))
        if record.lines is not None:
            parts.append(self.lines.dissipation(record.lines))
        if not parts:
            return np.zeros(record.batch)
        power = parts[0]
        for part in parts[1:]:
            power = power + part
        return power

    def drive_power(self, record: Evaluation) -> np.ndarray:
        """Power the drives and winches deliver [W], shape (b,)."""
        assert record.drive is not None
        power = self.drives.power(record.drive, record.motion, record.v, record.drive_load)
        if record.lines is not None:
            power = power + self.lines.winch_power(record.lines)
        return power
