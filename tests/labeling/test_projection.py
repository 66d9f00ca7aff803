import numpy as np
import pytest

from bridge.labeling.projection import (
    frame_from_axes,
    in_plane_spread,
    palm_frames,
    pca_frame,
    pca_frames,
    random_directions,
    random_frames,
    rpa_frame,
    sphere_frames,
    view_frames,
)


def assert_rotations(frames):
    eye = np.broadcast_to(np.eye(3), frames.shape)
    np.testing.assert_allclose(frames @ np.swapaxes(frames, -1, -2), eye, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(frames), 1.0, atol=1e-9)


def test_every_frame_kind_is_a_right_handed_rotation(user4_frames, markerset):
    rng = np.random.default_rng(0)
    pts = user4_frames[:8]
    assert_rotations(random_frames(100, rng))
    assert_rotations(sphere_frames(40))
    assert_rotations(pca_frames(pts))
    assert_rotations(palm_frames(pts, pts[:, list(markerset.triad_indices)]))
    assert_rotations(frame_from_axes(rng.normal(size=(5, 3)), rng.normal(size=(5, 3))))


def test_pca_frame_is_canonical_under_rotation(user4_frames):
    rng = np.random.default_rng(1)
    for pts in user4_frames[::50]:
        rot = np.swapaxes(random_frames(1, rng)[0], 0, 1)
        rotated = pts @ rot.T
        # the canonical frame turns with the cloud: F(R p) = F(p) R^T
        np.testing.assert_allclose(pca_frame(rotated), pca_frame(pts) @ rot.T, atol=1e-6)


def test_pca_ignores_nan_rows(user4_frames):
    pts = user4_frames[0].copy()
    padded = np.concatenate([pts, np.full((3, 3), np.nan)])
    np.testing.assert_allclose(pca_frame(padded), pca_frame(pts), atol=1e-12)


def test_palm_frame_looks_along_triad_normal_and_towards_fingers(user4_frames, markerset):
    pts = user4_frames[:1]
    tri = pts[:, list(markerset.triad_indices)]
    f = palm_frames(pts, tri)[0]
    normal = np.cross(tri[0, 1] - tri[0, 0], tri[0, 2] - tri[0, 0])
    assert f[2] @ normal / np.linalg.norm(normal) == pytest.approx(1.0)
    others = np.delete(pts[0], list(markerset.triad_indices), axis=0).mean(0) - tri[0].mean(0)
    assert f[0] @ others > 0.9 * np.linalg.norm(others - (others @ f[2]) * f[2])
    flipped = palm_frames(pts, tri, flip=True)[0]
    np.testing.assert_allclose(flipped[2], -f[2])


def test_sphere_directions_cover_the_sphere():
    d = sphere_frames(200)[:, 2]
    np.testing.assert_allclose(d.mean(axis=0), 0.0, atol=0.02)
    # every direction on the sphere has a view within 20 degrees
    probe = random_frames(500, np.random.default_rng(2))[:, 2]
    assert (probe @ d.T).max(axis=1).min() > np.cos(np.radians(20))


def test_rpa_keeps_the_view_of_largest_spread():
    rng = np.random.default_rng(3)
    flat = rng.normal(size=(19, 3)) * [50.0, 40.0, 2.0]
    f = rpa_frame(flat, np.random.default_rng(4), n_axes=10)
    candidates = random_directions(10, np.random.default_rng(4))
    assert in_plane_spread(flat, f[2:])[0] == pytest.approx(
        in_plane_spread(flat, candidates).max()
    )


def test_view_frames_are_canonical_in_plane(user4_frames):
    rng = np.random.default_rng(5)
    pts = user4_frames[:20]
    d = random_directions(20, rng)
    f = view_frames(pts, d)
    assert_rotations(f)
    np.testing.assert_allclose(f[:, 2], d, atol=1e-12)
    # turning the cloud about the view direction turns the frame with it
    angle = 0.7
    k = d[0]
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    rot = np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx
    turned = view_frames(pts[:1] @ rot.T, d[:1])[0]
    np.testing.assert_allclose(turned, f[0] @ rot.T, atol=1e-6)
