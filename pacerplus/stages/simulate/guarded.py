"""`controller: guarded`: the learned policy drives; a cheap check per window; the beam search only where it fails.

Per window of `search.segment_steps` 30 Hz frames (the search's segment, 0.1 s):
1. the policy steps the live MjData over the window exactly as `runner.simulate_policy` does (plain
   `mj_step`s under its targets, the fall test after every frame);
2. the check: a copy of that MjData (warm start included) rolls the policy on for
   `controller_params.guarded.lookahead_steps` more frames. The window is flagged where the
   search's own per-step cost (`BeamSearch.step_cost`, `simulate.weights`) averaged over window +
   lookahead is above `max_cost`, or (`check_falls`) the fall test fired on a frame of either;
3. a flagged window's steps are dropped and a beam search (`beam`, `samples`, `sigma`; the rest of
   `simulate.search`) whose controller is the policy (offset 0 = the policy's targets, so it
   samples around them) runs from the window's start over `span` windows; its path is kept,
   fall-tested frame by frame, and the policy drives on from its end;
4. escalation (`escalate`: a searched controller, e.g. `speed`): where that small search's path still
   falls, the full search (all of `simulate.search`, backtracking included: what `controller: speed`
   runs) with that controller redoes the stretch from `escalate_lead` s before the window's start
   (not before the last reset) to `escalate_windows` windows past it, and the policy takes over again at its end; where that path falls too and
   `escalate_fallbacks` is on, each `simulate.fallback` setting (e.g. lighter legs, wider sampling)
   in turn runs the full search over the same stretch, as `controller: speed` does where its main
   setting falls: the first to get through (else the one that got furthest) is kept; its frames
   are recorded as that setting's (`SimResult.windows`), and the main setting takes over again.
Falls are handled as in the other modes (`runner._recover`: recorded, `reset_delay` s of the plain
PD, reset to the reference). Deterministic for a seed (the search's only
randomness is `np.random.default_rng(seed)`). With `max_cost: null` and `check_falls: false`
nothing is searched and the result is `simulate_policy`'s bit for bit (tested).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.stages.simulate.interface import Controller
from pacerplus.stages.simulate.model import SimModel
from pacerplus.stages.simulate.recorder import applied_force
from pacerplus.stages.simulate.runner import Setting, SimResult, _fallen, _recover, reference_state, target_goals
from pacerplus.stages.simulate.search import BeamSearch, SearchConfig
from pacerplus.stages.simulate.settings import GuardedParams
from pacerplus.stages.simulate.target import TrackingTarget


@dataclass
class GuardStats:
    windows: int = 0  # windows simulated (the search's segment each; the last of a stretch may be shorter)
    checked: int = 0  # windows the check ran on
    searched: int = 0  # windows a search covered (a triggered search covers up to `span`)
    searches: int = 0  # searches run
    check_cpu_s: float = 0.0  # CPU s of the policy's windows and checks (the lookahead copies included)
    search_cpu_s: float = 0.0  # CPU s of the searches
    check_frames: list[int] = field(default_factory=list)  # per check: the window's first frame
    check_cost: list[float | None] = field(default_factory=list)  # ... the mean per-step cost (None: not scored)
    check_fell: list[bool] = field(default_factory=list)  # ... the fall test fired (window or lookahead)
    search_frames: list[int] = field(default_factory=list)  # first frame of each search
    escalations: int = 0  # small searches that still fell, redone by the full search
    escalate_cpu_s: float = 0.0  # CPU s of the full searches
    escalate_frames: list[int] = field(default_factory=list)  # first frame of each escalation
    fallback_searches: int = 0  # escalations' fallback-setting searches run (where the full search fell too)
    fallback_frames: list[int] = field(default_factory=list)  # first frame of each escalation that tried them

    def as_meta(self) -> dict:
        return {"windows": self.windows, "checked": self.checked, "searched_windows": self.searched, "searches": self.searches,
                "check_cpu_s": round(self.check_cpu_s, 3), "search_cpu_s": round(self.search_cpu_s, 3),
                "check_frames": self.check_frames, "check_cost": self.check_cost, "check_fell": self.check_fell,
                "search_frames": self.search_frames, "escalations": self.escalations,
                "escalate_cpu_s": round(self.escalate_cpu_s, 3), "escalate_frames": self.escalate_frames,
                "fallback_searches": self.fallback_searches, "fallback_frames": self.fallback_frames}


def guarded_search_config(cfg: SearchConfig, p: GuardedParams) -> SearchConfig:
    """The main search config with the guarded search's beam, samples and sigma."""
    return dataclasses.replace(cfg, beam=int(p.beam), samples=int(p.samples), sigma=float(p.sigma))


def simulate_guarded(sim: SimModel, target: TrackingTarget, policy: Controller, plain: Controller, cfg: SearchConfig,
                     params: GuardedParams, terrain: HeightGrid | None, seed: int, start_frame: int = 0,
                     reset_delay: float = 0.5, escalation: Controller | None = None,
                     fallbacks: Sequence[Setting] = ()) -> SimResult:
    """Frames start_frame..T-1 under the policy, searched where the window's check fails (module docstring);
    `escalation`: the searched controller of the full search where the small one still falls (None: none);
    `fallbacks`: the settings its full search tries in turn where the main setting's falls too."""
    t_cpu = time.process_time()
    T = target.num_frames
    m = sim.model
    helper = BeamSearch(sim, target, plain, dataclasses.replace(cfg, threads=1), terrain, np.random.default_rng(0))
    search = BeamSearch(sim, target, policy, guarded_search_config(cfg, params), terrain, np.random.default_rng(seed))
    full = None if escalation is None else BeamSearch(sim, target, escalation, cfg, terrain, np.random.default_rng([seed, 1]))
    for fb in fallbacks:
        if fb.sim.nstate != sim.nstate or fb.sim.model.nu != sim.model.nu:
            raise ValueError("a fallback setting must use a model with the same structure as the main one")
    alts = [] if full is None else [BeamSearch(fb.sim, target, escalation, fb.cfg, terrain, np.random.default_rng([seed, 1, i]))
                                    for i, fb in enumerate(fallbacks, start=1)]
    goals = target_goals(target, terrain)
    W = max(1, int(cfg.segment_steps))
    L = max(0, int(params.lookahead_steps))
    span = max(1, int(params.span))
    lead = max(0, int(round(params.escalate_lead * target.fps)))
    score = params.max_cost is not None
    states = np.empty((T, sim.nstate))
    ctrl = np.zeros((T, m.nu))
    fall = np.zeros(T, bool)
    owner = np.zeros(T, int)  # the setting whose physics stepped from each frame (0 = main, i = fallback i)
    falls: list[dict] = []
    stats = GuardStats()
    k = start_frame
    resets = [int(start_frame)]
    states[: k + 1] = reference_state(sim, target, k, terrain)
    ctrl[: k + 1] = target.hinge[k]
    n_delay = max(1, int(round(reset_delay * target.fps)))
    d, d_look, d_recover = mujoco.MjData(m), mujoco.MjData(m), mujoco.MjData(m)
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    is_ground, is_foot = np.zeros(m.ngeom + 1, bool), np.zeros(m.ngeom + 1, bool)  # by geom id (index -1: none)
    is_ground[sim.ground_geom_ids], is_foot[sim.foot_geom_ids] = True, True
    applied, steps = 0.0, 0
    look_state = np.empty(sim.nstate)

    def frame(data: mujoco.MjData, u: np.ndarray, kf: int) -> None:
        """One 30 Hz frame of plain mj_steps under targets u (the arithmetic of simulate_policy)."""
        nonlocal applied, steps
        ramp = helper.ramp[:, None] * helper.reference_step(kf)[None] if cfg.target_ramp else None
        for i in range(helper.substeps):
            data.ctrl[:] = u if ramp is None else helper.clip(u + ramp[i])
            mujoco.mj_step(m, data)
        steps += helper.substeps
        applied = max(applied, applied_force([data]))

    def fallen(data: mujoco.MjData, ground_z: float) -> bool:
        return _fallen(m, data, ground_z, cfg.fall_height, is_ground, is_foot)

    def recover(kf: int) -> int:
        owner[kf:] = 0
        kr = _recover(helper, sim, target, terrain, d_recover, states, ctrl, fall, kf, n_delay, falls, resets)
        mujoco.mj_setState(m, d, states[kr], kind)
        return kr

    def attempt(bs: BeamSearch, ka: int, ke: int) -> tuple[np.ndarray, np.ndarray, int, int | None]:
        """Search frames ka..ke from states[ka]: (path, its ctrl, frames done, the first fallen frame or None)."""
        path, path_ctrl, done = bs.run(states[ka], ka, ke)
        for j in range(done):  # the fall test (the search's own height) on every searched frame, as on the live ones
            mujoco.mj_setState(m, d, path[j], kind)
            if _fallen(m, d, float(helper.ground_z(d.qpos[None, :2])[0]), bs.cfg.fall_height, is_ground, is_foot):
                return path, path_ctrl, done, ka + 1 + j
        return path, path_ctrl, done, (ka + done if done < ke - ka else None)  # stopped early: its best state fell

    def keep(ka: int, path: np.ndarray, path_ctrl: np.ndarray, done: int, setting: int) -> None:
        states[ka + 1:ka + done + 1] = path[:done]
        ctrl[ka:ka + done] = path_ctrl[:done]
        owner[ka:ka + done] = setting

    def searched(bs: BeamSearch, ka: int, ke: int) -> tuple[int, int | None]:
        """Search frames ka..ke from states[ka] and keep the path; (frames done, the first fallen frame or None)."""
        path, path_ctrl, done, fell_at = attempt(bs, ka, ke)
        keep(ka, path, path_ctrl, done, 0)
        return done, fell_at

    def with_fallbacks(ka: int, ke: int, done: int, fell_at: int) -> tuple[int, int | None]:
        """Each fallback setting's full search over ka..ke in turn (the main one fell at `fell_at`): the first
        that gets through, else the one that got furthest if further than the main, replaces its path."""
        stats.fallback_frames.append(int(ka))
        best = None
        for i, alt in enumerate(alts, start=1):
            stats.fallback_searches += 1
            path, path_ctrl, alt_done, alt_fell = attempt(alt, ka, ke)
            reach = ke if alt_fell is None else alt_fell
            if reach > fell_at and (best is None or reach > best[0]):
                best = (reach, i, path, path_ctrl, alt_done, alt_fell)
            if alt_fell is None:
                break
        if best is None:
            return done, fell_at
        _, i, path, path_ctrl, alt_done, alt_fell = best
        keep(ka, path, path_ctrl, alt_done, i)
        return alt_done, alt_fell

    mujoco.mj_setState(m, d, states[k], kind)
    obs = helper.observe(states[k][None])
    try:
        while k < T - 1:
            t_check = time.process_time()
            ka, n = k, min(W, T - 1 - k)
            stats.windows += 1
            stats.checked += 1
            cost, scored, prev, fell_at, flagged, looked_fell = 0.0, 0, None, None, False, False
            for _ in range(n):  # the policy on the live data, as simulate_policy steps it
                u = policy.act(obs, goals[k])[0]
                frame(d, u, k)
                ctrl[k] = u
                k += 1
                mujoco.mj_getState(m, d, states[k], kind)
                obs = helper.observe(states[k][None])
                if score:
                    sens = d.sensordata[None].copy()
                    cost += float(helper.step_cost(obs, sens, k, prev)[0])
                    scored, prev = scored + 1, sens
                if fallen(d, float(obs.ground_z[0])):
                    fell_at = k
                    break
            if fell_at is not None:
                flagged = bool(params.check_falls)
            elif L > 0 and (score or params.check_falls) and k < T - 1:  # the check's lookahead, on a copy
                mujoco.mj_copyData(d_look, m, d)
                look_obs, kl = obs, k
                for _ in range(min(L, T - 1 - k)):
                    frame(d_look, policy.act(look_obs, goals[kl])[0], kl)
                    kl += 1
                    mujoco.mj_getState(m, d_look, look_state, kind)
                    look_obs = helper.observe(look_state[None])
                    if score:
                        sens = d_look.sensordata[None].copy()
                        cost += float(helper.step_cost(look_obs, sens, kl, prev)[0])
                        scored, prev = scored + 1, sens
                    if params.check_falls and fallen(d_look, float(look_obs.ground_z[0])):
                        flagged = looked_fell = True
                        break
            mean_cost = cost / scored if score and scored else None
            if mean_cost is not None and mean_cost > float(params.max_cost):
                flagged = True
            stats.check_frames.append(int(ka))
            stats.check_cost.append(mean_cost)
            stats.check_fell.append(fell_at is not None or looked_fell)
            stats.check_cpu_s += time.process_time() - t_check
            if flagged:  # drop the window's steps; search around the policy from the window's start
                t_search = time.process_time()
                done, fell_at = searched(search, ka, min(ka + span * W, T - 1))
                stats.searches += 1
                stats.search_frames.append(int(ka))
                stats.search_cpu_s += time.process_time() - t_search
                ks = ka  # where the kept path starts
                if fell_at is not None and full is not None:  # still falls: the full search redoes the stretch
                    t_search = time.process_time()
                    ks = max(resets[-1], ka - lead)  # from `escalate_lead` s back (not before the last reset)
                    ke = min(ka + max(1, int(params.escalate_windows)) * W, T - 1)
                    done, fell_at = searched(full, ks, ke)
                    if fell_at is not None and alts:
                        done, fell_at = with_fallbacks(ks, ke, done, fell_at)
                    stats.escalations += 1
                    stats.escalate_frames.append(int(ks))
                    stats.escalate_cpu_s += time.process_time() - t_search
                covered = max(1, math.ceil((ks + done - ka) / W))
                stats.searched += covered
                stats.windows += covered - 1
                k = ks + done
                if fell_at is not None:
                    k = recover(fell_at)
                else:
                    mujoco.mj_setState(m, d, states[k], kind)
                obs = helper.observe(states[k][None])
            elif fell_at is not None:  # falls not checked: the policy mode's handling
                k = recover(fell_at)
                obs = helper.observe(states[k][None])
    finally:
        helper.close()
        search.close()
        for bs in ([full] if full is not None else []) + alts:
            bs.close()
    ctrl[T - 1] = ctrl[T - 2] if T > 1 else ctrl[T - 1]
    used = [helper, search] + ([full] if full is not None else []) + alts
    res = SimResult(states, ctrl, fall, start_frame, falls, time.process_time() - t_cpu,
                    steps + sum(b.stats.rollouts for b in used), sum(b.stats.backtracks for b in used),
                    _pieces(owner, start_frame, T), stats.fallback_searches, resets,
                    max(applied, *(b.stats.applied_force for b in used)))
    res.guarded = stats.as_meta()
    return res


def _pieces(owner: np.ndarray, start_frame: int, T: int) -> list[dict]:
    """Runs of frames start_frame..T-1 stepped by one setting, as `SimResult.windows` ({start, end, setting})."""
    pieces: list[dict] = []
    for k in range(start_frame, T - 1):
        if pieces and pieces[-1]["setting"] == owner[k]:
            pieces[-1]["end"] = k + 1
        else:
            pieces.append({"start": int(k), "end": int(k + 1), "setting": int(owner[k])})
    return pieces
