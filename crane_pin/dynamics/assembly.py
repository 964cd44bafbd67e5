"""Assembly: a crane model and a scenario turned into indexed arrays, once.

Names -> indices, payload, rigging, loop closure at the start, coordinate partitioning, the force elements built
from their specs.

Everything here is computed when a System is built and never changes afterwards; an evaluation only reads it.

Coordinates: v is split into the prescribed drives P (eliminated: known functions of time), the loops' dependent
coordinates D (solved from the closures) and the free coordinates F (integrated):

    v = T v_F + v_known,  T = [I; -C_D^-1 C_F; 0]   (T is a selection without loops)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import NotSupportedError, ScenarioError
from ..model import CraneModel
from ..profiles import Profile
from ..rigging import attach_load
from ..scenario import Scenario
from ..validation import joint_limits
from .cuts import Loops, solve_closure
from .data_views import DataViews
from .elements import Drive, Drives, FrictionJoint, JointFriction, LineForces, ReeledLength, Supports
from .points import PointSet
from .state import StateLayout

__all__ = ["Assembly", "ASSEMBLY_TOL"]

ASSEMBLY_TOL = 1e-9  # [m] or [rad]: every direction a cut joint constrains, after the assembly
# The bristles of a URDF Coulomb friction (d_A = 2 m, so that r = 1 and v_c = dq/dt): stiff in stick (N sigma0),
# damped like Canudas de Wit's example (sigma1 = sqrt(sigma0)), the Stribeck velocity small (mu_s = mu_k anyway).
COULOMB_LUGRE = {"sigma0": 1e4, "sigma1": 100.0, "v_s": 1e-3}


@dataclass(frozen=True)
class PointRows:
    """Rows of one kind of element in the system's point set."""

    start: int
    stop: int

    @property
    def rows(self) -> slice:
        """The rows as a slice."""
        return slice(self.start, self.stop)


def _inertia_from_link(mass: float, com: Any, rpy: Any, inertia6: Any) -> pin.Inertia:
    """Spatial inertia of a URDF <inertial> in the link frame (inertia about the CoM, in the inertial axes)."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in inertia6)
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    rotation = pin.rpy.rpyToMatrix(np.asarray(rpy, dtype=float))
    return pin.Inertia(float(mass), np.asarray(com, dtype=float), rotation @ inertia @ rotation.T)


class Assembly:
    """The indexed system of a crane in a scenario, built once.

    Attributes:
        crane: The model (with the scenario's load bodies).
        scenario: The scenario.
        load: What the load added (None without a load).
        model: The pinocchio model: gravity, payload, the cut frames.
        q_ref: Reference configuration: the start values, loops closed, the load hung, shape (nq,).
        loops: The cut joints.
        drives: The drives.
        free, prescribed, dependent: Indices in v of F, P and D.
        prescribed_q: Indices in q of the prescribed joints.
        friction: The friction element.
        supports, lines: The point force elements; ``points`` holds their points (supports first).
        layout: The state layout.
    """

    def __init__(self, crane: CraneModel, scenario: Scenario) -> None:
        """Build everything that does not change during a run.

        Args:
            crane: The loaded model.
            scenario: What to run.

        Raises:
            ScenarioError: If the scenario names a joint, link or point the model does not have, or the loops cannot
                close.
            NotSupportedError: If the model uses an element whose physics is not available yet.
        """
        crane, self.load = attach_load(crane, scenario)
        self.crane, self.scenario = crane, scenario
        self.source = str(scenario.path or scenario.name)
        model = pin.Model(crane.pin_model)
        model.gravity = pin.Motion(np.asarray(scenario.gravity, dtype=float), np.zeros(3))
        if scenario.payload is not None:
            self._apply_payload(model)
        links = {name: (ref.joint, ref.placement) for name, ref in crane.links.items()}
        self.loops = Loops(model, Loops.add_frames(model, links, crane.tags.loops))
        self.model = model
        data = model.createData()
        views = DataViews(model, data)
        for name in scenario.initial.v:
            self.joint_1dof(name, f"[initial.v] {name}", ("initial", "v", name))

        # Reference configuration: neutral, with the scenario's start values of 1-DOF joints; loops closed.
        self.q_ref = pin.neutral(model)
        for table, values in (("q", scenario.initial.q), ("guess", scenario.initial.guess)):
            for name, value in values.items():
                ref = self.joint_1dof(name, f"[initial.{table}] {name}", ("initial", table, name))
                self.q_ref[ref.idx_q] = float(value)
        if len(self.loops):
            self._assemble(data, views)
        if self.load is not None:
            with np.errstate(all="ignore"):  # an absurd gravity, mass or rope stiffness: the check below says so
                self._hang_load(data)
            if not np.all(np.isfinite(self.q_ref)):
                raise ScenarioError(
                    f"{self.source}: [load]: the load's rest position is not finite (gravity "
                    f"{[float(g) for g in model.gravity.linear]} m/s^2, rope {self.load.rope.name!r} with EA "
                    f"{self.load.rope.ea:.6g} N)"
                )

        self.drives = self._build_drives()
        prescribed = {int(i) for i in self.drives.prescribed_v}
        moving = np.array([i for i in range(model.nv) if i not in prescribed], dtype=int)
        self.dependent = self._partition(data, views, moving) if len(self.loops) else np.zeros(0, dtype=int)
        dependent = set(self.dependent.tolist())
        self.free = np.array([i for i in moving if i not in dependent], dtype=int)
        self.prescribed = self.drives.prescribed_v
        self.prescribed_q = self.drives.prescribed_q
        self.n_free = len(self.free)
        self.free_position = {int(i): k for k, i in enumerate(self.free)}
        # free-flyer joints (the floating base, a rigid load): v = Jexp6(dq) d(dq)/dt on their 6 coordinates
        self.lie_blocks = [
            (ref.idx_v, self.free_position[ref.idx_v]) for ref in crane.joints.values() if ref.kind == "free"
        ]
        self._check_configuration_space()
        self.selection = np.zeros((model.nv, self.n_free))
        self.selection[self.free, np.arange(self.n_free)] = 1.0

        self.friction = self._build_friction()
        self._index_friction(prescribed)
        self.lagged = scenario.solver.friction_loop == "lagged"
        self.friction_tol = float(scenario.solver.friction_tol)
        self.friction_max_iter = int(scenario.solver.friction_max_iter)
        self.load_joint_names = [] if self.load is None else [
            name for name in (self.load.load_joint, self.load.hook_joint) if name is not None
        ]
        self._build_point_elements(data)
        self._build_outputs()
        self.layout = StateLayout(
            self.n_free, self.friction.n, self.lagged and self.friction.n > 0, len(self.dependent),
            2 * self.supports.n_pads,
        )

        # Joints that take element or loop wrenches (fext is set for these only).
        loop_joints = {j for cut in self.loops.loops for j in (cut.joint_a, cut.joint_b)}
        self.wrench_joints = np.array(sorted(({int(j) for j in self.points.unique} | loop_joints) - {0}), dtype=int)
        self.wrench_slot = {int(j): k for k, j in enumerate(self.wrench_joints)}
        slots = np.array([self.wrench_slot.get(int(j), -1) for j in self.points.unique], dtype=int)
        self.point_on_body = slots >= 0  # forces on the world's points are not applied
        self.point_slots = slots[self.point_on_body]
        self.fd_scale = np.ones(self.layout.size)  # typical state magnitudes, for finite-difference steps
        if self.friction.n:
            self.fd_scale[self.layout.z] = self.friction.mu_k.clip(min=1e-3) / self.friction.sigma0
        self.fd_scale[self.layout.slip] = 1e-4  # [m]
        self.weight = float(sum(i.mass for i in model.inertias) * np.linalg.norm(model.gravity.linear))
        self.joint_damping = np.array(crane.pin_model.damping, dtype=float)  # URDF <dynamics damping> [N (m) s/(rad|m)]
        self.damped = np.flatnonzero(self.joint_damping > 0.0)
        self._index_limits()

    def _index_limits(self) -> None:
        """The position limits of the joints that move by themselves.

        Free and dependent joints; prescribed ones are checked against their profiles before the run.
        """
        moving = set(self.free.tolist()) | set(self.dependent.tolist())
        names, index, lower, upper = [], [], [], []
        for ref in self.crane.joints.values():
            limits = joint_limits(self.crane, ref.name) if ref.kind in ("revolute", "prismatic") else None
            if limits is not None and ref.idx_v in moving:
                names.append(ref.name)
                index.append(ref.idx_q)
                lower.append(limits[0])
                upper.append(limits[1])
        self.limited_names = tuple(names)
        self.limited_q = np.array(index, dtype=int)
        self.lower = np.array(lower, dtype=float)
        self.upper = np.array(upper, dtype=float)

    # ------------------------------------------------------------------------------------------------ names
    def joint_1dof(self, name: str, element: str, key: tuple[str, ...]) -> Any:
        """The JointRef of a revolute or prismatic joint named by the scenario.

        Args:
            name: The joint's name.
            element: Where the scenario names it, for messages (``[drives.j4]``).
            key: That key's path (``("drives", "j4")``): a ``--set`` that gave it is named instead of the file.

        Raises:
            ScenarioError: For an unknown joint or one of another type.
        """
        ref = self.crane.joints.get(name)
        where = f"{self.scenario.source_of(*key)}: {element}"
        if ref is None:
            known = ", ".join(n for n, r in self.crane.joints.items() if r.kind in ("revolute", "prismatic"))
            raise ScenarioError(f"{where}: unknown joint {name!r} (joints: {known})")
        if ref.kind not in ("revolute", "prismatic"):
            raise ScenarioError(f"{where}: joint {name!r} is not a revolute or prismatic joint")
        return ref

    def _check_configuration_space(self) -> None:
        for ref in self.crane.joints.values():
            if ref.kind == "other" and ref.nq != ref.nv:
                raise NotSupportedError(
                    f"{self.crane.source}: joint {ref.name!r}: only revolute, prismatic and a floating base are "
                    "supported as joint types"
                )

    # ------------------------------------------------------------------------------------------------ model
    def _apply_payload(self, model: pin.Model) -> None:
        """Replace the inertia of the payload link (seed 001's gripped trunk) in the joint that carries it."""
        payload = self.scenario.payload
        assert payload is not None
        link_info = self.crane.description.links.get(payload.link)
        link_ref = self.crane.links.get(payload.link)
        if link_info is None or link_ref is None:
            known = ", ".join(self.crane.description.links)
            raise ScenarioError(f"{self.source}: [payload] link={payload.link!r}: unknown link (links: {known})")
        old = link_ref.placement.act(_inertia_from_link(link_info.mass, link_info.com, link_info.com_rpy,
                                                        link_info.inertia))
        new = link_ref.placement.act(_inertia_from_link(payload.mass, payload.com, (0.0, 0.0, 0.0), payload.inertia))
        j = link_ref.joint
        params = model.inertias[j].toDynamicParameters() - old.toDynamicParameters() + new.toDynamicParameters()
        model.inertias[j] = pin.Inertia.FromDynamicParameters(params)

    def _assemble(self, data: pin.Data, views: DataViews) -> None:
        """Close the loops at the start: solve Phi(q) = 0 for the loop joints the scenario gives no start value.

        Then every direction each cut constrains (a planar cut: also the out-of-plane distance and the axis
        alignment, which its rows leave out) must be closed to ASSEMBLY_TOL.

        Raises:
            ScenarioError: If the loops cannot close, or close only outside the joint limits.
        """
        model, loops = self.model, self.loops
        pin.computeJointJacobians(model, data, self.q_ref)
        pin.updateFramePlacements(model, data)
        jacobian = loops.jacobians(data, loops.geometries(views))[0]
        given = {self.crane.joints[name].idx_v for name in self.scenario.initial.q}
        unknown = np.array(
            [ref.idx_v for ref in self.crane.joints.values()
             if ref.kind in ("revolute", "prismatic") and ref.idx_v not in given
             and np.any(np.abs(jacobian[:, ref.idx_v]) > 0.0)],
            dtype=int,
        )
        dq = np.zeros(model.nv)
        rows = np.arange(loops.n_rows)
        q, residual, iterations = solve_closure(
            model, data, views, loops, self.q_ref, dq, unknown, rows=rows, max_iter=50
        )
        errors = loops.assembly_errors(views)
        worst = int(np.argmax([e for e, _ in errors])) if errors else 0
        if not residual <= ASSEMBLY_TOL or (errors and not errors[worst][0] <= ASSEMBLY_TOL):
            spec = loops.loops[worst].spec
            gap = float(np.linalg.norm(loops.geometries(views).d[worst]))
            value, direction = errors[worst]
            raise ScenarioError(
                f"{self.source}: <crane:loop name={spec.name!r}> ({spec.type} cut): cannot close at the start "
                f"configuration: {direction} {value:.3g} (gap {gap:.3g} m) after {iterations} Newton iterations"
            )
        for ref in self.crane.joints.values():
            info = self.crane.description.joints.get(ref.name)
            if ref.idx_v in set(unknown.tolist()) and info is not None and info.lower is not None:
                value = float(q[ref.idx_q])
                if not (info.lower - 1e-9 <= value <= info.upper + 1e-9):  # type: ignore[operator]
                    raise ScenarioError(
                        f"{self.source}: <crane:loop>: closes only with joint {ref.name!r} at {value:.6g}, outside its "
                        f"limits [{info.lower:g}, {info.upper:g}]"
                    )
        self.q_ref = np.asarray(q).copy()

    def _partition(self, data: pin.Data, views: DataViews, moving: np.ndarray) -> np.ndarray:
        """Coordinate partitioning: the independent rows of the closures and the coordinates they fix."""
        model, loops = self.model, self.loops
        pin.computeJointJacobians(model, data, self.q_ref)
        pin.updateFramePlacements(model, data)
        jacobian = loops.jacobians(data, loops.geometries(views))[0]
        loops.select_rows(jacobian, moving)
        one_dof = {ref.idx_v for ref in self.crane.joints.values() if ref.kind in ("revolute", "prismatic")}
        candidates = np.array([i for i in moving if i in one_dof and np.any(jacobian[:, i] != 0.0)], dtype=int)
        return loops.dependent_columns(jacobian, candidates)

    def _hang_load(self, data: pin.Data) -> None:
        """Place the load (and hook) below the rope's upper end at the reference configuration.

        Rope and slings are stretched by their static share of the weight (W L0 / EA; a sling at angle alpha to the
        vertical carries W / (4 cos alpha)), so that the static equilibrium starts where they are taut; the
        orientation of a rigid load is the world's.
        """
        load, spec = self.load, self.scenario.load
        assert load is not None and spec is not None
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
            sling = load.slings[0]  # the drop from the corners (hang - corner_z cancels for a tall box)
            cos_alpha = sling.drop / sling.length
            sling_stretch = spec.mass * g / (4.0 * cos_alpha) / sling.stiffness
            end_body = end_body + (load.hang + sling_stretch / cos_alpha) * down
        body = joints[load.load_joint]
        self.q_ref[body.idx_q : body.idx_q + 3] = end_body

    # ------------------------------------------------------------------------------------------------ elements
    def _build_drives(self) -> Drives:
        drives = []
        for name, spec in self.scenario.drives.items():
            ref = self.joint_1dof(name, f"[drives.{name}]", ("drives", name))
            start = 0.0 if spec.kind == "force" else float(self.q_ref[ref.idx_q])
            drives.append(
                Drive(name, spec.kind, ref.idx_q, ref.idx_v, spec.profile(start), float(spec.stiffness or 0.0),
                      float(spec.damping or 0.0))
            )
        return Drives(drives)

    def _build_friction(self) -> JointFriction:
        """LuGre friction of the <crane:friction> tags of the scenario's set, then the URDF's Coulomb friction.

        A joint's URDF ``<dynamics friction="F_c">`` becomes a LuGre element whose normal force is the constant
        N = F_c [N m or N] with mu_k = mu_s = 1 (COULOMB_LUGRE's bristles), unless a <crane:friction> tag gives
        that joint its load-dependent friction, which takes precedence. friction_set = "none" switches both off.
        """
        name = self.scenario.friction_set
        tags = self.crane.tags.frictions
        if name == "none":
            return JointFriction(())
        if not tags and not np.any(self.crane.pin_model.friction > 0.0):
            raise ScenarioError(f"{self.source}: friction_set={name!r}: the model has no <crane:friction> tags")
        joints = self._coulomb_friction({spec.joint for spec in tags})
        for spec in tags:
            if name not in spec.coefficients:
                known = ", ".join(["none", *spec.coefficients])
                raise ScenarioError(f"{self.source}: friction_set={name!r}: unknown friction set (sets: {known})")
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

    def _coulomb_friction(self, tagged: set[str]) -> list[FrictionJoint]:
        """LuGre elements for the URDF Coulomb friction of the 1-DOF joints without a <crane:friction> tag."""
        friction = self.crane.pin_model.friction
        out = []
        for ref in self.crane.joints.values():
            if ref.kind not in ("revolute", "prismatic") or ref.name in tagged or not friction[ref.idx_v] > 0.0:
                continue
            lugre = COULOMB_LUGRE
            out.append(FrictionJoint(
                joint=ref.name, joint_index=ref.index, idx_v=ref.idx_v, revolute=ref.kind == "revolute",
                axis=ref.axis or (1.0, 0.0, 0.0), sigma0=lugre["sigma0"], sigma1=lugre["sigma1"], sigma2=0.0,
                alpha=2.0, v_s=lugre["v_s"], v_d=None, mu_k=1.0, mu_s=1.0, a=1.0, d_a=2.0, d_b=2.0, d_c=0.0,
                radial=False, bending=False, axial=False, torsion=False, preload=float(friction[ref.idx_v]),
            ))
        return out

    def _index_friction(self, prescribed: set[int]) -> None:
        """Where each friction element acts.

        Each acts on a velocity row g (dq_j/dt = g v): a unit row for a joint, the relative rotation e^T (w_B - w_A)
        for a cut joint (state-dependent). The moving ones move the free coordinates: all but prescribed joints (a
        prescribed joint's friction goes to its drive).
        """
        friction = self.friction
        self.cut_friction = [
            (k, self.loops.names.index(n)) for k, n in enumerate(friction.names) if friction.idx_v[k] < 0
        ]
        self.joint_friction = np.array([k for k in range(friction.n) if friction.idx_v[k] >= 0], dtype=int)
        self.friction_rows = np.zeros((friction.n, self.model.nv))
        self.friction_rows[self.joint_friction, friction.idx_v[self.joint_friction]] = 1.0
        self.friction_moving = np.array(
            [int(i) < 0 or int(i) not in prescribed for i in friction.idx_v], dtype=bool
        )
        self.friction_moving_index = np.flatnonzero(self.friction_moving)
        self.friction_q = np.array(
            [self.crane.joints[n].idx_q if friction.idx_v[k] >= 0 else 0 for k, n in enumerate(friction.names)],
            dtype=int,
        )
        self.friction_joints = np.array([int(j) for j in friction.joint_index if j >= 0], dtype=int)

    def _build_point_elements(self, data: pin.Data) -> None:
        """Collect the points of all force elements into one PointSet: supports first, then line elements."""
        crane, tags, source = self.crane, self.crane.tags, self.source
        joints: list[int] = []
        local: list[np.ndarray] = []

        def add(link: str, xyz: Any, element: str) -> None:
            j, p = crane.point_in_joint(link, xyz, element=element)
            joints.append(j)
            local.append(p)

        for s in tags.supports:
            add(s.link, s.xyz, f"<crane:support name={s.name!r}>")
        self.support_rows = PointRows(0, len(joints))
        names, stiffness, damping, rest, tension_only = [], [], [], [], []
        for sp in tags.springs:
            add(sp.link_a, sp.xyz_a, f"<crane:spring name={sp.name!r}>")
            add(sp.link_b, sp.xyz_b, f"<crane:spring name={sp.name!r}>")
            names.append(sp.name)
            stiffness.append(sp.stiffness)
            damping.append(sp.damping)
            rest.append(sp.rest_length)
            tension_only.append(False)
        reeled: dict[int, ReeledLength] = {}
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
                reeled[len(names)] = ReeledLength(Profile(self.scenario.ropes[rope.name], start=rope.length), rope.ea)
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
        self.line_rows = PointRows(self.support_rows.stop, len(joints))
        self.points = PointSet(joints, np.array(local).reshape(-1, 3))

        # Reference positions (q_ref, base at the origin): support anchors and default spring rest lengths.
        pin.forwardKinematics(self.model, data, self.q_ref)
        reference = self.points.world_positions(data)
        rows = self.support_rows.rows
        self.supports = Supports(
            [s.name for s in tags.supports], reference[rows],
            np.array([s.stiffness for s in tags.supports]).reshape(-1, 3),
            np.array([s.damping for s in tags.supports]).reshape(-1, 3),
            np.array([s.unilateral for s in tags.supports], dtype=bool),
            np.array([s.mu for s in tags.supports], dtype=float),
        )
        line_ref = reference[self.line_rows.rows]
        ref_length = np.linalg.norm(line_ref[1::2] - line_ref[0::2], axis=1) if len(names) else np.zeros(0)
        rest_length = np.array([r if r is not None else ref_length[k] for k, r in enumerate(rest)], dtype=float)
        self.lines = LineForces(names, np.array(stiffness), np.array(damping), rest_length, np.array(tension_only),
                                reeled)

    def _build_outputs(self) -> None:
        """Output points (<crane:point>) and the CoG of every body with mass."""
        crane = self.crane
        available = {p.name: p for p in crane.tags.points}
        wanted = list(available) if self.scenario.outputs_points is None else list(self.scenario.outputs_points)
        joints: list[int] = []
        local: list[np.ndarray] = []
        for name in wanted:
            if name not in available:
                known = ", ".join(available) or "none"
                raise ScenarioError(f"{self.source}: [outputs] points: unknown point {name!r} (points: {known})")
            j, p = crane.point_in_joint(available[name].link, available[name].xyz, element=f"point {name!r}")
            joints.append(j)
            local.append(p)
        self.output_points = wanted
        # Rotation of each output point's link frame in its joint frame: accelerations in the link's own axes
        self.point_axes = np.array(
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
