"""The bridge's Pipeline alone over one long replay: its RSS every `every` frames.

The demo's two hands looped with occlusion bursts through one Pipeline (as the service's
worker runs it: labels, tracking, IK, the pose frame encoded), no Zenoh; RSS in MiB from
/proc (Linux), counted from frame 4800 (after the warm-up). Run from a checkout with its .venv:

    .venv/bin/python docs/bench/soak_1222/in_process_rss.py [frames] [every]

(default 264001 frames, a line every 24000: 18 minutes of 240 Hz). The output beside this
file came from b2fb7f3 (after) and from its parent with b2fb7f3's solver.py taken back
(`git show ef447b7:bridge/ik/solver.py`, before).
"""

import gc
import os
import sys
import time

from bridge.demo_data import demo_calibrations, demo_recordings, demo_sides
from bridge.evaluation import frame_cost
from bridge.sources import ReplayConfig, ReplaySource
from bridge.wire.convert import decode_marker_frame, encode_marker_frame, encode_pose_frame

WARM = 4800


def rss_mib() -> float:
    with open(f"/proc/{os.getpid()}/status") as f:
        return next(int(ln.split()[1]) for ln in f if ln.startswith("VmRSS:")) / 1024


def main(frames: int, every: int) -> None:
    sides = demo_sides(2)
    calibrations = {s: str(p) for s, p in demo_calibrations(sides).items()}
    pipe = frame_cost._pipeline(sides, calibrations, frame_cost._labeler(None))
    source = ReplaySource.from_paths(demo_recordings(sides),
                                     ReplayConfig(loop=True, occlusion_bursts=True))
    t0, base = time.time(), None
    for k, frame in enumerate(source):
        if k >= frames:
            break
        raw = decode_marker_frame(encode_marker_frame(frame.points_mm, "s", frame.frame_number,
                                                      frame.timestamp_ns))
        pose, _ = pipe.process(raw, 0)
        encode_pose_frame(pose)
        pipe.confirm()
        if k == WARM:
            gc.collect()
            base = rss_mib()
        elif k > WARM and k % every == 0:
            gc.collect()
            now = rss_mib()
            print(f"{k} frames: RSS {now:.1f} MiB (+{now - base:.2f} since {WARM}), "
                  f"{time.time() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 264001,
         int(sys.argv[2]) if len(sys.argv) > 2 else 24000)
