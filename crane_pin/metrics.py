"""Scalar metrics of one run, for the summary table of a parameter study.

Each metric is a function of a :class:`~crane_pin.results.Results` that returns named values (columns of the
summary); :func:`case_metrics` evaluates the declared ones, the same function for a run just finished and for a case
file read back from disk. A metric whose datasets a run does not have gives no columns (the summary leaves the cell
empty). The seat acceleration is taken in the seat's own axes (``points/seat/acceleration_local``, x fore-aft,
y lateral, z vertical) when the run wrote them, else in world axes (``points/seat/acceleration``).

| metric | columns | unit |
|---|---|---|
| ``seat_acceleration_peak`` | ``seat_peak`` = max_t abs(a); ``seat_peak_x``, ``_y``, ``_z`` of each axis | [m/s^2] |
| ``seat_acceleration_rms`` | ``seat_rms`` = sqrt(mean_t abs(a)^2), ``seat_rms_x``, ``_y``, ``_z`` (raw) | [m/s^2] |
| ``iso2631`` | ``a_wx``, ``a_wy``, ``a_wz``, ``a_v`` (ISO 2631-1 weighted r.m.s., vector sum) | [m/s^2] |
|  | ``vdv_x``, ``vdv_y``, ``vdv_z`` (vibration dose values) | [m/s^1.75] |
| ``drive_load_peak`` | ``drive_load_peak.<joint>`` = max_t abs(drives/<joint>/load) | [N] or [N m] |
| ``normal_force_peak`` | ``normal_force_peak.<joint>`` = max_t joints/<joint>/normal_force | [N] |
| ``rope_tension_peak`` | ``rope_tension_peak.<rope>`` = max_t ropes/<rope>/tension | [N] |
| ``rope_sway_peak`` | ``rope_sway_peak.<rope>``: peak angle of the rope to the vertical | [deg] |
| ``dissipated_energy`` | ``dissipated_energy`` = energy/dissipated at the end minus at the start | [J] |

The ISO 2631-1 values are the run's attribute ``seat_comfort`` when present, else computed
(:func:`crane_pin.comfort.seat_comfort_values`); the rope sway is :func:`peak_sway`. The seat is the run's comfort point
(attribute ``comfort_point``, the scenario's ``[outputs] comfort_point``, default ``seat``). No plotting library
is imported: a Dask worker that evaluates metrics does not load matplotlib.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from crane_pin.comfort import comfort_dataset, seat_comfort_values
from crane_pin.results import Results

__all__ = ["METRICS", "DEFAULT_METRICS", "case_metrics", "unknown_metrics"]

_ISO_KEYS = ("a_wx", "a_wy", "a_wz", "a_v", "vdv_x", "vdv_y", "vdv_z")


def _seat(results: Results) -> np.ndarray | None:
    """The comfort point's acceleration (n, 3) [m/s^2], its own axes preferred; None without one."""
    name = comfort_dataset(results)
    return results[name] if name in results and len(results[name]) else None


def seat_acceleration_peak(results: Results) -> dict[str, float]:
    """Peak of the seat acceleration's magnitude and of each axis [m/s^2]."""
    seat = _seat(results)
    if seat is None:
        return {}
    out = {"seat_peak": float(np.max(np.linalg.norm(seat, axis=1)))}
    out.update({f"seat_peak_{axis}": float(np.max(np.abs(seat[:, i]))) for i, axis in enumerate("xyz")})
    return out


def seat_acceleration_rms(results: Results) -> dict[str, float]:
    """Unweighted r.m.s. of the seat acceleration over the samples, magnitude and per axis [m/s^2]."""
    seat = _seat(results)
    if seat is None:
        return {}
    squares = np.mean(seat * seat, axis=0)
    out = {"seat_rms": float(np.sqrt(np.sum(squares)))}
    out.update({f"seat_rms_{axis}": float(np.sqrt(squares[i])) for i, axis in enumerate("xyz")})
    return out


def iso2631(results: Results) -> dict[str, float]:
    """ISO 2631-1 weighted r.m.s. values a_wx, a_wy, a_wz, a_v [m/s^2] and VDVs [m/s^1.75] of the seat."""
    values = seat_comfort_values(results)
    if values is None:
        return {}
    return {key: float(values[key]) for key in _ISO_KEYS if key in values}


def _peaks(results: Results, prefix: str, leaf: str, column: str, absolute: bool) -> dict[str, float]:
    """``column.<element>`` = the peak of ``<prefix>/<element>/<leaf>`` for each element that has it."""
    out = {}
    for element in results.group(prefix):
        name = f"{prefix}/{element}/{leaf}"
        if name in results and len(results[name]):
            values = results[name]
            out[f"{column}.{element}"] = float(np.max(np.abs(values) if absolute else values))
    return out


def drive_load_peak(results: Results) -> dict[str, float]:
    """Peak absolute load of each drive [N] or [N m]."""
    return _peaks(results, "drives", "load", "drive_load_peak", absolute=True)


def normal_force_peak(results: Results) -> dict[str, float]:
    """Peak effective normal force of each friction joint [N]."""
    return _peaks(results, "joints", "normal_force", "normal_force_peak", absolute=False)


def rope_tension_peak(results: Results) -> dict[str, float]:
    """Peak tension of each rope [N]."""
    return _peaks(results, "ropes", "tension", "rope_tension_peak", absolute=False)


def rope_sway_peak(results: Results) -> dict[str, float]:
    """Peak angle of each rope to the vertical [deg]."""
    out = {}
    for rope in results.group("ropes"):
        name = f"ropes/{rope}/sway"
        if name in results and len(results[name]):
            out[f"rope_sway_peak.{rope}"] = peak_sway(results[name])
    return out


def peak_sway(sway: np.ndarray) -> float:
    """Peak angle of a rope to the vertical [deg] from its sway angles.

    With theta_xz = atan2(u_x, -u_z) and theta_yz = atan2(u_y, -u_z) of the rope direction u (a hanging rope has
    -u_z > 0), the angle to the vertical is theta = arctan(sqrt(tan^2 theta_xz + tan^2 theta_yz)).

    Args:
        sway: Sway angles [rad], shape (n, 2).

    Returns:
        max over the samples of theta [deg] (0 for no samples).
    """
    if len(sway) == 0:
        return 0.0
    tangent = np.hypot(np.tan(sway[:, 0]), np.tan(sway[:, 1]))
    return math.degrees(float(np.max(np.arctan(tangent))))


def dissipated_energy(results: Results) -> dict[str, float]:
    """Energy dissipated over the run (friction, dampers) [J]."""
    name = "energy/dissipated"
    if name not in results or not len(results[name]):
        return {}
    energy = results[name]
    return {"dissipated_energy": float(energy[-1] - energy[0])}


METRICS: Mapping[str, Callable[[Results], dict[str, float]]] = {
    "seat_acceleration_peak": seat_acceleration_peak,
    "seat_acceleration_rms": seat_acceleration_rms,
    "iso2631": iso2631,
    "drive_load_peak": drive_load_peak,
    "normal_force_peak": normal_force_peak,
    "rope_tension_peak": rope_tension_peak,
    "rope_sway_peak": rope_sway_peak,
    "dissipated_energy": dissipated_energy,
}
"""Metric name -> function of a Results returning its columns (module docstring)."""

DEFAULT_METRICS: tuple[str, ...] = (
    "seat_acceleration_peak",
    "seat_acceleration_rms",
    "iso2631",
    "drive_load_peak",
    "normal_force_peak",
    "rope_tension_peak",
    "dissipated_energy",
)


def unknown_metrics(names: Sequence[str]) -> list[str]:
    """The names that are not metrics of :data:`METRICS`."""
    return [name for name in names if name not in METRICS]


def case_metrics(results: Results, names: Sequence[str] = DEFAULT_METRICS) -> dict[str, float]:
    """The declared metrics of one run, as summary columns.

    Args:
        results: The run (just finished, or read back from its case file: the values are the same bit for bit).
        names: Metric names (:data:`METRICS`), in column order.

    Returns:
        Column name -> value, in the order of ``names`` and of the elements.

    Raises:
        KeyError: A name is not a metric (check with :func:`unknown_metrics` first).
    """
    out: dict[str, float] = {}
    for name in names:
        out.update(METRICS[name](results))
    return out
