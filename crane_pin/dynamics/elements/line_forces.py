"""Point-to-point spring-dampers and slack-capable ropes (PHYSICS.md sections 2 and 3).

The law of all line elements of one state is the kernel :func:`line_law`; the element forces' kernel (forces.py)
calls it per state, and :meth:`LineForces.forces` loops it over a batch (:func:`line_forces`). The unstretched
lengths of hoisted ropes are profiles (Python objects), evaluated once per time before the kernel
(:meth:`LineForces.fill_lengths`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from ...errors import SolverError
from ...profiles import Profile
from ..jit import kernel

__all__ = ["LineForces", "LineState", "ReeledLength", "line_law", "line_forces"]


class ReeledLength(NamedTuple):
    """A rope whose unstretched length is a function of time (hoisting).

    Attributes:
        profile: L0(t) [m].
        axial_stiffness: EA [N].
    """

    profile: Profile
    axial_stiffness: float


class LineState(NamedTuple):
    """The line forces of one evaluation, shape (b, n) unless noted.

    Attributes:
        rest_length: L0 [m].
        stiffness: k [N/m].
        reel_rate: dL0/dt [m/s].
        length: l [m].
        rate: dl/dt [m/s].
        tension: T [N] (0 for a slack rope).
        slack: Whether a rope is slack (pushes nothing): l <= L0 or T < 0 (False for springs).
        direction: u from A to B, shape (b, n, 3).
        force: World forces on the bodies at the points [N], shape (b, 2n, 3).
        dissipation: Power dissipated by the dampers [W], shape (b,).
        elastic_energy: Spring energy [J], shape (b,).
        winch_power: Power the winches deliver by changing L0 [W], shape (b,).
    """

    rest_length: np.ndarray
    stiffness: np.ndarray
    reel_rate: np.ndarray
    length: np.ndarray
    rate: np.ndarray
    tension: np.ndarray
    slack: np.ndarray
    direction: np.ndarray
    force: np.ndarray
    dissipation: np.ndarray
    elastic_energy: np.ndarray
    winch_power: np.ndarray


@kernel
def line_law(position: np.ndarray, velocity: np.ndarray, params: np.ndarray, rest_length: np.ndarray,
             stiffness: np.ndarray, reel_rate: np.ndarray, length: np.ndarray, rate: np.ndarray, tension: np.ndarray,
             slack: np.ndarray, direction: np.ndarray, force: np.ndarray, sums: np.ndarray) -> None:
    """The forces of all line elements of one state (:class:`LineForces`), with their powers and energy.

    l = |r_B - r_A|, u = (r_B - r_A) / l, dl/dt = u . (v_B - v_A), T = k (l - L0) + c dl/dt (a rope: 0 where
    l <= L0 or T < 0); +T u on A, -T u on B. Energy k (l - L0)^2 / 2 (none in a slack rope), damper power c (dl/dt)^2
    (none in a rope without tension), winch power -T_e (1 + T_e / (2 EA)) dL0/dt with the elastic tension
    T_e = k (l - L0) (0 where slack) and EA = k L0.

    Args:
        position: World positions [m], shape (2n, 3): rows 2i (A) and 2i+1 (B) belong to element i.
        velocity: World velocities [m/s], shape (2n, 3), same order.
        params: Per element: c [N s/m], 1.0 for a rope (tension only) else 0.0, shape (n, 2).
        rest_length: L0 [m], shape (n,).
        stiffness: k [N/m], shape (n,).
        reel_rate: dL0/dt [m/s], shape (n,).
        length: l [m], shape (n,) (written).
        rate: dl/dt [m/s], shape (n,) (written).
        tension: T [N], shape (n,) (written).
        slack: Whether each rope is slack, shape (n,) (written).
        direction: u, shape (n, 3) (written).
        force: Forces on the bodies at the points [N], shape (2n, 3) (written).
        sums: [dissipated power [W], elastic energy [J], winch power [W]], shape (3,) (written).
    """
    dissipation = 0.0
    elastic = 0.0
    winch = 0.0
    for k in range(params.shape[0]):
        a, b = 2 * k, 2 * k + 1
        d0 = position[b, 0] - position[a, 0]
        d1 = position[b, 1] - position[a, 1]
        d2 = position[b, 2] - position[a, 2]
        size = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        floor = max(size, 1e-12)
        u0, u1, u2 = d0 / floor, d1 / floor, d2 / floor
        speed = (u0 * (velocity[b, 0] - velocity[a, 0]) + u1 * (velocity[b, 1] - velocity[a, 1])
                 + u2 * (velocity[b, 2] - velocity[a, 2]))
        rope = params[k, 1] != 0.0
        rest, spring = rest_length[k], stiffness[k]
        stretch = size - rest
        pull = spring * stretch + params[k, 0] * speed
        limp = rope and (size <= rest or pull < 0.0)
        if limp:
            pull = 0.0
        length[k], rate[k], tension[k], slack[k] = size, speed, pull, limp
        direction[k, 0], direction[k, 1], direction[k, 2] = u0, u1, u2
        force[a, 0], force[a, 1], force[a, 2] = pull * u0, pull * u1, pull * u2
        force[b, 0], force[b, 1], force[b, 2] = -(pull * u0), -(pull * u1), -(pull * u2)
        if not (rope and pull == 0.0):
            dissipation += params[k, 0] * (speed * speed)
        if not (rope and stretch <= 0.0):
            elastic += 0.5 * spring * (stretch * stretch)
        if reel_rate[k] != 0.0:  # the pull plus the strain energy of the rope reeled in
            taut = spring * stretch
            if rope and (limp or taut < 0.0):
                taut = 0.0
            winch -= taut * (1.0 + taut / (2.0 * (spring * rest))) * reel_rate[k]
    sums[0] = dissipation
    sums[1] = elastic
    sums[2] = winch


@kernel
def line_forces(position: np.ndarray, velocity: np.ndarray, params: np.ndarray, rest_length: np.ndarray,
                stiffness: np.ndarray, reel_rate: np.ndarray, length: np.ndarray, rate: np.ndarray,
                tension: np.ndarray, slack: np.ndarray, direction: np.ndarray, force: np.ndarray,
                sums: np.ndarray) -> None:
    """:func:`line_law` for every state of a batch: the arguments with a first axis b (params: the same)."""
    for i in range(position.shape[0]):
        line_law(position[i], velocity[i], params, rest_length[i], stiffness[i], reel_rate[i], length[i], rate[i],
                 tension[i], slack[i], direction[i], force[i], sums[i])


class LineForces:
    """Spring-dampers that act along the line between two points A and B, evaluated together; parameters only.

    With l = |r_B - r_A|, u = (r_B - r_A)/l and dl/dt = u . (v_B - v_A):

        T = k (l - L0) + c dl/dt                                     (spring)         [N]
        T = max(0, k (l - L0) + c dl/dt) if l > L0, else 0           (rope: slack pushes nothing)

    A rope's stiffness is k = EA / L0. Force +T u on A's body and -T u on B's body.
    """

    def __init__(
        self,
        names: Sequence[str],
        stiffness: np.ndarray,
        damping: np.ndarray,
        rest_length: np.ndarray,
        tension_only: np.ndarray,
        reeled: Mapping[int, ReeledLength] | None = None,
    ) -> None:
        """Create the elements.

        Args:
            names: Element names, length n.
            stiffness: k per element [N/m], shape (n,).
            damping: c per element [N s/m], shape (n,).
            rest_length: L0 per element [m], shape (n,).
            tension_only: True for ropes (slack-capable), shape (n,).
            reeled: Element index -> L0(t) and EA, for ropes that are hoisted.
        """
        self.names = tuple(names)
        self.stiffness = np.array(stiffness, dtype=float).reshape(-1)
        self.damping = np.array(damping, dtype=float).reshape(-1)
        self.rest_length = np.array(rest_length, dtype=float).reshape(-1)
        self.tension_only = np.array(tension_only, dtype=bool).reshape(-1)
        self.reeled = dict(reeled or {})
        self.any_rope = bool(self.tension_only.any())
        # the kernel's parameters per element: c, rope (1.0) or spring (0.0)
        self.params = np.ascontiguousarray(
            np.column_stack([self.damping, self.tension_only.astype(float)]).reshape(len(self.names), 2))

    def __len__(self) -> int:
        return len(self.names)

    def fill_lengths(self, times: np.ndarray, rest: np.ndarray, stiffness: np.ndarray, reel_rate: np.ndarray) -> None:
        """The hoisted ropes' L0(t), k = EA / L0(t) and dL0/dt at the times, into their columns of the arrays.

        Args:
            times: Times of the batch [s], shape (b,).
            rest: L0 [m], shape (b, n); the other columns are left as they are (the constants).
            stiffness: k [N/m], shape (b, n).
            reel_rate: dL0/dt [m/s], shape (b, n).

        Raises:
            SolverError: If a hoisted rope's unstretched length is not positive.
        """
        for k, reeled in self.reeled.items():
            length, rate, _ = reeled.profile.evaluate(times)
            if np.any(length <= 0.0):
                raise SolverError(f"rope {self.names[k]!r}: unstretched length {float(length.min()):.6g} m <= 0 at t="
                                  f"{float(times[int(np.argmin(length))]):.6g} s")
            rest[:, k] = length
            reel_rate[:, k] = rate
            stiffness[:, k] = reeled.axial_stiffness / length

    def lengths(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unstretched lengths, stiffnesses and reel rates at the times: L0(t), k = EA / L0(t), dL0/dt.

        Args:
            times: Times of the batch [s], shape (b,).

        Returns:
            (L0 [m], k [N/m], dL0/dt [m/s]), each shape (b, n).
        """
        b = len(times)
        rest = np.repeat(self.rest_length[None, :], b, axis=0)
        stiffness = np.repeat(self.stiffness[None, :], b, axis=0)
        reel_rate = np.zeros((b, len(self)))
        self.fill_lengths(np.asarray(times, dtype=float), rest, stiffness, reel_rate)
        return rest, stiffness, reel_rate

    def forces(self, times: np.ndarray, position: np.ndarray, velocity: np.ndarray) -> LineState:
        """Forces at the end points.

        Args:
            times: Times of the batch [s], shape (b,).
            position: World positions [m], shape (b, 2n, 3): rows 2i (A) and 2i+1 (B) belong to element i.
            velocity: World velocities [m/s], shape (b, 2n, 3), same order.

        Returns:
            The line state, with the forces on the bodies in the same row order.
        """
        b, n = len(times), len(self)
        rest, stiffness, reel_rate = self.lengths(times)
        length, rate, tension = np.empty((b, n)), np.empty((b, n)), np.empty((b, n))
        slack, direction, force = np.empty((b, n), dtype=bool), np.empty((b, n, 3)), np.empty((b, 2 * n, 3))
        sums = np.empty((b, 3))
        line_forces(np.ascontiguousarray(position, dtype=float), np.ascontiguousarray(velocity, dtype=float),
                    self.params, rest, stiffness, reel_rate, length, rate, tension, slack, direction, force, sums)
        return LineState(rest, stiffness, reel_rate, length, rate, tension, slack, direction, force, sums[:, 0],
                         sums[:, 1], sums[:, 2])

    def elastic_energy(self, state: LineState) -> np.ndarray:
        """Spring energy [J], shape (b,) (a slack rope stores none)."""
        return state.elastic_energy

    def winch_power(self, state: LineState) -> np.ndarray:
        """Power the winches deliver by changing L0 [W], shape (b,).

        With E = EA (l - L0)^2 / (2 L0) and the elastic tension T = EA (l - L0) / L0, dE/dt = T dl/dt
        - T (1 + T / (2 EA)) dL0/dt: the winch delivers -T (1 + T / (2 EA)) dL0/dt, the pull plus the strain energy
        of the rope it reels in.
        """
        return state.winch_power

    def dissipation(self, state: LineState) -> np.ndarray:
        """Power dissipated by the dampers [W], shape (b,)."""
        return state.dissipation
