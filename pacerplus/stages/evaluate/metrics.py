"""The metrics of docs/CONVENTIONS.md ("Metrics") as small pure numpy functions.

Inputs are world-frame joint positions `[T, J, 3]` in metres at one frame rate (30 Hz in the
pipeline); results are in SI units (m, m/frame, m/frame^2). Tables convert to millimetres.

`select [T, J] bool` picks which joint-frames are averaged (e.g. the tracked mask = 1 joints);
a difference over frames t..t+k counts only where every frame it spans is selected. A mean over
nothing is NaN (the table shows "n/a"), never 0.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.body.feet import CONTACT_HEIGHT, foot_contact, foot_heights  # the contact test: the ground floor's

FALL_HEIGHT = 0.5  # m: a pelvis below this height above the terrain is a fall


def _select(shape: tuple[int, ...], select: np.ndarray | None) -> np.ndarray:
    if select is None:
        return np.ones(shape, dtype=bool)
    select = np.asarray(select, dtype=bool)
    if select.shape != shape:
        raise ValueError(f"select has shape {select.shape}, expected {shape}")
    return select


def _masked_mean(values: np.ndarray, select: np.ndarray) -> float:
    """Mean of `values` where `select`; NaN where nothing is selected."""
    n = int(select.sum())
    return float(values[select].sum() / n) if n else float("nan")


def root_relative(joints: np.ndarray, root: np.ndarray | None = None) -> np.ndarray:
    """Joints minus the root ([T, 3]; default joint 0 = Pelvis)."""
    root = joints[:, 0] if root is None else root
    return joints - root[:, None, :]


def g_mpjpe(pred: np.ndarray, ref: np.ndarray, select: np.ndarray | None = None) -> float:
    """Global MPJPE (m): mean ||J - G|| in the world frame, no alignment."""
    err = np.linalg.norm(pred - ref, axis=-1)
    return _masked_mean(err, _select(err.shape, select))


def mpjpe(
    pred: np.ndarray,
    ref: np.ndarray,
    select: np.ndarray | None = None,
    pred_root: np.ndarray | None = None,
    ref_root: np.ndarray | None = None,
) -> float:
    """MPJPE (m): mean ||(J - J_root) - (G - G_root)||; the root defaults to the Pelvis."""
    err = np.linalg.norm(root_relative(pred, pred_root) - root_relative(ref, ref_root), axis=-1)
    return _masked_mean(err, _select(err.shape, select))


def procrustes_align(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """`source` [N, 3] moved by the similarity (scale, rotation, translation) best fitting `target`."""
    mu_s, mu_t = source.mean(axis=0), target.mean(axis=0)
    s0, t0 = source - mu_s, target - mu_t
    with warnings.catch_warnings():  # near-collinear joints: the rotation is still a least-squares optimum
        warnings.simplefilter("ignore", UserWarning)
        rot, _ = Rotation.align_vectors(t0, s0)  # rotation taking source onto target
    rotated = rot.apply(s0)
    denom = float((s0**2).sum())
    scale = float((rotated * t0).sum()) / denom if denom > 0 else 1.0
    return scale * rotated + mu_t


def pa_errors(pred: np.ndarray, ref: np.ndarray, align_on: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per joint-frame errors (m) after aligning each frame of `pred` onto `ref` by similarity,
    using the joints `align_on[t]` (default all, at least 3), and [T, J] where that was possible."""
    align = _select(pred.shape[:2], align_on)
    err = np.zeros(pred.shape[:2])
    usable = np.zeros(pred.shape[:2], dtype=bool)
    for t in range(pred.shape[0]):
        on = align[t]
        if on.sum() < 3:
            continue
        aligned = procrustes_align(pred[t, on], ref[t, on])
        full = np.zeros_like(pred[t])
        full[on] = aligned
        err[t] = np.linalg.norm(full - ref[t], axis=-1)
        usable[t] = on
    return err, usable


def pa_mpjpe(
    pred: np.ndarray,
    ref: np.ndarray,
    select: np.ndarray | None = None,
    align_on: np.ndarray | None = None,
) -> float:
    """PA-MPJPE (m): per-frame similarity alignment of `pred` onto `ref` (on `align_on`, see
    `pa_errors`), then the mean joint error over `select` (default all)."""
    err, usable = pa_errors(pred, ref, align_on)
    return mean_where(err, _select(pred.shape[:2], select) & usable)


def mean_where(values: np.ndarray, select: np.ndarray) -> float:
    """Mean of `values` where `select` (NaN where nothing is selected)."""
    return _masked_mean(values, np.asarray(select, dtype=bool))


def _diff_select(select: np.ndarray, span: int) -> np.ndarray:
    """[T - span, J]: True where every frame t..t+span is selected."""
    out = select[: len(select) - span].copy()
    for k in range(1, span + 1):
        out &= select[k : len(select) - span + k]
    return out


def velocity_error(pred: np.ndarray, ref: np.ndarray, select: np.ndarray | None = None) -> float:
    """Vel error (m/frame): mean ||(J[t+1]-J[t]) - (G[t+1]-G[t])||."""
    sel = _select(pred.shape[:2], select)
    err = np.linalg.norm(np.diff(pred, axis=0) - np.diff(ref, axis=0), axis=-1)
    return _masked_mean(err, _diff_select(sel, 1))


def second_difference(joints: np.ndarray) -> np.ndarray:
    """[T-2, J, 3]: J[t-1] - 2 J[t] + J[t+1] for t = 1..T-2."""
    return joints[:-2] - 2.0 * joints[1:-1] + joints[2:]


def accel_error(pred: np.ndarray, ref: np.ndarray, select: np.ndarray | None = None) -> float:
    """Accel error (m/frame^2): mean norm of the difference of second differences."""
    sel = _select(pred.shape[:2], select)
    err = np.linalg.norm(second_difference(pred) - second_difference(ref), axis=-1)
    return _masked_mean(err, _diff_select(sel, 2))


def jitter(pred: np.ndarray, select: np.ndarray | None = None) -> float:
    """Jitter (m/frame^2): mean norm of the second difference of the prediction alone."""
    sel = _select(pred.shape[:2], select)
    return _masked_mean(np.linalg.norm(second_difference(pred), axis=-1), _diff_select(sel, 2))


def _contact_steps(foot_points: np.ndarray, ground: np.ndarray, contact_height: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(contact [T, F], contact steps [T-1, F]: in contact at t and t+1, horizontal step [T-1, F] in m)."""
    contact = foot_contact(foot_points, ground, contact_height)
    return contact, contact[:-1] & contact[1:], np.linalg.norm(np.diff(foot_points[..., :2], axis=0), axis=-1)


def foot_sliding(foot_points: np.ndarray, ground: np.ndarray, contact_height: float = CONTACT_HEIGHT) -> float:
    """FS (m/frame): mean horizontal displacement of a foot between t and t+1 where it is in
    contact at both frames; `foot_points [T, F, 3]` are the lowest points of the foot bodies."""
    _, events, step = _contact_steps(foot_points, ground, contact_height)
    return _masked_mean(step, events)


def foot_sliding_split(
    foot_points: np.ndarray, ground: np.ndarray, contact_height: float = CONTACT_HEIGHT, touching: np.ndarray | None = None
) -> dict[str, float]:
    """FS (m/frame) split into shares that add up to `foot_sliding`: each contact step's displacement
    over the number of contact steps, summed per class.

    By the step's place in its contact run (frames in contact in a row): `touchdown` is a run's first
    step, `lift_off` its last (a run of two frames is a touchdown), `stance` the rest. With `touching
    [T, F]` bool (the simulator's foot-ground contacts, e.g. `sim.npz` `foot_contact`), also by on how
    many of the step's two frames the foot body touched the ground: `touching_2`, `touching_1` and
    `touching_0` (within `contact_height` but not touching: hovering).
    """
    contact, events, step = _contact_steps(foot_points, ground, contact_height)
    n = int(events.sum())
    if n == 0:
        keys = ["touchdown", "stance", "lift_off"] + ([] if touching is None else ["touching_2", "touching_1", "touching_0"])
        return {k: float("nan") for k in keys}
    edge = np.zeros((1, contact.shape[1]), dtype=bool)
    touchdown = events & ~np.concatenate([edge, contact[:-2]])  # not in contact the frame before
    lift_off = events & ~touchdown & ~np.concatenate([contact[2:], edge])  # not in contact the frame after
    classes = {"touchdown": touchdown, "stance": events & ~touchdown & ~lift_off, "lift_off": lift_off}
    if touching is not None:
        touching = np.asarray(touching, dtype=bool)
        if touching.shape != contact.shape:
            raise ValueError(f"touching has shape {touching.shape}, expected {contact.shape}")
        frames_touching = touching[:-1].astype(int) + touching[1:]
        classes.update({f"touching_{k}": events & (frames_touching == k) for k in (2, 1, 0)})
    return {name: float(step[sel].sum() / n) for name, sel in classes.items()}


def gait_timing(
    foot_points: np.ndarray, ground: np.ndarray, legs: tuple[tuple[int, ...], ...] = ((0, 1), (2, 3)),
    contact_height: float = CONTACT_HEIGHT,
) -> dict[str, float]:
    """When the feet are down, as FS counts contact: a leg is down where any of its foot bodies
    (`legs`: columns of `foot_points [T, F, 3]`, default the ankle and toe of each side) is within
    `contact_height` of the terrain. `flight_share`: frames with no leg down over all frames;
    `contact_frames`: mean length (frames) of a leg's stretches down, the ones cut by the clip's
    start or end left out (NaN if there are none). A runner whose stance is short slides over
    fewer contact steps, so FS is best read beside these."""
    contact = foot_contact(foot_points, ground, contact_height)
    down = np.stack([contact[:, list(cols)].any(axis=1) for cols in legs], axis=1)  # [T, legs]
    lengths = []
    for leg in down.T:
        rises = np.flatnonzero(~leg[:-1] & leg[1:]) + 1  # first frame down
        ends = np.flatnonzero(leg[:-1] & ~leg[1:]) + 1  # first frame up again
        if len(rises):
            ends = ends[ends > rises[0]]  # a stretch down from the clip start is cut
            lengths += list(ends - rises[: len(ends)])  # one down at the clip end has no end
    return {"flight_share": float((~down.any(axis=1)).mean()) if len(down) else float("nan"),
            "contact_frames": float(np.mean(lengths)) if lengths else float("nan")}


def foot_penetration(foot_points: np.ndarray, ground: np.ndarray) -> float:
    """FL (m): mean over frames of the depth of the lowest foot point below the terrain (0 above)."""
    if len(foot_points) == 0:
        return float("nan")
    lowest = foot_heights(foot_points, ground).min(axis=1)
    return float(np.maximum(-lowest, 0.0).mean())


def foot_float(foot_points: np.ndarray, ground: np.ndarray, ref_contact: np.ndarray) -> float:
    """Float (m): mean height above the terrain of each foot's lowest point on the frames where
    the reference has that foot in contact (`ref_contact [T, F]`); depth below counts as 0."""
    heights = np.maximum(foot_heights(foot_points, ground), 0.0)
    return _masked_mean(heights, np.asarray(ref_contact, dtype=bool))


def trajectory_error(root_xy: np.ndarray, target_xy: np.ndarray) -> float:
    """Trajectory error (m): mean xy distance between the root and the target trajectory."""
    if len(root_xy) == 0:
        return float("nan")
    return float(np.linalg.norm(root_xy[..., :2] - target_xy[..., :2], axis=-1).mean())


def fall_frames(
    pelvis_height: np.ndarray, declared: np.ndarray | None = None, min_height: float = FALL_HEIGHT
) -> np.ndarray:
    """[T] bool: the pelvis is below `min_height` above the terrain, or the controller declared a fall."""
    fallen = np.asarray(pelvis_height) < min_height
    if declared is not None:
        fallen = fallen | np.asarray(declared, dtype=bool)
    return fallen


def per_frame_error(
    pred: np.ndarray,
    ref: np.ndarray,
    select: np.ndarray | None = None,
    relative: bool = False,
    pred_root: np.ndarray | None = None,
    ref_root: np.ndarray | None = None,
) -> np.ndarray:
    """[T] mean joint error per frame (m), world (G-MPJPE) or root-relative (MPJPE, roots as in
    `mpjpe`); NaN where a frame has no selected joint. For error-over-time plots."""
    a, b = (root_relative(pred, pred_root), root_relative(ref, ref_root)) if relative else (pred, ref)
    err = np.linalg.norm(a - b, axis=-1)
    sel = _select(err.shape, select)
    n = sel.sum(axis=1)
    total = np.where(sel, err, 0.0).sum(axis=1)
    return np.divide(total, n, out=np.full(len(err), np.nan), where=n > 0)
