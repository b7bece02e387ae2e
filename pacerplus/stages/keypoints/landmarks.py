"""Landmark sets of the supported keypoint models and their mapping onto the 24-joint skeleton.

Each 24-joint position is a fixed linear combination of the model's landmarks (a matrix
`weights [24, L]`, rows summing to 1), so the same mapping applies to pixels and to 3D
landmarks. Confidence of a joint (documented rule, see docs/stages/keypoints.md):

* a joint the model has (shoulder, elbow, knee...) takes that landmark's confidence;
* a joint derived from several landmarks (Pelvis, hips, Torso, Spine, Chest, Neck, Head,
  thoraxes, hands and toes of BlazePose) takes the *lowest* confidence of the landmarks that
  carry at least `SOURCE_WEIGHT` of its position: it is only as reliable as its weakest main
  source (the Pelvis and Torso depend on the hips, Spine and Chest on the shoulders, a hip joint
  on its own hip landmark);
* a joint the model has no landmark near (hands and toes of COCO-17) is extrapolated from its
  neighbours and its confidence is the lowest source confidence times `EXTRAPOLATED_FACTOR`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pacerplus.body.skeleton import SKELETON

EXTRAPOLATED_FACTOR = 0.5
# A landmark counts as a source of a joint's confidence when it carries at least this weight.
SOURCE_WEIGHT = 0.25

BLAZEPOSE_33: tuple[str, ...] = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
    "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_pinky",
    "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb", "left_hip",
    "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle", "left_heel",
    "right_heel", "left_foot_index", "right_foot_index",
)

COCO_17: tuple[str, ...] = (
    "nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip",
    "left_knee", "right_knee", "left_ankle", "right_ankle",
)

LANDMARK_SETS: dict[str, tuple[str, ...]] = {"blazepose33": BLAZEPOSE_33, "coco17": COCO_17}

# Skeleton geometry at rest. Models mark the hips at the hip-joint level, so the segment from
# the hips' midpoint H up to the shoulders' midpoint S (0.577 m at rest) carries the trunk: the
# skeleton's Pelvis joint is 0.088 m above H (15 %), Torso 37 %, Spine 62 %, Chest 72 %, the
# thoraxes 93 %. The skeleton's hip joints are 0.125 m apart, models' hips ~0.19 m: 65 % of the way
# from H to each hip landmark.
_HIPS = {"left_hip": 0.5, "right_hip": 0.5}
_SHOULDERS = {"left_shoulder": 0.5, "right_shoulder": 0.5}
HIP_INSET = 0.65

def _lerp(a: dict[str, float], b: dict[str, float], t: float) -> dict[str, float]:
    """Weights of (1 - t) * a + t * b."""
    out: dict[str, float] = {}
    for k, w in a.items():
        out[k] = out.get(k, 0.0) + (1 - t) * w
    for k, w in b.items():
        out[k] = out.get(k, 0.0) + t * w
    return out


def _side(side: str) -> dict[str, dict[str, float]]:
    s, o = ("left", "right") if side == "L" else ("right", "left")
    return {
        "Hip": {f"{s}_hip": 0.5 + HIP_INSET / 2, f"{o}_hip": 0.5 - HIP_INSET / 2},
        "Knee": {f"{s}_knee": 1.0},
        "Ankle": {f"{s}_ankle": 1.0},
        # The toe joint sits at the ball of the foot, ~70 % of the way from ankle to toe tip.
        "Toe": {f"{s}_ankle": 0.3, f"{s}_foot_index": 0.7},
        # Thorax (collar): 93 % of the way up the trunk, 37 % of the way out to this shoulder.
        "Thorax": _lerp(_HIPS, {f"{s}_shoulder": 0.685, f"{o}_shoulder": 0.315}, 0.93),
        "Shoulder": {f"{s}_shoulder": 1.0},
        "Elbow": {f"{s}_elbow": 1.0},
        "Wrist": {f"{s}_wrist": 1.0},
        # The hand joint is at the knuckles: between BlazePose's index and pinky knuckles.
        "Hand": {f"{s}_index": 0.5, f"{s}_pinky": 0.5},
    }


def _side_fallback(side: str) -> dict[str, dict[str, float]]:
    """Extrapolations for models without hand/foot landmarks (COCO-17)."""
    s = "left" if side == "L" else "right"
    return {
        "Toe": {f"{s}_ankle": 1.3, f"{s}_knee": -0.3},  # stays near the ankle, a little further down
        "Hand": {f"{s}_wrist": 1.3, f"{s}_elbow": -0.3},  # 30 % of the forearm past the wrist
    }


def joint_recipes() -> dict[str, list[tuple[dict[str, float], float]]]:
    """Per 24-joint name: recipes (landmark weights, confidence factor), preferred first."""
    recipes: dict[str, list[tuple[dict[str, float], float]]] = {
        "Pelvis": [(_lerp(_HIPS, _SHOULDERS, 0.15), 1.0)],
        "Torso": [(_lerp(_HIPS, _SHOULDERS, 0.37), 1.0)],
        "Spine": [(_lerp(_HIPS, _SHOULDERS, 0.62), 1.0)],
        "Chest": [(_lerp(_HIPS, _SHOULDERS, 0.72), 1.0)],
        "Neck": [(_lerp(_SHOULDERS, {"left_ear": 0.5, "right_ear": 0.5}, 0.4), 1.0),
                 (_lerp(_SHOULDERS, {"nose": 1.0}, 0.3), 1.0)],
        "Head": [({"left_ear": 0.5, "right_ear": 0.5}, 1.0), ({"nose": 1.0}, 1.0)],
    }
    for side in ("L", "R"):
        main, fallback = _side(side), _side_fallback(side)
        for part, weights in main.items():
            options = [(weights, 1.0)]
            if part in fallback:
                options.append((fallback[part], EXTRAPOLATED_FACTOR))
            recipes[f"{side}_{part}"] = options
    return recipes


@dataclass(frozen=True)
class JointMapping:
    """Model landmarks [.., L, d] -> 24 joints: position = weights @ landmarks, confidence by rule."""

    landmark_names: tuple[str, ...]
    weights: np.ndarray  # [24, L], rows sum to 1
    sources: np.ndarray  # [24, L] bool: landmarks a joint's confidence depends on
    factor: np.ndarray  # [24] confidence factor (1, or EXTRAPOLATED_FACTOR)

    def positions(self, landmarks: np.ndarray) -> np.ndarray:
        """[..., L, d] -> [..., 24, d]."""
        return np.einsum("jl,...ld->...jd", self.weights, landmarks)

    def confidences(self, landmark_conf: np.ndarray) -> np.ndarray:
        """[..., L] -> [..., 24]: min over each joint's sources, times its factor."""
        c = np.where(self.sources, landmark_conf[..., None, :], np.inf)
        return c.min(axis=-1) * self.factor


def joint_mapping(landmark_names: tuple[str, ...]) -> JointMapping:
    """Build the mapping for a landmark set; the first recipe whose landmarks all exist wins."""
    index = {n: i for i, n in enumerate(landmark_names)}
    J, L = SKELETON.num_joints, len(landmark_names)
    weights = np.zeros((J, L))
    factor = np.ones(J)
    recipes = joint_recipes()
    for j, name in enumerate(SKELETON.names):
        for recipe, fac in recipes[name]:
            if all(k in index for k in recipe):
                for k, w in recipe.items():
                    weights[j, index[k]] += w
                factor[j] = fac
                break
        else:
            raise ValueError(f"landmark set lacks what joint {name} needs ({recipes[name]})")
    return JointMapping(landmark_names, weights, np.abs(weights) >= SOURCE_WEIGHT, factor)
