"""Tests of crane_pin.chart_plots: the load-chart figure says what chart.csv says (issue 18 item 3, the plots).

Read back from the matplotlib objects (lines by gid, legends, axis labels), compared with the CSV that the same
chart writes: the rated-load lines are joined in order of outreach and hold exactly the CSV's radius and rated load,
each point's marker is the governing limit of its CSV row, and labels carry units with joint angles in degrees.
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict

import numpy as np
import pytest

from crane_pin.chart_plots import chart_figures, limit_markers, outreach_branches
from crane_pin.charts import LoadChart, load_chart

SLEWS = [0.0, math.pi / 2]  # [rad] j1
LUFFS = np.linspace(-0.2, 1.2, 8)  # [rad] j2: the outreach peaks inside, so the grid order turns back


@pytest.fixture(scope="module")
def forest_chart(tmp_path_factory: pytest.TempPathFactory) -> tuple[LoadChart, list[dict[str, str]]]:
    """The forest crane's flexible chart over j2 x j1 and its CSV rows (the configurations at payload 0)."""
    chart = load_chart("forest-crane", {"j2": LUFFS, "j1": SLEWS})
    folder = tmp_path_factory.mktemp("chart")
    written = chart.write(folder)
    assert folder / "load_chart.png" in written
    with open(folder / "chart.csv", newline="") as stream:
        rows = [row for row in csv.DictReader(stream) if float(row["payload"]) == 0.0]
    assert len(rows) == len(LUFFS) * len(SLEWS)
    return chart, rows


def test_branches_of_a_luffing_sweep_are_monotone_in_outreach() -> None:
    """r = x0 + L cos(theta) over theta in [-0.5, 1.4] rad rises to theta = 0 and falls after: two branches, split
    at the grid point nearest theta = 0, each sorted by outreach; a slewing sweep (r constant to 1e-12 m) is one."""
    theta = np.linspace(-0.5, 1.4, 20)
    radius = 0.5 + 4.0 * np.cos(theta)
    peak = int(np.argmax(radius))
    first, second = outreach_branches(radius)
    assert sorted(first.tolist()) == list(range(peak + 1))
    assert sorted(second.tolist()) == list(range(peak + 1, 20))
    for branch in (first, second):
        assert np.all(np.diff(radius[branch]) >= 0.0)
    (flat,) = outreach_branches(7.0 + 1e-12 * np.sin(np.arange(6.0)))
    assert flat.tolist() == list(range(6))


def test_rated_lines_follow_outreach_and_hold_the_csv_values(
    forest_chart: tuple[LoadChart, list[dict[str, str]]],
) -> None:
    chart, rows = forest_chart
    ax = chart_figures(chart)["load_chart.png"].axes[0]
    for curve, slew in enumerate(SLEWS):
        csv_rows = [r for r in rows if float(r["j1"]) == pytest.approx(slew, abs=1e-12)]
        lines = [line for line in ax.get_lines() if str(line.get_gid()).startswith(f"rated:{curve}:")]
        assert len(lines) == 2  # boom low and boom high: the outreach turns back once
        x = [np.asarray(line.get_xdata(), dtype=float) for line in lines]
        for xs in x:
            assert np.all(np.diff(xs) >= 0.0)  # joined in order of outreach
        np.testing.assert_array_equal(np.sort(np.concatenate(x)), np.sort([float(r["radius"]) for r in csv_rows]))
        by_radius = {float(r["radius"]): float(r["rated_load"]) for r in csv_rows}
        for line in lines:
            np.testing.assert_array_equal(line.get_ydata(), [by_radius[float(v)] for v in line.get_xdata()])
        # each branch's legend entry names its j2 range in degrees
        for line in lines:
            j2 = [math.degrees(float(r["j2"])) for r in csv_rows if float(r["radius"]) in set(line.get_xdata())]
            assert str(line.get_label()) == (f"j1 = {math.degrees(slew):.4g} deg; j2 {min(j2):.3g}..{max(j2):.3g} deg")


def test_each_point_is_marked_with_its_governing_limit(forest_chart: tuple[LoadChart, list[dict[str, str]]]) -> None:
    chart, rows = forest_chart
    ax = chart_figures(chart)["load_chart.png"].axes[0]
    marked: dict[str, list[tuple[float, float]]] = defaultdict(list)
    markers = limit_markers(chart)
    for line in ax.get_lines():
        gid = str(line.get_gid())
        if gid.startswith("limit:"):
            kind = gid.split(":")[1]
            assert line.get_marker() == markers[kind] and line.get_linestyle() == "None"
            marked[kind] += [(float(x), float(y)) for x, y in zip(line.get_xdata(), line.get_ydata(), strict=True)]
    expected: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for r in rows:
        expected[r["limit"]].append((float(r["radius"]), float(r["rated_load"])))
    assert {"tipping", "drive j3"} <= set(expected)  # this grid has both: the jib's drive governs with the boom high
    assert {kind: sorted(points) for kind, points in marked.items()} == {
        kind: sorted(points) for kind, points in expected.items()
    }
    legend = ax.get_legend()  # the last legend: the governing limits, one entry each, with the drive's unit
    texts = [t.get_text() for t in legend.get_texts()]
    assert legend.get_title().get_text() == "governing limit" and len(texts) == len(expected)
    low, high = chart.capacities["j3"]
    assert f"capacity of drive j3 ([{low:.3g}, {high:.3g}] N m)" in texts
    assert f"tipping ({chart.tipping_factor:g} x tipping load, flexible supports)" in texts


def test_axes_carry_units_and_angles_in_degrees(forest_chart: tuple[LoadChart, list[dict[str, str]]]) -> None:
    chart, _ = forest_chart
    drawn = chart_figures(chart)
    ax = drawn["load_chart.png"].axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("outreach radius [m]", "rated load [kg]")
    heat = drawn["load_j3.png"].axes[0]
    assert (heat.get_xlabel(), heat.get_ylabel()) == ("j1 [deg]", "j2 [deg]")
    (mesh,) = heat.collections
    j3 = chart.drive_names.index("j3")
    np.testing.assert_array_equal(np.asarray(mesh.get_array()).reshape(len(LUFFS), len(SLEWS)),
                                  chart.load_empty[..., j3])  # the left panel: no payload
    # the heat map's cells are centred on the grid values in degrees (shading "auto": edges half a step out)
    step = math.degrees(LUFFS[1] - LUFFS[0])
    assert heat.get_ylim() == pytest.approx((math.degrees(LUFFS[0]) - step / 2, math.degrees(LUFFS[-1]) + step / 2))
    assert heat.get_xlim() == pytest.approx((-45.0, 135.0))
    assert mesh.colorbar.ax.get_ylabel() == "j3 static load [N m]"
    assert drawn["load_j4.png"].axes[0].collections[0].colorbar.ax.get_ylabel() == "j4 static load [N]"
