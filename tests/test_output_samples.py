"""The output samples against pinocchio itself: every dataset that the output pass feeds, for real run states.

System.sample_batch takes the placements, velocities, accelerations and joint reactions of a sample from the
evaluation's bias rnea (RigidBody.output_pass: oMi composed from its liMi, the joints' velocities and accelerations
by their recursion from liMi, the reactions as the exact increments of its data.f from (a_known, element wrenches)
to (a, total wrenches)), with no pinocchio call of its own. Here the same states go through pinocchio directly:

- forwardKinematics(q, v, a) with a frame at each output point and body CoG: oMf, getFrameVelocity and
  getFrameClassicalAcceleration (LOCAL_WORLD_ALIGNED) give points/* and bodies/* (position, velocity, acceleration;
  acceleration_local = A^T R^T d2r/dt2 in the point's link axes A);
- computeKineticEnergy, computePotentialEnergy and 1/2 nu^T I nu of the load's joints give energy/kinetic,
  energy/potential and energy/load_kinetic; the bodies' CoGs oMi c_j give stability/margin and tipping_line;
- rnea(q, v, a, f_ext) with the total wrenches (element and cut-joint wrenches) gives joints/*/reaction (data.f).

Each must agree to 1e-9 of the dataset's peak over the states. The reaction of a free body's joint (the chassis'
free-flyer, the load's joint) is the residual of the body's own equations of motion, zero to round-off: a reaction's
peak is taken as at least 1e-5 of the crane's largest joint reaction (a tolerance of 1e-14 of it: some tens of
units in the last place of the forces that it balances).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_corpus import _corpus, _system

RELATIVE = 1e-9  # of each dataset's peak over the states
REACTION_FLOOR = 1e-5  # the least peak of a joint reaction, relative to the crane's largest (see the docstring)
CASES = ["forest-set1", "forest-nofriction", "mobile-point", "mobile-rigid", "mobile-slings"]  # friction on/off, loops
# Datasets that are the evaluation's own results (the record's q, v, a, the elements, the friction, the drive loads,
# the loops' multipliers): the output pass does not touch them
RECORD_PREFIXES = ("q", "v", "a", "drives/", "supports/", "springs/", "ropes/", "lugre/", "loops/",
                   "energy/elastic", "energy/dissipated", "energy/drive_work", "stability/min_support_force")
RECORD_LEAVES = ("position", "velocity", "acceleration", "normal_force", "friction")  # joints/<j>/<leaf>


def _pinocchio_outputs(system, record) -> dict[str, np.ndarray]:
    """The datasets of the output pass, computed by pinocchio's own algorithms from the record's q, v, a, wrenches."""
    asm, outputs, rigid = system.assembly, system.outputs, system.rigid
    model = pin.Model(rigid.model)
    points = asm.output_set
    frames = [model.addFrame(pin.Frame(f"output_{k}", int(j), pin.SE3(np.eye(3), np.asarray(p)),
                                       pin.FrameType.OP_FRAME))
              for k, (j, p) in enumerate(zip(points.joints, points.local, strict=True))]
    data = model.createData()
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    heavy = outputs.body_points.joints
    out: dict[str, list[np.ndarray]] = {}

    def put(name: str, value: np.ndarray | float) -> None:
        out.setdefault(name, []).append(np.array(value, dtype=float))

    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    n_points = len(asm.output_points)
    for i in range(record.batch):
        q, v, a = record.q[i], record.v[i], record.a[i]
        pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacements(model, data)
        kinematics = []
        for f in frames:
            acceleration = pin.getFrameClassicalAcceleration(model, data, f, world).linear
            kinematics.append((data.oMf[f].translation, pin.getFrameVelocity(model, data, f, world).linear,
                               acceleration, data.oMf[f].rotation.T @ acceleration))
        for k, name in enumerate(asm.output_points):
            position, velocity, acceleration, local = kinematics[k]
            put(f"points/{name}/position", position)
            put(f"points/{name}/velocity", velocity)
            put(f"points/{name}/acceleration", acceleration)
            put(f"points/{name}/acceleration_local", asm.point_axes[k].T @ local)
        for k, name in enumerate(asm.output_bodies):
            position, velocity, acceleration, _ = kinematics[n_points + k]
            put(f"bodies/{name}/com_position", position)
            put(f"bodies/{name}/com_velocity", velocity)
            put(f"bodies/{name}/com_acceleration", acceleration)
        if asm.load is not None:
            put("energy/load_kinetic", sum(0.5 * data.v[j].vector @ model.inertias[j].matrix() @ data.v[j].vector
                                           for j in outputs.load_joints))
        centres = np.array([data.oMi[int(j)].act(model.inertias[int(j)].lever) for j in heavy])
        if outputs.polygon.valid:
            margin, edge = outputs.polygon.margin(outputs.body_mass, centres[None], np.zeros((1, *centres.shape)))
            put("stability/margin", margin[0])
            put("stability/tipping_line", edge[0])
        put("energy/kinetic", pin.computeKineticEnergy(model, data, q, v))
        put("energy/potential", pin.computePotentialEnergy(model, data, q))
        for w, j in enumerate(rigid.wrench_joints):
            fext[int(j)] = pin.Force(record.total_wrench[i, w])
        pin.rnea(model, data, q, v, a, fext)
        for ref in outputs.joints:
            put(f"joints/{ref.name}/reaction", data.f[ref.index].vector)
    return {name: np.array(values) for name, values in out.items()}


def _from_record(name: str) -> bool:
    parts = name.split("/")
    return name in ("q", "v", "a") or name.startswith(RECORD_PREFIXES[3:]) or (
        parts[0] == "joints" and parts[-1] in RECORD_LEAVES)


@pytest.mark.parametrize("case", CASES)
def test_sample_datasets_equal_pinocchios_own_algorithms(case: str) -> None:
    corpus = _corpus(case)
    system = _system(corpus)
    times, states = np.asarray(corpus["times"], dtype=float), np.asarray(corpus["states"])
    sample = {name: np.array(value) for name, value in system.sample_batch(times, states).items()}
    record = system.forward(times, states, derivative=False)  # the same evaluation again: its q, v, a, wrenches
    expected = _pinocchio_outputs(system, record)
    assert not set(expected) - set(sample)
    assert all(_from_record(name) for name in set(sample) - set(expected)), sorted(set(sample) - set(expected))
    reaction_peak = max(float(np.abs(value).max()) for name, value in expected.items() if name.endswith("/reaction"))
    for name, want in expected.items():
        peak = float(np.abs(want).max())
        if name.endswith("/reaction"):
            peak = max(peak, REACTION_FLOOR * reaction_peak)
        error = float(np.abs(sample[name] - want).max())
        assert error <= RELATIVE * peak, f"{case} {name}: differs by {error:.3g}, {error / peak:.3g} of {peak:.3g}"
    np.testing.assert_array_equal(sample["q"], record.q)
    np.testing.assert_array_equal(sample["a"], record.a)
