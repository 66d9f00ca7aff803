"""Damped least-squares IK: labeled markers (mm) in, joint angles, wrist and OpenXR poses out.

One iteration: a single ``computeJointJacobians`` + ``updateFramePlacements`` gives every
marker frame's position p_k and the world joint Jacobian J (6, nv); the marker Jacobians are
stacked as J_k = (J_lin - [p_k]x J_ang) restricted to the joints that move marker k, and the
step solves (J^T J + C^T C + lambda^2 I) dq = J^T e + C^T r_c, with e the stacked marker errors
(metres) and C the soft DIP-PIP ties (theta_DIP = 2/3 theta_PIP, weight ``dip_tie_m_per_rad``)
for fingers where no visible marker sits on the middle phalanx. Joints at a limit whose step
points outwards are frozen for that step; every iterate is clipped into the limits.

Warm start: the previous frame's solution with the wrist re-fitted rigidly to the visible
palm markers. Cold start: the wrist from that rigid fit (the back-of-hand triad and the
other palm markers), every finger joint at 0 (the flat hand).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..errors import IKInputError
from .geometry import matrix_to_quat_xyzw, mirror_points, mirror_quat_xyzw, rigid_fit
from .hand_model import HandModel
from .joints import DIP_PIP_RATIO, FINGERS, joint_index


class IKResult(NamedTuple):
    """One solved frame. Positions in metres, right-handed tracker world frame, quaternions xyzw.

    Every array is finite. When ``ok`` is False the pose fields hold the last good pose (the
    flat rest pose at the origin before any) and ``reason`` says why.
    """

    joint_angles_rad: np.ndarray
    """(21,) radians, ``bridge.ik.JOINT_NAMES`` order."""
    wrist_position_m: np.ndarray
    """(3,) wrist centre."""
    wrist_orientation_xyzw: np.ndarray
    """(4,) palm frame (+Y dorsal, -Z towards the fingers) to world."""
    openxr_positions_m: np.ndarray
    """(26, 3) XR_EXT_hand_tracking joint positions."""
    openxr_orientations_xyzw: np.ndarray
    """(26, 4) XR_EXT_hand_tracking joint orientations."""
    residual_mm: float
    """RMS distance between visible markers and model markers, mm (0 when nothing solved)."""
    marker_errors_mm: np.ndarray
    """(M,) distance per marker, mm; 0 where not visible."""
    visible: np.ndarray
    """(M,) bool, which markers were used."""
    iterations: int
    ok: bool
    reason: str
    """Empty when ok; else 'too_few_markers: ...' or 'diverged: ...'."""


@dataclass(frozen=True)
class IKConfig:
    """Solver settings (lengths in metres, angles in radians)."""

    max_iterations_warm: int = 8
    max_iterations_cold: int = 60
    tolerance: float = 2e-4
    """Stop when no velocity component of the step exceeds this (rad, or m for the wrist)."""
    damping_m: float = 3e-3
    """lambda: the marker error (m) that one unit of step costs; larger is slower but safer."""
    dip_tie_m_per_rad: float = 0.006
    """Weight of the DIP-PIP tie: 1 rad off the tie costs like this many metres of error."""
    min_palm_markers: int = 3
    """Palm markers (triad, MCPs, thumb CMC) needed to place the wrist."""
    diverged_mm: float = 60.0
    """An RMS residual above this is a failed solve, not a pose."""

    def __post_init__(self) -> None:
        if self.max_iterations_warm < 1 or self.max_iterations_cold < 1:
            raise ValueError(f"iteration limits must be >= 1, got {self}")
        if not (self.tolerance > 0 and self.damping_m >= 0 and self.dip_tie_m_per_rad >= 0):
            raise ValueError(f"tolerance > 0, damping and tie weight >= 0 required, got {self}")
        if self.min_palm_markers < 3:
            raise ValueError(f"min_palm_markers must be >= 3, got {self.min_palm_markers}")


class IKSolver:
    """Stateful per-hand solver (keeps the warm start); one instance per tracked hand."""

    def __init__(self, model: HandModel, config: IKConfig | None = None) -> None:
        self.hand = model
        self.config = config or IKConfig()
        m = model.model
        self._m, self._d = m, m.createData()
        self._nv = m.nv
        self._n_markers = len(model.markerset)
        self._frame_ids = model.marker_frame_ids
        self._xr_ids = model.openxr_frame_ids
        self._support = model.support.astype(np.float64)
        self._lower, self._upper = model.lower_rad, model.upper_rad
        # anchors for placing the wrist: the marker set's palm markers at their rest positions
        palm = [k for k, mk in enumerate(model.markerset.markers) if mk.segment == "palm"]
        self._palm_idx = np.array(palm)
        rest = model.configuration(np.eye(3), np.zeros(3), np.zeros(21))
        pin.framesForwardKinematics(m, self._d, rest)
        frames = self._d.oMf.tolist()
        self._palm_local = np.array([frames[self._frame_ids[k]].translation for k in palm])
        self._mirror = model.side == "left"
        self._damp = self.config.damping_m ** 2 * np.eye(self._nv)
        self._ties = self._dip_ties(model)
        self._q_rest = model.configuration(np.eye(3), np.zeros(3), np.zeros(21))
        self._q: np.ndarray | None = None
        self._fallback = self._pose(self._q_rest, 0.0, np.zeros(self._n_markers),
                                    np.zeros(self._n_markers, bool), 0, False, "")

    def _dip_ties(self, model: HandModel) -> list[tuple[int, int, np.ndarray]]:
        """(velocity index of DIP, of PIP, marker indices on the middle phalanx) per finger."""
        out = []
        for f in FINGERS:
            on_middle = np.array([k for k, n in enumerate(model.markerset.names)
                                  if model.marker_segment[n] == f"{f}_middle"], dtype=int)
            out.append((6 + joint_index(f"{f}_dip_flexion"), 6 + joint_index(f"{f}_pip_flexion"),
                        on_middle))
        return out

    @property
    def q(self) -> np.ndarray:
        """The canonical (right-hand) Pinocchio configuration of the last solve, a copy."""
        return (self._q if self._q is not None else self._q_rest).copy()

    def seed(self, q: np.ndarray) -> None:
        """Set the warm start to a canonical configuration (nq,), e.g. from a previous solve."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self._m.nq,) or not np.isfinite(q).all():
            raise IKInputError(f"a configuration must be {self._m.nq} finite numbers, got "
                               f"shape {q.shape}")
        self._q = q.copy()

    def reset(self) -> None:
        """Forget the warm start and the last good pose (a new or re-acquired hand)."""
        self._q = None
        self._fallback = self._pose(self._q_rest, 0.0, np.zeros(self._n_markers),
                                    np.zeros(self._n_markers, bool), 0, False, "")

    # -- the solve -----------------------------------------------------------------------------
    def solve(self, markers_mm: np.ndarray, warm: bool = True, commit: bool = True) -> IKResult:
        """Solve one frame: markers (M, 3) in mm, marker-set order, NaN where missing.

        warm: start from the previous solution (if any); False forces a cold start.
        commit: keep the solution as the next warm start and last good pose; False tries a
        candidate labeling (the plausibility check) without touching the solver's state.
        Raises IKInputError for a wrong shape; every other failure is an IKResult, ok False.
        """
        x = np.asarray(markers_mm, dtype=np.float64)
        if x.shape != (self._n_markers, 3):
            raise IKInputError(
                f"markers must have shape ({self._n_markers}, 3) (mm, marker-set order), "
                f"got {x.shape}")
        vis = np.isfinite(x).all(axis=1)
        if self._mirror:
            x = mirror_points(x)
        x = x * 1e-3
        palm_vis = vis[self._palm_idx]
        n_palm = int(palm_vis.sum())
        if n_palm < self.config.min_palm_markers:
            return self._fail(vis, f"too_few_markers: {n_palm} palm markers visible, need "
                                   f"{self.config.min_palm_markers} to place the wrist")
        palm_obs = x[self._palm_idx[palm_vis]]
        spread = np.linalg.svd(palm_obs - palm_obs.mean(axis=0), compute_uv=False)
        if spread[1] < 5e-3:  # collinear: the wrist rotation about the line is unknown
            return self._fail(vis, "too_few_markers: the visible palm markers lie on a line")
        r0, t0 = rigid_fit(self._palm_local[palm_vis], palm_obs)
        cold = not warm or self._q is None
        if cold:
            q = self.hand.configuration(r0, t0, np.zeros(21))
        else:
            q = self._q.copy()
            q[:3] = t0
            q[3:7] = pin.Quaternion(r0).coeffs()
        q, e, it = self._iterate(q, x[vis], vis, self.config.max_iterations_cold if cold
                                 else self.config.max_iterations_warm)
        err = np.zeros(self._n_markers)
        err[vis] = np.linalg.norm(e, axis=1) * 1e3
        rms = float(np.sqrt(np.mean(err[vis] ** 2)))
        if not (np.isfinite(q).all() and rms <= self.config.diverged_mm):
            if commit:
                self._q = None
            return self._fail(vis, f"diverged: residual {rms:.1f} mm after {it} iterations")
        res = self._pose(q, rms, err, vis, it, True, "", fresh=True)
        if commit:
            self._q, self._fallback = q, res
        return res

    def _iterate(self, q: np.ndarray, obs: np.ndarray, vis: np.ndarray,
                 max_it: int) -> tuple[np.ndarray, np.ndarray, int]:
        """Damped least squares from q; returns q, the final marker errors (K, 3) m, iterations."""
        m, d, nv = self._m, self._d, self._nv
        fids = self._frame_ids[vis]
        mask = self._support[vis][:, None, :]  # (K, 1, nv)
        k = len(fids)
        ties = [(i_d, i_p) for i_d, i_p, mid in self._ties if not vis[mid].any()]
        tie_rows = np.zeros((len(ties), nv))
        for r, (i_d, i_p) in enumerate(ties):
            tie_rows[r, i_d], tie_rows[r, i_p] = 1.0, -DIP_PIP_RATIO
        tie_rows *= self.config.dip_tie_m_per_rad
        tie_normal = tie_rows.T @ tie_rows + self._damp
        tie_a = tie_rows[:, 6:]
        lo, hi = self._lower, self._upper
        skew = np.zeros((k, 3, 3))
        it = 0
        while True:
            pin.computeJointJacobians(m, d, q)
            pin.updateFramePlacements(m, d)
            frames = d.oMf.tolist()
            p = np.array([frames[i].translation for i in fids])
            e = obs - p
            if it == max_it:
                return q, e, it
            jac = d.J
            skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -p[:, 2], p[:, 1], -p[:, 0]
            skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = p[:, 2], -p[:, 1], p[:, 0]
            jm = ((jac[:3] - skew @ jac[3:]) * mask).reshape(3 * k, nv)
            a = jm.T @ jm + tie_normal
            g = jm.T @ e.reshape(-1)
            g[6:] -= tie_a.T @ (tie_a @ q[7:])
            dq = np.linalg.solve(a, g)
            ang = q[7:]
            blocked = ((ang <= lo + 1e-9) & (dq[6:] < 0)) | ((ang >= hi - 1e-9) & (dq[6:] > 0))
            if blocked.any():
                b = np.flatnonzero(blocked) + 6
                a[b, :], a[:, b], g[b] = 0.0, 0.0, 0.0
                a[b, b] = 1.0
                dq = np.linalg.solve(a, g)
            q = pin.integrate(m, q, dq)
            np.clip(q[7:], lo, hi, out=q[7:])
            it += 1
            if np.abs(dq).max() < self.config.tolerance:
                max_it = it  # one more pass computes the final errors

    # -- results ---------------------------------------------------------------------------------
    def _pose(self, q: np.ndarray, rms: float, err: np.ndarray, vis: np.ndarray, it: int,
              ok: bool, reason: str, fresh: bool = False) -> IKResult:
        """The outputs for configuration q; fresh: the frame placements in self._d are q's."""
        d = self._d
        if not fresh:
            pin.framesForwardKinematics(self._m, d, q)
        frames = d.oMf.tolist()
        xr = [frames[i] for i in self._xr_ids]
        pos = np.array([f.translation for f in xr])
        quat = matrix_to_quat_xyzw(np.array([f.rotation for f in xr]))
        wrist_p, wrist_q = q[:3].copy(), q[3:7] / np.linalg.norm(q[3:7])
        if self._mirror:
            pos, quat = mirror_points(pos), mirror_quat_xyzw(quat)
            wrist_p, wrist_q = mirror_points(wrist_p), mirror_quat_xyzw(wrist_q)
        return IKResult(q[7:].copy(), wrist_p, wrist_q, pos, quat, rms, err, vis, it, ok, reason)

    def _fail(self, vis: np.ndarray, reason: str) -> IKResult:
        return self._fallback._replace(ok=False, reason=reason, visible=vis, iterations=0,
                                       marker_errors_mm=np.zeros(self._n_markers))
