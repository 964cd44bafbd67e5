"""Drives on joint coordinates: prescribed, flexible and force drives (PHYSICS.md section 5).

The drive functions are profiles (crane_pin/profiles.py). Their segments' arithmetic is the kernel
:func:`segment_value`, and :func:`profile_values` evaluates k encoded profiles at b times in one call
(profiles.profile_table encodes them once per Drives; a profile that computes its own values, such as a controller's,
is called in Python: :func:`evaluate_profiles`). The flexible and force drive loads, the URDF joint damping and their
generalized forces, energy and powers are one kernel (:func:`drive_loads`), and the power of all drives another
(:func:`delivered_power`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ...profiles import CYCLOIDAL, LINEAR, POLY345, STEP, Profile, ProfileTable, profile_table, table_values
from ..jit import kernel

__all__ = ["Drive", "Drives", "DriveLoads", "evaluate_profiles", "drive_loads", "delivered_power", "profile_value",
           "profile_values", "segment_value"]

# Below this many times, scalar profile calls beat the vectorized ones (profiles that are not encoded: a
# controller's): 4 profiles took about 4.5 us a time by scalar calls and 115-155 us a batch of 4 to 64 times
# vectorized (numpy's overhead, not the arithmetic).
_SCALAR_BATCH = 32
_TWO_PI = 2.0 * math.pi


@kernel
def segment_value(kind: int, p: np.ndarray, t: float, knots: np.ndarray,
                  coefficients: np.ndarray) -> tuple[float, float, float]:
    """Offset, rate and second rate of one encoded segment at t [s] (profiles.SegmentCode: kind, numbers p).

    ramps, s = (t - t0) / T for t0 < t < t1 = t0 + T (before: 0; from t1 on: delta, at zero rates):
        f = delta g(s), df/dt = (delta / T) g'(s), d2f/dt2 = (delta / T^2) g''(s);
        cycloidal g = s - sin(2 pi s) / (2 pi), g' = 1 - cos(2 pi s), g'' = 2 pi sin(2 pi s);
        3-4-5 g = 10 s^3 - 15 s^4 + 6 s^5, g' = 30 s^2 (1 - s)^2, g'' = 60 s (1 - s)(1 - 2 s)
    linear:  f = rate (t - t0), df/dt = rate for t > t0, else 0
    step:    f = delta for t >= t0, else 0; zero rates
    table:   the cubic of the interval [t_i, t_i+1) that holds t (the last sample: the last interval), dt = t - t_i:
             f = ((c0 dt + c1) dt + c2) dt + c3, df/dt = (3 c0 dt + 2 c1) dt + c2, d2f/dt2 = 6 c0 dt + 2 c1;
             the first value before the first sample and the last after the last, at zero rates
    """
    if kind == CYCLOIDAL or kind == POLY345:
        if t <= p[0]:
            return 0.0, 0.0, 0.0
        if t >= p[1]:
            return p[3], 0.0, 0.0
        s = (t - p[0]) * p[2]
        if kind == CYCLOIDAL:
            angle = _TWO_PI * s
            g, dg, ddg = s - math.sin(angle) / _TWO_PI, 1.0 - math.cos(angle), _TWO_PI * math.sin(angle)
        else:
            r = 1.0 - s
            g, dg, ddg = s * s * s * (10.0 + s * (6.0 * s - 15.0)), 30.0 * s * s * r * r, 60.0 * s * r * (1.0 - 2.0 * s)
        return p[3] * g, p[4] * dg, p[5] * ddg
    if kind == LINEAR:
        if t > p[0]:
            return p[1] * (t - p[0]), p[1], 0.0
        return 0.0, 0.0, 0.0
    if kind == STEP:
        return (p[1] if t >= p[0] else 0.0), 0.0, 0.0
    start, count = int(p[0]), int(p[1])  # a table: its knots and cubics
    if t < knots[start]:
        return p[2], 0.0, 0.0
    if t > knots[start + count - 1]:
        return p[3], 0.0, 0.0
    low, high = 0, count  # the first knot after t (bisect right), then its interval, the last one at most
    while low < high:
        middle = (low + high) // 2
        if t < knots[start + middle]:
            high = middle
        else:
            low = middle + 1
    i = start + min(low - 1, count - 2)
    c0, c1, c2, c3 = coefficients[i, 0], coefficients[i, 1], coefficients[i, 2], coefficients[i, 3]
    dt = t - knots[i]
    return ((c0 * dt + c1) * dt + c2) * dt + c3, (3.0 * c0 * dt + 2.0 * c1) * dt + c2, 6.0 * c0 * dt + 2.0 * c1


@kernel
def _decoded(table: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The fields of an encoded table (profiles.ProfileTable.array): starts, first, kinds, parameters, knots, cubics."""
    k, n_segments, m = int(table[0]), int(table[1]), int(table[2])
    at = 4 + 2 * k + n_segments
    parameters = table[at:at + 6 * n_segments].reshape((n_segments, 6))
    at += 6 * n_segments
    return (table[3:3 + k], table[3 + k:4 + 2 * k], table[4 + 2 * k:4 + 2 * k + n_segments], parameters,
            table[at:at + m], table[at + m:at + 5 * m].reshape((m, 4)))


@kernel
def _profile_at(starts: np.ndarray, first: np.ndarray, kinds: np.ndarray, parameters: np.ndarray,
                knots: np.ndarray, coefficients: np.ndarray, j: int, t: float) -> tuple[float, float, float]:
    """Profile j at t [s]: q_dr = start + the sum of its segments' offsets (:func:`segment_value`, in their order)."""
    value, rate, second = starts[j], 0.0, 0.0
    for segment in range(int(first[j]), int(first[j + 1])):
        f, df, ddf = segment_value(int(kinds[segment]), parameters[segment], t, knots, coefficients)
        value += f
        rate += df
        second += ddf
    return value, rate, second


@kernel
def profile_value(table: np.ndarray, j: int, t: float) -> tuple[float, float, float]:
    """Value, rate and second rate of the encoded profile j (profiles.ProfileTable.array) at t [s]."""
    starts, first, kinds, parameters, knots, coefficients = _decoded(table)
    return _profile_at(starts, first, kinds, parameters, knots, coefficients, j, t)


@kernel
def profile_values(table: np.ndarray, times: np.ndarray, at_rest: bool, out: np.ndarray) -> None:
    """The values of k encoded profiles (profiles.ProfileTable.array) at b times into out (3, b, k).

    out[0], out[1], out[2]: value, rate, second rate (:func:`profile_value`); at_rest: the rates zero. A time
    equal to the one before it (a Jacobian's columns) copies that one's values.
    """
    starts, first, kinds, parameters, knots, coefficients = _decoded(table)
    for i in range(times.shape[0]):
        t = times[i]
        for j in range(starts.shape[0]):
            if i > 0 and t == times[i - 1]:
                value, rate, second = out[0, i - 1, j], out[1, i - 1, j], out[2, i - 1, j]
            else:
                value, rate, second = _profile_at(starts, first, kinds, parameters, knots, coefficients, j, t)
                if at_rest:
                    rate = second = 0.0
            out[0, i, j] = value
            out[1, i, j] = rate
            out[2, i, j] = second


@dataclass(frozen=True)
class Drive:
    """One drive on a 1-DOF joint.

    Attributes:
        joint: Joint name.
        kind: "prescribed", "flexible" or "force".
        idx_q: Index of the joint in q.
        idx_v: Index of the joint in v.
        profile: The drive function: the joint position [rad] or [m] of prescribed and flexible drives (their
            reference), the force [N] or torque [N m] of force drives.
        stiffness: Drive stiffness k_d [N/m] or [N m/rad] (flexible).
        damping: Drive damping c_d [N s/m] or [N m s/rad] (flexible).
    """

    joint: str
    kind: str
    idx_q: int
    idx_v: int
    profile: Profile
    stiffness: float = 0.0
    damping: float = 0.0


def evaluate_profiles(profiles: Sequence[Profile], times: np.ndarray, *, at_rest: bool = False,
                      out: np.ndarray | None = None, table: ProfileTable | None = None) -> np.ndarray:
    """Values, rates and second rates of several profiles at several times, each time once.

    Encoded profiles (``table``: profiles.profile_table of the profiles) are one call of :func:`profile_values`.
    Else a few times are scalar calls; a batch at one time (a Jacobian's columns) is one scalar call per profile,
    spread over the batch; other batches are the profiles' vectorized evaluations.

    Args:
        profiles: k profiles.
        times: b times [s], float64.
        at_rest: Held at their values: the rates zero (the static equilibrium).
        out: Where to write them, shape (3, b, k), C-contiguous (default: a new array).
        table: The profiles encoded, or None (they are called).

    Returns:
        Shape (3, b, k): value, rate, second rate (C-contiguous when new).
    """
    b, k = len(times), len(profiles)
    if not k:
        return np.zeros((3, b, 0)) if out is None else out
    if table is not None:
        return table_values(table, times, at_rest=at_rest, out=out)
    if b < _SCALAR_BATCH:
        values = _scalar_values(profiles, times.tolist()).reshape(3, b, k)
        if out is None:
            out = values
        else:
            out[...] = values
    elif times[0] == times[-1] and bool((times == times[0]).all()):
        if out is None:
            out = np.empty((3, b, k))
        out[...] = _scalar_values(profiles, [float(times[0])]).reshape(3, 1, k)
    else:
        if out is None:
            out = np.empty((3, b, k))
        for j, profile in enumerate(profiles):
            out[:, :, j] = profile.evaluate(times)
    if at_rest:
        out[1:] = 0.0
    return out


def _scalar_values(profiles: Sequence[Profile], times: list[float]) -> np.ndarray:
    """The profiles at the times by scalar calls: values, then rates, then second rates, shape (3 b k,)."""
    values, rates, second_rates = zip(*[profile(t) for t in times for profile in profiles], strict=True)
    return np.array(values + rates + second_rates)


class DriveLoads(NamedTuple):
    """The flexible and force drives of one evaluation, and the URDF joint damping's power.

    Attributes:
        reference: Position, velocity and acceleration of the flexible drives' references, shape (3, b, nFl).
        error: q_dr - q and dq_dr/dt - dq/dt of the flexible drives, shape (2, b, nFl).
        flexible: Flexible drive loads [N] or [N m], shape (b, nFl).
        force: Force drive loads [N] or [N m], shape (b, nFo).
        profiles: The profiles of the flexible, then the force drives at the times, shape (3, b, nFl + nFo)
            (reference and force are views of it).
        dissipation: Power of the flexible drives' dampers and the joint damping [W], shape (b,).
        elastic_energy: Energy in the flexible drives' springs [J], shape (b,).
        power: Power the flexible and force drives deliver [W], shape (b,).
    """

    reference: np.ndarray
    error: np.ndarray
    flexible: np.ndarray
    force: np.ndarray
    profiles: np.ndarray
    dissipation: np.ndarray
    elastic_energy: np.ndarray
    power: np.ndarray


@kernel
def drive_loads(q: np.ndarray, v: np.ndarray, profiles: np.ndarray, index: np.ndarray, params: np.ndarray,
                n_flexible: int, error: np.ndarray, flexible: np.ndarray, dissipation: np.ndarray,
                elastic_energy: np.ndarray, power: np.ndarray, joint_tau: np.ndarray) -> None:
    """The drive loads and the joint damping as generalized forces, with their powers and energy, per state.

    flexible:  tau = k_d (q_dr - q) + c_d (dq_dr/dt - dq/dt), energy k_d (q_dr - q)^2 / 2, damper power
               c_d (dq_dr/dt - dq/dt)^2, delivered power tau dq_dr/dt (the actuator moves the spring's reference end)
    force:     tau = F(t), delivered power F dq/dt
    damping:   tau = -c dq/dt (URDF <dynamics damping>), dissipated power c (dq/dt)^2

    Args:
        q: Configurations, shape (b, nq).
        v: Velocities, shape (b, nv).
        profiles: The flexible, then the force drives' profiles (value, rate, second rate), shape (3, b, nd).
        index: [idx_q, idx_v] of each flexible drive, force drive (idx_q unused), then damped joint, shape (r, 2).
        params: [k_d, c_d] of each flexible drive, [0, 0] of each force drive, [0, c] of each damped joint,
            shape (r, 2).
        n_flexible: How many of the nd drives are flexible (the first).
        error: q_dr - q and dq_dr/dt - dq/dt, shape (2, b, nFl) (written).
        flexible: Flexible drive loads [N] or [N m], shape (b, nFl) (written).
        dissipation: [W], shape (b,) (written).
        elastic_energy: [J], shape (b,) (written).
        power: Delivered by the flexible and force drives [W], shape (b,) (written).
        joint_tau: Generalized forces, shape (b, nv) (written).
    """
    n_drives = profiles.shape[2]
    for i in range(q.shape[0]):
        joint_tau[i] = 0.0
        dissipated = 0.0
        stored = 0.0
        delivered = 0.0
        for k in range(n_flexible):
            j = index[k, 1]
            position_error = profiles[0, i, k] - q[i, index[k, 0]]
            rate_error = profiles[1, i, k] - v[i, j]
            load = params[k, 0] * position_error + params[k, 1] * rate_error
            error[0, i, k], error[1, i, k], flexible[i, k] = position_error, rate_error, load
            joint_tau[i, j] += load
            stored += params[k, 0] * (position_error * position_error)
            dissipated += params[k, 1] * (rate_error * rate_error)
            delivered += load * profiles[1, i, k]
        for k in range(n_flexible, n_drives):
            j = index[k, 1]
            joint_tau[i, j] += profiles[0, i, k]
            delivered += profiles[0, i, k] * v[i, j]
        for k in range(n_drives, index.shape[0]):
            j = index[k, 1]
            joint_tau[i, j] -= params[k, 1] * v[i, j]
            dissipated += v[i, j] * v[i, j] * params[k, 1]
        dissipation[i] = dissipated
        elastic_energy[i] = 0.5 * stored
        power[i] = delivered


@kernel
def delivered_power(prescribed_load: np.ndarray, motion: np.ndarray, drive_power: np.ndarray,
                    winch_power: np.ndarray, out: np.ndarray) -> None:
    """Power the drives and winches deliver: sum_k tau_k dq_dr,k/dt (prescribed) + the others' [W], per state.

    Args:
        prescribed_load: Loads of the prescribed drives [N] or [N m], shape (b, nP).
        motion: Position, velocity and acceleration of the prescribed drives, shape (3, b, nP).
        drive_power: Power of the flexible and force drives [W], shape (b,).
        winch_power: Power of the winches [W], shape (b,).
        out: Shape (b,) (written).
    """
    for i in range(out.shape[0]):
        total = 0.0
        for k in range(prescribed_load.shape[1]):
            total += prescribed_load[i, k] * motion[1, i, k]
        out[i] = total + drive_power[i] + winch_power[i]


class Drives:
    """The drives of a scenario, grouped by kind, evaluated for a batch of b states; parameters only.

    prescribed:  q_j = q_dr(t)  (eliminated: q, v, a of the joint are known functions of time)
    flexible:    tau_j = k_d (q_dr(t) - q_j) + c_d (dq_dr/dt - dq_j/dt)
    force:       tau_j = F(t)
    """

    def __init__(self, drives: Sequence[Drive]) -> None:
        """Group the drives.

        Args:
            drives: The drives, at most one per joint.
        """
        self.all = tuple(drives)
        self.prescribed = tuple(d for d in self.all if d.kind == "prescribed")
        self.flexible = tuple(d for d in self.all if d.kind == "flexible")
        self.force = tuple(d for d in self.all if d.kind == "force")
        self.prescribed_v = np.array([d.idx_v for d in self.prescribed], dtype=int)
        self.prescribed_q = np.array([d.idx_q for d in self.prescribed], dtype=int)
        self.flexible_v = np.array([d.idx_v for d in self.flexible], dtype=int)
        self.flexible_q = np.array([d.idx_q for d in self.flexible], dtype=int)
        self.force_v = np.array([d.idx_v for d in self.force], dtype=int)
        self.k = np.array([d.stiffness for d in self.flexible])
        self.c = np.array([d.damping for d in self.flexible])
        self._prescribed_profiles = [d.profile for d in self.prescribed]
        self._loaded_profiles = [d.profile for d in self.flexible + self.force]  # the kernel's profiles, in order
        # the prescribed profiles encoded (derivative.unpack_profiled), or None: a profile computes its own values
        self.prescribed_table = profile_table(self._prescribed_profiles)
        self._loaded_table = profile_table(self._loaded_profiles)
        self._motions: dict[int, tuple[bytes, np.ndarray]] = {}  # b -> (times, motion): prescribed_motion's memo

    def prescribed_motion(self, times: np.ndarray, *, at_rest: bool = False) -> np.ndarray:
        """Position, velocity and acceleration of the prescribed joints, shape (3, b, nP) (at_rest: v = a = 0).

        The last motion of each batch size is kept, for its times: an implicit solver's Newton iterations evaluate
        the same times again (Radau's stages, a Jacobian's columns). The result is shared: read it, do not write it.
        """
        if at_rest:
            return evaluate_profiles(self._prescribed_profiles, times, at_rest=True, table=self.prescribed_table)
        key = times.tobytes()
        kept = self._motions.get(len(times))
        if kept is not None and kept[0] == key:
            return kept[1]
        motion = evaluate_profiles(self._prescribed_profiles, times, table=self.prescribed_table)
        if len(self._motions) > 8:
            self._motions.clear()
        self._motions[len(times)] = (key, motion)
        return motion

    def profiles_changed(self) -> None:
        """Forget the kept motions: a drive's profile was extended (crane_pin/control)."""
        self._motions.clear()

    def kernel_arrays(self, damped: np.ndarray | None = None,
                      damping: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The index and parameters of :func:`drive_loads`: the flexible drives, the force drives, the damped joints.

        Args:
            damped: Indices in v of the joints with URDF damping, shape (r,).
            damping: Their damping c [N (m) s/(rad|m)], shape (r,).
        """
        damped = np.zeros(0, dtype=int) if damped is None else np.asarray(damped, dtype=int)
        damping = np.zeros(0) if damping is None else np.asarray(damping, dtype=float)
        index = [(d.idx_q, d.idx_v) for d in self.flexible] + [(-1, d.idx_v) for d in self.force]
        index += [(-1, int(j)) for j in damped]
        params = [(d.stiffness, d.damping) for d in self.flexible] + [(0.0, 0.0)] * len(self.force)
        params += [(0.0, float(c)) for c in damping]
        return (np.array(index, dtype=np.int64).reshape(-1, 2), np.array(params, dtype=float).reshape(-1, 2))

    def outputs(self, b: int) -> DriveLoads:
        """Fresh arrays for the loads of b states (:meth:`evaluate` writes them)."""
        n_flexible = len(self.flexible)
        profiles = np.zeros((3, b, len(self._loaded_profiles)))
        return DriveLoads(profiles[:, :, :n_flexible], np.zeros((2, b, n_flexible)), np.zeros((b, n_flexible)),
                          profiles[0, :, n_flexible:], profiles, np.zeros(b), np.zeros(b), np.zeros(b))

    def reference(self, times: np.ndarray, loads: DriveLoads, *, at_rest: bool = False) -> None:
        """The flexible and force drives' profiles at the times into loads.profiles (in Python, once per time).

        Args:
            times: Times [s], shape (b,).
            loads: The arrays to write (:meth:`outputs`).
            at_rest: The flexible drives' references held at their values at ``times`` (dq_dr/dt = 0).
        """
        evaluate_profiles(self._loaded_profiles, times, at_rest=at_rest, out=loads.profiles, table=self._loaded_table)

    def evaluate(self, q: np.ndarray, v: np.ndarray, loads: DriveLoads, joint_tau: np.ndarray, index: np.ndarray,
                 params: np.ndarray) -> None:
        """Flexible and force drive loads (and the joint damping of :meth:`kernel_arrays`) into loads and joint_tau.

        The profiles are those in loads.profiles (:meth:`reference`).

        Args:
            q: Configurations, shape (b, nq).
            v: Velocities, shape (b, nv).
            loads: The arrays to write (:meth:`outputs`).
            joint_tau: The generalized forces [N] or [N m], shape (b, nv) (written).
            index: The kernel's index (:meth:`kernel_arrays`).
            params: The kernel's parameters.
        """
        drive_loads(q, v, loads.profiles, index, params, len(self.flexible), loads.error, loads.flexible,
                    loads.dissipation, loads.elastic_energy, loads.power, joint_tau)

    def loads(self, times: np.ndarray, q: np.ndarray, v: np.ndarray, *, at_rest: bool = False) -> DriveLoads:
        """Flexible and force drive loads for the states (q, v), shapes (b, nq), (b, nv) (new arrays).

        at_rest: the flexible drives' references held at their values at ``times`` (dq_dr/dt = 0).
        """
        loads = self.outputs(len(times))
        index, params = self.kernel_arrays()
        self.reference(times, loads, at_rest=at_rest)
        self.evaluate(np.ascontiguousarray(q), np.ascontiguousarray(v), loads, np.zeros((len(times), v.shape[1])),
                      index, params)
        return loads

    def elastic_energy(self, loads: DriveLoads) -> np.ndarray:
        """Energy in the flexible drives' springs [J], shape (b,)."""
        return loads.elastic_energy

    def dissipation(self, loads: DriveLoads) -> np.ndarray:
        """Power dissipated in the flexible drives' dampers (and the joint damping, when given) [W], shape (b,)."""
        return loads.dissipation

    def power(self, loads: DriveLoads, motion: np.ndarray, v: np.ndarray, prescribed_load: np.ndarray) -> np.ndarray:
        """Power the drives deliver [W], shape (b,).

        Prescribed: load * dq_dr/dt; flexible: tau * dq_dr/dt (the actuator moves the spring's reference end);
        force: F * dq/dt (in loads.power).
        """
        out = np.empty(len(prescribed_load))
        delivered_power(np.ascontiguousarray(prescribed_load), np.ascontiguousarray(motion), loads.power,
                        np.zeros(len(out)), out)
        return out
