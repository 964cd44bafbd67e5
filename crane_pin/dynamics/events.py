"""The switching functions of a system and what its events do (System.switching_functions, System.on_event).

    phi_k                            each unilateral support (> 0 in contact) [N]: lift-off and touch-down
    min(q - lower, upper - q)        each joint with limits that moves by itself [rad] or [m]: a limit reached
    pi - |theta|                     each free-flyer's rotation increment [rad]: its chart is renewed at half a turn

The pads' functions come from the support forces (elements/supports.py); the limits and the charts are one kernel.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..errors import SolverError
from .jit import kernel

if TYPE_CHECKING:
    from .assembly import Assembly

__all__ = ["Events", "limit_and_chart_functions"]


@kernel
def limit_and_chart_functions(q: np.ndarray, limited_q: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                              x: np.ndarray, charts: np.ndarray, out: np.ndarray) -> None:
    """The limits' and the charts' switching functions of one state, into out after its pads' functions.

    out[n - n_limits - n_charts + k] = min(q_k - lower_k, upper_k - q_k) of the limited coordinates q_k =
    q[limited_q[k]]; then pi - |x[p + 3 : p + 6]| of each free-flyer whose increments start at x[p], p = charts[m].
    """
    start = len(out) - len(limited_q) - len(charts)
    for k in range(len(limited_q)):
        value = q[limited_q[k]]
        out[start + k] = min(value - lower[k], upper[k] - value)
    start += len(limited_q)
    for m in range(len(charts)):
        p = charts[m]
        out[start + m] = math.pi - math.sqrt(x[p + 3] * x[p + 3] + x[p + 4] * x[p + 4] + x[p + 5] * x[p + 5])


class Events:
    """The switching functions' indices and the events' actions of an assembly."""

    def __init__(self, assembly: Assembly) -> None:
        """Index the pads, the limited joints and the free-flyers.

        Args:
            assembly: The built system.
        """
        self.assembly = asm = assembly
        self.n_pads = asm.supports.n_pads
        self.limited_q = np.asarray(asm.limited_q, dtype=np.int64)
        self.lower = np.ascontiguousarray(asm.lower, dtype=float)
        self.upper = np.ascontiguousarray(asm.upper, dtype=float)
        self.charts = np.array([pos for _, pos in asm.lie_blocks], dtype=np.int64)
        self.size = self.n_pads + len(self.limited_q) + len(self.charts)
        # the switching functions leave the loops open when no pad moves with a dependent coordinate
        self.close_loops = self.moves_with_dependent(asm.points.joints[asm.support_rows.rows].tolist())

    def moves_with_dependent(self, joints: list[int]) -> bool:
        """Whether any of the joints (pinocchio indices) moves with a loop's dependent coordinate."""
        model, dependent = self.assembly.model, set(self.assembly.dependent.tolist())
        for joint in joints:
            for j in model.supports[int(joint)][1:]:
                ref = model.joints[j]
                if dependent & set(range(ref.idx_v, ref.idx_v + ref.nv)):
                    return True
        return False

    @property
    def any(self) -> bool:
        """Whether the system has switching functions."""
        return self.size > 0

    def functions(self, q: np.ndarray, x: np.ndarray, pads: np.ndarray | None) -> np.ndarray:
        """The switching functions of one state, shape (k,).

        Args:
            q: The configuration, (nq,).
            x: The state.
            pads: phi of the unilateral supports [N], (n_pads,) (None without pads).
        """
        out = np.empty(self.size)
        if pads is not None:
            out[: self.n_pads] = pads
        limit_and_chart_functions(q, self.limited_q, self.lower, self.upper, np.ascontiguousarray(x, dtype=float),
                                  self.charts, out)
        return out

    def on_event(self, t: float, x: np.ndarray, switched: np.ndarray, q: Any) -> np.ndarray:
        """What an event does: a joint limit reached stops the run; half a turn of a free body renews its chart.

        Args:
            t: Time of the event [s].
            x: State at the event.
            switched: Indices of the switching functions that changed sign.
            q: A callable (t, x) -> the configuration (loops closed).

        Returns:
            The state to go on from (the same configuration, the free-flyer rotations in their principal chart).

        Raises:
            SolverError: A joint reached its limit (named, with the time and the value).
        """
        asm = self.assembly
        n_pads, n_limits = self.n_pads, len(self.limited_q)
        for k in switched:
            if n_pads <= k < n_pads + n_limits:
                j = int(k) - n_pads
                value = q(t, x)[asm.limited_q[j]]
                side, limit = ("lower", asm.lower[j]) if abs(value - asm.lower[j]) < abs(value - asm.upper[j]) else (
                    "upper", asm.upper[j])
                raise SolverError(
                    f"{asm.source}: t={t:.6g} s: joint {asm.limited_names[j]!r} reached its {side} limit "
                    f"{limit:g} (q = {value:.6g}); joints that move by themselves stop the run at their limits"
                )
        out = np.array(x, dtype=float)
        for pos in self.charts:
            if np.linalg.norm(out[pos + 3 : pos + 6]) >= np.pi:
                out[pos : pos + 6] = pin.log6(pin.exp6(out[pos : pos + 6])).vector
        return out

    def describe(self, events: list[tuple[float, int, int]], names: tuple[str, ...]) -> list[dict[str, Any]]:
        """The contact events of a run as a table: time [s], support, "lift-off" or "touch-down".

        Args:
            events: (t, component of the contact functions, direction) as the integrators located them.
            names: The unilateral supports' names.
        """
        return [{"time": float(t), "support": names[k], "event": "touch-down" if direction > 0 else "lift-off"}
                for t, k, direction in events if k < len(names)]
