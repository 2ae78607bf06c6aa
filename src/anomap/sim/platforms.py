"""How the simulated robot moves: smooth analytic trajectories ``T_map_base(t)``.

Four platforms, one per way the seeds collect data:

``ground_route``
    A wheeled or legged robot following the scene's waypoints at walking pace (the Spot of
    TA-Mapping, a UGV under a bridge in Charron et al.), turning smoothly, base_link at a fixed
    height above the floor, with an optional trot bob.
``drone_lawnmower``
    A multirotor flying a boustrophedon ("lawnmower") over the waypoints' bounding rectangle at a
    fixed altitude (Basmaji et al. fly their U/Z/S patterns at 1.5 m), line spacing from the
    requested side overlap of the camera footprint, speed from the forward overlap at the frame
    rate, heading fixed, tilting into its accelerations as a multirotor does.
``handheld_walk``
    A person carrying the rig along the waypoints: walking pace, the vertical bob of each step,
    the lateral sway of each stride and a little wobble of the hands.
``stop_and_capture``
    The plenum protocol of STF-Inspector (Sec. 2.2): the AGV drives to a capture point, stops and
    captures; between captures it is "translated slightly with randomized shifts" to mimic the
    positioning error of autonomous navigation, and the loop repeats.

Every trajectory is an analytic function of time, C² or better (positions are degree-5
B-splines of a time warp whose velocity and acceleration vanish at the ends, or min-jerk
quintic moves between stops), so the IMU's finite differences see continuous accelerations and
angular rates. ``pose(t_s)`` evaluates it for any times, so every sensor (and every LiDAR
firing) is rendered from where the platform truly was at that instant.

Times are seconds from the start of the recording; ``pose`` holds the end poses outside
``[0, duration_s]``. Frames: ``map`` is z up (REP 103); ``base_link`` is x forward, y left,
z up (REP 105).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, Protocol, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field

from anomap.errors import InputError

if TYPE_CHECKING:
    from scipy.interpolate import BSpline

FloatArray = NDArray[np.float64]

PlatformName = Literal["ground_route", "drone_lawnmower", "handheld_walk", "stop_and_capture"]
PLATFORM_NAMES: tuple[str, ...] = get_args(PlatformName)

GRAVITY_M_S2 = 9.80665


class PlatformConfig(BaseModel):
    """How each platform moves. Only the fields of the platform in use matter."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    # -- ground_route -------------------------------------------------------------------------
    ground_speed_m_s: float = Field(0.4, gt=0)
    """Cruise speed; inspection robots walk a route at 0.3-0.5 m/s (a Spot on Autowalk, TA-Mapping
    Sec. 2; a teleoperated UGV in Charron et al.)."""
    base_height_m: float = Field(0.45, ge=0)
    """base_link above the floor (Spot's body stands ~0.5 m high; sim/sample.py uses 0.45)."""
    gait_bob_m: float = Field(0.01, ge=0)
    """Vertical bob of a trot (twice per gait cycle); 0 for a wheeled robot."""
    gait_bob_hz: float = Field(1.6, gt=0)
    """Bob frequency of a Spot-sized quadruped's trot (the sample recording's 1.6 Hz)."""
    gait_roll_deg: float = Field(0.0, ge=0, le=20)
    """Body roll amplitude at half the bob frequency (a trot rocks the body side to side once
    per gait cycle; a wheeled robot on a rough floor rolls too); 0: level (the default, as
    before). ``DriverRealism(mode="randomised")`` draws 0.5-2 deg."""
    gait_pitch_deg: float = Field(0.0, ge=0, le=20)
    """Body pitch amplitude at the bob frequency, a quarter period after the bob; 0: level."""
    corner_m: float = Field(0.6, gt=0)
    """Control-point spacing of the path spline: turns are rounded over about this length."""
    ramp_s: float = Field(2.0, ge=0)
    """Time to accelerate from rest to cruise speed (and to stop at the end), smootherstep."""

    # -- drone_lawnmower ----------------------------------------------------------------------
    altitude_m: float = Field(1.5, gt=0)
    """Height above the surveyed surface; Basmaji et al. Sec. 3.2 flies all patterns at 1.5 m."""
    drone_speed_m_s: float = Field(0.5, gt=0)
    """Upper bound on the survey speed (Basmaji et al.'s lab flights: ~0.3-0.6 m/s); lowered when
    the forward overlap needs it."""
    forward_overlap: float = Field(0.8, ge=0, lt=1)
    """Overlap of consecutive images along track (photogrammetric practice: 70-80 %)."""
    side_overlap: float = Field(0.6, ge=0, lt=1)
    """Overlap of adjacent lines' footprints (photogrammetric practice: 60-70 %)."""

    # -- handheld_walk ------------------------------------------------------------------------
    walk_speed_m_s: float = Field(0.8, gt=0)
    """A slow scanning walk (normal walking is ~1.4 m/s; handheld scanners ask for less)."""
    walk_height_m: float = Field(1.4, gt=0)
    """The rig held at chest height above the floor."""
    step_hz: float = Field(1.8, gt=0)
    """Step frequency of a slow walk (about 1.8 steps/s)."""
    bob_m: float = Field(0.02, ge=0)
    """Vertical bob amplitude per step (the centre of mass rises ~2-4 cm per step)."""
    sway_m: float = Field(0.015, ge=0)
    """Lateral sway amplitude, at the stride frequency (half the step frequency)."""
    wobble_deg: float = Field(1.5, ge=0)
    """Amplitude of the hands' roll/pitch/yaw wobble."""

    # -- stop_and_capture ---------------------------------------------------------------------
    captures_per_point: int = Field(4, ge=1)
    """Captures at each capture point, at that many equal angles of the 360° rotation platform
    (STF-Inspector Table 2, Sec. 2.1: a dwell "at each angle"), each after a random shift (Sec. 2.2:
    capture, shift, repeat). The plenum uses 8."""
    dwell_s: float = Field(2.0, gt=0)
    """Time stopped per capture. The seed dwells 60 s at each angle (Sec. 2.1); a simulated
    sensor needs no settling, so the default keeps recordings short."""
    settle_s: float = Field(0.5, ge=0)
    """Time after stopping before the first sensor captures."""
    shift_m: float = Field(0.05, ge=0)
    """Largest random shift of the AGV between captures (uniform in a disk). STF-Inspector says only
    "translated slightly with randomized shifts"; 5 cm is the positioning error of AMCL-based
    navigation, and keeps the mast inside the inspection opening."""
    shift_yaw_deg: float = Field(3.0, ge=0)
    """Largest random heading change between captures (uniform)."""
    mast_jitter_m: float = Field(0.005, ge=0)
    """Random lateral offset of the raised mast per capture (uniform ±, x and y): STF-Inspector
    Table 2, telescopic link "position shift <= 5 mm"."""
    move_speed_m_s: float = Field(0.3, gt=0)
    """Average speed of a move between capture points."""
    turn_rate_deg_s: float = Field(30.0, gt=0)
    """Average turn rate of the rotation platform between angles."""


class Platform(Protocol):
    """A trajectory of base_link in the map frame."""

    @property
    def name(self) -> str: ...

    @property
    def duration_s(self) -> float:
        """The length of the trajectory: when the route is done."""
        ...

    @property
    def capture_times_s(self) -> tuple[float, ...]:
        """When a stop-and-capture rig captures (empty for platforms that record continuously)."""
        ...

    def pose(self, t_s: ArrayLike) -> FloatArray:
        """``T_map_base`` (N, 4, 4) float64 at times ``t_s`` (N,) seconds from the start."""
        ...


# ----------------------------------------------------------------------------------------------
# kernels


def smootherstep(x: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Perlin's smootherstep ``s = 6x⁵ - 15x⁴ + 10x³`` on x clipped to [0, 1], with s' and s''.

    s(0) = 0, s(1) = 1 and s', s'' vanish at both ends: a move shaped by it starts and stops with
    zero velocity and acceleration (the minimum-jerk profile of Flash & Hogan 1985).
    """
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    s = x**3 * (10.0 + x * (-15.0 + 6.0 * x))
    ds = 30.0 * x**2 * (1.0 - x) ** 2
    dds = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
    return s, ds, dds


def ramp_warp(
    t_s: ArrayLike, *, duration_s: float, ramp_s: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A time warp ``w(t)`` from 0 to 1 over ``[0, duration_s]``: its rate ramps up from 0 over
    ``ramp_s`` (smootherstep), stays constant, and ramps down to 0 at the end.

    Returns w, w' (1/s) and w'' (1/s²), each (N,); w is C³ and clamped outside the interval.
    """
    t = np.clip(np.asarray(t_s, dtype=np.float64), 0.0, duration_s)
    r = min(ramp_s, duration_s / 2.0)
    cruise = 1.0 / (duration_s - r)  # the integral of the rate profile is duration - ramp
    if r <= 0:
        return t * cruise, np.full_like(t, cruise), np.zeros_like(t)

    def up(x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        # rate = cruise * s(x), x = tau / r; its integral r * cruise * (x^6 - 3x^5 + 2.5x^4)
        s, ds, _ = smootherstep(x)
        x = np.clip(x, 0.0, 1.0)
        integral = r * cruise * x**4 * (2.5 + x * (-3.0 + x))
        return integral, cruise * s, cruise * ds / r

    a_int, a_rate, a_acc = up(t / r)
    b_int, b_rate, b_acc = up((duration_s - t) / r)
    w = np.where(t < r, a_int, np.where(t > duration_s - r, 1.0 - b_int, (t - r / 2) * cruise))
    rate = np.where(t < r, a_rate, np.where(t > duration_s - r, b_rate, cruise))
    acc = np.where(t < r, a_acc, np.where(t > duration_s - r, -b_acc, 0.0))
    return w, rate, acc


def laps(route: ArrayLike, length_m: float) -> FloatArray:
    """A closed route's waypoints (K, 3) (last == first) walked round and round until
    ``length_m`` is covered: the waypoints of a longer loop that revisits the first lap."""
    lap = np.asarray(route, dtype=np.float64)[:-1]
    points = [lap[0]]
    total, i = 0.0, 1
    while total < length_m:
        p = lap[i % len(lap)]
        total += float(np.linalg.norm(p - points[-1]))
        points.append(p)
        i += 1
    return np.asarray(points)


def densify(polyline: ArrayLike, spacing_m: float) -> FloatArray:
    """Points along ``polyline`` (K, 3) at most ``spacing_m`` apart, every vertex kept."""
    p = np.asarray(polyline, dtype=np.float64)
    out = [p[:1]]
    for a, b in itertools.pairwise(p):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing_m))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.concatenate(out)


@dataclass(frozen=True, eq=False)
class ArcPath:
    """A smooth curve parameterised by arc length: ``p(s)``, s in [0, length_m] metres.

    Built by :func:`arc_path`: a degree-5 B-spline ``p(u)`` and a degree-5 interpolant
    ``u(s)`` of its arc-length parameter, so ``p(u(s))`` is C⁴ and moves at unit speed.
    """

    curve: BSpline
    u_of_s: BSpline
    length_m: float

    def at(self, s_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Positions (N, 3), unit tangents dp/ds (N, 3) and curvature vectors d²p/ds² (N, 3)."""
        s = np.clip(np.asarray(s_m, dtype=np.float64), 0.0, self.length_m)
        u = self.u_of_s(s)
        du = self.u_of_s.derivative(1)(s)
        ddu = self.u_of_s.derivative(2)(s)
        d1 = self.curve.derivative(1)(u)
        d2 = self.curve.derivative(2)(u)
        p = self.curve(u)
        return p, d1 * du[:, None], d2 * (du**2)[:, None] + d1 * ddu[:, None]


def arc_path(polyline: ArrayLike, *, corner_m: float, degree: int = 5) -> ArcPath:
    """A C⁴ curve that starts and ends on the polyline's end points and rounds its corners over
    about ``corner_m``, parameterised by arc length.

    The polyline (K, 3) is densified to control points ``corner_m`` apart and used as the control
    polygon of a clamped B-spline: on straight runs the curve follows the polyline, at a corner
    it cuts inside by ~``corner_m / 6``, like a robot's local planner. The arc length is
    integrated densely and ``u(s)`` interpolated by a quintic spline (a smooth, monotonic
    function, so the interpolant is exact to ~1e-9 and keeps the composition smooth).
    """
    from scipy.interpolate import BSpline, make_interp_spline

    ctrl = densify(_dedupe(polyline), corner_m)
    if len(ctrl) < 2:
        # a single waypoint: a 1 mm stub, so there is a heading; the platform stands still
        ctrl = np.concatenate([ctrl, ctrl + np.array([1e-3, 0.0, 0.0])])
    k = min(degree, len(ctrl) - 1)
    inner = np.linspace(0.0, 1.0, len(ctrl) - k + 1)
    knots = np.concatenate([np.zeros(k), inner, np.ones(k)])
    curve = BSpline(knots, ctrl, k)
    u = np.linspace(0.0, 1.0, 64 * len(ctrl) + 1)
    speed = np.linalg.norm(curve.derivative(1)(u), axis=1)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))])
    u_of_s = make_interp_spline(s, u, k=5)
    return ArcPath(curve, u_of_s, float(s[-1]))


def _dedupe(polyline: ArrayLike) -> FloatArray:
    p = np.asarray(polyline, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        msg = "a route needs at least one waypoint; the scene's route_waypoints() returned none"
        raise InputError(msg)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9])
    result: FloatArray = p[keep]
    return result


def heading_frames(tangent: ArrayLike) -> FloatArray:
    """Rotations (N, 3, 3) with x along the horizontal part of ``tangent`` (N, 3) and z up."""
    d = np.asarray(tangent, dtype=np.float64).copy()
    d[:, 2] = 0.0
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where(norm > 1e-12, d / np.where(norm > 1e-12, norm, 1.0), [1.0, 0.0, 0.0])
    R = np.zeros((len(d), 3, 3))
    R[:, :, 0] = d
    R[:, 0, 1] = -d[:, 1]
    R[:, 1, 1] = d[:, 0]
    R[:, 2, 2] = 1.0
    return R


def rpy_matrix(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (N, 3, 3) from angles in radians (N,)."""
    r, p, y = (np.asarray(a, dtype=np.float64).reshape(-1) for a in (roll, pitch, yaw))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    R = np.empty((r.size, 3, 3))
    R[:, 0, 0] = cy * cp
    R[:, 0, 1] = cy * sp * sr - sy * cr
    R[:, 0, 2] = cy * sp * cr + sy * sr
    R[:, 1, 0] = sy * cp
    R[:, 1, 1] = sy * sp * sr + cy * cr
    R[:, 1, 2] = sy * sp * cr - cy * sr
    R[:, 2, 0] = -sp
    R[:, 2, 1] = cp * sr
    R[:, 2, 2] = cp * cr
    return R


def _T(R: FloatArray, p: FloatArray) -> FloatArray:
    T = np.zeros((len(p), 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = p
    T[:, 3, 3] = 1.0
    return T


def lawnmower_lines(
    waypoints: ArrayLike, *, spacing_m: float
) -> tuple[FloatArray, FloatArray, float]:
    """A boustrophedon over the bounding rectangle of ``waypoints`` (K, 3) in the xy plane.

    Lines run along the main axis of the first leg (the longer side for two corners),
    ``spacing_m`` apart (at least two, the outer
    ones on its edges). Returns the turn points (M, 3) at the waypoints' mean height, the unit
    along-line direction (3,), and the rectangle's width across the lines.
    """
    p = np.asarray(waypoints, dtype=np.float64).reshape(-1, 3)
    lo, hi = p[:, :2].min(axis=0), p[:, :2].max(axis=0)
    size = hi - lo
    # along the first leg's main axis: a scene that gives its own lanes keeps their direction;
    # for two corners of an area that is the rectangle's longer side
    first = np.abs(p[1, :2] - p[0, :2]) if len(p) > 1 else size
    along = 0 if first[0] >= first[1] else 1
    across = 1 - along
    width = float(size[across])
    n_lines = max(2, math.ceil(width / spacing_m - 1e-9) + 1) if width > 0 else 1
    offsets = np.linspace(lo[across], hi[across], n_lines)
    z = float(p[:, 2].mean())
    turns = []
    for i, c in enumerate(offsets):
        ends = (lo[along], hi[along]) if i % 2 == 0 else (hi[along], lo[along])
        for e in ends:
            q = np.empty(3)
            q[along], q[across], q[2] = e, c, z
            turns.append(q)
    direction = np.zeros(3)
    direction[along] = 1.0
    return np.asarray(turns), direction, width


# ----------------------------------------------------------------------------------------------
# platforms


@dataclass(frozen=True, eq=False)
class _RouteMotion:
    """Travel along ``path`` from rest to rest in ``duration_s``: ``s(t) = length · w(t)``."""

    path: ArcPath
    duration_s: float
    ramp_s: float

    def travel(
        self, t_s: ArrayLike
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """At times t (N,): position, unit tangent, acceleration (all (N, 3)), speed (N,) and
        the fraction of cruise speed (N,), which fades gait motions in and out."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        w, rate, acc = ramp_warp(t, duration_s=self.duration_s, ramp_s=self.ramp_s)
        L = self.path.length_m
        p, tangent, curvature = self.path.at(L * w)
        speed = L * rate
        accel = curvature * (speed**2)[:, None] + tangent * (L * acc)[:, None]
        cruise = L / (self.duration_s - min(self.ramp_s, self.duration_s / 2.0))
        return p, tangent, accel, speed, speed / cruise


@dataclass(frozen=True, eq=False)
class GroundRoute(_RouteMotion):
    """A ground robot following a smoothed route, heading along it; see the module docstring."""

    base_height_m: float = 0.45
    gait_bob_m: float = 0.0
    gait_bob_hz: float = 1.6
    name: str = "ground_route"
    capture_times_s: tuple[float, ...] = ()
    gait_roll_deg: float = 0.0
    gait_pitch_deg: float = 0.0

    def pose(self, t_s: ArrayLike) -> FloatArray:
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        p, tangent, _, _, moving = self.travel(t)
        w = 2.0 * math.pi * self.gait_bob_hz * t
        bob = self.gait_bob_m * moving * np.sin(w)
        p[:, 2] += self.base_height_m + bob
        R = heading_frames(tangent)
        if self.gait_roll_deg or self.gait_pitch_deg:
            roll = math.radians(self.gait_roll_deg) * moving * np.sin(0.5 * w)
            pitch = math.radians(self.gait_pitch_deg) * moving * np.cos(w)
            R = R @ rpy_matrix(roll, pitch, np.zeros_like(roll))
        return _T(R, p)


@dataclass(frozen=True, eq=False)
class HandheldWalk(_RouteMotion):
    """A person walking the route with the rig; see the module docstring.

    phases: 5 random phases (bob, sway, roll, pitch, yaw wobble), radians.
    """

    height_m: float = 1.4
    step_hz: float = 1.8
    bob_m: float = 0.02
    sway_m: float = 0.015
    wobble_rad: float = 0.026
    phases: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    name: str = "handheld_walk"
    capture_times_s: tuple[float, ...] = ()

    def pose(self, t_s: ArrayLike) -> FloatArray:
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        p, tangent, _, _, moving = self.travel(t)
        R_heading = heading_frames(tangent)
        w_step = 2.0 * math.pi * self.step_hz * t
        w_stride = 0.5 * w_step
        ph = self.phases
        # each step lifts the body once; each stride (two steps) sways it left and right
        p[:, 2] += self.height_m + self.bob_m * moving * np.sin(w_step + ph[0])
        p += (self.sway_m * moving * np.sin(w_stride + ph[1]))[:, None] * R_heading[:, :, 1]
        a = self.wobble_rad * moving
        R_hand = rpy_matrix(
            a * np.sin(w_stride + ph[2]),
            0.7 * a * np.sin(w_step + ph[3]),
            a * np.sin(w_stride + ph[4]),
        )
        return _T(R_heading @ R_hand, p)


@dataclass(frozen=True, eq=False)
class DroneLawnmower:
    """A multirotor flying a lawnmower at constant heading; see the module docstring.

    It flies the straight legs between the turn points ``turns`` (M, 3) as a waypoint mission
    does, each leg a minimum-jerk move from hover to hover that peaks at ``speed_m_s``, leg i
    starting at ``leg_start_s[i]``. Its attitude follows the thrust it needs: body z along
    ``a + g ẑ`` (a multirotor tilts into its accelerations), x as close to the fixed
    ``heading`` as that allows.
    """

    turns: FloatArray
    leg_start_s: FloatArray
    duration_s: float
    heading: tuple[float, float, float]
    line_spacing_m: float
    speed_m_s: float
    name: str = "drone_lawnmower"
    capture_times_s: tuple[float, ...] = ()

    def pose(self, t_s: ArrayLike) -> FloatArray:
        t = np.clip(np.atleast_1d(np.asarray(t_s, dtype=np.float64)), 0.0, self.duration_s)
        n_legs = len(self.turns) - 1
        if n_legs == 0:
            p = np.repeat(self.turns[:1], len(t), axis=0)
            return _T(heading_frames(np.repeat([self.heading], len(t), axis=0)), p)
        i = np.clip(np.searchsorted(self.leg_start_s, t, side="right") - 1, 0, n_legs - 1)
        start = self.leg_start_s[i]
        span = self.leg_start_s[i + 1] - start
        s, _, dds = smootherstep((t - start) / span)
        delta = self.turns[i + 1] - self.turns[i]
        p = self.turns[i] + delta * s[:, None]
        accel = delta * (dds / span**2)[:, None]
        thrust = accel + np.array([0.0, 0.0, GRAVITY_M_S2])
        z_b = thrust / np.linalg.norm(thrust, axis=1, keepdims=True)
        x_ref = np.asarray(self.heading, dtype=np.float64)
        x_b = x_ref - (z_b @ x_ref)[:, None] * z_b
        x_b /= np.linalg.norm(x_b, axis=1, keepdims=True)
        y_b = np.cross(z_b, x_b)
        return _T(np.stack([x_b, y_b, z_b], axis=2), p)


@dataclass(frozen=True, eq=False)
class StopAndCapture:
    """Stops at capture points, with random shifts between captures; see the module docstring.

    stops: (S, 4) x, y, z, yaw of base_link at each stop; starts_s: (S,) when the platform
        arrives at each stop; the move to stop i+1 takes ``moves_s[i]`` after a dwell.
    """

    stops: FloatArray
    arrive_s: FloatArray
    leave_s: FloatArray
    capture_times_s: tuple[float, ...]
    duration_s: float
    capture_point: tuple[int, ...] = field(default=())  # capture point index of each stop
    name: str = "stop_and_capture"

    def pose(self, t_s: ArrayLike) -> FloatArray:
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        # the stop whose dwell (or the move after it) holds t
        i = np.clip(np.searchsorted(self.arrive_s, t, side="right") - 1, 0, len(self.stops) - 1)
        j = np.minimum(i + 1, len(self.stops) - 1)
        leave = self.leave_s[i]
        span = np.maximum(self.arrive_s[j] - leave, 1e-9)
        s, _, _ = smootherstep(np.where(j > i, (t - leave) / span, 0.0))
        a, b = self.stops[i], self.stops[j]
        q = a + (b - a) * s[:, None]
        R = rpy_matrix(np.zeros(len(t)), np.zeros(len(t)), q[:, 3])
        return _T(R, q[:, :3])


# ----------------------------------------------------------------------------------------------
# constructors


def ground_route(waypoints: ArrayLike, config: PlatformConfig | None = None) -> GroundRoute:
    """A ground robot on the route through ``waypoints`` (K, 3): floor points, map frame."""
    cfg = config or PlatformConfig()
    path = arc_path(waypoints, corner_m=cfg.corner_m)
    duration = _route_duration(path, cfg.ground_speed_m_s, cfg.ramp_s)
    return GroundRoute(
        path,
        duration,
        cfg.ramp_s,
        base_height_m=cfg.base_height_m,
        gait_bob_m=cfg.gait_bob_m,
        gait_bob_hz=cfg.gait_bob_hz,
        gait_roll_deg=cfg.gait_roll_deg,
        gait_pitch_deg=cfg.gait_pitch_deg,
    )


def handheld_walk(
    waypoints: ArrayLike, config: PlatformConfig | None = None, *, rng: np.random.Generator
) -> HandheldWalk:
    """A person walking through ``waypoints`` (K, 3): floor points, map frame."""
    cfg = config or PlatformConfig()
    path = arc_path(waypoints, corner_m=cfg.corner_m)
    duration = _route_duration(path, cfg.walk_speed_m_s, cfg.ramp_s)
    phases = tuple(float(x) for x in rng.uniform(0.0, 2.0 * math.pi, 5))
    return HandheldWalk(
        path,
        duration,
        cfg.ramp_s,
        height_m=cfg.walk_height_m,
        step_hz=cfg.step_hz,
        bob_m=cfg.bob_m,
        sway_m=cfg.sway_m,
        wobble_rad=math.radians(cfg.wobble_deg),
        phases=phases,
    )


def drone_lawnmower(
    waypoints: ArrayLike,
    config: PlatformConfig | None = None,
    *,
    footprint_fov_deg: tuple[float, float],
    frame_rate_hz: float,
) -> DroneLawnmower:
    """A lawnmower survey over the bounding rectangle of ``waypoints`` (K, 3; their mean z is the
    surface), at ``altitude_m`` above it.

    footprint_fov_deg: (across-track, along-track) field of view of the nadir camera that sets
        the overlaps; frame_rate_hz: its frame rate.
    Line spacing = footprint width × (1 − side overlap); speed ≤ footprint length × (1 − forward
    overlap) × frame rate, so consecutive frames overlap by at least ``forward_overlap``.
    """
    cfg = config or PlatformConfig()
    across_m = 2.0 * cfg.altitude_m * math.tan(math.radians(footprint_fov_deg[0]) / 2.0)
    along_m = 2.0 * cfg.altitude_m * math.tan(math.radians(footprint_fov_deg[1]) / 2.0)
    spacing = across_m * (1.0 - cfg.side_overlap)
    speed = min(cfg.drone_speed_m_s, along_m * (1.0 - cfg.forward_overlap) * frame_rate_hz)
    turns, heading, _ = lawnmower_lines(waypoints, spacing_m=spacing)
    turns[:, 2] += cfg.altitude_m
    # a min-jerk leg peaks at 1.875 x its mean speed: T = 1.875 L / v_peak
    legs_m = np.linalg.norm(np.diff(turns, axis=0), axis=1)
    leg_s = np.maximum(1.875 * legs_m / speed, 1.0)
    starts = np.concatenate([[0.0], np.cumsum(leg_s)])
    return DroneLawnmower(
        turns,
        starts,
        float(starts[-1]),
        heading=(float(heading[0]), float(heading[1]), float(heading[2])),
        line_spacing_m=spacing,
        speed_m_s=speed,
    )


def stop_and_capture(
    capture_points: ArrayLike,
    config: PlatformConfig | None = None,
    *,
    rng: np.random.Generator,
    yaw_rad: float = 0.0,
) -> StopAndCapture:
    """Stop ``captures_per_point`` times at each of ``capture_points`` (K, 3; z is base_link's
    height), turning through that many equal angles (the rotation platform's, STF-Inspector
    Table 2), with a random shift and heading error before each capture.

    The rotation platform turns the sensor hub; here base_link turns (the AGV is
    omnidirectional), which gives the sensors the same poses. Capture j at point k faces
    ``yaw_rad + 2π j / captures_per_point`` plus the random error.
    """
    cfg = config or PlatformConfig()
    points = np.asarray(capture_points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        msg = "stop_and_capture needs at least one capture point; the scene gave none"
        raise InputError(msg)
    n = cfg.captures_per_point
    stops, owner = [], []
    for k, point in enumerate(points):
        for j in range(n):
            # uniform in the disk of radius shift_m, plus the mast's own jitter
            radius = cfg.shift_m * math.sqrt(float(rng.uniform()))
            angle = float(rng.uniform(0.0, 2.0 * math.pi))
            jitter = np.append(rng.uniform(-cfg.mast_jitter_m, cfg.mast_jitter_m, 2), 0.0)
            error = math.radians(float(rng.uniform(-cfg.shift_yaw_deg, cfg.shift_yaw_deg)))
            shift = np.array([radius * math.cos(angle), radius * math.sin(angle), 0.0])
            xyz = point + shift + jitter
            stops.append([*xyz, yaw_rad + 2.0 * math.pi * j / n + error])
            owner.append(k)
    stop_arr = np.asarray(stops)
    arrive, leave, captures = [], [], []
    t = 0.0
    for i in range(len(stop_arr)):
        if i > 0:
            dist = float(np.linalg.norm(stop_arr[i, :3] - stop_arr[i - 1, :3]))
            turn = abs(float(stop_arr[i, 3] - stop_arr[i - 1, 3]))
            # a min-jerk move peaks at 1.875 x its mean rate; a short shift still takes 1 s
            t += max(1.0, dist / cfg.move_speed_m_s, turn / math.radians(cfg.turn_rate_deg_s))
        arrive.append(t)
        captures.append(t + cfg.settle_s)
        t += cfg.dwell_s
        leave.append(t)
    return StopAndCapture(
        stop_arr,
        np.asarray(arrive),
        np.asarray(leave),
        tuple(captures),
        t,
        tuple(owner),
    )


def _route_duration(path: ArcPath, speed_m_s: float, ramp_s: float) -> float:
    """Time to travel ``path`` at cruise ``speed_m_s`` with the start and stop ramps."""
    travel_s = path.length_m / speed_m_s
    if travel_s < 1e-6:
        return max(2.0 * ramp_s, 1.0)
    # the warp's cruise rate is 1 / (duration - ramp)
    return travel_s + min(ramp_s, travel_s)
