"""The compiled per-view arithmetic (bridge/labeling/_view_kernel.cpp): built, numpy's to the
last bit, and the same labels inside the Labeler on the shipped han2018 User 4 recording.
"""

from __future__ import annotations

import numpy as np
import pytest

from bridge.labeling import compiled, image, matching, projection, triad
from bridge.labeling.corruption import mirror_x
from bridge.labeling.model import DEFAULT_MODELS
from bridge.labeling.projection import pca_frames, sphere_directions, view_frames
from tests.conftest import require_kernel

kernel = compiled.kernel
needs_kernel = pytest.mark.skipif(kernel is None, reason="bridge.labeling._view_kernel not built")


def test_the_kernel_is_built_by_the_install():
    # pip install builds it (setup.py); without it about 0.4 ms more a tracked hand's relabel
    require_kernel(kernel is not None,
                   "bridge.labeling._view_kernel is missing: reinstall with a C++17 compiler "
                   "(pip install -e .); the labeler's views run in numpy")


def _clouds(user4_frames, seed: int, views: int = 12, ghosts: bool = True) -> np.ndarray:
    """(views, P, 3) mm: User 4 hands turned at random, a few markers hidden (NaN rows) in
    some, a few ghosts added to others, NaN-padded to one length.
    """
    rng = np.random.default_rng(seed)
    out = np.full((views, 19 + 3, 3), np.nan)
    for v in range(views):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        pts = user4_frames[rng.integers(len(user4_frames))] @ q.T + rng.normal(0, 300, 3)
        if v % 3 == 1:
            pts[rng.choice(19, rng.integers(1, 5), replace=False)] = np.nan
        if ghosts and v % 3 == 2:
            pts = np.concatenate([pts, pts[:3] + rng.normal(0, 20, (3, 3))])
        out[v, : len(pts)] = pts
    return out


def _bitwise(a: np.ndarray, b: np.ndarray) -> None:
    """The same shape, dtype and bits (zeros' signs included; NaN where numpy has NaN)."""
    assert a.shape == b.shape and a.dtype == b.dtype
    nan = np.isnan(b)
    assert np.array_equal(np.isnan(a), nan)
    bits = np.uint32 if a.dtype == np.float32 else np.uint64
    assert np.array_equal(a[~nan].view(bits), b[~nan].view(bits))


def _viewed(user4_frames, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``_clouds`` and a view frame for each (Multi's directions)."""
    pts = _clouds(user4_frames, seed)
    return pts, view_frames(pts, sphere_directions(len(pts)))


@needs_kernel
@pytest.mark.parametrize("seed", range(4))
def test_depth_images_match_numpy_bit_for_bit(user4_frames, seed):
    pts, frames = _viewed(user4_frames, seed)
    got_imgs, got_coords, got_norm = image.depth_images(pts, frames)
    imgs, coords, norm = image._depth_images_numpy(pts, frames)
    _bitwise(got_imgs, imgs)
    _bitwise(got_coords, coords)
    for got, want in zip(got_norm, norm):
        _bitwise(got, want)


@needs_kernel
def test_depth_images_of_one_view_without_gaps_match_numpy(user4_frames):
    # the case of a tracked hand's relabel: one cloud, every row finite (numpy's min, not nanmin)
    pts = user4_frames[7:8]
    frames = pca_frames(pts)
    for got, want in zip(image.depth_images(pts, frames)[:2],
                         image._depth_images_numpy(pts, frames)[:2]):
        _bitwise(got, want)


@needs_kernel
@pytest.mark.parametrize("seed", range(4))
def test_palm_frames_match_numpy_bit_for_bit(user4_frames, seed):
    pts = _clouds(user4_frames, seed)
    rng = np.random.default_rng(seed)
    triads = pts[:, :3] + rng.normal(0, 1, (len(pts), 3, 3))  # near the first three points
    _bitwise(projection.palm_frames(pts, triads), projection._palm_frames_numpy(pts, triads))
    # three points or fewer: u from the triad alone
    few = np.full_like(pts[:2], np.nan)
    few[:, :3] = triads[:2]
    _bitwise(projection.palm_frames(few, triads[:2]),
             projection._palm_frames_numpy(few, triads[:2]))


@needs_kernel
@pytest.mark.parametrize("seed", range(4))
def test_pca_and_view_frames_match_numpy_bit_for_bit(user4_frames, seed):
    pts = _clouds(user4_frames, seed, views=20)
    _bitwise(projection.pca_frames(pts), projection._pca_frames_numpy(pts))
    d = sphere_directions(len(pts)) * 1.5  # view_frames makes them unit
    _bitwise(view_frames(pts, d), projection._view_frames_numpy(pts, projection._unit(d)))
    # one cloud without gaps, as the labeler's PCA view and RPA see it
    one = user4_frames[seed : seed + 1]
    _bitwise(projection.pca_frames(one), projection._pca_frames_numpy(one))
    _bitwise(view_frames(one, d[:1]), projection._view_frames_numpy(one, projection._unit(d[:1])))
    # other layouts: the kernel reads a C-ordered copy, and so does the reference
    fortran = np.asfortranarray(user4_frames[:1])
    _bitwise(projection.pca_frames(fortran), projection._pca_frames_numpy(fortran))


@needs_kernel
def test_skewness_signs_sum_the_cubes_in_numpys_order():
    # symmetric clouds: the third moments are sums of cancelling cubes, so the sign depends
    # on the order of the sum (numpy's pairwise one)
    rng = np.random.default_rng(0)
    for _ in range(200):
        h = rng.integers(-3, 4, (2, 4, 3)) * 0.1
        pts = np.concatenate([h, -h], axis=1)  # (2, 8, 3)
        _bitwise(projection.pca_frames(pts), projection._pca_frames_numpy(pts))
        d = rng.normal(size=(2, 3))
        _bitwise(view_frames(pts, d), projection._view_frames_numpy(pts, projection._unit(d)))


@needs_kernel
@pytest.mark.parametrize("seed", range(3))
def test_triad_arithmetic_and_hand_radius_match_numpy_bit_for_bit(user4_frames, seed):
    rng = np.random.default_rng(seed)
    pts = _clouds(user4_frames, seed)
    tris = pts[:, rng.permutation(19)[:3]] + rng.normal(0, 5, (len(pts), 3, 3))
    tris[0, 1] = np.nan  # a NaN stays NaN
    tris[1, 2] = tris[1, 0]  # a degenerate triangle
    sides = (45.0, 52.5, 33.0)
    _bitwise(triad.triangle_errors(tris, sides), triad._triangle_errors_numpy(tris, sides))
    targets = tris[2]
    for cloud in pts[:6]:
        seen = cloud[np.isfinite(cloud).all(axis=1)]
        _bitwise(matching.distances_mm(targets, seen), matching._distances_numpy(targets, seen))
        for n in (len(seen), len(seen) - 1, 1, 2):  # odd and even counts: upper medians
            got, want = matching.hand_radius_mm(seen[:n]), matching._hand_radius_numpy(seen[:n])
            assert np.float64(got).view(np.uint64) == np.float64(want).view(np.uint64)


@needs_kernel
def test_palm_frames_with_flip_stay_in_numpy(user4_frames):
    pts = user4_frames[:3]
    tri = pts[:, :3]
    flipped = projection.palm_frames(pts, tri, flip=True)
    np.testing.assert_array_equal(flipped[:, 2], -projection.palm_frames(pts, tri)[:, 2])


@needs_kernel
@pytest.mark.parametrize("seed", range(3))
def test_view_sqdist_matches_numpy_bit_for_bit(user4_frames, seed):
    pts, frames = _viewed(user4_frames, seed)
    _, coords, norm = image.depth_images(pts, frames)
    rng = np.random.default_rng(seed)
    predicted = rng.uniform(0.1, 0.9, (len(pts), 19, 3)).astype(np.float32)
    scale = norm.mm_per_unit()
    _bitwise(matching.view_sqdist(coords, predicted, scale),
             matching._view_sqdist_numpy(coords, predicted, scale))


@needs_kernel
def test_the_kernel_refuses_wrong_shapes():
    pts = np.zeros((2, 5, 3))
    with pytest.raises(ValueError, match="one a view"):
        kernel.depth_images(pts, np.zeros((3, 3, 3)))
    with pytest.raises(ValueError, match=r"\(B, P, 3\)"):
        kernel.palm_frames(np.zeros((2, 5)), np.zeros((2, 3, 3)))
    with pytest.raises(ValueError, match="one a view"):
        kernel.view_sqdist(pts, np.zeros((1, 19, 3), np.float32), np.ones((2, 3)))
    with pytest.raises(ValueError, match="one a view"):
        kernel.centred_covariances(pts, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="one a view"):
        kernel.oriented_frames(pts, np.zeros((1, 3, 3)))
    with pytest.raises(ValueError, match=r"\(T, 3, 3\)"):
        kernel.triangle_errors(np.zeros((2, 3)), np.ones(3), 0.75, 1.35)
    with pytest.raises(ValueError, match="N >= 1"):
        kernel.hand_radius_mm(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="template"):
        kernel.triangle_errors(np.zeros((2, 3, 3)), np.ones(2), 0.75, 1.35)
    with pytest.raises(ValueError, match=r"targets \(T, 3\)"):
        kernel.distances_mm(np.zeros((2, 2)), np.zeros((4, 3)))


@needs_kernel
def test_labels_agree_with_and_without_the_kernel(labeler, user4_frames, monkeypatch):
    # every method, tracked-hand relabels (known labels) and left hands included
    rng = np.random.default_rng(3)
    cases = []
    for k in range(0, 600, 60):
        pts = user4_frames[k][rng.permutation(19)]
        side = "left" if k < 300 else "right"
        cases.append((mirror_x(pts) if side == "left" else pts, side))

    def run():
        out = []
        for pts, side in cases:
            for method in ("rpa", "pca", "palmp", "multi"):
                labeler.rng = np.random.default_rng(0)
                out.append(labeler.label(pts, method=method, side=side))
            truth = labeler.label(pts, method="palmp", side=side).labels
            known = np.where(np.arange(len(pts)) % 2 == 0, truth, -1)
            out.append(labeler.label(pts, method="palmp", side=side, known=known))
        return out

    with_kernel = run()
    labeler._pca_views.clear()
    monkeypatch.setattr(compiled, "kernel", None)
    python = run()
    for a, b in zip(with_kernel, python):
        np.testing.assert_array_equal(a.labels, b.labels)
        assert a.cost_mm2 == b.cost_mm2 and a.method == b.method


def _distances(rng: np.random.Generator, n: int, m: int) -> np.ndarray:
    """(n, m) mm^2: points near a shuffled subset of the m markers (or all of them and ghosts
    anywhere), close (mostly the obvious case) or loosely (mostly not).
    """
    markers = rng.uniform(-60, 60, (m, 3))
    pts = markers[rng.permutation(m)[: min(n, m)]]
    pts = pts + rng.normal(0, 2 if rng.random() < 0.7 else 30, pts.shape)
    pts = np.concatenate([pts, rng.uniform(-100, 100, (max(n - m, 0), 3))])
    return ((pts[:, None] - markers[None]) ** 2).sum(-1)


@needs_kernel
@pytest.mark.parametrize("shape", [(19, 19), (14, 19), (22, 19), (5, 19), (19, 1)])
def test_assignments_are_scipys_to_the_bit(shape):
    rng = np.random.default_rng(sum(shape))
    obvious = 0
    for trial in range(300):
        d2 = _distances(rng, *shape)
        known = None
        if trial % 2:
            n, m = shape
            known = np.full(n, -1)
            pins = rng.choice(n, min(n, m, rng.integers(1, 4)), replace=False)
            known[pins] = rng.choice(m, len(pins), replace=False)
        gate_mm = float(rng.choice([40.0, 15.0]))
        want = matching._assign_scipy(d2, gate_mm**2, known)
        got = matching.assign(d2, gate_mm, known)
        np.testing.assert_array_equal(got.labels, want.labels)
        assert got.cost_mm2 == want.cost_mm2  # the same sum, in the same order
        obvious += kernel.assignment(d2, gate_mm**2, known)[0] is not None
    assert 60 <= obvious < 300  # both ways are taken


@needs_kernel
def test_ties_shared_choices_and_bad_costs_go_to_scipy():
    def answered(d2, gate2=100.0, known=None):
        return kernel.assignment(np.array(d2), gate2, known)[0] is not None

    assert answered([[1.0, 2.0, 9.0], [9.0, 9.0, 2.0]])  # the obvious case
    assert not answered([[1.0, 1.0, 9.0], [9.0, 9.0, 2.0]])  # row 0 tied, row 1 elsewhere
    assert not answered([[200.0, 300.0, 400.0], [5.0, 1.0, 9.0]])  # row 0 all at the gate
    assert not answered([[1.0, 2.0, 9.0], [1.5, 5.0, 6.0]])  # both rows want column 0
    # more points than markers: each marker's cheapest point, none shared
    assert answered([[1.0, 9.0], [2.0, 9.0], [9.0, 1.0]])
    assert not answered([[1.0, 1.5], [2.0, 9.0], [9.0, 9.0]])  # both markers want point 0
    assert not answered([[np.nan, 1.0]])
    assert not answered([[1.0, 5.0], [7.0, -np.inf]])  # scipy refuses it, and still does
    with pytest.raises(ValueError):
        matching.assign(np.array([[1.0, 5.0], [7.0, -np.inf]]), 10.0)
    labels, cost = kernel.assignment(np.array([[1.0, 2.0], [7.0, 3.0]]), 100.0, None)
    assert labels.tolist() == [0, 1] and cost == 4.0
    # a sum of chosen -0.0 costs is numpy's +0.0
    d2 = np.full((9, 9), 5.0)
    np.fill_diagonal(d2, -0.0)
    got = matching.assign(d2, 10.0)
    want = matching._assign_scipy(d2, 100.0, None)
    assert np.signbit(got.cost_mm2) == np.signbit(want.cost_mm2)
    with pytest.raises(ValueError, match="beyond"):
        kernel.assignment(np.ones((2, 2)), 1.0, np.array([5, -1]))
    with pytest.raises(ValueError, match="out of range"):
        kernel.assignment_of(np.ones((2, 2)), np.ones((2, 2)), np.array([0, 2]),
                             np.array([0, 1]), 1.0)


@needs_kernel
def test_empty_inputs_are_refused_like_numpy():
    with pytest.raises(ValueError):
        kernel.depth_images(np.zeros((1, 0, 3)), np.eye(3)[None])
    with pytest.raises(ValueError):
        kernel.palm_frames(np.zeros((0, 5, 3)), np.zeros((0, 3, 3)))
    with pytest.raises(ValueError):
        kernel.centred_covariances(np.zeros((2, 0, 3)))


@needs_kernel
def test_other_dtypes_stay_in_numpy(user4_frames, monkeypatch):
    # float32 clouds (numpy computes in float32 there): the kernel is not asked
    calls = []
    monkeypatch.setattr(compiled, "kernel", _Spy(kernel, calls))
    pts = user4_frames[:2].astype(np.float32)
    projection.palm_frames(pts, pts[:, :3])
    projection.pca_frames(pts)
    image.depth_images(pts, np.repeat(np.eye(3, dtype=np.float32)[None], 2, axis=0))
    triad.triangle_errors(pts[:, :3], (45.0, 52.5, 33.0))
    matching.distances_mm(pts[0, :3], pts[0])
    matching.hand_radius_mm(pts[0])
    assert calls == []
    projection.pca_frames(user4_frames[:2])
    assert calls == ["centred_covariances", "oriented_frames"]


class _Spy:
    """A stand-in for the kernel module that records which functions are called."""

    def __init__(self, module, calls: list) -> None:
        self._module, self._calls = module, calls

    def __getattr__(self, name: str):
        self._calls.append(name)
        return getattr(self._module, name)


def _demo_poses(frames: int) -> list:
    """The PoseFrames the service's Pipeline publishes for the first frames of the shipped
    two-hand demo replay with occlusion bursts (shipped models and calibrations).
    """
    from bridge.demo_data import demo_calibrations, demo_recordings, demo_sides
    from bridge.labeling import Labeler
    from bridge.pipeline import Pipeline, pinocchio_ik_factory
    from bridge.settings import BridgeSettings
    from bridge.sources import ReplayConfig, ReplaySource

    sides = demo_sides(2)
    settings = BridgeSettings(sides=sides, **{f"calibration_{s}": str(p) for s, p
                                              in demo_calibrations(sides).items()})
    labeler = Labeler.from_models()
    pipe = Pipeline(settings, labeler.label, pinocchio_ik_factory(settings),
                    side_fn=labeler.sides_of)
    source = ReplaySource.from_paths(demo_recordings(sides),
                                     ReplayConfig(loop=True, occlusion_bursts=True))
    out = []
    for _, raw in zip(range(frames), source):
        out.append(pipe.process(_raw(raw), 0)[0])
    return out


def _raw(frame):
    from bridge.wire.convert import decode_marker_frame, encode_marker_frame

    return decode_marker_frame(encode_marker_frame(frame.points_mm, "demo", frame.frame_number,
                                                   frame.timestamp_ns))


@needs_kernel
@pytest.mark.skipif(not (DEFAULT_MODELS / "palmp.onnx").exists(), reason="no exported models")
def test_the_bridge_publishes_the_same_poses_with_and_without_the_kernel(monkeypatch):
    # 320 frames: both hands found, the fast pinky's relabels at 193-196, the loop's jump at
    # 300 (both hands found again) and the bursts' reappearing markers
    with_kernel = _demo_poses(320)
    monkeypatch.setattr(compiled, "kernel", None)
    python = _demo_poses(320)
    for a, b in zip(with_kernel, python, strict=True):
        for ha, hb in zip(a.hands, b.hands, strict=True):
            assert (ha.side, ha.state, ha.labeling_method) == (hb.side, hb.state,
                                                                hb.labeling_method)
            np.testing.assert_array_equal(ha.marker_valid, hb.marker_valid)
            _bitwise(ha.marker_positions_m, hb.marker_positions_m)
            _bitwise(ha.joint_angles_rad, hb.joint_angles_rad)
