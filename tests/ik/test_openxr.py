"""The 26 OpenXR joints: order, placement and frame conventions."""

from __future__ import annotations

import numpy as np

from bridge.ik import OPENXR_JOINT_NAMES, IKSolver
from bridge.ik.geometry import quat_xyzw_to_matrix

_XR_EXT_HAND_JOINT_ORDER = [
    "PALM", "WRIST", "THUMB_METACARPAL", "THUMB_PROXIMAL", "THUMB_DISTAL", "THUMB_TIP",
    "INDEX_METACARPAL", "INDEX_PROXIMAL", "INDEX_INTERMEDIATE", "INDEX_DISTAL", "INDEX_TIP",
    "MIDDLE_METACARPAL", "MIDDLE_PROXIMAL", "MIDDLE_INTERMEDIATE", "MIDDLE_DISTAL", "MIDDLE_TIP",
    "RING_METACARPAL", "RING_PROXIMAL", "RING_INTERMEDIATE", "RING_DISTAL", "RING_TIP",
    "LITTLE_METACARPAL", "LITTLE_PROXIMAL", "LITTLE_INTERMEDIATE", "LITTLE_DISTAL", "LITTLE_TIP",
]


def test_enum_order():
    assert list(OPENXR_JOINT_NAMES) == _XR_EXT_HAND_JOINT_ORDER


def test_bones_point_along_minus_z_and_y_is_dorsal(right_sequence):
    res = IKSolver(right_sequence.truth).solve(right_sequence.markers_mm[0])
    pos, rot = res.openxr_positions_m, quat_xyzw_to_matrix(res.openxr_orientations_xyzw)
    name = OPENXR_JOINT_NAMES.index
    for finger in ("THUMB", "INDEX", "LITTLE"):
        a, b = name(f"{finger}_PROXIMAL"), name(f"{finger}_DISTAL")
        chain = [a, b] if finger == "THUMB" else [a, name(f"{finger}_INTERMEDIATE"), b]
        for j0, j1 in zip(chain, [*chain[1:], name(f"{finger}_TIP")]):
            bone = pos[j1] - pos[j0]
            minus_z = -rot[j0][:, 2]
            assert bone @ minus_z > 0.95 * np.linalg.norm(bone)  # joint -Z along its bone
    # the fingertip joint lies under the fingertip marker (mm scale)
    tip = right_sequence.truth.markerset.index("IndexTip")
    gap = np.linalg.norm(pos[name("INDEX_TIP")] * 1e3 - right_sequence.markers_mm[0][tip])
    assert gap < 20
    # palm +Y points to the back of the hand: the triad lies on that side of the palm joint
    triad = right_sequence.markers_mm[0][16:19].mean(axis=0) / 1e3
    assert (triad - pos[name("PALM")]) @ rot[name("PALM")][:, 1] > 0
