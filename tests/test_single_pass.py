"""The open cranes' single pinocchio pass: crba(q, WORLD) and rnea(q, v, a_known) without the external wrenches per
state, then the wrenches' exact increments over the batch (reaction_increments.wrench_increments).

rnea is affine in f_ext at fixed (q, v, a): the bias b = rnea(q, v, a_known, 0) - sum_i J_i^T f_ext,i and the kept
reactions data.f_j - (subtree wrenches of j) must equal pinocchio's rnea(q, v, a_known, f_ext) and its data.f, for
real run states of the forest crane (tests/data/corpus_*.npz) with friction on and off, one by one, as one batch
and as a Jacobian's batch (whose columns share the configuration or the velocity with the first). The batched
configurations q = integrate(q_ref, dq) must equal pin.integrate's (the arithmetic steps over the batch; a
free-flyer's exponential stays pin.integrate's, to the bit).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_corpus import _corpus, _system

from crane_pin.dynamics.rigid_body import integration_table, open_configurations

RELATIVE = 1e-10
RNG = np.random.default_rng(20261221)


def _rnea_with_wrenches(system, record) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio's rnea(q, v, a_known, f_ext) of each state, and its data.f (b, njoints, 6)."""
    rigid = system.rigid
    model = rigid.model
    data = model.createData()
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    tau, forces = [], []
    for i in range(record.batch):
        for w, j in enumerate(rigid.wrench_joints):
            fext[int(j)] = pin.Force(record.wrench[i, w])
        tau.append(pin.rnea(model, data, record.q[i], record.v[i], record.a_known[i], fext).copy())
        forces.append(np.array([data.f[j].vector for j in range(model.njoints)]))
    return np.array(tau), np.array(forces)


def _assert_state_by_state(got: np.ndarray, want: np.ndarray, what: str) -> None:
    for i in range(len(want)):
        scale = float(np.abs(want[i]).max())
        error = float(np.abs(got[i] - want[i]).max())
        assert error <= RELATIVE * scale, f"{what}, state {i}: {error:.3g} of {scale:.3g}"


def corpus_batches(corpus, system) -> list[tuple[np.ndarray, np.ndarray, np.ndarray | None]]:
    """(times, states, shared) of the corpus's run states, its stress states, its Jacobian's columns, two singles."""
    columns = corpus["columns_states"]
    batches = [
        (corpus["times"], corpus["states"], None),
        (corpus["stress_times"], corpus["stress_states"], None),
        (np.full(len(columns), float(corpus["columns_t"])), columns, system._jacobian_shared),
    ]
    return batches + [(corpus["times"][k : k + 1], corpus["states"][k : k + 1], None)
                      for k in (0, len(corpus["times"]) - 1)]


def bias_record(case: str, system, times: np.ndarray, states: np.ndarray, shared: np.ndarray | None):
    """The forward record of a batch, its bias and kept data.f checked against pinocchio's rnea with the wrenches."""
    record = system.forward(np.asarray(times, dtype=float), states, shared=shared, derivative=False)
    assert record.base_world and record.rnea_base is not None  # (the single pass ran, and kept data.f)
    tau, forces = _rnea_with_wrenches(system, record)
    what = f"{case}, {len(times)} states" + (" (Jacobian)" if shared is not None else "")
    _assert_state_by_state(record.bias, tau, f"{what}: bias")
    _assert_state_by_state(record.rnea_base[1], forces, f"{what}: data.f")
    return record


@pytest.mark.parametrize("case", ["forest-set1", "forest-set2", "forest-nofriction"])
def test_bias_and_kept_reactions_equal_rnea_with_the_wrenches(case: str) -> None:
    corpus = _corpus(case)
    system = _system(corpus)
    assert system.rigid.single_pass
    for times, states, shared in corpus_batches(corpus, system):
        record = bias_record(case, system, times, states, shared)
        expected_q = [pin.integrate(system.rigid.model, system.assembly.q_ref, dq) for dq in record.dq]
        assert np.abs(record.q - expected_q).max() <= 1e-14


def test_bias_without_kept_reactions_is_rnea_with_the_wrenches() -> None:
    corpus = _corpus("forest-nofriction")  # no friction trials: an evaluation with x' keeps no data.f
    system = _system(corpus)
    record = system.forward(np.asarray(corpus["times"], dtype=float), corpus["states"])
    assert record.rnea_base is None and record.unforced is not None
    _assert_state_by_state(record.bias, _rnea_with_wrenches(system, record)[0], "forest-nofriction, x'")


def _model(*joints: pin.JointModel) -> pin.Model:
    model, parent = pin.Model(), 0
    for k, joint in enumerate(joints):
        parent = model.addJoint(parent, joint, pin.SE3.Random(), f"j{k}")
        model.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    return model


def test_configurations_equal_pin_integrate() -> None:
    model = _model(pin.JointModelRUBZ(), pin.JointModelPX(), pin.JointModelRY(),
                   pin.JointModelRevoluteUnaligned(0.6, 0.0, 0.8), pin.JointModelTranslation(), pin.JointModelRUBX())
    table = integration_table(model)
    assert table is not None
    q_ref = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    dq = 3.0 * RNG.standard_normal((5, model.nv))  # (the unbounded joints past a half turn)
    dq[3] = 0.0
    q = np.empty((len(dq), model.nq))
    fresh = np.ones(len(dq), dtype=np.bool_)
    fresh[4] = False  # state 0's configuration
    open_configurations(table, q_ref, dq, np.arange(len(dq), dtype=np.int64), fresh, q)
    expected = np.array([pin.integrate(model, q_ref, step) for step in dq])
    expected[4] = expected[0]
    assert np.abs(q - expected).max() <= 4e-16


def test_a_joint_without_an_arithmetic_step_keeps_pin_integrate() -> None:
    assert integration_table(_model(pin.JointModelRZ(), pin.JointModelFreeFlyer())) is None
    assert integration_table(_model(pin.JointModelRZ(), pin.JointModelSpherical())) is None
    assert integration_table(_model(pin.JointModelRZ(), pin.JointModelPlanar())) is None
