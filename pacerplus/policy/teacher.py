"""The teacher: the simulate stage's beam search, run on a corpus reference, and the short search
that labels any state (`Labeller.label`), which DAgger reuses on the states a student visits.

Everything comes from the product's `simulate` config section through the stage's own builders
(`setting`, `fallback_settings`, `build_controller`, `infill`, `smooth_trajectory`), so the
teacher is exactly the tracker the pipeline runs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.settings import from_section
from pacerplus.stages.simulate.controllers import build_controller
from pacerplus.stages.simulate.settings import SimulateSettings
from pacerplus.stages.simulate.stage import fallback_settings, setting, smooth_trajectory, start_frame
from pacerplus.stages.simulate.interface import Controller
from pacerplus.stages.simulate.prior import infill
from pacerplus.stages.simulate.runner import Setting, SimResult, simulate
from pacerplus.stages.simulate.search import SIGMA_SCALE, BeamSearch, SearchConfig
from pacerplus.stages.simulate.target import TrackingTarget, build_target
from pacerplus.body.skeleton import SKELETON
from pacerplus.policy.corpus import Reference


@dataclass(frozen=True)
class Teacher:
    """The tracker of one reference: target, main setting, fallbacks, controller, config section."""

    target: TrackingTarget
    main: Setting
    fallbacks: list[Setting]
    controller: Controller
    section: dict[str, Any]
    terrain: HeightGrid | None
    start_frame: int


def teacher_target(ref: Reference, section: dict[str, Any]) -> TrackingTarget:
    """The target the simulate stage's `masked` variant builds: infill prior, smoothed trajectory."""
    s = from_section(SimulateSettings, section, "simulate")
    nominal = smooth_trajectory(infill(ref.clip, ref.mask, ref.terrain), s.trajectory_smoothing)
    return build_target(nominal, ref.mask, ref.terrain)


def build_teacher(ref: Reference, section: dict[str, Any]) -> Teacher:
    """The product's tracker for `ref` (one rollout thread)."""
    s = from_section(SimulateSettings, section, "simulate")
    return Teacher(teacher_target(ref, section), setting(s, ref.terrain, 1),
                   [setting(fb, ref.terrain, 1) for fb in fallback_settings(s)],
                   build_controller(s, name="pd" if s.controller == "policy" else None), section, ref.terrain,
                   start_frame(ref.mask))


def clean_path(teacher: Teacher, seed: int) -> SimResult:
    """The full beam search over the reference (with the stage's fall handling and fallbacks)."""
    s = from_section(SimulateSettings, teacher.section, "simulate")
    return simulate(teacher.main.sim, teacher.target, teacher.controller, teacher.main.cfg, teacher.terrain, seed,
                    start_frame=teacher.start_frame, reset_delay=s.reset_delay, fallbacks=teacher.fallbacks,
                    fallback_lead=s.fallback_lead, fallback_hold=s.fallback_hold)


def frame_settings(res: SimResult, num_frames: int) -> np.ndarray:
    """[T] which setting (0 = main, i = fallback i) simulated the step from each frame (-1: none)."""
    out = np.full(num_frames, -1, np.int8)
    for piece in res.windows:
        out[piece["start"]:piece["end"]] = piece["setting"]
    return out


@dataclass(frozen=True)
class LabelConfig:
    window: int = 6  # control steps searched from the state
    beam: int = 4
    samples: int = 8
    lookahead_steps: int | None = None  # None: the teacher's


@dataclass(frozen=True)
class Label:
    ctrl: np.ndarray  # [nu] PD targets of the first control step from the state (noise-free)
    ok: bool  # the short search got through its window without a fall
    frames: int  # control steps the search covered


class Labeller:
    """Labels states of one reference with a short beam search started at the state (the main setting).

    `label(state, frame)` is the teacher's answer at any state, on or off the clean path: a search
    of `window` control steps from (state, frame) with a small beam; the ctrl of its first step.
    Deterministic: each call draws from its own generator, seeded by (seed, frame, key).
    """

    def __init__(self, teacher: Teacher, cfg: LabelConfig, seed: int):
        base = teacher.main.cfg
        look = base.lookahead_steps if cfg.lookahead_steps is None else int(cfg.lookahead_steps)
        self.cfg = cfg
        self.search_cfg: SearchConfig = dataclasses.replace(base, beam=int(cfg.beam), samples=int(cfg.samples), lookahead_steps=look)
        self.search = BeamSearch(teacher.main.sim, teacher.target, teacher.controller, self.search_cfg, teacher.terrain,
                                 np.random.default_rng(seed))
        self.seed = int(seed)
        self.num_frames = teacher.target.num_frames
        self.calls = 0

    def label(self, state: np.ndarray, frame: int, key: int = 0) -> Label:
        """The teacher's ctrl at `state` (full physics state) and reference `frame`."""
        k1 = min(int(frame) + int(self.cfg.window), self.num_frames - 1)
        if k1 <= frame:
            raise ValueError(f"frame {frame}: no reference frames left to label from (clip has {self.num_frames})")
        self.search.rng = np.random.default_rng([self.seed, int(frame), int(key)])
        path, ctrl, done = self.search.run(np.asarray(state, float), int(frame), k1)
        self.calls += 1
        ok = done >= k1 - frame and not self.search.is_fallen(path[done - 1])
        return Label(ctrl[0].copy(), bool(ok), int(done))

    def step(self, state: np.ndarray, ctrl: np.ndarray, frame: int) -> np.ndarray:
        """The state one control step later under `ctrl` (the search's own physics step)."""
        nxt, _ = self.search.step(np.asarray(state, float)[None], np.asarray(ctrl, float)[None], int(frame))
        return nxt[0]

    def is_fallen(self, state: np.ndarray) -> bool:
        return self.search.is_fallen(state)

    def clip(self, ctrl: np.ndarray) -> np.ndarray:
        return self.search.clip(ctrl)

    def close(self) -> None:
        self.search.close()


def noise_scale(ankle_scale: float) -> np.ndarray:
    """[69] per hinge multiplier of the branch noise sigma (`ankle_scale` on the ankles, 1 elsewhere)."""
    scale = np.ones(3 * (SKELETON.num_joints - 1))
    for name in SIGMA_SCALE:
        j = SKELETON.index(name)
        scale[3 * (j - 1):3 * j] = ankle_scale
    return scale


@dataclass
class Branches:
    """Rows of noisy branches: row j + 1 of a branch = step(row j's state, row j's exec) (when executed)."""

    state: np.ndarray  # [M, nstate]
    label: np.ndarray  # [M, nu] the teacher's noise-free ctrl at the state
    exec_ctrl: np.ndarray  # [M, nu] the ctrl executed from the state (label + noise), = label where not executed
    executed: np.ndarray  # [M] bool
    label_ok: np.ndarray  # [M] bool
    frame: np.ndarray  # [M] reference frame of the state
    branch: np.ndarray  # [M] branch number
    step: np.ndarray  # [M] step within the branch (0 = the clean-path state)
    labels: int = 0  # label searches run


def run_branches(labeller: Labeller, clean_states: np.ndarray, clean_ctrl: np.ndarray, clean_frames: np.ndarray,
                 usable: np.ndarray, clean_is_label: np.ndarray, every: int, length: int, sigma: float, ankle_scale: float,
                 seed: int) -> Branches:
    """Branch off the clean path every `every` rows (where `usable`): `length` steps of (label + noise)
    in the labeller's physics (the main setting), each reached state labelled. Row 0 of a branch is
    the clean-path state, labelled with the clean ctrl where `clean_is_label` (the main setting
    simulated that row), else by the labeller. A branch stops early when its state has fallen (the
    fallen state is not kept)."""
    nu = clean_ctrl.shape[1]
    rows: dict[str, list] = {k: [] for k in ("state", "label", "exec_ctrl", "executed", "label_ok", "frame", "branch", "step")}
    scale = sigma * noise_scale(ankle_scale)
    n_branch = 0
    last = labeller.num_frames - 1
    if every > 0 and length > 0:
        starts = [i for i in range(every // 2, len(clean_frames), every)
                  if usable[i] and clean_frames[i] + length + 1 <= last]
        for i in starts:
            rng = np.random.default_rng([int(seed), 2, int(clean_frames[i])])
            x, k, lab, ok = clean_states[i], int(clean_frames[i]), clean_ctrl[i], True
            if not clean_is_label[i]:
                got = labeller.label(x, k, key=1000 * n_branch + 999)
                lab, ok = got.ctrl, got.ok
            for j in range(length + 1):
                noisy = j < length
                u = labeller.clip(lab + rng.standard_normal(nu) * scale) if noisy else lab
                for key, v in (("state", x), ("label", lab), ("exec_ctrl", u), ("executed", noisy), ("label_ok", ok),
                               ("frame", k), ("branch", n_branch), ("step", j)):
                    rows[key].append(v)
                if not noisy:
                    break
                x, k = labeller.step(x, u, k), k + 1
                if labeller.is_fallen(x):
                    rows["executed"][-1] = False  # its successor is not kept
                    break
                got = labeller.label(x, k, key=1000 * n_branch + j)
                lab, ok = got.ctrl, got.ok
            n_branch += 1
    nstate = clean_states.shape[1]
    return Branches(
        state=np.array(rows["state"], float).reshape(-1, nstate), label=np.array(rows["label"], float).reshape(-1, nu),
        exec_ctrl=np.array(rows["exec_ctrl"], float).reshape(-1, nu), executed=np.array(rows["executed"], bool),
        label_ok=np.array(rows["label_ok"], bool), frame=np.array(rows["frame"], np.int32),
        branch=np.array(rows["branch"], np.int32), step=np.array(rows["step"], np.int16), labels=labeller.calls)
