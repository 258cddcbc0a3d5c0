"""Pedestrian gait: step events over a walked path, and the motion of a body-worn, a
foot-mounted or a hand-held IMU along it (Groves 2015 secs. VII.A, VII.D and VIII; book
sec. 6.4).

The walked path is the motion profile of :mod:`insproc.sensors.motion` (speed, course,
vertical speed).  The gait adds three more smooth channels, built with the path segment by
segment (:class:`GaitBuilder`):

cadence    step frequency f(t) [Hz]; the gait phase phi(t) = integral of f [steps]
amplitude  vertical bounce amplitude of the trunk A(t) [m]
level      0 standing .. 1 walking: scales the sway of the trunk

All are sums of smootherstep ramps (C2), like the path channels, so the truth stays smooth and
its derivatives exact.  Per step the cadence and the step length vary at random around the
segment's nominal values: the cadence by ``cadence_variation`` (1-sigma, relative), the step
length with it by ``length_cadence_slope`` times the relative cadence change (a walker who
steps faster takes longer steps) plus an independent ``length_variation``; the speed is their
product.  These ramps return to the nominal values before every change of gait.

Step events
-----------
Within a walking bout (from the start of a gait from rest to the end of the stop) the step
events are the times at which the phase, counted from the start of the bout, crosses a whole
number: heel strikes, alternately of the right foot (odd steps) and the left.  The step length
is the path distance walked between consecutive events (the first step of a bout from the rest
position).  A stop is timed so that the last step event falls on the start of the deceleration
and no further event falls inside it: the body then comes to rest in a closing half step that
is not a step event (its distance is in the bout record, not in any step).

Body-worn IMU (trunk, waist)
----------------------------
With ``dphi`` the phase since the start of the bout and ``lvl`` the level channel::

    surge (along the path)    x_s = surge * lvl * sin(2 pi dphi)
    lateral sway              y_w = lateral * lvl * sin(pi dphi)       (stride frequency)
    vertical bounce (up)      z_u = -A * cos(2 pi dphi)                (lowest at heel strike)
    roll  = roll_sway * lvl * sin(pi dphi)
    pitch = pitch_sway * lvl * sin(2 pi dphi)
    yaw   = course + yaw_sway * lvl * sin(pi dphi)

added to the path position and attitude (the trunk stays upright: no pitch with the slope).
At every step event x_s and y_w are zero, so the body is on the path there and the step
lengths are exactly the path distances.  The bounce amplitude is ``bounce * L^2`` for step
length L (the inverted-pendulum rise of the trunk grows with the square of the step; Groves'
step-length model, eq. 102, uses the specific-force variance it causes), capped so that the
downward acceleration never exceeds 0.85 g, and ``stair_bounce`` on stairs.

Foot-mounted IMU (right foot)
-----------------------------
The foot is at rest (flat on the ground: zero velocity, zero angular rate w.r.t. the Earth)
between its swings.  Each swing ends at one of its heel strikes (the odd step events) and lasts
``(1 - stance_fraction) * 2 / f``: the foot moves along a straight line from its previous rest
position to the path position at the heel strike, offset ``foot_offset`` to the right, with a
smootherstep profile (zero velocity and acceleration at both ends); its height follows the
same profile between the path heights at the two ends plus a lift ``foot_lift * b(u)``,
``b(u) = 64 u^3 (1 - u)^3``; its pitch is ``-P b(u) cos(pi u)`` scaled to a peak of
``foot_pitch`` (toe down after toe-off, toe up before heel strike) and its yaw turns
from the course at the previous rest to the course at the heel strike.  After the last step
of a bout, a closing swing brings the foot to the path's rest position if it is more than
5 cm away.  Between swings everything is exactly constant, so a stance phase is exactly
stationary.

Hand-held device (right hand or right trouser pocket)
-----------------------------------------------------
The device hangs on a limb of the walker.  The walker frame W has its origin at the trunk
point of the body mount (with its surge, sway and bounce), x along the path, y to the right,
z down, and turns with the course chi only.  A limb pivots at ``pivot`` (W, m) about W's
lateral axis by the angle theta(t); the device sits at ``radius`` (limb frame, m) from the
pivot with the fixed attitude ``C_b_H`` (roll, pitch, yaw ``device`` in the limb frame)::

    theta = lvl * (theta_0 + Theta cos(k pi dphi))          (k = 1: stride, 2: step frequency)
    o_W   = pivot + hand(t) + R_y(theta) radius             (hand: small oscillation of the pivot)
    C_b_n = R_z(chi + psi_s) R_y(theta) C_b_H               (psi_s: yaw sway, texting only)
    omega_nb_n = (chi' + psi_s') u_D + R_z(chi + psi_s) theta' u_y

with R_y(theta) the rotation about the lateral axis (theta > 0 swings the limb forward).
o_W is added to the trunk offset, and the device's velocity and acceleration follow exactly
from the turning W frame; the Euler angles are those of C_b_n and their rates come from
omega_nb_b (the inverse of the zyx Euler kinematics).  The mounts:

texting   the phone in front of the chest (0.35 m ahead of and 0.25 m above the trunk point),
          screen up, its top raised 30 deg; the hand follows the trunk with small residual
          motion (5 mm along, 8 mm across at the stride frequency, 5 mm vertical), a pitch nod
          of 1.5 deg at the step frequency and the trunk's yaw sway: device yaw = course
          + ``device_yaw`` (default 0) +- ``yaw_sway``.
swinging  in the hanging right hand: a pendulum about the shoulder (0.45 m above, 0.2 m right
          of the trunk point, arm 0.6 m) of amplitude ``arm_swing`` (default 30 deg) at the
          stride frequency (the right arm back at the right heel strike); the phone's long
          axis (y) along the arm, rolled 85 deg, turned ``device_yaw`` (default 30 deg) about
          the arm: device yaw = course + 30 deg at theta = 0, up to +34 deg at the ends.
pocket    in the right front trouser pocket, 0.2 m down the thigh and 0.07 m in front of
          it: the thigh swings about the hip (0.1 m right of the trunk point) by
          ``thigh_swing`` (default 18 deg) about a mean flexion of 7 deg, forward at the
          right heel strike; the phone rolled 75 deg, pitched 10 deg and turned
          ``device_yaw`` (default -60 deg): device yaw = course - 60 deg to -66 deg.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from insproc.attitude import dcm_to_euler, euler_to_dcm
from insproc.sensors.motion import Channel, MotionProfile, _smootherstep

__all__ = [
    "GaitSpec",
    "GaitBuilder",
    "GaitProfile",
    "StepTruth",
    "GAIT_KINDS",
    "MOUNTS",
    "HANDHELD_MOUNTS",
    "HandMount",
    "evaluate_channel",
    "DEFAULT_GAITS",
]

GAIT_KINDS = ("walking", "running", "stairs", "standing")
MOUNTS = ("body", "foot", "texting", "swinging", "pocket")
#: the mounts of a hand-held device (module docstring)
HANDHELD_MOUNTS = ("texting", "swinging", "pocket")
#: kind -> (step length [m], step frequency [Hz]) when a segment gives none
DEFAULT_GAITS = {"walking": (0.7, 1.8), "running": (1.1, 2.8), "stairs": (0.3, 1.6)}
#: default rise of one stair [m]
DEFAULT_STAIR_HEIGHT = 0.17
#: shortest stance of the IMU foot between two swings [s]
MIN_STANCE_S = 0.1
#: a closing swing is made when the foot is farther than this from the rest position [m]
CLOSING_STEP_M = 0.05
#: largest phase advance inside a stop (so that no step event falls in the deceleration)
STOP_PHASE = 0.8
#: largest downward acceleration of the bouncing trunk [g]
MAX_BOUNCE_G = 0.85
G0 = 9.80665


@dataclass(frozen=True)
class HandMount:
    """Geometry of a hand-held device on its limb (module docstring; SI, W frame x ahead,
    y right, z down).

    pivot : (3,) shoulder or hip from the trunk point [m]; radius : (3,) device from the
    pivot in the limb frame [m]; swing_mean, swing : mean and amplitude of the limb angle
    theta [rad] (amplitude > 0: forward at the left heel strike); swing_k : 1 stride,
    2 step frequency; hand : (3,) residual oscillation of the pivot, along (k = 2, sin),
    across (k = 1, sin), down (k = 2, cos) [m]; yaw_sway : [rad] (k = 1, sin; only with a
    zero radius); device : roll, pitch, yaw of the device in the limb frame [rad]
    """

    pivot: tuple
    radius: tuple
    swing_mean: float
    swing: float
    swing_k: float
    hand: tuple
    yaw_sway: float
    device: tuple


#: the hand-held mounts (module docstring)
HAND_MOUNTS = {
    "texting": HandMount(pivot=(0.35, 0.05, -0.25), radius=(0.0, 0.0, 0.0), swing_mean=0.0,
                         swing=np.radians(1.5), swing_k=2.0, hand=(0.005, 0.008, 0.005),
                         yaw_sway=np.radians(3.0), device=(0.0, np.radians(30.0), 0.0)),
    "swinging": HandMount(pivot=(0.0, 0.2, -0.45), radius=(0.0, 0.0, 0.6), swing_mean=0.0,
                          swing=np.radians(30.0), swing_k=1.0, hand=(0.0, 0.0, 0.0),
                          yaw_sway=0.0, device=(np.radians(85.0), 0.0, np.radians(30.0))),
    "pocket": HandMount(pivot=(0.0, 0.1, 0.0), radius=(0.07, 0.0, 0.2),
                        swing_mean=np.radians(7.0), swing=-np.radians(18.0), swing_k=1.0,
                        hand=(0.0, 0.0, 0.0), yaw_sway=0.0,
                        device=(np.radians(75.0), np.radians(10.0), np.radians(-60.0))),
}


@dataclass(frozen=True)
class GaitSpec:
    """The walker and the IMU mount (SI: m, Hz, rad; fractions as plain numbers).

    mount : "body" (trunk, waist), "foot" (right foot), or a hand-held device: "texting",
        "swinging" (in the swinging right hand), "pocket" (right trouser pocket)
    step_length, step_frequency : nominal gait of segments that give none (walking)
    cadence_variation : 1-sigma relative per-step variation of the cadence [-]
    length_variation : 1-sigma relative per-step step-length variation beyond the cadence part
    length_cadence_slope : relative step-length change per relative cadence change [-]
    bounce : trunk bounce amplitude per squared step length [1/m] (amplitude = bounce L^2)
    stair_bounce : trunk bounce amplitude on stairs [m]
    surge, lateral : along-track and lateral sway amplitudes of the trunk [m]
    roll_sway, pitch_sway, yaw_sway : trunk attitude sway amplitudes [rad]
    stance_fraction, run_stance_fraction, stair_stance_fraction : share of a stride the IMU
        foot is at rest when walking, running, on stairs [-]
    foot_lift : peak lift of the foot above the line between its rest heights [m]
    foot_pitch : peak pitch of the foot in a swing [rad]
    foot_offset : lateral offset of the foot to the right of the path [m]
    arm_swing : amplitude of the swinging arm about the shoulder [rad]
    thigh_swing : amplitude of the thigh about the hip (pocket) [rad]
    device_yaw : yaw of the hand-held device in its hand or pocket [rad] (None: the mount's
        default, module docstring)
    """

    mount: str = "body"
    step_length: float = 0.7
    step_frequency: float = 1.8
    cadence_variation: float = 0.03
    length_variation: float = 0.02
    length_cadence_slope: float = 1.0
    bounce: float = 0.05
    stair_bounce: float = 0.02
    surge: float = 0.015
    lateral: float = 0.02
    roll_sway: float = np.radians(2.0)
    pitch_sway: float = np.radians(1.5)
    yaw_sway: float = np.radians(3.0)
    stance_fraction: float = 0.45
    run_stance_fraction: float = 0.25
    stair_stance_fraction: float = 0.5
    foot_lift: float = 0.1
    foot_pitch: float = np.radians(25.0)
    foot_offset: float = 0.1
    arm_swing: float = np.radians(30.0)
    thigh_swing: float = np.radians(18.0)
    device_yaw: float | None = None

    def __post_init__(self) -> None:
        if self.mount not in MOUNTS:
            raise ValueError(f"gait mount {self.mount!r} is not one of {', '.join(MOUNTS)}")
        for name in ("step_length", "step_frequency"):
            if not getattr(self, name) > 0:
                raise ValueError(f"gait {name} must be > 0")
        for name in ("stance_fraction", "run_stance_fraction", "stair_stance_fraction"):
            if not 0.0 < getattr(self, name) < 1.0:
                raise ValueError(f"gait {name} must be inside (0, 1)")
        for name in ("cadence_variation", "length_variation", "bounce", "stair_bounce",
                     "surge", "lateral", "foot_lift"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"gait {name} must be >= 0")
        if self.cadence_variation > 0.2 or self.length_variation > 0.2:
            raise ValueError("gait cadence_variation and length_variation must be <= 20 %")
        if not 0.0 <= self.arm_swing <= np.radians(50.0):
            raise ValueError("gait arm_swing must be within 0 .. 50 deg")
        if not 0.0 <= self.thigh_swing <= np.radians(35.0):
            raise ValueError("gait thigh_swing must be within 0 .. 35 deg")

    def hand_mount(self) -> "HandMount | None":
        """The limb and device geometry of a hand-held mount (None for body and foot)."""
        if self.mount not in HANDHELD_MOUNTS:
            return None
        base = HAND_MOUNTS[self.mount]
        amp = {"swinging": self.arm_swing, "pocket": -self.thigh_swing}.get(self.mount,
                                                                            base.swing)
        dev = base.device if self.device_yaw is None else \
            (base.device[0], base.device[1], float(self.device_yaw))
        return replace(base, swing=amp, device=dev)

    def stance(self, kind: str) -> float:
        """Share of a stride the IMU foot rests, for a gait kind."""
        return {"running": self.run_stance_fraction,
                "stairs": self.stair_stance_fraction}.get(kind, self.stance_fraction)

    def bounce_amplitude(self, kind: str, L: float, f: float) -> float:
        """Trunk bounce amplitude [m] of a gait: bounce L^2 (stairs: stair_bounce), at most
        MAX_BOUNCE_G g / (2 pi f)^2."""
        if f <= 0.0:
            return 0.0
        a = self.stair_bounce if kind == "stairs" else self.bounce * L * L
        return float(min(a, MAX_BOUNCE_G * G0 / (2.0 * np.pi * f) ** 2))


def evaluate_channel(ch: Channel, t: np.ndarray, t0: float):
    """``Channel.evaluate`` for channels with many ramps: the same value, first and second
    derivative and integral from ``t0``, in O(n log n + ramps) instead of O(n * ramps).

    Ramps that have ended contribute ``delta`` and ``delta (t - start - duration / 2)``
    (cumulative sums over the ramps ordered by their end); only the samples inside a ramp
    evaluate the smootherstep.
    """
    t = np.asarray(t, dtype=float)
    shape = t.shape
    tf = t.ravel()
    order = np.argsort(tf, kind="stable")
    ts = tf[order]
    x = np.full(ts.shape, ch.base)
    dx = np.zeros(ts.shape)
    d2x = np.zeros(ts.shape)
    ix = ch.base * (ts - t0)
    if ch.ramps:
        st = np.array([r.start for r in ch.ramps])
        du = np.array([r.duration for r in ch.ramps])
        de = np.array([r.delta for r in ch.ramps])
        end = st + du
        o = np.argsort(end, kind="stable")
        end_s = end[o]
        cum_d = np.cumsum(de[o])
        cum_c = np.cumsum((de * (st + 0.5 * du))[o])
        n_end = np.searchsorted(end_s, ts, side="right")
        sel = n_end > 0
        k = n_end[sel] - 1
        x[sel] += cum_d[k]
        ix[sel] += cum_d[k] * ts[sel] - cum_c[k]
        lo = np.searchsorted(ts, st, side="right")
        hi = np.searchsorted(ts, end, side="left")
        for j in np.flatnonzero(hi > lo):
            s = slice(lo[j], hi[j])
            u = (ts[s] - st[j]) / du[j]
            R, dR, d2R, I = _smootherstep(u)
            x[s] += de[j] * R
            dx[s] += de[j] * dR / du[j]
            d2x[s] += de[j] * d2R / (du[j] * du[j])
            ix[s] += de[j] * du[j] * I
    out = []
    for a in (x, dx, d2x, ix):
        b = np.empty_like(a)
        b[order] = a
        out.append(b.reshape(shape))
    return tuple(out)


@dataclass
class StepTruth:
    """The true steps of a simulated walk (arrays of one row per step event).

    time : [s] heel strike; length : [m] path distance walked since the previous event (the
    first step of a bout: since the start of the bout); height_change : [m] path height
    change over the same interval; kind : walking | running | stairs; foot : right | left;
    bout : index of the walking bout; frequency : [Hz] step frequency (cadence) at the event.

    bouts : (m, 2) start and end of each walking bout [s]; closing_distance : (m,) distance of
    the closing half step after the last event of each bout [m]; stance : (k, 2) rest
    intervals of the IMU foot [s] (foot mount only, else None).
    """

    time: np.ndarray
    length: np.ndarray
    height_change: np.ndarray
    kind: np.ndarray
    foot: np.ndarray
    bout: np.ndarray
    frequency: np.ndarray
    bouts: np.ndarray
    closing_distance: np.ndarray
    stance: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.time.size)

    def columns(self) -> dict[str, np.ndarray]:
        """The per-step columns for a CSV table (SI)."""
        return {"time": self.time, "length": self.length, "height_change": self.height_change,
                "frequency": self.frequency, "kind": self.kind, "foot": self.foot,
                "bout": self.bout.astype(float)}


@dataclass
class GaitProfile:
    """The gait channels of a walk and what follows from them (built by :class:`GaitBuilder`).

    Attributes
    ----------
    spec : GaitSpec
    cadence, amplitude, level : Channel
        Step frequency [Hz], trunk bounce amplitude [m], sway level [-].
    t0 : float
        Start of the profile [s].
    bout_start, bout_end : (m,) ndarray
        Walking bouts [s] (the end is that of the stop ramp, or of the profile).
    bout_phase : (m,) ndarray
        Gait phase at the start of each bout [steps].
    kinds : list of (time, kind)
        Gait kind from each time on.
    steps : StepTruth
    swings : dict of arrays or None
        The swings of the IMU foot (foot mount): start t_a, duration T, displacement dP (k, 2)
        [m, N/E], height at both ends h_a, h_b, yaw at both ends psi_a, psi_b.
    """

    spec: GaitSpec
    cadence: Channel
    amplitude: Channel
    level: Channel
    t0: float
    bout_start: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bout_end: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bout_phase: np.ndarray = field(default_factory=lambda: np.zeros(0))
    kinds: list = field(default_factory=list)
    steps: StepTruth | None = None
    swings: dict | None = None

    # -- kinematics ---------------------------------------------------------------------

    def phase_since_bout(self, t: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Phase counted from the start of the bout each time belongs to (before the first
        bout: from 0)."""
        b = np.searchsorted(self.bout_start, t, side="right") - 1
        ref = np.where(b >= 0, self.bout_phase[np.maximum(b, 0)] if self.bout_phase.size else 0.0,
                       0.0)
        return phi - ref

    def kinematics(self, profile: MotionProfile, t: np.ndarray, h0: float):
        """v_eb_n (n, 3), its derivative (n, 3), h_b (n,), Euler angles (n, 3) and their rates
        (n, 3) of the IMU's carrier (trunk or foot) at times ``t`` [s]."""
        if self.spec.mount == "foot":
            return self._foot_kinematics(t, h0)
        return self._body_kinematics(profile, t, h0)

    def _body_kinematics(self, profile: MotionProfile, t: np.ndarray, h0: float):
        sp = self.spec
        t0 = profile.t0
        s, ds, _, _ = evaluate_channel(profile.speed, t, t0)
        r, dr, _, ir = evaluate_channel(profile.turn_rate, t, t0)
        w, dw, _, iw = evaluate_channel(profile.up, t, t0)
        chi, dchi, d2chi = profile.course0 + ir, r, dr
        f, df, _, phi = evaluate_channel(self.cadence, t, t0)
        A, dA, d2A, _ = evaluate_channel(self.amplitude, t, t0)
        lv, dlv, d2lv, _ = evaluate_channel(self.level, t, t0)
        p = self.phase_since_bout(t, phi)
        # overlays: value, first, second derivative
        xs = _osc(sp.surge * lv, sp.surge * dlv, sp.surge * d2lv, 2.0, p, f, df, np.sin)
        yw = _osc(sp.lateral * lv, sp.lateral * dlv, sp.lateral * d2lv, 1.0, p, f, df, np.sin)
        zc = _osc(A, dA, d2A, 2.0, p, f, df, np.cos)
        zu = tuple(-c for c in zc)
        hm = sp.hand_mount()
        if hm is not None:
            dev = _hand_offset(hm, lv, dlv, d2lv, p, f, df)
            xs = tuple(a + b for a, b in zip(xs, dev[0]))
            yw = tuple(a + b for a, b in zip(yw, dev[1]))
            zu = tuple(a - b for a, b in zip(zu, dev[2]))
        c, sn = np.cos(chi), np.sin(chi)
        # path velocity and acceleration (as simulate._kinematic_state)
        vN = s * c
        vE = s * sn
        aN = ds * c - s * sn * dchi
        aE = ds * sn + s * c * dchi
        # the offset o = x_s e + y_w n, e = (cos chi, sin chi), n = (-sin chi, cos chi)
        a1 = xs[1] - yw[0] * dchi
        b1 = yw[1] + xs[0] * dchi
        a2 = xs[2] - yw[1] * dchi - yw[0] * d2chi
        b2 = yw[2] + xs[1] * dchi + xs[0] * d2chi
        oa = a2 - b1 * dchi
        ob = b2 + a1 * dchi
        v = np.stack([vN + a1 * c - b1 * sn, vE + a1 * sn + b1 * c, -(w + zu[1])], -1)
        dv = np.stack([aN + oa * c - ob * sn, aE + oa * sn + ob * c, -(dw + zu[2])], -1)
        h = h0 + iw + zu[0]
        if hm is not None:
            euler, euler_dot = _hand_attitude(hm, chi, dchi, lv, dlv, p, f)
            return v, dv, h, euler, euler_dot
        roll = _osc(sp.roll_sway * lv, sp.roll_sway * dlv, sp.roll_sway * d2lv, 1.0, p, f, df,
                    np.sin)
        pitch = _osc(sp.pitch_sway * lv, sp.pitch_sway * dlv, sp.pitch_sway * d2lv, 2.0, p, f,
                     df, np.sin)
        yaw = _osc(sp.yaw_sway * lv, sp.yaw_sway * dlv, sp.yaw_sway * d2lv, 1.0, p, f, df,
                   np.sin)
        euler = np.stack([roll[0], pitch[0], chi + yaw[0]], -1)
        euler_dot = np.stack([roll[1], pitch[1], dchi + yaw[1]], -1)
        return v, dv, h, euler, euler_dot

    def _foot_kinematics(self, t: np.ndarray, h0: float):
        sw = self.swings
        n = t.shape[0]
        v = np.zeros((n, 3))
        dv = np.zeros((n, 3))
        euler = np.zeros((n, 3))
        euler_dot = np.zeros((n, 3))
        h = np.empty(n)
        ta, T = sw["t_a"], sw["T"]
        # rest values after each swing (index 0: before the first swing)
        h_rest = np.concatenate([[sw["h_start"]], sw["h_b"]])
        psi_rest = np.concatenate([[sw["psi_start"]], sw["psi_b"]])
        j = np.searchsorted(ta, t, side="right") - 1           # last swing started at/before t
        inside = np.zeros(n, bool)
        if ta.size:
            jj = np.maximum(j, 0)
            inside = (j >= 0) & (t < ta[jj] + T[jj])
        done = np.where(inside, j, j + 1)                      # swings completed -> rest index
        h[:] = h_rest[np.clip(done, 0, h_rest.size - 1)]
        euler[:, 2] = psi_rest[np.clip(done, 0, psi_rest.size - 1)]
        if np.any(inside):
            k = j[inside]
            Tk = T[k]
            u = (t[inside] - ta[k]) / Tk
            R, dR, d2R, _ = _smootherstep(u)
            b, db, d2b = _bump(u)
            g, dg, _ = _pitch_shape(u)
            dP = sw["dP"][k]
            v[inside, 0] = dP[:, 0] * dR / Tk
            v[inside, 1] = dP[:, 1] * dR / Tk
            dv[inside, 0] = dP[:, 0] * d2R / Tk**2
            dv[inside, 1] = dP[:, 1] * d2R / Tk**2
            dhb = sw["h_b"][k] - sw["h_a"][k]
            lift = self.spec.foot_lift
            h[inside] = sw["h_a"][k] + dhb * R + lift * b
            v[inside, 2] = -(dhb * dR + lift * db) / Tk
            dv[inside, 2] = -(dhb * d2R + lift * d2b) / Tk**2
            P = self.spec.foot_pitch / PITCH_PEAK
            euler[inside, 1] = -P * g
            euler_dot[inside, 1] = -P * dg / Tk
            dpsi = sw["psi_b"][k] - sw["psi_a"][k]
            euler[inside, 2] = sw["psi_a"][k] + dpsi * R
            euler_dot[inside, 2] = dpsi * dR / Tk
        return v, dv, h0 + h, euler, euler_dot


def _osc(a, da, d2a, k, p, f, df, fn):
    """``y = a(t) fn(k pi p(t))`` (fn sin or cos) with p' = f, p'' = df: y, y', y''."""
    w = k * np.pi
    arg = w * p
    if fn is np.sin:
        s1, c1 = np.sin(arg), np.cos(arg)
        y = a * s1
        dy = da * s1 + a * w * f * c1
        d2y = d2a * s1 + 2.0 * da * w * f * c1 + a * w * df * c1 - a * (w * f) ** 2 * s1
    else:
        s1, c1 = np.sin(arg), np.cos(arg)
        y = a * c1
        dy = da * c1 - a * w * f * s1
        d2y = d2a * c1 - 2.0 * da * w * f * s1 - a * w * df * s1 - a * (w * f) ** 2 * c1
    return y, dy, d2y


def _hand_angle(hm: HandMount, lv, dlv, d2lv, p, f, df):
    """Limb angle theta = lvl (theta_0 + Theta cos(k pi p)) and its two derivatives."""
    m = hm.swing_mean
    th = _osc(hm.swing * lv, hm.swing * dlv, hm.swing * d2lv, hm.swing_k, p, f, df, np.cos)
    return th[0] + m * lv, th[1] + m * dlv, th[2] + m * d2lv


def _hand_offset(hm: HandMount, lv, dlv, d2lv, p, f, df):
    """Device offset from the trunk point in W (along, right, down): three (value, first,
    second derivative) tuples."""
    th, dth, d2th = _hand_angle(hm, lv, dlv, d2lv, p, f, df)
    rx, ry, rz = hm.radius
    c, s = np.cos(th), np.sin(th)
    # R_y(theta) r = (c rx + s rz, ry, -s rx + c rz); its theta-derivatives
    ox, oz = c * rx + s * rz, -s * rx + c * rz
    dox, doz = -s * rx + c * rz, -c * rx - s * rz              # d/dtheta
    out = [(hm.pivot[0] + ox, dth * dox, d2th * dox - dth * dth * ox),
           (np.full_like(th, hm.pivot[1] + ry), np.zeros_like(th), np.zeros_like(th)),
           (hm.pivot[2] + oz, dth * doz, d2th * doz - dth * dth * oz)]
    hx, hy, hz = hm.hand
    osc = (_osc(hx * lv, hx * dlv, hx * d2lv, 2.0, p, f, df, np.sin),
           _osc(hy * lv, hy * dlv, hy * d2lv, 1.0, p, f, df, np.sin),
           _osc(hz * lv, hz * dlv, hz * d2lv, 2.0, p, f, df, np.cos))
    return [tuple(a + b for a, b in zip(o, h)) for o, h in zip(out, osc)]


def _hand_attitude(hm: HandMount, chi, dchi, lv, dlv, p, f):
    """Euler angles of C_b_n = R_z(chi + psi_s) R_y(theta) C_b_H and their rates (from
    omega_nb_b through the inverse zyx Euler kinematics)."""
    zero = np.zeros_like(chi)
    th, dth, _ = _hand_angle(hm, lv, dlv, zero, p, f, zero)
    ps, dps, _ = _osc(hm.yaw_sway * lv, hm.yaw_sway * dlv, zero, 1.0, p, f, zero, np.sin)
    yaw = chi + ps
    C_W = euler_to_dcm(np.stack([zero, th, yaw], -1))      # R_z(yaw) R_y(theta)
    C_b_n = C_W @ euler_to_dcm(np.asarray(hm.device, dtype=float))
    cy, sy = np.cos(yaw), np.sin(yaw)
    w_n = np.stack([-sy * dth, cy * dth, dchi + dps], -1)   # (chi + psi_s)' u_D + theta' R_z u_y
    w_b = np.einsum("nji,nj->ni", C_b_n, w_n)
    euler = dcm_to_euler(C_b_n)
    r, q = euler[:, 0], euler[:, 1]
    sr, cr = np.sin(r), np.cos(r)
    a = w_b[:, 1] * sr + w_b[:, 2] * cr
    euler_dot = np.stack([w_b[:, 0] + a * np.tan(q), w_b[:, 1] * cr - w_b[:, 2] * sr,
                          a / np.cos(q)], -1)
    return euler, euler_dot


def _bump(u):
    """b(u) = 64 u^3 (1-u)^3 and its first two derivatives (zero with them at u = 0, 1)."""
    u = np.clip(u, 0.0, 1.0)
    v = 1.0 - u
    b = 64.0 * u**3 * v**3
    db = 192.0 * u**2 * v**2 * (1.0 - 2.0 * u)
    d2b = 384.0 * u * v * ((1.0 - 2.0 * u) ** 2 - u * v)
    return b, db, d2b


def _pitch_shape(u):
    """g(u) = b(u) cos(pi u) and its first two derivatives."""
    b, db, d2b = _bump(u)
    c, s = np.cos(np.pi * u), np.sin(np.pi * u)
    g = b * c
    dg = db * c - np.pi * b * s
    d2g = d2b * c - 2.0 * np.pi * db * s - np.pi**2 * b * c
    return g, dg, d2g


#: the foot pitch profile b(u) cos(pi u) peaks at this magnitude (near u = 0.3)
PITCH_PEAK = float(np.max(np.abs(_pitch_shape(np.linspace(0.0, 0.5, 20001))[0])))


class GaitBuilder:
    """Builds the gait channels alongside the path (called by ``simulate.build_gait_profile``).

    Every change of gait goes through :meth:`change`, which first closes the plateau since the
    previous change (adding the per-step variation inside it), times a stop on the next step
    event, and adds the ramps of speed, cadence, amplitude and level.
    """

    def __init__(self, spec: GaitSpec, t0: float, rng: np.random.Generator | None) -> None:
        self.spec = spec
        self.t0 = t0
        self.rng = rng
        self.gait = GaitProfile(spec=spec, cadence=Channel(), amplitude=Channel(),
                                level=Channel(), t0=t0)
        self.f = 0.0
        self.L = spec.step_length
        self.A = 0.0
        self.kind = "standing"
        self.plateau_start = t0
        self.gait_phase_ref = 0.0
        self.starts: list[float] = []
        self.ends: list[float] = []
        self.gait.kinds.append((t0, "standing"))

    @property
    def walking(self) -> bool:
        return self.f > 0.0

    def phase(self, t: float) -> float:
        return float(evaluate_channel(self.gait.cadence, np.array([t]), self.t0)[3][0])

    def change(self, prof: MotionProfile, t: float, T: float, s_from: float, s_to: float,
               kind: str, L: float, f: float) -> tuple[float, float]:
        """Change the gait from time ``t`` over ``T`` [s] to ``kind`` at step length ``L`` [m]
        and frequency ``f`` [Hz] (f = 0: stop), the speed from ``s_from`` to ``s_to``.

        Returns the (possibly delayed) start of the change and its (possibly shortened)
        duration.
        """
        self._close_plateau(prof, t)
        if f == 0.0 and self.walking:
            # stop on a step event; no further event inside the deceleration
            dphi = self.phase(t) - self.gait_phase_ref
            frac = np.ceil(dphi - 1e-9) - dphi
            t = t + max(frac, 0.0) / self.f
            T = min(T, 2.0 * STOP_PHASE / self.f)
        if f > 0.0 and not self.walking:
            self.starts.append(t)
            self.gait_phase_ref = self.phase(t)
        A_to = self.spec.bounce_amplitude(kind, L, f)
        prof.speed.add(t, T, s_to - s_from)
        self.gait.cadence.add(t, T, f - self.f)
        self.gait.amplitude.add(t, T, A_to - self.A)
        self.gait.level.add(t, T, (1.0 if f > 0 else 0.0) - (1.0 if self.walking else 0.0))
        if f == 0.0 and self.walking:
            self.ends.append(t + T)
        self.gait.kinds.append((t, kind if f > 0 else "standing"))
        self.f, self.L, self.A, self.kind = f, L, A_to, (kind if f > 0 else "standing")
        self.plateau_start = t + T
        return t, T

    def _close_plateau(self, prof: MotionProfile, t_end: float) -> None:
        """Per-step variation of cadence, step length (speed) and amplitude inside the plateau
        [plateau_start, t_end], back to the nominal gait before t_end."""
        sp = self.spec
        if not self.walking or self.kind == "stairs" or self.rng is None:
            return
        if sp.cadence_variation == 0.0 and sp.length_variation == 0.0:
            return
        a, f, L = self.plateau_start, self.f, self.L
        m = int(np.floor((t_end - a) * f - 0.5))
        if m < 2:
            return
        dur = 0.5 / f
        cur_f, cur_s, cur_A = f, L * f, self.A
        z = self.rng.standard_normal((m - 1, 2))
        for j in range(m):
            tau = a + j / f
            if j < m - 1:
                eps = sp.cadence_variation * z[j, 0]
                fj = f * (1.0 + eps)
                Lj = L * (1.0 + sp.length_cadence_slope * eps + sp.length_variation * z[j, 1])
            else:
                fj, Lj = f, L
            sj = Lj * fj
            Aj = sp.bounce_amplitude(self.kind, Lj, fj) if j < m - 1 else self.A
            self.gait.cadence.add(tau, dur, fj - cur_f)
            prof.speed.add(tau, dur, sj - cur_s)
            self.gait.amplitude.add(tau, dur, Aj - cur_A)
            cur_f, cur_s, cur_A = fj, sj, Aj

    def finish(self, prof: MotionProfile, t_end: float) -> GaitProfile:
        """Close the last plateau and compute the step events (and the foot's swings)."""
        self._close_plateau(prof, t_end)
        ends = list(self.ends)
        if len(ends) < len(self.starts):
            ends.append(t_end)
        g = self.gait
        g.bout_start = np.array(self.starts, dtype=float)
        g.bout_end = np.array(ends, dtype=float)
        g.bout_phase = np.array([self.phase(t) for t in self.starts], dtype=float)
        g.steps = _step_events(g, prof)
        if self.spec.mount == "foot":
            g.swings = _foot_swings(g, prof)
            g.steps.stance = _stance_intervals(g.swings, prof.t0, prof.t_end)
        return g


def _step_events(g: GaitProfile, prof: MotionProfile) -> StepTruth:
    """Heel strikes: the phase since the start of each bout crossing whole numbers."""
    t0 = prof.t0
    times, bouts, idx = [], [], []
    for b, (ts, te) in enumerate(zip(g.bout_start, g.bout_end)):
        ph0 = g.bout_phase[b]
        total = float(evaluate_channel(g.cadence, np.array([te]), t0)[3][0]) - ph0
        n = int(np.floor(total + 1e-9))
        if n < 1:
            continue
        grid = np.linspace(ts, te, max(16, int((te - ts) * 200.0)) + 1)
        ph = evaluate_channel(g.cadence, grid, t0)[3] - ph0
        targets = np.arange(1, n + 1, dtype=float)
        k = np.clip(np.searchsorted(ph, targets, side="left"), 1, grid.size - 1)
        lo, hi = grid[k - 1], grid[k]
        pl, ph_hi = ph[k - 1], ph[k]
        tt = lo + (targets - pl) / np.where(ph_hi > pl, ph_hi - pl, 1.0) * (hi - lo)
        for _ in range(8):                                      # Newton, kept in the bracket
            f, _, _, p = evaluate_channel(g.cadence, tt, t0)
            step = (p - ph0 - targets) / np.where(f > 0, f, 1.0)
            tt = np.clip(tt - step, lo, hi)
        times.append(tt)
        bouts.append(np.full(n, b))
        idx.append(np.arange(1, n + 1))
    if times:
        t = np.concatenate(times)
        bout = np.concatenate(bouts)
        k = np.concatenate(idx)
    else:
        t, bout, k = np.zeros(0), np.zeros(0, int), np.zeros(0, int)
    def d_at(x):
        return evaluate_channel(prof.speed, np.asarray(x, float), t0)[3]

    def h_at(x):
        return evaluate_channel(prof.up, np.asarray(x, float), t0)[3]

    prev = np.r_[t[:1], t[:-1]]
    first = k == 1
    prev[first] = g.bout_start[bout[first]]
    length = d_at(t) - d_at(prev)
    dh = h_at(t) - h_at(prev)
    kind_t = np.array([kt for kt, _ in g.kinds])
    kind_v = [kv for _, kv in g.kinds]
    ki = np.maximum(np.searchsorted(kind_t, t - 1e-6, side="left") - 1, 0)   # a stop starts on a step
    kind = np.array([kind_v[i] for i in ki], dtype=object)
    freq = evaluate_channel(g.cadence, t, t0)[0]
    closing = []
    for b, (ts, te) in enumerate(zip(g.bout_start, g.bout_end)):
        last = t[bout == b]
        start = last[-1] if last.size else ts
        closing.append(float(d_at([te])[0] - d_at([start])[0]))
    return StepTruth(time=t, length=length, height_change=dh, kind=kind,
                     foot=np.where(k % 2 == 1, "right", "left").astype(object), bout=bout,
                     frequency=freq, bouts=np.column_stack([g.bout_start, g.bout_end])
                     if g.bout_start.size else np.zeros((0, 2)),
                     closing_distance=np.array(closing))


def _path_positions(prof: MotionProfile, t_end: float):
    """Local flat north/east position of the path on a 200 Hz grid (trapezoid rule)."""
    n = max(2, int(np.ceil((t_end - prof.t0) * 200.0)) + 1)
    tg = np.linspace(prof.t0, t_end, n)
    s = evaluate_channel(prof.speed, tg, prof.t0)[0]
    chi = prof.course0 + evaluate_channel(prof.turn_rate, tg, prof.t0)[3]
    dt = np.diff(tg)
    vN, vE = s * np.cos(chi), s * np.sin(chi)
    N = np.concatenate([[0.0], np.cumsum(0.5 * (vN[1:] + vN[:-1]) * dt)])
    E = np.concatenate([[0.0], np.cumsum(0.5 * (vE[1:] + vE[:-1]) * dt)])
    return tg, N, E, chi


def _foot_swings(g: GaitProfile, prof: MotionProfile) -> dict:
    """The swings of the right (IMU) foot: one ending at each of its heel strikes, and a
    closing swing at the end of a bout when the foot is not yet at the rest position."""
    sp = g.spec
    steps = g.steps
    tg, N, E, chi_g = _path_positions(prof, prof.t_end)

    def rest_point(t):
        chi = np.interp(t, tg, chi_g)
        return (np.array([np.interp(t, tg, N), np.interp(t, tg, E)])
                + sp.foot_offset * np.array([-np.sin(chi), np.cos(chi)]), float(chi))

    def height(t):
        return float(evaluate_channel(prof.up, np.array([t]), prof.t0)[3][0])

    P, psi = rest_point(prof.t0)
    psi0 = psi
    h = 0.0
    last_land = prof.t0
    rows = []
    for b, (ts, te) in enumerate(zip(g.bout_start, g.bout_end)):
        sel = np.flatnonzero((steps.bout == b) & (steps.foot == "right"))
        f_last = None
        for i in sel:
            tl = float(steps.time[i])
            f = float(steps.frequency[i])
            # the swing belongs to the gait of the step before (a change of gait starts there)
            kind = steps.kind[i - 1] if i > 0 and steps.bout[i - 1] == b else steps.kind[i]
            T = (1.0 - sp.stance(kind)) * 2.0 / f
            ta = max(tl - T, last_land + MIN_STANCE_S)
            if tl - ta < 0.1:
                raise ValueError(f"the foot has no time to swing before the step at {tl:.2f} s")
            Pb, psib = rest_point(tl)
            hb = height(tl)
            rows.append((ta, tl - ta, Pb - P, h, hb, psi, psib))
            P, psi, h, last_land, f_last = Pb, psib, hb, tl, f
        Pe, psie = rest_point(te)
        if np.hypot(*(Pe - P)) > CLOSING_STEP_M:
            f = f_last if f_last is not None else sp.step_frequency
            kind = steps.kind[sel[-1]] if sel.size else "walking"
            T = (1.0 - sp.stance(kind)) * 2.0 / f
            ta = max(last_land + MIN_STANCE_S, te - 0.5 * T)
            he = height(te)
            rows.append((ta, T, Pe - P, h, he, psi, psie))
            P, psi, h, last_land = Pe, psie, he, ta + T
        nxt = g.bout_start[b + 1] if b + 1 < g.bout_start.size else np.inf
        if last_land > nxt:
            raise ValueError(f"standing from {te:.2f} s is too short for the foot to come to "
                             f"rest before the walk at {nxt:.2f} s")
    if last_land > prof.t_end + 1e-9:
        raise ValueError(f"the walk ends before the foot comes to rest ({last_land:.2f} s): "
                         "end it with a stand segment")
    cols = list(zip(*rows)) if rows else [()] * 7
    return {"t_a": np.array(cols[0], dtype=float), "T": np.array(cols[1], dtype=float),
            "dP": np.array(cols[2], dtype=float).reshape(-1, 2),
            "h_a": np.array(cols[3], dtype=float), "h_b": np.array(cols[4], dtype=float),
            "psi_a": np.array(cols[5], dtype=float), "psi_b": np.array(cols[6], dtype=float),
            "h_start": 0.0, "psi_start": psi0}


def _stance_intervals(sw: dict, t0: float, t1: float) -> np.ndarray:
    """Rest intervals of the IMU foot: the gaps between its swings."""
    starts = np.concatenate([[t0], sw["t_a"] + sw["T"]])
    ends = np.concatenate([sw["t_a"], [t1]])
    keep = ends > starts
    return np.column_stack([starts[keep], ends[keep]])
