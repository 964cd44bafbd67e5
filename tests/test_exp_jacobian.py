"""The free-flyers' SE(3) exponential Jacobian kernel: pinocchio's Jexp6 to the bit, and the derivative of exp6.

The derivative x' of a free-flyer's increments xi solves v = J_exp6(xi) dxi/dt (derivative.py). The kernel
(derivative.exp6_jacobian) repeats pinocchio's operations, so x' is the one pinocchio's Jexp6 gave before (the corpus
of x' holds its round-off); and J_exp6 is the right Jacobian of exp: exp6(xi + h d) = exp6(xi) exp6(h J_exp6(xi) d
+ O(h^2)), checked by central differences of pin.exp6 and pin.log6.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from crane_pin.dynamics.derivative import exp6_jacobian, exp_jacobians

RNG = np.random.default_rng(20261221)
# rotation sizes [rad]: at rest, the series (below eps^(1/4) = 1.2e-4), pinocchio's cancellation near 1e-3, a turn
SCALES = (0.0, 1e-9, 1e-5, 1.2e-4, 3e-4, 1e-3, 1e-2, 0.3, 1.0, 3.0)


def _increments(scale: float, count: int) -> np.ndarray:
    xi = RNG.standard_normal((count, 6))
    w = xi[:, 3:]
    xi[:, 3:] = scale * w / np.linalg.norm(w, axis=1)[:, None] * RNG.uniform(0.5, 2.0, (count, 1))
    return xi


@pytest.mark.parametrize("scale", SCALES)
def test_kernel_is_pinocchios_jexp6_to_the_bit(scale: float) -> None:
    out = np.empty((6, 6))
    for xi in _increments(scale, 300):
        exp6_jacobian(xi, out)
        assert np.array_equal(out, pin.Jexp6(xi)), xi


@pytest.mark.parametrize("scale", (1e-2, 0.3, 1.0, 3.0))
def test_kernel_is_the_right_jacobian_of_exp6(scale: float) -> None:
    h = 1e-6
    out = np.empty((6, 6))
    for xi in _increments(scale, 20):
        exp6_jacobian(xi, out)
        inverse = pin.exp6(xi).inverse()
        columns = np.empty((6, 6))
        for k in range(6):
            step = np.zeros(6)
            step[k] = h
            ahead = pin.log6(inverse * pin.exp6(xi + step)).vector
            behind = pin.log6(inverse * pin.exp6(xi - step)).vector
            columns[:, k] = (ahead - behind) / (2 * h)
        assert np.abs(columns - out).max() <= 1e-8 * max(1.0, np.abs(out).max())


def test_batch_shares_state_0s_matrices_where_the_configuration_is_shared() -> None:
    from crane_pin.scenario import load_scenario
    from crane_pin.simulate import build_system

    system = build_system(load_scenario("forest-crane-nofriction"))
    derivative = system.derivative
    assert derivative.n_flyers >= 1
    nv = system.model.nv
    dq = RNG.standard_normal((4, nv)) * 0.2
    shared = np.array([0, 1, 0, 2], dtype=np.int64)  # states 1 and 3 share state 0's configuration
    out = np.empty((4, derivative.n_flyers, 6, 6))
    exp_jacobians(dq, derivative.index, shared, out)
    first = [int(first) for first, _ in system.assembly.lie_blocks]
    for i, source in ((0, 0), (1, 0), (2, 2), (3, 0)):
        for m, start in enumerate(first):
            assert np.array_equal(out[i, m], pin.Jexp6(dq[source, start : start + 6]))
    exp_jacobians(dq, derivative.index, np.zeros(0, dtype=np.int64), out)
    for i in range(4):
        for m, start in enumerate(first):
            assert np.array_equal(out[i, m], pin.Jexp6(dq[i, start : start + 6]))
