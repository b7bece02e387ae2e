"""`pacerplus keypoints IMAGE [--box X0,Y0,X1,Y1] --out DIR`: run the configured keypoint model
on one image and write `keypoints.json` (24 joints, pixels, confidence) and `overlay.png`."""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from pacerplus.core.artefacts import provenance, write_json, write_png
from pacerplus.core.catalogue import IMAGE_KEYPOINTS, IMAGE_OVERLAY
from pacerplus.core.config import load_config
from pacerplus.core.errors import InputError, UsageError
from pacerplus.body.skeleton import SKELETON

NAME = "keypoints"
HELP = "run the configured 2D keypoint model on one image (whole image or a person box)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("image", type=Path, help="image file (PNG, JPEG, ...)")
    p.add_argument("--box", default=None, help="person box X0,Y0,X1,Y1 in pixels (default: the whole image)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--config", type=Path, default=None, help="user config merged over the defaults")


def parse_box(text: str) -> np.ndarray:
    try:
        box = np.array([float(v) for v in text.split(",")])
    except ValueError as exc:
        raise UsageError(f"--box: expected X0,Y0,X1,Y1 numbers, got '{text}'") from exc
    if box.shape != (4,) or box[2] <= box[0] or box[3] <= box[1]:
        raise UsageError(f"--box: expected X0,Y0,X1,Y1 with X1 > X0 and Y1 > Y0, got '{text}'")
    return box


def read_image(path: Path) -> np.ndarray:
    if not path.exists():
        raise InputError(f"{path}: image not found")
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise InputError(f"{path}: not a readable image (expected PNG, JPEG or another format OpenCV reads)")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def run(args: argparse.Namespace) -> int:
    from pacerplus.core.resources import job_threads
    from pacerplus.core.settings import from_section
    from pacerplus.pipeline.registry import declaration
    from pacerplus.stages.keypoints.stage import keypoints_on_image

    config = load_config(args.config)
    cfg = from_section(declaration("keypoints").settings, config["keypoints"], "keypoints")
    image = read_image(args.image)
    found = keypoints_on_image(image, parse_box(args.box) if args.box else None, cfg, job_threads(config, "keypoints"))
    kp, box = found.keypoints, found.box
    joints = [
        {"name": n, "u": float(kp.uv[0, j, 0]), "v": float(kp.uv[0, j, 1]), "confidence": float(kp.conf[0, j])}
        for j, n in enumerate(SKELETON.names)
    ]
    landmarks = [
        {"name": n, "u": float(kp.landmarks_uv[0, i, 0]), "v": float(kp.landmarks_uv[0, i, 1]),
         "confidence": float(kp.landmarks_conf[0, i])}
        for i, n in enumerate(found.landmark_names)
    ]
    doc = {
        "image": str(args.image),
        "image_size": [int(image.shape[1]), int(image.shape[0])],
        "box": [float(v) for v in box],
        "model": {"kind": cfg.model.kind, "path": cfg.model.path, "sha256": cfg.model.sha256},
        "joints": joints,
        "landmarks": landmarks,
        "provenance": provenance(config),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / IMAGE_KEYPOINTS, doc, schema="artefacts/keypoints_image.schema.json")
    write_png(args.out / IMAGE_OVERLAY, found.overlay)
    print(f"wrote {args.out / IMAGE_KEYPOINTS} and {args.out / IMAGE_OVERLAY}")
    return 0
