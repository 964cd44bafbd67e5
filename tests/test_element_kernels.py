"""The element kernels against physics: point rates, the virtual work of the point wrenches, the energy rates.

- The world velocities and accelerations of points (points.py) are the time derivatives of their positions along a
  motion of the loader crane with slings (floating truck, hook and box: free-flyers).
- The joint wrenches of point forces do the virtual work of the forces: tau = sum_p J_p^T F_p, as pinocchio's rnea
  sees them as external forces.
- Each element's stored energy E and dissipated power D from the kernels satisfy dE/dt = -sum F . v - D along the
  motion (supports with pads sliding and sticking, springs and ropes), and a flexible drive's actuator delivers
  dE/dt + D + the power into the joint.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from crane_pin.dynamics.data_views import DataViews
from crane_pin.dynamics.elements import Drive, Drives, LineForces, Supports
from crane_pin.profiles import Cycloidal, Linear, Profile
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system


@pytest.fixture(scope="module")
def slings():  # noqa: ANN201
    """The loader crane with the box on four slings (its element points on the truck, the boom, the hook, the box)."""
    return build_system(load_scenario("mobile-crane-slings"))


def _joint_arrays(views: DataViews, joints: np.ndarray) -> tuple[np.ndarray, ...]:
    """The joints' rotations, positions, velocities and accelerations as one state's batch (copies)."""
    return (views.rotation[joints][None].copy(), views.translation[joints][None].copy(), views.v[joints][None].copy(),
            views.a[joints][None].copy())


def test_point_velocities_and_accelerations_are_the_rates_of_the_positions(slings) -> None:  # noqa: ANN001
    """Along q(t) = q0 + v t + a t^2 / 2 (on the configuration manifold), central differences of r_p(t)."""
    model, points = slings.model, slings.assembly.points
    data = model.createData()
    views = DataViews(model, data)
    rng = np.random.default_rng(3)
    q0 = slings.q_ref
    v, a = 0.3 * rng.standard_normal(model.nv), 0.3 * rng.standard_normal(model.nv)
    joints = points.unique

    def positions(t: float) -> np.ndarray:
        pin.forwardKinematics(model, data, pin.integrate(model, q0, v * t + 0.5 * a * t * t))
        rotation, translation, _, _ = _joint_arrays(views, joints)
        return points.positions(rotation, translation)[0]

    at = positions(0.0)
    pin.forwardKinematics(model, data, q0, v, a)
    rotation, translation, velocity, acceleration = _joint_arrays(views, joints)
    np.testing.assert_allclose(points.positions(rotation, translation)[0], at, rtol=0, atol=1e-14)
    h = 1e-5  # [s]
    rate = (positions(h) - positions(-h)) / (2 * h)
    np.testing.assert_allclose(points.velocities(rotation, velocity)[0], rate, rtol=0, atol=1e-8)
    h = 1e-4
    second_rate = (positions(h) - 2 * at + positions(-h)) / h**2
    np.testing.assert_allclose(points.accelerations(rotation, velocity, acceleration)[0], second_rate, rtol=0,
                               atol=2e-6)


def test_point_wrenches_do_the_virtual_work_of_the_forces(slings) -> None:  # noqa: ANN001
    """Rnea's generalized forces of the wrenches as f_ext equal sum_p J_p^T F_p (J_p by central differences)."""
    model, points = slings.model, slings.assembly.points
    data = model.createData()
    views = DataViews(model, data)
    rng = np.random.default_rng(5)
    q0 = pin.integrate(model, slings.q_ref, 0.05 * rng.standard_normal(model.nv))
    force = 1e3 * rng.standard_normal((1, points.n, 3))
    joints = points.unique
    pin.forwardKinematics(model, data, q0)
    rotation = _joint_arrays(views, joints)[0]
    wrench = points.wrenches(rotation, force)[0]
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    for k, j in enumerate(joints):
        if j > 0:  # a force on the world does nothing
            fext[int(j)] = pin.Force(wrench[k])
    zero = np.zeros(model.nv)
    generalized = pin.rnea(model, data, q0, zero, zero) - pin.rnea(model, data, q0, zero, zero, fext)
    h, expected = 1e-6, np.zeros(model.nv)
    for k in range(model.nv):
        step = np.zeros(model.nv)
        step[k] = h
        moved = []
        for sign in (1.0, -1.0):
            pin.forwardKinematics(model, data, pin.integrate(model, q0, sign * step))
            moved.append(points.positions(*_joint_arrays(views, joints)[:2])[0])
        expected[k] = np.sum(force[0] * (moved[0] - moved[1])) / (2 * h)
    np.testing.assert_allclose(generalized, expected, rtol=0, atol=1e-8 * np.abs(expected).max())


def _supports() -> Supports:
    """Two legs and four pads of different stiffness, damping and friction."""
    stiffness = np.array([[1e5, 2e5, 3e5], [4e5, 1e5, 2e5]] + [[1e5, 1e5, 1e6]] * 4)
    damping = np.array([[1e3, 2e3, 3e3], [1e3, 1e3, 1e3]] + [[2e3, 2e3, 1e4]] * 4)
    return Supports([f"s{k}" for k in range(6)], np.zeros((6, 3)), stiffness, damping,
                    np.array([False, False, True, True, True, True]), np.array([0.6, 0.6, 0.5, 0.5, 0.05, 0.4]))


def test_support_energy_rate_balances_power_and_dissipation() -> None:
    """dE/dt (d moving with v, the patches' slip with ds/dt) = -sum F . v - D, for legs and for pads that stick,
    slide (pad 4's mu of 0.05 saturates it) and lift off (pad 5 is above the ground)."""
    supports = _supports()
    rng = np.random.default_rng(11)
    position = 1e-3 * rng.standard_normal((1, 6, 3))
    position[0, 2:5, 2] = -np.array([1e-3, 2e-3, 3e-3])  # pads 2-4 compressed
    position[0, 4, :2] = 0.01  # pad 4 pulled sideways by 10 mm: k_t e = 1 kN > mu f_n
    position[0, 5, 2] = 1e-3  # pad 5 lifted
    velocity = 0.01 * rng.standard_normal((1, 6, 3))
    slip = 1e-4 * rng.standard_normal((1, 4, 2))
    state = supports.forces(position, velocity, slip)
    assert state.contact[0].tolist() == [True, True, True, True, True, False]
    force = state.force[0]
    assert np.hypot(*force[4, :2]) == pytest.approx(0.05 * force[4, 2], rel=1e-12)  # sliding: at the limit
    assert np.all(state.slip_rate[0, 3] == state.patch_deflection[0, 3] / 1e-3)  # lifted: springs back in 1 ms
    h = 1e-7
    energy = [supports.forces(position + s * h * velocity, velocity, slip + s * h * state.slip_rate).elastic_energy[0]
              for s in (1.0, -1.0)]
    rate = (energy[0] - energy[1]) / (2 * h)
    power = -np.sum(force * velocity[0]) - state.dissipation[0]
    assert rate == pytest.approx(power, rel=1e-6)


def test_line_energy_rate_balances_power_and_dissipation() -> None:
    """A spring (compressed), a taut rope and a slack rope: dE/dt = -sum F . v - D; the slack rope carries nothing."""
    lines = LineForces(["spring", "rope", "slack"], np.array([1e4, 2e5, 2e5]), np.array([50.0, 300.0, 300.0]),
                       np.array([1.2, 1.0, 3.0]), np.array([False, True, True]))
    rng = np.random.default_rng(2)
    position = rng.standard_normal((1, 6, 3))
    position[0, 1] = position[0, 0] + np.array([0.0, 0.0, 1.0])  # the spring: 1 m, compressed by 0.2 m
    position[0, 3] = position[0, 2] + np.array([0.6, 0.0, 0.81])  # the rope: 1.00648 m, stretched
    velocity = 0.01 * rng.standard_normal((1, 6, 3))
    state = lines.forces(np.zeros(1), position, velocity)
    assert state.slack[0].tolist() == [False, False, True] and state.tension[0, 2] == 0.0
    assert state.tension[0, 0] < 0.0 < state.tension[0, 1]  # the spring pushes, the rope pulls
    np.testing.assert_array_equal(state.force[0, 0::2], -state.force[0, 1::2])
    h = 1e-6
    energy = [lines.forces(np.zeros(1), position + s * h * velocity, velocity).elastic_energy[0] for s in (1.0, -1.0)]
    rate = (energy[0] - energy[1]) / (2 * h)
    power = -np.sum(state.force[0] * velocity[0]) - state.dissipation[0]
    assert rate == pytest.approx(power, rel=1e-6)


def test_flexible_drive_delivers_the_energy_rate_the_dissipation_and_the_joint_power() -> None:
    """tau = k_d (q_dr - q) + c_d (dq_dr/dt - dq/dt) on joint 0, F(t) on joint 1, -c dq/dt on the damped joint 2:
    the delivered power = dE/dt + D + sum_j tau_j dq_j/dt."""
    k_d, c_d, c = 5e4, 300.0, 40.0
    flexible = Profile((Cycloidal(t0=0.0, T=2.0, delta=0.4),), start=0.1)
    force = Profile((Linear(t0=0.0, rate=50.0),), start=100.0)
    drives = Drives([Drive("a", "flexible", 0, 0, flexible, k_d, c_d), Drive("b", "force", 1, 1, force)])
    index, params = drives.kernel_arrays(np.array([2]), np.array([c]))
    q, v = np.array([[0.12, 0.5, -0.3]]), np.array([[0.05, -0.2, 0.7]])

    def loads(t: float, q: np.ndarray) -> tuple:
        out, tau = drives.outputs(1), np.zeros((1, 3))
        drives.reference(np.array([t]), out)
        drives.evaluate(q, v, out, tau, index, params)
        return out, tau

    t = 0.7
    out, tau = loads(t, q)
    reference, rate, _ = flexible(t)
    expected = [k_d * (reference - q[0, 0]) + c_d * (rate - v[0, 0]), force(t)[0], -c * v[0, 2]]
    np.testing.assert_allclose(tau[0], expected, rtol=1e-15)
    assert out.flexible[0, 0] == tau[0, 0] and out.force[0, 0] == tau[0, 1]
    h = 1e-6
    energy = [loads(t + s * h, q + s * h * v)[0].elastic_energy[0] for s in (1.0, -1.0)]
    rate_of_energy = (energy[0] - energy[1]) / (2 * h)
    assert out.power[0] == pytest.approx(rate_of_energy + out.dissipation[0] + np.sum(tau[0] * v[0]), rel=1e-8)
