"""Physical checks at load time (issue 9): inertia, initial values and drive profiles within the joint limits, and the
[outputs] comfort_point / payload_body settings (issue 7)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from conftest import CaseWriter, pendulum_urdf
from scipy.optimize import brentq

from crane_pin.checks import inertia_problem
from crane_pin.cli import main
from crane_pin.comfort import SeatComfort, seat_comfort
from crane_pin.errors import CranePinError, ModelError, ScenarioError
from crane_pin.model import load_model_text
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system, initial_state, simulate
from crane_pin.validation import PROFILE_SAMPLES

ISOTROPIC = 'ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"'


def _pendulum_with_inertia(inertia: str) -> str:
    text = pendulum_urdf(mass=2.0, com=1.0, inertia=0.01)
    assert text.count(ISOTROPIC) == 1
    return text.replace(ISOTROPIC, inertia)


# ------------------------------------------------------------------------------------------------------- inertia
@pytest.mark.parametrize(
    ("inertia", "problem"),
    [
        ('ixx="-0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"', "not positive definite (principal moments -0.01"),
        ('ixx="1" iyy="1" izz="3" ixy="0" ixz="0" iyz="0"', "triangle inequality I3 <= I1 + I2 of the principal "
                                                           "moments (1, 1, 3)"),
        # eigenvalues of [[1, 2], [2, 1]] are -1 and 3: positive diagonal, not positive definite
        ('ixx="1" iyy="1" izz="1" ixy="2" ixz="0" iyz="0"', "not positive definite (principal moments -1, 1, 3)"),
    ],
)
def test_a_non_physical_urdf_inertia_is_one_line(inertia: str, problem: str) -> None:
    with pytest.raises(ModelError) as error:
        load_model_text(_pendulum_with_inertia(inertia), source="bad.urdf")
    message = str(error.value)
    assert "\n" not in message
    assert message.startswith('bad.urdf: <link name="bob"><inertial><inertia> ixx=')
    assert problem in message


def test_physical_inertias_pass() -> None:
    """A solid box, a thin rod (I_axis -> 0 is not positive definite, a slightly thick one is), a point mass."""
    m, a, b, c = 3.0, 0.4, 0.2, 0.1  # [kg], [m]
    box = (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12, 0.0, 0.0, 0.0)
    assert inertia_problem(box) is None
    rod = (1e-9, 1.0, 1.0, 0.0, 0.0, 0.0)  # I_3 = I_1 + I_2 - 1e-9: on the edge of the triangle inequality
    assert inertia_problem(rod) is None
    assert inertia_problem((1.0, 1.0, 2.0 + 1e-6, 0.0, 0.0, 0.0)) is not None
    point_mass = _pendulum_with_inertia('ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"')
    assert load_model_text(point_mass).total_mass == 2.0


def test_a_bad_payload_inertia_uses_the_same_check(write_case: CaseWriter) -> None:
    with pytest.raises(ScenarioError, match=r"\[payload\] inertia=\[1.0, 1.0, 3.0, 0.0, 0.0, 0.0\]: violates the "
                                            r"triangle inequality"):
        write_case(pendulum_urdf(mass=2.0, com=1.0, inertia=0.01), """
model = "model.urdf"
duration = 0.1
[payload]
link = "bob"
mass = 1.0
com = [0.0, 0.0, -1.0]
inertia = [1.0, 1.0, 3.0, 0.0, 0.0, 0.0]
""", name="payload")


# ----------------------------------------------------------------------------------------------- joint limits
def _forest(tmp_path: Path, forest_urdf_path: Path, text: str, name: str = "case") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(f'model = "{forest_urdf_path}"\nduration = 20.0\nfriction_set = "none"\n{text}')
    return path


def _error(path: Path, overrides: Sequence[str] = ()) -> str:
    with pytest.raises(ScenarioError) as error:
        build_system(load_scenario(path, overrides))
    assert "\n" not in str(error.value)
    return str(error.value)


def test_an_initial_value_beyond_its_limit(tmp_path: Path, forest_urdf_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    """``[initial] q = { j2 = 5.0 }`` with limits [-1, 1.5]: one line, exit 2 (it used to run)."""
    path = _forest(tmp_path, forest_urdf_path, "[initial]\nq = { j2 = 5.0 }\n")
    message = _error(path)
    assert message.startswith(f"{path}: [initial] q.j2=5.0: outside the limits [-1, 1.5] of joint 'j2'")
    assert main(["simulate", str(path), "--no-progress", "-o", str(tmp_path / "x.h5")]) == 2
    assert len(capsys.readouterr().err.splitlines()) == 1
    on_limit = _forest(tmp_path, forest_urdf_path, "[initial]\nq = { j2 = 1.5, j4 = 0.0 }\n", name="edge")
    build_system(load_scenario(on_limit))  # exactly at the limits: fine


def test_equal_limits_mean_no_limits(write_case: CaseWriter) -> None:
    """``<limit lower="0" upper="0">`` (URDF's defaults, written by many published models) does not lock the joint."""
    text = pendulum_urdf(mass=2.0, com=1.0, inertia=0.01).replace('lower="-10" upper="10"', 'lower="0" upper="0"')
    scenario = write_case(text, 'model = "model.urdf"\nduration = 1.0\n[initial]\nmode = "explicit"\n'
                                'q = { swing = 0.7 }\n[drives.swing]\nkind = "prescribed"\n'
                                'profile = [{ type = "linear", t0 = 0.0, rate = 2.0 }]\n', name="equal")
    assert build_system(scenario).q_ref[0] == 0.7


def _cycloid(s: float) -> float:
    """The cycloidal ramp's shape g(s) = s - sin(2 pi s) / (2 pi)."""
    return s - math.sin(2.0 * math.pi * s) / (2.0 * math.pi)


def test_a_drive_profile_through_its_limit_is_found_before_the_run(tmp_path: Path, forest_urdf_path: Path) -> None:
    """j4 from 1.5 m by -2.0 m over 10..14 s: leaves [0, 2] where 1.5 - 2.0 g(s) = 0, i.e. g(s) = 0.75.

    The first sample beyond the limit lies within one grid step (20 s / (PROFILE_SAMPLES - 1)) after that time.
    """
    path = _forest(tmp_path, forest_urdf_path, (
        "[initial]\nq = { j2 = 0.35, j3 = -0.90, j4 = 1.5 }\n"
        '[drives.j4]\nkind = "prescribed"\nprofile = [{ type = "cycloidal", t0 = 10.0, T = 4.0, delta = -2.0 }]\n'
    ))
    message = _error(path)
    assert message.startswith(f"{path}: [drives.j4] profile: reaches q=")
    assert "outside the limits [0, 2] of joint 'j4' (start value 1.5" in message
    t_reported = float(message.split(" at t=")[1].split(" s")[0])
    crossing = 10.0 + 4.0 * brentq(lambda s: _cycloid(s) - 0.75, 0.0, 1.0)
    assert crossing < t_reported <= crossing + 20.0 / (PROFILE_SAMPLES - 1) + 1e-9


def test_a_short_excursion_between_grid_points_is_found_at_the_segment_ends(tmp_path: Path,
                                                                             forest_urdf_path: Path) -> None:
    """Up by 1 m over 0.1 ms and back: narrower than the grid, caught at the ramps' common end point t = 5.0001 s,
    where q = 1.5 + 1 = 2.5 m > 2 m. A flexible drive's reference is checked too."""
    path = _forest(tmp_path, forest_urdf_path, (
        "[initial]\nq = { j2 = 0.35, j3 = -0.90, j4 = 1.5 }\n"
        '[drives.j4]\nkind = "flexible"\nstiffness = 1e7\ndamping = 1e4\nprofile = ['
        '{ type = "cycloidal", t0 = 5.0, T = 1e-4, delta = 1.0 }, '
        '{ type = "cycloidal", t0 = 5.0001, T = 1e-4, delta = -1.0 }]\n'
    ))
    message = _error(path)
    assert "[drives.j4] profile: reaches q=2.5 at t=5.0001 s, outside the limits [0, 2]" in message


def test_the_shipped_cycles_stay_within_their_limits() -> None:
    for name in ("forest-crane", "mobile-crane"):
        build_system(load_scenario(name))


# --------------------------------------------------------------------------------------------- outputs settings
def _two_point_pendulum() -> str:
    text = pendulum_urdf(mass=2.0, com=1.0, inertia=0.01)
    points = ('  <crane:point name="seat" link="bob" xyz="0 0 -0.5"/>\n'
              '  <crane:point name="tip" link="bob" xyz="0 0 -1"/>\n</robot>')
    return text.replace("</robot>", points)


def test_comfort_point_chooses_the_point_of_the_iso_evaluation(write_case: CaseWriter) -> None:
    """``[outputs] comfort_point = "tip"``: the ISO 2631-1 values of the run (accumulated block by block while it
    streams) equal seat_comfort of the whole record of the tip's acceleration."""
    scenario = write_case(_two_point_pendulum(), """
model = "model.urdf"
duration = 3.0
output_rate = 500.0
[initial]
mode = "explicit"
q = { swing = 0.5 }
[outputs]
comfort_point = "tip"
payload_body = "bob"
[solver]
method = "rk4"
dt = 1e-3
""", name="comfort")
    results = simulate(scenario)
    assert results.attrs["comfort_point"] == "tip" and results.attrs["payload_body"] == "bob"
    expected = seat_comfort(np.asarray(results["points/tip/acceleration_local"]), 500.0)
    for key, value in expected.items():
        assert results.attrs["seat_comfort"][key] == pytest.approx(value, rel=1e-12, nan_ok=True), key
    seat = seat_comfort(np.asarray(results["points/seat/acceleration_local"]), 500.0)
    assert seat["a_wx"] != pytest.approx(expected["a_wx"], rel=1e-3)  # the tip, not the seat (half the radius)


def test_seat_comfort_in_blocks_equals_the_whole_record() -> None:
    rng = np.random.default_rng(2631)
    acc = rng.standard_normal((5000, 3))
    evaluation = SeatComfort(1000.0)
    for block in np.array_split(acc, [1, 7, 300, 301, 4096]):
        evaluation.add(block)
    whole = seat_comfort(acc, 1000.0)
    for key, value in evaluation.values().items():
        assert value == pytest.approx(whole[key], rel=1e-12), key


@pytest.mark.parametrize(
    ("setting", "problem"),
    [
        ('comfort_point = "cab"', "[outputs] comfort_point='cab': no such <crane:point>"),
        ('payload_body = "log"', "[outputs] payload_body='log': no such link"),
        ('points = ["tip"]\ncomfort_point = "seat"', "[outputs] comfort_point='seat': not in [outputs] points"),
    ],
)
def test_unknown_output_names_are_one_line(write_case: CaseWriter, setting: str, problem: str) -> None:
    scenario = write_case(_two_point_pendulum(), f'model = "model.urdf"\nduration = 0.1\n[outputs]\n{setting}\n',
                          name="names")
    with pytest.raises(ScenarioError) as error:
        build_system(scenario)
    assert problem in str(error.value) and "\n" not in str(error.value)


def test_an_absurd_gravity_is_one_line_naming_it() -> None:
    """g_x = 1.34e154 m/s^2 (found by the fuzz test) overflows the load's rope stretch: one ScenarioError naming the
    gravity, not a NaN in the loops' QR."""
    with pytest.raises(ScenarioError) as info:
        build_system(load_scenario("mobile-crane-slings", ["gravity=[1.3407807929942597e154, 0.0, -9.81]"]))
    assert "\n" not in str(info.value) and "gravity [1.3407807929942597e+154, 0.0, -9.81]" in str(info.value)


def test_slings_carry_their_share_at_the_corners_drop() -> None:
    """At rest each of the 4 slings carries T = m g / (4 cos alpha), cos alpha = sqrt(l^2 - r^2) / l of the stretched
    sling l = L + T / k (L = 1.8 m, k = EA / L, EA = 5e6 N) to the box's top corner at r = |(0.6, 0.5)| m. The rest
    position takes cos alpha from that drop, not from hang - corner height, which cancels for a tall box: a
    3.6e16 m box (found by the fuzz test) used to divide by zero and now hangs at a finite position."""
    system = build_system(load_scenario("mobile-crane-slings"))
    x0, _ = initial_state(system)
    sample = system.sample(0.0, x0)
    radius, stiffness = math.hypot(0.6, 0.5), 5e6 / 1.8

    def balance(tension: float) -> float:
        length = 1.8 + tension / stiffness
        return 4.0 * tension * math.sqrt(length**2 - radius**2) / length - 1500.0 * 9.81

    expected = brentq(balance, 1e3, 1e4, xtol=1e-12)
    for k in range(1, 5):
        assert sample[f"ropes/hoist_sling{k}/tension"] == pytest.approx(expected, rel=1e-6)
    tall = build_system(load_scenario("mobile-crane-slings", ["load.shape.box=[1.2, 1.0, 3.6e16]"]))
    assert np.all(np.isfinite(tall.assembly.q_ref))


def test_a_sling_longer_than_a_square_can_hold_hangs_without_overflow() -> None:
    """The sling's drop sqrt(L^2 - r^2) is sqrt(L - r) sqrt(L + r): the same number to rounding for a real sling,
    finite for a 1e200 m one (found by the fuzz test), where L^2 raised OverflowError in the rigging and in the rest
    position. Such a run then stops with one line that says why, instead of a traceback."""
    from crane_pin.rigging import Sling

    radius = math.hypot(0.6, 0.5)
    assert Sling("s", (0.6, 0.5, 0.4), 1.8, 1.0, 0.0).drop == pytest.approx(math.sqrt(1.8**2 - radius**2), rel=1e-15)
    assert Sling("s", (0.6, 0.5, 0.4), 1e200, 1.0, 0.0).drop == pytest.approx(1e200, rel=1e-15)
    assert math.isnan(Sling("s", (0.6, 0.5, 0.4), 0.5, 1.0, 0.0).drop)
    scenario = load_scenario("mobile-crane-slings", ["load.sling_length=1e200", "duration=0.01"])
    with np.errstate(all="ignore"), pytest.raises(CranePinError) as info:
        simulate(scenario)
    assert "\n" not in str(info.value) and "not finite" in str(info.value)


def test_the_cli_reports_an_overflowing_input_in_one_line_without_numpy_warnings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The same 1e200 m sling from the command line: exit 2, one error line, and none of numpy's RuntimeWarnings
    (the CLI checks every result for finiteness itself), with numpy's error state restored afterwards."""
    before = np.geterr()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main(["simulate", "mobile-crane-slings", "--set", "load.sling_length=1e200", "--set", "duration=0.01",
                     "-o", str(tmp_path / "huge.h5"), "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("crane-pin: error:") and "not finite" in err
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)]
    assert np.geterr() == before
