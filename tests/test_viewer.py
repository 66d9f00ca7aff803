"""bridge.viewer: the 3D view of hand poses draws every bone of every hand that has a pose."""

from __future__ import annotations

import numpy as np
import pytest

from bridge.ik import OPENXR_JOINT_NAMES
from bridge.pipeline import Pipeline, pinocchio_ik_factory
from bridge.settings import BridgeSettings
from bridge.wire.convert import RawMarkerFrame

pytest.importorskip("matplotlib")
from bridge.viewer import BONES, HandView, bone_segments, save_png  # noqa: E402


@pytest.fixture
def pose_frame(reference_labeler, demo_frames):
    """The first demo frame of both hands through the pipeline, IK included."""
    settings = BridgeSettings(sides=("left", "right"))
    pipe = Pipeline(settings, reference_labeler.label, pinocchio_ik_factory(settings))
    pts = np.concatenate([demo_frames["left"][0], demo_frames["right"][0]])
    frame, _ = pipe.process(RawMarkerFrame(pts, "t", 0, 0, 0), 0)
    return frame


def test_every_joint_but_the_palm_is_on_a_bone_and_each_has_one_parent():
    names = OPENXR_JOINT_NAMES
    children = [b for _, b in BONES]
    assert len(BONES) == 24 and len(set(children)) == 24
    assert set(children) | {names.index("PALM"), names.index("WRIST")} == set(range(26))
    assert all(a < b for a, b in BONES)  # parents come first: a tree from the wrist


def test_bone_segments_join_the_joint_positions():
    p = np.arange(26 * 3, dtype=float).reshape(26, 3)
    seg = bone_segments(p)
    assert seg.shape == (24, 2, 3)
    np.testing.assert_array_equal(seg[0], p[[1, 2]])  # wrist to thumb metacarpal


def test_both_hands_are_drawn_and_redrawn_in_place(pose_frame):
    import matplotlib.pyplot as plt

    view = HandView()
    assert view.draw(pose_frame) == 2
    lines = len(view.ax.lines)
    assert lines == 2 * len(BONES)
    view.draw(pose_frame)
    assert len(view.ax.lines) == lines  # the last frame's artists are replaced, not piled up
    plt.close(view.ax.figure)


def test_a_frame_is_saved_as_a_png(pose_frame, tmp_path):
    path = save_png(pose_frame, tmp_path / "pose.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
