"""What one frame costs the bridge, in process, without Zenoh or scheduling: the budget view.

::

    python -m bridge.evaluation.frame_cost [--frames N] [--hands 1|2] [--occlusion-bursts]
                                           [--ghosts G] [--ghost-life N] [--rate HZ] [--defer]
                                           [--agreement-hold-s S]
                                           [--data DIR ... --calibration FILE] [--repeats R]
                                           [--models DIR] [--pace-ms MS [--pace-busy]]

Replays the shipped demo recording (han2018 User 4) through the bridge's Pipeline with the
shipped models and each hand's shipped IK calibration, the way the service's worker does
(decode, split, track, CNN when needed, IK, pose, encode), and prints per frame: the whole, the
IK part, and the rest, best and median, for frames where every hand was tracked and for frames
with a CNN call, and the share of frames labeled fully right (``monitor.frame_correct``, as
the bench scores them). Times in ms from ``time.perf_counter_ns``. Deterministic but for the
times: the same frames, bursts and labels on every run. ``--rate HZ`` replays the recordings
interpolated to that rate (``ReplayConfig.resample_hz``, as ``handbridge bench --resample``).
``--defer`` turns ``TrackerConfig.defer_confirmation`` on: a frame's time then ends with its
encoding, and the relabels it deferred (``Pipeline.confirm``, run right after) are printed apart;
by default only the agreement hold defers (``--agreement-hold-s``: its length, 0 turns it off).

``--pace-ms MS`` pauses MS before each frame, outside its time (asleep; ``--pace-busy``: in a
busy loop), as in the service, where frames arrive every 4.2 ms at 240 Hz and the machine
does other work in between. On the development VM a two-hand tracking frame cost 0.84-1.09
ms that way against 0.45-0.47 ms back to back, 0.62-0.72 ms after a busy loop, so the
in-process figures without it are the code's best case (``docs/bench/pace_1221/``, the
README's "The 2.5 ms p99").

``--models DIR`` labels with the networks in DIR (a candidate's, as ``handbridge eval
--models``). ``--repeats R`` replays R times and keeps, frame by frame, the times of the
replay in which that frame was fastest (``fastest``): on a busy or throttled machine the
medians then show what the code costs rather than what the neighbours took.

``--data`` replays other recordings instead, once each: every pair of files in the folders
whose names differ only in "left" / "right" (one hand: the right files) through a fresh
Pipeline, both hands with the ``--calibration`` file (default: none, so each hand starts on
the population's and calibrates itself as the service does, ``bridge.auto_calibration``).
The accuracy check of tracker changes: ``--data ../shared/data/han2018/User4/capture2
--calibration bridge/data/han2018_user4_ik_calibration.json --occlusion-bursts`` (35
two-hand sequences, 12,814 frames; the demo is the first 300 of sequence 8).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..demo_data import demo_calibrations, demo_recordings, demo_sides
from ..errors import TrackerConfigError
from ..pipeline import Pipeline, pinocchio_ik_factory
from ..recordings import find_recordings, side_from_name
from ..settings import BridgeSettings
from ..sources import ReplayConfig, ReplaySource
from ..tracking.tracker import TrackerConfig
from ..wire.convert import (
    MarkerTruthOut,
    decode_marker_frame,
    encode_marker_frame,
    encode_pose_frame,
)
from .monitor import frame_correct

if TYPE_CHECKING:  # bridge.labeling imports ONNX Runtime (about 1 s): only where it labels
    from ..labeling import Labeler


def measure(frames: int, hands: int, bursts: bool, ghosts: int = 0,
            ghost_life: int = 1, rate_hz: float | None = None,
            defer: bool = False, models: Path | None = None,
            pace: Pace | None = None, hold_s: float | None = None) -> dict[str, np.ndarray]:
    """Per-frame times (ns) of the whole frame and its IK part, whether the CNN ran, and
    whether every marker was labeled right: the demo recording (interpolated to rate_hz;
    None: as recorded), looped to `frames` frames, labeled by the networks in models (None:
    the shipped ones), with pace's pause before each frame (None: none) and hold_s the
    tracker's ``agreement_hold_s`` (None: its default).
    """
    sides = demo_sides(hands)
    calibrations = {s: str(p) for s, p in demo_calibrations(sides).items()}
    source = ReplaySource.from_paths(demo_recordings(sides),
                                     ReplayConfig(loop=True, occlusion_bursts=bursts,
                                                  ghosts=ghosts, ghost_life_frames=ghost_life,
                                                  resample_hz=rate_hz))
    return _replay(_pipeline(sides, calibrations, _labeler(models), defer, hold_s), source,
                   frames, pace)


def measure_recordings(groups: list[list[Path]], calibration: str | None, bursts: bool,
                       ghosts: int = 0, ghost_life: int = 1, rate_hz: float | None = None,
                       defer: bool = False, models: Path | None = None,
                       pace: Pace | None = None,
                       hold_s: float | None = None) -> dict[str, np.ndarray]:
    """``measure`` over each group of recordings (one file per hand, sides from the names),
    each replayed once through a fresh Pipeline, the results concatenated.
    """
    if not groups:
        raise ValueError("no recordings to replay")

    labeler = _labeler(models)
    parts = []
    for paths in groups:
        sides = tuple(side_from_name(p.name) or "right" for p in paths)
        calibrations = {s: calibration for s in sides} if calibration else {}
        source = ReplaySource.from_paths(paths, ReplayConfig(occlusion_bursts=bursts,
                                                             ghosts=ghosts,
                                                             ghost_life_frames=ghost_life,
                                                             resample_hz=rate_hz))
        parts.append(_replay(_pipeline(sides, calibrations, labeler, defer, hold_s), source,
                             None, pace))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _labeler(models: Path | None) -> Labeler:
    """The networks in models (None: the shipped ones)."""
    from ..labeling import Labeler

    return Labeler.from_models() if models is None else Labeler.from_models(models)


def hand_groups(folders: list[str | Path], hands: int) -> list[list[Path]]:
    """The recordings in folders grouped as hands of one capture: [left, right] pairs of
    names that differ only in the side (hands=2), or each right hand alone (hands=1).
    """
    by_take: dict[Path, dict[str, Path]] = {}
    for path in find_recordings(list(folders)):
        side = side_from_name(path.name)
        if side is not None:
            take = path.with_name(path.name.lower().replace(side, "*"))
            by_take.setdefault(take, {})[side] = path
    wanted = demo_sides(hands)
    return [[take[s] for s in wanted] for _, take in sorted(by_take.items())
            if all(s in take for s in wanted)]


def _pipeline(sides: tuple[str, ...], calibrations: dict[str, str], labeler: Labeler,
              defer: bool = False, hold_s: float | None = None) -> Pipeline:
    """The service's Pipeline for these hands (calibration files by side; others none; defer:
    ``TrackerConfig.defer_confirmation``; hold_s: its ``agreement_hold_s``, None the default),
    with the labeler's labels and sides, as ``bridge.service.build_service`` makes it.
    """
    hold = {} if hold_s is None else {"agreement_hold_s": hold_s}
    settings = BridgeSettings(sides=sides,
                              tracker=TrackerConfig(defer_confirmation=defer, **hold),
                              **{f"calibration_{s}": p for s, p in calibrations.items()})
    return Pipeline(settings, labeler.label, pinocchio_ik_factory(settings),
                    side_fn=labeler.sides_of)


class Pace(NamedTuple):
    """A pause before each frame, outside its time: ``seconds`` asleep, or spent in a busy
    loop (``busy``), as frames that arrive at a rate leave the machine to others in between.
    """

    seconds: float
    busy: bool = False

    def wait(self) -> None:
        if not self.busy:
            time.sleep(self.seconds)
            return
        end = time.perf_counter() + self.seconds
        while time.perf_counter() < end:
            pass


def _replay(pipe: Pipeline, source: ReplaySource, frames: int | None,
            pace: Pace | None = None) -> dict[str, np.ndarray]:
    """Run the source's frames (the first `frames`; None: all) through pipe, as ``measure``."""
    total, ik_part, cnn, correct, after, confirmed = [], [], [], [], [], []
    for k, frame in enumerate(source):
        if frames is not None and k >= frames:
            break
        if pace is not None:
            pace.wait()
        data = encode_marker_frame(frame.points_mm, "cost", frame.frame_number,
                                   frame.timestamp_ns)
        ik_before = pipe.ik_totals()[1]
        t0 = time.perf_counter_ns()
        raw = decode_marker_frame(data)
        pose, info = pipe.process(raw, 0)
        encode_pose_frame(pose)
        total.append(time.perf_counter_ns() - t0)
        ik_part.append(pipe.ik_totals()[1] - ik_before)
        t1 = time.perf_counter_ns()
        later = pipe.confirm()
        after.append(time.perf_counter_ns() - t1)
        cnn.append(info.cnn_calls > 0)
        confirmed.append(later.cnn_calls > 0)
        truth = MarkerTruthOut("cost", frame.frame_number, frame.truth_labels, frame.truth_hand,
                               source.hand_sides)
        correct.append(frame_correct(frame.points_mm, truth, pose))
    return {"total": np.array(total), "ik": np.array(ik_part), "cnn": np.array(cnn),
            "correct": np.array(correct), "after": np.array(after),
            "confirmed": np.array(confirmed)}


def fastest(runs: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The replays of ``measure`` with each frame's times from the replay where the whole
    frame was fastest: a frame's cost without the machine's noise. The replays are
    deterministic but for the times; ValueError when their labels or CNN calls differ.
    """
    first = runs[0]
    for other in runs[1:]:
        for key in ("cnn", "correct", "confirmed"):
            if not np.array_equal(other[key], first[key]):
                raise ValueError(f"the replays differ in {key!r}: not deterministic")
    pick = np.argmin(np.stack([run["total"] for run in runs]), axis=0)
    frames = np.arange(len(pick))
    out = dict(first)
    for key in ("total", "ik", "after"):
        out[key] = np.stack([run[key] for run in runs])[pick, frames]
    return out


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=1200,
                   help="demo frames to replay (looped; with --data every frame, once)")
    p.add_argument("--hands", type=int, choices=[1, 2], default=2)
    p.add_argument("--occlusion-bursts", action="store_true")
    p.add_argument("--ghosts", type=int, default=0, help="ghost points a frame (the publisher's)")
    p.add_argument("--ghost-life", type=int, default=1, metavar="N",
                   help="each ghost lasts 1-N frames (the publisher's --ghost-life)")
    p.add_argument("--rate", type=float, metavar="HZ",
                   help="interpolate the recordings to this rate (default: as recorded)")
    p.add_argument("--defer", action="store_true",
                   help="defer the relabel of a rejected tracked labeling (defer_confirmation)")
    p.add_argument("--agreement-hold-s", type=float, metavar="S",
                   help="the tracker's agreement_hold_s (default: its default; 0: off)")
    p.add_argument("--data", nargs="+", metavar="DIR",
                   help="replay these folders' left/right recordings instead of the demo's")
    p.add_argument("--calibration", help="with --data: the IK calibration of every hand")
    p.add_argument("--models", type=Path, metavar="DIR",
                   help="the labeling networks' folder (default: the shipped models/)")
    p.add_argument("--pace-ms", type=float, default=0.0, metavar="MS",
                   help="pause MS before each frame, untimed (frames arriving at a rate)")
    p.add_argument("--pace-busy", action="store_true",
                   help="with --pace-ms: wait in a busy loop instead of asleep")
    p.add_argument("--repeats", type=int, default=1, metavar="R",
                   help="replay R times and keep each frame's fastest (a noisy machine)")
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error("--repeats must be at least 1")
    if not (math.isfinite(args.pace_ms) and args.pace_ms >= 0):
        p.error("--pace-ms must be a finite number >= 0")
    if args.pace_busy and not args.pace_ms:
        p.error("--pace-busy goes with --pace-ms")
    pace = Pace(args.pace_ms * 1e-3, args.pace_busy) if args.pace_ms > 0 else None
    if args.agreement_hold_s is not None:
        try:
            TrackerConfig(agreement_hold_s=args.agreement_hold_s)
        except TrackerConfigError as exc:
            p.error(str(exc))
    if args.calibration and not args.data:
        p.error("--calibration goes with --data (the demo uses its own calibrations)")
    if args.data:
        groups = hand_groups(args.data, args.hands)
        if not groups:
            p.error(f"no {'left/right pairs' if args.hands == 2 else 'right hands'} in "
                    f"{args.data}")
        print(f"{len(groups)} recording(s) of {args.hands} hand(s)")
        runs = [measure_recordings(groups, args.calibration, args.occlusion_bursts,
                                   args.ghosts, args.ghost_life, args.rate, args.defer,
                                   args.models, pace, args.agreement_hold_s)
                for _ in range(args.repeats)]
    else:
        runs = [measure(args.frames, args.hands, args.occlusion_bursts, args.ghosts,
                        args.ghost_life, args.rate, args.defer, args.models, pace,
                        args.agreement_hold_s)
                for _ in range(args.repeats)]
    r = fastest(runs)
    if len(runs) > 1:
        print(f"each frame's fastest of {len(runs)} replays")
    skip = 10  # the first frames build caches
    for name, sel in (("tracking", ~r["cnn"]), ("with CNN", r["cnn"])):
        sel = sel.copy()
        sel[:skip] = False
        if not sel.any():
            continue
        t, i = r["total"][sel] * 1e-6, r["ik"][sel] * 1e-6
        print(f"{name:9s} {sel.sum():5d} frames, {args.hands} hand(s): whole best {t.min():.3f} "
              f"median {np.median(t):.3f} ms | IK best {i.min():.3f} median {np.median(i):.3f} "
              f"ms | rest best {(t - i).min():.3f} median {np.median(t - i):.3f} ms")
    if r["confirmed"].any():
        a = r["after"][r["confirmed"]] * 1e-6
        print(f"deferred  {r['confirmed'].sum():5d} frames: the relabel after the frame median "
              f"{np.median(a):.3f} max {a.max():.3f} ms")
    print(f"frames fully right: {r['correct'].mean():.2%} of {len(r['correct'])}; "
          f"CNN called in {r['cnn'].mean():.2%} in the frame, "
          f"{r['confirmed'].mean():.2%} after it")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
