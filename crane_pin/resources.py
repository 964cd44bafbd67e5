"""Where the shipped data lives: models/ (URDFs, scenarios) and viz/ (the replay page).

pyproject.toml ships the top-level folders models/ and viz/ as the packages ``crane_pin.models`` and
``crane_pin.viz``; in a source checkout that is not installed they are found beside the package.
"""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

__all__ = ["models_dir", "viz_dir", "shipped_scenario_files", "shipped_scenario_titles"]


def _data_dir(package: str, folder: str) -> Path:
    """The data folder of the crane_pin that is imported: its checkout's ``folder``, else the installed ``package``.

    A checkout on PYTHONPATH (a git worktree) wins over an editable install of another checkout, whose finder
    would map ``package`` to that other checkout's folder.
    """
    checkout = Path(__file__).resolve().parent.parent
    if (checkout / "pyproject.toml").is_file() and (checkout / folder / "__init__.py").is_file():
        return checkout / folder
    try:
        return Path(str(resources.files(package)))
    except ModuleNotFoundError:
        return checkout / folder


def models_dir() -> Path:
    """The folder that holds urdf/ and scenarios/."""
    return _data_dir("crane_pin.models", "models")


def viz_dir() -> Path:
    """The folder that holds the replay page's template, styles and scripts."""
    return _data_dir("crane_pin.viz", "viz")


def shipped_scenario_files() -> list[Path]:
    """The shipped scenario files (``models/scenarios/*.toml``), sorted by name (the file's stem)."""
    return sorted((models_dir() / "scenarios").glob("*.toml"), key=lambda path: path.stem)


def shipped_scenario_titles() -> list[tuple[str, str]]:
    """(name, title) of every shipped scenario: the title is the first sentence of the file's leading comment."""
    titles = []
    for path in shipped_scenario_files():
        comment = []
        for line in path.read_text(encoding="utf-8").splitlines():
            if not line.startswith("#"):
                break
            comment.append(line.lstrip("#").strip())
        text = " ".join(comment)
        end = re.search(r"\.(\s|$)", text)
        titles.append((path.stem, text[: end.start() + 1] if end else text))
    return titles
