"""Projection frames: the orthonormal bases along which a point cloud becomes a depth image.

A frame is a rotation matrix whose rows are (u, v, d): u and v span the image plane (image x
and y), d is the viewing direction (depth grows along d). All frames are right-handed
(u x v = d), so a right hand never looks like a left hand in an image.

- PCA: d is the covariance eigenvector of the smallest eigenvalue, u the largest; the signs
  of u and v follow the skewness of the points along them, so the frame is canonical.
- PalmP: d is the normal of the back-of-hand triad plane, u points from the triad centroid
  towards the centroid of the other points, in that plane.
- Random (RPA): uniformly random view directions; RPA keeps the view of largest in-plane
  spread.
- Sphere (Multi-n): n directions spread uniformly on the sphere (Fibonacci lattice).

For the random and sphere views the in-plane rotation is canonical too (``view_frames``): u is
the principal axis of the points projected into the image plane, its sign set by skewness, so
the network that serves RPA and Multi only has to cope with the view direction.
"""

from __future__ import annotations

import numpy as np

from . import compiled


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product a x b over the last axis (3,), without np.cross's per-call overhead."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def frame_from_axes(u: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Frames (..., 3, 3) with rows (u', v, d): u made orthogonal to d, v = d x u'."""
    d = _unit(d)
    u = _unit(u - (u * d).sum(-1, keepdims=True) * d)
    v = cross(d, u)
    return np.stack([u, v, d], axis=-2)


def pca_frames(points: np.ndarray) -> np.ndarray:
    """Canonical PCA frames (B, 3, 3) of points (B, P, 3), NaN rows ignored, >= 3 finite each.

    The centring, the covariances and the skewness signs are compiled
    (``_view_kernel.centred_covariances`` / ``oriented_frames``, the same bits) when built;
    the eigenvectors are numpy's (LAPACK) either way.
    """
    if compiled.kernel is None or not compiled.float64(points):
        return _pca_frames_numpy(points)
    centred, cov = compiled.kernel.centred_covariances(points, None)
    _, vecs = np.linalg.eigh(cov)
    return compiled.kernel.oriented_frames(centred, vecs, None)


def _pca_frames_numpy(points: np.ndarray) -> np.ndarray:
    """``pca_frames`` in numpy (the kernel's reference; on a C-ordered copy, as the kernel
    sees it: numpy's sums over an axis follow the memory layout).
    """
    centred = _centred(np.ascontiguousarray(points))
    _, vecs = np.linalg.eigh(_covariances(centred))  # ascending
    u, v = vecs[..., 2], vecs[..., 1]
    u = u * _skew_signs(centred, u)[:, None]
    v = v * _skew_signs(centred, v)[:, None]
    return np.stack([u, v, cross(u, v)], axis=1)


def _centred(points: np.ndarray, directions: np.ndarray | None = None) -> np.ndarray:
    """Points (B, P, 3) mm minus their centroid, 0 in non-finite rows; with unit directions
    (B, 3), projected into the plane normal to each.
    """
    ok = np.isfinite(points).all(axis=-1, keepdims=True)
    n = ok.sum(axis=1, keepdims=True)
    c = np.where(ok, points - np.where(ok, points, 0.0).sum(axis=1, keepdims=True) / n, 0.0)
    if directions is not None:
        c = c - _dot(c, directions)[..., None] * directions[:, None]
    return c


def _dot(c: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """(B, P): each point of c (B, P, 3) along its batch's axis (B, 3), (x a0 + y a1) + z a2
    elementwise (not einsum, whose order varies with the machine).
    """
    return ((c[..., 0] * axes[:, None, 0] + c[..., 1] * axes[:, None, 1])
            + c[..., 2] * axes[:, None, 2])


def _covariances(c: np.ndarray) -> np.ndarray:
    """(B, 3, 3) mm^2: the sums over the points of c (B, P, 3) of their outer products, point
    after point.
    """
    return (c[..., :, None] * c[..., None, :]).sum(axis=1)


def _skew_signs(c: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """(B,) +1 where the points c (B, P, 3) have a non-negative third moment along their
    batch's axis (B, 3), else -1 (cubes as products: pow's last bit varies with numpy's SIMD).
    """
    p = _dot(c, axes)
    return np.where((p * p * p).sum(axis=1) >= 0, 1.0, -1.0)


def pca_frame(points: np.ndarray) -> np.ndarray:
    """Canonical PCA frame (3, 3) of points (N, 3)."""
    return pca_frames(points[None])[0]


def palm_frames(
    points: np.ndarray, triads: np.ndarray, flip: bool | np.ndarray = False
) -> np.ndarray:
    """PalmP frames (B, 3, 3) from observed points (B, P, 3) (NaN padded, triad included) and
    the triad's points (B, 3, 3) in marker-set triad order.

    d = unit((t1 - t0) x (t2 - t0)), negated where flip; u points from the triad centroid to the
    centroid of the other observed points, projected into the triad plane. Compiled
    (``_view_kernel.palm_frames``, the same bits) when built and flip is False.
    """
    if (compiled.kernel is not None and compiled.float64(points, triads)
            and not np.ndim(flip) and not flip):
        return compiled.kernel.palm_frames(points, triads)
    return _palm_frames_numpy(points, triads, flip)


def _palm_frames_numpy(
    points: np.ndarray, triads: np.ndarray, flip: bool | np.ndarray = False
) -> np.ndarray:
    """``palm_frames`` in numpy (the kernel's reference; on C-ordered copies, as
    ``_pca_frames_numpy``).
    """
    points, triads = np.ascontiguousarray(points), np.ascontiguousarray(triads)
    d = cross(triads[:, 1] - triads[:, 0], triads[:, 2] - triads[:, 0])
    if np.ndim(flip):
        d = np.where(np.asarray(flip)[..., None], -d, d)
    elif flip:
        d = -d
    ok = np.isfinite(points).all(axis=-1)
    n_ok = ok.sum(axis=1)
    seen = points if n_ok.min() == points.shape[1] else np.where(ok[..., None], points, 0.0)
    total = seen.sum(axis=1) - triads.sum(axis=1)
    count = np.maximum(n_ok - 3, 1)[:, None]
    centre = triads.mean(axis=1)
    toward = total / count - centre
    degenerate = n_ok <= 3
    if degenerate.any():
        toward[degenerate] = triads[degenerate, 0] - centre[degenerate]
    return frame_from_axes(toward, d)


def random_frames(n: int, rng: np.random.Generator) -> np.ndarray:
    """N uniformly random rotation frames (n, 3, 3) (QR of Gaussian matrices, sign-fixed)."""
    q, r = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    q = q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]
    q[np.linalg.det(q) < 0, :, 2] *= -1.0
    return np.swapaxes(q, 1, 2)


def sphere_frames(n: int) -> np.ndarray:
    """N frames (n, 3, 3) whose view directions d form a Fibonacci lattice on the sphere."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + 5**0.5) * i
    r = np.sqrt(1.0 - z**2)
    d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    ref = np.where(np.abs(d[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    return frame_from_axes(cross(ref, d), d)


def view_frames(points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Frames (B, 3, 3) looking along directions (B, 3) at points (B, P, 3) (NaN padded), with
    u the principal in-plane axis of the projected points (sign: positive skewness). Compiled
    as ``pca_frames`` when built.
    """
    d = _unit(directions)
    if compiled.kernel is None or not compiled.float64(points, d):
        return _view_frames_numpy(points, d)
    centred, cov = compiled.kernel.centred_covariances(points, d)
    _, vecs = np.linalg.eigh(cov)
    return compiled.kernel.oriented_frames(centred, vecs, d)


def _view_frames_numpy(points: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``view_frames`` in numpy for unit directions d (the kernel's reference; on a C-ordered
    copy, as ``_pca_frames_numpy``).
    """
    c = _centred(np.ascontiguousarray(points), d)  # in the image plane
    _, vecs = np.linalg.eigh(_covariances(c))
    u = vecs[..., 2]
    return frame_from_axes(u * _skew_signs(c, u)[:, None], d)


def random_directions(n: int, rng: np.random.Generator) -> np.ndarray:
    """N uniformly random unit vectors (n, 3)."""
    return _unit(rng.normal(size=(n, 3)))


def sphere_directions(n: int) -> np.ndarray:
    """N unit vectors (n, 3) spread uniformly on the sphere (Fibonacci lattice)."""
    return sphere_frames(n)[:, 2]


def in_plane_spread(points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Total in-plane variance (n,) mm^2 of finite points (N, 3) seen along directions (n, 3)."""
    pts = points[np.isfinite(points).all(axis=1)]
    centred = pts - pts.mean(axis=0)
    cov = centred.T @ centred / max(len(pts), 1)
    d = directions
    return np.trace(cov) - np.einsum("ni,ij,nj->n", d, cov, d)


def rpa_frame(points: np.ndarray, rng: np.random.Generator, n_axes: int = 10) -> np.ndarray:
    """RPA frame (3, 3) of points (N, 3): of n_axes random view directions the one of largest
    in-plane spread, with the canonical in-plane rotation.
    """
    dirs = random_directions(n_axes, rng)
    best = dirs[int(np.argmax(in_plane_spread(points, dirs)))]
    return view_frames(points[None], best[None])[0]
