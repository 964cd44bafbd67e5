"""The loader crane's single pass: the velocity terms from the closure's oMi, then crba and rnea without wrenches.

With closed loops and constant motion subspaces, RigidBody._velocity_pass takes the joints' velocities and
accelerations at a = 0 from the closure's oMi by the tree's recursion (rigid_body.loop_motion_terms) instead of
pinocchio's forwardKinematics(q, v, 0) per state, and the bias from rnea(q, v, a_known) without the external wrenches
plus their exact increments. Two methods must agree, for real run states of the loader crane (tests/data/corpus_*.npz:
point load, rigid box, slings), one by one, as one batch, stressed, and as a Jacobian's batch (whose columns share
the configuration or the velocity with the first):

- the recursion's data.v and data.a equal forwardKinematics(q, v, 0)'s, and the points' joint velocities and the
  dependent known accelerations a_D = -C_D^-1 (C_P a_P + gamma) equal those computed from pinocchio's (the kernel
  loop_velocity_terms fed with forwardKinematics' copies), to 1e-10 of their peak (1e-14 at the start, at rest);
- the bias equals pinocchio's rnea(q, v, a_known, f_ext) with the element wrenches, and the kept reactions its
  data.f, to 1e-10 of each state's peak.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_corpus import _corpus, _system
from test_single_pass import bias_record, corpus_batches

from crane_pin.dynamics.rigid_body import loop_velocity_terms

CASES = ["mobile-point", "mobile-rigid", "mobile-slings"]


def _pinocchio_velocity_terms(system, record, moving: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                             np.ndarray]:
    """forwardKinematics(q, v, 0) of the moving states (data.v, data.a), and the points' joint velocities and a_known
    from them by the same kernel as before (loop_velocity_terms, over copies of data.v, data.a and oMi)."""
    rigid, model = system.rigid, system.rigid.model
    data = model.createData()
    b, nj = len(moving), model.njoints
    velocity, acceleration, placement = np.empty((b, nj, 6)), np.empty((b, nj, 6)), np.empty((b, nj, 12))
    for k, i in enumerate(moving):
        pin.forwardKinematics(model, data, record.q[i], record.v[i], np.zeros(model.nv))
        velocity[k] = [data.v[j].vector for j in range(nj)]
        acceleration[k] = [data.a[j].vector for j in range(nj)]
        placement[k] = [np.concatenate([data.oMi[j].rotation.T.ravel(), data.oMi[j].translation]) for j in range(nj)]
    joint_velocity, a_known = record.joint_velocity.copy(), record.a_known.copy()
    loops = system.assembly.loops
    loop_velocity_terms(moving, np.zeros(b, dtype=np.bool_), velocity, acceleration, placement, record.cut_rotation,
                        record.cut_translation, rigid._frame_joints, loops.local, loops.table, loops.kept,
                        rigid.point_joints, rigid._dependent, True, record.loop_jacobian, record.loop_solve,
                        joint_velocity, record.mass.copy(), a_known)
    return velocity, acceleration, joint_velocity, a_known


def _assert_close(got: np.ndarray, want: np.ndarray, what: str) -> None:
    """To 1e-10 of the peak, or to 1e-14 (SI units) at a state at rest, whose velocity products are round-off."""
    scale = float(np.abs(want).max())
    error = float(np.abs(got - want).max())
    assert error <= 1e-10 * scale + 1e-14, f"{what}: {error:.3g} of {scale:.3g}"


@pytest.mark.parametrize("case", CASES)
def test_velocity_terms_from_the_closure_equal_forward_kinematics(case: str) -> None:
    corpus = _corpus(case)
    system = _system(corpus)
    rigid = system.rigid
    assert rigid.loop_reactions.active and rigid.increments
    for times, states, shared in corpus_batches(corpus, system):
        record = system.forward(np.asarray(times, dtype=float), states, shared=shared, derivative=False)
        b = record.batch
        kind = np.zeros(b, dtype=int) if shared is None else np.asarray(shared[:b]).copy()
        kind[0] = 0
        moving = np.flatnonzero(kind != 2).astype(np.int64)  # (SAME_QV columns copy state 0's velocity terms)
        buffers = rigid._loop_buffers(len(moving))
        velocity, acceleration, joint_velocity, a_known = _pinocchio_velocity_terms(system, record, moving)
        what = f"{case}, {b} states" + (" (Jacobian)" if shared is not None else "")
        _assert_close(buffers.velocity, velocity, f"{what}: data.v")
        _assert_close(buffers.acceleration, acceleration, f"{what}: data.a at a = 0")
        _assert_close(record.joint_velocity, joint_velocity, f"{what}: the points' joint velocities")
        _assert_close(record.a_known, a_known, f"{what}: a_known (a_D from gamma)")


@pytest.mark.parametrize("case", CASES)
def test_loop_bias_and_kept_reactions_equal_rnea_with_the_wrenches(case: str) -> None:
    corpus = _corpus(case)
    system = _system(corpus)
    for times, states, shared in corpus_batches(corpus, system):
        bias_record(case, system, times, states, shared)
