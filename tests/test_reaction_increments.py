"""The trials' joint reactions as increments of one rnea equal pinocchio's rnea of every trial (rnea is affine in
the accelerations and the external wrenches at fixed q and v), and a joint whose motion subspace moves is detected."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from crane_pin.dynamics.reaction_increments import constant_subspaces
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system

RNG = np.random.default_rng(20261220)


@pytest.mark.parametrize("name", ["forest-crane", "mobile-crane-rigid"])
def test_increments_equal_one_rnea_per_trial(name: str) -> None:
    system = build_system(load_scenario(name))
    rigid, model = system.rigid, system.rigid.model
    joints = np.arange(1, model.njoints, dtype=np.int64)  # every joint's reaction
    b, trials, n_wrench = 3, 4, len(rigid.wrench_joints)
    x = np.repeat(system.initial_state()[None, :], b, axis=0)
    record = system.forward(np.zeros(b), x, derivative=False)  # a record of b states: q, v
    record.q[:] = [pin.integrate(model, record.q[s], 0.2 * RNG.standard_normal(model.nv)) for s in range(b)]
    record.v[:] = RNG.standard_normal((b, model.nv))
    a = RNG.standard_normal((b * trials, model.nv))
    wrench = 1e3 * RNG.standard_normal((b * trials, n_wrench, 6))
    rows = np.repeat(np.arange(b), trials)
    expected = rigid.rnea(record, a, wrench, rows=rows, joints=joints)
    got = rigid.trial_reactions(record, a, wrench, joints, varying_wrench=True)
    assert np.abs(got - expected).max() <= 1e-11 * np.abs(expected).max()
    same = np.repeat(wrench[::trials], trials, axis=0)  # the trials' wrenches equal: only the accelerations differ
    expected = rigid.rnea(record, a, same, rows=rows, joints=joints)
    got = rigid.trial_reactions(record, a, same, joints, varying_wrench=False)
    assert np.abs(got - expected).max() <= 1e-11 * np.abs(expected).max()


def test_a_configuration_dependent_subspace_is_detected() -> None:
    model = pin.Model()
    inertia = pin.Inertia.FromBox(2.0, 0.1, 0.2, 0.3)
    first = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "spin")
    model.appendBodyToJoint(first, inertia, pin.SE3.Identity())
    assert constant_subspaces(model) is not None
    second = model.addJoint(first, pin.JointModelUniversal(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])),
                            pin.SE3.Identity(), "universal")
    model.appendBodyToJoint(second, inertia, pin.SE3.Identity())
    assert constant_subspaces(model) is None
