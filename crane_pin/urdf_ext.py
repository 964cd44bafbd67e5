"""Parse and validate a crane URDF and its ``<crane:*>`` extension tags.

Pinocchio reads the plain URDF (links, joints, inertias) and ignores elements in foreign namespaces, the way Drake's
``<drake:*>`` tags are ignored by other URDF readers. What URDF cannot say about a crane (flexible supports, springs,
output points, ropes, loop-closing cut joints, LuGre joint friction) lives in elements of the namespace
``xmlns:crane="https://crane-pin.org/urdf"`` (MODELS.md), which this module parses and checks.

Every check raises :class:`~crane_pin.errors.ModelError` with a one-line message that names the file, the tag, the
attribute and the value, e.g. ``forest.urdf: <crane:support name="s3"> stiffness='2e5 -1 3': must be >= 0``.

Names that are not URDF links but are accepted by some tags:

- ``"world"``: the fixed ground frame, allowed as ``link_b`` of ``<crane:spring>`` and ``<crane:loop>``.
- ``"load"`` and ``"hook"``: bodies that the scenario's ``[load]`` creates (MODELS.md), allowed as ``link_b`` of
  ``<crane:rope>``. Whether the scenario really creates that body is checked when the scenario is read.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from crane_pin.checks import inertia_problem
from crane_pin.errors import ModelError, where

__all__ = [
    "CRANE_NS",
    "WORLD",
    "LOAD_BODIES",
    "FRICTION_OFF",
    "Vec3",
    "LinkInfo",
    "JointInfo",
    "BaseSpec",
    "SupportSpec",
    "SpringSpec",
    "PointSpec",
    "RopeSpec",
    "LoopSpec",
    "DriveLimitSpec",
    "JournalSpec",
    "GuideSpec",
    "NormalSpec",
    "FrictionSpec",
    "CraneTags",
    "UrdfDescription",
    "parse_urdf",
]

CRANE_NS = "https://crane-pin.org/urdf"
"""XML namespace of the crane extension tags."""

WORLD = "world"
"""Name of the ground frame where a tag allows it (springs, loops)."""

LOAD_BODIES = ("load", "hook")
"""Bodies created by the scenario's ``[load]`` that a rope may end on."""

FRICTION_OFF = "none"
"""Reserved friction-set name: the scenario's ``friction_set = "none"`` switches friction off."""

Vec3 = tuple[float, float, float]
Inertia6 = tuple[float, float, float, float, float, float]

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_ROTARY = ("revolute", "continuous")
_ZERO3: Vec3 = (0.0, 0.0, 0.0)


# ---------------------------------------------------------------------------------------------------------------------
# Plain URDF
# ---------------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LinkInfo:
    """Mass properties of one URDF link.

    Attributes:
        name: Link name.
        mass: Mass [kg]; 0 if the link has no ``<inertial>``.
        com: Inertial-frame origin (the centre of mass) in the link frame [m].
        com_rpy: Inertial-frame orientation, roll-pitch-yaw in the link frame [rad].
        inertia: ``(ixx, iyy, izz, ixy, ixz, iyz)`` about the centre of mass in the inertial frame [kg m^2].
    """

    name: str
    mass: float
    com: Vec3
    com_rpy: Vec3
    inertia: Inertia6


@dataclass(frozen=True)
class JointInfo:
    """Kinematics of one URDF joint.

    Attributes:
        name: Joint name.
        type: One of ``revolute, continuous, prismatic, fixed, floating, planar``.
        parent: Parent link name.
        child: Child link name.
        xyz: Joint-frame origin in the parent link frame [m].
        rpy: Joint-frame orientation in the parent link frame, roll-pitch-yaw [rad].
        axis: Unit joint axis in the joint frame [-] (default ``(1, 0, 0)``).
        lower: Lower position limit [rad] or [m], or None without ``<limit>`` (or for continuous joints).
        upper: Upper position limit [rad] or [m], or None.
    """

    name: str
    type: str
    parent: str
    child: str
    xyz: Vec3
    rpy: Vec3
    axis: Vec3
    lower: float | None
    upper: float | None


# ---------------------------------------------------------------------------------------------------------------------
# Extension tags
# ---------------------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BaseSpec:
    """``<crane:base>``: how the root link is attached to the world.

    Attributes:
        link: The URDF root link.
        floating: True for a 6-DOF free-flyer base (on its supports), False for a base fixed to the ground.
    """

    link: str
    floating: bool


SUPPORT_MU = 0.6  # [-] pad or tire on the ground (steel pad on timber mats and rubber on asphalt: 0.5-0.8)


@dataclass(frozen=True)
class SupportSpec:
    """``<crane:support>``: a 3D linear spring-damper along the world axes (PHYSICS.md section 2).

    ``f = -K (r_p - g) - D dr_p/dt`` with ``K = diag(stiffness)``, ``D = diag(damping)``.

    Attributes:
        name: Support name.
        link: Link carrying the support point.
        xyz: Support point in the link frame [m].
        stiffness: ``(kx, ky, kz)`` [N/m], each >= 0.
        damping: ``(cx, cy, cz)`` [N s/m], each >= 0.
        unilateral: True for a tire or pad that transmits no tension (lift-off).
        mu: Friction coefficient of a unilateral pad or tire on the ground [-] >= 0 (the tangential force is
            bounded by mu f_n); default SUPPORT_MU.
    """

    name: str
    link: str
    xyz: Vec3
    stiffness: Vec3
    damping: Vec3
    unilateral: bool
    mu: float = 0.6


@dataclass(frozen=True)
class SpringSpec:
    """``<crane:spring>``: a point-to-point spring-damper between two links (or a link and the world).

    Attributes:
        name: Spring name.
        link_a: First link.
        xyz_a: Attachment point on ``link_a`` in its frame [m].
        link_b: Second link, or ``"world"`` (then ``xyz_b`` is in world coordinates).
        xyz_b: Attachment point on ``link_b`` in its frame [m].
        stiffness: Axial stiffness [N/m] >= 0.
        damping: Axial damping [N s/m] >= 0.
        rest_length: Unstretched length [m] >= 0, or None: the distance in the reference configuration.
    """

    name: str
    link_a: str
    xyz_a: Vec3
    link_b: str
    xyz_b: Vec3
    stiffness: float
    damping: float
    rest_length: float | None


@dataclass(frozen=True)
class PointSpec:
    """``<crane:point>``: an output point whose position, velocity and acceleration are written.

    Attributes:
        name: Point name.
        link: Link carrying the point.
        xyz: Point in the link frame [m].
    """

    name: str
    link: str
    xyz: Vec3


@dataclass(frozen=True)
class RopeSpec:
    """``<crane:rope>``: a rope that pulls only, ``T = max(0, EA/L0 (l - L0) + c dl/dt)`` (PHYSICS.md section 3).

    Attributes:
        name: Rope name.
        link_a: Link at the upper end (a boom tip).
        xyz_a: Upper end on ``link_a`` in its frame [m].
        link_b: Link at the lower end, or ``"load"``/``"hook"``: a body that the scenario creates.
        xyz_b: Lower end on ``link_b`` in its frame [m].
        length: Unstretched length L0 [m] > 0.
        ea: Axial rigidity EA [N] > 0.
        damping: Axial damping c [N s/m] >= 0.
    """

    name: str
    link_a: str
    xyz_a: Vec3
    link_b: str
    xyz_b: Vec3
    length: float
    ea: float
    damping: float


@dataclass(frozen=True)
class LoopSpec:
    """``<crane:loop>``: a cut joint that closes a kinematic loop (PHYSICS.md section 6).

    Attributes:
        name: Loop name.
        type: ``"revolute"`` (3 position + 2 axis equations), ``"spherical"`` (3 position equations) or
            ``"planar"`` (a revolute cut in a planar loop: the 2 independent in-plane position equations).
        link_a: First link (the cylinder rod).
        xyz_a: Cut-joint point on ``link_a`` in its frame [m].
        link_b: Second link, or ``"world"``.
        xyz_b: Cut-joint point on ``link_b`` in its frame [m].
        axis: Unit cut-joint axis in the frame of ``link_a`` [-]; None only for spherical loops without one.
    """

    name: str
    type: str
    link_a: str
    xyz_a: Vec3
    link_b: str
    xyz_b: Vec3
    axis: Vec3 | None


@dataclass(frozen=True)
class DriveLimitSpec:
    """``<crane:drive joint="j2" max_load="2.2e5" min_load="-1.5e5"/>``: the capacity of the drive of one joint.

    What the actuator can deliver (a cylinder's push at full pressure on the piston, its pull on the annulus; a
    slewing gear's torque): the load charts (:mod:`crane_pin.charts`) rate the payload so that every drive load stays
    in ``[min_load, max_load]``.

    Attributes:
        joint: The revolute or prismatic joint the drive moves.
        max_load: The largest load the drive delivers [N or N m], > 0.
        min_load: The most negative load [N or N m], < max_load; default ``-max_load``.
        max_rate: The largest speed of the drive [m/s or rad/s], > 0, or None: a controller's rate command
            (crane_pin/control) is clipped to +-max_rate; None leaves it unlimited.
        max_acceleration: The largest rate of change of that speed [m/s^2 or rad/s^2], > 0, or None: the drive
            ramps its speed towards a new rate command at this acceleration; None steps the speed at the instant.
    """

    joint: str
    max_load: float
    min_load: float
    max_rate: float | None = None
    max_acceleration: float | None = None


@dataclass(frozen=True)
class JournalSpec:
    """``<crane:journal>``: two journal bearings and a thrust collar of a revolute joint (seed 001 Table 1).

    Attributes:
        a: Span between the bearings A and B [m] > 0.
        a_A: Width of bearing A [m] > 0.
        a_B: Width of bearing B [m] > 0.
        d_A: Journal diameter at A [m] > 0.
        d_B: Journal diameter at B [m] > 0.
        d_C: Thrust-collar diameter [m] >= 0.
    """

    a: float
    a_A: float
    a_B: float
    d_A: float
    d_B: float
    d_C: float


@dataclass(frozen=True)
class GuideSpec:
    """``<crane:guide>``: the sliding guide of a prismatic joint.

    The guide length (the overlap of telescope and jib) may change with the joint coordinate q:
    ``l(q) = length + length_rate q``; it is checked to be > 0 over the joint's limits. The guide's two contacts
    sit at c(q) -/+ l(q)/2 along the axis from the joint origin (the child frame), c(q) = offset + offset_rate q:
    for a telescope whose frame origin is its rear end, the overlap's centre is c = l/2 (offset = length/2,
    offset_rate = length_rate/2).

    Attributes:
        length: Guide length at q = 0 [m] > 0.
        length_rate: dl/dq [m/m] (e.g. -1 for an overlap 2.6 - z4).
        width: Guide width for the torsion term [m] > 0, or None (no torsion term).
        offset: Position of the guide centre along the axis from the joint origin at q = 0 [m].
        offset_rate: dc/dq [m/m].
    """

    length: float
    length_rate: float
    width: float | None
    offset: float = 0.0
    offset_rate: float = 0.0

    def length_at(self, q: float) -> float:
        """Guide length ``l(q) = length + length_rate q`` [m] at joint coordinate q [m]."""
        return self.length + self.length_rate * q


@dataclass(frozen=True)
class NormalSpec:
    """``<crane:normal>``: which reaction terms make up the friction normal force (PHYSICS.md section 4).

    Attributes:
        radial: Include the radial (transverse) force.
        bending: Include the bending moment.
        axial: Include the axial force (thrust collar of a revolute joint).
        torsion: Include the torsion moment (prismatic joints with a guide width).
        preload: Constant normal force added, e.g. a seal [N] >= 0.
    """

    radial: bool = True
    bending: bool = True
    axial: bool = True
    torsion: bool = False
    preload: float = 0.0


@dataclass(frozen=True)
class FrictionSpec:
    """``<crane:friction>``: LuGre friction in one joint (seed 001 eqs. 2.3-2.4, PHYSICS.md section 4).

    ``g(v) = mu_k + (mu_s - mu_k) exp(-|v/v_s|^alpha)``, ``dz/dt = v - sigma0 |v| z / g(v)``,
    ``F = N (sigma0 z + sigma1 dz/dt) + sigma2 v``; optionally ``sigma1(v) = sigma1 exp(-(v/v_d)^2)``.

    Attributes:
        joint: The revolute or prismatic URDF joint.
        model: Friction model; only ``"lugre"``.
        sigma0: Bristle stiffness [1/m] > 0 (normalized by the normal force).
        sigma1: Bristle damping [s/m] >= 0.
        sigma2: Viscous coefficient [N s/m] >= 0.
        alpha: Stribeck exponent [-] > 0.
        v_s: Stribeck velocity [m/s] > 0.
        v_d: Velocity of the sigma1 decay [m/s] > 0, or None for a constant sigma1.
        coefficients: Friction-set name -> ``(mu_k, mu_s)`` [-], 0 <= mu_k <= mu_s.
        journal: Bearing geometry; set for revolute joints, None for prismatic ones.
        guide: Guide geometry; set for prismatic joints, None for revolute ones.
        normal: Composition of the normal force.
    """

    joint: str
    model: str
    sigma0: float
    sigma1: float
    sigma2: float
    alpha: float
    v_s: float
    v_d: float | None
    coefficients: Mapping[str, tuple[float, float]]
    journal: JournalSpec | None
    guide: GuideSpec | None
    normal: NormalSpec


@dataclass(frozen=True)
class CraneTags:
    """All ``<crane:*>`` elements of one URDF, each kind in document order."""

    base: BaseSpec | None
    supports: tuple[SupportSpec, ...]
    springs: tuple[SpringSpec, ...]
    points: tuple[PointSpec, ...]
    ropes: tuple[RopeSpec, ...]
    loops: tuple[LoopSpec, ...]
    frictions: tuple[FrictionSpec, ...]
    drives: tuple[DriveLimitSpec, ...] = ()

    @property
    def friction_sets(self) -> tuple[str, ...]:
        """Names of the friction sets (the same in every friction tag), in document order of the first tag."""
        return tuple(self.frictions[0].coefficients) if self.frictions else ()


@dataclass(frozen=True)
class UrdfDescription:
    """A validated crane URDF: links, joints, the root link and the extension tags.

    Attributes:
        links: Link name -> mass properties, in document order.
        joints: Joint name -> kinematics, in document order.
        root_link: The one link that is no joint's child.
        tags: The parsed ``<crane:*>`` elements.
    """

    links: Mapping[str, LinkInfo]
    joints: Mapping[str, JointInfo]
    root_link: str
    tags: CraneTags

    @property
    def total_mass(self) -> float:
        """Sum of all link masses [kg]."""
        return math.fsum(link.mass for link in self.links.values())


# ---------------------------------------------------------------------------------------------------------------------
# Attribute reading
# ---------------------------------------------------------------------------------------------------------------------


class _Tag:
    """One XML element being read: checks its attributes and formats errors that name it.

    Args:
        source: File label for messages.
        element: The XML element.
        label: How messages name the element, e.g. ``<crane:support name="s1">``.
        required: Attributes that must be present.
        optional: Attributes that may be present; any other attribute is an error (None: do not check).
    """

    def __init__(
        self,
        source: str,
        element: ET.Element,
        label: str,
        required: Iterable[str] = (),
        optional: Iterable[str] | None = (),
    ) -> None:
        self.source = source
        self.element = element
        self.label = label
        required = tuple(required)
        if optional is not None:
            allowed = set(required) | set(optional)
            for attr, value in element.attrib.items():
                if attr not in allowed:
                    known = ", ".join(sorted(allowed)) or "none"
                    raise self.error(_local(attr), value, f"unknown attribute (allowed: {known})")
        for attr in required:
            if attr not in element.attrib:
                raise ModelError(f"{where(source, label)}: missing required attribute '{attr}'")

    def error(self, attr: str | None, value: object, message: str) -> ModelError:
        """Build the one-line error for ``attr='value'`` of this element."""
        return ModelError(f"{where(self.source, self.label, attr, value)}: {message}")

    def has(self, attr: str) -> bool:
        return attr in self.element.attrib

    def text(self, attr: str, default: str | None = None) -> str:
        value = self.element.get(attr, default)
        if value is None:
            raise ModelError(f"{where(self.source, self.label)}: missing required attribute '{attr}'")
        return value

    def choice(self, attr: str, options: tuple[str, ...], default: str | None = None) -> str:
        value = self.text(attr, default)
        if value not in options:
            raise self.error(attr, value, f"must be one of {', '.join(options)}")
        return value

    def flag(self, attr: str, default: bool) -> bool:
        value = self.element.get(attr)
        if value is None:
            return default
        if value.strip() in ("true", "1"):
            return True
        if value.strip() in ("false", "0"):
            return False
        raise self.error(attr, value, "must be true or false")

    def numbers(self, attr: str, count: int, default: tuple[float, ...] | None = None) -> tuple[float, ...]:
        raw = self.element.get(attr)
        if raw is None:
            if default is None:
                raise ModelError(f"{where(self.source, self.label)}: missing required attribute '{attr}'")
            return default
        words = raw.split()
        if len(words) != count:
            raise self.error(attr, raw, f"must be {count} number{'s' if count > 1 else ''}, got {len(words)}")
        try:
            # float() also accepts '1_000'; URDF numbers do not
            values = tuple(float(w) for w in words if "_" not in w)
        except ValueError:
            values = ()
        if len(values) != count:
            raise self.error(attr, raw, "not a number")
        if not all(math.isfinite(v) for v in values):
            raise self.error(attr, raw, "must be finite")
        return values

    def number(
        self, attr: str, default: float | None = None, *, minimum: float | None = None, strict: bool = False
    ) -> float:
        value = self.numbers(attr, 1, None if default is None else (default,))[0]
        if attr in self.element.attrib:
            self._check_sign(attr, (value,), minimum, strict)
        return value

    def optional_number(self, attr: str, *, minimum: float | None = None, strict: bool = False) -> float | None:
        return self.number(attr, minimum=minimum, strict=strict) if self.has(attr) else None

    def vec3(
        self, attr: str, default: Vec3 | None = None, *, minimum: float | None = None, strict: bool = False
    ) -> Vec3:
        x, y, z = self.numbers(attr, 3, default)
        self._check_sign(attr, (x, y, z), minimum, strict)
        return (x, y, z)

    def unit_vec3(self, attr: str, default: Vec3 | None = None) -> Vec3:
        x, y, z = self.vec3(attr, default)
        norm = math.sqrt(x * x + y * y + z * z)
        if norm < 1e-12:
            raise self.error(attr, self.element.get(attr), "zero-length axis")
        return (x / norm, y / norm, z / norm)

    def _check_sign(self, attr: str, values: tuple[float, ...], minimum: float | None, strict: bool) -> None:
        if minimum is None:
            return
        bad = [v <= minimum if strict else v < minimum for v in values]
        if any(bad):
            raise self.error(attr, self.element.get(attr), f"must be {'>' if strict else '>='} {minimum:g}")


def _local(tag: str) -> str:
    """``{ns}name`` -> ``crane:name`` for the crane namespace, ``ns:name`` style otherwise."""
    if tag.startswith("{" + CRANE_NS + "}"):
        return "crane:" + tag[len(CRANE_NS) + 2 :]
    return tag


def _crane(name: str) -> str:
    return "{" + CRANE_NS + "}" + name


def _label(kind: str, element: ET.Element, key: str | None) -> str:
    """``<kind key="value">`` if the element has ``key``, else ``<kind>``."""
    if key is not None and key in element.attrib:
        return f'<{kind} {key}="{element.attrib[key]}">'
    return f"<{kind}>"


# ---------------------------------------------------------------------------------------------------------------------
# Plain URDF parsing
# ---------------------------------------------------------------------------------------------------------------------


def _parse_origin(source: str, parent_label: str, element: ET.Element) -> tuple[Vec3, Vec3]:
    origin = element.find("origin")
    if origin is None:
        return _ZERO3, _ZERO3
    tag = _Tag(source, origin, parent_label + "<origin>", optional=None)
    return tag.vec3("xyz", _ZERO3), tag.vec3("rpy", _ZERO3)


def _parse_link(source: str, element: ET.Element) -> LinkInfo:
    label = _label("link", element, "name")
    name = _Tag(source, element, label, required=("name",), optional=None).text("name")
    inertial = element.find("inertial")
    if inertial is None:
        return LinkInfo(name, 0.0, _ZERO3, _ZERO3, (0.0,) * 6)
    label += "<inertial>"
    com, com_rpy = _parse_origin(source, label, inertial)
    mass_el = inertial.find("mass")
    mass = 0.0
    if mass_el is not None:
        mass = _Tag(source, mass_el, label + "<mass>", required=("value",), optional=None).number("value", minimum=0.0)
    inertia: Inertia6 = (0.0,) * 6
    inertia_el = inertial.find("inertia")
    if inertia_el is not None:
        keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
        tag = _Tag(source, inertia_el, label + "<inertia>", required=keys, optional=None)
        ixx, iyy, izz, ixy, ixz, iyz = (tag.number(k) for k in keys)
        inertia = (ixx, iyy, izz, ixy, ixz, iyz)
        problem = None if not any(inertia) else inertia_problem(inertia)  # all zero: a point mass (or massless)
        if problem is not None:
            shown = " ".join(f"{k}={v:g}" for k, v in zip(keys, inertia, strict=True))
            raise ModelError(f"{where(source, label + '<inertia>')} {shown}: {problem}")
    return LinkInfo(name, mass, com, com_rpy, inertia)


def _parse_joint(source: str, element: ET.Element, links: Mapping[str, LinkInfo]) -> JointInfo:
    label = _label("joint", element, "name")
    tag = _Tag(source, element, label, required=("name", "type"), optional=None)
    name = tag.text("name")
    kind = tag.choice("type", JOINT_TYPES)
    ends: list[str] = []
    for end in ("parent", "child"):
        end_el = element.find(end)
        if end_el is None:
            raise ModelError(f"{where(source, label)}: missing <{end}>")
        link = _Tag(source, end_el, f"{label}<{end}>", required=("link",), optional=None).text("link")
        if link not in links:
            raise ModelError(f"{where(source, f'{label}<{end}>', 'link', link)}: no such link")
        ends.append(link)
    xyz, rpy = _parse_origin(source, label, element)
    axis: Vec3 = (1.0, 0.0, 0.0)
    axis_el = element.find("axis")
    if axis_el is not None:
        axis = _Tag(source, axis_el, label + "<axis>", optional=None).unit_vec3("xyz", (1.0, 0.0, 0.0))
    lower = upper = None
    limit_el = element.find("limit")
    if limit_el is not None and kind in ("revolute", "prismatic"):
        limit = _Tag(source, limit_el, label + "<limit>", optional=None)
        # URDF defaults: lower = upper = 0 when <limit> omits them
        lower, upper = limit.number("lower", 0.0), limit.number("upper", 0.0)
        for attr in ("effort", "velocity"):
            if limit.has(attr):
                limit.number(attr)
        if lower > upper:
            raise limit.error("upper", limit_el.get("upper"), f"must be >= lower={lower:g}")
    return JointInfo(name, kind, ends[0], ends[1], xyz, rpy, axis, lower, upper)


def _unique(source: str, label: str, kind: str, name: str, seen: set[str]) -> None:
    if name in seen:
        raise ModelError(f"{where(source, label)}: duplicate {kind} name")
    seen.add(name)


def _find_root(source: str, links: Mapping[str, LinkInfo], joints: Mapping[str, JointInfo]) -> str:
    children: dict[str, str] = {}
    for joint in joints.values():
        if joint.child in children:
            raise ModelError(
                f"{where(source, _label_named('joint', joint.name))}: link '{joint.child}' is already the child of "
                f"joint '{children[joint.child]}'"
            )
        children[joint.child] = joint.name
    roots = [name for name in links if name not in children]
    if not roots:
        raise ModelError(f"{source}: no root link (every link is a joint's child: the joints form a cycle)")
    if len(roots) > 1:
        raise ModelError(f"{source}: more than one root link: {', '.join(map(repr, roots))} (links that are no joint's "
                         "child)")
    reached = {roots[0]}
    frontier = [roots[0]]
    while frontier:
        parent = frontier.pop()
        for joint in joints.values():
            if joint.parent == parent and joint.child not in reached:
                reached.add(joint.child)
                frontier.append(joint.child)
    for name in links:
        if name not in reached:
            raise ModelError(f"{where(source, _label_named('link', name))}: not connected to the root link "
                             f"'{roots[0]}' (the joints form a cycle)")
    return roots[0]


def _label_named(kind: str, name: str, key: str = "name") -> str:
    return f'<{kind} {key}="{name}">'


# ---------------------------------------------------------------------------------------------------------------------
# Extension tag parsing
# ---------------------------------------------------------------------------------------------------------------------


class _Context:
    """What the extension-tag readers need to know about the plain URDF."""

    def __init__(self, source: str, links: Mapping[str, LinkInfo], joints: Mapping[str, JointInfo], root: str):
        self.source = source
        self.links = links
        self.joints = joints
        self.root = root
        self.loops: dict[str, str] = {}  # <crane:loop> name -> type, for friction in cut joints

    def link(self, tag: _Tag, attr: str, extra: tuple[str, ...] = ()) -> str:
        """Read a link name that must be a URDF link or one of ``extra``."""
        name = tag.text(attr)
        if name not in self.links and name not in extra:
            also = f" (or {', '.join(map(repr, extra))})" if extra else ""
            raise tag.error(attr, name, f"no such link in the URDF{also}")
        return name


def _parse_base(ctx: _Context, el: ET.Element) -> BaseSpec:
    tag = _Tag(ctx.source, el, "<crane:base>", required=("link", "type"))
    link = ctx.link(tag, "link")
    if link != ctx.root:
        raise tag.error("link", link, f"must be the URDF root link '{ctx.root}'")
    return BaseSpec(link, tag.choice("type", ("floating", "fixed")) == "floating")


def _parse_support(ctx: _Context, el: ET.Element) -> SupportSpec:
    tag = _Tag(ctx.source, el, _label("crane:support", el, "name"), ("name", "link", "xyz", "stiffness"),
               ("damping", "unilateral", "mu"))
    return SupportSpec(
        name=tag.text("name"),
        link=ctx.link(tag, "link"),
        xyz=tag.vec3("xyz"),
        stiffness=tag.vec3("stiffness", minimum=0.0),
        damping=tag.vec3("damping", _ZERO3, minimum=0.0),
        unilateral=tag.flag("unilateral", False),
        mu=tag.number("mu", SUPPORT_MU, minimum=0.0),
    )


def _parse_spring(ctx: _Context, el: ET.Element) -> SpringSpec:
    tag = _Tag(ctx.source, el, _label("crane:spring", el, "name"),
               ("name", "link_a", "xyz_a", "link_b", "xyz_b", "stiffness"), ("damping", "rest_length"))
    return SpringSpec(
        name=tag.text("name"),
        link_a=ctx.link(tag, "link_a"),
        xyz_a=tag.vec3("xyz_a"),
        link_b=ctx.link(tag, "link_b", (WORLD,)),
        xyz_b=tag.vec3("xyz_b"),
        stiffness=tag.number("stiffness", minimum=0.0),
        damping=tag.number("damping", 0.0, minimum=0.0),
        rest_length=tag.optional_number("rest_length", minimum=0.0),
    )


def _parse_point(ctx: _Context, el: ET.Element) -> PointSpec:
    tag = _Tag(ctx.source, el, _label("crane:point", el, "name"), ("name", "link", "xyz"))
    return PointSpec(tag.text("name"), ctx.link(tag, "link"), tag.vec3("xyz"))


def _parse_rope(ctx: _Context, el: ET.Element) -> RopeSpec:
    tag = _Tag(ctx.source, el, _label("crane:rope", el, "name"),
               ("name", "link_a", "xyz_a", "link_b", "xyz_b", "length", "ea"), ("damping",))
    return RopeSpec(
        name=tag.text("name"),
        link_a=ctx.link(tag, "link_a"),
        xyz_a=tag.vec3("xyz_a"),
        link_b=ctx.link(tag, "link_b", LOAD_BODIES),
        xyz_b=tag.vec3("xyz_b"),
        length=tag.number("length", minimum=0.0, strict=True),
        ea=tag.number("ea", minimum=0.0, strict=True),
        damping=tag.number("damping", 0.0, minimum=0.0),
    )


def _parse_loop(ctx: _Context, el: ET.Element) -> LoopSpec:
    tag = _Tag(ctx.source, el, _label("crane:loop", el, "name"),
               ("name", "type", "link_a", "xyz_a", "link_b", "xyz_b"), ("axis",))
    kind = tag.choice("type", ("revolute", "spherical", "planar"))
    link_a = ctx.link(tag, "link_a")
    link_b = ctx.link(tag, "link_b", (WORLD,))
    if link_b == link_a:
        raise tag.error("link_b", link_b, "must differ from link_a")
    if kind != "spherical" and not tag.has("axis"):
        raise ModelError(f"{where(ctx.source, tag.label)}: missing required attribute 'axis' (type {kind})")
    axis = tag.unit_vec3("axis") if tag.has("axis") else None
    return LoopSpec(tag.text("name"), kind, link_a, tag.vec3("xyz_a"), link_b, tag.vec3("xyz_b"), axis)


def _parse_drive(ctx: _Context, el: ET.Element) -> DriveLimitSpec:
    tag = _Tag(ctx.source, el, _label("crane:drive", el, "joint"), ("joint", "max_load"),
               ("min_load", "max_rate", "max_acceleration"))
    joint = ctx.joints.get(tag.text("joint"))
    if joint is None:
        raise tag.error("joint", tag.text("joint"), "no such joint in the URDF")
    if joint.type not in ("revolute", "continuous", "prismatic"):
        raise tag.error("joint", joint.name, f"is a {joint.type} joint: a drive needs a revolute or prismatic joint")
    max_load = tag.number("max_load", minimum=0.0, strict=True)
    min_load = tag.number("min_load", -max_load)
    if not min_load < max_load:
        raise tag.error("min_load", tag.text("min_load"), f"must be < max_load={max_load:g}")
    max_rate = tag.optional_number("max_rate", minimum=0.0, strict=True)
    max_acceleration = tag.optional_number("max_acceleration", minimum=0.0, strict=True)
    return DriveLimitSpec(joint.name, max_load, min_load, max_rate, max_acceleration)


_JOURNAL_KEYS = ("a", "a_A", "a_B", "d_A", "d_B", "d_C")


def _parse_friction(ctx: _Context, el: ET.Element) -> FrictionSpec:
    label = _label("crane:friction", el, "joint")
    tag = _Tag(ctx.source, el, label, ("joint", "sigma0", "sigma1", "sigma2", "alpha", "v_s"), ("model", "v_d"))
    joint_name = tag.text("joint")
    joint = ctx.joints.get(joint_name)
    loop_type = ctx.loops.get(joint_name)
    if joint is None and loop_type is None:
        raise tag.error("joint", joint_name, "no such joint (or <crane:loop> cut joint) in the URDF")
    if joint is None:  # a cut joint: a hinge (revolute or planar cut) with a journal
        if loop_type == "spherical":
            raise tag.error("joint", joint_name, "is a spherical cut joint; friction needs a revolute or planar cut")
    elif joint.type not in (*_ROTARY, "prismatic"):
        raise tag.error("joint", joint_name, f"is a {joint.type} joint; friction needs a revolute or prismatic joint")
    rotary = joint is None or joint.type in _ROTARY
    coefficients: dict[str, tuple[float, float]] = {}
    parts: dict[str, ET.Element] = {}
    for child in el:
        kind = _local(child.tag)
        if kind == "crane:coefficients":
            sub = _Tag(ctx.source, child, label + _label(kind, child, "set"), ("set", "mu_k", "mu_s"))
            name = sub.text("set")
            if name == FRICTION_OFF:
                raise sub.error("set", name, f"'{FRICTION_OFF}' is reserved (it switches friction off)")
            if name in coefficients:
                raise sub.error("set", name, "duplicate friction set")
            mu_k = sub.number("mu_k", minimum=0.0)
            mu_s = sub.number("mu_s", minimum=0.0)
            if mu_s < mu_k:
                raise sub.error("mu_s", child.get("mu_s"), f"must be >= mu_k={child.get('mu_k')}")
            coefficients[name] = (mu_k, mu_s)
        elif kind in ("crane:journal", "crane:guide", "crane:normal"):
            if kind in parts:
                raise ModelError(f"{where(ctx.source, label + '<' + kind + '>')}: more than one")
            parts[kind] = child
        else:
            raise ModelError(f"{where(ctx.source, label + '<' + kind + '>')}: unknown element in <crane:friction> "
                             "(allowed: crane:coefficients, crane:journal, crane:guide, crane:normal)")
    if not coefficients:
        raise ModelError(f"{where(ctx.source, label)}: needs at least one <crane:coefficients>")

    journal = guide = None
    journal_el, guide_el = parts.get("crane:journal"), parts.get("crane:guide")
    if rotary and journal_el is None:
        raise ModelError(f"{where(ctx.source, label)}: revolute joint '{joint_name}' needs a <crane:journal>")
    if not rotary and guide_el is None:
        raise ModelError(f"{where(ctx.source, label)}: prismatic joint '{joint_name}' needs a <crane:guide>")
    if rotary and guide_el is not None:
        raise ModelError(f"{where(ctx.source, label + '<crane:guide>')}: not allowed on revolute joint '{joint_name}'")
    if not rotary and journal_el is not None:
        raise ModelError(
            f"{where(ctx.source, label + '<crane:journal>')}: not allowed on prismatic joint '{joint_name}'"
        )
    if journal_el is not None:
        sub = _Tag(ctx.source, journal_el, label + "<crane:journal>", _JOURNAL_KEYS)
        journal = JournalSpec(*(sub.number(k, minimum=0.0, strict=(k != "d_C")) for k in _JOURNAL_KEYS))
    if guide_el is not None:
        assert joint is not None  # a guide on a cut joint was refused above (cut joints are hinges)
        guide = _parse_guide(_Tag(ctx.source, guide_el, label + "<crane:guide>", ("length",),
                                   ("length_rate", "width", "offset", "offset_rate")),
                             joint)
    normal = NormalSpec()
    normal_el = parts.get("crane:normal")
    if normal_el is not None:
        sub = _Tag(ctx.source, normal_el, label + "<crane:normal>", (),
                   ("radial", "bending", "axial", "torsion", "preload"))
        normal = NormalSpec(
            radial=sub.flag("radial", True),
            bending=sub.flag("bending", True),
            axial=sub.flag("axial", True),
            torsion=sub.flag("torsion", False),
            preload=sub.number("preload", 0.0, minimum=0.0),
        )
        if normal.torsion and rotary:
            raise sub.error("torsion", normal_el.get("torsion"), "only for prismatic joints (a revolute joint's "
                            "moment about its axis is what it transmits, not a contact load)")
        if normal.torsion and guide is not None and guide.width is None:
            raise sub.error("torsion", normal_el.get("torsion"), "needs a <crane:guide> width")
    return FrictionSpec(
        joint=joint_name,
        model=tag.choice("model", ("lugre",), "lugre"),
        sigma0=tag.number("sigma0", minimum=0.0, strict=True),
        sigma1=tag.number("sigma1", minimum=0.0),
        sigma2=tag.number("sigma2", minimum=0.0),
        alpha=tag.number("alpha", minimum=0.0, strict=True),
        v_s=tag.number("v_s", minimum=0.0, strict=True),
        v_d=tag.optional_number("v_d", minimum=0.0, strict=True),
        coefficients=MappingProxyType(coefficients),
        journal=journal,
        guide=guide,
        normal=normal,
    )


def _parse_guide(tag: _Tag, joint: JointInfo) -> GuideSpec:
    guide = GuideSpec(
        length=tag.number("length", minimum=0.0, strict=True),
        length_rate=tag.number("length_rate", 0.0),
        width=tag.optional_number("width", minimum=0.0, strict=True),
        offset=tag.number("offset", 0.0),
        offset_rate=tag.number("offset_rate", 0.0),
    )
    if guide.length_rate != 0.0:
        if joint.lower is None or joint.upper is None:
            raise tag.error("length_rate", tag.element.get("length_rate"),
                            f"needs position limits on joint '{joint.name}'")
        for q in (joint.lower, joint.upper):  # l(q) is linear: its minimum is at a limit
            if guide.length_at(q) <= 0.0:
                raise tag.error(
                    "length_rate", tag.element.get("length_rate"),
                    f"guide length {guide.length:g} + {guide.length_rate:g}*q = {guide.length_at(q):g} m at "
                    f"q={q:g} (a limit of joint '{joint.name}'): must stay > 0",
                )
    return guide


_READERS: dict[str, Callable[[_Context, ET.Element], Any]] = {
    "support": _parse_support,
    "spring": _parse_spring,
    "point": _parse_point,
    "rope": _parse_rope,
    "loop": _parse_loop,
    "friction": _parse_friction,
    "drive": _parse_drive,
}


def _parse_tags(ctx: _Context, robot: ET.Element) -> CraneTags:
    base: BaseSpec | None = None
    found: dict[str, list[Any]] = {kind: [] for kind in _READERS}
    names: dict[str, set[str]] = {kind: set() for kind in _READERS}
    known = ", ".join(f"crane:{k}" for k in ("base", *_READERS))
    ctx.loops = {
        str(el.get("name")): str(el.get("type"))
        for el in robot
        if isinstance(el.tag, str) and el.tag == _crane("loop") and el.get("name") is not None
    }
    for el in robot:
        if not isinstance(el.tag, str) or not el.tag.startswith("{" + CRANE_NS + "}"):
            continue
        kind = el.tag[len(CRANE_NS) + 2 :]
        if kind == "base":
            if base is not None:
                raise ModelError(f"{where(ctx.source, '<crane:base>')}: more than one")
            base = _parse_base(ctx, el)
            continue
        reader = _READERS.get(kind)
        if reader is None:
            raise ModelError(f"{where(ctx.source, '<crane:' + kind + '>')}: unknown crane tag (known: {known})")
        spec = reader(ctx, el)
        key = "joint" if kind in ("friction", "drive") else "name"
        name = el.attrib[key]
        if name in names[kind]:
            raise ModelError(f"{where(ctx.source, _label('crane:' + kind, el, key))}: duplicate {kind} {key}")
        names[kind].add(name)
        found[kind].append(spec)
    _check_misplaced(ctx.source, robot)
    frictions: list[FrictionSpec] = found["friction"]
    for friction in frictions[1:]:
        if set(friction.coefficients) != set(frictions[0].coefficients):
            raise ModelError(
                f"{where(ctx.source, _label_named('crane:friction', friction.joint, 'joint'))}: defines friction "
                f"sets {sorted(friction.coefficients)}, but <crane:friction joint=\"{frictions[0].joint}\"> defines "
                f"{sorted(frictions[0].coefficients)}: every friction tag must define the same sets"
            )
    return CraneTags(
        base=base,
        supports=tuple(found["support"]),
        springs=tuple(found["spring"]),
        points=tuple(found["point"]),
        ropes=tuple(found["rope"]),
        loops=tuple(found["loop"]),
        frictions=tuple(frictions),
        drives=tuple(found["drive"]),
    )


def _check_misplaced(source: str, robot: ET.Element) -> None:
    """Reject crane tags outside <robot> or <crane:friction>, and children of other crane tags (they'd be ignored)."""
    for parent in robot.iter():
        if parent is robot or parent.tag == _crane("friction"):
            continue
        for child in parent:
            if parent.tag.startswith("{" + CRANE_NS + "}"):
                raise ModelError(
                    f"{where(source, '<' + _local(parent.tag) + '>')}: unexpected child element <{_local(child.tag)}>"
                )
            if child.tag.startswith("{" + CRANE_NS + "}"):
                raise ModelError(
                    f"{where(source, '<' + _local(child.tag) + '>')}: misplaced inside <{_local(parent.tag)}> "
                    "(crane tags are children of <robot>)"
                )


# ---------------------------------------------------------------------------------------------------------------------
# Entry point
# ---------------------------------------------------------------------------------------------------------------------


def parse_urdf(text: str, *, source: str) -> UrdfDescription:
    """Parse and validate a crane URDF and its ``<crane:*>`` extension tags.

    Args:
        text: The URDF document.
        source: File label used in error messages (a path, or e.g. ``<string>``).

    Returns:
        The links, joints, root link and extension tags.

    Raises:
        ModelError: On malformed XML, an inconsistent URDF tree (duplicate names, missing links, several roots,
            zero-length axes, non-finite numbers) or any invalid extension tag; the message is one line.
    """
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"{source}: malformed XML: {exc}") from None
    if robot.tag != "robot":
        raise ModelError(f"{source}: <{_local(robot.tag)}>: the root element must be <robot>")

    links: dict[str, LinkInfo] = {}
    for el in robot.findall("link"):
        link = _parse_link(source, el)
        _unique(source, _label("link", el, "name"), "link", link.name, set(links))
        links[link.name] = link
    if not links:
        raise ModelError(f"{source}: <robot>: has no <link>")
    joints: dict[str, JointInfo] = {}
    for el in robot.findall("joint"):
        joint = _parse_joint(source, el, links)
        _unique(source, _label("joint", el, "name"), "joint", joint.name, set(joints))
        joints[joint.name] = joint
    root = _find_root(source, links, joints)
    tags = _parse_tags(_Context(source, links, joints, root), robot)
    return UrdfDescription(MappingProxyType(links), MappingProxyType(joints), root, tags)
