"""What the viewer reads and writes: any results-like object, any window that takes meshcat commands."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np

__all__ = ["CommandSink", "ResultsLike"]


class CommandSink(Protocol):
    """What meshcat needs of a window: ``send`` takes a meshcat command (``cmd.lower()`` is its msgpack dict)."""

    def send(self, command: Any) -> Any:
        """Deliver one command."""


class ResultsLike(Protocol):
    """What :func:`view` reads of a :class:`crane_pin.results.Results`."""

    def __getitem__(self, name: str) -> np.ndarray:
        """The time series ``name``."""

    @property
    def attrs(self) -> Mapping[str, Any]:
        """Attributes of the run; ``attrs["model"]`` is the URDF text."""

    @property
    def source(self) -> str:
        """The file the results came from (for messages)."""

    def __contains__(self, name: object) -> bool:
        """Whether a dataset of that name exists."""

    def names(self) -> list[str]:
        """All dataset names."""
