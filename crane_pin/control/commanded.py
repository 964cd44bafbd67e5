"""CommandedProfile: a drive function that follows the scenario's profile until a controller commands the drive.

From the first command on, the drive function is a chain of holds, one per control instant t_k (zero-order hold):

- a prescribed drive ("rate" command u [m/s or rad/s]) integrates the rate, as a proportional valve's cylinder
  does. The commanded speed is clipped to the drive's limit, u_c = clip(u, -v_max, v_max), and the speed moves to
  it at the drive's acceleration limit a_max (``<crane:drive max_rate max_acceleration>``):

      dq_dr/dt = v_k + s a (t - t_k)  for t - t_k < |u_c - v_k| / a,  then u_c;   s = sign(u_c - v_k)

  with q_dr and its rate continuous at t_k (v_k, q_k: their values there), a = a_max. Without a_max the speed
  ramps to u_c over the hold, a = |u_c - v_k| / (t_k+1 - t_k), and reaches it at the next instant: a step of a
  prescribed speed would need an impulsive drive load, which no drive delivers. Without v_max, u_c = u.
- a flexible drive ("servo" command (p, r)) holds its reference position p [m or rad] and reference rate r
  [m/s or rad/s]: q_dr = p, dq_dr/dt = r, as a servo amplifier's set-point and velocity feed-forward.
- a force drive ("force" command F [N or N m]) holds F.

The past holds are kept: the samples of a run are computed after the steps that produced them, at earlier times.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..profiles import ArrayTriple, Profile, Triple

__all__ = ["CommandedProfile", "Hold", "Held", "COMMAND_KINDS"]

COMMAND_KINDS = {"prescribed": "rate", "flexible": "servo", "force": "force"}
"""The command a drive of each scenario kind takes."""


@dataclass(frozen=True)
class Hold:
    """The drive function over one hold, from its instant t0 [s] on.

    value(t) = q0 + v0 tau + a tau^2 / 2 for tau = t - t0 <= t_reach, then q_reach + rate (tau - t_reach).
    """

    t0: float
    """The control instant [s]."""
    q0: float
    """Value at t0 (drive units)."""
    v0: float
    """Rate at t0 (drive units per s)."""
    acceleration: float
    """Signed acceleration until the rate is reached (drive units per s^2)."""
    t_reach: float
    """Time after t0 at which the rate is reached [s] (0: at once)."""
    rate: float
    """The rate held after t_reach."""

    def extremes(self, until: float) -> tuple[float, float]:
        """The smallest and the largest value over [t0, until] (at the ends, or where the ramp's rate is 0)."""
        times = [self.t0, until]
        if self.acceleration != 0.0:
            turn = self.t0 - self.v0 / self.acceleration
            if self.t0 < turn < min(until, self.t0 + self.t_reach):
                times.append(turn)
        values = [self(t)[0] for t in times]
        return min(values), max(values)

    @property
    def q_reach(self) -> float:
        """Value at t0 + t_reach."""
        tau = self.t_reach
        return self.q0 + self.v0 * tau + 0.5 * self.acceleration * tau * tau

    def __call__(self, t: float) -> Triple:
        """Value, rate and acceleration at t >= t0."""
        tau = t - self.t0
        if tau <= self.t_reach:  # (the end of a ramp belongs to it: a step ending there sees no jump)
            return self.q0 + (self.v0 + 0.5 * self.acceleration * tau) * tau, self.v0 + self.acceleration * tau, (
                self.acceleration)
        return self.q_reach + self.rate * (tau - self.t_reach), self.rate, 0.0

    def evaluate(self, t: np.ndarray) -> ArrayTriple:
        """Vectorized :meth:`__call__`."""
        tau = t - self.t0
        ramp = tau <= self.t_reach
        after = np.maximum(tau - self.t_reach, 0.0)
        value = np.where(ramp, self.q0 + (self.v0 + 0.5 * self.acceleration * tau) * tau,
                         self.q_reach + self.rate * after)
        rate = np.where(ramp, self.v0 + self.acceleration * tau, self.rate)
        return value, rate, np.where(ramp, self.acceleration, 0.0)


class CommandedProfile(Profile):
    """The scenario's profile of one drive until its first command, then the holds of the commands.

    Args:
        base: The scenario's profile (start value included).
        kind: The drive's scenario kind: ``prescribed``, ``flexible`` or ``force``.
        max_rate: Speed limit v_max of a prescribed drive [m/s or rad/s], or None.
        max_acceleration: Acceleration limit a_max of a prescribed drive [m/s^2 or rad/s^2], or None.
    """

    def __init__(self, base: Profile, kind: str, max_rate: float | None = None,
                 max_acceleration: float | None = None) -> None:
        super().__init__(base.segments, base.start)
        self.base = base
        self.kind = kind
        self.max_rate = max_rate
        self.max_acceleration = max_acceleration
        self.instants: list[float] = []
        self.holds: list[Hold | Held] = []

    def __call__(self, t: float) -> Triple:
        """Value, rate and acceleration at time t [s] (hot path)."""
        instants = self.instants
        if not instants or t < instants[0]:
            return self.base(t)
        return self.holds[bisect_right(instants, t) - 1](t)

    def evaluate(self, t: ArrayLike) -> ArrayTriple:
        """Value, rate and acceleration at every time of t [s] (any shape)."""
        times = np.asarray(t, dtype=float)
        if not self.instants:
            return self.base.evaluate(times)
        value, rate, acceleration = (np.array(a, dtype=float) for a in self.base.evaluate(times))
        which = np.searchsorted(np.asarray(self.instants), times, side="right") - 1
        for k in np.unique(which[which >= 0]):
            mask = which == k
            value[mask], rate[mask], acceleration[mask] = self.holds[int(k)].evaluate(times[mask])
        return value, rate, acceleration

    def hold(self, t: float, command: float | tuple[float, float], until: float) -> Hold | Held:
        """The hold a command at the instant t [s] would start (nothing changes: :meth:`append` it).

        Args:
            t: The control instant [s].
            command: The rate (prescribed), the (position, rate) pair (flexible) or the force (force drive).
            until: The next instant [s] (> t): where a rate command without an acceleration limit is reached.
        """
        if isinstance(command, tuple):  # flexible
            return Held(t, float(command[0]), float(command[1]))
        if self.kind == "force":
            return Held(t, float(command), 0.0)
        return self._rate_hold(t, float(command), until)

    def append(self, hold: Hold | Held) -> None:
        """Hold it from its instant on; a hold at an instant already held replaces the holds from there."""
        while self.instants and hold.t0 <= self.instants[-1]:
            self.instants.pop()
            self.holds.pop()
        self.instants.append(hold.t0)
        self.holds.append(hold)

    def command(self, t: float, command: float | tuple[float, float], until: float) -> Hold | Held:
        """Hold a new command from the instant t [s] on: :meth:`hold`, then :meth:`append`."""
        hold = self.hold(t, command, until)
        self.append(hold)
        return hold

    def _rate_hold(self, t: float, rate: float, until: float) -> Hold:
        """The hold of a rate command under the speed and acceleration limits (the module's equation)."""
        q0, v0, _ = self(t)
        target = rate if self.max_rate is None else min(max(rate, -self.max_rate), self.max_rate)
        gap = target - v0
        if gap == 0.0:
            return Hold(t, q0, v0, 0.0, 0.0, target)
        reach = until - t if self.max_acceleration is None else abs(gap) / self.max_acceleration
        return Hold(t, q0, v0, gap / reach, reach, target)


@dataclass(frozen=True)
class Held:
    """A held value and rate from t0 [s] on, zero acceleration (a servo's set-point and feed-forward; a force)."""

    t0: float
    """The control instant [s]."""
    value: float
    """The held value (drive units)."""
    rate: float
    """The held rate (drive units per s)."""

    def __call__(self, t: float) -> Triple:
        """Value, rate and zero acceleration."""
        return self.value, self.rate, 0.0

    def evaluate(self, t: np.ndarray) -> ArrayTriple:
        """Vectorized :meth:`__call__`."""
        return np.full_like(t, self.value), np.full_like(t, self.rate), np.zeros_like(t)
