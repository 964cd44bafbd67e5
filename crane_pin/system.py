"""The System of a crane in a scenario: see :mod:`crane_pin.dynamics` (this module keeps the import path)."""

from .dynamics import EvaluationStats, StateLayout, System

__all__ = ["System", "StateLayout", "EvaluationStats"]
