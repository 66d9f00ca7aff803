"""``handbridge label``: label recordings offline, frame by frame, as the bridge does live.

::

    handbridge label INPUT [INPUT] | FOLDER ... --out DIR [--hands 1|2] [--sides S ...]
                     [--settings FILE] [--calibration FILE] [--calibration-left FILE]
                     [--calibration-right FILE] [--two-pass] [--models DIR] [--method M]
                     [--no-ik] [--json FILE]

Input (TRC, Motive CSV or C3D; mm, cm or m, read as mm):

- **a capture**: one recording of the capture volume whose columns are not the han19 marker
  set (e.g. Motive's ``Unlabeled 1001``, ..., which are read here): every finite point of a
  frame is one unlabeled point, whatever the file calls it. No truth.
- **labeled hands**: one or two recordings of han19 hands (one per hand, the side in the file
  name, else the one hand expected, else right; as ``handbridge publish`` replays them). The
  points of each frame are shuffled and their labels hidden from the bridge; they are kept as
  the truth, and the summary scores the labeling against it (``frames_right``: every visible
  marker of every hand labeled right). Two files of different lengths are labeled as long as
  the shorter (logged).

Every frame goes through the wire (float32, the ``max_points`` limit: a frame the live bridge
would drop as malformed is counted as ``skipped`` and written as a frame without labels) and
the bridge's own Pipeline (hands split, labels tracked, the CNN for new and reappearing
markers, the IK check) in file order, at the tracker time frame / rate: the labels the bridge
would publish live at the file's rate on a machine that keeps up. A hand without a calibration
file is calibrated from its first accepted frames as in ``handbridge serve``
(``auto_calibrate_frames``), and here the frames wait for that estimate (at most
``pipeline.CALIBRATION_WAIT_S``), so that the output does not depend on the machine's speed.

Folders: every take in them, each into ``DIR/<take>`` (its path under the folder, the side
taken out of two files whose names differ only in ``left``/``right``, which make one two-hand
take; any other file is a take of its own), and ``DIR/summary.json`` with the totals and one
summary per take (``label_takes``).

``--two-pass`` labels the input twice: first into ``DIR/first_pass``, then, each hand without
a calibration file calibrated from the labels the first pass accepted (saved as
``DIR/calibration_S.json``), into DIR (``label_two_pass``).

Output in DIR, written frame by frame, per expected hand side S (``--hands``/``--sides``, else
the labeled input's sides, else the settings'):

- ``labeled_S.trc``: the labeled markers in han19 order and names, mm, the input's (tracker,
  right-handed) frame and rate, frames numbered from 0; empty cells where the bridge labeled
  no point as that marker (hidden, the hand lost, or a labeling the IK check rejected: state
  ``implausible``). Every handbridge command reads it back, e.g. ``handbridge calibrate
  DIR/labeled_right.trc --out me.json`` for the user's own hand calibration.
- ``poses_S.csv``: one row per frame: ``frame``, ``time_s``, ``state`` (the wire's, or
  ``skipped``), ``labeling_method``, ``ik_residual_mm``, ``ik_iterations``, the wrist position
  (m, tracker frame) and orientation (xyzw, the palm frame to the tracker frame), and the 21
  joint angles (rad, in ``bridge.ik.JOINT_NAMES`` order). As on the wire, an ``implausible``
  or ``too_few_markers`` row holds the last good pose; the pose cells are empty where the hand
  has none (lost, skipped, or ``--no-ik``).
- ``summary.json`` (and ``--json FILE``): frames, the sides, each side's count of every state,
  the frames skipped, the frames with a CNN call, the ms of work per frame (after a warm-up),
  and with truth ``frames_right``.

Bad input: an unreadable or unknown file, a capture beside another file, more than two files,
or labeled hands the settings do not expect (``--hands 1`` for a left and a right file) is a
clear error (exit 2) before anything is written.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import logging
import sys
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import HandbridgeError
from .ik.joints import JOINT_NAMES
from .markerset import MarkerSet, default_markerset
from .recordings import Recording, find_recordings, load_recording, side_from_name
from .recordings.trc import trc_header, trc_row
from .settings import BridgeSettings
from .sources.replay import ReplayConfig, ReplaySource
from .sources.source import SourceFrame
from .wire.convert import (
    HandPoseOut,
    MalformedFrame,
    MarkerTruthOut,
    decode_marker_frame,
    encode_marker_frame,
)

log = logging.getLogger(__name__)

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


def open_input(paths: list[str | Path], side: str | None = None,
               markerset: MarkerSet | None = None) -> ReplaySource | CaptureFrames:
    """The frames of the input: labeled han19 hands (one or two files) as a shuffled replay
    with truth, in place (no hand moved apart), or one capture (any other columns) as
    unlabeled points. side: the side of one labeled file whose name says none (default right).
    """
    ms = markerset or default_markerset()
    if not 1 <= len(paths) <= 2:
        raise HandbridgeError(f"label takes one or two recordings, got {len(paths)}")
    recordings = [load_recording(p, unlabeled=True) for p in paths]
    lacking = [[n for n in ms.names if n not in r.labels] for r in recordings]
    if not any(lacking):
        sides = (recordings[0].side or side or "right",) if len(recordings) == 1 else None
        if len({len(r) for r in recordings}) > 1:
            log.warning("the recordings have %s frames: labeled as long as the shorter",
                        " and ".join(str(len(r)) for r in recordings))
        return ReplaySource(recordings, ReplayConfig(hand_separation_mm=0.0), ms, sides=sides)
    if len(recordings) > 1:
        names = ", ".join(str(r.path) for r, miss in zip(recordings, lacking, strict=True)
                          if miss)
        raise HandbridgeError(f"{names}: not a labeled han19 hand; give one capture alone, or "
                              "one or two labeled hands")
    if len(lacking[0]) < len(ms.names):
        log.info("%s lacks the markers %s: labeled as a capture, not scored",
                 recordings[0].path, ", ".join(lacking[0]))
    return CaptureFrames(recordings[0])


class _HandWriter:
    """One side's two files, written frame by frame: labeled markers (TRC) and poses (CSV)."""

    def __init__(self, out: Path, side: str, markerset: MarkerSet, rate_hz: float,
                 n_frames: int) -> None:
        self.rate_hz, self.states = rate_hz, Counter()
        self.trc_path, self.csv_path = out / f"labeled_{side}.trc", out / f"poses_{side}.csv"
        self._trc = self.trc_path.open("w")
        self._trc.write(trc_header(self.trc_path.name, markerset.names, rate_hz, n_frames))
        self._csv_file = self.csv_path.open("w", newline="")
        self._csv = csv.writer(self._csv_file)
        self._csv.writerow(pose_columns())

    def add(self, frame: int, hand: HandPoseOut | None, n_markers: int) -> None:
        """One frame's hand (None: the frame was skipped)."""
        state = "skipped" if hand is None else hand.state
        self.states[state] += 1
        labeled = hand is not None and state != "implausible"
        markers = hand.marker_positions_m * 1e3 if labeled else np.full((n_markers, 3), np.nan)
        self._trc.write(trc_row(frame, markers, self.rate_hz))
        self._csv.writerow(_pose_row(frame, frame / self.rate_hz, state, hand))

    def close(self) -> None:
        self._trc.close()
        self._csv_file.close()


def pose_columns() -> list[str]:
    """The header of a poses CSV (see the module docstring)."""
    return (["frame", "time_s", "state", "labeling_method", "ik_residual_mm", "ik_iterations",
             "wrist_x_m", "wrist_y_m", "wrist_z_m", "wrist_qx", "wrist_qy", "wrist_qz",
             "wrist_qw"] + [f"{n}_rad" for n in JOINT_NAMES])


def _pose_row(frame: int, time_s: float, state: str, hand: HandPoseOut | None) -> list[Any]:
    """A poses CSV row (``pose_columns``); the pose cells empty where the hand has none."""
    method = "" if hand is None else hand.labeling_method
    row: list[Any] = [frame, f"{time_s:.6f}", state, method]
    if hand is None or hand.wrist_position_m.size == 0:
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
    skipped: int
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

    unexpected = set(source.hand_sides) - set(settings.sides)
    if unexpected:
        raise HandbridgeError(f"the input holds a {' and a '.join(sorted(unexpected))} hand, "
                              f"the bridge expects {' and '.join(settings.sides)}: pass --hands "
                              "or --sides for every hand in the input")
    labeler = Labeler.from_models(Path(settings.models_dir) if settings.models_dir
                                  else DEFAULT_MODELS)
    pipe = Pipeline(settings, labeler.label,
                    pinocchio_ik_factory(settings) if settings.ik else None,
                    side_fn=labeler.sides_of)
    pipe.warm_up()  # the first inference and IK models, outside the timing
    n_markers, total = len(pipe.markerset), len(source)
    out.mkdir(parents=True, exist_ok=True)
    writers = {s: _HandWriter(out, s, pipe.markerset, source.rate_hz, total)
               for s in settings.sides}
    n = skipped = cnn = scored = right = work_ns = 0
    next_report = time.monotonic() + PROGRESS_INTERVAL_S
    try:
        for frame in source:
            data = encode_marker_frame(frame.points_mm, SOURCE_ID, frame.frame_number,
                                       frame.timestamp_ns)
            t0 = time.perf_counter_ns()
            try:  # the wire, as live: float32 and the bridge's max_points
                raw = decode_marker_frame(data, max_points=settings.max_points)
            except MalformedFrame as exc:
                log.warning("frame %d skipped, as the bridge would: %s", n, exc)
                skipped += 1
                for w in writers.values():
                    w.add(n, None, n_markers)
                n += 1
                continue
            poses, info = pipe.process(raw, 0)
            later = pipe.confirm()  # the relabels it deferred, as the service runs them
            work_ns += time.perf_counter_ns() - t0
            pipe.wait_for_calibrations()
            cnn += (info.cnn_calls + later.cnn_calls) > 0
            by_side = {h.side: h for h in poses.hands}
            for side, w in writers.items():
                w.add(n, by_side.get(side) or HandPoseOut.lost(side, n_markers), n_markers)
            if frame.truth_labels is not None:
                truth = MarkerTruthOut(SOURCE_ID, frame.frame_number, frame.truth_labels,
                                       frame.truth_hand, source.hand_sides)
                scored += 1
                right += frame_correct(raw.points_mm, truth, poses)
            n += 1
            if progress and time.monotonic() >= next_report:
                next_report += PROGRESS_INTERVAL_S
                print(f"label: {n}/{total} frames ({100 * n / max(total, 1):.0f} %), "
                      f"{work_ns / 1e6 / n:.2f} ms a frame", file=sys.stderr, flush=True)
    finally:
        for w in writers.values():
            w.close()
        pipe.close()
    summary = LabelSummary(
        frames=n, rate_hz=float(source.rate_hz), sides=tuple(settings.sides),
        states={s: dict(w.states) for s, w in writers.items()}, skipped=skipped,
        cnn_frames=int(cnn), ms_per_frame=work_ns / 1e6 / max(n - skipped, 1),
        frames_scored=scored, frames_right=right / scored if scored else None,
        files=[str(p) for w in writers.values() for p in (w.trc_path, w.csv_path)])
    (out / "summary.json").write_text(json.dumps(summary.__dict__, indent=2) + "\n")
    return summary


def label_two_pass(source: ReplaySource | CaptureFrames, settings: BridgeSettings, out: Path,
                   progress: bool = True) -> LabelSummary:
    """Label source twice: a first pass as ``label_frames`` (into ``out/first_pass``), then,
    for each hand without a calibration file, its calibration estimated from the labels the
    first pass accepted (``handbridge calibrate`` on its TRC; saved as
    ``out/calibration_<side>.json``), and a second pass with it into out; its summary.
    """
    from .ik.calibration import calibrate_recordings

    label_frames(source, settings, out / "first_pass", progress)
    files = {}
    for side in settings.sides:
        if settings.calibration_of(side):
            continue
        trc = out / "first_pass" / f"labeled_{side}.trc"
        try:
            cal, what = calibrate_recordings([str(trc)])
        except HandbridgeError as exc:  # too few frames with the triad, ...
            log.warning("%s hand: no calibration from the first pass (%s); the second pass "
                        "labels it as the first did", side, exc)
            continue
        files[f"calibration_{side}"] = str(out / f"calibration_{side}.json")
        cal.save(files[f"calibration_{side}"])
        log.info("%s hand: calibrated from the first pass (%s, IK residual %.2f mm)", side,
                 what, cal.info.get("residual_after_mm", float("nan")))
    return label_frames(source, dataclasses.replace(settings, **files), out, progress)


def takes_in(folders: list[str | Path]) -> list[tuple[str, list[Path]]]:
    """The takes of the recordings under folders, sorted: (name, [left, right]) for two files
    whose names differ only in the side, (name, [file]) for any other; a take's name is its
    path under its folder without the suffix (and without the side word of a pair).
    """
    pairs: dict[tuple[Path, str], dict[str, Path]] = {}
    for folder in map(Path, folders):
        for path in find_recordings([folder]):
            rel = path.relative_to(folder)
            side = side_from_name(path.name)
            key = str(rel).lower().replace(side, "\0") if side else str(rel)
            pairs.setdefault((folder, key), {})[side or ""] = path
    takes = []
    for (folder, _), found in sorted(pairs.items()):
        if set(found) == {"left", "right"}:
            name = str(found["left"].relative_to(folder).with_suffix(""))
            low = name.lower()
            at = low.rfind("left")
            name = (name[:at] + name[at + 4:]).strip("_-. ") or "take"
            takes.append((name, [found["left"], found["right"]]))
        else:
            takes += [(str(p.relative_to(folder).with_suffix("")), [p]) for p in found.values()]
    return takes


def label_takes(takes: list[tuple[str, list[Path]]], settings_for, out: Path,
                two_pass: bool = False) -> dict[str, Any]:
    """Label each take (``takes_in``) into ``out/<name>`` with ``settings_for(source)`` (the
    settings for that take's frames); the totals, with one summary per take, also written as
    ``out/summary.json``.
    """
    runs = {}
    for k, (name, paths) in enumerate(takes):
        source = open_input(paths)
        print(f"label: take {k + 1}/{len(takes)} {name}: {len(source)} frames",
              file=sys.stderr, flush=True)
        run = label_two_pass if two_pass else label_frames
        runs[name] = run(source, settings_for(source), out / name, progress=False).__dict__
    scored = sum(r["frames_scored"] for r in runs.values())
    right = sum(round(r["frames_right"] * r["frames_scored"]) for r in runs.values()
                if r["frames_right"] is not None)
    totals = {"takes": len(runs), "frames": sum(r["frames"] for r in runs.values()),
              "skipped": sum(r["skipped"] for r in runs.values()),
              "cnn_frames": sum(r["cnn_frames"] for r in runs.values()),
              "frames_scored": scored, "frames_right": right / scored if scored else None,
              "runs": runs}
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(totals, indent=2) + "\n")
    return totals


# ------------------------------------------------------------------------------- the command
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``handbridge label``."""
    from .service import add_settings_arguments

    parser.add_argument("paths", nargs="+", metavar="INPUT",
                        help="one capture, or one or two labeled han19 hands (.trc, Motive "
                             ".csv, .c3d), or folders of takes")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder to write into")
    add_settings_arguments(parser, hands_help="hands in the capture",
                           sides_default="the labeled input's, else right; --hands 2: left "
                                         "right")
    parser.add_argument("--two-pass", action="store_true",
                        help="label twice: each hand without a calibration file calibrated "
                             "from the first pass's labels for the second")
    parser.add_argument("--json", metavar="FILE", help="also write the summary here")


def run(args: argparse.Namespace) -> int:
    """Label the input and write the files (see the module docstring)."""
    from .service import settings_from_args

    def settings_for(source: ReplaySource | CaptureFrames) -> BridgeSettings:
        given = argparse.Namespace(**vars(args))  # a take's sides, unless the flags say
        if not args.sides and not args.hands and source.hand_sides:
            given.sides = list(source.hand_sides)
        return settings_from_args(given)

    out = Path(args.out)
    if any(Path(p).is_dir() for p in args.paths):
        if not all(Path(p).is_dir() for p in args.paths):
            raise HandbridgeError("give folders of takes, or one or two recordings, not both")
        takes = takes_in(args.paths)
        if not takes:
            raise HandbridgeError(f"no recordings (.trc, .csv, .c3d) under {args.paths}")
        totals = label_takes(takes, settings_for, out, args.two_pass)
        if args.json:
            Path(args.json).write_text(json.dumps(totals, indent=2) + "\n")
        score = ("" if totals["frames_right"] is None
                 else f"; {100 * totals['frames_right']:.2f} % of scored frames fully right")
        print(f"{totals['takes']} takes, {totals['frames']} frames, CNN in "
              f"{totals['cnn_frames']}{score}; wrote {out}/")
        return 0
    one = args.sides[0] if args.sides and len(args.sides) == 1 else None
    source = open_input(args.paths, side=one or ("right" if args.hands == 1 else None))
    settings = settings_for(source)
    kind = "labeled hands" if source.hand_sides else "capture"
    print(f"label: {len(source)} frames at {source.rate_hz:g} Hz ({kind}), sides "
          f"{', '.join(settings.sides)}", file=sys.stderr, flush=True)
    summary = (label_two_pass if args.two_pass else label_frames)(source, settings, out)
    text = json.dumps(summary.__dict__, indent=2) + "\n"
    if args.json:
        Path(args.json).write_text(text)
    for side, states in summary.states.items():
        counts = ", ".join(f"{k} {v}" for k, v in sorted(states.items()))
        print(f"{side}: {counts}")
    score = ("" if summary.frames_right is None
             else f"; {100 * summary.frames_right:.2f} % of frames fully right")
    skipped = f", {summary.skipped} skipped" if summary.skipped else ""
    print(f"{summary.frames} frames{skipped}, CNN in {summary.cnn_frames}, "
          f"{summary.ms_per_frame:.2f} ms a frame{score}; wrote {out}/")
    return 0
