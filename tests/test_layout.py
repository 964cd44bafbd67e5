"""The package's layout (issue 18, item 6): module imports form no cycle, plain-value checks sit below the parsers,
and the viewer is a package whose public names import as they did from the single module."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import crane_pin

PACKAGE = Path(crane_pin.__file__).resolve().parent


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _import_graph() -> dict[str, set[str]]:
    """Module -> crane_pin modules it imports at module level (``if TYPE_CHECKING:`` blocks included)."""
    files = {_module_name(path): path for path in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for module, path in files.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        statements: list[ast.stmt] = []
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            statements += node.body if isinstance(node, ast.If) else [node]
        found: set[str] = set()
        for node in statements:
            if isinstance(node, ast.ImportFrom):
                base = package.split(".")[: len(package.split(".")) - node.level + 1] if node.level else []
                target = ".".join([*base, node.module] if node.module else base) if node.level else str(node.module)
                for alias in node.names:
                    name = f"{target}.{alias.name}"
                    found.add(name if name in files else target)
            elif isinstance(node, ast.Import):
                found.update(alias.name for alias in node.names)
        graph[module] = {name for name in found if name in files and name != module}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of the graph (depth-first search), or None."""
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = 1
        path.append(module)
        for target in sorted(graph[module]):
            if state.get(target) == 1:
                return [*path[path.index(target):], target]
            if target not in state:
                found = visit(target)
                if found:
                    return found
        path.pop()
        state[module] = 2
        return None

    for module in sorted(graph):
        if module not in state:
            found = visit(module)
            if found:
                return found
    return None


def test_the_package_imports_form_no_cycle() -> None:
    """model -> urdf_ext -> validation -> model / scenario was a circle (issue 18): none is left, anywhere."""
    graph = _import_graph()
    assert {"crane_pin.model", "crane_pin.urdf_ext", "crane_pin.validation", "crane_pin.checks"} <= set(graph)
    assert _cycle(graph) is None


def test_plain_value_checks_sit_below_the_parsers() -> None:
    """urdf_ext and scenario call checks (inertia of a body), which imports no crane_pin module; validation, which
    checks a scenario against its model, imports both."""
    graph = _import_graph()
    assert graph["crane_pin.checks"] == set()
    assert "crane_pin.checks" in graph["crane_pin.urdf_ext"]
    assert "crane_pin.checks" in graph["crane_pin.scenario"]
    assert "crane_pin.validation" not in graph["crane_pin.urdf_ext"] | graph["crane_pin.scenario"]
    assert {"crane_pin.model", "crane_pin.scenario"} <= graph["crane_pin.validation"]
    loaded = subprocess.run(
        [sys.executable, "-c", "import sys, crane_pin.urdf_ext; print(' '.join(sorted(sys.modules)))"],
        capture_output=True, text=True, check=True,
    ).stdout.split()
    assert "crane_pin.checks" in loaded
    assert not {"crane_pin.model", "crane_pin.scenario", "crane_pin.validation"} & set(loaded)


def test_the_viewer_is_a_package_of_one_module_per_concern() -> None:
    """Server plumbing, scene and animation, the page with its plot panel: each its own module, layered in that order
    (the page uses the scene's frame count, the scene starts a server), and no module imports the package's facade."""
    from crane_pin import viewer

    graph = _import_graph()
    parts = {"crane_pin.viewer.server", "crane_pin.viewer.scene", "crane_pin.viewer.page"}
    assert parts <= set(graph)
    assert Path(viewer.__file__).name == "__init__.py"
    assert "crane_pin.viewer.page" not in graph["crane_pin.viewer.scene"] | graph["crane_pin.viewer.server"]
    assert "crane_pin.viewer.scene" not in graph["crane_pin.viewer.server"]
    assert all("crane_pin.viewer" not in graph[module] for module in parts)


def test_the_viewer_keeps_its_public_names() -> None:
    """Every name ``crane_pin.viewer`` exported as a module is importable from the package, the same object as in
    its new module."""
    from crane_pin import viewer
    from crane_pin.viewer import page, scene, server

    exported = ["LOOPBACK", "MODEL_NODE", "CommandSink", "LoopbackWindow", "ResultsLike", "frame_configurations",
                "replay", "replay_page", "serve_forever", "shutdown", "start_server", "view", "write_html"]
    assert set(exported) <= set(viewer.__all__)
    for name in exported:
        assert hasattr(viewer, name), name
    assert viewer.replay is scene.replay and viewer.start_server is server.start_server
    assert viewer.replay_page is page.replay_page and viewer.plot_series is page.plot_series
    assert viewer._live is server._live  # the live servers view() keeps, which serve_forever() waits for
    import crane_pin as package

    assert package.view is viewer.view
