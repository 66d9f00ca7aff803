"""The 21 finger and thumb joints of the hand model: stable names, axes and anatomical limits.

The order of ``JOINT_NAMES`` is the order of ``IKResult.joint_angles_rad`` and of the
``joint_angles_rad`` field on the pose wire; it never changes (append only).

Sign conventions (the same for left and right hands, see ``bridge.ik.hand_model``):

- flexion > 0 bends a segment towards the palm (palmar side); extension is negative;
- finger MCP abduction > 0 moves the finger towards the thumb (radial deviation);
- thumb CMC flexion > 0 moves the metacarpal across the palm towards the little finger,
  thumb CMC abduction > 0 lifts it away from the palm plane (palmar abduction);
  thumb MCP abduction > 0 is radial deviation of the proximal phalanx.

Anatomical limits, in degrees, from these sources (active ranges of healthy adults, widened by
a few degrees where marker placement on a glove needs slack; every entry names its source):

- [AAOS] American Academy of Orthopaedic Surgeons, *Joint Motion: Method of Measuring and
  Recording*, 1965; tabulated in Greene W.B., Heckman J.D., *The Clinical Measurement of Joint
  Motion*, AAOS 1994. Finger MCP flexion 90, hyperextension 45; PIP flexion 100, extension 0;
  DIP flexion 90, hyperextension 10; thumb MCP flexion 50; thumb IP flexion 80,
  hyperextension 20; thumb CMC palmar abduction 70.
- [Hume] Hume M.C., Gellman H., McKellop H., Brumfield R.H., "Functional range of motion of
  the joints of the hand", J. Hand Surg. Am. 15(2):240-243, 1990 (active ranges: MCP 100,
  PIP 105, DIP 85 degrees of flexion; the PIP and DIP upper limits below use these).
- [Cooney] Cooney W.P., Lucca M.J., Chao E.Y., Linscheid R.L., "The kinesiology of the thumb
  trapeziometacarpal joint", J. Bone Joint Surg. Am. 63(9):1371-1381, 1981 (CMC
  flexion-extension arc about 50 degrees, abduction-adduction arc about 40 degrees; both are
  widened here because our CMC rest orientation is a population estimate, not measured).
- [Kapandji] Kapandji I.A., *The Physiology of the Joints*, vol. 1, Upper Limb (6th ed.,
  2007): finger MCP lateral movement about 30 degrees each way, largest for the index and the
  little finger; thumb MCP radial/ulnar deviation small (about 10-20 degrees).
- [Lee-Kunii] Lee J., Kunii T.L., "Model-based analysis of hand posture", IEEE Computer
  Graphics and Applications 15(5):77-86, 1995: the DIP-PIP coupling
  theta_DIP = 2/3 theta_PIP used as the soft tie where no marker observes the DIP.
"""

from __future__ import annotations

import math
from typing import NamedTuple


class JointSpec(NamedTuple):
    """One revolute joint: its name, the segment it moves, its limits in radians, the source."""

    name: str
    segment: str
    """The child segment this joint rotates (the model body it drives)."""
    lower_rad: float
    upper_rad: float
    source: str


def _deg(lo: float, hi: float) -> tuple[float, float]:
    return math.radians(lo), math.radians(hi)


FINGERS: tuple[str, ...] = ("index", "middle", "ring", "pinky")
"""The four long fingers, radial to ulnar."""

DIP_PIP_RATIO = 2.0 / 3.0
"""The soft DIP-PIP tie, theta_DIP = 2/3 theta_PIP [Lee-Kunii]."""

_FINGER_ABDUCTION_DEG = {"index": 35.0, "middle": 25.0, "ring": 25.0, "pinky": 35.0}


def _thumb_specs() -> list[JointSpec]:
    return [
        JointSpec("thumb_cmc_flexion", "thumb_cmc_link", *_deg(-55, 60),
                  "Cooney 1981 (arc ~50 deg), widened for the population rest orientation"),
        JointSpec("thumb_cmc_abduction", "thumb_metacarpal", *_deg(-40, 70),
                  "AAOS 1965 palmar abduction 70; adduction side after Cooney 1981, widened"),
        JointSpec("thumb_mcp_flexion", "thumb_mcp_link", *_deg(-20, 80),
                  "AAOS 1965 flexion 50, widened (Hume 1990 functional range up to 56+)"),
        JointSpec("thumb_mcp_abduction", "thumb_proximal", *_deg(-40, 30),
                  "Kapandji 2007: small radial/ulnar deviation; widened because it also takes "
                  "the metacarpal's axial rotation in opposition (Cooney 1981), which a 2-DoF "
                  "CMC lacks"),
        JointSpec("thumb_ip_flexion", "thumb_distal", *_deg(-20, 90),
                  "AAOS 1965 flexion 80, hyperextension 20"),
    ]


def _finger_specs(finger: str) -> list[JointSpec]:
    abd = _FINGER_ABDUCTION_DEG[finger]
    return [
        JointSpec(f"{finger}_mcp_abduction", f"{finger}_mcp_link", *_deg(-abd, abd),
                  "Kapandji 2007: about 30 deg each way, more for index and little finger"),
        JointSpec(f"{finger}_mcp_flexion", f"{finger}_proximal",
                  *_deg(-45, 110 if finger in ("index", "middle") else 120),
                  "AAOS 1965 hyperextension 45; Hume 1990 flexion 100 (10 deg slack; ring "
                  "and little +10 more for the 4th/5th CMC flexion of palm cupping, Kapandji "
                  "2007, which the rigid palm lacks)"),
        JointSpec(f"{finger}_pip_flexion", f"{finger}_middle", *_deg(-20, 110),
                  "AAOS 1965 extension 0 (20 deg slack: marker-defined zero); Hume 1990 "
                  "flexion 105"),
        JointSpec(f"{finger}_dip_flexion", f"{finger}_distal", *_deg(-20, 90),
                  "AAOS 1965 flexion 90, hyperextension 10 (10 deg slack)"),
    ]


JOINTS: tuple[JointSpec, ...] = tuple(
    _thumb_specs() + [s for f in FINGERS for s in _finger_specs(f)]
)
"""The 21 revolute joints in the stable order (thumb first, then index to pinky)."""

JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in JOINTS)
"""Names of the 21 joint angles, the order of ``IKResult.joint_angles_rad`` and of the wire."""

JOINT_GROUPS: dict[str, tuple[int, ...]] = {
    "thumb": tuple(i for i, n in enumerate(JOINT_NAMES) if n.startswith("thumb_")),
    "mcp": tuple(i for i, n in enumerate(JOINT_NAMES)
                 if n.split("_")[0] in FINGERS and "_mcp_" in n),
    "pip": tuple(i for i, n in enumerate(JOINT_NAMES) if n.endswith("_pip_flexion")),
    "dip": tuple(i for i, n in enumerate(JOINT_NAMES) if n.endswith("_dip_flexion")),
}
"""Joint indices per group for the evaluation: thumb, finger MCP (both axes), PIP, DIP."""


def joint_index(name: str) -> int:
    """Index of a joint name in ``JOINT_NAMES``; raises KeyError listing the valid names."""
    try:
        return JOINT_NAMES.index(name)
    except ValueError:
        raise KeyError(f"unknown joint {name!r}; joints are {', '.join(JOINT_NAMES)}") from None
