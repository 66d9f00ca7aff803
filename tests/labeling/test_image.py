import numpy as np
import pytest

from bridge.labeling import image
from bridge.labeling.projection import pca_frames


def test_coordinates_fit_the_margins_and_depth_range(user4_frames):
    pts = user4_frames[:10]
    imgs, coords, norm = image.depth_images(pts, pca_frames(pts))
    assert imgs.shape == (10, 1, image.SIZE, image.SIZE) and imgs.dtype == np.float32
    xy = coords[..., :2]
    assert xy.min() == pytest.approx(image.MARGIN) and xy.max() == pytest.approx(1 - image.MARGIN)
    # the larger extent spans the margins in each image, the smaller one is centred
    assert np.allclose(np.minimum(xy.min(axis=1), 0.5).min(axis=1), image.MARGIN)
    depth = coords[..., 2]
    np.testing.assert_allclose(depth.max(axis=1), image.DEPTH_NEAR)
    np.testing.assert_allclose(depth.min(axis=1), image.DEPTH_FAR)
    assert imgs.max() == pytest.approx(1.0) and imgs.min() == 0.0


def test_mm_per_unit_maps_normalized_distances_back_to_mm(user4_frames):
    pts = user4_frames[:4]
    _, coords, norm = image.depth_images(pts, pca_frames(pts))
    scaled = coords * norm.mm_per_unit()[:, None, :]
    d_img = np.linalg.norm(scaled[:, 0] - scaled[:, 5], axis=1)
    d_mm = np.linalg.norm(pts[:, 0] - pts[:, 5], axis=1)
    np.testing.assert_allclose(d_img, d_mm, rtol=1e-9)


def test_nearer_disc_wins_where_discs_overlap():
    # two points at the same pixel, at different depths along d = z
    pts = np.array([[[0.0, 0.0, 0.0], [0.0, 0.0, 10.0], [100.0, 100.0, 5.0]]])
    frames = np.eye(3)[None]
    imgs, coords, _ = image.depth_images(pts, frames)
    row, col = (coords[0, 0, 1::-1] * image.SIZE).astype(int)
    assert imgs[0, 0, row, col] == pytest.approx(image.DEPTH_NEAR)  # z = 0 is nearest
    assert coords[0, 1, 2] == pytest.approx(image.DEPTH_FAR)


def test_nan_points_are_not_drawn_and_stay_nan():
    pts = np.array([[[0.0, 0.0, 0.0], [50.0, 20.0, 3.0], [np.nan] * 3]])
    imgs, coords, _ = image.depth_images(pts, np.eye(3)[None])
    assert np.isnan(coords[0, 2]).all()
    assert (imgs > 0).sum() == 2 * 9  # two 3x3 discs


def test_degenerate_clouds_do_not_divide_by_zero():
    one = np.zeros((1, 4, 3))
    imgs, coords, _ = image.depth_images(one, np.eye(3)[None])
    assert np.isfinite(coords).all() and np.isfinite(imgs).all()


def test_from_image_frame_inverts_to_image_frame(user4_frames):
    pts = user4_frames[:5]
    frames = pca_frames(pts)
    _, coords, norm = image.depth_images(pts, frames)
    np.testing.assert_allclose(image.from_image_frame(coords, frames, norm), pts, atol=1e-9)
