"""Quasi-static load charts: drive loads, support forces and the rated load over a grid of crane configurations.

``crane-pin chart SCENARIO --grid joint=a:b:n ... [--payload m1,m2,...|a:b:n] [--tipping-factor 0.75] [-o DIR]``
and :func:`load_chart` evaluate, at zero velocity, every configuration of a grid of the crane's driven joints (the
other drives stay at the scenario's start values):

* **Configuration.** The grid joints are set; loops (hydraulic cylinders, ``<crane:loop>``) are closed in the loops'
  passive joints by the simulator's own closure (:func:`crane_pin.dynamics.cuts.solve_closure`: Newton's method on
  the cut-joint equations of each cut type, on the rows independent at the start configuration), each point
  starting from its grid neighbour's solution; a point whose step from that neighbour moves no joint of a loop (the
  telescope beyond the cylinders) keeps the neighbour's closure and closure Jacobian. The floating base stays at its
  reference placement (the small displacement on the supports' springs is neglected in the kinematics).
* **Hanging bodies.** A joint that is neither driven, nor the base, nor in a loop hangs freely (forest-crane's j5,
  j6: link, rotator, grapple, trunk). At rest the weight of the subtree below the topmost such joint passes through
  that joint's pivot (a Cardan suspension whose axes lie in the boom's vertical plane), so the subtree is lumped
  into its mass at the pivot.
* **Payload.** The payload mass ``m`` acts at the load point: with a ``[load]`` on a rope, at the rope's crane-side
  end (a load at rest hangs vertically below it; a slings' hook adds its mass there); with a ``[payload]`` (a
  gripped link), at the pivot of the hanging subtree that holds it, or at its centre of mass when it is gripped
  rigidly. The link's own URDF mass is replaced by ``m``.
* **Static loads.** With the generalized gravity ``g(q)`` (``rnea(q, 0, 0)``) and the load point's Jacobian
  ``J_p``, the generalized forces to hold the crane are ``tau = g(q) - J_p^T (m g_vec)``: affine in the payload,
  ``tau = tau_0 + m tau_1``. With loops, the passive (dependent) coordinates carry no load: the cut reactions
  ``lambda`` solve ``C_d^T lambda = tau_d`` (least squares: a planar loop's out-of-plane rows vanish) and the drives
  deliver ``u = tau_i - C_i^T lambda`` (virtual work on the loop manifold). ``u`` at a drive's joint is its static
  load (what the drive delivers, as ``drives/<j>/load`` of a run); at the base it is the wrench the supports carry.
* **Support forces.** A rigid platform on more than three supports is statically indeterminate. The supports'
  stiffness decides: the platform's small rigid displacement ``delta`` (6, the base's velocity coordinates) on its
  springs solves ``K delta = -u_base`` with ``K = sum_s J_s^T K_s J_s`` (6 x 6, ``J_s`` the Jacobian of support
  point ``s``), and ``f_s = -K_s J_s delta`` (world axes, the force on the platform). Every support is taken as
  bilateral here; a negative vertical force on a unilateral pad means that pad would lift off.
* **Rated load.** The largest payload ``m >= 0`` such that every payload in ``[0, m]`` keeps each drive's load
  within its capacity (``<crane:drive joint=... max_load=... min_load=...>``) and keeps the crane standing:
  ``m_rated = min(m_capacity, tipping_factor * m_tipping)``. The tipping load ``m_tipping`` is the moment balance
  about the tipping lines, the edges of the support polygon (the convex hull of all support points seen from
  above, :class:`crane_pin.stability.SupportPolygon`): about an edge with outward normal ``n`` through ``s``,
  ``M n.(c - s) + m n.(p - s) = 0`` with ``M, c`` the crane's mass and centre of gravity (hanging bodies included)
  and ``p`` the load point; ``m_tipping = min over edges with n.(p - s) > 0 of -M n.(c - s) / n.(p - s)``. The
  tipping factor is the margin convention, a fraction of the tipping load: 0.75 (the default) is the 75 % rule
  (EN 12999 / ISO 4305 as the issue names them); 1.0 rates at the tipping load itself. (A restoring-over-overturning
  moment ratio of at least 1 / 0.75, as :mod:`crane_pin.stability` reports for a run, is stricter when the booms
  themselves overturn.) A point where the empty crane already violates a limit is rated 0.
* **Flexible supports** (``--supports flexible``, the default). The tipping load is the largest payload for which
  the whole crane, at the point's configuration, has a static equilibrium on its supports' springs (every support
  standing on the ground: it never pulls), the support law of the simulator at rest (docs/contact.md):
  :func:`flexible_limits`, with :func:`crane_pin.equilibrium.platform_equilibria` solving all grid points at once,
  bracketed by bisection to :data:`TIPPING_RESOLUTION`. On the springs the crane leans out over its tipping line
  before it tips, so this is lower than the rigid moment balance (``--supports rigid``, the bullets above): at the
  loader crane's start pose with the telescope in (z4 = 0) 10,683 kg against 11,657 kg, inside the bracket
  [10,500, 10,750] kg in which ``crane-pin simulate`` finds its own static equilibrium and then none. The
  lift-off load (``liftoff_load``) is where the first support's force falls to zero (rigid: by the linear split
  above). The support forces of the tables are those of the equilibrium (NaN past the tipping load); the drive
  loads stay those of the base at its reference placement (the tilt on the springs, a few mrad, is neglected there).
* **Held drives.** Drives not on the grid are held at the scenario's start values, those of the simulator's
  assembled configuration (the loader's fold cylinder at 0.208963 m, where its loop closes at psi3 = -0.6 rad).
* **Outreach.** The radius of a point is the horizontal distance of the load point from the slewing axis (the first
  driven revolute joint whose axis is vertical), or from the base's origin without one.

Everything per point is a handful of pinocchio calls; the algebra (loop projection, support split, tipping and
capacity limits) is numpy over the whole batch.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pinocchio as pin

from crane_pin.dynamics.cuts import Loops, solve_closure
from crane_pin.dynamics.data_views import DataViews
from crane_pin.equilibrium import PlatformSupports, platform_equilibria
from crane_pin.errors import CranePinError, NotSupportedError, ScenarioError, SolverError
from crane_pin.model import CraneModel, load_model
from crane_pin.results import atomic_output
from crane_pin.scenario import Scenario, load_scenario
from crane_pin.stability import SupportPolygon
from crane_pin.urdf_ext import LOAD_BODIES

__all__ = [
    "DEFAULT_TIPPING_FACTOR",
    "SUPPORTS",
    "TIPPING_RESOLUTION",
    "flexible_limits",
    "GridAxis",
    "LoadChart",
    "load_chart",
    "parse_grid",
    "parse_values",
    "start_past_tipping",
]

DEFAULT_TIPPING_FACTOR = 0.75  # [-] rated load = 75 % of the tipping load
SUPPORTS = ("flexible", "rigid")  # --supports: the equilibrium on the supports' springs, or rigid statics
TIPPING_RESOLUTION = 1.0  # [kg] the flexible tipping and lift-off loads are bracketed to this width
CLOSURE_TOL = 1e-11  # [m] or [rad]: loop residual at which the closure stops
CLOSURE_MAX_ITER = 30
LIMIT_TOL = 1e-12  # grid values this far outside a joint limit still count as inside
FORMAT_VALUE = "load_chart"
_RANGE = re.compile(r"^\s*([^:,\s]+)\s*:\s*([^:,\s]+)\s*:\s*([^:,\s]+)\s*$")


# ---------------------------------------------------------------------------------------------------------------------
# Input


@dataclass(frozen=True)
class GridAxis:
    """One axis of the configuration grid.

    Attributes:
        joint: A driven revolute or prismatic joint.
        values: Its values [rad or m], shape ``(n,)``.
    """

    joint: str
    values: np.ndarray


def parse_values(text: str, *, label: str) -> np.ndarray:
    """Parse ``a:b:n`` (n evenly spaced values from a to b) or ``v1,v2,...``.

    Args:
        text: The values.
        label: How the error names the input, e.g. ``--payload '0:2000:5'``.

    Returns:
        The values, shape ``(n,)``, finite.

    Raises:
        CranePinError: Bad syntax, a non-number, n < 1, a non-finite value.
    """
    match = _RANGE.match(text)
    try:
        if match:
            start, stop, count = float(match.group(1)), float(match.group(2)), match.group(3)
            if not count.isdigit() or int(count) < 1:
                raise CranePinError(f"{label}: n={count!r} must be an integer >= 1 (a:b:n)")
            if int(count) == 1 and start != stop:
                raise CranePinError(f"{label}: n=1 needs a == b (a:b:n)")
            values = np.linspace(start, stop, int(count))
        elif ":" in text:
            raise CranePinError(f"{label}: expected a:b:n (three parts) or v1,v2,...")
        else:
            words = [w.strip() for w in text.split(",")]
            if not text.strip() or any(not w for w in words):
                raise CranePinError(f"{label}: expected a:b:n or v1,v2,...")
            values = np.array([float(w) for w in words])
    except ValueError:
        raise CranePinError(f"{label}: not a number (expected a:b:n or v1,v2,...)") from None
    if not np.all(np.isfinite(values)):
        raise CranePinError(f"{label}: values must be finite")
    return values


def parse_grid(text: str) -> GridAxis:
    """Parse one ``--grid joint=a:b:n`` (or ``joint=v1,v2,...``).

    Args:
        text: The argument.

    Returns:
        The grid axis (the joint is checked against the model by :func:`load_chart`).

    Raises:
        CranePinError: Bad syntax.
    """
    joint, sep, values = text.partition("=")
    if not sep or not joint.strip():
        raise CranePinError(f"--grid {text!r}: expected joint=a:b:n or joint=v1,v2,...")
    return GridAxis(joint.strip(), parse_values(values, label=f"--grid {text!r}"))


# ---------------------------------------------------------------------------------------------------------------------
# The statics model


class _Statics:
    """A copy of the crane's pinocchio model for statics: hanging subtrees lumped, the payload link emptied."""

    def __init__(self, crane: CraneModel, scenario: Scenario, source: str) -> None:
        self.crane, self.source = crane, source
        model = pin.Model(crane.pin_model)
        model.gravity = pin.Motion(np.asarray(scenario.gravity, dtype=float), np.zeros(3))
        joints = crane.joints
        self.drive_names = tuple(name for name in scenario.drives if name in joints)
        driven = {joints[name].index for name in self.drive_names}
        base = {ref.index for ref in joints.values() if ref.kind == "free"}
        links = crane.links

        # loop joints: the tree paths from each cut frame up to the common ancestor; the cuts as the core has them
        in_loop: set[int] = set()
        for spec in crane.tags.loops:
            ja, jb = links[spec.link_a].joint, links[spec.link_b].joint
            in_loop |= self._ancestors(model, ja) ^ self._ancestors(model, jb)
        placements = {name: (ref.joint, ref.placement) for name, ref in links.items()}
        cut_frames = Loops.add_frames(model, placements, crane.tags.loops)
        self.loops = Loops(model, cut_frames)
        # the joints that move a cut frame: a grid step in none of them leaves the closure and its Jacobian as they are
        self.loop_joints = frozenset(j for f in cut_frames for joint in (f.joint_a, f.joint_b)
                                     for j in model.supports[joint] if j > 0)
        dependent = sorted(in_loop - driven - base - {0})
        self.dependent_v = np.array([model.joints[j].idx_v for j in dependent], dtype=int)
        self.dependent_q = np.array([model.joints[j].idx_q for j in dependent], dtype=int)
        self.dependent_names = tuple(model.names[j] for j in dependent)
        described = crane.description.joints
        self.dependent_limits = [
            (described[name].lower, described[name].upper) if name in described else (None, None)
            for name in self.dependent_names
        ]
        hanging = [j for j in range(1, model.njoints) if j not in driven | base | in_loop]
        hanging_set = set(hanging)
        self.hanging_tops = tuple(j for j in hanging if not (self._ancestors(model, model.parents[j]) & hanging_set))

        # spring forces would need the whole static equilibrium, not the statics of the drives alone
        if crane.tags.springs:
            raise NotSupportedError(
                f"{source}: <crane:spring name={crane.tags.springs[0].name!r}>: load charts do not take springs"
            )
        load_rope = scenario.load.rope if scenario.load is not None else None
        for rope in crane.tags.ropes:
            if rope.name != load_rope and rope.link_b not in LOAD_BODIES:
                raise NotSupportedError(
                    f"{source}: <crane:rope name={rope.name!r}>: load charts take only the rope the [load] hangs on"
                )

        # the payload and where it acts
        self.dead_mass = 0.0  # [kg] rigging at the load point (a slings' hook)
        if scenario.load is not None:
            hoist = {r.name: r for r in crane.tags.ropes}.get(scenario.load.rope)
            if hoist is None:
                raise ScenarioError(f"{source}: [load] rope={scenario.load.rope!r}: no such <crane:rope> in the model")
            load_joint, load_local = crane.point_in_joint(hoist.link_a, hoist.xyz_a)
            if scenario.load.slings > 1:
                self.dead_mass = float(scenario.load.hook_mass or 0.0)
            self.payload_mass = float(scenario.load.mass)
        elif scenario.payload is not None:
            held = crane.link(scenario.payload.link, element="[payload] link")
            info = crane.description.links[scenario.payload.link]
            self._remove_mass(model, held.joint, info.mass, held.placement.act(np.asarray(info.com, dtype=float)))
            above = [h for h in self.hanging_tops if h in self._ancestors(model, held.joint)]
            if above:
                load_joint, load_local = above[0], np.zeros(3)
            else:
                load_joint = held.joint
                load_local = held.placement.act(np.asarray(scenario.payload.com, dtype=float))
            self.payload_mass = float(scenario.payload.mass)
        else:
            raise ScenarioError(f"{source}: chart: the scenario has no [load] and no [payload]: no load point")
        for pivot in self.hanging_tops:
            self._lump_subtree(model, pivot)
        if load_joint in set().union(*(set(model.subtrees[t]) for t in self.hanging_tops)) and load_local.any():
            raise ScenarioError(f"{source}: chart: the load point lies on a freely hanging body")
        self.load_frame = model.addFrame(
            pin.Frame("chart_load_point", load_joint, pin.SE3(np.eye(3), load_local), pin.FrameType.OP_FRAME), False
        )
        self.model = model
        self.data = model.createData()
        self.views = DataViews(model, self.data)
        self.gravity = np.asarray(scenario.gravity, dtype=float)
        g_norm = float(np.linalg.norm(self.gravity))
        if g_norm == 0.0 or np.hypot(self.gravity[0], self.gravity[1]) > 1e-12 * g_norm:
            raise ScenarioError(
                f"{source}: gravity={list(scenario.gravity)}: a load chart needs gravity along -z (the tipping lines "
                "are seen from above)"
            )
        self.down = self.gravity / g_norm

        # the reference configuration: neutral, with the scenario's start values and assembly guesses, and the drives
        # at their start values, those of the simulator's assembled configuration (a stroke the loops close, not
        # its Newton guess)
        q0 = pin.neutral(model)
        for values in (scenario.initial.q, scenario.initial.guess):
            for name, value in values.items():
                joint_ref = joints.get(name)
                if joint_ref is not None and joint_ref.nq == 1:
                    q0[joint_ref.idx_q] = float(value)
        for name, value in _drive_starts(crane, scenario).items():
            q0[joints[name].idx_q] = value
        self.q0 = q0
        if len(self.loops):  # the closure rows independent in the passive joints (a planar loop's redundant ones go)
            pin.computeJointJacobians(model, self.data, q0)
            pin.updateFramePlacements(model, self.data)
            self.loops.select_rows(self.closure_jacobian(), self.dependent_v)
        self.floating = crane.floating
        self.base_v = next((ref.idx_v for ref in joints.values() if ref.kind == "free"), 0)
        self.slew = self._slewing_joint(q0)

    @staticmethod
    def _ancestors(model: pin.Model, joint: int) -> set[int]:
        """The joint and all joints above it (the universe excluded)."""
        found = set()
        while joint > 0:
            found.add(joint)
            joint = model.parents[joint]
        return found

    @staticmethod
    def _remove_mass(model: pin.Model, joint: int, mass: float, com: np.ndarray) -> None:
        """Take a point mass [kg] at ``com`` (joint frame) [m] out of a body (statics need mass and lever only)."""
        body = model.inertias[joint]
        rest = float(body.mass) - mass
        if rest <= 1e-12 * max(1.0, float(body.mass)):
            model.inertias[joint] = pin.Inertia.Zero()
        else:
            lever = (float(body.mass) * body.lever - mass * com) / rest
            model.inertias[joint] = pin.Inertia(rest, lever, np.eye(3) * 1e-9)

    @staticmethod
    def _lump_subtree(model: pin.Model, top: int) -> None:
        """Move the mass of the subtree below joint ``top`` to its pivot, on the parent body."""
        mass = sum(float(model.inertias[j].mass) for j in model.subtrees[top])
        for j in model.subtrees[top]:
            model.inertias[j] = pin.Inertia.Zero()
        parent = model.parents[top]
        pivot = model.jointPlacements[top].translation
        model.inertias[parent] = model.inertias[parent] + pin.Inertia(mass, pivot, np.zeros((3, 3)))

    def _slewing_joint(self, q: np.ndarray) -> tuple[int, np.ndarray] | None:
        """The first driven revolute joint with a vertical axis, and its axis in its joint frame."""
        pin.forwardKinematics(self.model, self.data, q)
        for name in self.drive_names:
            ref = self.crane.joints[name]
            if ref.kind != "revolute" or ref.axis is None:
                continue
            axis = np.asarray(ref.axis, dtype=float)
            if abs(float(self.data.oMi[ref.index].rotation @ axis @ self.down)) > 1.0 - 1e-9:
                return ref.index, axis
        return None

    def kinematics(self, q: np.ndarray) -> None:
        """The joint placements and Jacobians and the frame placements of q into data."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def closure_jacobian(self) -> np.ndarray:
        """The closure Jacobian C, all rows x nv, at the kinematics and joint Jacobians in ``self.data``."""
        return self.loops.jacobians(self.data, self.loops.geometries(self.views))[0]

    def close(self, q: np.ndarray, label: str) -> np.ndarray:
        """Close the loops in the dependent coordinates; kinematics, frames and joint Jacobians stay in data.

        Raises:
            SolverError: The loops do not close at this configuration.
        """
        model, data = self.model, self.data
        if not len(self.loops):
            self.kinematics(q)
            return q
        dq = pin.difference(model, self.q0, q)
        q, residual, _ = solve_closure(model, data, self.views, self.loops, self.q0, dq, self.dependent_v,
                                       max_iter=CLOSURE_MAX_ITER, tol=CLOSURE_TOL)
        if not residual <= CLOSURE_TOL:
            raise SolverError(
                f"{self.source}: chart at {label}: the loops do not close (residual {residual:.3g} m): the cylinders "
                "do not reach this configuration"
            )
        self._check_limits(q, label)
        return q

    def _check_limits(self, q: np.ndarray, label: str) -> None:
        """The closed loop joints must lie within their URDF limits.

        Raises:
            ScenarioError: A loop joint closes outside its limits.
        """
        for name, index, (lower, upper) in zip(self.dependent_names, self.dependent_q, self.dependent_limits,
                                               strict=True):
            value = float(q[index])
            if (lower is not None and value < lower - LIMIT_TOL) or (upper is not None and value > upper + LIMIT_TOL):
                raise ScenarioError(
                    f"{self.source}: chart at {label}: the loops close only with joint {name!r} at {value:.6g}, "
                    f"outside its limits [{lower:g}, {upper:g}]"
                )


def _drive_starts(crane: CraneModel, scenario: Scenario) -> dict[str, float]:
    """The 1-DOF drives' start values [rad or m]: the assembled configuration of the simulator (its loops closed)."""
    from crane_pin.dynamics.assembly import Assembly

    assembly = Assembly(crane, scenario)
    model = assembly.model
    starts = {}
    for name in scenario.drives:
        if name in crane.joints and crane.joints[name].nq == 1 and model.existJointName(name):
            starts[name] = float(assembly.q_ref[model.joints[model.getJointId(name)].idx_q])
    return starts


# ---------------------------------------------------------------------------------------------------------------------
# The chart


@dataclass(frozen=True, eq=False)
class LoadChart:
    """A load chart: the static loads over a grid of configurations and payloads, and the rated load.

    Shapes: ``S`` is the grid's shape (one axis per :class:`GridAxis`, in order), ``n_m`` the number of payloads.

    Attributes:
        scenario: The scenario's name.
        axes: The grid axes.
        payloads: Payload masses of the tables [kg], shape ``(n_m,)``.
        drive_names: The drives (scenario order); loads below are in this order.
        drive_units: Their units: ``"N m"`` (revolute) or ``"N"`` (prismatic).
        load_empty: Static drive loads without payload [N or N m], shape ``S + (n_drives,)``.
        load_per_kg: Their growth per kg of payload [N/kg or N m/kg], shape ``S + (n_drives,)``.
        support_names: The supports.
        support_empty: Support forces on the platform without payload [N], world axes, ``S + (n_supports, 3)``.
        support_per_kg: Their growth per kg of payload [N/kg], ``S + (n_supports, 3)``.
        radius: Outreach of the load point [m], shape ``S``.
        load_point: Load point in the world [m], shape ``S + (3,)``.
        tipping_load: Payload at which the crane tips [kg] (inf: it never does), shape ``S``: on flexible supports
            the largest payload with a static equilibrium on the supports' springs (to :data:`TIPPING_RESOLUTION`),
            on rigid ones the moment balance about the tipping lines.
        liftoff_load: Payload at which the first support lifts off [kg] (inf: none does), shape ``S``.
        capacity_load: Largest payload within every drive's capacity [kg] (inf: no capacity limits it), ``S``.
        rated_load: ``min(capacity_load, tipping_factor * tipping_load)`` [kg], shape ``S``.
        limit: What limits the rated load at each point: ``"tipping"``, ``"drive <joint>"`` or ``"none"``, ``S``.
        tipping_factor: The margin convention [-].
        capacities: ``joint -> (min_load, max_load)`` of the drives with a capacity [N or N m].
        dependent: The loop joints closed per configuration, shape ``S + (n_dependent,)`` [rad or m].
        dependent_names: Their names.
        attrs: The model's URDF and the scenario's TOML text (written into the HDF5 table).
        supports: ``"flexible"`` or ``"rigid"`` (:data:`SUPPORTS`).
        support_table: Flexible supports: the support forces at each payload of the tables, from the equilibrium
            [N], ``S + (n_m, n_supports, 3)`` (NaN past the tipping load); None on rigid supports (linear in m).
    """

    scenario: str
    axes: tuple[GridAxis, ...]
    payloads: np.ndarray
    drive_names: tuple[str, ...]
    drive_units: tuple[str, ...]
    load_empty: np.ndarray
    load_per_kg: np.ndarray
    support_names: tuple[str, ...]
    support_empty: np.ndarray
    support_per_kg: np.ndarray
    radius: np.ndarray
    load_point: np.ndarray
    tipping_load: np.ndarray
    capacity_load: np.ndarray
    rated_load: np.ndarray
    limit: np.ndarray
    tipping_factor: float
    capacities: Mapping[str, tuple[float, float]]
    dependent: np.ndarray
    dependent_names: tuple[str, ...]
    attrs: Mapping[str, str]
    liftoff_load: np.ndarray | None = None
    supports: str = "rigid"
    support_table: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        """The grid's shape ``S``."""
        return tuple(len(axis.values) for axis in self.axes)

    def drive_loads(self, mass: float | np.ndarray) -> np.ndarray:
        """Static drive loads with payload ``mass`` [kg]: ``load_empty + mass * load_per_kg``, ``S + (n_drives,)``.

        ``mass`` may be an array broadcasting against ``S + (1,)`` (e.g. the rated load ``rated_load[..., None]``).
        """
        return self.load_empty + np.asarray(mass, dtype=float)[..., None] * self.load_per_kg

    def support_forces(self, mass: float) -> np.ndarray:
        """Support forces with payload ``mass`` [kg] [N], shape ``S + (n_supports, 3)``.

        On flexible supports ``mass`` must be one of :attr:`payloads` (the equilibrium at each was solved).
        """
        if self.support_table is not None:
            k = int(np.flatnonzero(self.payloads == float(mass))[0])
            return self.support_table[..., k, :, :]
        return self.support_empty + float(mass) * self.support_per_kg

    def configurations(self) -> dict[str, np.ndarray]:
        """The grid joints' values at every point, each of shape ``S``."""
        mesh = np.meshgrid(*(axis.values for axis in self.axes), indexing="ij")
        return {axis.joint: grid for axis, grid in zip(self.axes, mesh, strict=True)}

    def table(self) -> tuple[list[str], list[list[Any]]]:
        """The chart as rows: one per configuration and payload, grid order (C order), payloads fastest.

        Returns:
            ``(columns, rows)``. Columns: the grid joints, ``radius``, ``payload``, ``drives/<j>/load`` per drive,
            ``supports/<s>/force[i]`` per support and axis, ``tipping_load``, ``liftoff_load``, ``capacity_load``,
            ``rated_load``, ``limit``.
        """
        columns = [axis.joint for axis in self.axes] + ["radius", "payload"]
        columns += [f"drives/{name}/load" for name in self.drive_names]
        columns += [f"supports/{name}/force[{i}]" for name in self.support_names for i in range(3)]
        columns += ["tipping_load", "liftoff_load", "capacity_load", "rated_load", "limit"]
        grid = self.configurations()
        rows: list[list[Any]] = []
        for index in np.ndindex(*self.shape):
            head = [float(grid[axis.joint][index]) for axis in self.axes] + [float(self.radius[index])]
            liftoff = float(self.liftoff_load[index]) if self.liftoff_load is not None else math.nan
            tail = [float(self.tipping_load[index]), liftoff, float(self.capacity_load[index]),
                    float(self.rated_load[index]), str(self.limit[index])]
            for k, mass in enumerate(self.payloads):
                loads = self.load_empty[index] + mass * self.load_per_kg[index]
                forces = (self.support_table[index][k] if self.support_table is not None else
                          self.support_empty[index] + mass * self.support_per_kg[index])
                rows.append(head + [float(mass)] + loads.tolist() + forces.reshape(-1).tolist() + tail)
        return columns, rows

    def write(self, directory: str | Path, *, plots: bool = True) -> list[Path]:
        """Write the table (``chart.csv``, ``chart.h5``) and the figures (PNG) into ``directory``, each atomically.

        Figures (:mod:`crane_pin.chart_plots`): ``load_chart.png`` (rated load over outreach, one curve per value of
        the other grid axes, joined in order of outreach, the governing limit marked) and ``load_<joint>.png`` per
        drive (heat map of its static load over the first two grid axes, empty and with the largest payload; a line
        plot for a one-axis grid).

        Args:
            directory: The folder (created if missing).
            plots: Also write the figures.

        Returns:
            The files written.

        Raises:
            ResultsError: A file cannot be written.
        """
        folder = Path(directory)
        folder.mkdir(parents=True, exist_ok=True)
        written = [self._write_csv(folder / "chart.csv"), self._write_h5(folder / "chart.h5")]
        if plots:
            from crane_pin.chart_plots import write_chart_figures  # matplotlib only when figures are asked for

            written += write_chart_figures(self, folder)
        return written

    def _write_csv(self, path: Path) -> Path:
        columns, rows = self.table()
        with atomic_output(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as stream:
            writer = csv.writer(stream, lineterminator="\n")
            writer.writerow(columns)
            for row in rows:
                writer.writerow([f"{v:.17g}" if isinstance(v, float) else v for v in row])
        return path

    def _write_h5(self, path: Path) -> Path:
        with atomic_output(path) as tmp, h5py.File(tmp, "w") as h5:
            h5.attrs["crane_pin_format"] = FORMAT_VALUE
            h5.attrs["crane_pin_format_version"] = 1
            h5.attrs["scenario_name"] = self.scenario
            h5.attrs["tipping_factor"] = self.tipping_factor
            h5.attrs["supports"] = self.supports
            h5.attrs["tipping_resolution"] = TIPPING_RESOLUTION if self.supports == "flexible" else 0.0
            h5.attrs["grid_joints"] = [axis.joint for axis in self.axes]
            for key, text in self.attrs.items():
                h5.attrs[key] = text
            for axis in self.axes:
                h5[f"grid/{axis.joint}"] = axis.values
            for name, values in self.configurations().items():
                h5[f"configurations/{name}"] = values
            for k, name in enumerate(self.dependent_names):
                h5[f"configurations/{name}"] = self.dependent[..., k]
            h5["payload"] = self.payloads
            loads = self.load_empty[..., None, :] + self.payloads[:, None] * self.load_per_kg[..., None, :]
            for k, name in enumerate(self.drive_names):
                h5[f"drives/{name}/load"] = loads[..., k]
                h5[f"drives/{name}/load_empty"] = self.load_empty[..., k]
                h5[f"drives/{name}/load_per_kg"] = self.load_per_kg[..., k]
                h5[f"drives/{name}/load"].attrs["unit"] = self.drive_units[k]
                if name in self.capacities:
                    h5[f"drives/{name}/load"].attrs["min_load"], h5[f"drives/{name}/load"].attrs["max_load"] = (
                        self.capacities[name]
                    )
            forces = self.support_table
            if forces is None:
                forces = self.support_empty[..., None, :, :] + self.payloads[:, None, None] * self.support_per_kg[
                    ..., None, :, :
                ]
            for k, name in enumerate(self.support_names):
                h5[f"supports/{name}/force"] = forces[..., k, :]
            for name in ("radius", "load_point", "tipping_load", "capacity_load", "rated_load"):
                h5[name] = getattr(self, name)
            if self.liftoff_load is not None:
                h5["liftoff_load"] = self.liftoff_load
            h5.create_dataset("limit", data=self.limit.astype(object), dtype=h5py.string_dtype())
        return path


def _check_axes(statics: _Statics, axes: Sequence[GridAxis], source: str) -> None:
    """Grid joints: known, driven, 1-DOF, once each, values within the joint limits."""
    crane = statics.crane
    seen: set[str] = set()
    for axis in axes:
        label = f"{source}: --grid {axis.joint}"
        if axis.joint in seen:
            raise ScenarioError(f"{label}: given twice")
        seen.add(axis.joint)
        if axis.joint not in crane.joints:
            known = ", ".join(statics.drive_names)
            raise ScenarioError(f"{label}: unknown joint {axis.joint!r} (driven joints: {known})")
        if axis.joint not in statics.drive_names:
            raise ScenarioError(
                f"{label}: not a driven joint of the scenario (driven joints: {', '.join(statics.drive_names)})"
            )
        if crane.joints[axis.joint].nq != 1:
            raise ScenarioError(f"{label}: not a 1-DOF joint")
        info = crane.description.joints[axis.joint]
        for value in axis.values:
            if (info.lower is not None and value < info.lower - LIMIT_TOL) or (
                info.upper is not None and value > info.upper + LIMIT_TOL
            ):
                raise ScenarioError(
                    f"{label}={float(value):g}: outside the joint's limits [{info.lower:g}, {info.upper:g}]"
                )


def _predecessors(shape: tuple[int, ...]) -> np.ndarray:
    """For each grid point (C order) a neighbour computed before it (-1 for the first): the start of its Newton."""
    index = np.indices(shape).reshape(len(shape), -1)
    flat = np.arange(index.shape[1])
    previous = np.full(index.shape[1], -1)
    for k in range(len(shape)):  # the last axis with a nonzero index steps back by one along it (later k win)
        chosen = index[k] > 0
        previous[chosen] = flat[chosen] - int(np.prod(shape[k + 1 :]))
    return previous


def load_chart(
    scenario: str | Path | Scenario,
    grid: Sequence[GridAxis] | Mapping[str, Sequence[float]],
    *,
    payloads: Sequence[float] | np.ndarray | None = None,
    tipping_factor: float = DEFAULT_TIPPING_FACTOR,
    overrides: Sequence[str] = (),
    crane: CraneModel | None = None,
    supports: str = "flexible",
) -> LoadChart:
    """Compute the load chart of a scenario's crane over a grid of its driven joints (see the module docstring).

    Args:
        scenario: A scenario, its file or the name of a shipped one.
        grid: The grid axes, e.g. ``{"j2": np.linspace(-0.2, 1.2, 50), "j4": [0.0, 1.0, 2.0]}``.
        payloads: Payload masses for the tables [kg], >= 0; default ``(0, the scenario's payload or load mass)``.
        tipping_factor: Rated load as a fraction of the tipping load, in (0, 1].
        overrides: ``key=value`` overrides of the scenario (a name or path only).
        crane: The model, if already loaded (default: the scenario's model file).
        supports: ``"flexible"``: the tipping and lift-off loads from the static equilibrium of the whole crane on
            its supports' springs (:func:`flexible_limits`); ``"rigid"``: rigid statics (the module docstring).

    Returns:
        The chart.

    Raises:
        ScenarioError: Unknown or undriven grid joint, a value outside the joint limits, no load point.
        SolverError: The loops do not close at a grid point.
        CranePinError: A bad payload or tipping factor.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, list(overrides))
    source = str(scenario.path or scenario.name)
    if crane is None:
        crane = load_model(scenario.model)
    statics = _Statics(crane, scenario, source)
    axes = tuple(
        GridAxis(axis.joint, np.asarray(axis.values, dtype=float).reshape(-1)) for axis in grid
    ) if not isinstance(grid, Mapping) else tuple(
        GridAxis(str(name), np.asarray(values, dtype=float).reshape(-1)) for name, values in grid.items()
    )
    if not axes or any(len(axis.values) == 0 for axis in axes):
        raise CranePinError(f"{source}: chart: needs at least one --grid joint=a:b:n with n >= 1")
    _check_axes(statics, axes, source)
    masses = np.array(
        [0.0, statics.payload_mass] if payloads is None else payloads, dtype=float
    ).reshape(-1)
    if masses.size == 0 or not np.all(np.isfinite(masses)) or np.any(masses < 0.0):
        raise CranePinError(f"{source}: chart --payload {masses.tolist()}: masses must be finite and >= 0")
    if supports not in SUPPORTS:
        raise CranePinError(f"{source}: chart --supports {supports!r}: must be one of {', '.join(SUPPORTS)}")
    if not (math.isfinite(tipping_factor) and 0.0 < tipping_factor <= 1.0):
        raise CranePinError(f"{source}: chart --tipping-factor {tipping_factor!r}: must be in (0, 1]")
    shape = tuple(len(axis.values) for axis in axes)
    n = int(np.prod(shape))
    model, data = statics.model, statics.data
    nv = model.nv
    grid_q = np.array([crane.joints[axis.joint].idx_q for axis in axes], dtype=int)
    mesh = np.stack([m.reshape(-1) for m in np.meshgrid(*(a.values for a in axes), indexing="ij")], axis=1)

    # per point: close the loops, then the pinocchio passes of the statics
    gravity_tau = np.empty((n, nv))
    load_jacobian = np.empty((n, 3, nv))
    load_point = np.empty((n, 3))
    com = np.empty((n, 3))
    n_rows = len(statics.loops.kept)
    closure_jacobian = np.empty((n, n_rows, nv))
    dependent = np.empty((n, len(statics.dependent_q)))
    slew_origin = np.zeros((n, 3))
    slew_axis = np.tile(-statics.down, (n, 1))
    solutions = np.empty((n, model.nq))
    previous = _predecessors(shape)
    in_loops = np.array([crane.joints[axis.joint].index in statics.loop_joints for axis in axes], dtype=bool)
    for k in range(n):
        before = previous[k]
        q = (statics.q0 if before < 0 else solutions[before]).copy()
        q[grid_q] = mesh[k]
        if before >= 0 and len(statics.loops) and not np.any((mesh[k] != mesh[before]) & in_loops):
            statics.kinematics(q)  # no cut frame moved from the neighbour: its closure and C hold
            closure_jacobian[k] = closure_jacobian[before]
        else:
            label = ", ".join(f"{axis.joint}={value:g}" for axis, value in zip(axes, mesh[k], strict=True))
            q = statics.close(q, label)
            if len(statics.loops):
                closure_jacobian[k] = statics.closure_jacobian()[statics.loops.kept]
        solutions[k] = q
        load_jacobian[k] = pin.getFrameJacobian(model, data, statics.load_frame, pin.LOCAL_WORLD_ALIGNED)[:3]
        load_point[k] = data.oMf[statics.load_frame].translation
        if statics.slew is not None:
            joint, axis = statics.slew
            slew_origin[k] = data.oMi[joint].translation
            slew_axis[k] = data.oMi[joint].rotation @ axis
        gravity_tau[k] = pin.computeGeneralizedGravity(model, data, q)
        com[k] = pin.centerOfMass(model, data, q, False)
    dependent[:] = solutions[:, statics.dependent_q]
    crane_mass = float(data.mass[0]) + statics.dead_mass
    com = (com * float(data.mass[0]) + statics.dead_mass * load_point) / crane_mass

    # tau = tau_0 + m tau_1: gravity of the crane (and rigging) and of a unit payload at the load point
    weight = statics.gravity
    tau_unit = -np.einsum("nkv,k->nv", load_jacobian, weight)
    tau_empty = gravity_tau + statics.dead_mass * tau_unit
    independent = np.setdiff1d(np.arange(nv), statics.dependent_v)
    if statics.loops:  # u = tau_i - C_i^T lambda, C_d^T lambda = tau_d
        pinv = np.linalg.pinv(np.transpose(closure_jacobian[:, :, statics.dependent_v], (0, 2, 1)))
        coupling = np.einsum("nrv,nrd->nvd", closure_jacobian[:, :, independent], pinv)  # C_i^T pinv(C_d^T)
        u_empty = tau_empty[:, independent] - np.einsum("nvd,nd->nv", coupling, tau_empty[:, statics.dependent_v])
        u_unit = tau_unit[:, independent] - np.einsum("nvd,nd->nv", coupling, tau_unit[:, statics.dependent_v])
    else:
        u_empty, u_unit = tau_empty[:, independent], tau_unit[:, independent]
    position = {int(v): k for k, v in enumerate(independent)}
    drive_cols = [position[crane.joints[name].idx_v] for name in statics.drive_names]
    load_empty, load_per_kg = u_empty[:, drive_cols], u_unit[:, drive_cols]

    support_names, split, polygon = _supports(statics, crane)
    if split is not None:
        base_cols = [position[v] for v in range(statics.base_v, statics.base_v + 6)]
        support_empty = np.einsum("svw,nw->nsv", split, u_empty[:, base_cols])
        support_per_kg = np.einsum("svw,nw->nsv", split, u_unit[:, base_cols])
    else:
        support_empty = support_per_kg = np.zeros((n, 0, 3))

    tipping = _tipping_load(polygon, statics.gravity, crane_mass, com, load_point)
    liftoff = _rigid_liftoff(support_empty, support_per_kg)
    table = None
    if supports == "flexible" and split is not None and polygon.shape[0] >= 3:
        specs = crane.tags.supports
        platform = PlatformSupports(polygon, np.array([sp.stiffness for sp in specs], dtype=float).reshape(-1, 3),
                                    np.array([sp.mu for sp in specs], dtype=float), np.ones(len(specs), dtype=bool))
        tipping, liftoff, table = flexible_limits(platform, statics.gravity, crane_mass, com, load_point, tipping,
                                                  masses)
    capacities = {spec.joint: (spec.min_load, spec.max_load) for spec in crane.tags.drives}
    capacity, limiting = _capacity_load(statics.drive_names, capacities, load_empty, load_per_kg)
    scaled = tipping_factor * tipping
    rated = np.minimum(capacity, scaled)
    limit = np.where(
        np.isinf(rated), "none", np.where(scaled <= capacity, "tipping", np.char.add("drive ", limiting))
    )
    horizontal = load_point - slew_origin
    horizontal -= np.sum(horizontal * slew_axis, axis=1, keepdims=True) * slew_axis
    radius = np.linalg.norm(horizontal, axis=1)

    def grid_shaped(array: np.ndarray) -> np.ndarray:
        return array.reshape(shape + array.shape[1:])

    return LoadChart(
        scenario=scenario.name,
        axes=axes,
        payloads=masses,
        drive_names=statics.drive_names,
        drive_units=tuple("N" if crane.joints[name].kind == "prismatic" else "N m" for name in statics.drive_names),
        load_empty=grid_shaped(load_empty),
        load_per_kg=grid_shaped(load_per_kg),
        support_names=support_names,
        support_empty=grid_shaped(support_empty),
        support_per_kg=grid_shaped(support_per_kg),
        radius=grid_shaped(radius),
        load_point=grid_shaped(load_point),
        tipping_load=grid_shaped(tipping),
        capacity_load=grid_shaped(capacity),
        rated_load=grid_shaped(rated),
        limit=grid_shaped(limit),
        tipping_factor=float(tipping_factor),
        capacities=capacities,
        dependent=grid_shaped(dependent),
        dependent_names=statics.dependent_names,
        attrs={"model": crane.urdf_text, "scenario": scenario.text},
        liftoff_load=grid_shaped(liftoff),
        supports=supports,
        support_table=None if table is None else grid_shaped(table),
    )


def _supports(statics: _Statics, crane: CraneModel) -> tuple[tuple[str, ...], np.ndarray | None, np.ndarray]:
    """The supports' names, the split ``f_s = S_s u_base`` (n_s, 3, 6) and the support points in the world (n_s, 3).

    The base stays at its reference placement, so the 6 x 6 stiffness of the platform is one matrix for the grid.
    """
    specs = crane.tags.supports
    names = tuple(spec.name for spec in specs)
    if not statics.floating or not specs:
        return names if statics.floating else (), None, np.zeros((len(specs), 3))
    base = crane.joints[next(ref.name for ref in crane.joints.values() if ref.kind == "free")]
    data = statics.model.createData()
    pin.forwardKinematics(statics.model, data, statics.q0)
    placement = data.oMi[base.index]
    jacobians, stiffness, points = [], [], []
    for spec in specs:
        joint, local = crane.point_in_joint(spec.link, spec.xyz)
        if joint != base.index:
            raise ScenarioError(
                f"{crane.source}: <crane:support name={spec.name!r}> link={spec.link!r}: a load chart needs the "
                "supports on the base"
            )
        # world velocity of the point for the base's (local) velocity coordinates: R [I, -[r]x]
        jacobians.append(placement.rotation @ np.hstack([np.eye(3), -pin.skew(local)]))
        stiffness.append(np.diag(spec.stiffness))
        points.append(placement.act(local))
    j = np.array(jacobians)
    k = np.array(stiffness)
    total = np.einsum("svi,svw,swj->ij", j, k, j)
    try:
        inverse = np.linalg.inv(total)
    except np.linalg.LinAlgError:
        raise ScenarioError(f"{crane.source}: <crane:support>: the supports do not hold the platform") from None
    split = np.einsum("svw,swj,jk->svk", k, j, inverse)
    return names, split, np.array(points)


def _tipping_load(
    points: np.ndarray, gravity: np.ndarray, mass: float, com: np.ndarray, load_point: np.ndarray
) -> np.ndarray:
    """Payload at which the crane tips about an edge of the support polygon [kg], shape (n,); inf without one.

    About each edge, the moment of the crane's weight (restoring, > 0, while its CoG is inside) and of a unit
    payload (:meth:`crane_pin.stability.SupportPolygon.moments`) balance at ``m_e = M_crane / -M_unit``.
    """
    n = com.shape[0]
    polygon = SupportPolygon(points, gravity)
    if not polygon.valid:
        return np.full(n, np.inf)
    positions = np.stack([com, load_point], axis=1)  # (n, 2, 3): the crane, a unit payload
    moments = polygon.moments(np.array([mass, 1.0]), positions, np.zeros_like(positions))  # (n, edges, 2)
    crane, unit = moments[..., 0], moments[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        per_edge = np.where(unit < 0.0, crane / -unit, np.inf)
    return np.where(np.any(crane <= 0.0, axis=1), 0.0, per_edge.min(axis=1))


def _rigid_liftoff(empty: np.ndarray, per_kg: np.ndarray) -> np.ndarray:
    """Payload at which a support's vertical force, linear in the payload, first falls to zero [kg], (n,)."""
    if empty.shape[1] == 0:
        return np.full(empty.shape[0], np.inf)
    f0, f1 = empty[..., 2], per_kg[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        per_support = np.where(f1 < 0.0, f0 / -f1, np.inf)
    return np.where(np.any(f0 <= 0.0, axis=1), 0.0, per_support.min(axis=1))


def flexible_limits(
    supports: PlatformSupports,
    gravity: np.ndarray,
    crane_mass: float,
    com: np.ndarray,
    load_point: np.ndarray,
    rigid_tipping: np.ndarray,
    payloads: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tipping and lift-off loads of n configurations on the supports' springs, and the forces at the payloads.

    Every support is taken as standing on the ground: it never pulls (as the rigid chart's tipping lines take it).
    The tipping load is the largest payload m for which the crane (mass ``crane_mass`` at ``com``, the payload at
    ``load_point``) has a static equilibrium on the springs (:func:`crane_pin.equilibrium.platform_equilibria`);
    the lift-off load the largest for which every support still carries load. Both are bracketed by bisection on
    all configurations at once, to :data:`TIPPING_RESOLUTION` (the lower end is reported), each Newton starting from
    the equilibrium of the bracket's lower end at the same configuration (continuation in the payload); the upper
    bracket starts at 1.05 times the rigid tipping load (the springs let the crane lean out over its tipping line,
    so the flexible load is the lower) and doubles while an equilibrium is found there.

    Args:
        supports: The supports' law.
        gravity: Gravity [m/s^2], shape (3,).
        crane_mass: The crane's mass with the rigging at the load point [kg].
        com: Its centre of gravity per configuration [m], shape (n, 3).
        load_point: The load point per configuration [m], shape (n, 3).
        rigid_tipping: The rigid tipping loads [kg], shape (n,) (inf: no tipping line has the load outside).
        payloads: The tables' payloads [kg], shape (n_m,).

    Returns:
        (tipping load [kg], (n,); lift-off load [kg], (n,); support forces at each payload [N], (n, n_m, s, 3), NaN
        where there is no equilibrium).
    """
    n = len(com)
    points = np.stack([com, load_point], axis=1)

    def solve(mass: np.ndarray, rows: np.ndarray, guess: np.ndarray | None) -> tuple[np.ndarray, ...]:
        masses = np.stack([np.full(len(rows), crane_mass), mass], axis=1)
        return platform_equilibria(supports, gravity, masses, points[rows], guess)

    every = np.arange(n)
    x0, force0, empty_ok = solve(np.zeros(n), every, None)
    contact0 = empty_ok & np.all(force0[..., 2] > 0.0, axis=1)

    def bracket(holds: Any, low_ok: np.ndarray, high: np.ndarray) -> np.ndarray:
        """The largest m in [0, high) with holds(equilibrium found, forces) true, per row (0 if not at 0)."""
        lo, hi, x_lo = np.zeros(n), high.copy(), x0.copy()
        for _ in range(8):  # an upper end without an equilibrium
            rows = np.flatnonzero(low_ok & np.isfinite(hi))
            if not len(rows):
                break
            x, force, ok = solve(hi[rows], rows, x_lo[rows])
            good = holds(ok, force)
            if not good.any():
                break
            lo[rows[good]], x_lo[rows[good]] = hi[rows[good]], x[good]
            hi[rows[good]] *= 2.0
        while True:
            rows = np.flatnonzero(low_ok & np.isfinite(hi) & (hi - lo > TIPPING_RESOLUTION))
            if not len(rows):
                break
            mid = 0.5 * (lo[rows] + hi[rows])
            x, force, ok = solve(mid, rows, x_lo[rows])
            good = holds(ok, force)
            lo[rows[good]], x_lo[rows[good]] = mid[good], x[good]
            hi[rows[~good]] = mid[~good]
        return np.where(low_ok, np.where(np.isfinite(hi), lo, np.inf), 0.0)

    start = np.where(np.isfinite(rigid_tipping), 1.05 * rigid_tipping + TIPPING_RESOLUTION, np.inf)
    tipping = bracket(lambda ok, force: ok, empty_ok, start)
    liftoff = bracket(lambda ok, force: ok & np.all(force[..., 2] > 0.0, axis=1), contact0,
                      np.where(np.isfinite(tipping), tipping + TIPPING_RESOLUTION, np.inf))
    table = np.full((n, len(payloads), len(supports.anchors), 3), np.nan)
    for k, mass in enumerate(payloads):
        _, force, ok = solve(np.full(n, float(mass)), every, x0)
        table[ok, k] = force[ok]
    return tipping, liftoff, table


def _capacity_load(
    names: Sequence[str], capacities: Mapping[str, tuple[float, float]], empty: np.ndarray, per_kg: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Largest payload within the drives' capacities [kg] (inf: unlimited) and the limiting drive's name, (n,)."""
    n = empty.shape[0]
    limits = np.full((n, len(names)), np.inf)
    for k, name in enumerate(names):
        if name not in capacities:
            continue
        low, high = capacities[name]
        l0, l1 = empty[:, k], per_kg[:, k]
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(l1 > 0.0, (high - l0) / l1, np.where(l1 < 0.0, (low - l0) / l1, np.inf))
        limits[:, k] = np.where((l0 > high) | (l0 < low), 0.0, bound)
    if not names:
        return np.full(n, np.inf), np.full(n, "", dtype=object).astype(str)
    worst = np.argmin(limits, axis=1)
    return limits[np.arange(n), worst], np.asarray(names)[worst]


def start_past_tipping(system: Any) -> Exception | None:
    """Why a start pose has no static equilibrium, when the payload exceeds the pose's tipping load; else None.

    The tipping load is the load chart's on flexible supports (:func:`load_chart`, the pose's
    drive values as a one-point grid): the largest payload with an equilibrium on the supports' springs.

    Returns:
        A ScenarioError naming the payload and the tipping load, or None (the pose stands, or has no chart).
    """
    scenario = system.scenario
    key, mass = (("load", scenario.load.mass) if scenario.load is not None else
                 ("payload", scenario.payload.mass) if scenario.payload is not None else (None, 0.0))
    joints = system.crane.joints
    drives = [name for name in scenario.drives if name in joints and joints[name].nq == 1]
    if key is None or not drives or system.assembly.supports.n_pads < 3:
        return None
    start = float(system.q_ref[joints[drives[0]].idx_q])
    try:
        chart = load_chart(scenario, {drives[0]: [start]}, payloads=[float(mass)], supports="flexible")
    except CranePinError:
        return None
    tipping = float(chart.tipping_load.reshape(-1)[0])
    if not float(mass) > tipping:
        return None
    return ScenarioError(
        f"{scenario.source_of(key, 'mass')}: [{key}] mass={float(mass):g} kg exceeds the tipping load of the start "
        f"pose, {tipping:.0f} kg on the supports' springs (the crane cannot stand there: no static equilibrium; "
        f"crane-pin chart --supports flexible gives it)"
    )
