"""Controllers in the loop: sensors -> drive commands at a control rate, held between the instants (docs/control.md).

- :mod:`~crane_pin.control.session`: :class:`Session`, a run advanced piece by piece with the commands held;
- :mod:`~crane_pin.control.loop`: a controller object run at its rate (``crane_pin.simulate(..., controller=)``);
- :mod:`~crane_pin.control.commanded`: the drive functions the commands extend (rate, servo, force);
- :mod:`~crane_pin.control.sensors`: the read-only sensors mapping; :mod:`~crane_pin.control.log`: the
  ``control/`` datasets.
"""

from .commanded import COMMAND_KINDS, CommandedProfile
from .log import COMMANDS, SENSORS, ControlLog
from .loop import ControlLoop, load_controller, resolve_controller, run_controller
from .sensors import Sensors
from .session import Command, Session

__all__ = [
    "Session",
    "Command",
    "Sensors",
    "ControlLoop",
    "ControlLog",
    "CommandedProfile",
    "load_controller",
    "resolve_controller",
    "run_controller",
    "COMMAND_KINDS",
    "COMMANDS",
    "SENSORS",
]
