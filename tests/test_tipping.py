"""The tip-over event (docs/contact.md, "Tip-over"): where it comes, what a run writes and returns, and what it is not.

The cases are test_contact.py's platform on four pads with a 600 kg slider: pushed out at 0.5 m/s, the rear pads
lift off when the CoG of both crosses the front edge, s* = (1000 + 600) 1.0 / 600 m, at t* = s* / 0.5 m/s, where
the static margin about that edge crosses 1 (the hand statics).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pinocchio as pin
import pytest
from conftest import STANDARD_GRAVITY, CaseWriter
from test_contact import PLATFORM, _scenario

from crane_pin.cli import EXIT_TIPPED, main
from crane_pin.results import Results
from crane_pin.scenario import Scenario
from crane_pin.simulate import simulate
from crane_pin.stability import TIPPING_TILT, TippedOver

RATE = 0.5  # [m/s] the slider's speed
LIFT_OFF = (1000.0 + 600.0) * 1.0 / 600.0 / RATE  # [s] t*: the margin about the front edge crosses 1
FRONT = {"front_left", "front_right"}
OUTPUT_RATE = 100.0  # [Hz]


def _pushed_out(write_case: CaseWriter, duration: float = 8.0, on_tipping: str | None = None) -> Scenario:
    text = _scenario((0.0, 0.0, -STANDARD_GRAVITY), "equilibrium", duration, rate=OUTPUT_RATE, method="bdf",
                     rtol=1e-8, atol=1e-10)
    text += f'[drives.shift]\nkind = "prescribed"\nprofile = [{{ type = "linear", t0 = 0.0, rate = {RATE!r} }}]\n'
    if on_tipping is not None:
        text += f'[contact]\non_tipping = "{on_tipping}"\n'
    return write_case(PLATFORM, text, name=f"pushed-{on_tipping or 'default'}")


def _pitch(results: Results) -> np.ndarray:
    """The platform's rotation about the front edge (its y axis, > 0 over the front edge) [rad], per sample."""
    q = np.asarray(results["q"])[:, :7]
    return np.array([pin.log3(pin.XYZQUATToSE3(row).rotation)[1] for row in q])


def test_the_pushed_out_platform_tips_over_its_front_edge(write_case: CaseWriter, tmp_path) -> None:
    """The margin falls below 1 at t* (to 1e-4), the rear pads are off, and the run stops where the tilt about the
    front edge passes 5 deg: the output holds the samples up to the event, marked ``ended = "tipped"``."""
    out = tmp_path / "tipped.h5"
    with pytest.raises(TippedOver) as caught:
        simulate(_pushed_out(write_case), output=out)
    event = caught.value.event
    assert set(event.line.split("-")) == FRONT
    assert event.margin_since == pytest.approx(LIFT_OFF, rel=1e-4)
    assert event.lifted_since == pytest.approx(LIFT_OFF, rel=1e-4)  # the rear pads lift where the margin is 1
    assert event.margin < 1.0 and event.time > event.margin_since
    results = Results.read(out)
    assert caught.value.path == out
    assert results.attrs["ended"] == "tipped" and results.attrs["complete"] is False
    assert results.attrs["tipping_time"] == pytest.approx(event.time, abs=1e-12)
    assert results.attrs["tipping_line"] == event.line
    # the last sample is the one before the event; the tilt there, extrapolated to the event, is the threshold
    assert results.time[-1] <= event.time < results.time[-1] + 1.0 / OUTPUT_RATE
    pitch = _pitch(results)
    assert pitch[-1] <= TIPPING_TILT
    extrapolated = np.polyval(np.polyfit(results.time[-4:] - event.time, pitch[-4:], 3), 0.0)
    assert extrapolated == pytest.approx(TIPPING_TILT, rel=1e-4)
    assert results.attrs["solver_stats"]["simulated_time"] == pytest.approx(event.time, abs=1e-12)


def test_on_tipping_continue_keeps_the_rest_marked_unphysical(write_case: CaseWriter) -> None:
    """``[contact] on_tipping = "continue"``: the same event, the run goes on to its end, and the results say from
    when nothing is physical."""
    with pytest.raises(TippedOver) as caught:
        simulate(_pushed_out(write_case, duration=6.5, on_tipping="continue"))
    results, event = caught.value.results, caught.value.event
    assert event.margin_since == pytest.approx(LIFT_OFF, rel=1e-4)
    assert results.time[-1] == pytest.approx(6.5)
    assert results.attrs["unphysical_after"] == pytest.approx(event.time, abs=1e-12)
    assert "nothing after" in results.attrs["stopped"] and results.attrs["ended"] == "tipped"
    assert _pitch(results)[-1] > TIPPING_TILT  # it went on tipping


def test_a_rocking_platform_that_lands_again_has_not_tipped(write_case: CaseWriter, capsys) -> None:
    """The slider goes 8 cm past s* and back: the rear pads lift off (the margin falls below 1, warned once), the
    platform tilts past 5 deg, but the slider is back inside before the tilt grows there: the pads land, no
    tip-over, the run is complete."""
    out_and_back = ('[drives.shift]\nkind = "prescribed"\nprofile = [{ type = "cycloidal", t0 = 0.0, T = 3.0, '
                    'delta = 2.75 }, { type = "cycloidal", t0 = 3.0, T = 2.0, delta = -2.75 }]\n')
    text = _scenario((0.0, 0.0, -STANDARD_GRAVITY), "equilibrium", 6.0, rate=OUTPUT_RATE, method="bdf",
                     rtol=1e-8, atol=1e-10) + out_and_back
    results = simulate(write_case(PLATFORM, text, name="rocking"))
    assert results.attrs["complete"] is True and "ended" not in results.attrs
    events = results.attrs["support_events"]
    assert {e["support"] for e in events if e["event"] == "lift-off"} == {"rear_left", "rear_right"}
    assert {e["support"] for e in events if e["event"] == "touch-down"} == {"rear_left", "rear_right"}
    assert results["stability/margin"].min() < 1.0
    assert np.max(_pitch(results)) > TIPPING_TILT  # it tilted further than the threshold, and came back
    assert np.abs(_pitch(results)[-1]) < 1e-3
    assert capsys.readouterr().err.count("fell below 1") == 1


def test_simulate_exits_3_and_info_shows_the_tip_over(write_case: CaseWriter, tmp_path, capsys) -> None:
    """The CLI: one line naming the line and both times, exit code 3; ``crane-pin info`` of the file says it."""
    scenario = _pushed_out(write_case)
    out = tmp_path / "cli.h5"
    assert main(["simulate", str(scenario.path), "-o", str(out), "--no-progress"]) == EXIT_TIPPED == 3
    err = capsys.readouterr().err
    match = re.search(r"tips over about (\S+) at t = ([\d.]+) s \(margin < 1 since t = ([\d.]+) s\)", err)
    assert match is not None, err
    assert set(match.group(1).split("-")) == FRONT
    assert float(match.group(3)) == pytest.approx(LIFT_OFF, abs=1.5e-3)  # printed to 1 ms
    assert main(["info", str(out)]) == 0
    info = capsys.readouterr().out
    assert f"tipped over about {match.group(1)} at t = {match.group(2)} s" in info
    assert math.isclose(float(match.group(2)), Results.read(out).attrs["tipping_time"], abs_tol=5e-4)


def test_a_sweep_marks_the_tipped_case_and_draws_it_to_its_event(write_case: CaseWriter, tmp_path) -> None:
    """Two durations, one ending before t* and one after: the first is ``ok``, the second ``tipped`` with its time
    (the margin below 1 since t*), its file kept up to the event and reused as it is; the plots label it."""
    from crane_pin.study import load_study
    from crane_pin.sweep import read_summary, sweep

    scenario = _pushed_out(write_case)
    study = load_study(str(scenario.path), grids=["duration=5.0,8.0"], plots=True)
    summary = sweep(study, tmp_path / "sweep", progress=False)
    assert [row["status"] for row in summary.rows] == ["ok", "tipped"]
    tipped = summary.rows[1]
    event_time = Results.read(tmp_path / "sweep" / tipped["file"]).attrs["tipping_time"]
    assert tipped["tipping_time"] == pytest.approx(event_time, abs=1e-12) and event_time > LIFT_OFF
    assert "tips over about" in tipped["error"] and "\n" not in tipped["error"]
    assert summary.count("tipped") == 1 and summary.count("failed") == 0
    rows = read_summary(tmp_path / "sweep")
    assert rows[1]["status"] == "tipped" and float(rows[1]["tipping_time"]) == pytest.approx(event_time, abs=1e-12)
    assert rows[0]["tipping_time"] == ""
    assert summary.plots  # both cases drawn, the tipped one up to its event
    again = sweep(study, tmp_path / "sweep", progress=False)
    assert [row["status"] for row in again.rows] == ["ok", "tipped"] and all(row["reused"] for row in again.rows)
    assert again.rows[1]["tipping_time"] == pytest.approx(event_time, abs=1e-12)


class _ShiftRate:
    """A 50 Hz controller that commands the slider's own speed: the same push, the solver restarted each instant."""

    rate = 50.0

    def __call__(self, t: float, sensors: object) -> dict[str, float]:
        return {"shift": RATE}


def test_a_controlled_run_tips_over_where_its_margin_crosses_1(write_case: CaseWriter) -> None:
    """The tip-over under a controller (the solver restarted every 20 ms, the pads' events of each piece): the
    crossing of 1 that the monitor locates on the dense output is where the sampled stability/margin crosses 1 (a
    cross-check of the two), the event is about the same edge as the open-loop run's, and its time differs by
    about the controlled start's lag: the first hold ramps the slider's speed from 0 to 0.5 m/s over 20 ms (no
    speed step), 10 ms behind the open loop, plus the rocking that start sets off."""
    scenario = _pushed_out(write_case)
    with pytest.raises(TippedOver) as open_loop:
        simulate(scenario)
    with pytest.raises(TippedOver) as controlled:
        simulate(scenario, controller=_ShiftRate())
    event, results = controlled.value.event, controlled.value.results
    margin, t = np.asarray(results["stability/margin"]), results.time
    k = int(np.argmax(margin < 1.0))
    sampled = t[k - 1] + (1.0 - margin[k - 1]) / (margin[k] - margin[k - 1]) * (t[k] - t[k - 1])
    assert event.margin_since == pytest.approx(sampled, abs=1e-4)  # (linear interpolation of 100 Hz samples)
    assert event.line == open_loop.value.event.line
    assert 0.0 < event.time - open_loop.value.event.time < 0.03
    assert results.attrs["ended"] == "tipped" and results.attrs["complete"] is False
