"""The friction kernels on problems with known answers: the fixed point of the normal force, the reduced solve.

The friction-reaction fixed point N = Psi(R_0 + B N) is checked on one prismatic guide whose radial reaction grows
with its own normal force, f_r = W + beta N, so that N = |W + beta N| (up to the smooth norm's eps):

- beta = 0.5: plain iteration contracts, N = W / (1 - beta);
- beta = -3: iteration diverges (slope 3), the fixed point N = W / (1 - beta) exists: Newton's method finds it;
- beta = 2: no fixed point (N = W + 2 N < 0): the frictionless normal force W, counted as unconverged.

The reduced solve is checked against numpy's dense solve, and a mass matrix that is not positive definite against
the message the solver gives.
"""

from __future__ import annotations

import numpy as np
import pytest

from crane_pin.dynamics.elements.friction import FrictionJoint, JointFriction
from crane_pin.dynamics.friction_loop import ITERATE, buffer_fields, buffer_size, friction_solve
from crane_pin.dynamics.solve import ReducedSolve
from crane_pin.errors import SolverError

TOL = 1e-10
LOAD = 1000.0  # [N]: W, the radial load at N = 0


def _guide() -> JointFriction:
    """One prismatic joint along x whose normal force is its radial reaction |f_r| (no bending, no torsion)."""
    joint = FrictionJoint(
        joint="j", joint_index=1, idx_v=0, revolute=False, axis=(1.0, 0.0, 0.0), sigma0=1e5, sigma1=5.0,
        sigma2=2.0, alpha=2.0, v_s=0.005, v_d=None, mu_k=0.1, mu_s=0.15, bending=False, torsion=False,
    )
    return JointFriction([joint])


def _solve(beta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """friction_solve for states with f_r = W + beta N (trial 0: N = 0, trial 1: N = 1 N): (N, tau_f, counts)."""
    friction = _guide()
    b = len(beta)
    reactions = np.zeros((b * 2, 1, 6))
    reactions[0::2, 0, 2] = LOAD
    reactions[1::2, 0, 2] = LOAD + beta
    # b states, 1 element, nv = 1, no free coordinates, 1 active element, 2 trials, no wrenches, no cuts
    layout = np.array([b, 1, 1, 0, 1, 2, 0, 0, 0, 0], dtype=np.int64)
    flat = np.zeros(buffer_size(layout))
    bristles, out, counts = (buffer_fields(flat, layout)[i] for i in (0, 6, 9))
    bristles[0], bristles[3] = 0.01, 0.1  # v_c [m/s], c [-]
    index = np.array([0, 0, 0], dtype=np.int64)  # friction_q, source, active
    friction_solve(friction.params, index, layout, 1, ITERATE, False, TOL, 50, np.zeros((b, 1)), reactions,
                   np.zeros((b, 1)), np.ones((b, 1, 1)), flat)
    return out[0, :, 0].copy(), out[1, :, 0].copy(), counts.copy()


def test_a_contracting_state_converges_by_iteration() -> None:
    """beta = 0.5: N_k - N_k-1 = W beta^k; one state alone stops at W 0.5^k / (W + 1 N) <= tol: k = 34."""
    normal, torque, counts = _solve(np.array([0.5]))
    assert normal[0] == pytest.approx(LOAD / 0.5, rel=1e-9)
    assert counts.tolist()[:3] == [34, 34, 0]
    assert counts[3] <= TOL
    # F = N c + sigma2 v_c, tau_f = -F (prismatic)
    assert torque[0] == pytest.approx(-(normal[0] * 0.1 + 2.0 * 0.01), rel=1e-12)


def test_a_diverging_iteration_hands_over_to_newton() -> None:
    """beta = -3: N = |W - 3 N| has the fixed points W/4 and W/2; iteration grows the change by 3 each time.

    One state alone: 4 iterations of its own (the change does not halve by the fourth), 4 more of the batch
    iteration from the frictionless start, then Newton's method, exact in one step on the linear branch: 9.
    """
    normal, _, counts = _solve(np.array([-3.0]))
    assert normal[0] == pytest.approx(abs(LOAD - 3.0 * normal[0]), rel=1e-12)
    assert normal[0] in (pytest.approx(LOAD / 4.0), pytest.approx(LOAD / 2.0))
    assert counts.tolist() == [9, 4, 0, 0.0]


def test_a_state_without_fixed_point_takes_the_frictionless_normal_force() -> None:
    """beta = 2: N = |W + 2 N| has no solution; Newton's steps end at N = 0 (clipped) for all 50 steps."""
    normal, _, counts = _solve(np.array([2.0]))
    assert normal[0] == pytest.approx(LOAD, rel=1e-12)
    assert counts.tolist()[:3] == [4 + 4 + 50, 4, 1]


def test_a_batch_solves_each_state_as_alone() -> None:
    """Each state of a batch gets the normal force it gets alone; the batch iteration is scaled by the current
    iterate, max |N_k - N_k-1| / (max |N_k-1| + 1 N): beta = 0.5 stops at k = 33, beta = 0.25 at k = 17.
    The largest count of a state is the batch iteration's, without Newton's steps."""
    normal, _, counts = _solve(np.array([0.5, -3.0, 2.0, 0.25]))
    np.testing.assert_allclose(normal[[0, 2, 3]], [LOAD / 0.5, LOAD, LOAD / 0.75], rtol=1e-9)
    assert normal[1] == pytest.approx(abs(LOAD - 3.0 * normal[1]), rel=1e-12)
    assert counts.tolist()[:3] == [33 + (4 + 1) + (4 + 50) + 17, 33, 1]


def _spd(rng: np.random.Generator, b: int, n: int) -> np.ndarray:
    a = rng.normal(size=(b, n, n))
    return a @ a.transpose(0, 2, 1) + n * np.eye(n)


@pytest.mark.parametrize("loops", [False, True])
def test_the_reduced_solve_equals_a_dense_solve(loops: bool) -> None:
    rng = np.random.default_rng(17)
    b, nv = 5, 7
    free = np.array([0, 2, 3, 6])
    mass = _spd(rng, b, nv)
    transfer = np.zeros((b, nv, len(free)))
    transfer[:, free, np.arange(len(free))] = 1.0
    if loops:
        transfer[:, [1, 4, 5]] = rng.normal(size=(b, 3, len(free)))
    reduced = transfer.transpose(0, 2, 1) @ mass @ transfer
    rhs = rng.normal(size=(b, len(free), 3))
    solve = ReducedSolve(free, loops)
    x = solve.solve(solve.factor(mass, transfer, np.zeros(b)), rhs)
    np.testing.assert_allclose(x, np.linalg.solve(reduced, rhs), rtol=1e-10, atol=1e-12)


def test_a_mass_matrix_that_is_not_positive_definite_is_refused() -> None:
    rng = np.random.default_rng(3)
    mass = _spd(rng, 3, 4)
    mass[2, 1, 1] = -1.0  # the third state: its second leading minor is negative
    free = np.arange(4)
    solve = ReducedSolve(free, False)
    with pytest.raises(SolverError, match=r"t=0.25 s: the mass matrix of the free coordinates is not positive "
                                          r"definite \(pivot 2\)"):
        solve.factor(mass, np.zeros((3, 4, 4)), np.array([0.0, 0.125, 0.25]))
