"""Typed settings of the simulate stage: the `simulate` section of the config (defaults = configs/default.yaml)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class SpeedParams:
    """Controller `speed`: reference PD + pace feedback faded in between two reference speeds."""

    scale: float = 4.0  # x the tuned velocity-error gains on the `outputs` rows
    from_speed: float = 1.8  # m/s: no feedback up to this reference speed ...
    full_speed: float = 2.2  # ... full feedback from this one
    outputs: tuple[str, ...] = ("swing_hip",)  # targets it moves: stance_hip, swing_hip, stance_ankle
    position_rate: float = 5.0  # 1/s: x the root position error, added to the velocity error
    stance_ankle_position: float = 0.818  # rad/m: x the forward position error on the stance ankle (push-off)


@dataclass(frozen=True)
class PolicyParams:
    """Controller `policy`: the learned tracker alone (one rollout, no search)."""

    model: str = "models/policy/policy.onnx"  # the ONNX file (`pacerplus train export`; relative: from the shipped files, pacerplus/)
    threads: int = 1  # onnxruntime threads


@dataclass(frozen=True)
class GuardedParams:
    """Controller `guarded`: the policy (`policy`'s model) drives; the search runs where a check on the window flags it."""

    max_cost: float | None = 0.8  # search a window whose policy rollout's mean per-step search cost is above this (None = never)
    check_falls: bool = True  # ... or whose policy rollout falls (the search's fall test) within window + lookahead
    lookahead_steps: int = 15  # 30 Hz steps the check rolls the policy on past the window (a copy of the state)
    span: int = 3  # windows one triggered search covers (its beam carries over them)
    beam: int = 2  # the search's K states kept per segment
    samples: int = 8  # ... and N samples per beam state, around the policy's targets
    sigma: float = 0.05  # std of the sampled PD-target offsets (rad)
    escalate: str | None = "speed"  # where the small search still falls: the full search (simulate.search) with this searched controller redoes it (None = off)
    escalate_windows: int = 10  # windows past the flagged one's start an escalation covers (10 = 1 s)
    escalate_lead: float = 0.0  # s before the flagged window an escalation starts (not before the last reset)
    escalate_fallbacks: bool = True  # where the escalation's full search falls too: each simulate.fallback setting's full search in turn


@dataclass(frozen=True)
class ControllerParams:
    """Each controller's parameters, by its name (stages/simulate/controllers/); `pd` takes none."""

    speed: SpeedParams = field(default_factory=SpeedParams)
    policy: PolicyParams = field(default_factory=PolicyParams)
    guarded: GuardedParams = field(default_factory=GuardedParams)


@dataclass(frozen=True)
class ContactSettings:
    cone: str = "pyramidal"  # friction cone: pyramidal | elliptic
    impratio: float = 1.0  # frictional / normal impedance ratio (> 1 = harder friction, with elliptic)
    noslip_iterations: int = 0  # noslip post-solver iterations (0 = off)
    foot_friction: float | None = 1.5  # sliding friction of the foot geoms (None = the body's 1.0)


@dataclass(frozen=True)
class SearchSettings:
    beam: int = 8  # K states kept per segment
    samples: int = 16  # N offset samples per beam state
    segment_steps: int = 3  # 30 Hz control steps per segment (3 = 0.1 s)
    lookahead_steps: int = 15  # control steps simulated past the segment in each sample's score
    sigma: float = 0.05  # std of the sampled leg / torso PD-target offsets (rad)
    ankle_sigma_scale: float | None = None  # sigma multiplier of the ankle hinges (None = 0.3)
    mean_carry: float = 0.6  # share of the previous segment's elite mean offset used as the next mean
    ramp_offsets: bool = False  # ramp each sample's offset from its parent's over the segment
    backtrack_cost: float = 2.0  # mean per-step cost above which the search backtracks (2x samples)
    backtrack_segments: int = 10  # segments to go back when the best state has fallen
    cost_backtrack_segments: int | None = None  # ... when only the cost is too high (None = backtrack_segments)
    max_retries: int = 2  # retries from one place before the result is accepted
    max_backtracks_per_s: float = 2.0  # overall cap on backtracks per simulated second


@dataclass(frozen=True)
class CostWeights:
    pose: float = 4.0  # root-relative position error of tracked (mask 1) joints (per m)
    infill: float = 0.5  # the same for infilled (mask 0) joints against the infill prior (per m)
    root_xy: float = 3.0  # root xy distance to the target trajectory (per m)
    root_z: float = 6.0  # root height above the terrain vs the reference (per m)
    upright: float = 4.0  # 1 - cos of the pelvis tilt vs the reference
    root_vel: float = 0.5  # root horizontal velocity error (per m/s)
    com: float = 2.0  # centre-of-mass xy offset from the root vs the reference's (per m)
    fall: float = 50.0  # penalty when the pelvis is within 0.15 m of the fall height
    foot_height: float = 0.0  # foot (ankle, toe) height error vs the reference (per m)
    foot_slide: float = 30.0  # per m of foot sliding per step (evaluate's FS), x the target's `steady`
    offset: float = 0.0  # mean squared sampled offset / sigma^2 (> 0 prefers the plain controller)


@dataclass(frozen=True)
class SimulateSettings:
    controller: str = "speed"  # in the search: pd | speed; policy = the learned tracker alone; guarded = policy + search where flagged
    controller_params: ControllerParams = field(default_factory=ControllerParams)  # by controller name
    velocity_feedforward: bool = True  # PD around the reference hinge rate (target += kd/kp * rate)
    trajectory_smoothing: float = 0.2  # s: Gaussian low-pass of the goal root xy (0 = off)
    target_ramp: bool = False  # targets move on toward the next frame's within a frame (off = held)
    variants: tuple[str, ...] = ("masked", "full")  # masked = track mask-1 joints + infill; full = all
    timestep: float = 1 / 60  # physics step (s)
    integrator: str = "discrete"  # MuJoCo integrator: discrete | implicitfast
    gain_scale: float = 2.0  # x the skeleton's PD gains (kp, kd) of every hinge
    armature: float = 0.01  # hinge armature (kg m^2) of the upper body
    leg_armature: float | None = 0.3  # hinge armature (kg m^2) of hips, knees, ankles, toes (None = armature)
    fallback: tuple[dict[str, Any], ...] = ({"leg_armature": 0.01, "search": {"sigma": 0.15}},)  # tried in order where it falls
    fallback_lead: float | None = 2.0  # s: a fallback starts this long before the fall (None = the last reset)
    fallback_hold: float | None = 2.0  # s: ... and runs this long past it (None = to the clip end)
    contact: ContactSettings = field(default_factory=ContactSettings)  # MuJoCo contact solver (no added force)
    threads: int = 1  # rollout threads of the search (0 = run.threads); results do not depend on it
    fall_height: float = 0.5  # pelvis height above the terrain below which the humanoid has fallen (m)
    reset_delay: float = 0.5  # s under the plain controller after a fall, before the reset
    search: SearchSettings = field(default_factory=SearchSettings)  # CPU ~ beam x samples x (segment + lookahead)
    weights: CostWeights = field(default_factory=CostWeights)  # cost weights of the search score (per step)
