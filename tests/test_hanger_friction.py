"""The forest crane's two-axis hanger (j5 about y, j6 about x, then the rotator j7 about z) with the trunk's offset d
(docs/friction.md, "The hanger, the offset d and held joints"; issue 18 item 5), friction set 1.

* At rest the swing joint j5 turns until the CoG below it hangs under its axis: its reaction is a pure force, the
  weight below it, so its normal force does not depend on d. The offset lies along j6's axis, which cannot relieve
  it: j6 takes an axial thrust and a bending moment, and so does the rotator below it; their normal forces rise.
* A joint held by its drive from the start (j3, j7) never slides: its bristle state stays 0 and its friction is 0
  exactly; the drive's load is the reaction's moment about the axis. A moving prescribed joint (j1) delivers the
  reaction minus its friction: the drive takes the friction, which never reaches the free coordinates.
* After the slew stops (t = 10 s) the j6 swing left over shrinks as d grows; the large j5 swing is not arrested.
"""

from __future__ import annotations

import numpy as np
import pytest

from crane_pin.simulate import simulate

OFFSETS = {"000": 0.0, "010": 0.10, "020": 0.20}  # [m] d of the shipped seed cases forest-crane-set1-d<...>
SLEW_END = 10.0  # [s] the slew of the cycle runs over t = 4..10 s


def _start(case: str) -> dict[str, np.ndarray]:
    """The static equilibrium at t = 0 of a seed case: reactions and normal forces of j5, j6, j7."""
    results = simulate(f"forest-crane-set1-d{case}", overrides=["duration=0.05", "output_rate=20"])
    return {f"{j}/{name}": np.asarray(results[f"joints/{j}/{name}"][0]) for j in ("j5", "j6", "j7")
            for name in ("normal_force", "reaction")}


def test_offset_raises_the_normal_force_at_j6_and_the_rotator_not_at_j5() -> None:
    start = {case: _start(case) for case in OFFSETS}
    weight5 = np.linalg.norm(start["000"]["j5/reaction"][:3])  # [N] the weight below j5
    for case in OFFSETS:
        reaction5 = start[case]["j5/reaction"]
        assert np.linalg.norm(reaction5[:3]) == pytest.approx(weight5, rel=1e-12)
        assert np.linalg.norm(reaction5[3:]) < 1e-6 * weight5  # [N m] no moment: the pivot carries the CoG
        # a pure radial force on two equal journals: N = |f_r| (d_A = d_B = 2 r), whatever d
        assert start[case]["j5/normal_force"] == pytest.approx(weight5, rel=1e-9)
    for joint, rises in (("j6", (1.110, 1.210)), ("j7", (1.698, 2.371))):
        base = float(start["000"][f"{joint}/normal_force"])
        ratios = [float(start[case][f"{joint}/normal_force"]) / base for case in ("010", "020")]
        assert ratios == pytest.approx(rises, abs=1e-3)  # the figures of docs/friction.md
        # and only through the offset's moment: no bending at d = 0, a moment growing with d at d > 0
        bending = [np.linalg.norm(start[case][f"{joint}/reaction"][3:5]) for case in OFFSETS]
        assert bending[0] < 1e-6 * weight5 and bending[2] == pytest.approx(2.0 * bending[1], rel=0.02)


def test_a_joint_held_from_the_start_carries_no_friction() -> None:
    """The first 6 s of the d = 0.20 m cycle (lift, then the slew's start): the held rotator j7 and jib j3 have
    friction 0 exactly under a normal force of 13-23 kN; the slewing drive j1 takes its joint's friction."""
    results = simulate("forest-crane-set1-d020", overrides=["duration=6", "output_rate=200"])
    for joint in ("j3", "j7"):
        assert np.all(results[f"joints/{joint}/velocity"] == 0.0)
        assert np.all(results[f"joints/{joint}/friction"] == 0.0)
    normal7 = results["joints/j7/normal_force"]
    assert normal7.min() > 1.3e4 and normal7.max() > 2.2e4  # [N] the load is there, the friction is not
    load7, moment7 = results["drives/j7/load"], results["joints/j7/reaction"][:, 5]
    np.testing.assert_allclose(load7, moment7, atol=1e-9 * np.abs(moment7).max())
    # a moving prescribed joint: the drive delivers the reaction's axial moment minus the friction
    friction1 = results["joints/j1/friction"]
    assert np.abs(friction1).max() > 1e4  # [N m]
    np.testing.assert_allclose(results["drives/j1/load"], results["joints/j1/reaction"][:, 5] - friction1,
                               atol=1e-9 * np.abs(friction1).max())
    # the swinging joints do rub
    assert np.abs(results["joints/j5/friction"]).max() > 50.0 and np.abs(results["joints/j6/friction"]).max() > 50.0


def leftover_swing(time: np.ndarray, angle: np.ndarray) -> float:
    """The swing left after the slew stops [rad]: max over t >= 10 s of |q(t) - q(t_end)|."""
    after = time >= SLEW_END
    return float(np.max(np.abs(angle[after] - angle[-1])))


def test_the_j6_swing_left_after_the_slew_shrinks_with_the_offset() -> None:
    """Three full cycles (about 5 s of wall time): j6 swings 28.5 -> 21.2 -> 9.7 mrad after the slew for d = 0,
    0.10, 0.20 m; j5 keeps swinging (more than 0.29 rad half peak-to-peak over the last 6 s) at every d."""
    swing6, swing5 = [], []
    for case in OFFSETS:
        results = simulate(f"forest-crane-set1-d{case}", overrides=["output_rate=200"])
        time = results["time"]
        swing6.append(leftover_swing(time, np.ravel(results["joints/j6/position"])))
        q5 = np.ravel(results["joints/j5/position"])[time >= 14.0]
        swing5.append(0.5 * float(q5.max() - q5.min()))
    assert swing6[0] > swing6[1] > swing6[2]
    assert swing6 == pytest.approx([28.5e-3, 21.2e-3, 9.7e-3], abs=0.3e-3)
    assert min(swing5) > 0.29
