"""The cut-joint kernels: the unit wrenches do the virtual work of C, the joint wrenches per unit multiplier are
C^T lambda through pinocchio's rnea, a batch closes as its states one by one, the kernels' LU solve, and the
kernels as plain Python (NUMBA_DISABLE_JIT=1) compute what the compiled ones do, for every cut type."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import CaseWriter
from test_loops import SLIDER_CRANK, SLIDER_SCENARIO

from crane_pin.dynamics.cuts.loops import (
    Placements,
    _lu_solve,
    jacobian_table,
    placement_pass,
    solve_closure,
    solve_closure_batch,
    world_jacobian,
)
from crane_pin.dynamics.data_views import DataViews
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system

RNG = np.random.default_rng(20261221)
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.fixture(scope="module", params=["mobile-crane", "slider-revolute", "slider-spherical", "slider-planar"])
def looped(request: pytest.FixtureRequest, write_case: CaseWriter) -> object:
    if request.param == "mobile-crane":
        return build_system(load_scenario("mobile-crane"))
    kind = request.param.split("-")[1]
    return build_system(write_case(SLIDER_CRANK.replace("{kind}", kind), SLIDER_SCENARIO))


def _near(system: object, spread: float) -> np.ndarray:
    model = system.model  # type: ignore[attr-defined]
    return pin.integrate(model, system.q_ref, spread * RNG.standard_normal(model.nv))  # type: ignore[attr-defined]


def test_the_unit_wrenches_do_the_virtual_work_of_the_closure_rows(looped: object) -> None:
    """lambda^T C v = F . (v_B - v_A) + M_B . (w_B - w_A) + M_A . w_A per unit multiplier of each row, with the
    frames' velocities from pinocchio, at configurations off the closure (the planar rows' n x d moment on A)."""
    model, loops = looped.model, looped.loops  # type: ignore[attr-defined]
    data = model.createData()
    views = DataViews(model, data)
    for _ in range(4):
        q, v = _near(looped, 0.05), RNG.standard_normal(model.nv)
        placements = Placements.empty(1, 2 * len(loops), model)
        placement_pass(model, data, views, loops, q[None], placements, np.arange(1))
        geometries = loops.geometry_batch(placements.frame_rotation, placements.frame_translation)
        jacobian = loops.jacobians_batch(geometries, placements.jacobian)[0][0]
        force, moment_b, moment_a = (u[0] for u in loops.unit_wrenches_batch(geometries))
        pin.forwardKinematics(model, data, q, v)
        power = np.empty(loops.n_rows)
        for k in range(len(loops)):
            a, b = (pin.getFrameVelocity(model, data, int(f), LWA) for f in loops.frame_ids[2 * k : 2 * k + 2])
            rows = slice(int(loops.offsets[k]), int(loops.offsets[k + 1]))
            power[rows] = (force[rows] @ (b.linear - a.linear) + moment_b[rows] @ (b.angular - a.angular)
                           + moment_a[rows] @ a.angular)
        np.testing.assert_allclose(jacobian @ v, power, rtol=0, atol=1e-12 * max(1.0, np.abs(power).max()))


def test_the_joint_wrenches_of_the_multipliers_are_their_generalized_forces(looped: object) -> None:
    """rnea(q, 0, 0) - rnea(q, 0, 0, f_ext(lambda)) = C^T lambda, with f_ext the wrench matrix times lambda on the
    wrench joints: the cut-joint wrenches on the links and C^T lambda are the same forces."""
    system = looped
    model = system.model  # type: ignore[attr-defined]
    x = system.state_from(_near(system, 0.0), np.zeros(model.nv))  # type: ignore[attr-defined]
    record = system.forward(np.zeros(1), x[None])  # type: ignore[attr-defined]
    data = model.createData()
    joints = system.assembly.wrench_joints  # type: ignore[attr-defined]
    zero = np.zeros(model.nv)
    for _ in range(3):
        multipliers = RNG.standard_normal(record.loop_jacobian.shape[1]) * 1e4
        wrenches = record.loop_wrench_matrix[0] @ multipliers  # (nW, 6) [f, m] in the joint frames
        fext = pin.StdVec_Force()
        for _ in range(model.njoints):
            fext.append(pin.Force.Zero())
        for slot, joint in enumerate(joints):
            fext[int(joint)] = pin.Force(wrenches[slot])
        q = record.q[0]
        generalized = pin.rnea(model, data, q, zero, zero).copy() - pin.rnea(model, data, q, zero, zero, fext)
        want = multipliers @ record.loop_jacobian[0]
        np.testing.assert_allclose(generalized, want, rtol=0, atol=1e-10 * np.abs(want).max())


def test_a_batch_closes_as_its_states_one_by_one(looped: object) -> None:
    """solve_closure_batch of 4 perturbed states: the same q, residuals and Newton counts as each state alone, and
    Newton's quadratic convergence (below 1e-12 within 6 iterations from 2e-2 rad and m off the closure)."""
    system = looped
    model, loops = system.model, system.loops  # type: ignore[attr-defined]
    data = model.createData()
    views = DataViews(model, data)
    q_ref, columns = system.q_ref, system.dependent  # type: ignore[attr-defined]
    dq = 2e-2 * RNG.standard_normal((4, model.nv))
    batch = dq.copy()
    q, residual, iterations, _ = solve_closure_batch(model, data, views, loops, q_ref, batch, columns)
    assert np.all(residual <= 1e-12) and np.all((iterations >= 1) & (iterations <= 6))
    for k in range(len(dq)):
        single = dq[k].copy()
        q_k, residual_k, iterations_k = solve_closure(model, data, views, loops, q_ref, single, columns)
        np.testing.assert_array_equal(q_k, q[k])
        np.testing.assert_array_equal(single, batch[k])
        assert (residual_k, iterations_k) == (residual[k], iterations[k])


def test_the_closure_without_a_jacobian_pass_is_the_closure_with_one(looped: object) -> None:
    """data.J made from forwardKinematics' oMi (world_jacobian) is computeJointJacobians' data.J to the bit, at
    configurations off the closure; so the closure of a batch with the tables gives the same q, residuals, Newton
    counts, placements and J as with a Jacobian pass per state."""
    system = looped
    model, loops, rigid = system.model, system.loops, system.rigid  # type: ignore[attr-defined]
    tables = rigid.tables
    assert tables is not None
    data = model.createData()
    views = DataViews(model, data)
    jacobian = np.empty((6, model.nv))
    for _ in range(5):
        q = _near(system, 0.5)
        pin.computeJointJacobians(model, data, q)
        world_jacobian(tables.tree, tables.subspace, views.placement.copy(), jacobian)
        np.testing.assert_array_equal(jacobian, data.J)
    pair = jacobian_table(model, data, views, tables.tree, tables.subspace, [_near(system, 0.5) for _ in range(3)])
    assert pair is not None
    q_ref, columns = system.q_ref, system.dependent  # type: ignore[attr-defined]
    dq = 2e-2 * RNG.standard_normal((4, model.nv))
    results = []
    for with_tables in (None, pair):
        batch = dq.copy()
        q, residual, iterations, placements = solve_closure_batch(model, data, views, loops, q_ref, batch, columns,
                                                                  tables=with_tables)
        assert np.all(residual <= 1e-12)
        results.append((q, residual, iterations, *placements, batch))
    for without, with_tables in zip(*results, strict=True):
        np.testing.assert_array_equal(with_tables, without)


def test_the_kernels_lu_solve_equals_numpys_and_stops_at_an_exactly_singular_matrix() -> None:
    for m in (1, 2, 4, 7):
        matrix = RNG.standard_normal((m, m))
        rhs = RNG.standard_normal((m, 3))
        want = np.linalg.solve(matrix, rhs)
        lu, got = matrix.copy(), rhs.copy()
        assert _lu_solve(lu, got)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    singular = np.array([[1.0, 2.0], [2.0, 4.0]])
    assert not _lu_solve(singular, np.ones((2, 1)))


def _kernel_outputs(path: str) -> dict[str, list[float]]:
    """What the cut kernels compute for the scenario at path: Phi, C, gamma, unit wrenches at a configuration off
    the closure, the closure from there (q, iterations), and an evaluation's loop matrices and multipliers."""
    system = build_system(load_scenario(path))
    model, loops = system.model, system.loops
    data = model.createData()
    views = DataViews(model, data)
    rng = np.random.default_rng(7)
    q, v = pin.integrate(model, system.q_ref, 0.05 * rng.standard_normal(model.nv)), rng.standard_normal(model.nv)
    pin.computeJointJacobians(model, data, q)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    geometries = loops.geometries(views)
    jacobian, rotation = loops.jacobians(data, geometries)
    out = {"phi": loops.residual(views), "jacobian": jacobian, "rotation": rotation,
           "gamma": loops.gamma(views, geometries), "unit": np.stack(loops.unit_wrenches_batch(geometries))}
    dq = 0.05 * rng.standard_normal((2, model.nv))
    closed, _, iterations, _ = solve_closure_batch(model, data, views, loops, system.q_ref, dq, system.dependent)
    out.update(closed=closed, iterations=iterations.astype(float))
    record = system.forward(np.zeros(1), system.state_from(closed[0], v)[None])
    for name in ("loop_jacobian", "loop_solve", "loop_wrench_matrix", "multipliers", "total_wrench", "xdot"):
        out[name] = getattr(record, name)
    return {k: np.asarray(value, dtype=float).ravel().tolist() for k, value in out.items()}


_NO_JIT_SCRIPT = """
import json, sys
sys.path.insert(0, {tests!r})
from test_cut_kernels import _kernel_outputs
print(json.dumps({{path: _kernel_outputs(path) for path in {paths!r}}}))
"""


def test_the_cut_kernels_as_plain_python_compute_the_same(tmp_path: Path) -> None:
    """NUMBA_DISABLE_JIT=1 runs the same kernels as plain Python: every cut type's outputs agree to rounding."""
    paths = []
    for kind in ("planar", "revolute", "spherical"):
        (tmp_path / kind).mkdir()
        (tmp_path / kind / "model.urdf").write_text(SLIDER_CRANK.replace("{kind}", kind), encoding="utf-8")
        (tmp_path / kind / "case.toml").write_text(SLIDER_SCENARIO, encoding="utf-8")
        paths.append(str(tmp_path / kind / "case.toml"))
    script = _NO_JIT_SCRIPT.format(tests=str(Path(__file__).resolve().parent), paths=paths)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    plain = json.loads(done.stdout.strip().splitlines()[-1])
    for path in paths:
        for name, values in _kernel_outputs(path).items():
            want = np.array(values)
            np.testing.assert_allclose(plain[path][name], want, rtol=0, atol=1e-13 * max(1.0, np.abs(want).max()),
                                       err_msg=f"{path}: {name}")
