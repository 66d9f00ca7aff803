"""Damped least-squares IK: labeled markers (mm) in, joint angles, wrist and OpenXR poses out.

One iteration: a single ``computeJointJacobians`` + ``updateFramePlacements`` gives every
marker frame's position p_k and the world joint Jacobian J (6, nv); the marker Jacobians are
stacked as J_k = (J_lin - [p_k]x J_ang) restricted to the joints that move marker k, and the
step solves (J^T J + C^T C + lambda^2 I) dq = J^T e - C^T C q, with e the stacked marker errors
(metres) and C the soft DIP-PIP ties (theta_DIP = 2/3 theta_PIP, weight ``dip_tie_m_per_rad``)
for fingers where no visible marker sits on the middle phalanx, plus a soft wall on MCP
abduction beyond its limit times cos(MCP flexion). Joints at a limit whose step points
outwards are frozen for that step; every iterate is clipped into the limits. The solve stops
when the step the limits let through moves no marker by more than ``tolerance_m``
(linearized; counting the clipped part kept a joint pushed at its limit iterating).

The iteration runs in ``bridge.ik._dls_kernel`` (the same algorithm compiled against
Pinocchio's C++ headers, built by ``pip install``) when that extension is there, else in Python
below; ``IKConfig.backend`` chooses, and both give the same poses to rounding.

Warm start: the previous frame's solution. Cold start: the wrist from a rigid fit of the
visible palm markers (the back-of-hand triad, and the MCP and thumb CMC markers at their rest
positions), every finger joint at 0 (the flat hand).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv as _dposv

from ..errors import IKInputError
from .geometry import matrix_to_quat_xyzw, rigid_fit
from .hand_model import HandModel
from .joints import DIP_PIP_RATIO, FINGERS, joint_index

try:
    from . import _dls_kernel
except ImportError:  # built by pip install; absent in a bare source tree or without a compiler
    _dls_kernel = None

log = logging.getLogger(__name__)

BACKENDS = ("auto", "compiled", "python")
"""IKConfig.backend: the compiled iteration when built (auto), always, or never."""
MAX_PLANS = 1024
"""Visibility patterns a solver keeps the index tables of (then it starts over): about 1 KiB
each where the kernel iterates, 5 KiB in Python. The demo's replay with occlusion bursts meets
about 400 a hand in 36,000 frames; before the tie blocks were shared, each took 14 KiB, and a
10-minute soak's bridge grew by 22 MiB as the tables filled."""


def compiled_backend_available() -> bool:
    """Whether ``bridge.ik._dls_kernel`` (the compiled iteration) was built and imports."""
    return _dls_kernel is not None

_MIRROR_MM = np.array([-1e-3, 1e-3, 1e-3])
_LEVI_CIVITA = np.zeros((3, 9))
"""p @ _LEVI_CIVITA, reshaped (3, 3), is the cross-product matrix [p]x."""
_LEVI_CIVITA[2, 1], _LEVI_CIVITA[1, 2], _LEVI_CIVITA[2, 3] = -1.0, 1.0, 1.0
_LEVI_CIVITA[0, 5], _LEVI_CIVITA[1, 6], _LEVI_CIVITA[0, 7] = -1.0, -1.0, 1.0


def stacked_jacobian(joint_jacobian: np.ndarray, points: np.ndarray,
                     mask: np.ndarray) -> np.ndarray:
    """Marker Jacobians stacked (3K, nv) from the world joint Jacobian (6, nv) of
    ``computeJointJacobians`` and the K marker positions (K, 3), metres.

    J_k = J_lin - [p_k]x J_ang (the velocity of a point moving with the joint), times the
    support mask (K, 1, nv): 1 where the velocity moves marker k.
    """
    k, nv = len(points), joint_jacobian.shape[1]
    skew = (points @ _LEVI_CIVITA).reshape(k, 3, 3)
    return ((joint_jacobian[:3] - skew @ joint_jacobian[3:]) * mask).reshape(3 * k, nv)


def _left_product(q: np.ndarray) -> np.ndarray:
    """The 4x4 matrix L with L @ p = q (x) p for quaternions in (x, y, z, w) order."""
    x, y, z, w = q
    return np.array([[w, -z, y, x], [z, w, -x, y], [-y, x, w, z], [-x, -y, -z, w]])


def _spd_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve a x = b for a symmetric positive definite a (LAPACK dposv, little overhead)."""
    _, x, info = _dposv(a, b, lower=0, overwrite_a=0, overwrite_b=0)
    return x if info == 0 else np.linalg.lstsq(a, b, rcond=None)[0]


class _Plan(NamedTuple):
    """Per visibility pattern: what the iterations index with (normal and tie_ata shared by
    every pattern with the same DIP-PIP ties).
    """

    frame_ids: list[int]
    visible: list[int]
    """The visible markers' indices in the marker set."""
    mask: np.ndarray | None
    """The Jacobian's support per visible marker, for the Python iterations (None where the
    kernel iterates)."""
    k: int
    normal: np.ndarray
    tie_ata: np.ndarray
    palm_idx: np.ndarray
    palm_local: np.ndarray
    n_palm: int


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
    dip_tie_rad: np.ndarray
    """(4,) theta_DIP - 2/3 theta_PIP per finger (index..pinky), radians: how far the solve
    had to pull each DIP off its soft tie (the tie's share of the IK residual); 0 for a finger
    whose middle phalanx carries a marker in the marker set (its DIP is observed)."""
    model_markers_mm: np.ndarray | None = None
    """(M, 3) mm, tracker frame: where the solved hand puts every marker of the set, seen or
    not (the tracker's guess for a marker that reappears)."""


@dataclass(frozen=True)
class IKConfig:
    """Solver settings (lengths in metres, angles in radians)."""

    max_iterations_warm: int = 8
    max_iterations_cold: int = 60
    tolerance_m: float = 1e-3
    """Stop when the step moves no model marker by more than this (metres, linearized)."""
    damping_m: float = 1e-3
    """lambda: the marker error (m) that one unit of step costs; larger is slower but safer."""
    dip_tie_m_per_rad: float = 0.006
    """Weight of the DIP-PIP tie: 1 rad off the tie costs like this many metres of error."""
    abduction_flexion_m_per_rad: float = 0.05
    """Weight of the soft MCP abduction limit that closes as the MCP flexes: abduction beyond
    limit * cos(flexion) costs like this many metres of marker error per radian."""
    min_palm_markers: int = 3
    """Palm markers (triad, MCPs, thumb CMC) needed to place the wrist."""
    diverged_mm: float = 60.0
    """An RMS residual above this is a failed solve, not a pose."""
    backend: str = "auto"
    """'auto' (compiled when built), 'compiled' (an error without it) or 'python'."""

    def __post_init__(self) -> None:
        if self.max_iterations_warm < 1 or self.max_iterations_cold < 1:
            raise ValueError(f"iteration limits must be >= 1, got {self}")
        if not (self.tolerance_m > 0 and self.damping_m >= 0 and self.dip_tie_m_per_rad >= 0):
            raise ValueError(f"tolerance > 0, damping and tie weight >= 0 required, got {self}")
        if self.min_palm_markers < 3:
            raise ValueError(f"min_palm_markers must be >= 3, got {self.min_palm_markers}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.backend == "compiled" and _dls_kernel is None:
            raise ValueError("backend 'compiled' asked for, but bridge.ik._dls_kernel was not "
                             "built (pip install the package with a C++17 compiler present)")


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
        self._dip_idx = np.array([joint_index(f"{f}_dip_flexion") for f in FINGERS])
        self._pip_idx = np.array([joint_index(f"{f}_pip_flexion") for f in FINGERS])
        self._always_tied = np.array([len(mid) == 0 for _, _, mid in self._ties], dtype=float)
        self._abd_v = np.array([6 + joint_index(f"{f}_mcp_abduction") for f in FINGERS])
        self._flex_v = np.array([6 + joint_index(f"{f}_mcp_flexion") for f in FINGERS])
        # the four abduction (flexion) angles are every 4th entry of q: basic slices are cheap
        self._abd_q = slice(int(self._abd_v[0]) + 1, int(self._abd_v[-1]) + 2, 4)
        self._flex_q = slice(int(self._flex_v[0]) + 1, int(self._flex_v[-1]) + 2, 4)
        assert (np.arange(self._m.nq)[self._abd_q] == self._abd_v + 1).all()
        assert (np.arange(self._m.nq)[self._flex_q] == self._flex_v + 1).all()
        self._abd_limit = np.minimum(-self._lower[self._abd_v - 6], self._upper[self._abd_v - 6])
        self._q_rest = model.configuration(np.eye(3), np.zeros(3), np.zeros(21))
        self._q: np.ndarray | None = None
        self._plans: dict[bytes, _Plan] = {}
        self._tie_blocks: dict[tuple[tuple[int, int], ...], tuple[np.ndarray, np.ndarray]] = {}
        self._marker_frames = self._frame_ids.tolist()
        self._xr_frames = list(self._xr_ids)
        self._kernel = self._kernel_or_none()
        self._fallback = self._pose(self._q_rest, 0.0, np.zeros(self._n_markers),
                                    np.zeros(self._n_markers, bool), 0, False, "")

    @property
    def backend(self) -> str:
        """'compiled' or 'python': where the iterations run."""
        return "compiled" if self._kernel is not None else "python"

    def _kernel_or_none(self) -> _dls_kernel.DlsKernel | None:
        """The compiled iteration for this model as the backend setting asks: None for
        'python' or when it is not built; in 'auto' also (with a warning) when it refuses
        the model or disagrees with Pinocchio; in 'compiled' that is an error.
        """
        if self.config.backend == "python" or _dls_kernel is None:
            return None
        try:
            return self._compiled_kernel()
        except (RuntimeError, ValueError, TypeError, IndexError) as exc:
            if self.config.backend == "compiled":
                raise
            log.warning("compiled IK kernel not used, the Python loop runs instead: %s", exc)
            return None

    def _compiled_kernel(self) -> _dls_kernel.DlsKernel:
        """The compiled iteration over a copy of this model, checked against Pinocchio."""
        m = self._m
        types, axes = [], np.zeros((m.njoints - 1, 3))
        for i in range(1, m.njoints):
            name = m.joints[i].shortname().removeprefix("JointModel")
            if name == "RevoluteUnaligned":
                axes[i - 1] = m.joints[i].extract().axis
            types.append(name)
        kernel = _dls_kernel.DlsKernel(
            joint_types=types, parents=[int(p) for p in m.parents[1:]], axes=axes,
            placements=[p.homogeneous for p in m.jointPlacements[1:]],
            frame_parents=[int(f.parentJoint) for f in m.frames],
            frame_placements=[f.placement.homogeneous for f in m.frames],
            marker_frames=self._marker_frames, support=self._support,
            lower=self._lower, upper=self._upper, abduction_v=self._abd_v.tolist(),
            flexion_v=self._flex_v.tolist(), abduction_limit=self._abd_limit,
            output_frames=self._xr_frames)
        q = self._q_rest.copy()
        q[7:] = 0.5 * (self._lower + self._upper)  # a bent hand: every joint moves something
        kernel.forward(q)
        pin.framesForwardKinematics(m, self._d, q)
        frames = list(range(m.nframes))
        pos = np.array([self._d.oMf[f].translation for f in frames])
        quat = matrix_to_quat_xyzw(np.array([self._d.oMf[f].rotation for f in frames]))
        same_turn = np.abs((kernel.orientations(frames) * quat).sum(axis=1))  # 1: same rotation
        if not (np.allclose(kernel.positions(frames), pos, rtol=0, atol=1e-12)
                and np.allclose(same_turn, 1.0, rtol=0, atol=1e-9)):
            raise RuntimeError("the compiled IK kernel disagrees with Pinocchio's placements")
        return kernel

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
            x = x * _MIRROR_MM
        else:
            x = x * 1e-3
        plan = self._plan(vis)
        if plan.n_palm < self.config.min_palm_markers:
            return self._fail(vis, f"too_few_markers: {plan.n_palm} palm markers visible, need "
                                   f"{self.config.min_palm_markers} to place the wrist")
        cold = not warm or self._q is None
        if cold or plan.n_palm <= 4:  # few palm markers: check they do not lie on a line
            r0, t0, spread = rigid_fit(plan.palm_local, x[plan.palm_idx])
            if spread < 0.05:
                return self._fail(vis, "too_few_markers: the visible palm markers lie on a line")
        if cold:
            q = self.hand.configuration(r0, t0, np.zeros(21))
            max_it = self.config.max_iterations_cold
        else:
            q = self._q.copy()
            max_it = self.config.max_iterations_warm
        cfg = self.config
        if self._kernel is not None:  # iterations, errors and outputs in one call (the Python
            # path's numbers to about 1e-12; some 25 us less a hand on the EPYC VM)
            q, err, rms, finite, it, *outputs = self._kernel.solve(
                q, x[vis], plan.visible, plan.normal, plan.tie_ata, cfg.tolerance_m,
                cfg.abduction_flexion_m_per_rad, max_it, self._mirror)
        else:
            q, e, it = self._iterate(q, x[vis], plan, max_it)
            err = np.zeros(self._n_markers)
            err[vis] = np.sqrt((e * e).sum(axis=1)) * 1e3
            rms = math.sqrt(float((err * err).sum()) / plan.k)
            finite, outputs = bool(np.isfinite(q).all()), None
        if not (rms <= cfg.diverged_mm and finite):
            if commit:
                self._q = None
            return self._fail(vis, f"diverged: residual {rms:.1f} mm after {it} iterations")
        if outputs is None:
            res = self._pose(q, rms, err, vis, it, True, "", fresh=True)
        else:
            wrist_p, wrist_q, angles, pos, quat, model_mm = outputs
            res = IKResult(angles, wrist_p, wrist_q, pos, quat, rms, err, vis, it, True, "",
                           self._dip_tie(angles), model_mm)
        if commit:
            self._q, self._fallback = q, res
        return res

    def _plan(self, vis: np.ndarray) -> _Plan:
        """Index tables for one visibility pattern (cached: most frames share a pattern)."""
        key = vis.tobytes()
        plan = self._plans.get(key)
        if plan is not None:
            return plan
        ties = tuple((i_d, i_p) for i_d, i_p, mid in self._ties if not vis[mid].any())
        normal, tie_ata = self._tie_block(ties)
        palm_vis = vis[self._palm_idx]
        plan = _Plan(
            frame_ids=self._frame_ids[vis].tolist(), visible=np.flatnonzero(vis).tolist(),
            mask=self._support[vis][:, None, :] if self._kernel is None else None,
            k=int(vis.sum()), normal=normal, tie_ata=tie_ata,
            palm_idx=self._palm_idx[palm_vis], palm_local=self._palm_local[palm_vis],
            n_palm=int(palm_vis.sum()),
        )
        if len(self._plans) >= MAX_PLANS:
            self._plans.clear()
        self._plans[key] = plan
        return plan

    def _tie_block(self, ties: tuple[tuple[int, int], ...]) -> tuple[np.ndarray, np.ndarray]:
        """The normal matrix's J-independent part and its tie block for these DIP-PIP ties
        (velocity indices), made once (at most 2^5 sets: read-only, shared by the plans).
        """
        if (known := self._tie_blocks.get(ties)) is not None:
            return known
        tie_rows = np.zeros((len(ties), 21))
        for r, (i_d, i_p) in enumerate(ties):
            tie_rows[r, i_d - 6], tie_rows[r, i_p - 6] = 1.0, -DIP_PIP_RATIO
        tie_ata = (tie_rows.T @ tie_rows) * self.config.dip_tie_m_per_rad ** 2
        normal = self._damp.copy()
        normal[6:, 6:] += tie_ata
        for a in (normal, tie_ata):
            a.setflags(write=False)
        self._tie_blocks[ties] = normal, tie_ata
        return normal, tie_ata

    def _abduction_flexion_prior(self, q: np.ndarray, a: np.ndarray, g: np.ndarray,
                                 w: float) -> None:
        """Soft wall: MCP abduction beyond its limit times cos(flexion) costs w per radian.

        The abduction range closes as the MCP flexes (the collateral ligaments tighten;
        Kapandji 2007): full range on a straight finger, none at 90 degrees. Inside the
        range the term is zero, so it biases no pose that respects it.
        """
        abd, flex = q[self._abd_q], q[self._flex_q]
        fc = np.clip(flex, 0.0, np.pi / 2)
        over = np.abs(abd) - self._abd_limit * np.cos(fc)
        active = over > 0
        if not active.any():
            return
        ia, jf = self._abd_v, self._flex_v
        bent = (flex > 0) & (flex < np.pi / 2)
        r = w * over * active
        ja = w * np.sign(abd) * active
        jfl = w * self._abd_limit * np.sin(fc) * (active & bent)
        a[ia, ia] += ja * ja
        a[jf, jf] += jfl * jfl
        a[ia, jf] += ja * jfl
        a[jf, ia] += ja * jfl
        g[ia] -= ja * r
        g[jf] -= jfl * r

    def _iterate(self, q: np.ndarray, obs: np.ndarray, plan: _Plan,
                 max_it: int) -> tuple[np.ndarray, np.ndarray, int]:
        """Damped least squares from q, in Python (the kernel's ``iterate`` compiled); returns q,
        the final marker errors (K, 3) m, iterations.
        """
        m, d = self._m, self._d
        fids, mask = plan.frame_ids, plan.mask
        normal, tie_ata = plan.normal, plan.tie_ata
        lo, hi, tol = self._lower, self._upper, self.config.tolerance_m
        w_af = self.config.abduction_flexion_m_per_rad
        it = 0
        while True:
            pin.computeJointJacobians(m, d, q)
            pin.updateFramePlacements(m, d)
            frames = d.oMf.tolist()
            p = np.array([frames[i].translation for i in fids])
            e = obs - p
            if it == max_it:
                return q, e, it
            jm = stacked_jacobian(d.J, p, mask)
            a = jm.T @ jm + normal
            g = jm.T @ e.reshape(-1)
            g[6:] -= tie_ata @ q[7:]
            if w_af:
                self._abduction_flexion_prior(q, a, g, w_af)
            ang = q[7:]
            dq = _spd_solve(a, g)
            at_lo, at_hi = ang <= lo, ang >= hi
            if (at_lo | at_hi).any() and (
                    blocked := (at_lo & (dq[6:] < 0)) | (at_hi & (dq[6:] > 0))).any():
                b = np.flatnonzero(blocked) + 6  # at a limit, stepping outwards: frozen
                a[b, :], a[:, b], g[b] = 0.0, 0.0, 0.0
                a[b, b] = 1.0
                dq = _spd_solve(a, g)
            q_next = pin.integrate(m, q, dq)
            np.clip(q_next[7:], lo, hi, out=q_next[7:])
            dq[6:] = q_next[7:] - ang  # the step the limits let through
            q = q_next
            it += 1
            if np.abs(jm @ dq).max() < tol:  # no marker moves more than tol: converged
                max_it = it  # one more pass computes the final errors

    # -- results ---------------------------------------------------------------------------------
    def _pose(self, q: np.ndarray, rms: float, err: np.ndarray, vis: np.ndarray, it: int,
              ok: bool, reason: str, fresh: bool = False) -> IKResult:
        """The outputs for configuration q; fresh: the placements (kernel or self._d) are q's."""
        wrist_p, wrist_q = q[:3].copy(), q[3:7] / math.sqrt(float(q[3:7] @ q[3:7]))
        if self._kernel is not None:
            if not fresh:
                self._kernel.forward(q)
            pos, quat, model_mm = self._kernel.outputs(self._mirror)
        else:
            pos, quat, model_mm = self._python_placements(q, wrist_q, fresh)
        if self._mirror:  # in place (mirror_points, mirror_quat_xyzw): both are fresh
            wrist_p[0] *= -1.0
            wrist_q[1:3] *= -1.0
        angles = q[7:].copy()
        return IKResult(angles, wrist_p, wrist_q, pos, quat, rms, err, vis, it, ok, reason,
                        self._dip_tie(angles), model_mm)

    def _dip_tie(self, angles: np.ndarray) -> np.ndarray:
        """(4,) rad: theta_DIP - 2/3 theta_PIP of each finger whose DIP is tied (0 elsewhere)."""
        return (angles[self._dip_idx] - DIP_PIP_RATIO * angles[self._pip_idx]) * self._always_tied

    def _python_placements(self, q: np.ndarray, wrist_q: np.ndarray,
                           fresh: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """OpenXR positions (26, 3) m and quaternions (26, 4), marker positions (M, 3) mm,
        mirrored for a left hand (the kernel's ``outputs``, in numpy).
        """
        d = self._d
        if not fresh:
            pin.framesForwardKinematics(self._m, d, q)
        frames = d.oMf.tolist()
        h = np.array([frames[i].homogeneous for i in self._xr_ids])
        # rotations relative to the wrist stay well below 180 degrees (the fast quaternion
        # path); the world quaternion is then wrist (x) relative, one 4x4 product
        rel = np.matmul(d.oMi[1].rotation.T, h[:, :3, :3])
        quat = matrix_to_quat_xyzw(rel) @ _left_product(wrist_q).T
        quat *= np.where(quat[:, 3:] < 0, -1.0, 1.0)
        pos = h[:, :3, 3]
        model_mm = np.array([frames[i].translation for i in self._frame_ids]) * 1e3
        if self._mirror:  # in place (mirror_points, mirror_quat_xyzw): all three are fresh
            pos[:, 0] *= -1.0
            quat[:, 1:3] *= -1.0
            model_mm[:, 0] *= -1.0
        return pos, quat, model_mm

    def _fail(self, vis: np.ndarray, reason: str) -> IKResult:
        return self._fallback._replace(ok=False, reason=reason, visible=vis, iterations=0,
                                       marker_errors_mm=np.zeros(self._n_markers))
