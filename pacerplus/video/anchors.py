"""The BlazePose person detector's SSD anchors and the decoding of its raw outputs (numpy only).

Facts from MediaPipe's pose detection graph (mediapipe/modules/pose_detection, release 0.10.21):
224 x 224 input; anchors of 5 layers with strides 8, 16, 32, 32, 32, aspect ratio 1 plus one
interpolated anchor per layer, fixed anchor size 1, cell-centre offset 0.5 (2254 anchors; layers of
the same stride share their cells); 12 coordinates per anchor (box centre x, y, width, height, then
4 keypoints x, y; all in input pixels relative to the anchor centre); score = sigmoid(logit clipped
to +-100). The box is the face's; keypoint 0 is the hips' midpoint and keypoint 1 lies on the
circle around the whole body (its distance to keypoint 0 is the body radius).
"""

from __future__ import annotations

import numpy as np

INPUT_SIZE = 224
STRIDES = (8, 16, 32, 32, 32)
ANCHORS_PER_LAYER = 2  # aspect ratio 1 + the interpolated scale
NUM_ANCHORS = 2254
SCORE_CLIP = 100.0


def ssd_anchors(input_size: int = INPUT_SIZE, strides: tuple[int, ...] = STRIDES) -> np.ndarray:
    """[N, 2] anchor centres (x, y) in [0, 1], in the model's output order."""
    out = []
    layer = 0
    while layer < len(strides):
        stride = strides[layer]
        same = 1
        while layer + same < len(strides) and strides[layer + same] == stride:
            same += 1
        cells = int(np.ceil(input_size / stride))
        ys, xs = np.mgrid[0:cells, 0:cells]
        centres = np.stack([(xs.ravel() + 0.5) / cells, (ys.ravel() + 0.5) / cells], axis=1)
        out.append(np.repeat(centres, same * ANCHORS_PER_LAYER, axis=0))
        layer += same
    anchors = np.concatenate(out)
    assert input_size != INPUT_SIZE or len(anchors) == NUM_ANCHORS
    return anchors


def decode(raw_boxes: np.ndarray, raw_scores: np.ndarray, anchors: np.ndarray,
           input_size: int = INPUT_SIZE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face boxes [N, 4] (cx, cy, w, h), keypoints [N, 4, 2] (x, y), all in [0, 1] of the input,
    and scores [N], from raw outputs [N, 12] and [N] (or [1, N, 12], [1, N, 1])."""
    r = np.asarray(raw_boxes, np.float64).reshape(-1, 12) / input_size
    logit = np.clip(np.asarray(raw_scores, np.float64).reshape(-1), -SCORE_CLIP, SCORE_CLIP)
    scores = 1.0 / (1.0 + np.exp(-logit))
    boxes = np.stack([r[:, 0] + anchors[:, 0], r[:, 1] + anchors[:, 1], r[:, 2], r[:, 3]], axis=1)
    kp = r[:, 4:].reshape(-1, 4, 2) + anchors[:, None, :]
    return boxes, kp, scores


def body_circles(keypoints: np.ndarray) -> np.ndarray:
    """[N, 3] (x, y, radius) of the whole-body circle from decoded keypoints [N, 4, 2]."""
    hip, edge = keypoints[:, 0], keypoints[:, 1]
    return np.concatenate([hip, np.linalg.norm(edge - hip, axis=1, keepdims=True)], axis=1)


def iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[len(a), len(b)] intersection over union of boxes (x0, y0, x1, y1)."""
    a, b = np.asarray(a, float).reshape(-1, 4), np.asarray(b, float).reshape(-1, 4)
    x0 = np.maximum(a[:, None, 0], b[None, :, 0])
    y0 = np.maximum(a[:, None, 1], b[None, :, 1])
    x1 = np.minimum(a[:, None, 2], b[None, :, 2])
    y1 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return inter / np.maximum(area_a[:, None] + area_b[None, :] - inter, 1e-12)


def nms(boxes: np.ndarray, scores: np.ndarray, threshold: float) -> np.ndarray:
    """Indices kept by greedy non-maximum suppression of boxes (x0, y0, x1, y1), best first."""
    order = np.argsort(-np.asarray(scores))
    keep: list[int] = []
    while len(order):
        i = int(order[0])
        keep.append(i)
        if len(order) == 1:
            break
        rest = order[1:]
        order = rest[iou(boxes[i:i + 1], boxes[rest])[0] <= threshold]
    return np.array(keep, dtype=int)
