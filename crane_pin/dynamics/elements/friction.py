"""Load-dependent LuGre friction in revolute and prismatic joints (seed 001 eqs. 2.3-2.4; PHYSICS.md section 4).

All friction joints of a model are evaluated together, one bristle state z per joint.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..points import axis_frame

__all__ = ["JointFriction", "FrictionJoint", "Bristles", "SMOOTH_NORM_EPS"]

SMOOTH_NORM_EPS = 1e-6  # [N] or [N m]: sqrt(x.x + eps^2) keeps the normal force differentiable at zero load


@dataclass(frozen=True)
class FrictionJoint:
    """The LuGre parameters and the geometry of one joint, for one friction set.

    Attributes:
        joint: Joint name.
        joint_index: Pinocchio joint index.
        idx_v: Index of the joint coordinate in v.
        revolute: True for a revolute joint, False for a prismatic one.
        axis: Unit joint axis in the joint frame.
        sigma0: Bristle stiffness [1/m] (normalized by the normal force).
        sigma1: Bristle damping [s/m].
        sigma2: Viscous friction [N s/m].
        alpha: Stribeck exponent [-].
        v_s: Stribeck velocity [m/s].
        v_d: Velocity scale of sigma1(v) = sigma1 exp(-(v/v_d)^2) [m/s], or None for a constant sigma1.
        mu_k: Kinetic (Coulomb) coefficient [-].
        mu_s: Static coefficient [-].
        a: Journal span between the bearings A and B [m] (revolute).
        d_a: Journal diameter at A [m] (revolute).
        d_b: Journal diameter at B [m] (revolute).
        d_c: Thrust collar diameter [m] (revolute).
        guide_length: Guide length at q = 0 [m] (prismatic).
        guide_length_rate: d(guide length)/dq [m/m] (prismatic).
        guide_width: Guide width for the torsion term [m] or None (prismatic).
        guide_offset: Guide centre along the axis from the joint origin at q = 0 [m] (prismatic).
        guide_offset_rate: d(guide centre)/dq [m/m] (prismatic).
        radial: Use the radial (transverse) force.
        bending: Use the bending moment.
        axial: Use the axial force (revolute: thrust collar).
        torsion: Use the torsion about the axis (prismatic, needs the guide width).
        preload: Normal force added to the load-dependent one [N].
    """

    joint: str
    joint_index: int
    idx_v: int
    revolute: bool
    axis: tuple[float, float, float]
    sigma0: float
    sigma1: float
    sigma2: float
    alpha: float
    v_s: float
    v_d: float | None
    mu_k: float
    mu_s: float
    a: float = 1.0
    d_a: float = 0.0
    d_b: float = 0.0
    d_c: float = 0.0
    guide_length: float = 1.0
    guide_length_rate: float = 0.0
    guide_width: float | None = None
    guide_offset: float = 0.0
    guide_offset_rate: float = 0.0
    radial: bool = True
    bending: bool = True
    axial: bool = True
    torsion: bool = False
    preload: float = 0.0


class Bristles(NamedTuple):
    """The bristle kinematics of one evaluation, shape (b, n) each.

    Attributes:
        contact_velocity: v_c = r dq/dt (revolute) or dq/dt (prismatic) [m/s].
        rate: dz/dt [m/s].
        damping: sigma1(v_c) [s/m] (shape (n,) when no joint has the velocity-dependent sigma1: the constants).
        coefficient: c = sigma0 z + sigma1(v_c) dz/dt, the friction force per unit normal force [-].
    """

    contact_velocity: np.ndarray
    rate: np.ndarray
    damping: np.ndarray
    coefficient: np.ndarray


class JointFriction:
    """LuGre friction with normal forces from the joint reactions, for all friction joints at once.

    Contact velocity v_c = r dq/dt (revolute, friction radius r = d_A/2) or dq/dt (prismatic), and

        g(v)   = mu_k + (mu_s - mu_k) exp(-|v / v_S|^alpha)                        [-]
        dz/dt  = v_c - sigma0 |v_c| z / g(v_c)                                      [m/s]
        F      = N (sigma0 z + sigma1(v_c) dz/dt) + sigma2 v_c                      [N]
        tau_f  = -r F (revolute) or -F (prismatic) on the joint coordinate.

    The normal force N comes from the joint reaction (f, m) in the joint frame, axis e:

        f_a = f.e,  f_r = f - f_a e,  m_b = m - (m.e) e
        revolute:  Delta = (2/a) m_b x e,  R_A,B = (f_r -/+ Delta)/2
                   N = (|R_A| d_A + |R_B| d_B + |f_a| d_C) / (2 r) + N_0
        prismatic: Delta = (2/l) m_b x e
                   N = |(f_r - Delta)/2| + |(f_r + Delta)/2| + |m.e| / w + N_0

    with smooth norms |x| = sqrt(x.x + eps^2). Terms are switched off per joint as the spec says. A prismatic
    guide whose centre is not the joint origin (offset c) takes its bending moment about the centre, m - c e x f.

    Everything before the norms is linear in the reaction: U = G(q) R, with the six rows
    U = [R_A (2, in b1, b2), R_B (2), f.e, m.e] and G(q) = G_0 + k(q) G_m + k(q) c(q) G_c, k = 2/l(q) (bending
    switched on), c(q) the guide centre (the projection matrices). The friction-reaction loop uses that: the
    reactions are affine in the normal forces, and so is U. The element holds parameters only; what it computes
    is returned.
    """

    def __init__(self, joints: Sequence[FrictionJoint]) -> None:
        """Vectorize the parameters of the joints.

        Args:
            joints: One entry per friction joint, in state order.
        """
        self.joints = tuple(joints)
        self.names = tuple(j.joint for j in self.joints)
        self.n = len(self.joints)

        def column(name: str) -> np.ndarray:
            return np.array([float(getattr(j, name)) for j in self.joints], dtype=float)

        def flag(name: str) -> np.ndarray:
            return np.array([bool(getattr(j, name)) for j in self.joints], dtype=bool)

        self.joint_index = np.array([j.joint_index for j in self.joints], dtype=int)
        self.idx_v = np.array([j.idx_v for j in self.joints], dtype=int)
        self.revolute = flag("revolute")
        self.axis = np.array([j.axis for j in self.joints], dtype=float).reshape(-1, 3)
        self.sigma0 = column("sigma0")
        self.sigma1 = column("sigma1")
        self.sigma2 = column("sigma2")
        self.alpha = column("alpha")
        self.v_s = column("v_s")
        self.has_v_d = np.array([j.v_d is not None for j in self.joints], dtype=bool)  # sigma1(v) option
        self.any_v_d = bool(self.has_v_d.any())
        self.v_d = np.array([j.v_d if j.v_d is not None else 1.0 for j in self.joints])
        self.mu_k = column("mu_k")
        self.mu_s = column("mu_s")
        self.radius = np.where(self.revolute, column("d_a") / 2.0, 1.0)  # [m] revolute, [-] prismatic
        self._neg_radius = -self.radius  # tau_f = -r F
        self._viscous = -self.radius * self.sigma2  # tau_f at N = 0 per unit v_c
        self._inv_v_s = 1.0 / self.v_s if self.n else self.v_s
        self._mu_drop = self.mu_s - self.mu_k
        self.quadratic = bool(np.all(self.alpha == 2.0))
        self.preload = column("preload")
        self._preloaded = bool(np.any(self.preload != 0.0))
        # Bearing span a (revolute, constant) or guide length l(q) = length + length_rate q (prismatic).
        self.span = np.where(self.revolute, column("a"), column("guide_length"))
        self.span_rate = np.where(self.revolute, 0.0, column("guide_length_rate"))
        self.constant_span = not bool(np.any(self.span_rate != 0.0))
        # Centre of the bearings (guide) along the axis from the joint origin: c(q) = offset + offset_rate q.
        self.centre = np.where(self.revolute, 0.0, column("guide_offset"))
        self.centre_rate = np.where(self.revolute, 0.0, column("guide_offset_rate"))
        self.has_centre = bool(np.any(self.centre != 0.0) or np.any(self.centre_rate != 0.0))
        # N = w_A |R_A| + w_B |R_B| + w_C |f.e| + w_T |m.e| + N_0; switched-off terms get zero weights.
        half_radius = 2.0 * self.radius
        weight_a = np.where(self.revolute, column("d_a") / half_radius, 1.0)
        weight_b = np.where(self.revolute, column("d_b") / half_radius, 1.0)
        weight_c = np.where(self.revolute & flag("axial"), column("d_c") / half_radius, 0.0)
        has_width = np.array([j.guide_width is not None for j in self.joints], dtype=bool)
        use_torsion = ~self.revolute & flag("torsion") & has_width
        weight_t = np.where(use_torsion, 1.0 / np.array([j.guide_width or 1.0 for j in self.joints]), 0.0)
        carried = flag("radial") | flag("bending")  # bearings switched off entirely add nothing, not even eps
        # |R_A| = 0.5 sqrt(U0^2 + U1^2 + 4 eps^2): the 0.5 goes into the weight
        self.weights = np.stack(
            [np.where(carried, 0.5 * weight_a, 0.0), np.where(carried, 0.5 * weight_b, 0.0), weight_c, weight_t],
            axis=-1,
        )
        eps2 = SMOOTH_NORM_EPS**2
        self.norm_eps = np.array([4.0 * eps2, 4.0 * eps2, eps2, eps2])
        self.pairs = np.zeros((6, 4))  # U^2 @ pairs: the squared norms of R_A, R_B, f.e, m.e
        self.pairs[[0, 1, 2, 3, 4, 5], [0, 0, 1, 1, 2, 3]] = 1.0
        # The same for one state with U flattened to (6 n,): block-diagonal pairs (6n, 4n) and weights (4n, n), so
        # that N = sqrt(U^2 @ P + eps) @ W + N_0 takes five numpy calls (the friction loop's scalar path).
        n = self.n
        self.flat_pairs = np.kron(np.eye(n), self.pairs)
        self.flat_eps = np.tile(self.norm_eps, n)
        self.flat_weights = np.zeros((4 * n, n))
        for k in range(n):
            self.flat_weights[4 * k : 4 * k + 4, k] = self.weights[k]
        self._projections(flag("radial").astype(float), flag("bending").astype(float))
        # G when it does not depend on q (no guide length or centre that moves with the joint), computed once
        fixed = self.constant_span and not bool(np.any(self.centre_rate != 0.0))
        self.fixed_projection = self.projection(np.zeros((1, n)))[0] if fixed else None

    def _projections(self, radial: np.ndarray, bending: np.ndarray) -> None:
        """G_0, G_m, G_c of U = (G_0 + k G_m + k c G_c) R, with the basis rows b = (e, b1, b2) for f and m."""
        n = self.n
        basis = np.zeros((n, 6, 6))  # rows [f.e, f.b1, f.b2, m.e, m.b1, m.b2]
        for k, e in enumerate(self.axis):
            frame = axis_frame(e)
            rows = np.array([frame[:, 2], frame[:, 0], frame[:, 1]])
            basis[k, :3, :3] = rows
            basis[k, 3:, 3:] = rows
        f_e, f_1, f_2, m_e, m_1, m_2 = (basis[:, i] for i in range(6))
        r = radial[:, None]
        bend = bending[:, None]
        zero = np.zeros_like(f_e)
        # u_A = r_1 - d_1, r_2 - d_2 and u_B = r_1 + d_1, r_2 + d_2 with d_1 = k m_2', d_2 = -k m_1',
        # m_1' = m_1 + c f_2, m_2' = m_2 - c f_1 (the moment about the guide centre)
        self.g0 = np.stack([r * f_1, r * f_2, r * f_1, r * f_2, f_e, m_e], axis=1)
        self.gm = np.stack([-bend * m_2, bend * m_1, bend * m_2, -bend * m_1, zero, zero], axis=1)
        self.gc = np.stack([bend * f_1, bend * f_2, -bend * f_1, -bend * f_2, zero, zero], axis=1)

    def projection(self, q: np.ndarray) -> np.ndarray:
        """G(q) with U = G(q) R for the reactions R of the joints.

        Args:
            q: Joint positions of the friction joints [rad] or [m], shape (b, n).

        Returns:
            G, shape (b, n, 6, 6).
        """
        k = 2.0 / (self.span + self.span_rate * q)  # (b, n)
        g = self.g0 + k[..., None, None] * self.gm
        if self.has_centre:
            c = self.centre + self.centre_rate * q
            g = g + (k * c)[..., None, None] * self.gc
        return g

    def normal_from_projection(self, u: np.ndarray) -> np.ndarray:
        """N from the projected reactions U [N], shape (..., n, 6) -> (..., n)."""
        normal = (np.sqrt((u * u) @ self.pairs + self.norm_eps) * self.weights).sum(axis=-1)
        return normal + self.preload if self._preloaded else normal

    def normal_flat(self, u: np.ndarray) -> np.ndarray:
        """N of one state from its projected reactions flattened to (6 n,) [N], shape (n,)."""
        normal = np.sqrt((u * u) @ self.flat_pairs + self.flat_eps) @ self.flat_weights
        return normal + self.preload if self._preloaded else normal

    def normal_derivative(self, u: np.ndarray) -> np.ndarray:
        """dN/dU, shape (..., n, 6), at the projected reactions U."""
        norms = np.sqrt((u * u) @ self.pairs + self.norm_eps)  # (..., n, 4)
        return u * ((self.weights / norms) @ self.pairs.T)

    def normal_forces(self, reactions: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Effective normal forces from the joint reaction wrenches.

        Args:
            reactions: Wrenches parent -> child in the joint frames, [f, m] [N, N m], shape (b, n, 6).
            q: Joint positions of the friction joints [rad] or [m] (guide length of prismatic joints), shape (b, n).

        Returns:
            N [N], shape (b, n).
        """
        u = (self.projection(q) @ reactions[..., None])[..., 0]
        return self.normal_from_projection(u)

    def stribeck(self, v_c: np.ndarray) -> np.ndarray:
        """g(v_c) = mu_k + (mu_s - mu_k) exp(-|v_c/v_S|^alpha) [-]."""
        ratio = v_c * self._inv_v_s
        if self.quadratic:  # the usual Gaussian Stribeck curve, alpha = 2: no power
            return self.mu_k + self._mu_drop * np.exp(-(ratio * ratio))
        return self.mu_k + self._mu_drop * np.exp(-(np.abs(ratio) ** self.alpha))

    def relaxation_rate(self, v_c: np.ndarray) -> np.ndarray:
        """sigma0 |v_c| / g(v_c) [1/s]: the bristle equation is dz/dt = v_c - rate z."""
        return self.sigma0 * np.abs(v_c) / self.stribeck(v_c)

    def bristle(self, qdot: np.ndarray, z: np.ndarray) -> Bristles:
        """Contact velocities, bristle rates dz/dt and sigma1(v_c).

        Args:
            qdot: Joint velocities of the friction joints [rad/s] or [m/s], shape (b, n).
            z: Bristle states [m], shape (b, n).

        Returns:
            The bristle kinematics.
        """
        v_c = self.radius * qdot
        rate = v_c - self.relaxation_rate(v_c) * z
        if self.any_v_d:
            damping = np.where(self.has_v_d, self.sigma1 * np.exp(-((v_c / self.v_d) ** 2)), self.sigma1)
        else:
            damping = self.sigma1
        return Bristles(v_c, rate, damping, self.sigma0 * z + damping * rate)

    def unit_torque(self, bristles: Bristles) -> np.ndarray:
        """D tau_f / dN = -r (sigma0 z + sigma1 dz/dt) [m] or [-], shape (b, n)."""
        return self._neg_radius * bristles.coefficient

    def viscous_torque(self, bristles: Bristles) -> np.ndarray:
        """tau_f at N = 0: -r sigma2 v_c [N m] or [N], shape (b, n)."""
        return self._viscous * bristles.contact_velocity

    def torques(self, bristles: Bristles, z: np.ndarray, normal_force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Generalized friction forces on the joint coordinates and the friction forces.

        Args:
            bristles: The bristle kinematics of the states (its coefficient holds sigma0 z + sigma1 dz/dt).
            z: Bristle states [m], shape (b, n): those the bristles were computed from.
            normal_force: Effective normal forces N [N], shape (b, n).

        Returns:
            (tau_f [N m] or [N], F [N]), each shape (b, n).
        """
        force = normal_force * bristles.coefficient
        force += self.sigma2 * bristles.contact_velocity
        return self._neg_radius * force, force

    def bristle_energy(self, z: np.ndarray, normal_force: np.ndarray) -> np.ndarray:
        """Energy stored in the bristles, sum of N sigma0 z^2 / 2 [J], shape (b,)."""
        return 0.5 * np.einsum("bk,bk,k->b", normal_force * z, z, self.sigma0)

    def power(self, bristles: Bristles, force: np.ndarray) -> np.ndarray:
        """Power the friction takes out of the mechanism, sum of F v_c [W], shape (b,)."""
        return np.einsum("bk,bk->b", force, bristles.contact_velocity)
