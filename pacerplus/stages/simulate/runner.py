"""Runs a controller with the beam search over a whole clip, with fall handling; never crashes on a fall.

A fall (pelvis below `fall_height` above the ground, or a non-foot body pressing on the ground,
once backtracking is spent) is recorded; the humanoid goes on under the plain controller for
`reset_delay` seconds (frames flagged `fall`), is then reset to the reference pose and velocity
of that frame, and the search continues from there.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from pacerplus.pipeline.heightgrid import HeightGrid
from pacerplus.stages.simulate.interface import Controller
from pacerplus.stages.simulate.model import SimModel, qpos_from_pose
from pacerplus.stages.simulate.search import BeamSearch, SearchConfig, fall_reason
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


def simulate(sim: SimModel, target: TrackingTarget, controller: Controller, cfg: SearchConfig,
             terrain: HeightGrid | None, seed: int, start_frame: int = 0, reset_delay: float = 0.5) -> SimResult:
    """Simulate frames start_frame..T-1; frames before start_frame hold the start state."""
    t_cpu = time.process_time()
    rng = np.random.default_rng(seed)
    T = target.num_frames
    search = BeamSearch(sim, target, controller, cfg, terrain, rng)
    states = np.empty((T, sim.nstate))
    ctrl = np.zeros((T, sim.model.nu))
    fall = np.zeros(T, bool)
    falls: list[dict] = []
    k = start_frame
    states[: k + 1] = reference_state(sim, target, k, terrain)
    ctrl[: k + 1] = target.hinge[k]
    n_delay = max(1, int(round(reset_delay * target.fps)))
    d = mujoco.MjData(sim.model)
    try:
        while k < T - 1:
            path, path_ctrl, done = search.run(states[k], k, T - 1)
            if done:
                states[k + 1:k + 1 + done] = path
                ctrl[k:k + done] = path_ctrl
                k += done
            if k >= T - 1:
                break
            # a fall: record it, go on under the plain controller for a while, then reset
            mujoco.mj_setState(sim.model, d, states[k], mujoco.mjtState.mjSTATE_FULLPHYSICS)
            mujoco.mj_forward(sim.model, d)
            reason = fall_reason(sim, d, search.ground_z(d.qpos[None, :2])[0], cfg.fall_height) or "cost"
            falls.append({"frame": int(k), "t": float(target.t[k]), "reason": reason})
            x = states[k][None]
            for _ in range(min(n_delay, T - 1 - k)):
                fall[k] = True
                u = search.targets(x, k, np.zeros(len(search.hinges)))
                x, _ = search.step(x, u)
                ctrl[k] = u[0]
                k += 1
                states[k] = x[0]
            fall[k] = True
            if k < T - 1:
                states[k] = reference_state(sim, target, k, terrain)
    finally:
        search.close()
    ctrl[T - 1] = ctrl[T - 2] if T > 1 else ctrl[T - 1]
    return SimResult(states, ctrl, fall, start_frame, falls, time.process_time() - t_cpu,
                     search.stats.rollouts, search.stats.backtracks)
