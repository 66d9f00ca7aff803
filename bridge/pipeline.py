"""The bridge's work on one marker frame, without Zenoh: split -> track -> label -> IK -> pose.

``Pipeline.process(raw, receive_ns)`` takes a decoded MarkerFrame (points in mm, the tracker's
right-handed frame) and returns the PoseFrame to publish (metres, same frame). Each marker
source gets its own hands (a SceneTracker and one IK solver per hand); the labeler is shared.

Per hand and frame the state is: ``tracked`` / ``relabeled`` with the IK pose of this frame;
``too_few_markers`` (labels fine or too few points to label, IK could not solve) and
``implausible`` (every labeling failed the IK check; the markers are those of the labeling with
the smallest IK residual) with the last good pose; ``lost`` with no pose (also for a hand whose
labeling raised a HandbridgeError, counted in ``labeling_errors``). A cloud of 4 or more points
spanning less than ``min_extent_mm`` (points sent in metres but labeled millimetres) gives
every hand ``lost`` and counts as ``unit_suspect``. With ``TrackerConfig.defer_confirmation``
(or within ``agreement_hold_s`` of the CNN outvoting the check) a hand whose tracked labels
the check rejected goes out as tracked and its relabel waits for ``Pipeline.confirm()``,
which the caller runs after publishing (before the next frame).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .demo_data import demo_recordings
from .markerset import MarkerSet, default_markerset
from .settings import BridgeSettings
from .tracking.hands import HandSplitter, SideFn
from .tracking.scene import HandFrame, SceneTracker
from .tracking.tracker import HandTracker, LabelFn
from .wire.convert import HandPoseOut, PoseFrame, RawMarkerFrame

log = logging.getLogger(__name__)

CALIBRATION_WAIT_S = 120.0
"""How long ``Pipeline.wait_for_calibrations`` waits for one hand's estimate (about a second
on the 2-core VM) before it gives up on it."""


class HandIK(Protocol):
    """IK of one hand: the tracker's plausibility check, and the pose of an accepted result."""

    frame_time_s: float
    """Tracker time of the frame being checked, seconds (set by the pipeline every frame)."""

    def check(self, markers_mm: np.ndarray) -> tuple[bool, float, Any]:
        """Solve markers (M, 3) mm (NaN missing); (plausible, residual mm, result)."""
        ...

    def pose(self, result: Any) -> dict[str, Any]:
        """HandPoseOut fields (metres, xyzw) of a solve result, plus "ok" (bool)."""
        ...

    def reset(self) -> None:
        """Forget the warm start (the hand was lost)."""
        ...


IKFactory = Callable[[str], HandIK]
"""side -> a HandIK for a new hand."""


@dataclass
class FrameInfo:
    """What one frame cost and did: CNN calls, hands by state, and the unit check."""

    cnn_calls: int = 0
    relabeled_points: int = 0
    unlabeled_points: int = 0
    """Points of the cloud that no hand labeled (ghosts, reflections, a third hand)."""
    unit_suspect: bool = False
    labeling_errors: int = 0
    deferred: int = 0
    """Hands published before the relabel their rejected tracked labels wait for."""
    overturned: int = 0
    """Of the deferred relabels run (``Pipeline.confirm``), those that did not agree."""


class _SourceHands:
    """The trackers and IK solvers of one marker source."""

    def __init__(self, settings: BridgeSettings, label_fn: LabelFn, markerset: MarkerSet,
                 ik_factory: IKFactory | None, side_fn: SideFn | None = None) -> None:
        self.iks = {s: ik_factory(s) for s in settings.sides} if ik_factory else {}
        trackers = {
            s: HandTracker(label_fn, s, len(markerset), settings.tracker,
                           check=self.iks[s].check if s in self.iks else None,
                           marker_errors=getattr(self.iks.get(s), "marker_errors", None),
                           model_markers=getattr(self.iks.get(s), "model_markers", None),
                           anchors=tuple(markerset.triad_indices),
                           groups=markerset.finger_groups)
            for s in settings.sides
        }
        self.scene = SceneTracker(HandSplitter(settings.split, side_fn), trackers)
        self.last_pose: dict[str, dict[str, Any]] = {}

    def reset(self) -> None:
        self.scene.reset()
        for ik in self.iks.values():
            ik.reset()


_EMPTY_POSE: dict[str, Any] = {
    "joint_angles_rad": np.zeros(0),
    "wrist_position_m": np.zeros(0),
    "wrist_orientation_xyzw": np.zeros(0),
    "openxr_positions_m": np.zeros(0),
    "openxr_orientations_xyzw": np.zeros(0),
    "ik_residual_mm": 0.0,
    "ik_iterations": 0,
}


class Pipeline:
    """Marker frames in, pose frames out, for any number of sources (see the module docstring).

    label_fn: ``Labeler.label`` (or any callable of its signature). ik_factory: builds one
    HandIK per hand; None publishes labeled markers without a pose.
    """

    def __init__(self, settings: BridgeSettings, label_fn: LabelFn,
                 ik_factory: IKFactory | None = None, markerset: MarkerSet | None = None,
                 side_fn: SideFn | None = None) -> None:
        self.settings = settings
        self.label_fn = label_fn
        self.side_fn = side_fn
        self.ik_factory = ik_factory
        self.markerset = markerset or default_markerset()
        self._sources: dict[str, _SourceHands] = {}
        self._spare: _SourceHands | None = None
        self._deferred: dict[str, _SourceHands] = {}  # sources with a relabel to confirm
        self._not_waited: set[Any] = set()  # calibrations wait_for_calibrations gave up on

    def warm_up(self) -> float:
        """Build the first source's hands and run the labeler and IK once; seconds it took.

        The first inference of an ONNX session and the first IK models cost a few hundred ms;
        paid here (at start) they do not make the first frames of the first source late.
        """
        from .recordings import load_recording

        t0 = time.perf_counter()
        spare = _SourceHands(self.settings, self.label_fn, self.markerset, self.ik_factory,
                             self.side_fn)
        for side, path in zip(self.settings.sides, demo_recordings(self.settings.sides)):
            frame = load_recording(path).in_markerset(self.markerset)[0]
            pts = frame[np.isfinite(frame[:, 0])]
            for method in dict.fromkeys((self.settings.method, self.settings.retry_method)):
                self.label_fn(pts, method=method, side=side, known=None)
            if side in spare.iks:
                spare.iks[side].check(frame)
                if getattr(spare.iks[side], "auto", None) is not None:
                    spare.iks[side].auto.discard()  # the demo's hand, not this user's
        spare.reset()
        self._spare = spare
        return time.perf_counter() - t0

    def calibrating(self) -> bool:
        """Whether some hand is still collecting frames for its own calibration (or waiting
        for it): bridge.auto_calibration.
        """
        return any(getattr(ik, "auto", None) is not None and not ik.auto.done
                   for hands in self._sources.values() for ik in hands.iks.values())

    def ik_totals(self) -> tuple[int, int]:
        """(IK solves, ns spent in them) over every hand of every source since start."""
        solves = busy = 0
        for hands in self._sources.values():
            for ik in hands.iks.values():
                solves += getattr(ik, "solves", 0)
                busy += getattr(ik, "busy_ns", 0)
        return solves, busy

    def ik_backends(self) -> set[str]:
        """Where the built hands' IK iterations run ("compiled", "python"): empty before any
        hand is built (no warm-up, no frame yet) or without IK.
        """
        hands = list(self._sources.values()) + ([self._spare] if self._spare else [])
        return {ik.solver.backend for h in hands for ik in h.iks.values()
                if hasattr(getattr(ik, "solver", None), "backend")}

    def reset(self, source_id: str) -> None:
        """Forget one source's tracks (its publisher restarted)."""
        if source_id in self._sources:
            self._sources[source_id].reset()

    def process(self, raw: RawMarkerFrame, receive_ns: int,
                behind: bool = False) -> tuple[PoseFrame, FrameInfo]:
        """The PoseFrame for one decoded MarkerFrame (bridge_publish_ns left 0 for the caller);
        behind: other frames wait behind this one, so its hands shed their CNN retries
        (``TrackerConfig.max_cnn_calls_behind``).
        """
        hands = self._sources.get(raw.source_id)
        if hands is None:
            if self._spare is not None:
                hands, self._spare = self._spare, None
            else:
                hands = _SourceHands(self.settings, self.label_fn, self.markerset,
                                     self.ik_factory, self.side_fn)
            self._sources[raw.source_id] = hands
        # relabels a caller left unconfirmed run first, at their own frame's time
        info = self.confirm() if self._deferred else FrameInfo()
        pts = raw.points_mm
        n_markers = len(self.markerset)
        if len(pts) >= 4 and float(np.ptp(pts, axis=0).max()) < self.settings.min_extent_mm:
            info.unit_suspect = True
            hands.reset()
            out = tuple(HandPoseOut.lost(s, n_markers) for s in self.settings.sides)
        else:
            for ik in hands.iks.values():
                ik.frame_time_s = raw.tracker_timestamp_ns * 1e-9
            for tracker in hands.scene.trackers.values():
                tracker.behind = behind
            errors = hands.scene.errors
            frames = hands.scene.update(pts, raw.tracker_timestamp_ns)
            info.labeling_errors = hands.scene.errors - errors
            out = tuple(self._hand_out(hands, f, info) for f in frames)
            info.deferred = sum(f.result.deferred for f in frames)
            if info.deferred:
                self._deferred[raw.source_id] = hands
            labeled = sum(int(np.count_nonzero(h.marker_valid)) for h in out)
            info.unlabeled_points = len(pts) - labeled
        frame = PoseFrame(
            source_id=raw.source_id,
            frame_number=raw.frame_number,
            tracker_timestamp_ns=raw.tracker_timestamp_ns,
            sent_timestamp_ns=raw.sent_timestamp_ns,
            bridge_receive_ns=receive_ns,
            hands=out,
        )
        return frame, info

    def wait_for_calibrations(self, timeout_s: float = CALIBRATION_WAIT_S) -> None:
        """Block until every hand calibration estimated in the background has come back
        (``bridge.auto_calibration``; the hand takes it over at its next frame): offline
        labeling, where the result must not depend on how fast the estimate was. One that
        has not come back within timeout_s is logged and no longer waited for.
        """
        for hands in self._sources.values():
            for side, ik in hands.iks.items():
                auto = getattr(ik, "auto", None)
                if auto is None or auto in self._not_waited:
                    continue
                if not auto.wait(timeout_s):
                    self._not_waited.add(auto)
                    log.warning("%s hand: its calibration did not come back within %.0f s; "
                                "going on without waiting for it", side, timeout_s)

    def close(self) -> None:
        """Let the background calibrations' child processes go."""
        for hands in self._sources.values():
            for ik in hands.iks.values():
                if (auto := getattr(ik, "auto", None)) is not None:
                    auto.close()

    @property
    def deferring(self) -> bool:
        """Whether relabels wait for ``confirm`` (the last frame deferred some)."""
        return bool(self._deferred)

    def confirm(self) -> FrameInfo:
        """The relabels the last frame deferred (``TrackerConfig.defer_confirmation`` and
        ``agreement_hold_s``), run
        after its poses went out and before the next frame (``process`` runs them first if
        nobody did): their CNN calls, labeling errors and how many did not agree with the
        published labels (``overturned``); the rest of the FrameInfo zero.
        """
        info = FrameInfo()
        pending, self._deferred = self._deferred, {}
        for hands in pending.values():
            for side, result in hands.scene.confirm().items():
                if result is None:  # the labeler raised: the hand is lost, as in a frame
                    info.labeling_errors += 1
                    if side in hands.iks:
                        hands.iks[side].reset()
                    continue
                info.cnn_calls += result.cnn_calls
                info.overturned += result.state != "tracked"
        return info

    def _hand_out(self, hands: _SourceHands, f: HandFrame, info: FrameInfo) -> HandPoseOut:
        res = f.result
        info.cnn_calls += res.cnn_calls
        info.relabeled_points += res.relabeled
        n_markers = len(self.markerset)
        if res.state == "lost":
            if f.side in hands.iks:
                hands.iks[f.side].reset()
            return HandPoseOut.lost(f.side, n_markers)
        valid = np.isfinite(res.markers_mm[:, 0])
        markers_m = res.markers_mm * 1e-3
        state = res.state
        ik = hands.iks.get(f.side)
        if ik is None:
            pose = _EMPTY_POSE
        elif state in ("implausible", "too_few_markers"):
            pose = hands.last_pose.get(f.side, _EMPTY_POSE)
        else:
            pose = ik.pose(res.check)
            if not pose.pop("ok", True):
                state = "too_few_markers"
                pose = hands.last_pose.get(f.side, _EMPTY_POSE)
            elif not res.deferred:  # a solve the check rejected is no "last good pose"
                hands.last_pose[f.side] = pose
        method = "tracking" if res.method == "tracking" else res.method
        return HandPoseOut.owned(
            side=f.side,
            state=state,
            labeling_method=method,
            marker_positions_m=markers_m,
            marker_valid=valid,
            **pose,
        )


class PinocchioIK:
    """HandIK on bridge.ik (Pinocchio): one IKSolver per hand, warm-started frame to frame."""

    def __init__(self, side: str, calibration: Any = None,
                 auto_calibrate_frames: int = 0) -> None:
        """calibration: the hand's (None: the population default, then, with
        auto_calibrate_frames > 0, the hand's own from that many accepted frames:
        bridge.auto_calibration).
        """
        from . import ik
        from .auto_calibration import AutoCalibration

        cal = calibration if calibration is not None else ik.Calibration.default()
        self._ik = ik
        self.side = side
        self.solver = ik.IKSolver(ik.HandModel.build(cal, side=side))
        self.auto = (AutoCalibration(side, auto_calibrate_frames)
                     if calibration is None and auto_calibrate_frames > 0 else None)
        self._warm = False
        self._last: tuple[Any, float] | None = None  # last accepted result, its frame time (s)
        self.frame_time_s = 0.0
        """The tracker time (s) of the frame being checked; the pipeline sets it per frame."""
        self.busy_ns = 0
        """Time spent in check since start, ns (for the status)."""
        self.solves = 0

    def check(self, markers_mm: np.ndarray) -> tuple[bool, float, Any]:
        """Solve; plausible when the solve passes ``bridge.ik.check_labeling``: the residual,
        the temporal tests against the last accepted pose (``frame_time_s`` apart) and, for a
        fingertip that fits badly, the most suspect exchanges of nearby fingertips and of the
        thumb tip with a PIP solved as alternatives.

        Too few markers to solve says nothing against the labels: plausible, and the pose
        keeps the last good one (state ``too_few_markers``). A rejected labeling does not
        become the next warm start: the previous one is restored.
        """
        t0 = time.perf_counter_ns()
        try:
            return self._check(markers_mm)
        finally:
            self.busy_ns += time.perf_counter_ns() - t0
            self.solves += 1

    def _check(self, markers_mm: np.ndarray) -> tuple[bool, float, Any]:
        if self.auto is not None and (cal := self.auto.ready()) is not None:
            self.solver = self._ik.IKSolver(self._ik.HandModel.build(cal, side=self.side))
            self._warm, self._last = False, None  # residuals of another model: no reference
        prev = self.solver.q if self._warm else None
        res = self.solver.solve(markers_mm, warm=True)
        if not res.ok and str(res.reason).startswith("too_few_markers"):
            return True, 0.0, res
        last = self._last
        ok = bool(self._ik.check_labeling(
            self.solver, markers_mm, res, previous=None if last is None else last[0],
            dt_s=None if last is None else self.frame_time_s - last[1], start_q=prev).ok)
        if ok:
            self._warm = True
            self._last = (res, self.frame_time_s)
            if self.auto is not None and not self.auto.done:
                self.auto.add(markers_mm)
        elif prev is not None:
            self.solver.seed(prev)
        else:
            self.solver.reset()
        cost = float(res.residual_mm) if res.ok else float("inf")
        return ok, cost, res

    @staticmethod
    def marker_errors(result: Any) -> np.ndarray:
        """(M,) mm: each marker's distance to the model after a solve (0 where not seen)."""
        return np.asarray(result.marker_errors_mm)

    @staticmethod
    def model_markers(result: Any) -> np.ndarray | None:
        """(M, 3) mm: where a successful solve puts every marker (None after a failed one)."""
        return result.model_markers_mm if result.ok else None

    def pose(self, result: Any) -> dict[str, Any]:
        """The HandPoseOut fields of an IKResult."""
        return {
            "ok": bool(result.ok),
            "joint_angles_rad": result.joint_angles_rad,
            "wrist_position_m": result.wrist_position_m,
            "wrist_orientation_xyzw": result.wrist_orientation_xyzw,
            "openxr_positions_m": result.openxr_positions_m,
            "openxr_orientations_xyzw": result.openxr_orientations_xyzw,
            "ik_residual_mm": float(result.residual_mm),
            "ik_iterations": int(result.iterations),
        }

    def reset(self) -> None:
        """Forget the warm start and the last accepted pose."""
        self.solver.reset()
        self._warm = False
        self._last = None


def pinocchio_ik_factory(settings: BridgeSettings) -> IKFactory:
    """The IK of the service: bridge.ik with each hand's calibration from the settings
    (``BridgeSettings.calibration_of``; where none is given, the default until the hand's own
    is estimated from its first ``auto_calibrate_frames`` accepted frames), loaded once.
    """
    from . import ik

    cals = {}
    for side in settings.sides:
        path = settings.calibration_of(side)
        cals[side] = ik.Calibration.load(path, default_markerset()) if path else None
    return lambda side: PinocchioIK(side, cals.get(side), settings.auto_calibrate_frames)
