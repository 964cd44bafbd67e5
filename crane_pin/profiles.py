"""Drive functions of time: hold, cycloidal ramp, 3-4-5 polynomial, linear, step, tables, and sums of them.

A profile is a start value plus a sum of segments (PHYSICS.md section 5, MODELS.md "Scenario (TOML)"):

    q_dr(t) = q_start + sum_k f_k(t)

Every segment is an *offset* that is zero before it starts, so segments add up: a lift followed by a slew is two
ramps in one list. A segment returns (value, velocity, acceleration) at a time t [s]; the units of the value are
those of the drive ([rad] or [m] for prescribed and flexible drives, [N] or [N m] for force drives).

Segments (``type`` in the scenario):

- ``hold``: f = 0.
- ``cycloidal`` (t0, T, delta): f = delta [s - sin(2 pi s) / (2 pi)], s = (t - t0) / T clipped to [0, 1];
  zero velocity and acceleration at both ends.
- ``poly345`` (t0, T, delta): f = delta (10 s^3 - 15 s^4 + 6 s^5); zero velocity and acceleration at both ends.
- ``linear`` (t0, rate): f = rate (t - t0) for t > t0, else 0 (constant velocity from t0 on).
- ``step`` (t0, delta): f = delta for t >= t0, else 0; velocity and acceleration are 0 (the jump is not a motion
  that a prescribed drive can follow smoothly: use it for force drives).
- ``table`` (file, interpolation): samples (time, value) read from a CSV file, interpolated ``linear`` (piecewise
  constant velocity, zero acceleration) or ``cubic`` (scipy's not-a-knot cubic spline, which reproduces any cubic
  polynomial exactly; velocity and acceleration are the spline's derivatives). Outside the table's time range the
  value is held at the first or last sample, with zero velocity and acceleration. The table's values are offsets
  like every other segment: a prescribed drive follows q_start + value(t), so a table that starts at 0 starts the
  drive smoothly from its initial value, and a table whose end slopes are not zero makes the velocity jump there.

The segments' arithmetic is one compiled kernel, crane_pin/dynamics/elements/drives.py :func:`segment_value`: a
profile of the segments above is encoded once as rows of numbers (:func:`profile_table`), and the kernel
:func:`profile_values` evaluates k such profiles at b times in one call. The drives call it once per evaluation of the
equations of motion for all their profiles (the hot path); ``Profile.__call__`` (one time) and ``Profile.evaluate``
(an array of times: plots, checks, inverse dynamics) call the same kernel for one profile. A segment that is not
one of these (a spline of a measured motion, a controller's hold) computes its own values, and a profile with one
is evaluated by its segments' calls.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from crane_pin.errors import ScenarioError

__all__ = [
    "Segment",
    "Hold",
    "Cycloidal",
    "Poly345",
    "Linear",
    "Step",
    "Table",
    "Profile",
    "ProfileTable",
    "SegmentCode",
    "profile_table",
    "table_value",
    "table_values",
    "parse_segments",
    "read_table",
    "checked_float",
    "SEGMENT_TYPES",
    "INTERPOLATIONS",
]

INTERPOLATIONS = ("linear", "cubic")

# The kinds of the encoded segments (ProfileTable.kinds; the kernel drives.segment_value switches on them)
CYCLOIDAL, POLY345, LINEAR, STEP, TABLE = range(1, 6)
_PARAMETERS = 6  # numbers per encoded segment (ProfileTable.parameters' columns)

FloatArray = NDArray[np.float64]
Triple = tuple[float, float, float]
ArrayTriple = tuple[FloatArray, FloatArray, FloatArray]


def checked_float(value: Any, location: str, *, minimum: float | None = None, exclusive: bool = False) -> float:
    """Convert a scenario value to a finite float, or raise a one-line ScenarioError.

    Args:
        value: The value as read from TOML (int or float; bool is rejected).
        location: Start of the error message, e.g. ``forest.toml: [drives.j2] profile[0].T=-1.0``.
        minimum: Lower bound, if any.
        exclusive: If true the value must be > minimum, else >= minimum.

    Returns:
        The value as a float.

    Raises:
        ScenarioError: The value is not a number, not finite, or below the bound.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{location}: must be a number")
    number = float(value)
    if not math.isfinite(number):
        raise ScenarioError(f"{location}: must be finite")
    if minimum is not None:
        if exclusive and not number > minimum:
            raise ScenarioError(f"{location}: must be > {minimum:g}")
        if not exclusive and not number >= minimum:
            raise ScenarioError(f"{location}: must be >= {minimum:g}")
    return number


class SegmentCode(NamedTuple):
    """One segment encoded for the compiled evaluation (:func:`profile_table`).

    Attributes:
        kind: CYCLOIDAL, POLY345, LINEAR, STEP or TABLE.
        parameters: Its numbers, up to 6 (a segment's row of 6 in ProfileTable.array):
            ramps (t0, t1, 1/T, delta, delta/T, delta/T^2); linear (t0, rate); step (t0, delta);
            table (first value, last value), its knots and cubics in ``knots`` and ``coefficients``.
        knots: A table's sample times [s] (else empty).
        coefficients: A table's cubic of each interval, (c0, c1, c2, c3) highest power first, one row per knot (the
            last knot's row is zero: no interval starts there), shape (len(knots), 4).
    """

    kind: int
    parameters: tuple[float, ...]
    knots: tuple[float, ...] = ()
    coefficients: tuple[tuple[float, float, float, float], ...] = ()


class ProfileTable(NamedTuple):
    """Profiles of encoded segments as one array: the table of the kernel drives.profile_values.

    ``array`` (float64; counts and indices are exact in it) holds, one after the other: k, s (segments), m (knots),
    then each profile's start value (k), where its segments start (k + 1: profile j's are the segments first[j] to
    first[j + 1] - 1), each segment's kind (s) and its 6 numbers (6 s, :class:`SegmentCode`; a table's first two are
    the index of its first knot and its number of knots), the tables' sample times [s] (m) and their cubics, one row
    of 4 per knot (4 m). One array: the kernel's call unboxes one argument instead of six.

    Attributes:
        array: The encoded profiles.
        n_profiles: k.
    """

    array: np.ndarray
    n_profiles: int


def profile_table(profiles: Sequence[Profile]) -> ProfileTable | None:
    """The profiles encoded for the compiled evaluation, or None if one of them computes its own values.

    A profile is encoded when it evaluates as :class:`Profile` does (a subclass that overrides ``__call__`` or
    ``evaluate``, such as a controller's commanded profile, is not) and its moving segments are all encoded ones
    (:meth:`Segment.code`).
    """
    starts: list[float] = []
    first = [0]
    kinds: list[int] = []
    parameters: list[float] = []
    knots: list[float] = []
    coefficients: list[float] = []
    for profile in profiles:
        kind = type(profile)
        if kind.__call__ is not Profile.__call__ or kind.evaluate is not Profile.evaluate:
            return None
        for segment in profile._moving:
            code = segment.code()
            if code is None:
                return None
            row = code.parameters
            if code.kind == TABLE:
                row = (float(len(knots)), float(len(code.knots)), *row)
                knots.extend(code.knots)
                coefficients.extend(c for cubic in code.coefficients for c in cubic)
            kinds.append(code.kind)
            parameters.extend(row + (0.0,) * (_PARAMETERS - len(row)))
        starts.append(profile.start)
        first.append(len(kinds))
    numbers = [len(starts), len(kinds), len(knots), *starts, *first, *kinds, *parameters, *knots, *coefficients]
    return ProfileTable(np.array(numbers, dtype=float), len(starts))


def table_values(table: ProfileTable, times: FloatArray, *, at_rest: bool = False,
                 out: FloatArray | None = None) -> FloatArray:
    """Values, rates and second rates of encoded profiles at the times: the compiled kernel's call.

    Args:
        table: k encoded profiles (:func:`profile_table`).
        times: b times [s], shape (b,), float64.
        at_rest: Held at their values: the rates zero (the static equilibrium).
        out: Where to write them, shape (3, b, k), C-contiguous (default: a new array).

    Returns:
        Shape (3, b, k): value, rate, second rate.
    """
    if out is None:
        out = np.empty((3, len(times), table.n_profiles))
    _kernels()[1](table.array, times, at_rest, out)
    return out


def table_value(table: ProfileTable, t: float) -> Triple:
    """Value, rate and second rate of the first encoded profile of table at time t [s] (the kernel's scalar call)."""
    value: Triple = _kernels()[0](table.array, 0, float(t))
    return value


_KERNELS: list[Any] = []


def _kernels() -> list[Any]:
    """The kernels drives.profile_value and drives.profile_values, imported on first use (numba and the core)."""
    if not _KERNELS:
        from crane_pin.dynamics.elements.drives import profile_value, profile_values

        _KERNELS.extend((profile_value, profile_values))
    return _KERNELS


class Segment(ABC):
    """One additive piece of a drive profile: an offset f(t) that is zero before the segment starts."""

    type: ClassVar[str]
    """The segment's ``type`` in a scenario file."""

    @abstractmethod
    def __call__(self, t: float) -> Triple:
        """Offset, its velocity and its acceleration at time t [s] (plain floats)."""

    @abstractmethod
    def evaluate(self, t: FloatArray) -> ArrayTriple:
        """Offset, velocity and acceleration at every time of the array t [s] (vectorized)."""

    def code(self) -> SegmentCode | None:
        """The segment encoded for the compiled evaluation (:func:`profile_table`); None: it computes its own."""
        return None


class _Encoded(Segment):
    """A segment whose values are the compiled kernel's (drives.segment_value), from its :meth:`code`."""

    @abstractmethod
    def code(self) -> SegmentCode:
        """The segment's kind and numbers (:class:`SegmentCode`)."""

    @cached_property
    def _table(self) -> ProfileTable:
        table = profile_table((Profile((self,)),))
        assert table is not None
        return table

    def __call__(self, t: float) -> Triple:
        """Offset, velocity and acceleration at time t [s]."""
        return table_value(self._table, t)

    def evaluate(self, t: FloatArray) -> ArrayTriple:
        """Offset, velocity and acceleration at every time of t [s] (any shape)."""
        return _values_like(self._table, t)


def _values_like(table: ProfileTable, t: ArrayLike) -> ArrayTriple:
    """One encoded profile at the times t [s] (any shape): three arrays shaped like t."""
    times = np.asarray(t, dtype=float)
    values = table_values(table, np.ascontiguousarray(times.ravel()))
    shape = times.shape
    return values[0, :, 0].reshape(shape), values[1, :, 0].reshape(shape), values[2, :, 0].reshape(shape)


@dataclass(frozen=True)
class Hold(Segment):
    """A segment that adds nothing: the drive holds its start value."""

    type: ClassVar[str] = "hold"

    def __call__(self, t: float) -> Triple:
        """Return (0, 0, 0)."""
        return 0.0, 0.0, 0.0

    def evaluate(self, t: FloatArray) -> ArrayTriple:
        """Return three zero arrays shaped like t."""
        zero = np.zeros_like(t)
        return zero, zero.copy(), zero.copy()


@dataclass(frozen=True)
class _Ramp(_Encoded):
    """A rest-to-rest ramp by delta over t0..t0+T, shaped by a normalized function g(s), g(0) = 0, g(1) = 1.

    f = delta g(s),  df/dt = delta g'(s) / T,  d2f/dt2 = delta g''(s) / T^2,  s = (t - t0) / T for t0 < t < t0 + T;
    exactly (0, 0, 0) before and (delta, 0, 0) after.
    """

    kind: ClassVar[int]
    """CYCLOIDAL or POLY345."""
    t0: float
    """Start time [s]."""
    T: float
    """Duration [s], > 0."""
    delta: float
    """Change of the value over the ramp (drive units)."""
    _t1: float = field(init=False, repr=False, compare=False)
    _inv_T: float = field(init=False, repr=False, compare=False)
    _vel_scale: float = field(init=False, repr=False, compare=False)
    _acc_scale: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.T) and self.T > 0.0):
            raise ValueError(f"{type(self).__name__}: T must be finite and > 0, got {self.T!r}")
        object.__setattr__(self, "_t1", self.t0 + self.T)
        object.__setattr__(self, "_inv_T", 1.0 / self.T)
        object.__setattr__(self, "_vel_scale", self.delta / self.T)
        object.__setattr__(self, "_acc_scale", self.delta / (self.T * self.T))

    def code(self) -> SegmentCode:
        """(t0, t0 + T, 1/T, delta, delta/T, delta/T^2)."""
        return SegmentCode(self.kind, (self.t0, self._t1, self._inv_T, self.delta, self._vel_scale, self._acc_scale))


@dataclass(frozen=True)
class Cycloidal(_Ramp):
    """Cycloidal ramp: g(s) = s - sin(2 pi s) / (2 pi), g' = 1 - cos(2 pi s), g'' = 2 pi sin(2 pi s)."""

    type: ClassVar[str] = "cycloidal"
    kind: ClassVar[int] = CYCLOIDAL


@dataclass(frozen=True)
class Poly345(_Ramp):
    """3-4-5 polynomial ramp: g(s) = 10 s^3 - 15 s^4 + 6 s^5, g' = 30 s^2 (1-s)^2, g'' = 60 s (1-s)(1-2s)."""

    type: ClassVar[str] = "poly345"
    kind: ClassVar[int] = POLY345


@dataclass(frozen=True)
class Linear(_Encoded):
    """Constant velocity from t0 on: f = rate (t - t0) for t > t0, else 0."""

    type: ClassVar[str] = "linear"

    t0: float
    """Start time [s]."""
    rate: float
    """Velocity after t0 (drive units per [s])."""

    def code(self) -> SegmentCode:
        """(t0, rate)."""
        return SegmentCode(LINEAR, (self.t0, self.rate))


@dataclass(frozen=True)
class Step(_Encoded):
    """A jump at t0: f = delta for t >= t0, else 0; velocity and acceleration are 0."""

    type: ClassVar[str] = "step"

    t0: float
    """Time of the jump [s]."""
    delta: float
    """Height of the jump (drive units)."""

    def code(self) -> SegmentCode:
        """(t0, delta)."""
        return SegmentCode(STEP, (self.t0, self.delta))


@dataclass(frozen=True)
class Table(_Encoded):
    """Samples (time, value) interpolated linearly or by a not-a-knot cubic spline; held outside their range.

    On each interval [t_i, t_i+1] the offset is the cubic  f = ((c0 dt + c1) dt + c2) dt + c3,  dt = t - t_i
    (c0 = c1 = 0 for linear interpolation), so both interpolations share one evaluation. Before the first sample
    the value is the first sample's, after the last the last's, with zero rates; at t_i the interval that starts
    there is used (the last sample: the last interval's end).
    """

    type: ClassVar[str] = "table"

    file: Path
    """The CSV file the samples came from (for messages and the effective scenario)."""
    interpolation: str
    """``"linear"`` or ``"cubic"``."""
    times: tuple[float, ...]
    """Sample times [s], strictly increasing, at least 2."""
    values: tuple[float, ...]
    """Sample values (drive units), one per time."""
    _coefficients: tuple[tuple[float, float, float, float], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        x = np.asarray(self.times, dtype=float)
        y = np.asarray(self.values, dtype=float)
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"Table: interpolation must be one of {INTERPOLATIONS}, got {self.interpolation!r}")
        if x.ndim != 1 or x.shape != y.shape or x.size < 2 or not np.all(np.diff(x) > 0.0):
            raise ValueError("Table: need >= 2 samples with strictly increasing times")
        if self.interpolation == "cubic":
            from scipy.interpolate import CubicSpline  # here: scipy.interpolate costs a run 0.1-0.4 s to import

            coefficients = CubicSpline(x, y, bc_type="not-a-knot").c  # (4, n-1), highest power first
        else:
            coefficients = np.zeros((4, x.size - 1))
            coefficients[2] = np.diff(y) / np.diff(x)
            coefficients[3] = y[:-1]
        rows = [tuple(column) for column in coefficients.T.tolist()] + [(0.0, 0.0, 0.0, 0.0)]
        object.__setattr__(self, "_coefficients", tuple(rows))

    def code(self) -> SegmentCode:
        """(first value, last value), the sample times and the interval cubics."""
        return SegmentCode(TABLE, (float(self.values[0]), float(self.values[-1])), tuple(map(float, self.times)),
                           self._coefficients)


@dataclass(frozen=True)
class Profile:
    """A drive function of time: q_dr(t) = start + sum of the segments' offsets.

    Example:
        >>> p = Profile((Cycloidal(t0=1.0, T=3.0, delta=0.25),), start=0.35)
        >>> p(4.0)
        (0.6, 0.0, 0.0)
    """

    segments: tuple[Segment, ...]
    """The additive segments."""
    start: float = 0.0
    """Value before any segment starts (drive units), e.g. the joint's initial value."""
    _moving: tuple[Segment, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_moving", tuple(s for s in self.segments if not isinstance(s, Hold)))

    @cached_property
    def _table(self) -> ProfileTable | None:
        return profile_table((self,))

    def __call__(self, t: float) -> Triple:
        """Value, velocity and acceleration at time t [s] (plain floats)."""
        table = self._table
        if table is not None:
            return table_value(table, t)
        value = self.start
        velocity = 0.0
        acceleration = 0.0
        for segment in self._moving:
            f, df, ddf = segment(t)
            value += f
            velocity += df
            acceleration += ddf
        return value, velocity, acceleration

    def evaluate(self, t: ArrayLike) -> ArrayTriple:
        """Value, velocity and acceleration at every time of t [s].

        Args:
            t: Times [s], any shape.

        Returns:
            Three float arrays shaped like t.
        """
        table = self._table
        if table is not None:
            return _values_like(table, t)
        times = np.asarray(t, dtype=float)
        value = np.full_like(times, self.start)
        velocity = np.zeros_like(times)
        acceleration = np.zeros_like(times)
        for segment in self._moving:
            f, df, ddf = segment.evaluate(times)
            value += f
            velocity += df
            acceleration += ddf
        return value, velocity, acceleration


# Required and optional keys of each segment type ("type" itself is always required).
_SEGMENT_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "hold": ((), ()),
    "cycloidal": (("t0", "T", "delta"), ()),
    "poly345": (("t0", "T", "delta"), ()),
    "linear": (("t0", "rate"), ()),
    "step": (("t0", "delta"), ()),
    "table": (("file",), ("interpolation",)),
}
SEGMENT_TYPES = tuple(_SEGMENT_KEYS)


def read_table(path: Path, location: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Read a two-column CSV ``time,value`` (one header line allowed, blank lines and ``#`` comments skipped).

    Args:
        path: The CSV file.
        location: Start of an error message, e.g. ``forest.toml: [drives.j2] profile[0].file='lift.csv'``.

    Returns:
        (times [s], values): at least 2 samples, finite, times strictly increasing.

    Raises:
        ScenarioError: The file is missing or unreadable, or its content is invalid (the message names the line).
    """
    if not path.is_file():
        raise ScenarioError(f"{location}: file not found: {path}")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{location}: cannot read {path}: {exc}") from None
    times: list[float] = []
    values: list[float] = []
    header_allowed = True
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        fields = [item.strip() for item in text.split(",")]
        try:
            if len(fields) != 2:
                raise ValueError
            time, value = float(fields[0]), float(fields[1])
        except ValueError:
            if header_allowed:
                header_allowed = False
                continue
            raise ScenarioError(f"{location}: {path.name} line {number}: expected 'time,value', got {text!r}") from None
        header_allowed = False
        if not (math.isfinite(time) and math.isfinite(value)):
            raise ScenarioError(f"{location}: {path.name} line {number}: {text!r} is not finite")
        if times and not time > times[-1]:
            raise ScenarioError(
                f"{location}: {path.name} line {number}: time {time!r} does not increase (previous {times[-1]!r})"
            )
        times.append(time)
        values.append(value)
    if len(times) < 2:
        raise ScenarioError(f"{location}: {path.name}: needs at least 2 rows 'time,value', has {len(times)}")
    return tuple(times), tuple(values)


def parse_segments(
    raw: Sequence[Mapping[str, Any]], *, source: str, element: str, base_dir: Path
) -> tuple[Segment, ...]:
    """Validate the segments of a scenario's ``profile`` list and build them.

    Args:
        raw: The list of segment tables as read from TOML, e.g. ``[{type = "cycloidal", t0 = 1, T = 3, delta = 0.25}]``.
        source: The scenario file, for messages.
        element: The key holding the list, e.g. ``[drives.j2] profile``; messages name ``profile[i].key``.
        base_dir: Directory that relative table ``file`` paths are relative to (the scenario file's directory).

    Returns:
        The segments, in order.

    Raises:
        ScenarioError: One line naming source, element, key and value, e.g.
            ``forest.toml: [drives.j2] profile[0].T=-1.0: must be > 0``.
    """
    if isinstance(raw, str | bytes) or not isinstance(raw, Sequence):
        raise ScenarioError(f"{source}: {element}={raw!r}: must be a list of segment tables")
    segments: list[Segment] = []
    for index, item in enumerate(raw):
        here = f"{source}: {element}[{index}]"
        if not isinstance(item, Mapping):
            raise ScenarioError(f'{here}={item!r}: must be a table such as {{ type = "hold" }}')
        kind = item.get("type")
        if not isinstance(kind, str) or kind not in _SEGMENT_KEYS:  # (a list or table is unhashable)
            if "type" not in item:
                raise ScenarioError(f"{here}: missing key 'type' (one of {', '.join(SEGMENT_TYPES)})")
            raise ScenarioError(f"{here}.type={kind!r}: must be one of {', '.join(SEGMENT_TYPES)}")
        required, optional = _SEGMENT_KEYS[kind]
        for key in item:
            if key != "type" and key not in required and key not in optional:
                allowed = ", ".join(required + optional) or "none"
                raise ScenarioError(f"{here}.{key}={item[key]!r}: unknown key for type {kind!r} (allowed: {allowed})")
        for key in required:
            if key not in item:
                raise ScenarioError(f"{here}: missing key '{key}' for type {kind!r}")

        segments.append(_build_segment(kind, item, here, base_dir))
    return tuple(segments)


def _build_segment(kind: str, item: Mapping[str, Any], here: str, base_dir: Path) -> Segment:
    """Build one segment whose keys are checked; ``here`` starts the error messages (``file: element[i]``)."""

    def number(key: str, minimum: float | None = None) -> float:
        return checked_float(item[key], f"{here}.{key}={item[key]!r}", minimum=minimum, exclusive=True)

    if kind in ("cycloidal", "poly345"):
        ramp = Cycloidal if kind == "cycloidal" else Poly345
        t0, duration, delta = number("t0"), number("T", 0.0), number("delta")
        try:  # delta / T^2 overflows (or T^2 underflows to 0) for a T of 1e-200 s
            segment = ramp(t0=t0, T=duration, delta=delta)
            finite = math.isfinite(segment._acc_scale)
        except ArithmeticError:
            finite = False
        if not finite:
            raise ScenarioError(f"{here}.T={item['T']!r}: too short: the acceleration delta/T^2 is not a finite number")
        return segment
    if kind == "linear":
        return Linear(t0=number("t0"), rate=number("rate"))
    if kind == "step":
        return Step(t0=number("t0"), delta=number("delta"))
    if kind == "table":
        return _parse_table(item, here, base_dir)
    return Hold()


def _parse_table(item: Mapping[str, Any], here: str, base_dir: Path) -> Table:
    """Build a Table segment from its scenario entry (``here`` starts the error messages)."""
    file = item["file"]
    if not isinstance(file, str) or not file:
        raise ScenarioError(f"{here}.file={file!r}: must be a non-empty path string")
    interpolation = item.get("interpolation", "linear")
    if interpolation not in INTERPOLATIONS:
        raise ScenarioError(f"{here}.interpolation={interpolation!r}: must be one of {', '.join(INTERPOLATIONS)}")
    path = base_dir / file
    times, values = read_table(path, f"{here}.file={file!r}")
    return Table(file=path, interpolation=interpolation, times=times, values=values)
