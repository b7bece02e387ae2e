"""The simulate stage's work: read the reference, mask and height grid, run each variant
(`run_variant`: arrays and settings in, the result out), write SIM per variant."""

from __future__ import annotations

import logging
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from pacerplus.body.feet import CONTACT_HEIGHT
from pacerplus.body.skeleton import SKELETON
from pacerplus.core.artefacts import provenance, write_npz
from pacerplus.core.catalogue import HEIGHTGRID, REFERENCE, SIM, read_heightgrid, read_mask, read_reference
from pacerplus.core.config import deep_merge, validate
from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.resources import job_threads
from pacerplus.core.settings import RunSettings, from_section, to_section
from pacerplus.core.stage import StageContext
from pacerplus.motion.clip import MotionClip
from pacerplus.stages.simulate.controllers import CONTROLLERS, build_controller, controller_params
from pacerplus.stages.simulate.model import build_sim_model, integrator_name
from pacerplus.stages.simulate.guarded import simulate_guarded
from pacerplus.stages.simulate.prior import infill
from pacerplus.stages.simulate.recorder import check_no_applied_force, record
from pacerplus.stages.simulate.runner import Setting, SimResult, simulate, simulate_policy
from pacerplus.stages.simulate.search import SearchConfig
from pacerplus.stages.simulate.settings import SimulateSettings
from pacerplus.stages.simulate.target import build_target

log = logging.getLogger(__name__)
SECTION_SCHEMA = "config/simulate.schema.json"


def setting(s: SimulateSettings, terrain: HeightGrid | None, threads: int, contact_height: float = CONTACT_HEIGHT) -> Setting:
    """The body model and search config the settings describe (`contact_height`: run.contact_height)."""
    sim = build_sim_model(terrain, s.timestep, s.gain_scale, contact=s.contact, armature=s.armature,
                          leg_armature=s.leg_armature, integrator=s.integrator)
    return Setting(sim, SearchConfig.of(s, threads, contact_height))


def fallback_settings(s: SimulateSettings) -> list[SimulateSettings]:
    """Each `simulate.fallback` entry merged over the settings, validated like the section itself."""
    base = {k: v for k, v in to_section(s).items() if not k.startswith("fallback")}
    out = []
    for i, over in enumerate(s.fallback):
        where = f"simulate.fallback[{i}]"
        merged = deep_merge(base, over)
        validate(merged, SECTION_SCHEMA, where)
        out.append(replace(from_section(SimulateSettings, merged, where), fallback=()))
    return out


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


def run_variant(reference: MotionClip, mask: np.ndarray, variant: str, s: SimulateSettings, terrain: HeightGrid | None,
                seed: int, threads: int, k0: int, contact_height: float = CONTACT_HEIGHT,
                ) -> tuple[SimResult, dict[str, np.ndarray], dict[str, Any]]:
    """Simulate one variant; returns the result, the sim.npz arrays and the settings metadata.
    `contact_height` (run.contact_height): where a foot is down, for the target's contacts and the slide cost."""
    used_mask = mask if variant == "masked" else np.ones_like(mask)
    nominal = infill(reference, used_mask, terrain) if variant == "masked" else reference
    nominal = smooth_trajectory(nominal, s.trajectory_smoothing)
    target = build_target(nominal, used_mask, terrain, contact_height)
    main = setting(s, terrain, threads, contact_height)
    sim, cfg = main.sim, main.cfg
    fallbacks = [setting(fb, terrain, threads, contact_height) for fb in fallback_settings(s)]
    plugin = CONTROLLERS[s.controller]
    if plugin.searched:
        res = simulate(sim, target, build_controller(s, sim, terrain), cfg, terrain, seed, start_frame=k0,
                       reset_delay=s.reset_delay, fallbacks=fallbacks, fallback_lead=s.fallback_lead,
                       fallback_hold=s.fallback_hold)
    elif plugin.guarded:  # the policy drives, the search runs on the windows its check flags; `pd` in its fall handling
        p = controller_params(s)
        res = simulate_guarded(sim, target, build_controller(s, sim, terrain), build_controller(s, name="pd"), cfg, p,
                               terrain, seed, k0, s.reset_delay,
                               escalation=build_controller(s, sim, terrain, name=p.escalate) if p.escalate else None,
                               fallbacks=fallbacks if p.escalate_fallbacks else ())
    else:  # drives alone (the learned tracker): one rollout, no search; `pd` in its fall handling
        res = simulate_policy(sim, target, build_controller(s, sim, terrain), build_controller(s, name="pd"), cfg, terrain,
                              k0, s.reset_delay)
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
        "variant": variant, "controller": s.controller, "speed_feedback": to_section(s.controller_params.speed),
        "physics_timestep": sim.timestep, "gain_scale": float(s.gain_scale), "armature": float(sim.model.dof_armature[-1]),
        "leg_armature": float(sim.model.dof_armature[6]), "contact": to_section(s.contact),
        "control_rate": 30.0, "integrator": integrator_name(sim.model), "search": asdict(cfg), "start_frame": k0,
        "fallback": to_section(s.fallback),
        "fallback_lead": s.fallback_lead, "fallback_hold": s.fallback_hold, "windows": res.windows,
        "fallback_searches": int(res.attempts),
        "falls": res.falls, "n_falls": len(res.falls), "env_steps": int(res.env_steps), "backtracks": int(res.backtracks),
        "external_force": float(res.applied_force), "reset_frames": [int(k) for k in res.resets], "root_actuators": 0,
    }
    if not plugin.searched:
        settings[s.controller] = to_section(controller_params(s))
    if plugin.guarded:
        settings["policy"] = to_section(s.controller_params.policy)
        settings["guarded_windows"] = res.guarded
    return res, arrays, settings


def cpu_per_simulated_second(res: SimResult, reference: MotionClip, k0: int) -> float:
    """The controller's CPU seconds per second simulated (frames k0 on)."""
    return res.cpu_seconds / max(reference.duration - k0 / 30.0, 1e-9)


def write_sim(path: Path, arrays: dict[str, np.ndarray], settings: dict[str, Any], config: dict[str, Any] | None, seed: int,
              pedestrian: str, t0: float, terrain: HeightGrid | None) -> Path:
    """SIM (docs/INTERFACES.md): `run_variant`'s arrays and settings with the provenance, validated by its schema."""
    meta = {**provenance(config, seed), "pedestrian": pedestrian, "fps": 30.0, "t0": t0,
            "terrain": "heightgrid" if terrain is not None else "flat", **settings}
    validate(meta, SIM.schema, str(path))
    return write_npz(path, meta=meta, **arrays)


def run(ctx: StageContext) -> None:
    s = ctx.settings(SimulateSettings)
    ped = ctx.pedestrian
    reference = read_reference(ctx.segment_dir, ped)
    if abs(float(reference.fps) - 30.0) > 1e-6:
        raise InputError(f"{ctx.path(REFERENCE)}: fps {reference.fps} (expected 30)")
    mask = read_mask(ctx.segment_dir, ped, reference.num_frames).mask
    terrain = read_heightgrid(ctx.segment_dir) if ctx.path(HEIGHTGRID).exists() else None
    k0 = start_frame(mask)
    threads = job_threads(ctx.config, "simulate")
    for variant in s.variants:
        res, arrays, settings = run_variant(reference, mask, variant, s, terrain, ctx.seed, threads, k0,
                                            ctx.settings(RunSettings, "run").contact_height)
        write_sim(ctx.path(SIM, variant=variant), arrays, settings, ctx.config, ctx.seed, ped, reference.t0, terrain)
        log.info("simulate %s/%s: %d falls, %.1f CPU s per simulated s", ped, variant, len(res.falls),
                 cpu_per_simulated_second(res, reference, k0))
