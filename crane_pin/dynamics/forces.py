"""The applied forces of an evaluation, and their energies and powers from the same record.

The point elements (supports, springs, ropes, slings) become joint wrenches; the flexible and force drives and the
URDF joint damping become generalized forces. One kernel (:func:`point_element_forces`) does all point elements of
a batch: per state, the world positions and velocities of the element points (points.py), the support law
(supports.py) on the support rows, the line law (line_forces.py) on the line rows, and the wrenches of all point
forces on the wrench joints (record.wrench), written directly. The drives are a second kernel (drives.py), called
only when there are flexible or force drives or damped joints.

The kernels write into arrays kept per batch size (like the workspace's, :class:`_Outputs`): the record's supports,
lines, wrench, point_velocity, drive and joint_tau are views of them, valid until the next evaluation of the same
batch size.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .elements.drives import DriveLoads, delivered_power
from .elements.line_forces import LineState, line_law
from .elements.supports import SupportForces, support_law
from .jit import kernel
from .points import add_point_wrench, point_position, point_velocity

if TYPE_CHECKING:
    from .assembly import Assembly
    from .workspace import Evaluation

__all__ = ["ElementForces", "point_element_forces"]

# Offsets of the output row of one state (_Layout.offsets), by name: where each array of the state starts.
POSITION, VELOCITY, FORCE, DEFLECTION, PHI, SLIP_RATE, PATCH, SUPPORT_SUMS = 0, 1, 2, 3, 4, 5, 6, 7
REST, STIFFNESS, REEL_RATE, LENGTH, RATE, TENSION, DIRECTION, LINE_SUMS, END = 8, 9, 10, 11, 12, 13, 14, 15, 16


@kernel
def point_element_forces(rotation: np.ndarray, translation: np.ndarray, joint_velocity: np.ndarray,
                         states: np.ndarray, slip_start: int, points: np.ndarray, local: np.ndarray,
                         support_params: np.ndarray, line_params: np.ndarray, offsets: np.ndarray, out: np.ndarray,
                         flags: np.ndarray, wrench: np.ndarray, supports_only: bool) -> None:
    """The point elements of every state of a batch: kinematics, supports, lines and the wrenches on the joints.

    Per state i: r_p = R p + t and dr_p/dt = R (v + w x p) for every point (points.py); the support law on the
    first ns points (supports.py), with the pads' slips s from the state; the line law on the other points
    (line_forces.py), with L0, k and dL0/dt as the row holds them; the wrench (R^T F, p x R^T F) of every point force
    added to its wrench joint (a point on the world is left out).

    Args:
        rotation: Rotations of the points' joints, shape (b, m, 3, 3).
        translation: Their world positions [m], shape (b, m, 3).
        joint_velocity: Their spatial velocities [v, w] in their frames, shape (b, m, 6).
        states: The states, shape (b, size): the pads' slips s at slip_start, 2 per pad.
        slip_start: Where the slips start in a state.
        points: Per point [its joint among the m, its wrench joint or -1], shape (n, 2).
        local: Per point p in its joint frame [m], shape (n, 3).
        support_params: The supports' parameters (supports.py), shape (ns, 11).
        line_params: The line elements' parameters (line_forces.py), shape (nl, 2).
        offsets: Where each output starts in a state's row (the module's POSITION ... END), shape (17,).
        out: The outputs of every state, shape (b, offsets[END]) (written; REST, STIFFNESS and REEL_RATE read).
        flags: contact of each support, then slack of each line element, shape (b, ns + nl) (written).
        wrench: The wrenches [f, m] of the wrench joints in their frames [N, N m], shape (b, nW, 6) (written).
        supports_only: The kinematics and the supports only (the switching functions).
    """
    n, ns, nl = points.shape[0], support_params.shape[0], line_params.shape[0]
    nu = (offsets[SLIP_RATE + 1] - offsets[SLIP_RATE]) // 2
    for i in range(out.shape[0]):
        row = out[i]
        position = row[offsets[POSITION] : offsets[POSITION] + 3 * n].reshape((n, 3))
        velocity = row[offsets[VELOCITY] : offsets[VELOCITY] + 3 * n].reshape((n, 3))
        force = row[offsets[FORCE] : offsets[FORCE] + 3 * n].reshape((n, 3))
        for p in range(n):
            j = points[p, 0]
            point_position(rotation[i, j], translation[i, j], local[p], position[p])
            point_velocity(rotation[i, j], joint_velocity[i, j], local[p], velocity[p])
        if ns:
            slip = states[i, slip_start : slip_start + 2 * nu].reshape((nu, 2))
            support_law(position[:ns], velocity[:ns], slip, support_params, force[:ns],
                        row[offsets[DEFLECTION] : offsets[PHI]].reshape((ns, 3)), flags[i, :ns],
                        row[offsets[PHI] : offsets[SLIP_RATE]],
                        row[offsets[SLIP_RATE] : offsets[PATCH]].reshape((nu, 2)),
                        row[offsets[PATCH] : offsets[SUPPORT_SUMS]].reshape((nu, 2)),
                        row[offsets[SUPPORT_SUMS] : offsets[REST]])
        if supports_only:
            continue
        if nl:
            line_law(position[ns:], velocity[ns:], line_params, row[offsets[REST] : offsets[STIFFNESS]],
                     row[offsets[STIFFNESS] : offsets[REEL_RATE]], row[offsets[REEL_RATE] : offsets[LENGTH]],
                     row[offsets[LENGTH] : offsets[RATE]], row[offsets[RATE] : offsets[TENSION]],
                     row[offsets[TENSION] : offsets[DIRECTION]], flags[i, ns:],
                     row[offsets[DIRECTION] : offsets[LINE_SUMS]].reshape((nl, 3)), force[ns:],
                     row[offsets[LINE_SUMS] : offsets[END]])
        wrench[i] = 0.0
        for p in range(n):
            if points[p, 1] >= 0:
                add_point_wrench(rotation[i, points[p, 0]], local[p], force[p], wrench[i, points[p, 1]])


class _Outputs:
    """The output arrays of one batch size, and the element records over them (what the record's fields view)."""

    def __init__(self, forces: ElementForces, b: int) -> None:
        sizes = forces.offsets
        self.out = np.zeros((b, int(sizes[END])))
        self.flags = np.zeros((b, len(forces.supports) + len(forces.lines)), dtype=bool)
        self.wrench = np.zeros((b, forces.n_wrench, 6))
        self.joint_tau = np.zeros((b, forces.nv))
        self.zeros = np.zeros(b)
        self.last_time = np.nan  # of the hoisted lengths in the row (one state)
        n, ns, nl, nu = forces.points.n, len(forces.supports), len(forces.lines), forces.supports.n_pads

        def view(name: int, *shape: int) -> np.ndarray:
            part = self.out[:, sizes[name] : sizes[name + 1]].reshape(b, *shape)
            assert np.shares_memory(part, self.out) or not part.size
            return part

        self.point_velocity = view(VELOCITY, n, 3)
        force, velocity = view(FORCE, n, 3), self.point_velocity
        self.supports = SupportForces(
            force[:, :ns], view(DEFLECTION, ns, 3), velocity[:, :ns], self.flags[:, :ns], view(PHI, nu),
            view(SLIP_RATE, nu, 2), view(PATCH, nu, 2), view(SUPPORT_SUMS, 2)[:, 0], view(SUPPORT_SUMS, 2)[:, 1],
        ) if ns else None
        self.lines = LineState(
            view(REST, nl), view(STIFFNESS, nl), view(REEL_RATE, nl), view(LENGTH, nl), view(RATE, nl),
            view(TENSION, nl), self.flags[:, ns:], view(DIRECTION, nl, 3), force[:, ns:], view(LINE_SUMS, 3)[:, 0],
            view(LINE_SUMS, 3)[:, 1], view(LINE_SUMS, 3)[:, 2],
        ) if nl else None
        if self.lines is not None:  # the constants (the hoisted ropes' columns are filled per evaluation)
            lines = forces.lines
            self.lines.rest_length[:] = lines.rest_length
            self.lines.stiffness[:] = lines.stiffness
            self.lines.reel_rate[:] = 0.0
        self.drive: DriveLoads = forces.drives.outputs(b)


class ElementForces:
    """The point elements and drives of an assembly, evaluated over a record."""

    def __init__(self, assembly: Assembly) -> None:
        """Index the elements and pack the kernels' parameters.

        Args:
            assembly: The built system (the points: supports first, then the line elements, two per element).
        """
        self.assembly = assembly
        self.points = points = assembly.points
        self.supports, self.lines, self.drives = assembly.supports, assembly.lines, assembly.drives
        self.n_wrench = len(assembly.wrench_joints)
        self.nv = assembly.model.nv
        self.slip_start = int(assembly.layout.slip.start)
        assert (assembly.support_rows.start, assembly.support_rows.stop) == (0, len(self.supports))
        assert (assembly.line_rows.start, assembly.line_rows.stop) == (len(self.supports), points.n)
        wrench_slot = np.array([assembly.wrench_slot.get(int(j), -1) for j in points.joints], dtype=np.int64)
        self.point_index = np.ascontiguousarray(np.column_stack([points.slot, wrench_slot]).reshape(-1, 2),
                                                dtype=np.int64)
        self.offsets = self._offsets()
        damped = assembly.damped
        self._drive_index, self._drive_params = self.drives.kernel_arrays(damped, assembly.joint_damping[damped])
        self._drive_loads = len(self._drive_index) > 0  # flexible or force drives, or damped joints
        self._hoisted = bool(self.lines.reeled)
        self._outputs: dict[tuple[int, bool], _Outputs] = {}

    def _offsets(self) -> np.ndarray:
        """Where each output of a state starts in its row: the module's POSITION ... END."""
        n, ns, nl, nu = self.points.n, len(self.supports), len(self.lines), self.supports.n_pads
        sizes = [3 * n, 3 * n, 3 * n, 3 * ns, nu, 2 * nu, 2 * nu, 2, nl, nl, nl, nl, nl, nl, 3 * nl, 3]
        return np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)

    def _arrays(self, b: int, events: bool = False) -> _Outputs:
        """The output arrays of batch size b (the switching functions' apart)."""
        outputs = self._outputs.get((b, events))
        if outputs is None:
            if len(self._outputs) > 16:  # a few batch sizes recur (1, the Jacobian's, the samples'); others are rare
                self._outputs.clear()
            outputs = self._outputs[(b, events)] = _Outputs(self, b)
        return outputs

    def _point_elements(self, record: Evaluation, outputs: _Outputs, supports_only: bool) -> None:
        """The point elements' kernel over the record (the hoisted ropes' lengths first)."""
        if self._hoisted and not supports_only:
            times = record.times
            if not (len(times) == 1 and times[0] == outputs.last_time):  # Newton iterations share t
                assert outputs.lines is not None
                lines = outputs.lines
                self.lines.fill_lengths(times, lines.rest_length, lines.stiffness, lines.reel_rate)
                outputs.last_time = float(times[0]) if len(times) == 1 else np.nan
        states = record.states
        if not states.flags.c_contiguous:
            states = np.ascontiguousarray(states)
        point_element_forces(record.rotation, record.translation, record.joint_velocity, states, self.slip_start,
                             self.point_index, self.points.local, self.supports.params, self.lines.params,
                             self.offsets, outputs.out, outputs.flags, outputs.wrench, supports_only)
        record.point_velocity = outputs.point_velocity
        if outputs.supports is not None:
            record.supports = outputs.supports

    def apply(self, record: Evaluation) -> None:
        """Element forces -> record.supports, record.lines, record.wrench; drives -> record.drive, joint_tau."""
        outputs = self._arrays(record.batch)
        if self.points.n:
            self._point_elements(record, outputs, False)
            if outputs.lines is not None:
                record.lines = outputs.lines
        else:
            outputs.wrench[...] = 0.0
        record.wrench = outputs.wrench
        if self._drive_loads:
            self.drives.evaluate(record.times, record.q, record.v, outputs.drive, outputs.joint_tau,
                                 self._drive_index, self._drive_params, at_rest=record.at_rest)
        else:
            outputs.joint_tau[...] = 0.0
        record.drive = outputs.drive
        record.joint_tau = outputs.joint_tau

    def support_forces(self, record: Evaluation) -> None:
        """The support forces alone -> record.supports (the switching functions of the pads need no more)."""
        self._point_elements(record, self._arrays(record.batch, events=True), True)

    def elastic_energy(self, record: Evaluation) -> np.ndarray:
        """Energy in the springs of the drives, supports, springs and ropes [J], shape (b,)."""
        assert record.drive is not None
        return self._total(record.drive.elastic_energy, record.supports, record.lines, "elastic_energy")

    def dissipation(self, record: Evaluation) -> np.ndarray:
        """Power taken out by the dampers of the drives, supports, springs and ropes [W], shape (b,)."""
        assert record.drive is not None
        return self._total(record.drive.dissipation, record.supports, record.lines, "dissipation")

    def _total(self, drives: np.ndarray, supports: SupportForces | None, lines: LineState | None,
               name: str) -> np.ndarray:
        """A new array: the sum of the field ``name`` of the elements the record has (the drives' when they act)."""
        parts = [getattr(part, name) for part in (supports, lines) if part is not None]
        if self._drive_loads or not parts:
            parts.append(drives)
        total = parts[0] + parts[1] if len(parts) > 1 else parts[0].copy()
        for part in parts[2:]:
            total += part
        return total

    def drive_power(self, record: Evaluation) -> np.ndarray:
        """Power the drives and winches deliver [W], shape (b,)."""
        assert record.drive is not None
        out = np.empty(record.batch)
        winch = record.lines.winch_power if record.lines is not None else self._arrays(record.batch).zeros
        delivered_power(record.drive_load, record.motion, record.drive.power, winch, out)
        return out
