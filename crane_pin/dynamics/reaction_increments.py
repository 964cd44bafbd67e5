"""Joint reactions of trial motions as exact increments of one rnea (the friction loop's trials, the output samples).

The friction loop needs the joint reactions of 1 + n trials per state that share q and v and differ only in the
accelerations and, with loops, in the external wrenches (PHYSICS.md, the friction-reaction loop). rnea is affine in
(a, f_ext) at fixed (q, v): with the velocity terms unchanged, the increments of a trial against trial 0 follow the
tree without them,

    da_i = da_parent(i) + S_i dqdd_i                      (world axes, spatial accelerations about the origin)
    dF_i = I_i da_i - df_ext,i + sum over the children c of dF_c

with S_i the joint's motion subspace and I_i the body's spatial inertia, both carried to the world axes by oMi.
data.f[i] of a trial is then data.f[i] of trial 0 plus dF_i in the joint's own axes. So one pinocchio rnea per
state (trial 0) and one kernel for all increments replace one rnea per trial. The output samples are one trial of
the bias rnea (the true a and the total wrenches): the same kernel gives their reactions and, from the kept liMi,
the joints' placements, velocities and accelerations (no forwardKinematics(q, v, a) per sample).

This holds for the joints whose motion subspace S is constant in their own axes (revolute, prismatic, free-flyer,
translation, spherical: every joint of the shipped cranes); :func:`constant_subspaces` tells, and the friction loop
keeps one rnea per trial otherwise.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .jit import kernel

__all__ = ["TreeTables", "constant_subspaces", "random_configurations", "reaction_increments", "sample_increments",
           "wrench_increments"]


def random_configurations(model: pin.Model, count: int, seed: int = 0) -> list[np.ndarray]:
    """Count configurations, uniform within the position limits (unbounded coordinates in [-1, 1]), normalized."""
    rng = np.random.default_rng(seed)
    lower, upper = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    bounded = (np.abs(lower) < 1e3) & (np.abs(upper) < 1e3)  # (free bodies: +-DBL_MAX)
    lower, upper = np.where(bounded, lower, -1.0), np.where(bounded, upper, 1.0)
    return [pin.normalize(model, lower + (upper - lower) * rng.random(model.nq)) for _ in range(count)]


def constant_subspaces(model: pin.Model, trials: int = 3, seed: int = 0) -> np.ndarray | None:
    """The joints' motion subspaces in their own axes, rows S^T per velocity coordinate, shape (nv, 6) [v, w].

    Returns:
        None if any joint's S depends on its configuration (checked at random configurations).
    """
    data = model.createData()
    subspace: np.ndarray | None = None
    for q in random_configurations(model, trials, seed):
        pin.forwardKinematics(model, data, q)
        rows = np.zeros((model.nv, 6))
        for i in range(1, model.njoints):
            joint = model.joints[i]
            rows[joint.idx_v : joint.idx_v + joint.nv] = np.asarray(data.joints[i].S).T
        if subspace is not None and not np.array_equal(rows, subspace):
            return None
        subspace = rows
    return subspace


class TreeTables:
    """The kernel's constant tables of a model: the tree, the subspaces and the bodies' inertias.

    Attributes:
        tree: (njoints, 3) int64: parent, idx_v, nv of each joint (joint 0, the universe, has nv = 0).
        subspace: (nv, 6) S^T rows in the joints' own axes [v, w].
        inertia: (njoints, 10): mass [kg], centre of mass c [m] (3), rotational inertia about c [kg m^2] (xx, xy,
            xz, yy, yz, zz), in the joint's axes.
    """

    def __init__(self, model: pin.Model, subspace: np.ndarray) -> None:
        """Tabulate the model."""
        nj = model.njoints
        self.tree = np.zeros((nj, 3), dtype=np.int64)
        self.inertia = np.zeros((nj, 10))
        for i in range(1, nj):
            joint, body = model.joints[i], model.inertias[i]
            self.tree[i] = (model.parents[i], joint.idx_v, joint.nv)
            moment = np.asarray(body.inertia)
            self.inertia[i] = (body.mass, *np.asarray(body.lever), moment[0, 0], moment[0, 1], moment[0, 2],
                               moment[1, 1], moment[1, 2], moment[2, 2])
        self.subspace = np.ascontiguousarray(subspace, dtype=float)


@kernel
def _inertia_times(inertia: np.ndarray, j: int, placement: np.ndarray, motion: np.ndarray, out: np.ndarray) -> None:
    """The spatial inertia I_j of body j (its own axes, placed by oMj) times a world motion m [v, w]: out = I_j m.

    In the body's axes (R, p = oMj): w' = R^T w, v' = R^T (v - p x w), f' = mass (v' - c x w'), n' = c x f' + I_c w';
    back in world axes f = R f', n = R n' + p x f.
    """
    m, cx, cy, cz = inertia[j, 0], inertia[j, 1], inertia[j, 2], inertia[j, 3]
    ixx, ixy, ixz, iyy, iyz, izz = inertia[j, 4], inertia[j, 5], inertia[j, 6], inertia[j, 7], inertia[j, 8], \
        inertia[j, 9]
    px, py, pz = placement[j, 9], placement[j, 10], placement[j, 11]
    vx, vy, vz, wx, wy, wz = motion[0], motion[1], motion[2], motion[3], motion[4], motion[5]
    # v - p x w (world), then R^T (R[r, c] = placement[j, 3 c + r])
    ux, uy, uz = vx - (py * wz - pz * wy), vy - (pz * wx - px * wz), vz - (px * wy - py * wx)
    r = placement[j]
    lvx = r[0] * ux + r[1] * uy + r[2] * uz
    lvy = r[3] * ux + r[4] * uy + r[5] * uz
    lvz = r[6] * ux + r[7] * uy + r[8] * uz
    lwx = r[0] * wx + r[1] * wy + r[2] * wz
    lwy = r[3] * wx + r[4] * wy + r[5] * wz
    lwz = r[6] * wx + r[7] * wy + r[8] * wz
    fx = m * (lvx - (cy * lwz - cz * lwy))
    fy = m * (lvy - (cz * lwx - cx * lwz))
    fz = m * (lvz - (cx * lwy - cy * lwx))
    nx = cy * fz - cz * fy + ixx * lwx + ixy * lwy + ixz * lwz
    ny = cz * fx - cx * fz + ixy * lwx + iyy * lwy + iyz * lwz
    nz = cx * fy - cy * fx + ixz * lwx + iyz * lwy + izz * lwz
    _force_to_world(r, fx, fy, fz, nx, ny, nz, px, py, pz, out)


@kernel
def _force_to_world(r: np.ndarray, fx: float, fy: float, fz: float, nx: float, ny: float, nz: float, px: float,
                    py: float, pz: float, out: np.ndarray) -> None:
    """A wrench (f, n) in the axes of a frame (R, p), into world axes about the origin: out = (R f, R n + p x R f)."""
    gx = r[0] * fx + r[3] * fy + r[6] * fz
    gy = r[1] * fx + r[4] * fy + r[7] * fz
    gz = r[2] * fx + r[5] * fy + r[8] * fz
    out[0], out[1], out[2] = gx, gy, gz
    out[3] = r[0] * nx + r[3] * ny + r[6] * nz + py * gz - pz * gy
    out[4] = r[1] * nx + r[4] * ny + r[7] * nz + pz * gx - px * gz
    out[5] = r[2] * nx + r[5] * ny + r[8] * nz + px * gy - py * gx


@kernel
def _force_to_joint(r: np.ndarray, force: np.ndarray, out: np.ndarray) -> None:
    """A world wrench (f, n) about the origin into the axes of a frame (R, p), about p: (R^T f, R^T (n - p x f))."""
    fx, fy, fz = force[0], force[1], force[2]
    px, py, pz = r[9], r[10], r[11]
    mx = force[3] - (py * fz - pz * fy)
    my = force[4] - (pz * fx - px * fz)
    mz = force[5] - (px * fy - py * fx)
    out[0] = r[0] * fx + r[1] * fy + r[2] * fz
    out[1] = r[3] * fx + r[4] * fy + r[5] * fz
    out[2] = r[6] * fx + r[7] * fy + r[8] * fz
    out[3] = r[0] * mx + r[1] * my + r[2] * mz
    out[4] = r[3] * mx + r[4] * my + r[5] * mz
    out[5] = r[6] * mx + r[7] * my + r[8] * mz


@kernel
def _compose(tree: np.ndarray, placement: np.ndarray) -> None:
    """The placements oMi from liMi, in place, parents first: R_i = R_p R_li, p_i = p_p + R_p p_li.

    A joint whose parent is the universe (0) has oMi = liMi.
    """
    rotation, translation = np.empty(9), np.empty(3)
    for i in range(1, tree.shape[0]):
        parent = tree[i, 0]
        if parent == 0:
            continue
        p, r = placement[parent], placement[i]
        for c in range(3):  # column c of R_p R_li: R_p times column c of R_li
            for row in range(3):
                rotation[3 * c + row] = p[row] * r[3 * c] + p[3 + row] * r[3 * c + 1] + p[6 + row] * r[3 * c + 2]
        for row in range(3):
            translation[row] = p[9 + row] + p[row] * r[9] + p[3 + row] * r[10] + p[6 + row] * r[11]
        for k in range(9):
            r[k] = rotation[k]
        for row in range(3):
            r[9 + row] = translation[row]


@kernel
def _motion_to_child(relative: np.ndarray, motion: np.ndarray, out: np.ndarray) -> None:
    """A parent's spatial motion (v, w) in a child's axes, liMi = (R, p): out = (R^T (v - p x w), R^T w)."""
    px, py, pz = relative[9], relative[10], relative[11]
    wx, wy, wz = motion[3], motion[4], motion[5]
    ux, uy, uz = motion[0] - (py * wz - pz * wy), motion[1] - (pz * wx - px * wz), motion[2] - (px * wy - py * wx)
    for c in range(3):
        out[c] = relative[3 * c] * ux + relative[3 * c + 1] * uy + relative[3 * c + 2] * uz
        out[3 + c] = relative[3 * c] * wx + relative[3 * c + 1] * wy + relative[3 * c + 2] * wz


@kernel
def _relative(placement: np.ndarray, parent: int, i: int, out: np.ndarray) -> None:
    """The placement liMi of joint i from the oMi of its parent and its own: (R_p^T R_i, R_p^T (p_i - p_p)).

    A joint on the universe (parent 0) has liMi = oMi.
    """
    p, r = placement[parent], placement[i]
    if parent == 0:
        for c in range(12):
            out[c] = r[c]
        return
    dx, dy, dz = r[9] - p[9], r[10] - p[10], r[11] - p[11]
    for row in range(3):
        for c in range(3):
            out[3 * c + row] = p[3 * row] * r[3 * c] + p[3 * row + 1] * r[3 * c + 1] + p[3 * row + 2] * r[3 * c + 2]
        out[9 + row] = p[3 * row] * dx + p[3 * row + 1] * dy + p[3 * row + 2] * dz


@kernel
def joint_motions(tree: np.ndarray, subspace: np.ndarray, relative: np.ndarray, world: bool, v: np.ndarray,
                  a: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, own: np.ndarray,
                  link: np.ndarray) -> None:
    """Every joint's spatial velocity and acceleration in its own axes (data.v, data.a of forwardKinematics(q, v, a)).

    With constant motion subspaces (so no bias acceleration c_J = dS/dt dq), parents first:

        v_i = X_i v_parent + S_i dq_i,    a_i = X_i a_parent + S_i ddq_i + v_i x (S_i dq_i)

    with X_i the parent's motion carried into joint i's axes by liMi (:func:`_motion_to_child`) and
    (v, w) x (v_J, w_J) = (w x v_J + v x w_J, w x w_J). The universe (joint 0) is at rest.

    Args:
        tree: TreeTables.tree.
        subspace: TreeTables.subspace.
        relative: liMi of the joints, (njoints, 12), or (world) their oMi, from which liMi follows (:func:`_relative`).
        world: Whether relative holds oMi.
        v: Velocities, (nv,).
        a: Accelerations, (nv,).
        velocity: (njoints, 6) [v, w], written.
        acceleration: (njoints, 6) [a, alpha] (without gravity), written.
        own: Scratch for a joint's own velocity S_i dq_i, (6,).
        link: Scratch for liMi (world), (12,).
    """
    for c in range(6):
        velocity[0, c] = 0.0
        acceleration[0, c] = 0.0
    for i in range(1, tree.shape[0]):
        parent, start, width = tree[i, 0], tree[i, 1], tree[i, 2]
        vi, ai = velocity[i], acceleration[i]
        if world:
            _relative(relative, parent, i, link)
        else:
            link[:] = relative[i]
        _motion_to_child(link, velocity[parent], vi)
        _motion_to_child(link, acceleration[parent], ai)
        for c in range(6):
            own[c] = 0.0
        for k in range(start, start + width):
            for c in range(6):
                own[c] += subspace[k, c] * v[k]
                ai[c] += subspace[k, c] * a[k]
        for c in range(6):
            vi[c] += own[c]
        jx, jy, jz, kx, ky, kz = own[0], own[1], own[2], own[3], own[4], own[5]
        ai[0] += vi[4] * jz - vi[5] * jy + vi[1] * kz - vi[2] * ky
        ai[1] += vi[5] * jx - vi[3] * jz + vi[2] * kx - vi[0] * kz
        ai[2] += vi[3] * jy - vi[4] * jx + vi[0] * ky - vi[1] * kx
        ai[3] += vi[4] * kz - vi[5] * ky
        ai[4] += vi[5] * kx - vi[3] * kz
        ai[5] += vi[3] * ky - vi[4] * kx


@kernel
def reaction_increments(tree: np.ndarray, subspace: np.ndarray, inertia: np.ndarray, placement: np.ndarray,
                        first: np.ndarray, a: np.ndarray, wrench: np.ndarray, wrench_joints: np.ndarray,
                        with_wrench: bool, joints: np.ndarray, count: int, out: np.ndarray,
                        base_a: np.ndarray, base_wrench: np.ndarray, first_trial: int, composed: np.ndarray,
                        world: bool) -> None:
    """The reactions data.f of the trials of each state, by increments from one rnea of the state (the base).

    The friction loop's trials: :func:`_increments` without the joints' motions (its arguments).
    """
    _increments(tree, subspace, inertia, placement, first, a, wrench, wrench_joints, with_wrench, joints, count, out,
                base_a, base_wrench, first_trial, composed, world, np.zeros((0, 0)), np.zeros((0, 0, 6)),
                np.zeros((0, 0, 6)))


@kernel
def sample_increments(tree: np.ndarray, subspace: np.ndarray, inertia: np.ndarray, placement: np.ndarray,
                      first: np.ndarray, a: np.ndarray, wrench: np.ndarray, wrench_joints: np.ndarray,
                      with_wrench: bool, joints: np.ndarray, out: np.ndarray, base_a: np.ndarray,
                      base_wrench: np.ndarray, composed: np.ndarray, world: bool, v: np.ndarray,
                      velocity: np.ndarray, acceleration: np.ndarray) -> None:
    """The output samples' reactions, placements, joint velocities and accelerations, from the bias rnea of each state.

    :func:`_increments` of one trial per state (the true a and the total wrenches) against the bias rnea (at
    base_a = a_known with the element wrenches base_wrench), with the joints' motions (its arguments).
    """
    _increments(tree, subspace, inertia, placement, first, a, wrench, wrench_joints, with_wrench, joints, 1, out,
                base_a, base_wrench, 0, composed, world, v, velocity, acceleration)


@kernel
def _increments(tree: np.ndarray, subspace: np.ndarray, inertia: np.ndarray, placement: np.ndarray,
                first: np.ndarray, a: np.ndarray, wrench: np.ndarray, wrench_joints: np.ndarray, with_wrench: bool,
                joints: np.ndarray, count: int, out: np.ndarray, base_a: np.ndarray, base_wrench: np.ndarray,
                first_trial: int, composed: np.ndarray, world: bool, v: np.ndarray, velocity: np.ndarray,
                acceleration: np.ndarray) -> None:
    """The reactions data.f of the trials of each state, by increments from one rnea of the state (the base).

    first_trial = 1: the base is trial 0 (its reactions are the base's), the others its increments; first_trial = 0: the
    base is another rnea at the same q and v (the bias rnea, at base_a with base_wrench), every trial its increment.

    With v (the states' velocities; first_trial = 0 and count = 1: the output samples), also every joint's velocity
    and the acceleration of the trial in the joint's axes, as forwardKinematics(q, v, a) leaves data.v and data.a
    (:func:`joint_motions`, from the kept liMi).

    Args:
        tree: TreeTables.tree.
        subspace: TreeTables.subspace.
        inertia: TreeTables.inertia.
        placement: Each state's liMi buffer after its base rnea, (b, njoints, 12) (not written unless it is
            composed itself), or (world) its oMi buffer (the single pass's crba).
        first: Each state's data.f after its base rnea, (b, njoints, 6).
        a: The trials' accelerations, (b count, nv), state by state.
        wrench: The trials' external wrenches on the wrench joints in their own axes [f, m], (b count, nW, 6).
        wrench_joints: The joints of the wrenches, (nW,).
        with_wrench: Whether the trials' wrenches differ from the base's (with loops); else only the accelerations.
        joints: The joints whose reactions are wanted, (nJ,).
        count: Trials per state.
        out: (b count, nJ, 6) [f, m] in the joints' axes, written.
        base_a: first_trial = 0: the base's accelerations, (b, nv) (else not read).
        base_wrench: first_trial = 0 and with_wrench: the base's wrenches, (b, nW, 6) (else not read).
        first_trial: The first trial that is an increment (0 or 1).
        composed: The placements oMi composed from placement (world: copied), (b, njoints, 12), written when a
            state has increments (it may be placement itself: composed in place).
        world: Whether placement holds oMi already.
        v: The states' velocities, (b, nv), or (0, 0): no joint motions.
        velocity: The joints' velocities [v, w] in their axes, (b, njoints, 6), written with v.
        acceleration: The trial's joints' accelerations [a, alpha] in their axes, (b, njoints, 6), written with v.
    """
    nj, nv = tree.shape[0], a.shape[1]
    accel, force = np.zeros((nj, 6)), np.zeros((nj, 6))
    local, dq, link = np.zeros(6), np.zeros(nv), np.zeros(12)
    with_motions = v.shape[0] > 0
    for s in range(placement.shape[0]):
        oM = composed[s]
        head = s * count
        if first_trial == 1:
            for k in range(joints.shape[0]):
                for c in range(6):
                    out[head, k, c] = first[s, joints[k], c]
        if count == first_trial:
            continue
        relative = placement[s]
        for i in range(nj):
            for c in range(12):
                oM[i, c] = relative[i, c]
        if not world:
            _compose(tree, oM)
        a_base = a[head] if first_trial == 1 else base_a[s]
        wrench_base = wrench[head] if first_trial == 1 else base_wrench[s]
        for t in range(first_trial, count):
            row = head + t
            for i in range(nv):
                dq[i] = a[row, i] - a_base[i]
            for i in range(1, nj):  # forward: da_i = da_parent + Ad(oMi) S_i dqdd_i
                parent, start, width = tree[i, 0], tree[i, 1], tree[i, 2]
                for c in range(6):
                    local[c] = 0.0
                for k in range(start, start + width):
                    d = dq[k]
                    if d != 0.0:
                        for c in range(6):
                            local[c] += subspace[k, c] * d
                r = oM[i]
                wx = r[0] * local[3] + r[3] * local[4] + r[6] * local[5]
                wy = r[1] * local[3] + r[4] * local[4] + r[7] * local[5]
                wz = r[2] * local[3] + r[5] * local[4] + r[8] * local[5]
                vx = r[0] * local[0] + r[3] * local[1] + r[6] * local[2]
                vy = r[1] * local[0] + r[4] * local[1] + r[7] * local[2]
                vz = r[2] * local[0] + r[5] * local[1] + r[8] * local[2]
                px, py, pz = r[9], r[10], r[11]
                accel[i, 0] = accel[parent, 0] + vx + py * wz - pz * wy
                accel[i, 1] = accel[parent, 1] + vy + pz * wx - px * wz
                accel[i, 2] = accel[parent, 2] + vz + px * wy - py * wx
                accel[i, 3] = accel[parent, 3] + wx
                accel[i, 4] = accel[parent, 4] + wy
                accel[i, 5] = accel[parent, 5] + wz
            if with_motions:
                joint_motions(tree, subspace, relative, world, v[s], a[row], velocity[s], acceleration[row], local,
                              link)
            for i in range(1, nj):
                _inertia_times(inertia, i, oM, accel[i], force[i])
            if with_wrench:  # - d f_ext, carried to world axes
                for w in range(wrench_joints.shape[0]):
                    j = wrench_joints[w]
                    r = oM[j]
                    _force_to_world(r, wrench[row, w, 0] - wrench_base[w, 0], wrench[row, w, 1] - wrench_base[w, 1],
                                    wrench[row, w, 2] - wrench_base[w, 2], wrench[row, w, 3] - wrench_base[w, 3],
                                    wrench[row, w, 4] - wrench_base[w, 4], wrench[row, w, 5] - wrench_base[w, 5],
                                    r[9], r[10], r[11], local)
                    for c in range(6):
                        force[j, c] -= local[c]
            for i in range(nj - 1, 0, -1):  # backward: the subtrees' sums
                parent = tree[i, 0]
                if parent > 0:
                    for c in range(6):
                        force[parent, c] += force[i, c]
            for k in range(joints.shape[0]):  # into each joint's axes
                j = joints[k]
                _force_to_joint(oM[j], force[j], local)
                base, target = first[s, j], out[row, k]
                for c in range(6):
                    target[c] = base[c] + local[c]


@kernel
def wrench_increments(tree: np.ndarray, subspace: np.ndarray, placement: np.ndarray, wrench: np.ndarray,
                      wrench_joints: np.ndarray, tau: np.ndarray, forces: np.ndarray, with_forces: bool,
                      bias: np.ndarray, kept: np.ndarray) -> None:
    """The external wrenches' exact increments of an rnea without them: rnea(q, v, a, f_ext) from rnea(q, v, a, 0).

    rnea subtracts f_ext,i from the body force of joint i, and data.f of a joint sums its subtree, so at the same
    (q, v, a), with F_i = oMi f_ext,i in world axes about the origin and F_j^sub the sum over the subtree of j,

        bias_j = tau_j - S_j^T (jMo F_j^sub)       (= tau - sum_i J_i^T f_ext,i)
        kept_j = data.f_j - jMo F_j^sub            (data.f with the wrenches, in the joint's axes [f, m])

    Args:
        tree: TreeTables.tree.
        subspace: TreeTables.subspace.
        placement: Each state's oMi buffer, (b, njoints, 12).
        wrench: The external wrenches on the wrench joints in their own axes [f, m], (b, nW, 6).
        wrench_joints: Their joints, (nW,).
        tau: rnea(q, v, a, 0) of each state, (b, nv).
        forces: Its data.f, (b, njoints, 6) (read with_forces).
        with_forces: Write kept.
        bias: (b, nv), written.
        kept: (b, njoints, 6), written with_forces.
    """
    nj = tree.shape[0]
    force, local = np.zeros((nj, 6)), np.zeros(6)
    loaded = np.zeros(nj, dtype=np.bool_)
    for s in range(placement.shape[0]):
        oM = placement[s]
        for i in range(nj):
            loaded[i] = False
            for c in range(6):
                force[i, c] = 0.0
        for w in range(wrench_joints.shape[0]):
            j = wrench_joints[w]
            r = oM[j]
            _force_to_world(r, wrench[s, w, 0], wrench[s, w, 1], wrench[s, w, 2], wrench[s, w, 3], wrench[s, w, 4],
                            wrench[s, w, 5], r[9], r[10], r[11], local)
            for c in range(6):
                force[j, c] += local[c]
            loaded[j] = True
        for i in range(nj - 1, 0, -1):  # backward: the subtrees' sums
            parent = tree[i, 0]
            if loaded[i] and parent > 0:
                for c in range(6):
                    force[parent, c] += force[i, c]
                loaded[parent] = True
        for i in range(bias.shape[1]):
            bias[s, i] = tau[s, i]
        if with_forces:
            for i in range(nj):
                for c in range(6):
                    kept[s, i, c] = forces[s, i, c]
        for j in range(1, nj):
            if not loaded[j]:
                continue
            _force_to_joint(oM[j], force[j], local)
            for k in range(tree[j, 1], tree[j, 1] + tree[j, 2]):
                total = 0.0
                for c in range(6):
                    total += subspace[k, c] * local[c]
                bias[s, k] -= total
            if with_forces:
                for c in range(6):
                    kept[s, j, c] -= local[c]
