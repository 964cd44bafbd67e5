"""System: the equations of motion of a crane in a scenario, as a first-order ODE x' = f(t, x).

State (ARCHITECTURE.md), with F the free coordinates (all of v but the prescribed drives, which are eliminated, and
the loops' dependent coordinates D):

    x = [dq_F (nF), v_F (nF), z (nf), N_lag (nf, lagged friction loop only), E_dissipated, W_drives, dq_D (nD)]

    q = integrate(q_ref, dq),  dq_P = q_dr(t) - q_ref,P,  v_P = dq_dr/dt,  a_P = d2q_dr/dt2

With closed loops, Phi(q) = 0 is solved for q_D by Newton's method in every evaluation, starting from the state's
dq_D (which keeps f(t, x) a function of x and the mechanism on its branch); C v = 0 and C a + gamma = 0 give

    v = T v_F + v_known,  a = T a_F + a_known,   T = [I; -C_D^-1 C_F; 0],
    a_known = [0; -C_D^-1 (C_P a_P + gamma); a_P]

Equations (PHYSICS.md eq. 1, reduced):

    (T^T M T) a_F = T^T (tau - b + tau_f(N)),   b = rnea(q, v, a_known, f_ext) = M a_known + h - J^T f_ext
    d(dq_F)/dt = J_exp(dq)^-1 v_F           (identity but for free-flyer joints: SE(3) exp Jacobian)
    dz/dt = v_c - sigma0 |v_c| z / g(v_c)
    cut-joint reactions lambda = C_D^-T r_D and drive loads tau_P = r_P - C_P^T lambda, r = rnea(q, v, a) - tau

The friction normal forces N depend on the joint reactions, which depend on a: the loop is solved exactly
(friction_loop.py) from a deterministic start, so that f(t, x) is a pure function; or, with friction_loop =
"lagged", N is a state updated once per accepted step.

The facade composes the concerns: assembly (built once), rigid-body passes, element forces, the reduced solve, the
friction loop, loop reactions and outputs; each evaluation writes one record (workspace.py) and every output is
computed from a record.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pinocchio as pin

from ..model import CraneModel
from ..scenario import Scenario
from .assembly import Assembly
from .derivative import Derivative
from .events import Events
from .forces import ElementForces
from .friction_loop import FrictionLoop
from .outputs import Outputs
from .rigid_body import SAME_Q, SAME_QV, RigidBody
from .solve import ReducedSolve
from .stages import ForwardStages
from .state import EvaluationStats, StateLayout
from .states import initial_state, state_from, state_names
from .workspace import Evaluation, Workspace

__all__ = ["System"]


class System:
    """The equations of motion of a crane model in a scenario. Owns the pinocchio Data and all scratch arrays."""

    def __init__(self, crane: CraneModel, scenario: Scenario) -> None:
        """Build the system: apply the payload and gravity, resolve every name, allocate the scratch.

        Args:
            crane: The loaded model.
            scenario: What to run.

        Raises:
            ScenarioError: If the scenario names a joint, link or point the model does not have.
            NotSupportedError: If the model uses an element whose physics is not available yet.
        """
        self.assembly = asm = Assembly(crane, scenario)
        self.stats = EvaluationStats()
        self.rigid = RigidBody(asm)
        self.forces = ElementForces(asm)
        self.reduced = ReducedSolve(asm.free, len(asm.loops) > 0)
        self.friction_loop = FrictionLoop(asm, self.rigid, self.reduced, self.stats)
        self.outputs = Outputs(asm, self.rigid, self.forces)
        self.derivative = Derivative(asm)
        self.events = Events(asm)
        self.workspace = Workspace(
            asm.model.nq, asm.model.nv, len(asm.points.unique), asm.friction_rows, len(asm.loops.kept),
            len(asm.wrench_joints), len(asm.cut_friction), asm.selection, 2 * len(asm.loops),
        )
        self.stages = ForwardStages(asm, self.rigid, self.forces, self.friction_loop, self.derivative, self.workspace)
        self._loops = len(asm.loops) > 0
        self._all_joints = np.arange(asm.model.njoints)
        layout = asm.layout  # the Jacobian's columns: a velocity column keeps q, a bristle or slip column q and v
        self._jacobian_shared = np.zeros(layout.differentiated + 1, dtype=int)
        self._jacobian_shared[1 + layout.v.start : 1 + layout.v.stop] = SAME_Q
        self._jacobian_shared[1 + layout.z.start : 1 + layout.differentiated] = SAME_QV
        self.evaluate(0.0, self.initial_state())

    # ------------------------------------------------------------------------------------------------ the model
    @property
    def crane(self) -> CraneModel:
        """The model, with the scenario's load bodies."""
        return self.assembly.crane

    @property
    def scenario(self) -> Scenario:
        """The scenario."""
        return self.assembly.scenario

    @property
    def model(self) -> pin.Model:
        """The pinocchio model (gravity, payload, cut frames, load bodies)."""
        return self.assembly.model

    @property
    def data(self) -> pin.Data:
        """The system's pinocchio data (scratch)."""
        return self.rigid.data

    @property
    def layout(self) -> StateLayout:
        """The state layout."""
        return self.assembly.layout

    def __getattr__(self, name: str) -> Any:
        """The assembly's indices and elements (q_ref, free, dependent, prescribed, drives, friction, loops, ...)."""
        if name in _ASSEMBLY_ATTRIBUTES:
            return getattr(self.assembly, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def weight_scale(self) -> float:
        """Total weight of the model [N] (a scale for force residuals)."""
        return self.assembly.weight

    # ------------------------------------------------------------------------------------------------ state
    def initial_state(self) -> np.ndarray:
        """The state at the reference configuration: dq = 0, the scenario's start velocities, z = 0, shape (n,)."""
        return initial_state(self.assembly)

    def state_from(self, q: np.ndarray, v: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
        """The state of a configuration q (nq,), velocities v (nv,) and bristle states z (nf,) (:func:`state_from`)."""
        return state_from(self.assembly, q, v, z)

    def profiles_changed(self) -> None:
        """Forget the memo of the prescribed motion: a drive's profile was extended (crane_pin/control)."""
        self.assembly.drives.profiles_changed()

    def _record(self, times: np.ndarray, states: np.ndarray, at_rest: bool = False,
                arrays: dict[str, np.ndarray] | None = None) -> Evaluation:
        """A record with q's increments, v and the known accelerations of the states (dependent ones: guesses).

        at_rest: the prescribed drives held where their profiles are at ``times``, at zero rate (v_P = a_P = 0).
        arrays: the record's arrays (default: the workspace's of the batch size).
        """
        drives = self.assembly.drives
        table = drives.prescribed_table
        if table is None:  # (a profile computes its own values)
            motion = drives.prescribed_motion(times, at_rest=at_rest)  # (kept for repeated times)
            record = self.workspace.record(times, states, motion, at_rest, arrays)
            self.derivative.unpack(record)
        else:  # the encoded profiles and the unpacking: one kernel call
            record = self.workspace.record(times, states, self.derivative.motion(len(times)), at_rest, arrays)
            self.derivative.unpack_profiled(record, table.array)
        return record

    def configuration(self, t: float, x: np.ndarray) -> np.ndarray:
        """The pinocchio configuration q at (t, x), the loops closed, shape (nq,)."""
        record = self._record(np.array([float(t)]), np.asarray(x, dtype=float)[None, :])
        self.rigid.kinematics(record, with_mass=False, velocity=False)
        return record.q[0].copy()

    def joint_placements(self, t: float, x: np.ndarray) -> np.ndarray:
        """The joints' world placements oMi at (t, x), the loops closed, (njoints, 12) (:meth:`RigidBody.placements`).

        R column-major, then t, as DataViews.placement; a view valid until the next evaluation of one state.
        """
        record = self._record(np.array([float(t)]), np.asarray(x, dtype=float)[None, :])
        return self.rigid.placements(record)[0]

    # ------------------------------------------------------------------------------------------------ dynamics
    def forward(self, times: np.ndarray, states: np.ndarray, *, iterate: bool = False,
                shared: np.ndarray | None = None, derivative: bool = True, at_rest: bool = False) -> Evaluation:
        """One evaluation of a batch of states: the record with every intermediate result and x'.

        Args:
            times: Times [s], shape (b,).
            states: States, shape (b, layout.size).
            iterate: Solve the friction loop even with the lagged loop (whose evaluations take the state's normal
                forces); the iterated loop always solves it.
            shared: Per state, what it shares with the first (:meth:`RigidBody.kinematics`): a Jacobian's columns.
            derivative: Compute x' (record.xdot); the output samples do not need it.
            at_rest: Every drive held at its profile's value at ``times``, at zero rate (the static equilibrium).

        Returns:
            The evaluation record (valid until the next evaluation of the same batch size).
        """
        self.stats.evaluations += len(times)
        plan = self.stages.plan(len(times))
        record = self._record(times, states, at_rest, plan.arrays)
        record.shared = shared
        # the single pass leaves its reads and the point elements to the stage kernel (one call: stages.run)
        prologue = shared is None and self.rigid.single_pass
        self.rigid.kinematics(record, shared=shared, bias=True, reads=not prologue)  # (and the bias rnea's base)
        self.forces.apply(record, plan.elements, points=not prologue)
        self.stages.run(record, plan, iterate, derivative, prologue)
        return record

    def _reactions(self, record: Evaluation) -> None:
        """Of a given motion (record.a): the residual, the drive loads and, with loops, the reactions."""
        self.stages.reactions(record, self.derivative.accelerations(record, None))

    def evaluate(self, t: float, x: np.ndarray) -> np.ndarray:
        """One evaluation of the equations of motion: x' = f(t, x).

        Args:
            t: Time [s].
            x: State, shape (layout.size,).

        Returns:
            A new array x', shape (layout.size,).
        """
        return self.forward(np.array([float(t)]), np.asarray(x, dtype=float)[None, :]).xdot[0]

    __call__ = evaluate

    def evaluate_batch(self, times: np.ndarray, states: np.ndarray) -> np.ndarray:
        """The derivatives x' for a batch of states (Jacobian columns, output samples), shape (b, layout.size)."""
        return self.forward(np.asarray(times, dtype=float), np.asarray(states, dtype=float)).xdot

    def jacobian(self, t: float, x: np.ndarray) -> np.ndarray:
        """df/dx for the implicit integrators, by forward differences evaluated as one batch.

        The columns of the energy bookkeeping states are zero (nothing depends on them) and are skipped; so are
        the lagged normal forces (constant between steps) and the loops' dependent coordinates (Newton start
        values: the solution does not depend on them).

        Args:
            t: Time [s].
            x: State.

        Returns:
            The Jacobian, shape (n, n).
        """
        n = x.size
        columns = self.layout.differentiated
        steps = 1e-7 * np.maximum(np.abs(x[:columns]), self.assembly.fd_scale[:columns])
        states = np.repeat(x[None, :], columns + 1, axis=0)
        states[np.arange(1, columns + 1), np.arange(columns)] += steps
        f = self.forward(np.full(columns + 1, float(t)), states, shared=self._jacobian_shared).xdot
        jac = np.zeros((n, n))
        jac[:, :columns] = ((f[1:] - f[0]) / steps[:, None]).T
        return jac

    def lagged_normal_forces(self, t: float, x: np.ndarray) -> np.ndarray:
        """Converged normal forces at (t, x): the once-per-accepted-step update of the lagged loop [N], shape (nf,)."""
        if not self.assembly.friction.n:
            return np.zeros(0)
        record = self.forward(np.array([float(t)]), np.asarray(x, dtype=float)[None, :], iterate=True)
        return record.normal[0].copy()

    def bristle_linear_part(self, t: float, x: np.ndarray) -> tuple[slice, np.ndarray]:
        """The stiff diagonal part of the bristle equations: dz/dt = v_c - lambda z, returns (z slice, -lambda).

        lambda = sigma0 |v_c| / g(v_c) [1/s] (up to 6e7 1/s for the sliding telescope); integrators treat it
        exponentially or implicitly. The contact velocities need the closed loop with loops (one kinematics pass).
        """
        asm = self.assembly
        record = self._record(np.array([float(t)]), np.asarray(x, dtype=float)[None, :])
        if len(asm.loops):
            self.rigid.kinematics(record, with_mass=False)
        qdot = (record.friction_rows @ record.v[..., None])[0, :, 0]
        return asm.layout.z, -asm.friction.relaxation_rate(asm.friction.radius * qdot)

    def static_residuals(self, dq_free: np.ndarray) -> np.ndarray:
        """Generalized force balance T^T (tau - b) at rest at t = 0 (zero at a static equilibrium) [N] or [N m].

        Args:
            dq_free: Configuration increments of the free coordinates, shape (b, nF) for b trial points.

        Returns:
            tau_F - b_F at v = 0, z = 0 (friction carries nothing), the drives at their values at t = 0 and at rest
            (a profile that moves at t = 0, a measured motion's noise, does not enter), shape (b, nF).
        """
        dq_free = np.atleast_2d(dq_free)
        states = np.zeros((len(dq_free), self.layout.size))
        states[:, self.layout.dq] = dq_free
        return self.forward(np.zeros(len(dq_free)), states, at_rest=True).rhs_free.copy()

    def contact_function(self, t: float, x: np.ndarray) -> np.ndarray:
        """Phi of every unilateral support at (t, x): > 0 in contact, its zeros are lift-offs and touch-downs [N].

        Returns:
            phi, shape (number of unilateral supports,), in the order of :attr:`pad_names`.
        """
        return self.switching_functions(t, x)[: len(self.pad_names)]

    def switching_functions(self, t: float, x: np.ndarray) -> np.ndarray:
        """The functions whose sign changes the integrators locate (and restart at), shape (k,).

        - phi of each unilateral support (> 0 in contact) [N]: lift-off and touch-down;
        - min(q - lower, upper - q) of each joint with limits that moves by itself [rad] or [m]: a limit reached;
        - pi - |theta| of each free-flyer's rotation increment [rad]: the chart of the rotation is renewed at half
          a turn (:meth:`on_event`), so that a load spins through any number of turns.

        Needs the kinematics and the support forces only (no dynamics). When no pad moves with a loop's dependent
        coordinate (a truck's pads, the cylinders on the crane), the loops are left open: the limits of dependent
        joints are then those of the state's dq_D, which the integrator carries within its tolerance of the closed
        q_D (the Newton start of every evaluation), and the pads are exact.
        """
        events = self.events
        record = self._record(np.array([float(t)]), np.asarray(x, dtype=float)[None, :])
        if events.n_pads or events.close_loops:
            self.rigid.kinematics(record, with_mass=False, loops=events.close_loops)
        else:  # the limits and the charts: q alone
            self.rigid.open_configurations(record)
        pads = None
        if events.n_pads:
            self.forces.support_forces(record)
            assert record.supports is not None
            pads = record.supports.contact_function[0]
        return events.functions(record.q[0], x, pads)

    @property
    def has_events(self) -> bool:
        """Whether the system has switching functions."""
        return self.events.any

    def on_event(self, t: float, x: np.ndarray, switched: np.ndarray) -> np.ndarray:
        """What an event does: a joint limit reached stops the run; half a turn of a free body renews its chart.

        Args:
            t: Time of the event [s].
            x: State at the event.
            switched: Indices of the switching functions that changed sign.

        Returns:
            The state to go on from (the same configuration, the free-flyer rotations in their principal chart).

        Raises:
            SolverError: A joint reached its limit (named, with the time and the value).
        """
        return self.events.on_event(t, x, switched, self.configuration)

    def state_names(self) -> list[str]:
        """A name per state component (solver messages): dq[joint], v[joint], z[joint], slip[support.x], ..."""
        return state_names(self.assembly, self.pad_names)

    @property
    def pad_names(self) -> tuple[str, ...]:
        """Names of the unilateral supports (tires, pads), the components of :meth:`contact_function`."""
        supports = self.assembly.supports
        return tuple(supports.names[k] for k in supports.pads)

    def describe_events(self, events: list[tuple[float, int, int]]) -> list[dict[str, Any]]:
        """The contact events of a run as a table: time [s], support, "lift-off" or "touch-down".

        Args:
            events: (t, component of :meth:`contact_function`, direction) as the integrators located them.
        """
        return self.events.describe(events, self.pad_names)

    def closed_state(self, t: float, x: np.ndarray) -> np.ndarray:
        """X with the loops' dependent coordinates replaced by their closed values at (t, x)."""
        record = self._record(np.array([float(t)]), np.asarray(x, dtype=float)[None, :])
        self.rigid.kinematics(record, with_mass=False, velocity=False)
        out = np.array(x, dtype=float)
        out[self.layout.dependent] = record.dq[0, self.assembly.dependent]
        return out

    # ------------------------------------------------------------------------------------------------ inverse
    def rigid_motion(self, times: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The motion of the states with the free coordinates' accelerations zero: (q, v, a), loops closed.

        The prescribed coordinates follow their drive functions at the times; the free coordinates keep the states'
        dq and v with a_F = 0 (held rigid when v_F = 0); the loops' dependent coordinates follow from the closure,
        v_D = -C_D^-1 (C_F v_F + C_P v_P) and a_D = -C_D^-1 (C_P a_P + gamma).

        Args:
            times: Times [s], shape (b,).
            states: States, shape (b, layout.size).

        Returns:
            q (b, nq), v (b, nv), a (b, nv), new arrays.
        """
        record = self._record(np.asarray(times, dtype=float), np.asarray(states, dtype=float))
        self.rigid.kinematics(record, with_mass=False)
        return record.q.copy(), record.v.copy(), record.a_known.copy()

    def inverse_record(self, times: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                       z: np.ndarray) -> Evaluation:
        """Inverse dynamics of a known motion: the record with reactions, normal forces, friction and drive loads.

        With a known, the element forces and drive torques are the forward evaluation's (forces.py), the reactions
        follow from rnea, the normal forces from the same friction loop (with loops the cut-joint reactions depend
        on the friction), and the drive load is the residual r = rnea - tau of the prescribed rows minus C_P^T
        lambda: a cross-check of the forward dynamics, which solves for a.

        Args:
            times: Times [s], shape (b,) (flexible and force drives).
            q: Configurations, shape (b, nq).
            v: Velocities, shape (b, nv).
            a: Accelerations, shape (b, nv).
            z: Bristle states, shape (b, nf).
        """
        asm, rigid = self.assembly, self.rigid
        times = np.asarray(times, dtype=float)
        states = np.zeros((len(times), asm.layout.size))
        if asm.friction.n:
            states[:, asm.layout.z] = z
        record = self.workspace.record(times, states, asm.drives.prescribed_motion(times))
        record.q[:] = q
        record.v[:] = v
        record.a_known[:] = a
        rigid.kinematics(record, with_mass=False, close=False)
        self.forces.apply(record)
        if self._loops:
            record.bias = rigid.rnea(record, record.a_known, record.wrench)
        else:  # the friction does not change the reactions: one rnea gives the forces and all of them
            record.bias, reactions = rigid.rnea_pass(record, record.a_known, record.wrench, joints=self._all_joints,
                                                     with_tau=True)
            assert reactions is not None
            record.joint_reactions = reactions
        record.a = record.a_known.copy()
        record.mass[:] = 0.0  # M (a - a_known) = 0: the residual is bias - tau
        if asm.friction.n:
            self.friction_loop.inverse(
                record, record.a, None if self._loops else record.joint_reactions[:, asm.friction_joints])
        else:
            self.workspace.frictionless(record)
        self._reactions(record)
        return record

    def inverse_dynamics(
        self, times: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray, z: np.ndarray
    ) -> np.ndarray:
        """Drive loads of the prescribed drives from a known motion, in Drives.prescribed order [N] or [N m], (b, nP).

        See :meth:`inverse_record`.
        """
        return self.inverse_record(times, q, v, a, z).drive_load.copy()

    def inverse_outputs(self, times: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                        z: np.ndarray) -> dict[str, np.ndarray]:
        """The load datasets of a known motion, shapes as in a results file.

        drives/<j>/load, joints/<j>/reaction, normal_force and friction, supports/<s>/force, ropes and springs.
        """
        return self.outputs.inverse(self.inverse_record(times, q, v, a, z))

    # ------------------------------------------------------------------------------------------------ outputs
    def sample(self, t: float, x: np.ndarray) -> dict[str, np.ndarray]:
        """Every output quantity at (t, x), by results dataset name (one sample)."""
        return {name: value[0] for name, value in self.sample_batch(np.array([float(t)]), x[None, :]).items()}

    def sample_batch(self, times: np.ndarray, states: np.ndarray) -> dict[str, np.ndarray]:
        """Every output quantity for a batch of states, by results dataset name (ARCHITECTURE.md).

        Args:
            times: Times [s], shape (b,).
            states: States, shape (b, layout.size).

        Returns:
            Dataset name -> array whose first axis is the batch.
        """
        record = self.forward(np.asarray(times, dtype=float), np.asarray(states, dtype=float), derivative=False)
        return self.outputs.sample(record)

    def dataset_attrs(self) -> Mapping[str, Mapping[str, Any]]:
        """Per-dataset attributes of the results (column names)."""
        return self.outputs.dataset_attrs()


_ASSEMBLY_ATTRIBUTES = frozenset({
    "q_ref", "free", "dependent", "prescribed", "prescribed_q", "n_free", "drives", "friction", "loops", "load",
    "supports", "lines", "points", "output_points", "output_bodies", "lagged",
})
