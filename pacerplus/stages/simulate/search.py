"""Offline beam search over PD-target offsets (SAMCON-style), on batched `mujoco.rollout`.

Per 0.1 s segment, each of K beam states spawns N samples: a Gaussian offset on the leg and
torso hinge targets (around the elite mean of the previous segment), added to what the wrapped
feedback controller asks for at every 30 Hz control step. Every sample is simulated over its
segment and then a lookahead with its offset held; the cost over segment + lookahead ranks the
samples and the K best segment-end states form the next beam. When the best cost climbs above
a threshold the search backtracks a few segments and redoes them with more samples. The path
kept is the best final state's ancestry; its states are the very states simulated (no replay),
so the result is exactly what the search scored.

The humanoid moves only through its hinge position actuators and contacts: no force is applied
to any body (`xfrc_applied` stays zero, the root has no actuator).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import mujoco
import numpy as np
from mujoco import rollout

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.rotations import up_axis
from pacerplus.body.skeleton import FOOT_JOINT_NAMES, SKELETON
from pacerplus.stages.simulate.interface import Controller, Goal, Observation
from pacerplus.body.feet import CONTACT_HEIGHT
from pacerplus.stages.simulate.model import FOOT_POINTS, SimModel
from pacerplus.stages.simulate.recorder import applied_force
from pacerplus.stages.simulate.settings import CostWeights, SearchSettings, SimulateSettings
from pacerplus.stages.simulate.target import TrackingTarget

FOOT_IDX = np.array(SKELETON.indices(FOOT_JOINT_NAMES))
SAMPLED_JOINTS = ("L_Hip", "L_Knee", "L_Ankle", "R_Hip", "R_Knee", "R_Ankle", "Torso", "Spine", "Chest")
SIGMA_SCALE = {"L_Ankle": 0.3, "R_Ankle": 0.3}  # ankles sampled narrower: wide ankle offsets rock the planted foot


def sampling_scale() -> np.ndarray:
    """Per sampled hinge multiplier of `sigma`."""
    return np.repeat([SIGMA_SCALE.get(n, 1.0) for n in SAMPLED_JOINTS], 3)


def sampled_hinges() -> np.ndarray:
    """Hinge indices (0..68) the search perturbs: legs and torso, 3 hinges each."""
    return np.concatenate([3 * (SKELETON.index(n) - 1) + np.arange(3) for n in SAMPLED_JOINTS])


_SEARCH, _SIM = SearchSettings(), SimulateSettings()  # the config's defaults


@dataclass(frozen=True)
class SearchConfig:
    """What one beam search runs with: `simulate.search`, `simulate.weights` and the section's stepping
    knobs (built from the settings by `SearchConfig.of`; defaults = the config's)."""

    beam: int = _SEARCH.beam  # K states kept per segment
    samples: int = _SEARCH.samples  # N samples per beam state
    segment_steps: int = _SEARCH.segment_steps  # 30 Hz control steps per segment (3 = 0.1 s)
    lookahead_steps: int = _SEARCH.lookahead_steps  # control steps simulated past the segment for the score
    sigma: float = _SEARCH.sigma  # std of the sampled hinge-target offsets (rad)
    mean_carry: float = _SEARCH.mean_carry  # share of the previous segment's elite mean used as the next mean
    backtrack_cost: float = _SEARCH.backtrack_cost  # mean per-step cost above which the search backtracks
    backtrack_segments: int = _SEARCH.backtrack_segments  # how many segments to go back when the best state has fallen
    cost_backtrack_segments: int | None = _SEARCH.cost_backtrack_segments  # ... when the cost is too high (None: backtrack_segments)
    max_retries: int = _SEARCH.max_retries  # backtracks from one place before accepting
    max_backtracks_per_s: float = _SEARCH.max_backtracks_per_s  # overall cap on backtracks per simulated second
    fall_height: float = _SIM.fall_height  # pelvis height above the ground counted as a fall (m)
    ankle_sigma_scale: float | None = _SEARCH.ankle_sigma_scale  # sigma multiplier of the ankle hinges (None: SIGMA_SCALE)
    velocity_feedforward: bool = _SIM.velocity_feedforward  # PD around (q_ref, qdot_ref): target += (kd / kp) * reference hinge rate
    ramp_offsets: bool = _SEARCH.ramp_offsets  # ramp each sample's offset linearly from its parent's over the segment
    target_ramp: bool = _SIM.target_ramp  # within a 30 Hz frame the reference part of the targets moves on toward the next frame's
    threads: int = 1  # rollout threads
    contact_height: float = CONTACT_HEIGHT  # m: run.contact_height, a foot body's lowest corner this close to the ground is down
    weights: CostWeights = field(default_factory=CostWeights)

    @classmethod
    def of(cls, s: SimulateSettings, threads: int, contact_height: float = CONTACT_HEIGHT) -> "SearchConfig":
        """The search a `simulate` section describes, with `threads` rollout threads and the run's contact height."""
        return cls(**{f.name: getattr(s.search, f.name) for f in fields(SearchSettings)},
                   fall_height=s.fall_height, velocity_feedforward=s.velocity_feedforward, target_ramp=s.target_ramp,
                   threads=int(threads), contact_height=float(contact_height), weights=s.weights)


@dataclass
class SegmentRecord:
    parent: np.ndarray  # [K] index into the previous segment's beam
    states: np.ndarray  # [K, S, nstate] states after each control step
    ctrl: np.ndarray  # [K, S, nu] PD targets used
    cost: np.ndarray  # [K]
    offsets: np.ndarray | None = None  # [K, H] offset each kept state ends its segment with


@dataclass
class SearchStats:
    segments: int = 0
    rollouts: int = 0  # env-steps at the physics rate
    backtracks: int = 0
    applied_force: float = 0.0  # largest |xfrc_applied| / |qfrc_applied| on the stepping data (recorder.applied_force)


class BeamSearch:
    """Runs the search from a start state over frames [k0, k1) of a target."""

    def __init__(self, sim: SimModel, target: TrackingTarget, controller: Controller, cfg: SearchConfig,
                 terrain: HeightGrid | None, rng: np.random.Generator):
        self.sim, self.target, self.controller, self.cfg = sim, target, controller, cfg
        self.terrain, self.rng = terrain, rng
        self.substeps = max(1, int(round(1.0 / (target.fps * sim.timestep))))
        self.hinges = sampled_hinges()
        self.sigma_scale = sampling_scale() if cfg.ankle_sigma_scale is None else np.where(
            np.isin(self.hinges, _ankle_hinges()), cfg.ankle_sigma_scale, 1.0)
        self.nq, self.nv = sim.model.nq, sim.model.nv
        self.stats = SearchStats()
        self._pool = rollout.Rollout(nthread=cfg.threads if cfg.threads > 1 else 0)
        self._datas = [mujoco.MjData(sim.model) for _ in range(max(1, cfg.threads))]
        self._goal_cache: dict[int, Goal] = {}
        self._ref_ground_cache: dict[int, float] = {}
        self.lead = velocity_lead(sim.model) if cfg.velocity_feedforward else np.zeros(sim.model.nu)
        self.ramp = (np.arange(self.substeps) + 0.5) / self.substeps  # share of a frame at each physics step's midpoint

    def reference_step(self, k: int) -> np.ndarray:
        """[69] change of the reference part of the targets (angle + lead x rate) from frame k to k + 1."""
        t, last = self.target, self.target.num_frames - 1
        a, b = min(k, last), min(k + 1, last)
        angle = (t.hinge[b] - t.hinge[a] + np.pi) % (2 * np.pi) - np.pi
        return angle + self.lead * (t.hinge_vel[b] - t.hinge_vel[a])

    def clip(self, ctrl: np.ndarray) -> np.ndarray:
        """Targets clipped to the actuators' control ranges (where limited)."""
        lo, hi = self.sim.model.actuator_ctrlrange[:, 0], self.sim.model.actuator_ctrlrange[:, 1]
        return np.where(self.sim.model.actuator_ctrllimited.astype(bool), np.clip(ctrl, lo, hi), ctrl)

    def close(self) -> None:
        self._pool.close()

    # -- pieces ------------------------------------------------------------------------------
    def _ref_ground(self, k: int) -> float:
        if k not in self._ref_ground_cache:
            self._ref_ground_cache[k] = float(self.ground_z(self.target.root_pos[k][None, :2])[0])
        return self._ref_ground_cache[k]

    def goal(self, k: int) -> Goal:
        if k not in self._goal_cache:
            self._goal_cache[k] = self.target.goal(k, self.terrain)
        return self._goal_cache[k]

    def ground_z(self, xy: np.ndarray) -> np.ndarray:
        """[N] terrain height at xy [N, 2] (bilinear between cell centres, clamped like HeightGrid.height_at)."""
        if self.terrain is None:
            return np.zeros(xy.shape[0])
        return bilinear_height(self.terrain, xy)

    def observe(self, states: np.ndarray) -> Observation:
        qpos = states[:, 1:1 + self.nq]
        qvel = states[:, 1 + self.nq:1 + self.nq + self.nv]
        return Observation(qpos=qpos, qvel=qvel, ground_z=self.ground_z(qpos[:, :2]), lead=self.lead)

    def step(self, states: np.ndarray, ctrl: np.ndarray, k: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One 30 Hz control step from frame k for every state: (next states [B, nstate], sensors [B, nsens]).

        With `target_ramp` (and k given) the targets move on by the reference's change from frame k
        to k + 1 across the physics steps (at each step's midpoint); else they hold for the frame.
        """
        control = np.repeat(ctrl[:, None, :], self.substeps, axis=1)
        if self.cfg.target_ramp and k is not None:
            control += self.ramp[:, None] * self.reference_step(k)[None, None, :]
            control = self.clip(control)
        st, sens = self._pool.rollout(self.sim.model, self._datas, states, control, nstep=self.substeps)
        self.stats.rollouts += states.shape[0] * self.substeps
        self.stats.applied_force = max(self.stats.applied_force, applied_force(self._datas))
        return st[:, -1].copy(), sens[:, -1].copy()

    def step_cost(self, obs: Observation, sens: np.ndarray, k: int, prev_sens: np.ndarray | None = None) -> np.ndarray:
        """[B] cost of being in these states at frame k (`prev_sens`: the sensors one control step earlier)."""
        w, g = self.cfg.weights, self.goal(k)
        pos = sens[:, self.sim.sensor_joint_pos].reshape(-1, 24, 3)
        feet = pos[:, FOOT_IDX]
        foot_h = np.abs(feet[..., 2] - g.joint_pos[FOOT_IDX, 2][None]).mean(axis=1)
        slide = np.zeros(pos.shape[0])
        slide_weight = w.foot_slide * self.target.steady[min(k, self.target.num_frames - 1)]
        if prev_sens is not None and slide_weight > 0:
            slide = self.foot_slide(prev_sens, sens)
        rel = pos - pos[:, :1]
        ref_rel = g.joint_pos - g.joint_pos[:1]
        err = np.linalg.norm(rel - ref_rel[None], axis=-1)  # [B, 24]
        m = g.mask.astype(float)
        m[0] = 0.0
        pose = (err * m).sum(1) / max(m.sum(), 1.0)
        infill = (err * (1 - m)).sum(1) / max((1 - m).sum() - 1, 1.0)
        root = obs.qpos[:, :3]
        root_xy = np.linalg.norm(root[:, :2] - g.root_pos[None, :2], axis=-1)
        height = obs.qpos[:, 2] - obs.ground_z
        ref_height = g.root_pos[2] - self._ref_ground(k)
        root_z = np.abs(height - ref_height)
        up = up_axis(obs.qpos[:, 3:7])
        ref_up = up_axis(g.root_quat[None])[0]
        upright = 1.0 - up @ ref_up
        vel = np.linalg.norm(obs.qvel[:, :2] - g.root_vel[None, :2], axis=-1)
        com = sens[:, self.sim.sensor_com]
        com_err = np.linalg.norm((com[:, :2] - root[:, :2]) - (_ref_com_offset(g)[None]), axis=-1)
        fall = (height < self.cfg.fall_height + 0.15).astype(float)
        return (w.pose * pose + w.infill * infill + w.root_xy * root_xy + w.root_z * root_z
                + w.upright * upright + w.root_vel * vel + w.com * com_err + w.fall * fall
                + w.foot_height * foot_h + slide_weight * slide)

    def foot_slide(self, prev_sens: np.ndarray, sens: np.ndarray) -> np.ndarray:
        """[B] sum over the 4 foot bodies of the sole centre's horizontal step (m) where the box's
        lowest corner is within `contact_height` of the ground at both steps (evaluate's FS per step)."""
        pts = np.stack([x[:, self.sim.sensor_foot_points].reshape(x.shape[0], 4, FOOT_POINTS, 3) for x in (prev_sens, sens)])
        ground = self.ground_z(pts[1, :, :, 0, :2].reshape(-1, 2)).reshape(pts.shape[1], 4)
        down = (pts[..., 1:, 2].min(axis=-1) - ground <= self.cfg.contact_height).all(axis=0)  # lowest corner, both steps
        return (np.linalg.norm(pts[1, :, :, 0, :2] - pts[0, :, :, 0, :2], axis=-1) * down).sum(axis=1)

    def targets(self, states: np.ndarray, k: int, offsets: np.ndarray) -> np.ndarray:
        """[B, 69] the controller's PD targets (`interface.pd_targets`: its feedback and this model's
        velocity lead included) plus the sampled offsets on the searched hinges, clipped."""
        ctrl = self.controller.act(self.observe(states), self.goal(k))
        ctrl[:, self.hinges] += offsets
        return self.clip(ctrl)

    # -- the search --------------------------------------------------------------------------
    def run(self, start_state: np.ndarray, k0: int, k1: int) -> tuple[np.ndarray, np.ndarray, int]:
        """Search frames k0..k1; returns (states [F, nstate] for frames k0+1.., ctrl [F, nu], frames done).

        Stops early (frames done < k1 - k0) when the best state has fallen and backtracking is spent.
        """
        cfg = self.cfg
        S = cfg.segment_steps
        n_seg = int(np.ceil((k1 - k0) / S))
        beams: list[np.ndarray] = [np.repeat(start_state[None], 1, axis=0)]
        beam_offsets: list[np.ndarray] = [np.zeros((1, len(self.hinges)))]
        means: list[np.ndarray] = [np.zeros(len(self.hinges))]
        records: list[SegmentRecord] = []
        retries: dict[int, int] = {}
        boost_until = -1
        budget = int(np.ceil(cfg.max_backtracks_per_s * (k1 - k0) / self.target.fps))
        s = 0
        fallen_at = None
        while s < n_seg:
            ka = k0 + s * S
            steps = min(S, k1 - ka)
            mult = 2 if s <= boost_until else 1
            rec, best_cost, mean, fell = self._segment(beams[s], beam_offsets[s], means[s], ka, steps, cfg.samples * mult)
            self.stats.segments += 1
            if (best_cost > cfg.backtrack_cost or fell) and s > 0:
                depth = cfg.backtrack_segments if fell or cfg.cost_backtrack_segments is None else cfg.cost_backtrack_segments
                back = max(0, s - depth)
                if retries.get(back, 0) < cfg.max_retries and budget > 0:
                    retries[back] = retries.get(back, 0) + 1
                    budget -= 1
                    self.stats.backtracks += 1
                    boost_until = s
                    del beams[back + 1:], beam_offsets[back + 1:], means[back + 1:], records[back:]
                    s = back
                    continue
            records.append(rec)
            beams.append(rec.states[:, -1])
            beam_offsets.append(rec.offsets)
            means.append(mean)
            s += 1
            if fell:
                fallen_at = s
                break
        path_states, path_ctrl = self._backtrack(records)
        done = path_states.shape[0]
        if fallen_at is None:
            done = min(done, k1 - k0)
        return path_states[:done], path_ctrl[:done], done

    def _segment(self, beam: np.ndarray, beam_off: np.ndarray, mean: np.ndarray, ka: int, steps: int, n: int):
        cfg = self.cfg
        K = beam.shape[0]
        B = K * n
        eps = self.rng.standard_normal((B, len(self.hinges))) * (cfg.sigma * self.sigma_scale)
        eps[::n] = 0.0  # each beam state keeps one sample at the mean ...
        offsets = mean[None] + eps
        if n > 1:
            offsets[1::n] = 0.0  # ... and one with no offset (the plain controller)
        parent = np.repeat(np.arange(K), n)
        start_off = beam_off[parent] if cfg.ramp_offsets else offsets
        x = beam[parent]
        seg_states = np.empty((B, steps, x.shape[1]))
        seg_ctrl = np.empty((B, steps, self.sim.model.nu))
        cost = np.zeros(B)
        prev = None
        for i in range(steps):
            k = ka + i
            ctrl = self.targets(x, k, start_off + (offsets - start_off) * ((i + 1) / steps))
            x, sens = self.step(x, ctrl, k)
            seg_states[:, i], seg_ctrl[:, i] = x, ctrl
            cost += self.step_cost(self.observe(x), sens, k + 1, prev)
            prev = sens
        y = x
        last = self.target.num_frames - 1
        n_look = self.cfg.lookahead_steps
        for i in range(n_look):
            k = min(ka + steps + i, last)
            ctrl = self.targets(y, k, offsets)
            y, sens = self.step(y, ctrl, k)
            cost += self.step_cost(self.observe(y), sens, min(k + 1, last), prev)
            prev = sens
        cost /= steps + n_look
        cost += cfg.weights.offset * np.mean(offsets ** 2, axis=1) / max(cfg.sigma, 1e-9) ** 2
        keep = np.argsort(cost, kind="stable")[: cfg.beam]
        elite = offsets[keep]
        new_mean = cfg.mean_carry * elite.mean(axis=0)
        rec = SegmentRecord(parent=parent[keep], states=seg_states[keep], ctrl=seg_ctrl[keep], cost=cost[keep], offsets=offsets[keep])
        best = seg_states[keep[0], -1]
        fell = self.is_fallen(best)
        return rec, float(cost[keep[0]]), new_mean, fell

    def is_fallen(self, state: np.ndarray) -> bool:
        """Pelvis below fall_height above the ground, or a non-foot body pressing on the ground."""
        data = self._datas[0]
        mujoco.mj_setState(self.sim.model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_forward(self.sim.model, data)
        return fall_reason(self.sim, data, self.ground_z(data.qpos[None, :2])[0], self.cfg.fall_height) is not None

    @staticmethod
    def _backtrack(records: list[SegmentRecord]) -> tuple[np.ndarray, np.ndarray]:
        if not records:
            return np.empty((0, 0)), np.empty((0, 0))
        idx = 0
        states, ctrls = [], []
        for rec in reversed(records):
            states.append(rec.states[idx])
            ctrls.append(rec.ctrl[idx])
            idx = int(rec.parent[idx])
        return np.concatenate(states[::-1]), np.concatenate(ctrls[::-1])


def velocity_lead(model: mujoco.MjModel) -> np.ndarray:
    """[nu] kd / kp of each position actuator (s): with target q_ref + lead * qdot_ref the actuator force is
    kp (q_ref - q) + kd (qdot_ref - qdot), a PD around the reference rate instead of around rest."""
    kp = model.actuator_gainprm[:, 0]
    kd = -model.actuator_biasprm[:, 2]
    return np.where(kp > 0, kd / np.maximum(kp, 1e-12), 0.0)


def bilinear_height(terrain: HeightGrid, xy: np.ndarray) -> np.ndarray:
    """HeightGrid.height_at without building an interpolator per call (same bilinear rule)."""
    h = terrain.heights
    ny, nx = h.shape
    fx = np.clip((xy[:, 0] - terrain.origin[0]) / terrain.cell - 0.5, 0.0, nx - 1.0)
    fy = np.clip((xy[:, 1] - terrain.origin[1]) / terrain.cell - 0.5, 0.0, ny - 1.0)
    ix = np.minimum(fx.astype(int), nx - 2)
    iy = np.minimum(fy.astype(int), ny - 2)
    tx, ty = fx - ix, fy - iy
    return ((1 - ty) * ((1 - tx) * h[iy, ix] + tx * h[iy, ix + 1]) + ty * ((1 - tx) * h[iy + 1, ix] + tx * h[iy + 1, ix + 1]))


def _ankle_hinges() -> np.ndarray:
    return np.concatenate([3 * (SKELETON.index(n) - 1) + np.arange(3) for n in ("L_Ankle", "R_Ankle")])


DIVERGED_HEIGHT = 3.0  # m: a pelvis this far above the ground under it has left the ground (the physics blew up)
DIVERGED_SPEED = 20.0  # m/s: a pelvis faster than this (a sprinter reaches ~12) likewise


def diverged(qpos: np.ndarray, qvel: np.ndarray, ground_z: float) -> bool:
    """The state is no pedestrian's: non-finite, or the pelvis far above the ground or too fast; a fall
    (reset to the reference), since neither fall rule below would ever see it."""
    if not (np.isfinite(qpos).all() and np.isfinite(qvel).all()):
        return True
    return bool(qpos[2] - ground_z > DIVERGED_HEIGHT or np.linalg.norm(qvel[:3]) > DIVERGED_SPEED)


def fall_reason(sim: SimModel, data: mujoco.MjData, ground_z: float, fall_height: float) -> str | None:
    """Why the humanoid in `data` (after mj_forward) counts as fallen, or None."""
    if diverged(data.qpos, data.qvel, ground_z):
        return "diverged"
    if data.qpos[2] - ground_z < fall_height:
        return "pelvis_low"
    ground = set(sim.ground_geom_ids.tolist())
    feet = set(sim.foot_geom_ids.tolist())
    for c in data.contact[: data.ncon]:
        g1, g2 = int(c.geom1), int(c.geom2)
        other = g2 if g1 in ground else g1 if g2 in ground else None
        if other is not None and other not in feet and c.dist < -0.002:
            return "body_contact"
    return None


def _ref_com_offset(g: Goal) -> np.ndarray:
    """Reference centre-of-mass xy offset from the root (without a goal COM: the mean of the joints)."""
    com = g.joint_pos[:, :2].mean(axis=0) if g.com is None else g.com[:2]
    return com - g.joint_pos[0, :2]
