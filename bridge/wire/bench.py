"""Micro-benchmark of the wire conversions: ``python -m bridge.wire.bench [--repeat N]``.

Prints the median time per call (µs) of encoding and decoding a 40-point MarkerFrame and a
two-hand HandPoseFrame (19 markers, 21 joint angles, 26 OpenXR joints per hand), plus the cost
of building (validating) one HandPoseOut and the message sizes.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from collections.abc import Callable

import numpy as np

from .convert import (
    HandPoseOut,
    PoseFrame,
    decode_marker_frame,
    decode_pose_frame,
    encode_marker_frame,
    encode_pose_frame,
)


def _time_us(fn: Callable[[], object], repeat: int) -> float:
    """Median over 7 batches of the mean time per call, µs."""
    batch = max(1, repeat // 7)
    times = []
    for _ in range(7):
        t0 = time.perf_counter_ns()
        for _ in range(batch):
            fn()
        times.append((time.perf_counter_ns() - t0) / batch / 1e3)
    return statistics.median(times)


def _hand_fields(rng: np.random.Generator, side: str) -> dict:
    q = rng.normal(size=(27, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return dict(
        side=side, state="tracked", labeling_method="tracking",
        marker_positions_m=rng.uniform(-1, 1, (19, 3)), marker_valid=np.ones(19, bool),
        joint_angles_rad=rng.uniform(-1, 1, 21), wrist_position_m=rng.uniform(-1, 1, 3),
        wrist_orientation_xyzw=q[0], openxr_positions_m=rng.uniform(-1, 1, (26, 3)),
        openxr_orientations_xyzw=q[1:], ik_residual_mm=1.0, ik_iterations=3,
    )  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one line per measurement."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20000, help="calls per measurement")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    points = rng.uniform(-1000, 1000, (40, 3))
    marker_bytes = encode_marker_frame(points, "bench", 1, 2)
    left, right = _hand_fields(rng, "left"), _hand_fields(rng, "right")
    frame = PoseFrame("bench", 1, 2, 3, 4, 5, hands=(HandPoseOut(**left), HandPoseOut(**right)))
    pose_bytes = encode_pose_frame(frame)
    rows = [
        ("encode_marker_frame (40 points)", lambda: encode_marker_frame(points, "bench", 1, 2)),
        ("decode_marker_frame (40 points)", lambda: decode_marker_frame(marker_bytes)),
        ("HandPoseOut(...) build + validate", lambda: HandPoseOut(**left)),
        ("encode_pose_frame (2 hands)", lambda: encode_pose_frame(frame)),
        ("decode_pose_frame (2 hands)", lambda: decode_pose_frame(pose_bytes)),
    ]
    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print(f"# MarkerFrame {len(marker_bytes)} B, HandPoseFrame {len(pose_bytes)} B")
    for name, fn in rows:
        print(f"{name:36s} {_time_us(fn, args.repeat):8.1f} µs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
