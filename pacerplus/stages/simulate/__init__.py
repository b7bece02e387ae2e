"""The `simulate` stage: per pedestrian, a MuJoCo humanoid tracks the (masked) reference on the terrain.

Variants (config `simulate.variants`):
- `masked` (ours): tracks joints with mask = 1 plus the root trajectory; mask-0 joints follow the
  infill prior (`prior.py`) only through their PD targets and a small cost weight;
- `full`: tracks the whole reference (mask all ones), no infill.
Writes RUN/<segment>/simulate/<ped>/<variant>/sim.npz (docs/INTERFACES.md) with the physics
timestep and the controller / search settings in its metadata.

Physics honesty: every frame outside `reset_frames` (metadata; their full physics states in the
`reset_state` array) follows from the one before by plain MuJoCo steps under that frame's `ctrl`
(the PD targets, held over the frame; with `target_ramp` they move on within it); `external_force`
is the largest |xfrc_applied| / |qfrc_applied| read on the live stepping data (the stage refuses
anything but 0). tests/test_physics_replay.py replays a result that way.
"""

from __future__ import annotations

import logging
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from pacerplus.core.artefacts import provenance, read_npz, write_npz
from pacerplus.core.config import deep_merge, validate
from pacerplus.core.errors import InputError
from pacerplus.core.resources import job_threads
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON
from pacerplus.core.stage import StageContext
from pacerplus.stages.simulate.controllers import build_controller
from pacerplus.stages.simulate.model import ContactOptions, build_sim_model, integrator_name
from pacerplus.stages.simulate.prior import infill
from pacerplus.stages.simulate.recorder import check_no_applied_force, record
from pacerplus.stages.simulate.runner import Setting, SimResult, simulate, simulate_policy
from pacerplus.stages.simulate.search import CostWeights, SearchConfig
from pacerplus.stages.simulate.target import build_target

PER_PEDESTRIAN = True
SIM_SCHEMA = "artefacts/sim.schema.json"
VARIANTS = ("masked", "full")
log = logging.getLogger(__name__)


def search_config(section: dict[str, Any], threads: int) -> SearchConfig:
    s = section["search"]
    return SearchConfig(
        beam=int(s["beam"]), samples=int(s["samples"]), segment_steps=int(s["segment_steps"]),
        lookahead_steps=int(s["lookahead_steps"]), sigma=float(s["sigma"]), mean_carry=float(s["mean_carry"]),
        backtrack_cost=float(s["backtrack_cost"]), backtrack_segments=int(s["backtrack_segments"]),
        cost_backtrack_segments=None if s.get("cost_backtrack_segments") is None else int(s["cost_backtrack_segments"]),
        max_retries=int(s["max_retries"]), max_backtracks_per_s=float(s["max_backtracks_per_s"]),
        ankle_sigma_scale=None if s.get("ankle_sigma_scale") is None else float(s["ankle_sigma_scale"]),
        ramp_offsets=bool(s.get("ramp_offsets", False)), velocity_feedforward=bool(section.get("velocity_feedforward", False)),
        target_ramp=bool(section.get("target_ramp", False)), fall_height=float(section["fall_height"]), threads=int(threads),
        weights=CostWeights(**{k: float(v) for k, v in section["weights"].items()}),
    )


def setting(section: dict[str, Any], terrain: HeightGrid | None, threads: int) -> Setting:
    """The body model and search config a `simulate` config section describes."""
    sim = build_sim_model(terrain, float(section["timestep"]), float(section["gain_scale"]), contact=ContactOptions(**section["contact"]),
                          armature=section.get("armature"), leg_armature=section.get("leg_armature"),
                          integrator=str(section["integrator"]))
    return Setting(sim, search_config(section, threads))


def fallback_sections(section: dict[str, Any]) -> list[dict[str, Any]]:
    """Each `simulate.fallback` entry merged over the section, validated like the section itself."""
    base = {k: v for k, v in section.items() if not k.startswith("fallback")}
    merged = [deep_merge(base, over) for over in section.get("fallback") or []]
    for i, m in enumerate(merged):
        validate(m, "config/simulate.schema.json", f"simulate.fallback[{i}]")
    return merged


def read_reference(path: Path) -> MotionClip:
    arrays, meta = read_npz(path)
    for key in ("root_pos", "local_quat"):
        if key not in arrays:
            raise InputError(f"{path}: missing array '{key}' (expected a MotionClip)")
    rp, lq = arrays["root_pos"], arrays["local_quat"]
    if rp.ndim != 2 or rp.shape[1] != 3 or lq.shape != (rp.shape[0], SKELETON.num_joints, 4):
        raise InputError(f"{path}: expected root_pos [T,3] and local_quat [T,24,4], got {rp.shape} and {lq.shape}")
    if abs(float(meta.get("fps", 30.0)) - 30.0) > 1e-6:
        raise InputError(f"{path}: fps {meta.get('fps')} (expected 30)")
    return MotionClip(rp, lq, fps=30.0, t0=float(meta.get("t0", 0.0)))


def read_mask(path: Path, num_frames: int) -> np.ndarray:
    arrays, _ = read_npz(path)
    mask = arrays.get("mask")
    if mask is None or mask.shape != (num_frames, SKELETON.num_joints):
        shape = None if mask is None else mask.shape
        raise InputError(f"{path}: 'mask' has shape {shape}, expected [{num_frames}, 24] like the reference")
    return mask.astype(bool)


def start_frame(mask: np.ndarray) -> int:
    """The reference's first confident pose: first frame tracking the whole lower body, else any joint, else 0."""
    lower = SKELETON.parts["lower"]
    for rows in (mask[:, lower].all(axis=1), mask.any(axis=1)):
        idx = np.flatnonzero(rows)
        if idx.size:
            return int(idx[0])
    return 0


def smooth_trajectory(clip: MotionClip, sigma_s: float) -> MotionClip:
    """The clip with its root xy low-passed by a Gaussian of `sigma_s` seconds (0 = unchanged): the goal
    trajectory without the box track's 10 Hz jitter (a perceived root can jump 2 m/s between frames)."""
    if sigma_s <= 0 or clip.num_frames < 3:
        return clip
    root = clip.root_pos.copy()
    sigma = sigma_s * clip.fps
    n = min(int(np.ceil(4 * sigma)), clip.num_frames - 1)
    xy = root[:, :2]
    # point-reflected padding (x(-i) = 2 x(0) - x(i)): a path moving at constant velocity passes
    # unchanged, so the start and end keep their speed (a padding that holds the end value slows them)
    padded = np.concatenate([2 * xy[:1] - xy[n:0:-1], xy, 2 * xy[-1:] - xy[-2:-n - 2:-1]])
    root[:, :2] = gaussian_filter1d(padded, sigma, axis=0, mode="nearest")[n:n + clip.num_frames]
    return MotionClip(root, clip.local_quat, fps=clip.fps, t0=clip.t0, meta=dict(clip.meta))


def run_variant(reference: MotionClip, mask: np.ndarray, variant: str, section: dict[str, Any], terrain: HeightGrid | None,
                seed: int, threads: int, k0: int) -> tuple[SimResult, dict[str, np.ndarray], dict[str, Any]]:
    """Simulate one variant; returns the result, the sim.npz arrays and the settings metadata."""
    used_mask = mask if variant == "masked" else np.ones_like(mask)
    nominal = infill(reference, used_mask, terrain) if variant == "masked" else reference
    nominal = smooth_trajectory(nominal, float(section.get("trajectory_smoothing", 0.0)))
    target = build_target(nominal, used_mask, terrain)
    main = setting(section, terrain, threads)
    sim, cfg = main.sim, main.cfg
    fallbacks = [setting(fb, terrain, threads) for fb in fallback_sections(section)]
    controller = build_controller(section)
    lead, hold = section.get("fallback_lead", 2.0), section.get("fallback_hold", 2.0)
    if section["controller"] == "policy":  # the learned tracker alone (issue 24): one rollout, no search
        from pacerplus.policy.controller import policy_from_section

        res = simulate_policy(sim, target, policy_from_section(section, sim, terrain), controller, cfg, terrain, k0,
                              float(section["reset_delay"]))
    else:
        res = simulate(sim, target, controller, cfg, terrain, seed, start_frame=k0, reset_delay=float(section["reset_delay"]),
                       fallbacks=fallbacks, fallback_lead=lead, fallback_hold=hold)
    rec = record(sim, res.states, res.ctrl)
    torque = rec.torque.copy()
    for piece in res.windows:  # frames a fallback simulated: its own gains give the torques
        if piece["setting"]:
            rows = slice(piece["start"], piece["end"])
            torque[rows] = record(fallbacks[piece["setting"] - 1].sim, res.states[rows], res.ctrl[rows]).torque
    check_no_applied_force(res.applied_force)
    arrays = {
        "qpos": rec.qpos, "joint_pos": rec.joint_pos, "foot_contact": rec.foot_contact, "torque": torque,
        "mask": used_mask.astype(bool), "fall": res.fall, "t": reference.times, "ctrl": res.ctrl,
        "reset_state": res.states[res.resets],
    }
    settings = {
        "variant": variant, "controller": section["controller"], "speed_feedback": section.get("speed_feedback"), "physics_timestep": sim.timestep, "gain_scale": float(section["gain_scale"]), "armature": float(sim.model.dof_armature[-1]), "leg_armature": float(sim.model.dof_armature[6]), "contact": dict(section["contact"]),
        "control_rate": 30.0, "integrator": integrator_name(sim.model), "search": asdict(cfg), "start_frame": k0,
        "fallback": list(section.get("fallback") or []),
        "fallback_lead": lead, "fallback_hold": hold, "windows": res.windows, "fallback_searches": int(res.attempts),
        "falls": res.falls, "n_falls": len(res.falls), "env_steps": int(res.env_steps), "backtracks": int(res.backtracks),
        "external_force": float(res.applied_force), "reset_frames": [int(k) for k in res.resets], "root_actuators": 0,
    }
    if section["controller"] == "policy":
        settings["policy"] = dict(section["policy"])
    return res, arrays, settings


def run(ctx: StageContext) -> None:
    section = ctx.config["simulate"]
    ped = ctx.pedestrian
    ref_path = ctx.stage_dir("pose3d", ped) / "reference.npz"
    reference = read_reference(ref_path)
    mask = read_mask(ctx.stage_dir("masks", ped) / "mask.npz", reference.num_frames)
    hg_path = ctx.stage_dir("terrain") / "heightgrid.npz"
    terrain = HeightGrid.load(hg_path) if hg_path.exists() else None
    k0 = start_frame(mask)
    threads = job_threads(ctx.config, "simulate")
    for variant in section["variants"]:
        res, arrays, settings = run_variant(reference, mask, variant, section, terrain, ctx.seed, threads, k0)
        meta = {**provenance(ctx.config, ctx.seed), "pedestrian": ped, "fps": 30.0, "t0": reference.t0,
                "terrain": "heightgrid" if terrain is not None else "flat", **settings}
        out = ctx.out_dir / variant / "sim.npz"
        validate(meta, SIM_SCHEMA, str(out))
        write_npz(out, meta=meta, **arrays)
        sim_s = max(reference.duration - k0 / 30.0, 1e-9)
        log.info("simulate %s/%s: %d falls, %.1f CPU s per simulated s", ped, variant, len(res.falls), res.cpu_seconds / sim_s)
