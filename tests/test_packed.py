"""The stage kernels' packed arguments (crane_pin/dynamics/packed.py): the same x' as the arguments themselves.

forward_bound and derivative_bound rebuild the plan's arrays at their addresses and call forward_stage and
derivative_stage with them; with the prologue, the single pass's copies out of pinocchio's Data, its reads and the
point elements' kernel run inside forward_bound too. The same compiled stages called with the arguments themselves
(and the prologue's kernels called one by one from Python, as with NUMBA_DISABLE_JIT) must give the same x',
normal forces and reactions, to the bit: for real run states of the forest crane (friction set 1, off) and the
loader crane (its loops: derivative_bound), one state at a time, as a batch, and as a Jacobian's batch.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_corpus import _corpus, _system

from crane_pin.dynamics.packed import pack


def _unpacked(system) -> None:
    """Make every bound plan of the system call its stages with the arguments themselves."""
    for plan in system.stages._plans.values():
        for key, bound in plan.bound.items():
            plan.bound[key] = bound._replace(packed_forward=None, packed_derivative=None)


@pytest.mark.parametrize("case", ["forest-set1", "forest-nofriction", "mobile-point"])
def test_packed_stages_give_the_same_derivative(case: str) -> None:
    corpus = _corpus(case)
    system = _system(corpus)
    times, states = np.asarray(corpus["times"], dtype=float), np.asarray(corpus["states"])
    singles = [system.evaluate(float(t), x).copy() for t, x in zip(times, states, strict=True)]
    batch = system.evaluate_batch(times, states).copy()
    normal = system.forward(times, states).normal.copy()
    jacobian = system.jacobian(float(times[1]), states[1])
    _unpacked(system)
    for k, (t, x) in enumerate(zip(times, states, strict=True)):
        np.testing.assert_array_equal(system.evaluate(float(t), x), singles[k], err_msg=f"state {k}")
    np.testing.assert_array_equal(system.evaluate_batch(times, states), batch)
    np.testing.assert_array_equal(system.forward(times, states).normal, normal)
    np.testing.assert_array_equal(system.jacobian(float(times[1]), states[1]), jacobian)


def test_pack_refuses_an_argument_of_another_kind() -> None:
    floats, ints = np.zeros((2, 3)), np.zeros(4, dtype=np.int64)
    packed = pack(("f2", "i1", "b_", "n_", "x_"), (floats, ints, True, 7, 0.5))
    assert packed.addresses.tolist() == [floats.ctypes.data, ints.ctypes.data]
    assert packed.shapes.tolist() == [[2, 3, 1, 1], [4, 1, 1, 1]]
    assert packed.integers.tolist() == [1, 7] and packed.numbers.tolist() == [0.5]
    with pytest.raises(TypeError, match="argument 0 is int64 1-d"):
        pack(("f2",), (ints,))
    with pytest.raises(TypeError, match="argument 0 is float64 2-d, contiguous False"):
        pack(("f2",), (np.zeros((3, 4))[:, ::2],))
    with pytest.raises(TypeError, match="2 arguments for 1 kinds"):
        pack(("f1",), (floats, ints))
