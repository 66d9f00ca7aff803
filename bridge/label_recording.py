"""``handbridge label``: label recordings offline, frame by frame, as the bridge does live.

::

    handbridge label INPUT [INPUT] --out DIR [--hands 1|2] [--sides S ...] [--settings FILE]
                     [--calibration FILE] [--calibration-left FILE] [--calibration-right FILE]
                     [--models DIR] [--method M] [--no-ik] [--json FILE]

Input (TRC, Motive CSV or C3D; mm, cm or m, read as mm):

- **a capture**: one recording of the capture volume whose columns are not the han19 marker
  set (e.g. Motive's ``Unlabeled 1001``, ..., which are read here): every finite point of a
  frame is one unlabeled point, whatever the file calls it. No truth.
- **labeled hands**: one or two recordings of han19 hands (one per hand, the side in the file
  name, as ``handbridge publish`` replays them). The points of each frame are shuffled and
  their labels hidden from the bridge; they are kept as the truth, and the summary scores the
  labeling against it (``frames_right``: every visible marker of every hand labeled right).

Every frame goes through the bridge's own Pipeline (hands split, labels tracked, the CNN for
new and reappearing markers, the IK check) in file order, at the tracker time frame / rate:
the labels the bridge would publish live at the file's rate on a machine that keeps up. A hand
without a calibration file is calibrated from its first accepted frames as in ``handbridge
serve`` (``auto_calibrate_frames``), and here the frames wait for that estimate, so that the
output does not depend on the machine's speed.

Output in DIR, per hand side S (the sides: ``--hands``/``--sides``, else the labeled input's,
else the settings'):

- ``labeled_S.trc``: the labeled markers in han19 order and names, mm, the input's (tracker,
  right-handed) frame and rate; empty cells where the bridge labeled no point as that marker
  (hidden, or the hand lost). Every handbridge command reads it back, e.g. ``handbridge
  calibrate DIR/labeled_right.trc --out me.json`` for the user's own hand calibration.
- ``poses_S.csv``: one row per frame: ``frame``, ``time_s``, ``state``, ``labeling_method``,
  ``ik_residual_mm``, ``ik_iterations``, the wrist position (m, tracker frame) and orientation
  (xyzw, the palm frame to the tracker frame), and the 21 joint angles (rad, in
  ``bridge.ik.JOINT_NAMES`` order); the pose cells are empty where the hand has no pose (lost,
  or ``--no-ik``).
- ``summary.json`` (and ``--json FILE``): frames, the sides, each side's count of every state,
  the frames with a CNN call, the ms of work per frame, and with truth ``frames_right``.

Bad input: an unreadable or unknown file, two captures, or more than two files is a clear error
(exit 2) before anything is written.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import HandbridgeError
from .ik.joints import JOINT_NAMES
from .markerset import MarkerSet, default_markerset
from .recordings import Recording, load_recording, write_trc
from .settings import BridgeSettings
from .sources.replay import ReplayConfig, ReplaySource
from .sources.source import SourceFrame
from .wire.convert import HandPoseOut, MarkerTruthOut, RawMarkerFrame

SOURCE_ID = "offline"
PROGRESS_INTERVAL_S = 5.0


class CaptureFrames:
    """A capture volume's recording as unlabeled frames: every finite point of a frame, in
    the file's column order, mm; no truth.
    """

    hand_sides: tuple[str, ...] = ()

    def __init__(self, recording: Recording) -> None:
        self.recording = recording
        self.rate_hz = recording.rate_hz

    def __len__(self) -> int:
        return len(self.recording)

    def __iter__(self) -> Iterator[SourceFrame]:
        period_ns = 1e9 / self.rate_hz
        for f, frame in enumerate(self.recording.frames):
            pts = frame[np.isfinite(frame).all(axis=1)]
            yield SourceFrame(pts, f, int(round(f * period_ns)))


def open_input(paths: list[str | Path], sides: tuple[str, ...] | None = None,
               markerset: MarkerSet | None = None) -> ReplaySource | CaptureFrames:
    """The frames of the input: labeled han19 hands (one or two files) as a shuffled replay
    with truth, in place (no hand moved apart), or one capture (any other columns) as
    unlabeled points. sides: the labeled files' sides when there is one per file (else each
    file name's; one file without a side is a right hand).
    """
    ms = markerset or default_markerset()
    if not 1 <= len(paths) <= 2:
        raise HandbridgeError(f"label takes one or two recordings, got {len(paths)}")
    recordings = [load_recording(p, unlabeled=True) for p in paths]
    labeled = [all(n in r.labels for n in ms.names) for r in recordings]
    if all(labeled):
        if not (sides and len(sides) == len(recordings)):
            sides = (recordings[0].side or "right",) if len(recordings) == 1 else None
        return ReplaySource(recordings, ReplayConfig(hand_separation_mm=0.0), ms, sides=sides)
    if len(recordings) > 1:
        names = ", ".join(str(r.path) for r, ok in zip(recordings, labeled, strict=True)
                          if not ok)
        raise HandbridgeError(f"{names}: not a labeled han19 hand; give one capture alone, or "
                              "one or two labeled hands")
    return CaptureFrames(recordings[0])


@dataclass
class _HandRows:
    """One side's output as it grows: labeled markers (mm) and pose rows."""

    markers_mm: list[np.ndarray] = field(default_factory=list)
    poses: list[list[Any]] = field(default_factory=list)
    states: Counter = field(default_factory=Counter)


def pose_columns() -> list[str]:
    """The header of a poses CSV (see the module docstring)."""
    return (["frame", "time_s", "state", "labeling_method", "ik_residual_mm", "ik_iterations",
             "wrist_x_m", "wrist_y_m", "wrist_z_m", "wrist_qx", "wrist_qy", "wrist_qz",
             "wrist_qw"] + [f"{n}_rad" for n in JOINT_NAMES])


def _pose_row(frame: int, time_s: float, hand: HandPoseOut) -> list[Any]:
    """A poses CSV row (``pose_columns``); the pose cells empty where the hand has none."""
    row: list[Any] = [frame, f"{time_s:.6f}", hand.state, hand.labeling_method]
    if hand.wrist_position_m.size == 0:
        return row + [""] * (2 + 7 + len(JOINT_NAMES))
    row += [f"{hand.ik_residual_mm:.3f}", hand.ik_iterations]
    row += [f"{v:.6f}" for v in hand.wrist_position_m.tolist()]
    row += [f"{v:.6f}" for v in hand.wrist_orientation_xyzw.tolist()]
    return row + [f"{v:.6f}" for v in hand.joint_angles_rad.tolist()]


@dataclass
class LabelSummary:
    """What ``label_frames`` did: counts per side, CNN frames, time, and the score with truth."""

    frames: int
    rate_hz: float
    sides: tuple[str, ...]
    states: dict[str, dict[str, int]]
    cnn_frames: int
    ms_per_frame: float
    frames_scored: int
    frames_right: float | None
    files: list[str]


def label_frames(source: ReplaySource | CaptureFrames, settings: BridgeSettings, out: Path,
                 progress: bool = True) -> LabelSummary:
    """Label every frame of source with the bridge's Pipeline and write DIR's files (see the
    module docstring); returns the summary (also written as summary.json).
    """
    from .evaluation.monitor import frame_correct
    from .labeling import Labeler
    from .labeling.model import DEFAULT_MODELS
    from .pipeline import Pipeline, pinocchio_ik_factory

    labeler = Labeler.from_models(Path(settings.models_dir) if settings.models_dir
                                  else DEFAULT_MODELS)
    pipe = Pipeline(settings, labeler.label,
                    pinocchio_ik_factory(settings) if settings.ik else None,
                    side_fn=labeler.sides_of)
    n_markers = len(pipe.markerset)
    rows = {s: _HandRows() for s in settings.sides}
    n = cnn = scored = right = 0
    work_ns = 0
    total = len(source)
    next_report = time.monotonic() + PROGRESS_INTERVAL_S
    for k, frame in enumerate(source):
        raw = RawMarkerFrame(frame.points_mm, SOURCE_ID, frame.frame_number,
                             frame.timestamp_ns, 0)
        t0 = time.perf_counter_ns()
        poses, info = pipe.process(raw, 0)
        later = pipe.confirm()  # the relabels it deferred, as the service runs them
        work_ns += time.perf_counter_ns() - t0
        pipe.wait_for_calibrations()
        n += 1
        cnn += (info.cnn_calls + later.cnn_calls) > 0
        by_side = {h.side: h for h in poses.hands}
        for side, hand_rows in rows.items():
            hand = by_side.get(side) or HandPoseOut.lost(side, n_markers)
            hand_rows.markers_mm.append(hand.marker_positions_m * 1e3)
            hand_rows.poses.append(_pose_row(k, frame.timestamp_ns * 1e-9, hand))
            hand_rows.states[hand.state] += 1
        if frame.truth_labels is not None:
            truth = MarkerTruthOut(SOURCE_ID, frame.frame_number, frame.truth_labels,
                                   frame.truth_hand, source.hand_sides)
            scored += 1
            right += frame_correct(frame.points_mm, truth, poses)
        if progress and time.monotonic() >= next_report:
            next_report += PROGRESS_INTERVAL_S
            print(f"label: {n}/{total} frames ({100 * n / max(total, 1):.0f} %), "
                  f"{work_ns / 1e6 / n:.2f} ms a frame", file=sys.stderr, flush=True)
    files = _write(out, rows, pipe.markerset, source.rate_hz)
    summary = LabelSummary(
        frames=n, rate_hz=float(source.rate_hz), sides=tuple(settings.sides),
        states={s: dict(r.states) for s, r in rows.items()}, cnn_frames=int(cnn),
        ms_per_frame=work_ns / 1e6 / max(n, 1), frames_scored=scored,
        frames_right=right / scored if scored else None, files=files)
    (out / "summary.json").write_text(json.dumps(summary.__dict__, indent=2) + "\n")
    return summary


def _write(out: Path, rows: dict[str, _HandRows], markerset: MarkerSet,
           rate_hz: float) -> list[str]:
    """Each side's labeled TRC and poses CSV in out; their paths."""
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for side, hand_rows in rows.items():
        frames = (np.stack(hand_rows.markers_mm) if hand_rows.markers_mm
                  else np.zeros((0, len(markerset), 3)))
        trc = out / f"labeled_{side}.trc"
        write_trc(trc, frames, markerset.names, rate_hz)
        poses = out / f"poses_{side}.csv"
        with poses.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(pose_columns())
            writer.writerows(hand_rows.poses)
        files += [str(trc), str(poses)]
    return files


# ------------------------------------------------------------------------------- the command
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``handbridge label``."""
    parser.add_argument("paths", nargs="+", metavar="INPUT",
                        help="one capture, or one or two labeled han19 hands (.trc, Motive "
                             ".csv, .c3d)")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder to write into")
    parser.add_argument("--settings", metavar="FILE",
                        help="bridge settings, .json or .toml (see docs/service.md)")
    parser.add_argument("--hands", type=int, choices=[1, 2], help="hands in the capture")
    parser.add_argument("--sides", nargs="+", choices=["left", "right"],
                        help="the hands expected (default: the labeled input's, else right; "
                             "--hands 2: left right)")
    parser.add_argument("--models", metavar="DIR",
                        help="models folder (default: the shipped models)")
    parser.add_argument("--method", choices=["rpa", "pca", "palmp", "multi"],
                        help="CNN method for relabeling (default: the settings', palmp)")
    parser.add_argument("--calibration", metavar="FILE",
                        help="hand calibration JSON (handbridge calibrate), both hands")
    parser.add_argument("--calibration-left", metavar="FILE", help="the left hand's own")
    parser.add_argument("--calibration-right", metavar="FILE", help="the right hand's own")
    parser.add_argument("--no-ik", action="store_true", help="labeled markers only, no poses")
    parser.add_argument("--json", metavar="FILE", help="also write the summary here")


def run(args: argparse.Namespace) -> int:
    """Label the input and write the files (see the module docstring)."""
    from .service import settings_from_args

    source = open_input(args.paths, tuple(args.sides) if args.sides else None)
    if not args.sides and not args.hands and source.hand_sides:
        args.sides = list(source.hand_sides)
    settings = settings_from_args(args)
    out = Path(args.out)
    kind = "labeled hands" if source.hand_sides else "capture"
    print(f"label: {len(source)} frames at {source.rate_hz:g} Hz ({kind}), sides "
          f"{', '.join(settings.sides)}", file=sys.stderr, flush=True)
    summary = label_frames(source, settings, out)
    text = json.dumps(summary.__dict__, indent=2) + "\n"
    if args.json:
        Path(args.json).write_text(text)
    for side, states in summary.states.items():
        counts = ", ".join(f"{k} {v}" for k, v in sorted(states.items()))
        print(f"{side}: {counts}")
    score = ("" if summary.frames_right is None
             else f"; {100 * summary.frames_right:.2f} % of frames fully right")
    print(f"{summary.frames} frames, CNN in {summary.cnn_frames}, "
          f"{summary.ms_per_frame:.2f} ms a frame{score}; wrote {out}/")
    return 0
