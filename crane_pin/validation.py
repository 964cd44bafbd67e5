"""Checks of a scenario against its model, made before a run starts (issue 9).

This module sits above the model and the scenario (it reads both); the checks on plain values that their parsers
make themselves (an inertia that is that of a body) are in :mod:`crane_pin.checks`, below them.

- :func:`check_initial_limits`: ``[initial] q`` (and ``guess``) values lie within the joints' ``<limit>``.
- :func:`check_payload_mass`: the ``[payload]`` and ``[load]`` masses are loads a crane of the model's mass lifts.
- :func:`check_drive_limits`: the reference q_dr(t) of every prescribed and flexible drive stays within its joint's
  limits over the whole run, evaluated on a dense grid plus the segments' end points.

Each raises a one-line :class:`~crane_pin.errors.ScenarioError` naming the file, the element and the value.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from crane_pin.checks import mass_ratio_problem
from crane_pin.errors import ScenarioError
from crane_pin.model import CraneModel
from crane_pin.profiles import Segment, Table
from crane_pin.scenario import Scenario

__all__ = [
    "joint_limits",
    "check_initial_limits",
    "check_drive_limits",
    "check_payload_mass",
    "LIMIT_TOLERANCE",
    "PROFILE_SAMPLES",
]

LIMIT_TOLERANCE = 1e-9
"""Slack of the joint-limit checks [rad] or [m]: a value that starts exactly at its limit is within it."""

PROFILE_SAMPLES = 10_001
"""Points of the dense grid over [t_start, duration] on which drive references are checked (plus end points)."""


def joint_limits(crane: CraneModel, joint: str) -> tuple[float, float] | None:
    """The (lower, upper) position limits of a URDF joint, or None (no <limit>, continuous, or not a URDF joint).

    ``lower == upper`` (URDF's defaults 0, 0 when ``<limit>`` gives only effort and velocity, as many published
    models do, e.g. example-robot-data's double pendulum) would lock the joint; it is read as "no position limits".
    """
    info = crane.description.joints.get(joint)
    if info is None or info.lower is None or info.upper is None or info.lower == info.upper:
        return None
    return info.lower, info.upper


def check_initial_limits(scenario: Scenario, crane: CraneModel) -> None:
    """``[initial] q`` and ``[initial] guess`` values lie within their joints' limits.

    Unknown joint names are left to the System, which names them.

    Args:
        scenario: The scenario.
        crane: Its model.

    Raises:
        ScenarioError: ``file: [initial] q.j2=5.0: outside the limits [-1, 1.5] of joint 'j2'``.
    """
    for key, values in (("q", scenario.initial.q), ("guess", scenario.initial.guess)):
        for joint, value in values.items():
            limits = joint_limits(crane, joint)
            if limits is not None and not limits[0] - LIMIT_TOLERANCE <= value <= limits[1] + LIMIT_TOLERANCE:
                raise ScenarioError(
                    f"{scenario.source_of('initial', key, joint)}: [initial] {key}.{joint}={value!r}: outside the "
                    f"limits [{limits[0]:g}, {limits[1]:g}] of joint {joint!r} ({crane.source})"
                )


def check_payload_mass(scenario: Scenario, crane: CraneModel) -> None:
    """The ``[payload]`` and ``[load]`` masses are loads the model's crane can lift (:func:`mass_ratio_problem`).

    Args:
        scenario: The scenario.
        crane: Its model (its own mass, without the scenario's payload and load).

    Raises:
        ScenarioError: ``file: [payload] mass=1e+30 kg: 1.3e+26 times the crane's own mass ...``.
    """
    for section, spec in (("payload", scenario.payload), ("load", scenario.load)):
        if spec is None:
            continue
        problem = mass_ratio_problem(spec.mass, crane.total_mass)
        if problem is not None:
            raise ScenarioError(
                f"{scenario.source_of(section, 'mass')}: [{section}] mass={spec.mass:g} kg: {problem} ({crane.source})"
            )


def _segment_times(segment: Segment) -> list[float]:
    """Where a segment's shape changes: ramp and step start/end times, table knots."""
    if isinstance(segment, Table):
        return list(segment.times)
    times = [float(getattr(segment, "t0", np.nan))]
    if hasattr(segment, "T"):
        times.append(float(segment.t0 + segment.T))  # type: ignore[attr-defined]
    return times


def check_drive_limits(
    scenario: Scenario, crane: CraneModel, starts: Mapping[str, float], t_start: float = 0.0
) -> None:
    """The reference of every prescribed and flexible drive stays within its joint's limits over the run.

    q_dr(t) = start + sum of the segments is evaluated on ``PROFILE_SAMPLES`` points over [t_start, duration] and at
    every segment end point inside that range (where a ramp turns or a step jumps), so a limit crossed between two
    grid points of a short ramp is still found.

    Args:
        scenario: The scenario.
        crane: Its model.
        starts: The drive's start value per joint (the joint's initial value) [rad] or [m].
        t_start: The run's start time [s].

    Raises:
        ScenarioError: ``file: [drives.j4] profile: reaches q=-0.5 at t=12 s, outside the limits [0, 2] of joint
            'j4'``.
    """
    end = float(scenario.duration)
    for joint, spec in scenario.drives.items():
        limits = joint_limits(crane, joint)
        if spec.kind == "force" or limits is None or joint not in starts:
            continue
        extra = [t for segment in spec.segments for t in _segment_times(segment) if t_start <= t <= end]
        times = np.unique(np.concatenate((np.linspace(t_start, end, PROFILE_SAMPLES), extra)))
        value, _, _ = spec.profile(starts[joint]).evaluate(times)
        low, high = limits
        bad = np.flatnonzero(~((value >= low - LIMIT_TOLERANCE) & (value <= high + LIMIT_TOLERANCE)))
        if bad.size:
            i = int(bad[0])
            raise ScenarioError(
                f"{scenario.source_of('drives', joint)}: [drives.{joint}] profile: reaches q={value[i]:.6g} at "
                f"t={times[i]:.6g} s, "
                f"outside the limits [{low:g}, {high:g}] of joint {joint!r} (start value {starts[joint]:.6g}; "
                f"{crane.source})"
            )
