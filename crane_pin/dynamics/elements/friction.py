"""Load-dependent LuGre friction in revolute and prismatic joints (seed 001 eqs. 2.3-2.4; PHYSICS.md section 4).

All friction joints of a model are evaluated together, one bristle state z per joint. The parameters of the joints
are packed once into one float64 array (:attr:`JointFriction.params`, one row per joint); the kernels of this module
compute the bristle kinematics, the normal-force split and the friction of one state (``*_state``: called from the
friction loop's kernels, friction_loop.py) or of a batch of states (the methods of :class:`JointFriction`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..jit import kernel
from ..points import axis_frame

__all__ = [
    "JointFriction", "FrictionJoint", "Bristles", "SMOOTH_NORM_EPS", "bristle_state", "projection_state",
    "split_state", "split_derivative_state", "friction_state",
]

SMOOTH_NORM_EPS = 1e-6  # [N] or [N m]: sqrt(x.x + eps^2) keeps the normal force differentiable at zero load
_EPS2 = SMOOTH_NORM_EPS**2
_EPS2_BEARING = 4.0 * _EPS2  # |R_A| = 0.5 sqrt(U0^2 + U1^2 + 4 eps^2): the 0.5 is in the weight

# The columns of JointFriction.params, one row per joint (the kernels read them by these names)
_RADIUS = 0  # r = d_A/2 [m] (revolute) or 1 (prismatic)
_SIGMA0 = 1  # [1/m]
_SIGMA1 = 2  # [s/m]
_SIGMA2 = 3  # [N s/m]
_INV_V_S = 4  # 1/v_S [s/m]
_MU_K = 5  # [-]
_MU_DROP = 6  # mu_s - mu_k [-]
_ALPHA = 7  # Stribeck exponent [-]
_QUADRATIC = 8  # 1 when alpha = 2 (no power)
_V_D = 9  # [m/s] (1 without the velocity-dependent sigma1)
_HAS_V_D = 10  # 1 with sigma1(v) = sigma1 exp(-(v/v_d)^2)
_PRELOAD = 11  # N_0 [N]
_SPAN = 12  # bearing span a or guide length l at q = 0 [m]
_SPAN_RATE = 13  # dl/dq [m/m]
_CENTRE = 14  # guide centre along the axis at q = 0 [m]
_CENTRE_RATE = 15  # dc/dq [m/m]
_HAS_CENTRE = 16  # 1 when any joint's guide centre is off the joint origin (the same in every row)
_FIXED = 17  # 1 when G does not depend on q (the same in every row): G is G(0)
_WEIGHTS = 18  # 4 columns: w_A/2, w_B/2, w_C, w_T of N = sum w |.| + N_0
_NEG_RADIUS = 22  # -r: tau_f = -r F
_VISCOUS = 23  # -r sigma2: tau_f at N = 0 per unit v_c [N s] or [N s/m]
_G0 = 24  # then G_0, G_m, G_c, 36 entries each (6 x 6, row-major)
_GM = _G0 + 36
_GC = _GM + 36
N_PARAMS = _GC + 36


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
        damping: sigma1(v_c) [s/m].
        coefficient: c = sigma0 z + sigma1(v_c) dz/dt, the friction force per unit normal force [-].
    """

    contact_velocity: np.ndarray
    rate: np.ndarray
    damping: np.ndarray
    coefficient: np.ndarray


# ------------------------------------------------------------------------------------------------ one state
@kernel
def stribeck_value(params: np.ndarray, k: int, v_c: float) -> float:
    """g(v_c) = mu_k + (mu_s - mu_k) exp(-|v_c/v_S|^alpha) [-] of joint k."""
    ratio = v_c * params[k, _INV_V_S]
    if params[k, _QUADRATIC] != 0.0:  # the usual Gaussian Stribeck curve, alpha = 2: no power
        return params[k, _MU_K] + params[k, _MU_DROP] * np.exp(-(ratio * ratio))
    return params[k, _MU_K] + params[k, _MU_DROP] * np.exp(-(abs(ratio) ** params[k, _ALPHA]))


@kernel
def relaxation_value(params: np.ndarray, k: int, v_c: float) -> float:
    """The relaxation rate lambda = sigma0 |v_c| / g(v_c) [1/s] of joint k (dz/dt = v_c - lambda z)."""
    return params[k, _SIGMA0] * abs(v_c) / stribeck_value(params, k, v_c)


@kernel
def bristle_state(params: np.ndarray, qdot: np.ndarray, z: np.ndarray, contact_velocity: np.ndarray,
                  rate: np.ndarray, damping: np.ndarray, coefficient: np.ndarray) -> None:
    """The bristle kinematics of one state, every joint k.

        v_c = r dq/dt,  dz/dt = v_c - sigma0 |v_c| z / g(v_c),  sigma1(v_c) = sigma1 [exp(-(v_c/v_d)^2)],
        c = sigma0 z + sigma1(v_c) dz/dt

    Args:
        params: :attr:`JointFriction.params`.
        qdot: Joint velocities [rad/s] or [m/s], (n,).
        z: Bristle states [m], (n,).
        contact_velocity: v_c [m/s], (n,), written.
        rate: dz/dt [m/s], (n,), written.
        damping: sigma1(v_c) [s/m], (n,), written.
        coefficient: c [-], (n,), written.
    """
    for k in range(params.shape[0]):
        v_c = params[k, _RADIUS] * qdot[k]
        dz = v_c - relaxation_value(params, k, v_c) * z[k]
        sigma1 = params[k, _SIGMA1]
        if params[k, _HAS_V_D] != 0.0:
            sigma1 = sigma1 * np.exp(-((v_c / params[k, _V_D]) ** 2))
        contact_velocity[k] = v_c
        rate[k] = dz
        damping[k] = sigma1
        coefficient[k] = params[k, _SIGMA0] * z[k] + sigma1 * dz


@kernel
def projection_state(params: np.ndarray, q: np.ndarray, projection: np.ndarray) -> None:
    """G(q) of one state: U = G(q) R, G = G_0 + k(q) G_m + k(q) c(q) G_c with k = 2/l(q), c(q) the guide centre.

    Args:
        params: :attr:`JointFriction.params`.
        q: Joint positions of the friction joints [rad] or [m], (n,) (not read when G is fixed).
        projection: G, (n, 6, 6), written.
    """
    for k in range(params.shape[0]):
        qk = 0.0 if params[k, _FIXED] != 0.0 else q[k]
        gain = 2.0 / (params[k, _SPAN] + params[k, _SPAN_RATE] * qk)
        centred = params[k, _HAS_CENTRE] != 0.0
        moment = gain * (params[k, _CENTRE] + params[k, _CENTRE_RATE] * qk)
        for r in range(6):
            for c in range(6):
                e = 6 * r + c
                g = params[k, _G0 + e] + gain * params[k, _GM + e]
                if centred:
                    g = g + moment * params[k, _GC + e]
                projection[k, r, c] = g


@kernel
def projection_varies(params: np.ndarray) -> bool:
    """Whether G depends on q (the flag is the same in every row): else one G(0) serves every state."""
    return params.shape[0] > 0 and params[0, _FIXED] == 0.0


@kernel
def split_state(params: np.ndarray, u: np.ndarray, normal: np.ndarray) -> None:
    """N of one state from its projected reactions U = [R_A (2), R_B (2), f.e, m.e] [N] of every joint.

        N = w_A |R_A| + w_B |R_B| + w_C |f.e| + w_T |m.e| + N_0,  |x| = sqrt(x.x + eps^2)

    Args:
        params: :attr:`JointFriction.params`.
        u: U, (n, 6).
        normal: N [N], (n,), written.
    """
    for k in range(params.shape[0]):
        a = np.sqrt((u[k, 0] * u[k, 0] + u[k, 1] * u[k, 1]) + _EPS2_BEARING) * params[k, _WEIGHTS]
        b = np.sqrt((u[k, 2] * u[k, 2] + u[k, 3] * u[k, 3]) + _EPS2_BEARING) * params[k, _WEIGHTS + 1]
        c = np.sqrt(u[k, 4] * u[k, 4] + _EPS2) * params[k, _WEIGHTS + 2]
        t = np.sqrt(u[k, 5] * u[k, 5] + _EPS2) * params[k, _WEIGHTS + 3]
        normal[k] = (((a + b) + c) + t) + params[k, _PRELOAD]


@kernel
def split_derivative_state(params: np.ndarray, u: np.ndarray, derivative: np.ndarray) -> None:
    """dN/dU of one state, dN_k/dU_kc = U_kc w_t / |.|_t (t the norm that U_kc enters).

    Args:
        params: :attr:`JointFriction.params`.
        u: U, (n, 6).
        derivative: dN/dU, (n, 6), written.
    """
    for k in range(params.shape[0]):
        a = params[k, _WEIGHTS] / np.sqrt((u[k, 0] * u[k, 0] + u[k, 1] * u[k, 1]) + _EPS2_BEARING)
        b = params[k, _WEIGHTS + 1] / np.sqrt((u[k, 2] * u[k, 2] + u[k, 3] * u[k, 3]) + _EPS2_BEARING)
        derivative[k, 0] = u[k, 0] * a
        derivative[k, 1] = u[k, 1] * a
        derivative[k, 2] = u[k, 2] * b
        derivative[k, 3] = u[k, 3] * b
        derivative[k, 4] = u[k, 4] * (params[k, _WEIGHTS + 2] / np.sqrt(u[k, 4] * u[k, 4] + _EPS2))
        derivative[k, 5] = u[k, 5] * (params[k, _WEIGHTS + 3] / np.sqrt(u[k, 5] * u[k, 5] + _EPS2))


@kernel
def friction_state(params: np.ndarray, contact_velocity: np.ndarray, coefficient: np.ndarray, normal: np.ndarray,
                   torque: np.ndarray, force: np.ndarray) -> None:
    """The friction of one state: F = N c + sigma2 v_c [N], tau_f = -r F [N m] or [N], every joint.

    Args:
        params: :attr:`JointFriction.params`.
        contact_velocity: v_c [m/s], (n,).
        coefficient: c [-], (n,).
        normal: N [N], (n,).
        torque: tau_f [N m] or [N], (n,), written.
        force: F [N], (n,), written.
    """
    for k in range(params.shape[0]):
        f = normal[k] * coefficient[k] + params[k, _SIGMA2] * contact_velocity[k]
        force[k] = f
        torque[k] = params[k, _NEG_RADIUS] * f


@kernel
def viscous_torque_value(params: np.ndarray, k: int, contact_velocity: float) -> float:
    """tau_f of joint k at N = 0: -r sigma2 v_c [N m] or [N]."""
    return params[k, _VISCOUS] * contact_velocity


@kernel
def unit_torque_value(params: np.ndarray, k: int, coefficient: float) -> float:
    """The friction torque per unit normal force of joint k, d tau_f / dN = -r c [m] or [-]."""
    return params[k, _NEG_RADIUS] * coefficient


# ------------------------------------------------------------------------------------------------ a batch
@kernel
def bristle_kinematics(params: np.ndarray, qdot: np.ndarray, z: np.ndarray, out: np.ndarray) -> None:
    """:func:`bristle_state` of b states: qdot, z (b, n) -> out (4, b, n) = v_c, dz/dt, sigma1(v_c), c."""
    for s in range(qdot.shape[0]):
        bristle_state(params, qdot[s], z[s], out[0, s], out[1, s], out[2, s], out[3, s])


@kernel
def relaxation_rates(params: np.ndarray, contact_velocity: np.ndarray, out: np.ndarray) -> None:
    """The relaxation rates lambda = sigma0 |v_c| / g(v_c) [1/s] of b states: v_c (b, n) [m/s] -> out (b, n)."""
    for s in range(contact_velocity.shape[0]):
        for k in range(params.shape[0]):
            out[s, k] = relaxation_value(params, k, contact_velocity[s, k])


@kernel
def friction_torques(params: np.ndarray, contact_velocity: np.ndarray, coefficient: np.ndarray, normal: np.ndarray,
                     torque: np.ndarray, force: np.ndarray) -> None:
    """:func:`friction_state` of b states, every argument (b, n)."""
    for s in range(normal.shape[0]):
        friction_state(params, contact_velocity[s], coefficient[s], normal[s], torque[s], force[s])


@kernel
def split_normal_forces(params: np.ndarray, reactions: np.ndarray, q: np.ndarray, normal: np.ndarray) -> None:
    """N = Psi(G(q) R) of b states: reactions (b, n, 6) [N, N m], q (b, n) -> normal (b, n) [N]."""
    n = params.shape[0]
    projection = np.empty((n, 6, 6))
    u = np.empty((n, 6))
    for s in range(reactions.shape[0]):
        projection_state(params, q[s], projection)
        for k in range(n):
            for r in range(6):
                acc = 0.0
                for c in range(6):
                    acc += projection[k, r, c] * reactions[s, k, c]
                u[k, r] = acc
        split_state(params, u, normal[s])


@kernel
def bristle_energies(params: np.ndarray, z: np.ndarray, normal: np.ndarray, out: np.ndarray) -> None:
    """Energy stored in the bristles, sum over the joints of N sigma0 z^2 / 2 [J]: z [m], N [N] (b, n) -> out (b,)."""
    for s in range(z.shape[0]):
        acc = 0.0
        for k in range(params.shape[0]):
            acc += (normal[s, k] * z[s, k]) * z[s, k] * params[k, _SIGMA0]
        out[s] = 0.5 * acc


@kernel
def friction_powers(force: np.ndarray, contact_velocity: np.ndarray, out: np.ndarray) -> None:
    """Power the friction takes out of the mechanism, sum of F v_c [W]: F [N], v_c [m/s] (b, n) -> out (b,)."""
    for s in range(force.shape[0]):
        acc = 0.0
        for k in range(force.shape[1]):
            acc += force[s, k] * contact_velocity[s, k]
        out[s] = acc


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
    reactions are affine in the normal forces, and so is U. The element holds parameters only (packed in
    :attr:`params` for the kernels); what it computes is returned.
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
        self.mu_k = column("mu_k")
        self.radius = np.where(self.revolute, column("d_a") / 2.0, 1.0)  # [m] revolute, [-] prismatic
        has_v_d = np.array([j.v_d is not None for j in self.joints], dtype=bool)  # sigma1(v) option
        # Bearing span a (revolute, constant) or guide length l(q) = length + length_rate q (prismatic).
        span = np.where(self.revolute, column("a"), column("guide_length"))
        span_rate = np.where(self.revolute, 0.0, column("guide_length_rate"))
        # Centre of the bearings (guide) along the axis from the joint origin: c(q) = offset + offset_rate q.
        centre = np.where(self.revolute, 0.0, column("guide_offset"))
        centre_rate = np.where(self.revolute, 0.0, column("guide_offset_rate"))
        has_centre = bool(np.any(centre != 0.0) or np.any(centre_rate != 0.0))
        fixed = not bool(np.any(span_rate != 0.0)) and not bool(np.any(centre_rate != 0.0))  # G(q) = G(0)
        p = self.params = np.zeros((self.n, N_PARAMS))
        p[:, _RADIUS] = self.radius
        p[:, _SIGMA0] = self.sigma0
        p[:, _SIGMA1] = column("sigma1")
        p[:, _SIGMA2] = column("sigma2")
        p[:, _INV_V_S] = 1.0 / column("v_s")
        p[:, _MU_K] = self.mu_k
        p[:, _MU_DROP] = column("mu_s") - self.mu_k
        p[:, _ALPHA] = column("alpha")
        p[:, _QUADRATIC] = p[:, _ALPHA] == 2.0
        p[:, _V_D] = [j.v_d if j.v_d is not None else 1.0 for j in self.joints]
        p[:, _HAS_V_D] = has_v_d
        p[:, _PRELOAD] = column("preload")
        p[:, _SPAN], p[:, _SPAN_RATE], p[:, _CENTRE], p[:, _CENTRE_RATE] = span, span_rate, centre, centre_rate
        p[:, _HAS_CENTRE], p[:, _FIXED] = has_centre, fixed
        p[:, _NEG_RADIUS] = -self.radius
        p[:, _VISCOUS] = -self.radius * p[:, _SIGMA2]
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
        p[:, _WEIGHTS : _WEIGHTS + 4] = np.stack(
            [np.where(carried, 0.5 * weight_a, 0.0), np.where(carried, 0.5 * weight_b, 0.0), weight_c, weight_t],
            axis=-1,
        ).reshape(self.n, 4)
        g0, gm, gc = self._projections(flag("radial").astype(float), flag("bending").astype(float))
        p[:, _G0:_GM], p[:, _GM:_GC], p[:, _GC:] = (m.reshape(self.n, 36) for m in (g0, gm, gc))

    def _projections(self, radial: np.ndarray, bending: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """G_0, G_m, G_c (n, 6, 6) of U = (G_0 + k G_m + k c G_c) R, with the basis rows b = (e, b1, b2)."""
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
        g0 = np.stack([r * f_1, r * f_2, r * f_1, r * f_2, f_e, m_e], axis=1)
        gm = np.stack([-bend * m_2, bend * m_1, bend * m_2, -bend * m_1, zero, zero], axis=1)
        gc = np.stack([bend * f_1, bend * f_2, -bend * f_1, -bend * f_2, zero, zero], axis=1)
        return g0, gm, gc

    def _batch(self, values: np.ndarray) -> np.ndarray:
        """The values (..., n) as a C-contiguous float64 (b, n) array (one state: (1, n))."""
        values = np.ascontiguousarray(values, dtype=float)
        return values.reshape(math.prod(values.shape[:-1]), self.n)

    def normal_forces(self, reactions: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Effective normal forces from the joint reaction wrenches.

        Args:
            reactions: Wrenches parent -> child in the joint frames, [f, m] [N, N m], shape (b, n, 6).
            q: Joint positions of the friction joints [rad] or [m] (guide length of prismatic joints), shape (b, n).

        Returns:
            N [N], shape (b, n).
        """
        reactions = np.ascontiguousarray(reactions, dtype=float).reshape(-1, self.n, 6)
        normal = np.empty((len(reactions), self.n))
        split_normal_forces(self.params, reactions, self._batch(q), normal)
        return normal

    def relaxation_rate(self, v_c: np.ndarray) -> np.ndarray:
        """sigma0 |v_c| / g(v_c) [1/s], the shape of v_c (..., n): the bristle equation is dz/dt = v_c - rate z."""
        v_c = np.asarray(v_c, dtype=float)
        out = np.empty(v_c.shape)
        relaxation_rates(self.params, self._batch(v_c), out.reshape(-1, self.n))
        return out

    def bristle(self, qdot: np.ndarray, z: np.ndarray) -> Bristles:
        """Contact velocities, bristle rates dz/dt, sigma1(v_c) and the friction coefficients c.

        Args:
            qdot: Joint velocities of the friction joints [rad/s] or [m/s], shape (b, n) (or (n,)).
            z: Bristle states [m], the shape of qdot.

        Returns:
            The bristle kinematics, each the shape of qdot.
        """
        qdot = np.asarray(qdot, dtype=float)
        out = np.empty((4, *qdot.shape))
        bristle_kinematics(self.params, self._batch(qdot), self._batch(z), out.reshape(4, -1, self.n))
        return Bristles(out[0], out[1], out[2], out[3])

    def torques(self, bristles: Bristles, z: np.ndarray, normal_force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Generalized friction forces on the joint coordinates and the friction forces.

        Args:
            bristles: The bristle kinematics of the states (its coefficient holds sigma0 z + sigma1 dz/dt).
            z: Bristle states [m], shape (b, n): those the bristles were computed from.
            normal_force: Effective normal forces N [N], shape (b, n).

        Returns:
            (tau_f [N m] or [N], F [N]), each the shape of normal_force.
        """
        normal = np.asarray(normal_force, dtype=float)
        torque, force = np.empty(normal.shape), np.empty(normal.shape)
        friction_torques(self.params, self._batch(bristles.contact_velocity), self._batch(bristles.coefficient),
                         self._batch(normal), torque.reshape(-1, self.n), force.reshape(-1, self.n))
        return torque, force

    def bristle_energy(self, z: np.ndarray, normal_force: np.ndarray) -> np.ndarray:
        """Energy stored in the bristles, sum of N sigma0 z^2 / 2 [J]: z [m], N [N] (b, n) -> (b,)."""
        out = np.empty(len(normal_force))
        bristle_energies(self.params, z, normal_force, out)
        return out

    def power(self, bristles: Bristles, force: np.ndarray) -> np.ndarray:
        """Power the friction takes out of the mechanism, sum of F v_c [W]: F [N] (b, n) -> (b,)."""
        out = np.empty(len(force))
        friction_powers(force, bristles.contact_velocity, out)
        return out
