"""The scenario inside an FMU: its effective TOML and the files it names, copied into the FMU's resources.

An FMU is a file that travels: the scenario it runs must not depend on where it was exported. The effective scenario
(``Scenario.text``: extends merged, overrides applied, absolute paths) is rewritten so that its URDF and the table
files of its drive profiles are read from the FMU's ``resources/scenario/`` folder. A URDF that names mesh files is
the exception: it stays where it is (its meshes are found relative to it), so that FMU runs on this machine only.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import tomli_w

if TYPE_CHECKING:
    from crane_pin.scenario import Scenario

__all__ = ["SCENARIO_FOLDER", "embed_scenario"]

SCENARIO_FOLDER = "scenario"
"""The folder of the FMU's resources that holds the embedded scenario's files."""

_MESH_FILE = re.compile(r"""<mesh\b[^>]*\bfilename\s*=""")


def _embedded_name(path: Path, taken: dict[str, Path]) -> str:
    """A file name in the scenario folder for ``path``, unique among those ``taken`` (``name-2.csv`` on a clash)."""
    name, n = path.name, 1
    while name in taken and taken[name] != path:
        n += 1
        name = f"{path.stem}-{n}{path.suffix}"
    taken[name] = path
    return name


def embed_scenario(scenario: Scenario) -> tuple[str, dict[str, Path]]:
    """The scenario text an FMU carries, and the files to copy beside it.

    Args:
        scenario: The scenario to export.

    Returns:
        The TOML text (paths relative to the scenario folder), and the files by their name in that folder.
    """
    import tomllib

    data: dict[str, Any] = tomllib.loads(scenario.text)
    files: dict[str, Path] = {}
    model = Path(data["model"])
    if not _MESH_FILE.search(model.read_text(encoding="utf-8", errors="replace")):
        data["model"] = _embedded_name(model, files)
    for drive in data.get("drives", {}).values():
        for segment in drive.get("profile", []) if isinstance(drive, dict) else []:
            if isinstance(segment, dict) and isinstance(segment.get("file"), str):
                segment["file"] = _embedded_name(Path(segment["file"]), files)
    return tomli_w.dumps(data), files
