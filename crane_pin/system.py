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

The friction normal forces N depend on the joint reactions, which depend on a: the loop a -> reactions -> N -> a is
solved exactly (the accelerations and reactions are affine in N) from a deterministic start, so that f(t, x) is a
pure function; or, with friction_loop = "lagged", N is a state updated once per accepted step.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .constraints import Loops, solve_closure
from .elements.drives import Drive, Drives
from .elements.friction import FrictionJoint, JointFriction
from .elements.line_forces import LineForces
from .elements.supports import Supports
from .errors import NotSupportedError, ScenarioError, SolverError
from .rigging import attach_load
from .model import CraneModel
from .points import PointSet, cross_rows
from .profiles import Profile
from .scenario import Scenario

__all__ = ["System", "StateLayout", "EvaluationStats"]


@dataclass(frozen=True)
class StateLayout:
    """Slices of the state vector x.

    Attributes:
        n_free: Number of free coordinates nF.
        n_friction: Number of friction joints nf.
        lagged: Whether the lagged normal forces are states.
    """

    n_free: int
    n_friction: int
    lagged: bool
    n_dependent: int = 0

    @property
    def dq(self) -> slice:
        """Configuration increments of the free coordinates."""
        return slice(0, self.n_free)

    @property
    def v(self) -> slice:
        """Velocities of the free coordinates."""
        return slice(self.n_free, 2 * self.n_free)

    @property
    def z(self) -> slice:
        """LuGre bristle states [m]."""
        return slice(2 * self.n_free, 2 * self.n_free + self.n_friction)

    @property
    def normal(self) -> slice:
        """Lagged normal forces [N] (empty unless lagged)."""
        start = self.z.stop
        return slice(start, start + (self.n_friction if self.lagged else 0))

    @property
    def dissipated(self) -> int:
        """Index of the dissipated energy [J] (friction work and dampers)."""
        return self.normal.stop

    @property
    def drive_work(self) -> int:
        """Index of the work done by the drives [J]."""
        return self.normal.stop + 1

    @property
    def dependent(self) -> slice:
        """Start values of the loops' dependent coordinates (their Newton guess)."""
        start = self.normal.stop + 2
        return slice(start, start + self.n_dependent)

    @property
    def size(self) -> int:
        """Length of x."""
        return self.dependent.stop


@dataclass
class EvaluationStats:
    """Counters of the right-hand side (solver statistics in the results file)."""

    evaluations: int = 0
    friction_iterations: int = 0
    friction_max_iterations: int = 0
    friction_unconverged: int = 0
    friction_max_residual: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """The counters as a plain dict."""
        return dict(self.__dict__)


@dataclass(frozen=True)
class _PointGroup:
    """Rows of one kind of element in the system's point set."""

    start: int
    stop: int

    @property
    def rows(self) -> slice:
        return slice(self.start, self.stop)


def _inertia_from_link(mass: float, com: Any, rpy: Any, inertia6: Any) -> pin.Inertia:
    """Spatial inertia of a URDF <inertial> in the link frame (inertia about the CoM, in the inertial axes)."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in inertia6)
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    rotation = pin.rpy.rpyToMatrix(np.asarray(rpy, dtype=float))
    return pin.Inertia(float(mass), np.asarray(com, dtype=float), rotation @ inertia @ rotation.T)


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
        crane, self.load = attach_load(crane, scenario)
        self.crane = crane
        self.scenario = scenario
        tags = crane.tags
        source = str(scenario.path or scenario.name)
        model = pin.Model(crane.pin_model)
        model.gravity = pin.Motion(np.asarray(scenario.gravity, dtype=float), np.zeros(3))
        if scenario.payload is not None:
            self._apply_payload(model, source)
        links = {name: (ref.joint, ref.placement) for name, ref in crane.links.items()}
        self.loops = Loops(model, Loops.add_frames(model, links, tags.loops))
        self.model = model
        self.data = model.createData()
        self._check_joints_known(source)

        # Reference configuration: neutral, with the scenario's start values of 1-DOF joints; loops closed.
        self.q_ref = pin.neutral(model)
        for table, values in (("q", scenario.initial.q), ("guess", scenario.initial.guess)):
            for name, value in values.items():
                ref = self._joint_1dof(name, f"[initial.{table}] {name}", source)
                self.q_ref[ref.idx_q] = float(value)
        if len(self.loops):
            self._assemble(source)
        if self.load is not None:
            self._hang_load()

        self.drives = self._build_drives(source)
        prescribed = set(int(i) for i in self.drives.prescribed_v)
        moving = np.array([i for i in range(model.nv) if i not in prescribed], dtype=int)
        self.dependent = self._partition(moving) if len(self.loops) else np.zeros(0, dtype=int)
        self.free = np.array([i for i in moving if i not in set(self.dependent.tolist())], dtype=int)
        self.prescribed = self.drives.prescribed_v
        self.prescribed_q = np.array([d.idx_q for d in self.drives.prescribed], dtype=int)
        self.n_free = len(self.free)
        self._free_pos = {int(i): k for k, i in enumerate(self.free)}
        self.floating = crane.floating
        # free-flyer joints (the floating base, a rigid load): v = Jexp6(dq) d(dq)/dt on their 6 coordinates
        self._lie_blocks = [
            (ref.idx_v, self._free_pos[ref.idx_v]) for ref in crane.joints.values() if ref.kind == "free"
        ]
        self._check_configuration_space()
        # v = T v_F + (prescribed and loop terms): T selects the free coordinates and, with loops, maps them to the
        # dependent ones, T_D = -C_D^-1 C_F.
        self._selection = np.zeros((model.nv, self.n_free))
        self._selection[self.free, np.arange(self.n_free)] = 1.0

        self.friction = self._build_friction(source)
        # Each friction element acts on a velocity row g (dq_j/dt = g v): a unit row for a joint, the relative rotation
        # e^T (w_B - w_A) for a cut joint. Elements whose torque moves the free coordinates: all but prescribed joints
        # (a prescribed joint's friction goes to its drive).
        friction = self.friction
        self._cut_friction = [
            (k, self.loops.names.index(n)) for k, n in enumerate(friction.names) if friction.idx_v[k] < 0
        ]
        self._joint_friction = np.array([k for k in range(friction.n) if friction.idx_v[k] >= 0], dtype=int)
        self._friction_rows = np.zeros((friction.n, model.nv))
        self._friction_rows[self._joint_friction, friction.idx_v[self._joint_friction]] = 1.0
        self._friction_sel = np.array([int(i) < 0 or int(i) not in prescribed for i in friction.idx_v], dtype=bool)
        self.friction_q = np.array(
            [crane.joints[n].idx_q if friction.idx_v[k] >= 0 else 0 for k, n in enumerate(friction.names)], dtype=int
        )
        self.lagged = scenario.solver.friction_loop == "lagged"
        self.friction_tol = float(scenario.solver.friction_tol)
        self.friction_max_iter = int(scenario.solver.friction_max_iter)
        self.layout = StateLayout(
            self.n_free, self.friction.n, self.lagged and self.friction.n > 0, len(self.dependent)
        )

        self._load_joint_names = [] if self.load is None else [
            name for name in (self.load.load_joint, self.load.hook_joint) if name is not None
        ]
        self._build_point_elements(source)
        self._build_outputs(source)
        self.stats = EvaluationStats()
        self._iterate_always = False

        nv = model.nv
        self.fext = pin.StdVec_Force()
        for _ in range(model.njoints):
            self.fext.append(pin.Force.Zero())
        # joints that take element or loop wrenches (fext is set for these only)
        loop_joints = {j for lf in self.loops.loops for j in (lf.joint_a, lf.joint_b)}
        self._wrench_joints = sorted(({int(j) for j in self.points.unique} | loop_joints) - {0})
        self._wrench_slot = {j: k for k, j in enumerate(self._wrench_joints)}
        self._point_slots = np.array([self._wrench_slot.get(int(j), -1) for j in self.points.unique], dtype=int)
        self._lower = np.tril_indices(nv, -1)
        self._friction_joints = [int(j) for j in self.friction.joint_index if j >= 0]
        self._fd_scale = np.ones(self.layout.size)  # typical state magnitudes, for finite-difference steps
        if self.friction.n:
            self._fd_scale[self.layout.z] = self.friction.mu_k.clip(min=1e-3) / self.friction.sigma0
        self._evaluate(np.zeros(1), self.initial_state()[None, :])

    # ----------------------------------------------------------------------------------------------- building
    def _assemble(self, source: str) -> None:
        """Close the loops at the start: solve Phi(q) = 0 for the loop joints the scenario gives no start value.

        Raises:
            ScenarioError: If the loops cannot close (residual above 1e-9) or close only outside the joint limits.
        """
        model, data, loops = self.model, self.data, self.loops
        pin.computeJointJacobians(model, data, self.q_ref)
        pin.updateFramePlacements(model, data)
        jacobian = loops.jacobian(data)
        given = {self.crane.joints[name].idx_v for name in self.scenario.initial.q}
        unknown = np.array(
            [ref.idx_v for ref in self.crane.joints.values()
             if ref.kind in ("revolute", "prismatic") and ref.idx_v not in given
             and np.any(np.abs(jacobian[:, ref.idx_v]) > 0.0)],
            dtype=int,
        )
        dq = np.zeros(model.nv)
        rows = np.arange(loops.n_rows)
        q, residual, iterations = solve_closure(model, data, loops, self.q_ref, dq, unknown, rows=rows, max_iter=50)
        errors = loops.position_error(data)
        worst = int(np.argmax(errors)) if len(errors) else 0
        if not residual <= 1e-9:
            spec = loops.loops[worst].spec
            raise ScenarioError(
                f"{source}: <crane:loop name={spec.name!r}>: cannot close at the start configuration: residual "
                f"{residual:.3g} (gap {errors[worst]:.3g} m) after {iterations} Newton iterations"
            )
        for ref in self.crane.joints.values():
            info = self.crane.description.joints.get(ref.name)
            if ref.idx_v in set(unknown.tolist()) and info is not None and info.lower is not None:
                value = float(q[ref.idx_q])
                if not (info.lower - 1e-9 <= value <= info.upper + 1e-9):  # type: ignore[operator]
                    raise ScenarioError(
                        f"{source}: <crane:loop>: closes only with joint {ref.name!r} at {value:.6g}, outside its "
                        f"limits [{info.lower:g}, {info.upper:g}]"
                    )
        self.q_ref = np.asarray(q).copy()

    def _partition(self, moving: np.ndarray) -> np.ndarray:
        """Coordinate partitioning: the independent rows of the closures and the coordinates they fix."""
        model, data, loops = self.model, self.data, self.loops
        pin.computeJointJacobians(model, data, self.q_ref)
        pin.updateFramePlacements(model, data)
        jacobian = loops.jacobian(data)
        loops.select_rows(jacobian, moving)
        one_dof = {ref.idx_v for ref in self.crane.joints.values() if ref.kind in ("revolute", "prismatic")}
        candidates = np.array([i for i in moving if i in one_dof and np.any(jacobian[:, i] != 0.0)], dtype=int)
        return loops.dependent_columns(jacobian, candidates)

    def _hang_load(self) -> None:
        """Place the load (and hook) below the rope's upper end at the reference configuration.

        Rope and slings are stretched by their static share of the weight (W L0 / EA; a sling at angle alpha to the
        vertical carries W / (4 cos alpha)), so that the static equilibrium starts where they are taut; the
        orientation of a rigid load is the world's.
        """
        load, spec = self.load, self.scenario.load
        assert load is not None and spec is not None
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, self.q_ref)
        joint, local = self.crane.point_in_joint(load.rope.link_a, load.rope.xyz_a)
        top = data.oMi[joint].act(local) if joint > 0 else local
        g = float(np.linalg.norm(self.model.gravity.linear))
        down = self.model.gravity.linear / g if g > 0.0 else np.array([0.0, 0.0, -1.0])
        hook_mass = (spec.hook_mass or 0.0) if load.hook_joint else 0.0
        stretch = (spec.mass + hook_mass) * g * load.rope.length / load.rope.ea
        end_body = top + (load.rope.length + stretch) * down - np.asarray(load.rope_end[1])
        joints = self.crane.joints
        if load.hook_joint is not None:
            hook = joints[load.hook_joint]
            self.q_ref[hook.idx_q : hook.idx_q + 3] = end_body
            sling = load.slings[0]
            cos_alpha = (load.hang - sling.corner[2]) / sling.length
            sling_stretch = spec.mass * g / (4.0 * cos_alpha) / sling.stiffness
            end_body = end_body + (load.hang + sling_stretch / cos_alpha) * down
        body = joints[load.load_joint]
        self.q_ref[body.idx_q : body.idx_q + 3] = end_body

    def _joint_1dof(self, name: str, element: str, source: str) -> Any:
        ref = self.crane.joints.get(name)
        if ref is None:
            known = ", ".join(n for n, r in self.crane.joints.items() if r.kind in ("revolute", "prismatic"))
            raise ScenarioError(f"{source}: {element}: unknown joint {name!r} (joints: {known})")
        if ref.kind not in ("revolute", "prismatic"):
            raise ScenarioError(f"{source}: {element}: joint {name!r} is not a revolute or prismatic joint")
        return ref

    def _check_joints_known(self, source: str) -> None:
        for name in self.scenario.initial.v:
            self._joint_1dof(name, f"[initial.v] {name}", source)

    def _check_configuration_space(self) -> None:
        for ref in self.crane.joints.values():
            if ref.kind == "other" and ref.nq != ref.nv:
                raise NotSupportedError(
                    f"{self.crane.source}: joint {ref.name!r}: only revolute, prismatic and a floating base are "
                    "supported as joint types"
                )

    def _apply_payload(self, model: pin.Model, source: str) -> None:
        """Replace the inertia of the payload link (seed 001's gripped trunk) in the joint that carries it."""
        payload = self.scenario.payload
        assert payload is not None
        link_info = self.crane.description.links.get(payload.link)
        link_ref = self.crane.links.get(payload.link)
        if link_info is None or link_ref is None:
            known = ", ".join(self.crane.description.links)
            raise ScenarioError(f"{source}: [payload] link={payload.link!r}: unknown link (links: {known})")
        old = link_ref.placement.act(_inertia_from_link(link_info.mass, link_info.com, link_info.com_rpy,
                                                        link_info.inertia))
        new = link_ref.placement.act(_inertia_from_link(payload.mass, payload.com, (0.0, 0.0, 0.0), payload.inertia))
        j = link_ref.joint
        params = model.inertias[j].toDynamicParameters() - old.toDynamicParameters() + new.toDynamicParameters()
        model.inertias[j] = pin.Inertia.FromDynamicParameters(params)

    def _build_drives(self, source: str) -> Drives:
        drives = []
        for name, spec in self.scenario.drives.items():
            ref = self._joint_1dof(name, f"[drives.{name}]", source)
            start = 0.0 if spec.kind == "force" else float(self.q_ref[ref.idx_q])
            profile = spec.profile(start)
            drives.append(
                Drive(name, spec.kind, ref.idx_q, ref.idx_v, profile, float(spec.stiffness or 0.0),
                      float(spec.damping or 0.0))
            )
        return Drives(drives)

    def _build_friction(self, source: str) -> JointFriction:
        name = self.scenario.friction_set
        tags = self.crane.tags.frictions
        if name == "none" or not tags:
            if name != "none":
                raise ScenarioError(f"{source}: friction_set={name!r}: the model has no <crane:friction> tags")
            return JointFriction(())
        joints = []
        for spec in tags:
            if name not in spec.coefficients:
                known = ", ".join(["none", *spec.coefficients])
                raise ScenarioError(f"{source}: friction_set={name!r}: unknown friction set (sets: {known})")
            mu_k, mu_s = spec.coefficients[name]
            journal, guide, normal = spec.journal, spec.guide, spec.normal
            if spec.joint in self.loops.names:  # a cut joint: its axis is z of the cut frames
                index, idx_v, revolute, axis = -1, -1, True, (0.0, 0.0, 1.0)
            else:
                ref = self.crane.joint(spec.joint, element=f"<crane:friction joint={spec.joint!r}>")
                index, idx_v, revolute, axis = ref.index, ref.idx_v, ref.kind == "revolute", ref.axis or (1.0, 0.0, 0.0)
            joints.append(
                FrictionJoint(
                    joint=spec.joint, joint_index=index, idx_v=idx_v, revolute=revolute,
                    axis=axis, sigma0=spec.sigma0, sigma1=spec.sigma1, sigma2=spec.sigma2,
                    alpha=spec.alpha, v_s=spec.v_s, v_d=spec.v_d, mu_k=mu_k, mu_s=mu_s,
                    a=journal.a if journal else 1.0, d_a=journal.d_A if journal else 0.0,
                    d_b=journal.d_B if journal else 0.0, d_c=journal.d_C if journal else 0.0,
                    guide_length=guide.length if guide else 1.0,
                    guide_length_rate=guide.length_rate if guide else 0.0,
                    guide_width=guide.width if guide else None,
                    guide_offset=guide.offset if guide else 0.0,
                    guide_offset_rate=guide.offset_rate if guide else 0.0,
                    radial=normal.radial, bending=normal.bending, axial=normal.axial, torsion=normal.torsion,
                    preload=normal.preload,
                )
            )
        return JointFriction(joints)

    def _build_point_elements(self, source: str) -> None:
        """Collect the points of all force elements into one PointSet: supports first, then line elements."""
        crane, tags = self.crane, self.crane.tags
        joints: list[int] = []
        local: list[np.ndarray] = []

        def add(link: str, xyz: Any, element: str) -> None:
            j, p = crane.point_in_joint(link, xyz, element=element)
            joints.append(j)
            local.append(p)

        for s in tags.supports:
            add(s.link, s.xyz, f"<crane:support name={s.name!r}>")
        self._support_rows = _PointGroup(0, len(joints))
        names, stiffness, damping, rest, tension_only = [], [], [], [], []
        for sp in tags.springs:
            add(sp.link_a, sp.xyz_a, f"<crane:spring name={sp.name!r}>")
            add(sp.link_b, sp.xyz_b, f"<crane:spring name={sp.name!r}>")
            names.append(sp.name)
            stiffness.append(sp.stiffness)
            damping.append(sp.damping)
            rest.append(sp.rest_length)
            tension_only.append(False)
        self._rope_profiles: dict[int, tuple[Any, float]] = {}
        known_ropes = {rope.name for rope in tags.ropes}
        for name in self.scenario.ropes:
            if name not in known_ropes:
                raise ScenarioError(f"{source}: [ropes.{name}]: the model has no such <crane:rope> "
                                    f"(ropes: {', '.join(sorted(known_ropes)) or 'none'})")
        for rope in tags.ropes:
            element = f"<crane:rope name={rope.name!r}>"
            link_b, xyz_b = rope.link_b, rope.xyz_b
            if self.load is not None and self.load.rope.name == rope.name:
                link_b, xyz_b = self.load.rope_end  # the load's top centre, or the hook
            elif link_b not in crane.links:  # a rope to a load the scenario does not hang: no rope
                continue
            add(rope.link_a, rope.xyz_a, element)
            add(link_b, xyz_b, element)
            if rope.name in self.scenario.ropes:
                profile = Profile(self.scenario.ropes[rope.name], start=rope.length)
                self._rope_profiles[len(names)] = (profile, rope.ea)
            names.append(rope.name)
            stiffness.append(rope.ea / rope.length)
            damping.append(rope.damping)
            rest.append(rope.length)
            tension_only.append(True)
        for sling in self.load.slings if self.load is not None else ():
            element = f"[load] sling {sling.name!r}"
            add("hook", (0.0, 0.0, 0.0), element)
            add("load", sling.corner, element)
            names.append(sling.name)
            stiffness.append(sling.stiffness)
            damping.append(sling.damping)
            rest.append(sling.length)
            tension_only.append(True)
        self._line_rows = _PointGroup(self._support_rows.stop, len(joints))
        self.points = PointSet(joints, np.array(local).reshape(-1, 3))

        # Reference positions (q_ref, base at the origin): support anchors and default spring rest lengths.
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, self.q_ref)
        self.points.gather(0, data, velocity=False)
        reference = self.points.positions()[0]
        rows = self._support_rows.rows
        self.supports = Supports(
            [s.name for s in tags.supports], reference[rows],
            np.array([s.stiffness for s in tags.supports]).reshape(-1, 3),
            np.array([s.damping for s in tags.supports]).reshape(-1, 3),
            np.array([s.unilateral for s in tags.supports], dtype=bool),
        )
        line_ref = reference[self._line_rows.rows]
        ref_length = np.linalg.norm(line_ref[1::2] - line_ref[0::2], axis=1) if len(names) else np.zeros(0)
        rest_length = np.array([r if r is not None else ref_length[k] for k, r in enumerate(rest)], dtype=float)
        self.lines = LineForces(names, np.array(stiffness), np.array(damping), rest_length, np.array(tension_only))

    def _build_outputs(self, source: str) -> None:
        """Output points (<crane:point>) and the CoG of every body with mass."""
        crane = self.crane
        available = {p.name: p for p in crane.tags.points}
        wanted = list(available) if self.scenario.outputs_points is None else list(self.scenario.outputs_points)
        joints: list[int] = []
        local: list[np.ndarray] = []
        for name in wanted:
            if name not in available:
                known = ", ".join(available) or "none"
                raise ScenarioError(f"{source}: [outputs] points: unknown point {name!r} (points: {known})")
            j, p = crane.point_in_joint(available[name].link, available[name].xyz, element=f"point {name!r}")
            joints.append(j)
            local.append(p)
        self.output_points = wanted
        # Rotation of each output point's link frame in its joint frame: accelerations in the link's own axes
        self._point_axes = np.array(
            [crane.link(available[name].link).placement.rotation for name in wanted]
        ).reshape(-1, 3, 3)
        self.output_bodies = []
        payload = self.scenario.payload
        for link, info in crane.description.links.items():
            mass, com = info.mass, info.com
            if payload is not None and link == payload.link:
                mass, com = payload.mass, payload.com
            if mass <= 0.0 or link not in crane.links:
                continue
            j, p = crane.point_in_joint(link, com, element=f"link {link!r}")
            joints.append(j)
            local.append(p)
            self.output_bodies.append(link)
        self.output_set = PointSet(joints, np.array(local).reshape(-1, 3))

    # ----------------------------------------------------------------------------------------------- state
    def initial_state(self) -> np.ndarray:
        """The state at the reference configuration: dq = 0, the scenario's start velocities, z = 0.

        Returns:
            x0, shape (layout.size,).
        """
        x = np.zeros(self.layout.size)
        for name, value in self.scenario.initial.v.items():
            idx = self.crane.joints[name].idx_v
            if idx in self._free_pos:
                x[self.layout.v.start + self._free_pos[idx]] = float(value)
        return x

    def state_from(self, q: np.ndarray, v: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
        """The state of a configuration, velocities and bristle states (e.g. a sample of a results file).

        The energy integrals start at 0 and, with the lagged loop, the normal forces at 0 (updated after the first
        step).

        Args:
            q: Configuration, shape (nq,).
            v: Velocities, shape (nv,).
            z: Bristle states, shape (nf,) (default 0).

        Returns:
            x, shape (layout.size,).
        """
        layout = self.layout
        dq = pin.difference(self.model, self.q_ref, np.asarray(q, dtype=float))
        x = np.zeros(layout.size)
        x[layout.dq] = dq[self.free]
        x[layout.v] = np.asarray(v, dtype=float)[self.free]
        if z is not None and self.friction.n:
            x[layout.z] = z
        x[layout.dependent] = dq[self.dependent]
        return x

    def _configurations(self, times: np.ndarray, states: np.ndarray) -> None:
        """q, v and the prescribed accelerations of a batch of states (kept in self.q, self.v, self.a)."""
        layout, b = self.layout, len(times)
        motion = self.drives.prescribed_motion(times)
        nv = self.model.nv
        dq = np.zeros((b, nv))
        dq[:, self.free] = states[:, layout.dq]
        dq[:, self.prescribed] = motion[0] - self.q_ref[self.prescribed_q]
        dq[:, self.dependent] = states[:, layout.dependent]  # the guess; solved in _kinematics
        v = np.zeros((b, nv))
        v[:, self.free] = states[:, layout.v]
        v[:, self.prescribed] = motion[1]
        a = np.zeros((b, nv))
        a[:, self.prescribed] = motion[2]
        self.dq, self.v, self.a = dq, v, a
        self.q = np.empty((b, self.model.nq))

    def configuration(self, t: float, x: np.ndarray) -> np.ndarray:
        """The pinocchio configuration q at (t, x), the loops closed, shape (nq,)."""
        self.times = np.array([float(t)])
        self._configurations(self.times, np.asarray(x, dtype=float)[None, :])
        self._kinematics(with_mass=False)
        return self.q[0].copy()

    # ----------------------------------------------------------------------------------------------- dynamics
    def _set_fext(self, wrench: np.ndarray) -> None:
        """External wrenches of one state, rows of the wrench joints [f, m] in the joint frames -> fext."""
        for k, j in enumerate(self._wrench_joints):
            self.fext[j] = pin.Force(wrench[k])

    def _element_wrenches(self) -> np.ndarray:
        """Forces of supports, springs and ropes at the gathered point kinematics -> joint wrenches (b, nW, 6)."""
        points = self.points
        b = points.batch
        wrench = np.zeros((b, len(self._wrench_joints), 6))
        if points.n == 0:
            self._point_velocity = np.zeros((b, 0, 3))
            return wrench
        position, velocity = points.positions(), points.velocities()
        force = np.empty((b, points.n, 3))
        rows = self._support_rows.rows
        if len(self.supports):
            force[:, rows] = self.supports.compute(position[:, rows], velocity[:, rows])
        rows = self._line_rows.rows
        if len(self.lines):
            self.lines.set_lengths(self.times, self._rope_profiles)
            force[:, rows] = self.lines.compute(position[:, rows], velocity[:, rows])
        self._point_velocity = velocity
        on_body = self._point_slots >= 0  # forces on the world's points are not applied
        wrench[:, self._point_slots[on_body]] = points.wrenches(force)[:, on_body]
        return wrench

    def _kinematics(self, with_mass: bool) -> None:
        """Per state: close the loops, q = integrate(q_ref, dq), forwardKinematics, the points' joints, the mass matrix.

        With loops, the dependent coordinates are solved by Newton's method (warm start: the last solution), their
        velocities from C v = 0, and the dependent accelerations' known part -C_D^-1 (C_P a_P + gamma); T (the map of
        the free velocities to all velocities) gets its dependent rows -C_D^-1 C_F.
        """
        model, data, points, loops = self.model, self.data, self.points, self.loops
        b = len(self.dq)
        if points.batch != b:
            points.prepare(b)
        if with_mass:
            self.mass = np.empty((b, model.nv, model.nv))
        self.transfer = np.repeat(self._selection[None], b, axis=0)
        self.friction_rows = np.repeat(self._friction_rows[None], b, axis=0)
        if len(loops):
            self._allocate_loop_geometry(b)
        dependent, free, prescribed = self.dependent, self.free, self.prescribed
        for i in range(b):
            if len(loops):
                dq = self.dq[i]
                qi, residual, _ = solve_closure(model, data, loops, self.q_ref, dq, dependent)
                if not residual <= 1e-9:
                    raise SolverError(
                        f"t={float(self.times[i]):.6g} s: the loops {', '.join(loops.names)} cannot close (residual "
                        f"{residual:.3g}): the mechanism left its range"
                    )
                jac, solve = self._loop_geometry(i)
                v = self.v[i]
                v[dependent] = -solve @ (jac[:, free] @ v[free] + jac[:, prescribed] @ v[prescribed])
                pin.forwardKinematics(model, data, qi, v, np.zeros(model.nv))
                pin.updateFramePlacements(model, data)
                gamma = loops.gamma(data)[loops.kept]
                self.a[i, dependent] = -solve @ (jac[:, prescribed] @ self.a[i, prescribed] + gamma)
                self.transfer[i, dependent] = -solve @ jac[:, free]
            else:
                qi = pin.integrate(model, self.q_ref, self.dq[i])
                pin.forwardKinematics(model, data, qi, self.v[i])
            self.q[i] = qi
            points.gather(i, data)
            if with_mass:
                self.mass[i] = pin.crba(model, data, qi)
        if with_mass:
            lower = self._lower
            self.mass[:, lower[0], lower[1]] = self.mass[:, lower[1], lower[0]]

    def _allocate_loop_geometry(self, b: int) -> None:
        n_rows = len(self.loops.kept)
        self.loop_jacobian = np.empty((b, n_rows, self.model.nv))
        self.loop_solve = np.empty((b, n_rows, n_rows))
        self.loop_wrench_matrix = np.empty((b, len(self._wrench_joints), 6, n_rows))
        self.cut_reaction_matrix = np.empty((b, len(self._cut_friction), 6, n_rows))
        self.friction_rows = np.repeat(self._friction_rows[None], b, axis=0)

    def _loop_geometry(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """C (kept rows), C_D^-1 and the unit cut-joint wrenches of state i, from data at its q (Jacobians, frames).

        Returns:
            (C, C_D^-1).
        """
        full, rotation_rows = self.loops.jacobians(self.data)
        jac = full[self.loops.kept]
        block = jac[:, self.dependent]
        try:
            solve = np.linalg.inv(block)
        except np.linalg.LinAlgError:
            solve = np.full_like(block, np.inf)
        if not np.abs(solve).max() * np.abs(block).max() < 1e10:  # condition estimate of C_D
            raise SolverError(
                f"t={float(self.times[i]):.6g} s: the loops {', '.join(self.loops.names)} are at a singular "
                "configuration (a cylinder at dead centre): the dependent joints are not determined"
            )
        self.loop_jacobian[i] = jac
        self.loop_solve[i] = solve
        self.loop_wrench_matrix[i] = self._loop_wrench_matrix()
        if self._cut_friction:
            unit = self.loops.unit_wrenches(self.data)
            for c, (k, loop) in enumerate(self._cut_friction):
                self.friction_rows[i, k] = rotation_rows[loop]
                self.cut_reaction_matrix[i, c] = self._cut_reaction_matrix(loop, unit[loop])
        return jac, solve

    def _cut_reaction_matrix(self, loop: int, unit: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
        """Cut-joint wrench on B in the cut frame's axes per unit multiplier of the kept rows, shape (6, kept)."""
        loops = self.loops
        axes = self.data.oMf[loops.loops[loop].frame_a].rotation
        full = np.zeros((6, loops.n_rows))
        rows = slice(int(loops.offsets[loop]), int(loops.offsets[loop + 1]))
        force, moment, _ = unit
        full[:3, rows] = (force @ axes).T
        full[3:, rows] = (moment @ axes).T
        return full[:, loops.kept]

    def _rnea(
        self, accelerations: np.ndarray, rows: Any = None, joints: list[int] | None = None,
        wrench: np.ndarray | None = None,
    ) -> np.ndarray:
        """rnea(q, v, a, fext) for the states in rows; with joints, their reactions data.f are returned instead.

        Args:
            accelerations: a per state, shape (b, nv).
            rows: States of the batch (default: all).
            joints: Joints whose reactions to return.
            wrench: External wrenches (len(rows), nW, 6) (default: the element wrenches of the states).

        Returns:
            Generalized forces (len(rows), nv), or reactions (len(rows), len(joints), 6) [f, m].
        """
        model, data, fext = self.model, self.data, self.fext
        index = range(len(self.q)) if rows is None else rows
        n = len(index)
        out = np.empty((n, model.nv)) if joints is None else np.empty((n, len(joints), 6))
        for k, i in enumerate(index):
            self._set_fext(self.wrench[i] if wrench is None else wrench[k])
            tau = pin.rnea(model, data, self.q[i], self.v[i], accelerations[i], fext)
            if joints is None:
                out[k] = tau
            else:
                for m, j in enumerate(joints):
                    out[k, m] = data.f[j].vector
        return out

    def evaluate(self, t: float, x: np.ndarray) -> np.ndarray:
        """One evaluation of the equations of motion: x' = f(t, x).

        Args:
            t: Time [s].
            x: State, shape (layout.size,).

        Returns:
            A new array x', shape (layout.size,).
        """
        self._evaluate(np.array([float(t)]), np.asarray(x, dtype=float)[None, :])
        return self.xdot[0].copy()

    __call__ = evaluate

    def evaluate_batch(self, times: np.ndarray, states: np.ndarray) -> np.ndarray:
        """The derivatives x' for a batch of states (Jacobian columns, output samples).

        Pinocchio runs per state, numpy over the batch.

        Args:
            times: Times [s], shape (b,).
            states: States, shape (b, layout.size).

        Returns:
            A new array x', shape (b, layout.size).
        """
        self._evaluate(np.asarray(times, dtype=float), np.asarray(states, dtype=float))
        return self.xdot.copy()

    def _evaluate(self, times: np.ndarray, states: np.ndarray) -> None:
        model, layout, friction, drives = self.model, self.layout, self.friction, self.drives
        b = len(times)
        self.stats.evaluations += b
        self.times = times
        self._configurations(times, states)
        self._kinematics(with_mass=True)
        self.wrench = self._element_wrenches()
        q, v = self.q, self.v
        tau = np.zeros((b, model.nv))
        drives.joint_torques(times, q, v)
        tau[:, drives.flexible_v] += drives.flexible_torque
        tau[:, drives.force_v] += drives.force_torque
        self.joint_tau = tau
        bias = self._rnea(self.a)  # M a_known + h - J^T f_ext (a_known: prescribed and loop terms)
        self.bias, self.a_known = bias, self.a
        transfer = self.transfer
        transfer_t = transfer.transpose(0, 2, 1)
        mass_inv = np.linalg.inv(transfer_t @ self.mass @ transfer)
        rhs = np.einsum("bji,bj->bi", transfer, tau - bias)
        self.rhs_free = rhs
        self.friction_tau = np.zeros((b, model.nv))
        if friction.n:
            z = states[:, layout.z]
            zdot = friction.bristle(np.einsum("bkn,bn->bk", self.friction_rows, v), z)
            a_free = self._solve_friction_loop(states, z, rhs, mass_inv)
        else:
            a_free = np.einsum("bij,bj->bi", mass_inv, rhs)
        if not np.all(np.isfinite(a_free)):
            raise SolverError(f"t={float(times[0]):.6g} s: the accelerations are not finite (the state diverged)")
        self.a = self._accelerations(a_free)
        self._loop_reactions()

        xdot = np.zeros((b, layout.size))
        xdot[:, layout.dq] = v[:, self.free]
        for idx, pos in self._lie_blocks:  # v = Jexp6(dq) d(dq)/dt, solved as is (exact for rotations below 2 pi)
            for i in range(b):
                xdot[i, pos : pos + 6] = np.linalg.solve(pin.Jexp6(self.dq[i, idx : idx + 6]), v[i, idx : idx + 6])
        xdot[:, layout.v] = a_free
        if friction.n:
            xdot[:, layout.z] = zdot
        xdot[:, layout.dissipated] = self._dissipation()
        xdot[:, layout.drive_work] = drives.power(v, self.drive_load)
        if len(self.lines):
            xdot[:, layout.drive_work] += self.lines.winch_power()
        xdot[:, layout.dependent] = v[:, self.dependent]
        self.xdot = xdot

    def _residual(self, a: np.ndarray, rows: Any, tau: np.ndarray) -> np.ndarray:
        """rnea(q, v, a, fext) - tau = M (a - a_known) + b - tau, without an rnea (b: the bias of this evaluation)."""
        mass, known, bias = self.mass[rows], self.a_known[rows], self.bias[rows]
        return np.einsum("bij,bj->bi", mass, a - known) + bias - tau

    def _accelerations(self, a_free: np.ndarray) -> np.ndarray:
        """All accelerations: a = a_known + T a_F."""
        return self.a + np.einsum("bij,bj->bi", self.transfer, a_free)

    def _multipliers(self, residual: np.ndarray, rows: Any = None) -> np.ndarray:
        """Cut-joint reactions lambda = C_D^-T r_D from the residual r = rnea - tau of the dependent rows."""
        solve = self.loop_solve if rows is None else self.loop_solve[rows]
        return np.einsum("bji,bj->bi", solve, residual[:, self.dependent])

    def _loop_wrench_matrix(self) -> np.ndarray:
        """Joint-frame wrenches per unit multiplier of each kept closure row, (nW, 6, rows), for the data's state.

        The cut-joint wrench is linear in lambda: a force (and moment) on B at r_B, the opposite on A at r_A, and
        for planar rows the moment (n_k x d) lambda_k of the normals that turn with A. In the joint frame of a side:
        f = R^T F, m = R^T M + p x f.
        """
        data, loops = self.data, self.loops
        out = np.zeros((len(self._wrench_joints), 6, loops.n_rows))
        for k, (loop, (force, moment, extra)) in enumerate(zip(loops.loops, loops.unit_wrenches(data), strict=True)):
            rows = slice(int(loops.offsets[k]), int(loops.offsets[k + 1]))
            for joint, local, sign, torque in (
                (loop.joint_b, loop.local_b, 1.0, moment),
                (loop.joint_a, loop.local_a, -1.0, extra - moment),
            ):
                if joint == 0:
                    continue
                rotation = data.oMi[joint].rotation
                f_local = sign * (force @ rotation)  # rows of R^T F
                slot = self._wrench_slot[joint]
                out[slot, :3, rows] += f_local.T
                out[slot, 3:, rows] += (torque @ rotation + cross_rows(local, f_local)).T
        return out[:, :, loops.kept]

    def _loop_wrench(self, multipliers: np.ndarray, rows: Any = None) -> np.ndarray:
        """Element wrenches plus the cut-joint wrenches of the multipliers, (len(rows), nW, 6) in joint frames."""
        index = slice(None) if rows is None else rows
        return self.wrench[index] + np.einsum("bwcr,br->bwc", self.loop_wrench_matrix[index], multipliers)

    def _loop_reactions(self) -> None:
        """Drive loads, and with loops the cut-joint reactions and the wrenches that include them."""
        residual = self._residual(self.a, slice(None), self.joint_tau + self.friction_tau)
        if len(self.loops):
            self.multipliers = self._multipliers(residual)
            self.total_wrench = self._loop_wrench(self.multipliers)
            residual -= np.einsum("bri,br->bi", self.loop_jacobian, self.multipliers)
        else:
            self.total_wrench = self.wrench
        self.drive_load = residual[:, self.prescribed]

    def _solve_friction_loop(
        self, states: np.ndarray, z: np.ndarray, rhs: np.ndarray, mass_inv: np.ndarray
    ) -> np.ndarray:
        """Accelerations of the free coordinates with friction: the fixed point a -> reactions -> N -> friction -> a.

        Only the friction of joints that move with the free coordinates changes the accelerations (a prescribed
        joint's friction is taken by its drive), and the friction torque is affine in the normal force:
        tau_k = -r_k (c_k N_k + sigma2 v_c,k) with c = sigma0 z + sigma1 dz/dt. So the accelerations are affine in
        the normal forces N_f of those joints, a = a_0 + D N_f, and so are all reactions (cut-joint reactions
        included), R = R_0 + B N_f: 1 + n_f reaction evaluations give the whole loop exactly. The fixed point
        N_f = Psi(R_0 + B N_f) (Psi: the normal-force split) is then iterated on these small arrays from the
        frictionless start N_f = 0 (deterministic: f(t, x) stays pure) until max |N_k+1 - N_k| <= tol (max |N_k| +
        1 N), with Newton's method for the states where plain iteration does not contract. A state of a batch that
        has converged is not iterated further. With friction_loop = "lagged", N is the state's.
        """
        friction, layout = self.friction, self.layout
        sel = self._friction_sel
        coefficient = friction.sigma0 * z + friction.damping_coefficient() * friction.bristle_rate
        base_tau = -friction.radius * friction.sigma2 * friction.contact_velocity  # friction torque at N = 0
        # (b, n_f, nF): g^T T of the moving friction elements (their generalized force on the free coordinates)
        rows_t = np.einsum("bkn,bnf->bkf", self.friction_rows[:, sel], self.transfer)
        a_base = np.einsum("bij,bj->bi", mass_inv, rhs + np.einsum("bkj,bk->bj", rows_t, base_tau[:, sel]))
        unit = -friction.radius[sel] * coefficient[:, sel]  # torque per unit normal force
        direction = np.einsum("bij,bkj->bik", mass_inv, rows_t) * unit[:, None, :]
        if layout.lagged and not self._iterate_always:
            normal = states[:, layout.normal].copy()
        else:
            normal = self._fixed_point(a_base, direction, base_tau, unit)
        self.normal_force = normal
        self.friction_torque = friction.torques(z, normal)
        self.friction_tau = np.einsum("bkn,bk->bn", self.friction_rows, self.friction_torque)
        return a_base + np.einsum("bik,bk->bi", direction, normal[:, sel])

    def _fixed_point(
        self, a_base: np.ndarray, direction: np.ndarray, base_tau: np.ndarray, unit: np.ndarray
    ) -> np.ndarray:
        """Solve N = Psi(R_0 + B N_f) for the normal forces of all friction joints, shape (b, nf)."""
        friction, stats, sel = self.friction, self.stats, self._friction_sel
        b, n_f = len(a_base), direction.shape[2]
        rows = np.arange(b)
        moving = self.friction_rows[:, sel]  # (b, n_f, nv)
        tau = np.einsum("bkn,bk->bn", self.friction_rows, base_tau)
        reaction_base = self._normal_reactions(a_base, rows, tau)
        slopes = np.empty((b, n_f, friction.n, 6))
        for k in range(n_f):
            trial = tau + moving[:, k] * unit[:, k, None]
            slopes[:, k] = self._normal_reactions(a_base + direction[:, :, k], rows, trial) - reaction_base
        q_friction = self.q[:, self.friction_q]

        def split(normal_free: np.ndarray, index: np.ndarray) -> np.ndarray:
            reactions = reaction_base[index] + np.einsum("bk,bkjc->bjc", normal_free, slopes[index])
            return friction.normal_forces(reactions, q_friction[index])

        normal = split(np.zeros((b, n_f)), rows)
        frictionless = normal.copy()
        active = np.ones(b, dtype=bool)  # still iterating by fixed point
        stalled = np.zeros(b, dtype=bool)  # handed over to Newton
        residual = np.zeros(b)
        iteration = 0
        while active.any() and iteration < self.friction_max_iter:
            iteration += 1
            index = np.flatnonzero(active)
            updated = split(normal[index][:, sel], index)
            change = np.max(np.abs(updated - normal[index]), axis=1) / (np.max(np.abs(normal[index]), axis=1) + 1.0)
            growing = change > 0.5 * residual[index]  # not contracting: this state goes to Newton
            normal[index] = updated
            residual[index] = change
            stats.friction_iterations += len(index)
            converged = change <= self.friction_tol
            handover = ~converged & growing & (iteration >= 4)
            stalled[index[handover]] = True
            active[index[converged | handover]] = False
        stalled |= active  # the iteration limit
        if stalled.any():
            self._newton(normal, split, np.flatnonzero(stalled), residual)
            failed = residual > self.friction_tol
            # No fixed point (a trial state of an implicit solver far off the bristles' physical range): a
            # deterministic, finite answer, the normal forces of the frictionless accelerations.
            normal[failed] = frictionless[failed]
            stats.friction_unconverged += int(np.sum(failed))
        stats.friction_max_iterations = max(stats.friction_max_iterations, iteration)
        stats.friction_max_residual = max(stats.friction_max_residual, float(residual.max()))
        return normal

    def _newton(self, normal: np.ndarray, split: Any, index: np.ndarray, residual: np.ndarray) -> None:
        """Newton's method on G(N_f) = N_f - Psi_f(N_f), per state, for the states where fixed-point iteration stalls.

        A state leaves the iteration when it has converged, or when its step is singular or not finite.
        """
        sel = self._friction_sel
        n_f = int(sel.sum())
        x = normal[index][:, sel].copy()
        going = np.ones(len(index), dtype=bool)
        for _ in range(self.friction_max_iter):
            rows = np.flatnonzero(going)
            if not len(rows):
                break
            at, xs = index[rows], x[rows]
            g = xs - split(xs, at)[:, sel]
            h = 1e-6 * (np.abs(xs) + 1.0)
            jac = np.empty((len(rows), n_f, n_f))
            for k in range(n_f):
                xk = xs.copy()
                xk[:, k] += h[:, k]
                jac[:, :, k] = (xk - split(xk, at)[:, sel] - g) / h[:, k : k + 1]
            for r, row in enumerate(rows):
                try:
                    step = np.linalg.solve(jac[r], g[r])
                except np.linalg.LinAlgError:
                    going[row] = False
                    continue
                candidate = np.maximum(xs[r] - step, 0.0)
                if not np.all(np.isfinite(candidate)):
                    going[row] = False
                    continue
                x[row] = candidate
            rows = rows[going[rows]]
            if not len(rows):
                break
            self.stats.friction_iterations += len(rows)
            updated = split(x[rows], index[rows])
            change = np.max(np.abs(updated[:, sel] - x[rows]), axis=1) / (np.max(np.abs(updated), axis=1) + 1.0)
            normal[index[rows]] = updated
            residual[index[rows]] = change
            going[rows[change <= self.friction_tol]] = False

    def _normal_reactions(self, a_free: np.ndarray, rows: np.ndarray, friction_tau: np.ndarray) -> np.ndarray:
        """Reactions of the friction joints at the free accelerations a_free, shape (rows, nf, 6).

        With loops the cut-joint reactions of that trial (from rnea - tau, tau with the trial's friction torques)
        are part of the external wrenches.
        """
        a = self._accelerations(a_free)
        return self._friction_reactions(a, rows, self.joint_tau[rows] + friction_tau[rows])

    def _friction_reactions(self, a: np.ndarray, rows: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Reaction wrenches of every friction element at accelerations a and joint forces tau, (rows, nf, 6).

        Joints: data.f after rnea with the element and cut-joint wrenches; cut joints: their reaction lambda, in the
        cut frame's axes.
        """
        friction = self.friction
        out = np.zeros((len(rows), friction.n, 6))
        wrench = None
        if len(self.loops):
            multipliers = self._multipliers(self._residual(a, rows, tau), rows)
            wrench = self._loop_wrench(multipliers, rows)
            for c, (k, _) in enumerate(self._cut_friction):
                out[:, k] = np.einsum("bcr,br->bc", self.cut_reaction_matrix[rows, c], multipliers)
        if len(self._joint_friction):
            out[:, self._joint_friction] = self._rnea(a, rows, self._friction_joints, wrench)
        return out

    def _dissipation(self) -> np.ndarray:
        """Power taken out by dampers and friction at the current evaluation [W], shape (b,)."""
        power = self.drives.dissipation()
        if len(self.supports):
            power = power + self.supports.dissipation(self._point_velocity[:, self._support_rows.rows])
        if len(self.lines):
            power = power + self.lines.dissipation()
        if self.friction.n:
            power = power + self.friction.power()
        return power

    # ----------------------------------------------------------------------------------------------- helpers
    def inverse_dynamics(
        self, times: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray, z: np.ndarray
    ) -> np.ndarray:
        """Drive loads of the prescribed drives from a known motion (inverse dynamics).

        With a known, the reactions follow from one rnea with the element forces, the normal forces from the
        reactions, the friction from (N, z, v), and the drive load is the joint's rnea torque minus its friction
        (minus, with loops, the cut-joint reactions C_P^T lambda): a cross-check of the forward dynamics, which
        solves for a.

        Args:
            times: Times [s], shape (b,) (flexible and force drives).
            q: Configurations, shape (b, nq).
            v: Velocities, shape (b, nv).
            a: Accelerations, shape (b, nv).
            z: Bristle states, shape (b, nf).

        Returns:
            Loads of the prescribed drives, in Drives.prescribed order [N] or [N m], shape (b, nP).
        """
        model, data, points, loops, friction = self.model, self.data, self.points, self.loops, self.friction
        b = len(times)
        self.times = np.asarray(times, dtype=float)
        self.q, self.v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        points.prepare(b)
        if len(loops):
            self._allocate_loop_geometry(b)
        for i in range(b):
            if len(loops):
                pin.computeJointJacobians(model, data, self.q[i])
                pin.updateFramePlacements(model, data)
                self._loop_geometry(i)
            pin.forwardKinematics(model, data, self.q[i], self.v[i])
            points.gather(i, data)
        self.wrench = self._element_wrenches()
        self.drives.joint_torques(self.times, self.q, self.v)
        joint_tau = np.zeros((b, model.nv))
        joint_tau[:, self.drives.flexible_v] += self.drives.flexible_torque
        joint_tau[:, self.drives.force_v] += self.drives.force_torque
        a = np.asarray(a, dtype=float)
        # the residual rnea(a) - tau of this known motion (M (a - a_known) vanishes: a is the known one)
        self.bias, self.a_known, self.mass = self._rnea(a), a, np.zeros((b, model.nv, model.nv))
        base = self.bias - joint_tau
        friction_tau = np.zeros((b, model.nv))
        if not len(loops):
            self.friction_rows = np.repeat(self._friction_rows[None], b, axis=0)
        if friction.n:
            friction.bristle(np.einsum("bkn,bn->bk", self.friction_rows, self.v), z)
        normal = np.zeros((b, friction.n))
        # With loops, the cut-joint reactions depend on the friction of the dependent joints and the normal forces
        # on the cut-joint reactions: a short fixed point, with the accelerations known.
        for _ in range(self.friction_max_iter if friction.n else 0):
            reactions = self._friction_reactions(a, np.arange(b), joint_tau + friction_tau)
            updated = friction.normal_forces(reactions, self.q[:, self.friction_q])
            change = np.max(np.abs(updated - normal)) / (np.max(np.abs(updated)) + 1.0)
            normal = updated
            friction_tau = np.einsum("bkn,bk->bn", self.friction_rows, friction.torques(z, normal))
            if change <= self.friction_tol:
                break
        loads = base - friction_tau
        if len(loops):
            loads -= np.einsum("bri,br->bi", self.loop_jacobian, self._multipliers(loads))
        return loads[:, self.prescribed]

    def lagged_normal_forces(self, t: float, x: np.ndarray) -> np.ndarray:
        """Converged normal forces at (t, x): the once-per-accepted-step update of the lagged loop [N], shape (nf,)."""
        if not self.friction.n:
            return np.zeros(0)
        self._iterate_always = True
        try:
            self.evaluate(t, x)
        finally:
            self._iterate_always = False
        return np.asarray(self.normal_force[0]).copy()

    def bristle_linear_part(self, t: float, x: np.ndarray) -> tuple[slice, np.ndarray]:
        """The stiff diagonal part of the bristle equations: dz/dt = v_c - lambda z, returns (z slice, -lambda).

        lambda = sigma0 |v_c| / g(v_c) [1/s] (up to 6e7 1/s for the sliding telescope); integrators treat it
        exponentially or implicitly.
        """
        friction = self.friction
        if len(self.loops):  # dependent joints' and cut joints' rates need the closed loop: one evaluation
            self.evaluate(t, x)
            return self.layout.z, -friction.relaxation_rate(friction.contact_velocity[0])
        qdot = np.empty(friction.n)
        for k, idx in enumerate(friction.idx_v):
            col = self._free_pos.get(int(idx))
            qdot[k] = x[self.layout.v.start + col] if col is not None else 0.0
        prescribed = ~self._friction_sel
        if prescribed.any():
            motion = self.drives.prescribed_motion(np.array([float(t)]))[1, 0]
            position = {int(i): k for k, i in enumerate(self.prescribed)}
            qdot[prescribed] = [motion[position[int(i)]] for i in friction.idx_v[prescribed]]
        return self.layout.z, -friction.relaxation_rate(friction.radius * qdot)

    def jacobian(self, t: float, x: np.ndarray) -> np.ndarray:
        """df/dx for the implicit integrators, by forward differences evaluated as one batch.

        The columns of the energy bookkeeping states are zero (nothing depends on them) and are skipped; so are
        the lagged normal forces (constant between steps).

        Args:
            t: Time [s].
            x: State.

        Returns:
            The Jacobian, shape (n, n).
        """
        n = x.size
        columns = self.layout.z.stop
        steps = 1e-7 * np.maximum(np.abs(x[:columns]), self._fd_scale[:columns])
        states = np.repeat(x[None, :], columns + 1, axis=0)
        states[np.arange(1, columns + 1), np.arange(columns)] += steps
        f = self.evaluate_batch(np.full(columns + 1, float(t)), states)
        jac = np.zeros((n, n))
        jac[:, :columns] = ((f[1:] - f[0]) / steps[:, None]).T
        return jac

    def static_residuals(self, dq_free: np.ndarray) -> np.ndarray:
        """Generalized force balance M_FF a_F at rest at t = 0 (zero at a static equilibrium) [N] or [N m].

        Args:
            dq_free: Configuration increments of the free coordinates, shape (b, nF) for b trial points.

        Returns:
            tau_F - b_F at v = 0, z = 0 (friction carries nothing), shape (b, nF).
        """
        dq_free = np.atleast_2d(dq_free)
        states = np.zeros((len(dq_free), self.layout.size))
        states[:, self.layout.dq] = dq_free
        self._evaluate(np.zeros(len(dq_free)), states)
        return self.rhs_free.copy()

    @property
    def weight_scale(self) -> float:
        """Total weight of the model [N] (a scale for force residuals)."""
        return float(sum(i.mass for i in self.model.inertias) * np.linalg.norm(self.model.gravity.linear))

    def _energies(self, states: np.ndarray, kinetic: np.ndarray, potential: np.ndarray) -> dict[str, np.ndarray]:
        """Energies of the last evaluation [J], each shape (b,)."""
        elastic = self.drives.elastic_energy()
        if len(self.supports):
            elastic = elastic + self.supports.elastic_energy()
        if len(self.lines):
            elastic = elastic + self.lines.elastic_energy()
        bristle = np.zeros(len(states))
        if self.friction.n:
            bristle = self.friction.bristle_energy(states[:, self.layout.z], self.normal_force)
        return {
            "kinetic": kinetic,
            "potential": potential,
            "elastic": elastic + bristle,
            "dissipated": states[:, self.layout.dissipated] - bristle,
            "drive_work": states[:, self.layout.drive_work].copy(),
        }

    def sample(self, t: float, x: np.ndarray) -> dict[str, np.ndarray]:
        """Every output quantity at (t, x), by results dataset name (one sample).

        Returns:
            Dataset name -> value of this sample.
        """
        return {name: value[0] for name, value in self.sample_batch(np.array([float(t)]), x[None, :]).items()}

    def sample_batch(self, times: np.ndarray, states: np.ndarray) -> dict[str, np.ndarray]:
        """Every output quantity for a batch of states, by results dataset name (ARCHITECTURE.md).

        Args:
            times: Times [s], shape (b,).
            states: States, shape (b, layout.size).

        Returns:
            Dataset name -> array whose first axis is the batch.
        """
        self._evaluate(np.asarray(times, dtype=float), np.asarray(states, dtype=float))
        model, data, b = self.model, self.data, len(times)
        q, v, a = self.q, self.v, self.a
        joints = list(self.crane.joints.values())
        reactions = self._rnea(a, range(b), [ref.index for ref in joints], self.total_wrench)
        outputs = self.output_set
        outputs.prepare(b)
        kinetic, potential, load_kinetic = np.empty(b), np.empty(b), np.zeros(b)
        load_joints = [self.crane.joints[name].index for name in self._load_joint_names]
        for i in range(b):
            pin.forwardKinematics(model, data, q[i], v[i], a[i])  # data.a without gravity
            outputs.gather(i, data, acceleration=True)
            kinetic[i] = pin.computeKineticEnergy(model, data)
            potential[i] = pin.computePotentialEnergy(model, data)
            for j in load_joints:
                load_kinetic[i] += 0.5 * model.inertias[j].vtiv(data.v[j])
        out: dict[str, np.ndarray] = {"q": q.copy(), "v": v.copy(), "a": a.copy()}
        for k, ref in enumerate(joints):
            out[f"joints/{ref.name}/reaction"] = reactions[:, k]
            if ref.kind in ("revolute", "prismatic"):
                out[f"joints/{ref.name}/position"] = q[:, ref.idx_q].copy()
                out[f"joints/{ref.name}/velocity"] = v[:, ref.idx_v].copy()
                out[f"joints/{ref.name}/acceleration"] = a[:, ref.idx_v].copy()
        for k, name in enumerate(self.friction.names):
            out[f"joints/{name}/normal_force"] = self.normal_force[:, k].copy()
            out[f"joints/{name}/friction"] = self.friction_torque[:, k].copy()
        if self.friction.n:
            out["lugre/z"] = states[:, self.layout.z].copy()
        drives = self.drives
        for k, drive in enumerate(drives.prescribed):
            out[f"drives/{drive.joint}/load"] = self.drive_load[:, k].copy()
        for k, drive in enumerate(drives.flexible):
            out[f"drives/{drive.joint}/load"] = drives.flexible_torque[:, k].copy()
        for k, drive in enumerate(drives.force):
            out[f"drives/{drive.joint}/load"] = drives.force_torque[:, k].copy()
        for k, name in enumerate(self.supports.names):
            out[f"supports/{name}/force"] = self.supports.force[:, k].copy()
        for k, name in enumerate(self.lines.names):
            kind = "ropes" if self.lines.tension_only[k] else "springs"
            out[f"{kind}/{name}/tension"] = self.lines.tension[:, k].copy()
            out[f"{kind}/{name}/length"] = self.lines.length[:, k].copy()
            if kind == "ropes":  # angles of the rope (upper end to lower end) to the vertical, in world x-z and y-z
                u = self.lines.direction[:, k]
                out[f"ropes/{name}/sway"] = np.stack([np.arctan2(u[:, 0], -u[:, 2]), np.arctan2(u[:, 1], -u[:, 2])], 1)
        if self.load is not None:
            out["energy/load_kinetic"] = load_kinetic
        position, velocity, acceleration = outputs.positions(), outputs.velocities(), outputs.accelerations()
        n_points = len(self.output_points)
        link_rotation = np.einsum("bkij,kjl->bkil", outputs.rotation[:, outputs._slot[:n_points]], self._point_axes)
        for k, name in enumerate(self.output_points):
            out[f"points/{name}/position"] = position[:, k]
            out[f"points/{name}/velocity"] = velocity[:, k]
            out[f"points/{name}/acceleration"] = acceleration[:, k]
            # in the axes of the point's link (the operator's seat turns with the column)
            out[f"points/{name}/acceleration_local"] = np.einsum("bji,bj->bi", link_rotation[:, k], acceleration[:, k])
        for k, name in enumerate(self.output_bodies):
            out[f"bodies/{name}/com_position"] = position[:, n_points + k]
            out[f"bodies/{name}/com_velocity"] = velocity[:, n_points + k]
            out[f"bodies/{name}/com_acceleration"] = acceleration[:, n_points + k]
        for key, value in self._energies(states, kinetic, potential).items():
            out[f"energy/{key}"] = value
        if len(self.loops):
            out.update(self._loop_outputs())
        return out

    def _loop_outputs(self) -> dict[str, np.ndarray]:
        """Cut-joint outputs: loops/<name>/force and loops/<name>/residual.

        force: the wrench [f, m] of the cut joint on link_b, in the axes of the cut frame on link_a; residual:
        |r_B - r_A| [m].
        """
        model, data, loops = self.model, self.data, self.loops
        b = len(self.q)
        force = np.zeros((b, len(loops), 6))
        gap = np.zeros((b, len(loops)))
        for i in range(b):
            pin.forwardKinematics(model, data, self.q[i])
            pin.updateFramePlacements(model, data)
            gap[i] = loops.position_error(data)
            wrenches = loops.wrenches(data, self.multipliers[i])
            for k, (loop, (f, m)) in enumerate(zip(loops.loops, wrenches, strict=True)):
                axes = data.oMf[loop.frame_a].rotation
                force[i, k, :3] = axes.T @ f
                force[i, k, 3:] = axes.T @ m
        out = {}
        for k, name in enumerate(loops.names):
            out[f"loops/{name}/force"] = force[:, k]
            out[f"loops/{name}/residual"] = gap[:, k]
        return out

    def dataset_attrs(self) -> Mapping[str, Mapping[str, Any]]:
        """Per-dataset attributes of the results (column names)."""
        attrs: dict[str, dict[str, Any]] = {
            "q": {"joint_names": list(self.crane.joints)},
            "v": {"joint_names": list(self.crane.joints)},
            "a": {"joint_names": list(self.crane.joints)},
        }
        if self.friction.n:
            attrs["lugre/z"] = {"joint_names": list(self.friction.names)}
        return attrs
