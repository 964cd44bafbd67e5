"""Tipping stability: the moments of the crane's weight about the tipping lines (PHYSICS.md section 2).

The tipping lines are the edges of the support polygon, the convex hull of the unilateral supports' ground anchors
seen from above. About an edge through s with unit direction u (counter-clockwise, so that the inside is on the
left), a body of mass m at c with acceleration a contributes

    M = -u . ((c - s) x m (g - a))            [N m],  > 0: restoring (it presses the inside down)

and the stability margin of the edge is the ratio of the restoring to the overturning moments, sum of M > 0 over
sum of -M for M < 0 (infinite without overturning moments). The crane is stable while the smallest margin over the
edges, the critical tipping line, stays above 1: at 1 the supports off that edge carry nothing (all support moments
about the edge vanish), so it lifts off there. The rated-load convention of EN 12999 / ISO 4305 asks for a margin
of at least 1 / 0.75 under the rated load.

The results' stability/margin is the static one (a = 0: the weights in the current configuration), the classic
stability check; with the accelerations, the margin of a crane that has begun to tip stays at 1 (the d'Alembert
forces balance about the edge), which says nothing more.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CranePinError

__all__ = [
    "TIPPING_TILT",
    "SupportPolygon",
    "TipOver",
    "TippedOver",
    "TippingMonitor",
    "tipping_monitor",
]


def _hull(points: np.ndarray) -> np.ndarray:
    """Indices of the convex hull of 2-D points, counter-clockwise (Andrew's monotone chain), shape (h,)."""
    order = np.lexsort((points[:, 1], points[:, 0]))

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    lower: list[int] = []
    for k in order:
        while len(lower) >= 2 and cross(points[lower[-2]], points[lower[-1]], points[k]) <= 1e-12:
            lower.pop()
        lower.append(int(k))
    upper: list[int] = []
    for k in order[::-1]:
        while len(upper) >= 2 and cross(points[upper[-2]], points[upper[-1]], points[k]) <= 1e-12:
            upper.pop()
        upper.append(int(k))
    return np.array(lower[:-1] + upper[:-1], dtype=int)


class SupportPolygon:
    """The tipping lines of a set of ground contacts and the margins of a crane's loads about them.

    Args:
        anchors: Ground anchors of the unilateral supports in world axes [m], shape (n, 3).
        gravity: Gravity [m/s^2], shape (3,).
    """

    def __init__(self, anchors: np.ndarray, gravity: np.ndarray) -> None:
        anchors = np.asarray(anchors, dtype=float).reshape(-1, 3)
        self.gravity = np.asarray(gravity, dtype=float)
        self.corners = _hull(anchors[:, :2]) if len(anchors) >= 3 else np.zeros(0, dtype=int)
        self.valid = len(self.corners) >= 3
        start = anchors[self.corners]
        end = np.roll(start, -1, axis=0)
        direction = end - start
        direction[:, 2] = 0.0
        self.start = start
        self.direction = direction / np.linalg.norm(direction, axis=1, keepdims=True).clip(min=1e-300)
        self.edges = np.stack([self.corners, np.roll(self.corners, -1)], axis=1)  # support indices per edge

    def moments(self, mass: np.ndarray, position: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        """M of every body about every edge [N m], shape (b, edges, bodies).

        Args:
            mass: Body masses [kg], shape (m,).
            position: Body CoM positions [m], shape (b, m, 3).
            acceleration: Body CoM accelerations [m/s^2], shape (b, m, 3).
        """
        load = mass[:, None] * (self.gravity - acceleration)  # (b, m, 3)
        lever = position[:, None, :, :] - self.start[None, :, None, :]  # (b, e, m, 3)
        u = self.direction[None, :, None, :]
        # -u . (r x F) = -(u x r) . F
        u_cross_r = np.stack([u[..., 1] * lever[..., 2] - u[..., 2] * lever[..., 1],
                              u[..., 2] * lever[..., 0] - u[..., 0] * lever[..., 2],
                              u[..., 0] * lever[..., 1] - u[..., 1] * lever[..., 0]], axis=-1)
        return -(u_cross_r * load[:, None, :, :]).sum(axis=-1)

    def margin(self, mass: np.ndarray, position: np.ndarray, acceleration: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The smallest margin over the edges and the critical edge (the moments of :meth:`moments`, in a kernel).

        Args:
            mass: Body masses [kg], shape (m,).
            position: Body CoM positions [m], shape (b, m, 3).
            acceleration: Body CoM accelerations [m/s^2], shape (b, m, 3).

        Returns:
            (margin [-], shape (b,); index of the critical edge in :attr:`edges`, shape (b,)).
        """
        b = len(position)
        margin, edge = np.empty(b), np.empty(b, dtype=np.int64)
        _compiled_margins()(np.ascontiguousarray(mass, dtype=float), np.ascontiguousarray(position, dtype=float),
                            np.ascontiguousarray(acceleration, dtype=float), self.gravity, self.start,
                            self.direction, margin, edge)
        return margin, edge


def _margins(mass: np.ndarray, position: np.ndarray, acceleration: np.ndarray, gravity: np.ndarray,
             start: np.ndarray, direction: np.ndarray, margin: np.ndarray, edge: np.ndarray) -> None:
    """The kernel of :meth:`SupportPolygon.margin`: the margins of every state, with numpy's nan rules.

    Per edge M = -(u x (c - s)) . m (g - a) of each body, summed into the restoring (M > 0) and the overturning (-M,
    M < 0) moments; their ratio (inf without overturning, or with a nan moment); its minimum over the edges and the
    first edge that has it (a nan ratio is the minimum, as numpy's argmin takes it).
    """
    for i in range(position.shape[0]):
        best, best_edge = math.inf, 0
        for e in range(start.shape[0]):
            ux, uy, uz = direction[e, 0], direction[e, 1], direction[e, 2]
            restoring, overturning, finite = 0.0, 0.0, True
            for j in range(mass.shape[0]):
                rx, ry, rz = position[i, j, 0] - start[e, 0], position[i, j, 1] - start[e, 1], \
                    position[i, j, 2] - start[e, 2]
                fx = mass[j] * (gravity[0] - acceleration[i, j, 0])
                fy = mass[j] * (gravity[1] - acceleration[i, j, 1])
                fz = mass[j] * (gravity[2] - acceleration[i, j, 2])
                moment = -((uy * rz - uz * ry) * fx + (uz * rx - ux * rz) * fy + (ux * ry - uy * rx) * fz)
                if moment > 0.0:
                    restoring += moment
                elif moment < 0.0:
                    overturning -= moment
                elif moment != moment:
                    finite = False
            ratio = restoring / overturning if finite and overturning > 0.0 else math.inf
            if ratio < best or (ratio != ratio and best == best):
                best, best_edge = ratio, e
        margin[i], edge[i] = best, best_edge


@cache
def _compiled_margins() -> Callable[..., None]:
    """:func:`_margins` as a numba kernel, made on first use (charts and reading results need no numba)."""
    from .dynamics.jit import kernel

    return kernel(_margins)


# ---------------------------------------------------------------------------------------------------------------------
# The tip-over event (docs/contact.md, "Tip-over")

TIPPING_TILT = math.radians(5.0)
"""Tilt about the critical tipping line past which a crane in its tipping phase has tipped over [rad] (5 deg)."""

TIME_TOL = 1e-6
"""How closely the margin's crossing of 1 and the tilt's crossing of :data:`TIPPING_TILT` are located [s]."""


@dataclass(frozen=True)
class TipOver:
    """A located tip-over.

    Attributes:
        time: When the tilt about the line passed :data:`TIPPING_TILT` [s].
        line: The critical tipping line, e.g. ``"o4-o2"`` (the two supports at its ends).
        margin_since: Since when the static margin has been below 1 without a break [s].
        lifted_since: Since when every support off the line has been lifted off [s].
        margin: The static margin at the event [-].
    """

    time: float
    line: str
    margin_since: float
    lifted_since: float
    margin: float

    def message(self) -> str:
        """The one line a run prints: ``tips over about LINE at t = ... s (margin < 1 since t = ... s)``."""
        return f"tips over about {self.line} at t = {self.time:.3f} s (margin < 1 since t = {self.margin_since:.3f} s)"

    def attrs(self, on_tipping: str) -> dict[str, Any]:
        """The results attributes of the event (docs/results.md): ``ended``, ``tipping_time``, ``tipping_line`` ...

        With ``on_tipping = "continue"`` the samples after the event are kept and ``unphysical_after`` says from
        when they are not physical.
        """
        out: dict[str, Any] = {
            "ended": "tipped",
            "tipping_time": self.time,
            "tipping_line": self.line,
            "tipping_margin_since": self.margin_since,
            "tipping_lifted_since": self.lifted_since,
            "stopped": self.message(),
        }
        if on_tipping == "continue":
            out["unphysical_after"] = self.time
            out["stopped"] = (f"{self.message()}; the run went on (on_tipping = \"continue\"): nothing after "
                              f"t = {self.time:.3f} s is physical, the chassis has no contact with the ground")
        return out


class TippedOver(CranePinError):
    """The crane tipped over (:class:`TipOver`); ``results`` holds the samples (to the event, or to the end).

    Attributes:
        results: The samples written (``attrs["ended"] == "tipped"``).
        path: The results file, or None for a run without ``output``.
        event: The tip-over.
    """

    def __init__(self, message: str, results: Any, path: Path | None, event: TipOver) -> None:
        super().__init__(message)
        self.results = results
        self.path = path
        self.event = event


class TippingMonitor:
    """Watches a run's accepted steps for the margin's first crossing of 1 and for a tip-over.

    A tip-over about the critical tipping line L (the edge of the support polygon with the smallest static margin)
    is the first time t at which, in one tipping phase,

    1. every unilateral support off L has lifted off, and none has landed again since (the phase starts when the
       last of them lifts off: a pad that lands again ends the phase, so a rocking crane never tips);
    2. the static margin about L is below 1 (the weights in the current configuration, load included, turn the
       crane further over L);
    3. the tilt theta of the supports' body about L, relative to its start orientation R0,
       theta = u_L . log3(R R0^T) [rad] (> 0 over L), grew over the last accepted step and passes
       :data:`TIPPING_TILT` (about 0.4 m of lift at the far outriggers of the loader crane: far beyond any rocking).

    Contacts change only at the integrator's located events (``stepper.events``), so the pads' states are read from
    them; margin and tilt are evaluated at the end of each accepted step, and the crossings (margin 1, tilt
    :data:`TIPPING_TILT`) are located on the step's dense output by Brent's method to :data:`TIME_TOL`.

    Args:
        system: The system of the run.
        t0: The start time [s].
        x0: The start state.
        warn: Called once with a line when the margin first falls below 1.
    """

    def __init__(self, system: Any, t0: float, x0: np.ndarray, warn: Any = None) -> None:
        import pinocchio as pin
        from scipy.optimize import brentq  # (0.24 s of CPU on its first import: here, before the run's clock starts,
        # not at the first crossing or pad event, which locate with it too: crane_pin.integrators.EventStepper)

        asm = system.assembly
        self.system, self.warn = system, warn
        model = asm.model
        supports = asm.supports
        self.polygon = SupportPolygon(supports.anchors[supports.pads], model.gravity.linear)
        self.n_pads = supports.n_pads
        self.pad_names = tuple(supports.names[k] for k in supports.pads)
        self.pad_joints = np.asarray(asm.points.joints[asm.support_rows.rows])[supports.pads]
        heavy = [j for j in range(1, model.njoints) if model.inertias[j].mass > 0.0]
        self.body_joints = np.array(heavy, dtype=int)
        self.body_mass = np.array([model.inertias[j].mass for j in heavy])
        self.body_lever = np.array([model.inertias[j].lever for j in heavy]).reshape(-1, 3)
        # The static moments M_em = -u_e . ((c_m - s_e) x W_m) of the weights W_m = m_m g about the edges (s_e, u_e)
        # are M_em = s_e . (W_m x u_e) - a_em . c_m, with the arms a_em = W_m x u_e and the centres
        # c_m = R_m lever_m + t_m: linear in the body's oMi buffer p_m (R column-major, then t), a_em . c_m =
        # sum_k A_mek p_mk. The constant part and A, once.
        weight = self.body_mass[:, None] * self.polygon.gravity[None, :]
        arms = np.cross(weight[None, :, :], self.polygon.direction[:, None, :])  # (e, m, 3)
        self._static = (arms * self.polygon.start[:, None, :]).sum(axis=-1).T.copy()  # (m, e)
        lever = np.concatenate([self.body_lever, np.ones((len(heavy), 1))], axis=1)  # (m, 4): [lever, 1]
        self._moment_rows = np.einsum("emr,mc->mecr", arms, lever).reshape(len(heavy), -1, 12)  # (m, e, 12)
        self.lines = [f"{self.pad_names[a]}-{self.pad_names[b]}" for a, b in self.polygon.edges]
        self._off_line = [np.array([p not in edge for p in range(self.n_pads)], dtype=bool)
                          for edge in self.polygon.edges]  # per edge: the pads off it
        self._pin, self._brentq = pin, brentq
        placement = system.joint_placements(t0, x0)
        self.start_rotation = {int(j): _rotation(placement, int(j)) for j in set(self.pad_joints.tolist())}
        self.contact = np.asarray(system.contact_function(t0, x0)) > 0.0
        self.seen = 0  # events of the stepper read so far
        self.t_old = float(t0)
        self.warned: float | None = None  # when the margin first fell below 1
        self.below_since: float | None = None
        self.margin_old = self._state(t0, x0)[0]
        if self.margin_old < 1.0:  # (an explicit start past the tipping load)
            self.below_since = self.warned = float(t0)
        self.phase: tuple[int, float, float] | None = None  # (edge, all off it lifted since [s], last tilt [rad])
        self.event: TipOver | None = None
        self.valid = self.polygon.valid

    def _state(self, t: float, x: np.ndarray, edge: int | None = None) -> tuple[float, int, float]:
        """(static margin, critical edge, tilt about that edge [rad]) at (t, x); ``edge`` fixes the edge."""
        placements, margin, k = self._margin(t, x, edge)
        return margin, k, self._tilt(placements, k)

    def _margin(self, t: float, x: np.ndarray, edge: int | None = None) -> tuple[np.ndarray, float, int]:
        """(the joints' placements, static margin, critical edge) at (t, x); ``edge`` fixes the edge.

        The bodies' moments from the joints' placements of the closed configuration (the closure's own, with
        loops: System.joint_placements), one product with the precomputed rows of their static moments.
        """
        placements = self.system.joint_placements(t, x)  # (njoints, 12)
        placement = placements[self.body_joints][:, :, None]  # (m, 12, 1)
        moments = self._static - (self._moment_rows @ placement)[:, :, 0]  # (m, e): SupportPolygon.moments at a = 0
        restoring = np.maximum(moments, 0.0).sum(axis=0).tolist()
        overturning = np.maximum(-moments, 0.0).sum(axis=0).tolist()
        ratio = [r / o if o > 0.0 else math.inf for r, o in zip(restoring, overturning, strict=True)]
        k = min(range(len(ratio)), key=ratio.__getitem__) if edge is None else edge
        return placements, float(ratio[k]), k

    def _tilt(self, placements: np.ndarray, k: int) -> float:
        """The tilt theta = u_L . log3(R R0^T) [rad] of the supports' body about edge k (> 0 over it)."""
        joint = int(self.pad_joints[self.polygon.edges[k][0]])
        turn = self._pin.log3(_rotation(placements, joint) @ self.start_rotation[joint].T)
        return float(self.polygon.direction[k] @ turn)

    def _crossing(self, stepper: Any, t_old: float, t: float, value: Any, level: float) -> float:
        """The time in [t_old, t] where value(t, x(t)) - level changes sign, on the step's dense output."""

        def f(s: float) -> float:
            return value(s, stepper.interpolate(np.array([s]))[0]) - level

        a, b = f(t_old), f(t)
        if a * b > 0.0 or t <= t_old:
            return t
        return float(self._brentq(f, t_old, t, xtol=TIME_TOL))

    def restarted(self) -> None:
        """The run goes on with a new stepper (a control instant), whose located events start anew."""
        self.seen = 0

    def check(self, stepper: Any) -> float | None:
        """After an accepted step: the pads' events, the margin, the phase; the tip-over time, if it came.

        Returns:
            The time of the tip-over inside this step [s], or None (also after an earlier one).
        """
        if self.event is not None or not self.valid:
            return None
        t, x = float(stepper.t), np.asarray(stepper.x)
        events = getattr(stepper, "events", [])
        for _, k, direction in events[self.seen :]:
            if k < self.n_pads:
                self.contact[k] = direction > 0
        self.seen = len(events)
        placements, margin, edge = self._margin(t, x)  # (the tilt only while every pad off the edge is lifted)
        t_old = self.t_old
        if margin < 1.0 and self.margin_old >= 1.0:
            crossing = self._crossing(stepper, t_old, t, lambda s, y: self._margin(s, y)[1], 1.0)
            self.below_since = crossing
            if self.warned is None:
                self.warned = crossing
                if self.warn is not None:
                    self.warn(f"t = {crossing:.3f} s: the static stability margin fell below 1 about "
                              f"{self.lines[edge]} (the crane's weight turns it over that line)")
        elif margin >= 1.0:
            self.below_since = None
        self.t_old, self.margin_old = t, margin
        if self.contact[self._off_line[edge]].any():
            self.phase = None
            return None
        tilt = self._tilt(placements, edge)
        if self.phase is None or self.phase[0] != edge:
            self.phase = (edge, t, tilt)
            return None
        _, lifted, last = self.phase
        self.phase = (edge, lifted, tilt)
        if tilt <= last or margin >= 1.0 or tilt < TIPPING_TILT or self.below_since is None:
            return None
        when = self._crossing(stepper, t_old, t, lambda s, y: self._state(s, y, edge)[2], TIPPING_TILT)
        when = max(when, self.below_since)  # the tilt may pass first, on a crane thrown over by its motion
        self.event = TipOver(when, self.lines[edge], self.below_since, lifted, margin)
        return when


def _rotation(placements: np.ndarray, joint: int) -> np.ndarray:
    """The world rotation R of a joint from placements (njoints, 12) laid out as DataViews.placement, a new (3, 3)."""
    return placements[joint, :9].reshape(3, 3).T.copy()


def tipping_monitor(system: Any, t0: float, x0: np.ndarray) -> TippingMonitor | None:
    """The monitor of a run on three or more unilateral supports (None without a support polygon).

    The margin's first crossing of 1 is printed on stderr when it happens: ``crane-pin: warning: t = ... s: ...``.
    """
    if system.assembly.supports.n_pads < 3:
        return None

    def warn(line: str) -> None:
        print(f"crane-pin: warning: {line}", file=sys.stderr, flush=True)

    monitor = TippingMonitor(system, t0, x0, warn)
    return monitor if monitor.valid else None

