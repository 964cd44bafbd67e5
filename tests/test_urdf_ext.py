"""Tests of crane_pin.urdf_ext: the shipped cranes against MODELS.md, and one test per class of bad input."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from crane_pin.errors import ModelError
from crane_pin.urdf_ext import UrdfDescription, parse_urdf

URDF_DIR = Path(__file__).resolve().parents[1] / "models" / "urdf"


def _load(name: str) -> tuple[str, UrdfDescription]:
    text = (URDF_DIR / name).read_text()
    return text, parse_urdf(text, source=name)


@pytest.fixture(scope="module")
def forest() -> tuple[str, UrdfDescription]:
    return _load("forest_crane.urdf")


@pytest.fixture(scope="module")
def mobile() -> tuple[str, UrdfDescription]:
    return _load("mobile_crane.urdf")


def _box(m: float, lx: float, ly: float, lz: float) -> np.ndarray:
    return np.diag([m * (ly**2 + lz**2), m * (lx**2 + lz**2), m * (lx**2 + ly**2)]) / 12.0


def _cylinder_x(m: float, r: float, length: float) -> np.ndarray:
    side = m * (3 * r**2 + length**2) / 12.0
    return np.diag([m * r**2 / 2.0, side, side])


# MODELS.md tables: link -> (mass [kg], CoG [m], inertia about the CoG [kg m^2] from the shape)
FOREST_BODIES = {
    "platform": (9000.0, (0, 0, 0), _box(9000, 5.0, 2.4, 0.8)),
    "column": (800.0, (0, 0, 1.1), _box(800, 0.5, 0.5, 2.2)),
    "boom": (450.0, (2.1, 0, 0), _box(450, 4.2, 0.30, 0.35)),
    "jib": (300.0, (1.7, 0, 0), _box(300, 3.4, 0.25, 0.30)),
    "telescope": (160.0, (1.4, 0, 0), _box(160, 3.0, 0.20, 0.22)),
    "link": (15.0, (0, 0, -0.075), _box(15, 0.10, 0.10, 0.15)),
    "rotator": (210.0, (0, 0, -0.25), _box(210, 0.4, 0.4, 0.5)),
    "trunk": (970.0, (0, 0, -0.35), _cylinder_x(970, 0.25, 5.0)),
}
MOBILE_BODIES = {
    "chassis": (12000.0, (0, 0, 0), _box(12000, 7.0, 2.5, 1.0)),
    "column": (900.0, (0, 0, 1.2), _box(900, 0.6, 0.6, 2.4)),
    "inner_boom": (600.0, (2.25, 0, 0), _box(600, 4.5, 0.30, 0.40)),
    "outer_boom": (400.0, (1.9, 0, 0), _box(400, 3.8, 0.25, 0.35)),
    "telescope": (250.0, (1.5, 0, 0), _box(250, 3.0, 0.20, 0.25)),
    "lift_barrel": (90.0, (0.8, 0, 0), _cylinder_x(90, 0.08, 1.6)),
    "lift_rod": (50.0, (0.75, 0, 0), _cylinder_x(50, 0.05, 1.5)),
    "fold_barrel": (70.0, (0.7, 0, 0), _cylinder_x(70, 0.07, 1.4)),
    "fold_rod": (40.0, (0.65, 0, 0), _cylinder_x(40, 0.045, 1.3)),
}


# ------------------------------------------------------------------------------------------------ shipped models


def test_forest_crane_masses_and_tree(forest: tuple[str, UrdfDescription]) -> None:
    _, desc = forest
    assert desc.total_mass == 9000 + 800 + 450 + 300 + 160 + 15 + 210 + 970 == 11905
    assert desc.root_link == "platform"
    assert desc.tags.base is not None and desc.tags.base.link == "platform" and desc.tags.base.floating
    assert list(desc.joints) == [f"j{i}" for i in range(1, 8)]
    j = desc.joints
    assert (j["j2"].axis, j["j3"].axis, j["j4"].axis) == ((0, -1, 0), (0, -1, 0), (1, 0, 0))
    assert (j["j5"].axis, j["j6"].axis, j["j7"].axis, j["j1"].axis) == ((0, 1, 0), (1, 0, 0), (0, 0, 1), (0, 0, 1))
    assert j["j4"].type == "prismatic" and (j["j4"].lower, j["j4"].upper) == (0.0, 2.0)
    lower, upper = j["j3"].lower, j["j3"].upper
    assert lower is not None and upper is not None and lower < -0.90 < upper
    assert j["j1"].xyz == (2.0, 0.0, 0.4) and j["j5"].xyz == (2.8, 0.0, 0.0)


def test_forest_crane_supports_point_friction(forest: tuple[str, UrdfDescription]) -> None:
    tags = forest[1].tags
    assert [s.name for s in tags.supports] == [f"s{i}" for i in range(1, 9)]
    expected = {(x, y, -0.4) for x, y in itertools.product((-2.2, -0.75, 0.75, 2.2), (-1.1, 1.1))}
    assert {s.xyz for s in tags.supports} == expected
    assert all(s.stiffness == (2e5, 2e5, 1.5e6) and s.damping == (2e3, 2e3, 1.5e4) for s in tags.supports)
    assert not any(s.unilateral for s in tags.supports)
    assert [(p.name, p.link, p.xyz) for p in tags.points] == [("seat", "column", (-0.5, -0.5, 1.5))]

    friction = {f.joint: f for f in tags.frictions}
    assert list(friction) == [f"j{i}" for i in range(1, 8)]
    assert tags.friction_sets == ("set1", "set2")
    assert friction["j3"].coefficients["set1"] == (0.10, 0.20)
    assert friction["j4"].coefficients["set2"] == (0.20, 0.30)
    assert friction["j4"].sigma0 == 1e7 and friction["j1"].sigma0 == 1e5
    guide = friction["j4"].guide
    assert guide is not None and friction["j4"].journal is None
    assert guide.length_at(1.5) == pytest.approx(1.1, abs=1e-15)  # overlap 2.6 - z4
    assert guide.width == 0.2
    journal = friction["j1"].journal
    assert journal is not None and (journal.a, journal.d_A, journal.d_C) == (0.2, 0.085, 0.10)
    assert friction["j5"].journal == friction["j6"].journal  # the "5, 6" row of seed 001 Table 1
    assert friction["j6"].journal is not None and friction["j6"].journal.d_B == 0.040


@pytest.mark.parametrize(
    ("name", "bodies"), [("forest_crane.urdf", FOREST_BODIES), ("mobile_crane.urdf", MOBILE_BODIES)]
)
def test_pinocchio_agrees_with_parser_and_shapes(name: str, bodies: dict) -> None:
    text, desc = _load(name)
    model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    assert sum(inertia.mass for inertia in model.inertias) == pytest.approx(desc.total_mass, rel=1e-14)
    assert set(desc.links) == set(bodies)
    for link, (mass, com, inertia) in bodies.items():
        info = desc.links[link]
        assert info.mass == mass and info.com == pytest.approx(com, abs=1e-15)
        assert np.diag(inertia) == pytest.approx(info.inertia[:3], rel=1e-12)
        body = model.inertias[model.frames[model.getFrameId(link, pin.BODY)].parentJoint]
        assert body.mass == mass
        np.testing.assert_allclose(body.inertia, inertia, rtol=1e-12, atol=1e-12)


def test_mobile_crane_tags(mobile: tuple[str, UrdfDescription]) -> None:
    desc = mobile[1]
    assert desc.total_mass == 12000 + 900 + 600 + 400 + 250 + 90 + 50 + 70 + 40 == 14400
    tags = desc.tags
    tires = [s for s in tags.supports if s.name.startswith("t")]
    pads = [s for s in tags.supports if s.name.startswith("o")]
    assert {s.xyz for s in tires} == {(x, y, -0.9) for x, y in itertools.product((-2.8, 0.8, 2.2), (-1.0, 1.0))}
    assert {s.xyz for s in pads} == {(x, y, -0.9) for x, y in itertools.product((-1.0, 2.5), (-2.3, 2.3))}
    assert all(s.unilateral for s in tags.supports) and len(tags.supports) == 10
    assert all(s.stiffness == (2e5, 2e5, 8e5) and s.damping == (2e3, 2e3, 4e3) for s in tires)
    assert all(s.stiffness == (3e5, 3e5, 3e6) and s.damping == (3e3, 3e3, 3e4) for s in pads)
    (rope,) = tags.ropes
    assert (rope.link_a, rope.xyz_a, rope.link_b, rope.length, rope.ea, rope.damping) == (
        "telescope", (3.0, 0.0, 0.0), "load", 3.0, 1.2e7, 2e3)
    friction = {f.joint: f for f in tags.frictions}
    # every revolute and prismatic joint, and the rod eyes (the cut joints of the cylinder loops)
    joints = {n for n, j in desc.joints.items() if j.type in ("revolute", "prismatic")}
    assert set(friction) == joints | {loop.name for loop in tags.loops}
    assert len(friction) == 10 and tags.friction_sets == ("set1",)
    assert friction["lift_stroke"].normal.preload == friction["fold_stroke"].normal.preload == 2000.0
    assert friction["z4"].normal.preload == 0.0 and friction["z4"].coefficients["set1"] == (0.10, 0.20)
    assert friction["psi2"].coefficients["set1"] == (0.10, 0.15)
    assert [(lp.name, lp.type, lp.axis) for lp in tags.loops] == [
        ("lift_cylinder", "planar", (0.0, -1.0, 0.0)), ("fold_cylinder", "planar", (0.0, -1.0, 0.0))]


# the closure values documented at the top of mobile_crane.urdf (psi2 = 0.5, psi3 = -0.6 rad)
MOBILE_START = {
    "psi1": 0.0, "psi2": 0.5, "psi3": -0.6, "z4": 1.0,
    "lift_pivot": 1.19767599386753, "lift_stroke": 0.826967252873170,
    "fold_pivot": 0.128379645345517, "fold_stroke": 0.208963474667702,
}


def test_mobile_crane_loops_close_at_documented_start(mobile: tuple[str, UrdfDescription]) -> None:
    text, desc = mobile
    model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    data = model.createData()
    q = pin.neutral(model)
    for joint, value in MOBILE_START.items():
        q[model.joints[model.getJointId(joint)].idx_q] = value
    pin.framesForwardKinematics(model, data, q)

    def world(link: str, xyz: tuple[float, float, float]) -> np.ndarray:
        return data.oMf[model.getFrameId(link, pin.BODY)].act(np.array(xyz))

    for loop in desc.tags.loops:
        gap = np.linalg.norm(world(loop.link_a, loop.xyz_a) - world(loop.link_b, loop.xyz_b))
        assert gap < 1e-9, loop.name
    # the drives have room: lift_stroke + 0.15 m stays inside the limits
    stroke = desc.joints["lift_stroke"]
    assert stroke.lower is not None and stroke.upper is not None
    assert stroke.lower < MOBILE_START["lift_stroke"] < MOBILE_START["lift_stroke"] + 0.15 < stroke.upper
    fold = desc.joints["fold_stroke"]
    assert fold.lower is not None and fold.upper is not None and fold.lower < MOBILE_START["fold_stroke"] < fold.upper


# ------------------------------------------------------------------------------------------------ bad input

MINI = """<?xml version="1.0"?>
<robot name="mini" xmlns:crane="https://crane-pin.org/urdf">
  <link name="base"><inertial><mass value="100"/>
    <inertia ixx="1" iyy="2" izz="3" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="arm"/>
  <link name="slide"/>
  <link name="tip"/>
  <joint name="swing" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 2"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="ext" type="prismatic"><parent link="arm"/><child link="slide"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="2" effort="1" velocity="1"/></joint>
  <joint name="weld" type="fixed"><parent link="slide"/><child link="tip"/></joint>
  {tags}
</robot>
"""
SRC = "mini.urdf"
COEF = '<crane:coefficients set="set1" mu_k="0.1" mu_s="0.2"/>'
JOURNAL = '<crane:journal a="0.2" a_A="0.04" a_B="0.04" d_A="0.08" d_B="0.08" d_C="0.1"/>'
LUGRE = 'sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005"'


def _friction(joint: str, body: str = COEF + JOURNAL, params: str = LUGRE) -> str:
    return f'<crane:friction joint="{joint}" {params}>{body}</crane:friction>'


def _support(stiffness: str, name: str = "s3", link: str = "base") -> str:
    return f'<crane:support name="{name}" link="{link}" xyz="0 0 -0.4" stiffness="{stiffness}"/>'


def _error(tags: str = "", text: str | None = None) -> str:
    with pytest.raises(ModelError) as info:
        parse_urdf(MINI.format(tags=tags) if text is None else text, source=SRC)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_mini_fixture_is_valid() -> None:
    tags = _friction("swing") + _friction("ext", COEF + '<crane:guide length="2.6" length_rate="-1"/>')
    desc = parse_urdf(MINI.format(tags=tags + _support("1 2 3")), source=SRC)
    assert desc.joints["swing"].axis == (0.0, 0.0, 1.0)  # "0 0 2" normalized
    assert desc.total_mass == 100.0 and desc.links["arm"].inertia == (0.0,) * 6
    guide = desc.tags.frictions[1].guide
    assert guide is not None and guide.length_at(2.0) == pytest.approx(0.6, abs=1e-15)


def test_malformed_xml() -> None:
    assert _error(text='<robot name="x"><link name="a"></robot>') == (
        "mini.urdf: malformed XML: mismatched tag: line 1, column 33")  # ElementTree counts columns from 0


def test_unknown_link_in_support() -> None:
    assert _error(_support("1 2 3", link="chasis")) == (
        "mini.urdf: <crane:support name=\"s3\"> link='chasis': no such link in the URDF")


def test_unknown_joint_in_friction() -> None:
    assert _error(_friction("j9")) == (
        "mini.urdf: <crane:friction joint=\"j9\"> joint='j9': no such joint (or <crane:loop> cut joint) in the URDF"
    )


def test_negative_stiffness() -> None:
    assert _error(_support("2e5 -1 3")) == "mini.urdf: <crane:support name=\"s3\"> stiffness='2e5 -1 3': must be >= 0"


def test_nan_stiffness() -> None:
    assert _error(_support("2e5 nan 3")) == (
        "mini.urdf: <crane:support name=\"s3\"> stiffness='2e5 nan 3': must be finite")


def test_mu_s_below_mu_k() -> None:
    body = '<crane:coefficients set="set1" mu_k="0.2" mu_s="0.1"/>' + JOURNAL
    assert _error(_friction("swing", body)) == (
        "mini.urdf: <crane:friction joint=\"swing\"><crane:coefficients set=\"set1\"> mu_s='0.1': must be >= mu_k=0.2")


@pytest.mark.parametrize("v_s", ["0", "-0.005"])
def test_stribeck_velocity_not_positive(v_s: str) -> None:
    params = LUGRE.replace('v_s="0.005"', f'v_s="{v_s}"')
    assert _error(_friction("swing", params=params)) == (
        f"mini.urdf: <crane:friction joint=\"swing\"> v_s='{v_s}': must be > 0")


def test_journal_on_prismatic_joint() -> None:
    body = COEF + JOURNAL + '<crane:guide length="1.0"/>'
    assert _error(_friction("ext", body)) == (
        "mini.urdf: <crane:friction joint=\"ext\"><crane:journal>: not allowed on prismatic joint 'ext'")


def test_torsion_only_on_a_prismatic_joint() -> None:
    """The torsion term spreads the moment about a guide's axis over its width; about a revolute joint's axis the
    moment is what the joint transmits (its drive torque), not a contact load: refused instead of ignored."""
    body = COEF + JOURNAL + '<crane:normal torsion="true"/>'
    assert _error(_friction("swing", body)) == (
        "mini.urdf: <crane:friction joint=\"swing\"><crane:normal> torsion='true': only for prismatic joints (a "
        "revolute joint's moment about its axis is what it transmits, not a contact load)")


def test_friction_on_fixed_joint() -> None:
    assert _error(_friction("weld")) == (
        "mini.urdf: <crane:friction joint=\"weld\"> joint='weld': is a fixed joint; friction needs a revolute or "
        "prismatic joint")


def test_unknown_crane_tag() -> None:
    assert _error('<crane:damper name="d1"/>') == (
        "mini.urdf: <crane:damper>: unknown crane tag (known: crane:base, crane:support, crane:spring, crane:point, "
        "crane:rope, crane:loop, crane:friction, crane:drive)")


def test_unknown_attribute() -> None:
    tag = '<crane:point name="seat" link="arm" xyz="0 0 1" frame="arm"/>'
    assert _error(tag) == (
        "mini.urdf: <crane:point name=\"seat\"> frame='arm': unknown attribute (allowed: link, name, xyz)")


def test_misplaced_crane_tags() -> None:
    point = '<crane:point name="p" link="arm" xyz="0 0 0"/>'
    inside_link = MINI.replace('<link name="arm"/>', f'<link name="arm">{point}</link>')
    assert _error(text=inside_link.format(tags="")) == (
        "mini.urdf: <crane:point>: misplaced inside <link> (crane tags are children of <robot>)")
    assert _error('<crane:point name="p" link="arm" xyz="0 0 0"><origin/></crane:point>') == (
        "mini.urdf: <crane:point>: unexpected child element <origin>")


def test_guide_length_not_positive_inside_limits() -> None:
    body = COEF + '<crane:guide length="1.5" length_rate="-1"/>'  # l(q) = 1.5 - q reaches -0.5 at the limit q = 2
    assert _error(_friction("ext", body)) == (
        "mini.urdf: <crane:friction joint=\"ext\"><crane:guide> length_rate='-1': guide length 1.5 + -1*q = -0.5 m "
        "at q=2 (a limit of joint 'ext'): must stay > 0")


def test_friction_sets_must_agree() -> None:
    other = '<crane:coefficients set="dry" mu_k="0.1" mu_s="0.2"/><crane:guide length="1"/>'
    assert _error(_friction("swing") + _friction("ext", other)) == (
        "mini.urdf: <crane:friction joint=\"ext\">: defines friction sets ['dry'], but "
        "<crane:friction joint=\"swing\"> defines ['set1']: every friction tag must define the same sets")


def test_urdf_tree_errors() -> None:
    two_roots = MINI.replace('<link name="tip"/>', '<link name="tip"/><link name="loose"/>')
    assert _error(text=two_roots.format(tags="")) == (
        "mini.urdf: more than one root link: 'base', 'loose' (links that are no joint's child)")
    assert _error(text=MINI.replace('<link name="arm"/>', '<link name="base"/>').format(tags="")) == (
        "mini.urdf: <link name=\"base\">: duplicate link name")
    assert _error(text=MINI.replace('xyz="0 0 2"', 'xyz="0 0 0"').format(tags="")) == (
        "mini.urdf: <joint name=\"swing\"><axis> xyz='0 0 0': zero-length axis")
    assert _error(text=MINI.replace('<child link="tip"/>', '<child link="tap"/>').format(tags="")) == (
        "mini.urdf: <joint name=\"weld\"><child> link='tap': no such link")
    assert _error(text=MINI.replace('value="100"', 'value="inf"').format(tags="")) == (
        "mini.urdf: <link name=\"base\"><inertial><mass> value='inf': must be finite")


def test_rope_may_end_on_scenario_load_and_duplicates_are_errors() -> None:
    rope = '<crane:rope name="hoist" link_a="tip" xyz_a="0 0 0" link_b="hook" xyz_b="0 0 0" length="3" ea="1e7"/>'
    desc = parse_urdf(MINI.format(tags=rope), source=SRC)
    assert desc.tags.ropes[0].link_b == "hook" and desc.tags.ropes[0].damping == 0.0
    assert _error(_support("1 1 1") + _support("1 1 1")) == (
        "mini.urdf: <crane:support name=\"s3\">: duplicate support name")
