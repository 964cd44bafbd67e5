"""Tests of crane_pin.charts: static drive loads, support forces and the rated load against hand statics.

The inline crane: a floating platform (mass M_P, centre at the origin) on four supports at x = +-A, y = +-B, and a
boom (mass m_B, CoG at L/2) on the luffing joint j2 at (X0, 0, H), turning about -y so that a positive angle theta
raises it; the payload m hangs at the boom tip (the link ``tip``, fixed at L). At rest:

    drive torque            tau = (m_B L/2 + m L) g cos(theta)                                  (held boom: m g l)
    tipping about x = A     M_P (0 - A) + m_B (X0 + L/2 cos - A) + m (X0 + L cos - A) = 0
                            m_tip = -(M_P (-A) + m_B (X0 + L/2 cos - A)) / (X0 + L cos - A)
    capacity                m_cap = (C - m_B g L/2 cos) / (g L cos)
    rated load              min(m_cap, f m_tip)
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import h5py
import numpy as np
import pinocchio as pin
import pytest

from crane_pin import cli
from crane_pin.charts import GridAxis, LoadChart, load_chart, parse_grid
from crane_pin.model import load_model, load_model_text
from crane_pin.scenario import load_scenario, loads_scenario
from crane_pin.simulate import build_system

G = 9.81  # [m/s^2]
M_P = 2000.0  # [kg] platform
A, B = 1.0, 1.0  # [m] support half spans
X0, H = 0.5, 1.0  # [m] boom pivot on the platform
L = 4.0  # [m] boom length
M_B = 100.0  # [kg] boom
CAPACITY = 1.8e4  # [N m] j2 drive
FACTOR = 0.75

BOOM_URDF = f"""<?xml version="1.0"?>
<robot name="boom_on_platform" xmlns:crane="https://crane-pin.org/urdf">
  <link name="platform">
    <inertial><mass value="{M_P}"/><inertia ixx="500" iyy="500" izz="500" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="boom">
    <inertial><origin xyz="{L / 2} 0 0"/><mass value="{M_B}"/>
      <inertia ixx="1" iyy="130" izz="130" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="tip">
    <inertial><mass value="7"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="platform"/><child link="boom"/><origin xyz="{X0} 0 {H}"/><axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="1.4" effort="1e6" velocity="1"/>
  </joint>
  <joint name="tip_fixed" type="fixed">
    <parent link="boom"/><child link="tip"/><origin xyz="{L} 0 0"/>
  </joint>
  <crane:base link="platform" type="floating"/>
  <crane:support name="s1" link="platform" xyz="{-A} {-B} -0.4" stiffness="1e5 1e5 1e6"/>
  <crane:support name="s2" link="platform" xyz="{-A} {B} -0.4" stiffness="1e5 1e5 1e6"/>
  <crane:support name="s3" link="platform" xyz="{A} {-B} -0.4" stiffness="1e5 1e5 1e6"/>
  <crane:support name="s4" link="platform" xyz="{A} {B} -0.4" stiffness="1e5 1e5 1e6"/>
  <crane:drive joint="j2" max_load="{CAPACITY}"/>
</robot>
"""

BOOM_SCENARIO = """
model = "boom.urdf"
duration = 1.0
[drives.j2]
kind = "prescribed"
profile = [{ type = "hold" }]
[payload]
link = "tip"
mass = 300.0
com = [0.0, 0.0, 0.0]
inertia = [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]
"""


@pytest.fixture(scope="module")
def boom_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("boom")
    (folder / "boom.urdf").write_text(BOOM_URDF, encoding="utf-8")
    return folder


def boom_chart(folder: Path, angles: list[float], payloads: list[float] | None = None) -> LoadChart:
    """The chart by rigid statics (the hand moment balances below); tests/test_flexible_charts.py has the springs."""
    scenario = loads_scenario(BOOM_SCENARIO, name="boom.toml", base_dir=folder)
    return load_chart(scenario, {"j2": angles}, payloads=payloads, tipping_factor=FACTOR, supports="rigid")


def hand_tipping(theta: float) -> float:
    stabilizing = M_P * (0.0 - A) + M_B * (X0 + L / 2 * math.cos(theta) - A)
    return -stabilizing / (X0 + L * math.cos(theta) - A)


def hand_capacity(theta: float) -> float:
    return (CAPACITY - M_B * G * L / 2 * math.cos(theta)) / (G * L * math.cos(theta))


def test_held_boom_drive_torque_is_m_g_l(boom_dir: Path) -> None:
    angles = [-0.3, 0.0, 0.6, 1.2]
    chart = boom_chart(boom_dir, angles)
    (j2,) = [k for k, n in enumerate(chart.drive_names) if n == "j2"]
    for i, theta in enumerate(angles):
        np.testing.assert_allclose(chart.load_empty[i, j2], M_B * G * L / 2 * math.cos(theta), rtol=1e-12)
        np.testing.assert_allclose(chart.load_per_kg[i, j2], G * L * math.cos(theta), rtol=1e-12)
        np.testing.assert_allclose(chart.radius[i], X0 + L * math.cos(theta), rtol=1e-12)  # no slewing joint


def test_rated_load_is_the_hand_moment_balance_or_the_drive_capacity(boom_dir: Path, tmp_path: Path) -> None:
    angles = [0.0, 1.0]
    chart = boom_chart(boom_dir, angles)
    # theta = 0: the tipping rule governs (0.75 m_tip = 396.4 kg < m_cap = 408.7 kg)
    assert FACTOR * hand_tipping(0.0) < hand_capacity(0.0)
    np.testing.assert_allclose(chart.tipping_load[0], hand_tipping(0.0), rtol=1e-12)
    np.testing.assert_allclose(chart.rated_load[0], FACTOR * hand_tipping(0.0), rtol=1e-12)
    assert chart.limit[0] == "tipping"
    # theta = 1 rad: the drive's capacity governs (m_cap = 799 kg < 0.75 m_tip = 877 kg)
    assert hand_capacity(1.0) < FACTOR * hand_tipping(1.0)
    np.testing.assert_allclose(chart.capacity_load[1], hand_capacity(1.0), rtol=1e-12)
    np.testing.assert_allclose(chart.rated_load[1], hand_capacity(1.0), rtol=1e-12)
    assert chart.limit[1] == "drive j2"
    # at the rated load the drive is exactly at its capacity
    np.testing.assert_allclose(chart.drive_loads(chart.rated_load[1])[1][0], CAPACITY, rtol=1e-12)

    # the table on disk holds the same numbers
    written = chart.write(tmp_path)
    assert {p.name for p in written} == {"chart.csv", "chart.h5", "load_chart.png", "load_j2.png"}
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in written)  # no temporary left
    with open(tmp_path / "chart.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 2 * 2  # configurations x payloads (0 and the scenario's 300 kg)
    assert float(rows[0]["rated_load"]) == pytest.approx(FACTOR * hand_tipping(0.0), rel=1e-12)
    assert float(rows[3]["drives/j2/load"]) == pytest.approx((M_B * L / 2 + 300.0 * L) * G * math.cos(1.0), rel=1e-12)
    with h5py.File(tmp_path / "chart.h5", "r") as h5:
        np.testing.assert_allclose(h5["rated_load"][()], [FACTOR * hand_tipping(0.0), hand_capacity(1.0)], rtol=1e-12)
        assert h5["drives/j2/load"].shape == (2, 2)
        assert h5["limit"].asstr()[()].tolist() == ["tipping", "drive j2"]


def test_support_forces_balance_the_weights(boom_dir: Path) -> None:
    """Sum of the support forces = total weight; their moment about the origin = the weights' moment (statics)."""
    theta, mass = 0.4, 250.0
    chart = boom_chart(boom_dir, [theta], [mass])
    forces = chart.support_forces(mass)[0]  # (4, 3) on the platform
    points = np.array([[-A, -B, -0.4], [-A, B, -0.4], [A, -B, -0.4], [A, B, -0.4]])
    np.testing.assert_allclose(forces.sum(axis=0), [0.0, 0.0, (M_P + M_B + mass) * G], rtol=1e-12, atol=1e-9)
    boom_cog = np.array([X0 + L / 2 * math.cos(theta), 0.0, H + L / 2 * math.sin(theta)])
    tip = np.array([X0 + L * math.cos(theta), 0.0, H + L * math.sin(theta)])
    weights = np.cross(boom_cog, [0.0, 0.0, -M_B * G]) + np.cross(tip, [0.0, 0.0, -mass * G])
    np.testing.assert_allclose(np.cross(points, forces).sum(axis=0), -weights, rtol=1e-12, atol=1e-8)
    # symmetric in y: the pads at +-y carry the same; the pads near the load (x = +A) carry more
    np.testing.assert_allclose(forces[0], forces[1] * [1, -1, 1], rtol=1e-12, atol=1e-9)
    assert forces[2, 2] > forces[0, 2]


@pytest.mark.parametrize(("scenario", "boom", "telescope"), [("forest-crane", "j2", "j4"),
                                                             ("mobile-crane", "lift_stroke", "z4")])
def test_rated_load_decreases_with_outreach(scenario: str, boom: str, telescope: str) -> None:
    joints = load_model(load_scenario(scenario).model).description.joints
    low, high = joints[telescope].lower, joints[telescope].upper
    assert low is not None and high is not None
    chart = load_chart(scenario, [GridAxis(boom, np.linspace(0.2, 0.6, 3) if boom == "j2" else
                                           np.linspace(0.7, 1.1, 3)),
                                  GridAxis(telescope, np.linspace(low, high, 9))])
    for row in range(3):
        radius, rated = chart.radius[row], chart.rated_load[row]
        assert np.all(np.diff(radius) > 0.0)  # the telescope reaches out
        assert np.all(np.diff(rated) < 0.0)
        assert np.all(np.isfinite(rated)) and np.all(rated > 0.0)


def test_lift_cylinder_force_is_the_virtual_work_of_the_weights() -> None:
    """Mobile crane: the lift cylinder's static force F = dV/ds along the closed loops (V: gravity potential)."""
    s, h = 0.85, 1e-5  # [m] stroke, difference step
    mass = 1200.0  # [kg] payload on the rope
    chart = load_chart("mobile-crane", {"lift_stroke": [s - h, s, s + h]}, payloads=[mass])
    crane = load_model(load_scenario("mobile-crane").model)
    model = crane.pin_model
    data = model.createData()
    scenario = load_scenario("mobile-crane")
    potential = []
    held = build_system(scenario).q_ref[crane.joints["fold_stroke"].idx_q]  # the fold's start value (loops closed)
    for i, stroke in enumerate((s - h, s, s + h)):
        q = pin.neutral(model)
        for name, value in {**scenario.initial.q, "fold_stroke": held}.items():
            q[crane.joints[name].idx_q] = value
        q[crane.joints["lift_stroke"].idx_q] = stroke
        for k, name in enumerate(chart.dependent_names):
            q[crane.joints[name].idx_q] = chart.dependent[i, k]
        crane_potential = pin.computePotentialEnergy(model, data, q)
        potential.append(crane_potential + mass * G * chart.load_point[i, 2])
    virtual_work = (potential[2] - potential[0]) / (2.0 * h)
    (lift,) = [k for k, n in enumerate(chart.drive_names) if n == "lift_stroke"]
    force = chart.drive_loads(mass)[1, lift]
    assert force > 1e5  # pushing: a 1.2 t load and the booms
    np.testing.assert_allclose(force, virtual_work, rtol=1e-7)


def test_hanging_grapple_and_trunk_act_at_the_pivot() -> None:
    """Forest crane: lumping link, rotator and trunk (offset d) at j5 equals j5, j6 solved for equilibrium."""
    scenario = load_scenario("forest-crane")
    crane = load_model(scenario.model)
    assert scenario.payload is not None
    chart = load_chart(scenario, {"j2": [0.5]}, payloads=[scenario.payload.mass])  # the rest at the start values
    model = pin.Model(crane.pin_model)
    trunk = crane.links["trunk"]
    payload = scenario.payload
    model.inertias[trunk.joint] = trunk.placement.act(pin.Inertia(payload.mass, np.asarray(payload.com), np.eye(3)))
    data = model.createData()
    q = pin.neutral(model)
    for name, value in {**scenario.initial.q, "j2": 0.5}.items():
        q[crane.joints[name].idx_q] = value
    passive = [crane.joints[n].idx_v for n in ("j5", "j6")]
    passive_q = [crane.joints[n].idx_q for n in ("j5", "j6")]
    for _ in range(30):  # Newton on the passive joints' gravity torque
        torque = pin.computeGeneralizedGravity(model, data, q)[passive]
        if np.abs(torque).max() < 1e-10:
            break
        stiffness = pin.computeGeneralizedGravityDerivatives(model, data, q)[np.ix_(passive, passive)]
        q[passive_q] -= np.linalg.solve(stiffness, torque)
    tau = pin.computeGeneralizedGravity(model, data, q)
    assert np.abs(tau[passive]).max() < 1e-10
    loads = chart.drive_loads(payload.mass)[0]
    for k, name in enumerate(chart.drive_names):
        np.testing.assert_allclose(loads[k], tau[crane.joints[name].idx_v], rtol=1e-9, atol=1e-7)
    np.testing.assert_allclose(chart.support_forces(payload.mass)[0].sum(axis=0)[2],
                               sum(i.mass for i in model.inertias) * G, rtol=1e-12)


def test_bad_grids_are_one_line_errors_with_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    cases = {
        "j2=-0.2:1.8:5": "--grid j2=1.8: outside the joint's limits [-1, 1.5]",
        "jx=0:1:3": "--grid jx: unknown joint 'jx'",
        "j2=0:1": "expected a:b:n (three parts)",
        "j2=0:1:x": "n='x' must be an integer >= 1",
        "j5=0:0.1:2": "--grid j5: not a driven joint of the scenario",
        "j2": "expected joint=a:b:n",
    }
    for grid, message in cases.items():
        assert cli.main(["chart", "forest-crane", "--grid", grid, "-o", "never"]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, (grid, err)
    assert not Path("never").exists()
    # a fold cylinder longer than the booms' geometry allows: no closure
    assert cli.main(["chart", "mobile-crane", "--grid", "fold_stroke=1.1", "-o", "never"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "chart at fold_stroke=1.1: the loops do not close" in err
    with pytest.raises(Exception, match="expected joint=a:b:n"):
        parse_grid("=1:2:3")


@pytest.mark.parametrize(
    ("tag", "message"),
    [
        ('<crane:drive joint="jx" max_load="1"/>', "boom.urdf: <crane:drive joint=\"jx\"> joint='jx': no such joint"),
        ('<crane:drive joint="tip_fixed" max_load="1"/>', "is a fixed joint: a drive needs a revolute or prismatic"),
        ('<crane:drive joint="j2" max_load="-1"/>', "<crane:drive joint=\"j2\"> max_load='-1': must be > 0"),
        ('<crane:drive joint="j2" max_load="1" min_load="2"/>', "min_load='2': must be < max_load=1"),
        ('<crane:drive joint="j2" max_load="nan"/>', "max_load='nan': must be finite"),
        ('<crane:drive joint="j2" max_load="1" push="2"/>', "push='2': unknown attribute"),
    ],
)
def test_bad_drive_capacity_tags_are_one_line_errors(tag: str, message: str) -> None:
    from crane_pin.errors import ModelError

    text = BOOM_URDF.replace(f'<crane:drive joint="j2" max_load="{CAPACITY}"/>', tag)
    with pytest.raises(ModelError) as error:
        load_model_text(text, source="boom.urdf")
    assert message in str(error.value) and "\n" not in str(error.value)


def test_drive_capacity_defaults_to_a_symmetric_range() -> None:
    crane = load_model_text(BOOM_URDF.replace('max_load="', 'min_load="-5e3" max_load="'), source="boom.urdf")
    assert [(d.joint, d.min_load, d.max_load) for d in crane.tags.drives] == [("j2", -5e3, CAPACITY)]
    crane = load_model_text(BOOM_URDF, source="boom.urdf")
    assert [(d.min_load, d.max_load) for d in crane.tags.drives] == [(-CAPACITY, CAPACITY)]


def test_cylinder_forces_match_the_simulators_static_equilibrium() -> None:
    """mobile-crane at its start (the simulator's static equilibrium, 1.5 t on the rope): same cylinder forces.

    The simulator's chassis settles on its tires and outriggers and pitches by about 3e-4 rad; the chart keeps it
    level. That tilt bounds the difference of the cylinder forces to a few 1e-4 of their size.
    """
    from crane_pin.simulate import simulate

    scenario = load_scenario("mobile-crane", ["duration=0.001"])
    results = simulate(scenario, progress=False)
    crane = load_model(scenario.model)
    q = results["q"][0]
    base_tilt = 2.0 * math.asin(math.hypot(q[3], q[4]))  # [rad] of the chassis quaternion (x, y, z, w)
    assert 1e-4 < base_tilt < 1e-3
    grid = {name: [q[crane.joints[name].idx_q]] for name in ("lift_stroke", "fold_stroke", "z4")}
    assert scenario.load is not None
    chart = load_chart(scenario, grid, payloads=[scenario.load.mass])
    loads = chart.drive_loads(scenario.load.mass).reshape(-1)
    for name in ("lift_stroke", "fold_stroke"):
        simulated = results[f"drives/{name}/load"][0]
        assert abs(simulated) > 1e5
        np.testing.assert_allclose(loads[chart.drive_names.index(name)], simulated, rtol=base_tilt)
    supports = sum(results[f"supports/{name}/force"][0] for name in chart.support_names)
    np.testing.assert_allclose(chart.support_forces(scenario.load.mass)[0, 0, 0].sum(axis=0), supports,
                               rtol=1e-9, atol=1e-6)


def test_a_spring_in_the_model_is_refused(boom_dir: Path) -> None:
    from crane_pin.errors import NotSupportedError

    text = BOOM_URDF.replace("<crane:base", '<crane:spring name="k1" link_a="boom" xyz_a="1 0 0" link_b="world" '
                             'xyz_b="1 0 3" stiffness="1e4"/>\n  <crane:base')
    (boom_dir / "spring.urdf").write_text(text, encoding="utf-8")
    scenario = loads_scenario(BOOM_SCENARIO.replace("boom.urdf", "spring.urdf"), name="spring.toml", base_dir=boom_dir)
    with pytest.raises(NotSupportedError) as error:
        load_chart(scenario, {"j2": [0.0]})
    assert str(error.value) == "spring.toml: <crane:spring name='k1'>: load charts do not take springs"


def test_points_that_move_no_loop_joint_equal_a_closure_at_every_point() -> None:
    """mobile-crane over lift stroke x telescope: with the telescope inner (C order), a step along it moves no loop
    joint and keeps the neighbour's closure; with the lift stroke inner every point is closed by the core's Newton.
    The two orders give the same chart (transposed) to round-off: drive loads, support forces, rated loads."""
    strokes, extensions = np.linspace(0.7, 1.1, 5), np.linspace(0.0, 2.0, 4)
    masses = [0.0, 1500.0]
    reused = load_chart("mobile-crane", {"lift_stroke": strokes, "z4": extensions}, payloads=masses)
    closed = load_chart("mobile-crane", {"z4": extensions, "lift_stroke": strokes}, payloads=masses)
    order = [closed.drive_names.index(name) for name in reused.drive_names]
    for mass in masses:
        loads, other = reused.drive_loads(mass), closed.drive_loads(mass).swapaxes(0, 1)[..., order]
        np.testing.assert_allclose(loads, other, rtol=0.0, atol=1e-9 * np.max(np.abs(loads)))
        forces, other = reused.support_forces(mass), closed.support_forces(mass).swapaxes(0, 1)
        np.testing.assert_allclose(forces, other, rtol=0.0, atol=1e-9 * np.max(np.abs(forces)))
    np.testing.assert_allclose(reused.rated_load, closed.rated_load.T, rtol=1e-9)
