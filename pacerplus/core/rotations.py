"""Quaternion helpers on (w, x, y, z) arrays, delegating the algebra to scipy.spatial.transform.

scipy stores quaternions as (x, y, z, w); every conversion in the project goes through
`to_scipy` / `from_scipy` so the order is swapped in exactly one place.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

IDENTITY_WXYZ = np.array([1.0, 0.0, 0.0, 0.0])


def to_scipy(quat_wxyz: np.ndarray) -> Rotation:
    """A scipy Rotation (any batch shape flattened) from (w, x, y, z) quaternions [..., 4]."""
    q = np.asarray(quat_wxyz, dtype=float)
    return Rotation.from_quat(np.ascontiguousarray(q.reshape(-1, 4)[:, [1, 2, 3, 0]]))


def from_scipy(rot: Rotation, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """(w, x, y, z) quaternions with w >= 0 from a scipy Rotation, reshaped to `shape` + (4,)."""
    q = np.atleast_2d(rot.as_quat())[:, [3, 0, 1, 2]]
    q = canonical(q)
    return q.reshape(*shape, 4) if shape is not None else q


def canonical(quat_wxyz: np.ndarray) -> np.ndarray:
    """The same rotations with a non-negative scalar part (a unique sign for q / -q)."""
    q = np.asarray(quat_wxyz, dtype=float).copy()
    flip = q[..., 0] < 0
    q[flip] *= -1.0
    return q


def normalize(quat_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(quat_wxyz, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b (apply b, then a), broadcast over leading dims."""
    a, b = (np.array(x, dtype=float) for x in np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float)))
    return from_scipy(to_scipy(a) * to_scipy(b), a.shape[:-1])


def quat_inv(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, float)
    return from_scipy(to_scipy(q).inv(), q.shape[:-1])


def quat_apply(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v [..., 3] by quaternions q [..., 4] (broadcast)."""
    q = np.asarray(q, float)
    v = np.asarray(v, float)
    shape = np.broadcast_shapes(q.shape[:-1], v.shape[:-1])
    qb = np.array(np.broadcast_to(q, shape + (4,)), dtype=float)
    vb = np.array(np.broadcast_to(v, shape + (3,)), dtype=float)
    return to_scipy(qb).apply(vb.reshape(-1, 3)).reshape(shape + (3,))


def from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    r = np.asarray(rotvec, float)
    return from_scipy(Rotation.from_rotvec(r.reshape(-1, 3)), r.shape[:-1])


def to_rotvec(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, float)
    return to_scipy(q).as_rotvec().reshape(q.shape[:-1] + (3,))


def from_euler(seq: str, angles: np.ndarray, degrees: bool = False) -> np.ndarray:
    """Quaternions from Euler angles [..., len(seq)] (scipy's `seq` rules: 'xyz' extrinsic, 'XYZ' intrinsic)."""
    a = np.asarray(angles, float)
    n = len(seq)
    return from_scipy(Rotation.from_euler(seq, a.reshape(-1, n), degrees=degrees), a.shape[:-1])


def to_euler(seq: str, q: np.ndarray, degrees: bool = False) -> np.ndarray:
    q = np.asarray(q, float)
    return to_scipy(q).as_euler(seq, degrees=degrees).reshape(q.shape[:-1] + (len(seq),))


def from_matrix(m: np.ndarray) -> np.ndarray:
    m = np.asarray(m, float)
    return from_scipy(Rotation.from_matrix(m.reshape(-1, 3, 3)), m.shape[:-2])


def to_matrix(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, float)
    return to_scipy(q).as_matrix().reshape(q.shape[:-1] + (3, 3))


def slerp(q0: np.ndarray, q1: np.ndarray, w: np.ndarray | float) -> np.ndarray:
    """Spherical interpolation from q0 (w=0) to q1 (w=1), element-wise over leading dims.

    Computed as q0 * exp(w * log(q0^-1 q1)) with scipy rotations (the shortest arc).
    """
    q0 = np.asarray(q0, float)
    q1 = np.asarray(q1, float)
    shape = np.broadcast_shapes(q0.shape[:-1], q1.shape[:-1], np.shape(w))
    r0 = to_scipy(np.array(np.broadcast_to(q0, shape + (4,)), dtype=float))
    r1 = to_scipy(np.array(np.broadcast_to(q1, shape + (4,)), dtype=float))
    wv = np.broadcast_to(np.asarray(w, float), shape).reshape(-1, 1)
    delta = (r0.inv() * r1).as_rotvec()
    return from_scipy(r0 * Rotation.from_rotvec(delta * wv), shape)


def slerp_series(times: np.ndarray, quats: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Resample a rotation series quats [T, ..., 4] given at `times` onto `new_times` (scipy Slerp).

    Query times outside [times[0], times[-1]] are clamped to the ends.
    """
    times = np.asarray(times, float)
    quats = np.asarray(quats, float)
    new_times = np.clip(np.asarray(new_times, float), times[0], times[-1])
    T = quats.shape[0]
    inner = quats.shape[1:-1]
    flat = quats.reshape(T, -1, 4)
    out = np.empty((len(new_times), flat.shape[1], 4))
    if T == 1:
        out[:] = canonical(flat[0])[None]
        return out.reshape((len(new_times),) + inner + (4,))
    for j in range(flat.shape[1]):
        out[:, j] = from_scipy(Slerp(times, to_scipy(flat[:, j]))(new_times))
    return out.reshape((len(new_times),) + inner + (4,))


def up_axis(q: np.ndarray) -> np.ndarray:
    """[..., 3] world direction of each rotation's z axis (closed form on wxyz quaternions [..., 4])."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=-1)


def yaw_of(q: np.ndarray) -> np.ndarray:
    """Heading angle (rad, about world z) of each rotation's forward (x) axis projected on xy."""
    fwd = quat_apply(q, np.array([1.0, 0.0, 0.0]))
    return np.arctan2(fwd[..., 1], fwd[..., 0])


def yaw_quat(yaw: np.ndarray | float) -> np.ndarray:
    """Rotations about world z by `yaw` (rad), as (w, x, y, z)."""
    y = np.asarray(yaw, float)
    rotvec = np.stack([np.zeros_like(y), np.zeros_like(y), y], axis=-1)
    return from_rotvec(rotvec)
