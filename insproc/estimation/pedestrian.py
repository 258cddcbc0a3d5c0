"""Heading and height constraints of a foot-mounted INS, applied at stance phases
(tutorial sec. VII.D; book sec. 6.4 and ch. 16).

With ZUPTs at every stance phase a foot-mounted INS holds its velocity, tilt and vertical
channel, but its heading drifts freely (a rotation about the vertical leaves the zero
velocity unchanged).  Two pedestrian constraints bound it, and a third holds the height:

Constant heading while walking straight
    At the start of each stance phase the INS's last stride is the horizontal vector between
    the foot's positions at the starts of two consecutive stance phases.  When the last
    ``straight_strides`` strides all lie within ``straight_tolerance`` of their mean course,
    the walker is taken to walk straight, and the heading is constrained
    (:func:`insproc.estimation.measurements.heading_constraint`) so that the course of the
    last stride equals the reference course: ``straight`` mode keeps the mean course of the
    first strides of the straight stretch for the rest of it (the constant-heading
    constraint: drift is stopped on straights); ``grid`` mode uses the nearest of
    ``grid_directions`` directions (e.g. the 4 corridor directions of a building), offset by
    ``grid_offset`` or by the course of the first straight stretch, when the mean course is
    within ``grid_tolerance`` of it (the dominant-direction form that also removes the heading
    error gained in turns).  The constraint acts on the course of the stride, not on the
    foot's yaw, so that a toed-out foot is no error; a yaw error turns the stride by the same
    angle, so ``z = wrap(course_ref - course)`` is applied as a yaw innovation.
Height held on flat floors
    When the last ``straight_strides`` strides each changed the height by less than
    ``floor_tolerance``, the foot is on a flat floor; the floor's height is the mean stance
    height of those strides (taken anew after every stretch that was not flat, such as a
    flight of stairs), and a height constraint
    (:func:`insproc.estimation.measurements.height_constraint`) holds the stance height to it.

Strides shorter than ``min_stride`` (standing, shuffling) are not counted.  The state of the
constraints (stance positions, the current references) lives in a :class:`StanceConstraints`
owned by the forward filter's loop.

Step-speed aiding (pdr.aiding; tutorial sec. VIII, PDR/INS integration)
-----------------------------------------------------------------------
A PDR stride (two consecutive steps, :class:`StepSpeedData`) measures the walker's mean
horizontal speed over it, ``s = (l_1 + l_2) / (t_2 - t_0)``.  Whatever carries the device (a
trunk, a swinging hand, a thigh) comes back to the same place on the walker after a whole
stride, so the device's mean velocity over the stride is the walker's: the measurement is a
speed magnitude, compared with the INS's mean horizontal velocity over the same interval::

    v_bar = mean of v_eb_n(INS) over [t_0, t_2],   z = s - |v_bar_h|,
    H_vel = -(v_bar_N, v_bar_E, 0) / |v_bar_h|

(estimate-minus-truth errors; the velocity error is taken as constant over the stride).  It
depends on neither the device's forward axis nor its yaw on the body, which in a hand or a
pocket are not the walking direction and change along the stride; the instantaneous device
velocity would carry the limb's motion (about 1 m/s in a swinging hand).  Its 1-sigma is the
step-length model's (random part of both steps and the model's systematic scale error) plus
a share for the gait mode (:data:`STEP_SPEED_MODE_SIGMA`); the filter's chi-square gate
rejects what the model does not fit.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from insproc import earth, kalman
from insproc.attitude import dcm_to_euler
from insproc.estimation import measurements as meas
from insproc.estimation.states import StateLayout
from insproc.timeseries import OdometryData

__all__ = ["PedestrianSettings", "StanceConstraints", "HEADING_MODES", "StepSpeedData",
           "step_speed", "StepSpeedAiding", "STEP_SPEED_MODE_SIGMA"]

#: 1-sigma of a stride speed for the way the device is carried [m/s]: what of the device's
#: motion on the walker does not cancel over a stride (a trunk's sway; a limb's swing that
#: changes its amplitude from stride to stride)
STEP_SPEED_MODE_SIGMA = {"trunk": 0.05, "swing": 0.1}
#: no step-speed update below this INS speed (the direction of v_bar is undefined) [m/s]
STEP_SPEED_MIN_SPEED = 0.3
#: a stride whose INS mean vertical speed is above this climbs (stairs): no update [m/s]
#: (the PDR classifier's stairs rate, insproc.nav.pdr.ClassifierSettings)
STAIRS_RATE = 0.12
#: consecutive gate-rejected strides of one sign after which the INS is taken to be off, and
#: the gate probability the test uses (the filter's default)
RECOVER_STRIDES = 3
RECOVER_GATE = 0.9999
#: the INS is GNSS-good while its horizontal position 1-sigma is below this [m]
GNSS_GOOD_POSITION_SIGMA = 5.0
#: the walking direction is learned while the INS horizontal velocity 1-sigma is below [m/s]
DIRECTION_LEARN_SIGMA = 0.3
#: strides of a learned walking direction before it is used, and the last ones kept
DIRECTION_MIN_STRIDES = 10
DIRECTION_KEEP = 60
#: the learned offsets' rms scatter above which the direction is not used [rad]
DIRECTION_MAX_SCATTER = np.radians(20.0)

HEADING_MODES = ("off", "straight", "grid")


@dataclass(frozen=True)
class PedestrianSettings:
    """Settings of the stance-phase constraints (SI; module docstring).

    heading : off | straight | grid; heading_sigma [rad] per stance phase
    straight_tolerance [rad], straight_strides : how straight, over how many strides
    grid_directions : number of dominant directions; grid_offset [rad] or None (first straight)
    grid_tolerance [rad]
    height : hold the height on flat floors; height_sigma [m]; floor_tolerance [m per stride]
    min_stride [m]
    """

    heading: str = "off"
    heading_sigma: float = np.radians(1.0)
    straight_tolerance: float = np.radians(5.0)
    straight_strides: int = 3
    grid_directions: int = 4
    grid_offset: float | None = None
    grid_tolerance: float = np.radians(15.0)
    height: bool = False
    height_sigma: float = 0.05
    floor_tolerance: float = 0.1
    min_stride: float = 0.3

    def __post_init__(self) -> None:
        if self.heading not in HEADING_MODES:
            raise ValueError(f"heading must be one of {', '.join(HEADING_MODES)}")
        if self.straight_strides < 1 or self.grid_directions < 1:
            raise ValueError("straight_strides and grid_directions must be >= 1")

    @property
    def active(self) -> bool:
        return self.heading != "off" or self.height


def _wrap(a: float) -> float:
    return float(np.arctan2(np.sin(a), np.cos(a)))


class StanceConstraints:
    """The constraints' state over a run: call :meth:`at_stance` at the first filter epoch of
    every stance phase with the INS solution there."""

    def __init__(self, settings: PedestrianSettings) -> None:
        self.s = settings
        self.last_pos: np.ndarray | None = None
        self.courses: deque = deque(maxlen=settings.straight_strides)
        self.dheights: deque = deque(maxlen=settings.straight_strides)
        self.heights: deque = deque(maxlen=settings.straight_strides + 1)
        self.course_ref: float | None = None
        self.grid_offset = settings.grid_offset
        self.floor_ref: float | None = None
        self.stats = {"strides": 0, "straight": 0, "heading_updates": 0, "height_updates": 0,
                      "floors": 0}

    def at_stance(self, pos: np.ndarray, C_b_n: np.ndarray, layout) -> list:
        """Measurements for the start of a stance phase (possibly none).

        Parameters
        ----------
        pos : (3,) latitude [rad], longitude [rad], height [m] of the INS
        C_b_n : (3, 3) INS attitude
        layout : StateLayout
        """
        s = self.s
        out = []
        if self.last_pos is None:
            self.last_pos = np.array(pos, dtype=float)
            self.heights.append(float(pos[2]))
            return out
        d = earth.llh_to_ned_offset(pos[0], pos[1], pos[2], self.last_pos[0], self.last_pos[1],
                                    self.last_pos[2])
        stride = float(np.hypot(d[0], d[1]))
        if stride < s.min_stride:
            return out                       # not a stride: keep the last stance as reference
        self.last_pos = np.array(pos, dtype=float)
        self.stats["strides"] += 1
        course = float(np.arctan2(d[1], d[0]))
        self.courses.append(course)
        self.dheights.append(float(-d[2]))
        self.heights.append(float(pos[2]))
        full = len(self.courses) == s.straight_strides
        if s.heading != "off":
            c = np.array(self.courses)
            mean = float(np.arctan2(np.mean(np.sin(c)), np.mean(np.cos(c))))
            straight = full and bool(np.all(np.abs(np.angle(np.exp(1j * (c - mean))))
                                            <= s.straight_tolerance))
            if not straight:
                self.course_ref = None
            else:
                self.stats["straight"] += 1
                ref = None
                if s.heading == "straight":
                    if self.course_ref is None:
                        self.course_ref = mean
                    ref = self.course_ref
                else:
                    if self.grid_offset is None:
                        self.grid_offset = mean
                    step = 2.0 * np.pi / s.grid_directions
                    k = np.round(_wrap(mean - self.grid_offset) / step)
                    g = _wrap(self.grid_offset + k * step)
                    if abs(_wrap(mean - g)) <= s.grid_tolerance:
                        ref = g
                if ref is not None:
                    yaw = float(dcm_to_euler(C_b_n)[2])
                    m = meas.heading_constraint(C_b_n, yaw + _wrap(ref - course), s.heading_sigma,
                                                layout)
                    if m is not None:
                        out.append(m)
                        self.stats["heading_updates"] += 1
        if s.height:
            flat = full and bool(np.all(np.abs(np.array(self.dheights)) <= s.floor_tolerance))
            if not flat:
                self.floor_ref = None
            else:
                if self.floor_ref is None:
                    self.floor_ref = float(np.mean(list(self.heights)[-s.straight_strides:]))
                    self.stats["floors"] += 1
                out.append(meas.height_constraint(pos[2], self.floor_ref, s.height_sigma, layout))
                self.stats["height_updates"] += 1
        return out


@dataclass(frozen=True)
class StepSpeedData(OdometryData):
    """PDR stride speeds as an aiding log (module docstring: step-speed aiding).

    ``time`` is the end of each stride [s], ``v_b[:, 0]`` its mean speed [m/s] (the other
    components NaN), ``sigma_v_b[:, 0]`` its 1-sigma; ``window_start`` (n,) the start of the
    stride [s] over which the INS velocity is averaged.
    """

    window_start: np.ndarray | None = None

    _optional = ("sigma_v_b", "omega_b", "window_start")
    _shapes = {"v_b": (3,), "sigma_v_b": (3,), "omega_b": (3,), "window_start": ()}


def step_speed(v_mean_n: np.ndarray, speed: float, sigma: float,
               layout: StateLayout) -> meas.Measurement | None:
    """The stride-speed measurement (module docstring): ``z = s - |v_bar_h|``,
    ``H_vel = -u_h`` with ``u_h`` the unit vector of the mean horizontal INS velocity.

    Parameters
    ----------
    v_mean_n : (3,) mean INS velocity over the stride, NED [m/s]
    speed : measured mean speed [m/s]; sigma : its 1-sigma [m/s]
    layout : StateLayout

    Returns
    -------
    Measurement or None
        ``name="odometry"`` (the filter's speed-aiding type), label "speed"; None below
        :data:`STEP_SPEED_MIN_SPEED` of INS speed or for a non-finite speed.
    """
    v = np.asarray(v_mean_n, dtype=float)
    vh = float(np.hypot(v[0], v[1]))
    if not (np.isfinite(speed) and np.isfinite(vh)) or vh < STEP_SPEED_MIN_SPEED:
        return None
    H = np.zeros((1, layout.size))
    H[0, layout.slices["vel"]] = [-v[0] / vh, -v[1] / vh, 0.0]
    return meas.Measurement("odometry", np.array([speed - vh]), H,
                            np.array([[float(sigma) ** 2]]), ("speed",))


class StepSpeedAiding:
    """The step-speed aiding's state over a run (module docstring): the walking direction
    relative to the device, learned while the INS velocity is GNSS-good, and the
    measurement of each stride.

    The offset ``delta`` (walking direction minus the device's yaw, both averaged over a
    stride) is the circular mean of the strides seen while the INS horizontal velocity
    1-sigma is below :data:`DIRECTION_LEARN_SIGMA`; once :data:`DIRECTION_MIN_STRIDES` agree
    within :data:`DIRECTION_MAX_SCATTER`, every stride also measures a zero velocity across
    the walking direction (``z = -v_bar . n``, ``H_vel = -n``, ``H_att = s dpsi/dpsi_nb``)
    with the 1-sigma of the offsets' scatter times the speed: the heading the step speed
    alone cannot hold.  A stride that climbs (its mean vertical INS speed differs from that
    of level walking by more than :data:`STAIRS_RATE`) is not used: its steps are shorter
    than the level-walking model's.  Strides the gate keeps rejecting with one sign
    (:data:`RECOVER_STRIDES`) have their R raised to pass (:meth:`_recover`).
    """

    def __init__(self, data: StepSpeedData) -> None:
        self.data = data
        self.offsets: list[float] = []
        self.rejected: dict = {}
        self.stats = {"strides": 0, "across_updates": 0, "climbing_skipped": 0, "recovered": 0,
                      "direction_deg": None, "direction_scatter_deg": None}

    def _climbing(self, v_down: float, P: np.ndarray, layout: StateLayout) -> bool:
        """Climbing (module docstring): the stride's mean vertical INS speed is above
        STAIRS_RATE plus twice its 1-sigma while the INS is GNSS-good (north position 1-sigma below
        GNSS_GOOD_POSITION_SIGMA); in an outage the INS's vertical velocity drifts as fast as
        stairs climb, and every stride is used."""
        i_lat = layout.slices["pos"].start                  # latitude error [rad]
        sigma_north = float(np.sqrt(max(P[i_lat, i_lat], 0.0))) * earth.R_0
        good = sigma_north < GNSS_GOOD_POSITION_SIGMA
        i_vd = layout.slices["vel"].start + 2
        sigma_down = float(np.sqrt(max(P[i_vd, i_vd], 0.0)))
        return good and abs(v_down) > STAIRS_RATE + 2.0 * sigma_down

    def _direction(self):
        if len(self.offsets) < DIRECTION_MIN_STRIDES:
            return None
        d = np.asarray(self.offsets[-DIRECTION_KEEP:])
        mean = float(np.arctan2(np.mean(np.sin(d)), np.mean(np.cos(d))))
        spread = float(np.sqrt(np.mean(np.angle(np.exp(1j * (d - mean))) ** 2)))
        self.stats["direction_deg"] = float(np.degrees(mean))
        self.stats["direction_scatter_deg"] = float(np.degrees(spread))
        return (mean, spread) if spread <= DIRECTION_MAX_SCATTER else None

    def measure(self, j: int, t: np.ndarray, o_vel: np.ndarray, o_C: np.ndarray, o_base: int,
                e: int, sigma, P: np.ndarray, layout: StateLayout):
        """The measurement of stride ``j`` at IMU sample ``e`` from the filter's output window
        (``o_vel``, ``o_C`` from sample ``o_base``) and covariance ``P``; None when the window
        no longer holds the stride's start or the INS is too slow."""
        data = self.data
        i0 = int(np.searchsorted(t, data.window_start[j], side="left"))
        if i0 < o_base or i0 >= e:
            return None
        v_bar = o_vel[i0 - o_base: e - o_base + 1].mean(axis=0)
        if self._climbing(float(v_bar[2]), P, layout):
            # stairs, a steep slope: the step model's lengths are of level walking
            self.stats["climbing_skipped"] += 1
            return None
        s_meas = float(data.v_b[j, 0])
        sig = float(np.ravel(sigma)[0])
        base = step_speed(v_bar, s_meas, sig, layout)
        if base is None:
            return None
        self.stats["strides"] += 1
        Cs = o_C[i0 - o_base: e - o_base + 1]
        psi = np.arctan2(Cs[:, 1, 0], Cs[:, 0, 0])
        psi_bar = float(np.arctan2(np.mean(np.sin(psi)), np.mean(np.cos(psi))))
        course = float(np.arctan2(v_bar[1], v_bar[0]))
        sv = layout.slices["vel"]
        P_vh = P[sv, sv][:2, :2]
        direction = self._direction()
        vh = float(np.hypot(v_bar[0], v_bar[1]))
        if np.sqrt(max(np.trace(P_vh), 0.0)) < DIRECTION_LEARN_SIGMA and vh > 0.5:
            self.offsets.append(float(np.angle(np.exp(1j * (course - psi_bar)))))
        if direction is None:
            return self._recover(base, P)
        delta, spread = direction
        w = psi_bar + delta
        n = np.array([-np.sin(w), np.cos(w), 0.0])
        k = [i0 + (e - i0) * q // 4 for q in range(5)]
        ys = np.mean([meas.yaw_sensitivity(o_C[i - o_base]) for i in k], axis=0)
        H = np.zeros((2, layout.size))
        H[0] = base.H[0]
        H[1, sv] = -n
        H[1, layout.slices["att"]] = s_meas * ys
        s_across = float(np.hypot(s_meas * max(spread, np.radians(1.0)), sig))
        self.stats["across_updates"] += 1
        return self._recover(meas.Measurement("odometry", np.array([base.z[0], -float(v_bar @ n)]),
                                              H, np.diag([sig * sig, s_across * s_across]),
                                              ("speed", "across")), P)

    def _recover(self, m: meas.Measurement, P: np.ndarray) -> meas.Measurement:
        """After RECOVER_STRIDES consecutive strides whose row (speed, across) the gate would
        reject with the same sign, the INS, not the walker, is off (an update it should not
        have taken, a free-inertial drift its covariance does not cover): that row's R is
        raised until its NIS is half the gate's, so the filter follows the strides back."""
        HPH = np.einsum("ij,jk,ik->i", m.H, P, m.H)
        R = np.diag(m.R).copy()
        thr = kalman.chi2_threshold(RECOVER_GATE, 1)
        changed = False
        for i, label in enumerate(m.labels):
            z = float(m.z[i])
            over = z * z / (HPH[i] + R[i]) > thr
            run, sign = self.rejected.get(label, (0, 0.0))
            run = run + 1 if over and (run == 0 or np.sign(z) == sign) else (1 if over else 0)
            self.rejected[label] = (run, float(np.sign(z)))
            if over and run >= RECOVER_STRIDES:
                R[i] = max(R[i], z * z / (0.5 * thr) - HPH[i])
                changed = True
                self.stats["recovered"] += 1
        if not changed:
            return m
        return meas.Measurement(m.name, m.z, m.H, np.diag(R), m.labels)
