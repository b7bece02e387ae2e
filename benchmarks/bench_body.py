"""Body/motion benchmark: prints timings and quality figures (never asserts).

Run: OMP_NUM_THREADS=1 python benchmarks/bench_body.py
"""

from __future__ import annotations

import time

import mujoco
import numpy as np
import torch

from pacerplus.body.humanoid import build_humanoid, set_state_from_frame, standing_qpos
from pacerplus.motion.bvh import bvh_text
from pacerplus.motion.procedural import PedestrianSpec, generate
from pacerplus.core.rotations import to_scipy
from pacerplus.body.skeleton import SKELETON, fk_numpy, fk_torch, foot_lowest_points


def timed(fn, repeat: int = 3) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def foot_sliding_mm(clip) -> float:
    pos, quat = clip.fk()
    low = foot_lowest_points(pos, quat)
    pts = np.empty_like(low)
    for f, name in enumerate(("L_Ankle", "L_Toe", "R_Ankle", "R_Toe")):
        j = SKELETON.index(name)
        box = SKELETON.geoms[j]["box"]
        pts[:, f] = pos[:, j] + to_scipy(quat[:, j]).apply(np.array(box["pos"]) - [0, 0, box["size"][2]])
    pts[..., 2] = low[..., 2]
    c = pts[..., 2] <= 0.02
    ev = c[:-1] & c[1:]
    step = np.linalg.norm(np.diff(pts[..., :2], axis=0), axis=-1)
    return 1000 * float(step[ev].mean())


def main() -> None:
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    T = 300
    lq = to_scipy(np.tile([1.0, 0, 0, 0], (T * 24, 1))).as_quat()
    lq = np.roll(lq, 1, axis=1).reshape(T, 24, 4) + rng.normal(scale=0.1, size=(T, 24, 4))
    lq /= np.linalg.norm(lq, axis=-1, keepdims=True)
    root = rng.normal(size=(T, 3))
    t_np, _ = timed(lambda: fk_numpy(root, lq))
    rt, lt = torch.tensor(root), torch.tensor(lq)
    t_th, _ = timed(lambda: fk_torch(rt, lt))
    print(f"fk_numpy  {T} frames: {1e3 * t_np:7.1f} ms  ({T / t_np:,.0f} frames/s)")
    print(f"fk_torch  {T} frames: {1e3 * t_th:7.1f} ms  ({T / t_th:,.0f} frames/s, 1 thread)")

    for speed in (0.0, 0.8, 1.3, 2.0, 3.0):
        spec = PedestrianSpec(path=[(0, 0), (10, 0), (12, 3)] if speed > 0 else [(0, 0)], speed=speed, seed=1,
                              duration=10.0)
        t_gen, clip = timed(lambda: generate(spec), repeat=1)
        fs = foot_sliding_mm(clip)
        print(f"generate  {speed:.1f} m/s, {clip.duration:4.1f} s clip: {t_gen:5.2f} s  "
              f"({clip.num_frames / t_gen:5.0f} frames/s)  FS {fs:.2f} mm/frame")

    model = build_humanoid()
    data = mujoco.MjData(model)
    data.qpos[:] = standing_qpos()
    data.ctrl[:] = data.qpos[7:]

    def stand(n=1200):
        for _ in range(n):
            mujoco.mj_step(model, data)

    t_step, _ = timed(lambda: stand(), repeat=1)
    print(f"mj_step   flat floor, standing PD: {1200 / t_step:,.0f} steps/s  (pelvis z after 10 s {data.qpos[2]:.3f} m)")
    t_set, _ = timed(lambda: [set_state_from_frame(model, data, clip, k) for k in range(clip.num_frames)], repeat=1)
    print(f"set_state_from_frame: {clip.num_frames / t_set:,.0f} frames/s")
    t_bvh, text = timed(lambda: bvh_text(clip), repeat=1)
    print(f"bvh_text  {clip.num_frames} frames: {t_bvh:.2f} s  ({len(text) / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
