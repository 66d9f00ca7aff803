"""The kinematic hand model, built programmatically with Pinocchio: 27 DoF, markers as frames.

Tree (canonical right hand, metres, frames as in ``bridge.ik.calibration``)::

    wrist (free-flyer, 6 DoF) -> palm
      thumb_cmc_flexion -> thumb_cmc_abduction -> thumb_metacarpal
        -> thumb_mcp_flexion -> thumb_mcp_abduction -> thumb_proximal
        -> thumb_ip_flexion -> thumb_distal
      <finger>_mcp_abduction -> <finger>_mcp_flexion -> <finger>_proximal
        -> <finger>_pip_flexion -> <finger>_middle -> <finger>_dip_flexion -> <finger>_distal

Flexion joints turn about the segment's -X axis (so that flexion > 0 moves -Z, the bone,
towards -Y, the palm), abduction joints about +Y. The two axes of a 2-DoF joint intersect
(a massless ``*_link`` body sits between them). Thumb CMC: flexion-extension proximal and
abduction-adduction distal, after Hollister et al., J. Orthop. Res. 10(3):454-460, 1992.
Limits and their sources: ``bridge.ik.joints``. Each marker of the marker set is a frame
``marker_<name>`` on the segment the marker set puts it on, or the one the calibration's
``marker_segments`` names (knuckle markers ride the distal segment of their joint); each
OpenXR joint is a frame ``xr_<NAME>`` (``bridge.ik.openxr``).

Left hands use the same (right-hand) model; mirroring happens at the solver boundary.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

from ..errors import CalibrationError
from ..markerset import MarkerSet, default_markerset
from .calibration import CHAINS, SEGMENTS, THUMB_MCP_REST_ABDUCTION_DEG, Calibration
from .geometry import mirror_points, rotation_about
from .joints import JOINTS, JointSpec
from .openxr import OPENXR_JOINT_NAMES, openxr_joint_frames

FLEXION_AXIS = np.array([-1.0, 0.0, 0.0])
ABDUCTION_AXIS = np.array([0.0, 1.0, 0.0])
THUMB_MCP_REST = rotation_about(ABDUCTION_AXIS, np.radians(THUMB_MCP_REST_ABDUCTION_DEG))
_SEGMENT_MASS_KG = 0.01  # nominal, only so that the URDF is complete; IK ignores inertia


def _chain_joints(chain: str) -> list[tuple[JointSpec, np.ndarray, str | None]]:
    """(spec, axis, placement source) per joint: 'origin', a parent segment's bone, or None."""
    specs = [j for j in JOINTS if j.name.startswith(chain + "_")]
    flex, abd = FLEXION_AXIS, ABDUCTION_AXIS
    if chain == "thumb":
        mc, pp, _ = SEGMENTS["thumb"]
        axes, sources = [flex, abd, flex, abd, flex], ["origin", None, mc, None, pp]
    else:
        prox, mid, _ = SEGMENTS[chain]
        axes, sources = [abd, flex, flex, flex], ["origin", None, prox, mid]
    return list(zip(specs, axes, sources))


@dataclass(frozen=True, eq=False)
class HandModel:
    """A Pinocchio hand model for one calibration and side, with index tables for the solver."""

    model: pin.Model
    calibration: Calibration
    side: str
    markerset: MarkerSet
    marker_frame_ids: np.ndarray
    """Frame id of each marker, marker-set order, shape (M,)."""
    openxr_frame_ids: np.ndarray
    """Frame id of each OpenXR joint, OPENXR_JOINT_NAMES order, shape (26,)."""
    marker_segment: dict[str, str]
    segment_joint: dict[str, str]
    """The Pinocchio joint whose body is each segment ("wrist" for the palm)."""
    segment_chain: dict[str, str]
    support: np.ndarray
    """support[k, v]: velocity v moves marker k, bool (M, nv)."""
    lower_rad: np.ndarray
    upper_rad: np.ndarray
    """Joint limits of the 21 joints in JOINT_NAMES order, radians."""

    @classmethod
    def build(cls, calibration: Calibration | None = None, side: str = "right",
              markerset: MarkerSet | None = None) -> HandModel:
        """Build the model; calibration defaults to ``Calibration.default()``.

        Raises CalibrationError when the calibration was made for another marker set or a
        marker sits on a segment the model does not have.
        """
        markerset = markerset or default_markerset()
        cal = calibration or Calibration.default()
        cal.check_markerset(markerset)
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        model = pin.Model()
        model.name = "handbridge_hand"
        inertia = pin.Inertia.FromSphere(_SEGMENT_MASS_KG, 0.01)
        wrist = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "wrist")
        model.appendBodyToJoint(wrist, inertia, pin.SE3.Identity())
        model.addFrame(pin.Frame("palm", wrist, pin.SE3.Identity(), pin.FrameType.BODY))
        segment_joint, segment_chain = {"palm": "wrist"}, {"palm": "palm"}
        for chain in CHAINS:
            parent = wrist
            for spec, axis, source in _chain_joints(chain):
                if source == "origin":
                    placement = pin.SE3(cal.chain_rotations[chain], cal.chain_origins_m[chain])
                elif source is None:
                    placement = pin.SE3.Identity()
                elif spec.name == "thumb_mcp_flexion":
                    placement = pin.SE3(THUMB_MCP_REST, cal.bones_m[source])
                else:
                    placement = pin.SE3(np.eye(3), cal.bones_m[source])
                jm = pin.JointModelRY() if axis is ABDUCTION_AXIS else \
                    pin.JointModelRevoluteUnaligned(axis)
                parent = model.addJoint(parent, jm, placement, spec.name)
                model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
                model.addFrame(pin.Frame(spec.segment, parent, pin.SE3.Identity(),
                                         pin.FrameType.BODY))
                segment_joint[spec.segment] = spec.name
                segment_chain[spec.segment] = chain
        lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
        lower[:7], upper[:7] = -np.inf, np.inf
        for spec in JOINTS:
            iq = model.joints[model.getJointId(spec.name)].idx_q
            lower[iq], upper[iq] = spec.lower_rad, spec.upper_rad
        model.lowerPositionLimit, model.upperPositionLimit = lower, upper

        marker_segment = {m.name: cal.marker_segments.get(m.name, m.segment)
                          for m in markerset.markers}
        unknown = sorted({s for s in marker_segment.values() if s not in segment_joint})
        if unknown:
            raise CalibrationError(
                f"marker set {markerset.name!r} puts markers on segments {unknown} the hand "
                f"model lacks; segments are {sorted(segment_joint)}")
        marker_ids = []
        for name, seg in marker_segment.items():
            jid = model.getJointId(segment_joint[seg])
            placement = pin.SE3(np.eye(3), cal.marker_offsets_m[name])
            marker_ids.append(model.addFrame(
                pin.Frame(f"marker_{name}", jid, placement, pin.FrameType.OP_FRAME)))
        xr_ids = []
        for jf in openxr_joint_frames(cal):
            jid = model.getJointId(segment_joint[jf.segment])
            xr_ids.append(model.addFrame(pin.Frame(
                f"xr_{jf.name}", jid, pin.SE3(jf.rotation, jf.translation_m),
                pin.FrameType.OP_FRAME)))
        support = np.zeros((len(markerset), model.nv), dtype=bool)
        for k, fid in enumerate(marker_ids):
            j = model.frames[fid].parentJoint
            while j > 0:
                jm = model.joints[j]
                support[k, jm.idx_v:jm.idx_v + jm.nv] = True
                j = model.parents[j]
        return cls(
            model=model, calibration=cal, side=side, markerset=markerset,
            marker_frame_ids=np.array(marker_ids), openxr_frame_ids=np.array(xr_ids),
            marker_segment=marker_segment, segment_joint=segment_joint,
            segment_chain=segment_chain, support=support,
            lower_rad=np.array([j.lower_rad for j in JOINTS]),
            upper_rad=np.array([j.upper_rad for j in JOINTS]),
        )

    # -- configurations ----------------------------------------------------------------------
    @property
    def nq(self) -> int:
        """Configuration size: 7 (wrist position, quaternion x, y, z, w) + 21 joint angles."""
        return self.model.nq

    def configuration(self, wrist_rotation: np.ndarray, wrist_position_m: np.ndarray,
                      angles_rad: np.ndarray) -> np.ndarray:
        """Pinocchio configuration (nq,) from a canonical (right-hand) wrist pose and 21 angles."""
        q = np.empty(self.model.nq)
        q[:3] = wrist_position_m
        q[3:7] = pin.Quaternion(np.asarray(wrist_rotation, dtype=np.float64)).coeffs()
        q[7:] = angles_rad
        return q

    def marker_positions_mm(self, q: np.ndarray) -> np.ndarray:
        """Model marker positions (M, 3), mm, in the world frame of this model's side.

        q is canonical (right-hand); for a left model the markers are mirrored x -> -x, so
        that this is what a tracker would see. Used by tests and the synthetic evaluation.
        """
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, np.asarray(q, dtype=np.float64))
        frames = data.oMf.tolist()
        p = np.array([frames[i].translation for i in self.marker_frame_ids]) * 1e3
        return mirror_points(p) if self.side == "left" else p

    # -- URDF ------------------------------------------------------------------------------
    def urdf(self) -> str:
        """The model as URDF text (root link ``palm``; load with a free-flyer root joint).

        Markers and OpenXR joints become fixed child links named as their frames.
        """
        m = self.model
        lines = ['<?xml version="1.0"?>', f'<robot name={quoteattr(m.name)}>']

        def link(name: str, mass: float) -> None:
            lines.append(f'  <link name={quoteattr(name)}><inertial><mass value="{mass:g}"/>'
                         '<inertia ixx="4e-07" iyy="4e-07" izz="4e-07" ixy="0" ixz="0" iyz="0"/>'
                         '</inertial></link>')

        def origin(se3: pin.SE3) -> str:
            xyz = " ".join(f"{v:.9g}" for v in se3.translation)
            rpy = " ".join(f"{v:.12g}" for v in pin.rpy.matrixToRpy(se3.rotation))
            return f'<origin xyz="{xyz}" rpy="{rpy}"/>'

        body = {j: f.name for f in m.frames if f.type == pin.FrameType.BODY
                for j in [f.parentJoint]}
        link(body[1], _SEGMENT_MASS_KG)
        for j in range(2, m.njoints):
            jm = m.joints[j]
            axis = FLEXION_AXIS if "flexion" in m.names[j] else ABDUCTION_AXIS
            lo, hi = m.lowerPositionLimit[jm.idx_q], m.upperPositionLimit[jm.idx_q]
            link(body[j], _SEGMENT_MASS_KG)
            lines.append(
                f'  <joint name={quoteattr(m.names[j])} type="revolute">'
                f'<parent link={quoteattr(body[m.parents[j]])}/>'
                f'<child link={quoteattr(body[j])}/>{origin(m.jointPlacements[j])}'
                f'<axis xyz="{" ".join(f"{v:g}" for v in axis)}"/>'
                f'<limit lower="{lo:.9g}" upper="{hi:.9g}" effort="1" velocity="10"/></joint>')
        for fid in [*self.marker_frame_ids, *self.openxr_frame_ids]:
            f = m.frames[int(fid)]
            link(f.name, 0.0)
            lines.append(
                f'  <joint name={quoteattr(f.name + "_fixed")} type="fixed">'
                f'<parent link={quoteattr(body[f.parentJoint])}/>'
                f'<child link={quoteattr(f.name)}/>{origin(f.placement)}</joint>')
        lines.append("</robot>")
        return "\n".join(lines) + "\n"

    def export_urdf(self, path: str | Path) -> Path:
        """Write ``urdf()`` to a file and return its path."""
        path = Path(path)
        path.write_text(self.urdf())
        return path


__all__ = ["ABDUCTION_AXIS", "FLEXION_AXIS", "OPENXR_JOINT_NAMES", "HandModel"]
