"""Waymo v1 -> v2 conversion benchmark at Waymo-like sizes: prints figures, asserts nothing.

Writes a v1 TFRecord segment of N frames shaped like a real one (5 cameras: FRONT and the front
sides 1920x1280, the sides 1920x886, JPEG; TOP 64 x 2650 range image with both returns and its
per-pixel pose; FRONT / SIDE / REAR 200 x 600 range images the converter skips; ~20 labelled
objects a frame with pedestrian keypoints), then times `pacerplus convert v1-to-v2` on it in a
child process: wall and CPU seconds, MB/s, frames/s and the child's peak RSS. Several lengths
show whether memory stays flat in the segment's length.

    python benchmarks/bench_waymo_v1.py --frames 40 80 --dir /tmp/v1bench
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from pacerplus.io.waymo import range_image as ri
from pacerplus.io.waymo_v1 import frame_pb2 as pb
from pacerplus.io.waymo_v1.encode import compress_matrix
from pacerplus.io.waymo_v1.tfrecord import encode_record

CAMERAS = {1: (1920, 1280), 2: (1920, 1280), 3: (1920, 1280), 4: (1920, 886), 5: (1920, 886)}
TOP_SHAPE = (64, 2650)
SIDE_SHAPE = (200, 600)
VARIANTS = 4  # distinct images / range images, cycled (compressing every frame's own would take minutes)


def _jpeg(rng: np.random.Generator, size: tuple[int, int]) -> bytes:
    w, h = size
    base = cv2.resize(rng.integers(0, 255, (h // 32, w // 32, 3), dtype=np.uint8), (w, h), interpolation=cv2.INTER_CUBIC)
    noisy = np.clip(base.astype(np.int16) + rng.integers(-2, 3, base.shape), 0, 255).astype(np.uint8)
    return cv2.imencode(".jpg", noisy, [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes()


def _range(rng: np.random.Generator, shape: tuple[int, int], incl: np.ndarray, noise: bool = True) -> np.ndarray:
    """Ground seen from 2 m up, with noise and ~8 % no-return pixels (`noise`; else smooth, no intensity)."""
    h, w = shape
    dirs = ri.ray_directions(h, w, np.eye(4), incl)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(dirs[..., 2] < -1e-3, -2.0 / dirs[..., 2], 0.0)
    t = np.where((t > 0) & (t < 75), t, 0.0)
    img = np.zeros((h, w, 4), np.float32)
    if not noise:
        img[..., 0] = np.round(t, 2)
        return img
    t = t * (1 + rng.normal(0, 0.01, t.shape))
    t[rng.random(t.shape) < 0.08] = 0.0
    img[..., 0], img[..., 1], img[..., 2] = t, np.where(t > 0, rng.random(t.shape), 0), rng.random(t.shape) * 0.1
    return img


def _pixel_pose(k: int) -> np.ndarray:
    """Per-pixel pose of a 0.1 s sweep: yaw and position change across the columns."""
    cols = np.linspace(0, 1, TOP_SHAPE[1], dtype=np.float32)[None, :]
    pose = np.zeros((*TOP_SHAPE, 6), np.float32)
    pose[..., 2], pose[..., 3], pose[..., 4], pose[..., 5] = 0.3 + 0.001 * cols, k + cols, 50 + 0.2 * cols, 0.5
    return pose


def _context(name: str, incl: np.ndarray) -> pb.Context:
    ctx = pb.Context(name=name)
    for cam, (w, h) in CAMERAS.items():
        c = ctx.camera_calibrations.add(name=cam, width=w, height=h, rolling_shutter_direction=2)
        c.intrinsic.extend([2000.0, 2000.0, w / 2, h / 2, 0, 0, 0, 0, 0])
        c.extrinsic.transform.extend(np.eye(4).ravel())
    for las in range(1, 6):
        c = ctx.laser_calibrations.add(name=las, beam_inclination_min=-0.3, beam_inclination_max=0.05)
        if las == 1:
            c.beam_inclinations.extend(incl)
        c.extrinsic.transform.extend(np.eye(4).ravel())
    return ctx


def write_segment(path: Path, frames: int, seed: int = 0) -> float:
    """Write the benchmark segment; returns seconds taken."""
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    incl = np.linspace(-0.3, 0.05, TOP_SHAPE[0])
    jpegs = [{cam: _jpeg(rng, size) for cam, size in CAMERAS.items()} for _ in range(VARIANTS)]
    tops = [(compress_matrix(img := _range(rng, TOP_SHAPE, incl)), compress_matrix(img * 0.5),
             compress_matrix(_pixel_pose(v))) for v in range(VARIANTS)]
    side = compress_matrix(_range(rng, SIDE_SHAPE, np.linspace(-1.5, 0.3, SIDE_SHAPE[0]), noise=False))
    ctx = _context(path.stem, incl)
    with open(path, "wb") as f:
        for k in range(frames):
            v = k % VARIANTS
            fr = pb.Frame(timestamp_micros=1_600_000_000_000_000 + k * 100_000)
            fr.context.CopyFrom(ctx)
            pose = np.eye(4)
            pose[0, 3] = k * 1.0
            fr.pose.transform.extend(pose.ravel())
            for cam, data in jpegs[v].items():
                im = fr.images.add(name=cam, image=data, pose_timestamp=k * 0.1)
                im.pose.transform.extend(pose.ravel())
            top = fr.lasers.add(name=1)
            top.ri_return1.range_image_compressed, top.ri_return2.range_image_compressed = tops[v][0], tops[v][1]
            top.ri_return1.range_image_pose_compressed = tops[v][2]
            for las in range(2, 6):
                other = fr.lasers.add(name=las)
                other.ri_return1.range_image_compressed = other.ri_return2.range_image_compressed = side
            for j in range(20):
                lab = fr.laser_labels.add(id=f"obj_{j}", type=2 if j < 8 else 1, num_lidar_points_in_box=50)
                lab.box.center_x, lab.box.center_y, lab.box.center_z = 5.0 + j, j - 10.0, 0.9
                lab.box.length, lab.box.width, lab.box.height, lab.box.heading = 0.6, 0.6, 1.8, 0.1
                if j < 8:
                    for t in (1, 5, 8, 10, 13, 16, 18):
                        kp = lab.laser_keypoints.keypoint.add(type=t)
                        kp.keypoint_3d.location_m.x, kp.keypoint_3d.location_m.z = 5.0 + j, 0.1 * t
            f.write(encode_record(fr.SerializeToString()))
    return time.perf_counter() - start


def time_convert(path: Path, out: Path) -> dict[str, float]:
    """Wall and CPU seconds and peak RSS of one `pacerplus convert` child (its own rusage, os.wait4)."""
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "pacerplus", "convert", "v1-to-v2", str(path), str(out)],
                            stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"convert exited {proc.returncode}")
    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime, "rss_mb": usage.ru_maxrss / 1024.0,
            "out_mb": sum(p.stat().st_size for p in out.rglob("*.parquet")) / 1e6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, nargs="+", default=[40, 80])
    ap.add_argument("--dir", type=Path, default=Path("/tmp/pacerplus_v1_bench"))
    args = ap.parse_args()
    args.dir.mkdir(parents=True, exist_ok=True)
    for n in args.frames:
        path = args.dir / f"bench_{n}.tfrecord"
        wrote = write_segment(path, n)
        mb = path.stat().st_size / 1e6
        r = time_convert(path, args.dir / f"v2_{n}")
        print(f"{n} frames, {mb:.0f} MB v1 ({mb / n:.1f} MB/frame, written in {wrote:.0f} s): convert "
              f"{r['wall']:.1f} s wall, {r['cpu']:.1f} s CPU -> {mb / r['wall']:.1f} MB/s, {n / r['wall']:.1f} frames/s "
              f"wall ({mb / r['cpu']:.1f} MB/s, {n / r['cpu']:.1f} frames/s per CPU s); v2 {r['out_mb']:.0f} MB; "
              f"peak RSS {r['rss_mb']:.0f} MB", flush=True)


if __name__ == "__main__":
    main()
