"""Small vectorized rigid-body helpers: rigid fits, rotations to quaternions, left-hand mirroring.

Rotation matrices rotate local vectors into the parent (world) frame; quaternions are unit and in
(x, y, z, w) order. Every function takes stacked arrays and avoids Python loops.
"""

from __future__ import annotations

import numpy as np

MIRROR = np.diag([-1.0, 1.0, 1.0])
"""The reflection x -> -x that maps a left hand onto a right hand (and back)."""


def rigid_fit(local: np.ndarray, world: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Rotation R (3, 3), translation t (3,) minimizing |R @ local_i + t - world_i|^2 (Kabsch).

    local, world: shape (N, 3), any length unit (t has it). The third value is the second
    singular value of the cross-covariance relative to the first: near 0 when the points lie
    on a line (or N < 3) and the rotation about that line is undetermined.
    """
    cl, cw = local.mean(axis=0), world.mean(axis=0)
    h = (local - cl).T @ (world - cw)
    u, s, vt = np.linalg.svd(h)
    r = vt.T @ u.T
    if _det3(r) < 0:
        vt[2] *= -1.0
        r = vt.T @ u.T
    return r, cw - r @ cl, float(s[1] / s[0]) if s[0] > 0 else 0.0


def _det3(r: np.ndarray) -> float:
    a, b, c, d, e, f, g, h, i = r.ravel().tolist()
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def frame_from_points(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """Right-handed orthonormal frames from point triples, shape (..., 3, 3) (columns = axes).

    x along p0 -> p1, z normal to the triangle (p1 - p0) x (p2 - p0), y = z x x.
    """
    x = p1 - p0
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    z = np.cross(x, p2 - p0)
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


def matrix_to_quat_xyzw(r: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4), (x, y, z, w) order, w >= 0, from rotations (..., 3, 3).

    Shepperd's method: the largest of |x|, |y|, |z|, |w| is taken from the diagonal and the
    others from the off-diagonal terms, which is stable for every rotation (180 degrees too).
    """
    r = np.asarray(r, dtype=np.float64)
    m = r.reshape(-1, 3, 3)
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    t3 = 1.0 + m00 + m11 + m22
    if t3.min() > 0.2:  # fast path: |w| is the largest component of every quaternion
        q = np.empty((len(m), 4))
        q[:, 0] = m[:, 2, 1] - m[:, 1, 2]
        q[:, 1] = m[:, 0, 2] - m[:, 2, 0]
        q[:, 2] = m[:, 1, 0] - m[:, 0, 1]
        q[:, 3] = t3
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        return q.reshape(r.shape[:-2] + (4,))
    s21, d21 = m[:, 2, 1] + m[:, 1, 2], m[:, 2, 1] - m[:, 1, 2]
    s02, d02 = m[:, 0, 2] + m[:, 2, 0], m[:, 0, 2] - m[:, 2, 0]
    s10, d10 = m[:, 1, 0] + m[:, 0, 1], m[:, 1, 0] - m[:, 0, 1]
    t = np.stack([1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22,
                  1 + m00 + m11 + m22], axis=1)
    # candidate quaternions (scaled by 4 * the pivot component), one per pivot
    cand = np.stack([
        np.stack([t[:, 0], s10, s02, d21], axis=1),
        np.stack([s10, t[:, 1], s21, d02], axis=1),
        np.stack([s02, s21, t[:, 2], d10], axis=1),
        np.stack([d21, d02, d10, t[:, 3]], axis=1),
    ], axis=1)
    q = cand[np.arange(len(m)), np.argmax(t, axis=1)]
    q *= np.where(q[:, 3:] < 0, -1.0, 1.0) / np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(r.shape[:-2] + (4,))


def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from quaternions (..., 4) in (x, y, z, w) order."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


def mirror_points(p: np.ndarray) -> np.ndarray:
    """Points (..., 3) reflected x -> -x (its own inverse)."""
    out = np.array(p, dtype=np.float64, copy=True)
    out[..., 0] *= -1.0
    return out


def mirror_quat_xyzw(q: np.ndarray) -> np.ndarray:
    """The frame M R M of a mirrored hand, M = diag(-1, 1, 1): (x, y, z, w) -> (x, -y, -z, w).

    It keeps a frame right-handed with its +Y and -Z axes mirrored, which is how OpenXR
    defines left-hand joints relative to right-hand ones.
    """
    out = np.array(q, dtype=np.float64, copy=True)
    out[..., 1:3] *= -1.0
    return out


def rotation_about(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotation matrix (3, 3) about a unit axis by an angle (Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * k + (1 - np.cos(angle_rad)) * (k @ k)
