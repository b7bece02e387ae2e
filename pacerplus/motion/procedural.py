"""Procedural pedestrian locomotion along a 2D path, with gestures layered on top.

Pipeline (all kinematic, at the clip rate):
1. root plan: the path is smoothed and walked at a speed profile (acceleration-limited, stops,
   deceleration to stand at the end);
2. gait: a step phase advancing at a speed-dependent cadence drives a footstep state machine
   (walking off from standing: GAIT_INITIATION s of double support while the body gets going,
   then a first step at the cadence of the speed ahead, so the centre of mass leads the stance foot);
   each foot is planted (fixed on the terrain, with heel-strike and heel-off rolls about the heel
   and the toe joint) or swinging (minimum-jerk from lift-off to the planned landing, cleared over
   the terrain ahead); landings avoid straddling curb edges and pitch with the slope;
3. pelvis: sway, bounce, yaw and obliquity oscillation, forward lean, lean into turns; its height
   follows the terrain under the feet and is capped so every planted foot stays reachable;
4. legs by two-bone IK onto the planned ankle poses (so planted feet do not slide); spine
   counter-rotation, head stabilisation, arm swing opposite to the legs;
5. gestures (motion/gestures.py) replace their joints inside their time windows.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d, minimum_filter1d
from scipy.spatial.transform import Rotation

from pacerplus.core.config import load_yaml_file
from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.motion.gestures import Gesture, apply_gestures
from pacerplus.motion.ik import LEGS, solve_two_bone_batch
from pacerplus.core.rotations import from_scipy, slerp, to_scipy
from pacerplus.body.skeleton import SKELETON, a_pose_local_quat, centre_of_mass, fk_numpy, standing_root_height

HeightFn = Callable[[np.ndarray], np.ndarray]
GRAVITY = 9.81
SIDES = ("L", "R")


@dataclass(frozen=True)
class Style:
    """Per-person gait variation (sampled from the seed unless given)."""

    cadence_scale: float = 1.0  # steps/s multiplier (step length = speed / cadence)
    arm_swing: float = 1.0  # arm swing amplitude multiplier
    sway: float = 0.025  # lateral pelvis sway amplitude at walking speed (m)
    bounce: float = 0.012  # vertical pelvis oscillation at walking speed (m)
    lean: float = 0.04  # forward pelvis pitch at rest (rad); grows with speed
    knee_drop: float = 0.012  # pelvis lowered below straight-leg standing while walking (m)
    stance_width: float = 0.09  # half distance between the feet (m)
    toe_out: float = 0.10  # feet turned outwards (rad)
    elbow_bend: float = 0.25  # elbow flexion while walking (rad)
    clearance: float = 0.07  # swing foot lift above the straight path (m)
    head_pitch: float = 0.0  # head pitch, positive down (rad)

    @classmethod
    def sample(cls, rng: np.random.Generator) -> "Style":
        return cls(
            cadence_scale=float(rng.uniform(0.92, 1.08)),
            arm_swing=float(rng.uniform(0.6, 1.4)),
            sway=float(rng.uniform(0.015, 0.035)),
            bounce=float(rng.uniform(0.008, 0.016)),
            lean=float(rng.uniform(0.0, 0.08)),
            knee_drop=float(rng.uniform(0.005, 0.025)),
            stance_width=float(rng.uniform(0.08, 0.11)),
            toe_out=float(rng.uniform(0.04, 0.18)),
            elbow_bend=float(rng.uniform(0.15, 0.45)),
            clearance=float(rng.uniform(0.06, 0.09)),
            head_pitch=float(rng.uniform(-0.05, 0.15)),
        )


@dataclass(frozen=True)
class Stop:
    """Stand still from time t (s, clip time) for `duration` s (decelerating from t)."""

    t: float
    duration: float


@dataclass
class PedestrianSpec:
    path: list[tuple[float, float]]  # world xy waypoints (m); one point = standing
    speed: float = 1.3  # cruise speed (m/s), 0..3.5
    gestures: list[Gesture] = field(default_factory=list)
    stops: list[Stop] = field(default_factory=list)
    seed: int = 0
    duration: float | None = None  # s; default: until the path end is reached, plus end_hold
    end_hold: float = 1.0  # s of standing after reaching the end (when duration is None)
    t0: float = 0.0  # time of the first frame (s)
    fps: float = 30.0
    start_speed: float | None = None  # speed at t0 (default: cruise speed, already walking)
    accel: float = 1.0  # speed change limit (m/s^2)
    heading: float | None = None  # facing (rad) when the path has no direction
    style: Style | None = None  # None: sampled from the seed

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "spec") -> "PedestrianSpec":
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise InputError(f"{source}: unknown keys {sorted(unknown)}; expected some of {sorted(names)}")
        if "path" not in d:
            raise InputError(f"{source}: 'path' (a list of [x, y] waypoints) is required")
        try:
            path = [(float(p[0]), float(p[1])) for p in d["path"]]
        except (TypeError, IndexError, ValueError) as exc:
            raise InputError(f"{source}: 'path' must be a list of [x, y] pairs") from exc
        if not path:
            raise InputError(f"{source}: 'path' is empty")
        kw = {k: v for k, v in d.items() if k not in ("path", "gestures", "stops", "style")}
        gestures = [Gesture.from_dict(g, f"{source}: gestures[{i}]") for i, g in enumerate(d.get("gestures", []) or [])]
        try:
            stops = [Stop(float(s["t"]), float(s["duration"])) for s in d.get("stops", []) or []]
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{source}: each stop needs 't' and 'duration' (s)") from exc
        style = None
        if d.get("style") is not None:
            snames = {f.name for f in fields(Style)}
            if set(d["style"]) - snames:
                raise InputError(f"{source}: unknown style keys {sorted(set(d['style']) - snames)}")
            style = Style(**{k: float(v) for k, v in d["style"].items()})
        spec = cls(path=path, gestures=gestures, stops=stops, style=style, **kw)
        if not 0.0 <= float(spec.speed) <= 3.5:
            raise InputError(f"{source}: speed must be in [0, 3.5] m/s, got {spec.speed}")
        return spec

    @classmethod
    def from_yaml(cls, path: str | Path) -> "PedestrianSpec":
        path = Path(path)
        if not path.exists():
            raise InputError(f"{path}: file not found")
        data = load_yaml_file(path, "motion spec")
        if not isinstance(data, dict):
            raise InputError(f"{path}: expected a mapping with 'path', 'speed', 'gestures', ...")
        return cls.from_dict(data, str(path))

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["path"] = [list(p) for p in self.path]
        return d


# ---------------------------------------------------------------------------------------------
# Gait parameters as functions of speed


def cadence(v: float, style: Style) -> float:
    """Steps per second."""
    return style.cadence_scale * (1.0 + 0.62 * min(max(v, 0.0), 3.5))


def run_blend(v: float) -> float:
    """0 = walking, 1 = running."""
    return float(np.clip((v - 1.9) / 0.6, 0.0, 1.0))


def swing_steps(v: float) -> float:
    """Swing duration in steps (a foot swings 40 % of the cycle walking, 65 % running)."""
    return 0.86 + 0.44 * run_blend(v)


def running_bounce(phases: np.ndarray, speed: np.ndarray, style: Style) -> np.ndarray:
    """[T] vertical root offset of a running gait from its touchdown height (m), 0 when walking.

    Physically consistent in the vertical: ballistic flight between stances (take-off speed
    v0 = g t_flight / 2, rising g t_flight^2 / 8), and a half-sine compression in stance of depth
    A = v0 t_stance / pi, so the height and its rate are continuous at touchdown and take-off and
    the stance impulse carries the body weight over the whole cycle. A step starts at a strike
    (integer phase); the striking foot stands for `2 - swing_steps` steps.
    """
    step = 1.0 / np.array([cadence(x, style) for x in speed])
    duty = 2.0 - np.array([swing_steps(x) for x in speed])  # stance per step; >= 1: no flight
    t_flight = np.maximum(1.0 - duty, 0.0) * step
    v0 = 0.5 * GRAVITY * t_flight
    depth = v0 * duty * step / np.pi
    u = phases - np.floor(phases)
    stance = u < duty
    tau = (u - duty) * step
    return np.where(stance, -depth * np.sin(np.pi * np.clip(u / np.maximum(duty, 1e-9), 0.0, 1.0)),
                    v0 * tau - 0.5 * GRAVITY * tau * tau)


def _running_height(z_nom: np.ndarray, cap: np.ndarray, bounce: np.ndarray, speed: np.ndarray, style: Style,
                    fps: float) -> np.ndarray:
    """[T] root height of a run: a touchdown height held over each step plus `bounce`.

    The touchdown height is the nominal one, lowered where a planted foot would be out of reach
    anywhere within a step of the frame (`cap`: highest root with the planted ankles reachable).
    """
    room = np.where(np.isfinite(cap), cap - bounce, np.inf)
    window = max(3, int(round(fps / cadence(float(np.median(speed)), style))))
    base = np.minimum(z_nom, minimum_filter1d(room, window, mode="nearest"))
    base = gaussian_filter1d(base, 0.25 * window, mode="nearest")
    return np.minimum(base + bounce, cap)


def _smoothstep(u: np.ndarray | float) -> np.ndarray | float:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


# ---------------------------------------------------------------------------------------------
# 1. Root plan


@dataclass
class RootPlan:
    times: np.ndarray  # [T] s (relative to t0; may start negative for the warm-up)
    xy: np.ndarray  # [T, 2]
    heading: np.ndarray  # [T] rad
    speed: np.ndarray  # [T] m/s
    yaw_rate: np.ndarray  # [T] rad/s

    def at(self, t: float) -> tuple[np.ndarray, float, float]:
        """Root xy, heading and speed at time t (clamped to the plan)."""
        k = float(np.interp(t, self.times, np.arange(len(self.times))))
        i = int(np.floor(k))
        i1 = min(i + 1, len(self.times) - 1)
        w = k - i
        xy = (1 - w) * self.xy[i] + w * self.xy[i1]
        dh = np.angle(np.exp(1j * (self.heading[i1] - self.heading[i])))
        return xy, float(self.heading[i] + w * dh), float((1 - w) * self.speed[i] + w * self.speed[i1])


def _smooth_path(path: list[tuple[float, float]], ds: float = 0.02, corner_radius: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Dense points [N,2] along the polyline with rounded corners, and their arc length [N]."""
    pts = np.asarray(path, float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1) if len(pts) > 1 else np.zeros(0)
    keep = np.concatenate([[True], seg > 1e-6]) if len(pts) > 1 else np.array([True])
    pts = pts[keep]
    if len(pts) < 2:
        return pts[:1], np.zeros(1)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    n = max(2, int(np.ceil(s[-1] / ds)) + 1)
    sd = np.linspace(0.0, s[-1], n)
    dense = np.stack([np.interp(sd, s, pts[:, 0]), np.interp(sd, s, pts[:, 1])], axis=1)
    sigma = corner_radius / (s[-1] / (n - 1))
    if len(pts) > 2:
        sm = gaussian_filter1d(dense, sigma, axis=0, mode="nearest")
        sm[0], sm[-1] = dense[0], dense[-1]
        dense = sm
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    return dense, arc


MAX_YAW_RATE = 2.5  # rad/s: fastest turn of the body heading
LATERAL_ACCEL = 1.2  # m/s^2: corners are taken at v <= sqrt(LATERAL_ACCEL / curvature)
MIN_CORNER_SPEED = 0.3  # m/s: even a U-turn keeps moving
MAX_FOOT_TWIST = 0.9  # rad between a planted foot's yaw and the body heading before the foot pivots
# Walking off from standing (gait initiation): both feet stay down for GAIT_INITIATION s while the
# pelvis, and with it the centre of mass, starts moving (gait-initiation studies put this
# anticipatory phase at roughly 0.3-0.6 s before the swing foot leaves the ground); the first
# step then swings at the cadence of the speed INITIATION_LOOKAHEAD s ahead, not of the slow start
# (that swing takes 0.7 s and lands as a lunge). A foot lifted at once leaves the centre of mass
# 9 cm behind the stance foot at 0.2 m/s, a start no ankle torque can follow: the simulated
# stop-and-go lagged and backtracked there (docs/stages/simulate.md).
GAIT_INITIATION = 0.35
INITIATION_LOOKAHEAD = 0.5


def _corner_speed_limit(dense: np.ndarray, arc: np.ndarray, accel: float) -> np.ndarray:
    """[N] speed allowed at each dense path point: the curvature limit, reached with `accel` braking."""
    d = np.gradient(dense, axis=0)
    th = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    ds = np.maximum(np.gradient(arc), 1e-9)
    kappa = gaussian_filter1d(np.abs(np.gradient(th) / ds), 3.0, mode="nearest")
    v = np.maximum(np.sqrt(LATERAL_ACCEL / np.maximum(kappa, 1e-6)), MIN_CORNER_SPEED)
    for i in range(len(v) - 2, -1, -1):  # brake in time for what comes
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2.0 * accel * (arc[i + 1] - arc[i])))
    return v


def _rate_limited(angle: np.ndarray, max_step: float) -> np.ndarray:
    out = np.array(angle, float)
    for k in range(1, len(out)):
        out[k] = out[k - 1] + np.clip(out[k] - out[k - 1], -max_step, max_step)
    return out


def plan_root(spec: PedestrianSpec, warmup: float = 2.0) -> tuple[RootPlan, int]:
    """The root plan sampled at spec.fps, with `warmup` s of straight approach before t = 0.

    Returns the plan and the number of warm-up frames.
    """
    dt = 1.0 / spec.fps
    dense, arc = _smooth_path(spec.path)
    length = float(arc[-1])
    v_cruise = float(spec.speed) if length > 0 else 0.0
    v = float(spec.start_speed if spec.start_speed is not None else v_cruise) if length > 0 else 0.0
    if length > 0:
        d0 = dense[min(5, len(dense) - 1)] - dense[0]
        h0 = float(np.arctan2(d0[1], d0[0]))
    else:
        h0 = float(spec.heading or 0.0)
    v_allow = _corner_speed_limit(dense, arc, spec.accel) if length > 0 else np.zeros(1)
    s = 0.0
    times, ss, vs = [], [], []
    max_t = spec.duration if spec.duration is not None else 600.0
    t = 0.0
    done_at = None
    while t <= max_t + 1e-9:
        times.append(t)
        ss.append(s)
        vs.append(v)
        target = v_cruise
        for stop in spec.stops:
            if stop.t <= t < stop.t + stop.duration:
                target = 0.0
        target = min(target, np.sqrt(max(2.0 * spec.accel * (length - s) - 0.02, 0.0)))
        if length > 0:
            target = min(target, float(np.interp(s, arc, v_allow)))
        v = float(np.clip(target, v - spec.accel * dt, v + spec.accel * dt))
        s = min(s + v * dt, length)
        if spec.duration is None and done_at is None and (length - s < 0.02 or length == 0) and v < 1e-3:
            done_at = t
        if done_at is not None and t >= done_at + spec.end_hold:
            break
        t += dt
    times = np.array(times)
    ss = np.array(ss)
    vs = np.array(vs)
    if length > 0:
        xy = np.stack([np.interp(ss, arc, dense[:, 0]), np.interp(ss, arc, dense[:, 1])], axis=1)
        ahead = np.stack([np.interp(ss + 0.05, arc, dense[:, 0]), np.interp(ss + 0.05, arc, dense[:, 1])], axis=1)
        behind = np.stack([np.interp(ss - 0.05, arc, dense[:, 0]), np.interp(ss - 0.05, arc, dense[:, 1])], axis=1)
        d = ahead - behind
        heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    else:
        xy = np.repeat(dense[:1], len(times), axis=0)
        heading = np.full(len(times), h0)
    heading = _rate_limited(gaussian_filter1d(heading, 2.0, mode="nearest"), MAX_YAW_RATE * dt)
    # warm-up: walk straight into the start at the start speed
    nw = int(round(warmup * spec.fps))
    tw = -np.arange(nw, 0, -1) * dt
    fwd0 = np.array([np.cos(heading[0]), np.sin(heading[0])])
    xy_w = xy[0] + fwd0[None] * (vs[0] * tw)[:, None]
    times = np.concatenate([tw, times])
    xy = np.concatenate([xy_w, xy])
    heading = np.concatenate([np.full(nw, heading[0]), heading])
    vs = np.concatenate([np.full(nw, vs[0]), vs])
    yaw_rate = gaussian_filter1d(np.gradient(heading, dt), 3.0, mode="nearest")
    return RootPlan(times, xy, heading, vs, yaw_rate), nw


# ---------------------------------------------------------------------------------------------
# 2. Feet


@dataclass(frozen=True)
class FootGeometry:
    sole: float  # ankle joint height above the sole (flat foot)
    heel: np.ndarray  # heel contact point in the ankle frame
    toe: np.ndarray  # toe joint in the ankle frame
    ball: np.ndarray  # heel-off pivot on the sole under the ball of the foot (ankle frame)
    length_back: float  # sole extent behind the ankle (m)
    length_front: float  # sole extent ahead of the ankle (m)


def _foot_geometry(side: str) -> FootGeometry:
    a = SKELETON.index(f"{side}_Ankle")
    t = SKELETON.index(f"{side}_Toe")
    ab = SKELETON.geoms[a]["box"]
    tb = SKELETON.geoms[t]["box"]
    toe = SKELETON.offsets[t]
    bottom_a = ab["pos"][2] - ab["size"][2]
    bottom_t = toe[2] + tb["pos"][2] - tb["size"][2]
    sole = -min(bottom_a, bottom_t)
    heel = np.array([ab["pos"][0] - ab["size"][0], ab["pos"][1], bottom_a])
    ball = np.array([ab["pos"][0] + ab["size"][0] - 0.005, ab["pos"][1], bottom_a])  # near the front edge of the sole
    return FootGeometry(sole, heel, toe, ball, -heel[0], toe[0] + tb["pos"][0] + tb["size"][0])


FEET = {s: _foot_geometry(s) for s in SIDES}


@dataclass
class Footstep:
    ankle: np.ndarray  # flat planted ankle position (3)
    yaw: float
    pitch: float  # slope pitch (rad, positive = toe down)
    ground: float  # ground height under the foot


@dataclass
class FootState:
    side: str
    next_strike: int
    planted: Footstep
    strike_phase: float = -10.0  # phase of the last landing
    lift_at: float | None = None  # phase of the next lift-off, fixed at landing (None: from the current speed)
    swinging: bool = False
    lift_phase: float = 0.0
    lift_ankle: np.ndarray | None = None
    lift_rot: Rotation | None = None
    lift_toe_angle: float = 0.0
    target: Footstep | None = None


@dataclass
class FootPose:
    ankle: np.ndarray  # [3]
    rot: Rotation  # ankle body world rotation
    toe_angle: float  # toe local flexion about y (rad)
    stance: bool  # planted (fixed on the ground)
    ground: float  # support ground height
    reach_limited: bool = False  # the pelvis must keep this ankle reachable (planted or just lifted)


def _flat_rot(yaw: float, pitch: float) -> Rotation:
    return Rotation.from_euler("ZY", [yaw, pitch])


def _ground(height: HeightFn, xy: np.ndarray) -> np.ndarray:
    return np.asarray(height(np.asarray(xy, float)), float)


def place_foot(side: str, xy: np.ndarray, yaw: float, height: HeightFn, max_shift: float = 0.3, margin: float = 0.04) -> Footstep:
    """A planted footstep near xy: shifted along the foot so it does not straddle an edge (keeping
    `margin` m of flat ground around the sole); pitched with the slope."""
    geo = FEET[side]
    fwd = np.array([np.cos(yaw), np.sin(yaw)])
    offsets = np.linspace(-geo.length_back - margin, geo.length_front + margin, 8)
    best = None
    for shift in [0.0, *[s * d for d in np.arange(0.03, max_shift + 1e-9, 0.03) for s in (1, -1)]]:
        c = xy + fwd * shift
        pts = c[None] + offsets[:, None] * fwd[None]
        h = _ground(height, pts)
        coef = np.polyfit(offsets, h, 1)
        resid = float(np.abs(np.polyval(coef, offsets) - h).max())
        if resid < 0.008 and abs(coef[0]) < 0.5:
            best = (c, coef)
            break
        if best is None or resid < best[2]:
            best = (c, coef, resid)
    c, coef = best[0], best[1]
    pitch = -float(np.arctan(coef[0]))
    ground = float(np.polyval(coef, 0.0))
    ankle = np.array([c[0], c[1], ground + geo.sole / np.cos(pitch)])
    return Footstep(ankle, float(yaw), pitch, ground)


def _planted_pose(fs: FootState, phi: float, s_swing: float, roll: float, run: float) -> FootPose:
    geo = FEET[fs.side]
    p = fs.planted
    flat = _flat_rot(p.yaw, p.pitch)
    # heel strike: toe up, rolling about the heel onto the flat foot
    u_hs = (phi - fs.strike_phase) / 0.15
    beta = 0.25 * roll * (1 - run) * (1 - _smoothstep(u_hs)) if u_hs < 1 else 0.0
    # heel off: heel rising about the toe joint before lift-off
    lift_at = fs.lift_at if fs.lift_at is not None else fs.next_strike - s_swing
    u_ho = (phi - (lift_at - 0.3)) / 0.3
    alpha = 0.85 * roll * _smoothstep(u_ho) if u_ho > 0 else 0.0
    if beta > 0:
        rot = flat * Rotation.from_euler("y", -beta)
        heel_w = p.ankle + flat.apply(geo.heel)
        return FootPose(heel_w - rot.apply(geo.heel), rot, 0.0, True, p.ground)
    if alpha > 0:
        rot = flat * Rotation.from_euler("y", alpha)
        ball_w = p.ankle + flat.apply(geo.ball)
        return FootPose(ball_w - rot.apply(geo.ball), rot, -alpha, True, p.ground)
    return FootPose(p.ankle.copy(), flat, 0.0, True, p.ground)


def _landing_pose(target: Footstep, side: str, roll: float, run: float) -> tuple[np.ndarray, Rotation]:
    geo = FEET[side]
    flat = _flat_rot(target.yaw, target.pitch)
    beta = 0.25 * roll * (1 - run)
    rot = flat * Rotation.from_euler("y", -beta)
    heel_w = target.ankle + flat.apply(geo.heel)
    return heel_w - rot.apply(geo.heel), rot


def _swing_pose(fs: FootState, phi: float, height: HeightFn, clearance: float, roll: float, run: float) -> FootPose:
    geo = FEET[fs.side]
    tgt = fs.target
    assert tgt is not None and fs.lift_ankle is not None and fs.lift_rot is not None
    a1, r1 = _landing_pose(tgt, fs.side, roll, run)
    a0, r0 = fs.lift_ankle, fs.lift_rot
    u = float(np.clip((phi - fs.lift_phase) / max(fs.next_strike - fs.lift_phase, 1e-6), 0, 1))
    w = float(_smoothstep((u - 0.05) / 0.9))  # brief vertical lift/set-down at the ends, then a smooth sweep
    xy = (1 - w) * a0[:2] + w * a1[:2]
    z = (1 - w) * a0[2] + w * a1[2]
    # clear the terrain under the foot and just ahead of it (curbs)
    yaw = (1 - w) * fs.planted.yaw + w * tgt.yaw
    fwd = np.array([np.cos(yaw), np.sin(yaw)])
    probe = xy[None] + np.linspace(-geo.length_back, geo.length_front + 0.12, 6)[:, None] * fwd[None]
    env = float(_ground(height, probe).max()) + geo.sole + 0.01
    bump = np.sin(np.pi * min(1.0, u ** (1.0 - 0.4 * run))) ** 0.8  # running: the heel rises early, behind
    lift = clearance * (1 + 0.5 * run) * bump
    ahead = env if u < 0.9 else z  # rise over what lies ahead (curbs) until the set-down
    ramp = float(_smoothstep(u / 0.3))
    z = max(z, ramp * ahead + (1 - ramp) * z) + lift
    q = slerp(from_scipy(r0)[0], from_scipy(r1)[0], float(_smoothstep(u / 0.6)))  # toe-off pitch gone by mid-swing
    toe = fs.lift_toe_angle * (1 - float(_smoothstep(u / 0.5)))
    rot = to_scipy(q)[0]
    if 0.03 < u < 0.97:  # keep every corner of the (pitched) foot above the terrain under it
        corners = _foot_corners(fs.side, rot, toe)
        ground = _ground(height, xy[None] + corners[:, :2])
        z = max(z, float(np.max(ground - corners[:, 2])) + 0.005)
    return FootPose(np.array([xy[0], xy[1], z]), rot, toe, False, (1 - w) * fs.planted.ground + w * tgt.ground,
                    reach_limited=u < 0.3 or u > 0.75)


def _foot_corners(side: str, rot: Rotation, toe_angle: float) -> np.ndarray:
    """[16, 3] corners of the ankle and toe boxes relative to the ankle joint, for an ankle rotation and toe flexion."""
    a = SKELETON.index(f"{side}_Ankle")
    t = SKELETON.index(f"{side}_Toe")
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    out = []
    for j, extra in ((a, None), (t, Rotation.from_euler("y", toe_angle))):
        box = SKELETON.geoms[j]["box"]
        local = signs * np.array(box["size"]) + np.array(box["pos"])
        if extra is None:
            out.append(rot.apply(local))
        else:
            out.append(rot.apply(SKELETON.offsets[t] + extra.apply(local)))
    return np.concatenate(out)


# ---------------------------------------------------------------------------------------------
# 3-5. Generation


def _height_fn(terrain: HeightGrid | HeightFn | None) -> HeightFn:
    if terrain is None:
        return lambda xy: np.zeros(np.asarray(xy).shape[:-1])
    if isinstance(terrain, HeightGrid):
        return terrain.height_at
    return terrain


def generate(spec: PedestrianSpec, terrain: HeightGrid | HeightFn | None = None) -> MotionClip:
    """A pedestrian MotionClip (spec.fps, t0 = spec.t0) walking spec.path on `terrain` (None = flat z = 0)."""
    height = _height_fn(terrain)
    rng = np.random.default_rng(spec.seed)
    style = spec.style or Style.sample(rng)
    plan, n_warm = plan_root(spec)
    dt = 1.0 / spec.fps
    T = len(plan.times)

    # -- gait --------------------------------------------------------------------------------
    left = lambda h: np.array([-np.sin(h), np.cos(h)])  # noqa: E731
    feet: dict[str, FootState] = {}
    for side, sgn, nxt in (("L", 1.0, 2), ("R", -1.0, 1)):
        h = plan.heading[0]
        xy = plan.xy[0] + left(h) * sgn * style.stance_width
        fp = place_foot(side, xy, h + sgn * style.toe_out, height)
        feet[side] = FootState(side, nxt, fp, strike_phase=0.0 if side == "L" else -1.0)
    phi = 0.12
    phases = np.empty(T)
    poses: list[dict[str, FootPose]] = []
    hold, parked, starting = 0, False, False
    n_init, n_ahead = int(round(GAIT_INITIATION * spec.fps)), int(round(INITIATION_LOOKAHEAD * spec.fps))
    for k in range(T):
        v = plan.speed[k]
        s_sw = swing_steps(v)
        frac = phi - np.floor(phi)
        moving = v > 0.05 or abs(plan.yaw_rate[k]) > 0.3
        if moving:
            if parked:
                hold, parked, starting = n_init, False, True
            if hold > 0:
                rate, hold = 0.0, hold - 1
            elif starting:
                rate = cadence(max(v, float(plan.speed[min(k + n_ahead, T - 1)])), style)
            else:
                rate = cadence(v, style)
        elif 0.1 <= frac < 1.0 - s_sw and not any(f.swinging for f in feet.values()):
            rate, parked = 0.0, True
        else:
            rate = cadence(0.5, style)
        step_len = v / cadence(v, style)
        roll = float(np.clip(step_len / 0.55, 0.0, 1.0))
        run = run_blend(v)
        for side, sgn in (("L", 1.0), ("R", -1.0)):
            fs = feet[side]
            lift_at = fs.lift_at if fs.lift_at is not None else fs.next_strike - s_sw
            if not fs.swinging and phi >= lift_at:
                # lift off: plan the landing at the predicted strike time
                cur = _planted_pose(fs, phi, s_sw, roll, run)
                t_strike = plan.times[k] + (fs.next_strike - phi) / max(rate, cadence(0.5, style))
                xy_s, h_s, v_s = plan.at(t_strike)
                L_s = v_s / cadence(v_s, style)
                land_xy = xy_s + np.array([np.cos(h_s), np.sin(h_s)]) * 0.42 * L_s * (1 - 0.3 * run_blend(v_s)) + left(h_s) * sgn * style.stance_width
                fs.target = place_foot(side, land_xy, h_s + sgn * style.toe_out, height)
                fs.swinging = True
                fs.lift_phase = phi
                fs.lift_ankle, fs.lift_rot, fs.lift_toe_angle = cur.ankle, cur.rot, cur.toe_angle
            if fs.swinging and phi >= fs.next_strike:
                starting = False
                fs.planted = fs.target  # type: ignore[assignment]
                fs.strike_phase = float(fs.next_strike)
                fs.next_strike += 2
                fs.swinging = False
                fs.lift_at = fs.next_strike - s_sw  # a later change of speed does not stretch this stance
        # a planted foot pivots (about its ankle) rather than let the leg twist more than MAX_FOOT_TWIST
        for side, sgn in (("L", 1.0), ("R", -1.0)):
            fs = feet[side]
            if not fs.swinging:
                want = plan.heading[k] + sgn * style.toe_out
                dyaw = float(np.angle(np.exp(1j * (fs.planted.yaw - want))))
                if abs(dyaw) > MAX_FOOT_TWIST:
                    fs.planted.yaw = want + np.sign(dyaw) * MAX_FOOT_TWIST
        frame = {}
        for side in SIDES:
            fs = feet[side]
            if fs.swinging:
                frame[side] = _swing_pose(fs, phi, height, style.clearance, roll, run)
            else:
                frame[side] = _planted_pose(fs, phi, s_sw, roll, run)
        poses.append(frame)
        phases[k] = phi
        phi += rate * dt

    # -- pelvis ------------------------------------------------------------------------------
    v = plan.speed
    act = np.clip(v / 0.6, 0.0, 1.0)
    run = np.array([run_blend(x) for x in v])
    yaw_osc = -0.07 * act * np.cos(np.pi * phases)
    obliq = 0.05 * act * (1 - 0.5 * run) * np.sin(np.pi * phases)
    lean = style.lean + 0.02 * np.minimum(v, 1.5) + 0.03 * run  # pelvis pitch
    trunk_lean = 0.03 * np.minimum(v, 1.5) + 0.10 * run  # extra forward lean of the trunk above the pelvis
    turn_roll = -np.clip(np.arctan(v * plan.yaw_rate / GRAVITY), -0.3, 0.3)
    pelvis_rot = Rotation.from_euler("ZYX", np.stack([plan.heading + yaw_osc, lean, obliq + turn_roll], axis=1))
    # idle while standing: slow weight shift and breathing, phase from the seed
    idle = 1.0 - act
    t_abs = plan.times
    idle_phase = rng.uniform(0, 2 * np.pi, size=3)
    weight_shift = 0.012 * idle * np.sin(2 * np.pi * 0.17 * t_abs + idle_phase[0])
    breath = 0.015 * idle * np.sin(2 * np.pi * 0.25 * t_abs + idle_phase[1])
    look = 0.08 * idle * np.sin(2 * np.pi * 0.07 * t_abs + idle_phase[2])
    sway = style.sway * act * (1 - 0.6 * run) * np.sin(np.pi * phases) + weight_shift
    root_xy = plan.xy + np.stack([-np.sin(plan.heading), np.cos(plan.heading)], 1) * sway[:, None]
    ground_ref = np.array([0.5 * (p["L"].ground + p["R"].ground) for p in poses])
    ground_ref = gaussian_filter1d(ground_ref, 5.0, mode="nearest")
    stand_h = standing_root_height(a_pose_local_quat())
    bounce_walk = -style.bounce * act * np.cos(2 * np.pi * phases)
    drop = style.knee_drop * act + 0.02 * run
    z_nom = ground_ref + stand_h - drop + (1 - run) * bounce_walk
    # reachability cap: every planted ankle within 99 % of the leg's length
    # (a run's flight is not capped by the swinging feet: their legs fold)
    cap, stance_cap = np.full(T, np.inf), np.full(T, np.inf)
    for side in SIDES:
        chain = LEGS[side]
        ankle = np.array([p[side].ankle for p in poses])
        stance = np.array([p[side].stance for p in poses])
        limited = stance | np.array([p[side].reach_limited for p in poses])
        hip_rel = pelvis_rot.apply(SKELETON.offsets[chain.first])
        dxy = np.linalg.norm(root_xy + hip_rel[:, :2] - ankle[:, :2], axis=1)
        r = 0.985 * chain.max_reach
        side_cap = ankle[:, 2] + np.sqrt(np.maximum(r * r - dxy * dxy, 0.0)) - hip_rel[:, 2]
        cap = np.where(limited & (dxy < r), np.minimum(cap, side_cap), cap)
        stance_cap = np.where(stance & (dxy < r), np.minimum(stance_cap, side_cap), stance_cap)
    # never crouch more than 12 cm below the nominal height over the lower foot's ground, to keep
    # a foot reachable (beyond that the foot drags instead)
    ground_low = gaussian_filter1d(np.array([min(p["L"].ground, p["R"].ground) for p in poses]), 2.0, mode="nearest")
    floor = np.minimum(z_nom, ground_low + stand_h - drop) - 0.12
    z = np.maximum(np.minimum(z_nom, cap), floor)
    z = gaussian_filter1d(minimum_filter1d(z, 5, mode="nearest"), 1.5, mode="nearest")
    z = np.maximum(np.minimum(z, cap), floor)
    if run.any():
        z = (1 - run) * z + run * _running_height(z_nom, stance_cap, running_bounce(phases, v, style), v, style, spec.fps)
    root_pos = np.concatenate([root_xy, z[:, None]], axis=1)

    # -- joints ------------------------------------------------------------------------------
    lq = np.tile(a_pose_local_quat(), (T, 1, 1))
    idx = SKELETON.index
    lq[:, 0] = from_scipy(pelvis_rot, (T,))
    for name, share in (("Torso", 0.4), ("Spine", 0.3), ("Chest", 0.3)):
        pitch = (trunk_lean - 0.8 * lean + breath) * share
        euler = np.stack([-1.6 * yaw_osc * share, pitch, -obliq * share], axis=1)
        lq[:, idx(name)] = from_scipy(Rotation.from_euler("ZYX", euler), (T,))
    head_yaw = 0.6 * yaw_osc + look
    for name, share in (("Neck", 0.5), ("Head", 0.5)):
        euler = np.stack([head_yaw * share, (style.head_pitch - 0.2 * lean - trunk_lean) * share], axis=1)
        lq[:, idx(name)] = from_scipy(Rotation.from_euler("ZY", euler), (T,))
    arm_amp = style.arm_swing * (0.08 + 0.2 * np.minimum(v, 1.6) / 1.6 + 0.25 * run)
    arm_phase = np.cos(np.pi * (phases - 0.1))
    for side, sgn in (("L", 1.0), ("R", -1.0)):
        swing = -sgn * arm_amp * arm_phase  # forward positive
        down = Rotation.from_euler("x", -sgn * np.deg2rad(80.0))
        lq[:, idx(f"{side}_Shoulder")] = from_scipy(Rotation.from_euler("y", -swing[:, None]) * down, (T,))
        bend = style.elbow_bend + 0.4 * np.maximum(swing, 0.0) + 1.1 * run
        lq[:, idx(f"{side}_Elbow")] = from_scipy(Rotation.from_euler("z", (-sgn * bend)[:, None]), (T,))
    _pose_legs(lq, root_pos, pelvis_rot, poses)
    if run.any():
        _steady_running_momentum(lq, root_pos, pelvis_rot, poses, run, v, style, spec.fps)

    times = plan.times[n_warm:]
    lq = lq[n_warm:]
    root_pos = root_pos[n_warm:]
    lq = apply_gestures(times, lq, spec.gestures)
    meta = {
        "source": "procedural",
        "generator": "pacerplus.motion.procedural",
        "seed": int(spec.seed),
        "speed": float(spec.speed),
        "style": asdict(style),
        "gestures": [g.name for g in spec.gestures],
    }
    return MotionClip(root_pos, lq, fps=spec.fps, t0=spec.t0, meta=meta)


def _pose_legs(lq: np.ndarray, root_pos: np.ndarray, pelvis_rot: Rotation, poses: list[dict[str, FootPose]]) -> None:
    """Fill the hip, knee, ankle and toe rotations of `lq [T, 24, 4]` in place: two-bone IK from the
    hips onto the planned ankle poses."""
    T = len(poses)
    for side in SIDES:
        chain = LEGS[side]
        ankle = np.array([p[side].ankle for p in poses])
        foot_rot = Rotation.concatenate([p[side].rot for p in poses])
        toe = np.array([p[side].toe_angle for p in poses])
        hip_pos = root_pos + pelvis_rot.apply(SKELETON.offsets[chain.first])
        foot_fwd = foot_rot.apply([1.0, 0.0, 0.0])
        pole = np.stack([foot_fwd[:, 0], foot_fwd[:, 1], np.zeros(T)], axis=1) + 0.5 * pelvis_rot.apply([1.0, 0.0, 0.0])
        hip_l, knee_l, _ = solve_two_bone_batch(chain, hip_pos, pelvis_rot, ankle, pole)
        shin_w = pelvis_rot * hip_l * knee_l
        lq[:, chain.first] = from_scipy(hip_l, (T,))
        lq[:, chain.mid] = from_scipy(knee_l, (T,))
        lq[:, chain.end] = from_scipy(shin_w.inv() * foot_rot, (T,))
        lq[:, SKELETON.index(f"{side}_Toe")] = from_scipy(Rotation.from_euler("y", toe[:, None]), (T,))


def _steady_running_momentum(lq: np.ndarray, root_pos: np.ndarray, pelvis_rot: Rotation, poses: list[dict[str, FootPose]],
                             run: np.ndarray, speed: np.ndarray, style: Style, fps: float, iterations: int = 3) -> None:
    """Shift the pelvis (in place, with the legs re-solved) against the swinging limbs, so the whole
    body's centre of mass moves on with the plan instead of wobbling with them.

    A pelvis at constant speed puts the limbs' swing into the centre of mass (a run's reference then
    asks for +-8 m/s^2 horizontally, in flight too, where no force can act). The part of the
    centre of mass's path that changes within a stride is taken out of the pelvis path, weighted
    by `run`; walking clips are unchanged.
    """
    stride = fps * 2.0 / cadence(float(np.median(speed)), style)
    path = root_pos[:, :2].copy()
    for _ in range(iterations):  # the feet stay planted, so a pelvis shift moves the centre of mass less: iterate
        pos, quat = fk_numpy(root_pos, lq)
        ahead = centre_of_mass(pos, quat)[:, :2] - path  # bounded, so the filter's ends stay put
        wobble = ahead - gaussian_filter1d(ahead, 0.5 * stride, axis=0, mode="nearest")
        root_pos[:, :2] -= run[:, None] * wobble
        _pose_legs(lq, root_pos, pelvis_rot, poses)


def foot_contact_plan(clip: MotionClip, terrain: HeightGrid | HeightFn | None = None, threshold: float = 0.02) -> np.ndarray:
    """[T, 4] bool: foot bodies (L_Ankle, L_Toe, R_Ankle, R_Toe) whose lowest point is within `threshold` of the terrain."""
    from pacerplus.body.skeleton import foot_lowest_points

    pos, quat = fk_numpy(clip.root_pos, clip.local_quat)
    low = foot_lowest_points(pos, quat)
    g = _height_fn(terrain)(low[..., :2])
    return np.abs(low[..., 2] - g) < threshold
