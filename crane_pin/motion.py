"""A measured or planned motion of the driven joints (``crane-pin loads --motion``), and its smoothing spline.

A motion file holds the time and one column per driven joint (the scenario's prescribed drives), in the joints' own
coordinates ([rad] or [m], absolute values like the results' ``q``):

- CSV: a header row ``time,<joint>,<joint>,...`` and one row per sample. A column may also be named as the CSV
  export names it (``joints/j2/position [rad]``, ``q/j2 [rad]``): a trailing ``[unit]`` and the ``joints/<j>/position``
  or ``q/<j>`` wrapping are dropped. Blank lines and ``#`` comments are skipped.
- HDF5: a dataset ``time`` and, per driven joint, a 1-D dataset ``<joint>`` or ``joints/<joint>/position`` (so a
  crane-pin results file is a motion file; its other datasets are ignored). Other top-level 1-D datasets are an error
  (a misspelled joint).

Velocities and accelerations are the derivatives of a smoothing spline of degree k (FITPACK's, by
``scipy.interpolate.make_splrep``): the spline with the fewest knots whose residual

    sum_i (q_i - s(t_i))^2 <= n sigma^2

where sigma [rad] or [m] is ``--smooth``, the r.m.s. deviation allowed between the samples and the spline (about
the measurement noise). The default sigma = 0 interpolates the samples (planned motions, a results file's q).
The default degree k = 5 (quintic: continuous jerk); k = 3 is the other choice. A polynomial of degree <= k is a
spline without interior knots whose residual is zero, so it is reproduced exactly with its derivatives, whatever
sigma. Outside the samples' time range the position is held with zero velocity and acceleration.

Without ``--smooth``, ``crane-pin loads --motion`` warns of a joint whose samples' acceleration is mostly noise
(:func:`noise_estimates`): the scatter sigma of the samples about a smooth motion is estimated from their fourth
differences D4 q, which a smooth motion keeps near h^4 d^4q/dt^4 while white noise gives them the variance
70 sigma^2 (robustly: sigma = median |D4 q| / (0.6745 sqrt(70))). At the sample spacing h the noise adds
6 sigma^2 / h^4 to the mean square of the second differences D2 q / h^2; where that is more than half of it, the
acceleration is noise-dominated.
"""

from __future__ import annotations

import csv
import math
import re
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import h5py
import numpy as np
from scipy.interpolate import BSpline, PPoly, make_splrep

from .errors import ScenarioError
from .profiles import ArrayTriple, FloatArray, Segment, Triple

__all__ = [
    "Motion",
    "NoiseEstimate",
    "SplineSegment",
    "noise_estimates",
    "read_motion",
    "smoothing_spline",
    "DEFAULT_SMOOTH",
    "DEFAULT_ORDER",
    "ORDERS",
    "NOISE_DOMINATED",
]

DEFAULT_SMOOTH = 0.0
"""Default r.m.s. deviation sigma between the samples and the spline [rad] or [m]: 0 interpolates."""
DEFAULT_ORDER = 5
"""Default degree of the smoothing spline (quintic)."""
ORDERS = (3, 5)
"""The spline degrees offered (odd degrees: the smoothing splines of FITPACK's recommendation)."""

NOISE_DOMINATED = 0.5
"""Share of the second differences' mean square above which the noise dominates the acceleration [-]."""
_MAD_TO_SIGMA = 0.6744897501960817  # median |x| of a standard normal x: median |D4 e| = 0.6745 sqrt(70) sigma

_UNIT = re.compile(r"\s*\[[^\]]*\]\s*$")
_WRAPPED = re.compile(r"^(?:joints/(?P<a>[^/]+)/position|q/(?P<b>[^/]+))$")


@dataclass(frozen=True)
class Motion:
    """Samples of the driven joints' positions over time.

    Attributes:
        source: The file the samples came from (for messages).
        times: Sample times [s], shape (n,), strictly increasing, finite, >= 0.
        joints: Joint names, one per column.
        positions: Joint positions [rad] or [m], shape (n, k).
    """

    source: str
    times: np.ndarray
    joints: tuple[str, ...]
    positions: np.ndarray

    def check(self, driven: Sequence[str], order: int) -> None:
        """The columns are exactly the driven joints, and the samples are enough for the spline of degree ``order``.

        Args:
            driven: The scenario's driven (prescribed) joints.
            order: Degree of the smoothing spline.

        Raises:
            ScenarioError: An unknown joint, a missing driven joint, or too few samples (one line).
        """
        unknown = [name for name in self.joints if name not in driven]
        if unknown:
            raise ScenarioError(f"{self.source}: column {unknown[0]!r}: not a driven joint of the scenario "
                                f"(driven joints: {', '.join(driven) or 'none'})")
        missing = [name for name in driven if name not in self.joints]
        if missing:
            raise ScenarioError(f"{self.source}: driven joint {missing[0]!r}: no column for it (every driven joint "
                                f"needs one: {', '.join(driven)})")
        if len(self.times) < order + 1:
            raise ScenarioError(f"{self.source}: {len(self.times)} samples: a spline of degree {order} needs at "
                                f"least {order + 1}")


def _joint_name(column: str) -> str:
    """``joints/j2/position [rad]`` -> ``j2``; ``q/j2`` -> ``j2``; ``j2`` -> ``j2``."""
    name = _UNIT.sub("", column.strip())
    match = _WRAPPED.match(name)
    return (match.group("a") or match.group("b")) if match else name


def _checked(source: str, times: np.ndarray, joints: list[str], positions: np.ndarray, rows: Sequence[str]) -> Motion:
    """Check the samples (finite, times increasing and >= 0, no joint twice) and build the Motion.

    ``rows[i]`` names sample i in messages (``line 7`` of a CSV file, ``sample 6`` of an HDF5 dataset).
    """
    for k, name in enumerate(joints):
        if name in joints[:k]:
            raise ScenarioError(f"{source}: column {name!r}: appears twice")
    values = np.column_stack([times, positions])
    bad = np.argwhere(~np.isfinite(values))
    if bad.size:
        row, column = (int(i) for i in bad[0])
        label = "time" if column == 0 else joints[column - 1]
        raise ScenarioError(f"{source}: {rows[row]}, column {label!r}: {float(values[row, column])!r} is not finite")
    if len(times) and times[0] < 0.0:
        raise ScenarioError(f"{source}: {rows[0]}, column 'time': {float(times[0])!r}: must be >= 0 [s]")
    steps = np.flatnonzero(np.diff(times) <= 0.0)
    if steps.size:
        i = int(steps[0]) + 1
        raise ScenarioError(f"{source}: {rows[i]}, column 'time': {float(times[i])!r} does not increase "
                            f"(previous {float(times[i - 1])!r})")
    return Motion(source, times, tuple(joints), positions)


def _read_csv(path: Path) -> Motion:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read the motion file: {exc}") from None
    rows = [(number, row) for number, row in enumerate(csv.reader(text.splitlines()), start=1)
            if row and any(cell.strip() for cell in row) and not row[0].lstrip().startswith("#")]
    if not rows:
        raise ScenarioError(f"{path}: empty motion file (expected a header 'time,<joint>,...' and samples)")
    header_line, header = rows[0]
    names = [_joint_name(cell) for cell in header]
    if not names or names[0] != "time" or len(names) < 2:
        raise ScenarioError(f"{path}: line {header_line}: the header must be 'time,<joint>,...', got "
                            f"{','.join(header)!r}")
    data = np.empty((len(rows) - 1, len(names)))
    for i, (number, row) in enumerate(rows[1:]):
        if len(row) != len(names):
            raise ScenarioError(f"{path}: line {number}: {len(row)} columns, the header has {len(names)}")
        for j, cell in enumerate(row):
            try:
                data[i, j] = float(cell)
            except ValueError:
                raise ScenarioError(f"{path}: line {number}, column {names[j]!r}: {cell.strip()!r} is not a "
                                    "number") from None
    lines = [f"line {number}" for number, _ in rows[1:]]
    return _checked(str(path), data[:, 0], names[1:], data[:, 1:], lines)


def _read_hdf5(path: Path, driven: Sequence[str]) -> Motion:
    try:
        with h5py.File(path, "r") as h5:
            if "time" not in h5 or not isinstance(h5["time"], h5py.Dataset):
                raise ScenarioError(f"{path}: no dataset 'time' (a motion file needs time and one dataset per joint)")
            times = np.asarray(h5["time"][()], dtype=float).reshape(-1)
            joints: list[str] = []
            columns: list[np.ndarray] = []
            for name, item in h5.items():
                if name == "time" or not isinstance(item, h5py.Dataset):
                    continue
                if item.ndim != 1:
                    continue  # q, v, a of a results file: the joints are read from joints/<j>/position
                joints.append(name)
                columns.append(np.asarray(item[()], dtype=float))
            for name in driven:
                key = f"joints/{name}/position"
                if name not in joints and key in h5:
                    joints.append(name)
                    columns.append(np.asarray(h5[key][()], dtype=float).reshape(-1))
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the motion file: {' '.join(str(exc).split())}") from None
    for name, column in zip(joints, columns, strict=True):
        if column.shape != times.shape:
            raise ScenarioError(f"{path}: dataset {name!r}: {column.size} samples, 'time' has {times.size}")
    positions = np.column_stack(columns) if columns else np.zeros((len(times), 0))
    return _checked(str(path), times, joints, positions, [f"sample {i}" for i in range(len(times))])


def read_motion(path: str | Path, driven: Sequence[str] = ()) -> Motion:
    """Read a motion file (CSV, or HDF5 by its ``.h5``/``.hdf5`` suffix or content); see the module docstring.

    Args:
        path: The file.
        driven: The driven joints (an HDF5 results file's ``joints/<j>/position`` datasets are read for these).

    Returns:
        The samples.

    Raises:
        ScenarioError: A missing or unreadable file, a malformed header or row, a NaN, a time that does not increase
            (one line naming the file, the row and the column).
    """
    file = Path(path)
    if not file.is_file():
        raise ScenarioError(f"{file}: motion file not found")
    if file.suffix.lower() in (".h5", ".hdf5") or h5py.is_hdf5(file):
        return _read_hdf5(file, driven)
    return _read_csv(file)


@dataclass(frozen=True)
class NoiseEstimate:
    """How much of the acceleration that a joint's samples give is their noise (module docstring).

    Attributes:
        joint: The joint (the motion's column).
        sigma: The samples' scatter about a smooth motion, r.m.s. [rad] or [m].
        spacing: The median sample spacing h [s].
        acceleration: The r.m.s. acceleration the scatter makes at that spacing, sqrt(6) sigma / h^2 [rad/s^2] or
            [m/s^2].
        share: Its part of the mean square of the second differences D2 q / h^2 [-], in [0, 1].
    """

    joint: str
    sigma: float
    spacing: float
    acceleration: float
    share: float

    @property
    def dominated(self) -> bool:
        """Whether the noise is more than ``NOISE_DOMINATED`` of the acceleration's mean square."""
        return self.share > NOISE_DOMINATED


def noise_estimates(motion: Motion) -> list[NoiseEstimate]:
    """The noise of each joint's samples and its share of their acceleration (module docstring).

    Args:
        motion: The samples; a joint needs at least 5 of them (a fourth difference), and one that holds still (no
            second differences) has no estimate.

    Returns:
        One estimate per joint that has one, in the motion's column order.
    """
    if len(motion.times) < 5:
        return []
    spacing = float(np.median(np.diff(motion.times)))
    out = []
    for joint, column in zip(motion.joints, motion.positions.T, strict=True):
        power = float(np.mean((np.diff(column, 2) / spacing**2) ** 2))
        if not power > 0.0:
            continue
        sigma = float(np.median(np.abs(np.diff(column, 4)))) / (_MAD_TO_SIGMA * math.sqrt(70.0))
        noise = 6.0 * sigma**2 / spacing**4
        out.append(NoiseEstimate(joint, sigma, spacing, math.sqrt(noise), min(noise / power, 1.0)))
    return out


def smoothing_spline(times: np.ndarray, values: np.ndarray, *, smooth: float, order: int) -> BSpline:
    """The smoothing spline of one joint's samples (see the module docstring).

    Args:
        times: Sample times [s], shape (n,), strictly increasing.
        values: Positions [rad] or [m], shape (n,).
        smooth: sigma, the r.m.s. deviation allowed between samples and spline [rad] or [m] (0: interpolation).
        order: Degree k of the spline (3 or 5).

    Returns:
        The spline s(t); ``s(t, nu)`` is its nu-th derivative.
    """
    if order not in ORDERS:
        raise ScenarioError(f"--order {order!r}: must be one of {', '.join(map(str, ORDERS))}")
    if not (math.isfinite(smooth) and smooth >= 0.0):
        raise ScenarioError(f"--smooth {smooth!r}: must be a finite number >= 0 [rad] or [m]")
    origin = float(values[0])  # fitted as increments: a joint that holds still has exactly zero derivatives
    increments = make_splrep(times, np.asarray(values, dtype=float) - origin, k=order, s=len(times) * smooth**2)
    return BSpline(increments.t, increments.c + origin, order)  # the B-splines sum to one


@dataclass(frozen=True)
class SplineSegment(Segment):
    """A drive profile segment that follows a spline s(t) of absolute joint positions: offset f = s(t) - base.

    ``base`` is the drive's start value (the profile adds it back), so the drive's position is s(t) itself. Outside
    the spline's time range the offset is held at its end value with zero velocity and acceleration. The scalar call
    (the integrators' hot path) evaluates the spline's piecewise polynomial by Horner's rule, :meth:`evaluate` the
    same polynomial by scipy (a joint that holds still gets exactly zero derivatives, which the sum of the
    B-splines' derivatives gives only to rounding).
    """

    type: ClassVar[str] = "spline"

    spline: BSpline
    """s(t) [rad] or [m]."""
    base: float
    """The drive's start value [rad] or [m]."""
    start: float
    """First sample time [s]."""
    stop: float
    """Last sample time [s]."""
    _pieces: PPoly = field(init=False, repr=False, compare=False)
    _breaks: list[float] = field(init=False, repr=False, compare=False)
    _coefficients: list[list[float]] = field(init=False, repr=False, compare=False)
    _ends: tuple[float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pieces = PPoly.from_spline(self.spline)
        object.__setattr__(self, "_pieces", pieces)
        object.__setattr__(self, "_breaks", pieces.x.tolist())
        object.__setattr__(self, "_coefficients", pieces.c.T.tolist())  # per interval, highest power first
        ends = self.spline(np.array([self.start, self.stop]))
        object.__setattr__(self, "_ends", (float(ends[0]) - self.base, float(ends[1]) - self.base))

    def __call__(self, t: float) -> Triple:
        """Offset, velocity and acceleration at time t [s] (plain floats)."""
        if t < self.start:
            return self._ends[0], 0.0, 0.0
        if t > self.stop:
            return self._ends[1], 0.0, 0.0
        breaks = self._breaks
        i = min(max(bisect_right(breaks, t) - 1, 0), len(self._coefficients) - 1)
        dt = t - breaks[i]
        value = velocity = acceleration = 0.0
        for c in self._coefficients[i]:  # Horner for s, s' and s''
            acceleration = acceleration * dt + 2.0 * velocity
            velocity = velocity * dt + value
            value = value * dt + c
        return value - self.base, velocity, acceleration

    def evaluate(self, t: FloatArray) -> ArrayTriple:
        """Vectorized :meth:`__call__`."""
        inside = (t >= self.start) & (t <= self.stop)
        clipped = np.clip(t, self.start, self.stop)
        value = self._pieces(clipped) - self.base
        velocity = np.where(inside, self._pieces(clipped, 1), 0.0)
        acceleration = np.where(inside, self._pieces(clipped, 2), 0.0)
        return value, velocity, acceleration
