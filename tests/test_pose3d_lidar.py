"""pose3d's joint fit over every view and the LiDAR (issue 28): the LiDAR surface term, two-camera
reprojection, the LiDAR confidence rule, the body scale, and the stage with every term on."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pacerplus.body.skeleton import SKELETON, a_pose_local_quat, fk_numpy
from pacerplus.core.rotations import from_scipy, quat_mul
from pacerplus.stages.pose3d.confidence import lidar_supported
from pacerplus.stages.pose3d.ik import FittedPose, IKConfig, LidarEvidence, Reprojection, fit_pose
from pacerplus.stages.pose3d.surface import body_scale_from_boxes, capsules, scaled_skeleton, stature

F = 6
ANCHOR = np.array([5.0, 2.0, 1.0])


def known_pose(F: int = F) -> np.ndarray:
    """[F, 24, 4]: the A-pose with a bent left knee, a raised right arm and a bent left elbow, moving a little."""
    q = np.repeat(a_pose_local_quat()[None], F, 0)
    t = np.linspace(0, 1, F)
    for name, axis, angle in (("L_Knee", [0, 1, 0], 0.9 + 0.2 * t), ("R_Shoulder", [1, 0, 0], -1.2 - 0.2 * t),
                              ("L_Elbow", [0, 0, 1], -1.0 + 0.0 * t), ("R_Hip", [0, 1, 0], -0.5 + 0.3 * t)):
        j = SKELETON.index(name)
        turn = from_scipy(Rotation.from_rotvec(np.outer(angle, axis)))
        q[:, j] = quat_mul(q[:, j], turn)
    q[:, 0] = from_scipy(Rotation.from_euler("z", (0.3 + 0.1 * t)[:, None]))
    return q


def surface_points(local_quat: np.ndarray, per_shape: int, rng: np.random.Generator, girth: float = 1.0,
                   facing: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Rows [P] and world points [P, 3] on the capsules (radii x `girth`) of the posed body at
    ANCHOR; with `facing`, only the side whose outward normal points along it (a sensor's view)."""
    pos, quat = fk_numpy(np.repeat(ANCHOR[None], len(local_quat), 0), local_quat)
    caps = capsules()
    caps = type(caps)(caps.a, caps.b, caps.r * girth)
    rows, pts = [], []
    for f in range(len(local_quat)):
        rot = Rotation.from_quat(quat[f][:, [1, 2, 3, 0]])
        for j in range(SKELETON.num_joints):
            u = rng.uniform(0, 1, per_shape)[:, None]
            d = rng.normal(size=(per_shape, 3))
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            seg = caps.a[j] + u * (caps.b[j] - caps.a[j])
            axis = caps.b[j] - caps.a[j]
            if np.linalg.norm(axis) > 1e-9:  # radial directions only on a capsule's side
                axis = axis / np.linalg.norm(axis)
                d -= (d @ axis)[:, None] * axis
                d /= np.linalg.norm(d, axis=1, keepdims=True)
            keep = np.ones(per_shape, bool) if facing is None else rot[j].apply(d) @ facing > 0
            pts.append(pos[f, j] + rot[j].apply(seg + caps.r[j] * d)[keep])
            rows.append(np.full(int(keep.sum()), f))
    return np.concatenate(rows), np.concatenate(pts)


def _errors(fitted: FittedPose, truth: np.ndarray) -> float:
    pos, _ = fk_numpy(np.zeros((len(truth), 3)), fitted.local_quat)
    true, _ = fk_numpy(np.zeros((len(truth), 3)), truth)
    return float(np.linalg.norm(pos - true, axis=-1).mean())


def test_lidar_term_pulls_a_perturbed_pose_back_onto_points_from_the_known_pose() -> None:
    rng = np.random.default_rng(0)
    truth = known_pose()
    rows, pts = surface_points(truth, 6, rng)
    noise = from_scipy(Rotation.from_rotvec(rng.normal(0, 0.25, (F * 24, 3)))).reshape(F, 24, 4)
    start = quat_mul(truth, noise)
    start[:, 0] = truth[:, 0]  # heading known (the box's)
    lidar = LidarEvidence(anchor=np.repeat(ANCHOR[None] + [0.05, -0.04, 0.03], F, 0), row=rows, xyz=pts)
    no_targets = np.full((F, 24, 3), np.nan)  # no camera sees it: the LiDAR alone gives the pose
    cfg = IKConfig(iterations=300, lidar=100.0, smoothing=0.0)
    on = fit_pose(no_targets, np.zeros((F, 24)), cfg, init_quat=start, lidar=lidar)
    off = fit_pose(no_targets, np.zeros((F, 24)), IKConfig(iterations=300, lidar=0.0, smoothing=0.0), init_quat=start,
                   lidar=lidar)
    before = _errors(FittedPose(start, np.zeros((F, 3)), np.zeros((F, 24, 3))), truth)
    assert before > 0.06
    assert _errors(on, truth) < 0.4 * before  # back onto the points
    assert _errors(on, truth) < 0.5 * _errors(off, truth)  # without the term only the prior acts
    # ... and the body's place: the pelvis offset undoes the anchor's 5 cm error
    np.testing.assert_allclose(on.offset.mean(0), [-0.05, 0.04, -0.03], atol=0.02)


def test_box_term_places_the_body_in_its_labelled_box() -> None:
    from pacerplus.stages.pose3d.ik import BoxEvidence

    rng = np.random.default_rng(2)
    truth = known_pose()
    rows, pts = surface_points(truth, 6, rng)
    first = rows == 0  # returns in the first frame only
    pos, quat = fk_numpy(np.repeat(ANCHOR[None], F, 0), truth)
    caps = capsules()
    yaw = Rotation.from_quat(truth[:, 0][:, [1, 2, 3, 0]]).as_euler("ZYX")[:, 0]
    centre, size = np.zeros((F, 3)), np.zeros((F, 3))
    for f in range(F):  # the tight heading-aligned box of the body (as the labels are made)
        axes = np.array([[np.cos(yaw[f]), np.sin(yaw[f]), 0], [-np.sin(yaw[f]), np.cos(yaw[f]), 0], [0, 0, 1.0]])
        rot = Rotation.from_quat(quat[f][:, [1, 2, 3, 0]])
        ends = np.concatenate([pos[f] + rot.apply(caps.a), pos[f] + rot.apply(caps.b)]) @ axes.T
        r = np.tile(caps.r, 2)[:, None]
        lo, hi = (ends - r).min(0), (ends + r).max(0)
        centre[f], size[f] = ((lo + hi) / 2) @ axes, hi - lo
    wrong = np.array([0.0, 0.08, 0.0])  # the anchor (e.g. a track's smoothed centre) 8 cm off
    lidar = LidarEvidence(anchor=np.repeat((ANCHOR + wrong)[None], F, 0), row=rows[first], xyz=pts[first])
    targets, _ = fk_numpy(np.zeros((F, 3)), truth)
    common = dict(iterations=300, lidar=100.0, smoothing=0.0)
    plain = fit_pose(targets, np.ones((F, 24)), IKConfig(**common), lidar=lidar)
    boxed = fit_pose(targets, np.ones((F, 24)), IKConfig(**common, box=1.0), lidar=lidar,
                     box=BoxEvidence(centre, size, yaw))
    err = lambda fit: np.linalg.norm(fit.offset[1:] + wrong, axis=-1).mean()  # noqa: E731  frames without returns
    assert np.linalg.norm(plain.offset[0] + wrong) < 0.02  # the returns place the first frame
    assert err(plain) > 0.06 and err(boxed) < 0.5 * err(plain)  # the box places the others


def _camera(position: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """camera_from_world [4, 4] of a level Waymo camera (x forward, y left, z up)."""
    fwd = forward / np.linalg.norm(forward)
    left = np.cross([0.0, 0.0, 1.0], fwd)
    wfc = np.eye(4)
    wfc[:3, :3] = np.stack([fwd, left, [0.0, 0.0, 1.0]], axis=1)
    wfc[:3, 3] = position
    return np.linalg.inv(wfc)


def _project(cfw: np.ndarray, intr: np.ndarray, world: np.ndarray) -> np.ndarray:
    cam = world @ cfw[:3, :3].T + cfw[:3, 3]
    return np.stack([intr[2] - intr[0] * cam[..., 1] / cam[..., 0], intr[3] - intr[1] * cam[..., 2] / cam[..., 0]], -1)


def test_two_cameras_fix_the_depth_one_camera_cannot() -> None:
    rng = np.random.default_rng(1)
    truth = known_pose()
    true_rel, _ = fk_numpy(np.zeros((F, 3)), truth)
    world = true_rel + ANCHOR
    # The 3D guess is wrong along camera A's viewing axis (world x) only: its depth.
    targets = true_rel + np.concatenate([rng.normal(0, 0.12, (F, 24, 1)), np.zeros((F, 24, 2))], -1)
    intr = np.array([1000.0, 1000.0, 500.0, 500.0])
    cams = {"A": _camera(ANCHOR + [-8.0, 0.0, 0.5], np.array([1.0, 0.0, 0.0])),
            "B": _camera(ANCHOR + [0.0, -8.0, 0.5], np.array([0.0, 1.0, 0.0]))}

    def evidence(names: list[str]) -> Reprojection:
        cfw = np.array([cams[n] for n in names for _ in range(F)])
        rows = np.array([f for _ in names for f in range(F)])
        uv = np.stack([_project(cfw[v], intr, world[rows[v]]) for v in range(len(rows))])
        return Reprojection(anchor=np.repeat(ANCHOR[None], F, 0), camera_from_world=cfw, intrinsic=np.tile(intr, (len(rows), 1)),
                            uv=uv, weights=np.ones((len(rows), 24)), height_px=np.full(len(rows), 200.0), row=rows)

    cfg = IKConfig(iterations=400, reprojection=50.0, smoothing=0.0)
    w = np.ones((F, 24))

    def depth_error(fit: FittedPose) -> float:
        return float(np.abs(fit.joints[..., 0] - true_rel[..., 0]).mean())

    one = fit_pose(targets, w, cfg, reproj=evidence(["A"]))
    two = fit_pose(targets, w, cfg, reproj=evidence(["A", "B"]))
    only_3d = fit_pose(targets, w, IKConfig(iterations=400, reprojection=0.0, smoothing=0.0))
    assert depth_error(two) < 0.5 * depth_error(one)
    assert depth_error(one) > 0.7 * depth_error(only_3d)  # one camera sees nothing of the depth error


def test_lidar_confidence_rule_supports_the_joints_whose_shapes_the_returns_fall_on() -> None:
    truth = known_pose(2)
    pos, quat = fk_numpy(np.repeat(ANCHOR[None], 2, 0), truth)
    caps = capsules()
    shin = SKELETON.index("L_Knee")  # the L_Knee body's shape is the shin (knee to ankle)
    rot = Rotation.from_quat(quat[0, shin][[1, 2, 3, 0]])
    u = np.linspace(0.2, 0.8, 4)[:, None]
    side = np.array([0.0, 1.0, 0.0]) * caps.r[shin]
    on_shin = pos[0, shin] + rot.apply(caps.a[shin] + u * (caps.b[shin] - caps.a[shin]) + side)
    fitted = FittedPose(truth, np.zeros((2, 3)), pos - pos[:, :1])
    lidar = LidarEvidence(anchor=np.repeat(ANCHOR[None], 2, 0), row=np.zeros(4, int), xyz=on_shin)
    sup = lidar_supported(fitted, lidar, SKELETON, points=3, distance=0.05)
    assert sorted(SKELETON.names[j] for j in np.flatnonzero(sup[0])) == ["L_Ankle", "L_Knee"]
    assert not sup[1].any()  # the returns are frame 0's
    assert not lidar_supported(fitted, lidar, SKELETON, points=5, distance=0.05).any()  # 4 < 5 returns
    far = LidarEvidence(lidar.anchor, lidar.row, on_shin + rot.apply(side))  # 6 cm off the surface
    assert not lidar_supported(fitted, far, SKELETON, points=3, distance=0.05).any()


def test_body_scale_from_box_heights() -> None:
    assert stature(scaled_skeleton(1.1)) == pytest.approx(1.1 * stature())
    heights = np.r_[np.full(20, 1.80), np.full(2, 2.3), np.full(5, 1.70)]  # upright, arm up, mid-stride
    assert body_scale_from_boxes(heights) == pytest.approx(1.80 / stature(), rel=1e-6)
    assert body_scale_from_boxes(np.array([np.nan])) == 1.0
    assert body_scale_from_boxes(np.full(5, 3.0)) == 1.2  # clipped


@pytest.fixture(scope="module")
def tiny_all(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    from pacerplus.core.config import load_config
    from pacerplus.core.stage import StageContext
    from pacerplus.pipeline.registry import run_stage
    from pacerplus.synth.generate import generate_preset

    root = tmp_path_factory.mktemp("pose3d_lidar")
    (segment, _), = generate_preset("tiny", 0, root / "log")
    config = load_config(overrides={"keypoints": {"cameras": "all", "threads": 1}})
    for stage in ("ingest", "terrain"):
        run_stage(StageContext(stage, config, root / "log", root / "run", segment))
    run_stage(StageContext("keypoints", config, root / "log", root / "run", segment, pedestrian="ped_0"))
    return root / "log", root / "run", segment


def _pose3d(tiny_all, pose3d: dict) -> tuple[dict, dict]:
    from pacerplus.core.artefacts import read_npz
    from pacerplus.core.config import load_config
    from pacerplus.core.stage import StageContext
    from pacerplus.pipeline.registry import run_stage

    log, run, segment = tiny_all
    config = load_config(overrides={"pose3d": {"iterations": 60, **pose3d}})
    run_stage(StageContext("pose3d", config, log, run, segment, pedestrian="ped_0"))
    return read_npz(run / segment / "pose3d" / "ped_0" / "reference.npz")


def test_pose3d_stage_with_every_view_the_lidar_and_the_body_scale(tiny_all) -> None:
    from pacerplus.core.config import validate
    from pacerplus.motion.clip import MotionClip

    plain, plain_meta = _pose3d(tiny_all, {})
    assert "body_scale" not in plain_meta and "views" not in plain_meta  # defaults: today's metadata
    arrays, meta = _pose3d(tiny_all, {"views": "all", "lidar": 30.0, "body_scale": True, "root_xy": "fit",
                                      "lidar_confidence": 0.6, "foot_prior": 0.1})
    validate(meta, "artefacts/pose3d.schema.json", "reference.npz")
    assert meta["views"] == "all" and meta["root_xy"] == "fit" and meta["frames_with_lidar"] == 20
    assert meta["body_scale"] != 1.0 and 0.85 <= meta["body_scale"] <= 1.2
    clip = MotionClip(arrays["root_pos"], arrays["local_quat"], fps=30.0)
    mean_size = clip.joint_positions()
    # joint_pos is the scaled body's; root_pos / local_quat stay the mean-size humanoid's (simulate's)
    leg = lambda j: np.linalg.norm(j[:, SKELETON.index("L_Knee")] - j[:, SKELETON.index("L_Hip")], axis=-1)  # noqa: E731
    np.testing.assert_allclose(leg(arrays["joint_pos"]) / leg(mean_size), meta["body_scale"], rtol=1e-4)
    assert (arrays["conf"] >= plain["conf"] - 1e-6).all()  # the LiDAR rule only raises confidences
    assert meta["joints_lidar_supported"] > 0


def test_pose3d_target_lifter_fits_the_lifted_2d_keypoints(tiny_all, tmp_path) -> None:
    """target: lifter lifts the best view's 2D keypoints (no joints3d needed) and says so in the metadata;
    on the tiny log its reference is nearer the truth (root-relative) than BlazePose's joints3d's."""
    import shutil

    from pacerplus.core.artefacts import read_npz, write_npz
    from pacerplus.core.catalogue import ground_truth_clip_path, read_ground_truth_joints

    log, run, segment = tiny_all
    blaze, blaze_meta = _pose3d(tiny_all, {})
    lifted, meta = _pose3d(tiny_all, {"target": "lifter"})
    assert "lifter" in meta["source"] and "lifter" not in blaze_meta["source"]
    assert not np.allclose(lifted["joint_pos"], blaze["joint_pos"])
    clip, truth = read_ground_truth_joints(ground_truth_clip_path(log, segment, "ped_0"))

    def mpjpe(arrays: dict) -> float:
        t = np.round(np.asarray(arrays["t"]) * 30).astype(int)
        gt_t = np.round(clip.times * 30).astype(int)
        both, ia, ib = np.intersect1d(t, gt_t, return_indices=True)
        ref = arrays["joint_pos"][ia] - arrays["joint_pos"][ia, :1]
        gt = truth[ib] - truth[ib, :1]
        return float(np.linalg.norm(ref - gt, axis=-1).mean())

    assert mpjpe(lifted) < mpjpe(blaze)
    # a 2D-only keypoints file (no joints3d): blazepose's target is refused, the lifter's works
    kp_path = run / segment / "keypoints" / "ped_0" / "keypoints.npz"
    kept = tmp_path / "keypoints.npz"
    shutil.copy(kp_path, kept)
    try:
        arrays, kp_meta = read_npz(kp_path)
        write_npz(kp_path, meta=kp_meta, **{k: v for k, v in arrays.items() if k not in ("joints3d", "view_joints3d")})
        again, _ = _pose3d(tiny_all, {"target": "lifter"})
        np.testing.assert_allclose(again["joint_pos"], lifted["joint_pos"], atol=1e-6)
        from pacerplus.core.errors import InputError

        with pytest.raises(InputError, match="joints3d"):
            _pose3d(tiny_all, {})
    finally:
        shutil.copy(kept, kp_path)
