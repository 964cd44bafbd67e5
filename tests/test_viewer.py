"""Tests of crane_pin.viewer: the recorded animation is the kinematics of q(t), the page shows it, servers are local.

The double pendulum moves in its first linear normal mode (equal masses m, equal lengths l, small angles):

    omega_1^2 = (2 - sqrt 2) g / l,   (q1, q2) = a (1, sqrt 2) cos(omega_1 t)      (q2 relative to link 1).

Its links turn about the world y axis, so a point at (0, 0, -c) of link 2 is at

    p = p_j1 + R_y(q1) (0, 0, -l) + R_y(q1 + q2) (0, 0, -c),   R = R_y(q1 + q2),

which the animation must hold to 1e-12 at every frame that falls on a sample.
"""

from __future__ import annotations

import base64
import json
import math
import os
import re
import shutil
import tempfile
import urllib.request
from pathlib import Path
from typing import Any

import meshcat.transformations as tf
import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from crane_pin import viewer
from crane_pin.errors import CranePinError, ResultsError
from crane_pin.results import Results
from crane_pin.viewer import page

L = 1.0  # [m] link length
C2 = 0.4  # [m] centre of link 2's box below joint j2
PIVOT_Z = 2.0  # [m] height of joint j1
G = 9.81  # [m/s^2]
OMEGA_1 = math.sqrt((2.0 - math.sqrt(2.0)) * G / L)  # [rad/s] first normal mode
AMPLITUDE = 0.2  # [rad]

PENDULUM_URDF = f"""<?xml version="1.0"?>
<robot name="double_pendulum">
  <link name="base">
    <visual><origin xyz="0 0 {PIVOT_Z}"/><geometry><sphere radius="0.05"/></geometry></visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 -{L}"/><mass value="1"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0 0 -{L / 2}"/><geometry><box size="0.04 0.04 {L}"/></geometry></visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 -{L}"/><mass value="1"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><origin xyz="0 0 -{C2}"/><geometry><box size="0.04 0.04 {2 * C2}"/></geometry></visual>
    <visual><origin xyz="0 0 -{L}"/><geometry><sphere radius="0.08"/></geometry></visual>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="link1"/><origin xyz="0 0 {PIVOT_Z}"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="0" velocity="10"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="link1"/><child link="link2"/><origin xyz="0 0 -{L}"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="0" velocity="10"/>
  </joint>
</robot>
"""

BOX_URDF = """<?xml version="1.0"?>
<robot name="box">
  <link name="body">
    <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.3 0 0"/><geometry><box size="0.6 0.2 0.1"/></geometry></visual>
  </link>
</robot>
"""

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")


class Recorder:
    """A meshcat window that keeps every command as the dict the server would receive (msgpack round trip)."""

    def __init__(self) -> None:
        self.commands: list[dict[str, Any]] = []

    def send(self, command: Any) -> None:
        self.commands.append(umsgpack.unpackb(umsgpack.packb(command.lower())))

    def of_type(self, kind: str) -> list[dict[str, Any]]:
        return [c for c in self.commands if c["type"] == kind]

    def animation(self) -> dict[str, dict[str, Any]]:
        """Track keys by node path and track name: {path: {".position": keys, ".quaternion": keys}}."""
        (command,) = self.of_type("set_animation")
        return {a["path"]: {t["name"]: t["keys"] for t in a["clip"]["tracks"]} for a in command["animations"]}


def pendulum() -> tuple[pin.Model, pin.GeometryModel]:
    model = pin.buildModelFromXML(PENDULUM_URDF)
    return model, pin.buildGeomFromUrdfString(model, PENDULUM_URDF, pin.GeometryType.VISUAL)


def normal_mode(time: np.ndarray) -> np.ndarray:
    """q(t) of the first normal mode, shape (n, 2)."""
    phase = AMPLITUDE * np.cos(OMEGA_1 * time)
    return np.column_stack([phase, math.sqrt(2.0) * phase])


def rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def track_pose(tracks: dict[str, Any], frame: int) -> tuple[np.ndarray, np.ndarray]:
    """Position and rotation matrix of a node at an animation frame (meshcat quaternions are x, y, z, w)."""
    (position,) = [k["value"] for k in tracks[".position"] if k["time"] == frame]
    (x, y, z, w) = [k["value"] for k in tracks[".quaternion"] if k["time"] == frame][0]
    return np.array(position), tf.quaternion_matrix([w, x, y, z])[:3, :3]


def node(visual_model: pin.GeometryModel, name: str) -> str:
    return f"/meshcat/{viewer.MODEL_NODE}/visuals/{name}"


# ---------------------------------------------------------------------------------------------------------------------
# Offline: the recorded commands


def test_animation_of_double_pendulum_is_its_forward_kinematics() -> None:
    model, visual_model = pendulum()
    duration, fps = 2.0, 25.0
    time = np.linspace(0.0, duration, 401)  # 200 Hz: every frame (25 Hz) falls on a sample
    q = normal_mode(time)
    recorder = Recorder()
    viewer.replay(model, visual_model, time, q, window=recorder, fps=fps)

    loaded = [c["path"] for c in recorder.of_type("set_object") if "/visuals/" in c["path"]]
    assert len(loaded) == visual_model.ngeoms == 4
    (command,) = recorder.of_type("set_animation")
    assert command["options"] == {"play": False, "repetitions": 1}
    assert {a["clip"]["fps"] for a in command["animations"]} == {fps}
    tracks = recorder.animation()
    n_frames = int(duration * fps) + 1
    assert n_frames == 51
    for name in (".position", ".quaternion"):
        assert [k["time"] for k in tracks[node(visual_model, "link2_0")][name]] == list(range(n_frames))

    data = model.createData()
    link2 = model.getFrameId("link2")
    box = visual_model.geometryObjects[visual_model.getGeometryId("link2_0")]
    for frame in (0, 17, 50):
        t = frame / fps
        q1, q2 = normal_mode(np.array([t]))[0]
        position, rotation = track_pose(tracks[node(visual_model, "link2_0")], frame)
        pin.framesForwardKinematics(model, data, np.array([q1, q2]))
        expected = data.oMf[link2] * box.placement
        np.testing.assert_allclose(position, expected.translation, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(rotation, expected.rotation, rtol=0.0, atol=1e-12)
        analytic = np.array([0.0, 0.0, PIVOT_Z]) + rot_y(q1) @ [0.0, 0.0, -L] + rot_y(q1 + q2) @ [0.0, 0.0, -C2]
        np.testing.assert_allclose(position, analytic, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(rotation, rot_y(q1 + q2), rtol=0.0, atol=1e-12)


def test_frame_count_is_floor_of_duration_times_fps_plus_one() -> None:
    model, _ = pendulum()
    for duration, fps, expected in ((1.0, 30.0, 31), (2.01, 25.0, 51), (0.999, 10.0, 10), (0.0, 30.0, 1)):
        time = np.linspace(0.0, duration, 7) if duration > 0 else np.zeros(1)
        frame_times, frame_q = viewer.frame_configurations(model, time, normal_mode(time), fps)
        assert frame_times.shape == (expected,) and frame_q.shape == (expected, 2)
        np.testing.assert_allclose(frame_times, np.arange(expected) / fps, rtol=0.0, atol=1e-15)


def test_revolute_joints_are_interpolated_linearly_between_samples() -> None:
    model, _ = pendulum()
    time = np.array([0.0, 0.3, 0.7])
    q = np.array([[0.0, 1.0], [0.3, -1.0], [0.5, 0.0]])
    frame_times, frame_q = viewer.frame_configurations(model, time, q, fps=10.0)
    expected = np.column_stack([np.interp(frame_times, time, q[:, 0]), np.interp(frame_times, time, q[:, 1])])
    np.testing.assert_allclose(frame_q, expected, rtol=0.0, atol=1e-14)


def test_free_body_on_a_screw_motion_is_exact_between_samples() -> None:
    """A body with a constant twist moves on a screw, the geodesic of SE(3) that pin.interpolate follows."""
    model = pin.buildModelFromXML(BOX_URDF, pin.JointModelFreeFlyer())
    visual_model = pin.buildGeomFromUrdfString(model, BOX_URDF, pin.GeometryType.VISUAL)
    twist = pin.Motion(np.array([0.4, -0.2, 0.3]), np.array([0.5, -0.3, 1.1]))  # body frame [m/s], [rad/s]
    start = pin.SE3(pin.utils.rpyToMatrix(0.1, -0.2, 0.3), np.array([1.0, 2.0, 0.5]))
    time = np.linspace(0.0, 1.0, 11)  # 10 Hz samples, 30 fps frames: two of three frames fall between samples
    q = np.array([pin.SE3ToXYZQUAT(start * pin.exp6(twist * t)) for t in time])
    recorder = Recorder()
    viewer.replay(model, visual_model, time, q, window=recorder, fps=30.0)
    tracks = recorder.animation()[node(visual_model, "body_0")]
    box = visual_model.geometryObjects[0].placement
    for frame in (1, 2, 16, 29):
        expected = start * pin.exp6(twist * (frame / 30.0)) * box
        position, rotation = track_pose(tracks, frame)
        np.testing.assert_allclose(position, expected.translation, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(rotation, expected.rotation, rtol=0.0, atol=1e-12)


def test_ground_top_is_at_zero_and_below_the_grid() -> None:
    model, visual_model = pendulum()
    recorder = Recorder()
    time = np.linspace(0.0, 1.0, 11)
    viewer.replay(model, visual_model, time, normal_mode(time), window=recorder)
    (ground,) = [c for c in recorder.of_type("set_object") if c["path"] == "/meshcat/ground"]
    (geometry,) = ground["object"]["geometries"]
    (transform,) = [c for c in recorder.of_type("set_transform") if c["path"] == "/meshcat/ground"]
    top = transform["matrix"][14] + geometry["depth"] / 2  # column-major 4x4: [14] is z of the translation
    assert top == pytest.approx(-viewer.GROUND_GAP, abs=1e-15)


def test_bad_trajectories_are_one_line_errors() -> None:
    model, visual_model = pendulum()
    time = np.linspace(0.0, 1.0, 5)
    with pytest.raises(ResultsError) as shape:
        viewer.replay(model, visual_model, time, np.zeros((5, 3)), window=Recorder(), source="run.h5")
    assert str(shape.value) == "run.h5: dataset q shape=(5, 3): must be (n, nq) = (5, 2)"
    with pytest.raises(ResultsError) as order:
        viewer.replay(model, visual_model, time[::-1], np.zeros((5, 2)), window=Recorder(), source="run.h5")
    assert str(order.value) == "run.h5: dataset time: must increase strictly"
    with pytest.raises(CranePinError) as rate:
        viewer.replay(model, visual_model, time, np.zeros((5, 2)), window=Recorder(), fps=0.0, source="run.h5")
    assert str(rate.value) == "run.h5: replay fps=0.0: must be a finite number > 0"
    with pytest.raises(CranePinError) as page:
        viewer.replay_page("<html></html>", model_name="m", t_start=0.0, t_end=1.0)
    assert "not the page of meshcat 0.3.2" in str(page.value)


def test_view_without_a_model_names_the_file() -> None:
    results = Results({"time": np.array([0.0, 1.0]), "q": np.zeros((2, 2))}, source="run.h5")
    with pytest.raises(ResultsError) as error:
        viewer.view(results, html="never.html")
    assert str(error.value) == "run.h5: attribute 'model': missing (the URDF text of the simulated model)"


# ---------------------------------------------------------------------------------------------------------------------
# Servers: 127.0.0.1 only


def listening_sockets(pid: int | None = None) -> list[tuple[str, str, int]]:
    """(table, address hex, port) of every TCP socket in state LISTEN (of process ``pid``; all with None)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd") if pid is not None else []:
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:[") : -1])
    found = []
    for table in ("tcp", "tcp6"):
        with open(f"/proc/net/{table}") as file:
            for line in file.read().splitlines()[1:]:
                fields = line.split()
                address, port = fields[1].split(":")
                if fields[3] == "0A" and (pid is None or fields[9] in inodes):  # 0A = TCP_LISTEN
                    found.append((table, address, int(port, 16)))
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp")
def test_server_listens_on_loopback_only_and_stops() -> None:
    vis = viewer.start_server()
    process = vis.window.server_proc
    try:
        web_port = int(vis.url().rsplit(":", 1)[1].split("/")[0])
        zmq_port = int(vis.window.zmq_url.rsplit(":", 1)[1])
        sockets = listening_sockets(process.pid)
        assert sorted(sockets) == sorted([("tcp", "0100007F", web_port), ("tcp", "0100007F", zmq_port)])
        with pytest.raises(CranePinError) as taken:
            viewer.start_server(web_port)
        assert str(taken.value) == (
            f"meshcat server on 127.0.0.1:{web_port}: did not start: OSError: [Errno 98] Address already in use"
        )
    finally:
        viewer.shutdown(vis)
    assert process.poll() is not None
    assert {web_port, zmq_port}.isdisjoint(port for _, _, port in listening_sockets())


def test_view_serves_the_replay_live_and_serve_forever_cleans_up() -> None:
    results = Results(
        {"time": np.linspace(0.0, 1.0, 11), "q": normal_mode(np.linspace(0.0, 1.0, 11))},
        {"model": PENDULUM_URDF},
        source="run.h5",
    )
    url = viewer.view(results)
    try:
        assert isinstance(url, str) and url.startswith("http://127.0.0.1:") and url.endswith("/static/")
        assert viewer.view(results) == url  # the live server is kept
        with urllib.request.urlopen(url, timeout=10) as page:
            assert page.status == 200
    finally:
        (live,) = viewer._live.values()
        live.window.server_proc.terminate()
        viewer.serve_forever()
    assert viewer._live == {} and live.window.server_proc.poll() is not None


# ---------------------------------------------------------------------------------------------------------------------
# Browser: the page shows the geometry and the motion


def chromium_driver(user_data_dir: Path) -> Any:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for argument in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",  # software WebGL for a trusted local page
        "--disable-background-networking",
        "--no-first-run",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={user_data_dir}",
        "--window-size=800,600",
    ):
        options.add_argument(argument)
    return webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)), options=options)


MESH_COUNT_JS = """
const visuals = viewer.scene_tree.find(["meshcat", arguments[0], "visuals"]);
return Object.values(visuals.children)
  .filter(n => n.children["<object>"] && n.children["<object>"].object.isMesh).length;
"""

SEEK_JS = """
const animator = viewer.animator;
animator.play(); animator.pause(); animator.seek(arguments[1]);
const node = viewer.scene_tree.find(["meshcat", arguments[0], "visuals", arguments[2]]).object;
return [node.position.x, node.position.y, node.position.z];
"""


@pytest.mark.browser
@pytest.mark.skipif(
    not (CHROMIUM.exists() and CHROMEDRIVER.exists()),
    reason="needs Debian's chromium and chromium-driver (/usr/bin/chromium, /usr/bin/chromedriver): "
    "apt-get install -y chromium chromium-driver",
)
def test_replay_page_in_headless_chromium(tmp_path: Path) -> None:
    pytest.importorskip("selenium")
    from PIL import Image
    from selenium.webdriver.support.ui import WebDriverWait

    model, visual_model = pendulum()
    time = np.linspace(0.5, 2.5, 401)  # [s] the clip's time 0 is the first sample, t = 0.5 s
    results = Results({"time": time, "q": normal_mode(time)}, {"model": PENDULUM_URDF}, source="run.h5")
    page = viewer.view(results, html=tmp_path / "replay.html", fps=25.0)
    assert page == tmp_path / "replay.html" and [p.name for p in tmp_path.iterdir()] == ["replay.html"]

    profile = Path(tempfile.mkdtemp(prefix="chromium-"))
    driver = chromium_driver(profile)
    try:
        driver.get(Path(page).resolve().as_uri())
        wait = WebDriverWait(driver, 10.0)
        wait.until(lambda d: d.execute_script("return document.querySelector('#meshcat-pane canvas') !== null"))
        wait.until(lambda d: d.execute_script(MESH_COUNT_JS, viewer.MODEL_NODE) == visual_model.ngeoms)
        assert driver.title == "crane-pin replay: double_pendulum"
        info = driver.find_element("id", "crane-pin-info").text
        assert "double_pendulum" in info and "0.5 s – 2.5 s" in info

        # the page's animation at clip time 1.2 s (t = 1.7 s) puts link 2's box where the normal mode's kinematics does
        wait.until(lambda d: d.execute_script("return viewer.animator.actions.length") == visual_model.ngeoms)
        wait.until(lambda d: d.execute_script("return window.cranePinReplay.ready"))
        shown = np.array(driver.execute_script(SEEK_JS, viewer.MODEL_NODE, 1.2, "link2_0"))
        q1, q2 = normal_mode(np.array([1.7]))[0]
        expected = np.array([0.0, 0.0, PIVOT_Z]) + rot_y(q1) @ [0.0, 0.0, -L] + rot_y(q1 + q2) @ [0.0, 0.0, -C2]
        np.testing.assert_allclose(shown, expected, rtol=0.0, atol=1e-6)  # three.js keeps float32
        wait.until(lambda d: d.find_element("id", "crane-pin-time").text == "1.70")  # t_start + clip time [s]

        screenshot = tmp_path / "replay.png"
        assert driver.save_screenshot(str(screenshot))
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)
    pixels = np.asarray(Image.open(screenshot).convert("RGB"), dtype=np.float64)
    assert pixels.shape[0] > 100 and pixels.shape[1] > 100
    assert pixels.std(axis=(0, 1)).max() > 10.0  # not one colour: sky, ground, pendulum
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 100


# ---------------------------------------------------------------------------------------------------------------------
# Ropes, supports and force arrows follow the motion


def segment_pose(tracks: dict[str, Any], frame: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Start, direction (the node's x axis) and length (x scale) of a segment node at a frame."""
    position, rotation = track_pose(tracks, frame)
    (scale,) = [k["value"] for k in tracks[".scale"] if k["time"] == frame]
    return position, rotation[:, 0], scale[0]


def test_a_rope_is_a_segment_between_its_end_points_in_every_frame() -> None:
    """A rope from the pivot to the tip of link 2 of the swinging pendulum: start, direction, length analytic."""
    model, visual_model = pendulum()
    tip = 0.7  # [m] below joint j2 on link 2
    extras = viewer.SceneExtras(
        segments=(("tether", "rope", viewer.PointRef(0, np.array([0.0, 0.0, PIVOT_Z])),
                   viewer.PointRef(2, np.array([0.0, 0.0, -tip]))),),
    )
    time = np.linspace(0.0, 2.0, 401)
    recorder = Recorder()
    viewer.replay(model, visual_model, time, normal_mode(time), window=recorder, fps=25.0, extras=extras)
    tracks = recorder.animation()[f"/meshcat/{viewer.EXTRAS_NODE}/ropes/tether"]
    for frame in (0, 13, 50):
        q1, q2 = normal_mode(np.array([frame / 25.0]))[0]
        end = np.array([0.0, 0.0, PIVOT_Z]) + rot_y(q1) @ [0.0, 0.0, -L] + rot_y(q1 + q2) @ [0.0, 0.0, -tip]
        start, direction, length = segment_pose(tracks, frame)
        np.testing.assert_allclose(start, [0.0, 0.0, PIVOT_Z], rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(length, np.linalg.norm(end - start), rtol=1e-12)
        np.testing.assert_allclose(direction, (end - start) / length, rtol=0.0, atol=1e-12)


def test_force_arrows_are_scaled_to_the_weight_share_and_interpolated_in_time() -> None:
    model, visual_model = pendulum()
    time = np.array([0.0, 1.0, 2.0])
    force = np.array([[0.0, 0.0, 100.0], [0.0, 50.0, 300.0], [0.0, 0.0, 200.0]])  # [N]
    share = 200.0  # [N]
    extras = viewer.SceneExtras(
        markers=(("pad", viewer.PointRef(0, np.array([1.0, 0.0, 0.0]))),),
        forces=(("pad", viewer.PointRef(0, np.array([1.0, 0.0, 0.0])), force),),
        weight=share,
    )
    recorder = Recorder()
    viewer.replay(model, visual_model, time, np.zeros((3, 2)), window=recorder, fps=4.0, extras=extras)
    animation = recorder.animation()
    shaft = animation[f"/meshcat/{viewer.EXTRAS_NODE}/forces/pad/shaft"]
    head = animation[f"/meshcat/{viewer.EXTRAS_NODE}/forces/pad/head"]
    for frame, t in ((0, 0.0), (2, 0.5), (4, 1.0)):
        f = np.array([np.interp(t, time, force[:, k]) for k in range(3)])
        arrow = np.linalg.norm(f) / share * viewer.FORCE_ARROW_PER_SHARE  # [m] shaft + head
        start, direction, length = segment_pose(shaft, frame)
        np.testing.assert_allclose(start, [1.0, 0.0, 0.0], rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(direction, f / np.linalg.norm(f), rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(length, arrow - viewer.FORCE_HEAD, rtol=1e-12)
        position, rotation = track_pose(head, frame)  # the cone runs along its y axis, centred
        np.testing.assert_allclose(position + rotation[:, 1] * viewer.FORCE_HEAD / 2, [1.0, 0.0, 0.0] + arrow * f /
                                   np.linalg.norm(f), rtol=0.0, atol=1e-12)
    marker = animation[f"/meshcat/{viewer.EXTRAS_NODE}/supports/pad"]
    np.testing.assert_allclose(track_pose(marker, 3)[0], [1.0, 0.0, 0.0], rtol=0.0, atol=1e-15)


def test_rope_and_slings_drawn_have_the_simulated_lengths() -> None:
    """mobile-crane-slings at its start state: each drawn line is as long as the simulator's rope length."""
    from crane_pin.rigging import attach_load
    from crane_pin.scenario import load_scenario
    from crane_pin.simulate import build_system

    system = build_system(load_scenario("mobile-crane-slings"))
    x0 = system.initial_state()
    samples = system.sample_batch(np.array([0.0, 0.5]), np.stack([x0, x0]))
    results = Results({"time": [0.0, 0.5], **samples},
                      {"model": system.crane.urdf_text, "scenario": system.scenario.text}, source="run.h5")
    crane, load = attach_load(viewer.load_model_text(system.crane.urdf_text), system.scenario)
    extras = viewer.scene_extras(crane, load, results)
    assert [(name, kind) for name, kind, _, _ in extras.segments] == [
        ("hoist", "rope"), *((f"hoist_sling{k}", "sling") for k in range(1, 5))
    ]
    assert len(extras.markers) == len(extras.forces) == 10  # 6 tires, 4 outriggers
    recorder = Recorder()
    viewer.replay(crane.pin_model, crane.visual_model, results["time"], results["q"], window=recorder, fps=2.0,
                  extras=extras)
    animation = recorder.animation()
    for name, kind, _, _ in extras.segments:
        _, _, length = segment_pose(animation[f"/meshcat/{viewer.EXTRAS_NODE}/{kind}s/{name}"], 1)
        np.testing.assert_allclose(length, results[f"ropes/{name}/length"][1], rtol=1e-12)


def test_plot_series_defaults_and_columns() -> None:
    time = np.linspace(0.0, 1.0, 11)
    results = Results(
        {"time": time, "q": np.zeros((11, 2)), "points/seat/acceleration": np.column_stack([time, 2 * time, 3 * time]),
         "drives/j1/load": np.sin(time), "drives/j2/load": -5.0 * np.cos(time)},
        {"model": PENDULUM_URDF},
        {"points/seat/acceleration": {"units": ["m/s^2"] * 3}, "drives/j2/load": {"units": "N m"}},
        source="run.h5",
    )
    chosen = viewer.plot_series(results)
    assert [(s.label, s.columns, s.unit) for s in chosen] == [
        ("points/seat/acceleration", ("x", "y", "z"), "m/s^2"), ("drives/j2/load", ("",), "N m")
    ]  # |-5 cos| peaks at 5 > sin
    (z,) = viewer.plot_series(results, ["points/seat/acceleration:z"])
    np.testing.assert_array_equal(z.values[:, 0], 3 * time)
    with pytest.raises(CranePinError) as column:
        viewer.plot_series(results, ["points/seat/acceleration:5"])
    assert str(column.value) == (
        "run.h5: view --plot 'points/seat/acceleration:5' column='5': must be 0..2 or x, y, z"
    )
    with pytest.raises(ResultsError, match="dataset 'drives/j3/load': not in the results"):
        viewer.plot_series(results, ["drives/j3/load"])


def test_long_series_keep_their_peaks() -> None:
    """The embedded envelope keeps every bucket's min and max: a 1 kHz vibration's amplitude survives."""
    time = np.linspace(0.0, 20.0, 20_001)
    signal = 0.3 * np.sin(2 * np.pi * 37.0 * time) * (time > 10.0)
    reduced_time, reduced = page._envelope(time, signal[:, None], viewer.MAX_PLOT_BUCKETS)
    assert len(reduced_time) == 2 * viewer.MAX_PLOT_BUCKETS
    assert reduced.max() == signal.max() and reduced.min() == signal.min()
    assert np.all(np.abs(reduced[reduced_time < 10.0]) == 0.0)


def test_live_page_carries_the_panel() -> None:
    time = np.linspace(0.0, 1.0, 11)
    results = Results({"time": time, "q": normal_mode(time), "drives/j1/load": np.cos(time)},
                      {"model": PENDULUM_URDF}, source="run.h5")
    url = viewer.view(results, fps=20.0)
    try:
        with urllib.request.urlopen(url, timeout=10) as page:
            text = page.read().decode("utf-8")
    finally:
        (live,) = viewer._live.values()
        live.window.server_proc.terminate()
        viewer.serve_forever()
    assert "<title>crane-pin replay: double_pendulum</title>" in text
    start = text.index('<script id="crane-pin-replay" type="application/json">') + len(
        '<script id="crane-pin-replay" type="application/json">')
    data = json.loads(text[start : text.index("</script>", start)])
    assert data["n_frames"] == 21 and data["fps"] == 20.0 and data["series"][0]["label"] == "drives/j1/load"


# ---------------------------------------------------------------------------------------------------------------------
# Browser: the forest crane's replay page (plays on open, #t=...&paused, plot cursor, seeking)

REPLAY_FPS = 30.0
REPLAY_DURATION = 10.0  # [s] simulated: the lift (1..4 s) and most of the slew (4..10 s)


def needs_chromium(test: Any) -> Any:
    """The ``browser`` marker, and a skip without Debian's chromium and chromium-driver."""
    skip = pytest.mark.skipif(
        not (CHROMIUM.exists() and CHROMEDRIVER.exists()),
        reason="needs Debian's chromium and chromium-driver: apt-get install -y chromium chromium-driver",
    )
    return pytest.mark.browser(skip(test))


@pytest.fixture(scope="module")
def forest_page(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """forest-crane-nofriction, 0..10 s at 50 Hz output, simulated once, as a replay page."""
    from crane_pin.scenario import load_scenario
    from crane_pin.simulate import simulate

    scenario = load_scenario("forest-crane-nofriction", [f"duration={REPLAY_DURATION}", "output_rate=50"])
    results = simulate(scenario, progress=False)
    path = tmp_path_factory.mktemp("forest") / "replay.html"
    viewer.view(results, html=path, fps=REPLAY_FPS)
    return path


@pytest.fixture(scope="module")
def browser() -> Any:
    pytest.importorskip("selenium")
    if not (CHROMIUM.exists() and CHROMEDRIVER.exists()):
        pytest.skip("needs /usr/bin/chromium and /usr/bin/chromedriver")
    profile = Path(tempfile.mkdtemp(prefix="chromium-"))
    driver = chromium_driver(profile)
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def open_replay(driver: Any, page: Path, fragment: str = "") -> None:
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get("about:blank")  # a new fragment alone would not reload the page
    driver.get(page.resolve().as_uri() + fragment)
    WebDriverWait(driver, 30.0).until(lambda d: d.execute_script("return !!(window.cranePinReplay || {}).ready"))


def shown_time(driver: Any) -> float:
    return float(driver.find_element("id", "crane-pin-time").text)


CURSOR_JS = """
const cursor = document.getElementById("crane-pin-cursor").getBoundingClientRect();
const canvas = document.getElementById("crane-pin-canvas").getBoundingClientRect();
const box = cranePinReplay.plotBox();
return [cursor.left + cursor.width / 2, canvas.left + box.left, canvas.left + box.right, canvas.top, canvas.height];
"""


@needs_chromium
def test_page_opens_paused_at_the_url_time_with_the_cursor_there(
    forest_page: Path, browser: Any, tmp_path: Path
) -> None:
    from PIL import Image
    from selenium.webdriver.support.ui import WebDriverWait

    shots = {}
    for t in (1.5, 9.0):
        open_replay(browser, forest_page, f"#t={t:g}&paused")
        WebDriverWait(browser, 10.0).until(lambda d, t=t: d.find_element("id", "crane-pin-time").text == f"{t:.2f}")
        assert browser.execute_script("return viewer.animator.playing") is False
        assert browser.execute_script("return cranePinReplay.simTime()") == pytest.approx(t, abs=1e-9)
        # the cursor sits where the time axis puts the shown time: t_start + (x - left) / (right - left) duration
        x, left, right, _, _ = browser.execute_script(CURSOR_JS)
        at = 0.0 + (x - left) / (right - left) * REPLAY_DURATION
        assert at == pytest.approx(shown_time(browser), abs=REPLAY_DURATION / (right - left))  # one pixel
        WebDriverWait(browser, 10.0).until(lambda d: d.execute_script("return viewer.needs_render === false"))
        browser.execute_script("return new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        shot = tmp_path / f"t{t:g}.png"
        assert browser.save_screenshot(str(shot))
        shots[t] = np.asarray(Image.open(shot).convert("RGB"), dtype=np.float64)
    scene = slice(int(0.45 * shots[1.5].shape[1]), None)  # the 3-D scene (right of the panel)
    for pixels in shots.values():
        assert pixels.std(axis=(0, 1)).max() > 10.0  # not blank: panel, plots, sky, ground, crane
        assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 100
        assert pixels[:, scene].std(axis=(0, 1)).max() > 10.0  # the scene itself is drawn
    changed = np.abs(shots[1.5][:, scene] - shots[9.0][:, scene]).max(axis=2) > 30.0
    assert changed.mean() > 0.005  # the crane has slewed about 70 degrees between 1.5 s and 9 s


def page_commands(page: Path) -> list[dict[str, Any]]:
    """The scene commands of a meshcat 0.3.2 static page, decoded: each is a data-URL fetch of msgpack bytes."""
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)', page.read_text("utf-8"))
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in blobs]


LATE_STILL_POSE_JS = """
const [late, paths] = arguments;
for (const [path, matrix] of late) {
  viewer.handle_command({type: "set_transform", path: path, matrix: matrix});  // as a fetch callback would
}
const pose = () => paths.map(p => {
  const node = viewer.scene_tree.find(p.split("/").filter(s => s.length > 0)).object;
  return [node.position.toArray(), node.quaternion.toArray(), node.scale.toArray()];
});
return new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(pose()))));
"""


@needs_chromium
def test_paused_page_holds_the_clip_pose_when_still_poses_land_late(forest_page: Path, browser: Any) -> None:
    """Paused at t, every animated node holds the clip's key of frame t fps, also after a late still pose.

    meshcat's page applies each scene command in its own fetch callback, set_animation first; under load the
    still pose of frame 0 (set_transform of the animated nodes) lands after the page has sought. Here the page's own
    still-pose commands are handed to the viewer once more after ``ready``: position, quaternion and scale of each
    node must then equal the page's keyframe values, as three.js stores them (float32), exactly: t is on a frame
    (t fps an integer, t exact in float32), so the interpolants return the key itself.
    """
    from selenium.webdriver.support.ui import WebDriverWait

    commands = page_commands(forest_page)
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    tracks = {a["path"]: (a["clip"]["fps"], {t["name"]: t["keys"] for t in a["clip"]["tracks"]})
              for a in animation["animations"]}
    still = [(c["path"], c["matrix"]) for c in commands if c["type"] == "set_transform" and c["path"] in tracks]
    assert {path for path, _ in still} == set(tracks)  # every animated node has a still pose
    still_scale = {path: np.linalg.norm(np.reshape(matrix, (4, 4))[:3, :3], axis=1) for path, matrix in still}
    paths = sorted(tracks)
    for t in (1.5, 6.5, 9.0):
        open_replay(browser, forest_page, f"#t={t:g}&paused")
        WebDriverWait(browser, 10.0).until(lambda d, t=t: d.find_element("id", "crane-pin-time").text == f"{t:.2f}")
        assert browser.execute_script("return viewer.animator.playing") is False
        shown = browser.execute_script(LATE_STILL_POSE_JS, still, paths)
        moved = 0.0
        for path, (position, quaternion, scale) in zip(paths, shown, strict=True):
            fps, keys = tracks[path]
            frame = round(t * fps)
            assert frame == t * fps
            key = {name: next(k["value"] for k in track if k["time"] == frame) for name, track in keys.items()}
            np.testing.assert_array_equal(position, np.float32(key[".position"]), err_msg=f"{path} at {t} s")
            np.testing.assert_array_equal(quaternion, np.float32(key[".quaternion"]), err_msg=f"{path} at {t} s")
            if ".scale" in key:
                np.testing.assert_array_equal(scale, np.float32(key[".scale"]), err_msg=f"{path} at {t} s")
            else:  # the mesh scale of the still pose, which the clip leaves alone
                np.testing.assert_allclose(scale, still_scale[path], rtol=1e-12, err_msg=f"{path} at {t} s")
            matrix = dict(still)[path]
            moved = max(moved, float(np.linalg.norm(np.array(position) - np.array(matrix[12:15]))))
        assert moved > 0.1  # [m] the still pose is elsewhere (0.24 m at 1.5 s): the late commands moved nodes


@needs_chromium
def test_frames_match_duration_times_fps(forest_page: Path, browser: Any) -> None:
    open_replay(browser, forest_page, "#t=0&paused")
    counts, durations = browser.execute_script(
        "const a = viewer.animator.actions;"
        "return [a.map(x => x._clip.tracks[0].times.length), a.map(x => x._clip.duration)];"
    )
    expected = math.floor(REPLAY_DURATION * REPLAY_FPS) + 1
    assert expected == 301 and set(counts) == {expected}
    assert len(counts) == browser.execute_script("return JSON.parse("
                                                 "document.getElementById('crane-pin-replay').textContent).n_tracks")
    np.testing.assert_allclose(durations, REPLAY_DURATION, rtol=0.0, atol=1e-6)  # (301 - 1) / 30 fps


@needs_chromium
def test_page_plays_on_open_and_the_plot_seeks(forest_page: Path, browser: Any) -> None:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.support.ui import WebDriverWait

    open_replay(browser, forest_page)
    # meshcat's time scale (its Animations control) at 0.1: the 10 s clip lasts 100 s, so the key lands while it
    # plays also on a loaded machine, where a software-rendered frame takes 0.4 s and send_keys 6 s
    browser.execute_script("viewer.animator.mixer.timeScale = 0.1")
    WebDriverWait(browser, 10.0).until(lambda d: d.execute_script("return cranePinReplay.simTime()") > 0.3)
    assert browser.execute_script("return viewer.animator.playing") is True
    browser.find_element("tag name", "body").send_keys(" ")  # pause
    WebDriverWait(browser, 5.0).until(lambda d: d.execute_script("return viewer.animator.playing") is False)

    canvas = browser.find_element("id", "crane-pin-canvas")
    _, left, right, top, height = browser.execute_script(CURSOR_JS)
    pixel = REPLAY_DURATION / (right - left)

    def offset(t: float) -> tuple[int, int]:  # selenium offsets are from the element's centre
        rect = canvas.rect
        return round(left + t / REPLAY_DURATION * (right - left) - rect["x"] - rect["width"] / 2), 0

    ActionChains(browser).move_to_element_with_offset(canvas, *offset(5.0)).click().perform()
    assert browser.execute_script("return cranePinReplay.simTime()") == pytest.approx(5.0, abs=pixel)
    assert browser.execute_script("return viewer.animator.playing") is False  # a click on a paused replay seeks
    (dx, _), (dx7, _) = offset(5.0), offset(7.0)
    ActionChains(browser).move_to_element_with_offset(canvas, dx, 0).click_and_hold().move_by_offset(
        dx7 - dx, 0
    ).release().perform()
    assert browser.execute_script("return cranePinReplay.simTime()") == pytest.approx(7.0, abs=pixel)
    WebDriverWait(browser, 5.0).until(lambda d: abs(shown_time(d) - 7.0) <= pixel + 0.005)


@needs_chromium
def test_a_finished_replay_stays_at_its_last_frame(forest_page: Path, browser: Any) -> None:
    """Played to its end, the replay stops at t_end with the last key shown (meshcat alone rewinds to frame 0)."""
    from selenium.webdriver.support.ui import WebDriverWait

    open_replay(browser, forest_page, "#t=9.7")
    WebDriverWait(browser, 20.0).until(lambda d: d.execute_script("return viewer.animator.playing") is False)
    assert browser.execute_script("return cranePinReplay.simTime()") == pytest.approx(REPLAY_DURATION, abs=1e-6)
    end = f"{REPLAY_DURATION:.2f}"
    WebDriverWait(browser, 10.0).until(lambda d: d.find_element("id", "crane-pin-time").text == end)
    (animation,) = [c for c in page_commands(forest_page) if c["type"] == "set_animation"]
    last = {a["path"]: a["clip"]["tracks"] for a in animation["animations"]}
    path = f"/meshcat/{viewer.MODEL_NODE}/visuals/boom_0"
    (position,) = [t["keys"][-1]["value"] for t in last[path] if t["name"] == ".position"]
    shown = browser.execute_script(
        "return viewer.scene_tree.find(arguments[0].split('/').filter(s => s)).object.position.toArray()", path)
    np.testing.assert_array_equal(shown, np.float32(position))  # the key of frame 300 (t = 10 s), not of frame 0


@needs_chromium
def test_live_viewer_page_plays_and_opens_at_the_url_time(browser: Any) -> None:
    from selenium.webdriver.support.ui import WebDriverWait

    time = np.linspace(0.0, 2.0, 41)
    results = Results({"time": time, "q": normal_mode(time), "drives/j1/load": np.cos(time)},
                      {"model": PENDULUM_URDF}, source="run.h5")
    url = viewer.view(results, fps=25.0)
    try:
        browser.get("about:blank")
        browser.get(url + "#t=1.2&paused")
        WebDriverWait(browser, 30.0).until(lambda d: d.execute_script("return !!(window.cranePinReplay || {}).ready"))
        WebDriverWait(browser, 10.0).until(lambda d: d.find_element("id", "crane-pin-time").text == "1.20")
        assert browser.execute_script("return viewer.animator.playing") is False
        assert browser.title == "crane-pin replay: double_pendulum"
        browser.get("about:blank")
        browser.get(url)  # no fragment: it plays
        WebDriverWait(browser, 30.0).until(lambda d: d.execute_script("return !!(window.cranePinReplay || {}).ready"))
        WebDriverWait(browser, 10.0).until(lambda d: d.execute_script("return cranePinReplay.simTime()") > 0.2)
    finally:
        (live,) = viewer._live.values()
        live.window.server_proc.terminate()
        viewer.serve_forever()
