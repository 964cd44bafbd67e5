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

import numpy as np

__all__ = ["SupportPolygon"]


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
        """The smallest margin over the edges and the critical edge.

        Returns:
            (margin [-], shape (b,); index of the critical edge in :attr:`edges`, shape (b,)).
        """
        moments = self.moments(mass, position, acceleration)
        restoring = np.clip(moments, 0.0, None).sum(axis=-1)
        overturning = np.clip(-moments, 0.0, None).sum(axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(overturning > 0.0, restoring / np.where(overturning > 0.0, overturning, 1.0), np.inf)
        edge = np.argmin(ratio, axis=1)
        return ratio[np.arange(len(ratio)), edge], edge
