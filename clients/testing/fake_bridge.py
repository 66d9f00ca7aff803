"""A stand-in bridge for the client tests (liveliness token, status queryable, pose stream).

It holds a liveliness token, answers the status queryable and streams synthetic HandPoseFrames
at a fixed rate on ``handtrack/v1/poses/<source_id>``.

Not product code: it exercises the clients' wire handling without the labeling models. The
poses are deterministic functions of the frame number (``synthetic_frame``), so every client
can be checked against the values Python decodes. Bad-input modes: ``--schema-version 2``
(frames and status of a newer schema), ``--alive-version v2`` (a token of another version).

    python clients/testing/fake_bridge.py --listen tcp/127.0.0.1:7447 --rate 240 --frames 2400 \
        [--start-file PATH]   # publish only once PATH exists (clients subscribed first)

Prints ``published N`` when done, then keeps serving until ``--linger-s`` passed or SIGTERM.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time

import numpy as np
import zenoh

from bridge import keys
from bridge.wire.convert import (
    HandPoseOut,
    PoseFrame,
    Status,
    encode_pose_frame,
    encode_status,
)
from bridge.wire.handtrack.v1 import pose_pb2, status_pb2
from bridge.zenoh_config import loopback_config

N_MARKERS = 19
N_ANGLES = 21


def _unit_quats(n: int, phase: float) -> np.ndarray:
    """(n, 4) unit quaternions (x, y, z, w) about tilted axes, angle varying with phase."""
    k = np.arange(n)
    axes = np.stack([np.cos(k), np.sin(k), np.full(n, 0.5)], axis=1)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    half = 0.5 * (0.3 + 0.2 * np.sin(phase + k))
    return np.concatenate([axes * np.sin(half)[:, None], np.cos(half)[:, None]], axis=1)


def synthetic_hand(n: int, side: str) -> HandPoseOut:
    """A deterministic hand for frame n: metres, right-handed, unit quaternions."""
    s = 1.0 if side == "right" else -1.0
    t = n / 240.0
    angles = 0.6 * np.sin(t * 2.0 + np.arange(N_ANGLES) * 0.37) * s
    base = np.array([0.2 * s, 1.1, -0.3]) + 0.01 * math.sin(t)
    markers = base + 0.01 * np.stack(
        [
            np.arange(N_MARKERS) * 0.7,
            np.cos(np.arange(N_MARKERS) + t),
            np.sin(np.arange(N_MARKERS)),
        ],
        axis=1,
    )
    valid = (np.arange(N_MARKERS) + n) % 7 != 0
    joints = base + 0.02 * np.stack(
        [np.arange(26) % 5, np.arange(26) // 5, np.cos(np.arange(26) + t)], 1
    )
    return HandPoseOut(
        side=side,
        state="tracked",
        labeling_method="tracking",
        marker_positions_m=markers,
        marker_valid=valid,
        joint_angles_rad=angles,
        wrist_position_m=joints[1],
        wrist_orientation_xyzw=_unit_quats(1, t)[0],
        openxr_positions_m=joints,
        openxr_orientations_xyzw=_unit_quats(26, t),
        ik_residual_mm=1.0 + 0.5 * math.sin(t),
        ik_iterations=3 + n % 4,
    )


def synthetic_frame(n: int, source_id: str) -> PoseFrame:
    """Frame n of the synthetic stream: a right and a left hand."""
    now = time.time_ns()
    return PoseFrame(
        source_id=source_id,
        frame_number=n,
        tracker_timestamp_ns=n * 4_166_667,
        sent_timestamp_ns=now,
        bridge_receive_ns=now,
        bridge_publish_ns=now,
        hands=(synthetic_hand(n, "right"), synthetic_hand(n, "left")),
    )


def _reversion(data: bytes, cls: type, version: int) -> bytes:
    msg = cls.FromString(data)
    msg.schema_version = version
    return msg.SerializeToString()


def main(argv: list[str] | None = None) -> int:
    """Serve the fake bridge (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--listen", required=True, help="endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--bridge-id", default="fake")
    p.add_argument("--source-id", default="synth")
    p.add_argument("--rate", type=float, default=240.0, help="frames per second")
    p.add_argument("--frames", type=int, default=2400, help="frames to publish (0: none)")
    p.add_argument("--first-frame", type=int, default=1)
    p.add_argument("--schema-version", type=int, default=1)
    p.add_argument("--alive-version", default="v1", help="version chunk of the liveliness key")
    p.add_argument("--start-file", help="publish only once this file exists")
    p.add_argument(
        "--linger-s", type=float, default=3600.0, help="serve this long after publishing"
    )
    args = p.parse_args(argv)

    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    status = Status(
        bridge_id=args.bridge_id,
        software_version="fake-0",
        marker_set="han19",
        marker_names=tuple(f"M{i:02d}" for i in range(N_MARKERS)),
        joint_names=tuple(f"joint_{i:02d}" for i in range(N_ANGLES)),
        labeling_method="palmp",
        sides=("right", "left"),
        source_ids=(args.source_id,),
        started_unix_ns=time.time_ns(),
    )
    published = 0

    def on_query(query: zenoh.Query) -> None:
        data = _status_with_count(encode_status(status), published)
        if args.schema_version != 1:
            data = _reversion(data, status_pb2.BridgeStatus, args.schema_version)
        query.reply(keys.status_key(args.bridge_id), data)

    with zenoh.open(loopback_config(listen=[args.listen])) as session:
        alive = f"handtrack/{args.alive_version}/alive/bridge/{args.bridge_id}"
        token = session.liveliness().declare_token(alive)
        queryable = session.declare_queryable(keys.status_key(args.bridge_id), on_query)
        publisher = session.declare_publisher(
            keys.poses_key(args.source_id), congestion_control=zenoh.CongestionControl.BLOCK
        )
        print(f"serving {args.listen}", flush=True)
        while args.start_file and not os.path.exists(args.start_file):
            time.sleep(0.01)
        deadline = time.monotonic() + 5.0  # a subscriber's declaration may trail its connection
        while args.frames and not publisher.matching_status.matching:
            if time.monotonic() > deadline:
                break
            time.sleep(0.01)
        period = 1.0 / args.rate
        t0 = time.perf_counter()
        for i in range(args.frames):
            n = args.first_frame + i
            data = encode_pose_frame(synthetic_frame(n, args.source_id))
            if args.schema_version != 1:
                data = _reversion(data, pose_pb2.HandPoseFrame, args.schema_version)
            publisher.put(data)
            published += 1
            delay = t0 + (i + 1) * period - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        print(f"published {published}", flush=True)
        time.sleep(args.linger_s)
        del token, queryable
    return 0


def _status_with_count(data: bytes, published: int) -> bytes:
    msg = status_pb2.BridgeStatus.FromString(data)
    msg.frames_published = published
    return msg.SerializeToString()


if __name__ == "__main__":
    sys.exit(main())
