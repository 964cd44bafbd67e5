"""crane_pin.bdf: scipy's BDF algorithm with the core's LU, and the LU kernels themselves.

The port is checked against scipy's own BDF: with the same LU routines inside, both take the same steps to the bit,
so the algorithm is the same; with their own LUs (LAPACK's getrf against the core's elimination) they differ only by
rounding. Its accuracy is checked on a linear stiff system against exp(A t) x0. That a bdf run imports no
scipy.integrate is checked with the radau one's (tests/test_integrators.py).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from scipy.linalg import expm

from crane_pin.bdf import BDF
from crane_pin.dynamics.linalg import lu_factor_inplace, lu_solve_factored, lu_solve_inplace

Problem = tuple[Callable[[float, np.ndarray], np.ndarray], Callable[[float, np.ndarray], np.ndarray], np.ndarray,
                float, float, float | np.ndarray]


def _van_der_pol() -> Problem:
    """x'' - mu (1 - x^2) x' + x = 0, mu = 1000: the classical stiff relaxation oscillator, over one period."""
    mu = 1000.0

    def f(t: float, y: np.ndarray) -> np.ndarray:
        return np.array([y[1], mu * (1 - y[0] ** 2) * y[1] - y[0]])

    def j(t: float, y: np.ndarray) -> np.ndarray:
        return np.array([[0.0, 1.0], [-2 * mu * y[0] * y[1] - 1, mu * (1 - y[0] ** 2)]])

    return f, j, np.array([2.0, 0.0]), 3000.0, 1e-6, 1e-8


def _robertson() -> Problem:
    """Robertson's chemical kinetics (rates 0.04, 1e4, 3e7), to t = 1e5 s: stiffness ratio 1e11."""

    def f(t: float, y: np.ndarray) -> np.ndarray:
        return np.array([-0.04 * y[0] + 1e4 * y[1] * y[2], 0.04 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] ** 2,
                         3e7 * y[1] ** 2])

    def j(t: float, y: np.ndarray) -> np.ndarray:
        return np.array([[-0.04, 1e4 * y[2], 1e4 * y[1]], [0.04, -1e4 * y[2] - 6e7 * y[1], -1e4 * y[1]],
                         [0.0, 6e7 * y[1], 0.0]])

    return f, j, np.array([1.0, 0.0, 0.0]), 1e5, 1e-6, np.array([1e-8, 1e-12, 1e-8])


def _run(solver: object) -> tuple[list[float], np.ndarray, np.ndarray, int, int]:
    """Step a solver to its end: (times, final y, dense output at two points of the last step, nlu, njev)."""
    times = []
    while solver.status == "running":  # type: ignore[attr-defined]
        solver.step()  # type: ignore[attr-defined]
        times.append(solver.t)  # type: ignore[attr-defined]
    dense = solver.dense_output()  # type: ignore[attr-defined]
    t_old, t = solver.t_old, solver.t  # type: ignore[attr-defined]
    return (times, solver.y.copy(), dense(np.array([t_old, 0.5 * (t_old + t)])),  # type: ignore[attr-defined]
            solver.nlu, solver.njev)  # type: ignore[attr-defined]


@pytest.mark.parametrize("problem", [_van_der_pol, _robertson], ids=["van-der-pol", "robertson"])
def test_bdf_takes_scipy_s_steps_to_the_bit_with_the_same_lu(problem: Callable[[], Problem]) -> None:
    """scipy's BDF with the core's LU inside takes exactly the port's steps: the same times, solution, dense output,
    factorizations and Jacobians (1647 steps of van der Pol, 368 of Robertson)."""
    from scipy.integrate import BDF as ScipyBDF

    f, j, y0, t_end, rtol, atol = problem()
    ours = BDF(f, 0.0, y0.copy(), t_end, rtol=rtol, atol=atol, jac=j)
    theirs = ScipyBDF(f, 0.0, y0.copy(), t_end, rtol=rtol, atol=atol, jac=j)
    lu_owner = BDF(f, 0.0, y0.copy(), t_end, rtol=rtol, atol=atol, jac=j)

    def lu(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        theirs.nlu += 1
        return lu_owner.lu(matrix)

    theirs.lu, theirs.solve_lu = lu, lu_owner.solve_lu
    a, b = _run(ours), _run(theirs)
    assert a[0] == b[0] and len(a[0]) > 300
    assert np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
    assert a[3:] == b[3:]


@pytest.mark.parametrize("problem", [_van_der_pol, _robertson], ids=["van-der-pol", "robertson"])
def test_bdf_with_its_own_lu_differs_from_scipy_only_by_rounding(problem: Callable[[], Problem]) -> None:
    """With LAPACK's LU in scipy and the core's in the port, the step counts agree and the end states agree to a
    few units of the tolerance (the roundings differ, the decisions stay the same)."""
    from scipy.integrate import BDF as ScipyBDF

    f, j, y0, t_end, rtol, atol = problem()
    a = _run(BDF(f, 0.0, y0.copy(), t_end, rtol=rtol, atol=atol, jac=j))
    b = _run(ScipyBDF(f, 0.0, y0.copy(), t_end, rtol=rtol, atol=atol, jac=j))
    assert len(a[0]) == len(b[0])
    scale = np.asarray(atol) + rtol * np.abs(b[1])
    assert np.max(np.abs(a[1] - b[1]) / scale) < 1.0


def test_bdf_solves_a_stiff_linear_system_to_its_tolerance() -> None:
    """x'' + 2 zeta omega x' + omega^2 x = 0 (7 Hz, zeta 1.3 %) beside a decay of 1e5 1/s, against exp(A t) x0:
    the global error after 14 periods is below 1e-3 of the amplitude at rtol 1e-6 (BDF's phase error) and falls at
    least 30-fold per 100-fold tighter tolerance (tolerance proportionality)."""
    omega, zeta = 2.0 * np.pi * 7.0, 0.013
    a = np.array([[0.0, 1.0, 0.0], [-(omega**2), -2.0 * zeta * omega, 1e3], [0.0, 0.0, -1e5]])
    x0, t_end = np.array([0.01, 0.0, 1.0]), 2.0
    exact = expm(a * t_end) @ x0
    errors = []
    for rtol in (1e-6, 1e-8, 1e-10):
        solver = BDF(lambda t, x: a @ x, 0.0, x0, t_end, rtol=rtol, atol=1e-14, jac=lambda t, x: a)
        _run(solver)
        errors.append(np.max(np.abs(solver.y[:2] - exact[:2])) / np.max(np.abs(x0[:2])))
    assert errors[0] < 1e-3
    assert errors[1] < errors[0] / 30 and errors[2] < errors[1] / 30


def test_lu_kernels_factor_and_solve_as_getrf_and_getrs() -> None:
    """P A = L U to 1e-15, solutions against numpy's gesv to 1e-13, and the one-call elimination (which the
    dynamics kernels use) gives the factor-then-solve bits; a singular matrix is reported."""
    rng = np.random.default_rng(7)
    for n in (1, 3, 25, 60):
        matrix = rng.standard_normal((n, n)) + n * np.eye(n) * rng.choice([-1.0, 1.0], n)
        rhs = rng.standard_normal((n, 2))
        factors, pivots = matrix.copy(), np.empty(n, dtype=np.int64)
        assert lu_factor_inplace(factors, pivots)
        permuted = matrix.copy()
        for k, p in enumerate(pivots):
            permuted[[k, p]] = permuted[[p, k]]
        lower, upper = np.tril(factors, -1) + np.eye(n), np.triu(factors)
        assert np.max(np.abs(lower @ upper - permuted)) < 1e-15 * n * np.max(np.abs(matrix))
        solved = rhs.copy()
        lu_solve_factored(factors, pivots, solved)
        reference = np.linalg.solve(matrix, rhs)
        assert np.max(np.abs(solved - reference)) < 1e-13 * np.max(np.abs(reference))
        together, at_once = matrix.copy(), rhs.copy()
        assert lu_solve_inplace(together, at_once)
        assert np.array_equal(at_once, solved) and np.array_equal(together, factors)
    singular = np.array([[1.0, 2.0], [2.0, 4.0]])
    assert not lu_factor_inplace(singular, np.empty(2, dtype=np.int64))


def test_bdf_rejects_non_finite_newton_matrices_as_scipy_does() -> None:
    """A non-finite Newton matrix or right-hand side raises scipy's ValueError (the run reports a diverged
    solver); a singular one gives a nan solution, which Newton's test rejects."""
    solver = BDF(lambda t, x: -x, 0.0, np.ones(2), 1.0, jac=lambda t, x: -np.eye(2))
    with pytest.raises(ValueError, match="infs or NaNs"):
        solver.lu(np.full((2, 2), np.inf))
    factors = solver.lu(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="infs or NaNs"):
        solver.solve_lu(solver.lu(np.eye(2)), np.array([np.nan, 0.0]))
    assert np.isnan(solver.solve_lu(factors, np.ones(2))).all()
