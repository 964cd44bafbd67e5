"""The model script of a crane-pin FMU (pythonfmu packs this file into the FMU's resources as ``crane_pin_fmu.py``).

The FMU runs crane-pin in the importing tool's Python. Where crane-pin (or one of its dependencies) cannot be
imported there, instantiating the FMU fails at once with one line naming what is missing, in the tool's log (with
logging on) and on stderr, instead of failing later or hanging.
"""

from __future__ import annotations

import sys
from typing import Any

from pythonfmu import Fmi2Slave

try:
    from crane_pin.fmu.slave import CraneSlave as _Slave
except ImportError as _missing:
    _MESSAGE = (f"FMU: cannot import crane-pin in this Python ({sys.executable}): {_missing}; the FMU runs "
                "crane-pin where it is imported: install it there (pip install 'crane-pin[fmi]')")

    class _Slave(Fmi2Slave):  # type: ignore[no-redef]
        """Stands in for the crane-pin slave where crane-pin is missing: instantiate fails with the reason."""

        def __init__(self, **kwargs: Any) -> None:
            print(f"crane-pin: error: {_MESSAGE}", file=sys.stderr, flush=True)
            raise ImportError(_MESSAGE)

        def do_step(self, current_time: float, step_size: float) -> bool:
            return False


class CranePin(_Slave):
    """A crane-pin scenario as an FMI 2.0 co-simulation FMU (crane_pin.fmu.slave)."""

    def __init__(self, **kwargs: Any) -> None:
        # pythonfmu's loader leaves an empty module under this script's name in sys.modules: a second FMU (or a
        # second load of this one) in the same process would import that and find no slave class
        sys.modules.pop("crane_pin_fmu", None)
        super().__init__(**kwargs)
