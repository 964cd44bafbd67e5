"""``crane-pin fmu``: build an FMI 2.0 co-simulation FMU of a scenario with pythonfmu.

The FMU holds the model script (:mod:`crane_pin.fmu.entry`), the interface (inputs, outputs, parameters with their
start values), the scenario with its URDF and table files (:mod:`crane_pin.fmu.embedding`), pythonfmu's Python
runtime and its prebuilt FMI binaries (linux64, win64). It does not hold Python or crane-pin: the importing tool's
Python must have crane-pin (docs/control.md, "FMI").
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from crane_pin.errors import NotSupportedError
from crane_pin.fmu.embedding import SCENARIO_FOLDER, embed_scenario
from crane_pin.fmu.interface import INTERFACE_FILE, FmuInterface, interface_of
from crane_pin.results import atomic_output, check_output
from crane_pin.scenario import Scenario, load_scenario

__all__ = ["export_fmu", "MODEL_SCRIPT", "DEFAULT_STEP"]

MODEL_SCRIPT = "crane_pin_fmu.py"
"""The name of the model script in the FMU's resources (pythonfmu loads the module of that name)."""
DEFAULT_STEP = 0.01
"""The default communication step of the FMU's DefaultExperiment [s] (a 100 Hz co-simulation)."""


def export_fmu(
    scenario: Scenario | str | Path,
    output: str | Path,
    *,
    inputs: Sequence[str] = (),
    outputs: Sequence[str] = (),
    parameters: Sequence[str] = (),
    overrides: Sequence[str] = (),
    step: float = DEFAULT_STEP,
) -> tuple[Path, FmuInterface]:
    """Write a co-simulation FMU of a scenario.

    Args:
        scenario: A Scenario, a scenario file or the name of a shipped scenario.
        output: The FMU file to write (atomically: an existing file is replaced only by a complete FMU).
        inputs: Drives commanded by the FMU's inputs ``commands.<drive>`` (default none: profiles).
        outputs: Sensors, ``DATASET`` or ``DATASET:COLUMN`` (default: every drive load and joint position).
        parameters: Numeric scenario keys exposed as FMU parameters (``load.mass``).
        overrides: ``key=value`` overrides of the scenario (as ``--set``), applied before the export.
        step: The default communication step [s].

    Returns:
        The FMU's path and its interface.

    Raises:
        CranePinError: Bad input (one line): an unknown drive, dataset or key, a path that cannot be written, or
            pythonfmu missing.
    """
    from crane_pin.control import Session

    check_output(output)  # before anything is built
    try:
        import pythonfmu  # noqa: F401  (the build's tool: the fmi extra)
    except ImportError:
        raise NotSupportedError("crane-pin fmu: needs pythonfmu (pip install 'crane-pin[fmi]')") from None
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, overrides)
    elif overrides:
        scenario = load_scenario(scenario.path or scenario.name, (*scenario.overrides, *overrides))
    text, files = embed_scenario(scenario)
    session = Session(scenario)
    interface = interface_of(session, scenario, text, inputs=inputs, outputs=outputs, parameters=parameters,
                             step=step)
    with tempfile.TemporaryDirectory(prefix="crane-pin-fmu-") as folder:
        work = Path(folder)
        source = work / "source"
        (source / SCENARIO_FOLDER).mkdir(parents=True)
        script = source / MODEL_SCRIPT
        shutil.copyfile(Path(__file__).with_name("entry.py"), script)
        interface_file = source / INTERFACE_FILE
        interface_file.write_text(interface.to_json(), encoding="utf-8")
        for name, path in files.items():
            shutil.copyfile(path, source / SCENARIO_FOLDER / name)
        built = _build(script, [interface_file, source / SCENARIO_FOLDER], work / "CranePin.fmu")
        with atomic_output(output) as tmp:
            shutil.copyfile(built, tmp)
    return Path(output), interface


def _build(script: Path, project_files: list[Path], fmu: Path) -> Path:
    """Build with pythonfmu, leaving sys.path and sys.modules as they were (it imports the script to describe it)."""
    from pythonfmu import FmuBuilder

    path, modules = list(sys.path), set(sys.modules)
    try:
        return Path(FmuBuilder.build_FMU(script, dest=fmu, project_files=project_files,
                                         canHandleVariableCommunicationStepSize=True))
    finally:
        sys.path[:] = path
        for name in set(sys.modules) - modules:
            if name == script.stem:
                del sys.modules[name]
