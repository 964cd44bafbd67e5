"""Figures of a Results: which files, their pixel size, the ISO 2631-1 numbers and the units they show."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import STANDARD_GRAVITY, CaseWriter
from matplotlib import image
from matplotlib.patches import Rectangle
from test_contact import PLATFORM, _scenario

from crane_pin.comfort import seat_comfort, weighting_gain
from crane_pin.errors import ResultsError
from crane_pin.plots import (
    DPI,
    EVENT_GID,
    FIGURE_NAMES,
    figure_size,
    figures,
    lifted_off,
    peak_sway,
    plot,
    seat_title,
    support_events,
)
from crane_pin.results import Results
from crane_pin.simulate import simulate

FS = 200.0  # [Hz]
DURATION = 20.0  # [s]
URDF = """<robot name="crane">
  <link name="jib"/><link name="telescope"/><link name="rotator"/><link name="trunk"/>
  <joint name="j4" type="prismatic"><parent link="jib"/><child link="telescope"/></joint>
  <joint name="j7" type="revolute"><parent link="rotator"/><child link="trunk"/></joint>
</robot>"""


def _full() -> Results:
    """Analytic signals for every figure: a sine seat acceleration, a harmonic trunk CoG, ramps elsewhere."""
    t = np.arange(int(DURATION * FS)) / FS
    zeros = np.zeros_like(t)
    omega = 2.0 * np.pi * 0.5  # [rad/s]
    z = 2.0 + 0.1 * np.sin(omega * t)
    return Results(
        {
            "time": t,
            "points/seat/acceleration": np.column_stack(
                [
                    0.3 * np.sin(2 * np.pi * 2.0 * t),
                    0.2 * np.sin(2 * np.pi * 1.0 * t),
                    0.5 * np.sin(2 * np.pi * 5.0 * t),
                ]
            ),
            "bodies/trunk/com_position": np.column_stack([zeros, zeros, z]),
            "bodies/trunk/com_velocity": np.column_stack([zeros, zeros, 0.1 * omega * np.cos(omega * t)]),
            "bodies/trunk/com_acceleration": np.column_stack([zeros, zeros, -(omega**2) * (z - 2.0)]),
            "drives/j4/load": 2e4 - 500.0 * t,
            "drives/j7/load": 30.0 * np.sin(t),
            "joints/j4/normal_force": 5e3 + t,
            "joints/j4/friction": 200.0 * np.tanh(t - 10.0),
            "joints/j7/normal_force": 2e3 + t,
            "joints/j7/friction": 5.0 * np.tanh(t - 5.0),
            "supports/s1/force": np.column_stack([zeros, zeros, 3e4 + t]),
            "supports/s2/force": np.column_stack([zeros, zeros, 3.2e4 - t]),
            "ropes/hoist/tension": 1.5e4 + t,
            "loops/lift/force": np.column_stack([t, t, t, t, t]),
            "loops/lift/residual": 1e-12 * (1.0 + t),
            "ropes/hoist/sway": 0.05 * np.column_stack([np.sin(omega * t), zeros]),
            "energy/load_kinetic": 100.0 * np.cos(omega * t) ** 2,
            "energy/kinetic": 0.5 * t,
            "energy/potential": -t,
            "control/commands/j4": np.floor(t) * 0.01,  # a controller's held rate command [m/s]
            "control/sensors/ropes/hoist/sway": 0.05 * np.column_stack([np.sin(np.floor(t) * omega), zeros]),
        },
        {"model": URDF},
        {"control/sensors/ropes/hoist/sway": {"units": "rad"}},  # (a run's control/ datasets carry their units)
    )


ROWS = {
    "seat_acceleration.png": 3,
    "trunk_cog.png": 2,
    "drive_loads.png": 2,
    "joint_friction.png": 2,
    "supports.png": 1,
    "ropes.png": 1,
    "loops.png": 1,
    "energy.png": 1,
    "loads.png": 2,
    "control.png": 2,
}


def test_every_figure_is_a_png_of_the_stated_size(tmp_path: Path) -> None:
    paths = plot(_full(), tmp_path / "figures")
    assert [p.name for p in paths] == list(FIGURE_NAMES)
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == sorted(FIGURE_NAMES)  # no temporary files
    for path in paths:
        pixels = image.imread(path)  # fails unless the file is a valid PNG
        width, height = figure_size(ROWS[path.name])
        assert pixels.shape == (round(height * DPI), round(width * DPI), 4), path.name


def test_seat_title_shows_the_iso_2631_values() -> None:
    results = _full()
    title = seat_title(results)
    numbers = dict(re.findall(r"(a_w[xyz]|a_v) = ([0-9.eE+-]+)", title))
    values = seat_comfort(results["points/seat/acceleration"], FS)
    assert set(numbers) == {"a_wx", "a_wy", "a_wz", "a_v"}
    for key, text in numbers.items():
        assert float(text) == float(f"{values[key]:.3g}")
    # and those are the analytic values A/sqrt(2) |W(f)| of the sines, to the 3 digits shown (20 s record: the
    # filters' start transient costs < 1 %)
    assert float(numbers["a_wz"]) == pytest.approx(0.5 / math.sqrt(2.0) * float(weighting_gain(5.0, "k")), rel=0.01)
    assert float(numbers["a_wx"]) == pytest.approx(0.3 / math.sqrt(2.0) * float(weighting_gain(2.0, "d")), rel=0.01)


def test_seat_title_prefers_stored_values() -> None:
    full = _full()
    stored = {"a_wx": 0.0123, "a_wy": 0.0456, "a_wz": 0.789, "a_v": 0.8}
    results = Results({n: full[n] for n in full.names()}, {"seat_comfort": stored})
    assert seat_title(results) == (
        "Seat acceleration, ISO 2631-1 weighted r.m.s.: a_wx = 0.0123, a_wy = 0.0456, a_wz = 0.789, a_v = 0.8 m/s$^2$"
    )


def test_missing_datasets_skip_their_figures(tmp_path: Path) -> None:
    t = np.linspace(0.0, 1.0, 11)
    only_drive = Results({"time": t, "drives/j4/load": t, "bodies/trunk/com_position": np.zeros((11, 3))})
    assert [p.name for p in plot(only_drive, tmp_path)] == ["drive_loads.png"]  # trunk_cog needs com_velocity too
    assert plot(Results({"time": t}), tmp_path / "none") == []
    with pytest.raises(ResultsError) as error:
        seat_title(only_drive)
    assert str(error.value) == (
        "<results>: dataset 'points/seat/acceleration': needs at least two samples for ISO 2631-1 values"
    )


def test_units_follow_the_joint_type_of_the_urdf() -> None:
    drawn = figures(_full())
    drive_axes = drawn["drive_loads.png"].axes
    assert [ax.get_ylabel() for ax in drive_axes] == ["j4 load [N]", "j7 load [N m]"]  # f_dr4, t_dr7 of seed 001
    friction_labels = [ax.get_ylabel() for ax in drawn["joint_friction.png"].axes]
    assert friction_labels == ["j4 normal force [N]", "j4 friction [N]", "j7 normal force [N]", "j7 friction [N m]"]
    for fig in drawn.values():
        for ax in fig.axes:
            assert re.search(r"\[.+\]$", ax.get_ylabel()), ax.get_ylabel()  # a unit on every y axis


def test_comparison_draws_every_run_with_its_label() -> None:
    first = _full()
    second = Results({n: first[n] * (1.0 if n == "time" else 2.0) for n in first.names()}, {"model": URDF})
    drawn = figures(first, compare=[second], labels=["set1", "set2"])
    seat_axes = drawn["seat_acceleration.png"].axes
    legend_z = seat_axes[2].get_legend()
    assert legend_z is not None
    legend = [text.get_text() for text in legend_z.get_texts()]
    a_wz = [seat_comfort(r["points/seat/acceleration"], FS)["a_wz"] for r in (first, second)]
    assert legend == [f"set1: a_wz = {a_wz[0]:.3g} m/s$^2$", f"set2: a_wz = {a_wz[1]:.3g} m/s$^2$"]
    assert a_wz[1] == pytest.approx(2.0 * a_wz[0], rel=1e-12)  # the weighting is linear
    lines = drawn["drive_loads.png"].axes[0].get_lines()
    assert [line.get_label() for line in lines] == ["set1", "set2"]
    assert np.array_equal(lines[1].get_ydata(), 2.0 * np.asarray(lines[0].get_ydata()))
    support_axes = drawn["supports.png"].axes[0]
    supports = [line.get_label() for line in support_axes.get_lines()]
    assert supports == ["s1", "_s1 (set2)", "s2", "_s2 (set2)", "set1", "set2"]  # colour: support; style: run
    legend_s = support_axes.get_legend()
    assert legend_s is not None and [text.get_text() for text in legend_s.get_texts()] == ["s1", "s2", "set1", "set2"]
    s2_set1, s2_set2 = support_axes.get_lines()[2:4]
    assert np.array_equal(s2_set2.get_ydata(), 2.0 * np.asarray(s2_set1.get_ydata()))
    assert (s2_set1.get_color(), s2_set1.get_linestyle()) == ("C1", "-")
    assert (s2_set2.get_color(), s2_set2.get_linestyle()) == ("C1", "--")
    with pytest.raises(ResultsError) as error:
        figures(first, compare=[second], labels=["only one"])
    assert str(error.value) == "<results>: plot labels=['only one']: need 2 (the results and each compare)"


# A conical pendulum (seed 000's load swinging round the vertical): rope length L, constant angle ALPHA to the
# vertical, angular rate omega^2 = g / (L cos ALPHA); the load's speed is omega L sin ALPHA.
G, L, MASS, ALPHA = 9.81, 10.0, 1500.0, math.radians(5.0)  # [m/s^2], [m], [kg], [rad]
OMEGA = math.sqrt(G / (L * math.cos(ALPHA)))  # [rad/s]
KINETIC = 0.5 * MASS * (OMEGA * L * math.sin(ALPHA)) ** 2  # [J] = 0.5 m g L sin^2(alpha) / cos(alpha)


def _conical(scale: float = 1.0) -> Results:
    """Rope sway angles of the conical pendulum: theta_xz = atan(tan a cos wt), theta_yz = atan(tan a sin wt)."""
    t = np.linspace(0.0, 2.0 * math.pi / OMEGA, 101)
    tangent = math.tan(ALPHA)
    sway = np.column_stack([np.arctan(tangent * np.cos(OMEGA * t)), np.arctan(tangent * np.sin(OMEGA * t))])
    return Results({"time": t, "ropes/hoist/sway": sway, "energy/load_kinetic": scale * np.full_like(t, KINETIC)})


def test_loads_figure_shows_the_sway_in_degrees_and_the_peaks() -> None:
    results = _conical()
    assert peak_sway(results["ropes/hoist/sway"]) == pytest.approx(5.0, rel=1e-12)  # constant angle to the vertical
    sway_ax, kinetic_ax = figures(results)["loads.png"].axes
    assert sway_ax.get_title() == "hoist: angle to the vertical, peak 5 deg"
    assert sway_ax.get_ylabel() == "hoist sway [deg]"
    x_z, y_z = sway_ax.get_lines()
    assert [x_z.get_label(), y_z.get_label()] == ["x-z plane", "y-z plane"]
    assert float(np.max(x_z.get_ydata())) == pytest.approx(5.0, rel=1e-12)  # wt = 0: the swing in the x-z plane
    assert float(np.max(np.abs(y_z.get_ydata()))) == pytest.approx(5.0, rel=1e-3)  # wt = pi/2 to 1 sample
    assert KINETIC == pytest.approx(0.5 * MASS * G * L * math.sin(ALPHA) ** 2 / math.cos(ALPHA), rel=1e-12)
    assert kinetic_ax.get_title() == f"load kinetic energy, peak {KINETIC:.3g} J"
    assert kinetic_ax.get_ylabel() == "load $E_{kin}$ [J]"
    assert kinetic_ax.get_xlabel() == "t [s]"
    compared = figures(results, compare=[_conical(4.0)], labels=["m", "4 m"])["loads.png"].axes[1]
    assert compared.get_title() == f"load kinetic energy, peak: m {KINETIC:.3g} J, 4 m {4.0 * KINETIC:.3g} J"


def test_loads_figure_is_skipped_without_sway_and_kinetic_energy(tmp_path: Path) -> None:
    t = _conical().time
    tension_only = Results({"time": t, "ropes/hoist/tension": np.full_like(t, MASS * G)})
    assert [p.name for p in plot(tension_only, tmp_path / "tension")] == ["ropes.png"]
    kinetic_only = Results({"time": t, "energy/load_kinetic": np.full_like(t, KINETIC)})
    paths = plot(kinetic_only, tmp_path / "kinetic")
    assert [p.name for p in paths] == ["energy.png", "loads.png"]
    width, height = figure_size(1)  # one row: the kinetic energy alone
    assert image.imread(paths[1]).shape == (round(height * DPI), round(width * DPI), 4)


def test_loop_residuals_are_drawn_on_a_log_scale() -> None:
    results = _full()
    force_ax, moment_ax, residual_ax = figures(results)["loops.png"].axes
    assert [force_ax.get_ylabel(), moment_ax.get_ylabel()] == ["lift |force| [N]", "lift |moment| [N m]"]
    assert residual_ax.get_ylabel() == "lift residual [m]"
    assert residual_ax.get_yscale() == "log"
    assert np.array_equal(residual_ax.get_lines()[0].get_ydata(), results["loops/lift/residual"])
    # the moment norm of the 5-component reaction [f, m] is |(m_x, m_y)| = sqrt(2) t
    assert np.allclose(moment_ax.get_lines()[0].get_ydata(), math.sqrt(2.0) * results.time, rtol=1e-15, atol=0.0)
    assert residual_ax.get_ylim()[0] == pytest.approx(1e-12, rel=1e-12)  # the smallest value: within 6 decades
    t = np.linspace(0.0, 1.0, 11)
    closed = Results({"time": t, "loops/lift/residual": np.zeros_like(t)})  # exactly closed: nothing to log
    (only_residual,) = figures(closed)["loops.png"].axes
    assert only_residual.get_yscale() == "linear"
    # round-off noise far below the peak is clipped: the axis spans LOG_DECADES = 6 decades below 1e-14 m; a
    # spherical cut joint transmits no moment, so no moment column
    noise = np.where(np.arange(11) % 2 == 0, 1e-14, 1e-31)
    spherical = np.column_stack([np.full_like(t, 1e5), np.zeros((11, 5))])
    noisy = Results({"time": t, "loops/eye/residual": noise, "loops/eye/force": spherical})
    force_ax, noisy_ax = figures(noisy)["loops.png"].axes
    assert force_ax.get_ylabel() == "eye |force| [N]"
    assert noisy_ax.get_ylim()[0] == pytest.approx(1e-20, rel=1e-12)


def test_supports_figure_shows_every_support_and_names_the_lifted_ones() -> None:
    t = np.linspace(0.0, 1.0, 11)
    names = ["t1", "t2", "t3", "t4", "t5", "t6", "o1", "o2", "o3", "o4"]
    weight = 2.5e4  # [N] per support at rest
    data = {"time": t}
    for k, name in enumerate(names):
        f_z = np.full_like(t, weight)
        if name == "o3":  # unilateral outrigger unloading at 5e4 N/s: F_z = 0 from t = 0.5 s on
            f_z = np.maximum(weight - 5e4 * t, 0.0)
        data[f"supports/{name}/force"] = np.column_stack([np.zeros_like(t), np.full_like(t, float(k)), f_z])
    results = Results(data)
    assert lifted_off(results) == [("o3", 0.5)]
    fig = figures(results)["supports.png"]
    (ax,) = fig.axes
    assert [line.get_label() for line in ax.get_lines()] == sorted(names)  # outriggers o*, then tires t*
    assert np.array_equal(ax.get_lines()[2].get_ydata(), data["supports/o3/force"][:, 2])
    legend = ax.get_legend()
    assert legend is not None and len(legend.get_texts()) == 10
    assert fig.get_suptitle() == "Support forces, vertical; lifted off (F_z = 0): o3 from t = 0.5 s"
    assert ax.get_ylabel() == "$F_z$ [N]"
    assert figures(_full())["supports.png"].get_suptitle() == "Support forces, vertical"


def test_supports_figure_marks_the_contact_events_and_shows_the_stability(write_case: CaseWriter) -> None:
    """The platform of test_contact with its 600 kg slider moved out at 2 m/s: the rear pads lift off when the CoG
    crosses the front edge, at t* = (1000 + 600) 1.0 / 600 / 2 s (hand statics, to 1e-4). The figure's event lines
    sit at the times of the attribute support_events (to 1e-12 s), the shading of each rear pad runs from its first
    sample off the ground to the end, and the panels below draw stability/margin (crossing 1 at t*) and
    stability/min_support_force."""
    rate = 2.0  # [m/s]
    text = _scenario((0.0, 0.0, -STANDARD_GRAVITY), "equilibrium", 1.6, rate=100.0, method="bdf", rtol=1e-8,
                     atol=1e-10)
    text += f'[drives.shift]\nkind = "prescribed"\nprofile = [{{ type = "linear", t0 = 0.0, rate = {rate!r} }}]\n'
    results = simulate(write_case(PLATFORM, text))
    expected = (1000.0 + 600.0) * 1.0 / 600.0 / rate  # [s]
    events = support_events(results)
    assert [(support, event) for _, support, event in events] == [("rear_left", "lift-off"), ("rear_right", "lift-off")]
    for time, _, _ in events:
        assert time == pytest.approx(expected, rel=1e-4)

    force_ax, margin_ax, minimum_ax = figures(results)["supports.png"].axes
    marks = [line for line in force_ax.get_lines() if str(line.get_gid()).startswith(EVENT_GID)]
    assert [line.get_gid() for line in marks] == [f"{EVENT_GID}:{s}:{e}" for _, s, e in events]
    for line, (time, _, _) in zip(marks, events, strict=True):
        np.testing.assert_allclose(np.asarray(line.get_xdata(), dtype=float), time, rtol=0.0, atol=1e-12)
    spans = [patch for patch in force_ax.patches if isinstance(patch, Rectangle)]
    assert len(spans) == 2  # one interval off the ground per rear pad
    for span, pad in zip(spans, ("rear_left", "rear_right"), strict=True):
        off = np.flatnonzero(~results[f"supports/{pad}/contact"].astype(bool))
        assert results.time[off[0] - 1] < expected < results.time[off[0]]  # off from the first sample after t*
        assert span.get_x() == pytest.approx(results.time[off[0]], abs=1e-12)
        assert span.get_x() + span.get_width() == pytest.approx(results.time[-1], abs=1e-12)

    margin = results["stability/margin"]
    assert np.array_equal(np.asarray(margin_ax.get_lines()[0].get_ydata()), margin)
    assert margin_ax.get_yscale() == "log"
    t, k = results.time, int(np.flatnonzero((margin[:-1] >= 1.0) & (margin[1:] < 1.0))[0])
    assert t[k] + (1.0 - margin[k]) / (margin[k + 1] - margin[k]) * (t[k + 1] - t[k]) == pytest.approx(expected,
                                                                                                      rel=1e-4)
    assert np.array_equal(np.asarray(minimum_ax.get_lines()[0].get_ydata()), results["stability/min_support_force"])
    assert minimum_ax.get_ylabel() == "min support $F_z$ [N]"
