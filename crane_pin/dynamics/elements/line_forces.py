"""Point-to-point spring-dampers and slack-capable ropes (PHYSICS.md sections 2 and 3)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from ...errors import SolverError
from ...profiles import Profile

__all__ = ["LineForces", "LineState", "ReeledLength"]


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
        rest_length: L0 [m] (shape (n,) when nothing is hoisted: the constants).
        stiffness: k [N/m] (shape (n,) when nothing is hoisted).
        reel_rate: dL0/dt [m/s].
        length: l [m].
        rate: dl/dt [m/s].
        tension: T [N] (0 for a slack rope).
        slack: Whether a rope is slack (pushes nothing): l <= L0 or T < 0 (False for springs).
        direction: u from A to B, shape (b, n, 3).
        force: World forces on the bodies at the points [N], shape (b, 2n, 3).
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

    def __len__(self) -> int:
        return len(self.names)

    def lengths(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unstretched lengths, stiffnesses and reel rates at the times: L0(t), k = EA / L0(t), dL0/dt.

        Args:
            times: Times of the batch [s], shape (b,).

        Returns:
            (L0 [m], k [N/m], dL0/dt [m/s]), each shape (b, n) (L0 and k: the constants, shape (n,), when nothing is
            hoisted).
        """
        b, n = len(times), len(self.names)
        if not self.reeled:
            return self.rest_length, self.stiffness, np.zeros((b, n))
        rest = np.repeat(self.rest_length[None, :], b, axis=0)
        stiffness = np.repeat(self.stiffness[None, :], b, axis=0)
        reel_rate = np.zeros((b, n))
        for k, reeled in self.reeled.items():
            length, rate, _ = reeled.profile.evaluate(times)
            if np.any(length <= 0.0):
                raise SolverError(f"rope {self.names[k]!r}: unstretched length {float(length.min()):.6g} m <= 0 at t="
                                  f"{float(times[int(np.argmin(length))]):.6g} s")
            reel_rate[:, k] = rate
            rest[:, k] = length
            stiffness[:, k] = reeled.axial_stiffness / length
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
        rest, stiffness, reel_rate = self.lengths(times)
        delta = position[:, 1::2] - position[:, 0::2]
        length = np.sqrt((delta * delta).sum(axis=-1))
        unit = delta / np.maximum(length, 1e-12)[..., None]
        rate = (unit * (velocity[:, 1::2] - velocity[:, 0::2])).sum(axis=-1)
        tension = stiffness * (length - rest) + self.damping * rate
        if self.any_rope:
            slack = self.tension_only & ((length <= rest) | (tension < 0.0))
            tension[slack] = 0.0
        else:
            slack = np.zeros(tension.shape, dtype=bool)
        pull = tension[..., None] * unit
        force = np.empty_like(position)
        force[:, 0::2] = pull
        force[:, 1::2] = -pull
        return LineState(rest, stiffness, reel_rate, length, rate, tension, slack, unit, force)

    def elastic_tension(self, state: LineState) -> np.ndarray:
        """The elastic tension k (l - L0) where taut, 0 for a slack or compressed rope [N], shape (b, n)."""
        elastic = state.stiffness * (state.length - state.rest_length)
        return np.where(self.tension_only & (state.slack | (elastic < 0.0)), 0.0, elastic)

    def elastic_energy(self, state: LineState) -> np.ndarray:
        """Spring energy [J], shape (b,) (a slack rope stores none)."""
        stretch = state.length - state.rest_length
        energy = 0.5 * state.stiffness * stretch**2
        energy[self.tension_only & (stretch <= 0.0)] = 0.0
        return energy.sum(axis=-1)

    def winch_power(self, state: LineState) -> np.ndarray:
        """Power the winches deliver by changing L0 [W], shape (b,).

        With E = EA (l - L0)^2 / (2 L0) and the elastic tension T = EA (l - L0) / L0, dE/dt = T dl/dt
        - T (1 + T / (2 EA)) dL0/dt: the winch delivers -T (1 + T / (2 EA)) dL0/dt, the pull plus the strain energy
        of the rope it reels in.
        """
        if not self.reeled:
            return np.zeros(len(state.length))
        axial = state.stiffness * state.rest_length  # EA [N]
        elastic = self.elastic_tension(state)  # the damper's part is dissipated, not stored
        return -np.sum(elastic * (1.0 + elastic / (2.0 * axial)) * state.reel_rate, axis=-1)

    def dissipation(self, state: LineState) -> np.ndarray:
        """Power dissipated by the dampers [W], shape (b,)."""
        power = self.damping * state.rate**2
        power[self.tension_only & (state.tension == 0.0)] = 0.0
        return power.sum(axis=-1)
