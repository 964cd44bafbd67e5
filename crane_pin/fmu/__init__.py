"""FMI 2.0 co-simulation export (pythonfmu): inputs = drive commands, outputs = sensors, parameters = scenario keys.

``crane-pin fmu SCENARIO -o crane.fmu`` writes an FMU whose doStep advances a :class:`crane_pin.control.Session`
from t to t + h with its inputs held (docs/control.md, "FMI"). The modules:

- :mod:`.interface`: what the FMU exposes (variable names, kinds, start values), chosen and checked at export;
- :mod:`.embedding`: the scenario and the files it names, copied into the FMU's resources;
- :mod:`.slave`: the ``Fmi2Slave`` that runs inside the importing tool;
- :mod:`.entry`: the script pythonfmu packs as the FMU's model (it reports a missing crane-pin at instantiate);
- :mod:`.export`: :func:`export_fmu`, the build.
"""

from __future__ import annotations

from .export import export_fmu
from .interface import FmuInterface, interface_of, variable_name

__all__ = ["export_fmu", "FmuInterface", "interface_of", "variable_name"]
