"""ProfileRates: a controller that plays a scenario's drive profiles back as rate commands (feed-forward)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from ..profiles import Profile
from ..scenario import Scenario, load_scenario

__all__ = ["ProfileRates"]


class ProfileRates:
    """Commands every prescribed drive with the rate its scenario profile has at the next instant.

    A prescribed drive without ``max_acceleration`` ramps its speed over the hold to the command, so its speed is
    the profile's speed interpolated linearly between the instants: its position is within max|d2q/dt2| h^2 / 8 of
    the profile's (h = 1 / rate), and the run converges to the open-loop run at second order in h
    (docs/control.md). The open-loop baseline of a controller, and the cost of the restarts alone
    (bench/control.py).

    Args:
        scenario: The scenario whose profiles are played (a Scenario, a file or a shipped name).
        rate: Control rate [Hz].
        overrides: ``key=value`` overrides of a scenario given by name or path.

    Attributes:
        rate: Control rate [Hz].
        profiles: The played profiles by drive (their values are offsets: only their rates are used).
        returned: (t, commands) of every call, in order.
    """

    def __init__(self, scenario: Scenario | str | Path, rate: float = 100.0, overrides: tuple[str, ...] = ()) -> None:
        spec = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, overrides)
        self.rate = float(rate)
        self.profiles: dict[str, Profile] = {
            name: drive.profile() for name, drive in spec.drives.items() if drive.kind == "prescribed"
        }
        self.returned: list[tuple[float, dict[str, float]]] = []

    def reset(self) -> None:
        """Forget the calls of an earlier run."""
        self.returned.clear()

    def __call__(self, t: float, sensors: Mapping[str, object]) -> dict[str, float]:
        """The profiles' rates at t + 1 / rate [m/s or rad/s], by drive."""
        ahead = t + 1.0 / self.rate
        commands = {name: profile(ahead)[1] for name, profile in self.profiles.items()}
        self.returned.append((t, commands))
        return commands
