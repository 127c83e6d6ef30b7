"""Pose helpers shared by the simulator, the dataset and the policies (numpy, batched).

Conventions (MuJoCo's): a pose is ``(x, y, z, qw, qx, qy, qz)``; a 6D rotation is the first
two *columns* of the rotation matrix, concatenated ``(r00, r10, r20, r01, r11, r21)``.
"""
from __future__ import annotations

import numpy as np


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz -> (..., 3, 3)."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    m = np.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return m.reshape(q.shape[:-1] + (3, 3))


def mat_to_quat(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 4) wxyz with w >= 0 (Shepperd's method, branch per element)."""
    m = np.asarray(m, dtype=np.float64)
    flat = m.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for i, r in enumerate(flat):
        tr = r[0, 0] + r[1, 1] + r[2, 2]
        if tr > 0:
            s = np.sqrt(tr + 1.0) * 2
            q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
        elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
            s = np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
            q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
        elif r[1, 1] > r[2, 2]:
            s = np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
            q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
        else:
            s = np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
            q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
        q = np.asarray(q)
        out[i] = q if q[0] >= 0 else -q
    return out.reshape(m.shape[:-2] + (4,))


def mat_to_rot6d(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 6): first two columns."""
    m = np.asarray(m)
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def rot6d_to_mat(r: np.ndarray) -> np.ndarray:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt (any 6D vector maps to a valid rotation)."""
    r = np.asarray(r, dtype=np.float64)
    a, b = r[..., :3], r[..., 3:6]
    c0 = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-9)
    b = b - np.sum(c0 * b, axis=-1, keepdims=True) * c0
    c1 = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), 1e-9)
    c2 = np.cross(c0, c1)
    return np.stack([c0, c1, c2], axis=-1)


def pose_to_mat(pose: np.ndarray) -> np.ndarray:
    """(..., 7) -> (..., 4, 4) homogeneous transform."""
    pose = np.asarray(pose, dtype=np.float64)
    t = np.zeros(pose.shape[:-1] + (4, 4))
    t[..., :3, :3] = quat_to_mat(pose[..., 3:7])
    t[..., :3, 3] = pose[..., :3]
    t[..., 3, 3] = 1.0
    return t


def relative_action(ref_pose: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Targets ``poses`` (T, 7) expressed relative to ``ref_pose`` (7,): (T, 9) = (dp, rot6d).

    Translation is the world-frame offset ``p - p_ref`` (so it matches the world-frame force
    compensation of the command layer); rotation is ``R_ref^T R``.
    """
    ref_r = quat_to_mat(ref_pose[3:7])
    rots = quat_to_mat(poses[..., 3:7])
    rel_r = np.einsum("ji,...jk->...ik", ref_r, rots)
    return np.concatenate([poses[..., :3] - ref_pose[:3], mat_to_rot6d(rel_r)], axis=-1)


def absolute_pose(ref_pose: np.ndarray, action: np.ndarray) -> np.ndarray:
    """Inverse of :func:`relative_action`: (..., 9) relative -> (..., 7) absolute poses."""
    action = np.asarray(action, dtype=np.float64)
    ref_r = quat_to_mat(ref_pose[3:7])
    rots = np.einsum("ij,...jk->...ik", ref_r, rot6d_to_mat(action[..., 3:9]))
    return np.concatenate([action[..., :3] + ref_pose[:3], mat_to_quat(rots)], axis=-1)


IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])
