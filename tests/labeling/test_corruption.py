import numpy as np

from bridge.labeling.corruption import GHOST_NEAR_MM, ghosts, mirror_x, occlude, unlabeled_cloud


def test_occlude_removes_exactly_k_visible_markers(user4_frames):
    rng = np.random.default_rng(0)
    f = user4_frames[0].copy()
    f[2] = np.nan
    out = occlude(f, 3, rng)
    assert np.isnan(out).any(axis=1).sum() == 4
    assert np.isnan(occlude(f, 50, rng)).all()  # more than visible: all gone, no error
    assert not np.isnan(user4_frames[0]).any()  # input untouched


def test_ghosts_are_near_markers_or_inside_the_grown_box(user4_frames):
    rng = np.random.default_rng(1)
    f = user4_frames[0]
    g = ghosts(f, 3, rng)
    assert g.shape == (3, 3)
    near = np.linalg.norm(g[:2, None] - f[None], axis=-1).min(axis=1)
    assert (near <= GHOST_NEAR_MM[1] + 1e-9).all()
    assert ((g[2] >= f.min(0) - 20) & (g[2] <= f.max(0) + 20)).all()


def test_unlabeled_cloud_shuffles_and_keeps_truth(user4_frames):
    rng = np.random.default_rng(2)
    f = occlude(user4_frames[0], 2, rng)
    pts, truth = unlabeled_cloud(f, 2, rng)
    assert len(pts) == 17 + 2 and (truth == -1).sum() == 2
    real = truth >= 0
    np.testing.assert_array_equal(pts[real], f[truth[real]])
    assert not np.array_equal(truth[real], np.sort(truth[real]))


def test_mirror_is_an_involution(user4_frames):
    np.testing.assert_array_equal(mirror_x(mirror_x(user4_frames[:3])), user4_frames[:3])
