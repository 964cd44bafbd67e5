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

from typing import TYPE_CHECKING, Any

import numpy as np

from .elements.drives import DriveLoads
from .elements.line_forces import LineState, line_law
from .elements.supports import SupportForces, support_law
from .jit import kernel
from .points import add_point_wrench, point_position, point_velocity

if TYPE_CHECKING:
    from .assembly import Assembly
    from .workspace import Evaluation

__all__ = ["ElementForces", "element_column", "element_sum", "point_element_forces"]

# The kernel's index (ElementForces.index): the offsets of the outputs in a state's row, by name (where each array
# of the state starts), then the sizes, then per point its joint and wrench joint.
POSITION, VELOCITY, FORCE, DEFLECTION, PHI, SLIP_RATE, PATCH, SUPPORT_SUMS = 0, 1, 2, 3, 4, 5, 6, 7
REST, STIFFNESS, REEL_RATE, LENGTH, RATE, TENSION, DIRECTION, LINE_SUMS, END = 8, 9, 10, 11, 12, 13, 14, 15, 16
SLIP_START, N_POINTS, N_SUPPORTS, N_LINES, N_PADS, POINTS = 17, 18, 19, 20, 21, 22
DISSIPATION, ELASTIC_ENERGY, WINCH_POWER = 0, 1, 2  # the columns of the supports' and the lines' sums


@kernel
def point_element_forces(rotation: np.ndarray, translation: np.ndarray, joint_velocity: np.ndarray,
                         states: np.ndarray, index: np.ndarray, params: np.ndarray, out: np.ndarray,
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
        states: The states, shape (b, size): the pads' slips s from index[SLIP_START], 2 per pad.
        index: The offsets of the outputs in a row (POSITION ... END), SLIP_START, the numbers of points, supports,
            line elements and pads, then per point [its joint among the m, its wrench joint or -1], shape (22 + 2n,).
        params: Per point p in its joint frame [m] (n, 3), the supports' parameters (ns, 11) (supports.py), the line
            elements' (nl, 2) (line_forces.py), flattened in this order.
        out: The outputs of every state, shape (b, index[END]) (written; REST, STIFFNESS and REEL_RATE read).
        flags: contact of each support, then slack of each line element, shape (b, ns + nl) (written).
        wrench: The wrenches [f, m] of the wrench joints in their frames [N, N m], shape (b, nW, 6) (written).
        supports_only: The kinematics and the supports only (the switching functions).
    """
    n, ns, nl, nu, slip_start = index[N_POINTS], index[N_SUPPORTS], index[N_LINES], index[N_PADS], index[SLIP_START]
    points = index[POINTS : POINTS + 2 * n].reshape((n, 2))
    local = params[: 3 * n].reshape((n, 3))
    support_params = params[3 * n : 3 * n + 11 * ns].reshape((ns, 11))
    line_params = params[3 * n + 11 * ns : 3 * n + 11 * ns + 2 * nl].reshape((nl, 2))
    for i in range(out.shape[0]):
        row = out[i]
        position = row[index[POSITION] : index[VELOCITY]].reshape((n, 3))
        velocity = row[index[VELOCITY] : index[FORCE]].reshape((n, 3))
        force = row[index[FORCE] : index[DEFLECTION]].reshape((n, 3))
        for p in range(n):
            j = points[p, 0]
            point_position(rotation[i, j], translation[i, j], local[p], position[p])
            point_velocity(rotation[i, j], joint_velocity[i, j], local[p], velocity[p])
        if ns:
            slip = states[i, slip_start : slip_start + 2 * nu].reshape((nu, 2))
            support_law(position[:ns], velocity[:ns], slip, support_params, force[:ns],
                        row[index[DEFLECTION] : index[PHI]].reshape((ns, 3)), flags[i, :ns],
                        row[index[PHI] : index[SLIP_RATE]], row[index[SLIP_RATE] : index[PATCH]].reshape((nu, 2)),
                        row[index[PATCH] : index[SUPPORT_SUMS]].reshape((nu, 2)),
                        row[index[SUPPORT_SUMS] : index[REST]])
        if supports_only:
            continue
        if nl:
            line_law(position[ns:], velocity[ns:], line_params, row[index[REST] : index[STIFFNESS]],
                     row[index[STIFFNESS] : index[REEL_RATE]], row[index[REEL_RATE] : index[LENGTH]],
                     row[index[LENGTH] : index[RATE]], row[index[RATE] : index[TENSION]],
                     row[index[TENSION] : index[DIRECTION]], flags[i, ns:],
                     row[index[DIRECTION] : index[LINE_SUMS]].reshape((nl, 3)), force[ns:],
                     row[index[LINE_SUMS] : index[END]])
        wrench[i] = 0.0
        for p in range(n):
            if points[p, 1] >= 0:
                add_point_wrench(rotation[i, points[p, 0]], local[p], force[p], wrench[i, points[p, 1]])


@kernel
def element_sum(out: np.ndarray, index: np.ndarray, column: int, drives: np.ndarray, drive_loads: bool,
                total: np.ndarray) -> None:
    """The supports' and the lines' sums of a column (DISSIPATION [W], ELASTIC_ENERGY [J]), with the drives' part.

    Per state: supports + lines, + drives when drive loads act; without supports and lines, the drives' part.

    Args:
        out: The outputs of the point elements (:func:`point_element_forces`), (b, index[END]).
        index: ElementForces.index.
        column: DISSIPATION or ELASTIC_ENERGY.
        drives: The drives' part, (b,).
        drive_loads: Whether flexible or force drives or damped joints act.
        total: (b,), written.
    """
    n_supports, n_lines = index[N_SUPPORTS], index[N_LINES]
    supports_at, lines_at = index[SUPPORT_SUMS] + column, index[LINE_SUMS] + column
    for i in range(len(total)):
        row = out[i]
        if n_supports and n_lines:
            value = row[supports_at] + row[lines_at]
        elif n_supports:
            value = row[supports_at]
        elif n_lines:
            value = row[lines_at]
        else:
            total[i] = drives[i]
            continue
        if drive_loads:
            value += drives[i]
        total[i] = value


@kernel
def element_column(out: np.ndarray, index: np.ndarray, column: int, values: np.ndarray) -> None:
    """The lines' sum of a column (WINCH_POWER [W]) per state into values (b,), zero without line elements."""
    lines_at = index[LINE_SUMS] + column
    for i in range(len(values)):
        values[i] = out[i, lines_at] if index[N_LINES] else 0.0


class _Outputs:
    """The output arrays of one batch size, and the element records over them (what the record's fields view)."""

    def __init__(self, forces: ElementForces, b: int) -> None:
        sizes = forces.index
        self.out = np.zeros((b, int(sizes[END])))
        self.flags = np.zeros((b, len(forces.supports) + len(forces.lines)), dtype=bool)
        self.wrench = np.zeros((b, forces.n_wrench, 6))
        self.joint_tau = np.zeros((b, forces.nv))
        self.zeros = np.zeros(b)
        self.last_time = np.nan  # of the hoisted lengths in the row (one state)
        self.drive_time: tuple[float, bool] | None = None  # of the drives' profiles (one state), and at rest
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
        # the record's fields over these arrays (ElementForces.apply)
        self.fields: dict[str, object] = {"wrench": self.wrench, "element_out": self.out, "drive": self.drive,
                                          "joint_tau": self.joint_tau}
        if n:
            self.fields["point_velocity"] = self.point_velocity
        if self.supports is not None:
            self.fields["supports"] = self.supports
        if self.lines is not None:
            self.fields["lines"] = self.lines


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
        assert (assembly.support_rows.start, assembly.support_rows.stop) == (0, len(self.supports))
        assert (assembly.line_rows.start, assembly.line_rows.stop) == (len(self.supports), points.n)
        wrench_slot = np.array([assembly.wrench_slot.get(int(j), -1) for j in points.joints], dtype=np.int64)
        n, ns, nl, nu = points.n, len(self.supports), len(self.lines), self.supports.n_pads
        sizes = [3 * n, 3 * n, 3 * n, 3 * ns, nu, 2 * nu, 2 * nu, 2, nl, nl, nl, nl, nl, nl, 3 * nl, 3]
        self.index = np.concatenate([
            np.cumsum([0, *sizes]), [int(assembly.layout.slip.start), n, ns, nl, nu],
            np.column_stack([points.slot, wrench_slot]).reshape(-1),
        ]).astype(np.int64)
        assert len(self.index) == POINTS + 2 * n
        self.params = np.concatenate([points.local.reshape(-1), self.supports.params.reshape(-1),
                                      self.lines.params.reshape(-1)])
        damped = assembly.damped
        self._drive_index, self._drive_params = self.drives.kernel_arrays(damped, assembly.joint_damping[damped])
        self.drive_loads = len(self._drive_index) > 0  # flexible or force drives, or damped joints
        self._hoisted = bool(self.lines.reeled)
        self._outputs: dict[int, _Outputs] = {}
        self._events: dict[int, _Outputs] = {}

    def new_outputs(self, b: int) -> _Outputs:
        """New output arrays of batch size b (the forward stages keep their own: stages.ForwardPlan)."""
        return _Outputs(self, b)

    def _arrays(self, b: int, events: bool = False) -> _Outputs:
        """The output arrays of batch size b (the switching functions' apart)."""
        kept = self._events if events else self._outputs
        outputs = kept.get(b)
        if outputs is None:
            if len(kept) > 8:  # a few batch sizes recur (1, the Jacobian's, the samples'); others are rare
                kept.clear()
            outputs = kept[b] = _Outputs(self, b)
        return outputs

    def _hoisted_lengths(self, times: np.ndarray, outputs: _Outputs) -> None:
        """The hoisted ropes' unstretched lengths, stiffness and reeling rates at the times into the outputs."""
        if not (len(times) == 1 and times[0] == outputs.last_time):  # Newton iterations share t
            lines = outputs.lines
            assert lines is not None
            self.lines.fill_lengths(times, lines.rest_length, lines.stiffness, lines.reel_rate)
            outputs.last_time = float(times[0]) if len(times) == 1 else np.nan

    def _point_elements(self, record: Evaluation, outputs: _Outputs, supports_only: bool) -> None:
        """The point elements' kernel over the record (the hoisted ropes' lengths first)."""
        if self._hoisted and not supports_only:
            self._hoisted_lengths(record.times, outputs)
        point_element_forces(record.rotation, record.translation, record.joint_velocity, record.states, self.index,
                             self.params, outputs.out, outputs.flags, outputs.wrench, supports_only)
        record.point_velocity = outputs.point_velocity
        if outputs.supports is not None:
            record.supports = outputs.supports

    def point_arguments(self, record: Evaluation, outputs: _Outputs) -> tuple[Any, ...]:
        """The arguments of :func:`point_element_forces` over the record's arrays but the states (second)."""
        return (record.rotation, record.translation, record.joint_velocity, self.index, self.params, outputs.out,
                outputs.flags, outputs.wrench)

    def apply(self, record: Evaluation, outputs: _Outputs | None = None, points: bool = True) -> None:
        """Element forces -> record.supports, record.lines, record.wrench; drives -> record.drive, joint_tau.

        Args:
            record: The evaluation (its kinematics).
            outputs: The arrays to write (:meth:`new_outputs`; default: this object's of the batch size). Without
                point elements the wrenches stay zero, without drive loads joint_tau does (nothing else writes them).
            points: False: all but the point elements' kernel, which the caller's stage kernel runs with the
                arguments of :meth:`point_arguments` before it reads the wrenches (stages.forward_bound).
        """
        if outputs is None:
            outputs = self._outputs.get(record.batch) or self._arrays(record.batch)
        if self.points.n:
            if self._hoisted:
                self._hoisted_lengths(record.times, outputs)
            if points:
                point_element_forces(record.rotation, record.translation, record.joint_velocity, record.states,
                                     self.index, self.params, outputs.out, outputs.flags, outputs.wrench, False)
        record.__dict__.update(outputs.fields)
        if self.drive_loads:
            times = record.times
            if not (len(times) == 1 and (times[0], record.at_rest) == outputs.drive_time):  # Newton iterations share t
                self.drives.reference(times, outputs.drive, at_rest=record.at_rest)
                outputs.drive_time = (float(times[0]), record.at_rest) if len(times) == 1 else None
            self.drives.evaluate(record.q, record.v, outputs.drive, outputs.joint_tau, self._drive_index,
                                 self._drive_params)

    def support_forces(self, record: Evaluation) -> None:
        """The support forces alone -> record.supports (the switching functions of the pads need no more)."""
        self._point_elements(record, self._events.get(record.batch) or self._arrays(record.batch, True), True)

    def elastic_energy(self, record: Evaluation) -> np.ndarray:
        """Energy in the springs of the drives, supports, springs and ropes [J], shape (b,) (:func:`element_sum`)."""
        drive = record.drive
        assert drive is not None
        out = np.empty(record.batch)
        element_sum(record.element_out, self.index, ELASTIC_ENERGY, drive.elastic_energy, self.drive_loads, out)
        return out
