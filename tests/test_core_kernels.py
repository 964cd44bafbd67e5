"""The core's kernels against physics: output points are the time derivatives of their positions, the energies are
pinocchio's, the reduced equations hold for the accelerations and residual the glue assembles, the free-flyer rate
integrates to the body's motion, and the small dense solve is LAPACK's."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from crane_pin.dynamics.derivative import solve_small
from crane_pin.dynamics.outputs import body_energies, point_kinematics
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system

RNG = np.random.default_rng(20261221)


@pytest.fixture(scope="module")
def forest() -> object:
    return build_system(load_scenario("forest-crane-nofriction"))


def _random_motion(system: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    model = system.model  # type: ignore[attr-defined]
    q = pin.integrate(model, system.q_ref, 0.3 * RNG.standard_normal(model.nv))  # type: ignore[attr-defined]
    return q, RNG.standard_normal(model.nv), RNG.standard_normal(model.nv)


def _joint_buffers(system: object, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, ...]:
    """The oMi buffer, velocities and accelerations of every joint after forwardKinematics(q, v, a), batch of 1."""
    rigid = system.rigid  # type: ignore[attr-defined]
    pin.forwardKinematics(system.model, rigid.data, q, v, a)  # type: ignore[attr-defined]
    views = rigid.views
    return views.placement[None].copy(), views.v[None].copy(), views.a[None].copy()


def _points(system: object, buffers: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    outputs = system.outputs  # type: ignore[attr-defined]
    n, k = len(outputs._point_joints), len(outputs._point_axes)
    position, velocity, acceleration, local = (np.empty((1, m, 3)) for m in (n, n, n, k))
    placement, joint_velocity, joint_acceleration = buffers
    point_kinematics(placement, joint_velocity, joint_acceleration, outputs._point_joints, outputs._point_local,
                     outputs._point_axes, position, velocity, acceleration, local)
    return position[0], velocity[0], acceleration[0], local[0]


def test_output_points_are_the_derivatives_of_their_positions(forest: object) -> None:
    """Along q(t) = q (+) (t v + t^2/2 a) the points' velocities and accelerations are the central differences of
    their positions (step 1e-4 s: 1e-7 of the values)."""
    model = forest.model  # type: ignore[attr-defined]
    for _ in range(3):
        q, v, a = _random_motion(forest)
        position, velocity, acceleration, local = _points(forest, _joint_buffers(forest, q, v, a))

        def at(t: float, q: np.ndarray = q, v: np.ndarray = v, a: np.ndarray = a) -> np.ndarray:
            zero = np.zeros(model.nv)
            return _points(forest, _joint_buffers(forest, pin.integrate(model, q, t * v + 0.5 * t * t * a), zero,
                                                  zero))[0]

        h = 1e-4
        before, after = at(-h), at(h)
        np.testing.assert_allclose(at(0.0), position, atol=1e-12)
        scale = np.abs(velocity).max() + np.abs(acceleration).max()
        assert np.abs((after - before) / (2 * h) - velocity).max() < 1e-7 * scale
        assert np.abs((after - 2 * position + before) / (h * h) - acceleration).max() < 1e-4 * scale
        # the seat's acceleration in its link axes has the world acceleration's length
        np.testing.assert_allclose(np.linalg.norm(local, axis=-1), np.linalg.norm(acceleration[: len(local)], axis=-1),
                                   rtol=1e-12, atol=1e-12)


def test_energies_are_pinocchios(forest: object) -> None:
    """1/2 v^T M v and -sum m_j g . c_j of the kernel are pinocchio's kinetic and potential energies."""
    model, data, outputs = forest.model, forest.data, forest.outputs  # type: ignore[attr-defined]
    for _ in range(3):
        q, v, _ = _random_motion(forest)
        placement, velocity, _ = _joint_buffers(forest, q, v, np.zeros(model.nv))
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        centres = np.empty((1, len(outputs._body_joints), 3))
        kinetic, potential, load = np.empty(1), np.empty(1), np.empty(1)
        body_energies(placement, outputs._body_joints, outputs._body_local, outputs.weight, v[None], mass[None],
                      velocity, outputs._load_joints, outputs.load_inertia, centres, kinetic, potential, load)
        assert kinetic[0] == pytest.approx(pin.computeKineticEnergy(model, data, q, v), rel=1e-12)
        assert potential[0] == pytest.approx(pin.computePotentialEnergy(model, data, q), rel=1e-12, abs=1e-6)


def test_the_reduced_equations_hold_for_the_assembled_accelerations(forest: object) -> None:
    """T^T r = 0 for the residual r = b + M (a - a_known) - tau of the solved accelerations: the free coordinates
    are in balance (to 1e-9 of the weight), and a - a_known = T a_F."""
    layout = forest.layout  # type: ignore[attr-defined]
    x = forest.initial_state()  # type: ignore[attr-defined]
    x[layout.v] = RNG.standard_normal(layout.n_free)
    record = forest.forward(np.array([2.0]), x[None])  # type: ignore[attr-defined]
    residual = record.bias + ((record.a - record.a_known)[:, None] @ record.mass)[:, 0] - record.joint_tau
    balance = (residual[:, None] @ record.transfer)[:, 0]
    assert np.abs(balance).max() < 1e-9 * forest.weight_scale  # type: ignore[attr-defined]
    np.testing.assert_array_equal(record.a - record.a_known, (record.transfer @ record.a_free[..., None])[..., 0])
    np.testing.assert_allclose(record.drive_load, residual[:, forest.prescribed],  # type: ignore[attr-defined]
                               rtol=1e-12, atol=1e-12 * forest.weight_scale)  # type: ignore[attr-defined]


def test_the_free_flyer_rate_integrates_to_the_body_velocity(forest: object) -> None:
    """q_ref (+) (dq + h dq') = (q_ref (+) dq) (+) h v to O(h^2) (h = 1e-6 s: 1e-5 of the step): x' of a
    free-flyer's increments solves v = J_exp6(dq) dq'."""
    asm, layout, model = forest.assembly, forest.layout, forest.model  # type: ignore[attr-defined]
    (index, position), = asm.lie_blocks
    x = forest.initial_state()  # type: ignore[attr-defined]
    x[position : position + 6] = [0.1, -0.2, 0.05, 0.4, -0.3, 0.8]  # a turned chassis, far from the chart's edge
    x[layout.v] = RNG.standard_normal(layout.n_free)
    record = forest.forward(np.array([2.0]), x[None])  # type: ignore[attr-defined]
    rate = record.xdot[0, position : position + 6]
    dq, v = record.dq[0], record.v[0]
    h = 1e-6
    step = np.zeros(model.nv)
    step[index : index + 6] = h * rate
    moved = pin.integrate(model, asm.q_ref, dq + step)
    body = np.zeros(model.nv)
    body[index : index + 6] = h * v[index : index + 6]
    expected = pin.integrate(model, pin.integrate(model, asm.q_ref, dq), body)
    assert np.abs(pin.difference(model, expected, moved)).max() < 1e-5 * h * (1 + np.abs(rate).max()) ** 2


def test_the_small_solve_is_lapacks() -> None:
    """Gaussian elimination with partial pivoting gives numpy's solution; a singular matrix is reported."""
    for n in (1, 3, 6):
        matrix, rhs = RNG.standard_normal((n, n)), RNG.standard_normal(n)
        out = np.empty(n)
        assert solve_small(matrix, rhs, out)
        np.testing.assert_allclose(out, np.linalg.solve(matrix, rhs), rtol=1e-12, atol=1e-12)
    singular = np.ones((3, 3))
    assert not solve_small(singular, np.ones(3), np.empty(3))
