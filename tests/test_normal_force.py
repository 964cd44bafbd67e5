"""The normal-force split of JointFriction against PHYSICS.md section 4 written out literally, and the guide offset.

JointFriction projects the reactions on a per-joint basis (e, b1, b2) to save numpy calls; these tests check that
it computes exactly the 3-D formulas of PHYSICS.md, at random reactions and axes, and that a guide whose centre is
offset from the joint origin carries the two-contact lever rule about that centre.
"""

from __future__ import annotations

import numpy as np
import pytest

from crane_pin.dynamics.elements.friction import SMOOTH_NORM_EPS, FrictionJoint, JointFriction

RNG = np.random.default_rng(20261213)


def _norm(x: np.ndarray) -> float:
    return float(np.sqrt(x @ x + SMOOTH_NORM_EPS**2))


def _physics_md(joint: FrictionJoint, f: np.ndarray, m: np.ndarray, q: float) -> float:
    """PHYSICS.md section 4, term by term, in 3-D vectors (np.cross is fine in a test)."""
    e = np.asarray(joint.axis) / np.linalg.norm(joint.axis)
    f_a = f @ e
    f_r = (f - f_a * e) if joint.radial else np.zeros(3)
    m_e = m @ e
    if not joint.revolute:
        centre = joint.guide_offset + joint.guide_offset_rate * q
        m = m - np.cross(centre * e, f)  # moment about the guide centre
    m_b = (m - (m @ e) * e) if joint.bending else np.zeros(3)
    if joint.revolute:
        delta = (2.0 / joint.a) * np.cross(m_b, e)
        n_a, n_b = _norm((f_r - delta) / 2), _norm((f_r + delta) / 2)
        n_c = _norm(np.array([f_a])) if joint.axial else 0.0
        r = joint.d_a / 2.0
        return (n_a * joint.d_a + n_b * joint.d_b + n_c * joint.d_c) / (2.0 * r) + joint.preload
    length = joint.guide_length + joint.guide_length_rate * q
    delta = (2.0 / length) * np.cross(m_b, e)
    normal = _norm((f_r - delta) / 2) + _norm((f_r + delta) / 2)
    if joint.torsion and joint.guide_width is not None:
        normal += _norm(np.array([m_e])) / joint.guide_width
    return normal + joint.preload


def _joint(revolute: bool, axis: np.ndarray, **changes: object) -> FrictionJoint:
    base: dict[str, object] = dict(
        joint="j", joint_index=1, idx_v=0, revolute=revolute, axis=tuple(axis), sigma0=1e5, sigma1=5.0,
        sigma2=0.0, alpha=2.0, v_s=0.005, v_d=None, mu_k=0.1, mu_s=0.15, a=0.2, d_a=0.085, d_b=0.07, d_c=0.1,
        guide_length=2.6, guide_length_rate=-1.0, guide_width=0.2, guide_offset=1.3, guide_offset_rate=-0.5,
        torsion=not revolute, preload=150.0,
    )
    base.update(changes)
    return FrictionJoint(**base)  # type: ignore[arg-type]


@pytest.mark.parametrize("revolute", [True, False])
@pytest.mark.parametrize(
    "switches",
    [{}, {"radial": False}, {"bending": False}, {"axial": False}, {"torsion": False}],
)
def test_split_equals_physics_md_at_random_reactions(revolute: bool, switches: dict[str, bool]) -> None:
    joints = []
    for _ in range(6):
        axis = RNG.normal(size=3)
        joints.append(_joint(revolute, axis / np.linalg.norm(axis), **switches))
    friction = JointFriction(joints)
    reactions = RNG.normal(scale=[5e3, 5e3, 5e3, 2e3, 2e3, 2e3], size=(4, len(joints), 6))
    q = RNG.uniform(0.0, 2.0, size=(4, len(joints)))
    normal = friction.normal_forces(reactions, q)
    for b in range(4):
        for k, joint in enumerate(joints):
            expected = _physics_md(joint, reactions[b, k, :3], reactions[b, k, 3:], q[b, k])
            assert normal[b, k] == pytest.approx(expected, rel=1e-12)


def test_telescope_guide_takes_the_lever_rule_about_the_overlap_centre() -> None:
    """A telescope (axis x, frame origin at its rear end) with overlap l = 2.6 - z carries a vertical load W at
    distance s ahead of its origin. The contacts sit at c -/+ l/2 with c = l/2, i.e. at 0 and l from the origin:
    the lever rule gives R_front = W s / l, R_rear = W (1 - s/l), and N = |R_rear| + |R_front|."""
    z, w, s = 1.5, 1.3e4, 3.1  # [m], [N], [m]: the load hangs beyond the jib tip (s > l)
    length = 2.6 - z
    joint = _joint(False, np.array([1.0, 0.0, 0.0]), torsion=False, preload=0.0)
    friction = JointFriction([joint])
    # The reaction of the parent on the child at the child's origin: force +W z_hat holds the load, moment
    # m = s x_hat x (-W z_hat) ... as the wrench that balances the load: f = (0, 0, W), m = (0, -W s, 0) about y.
    reaction = np.array([[[0.0, 0.0, w, 0.0, -w * s, 0.0]]])
    normal = friction.normal_forces(reaction, np.array([[z]]))[0, 0]
    front = w * s / length  # contact at the jib tip (x = l): pushes up
    rear = w * (1.0 - s / length)  # contact at the rear end (x = 0): pushes down when s > l
    assert normal == pytest.approx(abs(front) + abs(rear), rel=1e-10)
    assert normal == pytest.approx(w * (2.0 * s / length - 1.0), rel=1e-10)
