"""Exceptions of crane-pin.

Every error a user can cause is a :class:`CranePinError`. Its message is one line that names the file, the
element and the value, so that the CLI can print it and exit with code 2.
"""

from __future__ import annotations

__all__ = [
    "CranePinError",
    "ModelError",
    "ScenarioError",
    "SolverError",
    "ControlError",
    "NotSupportedError",
    "ResultsError",
    "where",
]


class CranePinError(Exception):
    """Base class of every error that bad input can cause."""


class ModelError(CranePinError):
    """A URDF or one of its <crane:*> tags is malformed or inconsistent."""


class ScenarioError(CranePinError):
    """A scenario file or an override is malformed or inconsistent with the model."""


class SolverError(CranePinError):
    """An integrator or a nonlinear solve diverged or failed to converge."""


class ControlError(CranePinError):
    """A controller in the loop failed or returned a command the drives cannot take (crane_pin/control)."""


class NotSupportedError(CranePinError):
    """A model element is parsed and valid, but its physics is not available yet."""


class ResultsError(CranePinError):
    """A results file cannot be read or does not hold what was asked for."""


def where(file: object, element: str, attribute: str | None = None, value: object = None) -> str:
    """Format the location part of an error message: ``file: element attribute='value'``.

    Args:
        file: The file the input came from (a path, or a label such as ``<string>``).
        element: The element, e.g. ``<crane:support name="s1">`` or ``[drives.j2]``.
        attribute: The attribute or key, if any.
        value: The offending value, if any.

    Returns:
        A short string to start an error message with.
    """
    text = f"{file}: {element}"
    if attribute is not None:
        text += f" {attribute}={value!r}"
    return text
