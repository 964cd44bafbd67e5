"""Anti-sway controllers for crane-pin's controller in the loop (docs/control.md, "Examples").

    crane-pin simulate mobile-crane --controller examples/anti_sway.py:LoaderSlewAntiSway
    crane-pin simulate forest-crane-nofriction --controller examples/anti_sway.py:ForestSlewSwingDamper

Both command the slew drive's rate and damp the load's swing by feeding the measured swing angle back into it.

The physics (a pendulum of length L hung from a boom tip at radius R that slews by psi): with phi the load's swing
angle along the tip's path (positive ahead of the tip), linearized,

    L phi'' + g phi = -R psi''.

The slew rate command psi' = psi_ref' + k phi + k_p (psi_ref - psi) gives psi'' = psi_ref'' + k phi' + ..., so

    L phi'' + R k phi' + g phi = -R psi_ref''

a damped pendulum with damping ratio zeta = R k / (2 sqrt(g L)): k = 2 zeta sqrt(g L) / R moves the tip under the
load, the crane operator's own trick. It needs no model of the crane beyond L and R (both measured at each instant,
so the gain follows the telescope and the rope), and it damps whatever excites the swing: the slew's own start and
stop, the lift before it, a gust. Feedback was chosen over input shaping (a ZV shaper cancels the residual swing of
a pendulum of known frequency exactly, but leaves it undamped when the frequency is off: the rope's stretch, the
tires' compliance and the centripetal coupling all move it, and a swing the shaper did not cause stays). The
feedback's integral term vanishes at rest: g integral(phi) dt = -[R psi_ref' + L phi' + R k phi] = 0 between two
rests, so the slew still ends at the reference angle; the small k_p term removes what the nonlinear swing leaves.

The reference is a cycloidal ramp to the shipped profile's slew angle, starting when the shipped one does. For the
loader crane it lasts longer than the shipped 5 s (``duration``, 8 s): the shipped slew needs more than the slew
drive's 30 kN m (its ``<crane:drive max_load>``) because the load swings 0.7 rad; the quasi-static torque of a
cycloidal ramp is (J + m R^2) 2 pi delta / T^2 (J ~ 3.3e4 kg m^2 for the booms, m R^2 ~ 1.1e5 kg m^2 for the load),
about 15 kN m at T = 8 s, which leaves room for the feedback.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from crane_pin.profiles import Cycloidal, Profile
from crane_pin.scenario import load_scenario

GRAVITY = 9.81  # [m/s^2]


class LoaderSlewAntiSway:
    """Slew of the loader crane (mobile-crane, point load on the rope ``hoist``) with rope-sway feedback.

    Commands the slew drive ``psi1`` at ``rate`` Hz: psi' = psi_ref' + k phi_t + k_p (psi_ref - psi), with phi_t the
    rope's angle along the tip's path, from ``ropes/hoist/sway`` (the angles in the world x-z and y-z planes) and the
    slew angle: phi_t = -sin(psi) sway_x + cos(psi) sway_y; k = 2 zeta sqrt(g L) / R with L from
    ``ropes/hoist/length`` and R the rope top's distance from the slew axis.

    Args:
        scenario: The scenario whose slew profile sets the reference's start and angle.
        duration: Duration of the reference ramp [s].
        damping: Damping ratio zeta of the swing [-].
        angle_gain: k_p [1/s], the pull back to the reference angle.
    """

    rate = 100.0  # [Hz]
    drive = "psi1"
    column = "column"  # the slewing link, whose centre of mass is on the slew axis
    tip_link = "telescope"
    tip_offset = 1.5  # [m] from the tip link's centre of mass to the rope's top, along the boom
    rope = "hoist"

    def __init__(self, scenario: str = "mobile-crane", duration: float = 8.0, damping: float = 0.7,
                 angle_gain: float = 0.3) -> None:
        self.scenario = scenario
        self.damping = damping
        self.angle_gain = angle_gain
        spec = load_scenario(scenario).drives[self.drive]
        shipped = Profile(spec.segments, start=0.0)
        starts = [segment.t0 for segment in spec.segments if hasattr(segment, "t0")]
        self.t0 = min(starts) if starts else 0.0
        self.delta = float(shipped(1e9)[0])  # the shipped profile's slew angle [rad]
        self.reference = Cycloidal(t0=self.t0, T=duration, delta=self.delta)
        self.start: float | None = None

    def reset(self) -> None:
        """Forget the start angle (read again at the first instant)."""
        self.start = None

    def swing(self, sensors: Mapping[str, Any]) -> tuple[float, float]:
        """The swing angle along the tip's path [rad] and the pendulum length [m]."""
        sway = np.asarray(sensors[f"ropes/{self.rope}/sway"])
        psi = float(sensors[f"joints/{self.drive}/position"])
        return -math.sin(psi) * float(sway[0]) + math.cos(psi) * float(sway[1]), float(
            sensors[f"ropes/{self.rope}/length"])

    def radius(self, sensors: Mapping[str, Any]) -> float:
        """The rope top's distance from the slew axis [m] (for the gain only)."""
        axis = np.asarray(sensors[f"bodies/{self.column}/com_position"])[:2]
        tip = np.asarray(sensors[f"bodies/{self.tip_link}/com_position"])[:2]
        return float(np.hypot(*(tip - axis))) + self.tip_offset

    def __call__(self, t: float, sensors: Mapping[str, Any]) -> dict[str, float]:
        """The slew rate command [rad/s] at t [s]."""
        psi = float(sensors[f"joints/{self.drive}/position"])
        if self.start is None:
            self.start = psi
        offset, rate, _ = self.reference(t)
        phi, length = self.swing(sensors)
        gain = 2.0 * self.damping * math.sqrt(GRAVITY * length) / self.radius(sensors)
        return {self.drive: rate + gain * phi + self.angle_gain * (self.start + offset - psi)}


class ForestSlewSwingDamper(LoaderSlewAntiSway):
    """Slew of the forest crane (j1) damping the grapple's sideways swing (the passive joint j6).

    The grapple and the trunk hang from j5 (about y) and j6 (about x, along the boom): a swing of j6 is the swing
    along the slew's path, positive ahead of it. Its pendulum length is the compound pendulum's
    L = I_j6 / (m d) ~ 0.85 m (rotator 210 kg at 0.25 m, trunk 970 kg at 0.85 m below j6) over cos(beta), beta the
    tilt of j6's axis from the horizontal (the telescope's pitch and j5's hanging angle, ~29 deg at the slew's
    pose): 0.97 m, which the measured open-loop period of j6 after the slew, 1.98 s = 2 pi sqrt(L / g), confirms
    (forest-crane-nofriction). The reference is a cycloidal ramp to the
    shipped angle over ``duration`` 8 s instead of the shipped 6 s: the shipped slew needs up to 45.6 kN m of j1's
    25 kN m (``<crane:drive max_load>``, forest-crane-nofriction, measured), and the torque of the ramp scales as
    1 / T^2 (at 8 s, measured: 19.8 kN m under the controller). The slew cannot damp j5, the swing in the boom's
    plane: that needs a radial motion of the tip (the telescope, or the two luffing cylinders together).
    """

    drive = "j1"
    column = "column"
    tip_link = "telescope"
    tip_offset = 1.4  # [m] from the telescope's centre of mass to j5
    swing_joint = "j6"
    pendulum_length = 0.97  # [m]

    def __init__(self, scenario: str = "forest-crane-nofriction", duration: float = 8.0, damping: float = 0.7,
                 angle_gain: float = 0.3) -> None:
        super().__init__(scenario, duration, damping, angle_gain)

    def swing(self, sensors: Mapping[str, Any]) -> tuple[float, float]:
        """The grapple's swing along the slew's path [rad] (j6) and its pendulum length [m]."""
        return float(sensors[f"joints/{self.swing_joint}/position"]), self.pendulum_length
