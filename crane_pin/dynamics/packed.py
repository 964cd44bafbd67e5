"""A kernel's bound arguments packed into four arrays: the arrays by address, the flags and numbers by value.

numba's dispatch unboxes every argument of a call: about 0.1 us per array (a meminfo per array, made and
released) and 0.08 us per bool, against 0.025 us per int. A stage kernel with 50 arguments pays 5 us per call,
as much as its arithmetic at b = 1. The arguments that stay the same over a plan's calls (its arrays and the
system's constants: stages.ForwardPlan) are therefore packed once (:func:`pack`):

    addresses (k,) int64     each array's data pointer
    shapes    (k, 4) int64   its shape, padded with 1
    integers  (m,) int64     the flags (0 or 1) and counts
    numbers   (p,) float64   the floats

and a wrapper kernel rebuilds the arrays over the same memory (:func:`f1` ... :func:`i2`, numba.carray at each
address: no copy, so what a kernel writes is in the plan's arrays, and what Python writes there the kernel reads)
and calls the stage kernel with them. The pack holds the arrays, so their memory lives as long as the pack.

Each argument has a kind, a two-character code: ``f1`` to ``f4`` a C-contiguous float64 array of that many
dimensions, ``i1``/``i2`` an int64 one, ``u1``/``u2`` a bool one, ``b_`` a bool, ``n_`` an int, ``x_`` a float.
:func:`pack` checks every argument against its kind (a wrong dtype, rank or layout would read the wrong memory), so
the wrapper's indices and the kinds, which sit side by side in the stage's module, cannot drift apart silently.

With ``NUMBA_DISABLE_JIT=1`` there are no addresses to rebuild arrays from: :data:`PACKED` is False and the
callers call the stage kernels with their arguments (the same physics, as plain Python).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numba import carray, config, types
from numba.extending import intrinsic

from .jit import kernel

__all__ = ["PACKED", "Pack", "f1", "f2", "f3", "f4", "i1", "i2", "pack", "u1", "u2"]

# (plain Python has no pointers: the callers pass the arguments themselves)
PACKED = not config.DISABLE_JIT  # type: ignore[attr-defined]

_ARRAY_KINDS = {"f1": (np.float64, 1), "f2": (np.float64, 2), "f3": (np.float64, 3), "f4": (np.float64, 4),
                "i1": (np.int64, 1), "i2": (np.int64, 2), "u1": (np.bool_, 1), "u2": (np.bool_, 2)}


class Pack(NamedTuple):
    """A kernel's packed arguments (:func:`pack`) and the arrays whose memory they point at."""

    addresses: np.ndarray  # (k,) int64
    shapes: np.ndarray  # (k, 4) int64
    integers: np.ndarray  # (m,) int64
    numbers: np.ndarray  # (p,) float64
    held: tuple[Any, ...]  # the arguments (their arrays stay alive with the pack)


def pack(kinds: Sequence[str], arguments: Sequence[Any]) -> Pack:
    """Pack arguments of the given kinds (module docstring), in their order within each of the four arrays.

    Args:
        kinds: One kind per argument.
        arguments: The arguments.

    Returns:
        The pack.

    Raises:
        TypeError: If an argument is not of its kind (the wrapper kernel would read the wrong memory).
    """
    if len(kinds) != len(arguments):
        raise TypeError(f"pack: {len(arguments)} arguments for {len(kinds)} kinds")
    addresses: list[int] = []
    shapes: list[tuple[int, ...]] = []
    integers: list[int] = []
    numbers: list[float] = []
    for position, (kind, value) in enumerate(zip(kinds, arguments, strict=True)):
        if kind in _ARRAY_KINDS:
            dtype, ndim = _ARRAY_KINDS[kind]
            if not (isinstance(value, np.ndarray) and value.dtype == dtype and value.ndim == ndim
                    and value.flags.c_contiguous):
                described = (f"{value.dtype} {value.ndim}-d, contiguous {value.flags.c_contiguous}"
                             if isinstance(value, np.ndarray) else type(value).__name__)
                raise TypeError(f"pack: argument {position} is {described}, not {kind}")
            addresses.append(value.ctypes.data)
            shapes.append((*value.shape, *(1,) * (4 - ndim)))
        elif kind in ("b_", "n_"):
            if not isinstance(value, (bool, int, np.bool_, np.integer)):
                raise TypeError(f"pack: argument {position} is {type(value).__name__}, not {kind}")
            integers.append(int(value))
        elif kind == "x_":
            numbers.append(float(value))
        else:
            raise TypeError(f"pack: unknown kind {kind!r}")
    return Pack(np.array(addresses, dtype=np.int64), np.array(shapes, dtype=np.int64).reshape(-1, 4),
                np.array(integers, dtype=np.int64), np.array(numbers, dtype=np.float64), tuple(arguments))


def _pointer(dtype: Any) -> Any:
    """An intrinsic: the pointer to dtype at an integer address (numba.carray's first argument)."""

    def pointer(typingctx: Any, address: Any) -> Any:
        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            return builder.inttoptr(args[0], context.get_data_type(dtype).as_pointer())

        return types.CPointer(dtype)(types.int64), codegen

    return intrinsic(pointer)


_float_pointer, _int_pointer, _bool_pointer = _pointer(types.float64), _pointer(types.int64), _pointer(types.boolean)


@kernel
def f1(addresses: np.ndarray, shapes: np.ndarray, k: int) -> np.ndarray:
    """The packed float64 array k, 1-d."""
    return carray(_float_pointer(addresses[k]), (shapes[k, 0],))


@kernel
def f2(addresses: np.ndarray, shapes: np.ndarray, k: int) -> np.ndarray:
    """The packed float64 array k, 2-d."""
    return carray(_float_pointer(addresses[k]), (shapes[k, 0], shapes[k, 1]))


@kernel
def f3(addresses: np.ndarray, shapes: np.ndarray, k: int) -> np.ndarray:
    """The packed float64 array k, 3-d."""
    return carray(_float_pointer(addresses[k]), (shapes[k, 0], shapes[k, 1], shapes[k, 2]))


@kernel
def f4(addresses: np.ndarray, shapes: np.ndarray, k: int) -> np.ndarray:
    """The packed float64 array k, 4-d."""
    return carray(_float_pointer(addresses[k]), (shapes[k, 0], shapes[k, 1], shapes[k, 2], shapes[k, 3]))


@kernel
def i1(addresses: np.ndarray, shapes: np.ndarray, k: int) -> np.ndarray:
    """The packed int64 array k, 1-d."""
    return carray(_int_pointer(addresses[k]), (shapes[k, 0],))


@kernel
def i2(addresses: np.ndarray, shapes: np.ndarray, k: int) -> np.ndarray:
    """The packed int64 array k, 2-d."""
    return carray(_int_pointer(addresses[k]), (shapes[k, 0], shapes[k, 1]))


@kernel
def u1(addresses: np.ndarray, shapes: np.ndarray, k: int) -> np.ndarray:
    """The packed bool array k, 1-d."""
    return carray(_bool_pointer(addresses[k]), (shapes[k, 0],))


@kernel
def u2(addresses: np.ndarray, shapes: np.ndarray, k: int) -> np.ndarray:
    """The packed bool array k, 2-d."""
    return carray(_bool_pointer(addresses[k]), (shapes[k, 0], shapes[k, 1]))
