"""Hand model and inverse kinematics: labeled markers in, a 27-DoF hand pose out, every frame.

Units and frames at the boundary
--------------------------------
- **In**: labeled markers in **millimetres**, shape (19, 3) in marker-set order
  (``bridge.markerset``), in the tracker's **right-handed** world frame; NaN (or any
  non-finite value) marks a missing marker.
- **Out**: positions in **metres** in the same right-handed world frame; orientations as unit
  quaternions in **(x, y, z, w)** order rotating the joint's local frame into the world frame;
  joint angles in **radians** in the stable order ``JOINT_NAMES`` (21 = 27 DoF - 6 wrist DoF);
  residuals in millimetres.
- Joint local frames follow XR_EXT_hand_tracking: +Y dorsal (back of the hand), -Z towards the
  fingertips, X = Y x Z.

Left hands
----------
The model is always a right hand. For ``side="left"`` the solver mirrors the input markers
(x -> -x), solves, and mirrors the pose back out: positions (x, y, z) -> (-x, y, z) and
quaternions (x, y, z, w) -> (x, -y, -z, w), which keeps every output frame right-handed with
+Y dorsal and -Z distal, as OpenXR defines left-hand joints. Joint angles mean the same on both
hands (flexion > 0 towards the palm, finger abduction > 0 towards the thumb). A calibration is
stored in the canonical (right-hand) frame and can serve either side.

Public API
----------
::

    from bridge.ik import Calibration, HandModel, IKSolver, is_plausible

    cal = Calibration.default()                       # usable before any user calibration
    cal = Calibration.estimate(frames_mm, markerset, side="right")  # (F, 19, 3) mm, NaN ok
    cal.save("user4_right.json"); cal = Calibration.load("user4_right.json", markerset)
    model = HandModel.build(cal, side="right")        # Pinocchio model, 27 DoF
    solver = IKSolver(model)
    res = solver.solve(markers_mm, warm=True)         # -> IKResult
    res.ok, res.reason, res.joint_angles_rad, res.wrist_position_m, res.openxr_positions_m
    is_plausible(res)                                 # the residual check (cold case)
    is_plausible(res, previous=last_res, dt_s=dt)     # + the temporal tests
    check_labeling(solver, markers_mm, res, previous=last_res, dt_s=dt, start_q=q_before)
                                                      # + alternative fingertip labelings
    solver.reset()                                    # forget the warm start (new track)

``IKResult`` fields: ``joint_angles_rad`` (21,), ``wrist_position_m`` (3,),
``wrist_orientation_xyzw`` (4,), ``openxr_positions_m`` (26, 3), ``openxr_orientations_xyzw``
(26, 4), ``residual_mm`` (RMS over the visible markers), ``marker_errors_mm`` (19,) (0 where
not visible), ``visible`` (19,) bool, ``iterations``, ``ok``, ``reason``, ``dip_tie_rad`` (4,).
Every array is finite:
when ``ok`` is False (too few markers, a diverged solve) the pose is the last good one (or the
flat rest pose before any), and ``reason`` says why.

Errors: ``CalibrationError`` (a calibration that fails or a file of another marker set),
``IKInputError`` (a marker array of the wrong shape), both ``HandbridgeError`` subclasses.
"""

from __future__ import annotations

import importlib
from typing import Any

from .joints import FINGERS, JOINT_GROUPS, JOINT_NAMES, JOINTS, JointSpec

_LAZY = {
    "HandModel": ".hand_model",
    "Calibration": ".calibration",
    "IKSolver": ".solver",
    "IKResult": ".solver",
    "OPENXR_JOINT_NAMES": ".openxr",
    "is_plausible": ".plausibility",
    "check_plausibility": ".plausibility",
    "Plausibility": ".plausibility",
    "PLAUSIBLE_RMS_MM": ".plausibility",
    "PLAUSIBLE_MAX_SIGMA": ".plausibility",
    "MARKER_SIGMA_MM": ".plausibility",
    "PLAUSIBLE_DIP_TIE_DEG": ".plausibility",
    "check_labeling": ".plausibility",
    "PLAUSIBLE_MAX_INCREASE": ".plausibility",
    "RESIDUAL_INCREASE_MM": ".plausibility",
    "JOINT_CHANGE_DEG": ".plausibility",
    "SWAP_MIN_GAIN": ".plausibility",
}

__all__ = ["FINGERS", "JOINTS", "JOINT_GROUPS", "JOINT_NAMES", "JointSpec", *sorted(_LAZY)]


def __getattr__(name: str) -> Any:
    """Import the heavy modules (Pinocchio) only when their names are first used (then
    kept here: later uses are plain attribute reads, not an import call every frame).
    """
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
