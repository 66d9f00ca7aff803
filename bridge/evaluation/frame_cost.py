"""What one frame costs the bridge, in process, without Zenoh or scheduling: the budget view.

::

    python -m bridge.evaluation.frame_cost [--frames N] [--hands 1|2] [--occlusion-bursts]
                                           [--ghosts G]

Replays the shipped demo recording (han2018 User 4) through the bridge's Pipeline with the
shipped models and each hand's shipped IK calibration, the way the service's worker does
(decode, split, track, CNN when needed, IK, pose, encode), and prints per frame: the whole, the
IK part, and the rest, best and median, for frames where every hand was tracked and for frames
with a CNN call, and the share of frames labeled fully right (``monitor.frame_correct``, as
the bench scores them). Times in ms from ``time.perf_counter_ns``. Deterministic but for the
times: the same frames, bursts and labels on every run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ..demo_data import demo_calibrations, demo_recordings
from ..pipeline import Pipeline, pinocchio_ik_factory
from ..settings import BridgeSettings
from ..sources import ReplayConfig, ReplaySource
from ..wire.convert import (
    MarkerTruthOut,
    decode_marker_frame,
    encode_marker_frame,
    encode_pose_frame,
)
from .monitor import frame_correct


def measure(frames: int, hands: int, bursts: bool, ghosts: int = 0) -> dict[str, np.ndarray]:
    """Per-frame times (ns) of the whole frame and its IK part, whether the CNN ran, and
    whether every marker was labeled right.
    """
    from ..labeling import Labeler

    sides = ("left", "right") if hands == 2 else ("right",)
    settings = BridgeSettings(sides=sides, **{
        f"calibration_{s}": str(p) for s, p in demo_calibrations(sides).items()})
    pipe = Pipeline(settings, Labeler.from_models().label, pinocchio_ik_factory(settings))
    source = ReplaySource.from_paths(demo_recordings(sides),
                                     ReplayConfig(loop=True, occlusion_bursts=bursts,
                                                              ghosts=ghosts))
    total, ik_part, cnn, correct = [], [], [], []
    for k, frame in enumerate(source):
        if k >= frames:
            break
        data = encode_marker_frame(frame.points_mm, "cost", frame.frame_number,
                                   frame.timestamp_ns)
        ik_before = pipe.ik_totals()[1]
        t0 = time.perf_counter_ns()
        raw = decode_marker_frame(data)
        pose, info = pipe.process(raw, 0)
        encode_pose_frame(pose)
        total.append(time.perf_counter_ns() - t0)
        ik_part.append(pipe.ik_totals()[1] - ik_before)
        cnn.append(info.cnn_calls > 0)
        truth = MarkerTruthOut("cost", frame.frame_number, frame.truth_labels, frame.truth_hand,
                               source.hand_sides)
        correct.append(frame_correct(frame.points_mm, truth, pose))
    return {"total": np.array(total), "ik": np.array(ik_part), "cnn": np.array(cnn),
            "correct": np.array(correct)}


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=1200)
    p.add_argument("--hands", type=int, choices=[1, 2], default=2)
    p.add_argument("--occlusion-bursts", action="store_true")
    p.add_argument("--ghosts", type=int, default=0, help="ghost points a frame (the publisher's)")
    args = p.parse_args(argv)
    r = measure(args.frames, args.hands, args.occlusion_bursts, args.ghosts)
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
    print(f"frames fully right: {r['correct'].mean():.2%} of {len(r['correct'])}; "
          f"CNN called in {r['cnn'].mean():.2%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
