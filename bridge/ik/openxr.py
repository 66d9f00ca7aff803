"""The 26 OpenXR hand joints (XR_EXT_hand_tracking) as frames on the hand model.

Order and names follow ``XrHandJointEXT``: palm, wrist, thumb metacarpal/proximal/distal/tip,
then index, middle, ring and little finger metacarpal/proximal/intermediate/distal/tip. Each
joint frame sits at the joint centre, -Z along the bone towards the fingertip and +Y as close
to the segment's dorsal direction as that allows (X = Y x Z), as the extension defines.

Placement of the joints the markers do not observe directly (documented approximations):
the wrist is the palm-frame origin (see ``bridge.ik.calibration``); the palm joint is the
midpoint of the middle metacarpal; a finger's metacarpal joint (its CMC) sits a fifth of the
way from the wrist to the MCP centre, oriented towards the MCP; the tip joint lies at the end
of the distal segment, under the tip marker.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .calibration import SEGMENTS, Calibration
from .joints import FINGERS

_XR_FINGERS = {"index": "INDEX", "middle": "MIDDLE", "ring": "RING", "pinky": "LITTLE"}

OPENXR_JOINT_NAMES: tuple[str, ...] = (
    "PALM", "WRIST",
    "THUMB_METACARPAL", "THUMB_PROXIMAL", "THUMB_DISTAL", "THUMB_TIP",
    *(f"{_XR_FINGERS[f]}_{j}" for f in FINGERS
      for j in ("METACARPAL", "PROXIMAL", "INTERMEDIATE", "DISTAL", "TIP")),
)
"""XR_HAND_JOINT_<name>_EXT, in enum order (26)."""

_METACARPAL_BASE_FRACTION = 0.2


class JointFrame(NamedTuple):
    """Where an OpenXR joint sits: the model segment it moves with and its placement there."""

    name: str
    segment: str
    translation_m: np.ndarray
    rotation: np.ndarray


def bone_frame(direction: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) whose -Z is along direction and whose +Y is closest to the local +Y."""
    z = -np.asarray(direction, dtype=np.float64)
    z = z / np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def openxr_joint_frames(cal: Calibration) -> list[JointFrame]:
    """The 26 joint frames for a calibration, in OPENXR_JOINT_NAMES order (canonical right hand)."""
    eye, zero = np.eye(3), np.zeros(3)
    mcp3 = cal.chain_origins_m["middle"]
    out = [JointFrame("PALM", "palm", 0.5 * mcp3, eye), JointFrame("WRIST", "palm", zero, eye)]
    mc, pp, dp = SEGMENTS["thumb"]
    out += [
        JointFrame("THUMB_METACARPAL", mc, zero, bone_frame(cal.bones_m[mc])),
        JointFrame("THUMB_PROXIMAL", pp, zero, bone_frame(cal.bones_m[pp])),
        JointFrame("THUMB_DISTAL", dp, zero, bone_frame(cal.bones_m[dp])),
        JointFrame("THUMB_TIP", dp, cal.bones_m[dp], bone_frame(cal.bones_m[dp])),
    ]
    for f in FINGERS:
        x = _XR_FINGERS[f]
        mcp = cal.chain_origins_m[f]
        base = _METACARPAL_BASE_FRACTION * mcp
        prox, mid, dist = SEGMENTS[f]
        out += [
            JointFrame(f"{x}_METACARPAL", "palm", base, bone_frame(mcp - base)),
            JointFrame(f"{x}_PROXIMAL", prox, zero, bone_frame(cal.bones_m[prox])),
            JointFrame(f"{x}_INTERMEDIATE", mid, zero, bone_frame(cal.bones_m[mid])),
            JointFrame(f"{x}_DISTAL", dist, zero, bone_frame(cal.bones_m[dist])),
            JointFrame(f"{x}_TIP", dist, cal.bones_m[dist], bone_frame(cal.bones_m[dist])),
        ]
    assert tuple(j.name for j in out) == OPENXR_JOINT_NAMES
    return out
