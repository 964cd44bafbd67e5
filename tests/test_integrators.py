"""Integrators: RK4's order 4 on the pendulum and on the forest crane, ETDRK4's order and exactness."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from conftest import CaseWriter, pendulum_urdf
from scipy.integrate import solve_ivp

from crane_pin.errors import ScenarioError
from crane_pin.integrators import RK4Stepper, Stepper, make_stepper, phi_functions
from crane_pin.simulate import build_system
from crane_pin.system import System

Rhs = Callable[[float, np.ndarray], np.ndarray]


def _run(stepper: Stepper, t_end: float) -> np.ndarray:
    """Step to t_end (the steppers land on their t_bound) and return the final state."""
    while stepper.t < t_end:
        stepper.step()
    assert stepper.t == pytest.approx(t_end, abs=1e-12)
    return np.array(stepper.x)


def _order(fun: Rhs, x0: np.ndarray, t_end: float, steps: list[float], rows: slice) -> tuple[float, list[float]]:
    """Fitted slope of log |x_rk4(t_end) - x_ref(t_end)| vs log dt, the reference being dop853 at rtol 1e-13."""
    reference = _run(make_stepper("dop853", fun, 0.0, x0, t_end, rtol=1e-13, atol=1e-14), t_end)
    errors = [float(np.max(np.abs(_run(make_stepper("rk4", fun, 0.0, x0, t_end, dt=dt), t_end) - reference)[rows]))
              for dt in steps]
    return float(np.polyfit(np.log(steps), np.log(errors), 1)[0]), errors


@pytest.fixture(scope="module")
def pendulum(write_case: CaseWriter) -> System:
    """A physical pendulum (2 kg, CoG 1 m below the pivot) released at rest from 90 degrees."""
    urdf = pendulum_urdf(mass=2.0, com=1.0, inertia=0.01)
    return build_system(write_case(urdf, """
model = "model.urdf"
duration = 1.0
[initial]
mode = "explicit"
q = { swing = 1.5707963267948966 }
""", name="pendulum_order"))


@pytest.fixture(scope="module")
def forest(write_case: CaseWriter, forest_urdf_text: str) -> System:
    """The forest crane, no friction, drives held, started off its equilibrium (base unloaded, swing moving)."""
    drives = "\n".join(f'[drives.{j}]\nkind = "prescribed"\nprofile = [{{ type = "hold" }}]' for j in
                       ("j1", "j2", "j3", "j4", "j7"))
    return build_system(write_case(forest_urdf_text, f"""
model = "model.urdf"
duration = 0.5
friction_set = "none"
[initial]
mode = "explicit"
q = {{ j1 = 0.0, j2 = 0.35, j3 = -0.90, j4 = 1.5, j7 = 0.0 }}
v = {{ j5 = 0.3, j6 = -0.2 }}
{drives}
""", name="forest_order"))


def test_rk4_is_of_order_4_on_the_pendulum(pendulum: System) -> None:
    """Global error at t = 1 s ~ dt^4 (the large-amplitude pendulum is smooth and nonlinear)."""
    rows = slice(0, 2 * pendulum.n_free)
    slope, errors = _order(pendulum.evaluate, pendulum.initial_state(), 1.0, [0.02, 0.01, 0.005, 0.0025], rows)
    assert 3.8 <= slope <= 4.2, errors
    assert errors[-1] > 1e-13  # still above the reference's own error


def test_rk4_is_of_order_4_on_the_forest_crane(forest: System) -> None:
    """Global error at t = 0.5 s ~ dt^4 on the 8 free coordinates of the crane bouncing on its legs."""
    rows = slice(0, 2 * forest.n_free)
    slope, errors = _order(forest.evaluate, forest.initial_state(), 0.5, [4e-3, 2e-3, 1e-3, 5e-4], rows)
    assert 3.8 <= slope <= 4.2, errors
    assert errors[-1] > 1e-12


LinearPart = Callable[[float, np.ndarray], tuple[slice, np.ndarray]]


def _scalar(lam: float, forcing: Callable[[float], float], nonlinear: float) -> tuple[Rhs, LinearPart]:
    """z' = c(t) - lam z + eps sin z, with its stiff linear part -lam."""

    def fun(t: float, z: np.ndarray) -> np.ndarray:
        return np.array([forcing(t) - lam * z[0] + nonlinear * math.sin(z[0])])

    def linear(t: float, z: np.ndarray) -> tuple[slice, np.ndarray]:
        return slice(0, 1), np.array([-lam])

    return fun, linear


def test_etdrk4_is_of_order_4() -> None:
    """z' = cos 2t - 50 z + 0.5 sin z: ETDRK4 (the linear part exponential) converges with order 4."""
    fun, linear = _scalar(50.0, lambda t: math.cos(2.0 * t), 0.5)
    z0 = np.array([1.0])
    reference = solve_ivp(fun, (0.0, 1.0), z0, method="DOP853", rtol=1e-13, atol=1e-15).y[0, -1]
    steps = [0.01, 0.005, 0.0025, 0.00125]
    errors = [abs(_run(RK4Stepper(fun, 0.0, z0, 1.0, dt, linear=linear), 1.0)[0] - reference) for dt in steps]
    slope = float(np.polyfit(np.log(steps), np.log(errors), 1)[0])
    assert 3.8 <= slope <= 4.2, errors


@pytest.mark.parametrize("lam_dt", [0.3, 6.0, 600.0])
def test_etdrk4_is_exact_for_constant_forcing(lam_dt: float) -> None:
    """z' = c - lam z, c constant: z(t) = c/lam + (z0 - c/lam) exp(-lam t), reproduced to 1e-14 at any lam dt
    (classical RK4 is unstable beyond lam dt = 2.785)."""
    dt, c, z0 = 0.01, 3.0, 1.0
    lam = lam_dt / dt
    fun, linear = _scalar(lam, lambda t: c, 0.0)
    stepper = RK4Stepper(fun, 0.0, np.array([z0]), 0.1, dt, linear=linear)
    while stepper.t < 0.1 - 1e-12:
        stepper.step()
        exact = c / lam + (z0 - c / lam) * math.exp(-lam * stepper.t)
        assert stepper.x[0] == pytest.approx(exact, rel=1e-14, abs=0.0)
    assert stepper.steps == 10


def test_phi_functions_match_their_closed_forms() -> None:
    """phi_1..3 from the series (|z| < 0.5) and the closed forms agree with exact values: phi_k(0) = 1/k!, and
    phi_1(-1) = 1 - 1/e, phi_2(-1) = 1/e, phi_3(-1) = 1/2 - 1/e (from phi_k(z) = (phi_k-1(z) - 1/(k-1)!)/z)."""
    phi1, phi2, phi3 = phi_functions(np.array([0.0, -1.0, -0.4999, -0.5001]))
    e = math.exp(-1.0)
    np.testing.assert_allclose(phi1[:2], [1.0, 1.0 - e], rtol=1e-15)
    np.testing.assert_allclose(phi2[:2], [0.5, e], rtol=1e-15)
    np.testing.assert_allclose(phi3[:2], [1.0 / 6.0, 0.5 - e], rtol=1e-14)
    for z, values in ((-0.4999, (phi1[2], phi2[2], phi3[2])), (-0.5001, (phi1[3], phi2[3], phi3[3]))):
        exact1 = math.expm1(z) / z
        exact2 = (exact1 - 1.0) / z
        exact3 = (exact2 - 0.5) / z
        np.testing.assert_allclose(values, [exact1, exact2, exact3], rtol=1e-12)


def test_unknown_method_is_a_scenario_error() -> None:
    """The message names the key and the value, and lists the methods."""
    with pytest.raises(ScenarioError, match=r"^\[solver\] method='euler': unknown method \(methods: rk4, dopri"):
        make_stepper("euler", lambda t, x: x, 0.0, np.zeros(1), 1.0)


def _stiff_oscillator() -> tuple[np.ndarray, Rhs]:
    """x'' + 2 zeta omega x' + omega^2 x = 0 (omega = 2 pi 7 Hz, zeta = 1.3 %) beside a stiff decay (1e5 1/s)."""
    omega, zeta = 2.0 * math.pi * 7.0, 0.013
    a = np.array([[0.0, 1.0, 0.0], [-(omega**2), -2.0 * zeta * omega, 1e3], [0.0, 0.0, -1e5]])
    return a, lambda t, x: a @ x


def test_stage_batched_radau_steps_like_scipy_radau() -> None:
    """The three stages evaluated as one batch (with f at the step's start, the previous step's end) give scipy's
    Radau iterates: the same steps, the same solution to the bit; and the solution of a linear stiff system
    matches exp(A t) x0 to the tolerance's order."""
    from scipy.linalg import expm

    a, fun = _stiff_oscillator()
    x0, t_end, rtol = np.array([0.01, 0.0, 1.0]), 2.0, 1e-6
    batched_calls = []

    def batch(times: np.ndarray, states: np.ndarray) -> np.ndarray:  # the same numbers as fun, row by row
        batched_calls.append(len(times))
        return np.array([fun(t, x) for t, x in zip(times, states, strict=True)])

    jac = lambda t, x: a  # noqa: E731
    one_by_one = make_stepper("radau", fun, 0.0, x0, t_end, rtol=rtol, atol=1e-12, jac=jac)
    stages = make_stepper("radau", fun, 0.0, x0, t_end, rtol=rtol, atol=1e-12, jac=jac, fun_batch=batch)
    assert type(stages.solver).__name__ == "StageBatchedRadau"  # type: ignore[attr-defined]
    times_a, times_b = [], []
    while one_by_one.t < t_end:
        one_by_one.step()
        times_a.append(one_by_one.t)
    while stages.t < t_end:
        stages.step()
        times_b.append(stages.t)
    assert times_a == times_b
    assert np.array_equal(one_by_one.x, stages.x)
    # f at each step's end joins the next step's first batch (4 states); scipy evaluates it after the last step too
    assert batched_calls.count(4) == len(times_b) - 1 and set(batched_calls) == {3, 4}
    assert stages.stats()["evaluations"] == one_by_one.stats()["evaluations"] - 1  # each state counts as one
    exact = expm(a * t_end) @ x0
    assert np.max(np.abs(stages.x[:2] - exact[:2])) < 100 * rtol * np.max(np.abs(x0[:2]))


def test_stage_batched_radau_takes_scipy_s_steps_on_van_der_pol() -> None:
    """crane-pin's Radau against scipy's on van der Pol at mu = 1000 over 3000 s (about two relaxation periods):
    rejected steps, failed collocation solves and Jacobian updates all happen, and both take the same steps to the
    bit (the times, the solution, the dense output inside the last step, the LU and Jacobian counts)."""
    import scipy.integrate as sp_integrate

    from crane_pin.radau import StageBatchedRadau

    mu = 1000.0

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        return np.array([y[1], mu * (1 - y[0] ** 2) * y[1] - y[0]])

    def jac(t: float, y: np.ndarray) -> np.ndarray:
        return np.array([[0.0, 1.0], [-2 * mu * y[0] * y[1] - 1, mu * (1 - y[0] ** 2)]])

    def batch(times: np.ndarray, states: np.ndarray) -> np.ndarray:
        return np.array([fun(t, x) for t, x in zip(times, states, strict=True)])

    y0, t_end = np.array([2.0, 0.0]), 3000.0
    ours = StageBatchedRadau(fun, 0.0, y0, t_end, fun_batch=batch, jac=jac, rtol=1e-6, atol=1e-8)
    solve, failed, solves = ours._solve_collocation, [], 0

    def counted(*args: object) -> tuple[bool, int, np.ndarray, float | None]:
        nonlocal solves
        solves += 1
        result = solve(*args)  # type: ignore[arg-type]
        if not result[0]:
            failed.append(result[1])
        return result

    ours._solve_collocation = counted  # type: ignore[method-assign]
    theirs = sp_integrate.Radau(fun, 0.0, y0, t_end, rtol=1e-6, atol=1e-8, jac=jac)
    runs = []
    for solver in (ours, theirs):
        times = []
        while solver.status == "running":
            solver.step()
            times.append(solver.t)
        t_old, t = solver.t_old, solver.t
        dense = solver.dense_output()(np.array([t_old, 0.5 * (t_old + t)]))  # type: ignore[union-attr]
        runs.append((times, solver.y.copy(), dense, solver.nlu, solver.njev))
    assert runs[0][0] == runs[1][0] and len(runs[0][0]) > 100
    assert np.array_equal(runs[0][1], runs[1][1]) and np.array_equal(runs[0][2], runs[1][2])
    assert runs[0][3:] == runs[1][3:] and runs[0][4] > 10  # Jacobian updates happened, the same
    assert failed and solves > len(runs[0][0])  # failed collocation solves, and attempts beyond the accepted steps


def test_lapack_factor_checks_finiteness_exactly() -> None:
    """The Newton matrices' finite check: a nan or inf entry raises scipy's ValueError, also when only mu / h - J_ii
    overflows; the matrices of crane-pin's Radau are scipy's (mu / h) I - J to the bit, signed zeros included."""
    from crane_pin.radau import _MU_COMPLEX, _MU_REAL, StageBatchedRadau, lapack_factor

    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="infs or NaNs"):
            lapack_factor(np.array([[1.0, bad], [0.0, 1.0]]))
    rng = np.random.default_rng(3)
    n = 7
    jacobian = rng.standard_normal((n, n)) * 1e3
    jacobian[rng.random((n, n)) < 0.4] = 0.0
    jacobian[rng.random((n, n)) < 0.2] = -0.0
    radau = StageBatchedRadau(lambda t, y: -y, 0.0, np.ones(n), 1.0, fun_batch=lambda t, y: -y,
                              jac=lambda t, y: -np.eye(n))
    matrices: list[np.ndarray] = []
    radau.lu = lambda matrix, finite: matrices.append(matrix.copy()) or (matrix, np.zeros(n))  # type: ignore
    h = 3.7e-4
    radau._factor(h, jacobian)
    for bad, where in ((np.inf, (0, 3)), (np.nan, (2, 2)), (-1.7e308, (1, 1))):  # the last: mu / h - J_11 = inf
        spoiled = jacobian.copy()
        spoiled[where] = bad
        with pytest.raises(ValueError, match="infs or NaNs"), np.errstate(over="ignore"):
            radau._factor(3.64e-308 if bad == -1.7e308 else h, spoiled)  # (mu_real / h = 1e308)
    identity = np.identity(n)
    for ours, scipy_s in zip(matrices, (_MU_REAL / h * identity - jacobian, _MU_COMPLEX / h * identity - jacobian),
                             strict=True):
        assert ours.dtype == scipy_s.dtype and ours.tobytes() == scipy_s.tobytes()


@pytest.mark.parametrize(("method", "scenario"), [("bdf", "forest-crane"), ("radau", "mobile-crane")])
def test_the_stiff_steppers_are_crane_pin_s_and_import_no_scipy_integrate(method: str, scenario: str) -> None:
    """make_stepper('bdf' or 'radau', jac=..., fun_batch=...) steps with crane_pin.bdf.BDF or
    crane_pin.radau.StageBatchedRadau; a 1 ms run of the scenario with that method, in a fresh interpreter, leaves
    scipy.integrate unimported (0.2-0.25 s of start-up)."""
    import subprocess
    import sys

    from crane_pin.bdf import BDF
    from crane_pin.radau import StageBatchedRadau

    stepper = make_stepper(method, lambda t, x: -x, 0.0, np.ones(1), 1.0, jac=lambda t, x: -np.eye(1),
                           fun_batch=lambda t, x: -x)
    assert isinstance(stepper.solver, {"bdf": BDF, "radau": StageBatchedRadau}[method])  # type: ignore[attr-defined]
    code = (f"import sys; from crane_pin.simulate import simulate; r = simulate({scenario!r}, "
            f"overrides=['duration=0.001']); assert r.attrs['solver_stats']['method'] == {method!r}; "
            "print(int('scipy.integrate' in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


@pytest.mark.parametrize("method", ["BDF", "Radau"])
def test_lapack_lu_gives_scipy_s_steps_to_the_bit(method: str) -> None:
    """The LAPACK-direct LU of the stiff solvers: the same steps and solution as scipy's lu_factor and lu_solve
    (the same LAPACK routines), the factorizations counted, and the solution of the linear stiff system is
    exp(A t) x0 to the tolerance's order; a non-finite Newton matrix raises scipy's ValueError."""
    import scipy.integrate as sp_integrate
    from scipy.linalg import expm

    from crane_pin.integrators import lapack_lu

    a, fun = _stiff_oscillator()
    x0, t_end = np.array([0.01, 0.0, 1.0]), 2.0
    runs = []
    for lean in (False, True):
        solver = getattr(sp_integrate, method)(fun, 0.0, x0, t_end, rtol=1e-6, atol=1e-12, jac=lambda t, x: a)
        if lean:
            lapack_lu(solver)
        times = []
        while solver.status == "running":
            solver.step()
            times.append(solver.t)
        runs.append((times, solver.y.copy(), solver.nlu))
    assert runs[0][0] == runs[1][0] and np.array_equal(runs[0][1], runs[1][1]) and runs[0][2] == runs[1][2] > 0
    exact = expm(a * t_end) @ x0  # (BDF's global error over the oscillator's periods: 6e-4 of its amplitude)
    bound = (1e3 if method == "BDF" else 1e2) * 1e-6 * np.max(np.abs(x0[:2]))
    assert np.max(np.abs(runs[1][1][:2] - exact[:2])) < bound
    solver = getattr(sp_integrate, method)(fun, 0.0, x0, t_end, jac=lambda t, x: a)
    lapack_lu(solver)
    with pytest.raises(ValueError, match="infs or NaNs"):
        solver.lu(np.full((3, 3), np.nan))
