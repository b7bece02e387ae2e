"""Runs a controller with the beam search over a whole clip, with fall handling; never crashes on a fall.

A fall (pelvis below `fall_height` above the ground, or a non-foot body pressing on the ground,
once backtracking is spent) is recorded; the humanoid goes on under the plain controller for
`reset_delay` seconds (frames flagged `fall`), is then reset to the reference pose and velocity
of that frame, and the search continues from there.

Fallback settings: where the main setting falls, the stretch around the fall is searched again
with each fallback (another body model and search config, e.g. lighter legs and wider sampling)
before a fall is recorded; see `simulate`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.rotations import yaw_of
from pacerplus.stages.simulate.interface import Controller, Goal
from pacerplus.stages.simulate.model import SimModel, qpos_from_pose
from pacerplus.stages.simulate.recorder import applied_force
from pacerplus.stages.simulate.search import BeamSearch, SearchConfig, diverged, fall_reason
from pacerplus.stages.simulate.target import TrackingTarget


@dataclass
class SimResult:
    states: np.ndarray  # [T, nstate] full physics state per 30 Hz frame
    ctrl: np.ndarray  # [T, 69] PD targets applied from each frame
    fall: np.ndarray  # [T] bool
    start_frame: int
    falls: list[dict] = field(default_factory=list)  # one entry per fall event
    cpu_seconds: float = 0.0
    env_steps: int = 0
    backtracks: int = 0
    windows: list[dict] = field(default_factory=list)  # pieces {start, end, setting}: 0 = the main setting, i = fallback i
    attempts: int = 0  # fallback searches run
    resets: list[int] = field(default_factory=list)  # frames whose state was set, not simulated: the start, each reset after a fall
    applied_force: float = 0.0  # largest external force seen on the live simulation data (must stay 0)
    guarded: dict | None = None  # controller guarded: windows simulated / checked / searched, CPU s of checks and searches


@dataclass(frozen=True)
class Setting:
    """One way to simulate a window: the body model and the search config."""

    sim: SimModel
    cfg: SearchConfig


def reference_state(sim: SimModel, target: TrackingTarget, k: int, terrain: HeightGrid | None) -> np.ndarray:
    """The full physics state at reference frame k (finite-difference velocity), feet lifted out of the ground."""
    m = sim.model
    d = mujoco.MjData(m)
    T = target.num_frames
    q0 = qpos_from_pose(target.root_pos[k], target.local_quat[k])
    ka, kb = (k, k + 1) if k + 1 < T else (max(k - 1, 0), k)
    qa = qpos_from_pose(target.root_pos[ka], target.local_quat[ka])
    qb = qpos_from_pose(target.root_pos[kb], target.local_quat[kb])
    d.qpos[:] = q0
    if kb > ka:
        mujoco.mj_differentiatePos(m, d.qvel, 1.0 / target.fps, qa, qb)
    d.ctrl[:] = q0[7:]
    mujoco.mj_forward(m, d)
    depth = min([c.dist for c in d.contact[: d.ncon]], default=0.0)
    if depth < 0:
        d.qpos[2] += -depth + 0.002
        mujoco.mj_forward(m, d)
    state = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    return state


def _blown_up(search: BeamSearch, scratch: mujoco.MjData, state: np.ndarray) -> bool:
    """`diverged` for a full-physics state vector (set into `scratch`)."""
    if not np.isfinite(state).all():
        return True
    mujoco.mj_setState(search.sim.model, scratch, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    return diverged(scratch.qpos, scratch.qvel, float(search.ground_z(scratch.qpos[None, :2])[0]))


def _recover(search: BeamSearch, sim: SimModel, target: TrackingTarget, terrain: HeightGrid | None, d: mujoco.MjData,
             states: np.ndarray, ctrl: np.ndarray, fall: np.ndarray, k: int, n_delay: int, falls: list[dict],
             resets: list[int]) -> int:
    """After a fall at frame k: record it, go on under the search's plain controller for `n_delay` control
    steps (frames flagged `fall`; none, or no more, once the state has `diverged`), then reset to the
    reference state (`sim`'s model); the frame reached."""
    T = target.num_frames
    mujoco.mj_setState(search.sim.model, d, states[k], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(search.sim.model, d)
    reason = fall_reason(search.sim, d, search.ground_z(d.qpos[None, :2])[0], search.cfg.fall_height) or "cost"
    falls.append({"frame": int(k), "t": float(target.t[k]), "reason": reason})
    x = states[k][None]
    scratch = mujoco.MjData(search.sim.model)
    for _ in range(0 if reason == "diverged" else min(n_delay, T - 1 - k)):
        fall[k] = True
        u = search.targets(x, k, np.zeros(len(search.hinges)))
        x, _ = search.step(x, u, k)
        ctrl[k] = u[0]
        k += 1
        states[k] = x[0]
        if _blown_up(search, scratch, x[0]):
            break  # reset now: a blown-up body is not a fall to watch for reset_delay
    fall[k] = True
    if k < T - 1:
        states[k] = reference_state(sim, target, k, terrain)
        resets.append(int(k))
    return k


def simulate(sim: SimModel, target: TrackingTarget, controller: Controller, cfg: SearchConfig,
             terrain: HeightGrid | None, seed: int, start_frame: int = 0, reset_delay: float = 0.5,
             fallbacks: Sequence[Setting] = (), fallback_lead: float | None = 2.0,
             fallback_hold: float | None = 2.0) -> SimResult:
    """Simulate frames start_frame..T-1; frames before start_frame hold the start state.

    When the main setting falls at frame f, each of `fallbacks` in turn searches from the state
    `fallback_lead` s before f (not before the last reset) to `fallback_hold` s after it (None:
    the window's start / the clip's end); the first to get through (else the one that got
    furthest, if further than the main) is kept, and the main setting takes over again where it
    ended. Fallbacks must share the main model's structure (same state): they may differ in
    physical parameters such as armature; positions and velocities carry over at a switch.
    """
    t_cpu = time.process_time()
    T = target.num_frames
    settings = [Setting(sim, cfg), *fallbacks]
    for s in settings[1:]:
        if s.sim.nstate != sim.nstate or s.sim.model.nu != sim.model.nu:
            raise ValueError("a fallback setting must use a model with the same structure as the main one")
    searches = [BeamSearch(s.sim, target, controller, s.cfg, terrain, np.random.default_rng([seed, i]) if i else np.random.default_rng(seed))
                for i, s in enumerate(settings)]
    lead = T if fallback_lead is None else max(0, int(round(fallback_lead * target.fps)))
    hold = T if fallback_hold is None else max(1, int(round(fallback_hold * target.fps)))
    states = np.empty((T, sim.nstate))
    ctrl = np.zeros((T, sim.model.nu))
    fall = np.zeros(T, bool)
    falls: list[dict] = []
    pieces: list[dict] = []
    attempts = 0

    def keep(start: int, end: int, setting: int, path: np.ndarray, path_ctrl: np.ndarray) -> None:
        """Write a searched path over frames start+1..end and record which setting made it."""
        n = end - start
        if n > 0:
            states[start + 1:end + 1] = path[:n]
            ctrl[start:end] = path_ctrl[:n]
        while pieces and pieces[-1]["start"] >= start:
            pieces.pop()
        if pieces and pieces[-1]["end"] > start:
            pieces[-1]["end"] = start
        if n > 0:
            pieces.append({"start": int(start), "end": int(end), "setting": int(setting)})

    k = window_start = start_frame
    resets = [int(start_frame)]
    states[: k + 1] = reference_state(sim, target, k, terrain)
    ctrl[: k + 1] = target.hinge[k]
    n_delay = max(1, int(round(reset_delay * target.fps)))
    d = mujoco.MjData(sim.model)
    try:
        while k < T - 1:
            path, path_ctrl, done = searches[0].run(states[k], k, T - 1)
            keep(k, k + done, 0, path, path_ctrl)
            end, used, through = k + done, 0, False
            if end < T - 1 and len(searches) > 1:
                ks, ke = max(window_start, end - lead), min(end + hold, T - 1)
                best = None
                for i, alt in enumerate(searches[1:], start=1):
                    attempts += 1
                    alt_path, alt_ctrl, alt_done = alt.run(states[ks], ks, ke)
                    if ks + alt_done > end and (best is None or alt_done > best[3]):
                        best = (i, alt_path, alt_ctrl, alt_done)
                    if ks + alt_done >= ke:
                        break
                if best is not None:
                    keep(ks, ks + best[3], best[0], best[1], best[2])
                    end, used, through = ks + best[3], best[0], ks + best[3] >= ke
            k = end
            if k >= T - 1 or through:
                continue  # done, or the fallback got past the fall: the main setting takes over again
            # a fall: record it, go on under the plain controller for a while, then reset
            k = window_start = _recover(searches[used], sim, target, terrain, d, states, ctrl, fall, k, n_delay, falls, resets)
    finally:
        for search in searches:
            search.close()
    ctrl[T - 1] = ctrl[T - 2] if T > 1 else ctrl[T - 1]
    return SimResult(states, ctrl, fall, start_frame, falls, time.process_time() - t_cpu,
                     sum(s.stats.rollouts for s in searches), sum(s.stats.backtracks for s in searches), pieces, attempts,
                     resets, max(s.stats.applied_force for s in searches))


def simulate_policy(sim: SimModel, target: TrackingTarget, policy: Controller, plain: Controller, cfg: SearchConfig,
                    terrain: HeightGrid | None, start_frame: int = 0, reset_delay: float = 0.5) -> SimResult:
    """`controller: policy`: one rollout, the policy's PD targets at every 30 Hz frame, no search.

    `policy.act` returns the whole ctrl (nominal targets included). Plain `mj_step`s on one MjData
    (the targets held over the frame, or ramped as the search's step does with `target_ramp`); the
    fall test after every frame is the search's (`fall_reason`, on kinematics and contacts); the
    fall handling is the search path's (`_recover`: `plain` + the velocity lead for `reset_delay`,
    then the reference reset). Deterministic: nothing is sampled.
    """
    t_cpu = time.process_time()
    T = target.num_frames
    m = sim.model
    helper = BeamSearch(sim, target, plain, dataclasses.replace(cfg, threads=1), terrain, np.random.default_rng(0))
    goals = target_goals(target, terrain)
    states = np.empty((T, sim.nstate))
    ctrl = np.zeros((T, m.nu))
    fall = np.zeros(T, bool)
    falls: list[dict] = []
    k = start_frame
    resets = [int(start_frame)]
    states[: k + 1] = reference_state(sim, target, k, terrain)
    ctrl[: k + 1] = target.hinge[k]
    n_delay = max(1, int(round(reset_delay * target.fps)))
    d, d_recover = mujoco.MjData(m), mujoco.MjData(m)
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    is_ground, is_foot = np.zeros(m.ngeom + 1, bool), np.zeros(m.ngeom + 1, bool)  # by geom id (index -1: none)
    is_ground[sim.ground_geom_ids], is_foot[sim.foot_geom_ids] = True, True
    applied, steps = 0.0, 0
    mujoco.mj_setState(m, d, states[k], kind)
    obs = helper.observe(states[k][None])
    try:
        while k < T - 1:
            u = policy.act(obs, goals[k])[0]
            ramp = helper.ramp[:, None] * helper.reference_step(k)[None] if cfg.target_ramp else None
            for i in range(helper.substeps):
                d.ctrl[:] = u if ramp is None else helper.clip(u + ramp[i])
                mujoco.mj_step(m, d)
            steps += helper.substeps
            applied = max(applied, applied_force([d]))
            ctrl[k] = u
            k += 1
            mujoco.mj_getState(m, d, states[k], kind)
            obs = helper.observe(states[k][None])
            if _fallen(m, d, float(obs.ground_z[0]), cfg.fall_height, is_ground, is_foot):
                k = _recover(helper, sim, target, terrain, d_recover, states, ctrl, fall, k, n_delay, falls, resets)
                mujoco.mj_setState(m, d, states[k], kind)
                obs = helper.observe(states[k][None])
    finally:
        helper.close()
    ctrl[T - 1] = ctrl[T - 2] if T > 1 else ctrl[T - 1]
    pieces = [{"start": int(start_frame), "end": int(T - 1), "setting": 0}] if T - 1 > start_frame else []
    return SimResult(states, ctrl, fall, start_frame, falls, time.process_time() - t_cpu, steps + helper.stats.rollouts, 0, pieces,
                     0, resets, max(applied, helper.stats.applied_force))


def target_goals(target: TrackingTarget, terrain: HeightGrid | None) -> list[Goal]:
    """`target.goal(k, terrain)` for every frame k, the heading and height maps computed for all frames at once."""
    T = target.num_frames
    yaw = yaw_of(target.root_quat)
    size, cell = 11, 0.1
    if terrain is None:
        maps = np.zeros((T, size, size))
    else:
        ax = (np.arange(size) - (size - 1) / 2) * cell
        gx, gy = np.meshgrid(ax, ax, indexing="xy")
        c, s = np.cos(yaw)[:, None, None], np.sin(yaw)[:, None, None]
        cx, cy = target.root_pos[:, 0, None, None], target.root_pos[:, 1, None, None]
        maps = terrain.height_at(np.stack([cx + c * gx - s * gy, cy + s * gx + c * gy], axis=-1))
    fut = np.clip(np.arange(T)[:, None] + np.round(np.arange(1, 11) * 0.5 * target.fps).astype(int)[None], 0, T - 1)
    return [Goal(frame=k, t=float(target.t[k]), root_future=target.root_pos[fut[k]], root_pos=target.root_pos[k],
                 root_quat=target.root_quat[k], root_vel=target.root_vel[k], joint_pos=target.joint_pos[k],
                 joint_rot=target.joint_rot[k], joint_vel=target.joint_vel[k], hinge_ref=target.hinge[k],
                 hinge_vel=target.hinge_vel[k], mask=target.mask[k], height_map=maps[k], foot_contact=target.foot_contact[k],
                 map_cell=cell, com=target.com[k]) for k in range(T)]


def _fallen(m: mujoco.MjModel, d: mujoco.MjData, ground_z: float, fall_height: float, is_ground: np.ndarray,
            is_foot: np.ndarray) -> bool:
    """`fall_reason(...) is not None` for the state in `d`, computing only what it reads (kinematics and contacts,
    not a full mj_forward), over the contacts as arrays (`is_ground`, `is_foot`: [ngeom + 1] flags by geom id,
    the last entry False for "no geom")."""
    if d.qpos[2] - ground_z < fall_height or diverged(d.qpos, d.qvel, ground_z):
        return True
    mujoco.mj_kinematics(m, d)
    mujoco.mj_collision(m, d)
    n = d.ncon
    if n == 0:
        return False
    g1, g2, dist = d.contact.geom1[:n], d.contact.geom2[:n], d.contact.dist[:n]
    other = np.where(is_ground[g1], g2, np.where(is_ground[g2], g1, -1))
    return bool(np.any((other >= 0) & ~is_foot[other] & (dist < -0.002)))
