"""Scenario loading: round trip, extends, overrides, the schema's errors, payload inertia, the shipped scenarios."""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from crane_pin.errors import ScenarioError
from crane_pin.profiles import Cycloidal, Hold, Linear, Poly345, Table
from crane_pin.scenario import (
    DriveSpec,
    InitialSpec,
    LoadSpec,
    PayloadSpec,
    SolverSpec,
    box_inertia,
    cylinder_inertia,
    load_scenario,
    loads_scenario,
    scenario_path,
    shipped_scenarios,
    sphere_inertia,
)

# Only the file's existence matters to the scenario loader; the model itself is read by crane_pin.model.
PLACEHOLDER_URDF = '<robot name="placeholder"><link name="trunk"/></robot>\n'

FULL = """
model = "urdf/crane.urdf"
duration = 2.5
output_rate = 500
gravity = [0.0, 0.0, -9.80665]
friction_set = "set2"

[initial]
mode = "explicit"
q = { j2 = 0.35, j3 = -0.90, j4 = 1.5 }
v = { j1 = 0.1 }

[drives.j2]
kind = "prescribed"
profile = [{ type = "cycloidal", t0 = 1.0, T = 3.0, delta = 0.25 }, { type = "linear", t0 = 5.0, rate = -0.01 }]

[drives.j4]
kind = "flexible"
stiffness = 1e7
damping = 1e4
profile = [{ type = "poly345", t0 = 10.0, T = 4.0, delta = -1.2 }]

[drives.j7]
kind = "force"
profile = [{ type = "table", file = "torque.csv", interpolation = "cubic" }]

[drives.j3]
kind = "prescribed"

[payload]
link = "trunk"
mass = 970.0
com = [0.10, 0.0, -0.35]
shape = { cylinder = { radius = 0.25, length = 5.0, axis = "x" } }

[load]
model = "rigid"
rope = "hoist"
mass = 1500.0
shape = { box = [1.2, 1.0, 0.8] }
slings = 4
sling_length = 1.8
sling_ea = 5e6
hook_mass = 20.0

[outputs]
points = ["seat", "tip"]

[solver]
method = "rk4"
rtol = 1e-7
atol = 1e-9
dt = 2e-5
max_step = 0.01
friction_loop = "lagged"
friction_tol = 1e-8
friction_max_iter = 20
"""

MINIMAL = 'model = "urdf/crane.urdf"\nduration = 1.0\n'


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    (tmp_path / "urdf").mkdir()
    (tmp_path / "urdf" / "crane.urdf").write_text(PLACEHOLDER_URDF)
    (tmp_path / "torque.csv").write_text("time,value\n0,0\n1,100\n2,150\n3,150\n")
    return tmp_path


def write(directory: Path, text: str, name: str = "case.toml") -> Path:
    path = directory / name
    path.write_text(text)
    return path


def error(path: Path | str, overrides: tuple[str, ...] = ()) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides)
    text = str(info.value)
    assert "\n" not in text
    return text


# -------------------------------------------------------------------------------------------------------- round trip
def test_full_scenario_every_value(workdir: Path) -> None:
    scenario = load_scenario(write(workdir, FULL))
    assert scenario.name == "case"
    assert scenario.path == workdir / "case.toml"
    assert scenario.model == workdir / "urdf" / "crane.urdf"
    assert (scenario.duration, scenario.output_rate, scenario.gravity) == (2.5, 500.0, (0.0, 0.0, -9.80665))
    assert scenario.friction_set == "set2"
    assert scenario.initial == InitialSpec("explicit", {"j2": 0.35, "j3": -0.90, "j4": 1.5}, {"j1": 0.1})
    assert list(scenario.drives) == ["j2", "j4", "j7", "j3"]
    assert scenario.drives["j2"] == DriveSpec(
        "j2", "prescribed", (Cycloidal(t0=1.0, T=3.0, delta=0.25), Linear(t0=5.0, rate=-0.01))
    )
    assert scenario.drives["j4"] == DriveSpec("j4", "flexible", (Poly345(10.0, 4.0, -1.2),), 1e7, 1e4)
    assert scenario.drives["j7"] == DriveSpec(
        "j7", "force", (Table(workdir / "torque.csv", "cubic", (0.0, 1.0, 2.0, 3.0), (0.0, 100.0, 150.0, 150.0)),)
    )
    assert scenario.drives["j3"] == DriveSpec("j3", "prescribed", (Hold(),))
    m, r, length = 970.0, 0.25, 5.0
    axial, transverse = m * r**2 / 2, m * (3 * r**2 + length**2) / 12
    assert scenario.payload == PayloadSpec("trunk", m, (0.10, 0.0, -0.35), (axial, transverse, transverse, 0, 0, 0))
    assert scenario.load == LoadSpec(
        "rigid", "hoist", 1500.0, (1.2, 1.0, 0.8), box_inertia(1500.0, (1.2, 1.0, 0.8)), 4, 1.8, 5e6, 20.0
    )
    assert scenario.outputs_points == ("seat", "tip")
    assert scenario.solver == SolverSpec("rk4", 1e-7, 1e-9, 2e-5, 0.01, "lagged", 1e-8, 20)
    assert scenario.overrides == ()
    # a drive's profile starts from the value given (the joint's initial value)
    assert scenario.drives["j2"].profile(0.35)(4.0) == (0.6, 0.0, 0.0)


def test_defaults(workdir: Path) -> None:
    scenario = load_scenario(write(workdir, MINIMAL))
    assert scenario.output_rate == 1000.0
    assert scenario.gravity == (0.0, 0.0, -9.81)
    assert scenario.friction_set == "none"
    assert scenario.initial == InitialSpec("equilibrium", {}, {})
    assert dict(scenario.drives) == {}
    assert (scenario.payload, scenario.load, scenario.outputs_points) == (None, None, None)
    assert scenario.solver == SolverSpec("radau", 1e-6, 1e-8, 1e-5, None, "iterate", 1e-10, 50)


def test_text_round_trip_is_exact(workdir: Path, tmp_path_factory: pytest.TempPathFactory) -> None:
    scenario = load_scenario(write(workdir, FULL))
    elsewhere = tmp_path_factory.mktemp("elsewhere")  # absolute paths in the text: loads from any directory
    again = loads_scenario(scenario.text, base_dir=elsewhere, name="case")
    assert again.text == scenario.text
    assert dataclasses.replace(again, path=scenario.path) == scenario
    copy = write(elsewhere, scenario.text, "copy.toml")
    assert dataclasses.replace(load_scenario(copy), name="case", path=scenario.path) == scenario


def test_specs_are_immutable(workdir: Path) -> None:
    scenario = load_scenario(write(workdir, FULL))
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.duration = 3.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        scenario.drives["j9"] = scenario.drives["j2"]  # type: ignore[index]
    with pytest.raises(TypeError):
        scenario.initial.q["j2"] = 0.0  # type: ignore[index]
    assert scenario.replace(duration=3.0).duration == 3.0


# ----------------------------------------------------------------------------------------------------------- extends
def test_extends_merges_tables_and_replaces_arrays(workdir: Path) -> None:
    write(workdir, FULL, "base.toml")
    child = write(
        workdir,
        'extends = "base.toml"\nduration = 4.0\n[payload]\ncom = [0.2, 0.0, -0.35]\n'
        '[drives.j2]\nprofile = [{ type = "hold" }]\n[initial.q]\nj7 = 0.5\n',
    )
    scenario = load_scenario(child)
    base = load_scenario(workdir / "base.toml")
    assert scenario.duration == 4.0
    assert base.payload is not None
    assert scenario.payload == dataclasses.replace(base.payload, com=(0.2, 0.0, -0.35))
    assert scenario.drives["j2"] == DriveSpec("j2", "prescribed", (Hold(),))  # arrays replace
    assert scenario.drives["j4"] == base.drives["j4"]
    assert dict(scenario.initial.q) == {"j2": 0.35, "j3": -0.90, "j4": 1.5, "j7": 0.5}  # tables merge
    assert not any(line.startswith("extends") for line in scenario.text.splitlines())


def test_extends_paths_are_relative_to_the_file_that_writes_them(workdir: Path) -> None:
    (workdir / "cases").mkdir()
    write(workdir, FULL, "base.toml")
    scenario = load_scenario(write(workdir / "cases", 'extends = "../base.toml"\nfriction_set = "set1"\n'))
    assert scenario.model == workdir / "urdf" / "crane.urdf"
    assert scenario.drives["j7"].segments[0] == load_scenario(workdir / "base.toml").drives["j7"].segments[0]


def test_extends_cycle_and_missing_base(workdir: Path) -> None:
    write(workdir, 'extends = "b.toml"\n' + MINIMAL, "a.toml")
    write(workdir, 'extends = "a.toml"\n', "b.toml")
    cycle = "extends='a.toml': extends itself in a cycle (a.toml -> b.toml -> a.toml)"
    assert error(workdir / "a.toml") == f"{workdir / 'b.toml'}: {cycle}"  # names the file that closes the cycle
    text = error(write(workdir, 'extends = "nope.toml"\n' + MINIMAL))
    assert text.startswith(f"{workdir / 'case.toml'}: extends='nope.toml': file not found: ")


# --------------------------------------------------------------------------------------------------------- overrides
def test_overrides_number_list_string_and_table(workdir: Path) -> None:
    path = write(workdir, FULL)
    overrides = (
        "duration=2",
        "solver.dt=1e-5",
        "payload.com=[0.2,0,-0.35]",
        "friction_set=set1",
        'solver.method="radau"',
        "payload.shape={ box = [1.0, 2.0, 3.0] }",
        "drives.j2.kind=flexible",
        "drives.j2.stiffness=5e6",
        "drives.j2.damping=0",
        "initial.q.j7=0.25",
        "output_rate=.5e3",
    )
    scenario = load_scenario(path, overrides)
    assert scenario.duration == 2.0
    assert scenario.solver.dt == 1e-5
    assert scenario.solver.method == "radau"
    assert scenario.payload is not None
    assert scenario.payload.com == (0.2, 0.0, -0.35)
    assert scenario.payload.inertia == box_inertia(970.0, (1.0, 2.0, 3.0))
    assert scenario.friction_set == "set1"
    assert (scenario.drives["j2"].kind, scenario.drives["j2"].stiffness, scenario.drives["j2"].damping) == (
        "flexible",
        5e6,
        0.0,
    )
    assert scenario.initial.q["j7"] == 0.25
    assert scenario.output_rate == 500.0
    assert scenario.overrides == overrides
    assert loads_scenario(scenario.text, name="case") == dataclasses.replace(scenario, path=None, overrides=())


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("solver.metod=rk4", "'metod' in [solver]: unknown key; did you mean 'method'?"),
        ("frictionset=set2", "'frictionset' in the top level: unknown key; did you mean"),
        ("payload.mas=900", "'mas' in [payload]: unknown key; did you mean 'mass'?"),
        ("drives.j2.stifness=1", "'stifness' in [drives.j2]: unknown key; did you mean 'stiffness'?"),
        ("duration.x=1", "duration is a value, not a table"),
        ("duration", "expected key=value"),
        ("solver..dt=1", "expected key=value"),
        ("duration=-1", "duration=-1: must be > 0"),
        (
            "solver.method=euler",
            "[solver] method='euler': must be one of 'rk4', 'dopri', 'dop853', 'radau', 'bdf', 'lsoda'",
        ),
    ],
)
def test_override_errors(workdir: Path, override: str, message: str) -> None:
    """A bad --set is blamed on the --set option (with the scenario it applies to), not on the scenario file."""
    path = write(workdir, FULL)
    text = error(path, (override,))
    assert text.startswith(f"--set {override} (scenario {path}): ")
    assert message in text


# ------------------------------------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    ("change", "message"),
    [
        ("duraton = 3.0\n", "duraton=3.0: unknown key; did you mean 'duration'?"),
        ("[solver]\nrtoll = 1e-6\n", "[solver] rtoll=1e-06: unknown key; did you mean 'rtol'?"),
        ("[solvers]\nrtol = 1e-6\n", "solvers={...}: unknown key; did you mean 'solver'?"),
        ('[drives.j2]\nkind = "prescribed"\nkinds = 1\n', "[drives.j2] kinds=1: unknown key; did you mean 'kind'?"),
        ("zzz = 1\n", "zzz=1: unknown key (known: model, duration,"),
        ("output_rate = nan\n", "output_rate=nan: must be finite"),
        ("output_rate = inf\n", "output_rate=inf: must be finite"),
        ("output_rate = 0\n", "output_rate=0: must be > 0"),
        ("gravity = [0.0, -9.81]\n", "gravity=[0.0, -9.81]: must be a list of 3 numbers"),
        ("gravity = [0.0, nan, -9.81]\n", "gravity=[0.0, nan, -9.81]: item 1: must be finite"),
        ("friction_set = 1\n", "friction_set=1: must be a non-empty string"),
        (
            '[drives.j4]\nkind = "flexible"\nstiffness = -1e7\ndamping = 1e4\n',
            "[drives.j4] stiffness=-10000000.0: must be > 0",
        ),
        ('[drives.j4]\nkind = "flexible"\nstiffness = 1e7\ndamping = -1.0\n', "[drives.j4] damping=-1.0: must be >= 0"),
        ('[drives.j4]\nkind = "flexible"\ndamping = 1.0\n', "[drives.j4] stiffness: required key missing"),
        (
            '[drives.j4]\nkind = "prescribed"\nstiffness = 1e7\n',
            "[drives.j4] stiffness=10000000.0: only for kind = 'flexible' (this drive is 'prescribed')",
        ),
        (
            '[drives.j4]\nkind = "spring"\n',
            "[drives.j4] kind='spring': must be one of 'prescribed', 'flexible', 'force'",
        ),
        ("[drives.j4]\nprofile = []\n", "[drives.j4] kind: required key missing"),
        ("[drives]\nj4 = 3\n", "[drives] j4=3: must be a table"),
        (
            '[drives.j2]\nkind = "prescribed"\nprofile = [{ type = "cycloidal", t0 = 1.0, T = 0.0, delta = 0.25 }]\n',
            "[drives.j2] profile[0].T=0.0: must be > 0",
        ),
        ('[initial]\nmode = "static"\n', "[initial] mode='static': must be one of 'equilibrium', 'explicit'"),
        ("[initial]\nv = { j1 = 0.1 }\n", "[initial] v={...}: only with mode = 'explicit'"),
        ('[initial]\nq = { j1 = "up" }\n', "[initial.q] j1='up': must be a number"),
        ('[outputs]\npoints = ["seat", "seat"]\n', "[outputs] points=['seat', 'seat']: names a point twice"),
        ('[outputs]\npoints = "seat"\n', "[outputs] points='seat': must be a list of point names"),
        ("[solver]\nfriction_max_iter = 0\n", "[solver] friction_max_iter=0: must be >= 1"),
        ("[solver]\nfriction_max_iter = 2.5\n", "[solver] friction_max_iter=2.5: must be an integer"),
        ("[solver]\natol = 0.0\n", "[solver] atol=0.0: must be > 0"),
        ('[solver]\nfriction_loop = "none"\n', "[solver] friction_loop='none': must be one of 'iterate', 'lagged'"),
        ('[load]\nmodel = "rigid"\nrope = "hoist"\nmass = 1.0\n',
         "[load] model='rigid': a rigid load needs shape = { box = [...] } or inertia = [Ixx, Iyy, Izz, Ixy, Ixz, "
         "Iyz]"),
        (
            '[load]\nmodel = "rigid"\nrope = "hoist"\nmass = 1.0\nshape = { box = [1, 1, 1] }\nslings = 4\n',
            "[load] sling_length: required key missing",
        ),
        ('[load]\nmodel = "point"\nrope = "hoist"\nmass = 1.0\nslings = 3\n', "[load] slings=3: must be one of 1, 4"),
        ('[load]\nmodel = "point"\nrope = "hoist"\nmass = -1.0\n', "[load] mass=-1.0: must be > 0"),
    ],
)
def test_bad_values_are_one_line_errors(workdir: Path, change: str, message: str) -> None:
    path = write(workdir, MINIMAL + change)
    text = error(path)
    assert text.startswith(f"{path}: ")
    assert message in text


def test_missing_model_file_and_required_keys(workdir: Path) -> None:
    path = write(workdir, 'model = "urdf/none.urdf"\nduration = 1.0\n')
    missing = workdir / "urdf" / "none.urdf"
    assert error(path) == f"{path}: model='{missing}': model file not found: {missing}"
    path = write(workdir, 'model = "urdf/crane.urdf"\n')
    assert error(path) == f"{path}: duration: required key missing"


def test_malformed_toml_names_file_and_line(workdir: Path) -> None:
    path = write(workdir, MINIMAL + "[solver\nmethod = 'rk4'\n")
    text = error(path)
    assert text.startswith(f"{path}: malformed TOML: ")
    assert "line 3" in text


def test_a_results_file_or_binary_given_as_the_scenario_says_what_it_is(workdir: Path) -> None:
    """An HDF5 file (its 8-byte signature, \\x89HDF\\r\\n\\x1a\\n) or other bytes that are not UTF-8, instead of
    "cannot read: 'utf-8' codec can't decode byte 0x89 in position 0"."""
    import h5py

    results = workdir / "run.h5"
    with h5py.File(results, "w") as h5:
        h5["time"] = np.zeros(1)
    assert results.read_bytes()[:8] == b"\x89HDF\r\n\x1a\n"
    assert error(results) == (f"{results}: not a TOML scenario: an HDF5 file (a results file goes to crane-pin "
                              "info, view, plot or export)")
    binary = workdir / "run.bin"
    binary.write_bytes(b"\xff\xfe\x00model")
    assert error(binary) == f"{binary}: not a TOML scenario: not UTF-8 text"


def test_missing_scenario_and_unknown_name() -> None:
    assert error("no/such/case.toml") == "no/such/case.toml: scenario file not found"
    text = error("forest-cran")
    assert text.startswith("unknown scenario 'forest-cran'; shipped scenarios: ")
    assert "forest-crane, " in text


# --------------------------------------------------------------------------------------------------------- payloads
PAYLOAD = '[payload]\nlink = "trunk"\nmass = 970.0\ncom = [0.1, 0.0, -0.35]\n'


def test_cylinder_inertia_is_exact() -> None:
    m, r, length = 970.0, 0.25, 5.0
    axial, transverse = m * r**2 / 2, m * (3 * r**2 + length**2) / 12
    assert cylinder_inertia(m, r, length, "x") == (axial, transverse, transverse, 0.0, 0.0, 0.0)
    assert cylinder_inertia(m, r, length, "x")[:3] == (30.3125, 2035.9895833333333, 2035.9895833333333)
    assert cylinder_inertia(m, r, length, "y") == (transverse, axial, transverse, 0.0, 0.0, 0.0)
    assert cylinder_inertia(m, r, length, "z") == (transverse, transverse, axial, 0.0, 0.0, 0.0)
    assert box_inertia(12.0, (1.0, 2.0, 3.0)) == (13.0, 10.0, 5.0, 0.0, 0.0, 0.0)
    assert sphere_inertia(5.0, 0.5) == (0.5, 0.5, 0.5, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("shape", "inertia"),
    [
        ("shape = { sphere = { radius = 0.5 } }\n", (97.0, 97.0, 97.0, 0.0, 0.0, 0.0)),
        ("shape = { box = [1.0, 2.0, 3.0] }\n", (970 * 13 / 12, 970 * 10 / 12, 970 * 5 / 12, 0.0, 0.0, 0.0)),
        ("inertia = [30.0, 2000.0, 2000.0, 0.0, 1.0, 0.0]\n", (30.0, 2000.0, 2000.0, 0.0, 1.0, 0.0)),
    ],
)
def test_payload_shapes_and_explicit_inertia(workdir: Path, shape: str, inertia: tuple[float, ...]) -> None:
    payload = load_scenario(write(workdir, MINIMAL + PAYLOAD + shape)).payload
    assert payload is not None
    assert payload.inertia == pytest.approx(inertia, rel=1e-15)
    np.testing.assert_array_equal(payload.inertia_matrix(), payload.inertia_matrix().T)


@pytest.mark.parametrize(
    ("shape", "message"),
    [
        (
            "shape = { box = [1.0, 1.0, 1.0] }\ninertia = [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]\n",
            "[payload] inertia=[1.0, 1.0, 1.0, 0.0, 0.0, 0.0]: give either shape or inertia, not both",
        ),
        ("", "[payload] shape: needs shape or inertia"),
        (
            "inertia = [1.0, 1.0, 1.0, 2.0, 0.0, 0.0]\n",
            "[payload] inertia=[1.0, 1.0, 1.0, 2.0, 0.0, 0.0]: not positive definite (principal moments -1, 1, 3)",
        ),
        (
            "inertia = [1.0, 1.0, 3.0, 0.0, 0.0, 0.0]\n",
            "violates the triangle inequality I3 <= I1 + I2 of the principal moments (1, 1, 3)",
        ),
        ("inertia = [1.0, 1.0, 1.0]\n", "[payload] inertia=[1.0, 1.0, 1.0]: must be a list of 6 numbers"),
        (
            'shape = { cylinder = { radius = 0.25, length = 5.0, axis = "w" } }\n',
            "[payload.shape.cylinder] axis='w': must be one of 'x', 'y', 'z'",
        ),
        (
            'shape = { cylinder = { radius = -0.25, length = 5.0, axis = "x" } }\n',
            "[payload.shape.cylinder] radius=-0.25: must be > 0",
        ),
        (
            'shape = { cylinder = { radius = 0.25, axis = "x" } }\n',
            "[payload.shape.cylinder] length: required key missing",
        ),
        ("shape = { box = [1.0, 0.0, 1.0] }\n", "[payload.shape] box=[1.0, 0.0, 1.0]: item 1: must be > 0"),
        (
            "shape = { cone = { radius = 1.0 } }\n",
            "[payload.shape] cone={...}: unknown key (known: cylinder, box, sphere)",
        ),
        (
            "shape = { box = [1.0, 1.0, 1.0], sphere = { radius = 1.0 } }\n",
            "[payload] shape={...}: needs exactly one of cylinder, box, sphere",
        ),
    ],
)
def test_payload_errors(workdir: Path, shape: str, message: str) -> None:
    text = error(write(workdir, MINIMAL + PAYLOAD + shape))
    assert message in text


def test_payload_mass_must_be_positive(workdir: Path) -> None:
    text = error(write(workdir, MINIMAL + PAYLOAD.replace("970.0", "0.0") + "shape = { box = [1, 1, 1] }\n"))
    assert text.endswith("[payload] mass=0.0: must be > 0")


def test_load_point_keeps_rigid_keys_and_none_is_no_load(workdir: Path) -> None:
    load = '[load]\nmodel = "point"\nrope = "hoist"\nmass = 1500.0\nshape = { box = [1.2, 1.0, 0.8] }\nslings = 4\n'
    scenario = load_scenario(write(workdir, MINIMAL + load))
    assert scenario.load == LoadSpec("point", "hoist", 1500.0, (1.2, 1.0, 0.8), box_inertia(1500.0, (1.2, 1.0, 0.8)), 4)
    assert load_scenario(workdir / "case.toml", ("load.model=none",)).load is None


# ------------------------------------------------------------------------------------------------ shipped scenarios
FOREST_CASES = [
    ("forest-crane", "set1", 0.10),
    ("forest-crane-nofriction", "none", 0.10),
    ("forest-crane-set1-d000", "set1", 0.0),
    ("forest-crane-set1-d010", "set1", 0.10),
    ("forest-crane-set1-d020", "set1", 0.20),
    ("forest-crane-set2-d000", "set2", 0.0),
    ("forest-crane-set2-d010", "set2", 0.10),
    ("forest-crane-set2-d020", "set2", 0.20),
]


@pytest.fixture(scope="module")
def forest_scenarios_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The shipped scenarios dir; a copy beside a placeholder URDF if the real URDF is not there yet."""
    shipped = scenario_path("forest-crane").parent
    if (shipped.parent / "urdf" / "forest_crane.urdf").is_file():
        return shipped
    root = tmp_path_factory.mktemp("models")
    shutil.copytree(shipped, root / "scenarios")
    (root / "urdf").mkdir()
    (root / "urdf" / "forest_crane.urdf").write_text(PLACEHOLDER_URDF)
    return root / "scenarios"


def test_shipped_names() -> None:
    names = shipped_scenarios()
    assert {name for name, _, _ in FOREST_CASES} <= set(names)
    assert names == sorted(names)
    assert scenario_path("forest-crane").name == "forest-crane.toml"


@pytest.mark.parametrize(("name", "friction_set", "offset"), FOREST_CASES)
def test_shipped_forest_scenarios(forest_scenarios_dir: Path, name: str, friction_set: str, offset: float) -> None:
    path = forest_scenarios_dir / f"{name}.toml"
    assert path.read_text().startswith("# Forest crane, seed 001")
    scenario = load_scenario(path)
    assert scenario.model == forest_scenarios_dir.parent / "urdf" / "forest_crane.urdf"
    assert (scenario.duration, scenario.output_rate, scenario.gravity) == (20.0, 1000.0, (0.0, 0.0, -9.81))
    assert scenario.friction_set == friction_set
    start = {"j1": 0.0, "j2": 0.35, "j3": -0.90, "j4": 1.5, "j7": 0.0}
    assert scenario.initial == InitialSpec("equilibrium", start, {})
    assert dict(scenario.drives) == {
        "j1": DriveSpec("j1", "prescribed", (Cycloidal(4.0, 6.0, math.pi / 2),)),
        "j2": DriveSpec("j2", "prescribed", (Cycloidal(1.0, 3.0, 0.25),)),
        "j3": DriveSpec("j3", "prescribed", (Hold(),)),
        "j4": DriveSpec("j4", "prescribed", (Cycloidal(10.0, 4.0, -1.2),)),
        "j7": DriveSpec("j7", "prescribed", (Hold(),)),
    }
    trunk = cylinder_inertia(970.0, 0.25, 5.0, "x")
    assert scenario.payload == PayloadSpec("trunk", 970.0, (offset, 0.0, -0.35), trunk)
    assert scenario.load is None
    assert scenario.outputs_points == ("seat",)
    assert scenario.solver == SolverSpec(method="bdf", rtol=1e-6, atol=1e-8)  # bench/forest_cycle.py chose it


def test_shipped_scenario_by_name() -> None:
    if not (scenario_path("forest-crane").parent.parent / "urdf" / "forest_crane.urdf").is_file():
        pytest.skip("models/urdf/forest_crane.urdf is not written yet")
    scenario = load_scenario("forest-crane", ["friction_set=set2", "duration=2"])
    assert (scenario.name, scenario.friction_set, scenario.duration) == ("forest-crane", "set2", 2.0)
    assert scenario.path == scenario_path("forest-crane")


@pytest.mark.parametrize(
    ("override", "message"),
    [
        # found by tests/test_fuzz.py: each used to escape as ZeroDivisionError, OverflowError or pinocchio's
        # RuntimeError "The 3d inertia should be symmetric"
        ('drives.j2.profile=[{type="cycloidal", t0=1.0, T=9.68e-282, delta=0.25}]',
         "profile[0].T=9.68e-282: too short: the acceleration delta/T^2 is not a finite number"),
        ('drives.j2.profile=[{type=[], t0=1.0}]', "profile[0].type=[]: must be one of hold, cycloidal"),
        ("payload.shape={box=[1.34e154, 1, 1]}", "box=[1.34e+154, 1, 1]: too large: the inertia of this solid is not "
                                                 "a finite number"),
    ],
)
def test_values_that_overflow_are_one_line(workdir: Path, override: str, message: str) -> None:
    text = error(write(workdir, FULL), (override,))
    assert message in text and "\n" not in text
