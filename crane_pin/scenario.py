"""Scenario: what to run on a crane model (duration, drives, payload, load, friction set, outputs, solver).

A scenario is a TOML file (MODELS.md "Scenario (TOML)"). Loading it:

1. ``extends = "base.toml"`` (path relative to the file): the file is the deep merge of the base file and itself;
   tables merge key by key, arrays and scalars replace. Bases may extend further; a cycle is an error.
2. Relative paths (``model``, table ``file`` of drive profiles) are resolved against the directory of the file
   that wrote them, so a base in another directory keeps working; the effective scenario holds absolute paths.
3. Overrides ``a.b.c=value`` (the CLI's ``--set``) replace one value each, after the merge. The value is read as a
   TOML value (``2``, ``1e-5``, ``[0.2, 0, -0.35]``, ``"set2"``, ``true``, ``{ box = [1, 1, 1] }``) and, if that
   fails, as a bare string (``friction_set=set2``). An override replaces, it does not merge: ``payload.shape={box =
   [1, 1, 1]}`` swaps a cylinder for a box. A relative path in an override is relative to the scenario file.
4. Every key is checked against the schema (unknown keys are errors, with a "did you mean" suggestion) and every
   value is validated (type, finite, sign, range). Keys that are model names (``drives.<joint>``,
   ``initial.q.<joint>``, ``initial.v.<joint>``) are checked against the model later, when a System is built.

Every error is one line, ``<file>: [section] key=value: problem``.

Choices made here (the contract for the code that uses a Scenario):

- ``[initial] mode = "equilibrium"`` starts at rest, so giving ``v`` with it is an error.
- ``[load] model = "none"`` (or no ``[load]``) gives ``Scenario.load = None``; the other ``[load]`` keys are then
  not read. For ``"point"`` the rigid-only keys (``shape``, ``slings``, ``sling_*``, ``hook_mass``) are validated
  and kept but unused, so that one file can be run with either load model (``--set load.model=point``).
- ``stiffness`` and ``damping`` are required for flexible drives and rejected for the other kinds.
- ``Scenario.text`` is the merged, overridden scenario (absolute paths, no ``extends``) written by tomli_w; loading
  it again with :func:`loads_scenario` gives an equal Scenario (apart from ``name``, ``path`` and ``overrides``)
  from any directory. Defaults are not written into it.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, NoReturn

import numpy as np

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

import tomli_w

from crane_pin.checks import inertia_problem, output_grid_problem, rtol_problem
from crane_pin.errors import ScenarioError
from crane_pin.methods import METHODS
from crane_pin.profiles import Hold, Profile, Segment, checked_float, parse_segments
from crane_pin.resources import models_dir, shipped_scenario_files

__all__ = [
    "Scenario",
    "InitialSpec",
    "DriveSpec",
    "PayloadSpec",
    "LoadSpec",
    "SolverSpec",
    "ControlSpec",
    "load_scenario",
    "loads_scenario",
    "shipped_scenarios",
    "scenario_path",
    "cylinder_inertia",
    "box_inertia",
    "sphere_inertia",
    "DRIVE_KINDS",
    "DEFAULT_COMFORT_POINT",
    "DEFAULT_PAYLOAD_BODY",
    "INITIAL_MODES",
    "LOAD_MODELS",
    "SOLVER_METHODS",
    "FRICTION_LOOPS",
    "ON_TIPPING",
]

DEFAULT_COMFORT_POINT = "seat"
"""The <crane:point> evaluated after ISO 2631-1 unless ``[outputs] comfort_point`` names another."""
DEFAULT_PAYLOAD_BODY = "trunk"
"""The link of the payload figure (seed 001's trunk c7) unless ``[outputs] payload_body`` names another."""
DRIVE_KINDS = ("prescribed", "flexible", "force")
INITIAL_MODES = ("equilibrium", "explicit")
LOAD_MODELS = ("point", "rigid", "none")
SOLVER_METHODS = METHODS  # one list of integrators: crane_pin.methods
FRICTION_LOOPS = ("iterate", "lagged")
ON_TIPPING = ("stop", "continue")
"""``[contact] on_tipping``: a tip-over stops the run (the default), or the run goes on, marked unphysical after it."""
_AXES = ("x", "y", "z")
_SLINGS = (1, 4)

Inertia = tuple[float, float, float, float, float, float]
"""Inertia about the centre of mass in link axes: (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2]."""
Vector3 = tuple[float, float, float]


# ----------------------------------------------------------------------------------------------------------- specs
@dataclass(frozen=True)
class InitialSpec:
    """How the initial state is found.

    Attributes:
        mode: ``"equilibrium"`` (static equilibrium, at rest, with q as start values and guess) or ``"explicit"``.
        q: Start value per joint name ([rad] or [m]); joints not named start at their zero (or are solved for).
        v: Start velocity per joint name ([rad/s] or [m/s]); explicit mode only; joints not named start at rest.
        guess: Newton start values of loop joints whose start values the loops fix ([rad] or [m]): they pick the
            assembly branch (a slider-crank closes with the rod stretched or folded back).
    """

    mode: str = "equilibrium"
    q: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    v: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    guess: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True)
class DriveSpec:
    """One drive on a joint (PHYSICS.md section 5).

    - prescribed: q_j = q_dr(t) exactly; the drive load is reported.
    - flexible: tau = k_d (q_dr(t) - q_j) + c_d (dq_dr/dt - dq_j/dt).
    - force: tau = f(t), the profile's value in [N] or [N m].

    For prescribed and flexible drives q_dr(t) starts at the joint's initial value; see :meth:`profile`.

    Attributes:
        joint: Joint name (checked against the model later).
        kind: ``"prescribed"``, ``"flexible"`` or ``"force"``.
        segments: The profile's additive segments.
        stiffness: k_d [N/m] or [N m/rad], flexible only (else None).
        damping: c_d [N s/m] or [N m s/rad], flexible only (else None).
    """

    joint: str
    kind: str
    segments: tuple[Segment, ...] = (Hold(),)
    stiffness: float | None = None
    damping: float | None = None

    def profile(self, start: float = 0.0) -> Profile:
        """The drive function q_dr(t) = start + sum of the segments.

        Args:
            start: The joint's initial value ([rad] or [m]) for prescribed and flexible drives, 0 for force drives.

        Returns:
            The profile.
        """
        return Profile(self.segments, start=start)


@dataclass(frozen=True)
class PayloadSpec:
    """Replaces the inertia of one link (the gripped trunk).

    Attributes:
        link: Link name (checked against the model later).
        mass: [kg].
        com: Centre of mass in the link frame [m].
        inertia: (ixx, iyy, izz, ixy, ixz, iyz) about the centre of mass, link axes [kg m^2].
    """

    link: str
    mass: float
    com: Vector3
    inertia: Inertia

    def inertia_matrix(self) -> np.ndarray:
        """The 3x3 inertia matrix about the centre of mass [kg m^2]."""
        return _inertia_matrix(self.inertia)


@dataclass(frozen=True)
class LoadSpec:
    """A body hung on a rope (parsed and validated here; its physics lives elsewhere).

    Attributes:
        model: ``"point"`` (3 DOF) or ``"rigid"`` (6 DOF).
        rope: Name of the <crane:rope> it hangs on.
        mass: [kg].
        box: Box size (lx, ly, lz) [m] from ``shape = { box = [...] }``, or None.
        inertia: Inertia about the centre of mass (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2]: the box's (solid box
            formula), or ``inertia = [...]`` as given (positive definite, triangle inequality), or None if neither
            is given. A rigid load needs one of them (not both); 4 slings need the box (its top corners).
        slings: 1 (rope at the top centre, or at the centre of mass without a box) or 4 (slings from a hook),
            rigid only.
        sling_length: [m], required for 4 slings of a rigid load.
        sling_ea: Axial stiffness E A of one sling [N], required for 4 slings of a rigid load.
        hook_mass: [kg], required for 4 slings of a rigid load.
    """

    model: str
    rope: str
    mass: float
    box: Vector3 | None = None
    inertia: Inertia | None = None
    slings: int = 1
    sling_length: float | None = None
    sling_ea: float | None = None
    hook_mass: float | None = None


@dataclass(frozen=True)
class ControlSpec:
    """``[control]``: a controller in the loop (docs/control.md).

    Attributes:
        controller: ``FILE.py:NAME``, FILE resolved against the scenario file's folder (absolute), or None (a
            controller given to :func:`crane_pin.simulate` or on the command line).
        rate: Control rate [Hz] > 0, or None for the controller's own ``rate``.
    """

    controller: str | None = None
    rate: float | None = None


@dataclass(frozen=True)
class SolverSpec:
    """Integrator and friction-loop settings (PHYSICS.md sections 4 and 8).

    Attributes:
        method: ``"rk4"`` (fixed step dt), ``"dopri"``, ``"radau"`` or ``"bdf"``.
        rtol: Relative tolerance of the adaptive methods.
        atol: Absolute tolerance of the adaptive methods.
        dt: Step of rk4 [s].
        max_step: Largest step of the adaptive methods [s], or None for no limit.
        friction_loop: ``"iterate"`` (fixed point on the normal forces in each evaluation) or ``"lagged"`` (normal
            forces of the last accepted step).
        friction_tol: Relative tolerance of the fixed-point iteration.
        friction_max_iter: Iteration limit of the fixed-point iteration.
    """

    method: str = "radau"
    rtol: float = 1e-6
    atol: float = 1e-8
    dt: float = 1e-5
    max_step: float | None = None
    friction_loop: str = "iterate"
    friction_tol: float = 1e-10
    friction_max_iter: int = 50


@dataclass(frozen=True)
class Scenario:
    """What to run: an immutable, validated scenario.

    Attributes:
        name: Scenario name (the file's stem, e.g. ``forest-crane``).
        path: The scenario file (absolute), or None if loaded from text.
        model: The URDF (absolute path).
        duration: Simulated time [s].
        output_rate: Samples written per second [Hz].
        gravity: Gravity vector in the world frame [m/s^2].
        friction_set: A friction set named in the URDF, or ``"none"``.
        initial: Initial-state specification.
        drives: Drives by joint name, in file order.
        ropes: Profiles of the ropes' unstretched lengths, added to the URDF's L0 [m], by rope name.
        payload: The payload, or None.
        load: The rope load, or None.
        outputs_points: Names of the <crane:point>s to write, or None for all points of the model.
        comfort_point: ``[outputs] comfort_point``: the <crane:point> whose acceleration is evaluated after ISO
            2631-1 (the operator's seat), or None for the default ``"seat"`` (used if the model has it).
        payload_body: ``[outputs] payload_body``: the link whose centre of mass the payload figure plots, or None for
            the default ``"trunk"`` (used if the model has it).
        solver: Solver settings.
        on_tipping: ``[contact] on_tipping``: ``"stop"`` (a tip-over ends the run, the default) or ``"continue"``
            (the run goes on, its results marked unphysical after the tip-over; docs/contact.md).
        control: ``[control]``: the controller in the loop and its rate, or None.
        text: The effective scenario as TOML (see the module docstring).
        overrides: The ``key=value`` overrides applied, in order.
    """

    name: str
    path: Path | None
    model: Path
    duration: float
    output_rate: float = 1000.0
    gravity: Vector3 = (0.0, 0.0, -9.81)
    friction_set: str = "none"
    initial: InitialSpec = field(default_factory=InitialSpec)
    drives: Mapping[str, DriveSpec] = field(default_factory=lambda: MappingProxyType({}))
    ropes: Mapping[str, tuple[Segment, ...]] = field(default_factory=lambda: MappingProxyType({}))
    payload: PayloadSpec | None = None
    load: LoadSpec | None = None
    outputs_points: tuple[str, ...] | None = None
    comfort_point: str | None = None
    payload_body: str | None = None
    solver: SolverSpec = field(default_factory=SolverSpec)
    on_tipping: str = "stop"
    control: ControlSpec | None = None
    text: str = field(default="", repr=False)
    overrides: tuple[str, ...] = ()

    def source_of(self, *key: str) -> str:
        """Who gave a key, for error messages.

        ``--set initial.q.j4=3 (scenario forest-crane.toml)`` if an override of the key, of a table that holds it or
        of a key inside it did (the most specific such override), else the scenario file.

        Args:
            *key: The key's dotted path, e.g. ``("initial", "q", "j4")`` or ``("drives", "j9")``.
        """
        override = _override_of({_override_key(o): o for o in self.overrides}, key, inside=True)
        if override is None:
            return str(self.path or self.name)
        return _set_label(override, self.path.name if self.path else self.name)

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (``dataclasses.replace``).

        ``text`` is not updated: to change a scenario and keep its text in step, load it with overrides.

        Args:
            **changes: Field values.

        Returns:
            The new Scenario.
        """
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------------------------------------- inertia
def cylinder_inertia(mass: float, radius: float, length: float, axis: str) -> Inertia:
    """Solid cylinder about its centre: I_axis = m r^2 / 2, I_transverse = m (3 r^2 + L^2) / 12.

    Args:
        mass: [kg].
        radius: [m].
        length: [m].
        axis: ``"x"``, ``"y"`` or ``"z"``: the cylinder's axis in link axes.

    Returns:
        (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2].
    """
    axial = mass * radius**2 / 2.0
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    moments = [transverse, transverse, transverse]
    moments[_AXES.index(axis)] = axial
    return moments[0], moments[1], moments[2], 0.0, 0.0, 0.0


def box_inertia(mass: float, size: Sequence[float]) -> Inertia:
    """Solid box about its centre: I_xx = m (ly^2 + lz^2) / 12, and cyclic.

    Args:
        mass: [kg].
        size: (lx, ly, lz) [m].

    Returns:
        (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2].
    """
    lx, ly, lz = size
    return mass * (ly**2 + lz**2) / 12.0, mass * (lx**2 + lz**2) / 12.0, mass * (lx**2 + ly**2) / 12.0, 0.0, 0.0, 0.0


def sphere_inertia(mass: float, radius: float) -> Inertia:
    """Solid sphere about its centre: I = 2 m r^2 / 5.

    Args:
        mass: [kg].
        radius: [m].

    Returns:
        (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2].
    """
    moment = 2.0 * mass * radius**2 / 5.0
    return moment, moment, moment, 0.0, 0.0, 0.0


def _inertia_matrix(inertia: Sequence[float]) -> np.ndarray:
    """3x3 symmetric matrix from (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2]."""
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


# ---------------------------------------------------------------------------------------------------------- schema
class _Names:
    """Schema of a table whose keys are model names (joints): every value follows ``child`` (None = a value)."""

    def __init__(self, child: dict[str, Any] | None) -> None:
        self.child = child


# None marks a value (leaf); dict marks a table with fixed keys; _Names a table keyed by model names.
_SCHEMA: dict[str, Any] = {
    "model": None,
    "duration": None,
    "output_rate": None,
    "gravity": None,
    "friction_set": None,
    "initial": {"mode": None, "q": _Names(None), "v": _Names(None), "guess": _Names(None)},
    "drives": _Names({"kind": None, "profile": None, "stiffness": None, "damping": None}),
    "ropes": _Names({"profile": None}),
    "payload": {
        "link": None,
        "mass": None,
        "com": None,
        "inertia": None,
        "shape": {"cylinder": {"radius": None, "length": None, "axis": None}, "box": None, "sphere": {"radius": None}},
    },
    "load": {
        "model": None,
        "rope": None,
        "mass": None,
        "shape": {"box": None},
        "inertia": None,
        "slings": None,
        "sling_length": None,
        "sling_ea": None,
        "hook_mass": None,
    },
    "outputs": {"points": None, "comfort_point": None, "payload_body": None},
    "contact": {"on_tipping": None},
    "solver": {
        "method": None,
        "rtol": None,
        "atol": None,
        "dt": None,
        "max_step": None,
        "friction_loop": None,
        "friction_tol": None,
        "friction_max_iter": None,
    },
    "control": {"controller": None, "rate": None},
}


def _show(value: Any) -> str:
    """A value for a one-line message (tables abbreviated)."""
    return "{...}" if isinstance(value, Mapping) else repr(value)


def _head(label: str, path: Sequence[str]) -> str:
    """``file: [a.b] `` (or ``file: `` at the top level)."""
    return f"{label}: [{'.'.join(path)}] " if path else f"{label}: "


def _unknown_key(key: str, allowed: Sequence[str]) -> str:
    """The problem text for an unknown key, with a suggestion when one is close."""
    close = difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.6)
    if close:
        return f"unknown key; did you mean {close[0]!r}?"
    return f"unknown key (known: {', '.join(allowed)})"


def _check_keys(data: Mapping[str, Any], schema: dict[str, Any] | _Names, label: str, path: tuple[str, ...]) -> None:
    """Reject keys that the schema does not know, recursively."""
    for key, value in data.items():
        if isinstance(schema, _Names):
            child = schema.child
        elif key in schema:
            child = schema[key]
        else:
            raise ScenarioError(f"{_head(label, path)}{key}={_show(value)}: {_unknown_key(key, list(schema))}")
        if child is not None and isinstance(value, Mapping):
            _check_keys(value, child, label, (*path, key))


# --------------------------------------------------------------------------------------------- reading one section
_REQUIRED: Any = object()


def _override_key(override: str) -> tuple[str, ...]:
    """The key path of a ``key=value`` override: ``("solver", "method")`` for ``solver.method=rk4``."""
    return tuple(part.strip() for part in override.partition("=")[0].split("."))


def _override_of(
    overridden: Mapping[tuple[str, ...], str], key: tuple[str, ...], *, inside: bool = False
) -> str | None:
    """The override that gave a key, or None if the file gave it.

    An override of the key or of a table that holds it (with ``inside``, also of a key inside it); the most specific.
    """
    hits = [(k, o) for k, o in overridden.items() if key[: len(k)] == k or (inside and k[: len(key)] == key)]
    return max(hits, key=lambda hit: len(hit[0]))[1] if hits else None


def _set_label(override: str, file: str) -> str:
    """How messages name a value that an override gave."""
    return f"--set {override} (scenario {file})"


class _Section:
    """A table of the scenario being validated, with typed getters whose errors name file, section and key."""

    def __init__(
        self, data: Mapping[str, Any], label: str, path: tuple[str, ...],
        overridden: Mapping[tuple[str, ...], str] | None = None,
    ) -> None:
        self.overridden = overridden or {}
        self.file = label
        self.data = data
        self.path = path
        self.label = self.label_of(())

    def label_of(self, key: tuple[str, ...] | str) -> str:
        """Who wrote a key of this table: ``--set a.b=v (scenario file)`` if an override did, else the file."""
        override = _override_of(self.overridden, (*self.path, *((key,) if isinstance(key, str) else key)))
        return self.file if override is None else _set_label(override, self.file)

    def where(self, key: str) -> str:
        """``file: [section] key=value`` for the key's present value (``--set ...`` if an override gave it)."""
        return f"{_head(self.label_of(key), self.path)}{key}={_show(self.data[key])}"

    def fail(self, key: str, problem: str) -> NoReturn:
        """Raise the one-line error for a present key."""
        raise ScenarioError(f"{self.where(key)}: {problem}")

    def missing(self, key: str) -> NoReturn:
        """Raise the one-line error for a missing required key."""
        raise ScenarioError(f"{_head(self.label, self.path)}{key}: required key missing")

    def number(
        self, key: str, default: Any = _REQUIRED, *, minimum: float | None = None, exclusive: bool = True
    ) -> Any:
        """A finite float (> minimum if exclusive, else >= minimum); default if absent (None allowed)."""
        if key not in self.data:
            if default is _REQUIRED:
                self.missing(key)
            return default
        return checked_float(self.data[key], self.where(key), minimum=minimum, exclusive=exclusive)

    def integer(self, key: str, default: int, choices: Sequence[int] | None = None, minimum: int | None = None) -> int:
        """An integer (bool rejected), one of choices / >= minimum."""
        if key not in self.data:
            return default
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, "must be an integer")
        if choices is not None and value not in choices:
            self.fail(key, f"must be one of {', '.join(map(str, choices))}")
        if minimum is not None and value < minimum:
            self.fail(key, f"must be >= {minimum}")
        return value

    def string(self, key: str, default: Any = _REQUIRED, choices: Sequence[str] | None = None) -> Any:
        """A non-empty string, one of choices if given; default if absent."""
        if key not in self.data:
            if default is _REQUIRED:
                self.missing(key)
            return default
        value = self.data[key]
        if not isinstance(value, str) or not value:
            self.fail(key, "must be a non-empty string")
        if choices is not None and value not in choices:
            self.fail(key, f"must be one of {', '.join(repr(c) for c in choices)}")
        return value

    def vector(
        self, key: str, size: int, default: Any = _REQUIRED, *, minimum: float | None = None, exclusive: bool = True
    ) -> Any:
        """A list of `size` finite floats (each > minimum if given) as a tuple; default if absent."""
        if key not in self.data:
            if default is _REQUIRED:
                self.missing(key)
            return default
        value = self.data[key]
        if not isinstance(value, list) or len(value) != size:
            self.fail(key, f"must be a list of {size} numbers")
        return tuple(
            checked_float(item, f"{self.where(key)}: item {i}", minimum=minimum, exclusive=exclusive)
            for i, item in enumerate(value)
        )

    def table(self, key: str) -> _Section | None:
        """The sub-table at key, or None if absent."""
        if key not in self.data:
            return None
        value = self.data[key]
        if not isinstance(value, Mapping):
            self.fail(key, "must be a table")
        return _Section(value, self.file, (*self.path, key), self.overridden)

    def names(self, key: str) -> Mapping[str, float]:
        """A table {joint name: finite float} (empty if absent), read-only."""
        table = self.table(key)
        if table is None:
            return MappingProxyType({})
        return MappingProxyType({name: table.number(name, minimum=None) for name in table.data})


# ---------------------------------------------------------------------------------------------- building the specs
def _initial(top: _Section) -> InitialSpec:
    section = top.table("initial") or _Section({}, top.label, ("initial",))
    mode = section.string("mode", "equilibrium", INITIAL_MODES)
    q = section.names("q")
    v = section.names("v")
    if v and mode == "equilibrium":
        section.fail("v", "only with mode = 'explicit' (an equilibrium starts at rest)")
    guess = section.names("guess")
    return InitialSpec(mode=mode, q=q, v=v, guess=guess)


def _drive(joint: str, section: _Section, base_dir: Path) -> DriveSpec:
    kind = section.string("kind", choices=DRIVE_KINDS)
    raw_profile = section.data.get("profile", [{"type": "hold"}])
    segments = parse_segments(
        raw_profile, source=section.label_of("profile"), element=f"[{'.'.join(section.path)}] profile",
        base_dir=base_dir,
    )
    if kind == "flexible":
        stiffness = section.number("stiffness", minimum=0.0, exclusive=True)
        damping = section.number("damping", minimum=0.0, exclusive=False)
        return DriveSpec(joint=joint, kind=kind, segments=segments, stiffness=stiffness, damping=damping)
    for key in ("stiffness", "damping"):
        if key in section.data:
            section.fail(key, f"only for kind = 'flexible' (this drive is {kind!r})")
    return DriveSpec(joint=joint, kind=kind, segments=segments)


def _named_tables(top: _Section, key: str, build: Callable[[str, _Section], Any]) -> Mapping[str, Any]:
    """A table keyed by model names ([drives.<joint>], [ropes.<rope>]): name -> build(name, its table)."""
    section = top.table(key)
    if section is None:
        return MappingProxyType({})
    out = {}
    for name in section.data:
        table = section.table(name)
        assert table is not None  # the key is present
        out[name] = build(name, table)
    return MappingProxyType(out)


def _ropes(top: _Section, base_dir: Path) -> Mapping[str, tuple[Segment, ...]]:
    """[ropes.<name>] profile: segments added to the rope's unstretched length L0 [m] (hoisting, lowering)."""

    def profile(name: str, table: _Section) -> tuple[Segment, ...]:
        raw = table.data.get("profile", [{"type": "hold"}])
        return parse_segments(
            raw, source=table.label_of("profile"), element=f"[ropes.{name}] profile", base_dir=base_dir
        )

    return _named_tables(top, "ropes", profile)


def _drives(top: _Section, base_dir: Path) -> Mapping[str, DriveSpec]:
    return _named_tables(top, "drives", lambda joint, table: _drive(joint, table, base_dir))


def _shape_inertia(section: _Section, mass: float, shapes: Sequence[str]) -> tuple[Inertia, Vector3 | None]:
    """Inertia of the one solid named in a ``shape`` table, and the box size if it is a box."""
    present = [name for name in shapes if name in section.data]
    if len(present) != 1:
        raise ScenarioError(
            f"{_head(section.label, section.path[:-1])}shape={_show(section.data)}: "
            f"needs exactly one of {', '.join(shapes)}"
        )
    kind = present[0]
    if kind == "box":
        size = section.vector("box", 3, minimum=0.0)
        return _finite_inertia(section, "box", lambda: box_inertia(mass, size)), size
    solid = section.table(kind)
    assert solid is not None  # the key is present
    radius = solid.number("radius", minimum=0.0)
    if kind == "sphere":
        return _finite_inertia(section, kind, lambda: sphere_inertia(mass, radius)), None
    length = solid.number("length", minimum=0.0)
    axis = solid.string("axis", choices=_AXES)
    return _finite_inertia(section, kind, lambda: cylinder_inertia(mass, radius, length, axis)), None


def _finite_inertia(section: _Section, key: str, inertia: Callable[[], Inertia]) -> Inertia:
    """A solid's inertia, refused when the size makes it overflow (m L^2 beyond the largest float)."""
    try:
        values = inertia()
    except OverflowError:
        values = (math.inf,) * 6
    if not all(math.isfinite(v) for v in values):
        section.fail(key, "too large: the inertia of this solid is not a finite number [kg m^2]")
    return values


def _payload(top: _Section) -> PayloadSpec | None:
    section = top.table("payload")
    if section is None:
        return None
    link = section.string("link")
    mass = section.number("mass", minimum=0.0)
    com = section.vector("com", 3)
    shape = section.table("shape")
    if shape is not None and "inertia" in section.data:
        section.fail("inertia", "give either shape or inertia, not both")
    if shape is not None:
        inertia, _ = _shape_inertia(shape, mass, ("cylinder", "box", "sphere"))
    elif "inertia" in section.data:
        inertia = section.vector("inertia", 6)
        problem = inertia_problem(inertia)
        if problem is not None:
            section.fail("inertia", problem)
    else:
        raise ScenarioError(f"{_head(section.label, section.path)}shape: needs shape or inertia")
    return PayloadSpec(link=link, mass=mass, com=com, inertia=inertia)


def _load(top: _Section) -> LoadSpec | None:
    section = top.table("load")
    if section is None:
        return None
    model = section.string("model", choices=LOAD_MODELS)
    if model == "none":
        return None
    rope = section.string("rope")
    mass = section.number("mass", minimum=0.0)
    shape = section.table("shape")
    box: Vector3 | None = None
    inertia: Inertia | None = None
    if shape is not None and "inertia" in section.data:
        section.fail("inertia", "give either shape or inertia, not both")
    if shape is not None:
        inertia, box = _shape_inertia(shape, mass, ("box",))
    elif "inertia" in section.data:
        inertia = _given_inertia(section)
    elif model == "rigid":
        section.fail("model", "a rigid load needs shape = { box = [...] } or inertia = [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]")
    slings = section.integer("slings", 1, _SLINGS)
    if model == "rigid" and slings == 4 and box is None:
        section.fail("slings", "4 slings need shape = { box = [...] } (the slings hold the top corners of the box)")
    sling_keys = ("sling_length", "sling_ea", "hook_mass")
    needed = model == "rigid" and slings == 4
    sling_values = [section.number(key, _REQUIRED if needed else None, minimum=0.0) for key in sling_keys]
    return LoadSpec(model, rope, mass, box, inertia, slings, *sling_values)


def _given_inertia(section: _Section) -> Inertia:
    """The section's ``inertia = [ixx, iyy, izz, ixy, ixz, iyz]`` [kg m^2], checked to be that of a body."""
    inertia: Inertia = section.vector("inertia", 6)
    problem = inertia_problem(inertia)
    if problem is not None:
        section.fail("inertia", problem)
    return inertia


def _output_names(top: _Section) -> tuple[str | None, str | None]:
    """[outputs] comfort_point and payload_body (None where not given: the defaults, if the model has them)."""
    section = top.table("outputs")
    if section is None:
        return None, None
    return section.string("comfort_point", None), section.string("payload_body", None)


def _outputs(top: _Section) -> tuple[str, ...] | None:
    section = top.table("outputs")
    if section is None or "points" not in section.data:
        return None
    points = section.data["points"]
    if not isinstance(points, list) or not all(isinstance(p, str) and p for p in points):
        section.fail("points", "must be a list of point names")
    if len(set(points)) != len(points):
        section.fail("points", "names a point twice")
    return tuple(points)


def _solver(top: _Section) -> SolverSpec:
    section = top.table("solver") or _Section({}, top.label, ("solver",))
    default = SolverSpec()
    rtol = section.number("rtol", default.rtol, minimum=0.0)
    problem = rtol_problem(rtol)
    if problem is not None:
        section.fail("rtol", problem)
    return SolverSpec(
        method=section.string("method", default.method, SOLVER_METHODS),
        rtol=rtol,
        atol=section.number("atol", default.atol, minimum=0.0),
        dt=section.number("dt", default.dt, minimum=0.0),
        max_step=section.number("max_step", None, minimum=0.0),
        friction_loop=section.string("friction_loop", default.friction_loop, FRICTION_LOOPS),
        friction_tol=section.number("friction_tol", default.friction_tol, minimum=0.0),
        friction_max_iter=section.integer("friction_max_iter", default.friction_max_iter, minimum=1),
    )


def _on_tipping(top: _Section) -> str:
    """``[contact] on_tipping``: ``"stop"`` (default) or ``"continue"``."""
    section = top.table("contact")
    return "stop" if section is None else str(section.string("on_tipping", "stop", ON_TIPPING))


def _control(top: _Section, base_dir: Path) -> ControlSpec | None:
    """[control] controller (``FILE.py:NAME``, FILE relative to the scenario file) and rate [Hz]."""
    section = top.table("control")
    if section is None:
        return None
    controller = section.string("controller", None)
    if controller is not None:
        file, sep, name = controller.rpartition(":")
        if not sep or not file.endswith(".py") or not name.isidentifier():
            section.fail("controller", "must be FILE.py:NAME (a Python file and the name of a class or object in it)")
        resolved = Path(os.path.normpath(base_dir / file))  # (already absolute in the effective scenario)
        if not resolved.is_file():
            section.fail("controller", f"file not found: {resolved}")
        controller = f"{resolved}:{name}"
    return ControlSpec(controller, section.number("rate", None, minimum=0.0))


def _check_output_grid(top: _Section, duration: float, rate: float) -> None:
    """The output samples over the run can be held and written, and there is one after the start.

    The error names the key an override gave (the one the user just typed), else ``output_rate`` if the file gives
    it, else ``duration``.
    """
    problem = output_grid_problem(duration, rate)
    if problem is None:
        return
    overridden = [key for key in ("duration", "output_rate") if top.label_of(key) != top.file]
    key = overridden[0] if overridden else ("output_rate" if "output_rate" in top.data else "duration")
    raise ScenarioError(f"{top.label_of(key)}: duration={duration:g} s, output_rate={rate:g} Hz: {problem}")


def _build(
    data: dict[str, Any], *, label: str, base_dir: Path, name: str, path: Path | None, overrides: tuple[str, ...]
) -> Scenario:
    """Validate the effective scenario table and build the Scenario (errors in overridden keys name the --set)."""
    overridden = {_override_key(o): o for o in overrides}
    top = _Section(data, label, (), overridden)
    model = Path(top.string("model"))
    if not model.is_file():
        top.fail("model", f"model file not found: {model}")
    duration = top.number("duration", minimum=0.0)
    output_rate = top.number("output_rate", Scenario.output_rate, minimum=0.0)
    _check_output_grid(top, duration, output_rate)
    return Scenario(
        name=name,
        path=path,
        model=model,
        duration=duration,
        output_rate=output_rate,
        gravity=top.vector("gravity", 3, Scenario.gravity),
        friction_set=top.string("friction_set", Scenario.friction_set),
        initial=_initial(top),
        drives=_drives(top, base_dir),
        ropes=_ropes(top, base_dir),
        payload=_payload(top),
        load=_load(top),
        outputs_points=_outputs(top),
        comfort_point=_output_names(top)[0],
        payload_body=_output_names(top)[1],
        solver=_solver(top),
        on_tipping=_on_tipping(top),
        control=_control(top, base_dir),
        text=tomli_w.dumps(data),
        overrides=overrides,
    )


# ----------------------------------------------------------------------------------------- files, extends, overrides
def _parse_toml(text: str, label: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{label}: malformed TOML: {exc}") from None


def _absolute_paths(data: dict[str, Any], base_dir: Path) -> None:
    """Make the relative paths of a scenario table absolute, in place: model, profile tables, the controller's file."""

    def absolute(value: str) -> str:
        return os.path.normpath(os.path.join(base_dir, value))

    if isinstance(data.get("model"), str) and data["model"]:
        data["model"] = absolute(data["model"])
    control = data.get("control")
    if isinstance(control, dict) and isinstance(control.get("controller"), str) and ".py:" in control["controller"]:
        file, _, name = control["controller"].rpartition(":")
        control["controller"] = f"{absolute(file)}:{name}"
    drives = data.get("drives")
    if not isinstance(drives, Mapping):
        return
    for drive in drives.values():
        profile = drive.get("profile") if isinstance(drive, Mapping) else None
        if not isinstance(profile, list):
            continue
        for segment in profile:
            if isinstance(segment, dict) and isinstance(segment.get("file"), str) and segment["file"]:
                segment["file"] = absolute(segment["file"])


def _deep_merge(base: Mapping[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    """Tables merge key by key; arrays and scalars of ``update`` replace those of ``base``."""
    merged = dict(base)
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = _deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def _expand(data: dict[str, Any], label: str, base_dir: Path, chain: tuple[Path, ...]) -> dict[str, Any]:
    """Check the keys of one file's table, make its paths absolute, and merge it onto its ``extends`` base."""
    extends = data.pop("extends", None)
    _check_keys(data, _SCHEMA, label, ())
    _absolute_paths(data, base_dir)
    if extends is None:
        return data
    if not isinstance(extends, str) or not extends:
        raise ScenarioError(f"{label}: extends={extends!r}: must be a path string")
    base_path = Path(os.path.normpath(os.path.join(base_dir, extends)))
    if base_path in chain:
        cycle = " -> ".join(p.name for p in (*chain, base_path))
        raise ScenarioError(f"{label}: extends={extends!r}: extends itself in a cycle ({cycle})")
    if not base_path.is_file():
        raise ScenarioError(f"{label}: extends={extends!r}: file not found: {base_path}")
    base_label = os.path.join(os.path.dirname(label), extends)
    base_data = _parse_toml(_read(base_path, base_label), base_label)
    base = _expand(base_data, base_label, base_path.parent, (*chain, base_path))
    return _deep_merge(base, data)


def _read(path: Path, label: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        from crane_pin.results import is_hdf5  # (h5py only for this message)

        what = "an HDF5 file (a results file goes to crane-pin info, view, plot or export)" if is_hdf5(path) else (
            "not UTF-8 text")
        raise ScenarioError(f"{label}: not a TOML scenario: {what}") from None
    except OSError as exc:
        raise ScenarioError(f"{label}: cannot read: {exc}") from None


def _override_value(text: str) -> Any:
    """A ``--set`` value: a TOML value, else a number, else the bare string."""
    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _apply_override(data: dict[str, Any], override: str, label: str) -> None:
    """Apply one ``a.b.c=value`` override to the effective table, in place (the key path is checked first)."""
    key, sep, raw_value = override.partition("=")
    key = key.strip()
    here = _set_label(override, label)
    parts = key.split(".")
    if not sep or not all(parts):
        raise ScenarioError(f"{here}: expected key=value with a dotted key such as solver.method=rk4")
    schema: dict[str, Any] | _Names | None = _SCHEMA
    for depth, part in enumerate(parts):
        if isinstance(schema, _Names):
            schema = schema.child
        elif isinstance(schema, dict):
            if part not in schema:
                section = f"[{'.'.join(parts[:depth])}]" if depth else "the top level"
                raise ScenarioError(f"{here}: {part!r} in {section}: {_unknown_key(part, list(schema))}")
            schema = schema[part]
        else:
            raise ScenarioError(f"{here}: {'.'.join(parts[:depth])} is a value, not a table")
    node = data
    for depth, part in enumerate(parts[:-1]):
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ScenarioError(f"{here}: {'.'.join(parts[: depth + 1])}={_show(child)} is not a table")
        node = child
    node[parts[-1]] = _override_value(raw_value.strip())


def _effective(
    data: dict[str, Any], label: str, base_dir: Path, chain: tuple[Path, ...], overrides: Sequence[str]
) -> dict[str, Any]:
    """Merge extends, apply overrides, and make every path absolute."""
    merged = _expand(data, label, base_dir, chain)
    for override in overrides:
        _apply_override(merged, override, label)
    _absolute_paths(merged, base_dir)
    return merged


def _shipped_dir() -> Path:
    """The directory of the shipped scenarios (package data crane_pin.models, i.e. models/scenarios/)."""
    return models_dir() / "scenarios"


def shipped_scenarios() -> list[str]:
    """Names of the shipped scenarios (e.g. ``forest-crane``), sorted."""
    return [path.stem for path in shipped_scenario_files()]


def scenario_path(name: str) -> Path:
    """The file of a shipped scenario.

    Args:
        name: Scenario name, e.g. ``forest-crane``.

    Returns:
        Path of ``<name>.toml`` in the shipped scenarios directory.

    Raises:
        ScenarioError: No shipped scenario has that name (the message lists the names).
    """
    path = _shipped_dir() / f"{name}.toml"
    if not path.is_file():
        raise ScenarioError(f"unknown scenario {name!r}; shipped scenarios: {', '.join(shipped_scenarios())}")
    return path


def load_scenario(source: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Load, merge, override and validate a scenario.

    Args:
        source: Path of a TOML file, or the name of a shipped scenario (``forest-crane``). A string is a path if it
            names an existing file, ends with ``.toml`` or contains a path separator.
        overrides: ``key=value`` strings with dotted keys (``solver.method=rk4``), applied in order after extends.

    Returns:
        The validated Scenario.

    Raises:
        ScenarioError: One line naming the file, the key and the value.
    """
    if isinstance(source, Path):
        path, label = source, str(source)
    else:
        candidate = Path(source)
        if candidate.is_file() or source.endswith(".toml") or "/" in source or os.sep in source:
            path, label = candidate, source
        else:
            path = scenario_path(source)
            label = path.name
    if not path.is_file():
        raise ScenarioError(f"{label}: scenario file not found")
    path = Path(os.path.abspath(path))
    data = _parse_toml(_read(path, label), label)
    merged = _effective(data, label, path.parent, (path,), overrides)
    return _build(merged, label=label, base_dir=path.parent, name=path.stem, path=path, overrides=tuple(overrides))


def loads_scenario(
    text: str, *, base_dir: str | Path | None = None, name: str = "<string>", overrides: Sequence[str] = ()
) -> Scenario:
    """Load a scenario from TOML text (e.g. ``Scenario.text`` stored in a results file).

    Args:
        text: The TOML text.
        base_dir: Directory that relative paths are relative to (default: the current directory).
        name: Name of the scenario, also used as the file name in messages.
        overrides: As for :func:`load_scenario`.

    Returns:
        The validated Scenario (``path`` is None).

    Raises:
        ScenarioError: One line naming the key and the value.
    """
    directory = Path(os.path.abspath(base_dir if base_dir is not None else os.getcwd()))
    merged = _effective(_parse_toml(text, name), name, directory, (), overrides)
    return _build(merged, label=name, base_dir=directory, name=name, path=None, overrides=tuple(overrides))
