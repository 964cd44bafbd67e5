"""Sensors: the outputs of one sample as a read-only mapping by results dataset name, with the reads recorded."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping

import numpy as np

__all__ = ["Sensors"]


class Sensors(Mapping[str, "float | np.ndarray"]):
    """The sample of a state at one time, computed on the first read, by results dataset name (docs/results.md).

    Scalars (``drives/j4/load``) read as float, vectors (``ropes/hoist/sway``) as read-only arrays. Every name
    read is remembered in :attr:`read` with its value (the results' ``control/sensors/`` datasets).

    Args:
        t: The time of the sample [s].
        names: The dataset names the sample has (``time`` excluded).
        compute: Returns the sample, dataset name -> array (called once, at the first read).
    """

    def __init__(self, t: float, names: tuple[str, ...], compute: Callable[[], Mapping[str, np.ndarray]]) -> None:
        self.t = t
        self._names = names
        self._known = frozenset(names)
        self._compute = compute
        self._values: dict[str, float | np.ndarray] | None = None
        self.read: dict[str, float | np.ndarray] = {}

    def _sample(self) -> dict[str, float | np.ndarray]:
        if self._values is None:
            values: dict[str, float | np.ndarray] = {}
            for name, value in self._compute().items():
                array = np.array(value, dtype=float)
                if array.ndim == 0:
                    values[name] = float(array)
                else:
                    array.setflags(write=False)
                    values[name] = array
            self._values = values
        return self._values

    def __getitem__(self, name: str) -> float | np.ndarray:
        """The value of the dataset ``name`` at :attr:`t` (its unit: :attr:`Session.sensor_units`)."""
        if name not in self._known:
            raise KeyError(name)
        value = self._sample()[name]
        self.read[name] = value
        return value

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __contains__(self, name: object) -> bool:
        return name in self._known

    def __repr__(self) -> str:
        return f"Sensors(t={self.t:g} s, {len(self._names)} datasets)"
