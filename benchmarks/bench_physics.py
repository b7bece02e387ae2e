"""Physics tracking benchmark: the simulate stage's controller on procedural motions with ground truth.

Cases (issue 9, item 6), 10 s each (`--quick`: 4 s): straight walk, 90-degree turn, stop-and-go,
curb step up and down (10 cm), walking while waving, walking with the legs masked out for 3 s,
run at 2.5 m/s; and a ramp up and down (1:12 on a 5 cm heightfield: the slopes of item 4). Per
case it prints falls, trajectory error (m), MPJPE / G-MPJPE of tracked and of infilled joints
(mm; infilled also for the linear-interpolation baseline), FS (mm/frame), FL (mm), accel error
(mm/frame^2) and CPU seconds per simulated second. Ground truth = the procedural clip (the
reference the controller gets is the same clip: no perception noise).

    python benchmarks/bench_physics.py --quick            # ~4 s clips, the config's search budget
    python benchmarks/bench_physics.py --beam 8 --samples 8  # the budget before 2026-12-18
    python benchmarks/bench_physics.py --leg-armature 0.3   # heavier legs: ~3x less foot sliding on these clean clips
    python benchmarks/bench_physics.py --quick --controller search policy  # the learned policy's rows beside the search's
    python benchmarks/bench_physics.py --quick --controller search policy guarded  # + the policy guarded by the search

`--controller policy` runs `simulate.controller: policy` (the ONNX network alone, one rollout, no
search; `--policy-model` picks the file) and adds a table of where its CPU time goes (observation
building, network, physics, fall checks). `--controller guarded` runs `simulate.controller: guarded`
(the policy drives, the search runs on the windows its check flags; `--guarded-max-cost` overrides
the check's threshold) and adds a table of its windows searched and the CPU of checks and searches.
`search` = the config's search as it is; pd / speed = the search around that feedback controller.
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict
from contextlib import contextmanager

import numpy as np
import yaml

os.environ.setdefault("OMP_NUM_THREADS", "1")

from pacerplus.core.config import load_config  # noqa: E402
from pacerplus.core.heightgrid import HeightGrid  # noqa: E402
from pacerplus.body.humanoid import frame_from_qpos  # noqa: E402
from pacerplus.motion.clip import MotionClip  # noqa: E402
from pacerplus.motion.gestures import Gesture  # noqa: E402
from pacerplus.motion.procedural import PedestrianSpec, Stop, Style, generate  # noqa: E402
from pacerplus.body.skeleton import SKELETON, fk_numpy  # noqa: E402
from pacerplus.stages.evaluate import metrics  # noqa: E402
from pacerplus.body.feet import foot_points_and_ground  # noqa: E402
from pacerplus.core.settings import from_section  # noqa: E402
from pacerplus.stages.simulate.settings import SimulateSettings  # noqa: E402
from pacerplus.stages.simulate.stage import run_variant, start_frame  # noqa: E402
from pacerplus.stages.simulate.prior import linear_interpolation_baseline  # noqa: E402


def curb_terrain() -> HeightGrid:
    """A 10 cm curb: up at x = 3 m, down again at x = 7 m (2 cm cells)."""
    cell = 0.02
    xs = np.arange(-2.0, 30.0, cell)
    ys = np.arange(-3.0, 3.0, cell)
    h = np.where((xs >= 3.0) & (xs < 7.0), 0.10, 0.0)[None].repeat(len(ys), 0)
    return HeightGrid(origin=(-2.0, -3.0), cell=cell, heights=h)


def ramp_terrain(grade: float = 1 / 12, run: float = 4.0, cell: float = 0.05) -> HeightGrid:
    """A ramp up and down again: flat to x = 2 m, up at `grade` for `run` m, 2 m flat on top, down
    at the same grade (1:12, the steepest wheelchair ramp the US ADA standards allow: 0.33 m up
    over 4 m). A heightfield of the terrain stage's 5 cm cells, as LiDAR-rebuilt ground is."""
    xs = np.arange(-2.0, 30.0, cell) + cell / 2
    ys = np.arange(-3.0, 3.0, cell)
    top = run * grade
    h = np.clip((xs - 2.0) * grade, 0.0, top) - np.clip((xs - 4.0 - run) * grade, 0.0, top)
    return HeightGrid(origin=(-2.0, -3.0), cell=cell, heights=h[None].repeat(len(ys), 0))


def cases(duration: float) -> dict[str, tuple[PedestrianSpec, HeightGrid | None, str]]:
    """name -> (motion spec, terrain, which mask)."""
    style = Style()
    far = (40.0, 0.0)
    d = duration
    return {
        "straight": (PedestrianSpec(path=[(0, 0), far], speed=1.3, duration=d, style=style), None, "all"),
        "turn90": (PedestrianSpec(path=[(0, 0), (0.4 * 1.3 * d, 0), (0.4 * 1.3 * d, 20)], speed=1.3, duration=d, style=style), None, "all"),
        "stop_go": (PedestrianSpec(path=[(0, 0), far], speed=1.3, duration=d, stops=[Stop(0.3 * d, 0.25 * d)], style=style), None, "all"),
        "curb": (PedestrianSpec(path=[(0, 0), far], speed=1.3, duration=d, style=style), curb_terrain(), "all"),
        "ramp": (PedestrianSpec(path=[(0, 0), far], speed=1.3, duration=d, style=style), ramp_terrain(), "all"),
        "wave": (PedestrianSpec(path=[(0, 0), far], speed=1.3, duration=d, style=style,
                                gestures=[Gesture("wave", 0.2 * d, 0.8 * d, params={"side": "right"})]), None, "all"),
        "legs_masked": (PedestrianSpec(path=[(0, 0), far], speed=1.3, duration=d, style=style), None, "legs_gap"),
        "run": (PedestrianSpec(path=[(0, 0), (80, 0)], speed=2.5, duration=d, style=style), None, "all"),
    }


def make_mask(kind: str, clip: MotionClip) -> np.ndarray:
    mask = np.ones((clip.num_frames, 24), bool)
    if kind == "legs_gap":  # legs hidden for 3 s (or 30 % of a short clip) in the middle
        gap = min(3.0, 0.3 * clip.duration)
        t = clip.times - clip.t0
        rows = (t >= 0.5 * clip.duration - gap / 2) & (t < 0.5 * clip.duration + gap / 2)
        legs = [j for j in SKELETON.parts["lower"] if j != 0]
        mask[np.ix_(rows, legs)] = False
    return mask


def ground_of(terrain: HeightGrid | None, xy: np.ndarray) -> np.ndarray:
    return np.zeros(xy.shape[:-1]) if terrain is None else terrain.height_at(xy)


def feet_on_ground(pos: np.ndarray, quat: np.ndarray, terrain: HeightGrid | None) -> tuple[np.ndarray, np.ndarray]:
    """The evaluate stage's FS/FL points [T, 4, 3] (lowest corner z, fixed sole-centre xy) and the ground level under them [T, 4]."""
    return foot_points_and_ground(pos, quat, lambda xy: ground_of(terrain, xy))


def sim_and_gt_feet(qpos: np.ndarray, gt: MotionClip, terrain: HeightGrid | None,
                    k0: int) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """`feet_on_ground` of the simulation and of the ground truth, both from frame k0."""
    return (feet_on_ground(*fk_numpy(*frame_from_qpos(qpos[k0:])), terrain),
            feet_on_ground(*(a[k0:] for a in gt.fk()), terrain))


def fs_split(qpos: np.ndarray, touching: np.ndarray, gt: MotionClip, terrain: HeightGrid | None, k0: int) -> dict[str, float]:
    """`metrics.foot_sliding_split` (mm/frame) of the simulation from frame k0 (with its recorded foot
    contacts `touching [T, 4]`) and, prefixed `gt_`, of the ground truth over the same frames."""
    sim_feet, gt_feet = sim_and_gt_feet(qpos, gt, terrain, k0)
    sim = metrics.foot_sliding_split(*sim_feet, touching=touching[k0:])
    ref = metrics.foot_sliding_split(*gt_feet)
    return {**{k: 1000.0 * v for k, v in sim.items()}, **{f"gt_{k}": 1000.0 * v for k, v in ref.items()}}


def evaluate(qpos: np.ndarray, gt: MotionClip, mask: np.ndarray, terrain: HeightGrid | None, k0: int) -> dict[str, float]:
    root, lq = frame_from_qpos(qpos)
    pos, quat = fk_numpy(root, lq)
    g_pos = gt.joint_positions()
    sl = slice(k0, None)
    pos, quat, g_pos, m = pos[sl], quat[sl], g_pos[sl], mask[sl]
    feet, ground = feet_on_ground(pos, quat, terrain)
    pelvis_h = pos[:, 0, 2] - ground_of(terrain, pos[:, 0, :2])
    mm = 1000.0
    return {
        "traj_m": metrics.trajectory_error(pos[:, 0, :2], g_pos[:, 0, :2]),
        "final_m": float(np.linalg.norm(pos[-1, 0, :2] - g_pos[-1, 0, :2])),
        "mpjpe_tr": mm * metrics.mpjpe(pos, g_pos, m),
        "gmpjpe_tr": mm * metrics.g_mpjpe(pos, g_pos, m),
        "mpjpe_inf": mm * metrics.mpjpe(pos, g_pos, ~m),
        "gmpjpe_inf": mm * metrics.g_mpjpe(pos, g_pos, ~m),
        "fs": mm * metrics.foot_sliding(feet, ground),
        "fl": mm * metrics.foot_penetration(feet, ground),
        "accel": mm * metrics.accel_error(pos, g_pos),
        "fall_frames": int(metrics.fall_frames(pelvis_h).sum()),
    }


def user_simulate(path: str | None) -> dict:
    """The `simulate` section of a user config file as written (empty without one)."""
    if path is None:
        return {}
    with open(path) as f:
        return (yaml.safe_load(f) or {}).get("simulate") or {}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="4 s clips instead of 10 s")
    ap.add_argument("--duration", type=float, default=None, help="clip length (s), overrides --quick")
    ap.add_argument("--cases", nargs="*", default=None, help="subset of case names")
    ap.add_argument("--beam", type=int, default=None)
    ap.add_argument("--samples", type=int, default=None)
    ap.add_argument("--lookahead", type=int, default=None, help="lookahead control steps")
    ap.add_argument("--controller", nargs="+", default=None, choices=["pd", "speed", "search", "policy", "guarded"],
                    help="one row set per controller: search (the config's), a feedback controller inside the search, "
                         "policy (the learned network alone) or guarded (the policy, searched where its check flags a window); "
                         "several = side by side on the same cases and seeds")
    ap.add_argument("--policy-model", default=None, help="the ONNX policy for --controller policy / guarded (default: simulate.controller_params.policy.model)")
    ap.add_argument("--guarded-max-cost", type=float, default=None, help="controller_params.guarded.max_cost for --controller guarded")
    ap.add_argument("--leg-armature", type=float, default=None, help="hinge armature of the legs (kg m^2), e.g. 0.3")
    ap.add_argument("--sigma", type=float, default=None, help="std of the sampled PD-target offsets (rad)")
    ap.add_argument("--no-feedforward", action="store_true", help="PD around rest velocity (no reference-rate feedforward)")
    ap.add_argument("--no-fallback", action="store_true", help="no fallback settings (simulate.fallback: [])")
    ap.add_argument("--config", default=None, help="a user config YAML merged over the default (e.g. other simulate settings)")
    ap.add_argument("--trajectory-smoothing", type=float, default=None,
                    help="goal root xy low-pass (s; default 0 unless --config sets it): the stage default (0.2) filters "
                         "perceived box-track jitter, these references are clean")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--gait", action="store_true",
                    help="also print the gait timing (flight share, frames per stance) of each row and of its ground truth")
    ap.add_argument("--fs-split", action="store_true",
                    help="also print where FS comes from: touchdown / stance / lift-off steps, and steps with the foot "
                         "touching the ground at both, one or neither frame (metrics.foot_sliding_split), beside the ground truth's")
    ap.add_argument("--seed", type=int, nargs="+", default=[0],
                    help="search seed(s); with several, each case runs once per seed (rows 'case/sN') and a spread table follows")
    args = ap.parse_args()
    duration = args.duration or (4.0 if args.quick else 10.0)
    search = {k: v for k, v in (("beam", args.beam), ("samples", args.samples), ("lookahead_steps", args.lookahead),
                                ("sigma", args.sigma)) if v is not None}
    over: dict = {"simulate": {"search": search}}
    controllers = args.controller or ["search"]
    inner = [c for c in controllers if c not in ("search", "policy", "guarded")]
    if len(inner) > 1:
        ap.error("give at most one feedback controller (pd | speed) with --controller")
    if inner:
        over["simulate"]["controller"] = inner[0]
    if args.leg_armature is not None:
        over["simulate"]["leg_armature"] = args.leg_armature
    if args.no_feedforward:
        over["simulate"]["velocity_feedforward"] = False
    if args.no_fallback:
        over["simulate"]["fallback"] = []
    if args.trajectory_smoothing is not None or "trajectory_smoothing" not in user_simulate(args.config):
        over["simulate"]["trajectory_smoothing"] = args.trajectory_smoothing or 0.0
    section = load_config(args.config, overrides=over)["simulate"]
    sections = {c: section for c in controllers if c not in ("policy", "guarded")}
    for learned in [c for c in controllers if c in ("policy", "guarded")]:
        params: dict = {"policy": {"model": args.policy_model}} if args.policy_model else {}
        if learned == "guarded" and args.guarded_max_cost is not None:
            params["guarded"] = {"max_cost": args.guarded_max_cost}
        pol = {"controller": learned, **({"controller_params": params} if params else {})}
        sections[learned] = load_config(args.config, overrides={"simulate": {**over["simulate"], **pol}})["simulate"]
        from pacerplus.stages.simulate.budget import check_policy_model

        check_policy_model(from_section(SimulateSettings, sections[learned], "simulate"))
        cp = sections[learned]["controller_params"]
        print(f"# {learned}: {cp['policy']['model']} " + ("(one rollout, no search; falls reset like the search's)" if learned == "policy"
              else f"(the policy, searched where a window's check flags it: {cp['guarded']})"))
    s = section["search"]
    print(f"# bench_physics: {duration:.0f} s clips, controller={section['controller']} (speed params {section['controller_params']['speed']}), beam={s['beam']} x samples={s['samples']}, "
          f"segment={s['segment_steps']} + lookahead={s['lookahead_steps']} steps @30 Hz, sigma={s['sigma']}, physics dt={section['timestep']:.5f} s ({section['integrator']}), "
          f"velocity feedforward={section['velocity_feedforward']}, leg armature={section['leg_armature']}, armature={section['armature']}, "
          f"fallback={section.get('fallback') or []}, trajectory smoothing={section['trajectory_smoothing']} s, "
          f"threads={args.threads}, seed={' '.join(map(str, args.seed))}")
    print("# metrics vs the procedural ground truth at 30 Hz; tr = tracked joints (mask 1), inf = infilled (mask 0); "
          "lin = linear interpolation baseline for the infilled joints")
    head = ("case", "falls", "traj_m", "final_m", "MPJPE_tr", "GMPJPE_tr", "MPJPE_inf", "MPJPE_inf_lin", "GMPJPE_inf", "FS", "FL", "accel", "cpu_s/s", "wall_s")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    todo = cases(duration)
    names = args.cases or list(todo)
    spread: dict[str, list[tuple[int, float, float, float]]] = {}
    splits: dict[str, dict[str, float]] = {}
    timings: dict[str, dict[str, float]] = {}
    costs: dict[str, dict[str, float]] = {}
    guards: dict[str, dict] = {}
    for name in names:
        spec, terrain, mask_kind = todo[name]
        gt = generate(spec, terrain)
        mask = make_mask(mask_kind, gt)
        k0 = start_frame(mask)
        variant = "masked" if mask_kind != "all" else "full"
        lin = linear_interpolation_baseline(gt, mask)
        lin_inf = 1000.0 * metrics.mpjpe(lin.joint_positions()[k0:], gt.joint_positions()[k0:], ~mask[k0:])
        sim_s = gt.duration - k0 / 30.0
        for seed, ctrl_name in ((sd, c) for sd in args.seed for c in sections):
            t_wall = time.time()
            with _profiled(ctrl_name == "policy") as prof:
                res, arrays, _ = run_variant(gt, mask, variant, from_section(SimulateSettings, sections[ctrl_name], "simulate"),
                                             terrain, seed, args.threads, k0)
            wall = time.time() - t_wall
            ev = evaluate(arrays["qpos"], gt, mask, terrain, k0)
            label = name if len(args.seed) == 1 else f"{name}/s{seed}"
            label = label if len(sections) == 1 else f"{label} ({ctrl_name})"
            if prof is not None:
                costs[label] = {k: v / sim_s for k, v in {**prof, "total": res.cpu_seconds}.items()}
            if res.guarded is not None:
                guards[label] = {**res.guarded, "sim_s": sim_s, "total": res.cpu_seconds, "falls": len(res.falls)}
            row = (label, f"{len(res.falls)}", f"{ev['traj_m']:.2f}", f"{ev['final_m']:.2f}", f"{ev['mpjpe_tr']:.0f}", f"{ev['gmpjpe_tr']:.0f}",
                   _f(ev["mpjpe_inf"]), _f(lin_inf), _f(ev["gmpjpe_inf"]), f"{ev['fs']:.1f}", f"{ev['fl']:.1f}", f"{ev['accel']:.1f}",
                   f"{res.cpu_seconds / sim_s:.{ {'policy': 3, 'guarded': 2}.get(ctrl_name, 1)}f}", f"{wall:.0f}")
            print("| " + " | ".join(row) + " |", flush=True)
            spread.setdefault(name, []).append((len(res.falls), ev["traj_m"], ev["fs"], res.cpu_seconds / sim_s))
            if args.fs_split:
                splits[label] = fs_split(arrays["qpos"], arrays["foot_contact"], gt, terrain, k0)
            if args.gait:
                timings[label] = gait_timing(arrays["qpos"], gt, terrain, k0)
    if len(args.seed) > 1:
        print_spread(spread)
    if splits:
        print_fs_split(splits)
    if timings:
        print_gait_timing(timings)
    if costs:
        print_policy_costs(costs)
    if guards:
        print_guarded(guards)


@contextmanager
def _profiled(on: bool):
    """CPU seconds of the policy rollout's parts (observation, network, MuJoCo steps, fall check), by wrapping them."""
    if not on:
        yield None
        return
    import mujoco

    from pacerplus.stages.simulate.policy.controller import PolicyController
    from pacerplus.stages.simulate.policy.runtime import OnnxPolicy
    from pacerplus.stages.simulate import runner

    spent: dict[str, float] = defaultdict(float)
    parts = [(PolicyController, "observation", "observation"), (OnnxPolicy, "__call__", "network"),
             (mujoco, "mj_step", "physics"), (runner, "_fallen", "fall_check")]
    saved = [(cls, attr, getattr(cls, attr)) for cls, attr, _ in parts]

    def timed(fn, key):
        def wrapper(*a, **kw):
            t = time.process_time()
            try:
                return fn(*a, **kw)
            finally:
                spent[key] += time.process_time() - t
        return wrapper

    for (cls, attr, key), (_, _, fn) in zip(parts, saved):
        setattr(cls, attr, timed(fn, key))
    try:
        yield spent
    finally:
        for cls, attr, fn in saved:
            setattr(cls, attr, fn)


def print_policy_costs(costs: dict[str, dict[str, float]]) -> None:
    """Where the policy rollout's CPU time goes (CPU s per simulated s; 'rest' = goals, ctrl, bookkeeping)."""
    print("\n# policy cost (CPU s per simulated s): observation building | network (onnxruntime) | physics (MuJoCo steps) | "
          "fall check | rest; total = the rollout's process time")
    print("| case | observation | network | physics | fall_check | rest | total |")
    print("|---|---|---|---|---|---|---|")
    for label, c in costs.items():
        parts = [c.get(k, 0.0) for k in ("observation", "network", "physics", "fall_check")]
        print(f"| {label} | " + " | ".join(f"{x:.4f}" for x in parts) + f" | {c['total'] - sum(parts):.4f} | {c['total']:.4f} |")


def print_guarded(guards: dict[str, dict]) -> None:
    """controller guarded: windows searched, and the CPU s per simulated s of the policy + checks and of the searches."""
    print("\n# guarded: windows = search segments simulated; searched = covered by a search the check triggered; CPU s per simulated s")
    print("| case | windows | checked | searched | searched_% | searches | policy+check | search | total |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, g in guards.items():
        print(f"| {label} | {g['windows']} | {g['checked']} | {g['searched_windows']} | {100 * g['searched_windows'] / max(g['windows'], 1):.0f} | "
              f"{g['searches']} | {g['check_cpu_s'] / g['sim_s']:.3f} | {g['search_cpu_s'] / g['sim_s']:.3f} | {g['total'] / g['sim_s']:.3f} |")


def gait_timing(qpos: np.ndarray, gt: MotionClip, terrain: HeightGrid | None, k0: int) -> dict[str, float]:
    """`metrics.gait_timing` of the simulation from frame k0 and, prefixed `gt_`, of the ground truth over the same frames."""
    sim_feet, gt_feet = sim_and_gt_feet(qpos, gt, terrain, k0)
    sim, ref = metrics.gait_timing(*sim_feet), metrics.gait_timing(*gt_feet)
    return {**sim, **{f"gt_{k}": v for k, v in ref.items()}}


def print_gait_timing(timings: dict[str, dict[str, float]]) -> None:
    """The gait timing table: share of frames with no foot down, and frames per stance, simulated and ground truth."""
    print("\n# gait timing: a foot is down within 2 cm (as FS counts contact); flight = share of frames with neither foot down, "
          "stance = mean frames a foot stays down; gt = the ground truth over the same frames")
    print("| case | flight | gt flight | stance frames | gt stance frames |")
    print("|---|---|---|---|---|")
    for label, t in timings.items():
        print(f"| {label} | {_f(t['flight_share'], 2)} | {_f(t['gt_flight_share'], 2)} | {_f(t['contact_frames'], 1)} | {_f(t['gt_contact_frames'], 1)} |")


SPLIT_COLUMNS = ("touchdown", "stance", "lift_off", "touching_2", "touching_1", "touching_0", "gt_touchdown", "gt_stance", "gt_lift_off")


def print_fs_split(splits: dict[str, dict[str, float]]) -> None:
    """The FS split table (mm/frame; each group of shares adds up to the row's FS)."""
    print("\n# FS split (mm/frame): by place in the contact run, then by frames of the step the foot body touched the "
          "ground (2, 1, 0 = hovering within 2 cm); each group adds up to FS; gt = the ground truth over the same frames")
    print("| case | " + " | ".join(SPLIT_COLUMNS) + " |")
    print("|---|" + "---|" * len(SPLIT_COLUMNS))
    for label, split in splits.items():
        print(f"| {label} | " + " | ".join(_f(split[c], 2) for c in SPLIT_COLUMNS) + " |")


def print_spread(spread: dict[str, list[tuple[int, float, float, float]]]) -> None:
    """Per case over the seeds: total falls, and min-max of trajectory error, FS and CPU s per simulated s."""
    print("\n# spread over the seeds (min-max)")
    print("| case | falls (total) | traj_m | FS | cpu_s/s |")
    print("|---|---|---|---|---|")
    for name, rows in spread.items():
        falls, traj, fs, cpu = (np.array(col, float) for col in zip(*rows))
        print(f"| {name} | {int(falls.sum())} | {traj.min():.2f}-{traj.max():.2f} | {fs.min():.1f}-{fs.max():.1f} | {cpu.min():.1f}-{cpu.max():.1f} |")


def _f(x: float, digits: int = 0) -> str:
    return "n/a" if not np.isfinite(x) else f"{x:.{digits}f}"


if __name__ == "__main__":
    main()
