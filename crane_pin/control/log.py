"""ControlLog: the commands and the sensor reads of every control instant, as results datasets under ``control/``."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["ControlLog", "COMMANDS", "SENSORS"]

COMMANDS = "control/commands/"
"""Prefix of the commands' datasets: ``control/commands/<drive>``."""
SENSORS = "control/sensors/"
"""Prefix of the sensor reads' datasets: ``control/sensors/<dataset>`` (``control/sensors/ropes/hoist/sway``)."""

_ON_INSTANT = 1e-9  # [s] a sample this close after an instant is at it (the instants and samples are float grids)


class ControlLog:
    """What was commanded and read at each instant, by channel: (instant [s], value) in time order."""

    def __init__(self) -> None:
        self.channels: dict[str, tuple[list[float], list[np.ndarray]]] = {}

    def add(self, name: str, t: float, value: float | np.ndarray | tuple[float, ...]) -> None:
        """Record the value of a channel (``control/...`` dataset name) at the instant t [s]."""
        instants, values = self.channels.setdefault(name, ([], []))
        while instants and t <= instants[-1]:  # a repeated instant replaces its value
            instants.pop()
            values.pop()
        instants.append(float(t))
        values.append(np.array(value, dtype=float))

    def __len__(self) -> int:
        return len(self.channels)

    def arrays(self, times: np.ndarray) -> dict[str, np.ndarray]:
        """Every channel at the sample times, zero-order held: the value of the latest instant <= t; NaN before.

        Args:
            times: Sample times [s], shape (n,).

        Returns:
            Dataset name -> array of shape (n, *value shape).
        """
        out: dict[str, np.ndarray] = {}
        for name, (instants, values) in self.channels.items():
            stacked = np.stack(values)
            which = np.searchsorted(np.asarray(instants), np.asarray(times) + _ON_INSTANT, side="right") - 1
            array = np.full((len(times), *stacked.shape[1:]), np.nan)
            array[which >= 0] = stacked[which[which >= 0]]
            out[name] = array
        return out

    def dataset_attrs(self, units: Mapping[str, str | list[str]],
                      columns: Mapping[str, list[str]]) -> dict[str, dict[str, object]]:
        """Per-dataset attributes: ``units`` (and ``columns`` where given), by channel name."""
        attrs: dict[str, dict[str, object]] = {}
        for name in self.channels:
            entry: dict[str, object] = {"units": units.get(name, "")}
            if name in columns:
                entry["columns"] = list(columns[name])
            attrs[name] = entry
        return attrs
