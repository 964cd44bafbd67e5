"""Zero-copy numpy views of pinocchio's per-joint arrays (data.f, data.v, data.a, data.oMi, data.oMf, fext).

Pinocchio keeps these as contiguous std::vectors of fixed-size Eigen objects: a Force or a Motion is 6 doubles
[linear, angular], an SE3 is 12 doubles (the rotation column-major, then the translation). Reading them one Python
accessor at a time costs about 0.5-1.3 us per element, more than a whole rnea of a crane. A view over the whole
buffer reads all joints in one numpy expression and is always current (it is the data's own memory).

The layout is checked when the views are made, against the accessors, for a random configuration; a build of
pinocchio that stores them differently is refused with a clear error (pyproject.toml pins the version).
"""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import NotSupportedError

__all__ = ["DataViews", "force_vector_view"]


def _buffer_view(first: np.ndarray, count: int, width: int) -> np.ndarray:
    """A (count, width) float64 array over the memory that starts at first's data pointer."""
    address = first.__array_interface__["data"][0]
    buffer = (ctypes.c_double * (count * width)).from_address(address)
    return np.ctypeslib.as_array(buffer).reshape(count, width)


def _contiguous(items: list[np.ndarray], stride: int) -> bool:
    addresses = [item.__array_interface__["data"][0] for item in items]
    return all(b - a == stride for a, b in zip(addresses, addresses[1:], strict=False))


def force_vector_view(forces: Any, count: int) -> np.ndarray:
    """Writable (count, 6) view of a pin.StdVec_Force, rows [f, m] (the external forces of rnea).

    Raises:
        NotSupportedError: If the vector's elements are not contiguous.
    """
    items = [forces[k].vector for k in range(count)]
    if count and not _contiguous(items, 48):
        raise NotSupportedError(f"pinocchio {pin.__version__}: its force vectors are not contiguous")
    return _buffer_view(items[0], count, 6) if count else np.zeros((0, 6))


def _member(data: pin.Data, name: str) -> np.ndarray:
    """The Data's own memory of an Eigen member (data.M, data.tau): two reads give the same buffer.

    Raises:
        NotSupportedError: If pinocchio returns a copy.
    """
    first, again = getattr(data, name), getattr(data, name)
    if first.__array_interface__["data"][0] != again.__array_interface__["data"][0]:
        raise NotSupportedError(f"pinocchio {pin.__version__}: data.{name} is not a view of the Data")
    return first


class DataViews:
    """Live arrays over a pinocchio Data: spatial forces, velocities, accelerations and placements of all joints.

    Attributes:
        f: (njoints, 6) wrench parent -> child in the joint frame [f, m], after rnea.
        v: (njoints, 6) spatial velocity in the joint frame [v, w], after forwardKinematics.
        a: (njoints, 6) spatial acceleration in the joint frame, after forwardKinematics with a (or rnea).
        rotation: (njoints, 3, 3) world rotation of each joint frame (oMi).
        translation: (njoints, 3) world position of each joint frame [m].
        frame_rotation, frame_translation: the same for the frames (oMf), after updateFramePlacements.
        relative: (njoints, 12) the liMi buffer (each joint's placement in its parent's frame, which rnea updates;
            laid out as placement).
        placement: (njoints, 12) the oMi buffer itself, C-contiguous, for the kernels: R[r, c] = placement[j, 3 c + r]
            (column-major), t[r] = placement[j, 9 + r].
        mass_transposed: (nv, nv) data.M transposed (C-contiguous): M[r, c] = mass_transposed[c, r]; crba fills the
            upper triangle r <= c.
        tau: (nv,) data.tau, the generalized forces of the last rnea.
    """

    def __init__(self, model: pin.Model, data: pin.Data) -> None:
        """Make the views, checking the memory layout against the accessors.

        Args:
            model: The model.
            data: Its data (kept alive by the views).
        """
        self._model, self._data = model, data
        if not self._check_layout():
            raise NotSupportedError(
                f"pinocchio {pin.__version__}: its Data does not store forces and placements contiguously; crane-pin "
                "needs the pinocchio version its pyproject.toml pins"
            )
        nj, nf = model.njoints, model.nframes
        self.f = _buffer_view(data.f[0].vector, nj, 6)
        self.v = _buffer_view(data.v[0].vector, nj, 6)
        self.a = _buffer_view(data.a[0].vector, nj, 6)
        self.placement = _buffer_view(data.oMi[0].rotation, nj, 12)
        self.relative = _buffer_view(data.liMi[0].rotation, nj, 12)
        placements = self.placement.reshape(nj, 4, 3)
        self.rotation = placements[:, :3, :].transpose(0, 2, 1)  # column-major storage
        self.translation = placements[:, 3, :]
        frames = _buffer_view(data.oMf[0].rotation, nf, 12).reshape(nf, 4, 3)
        self.frame_rotation = frames[:, :3, :].transpose(0, 2, 1)
        self.frame_translation = frames[:, 3, :]
        self.mass_transposed = _member(data, "M").T
        self.tau = _member(data, "tau")

    def _check_layout(self) -> bool:
        model, data = self._model, self._data
        if model.njoints < 1 or model.nframes < 1:
            return False
        rng = np.random.default_rng(0)
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq)) if model.nq else np.zeros(0)
        v, a = rng.standard_normal(model.nv), rng.standard_normal(model.nv)
        pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacements(model, data)
        pin.rnea(model, data, q, v, a)
        nj, nf = model.njoints, model.nframes
        checks = [
            _contiguous([data.f[j].vector for j in range(nj)], 48),
            _contiguous([data.v[j].vector for j in range(nj)], 48),
            _contiguous([data.a[j].vector for j in range(nj)], 48),
            _contiguous([data.oMi[j].rotation for j in range(nj)], 96),
            _contiguous([data.liMi[j].rotation for j in range(nj)], 96),
            _contiguous([data.oMf[k].rotation for k in range(nf)], 96),
        ]
        if not all(checks):
            return False
        placements = _buffer_view(data.oMi[0].rotation, nj, 12).reshape(nj, 4, 3)
        relative = _buffer_view(data.liMi[0].rotation, nj, 12).reshape(nj, 4, 3)
        frames = _buffer_view(data.oMf[0].rotation, nf, 12).reshape(nf, 4, 3)
        f = _buffer_view(data.f[0].vector, nj, 6)
        return bool(
            all(np.array_equal(placements[j, :3].T, data.oMi[j].rotation) for j in range(nj))
            and all(np.array_equal(placements[j, 3], data.oMi[j].translation) for j in range(nj))
            and all(np.array_equal(relative[j, :3].T, data.liMi[j].rotation) for j in range(nj))
            and all(np.array_equal(relative[j, 3], data.liMi[j].translation) for j in range(nj))
            and all(np.array_equal(frames[k, :3].T, data.oMf[k].rotation) for k in range(nf))
            and all(np.array_equal(f[j], data.f[j].vector) for j in range(nj))
        )
