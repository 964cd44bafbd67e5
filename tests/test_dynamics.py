"""The dynamics core: the loop Jacobian C and the drift gamma against finite differences at random configurations,
and one evaluation as a pure function of (t, x)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import CaseWriter
from test_loops import SLIDER_CRANK, SLIDER_SCENARIO

from crane_pin.dynamics.data_views import DataViews
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system, initial_state

RNG = np.random.default_rng(20261215)


def _closures(system: object) -> tuple[pin.Model, pin.Data, DataViews, object]:
    model = system.model  # type: ignore[attr-defined]
    data = model.createData()
    return model, data, DataViews(model, data), system.loops  # type: ignore[attr-defined]


def _phi(model: pin.Model, data: pin.Data, views: DataViews, loops: object, q: np.ndarray) -> np.ndarray:
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    return loops.residual(views)  # type: ignore[attr-defined]


def _random_configuration(system: object, spread: float) -> np.ndarray:
    model = system.model  # type: ignore[attr-defined]
    return pin.integrate(model, system.q_ref, spread * RNG.standard_normal(model.nv))  # type: ignore[attr-defined]


@pytest.fixture(scope="module", params=["mobile-crane", "slider-revolute", "slider-spherical"])
def looped(request: pytest.FixtureRequest, write_case: CaseWriter) -> object:
    if request.param == "mobile-crane":
        return build_system(load_scenario("mobile-crane"))
    kind = request.param.split("-")[1]
    return build_system(write_case(SLIDER_CRANK.replace("{kind}", kind), SLIDER_SCENARIO))


def test_loop_jacobian_equals_finite_differences(looped: object) -> None:
    """C dq = dPhi along every coordinate, by central differences on the manifold (h = 1e-6), at 5 random
    configurations near the assembled one (the loops open there: C holds off the closure manifold too)."""
    model, data, views, loops = _closures(looped)
    h = 1e-6
    for _ in range(5):
        q = _random_configuration(looped, 0.05)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        jacobian = loops.jacobians(data, loops.geometries(views))[0]  # type: ignore[attr-defined]
        numeric = np.empty_like(jacobian)
        for i in range(model.nv):
            step = np.zeros(model.nv)
            step[i] = h
            plus = _phi(model, data, views, loops, pin.integrate(model, q, step))
            minus = _phi(model, data, views, loops, pin.integrate(model, q, -step))
            numeric[:, i] = (plus - minus) / (2 * h)
        np.testing.assert_allclose(jacobian, numeric, rtol=0, atol=1e-7 * max(1.0, np.abs(jacobian).max()))


def test_loop_drift_gamma_equals_the_second_derivative(looped: object) -> None:
    """gamma = d2 Phi(q (+) t v)/dt2 at t = 0 (a = 0), by the central second difference (h = 1e-4)."""
    model, data, views, loops = _closures(looped)
    h = 1e-4
    for _ in range(5):
        q = _random_configuration(looped, 0.05)
        v = RNG.standard_normal(model.nv)
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        gamma = loops.gamma(views, loops.geometries(views))  # type: ignore[attr-defined]
        plus = _phi(model, data, views, loops, pin.integrate(model, q, h * v))
        middle = _phi(model, data, views, loops, q)
        minus = _phi(model, data, views, loops, pin.integrate(model, q, -h * v))
        numeric = (plus - 2.0 * middle + minus) / h**2
        np.testing.assert_allclose(gamma, numeric, rtol=0, atol=1e-5 * max(1.0, np.abs(gamma).max()))


@pytest.mark.parametrize("name", ["forest-crane", "mobile-crane-slings"])
def test_an_evaluation_is_a_pure_function_of_the_state(name: str) -> None:
    """f(t1, x1), then f(t2, x2) (another batch size too), then f(t1, x1) again: bit-identical derivatives and
    outputs. Nothing is read from "the last evaluation"."""
    system = build_system(load_scenario(name))
    x1, _ = initial_state(system)
    x2 = x1.copy()
    layout = system.layout
    x2[layout.v] += 0.05 * RNG.standard_normal(layout.n_free)
    if layout.n_friction:
        x2[layout.z] += 1e-7 * RNG.standard_normal(layout.n_friction)
    first = system.evaluate(2.0, x1).copy()
    sample = system.sample(2.0, x1)
    system.evaluate(7.5, x2)
    system.evaluate_batch(np.array([7.5, 3.0, 0.1]), np.stack([x2, x1, x2]))
    system.jacobian(7.5, x2)
    system.sample(7.5, x2)
    np.testing.assert_array_equal(system.evaluate(2.0, x1), first)
    again = system.sample(2.0, x1)
    assert set(again) == set(sample)
    for key, value in sample.items():
        np.testing.assert_array_equal(again[key], value, err_msg=key)
    # the batch path gives the scalar path's derivatives (to the friction loop's tolerance)
    batch = system.evaluate_batch(np.array([2.0, 2.0]), np.stack([x1, x1]))
    np.testing.assert_allclose(batch[0], first, rtol=1e-8, atol=1e-8 * np.abs(first).max())


@pytest.mark.parametrize("name", ["forest-crane", "mobile-crane-slings"])
def test_the_jacobian_that_shares_kinematics_equals_the_column_by_column_one(name: str) -> None:
    """The stiff solvers' Jacobian copies the configuration terms (closure, C, M) into its velocity columns and the
    whole kinematics into its bristle and slip columns; evaluating every column from scratch gives the same
    matrix, bit for bit."""
    system = build_system(load_scenario(name))
    x, _ = initial_state(system)
    layout = system.layout
    x[layout.v] += 1e-3 * RNG.standard_normal(layout.n_free)
    x[layout.z] += 1e-7 * RNG.standard_normal(layout.n_friction)
    x[layout.slip] += 1e-5 * RNG.standard_normal(layout.n_slip)
    shared = system.jacobian(2.0, x)
    system._jacobian_shared = None  # type: ignore[attr-defined]
    np.testing.assert_array_equal(shared, system.jacobian(2.0, x))
