"""The Python side of the cross-language check: record every frame the Python client receives.

Writes the same CSV as the C# and C++ test programs (frame, hand, side, joint angles, wrist x y z;
wire units, float32 values printed exactly) so that clients/testing/compare.py can check that
every client saw the same joint values for the same frames.

    python clients/testing/record.py ENDPOINT SOURCE OUT.csv READY_FILE TIMEOUT_S
"""

from __future__ import annotations

import sys
import time

import numpy as np

from bridge.client import HandPoseClient


def _f(x: float) -> str:
    return format(float(np.float32(x)), ".9g")


def main(argv: list[str]) -> int:
    """Record until two seconds pass without a frame (or TIMEOUT_S in all)."""
    endpoint, source, out, ready, timeout_s = argv[0], argv[1], argv[2], argv[3], float(argv[4])
    t0 = time.monotonic()
    with HandPoseClient(endpoint, source, queue_size=65536) as client:
        if not client.wait_connected(timeout_s):
            print(f"Python record: no bridge within {timeout_s} s ({client.state.value})")
            return 1
        open(ready, "w").write("ready\n")
        rows, frames, last = [], 0, None
        while time.monotonic() - t0 < timeout_s:
            frame = client.next(timeout_s=0.2)
            if frame is None:
                if last is not None and time.monotonic() - last > 2.0:
                    break
                continue
            last = time.monotonic()
            frames += 1
            for h, hand in enumerate(frame.hands):
                side = {"left": 1, "right": 2}[hand.side]
                values = [*hand.joint_angles_rad, *hand.wrist_position_m]
                cells = [str(frame.frame_number), str(h), str(side), *map(_f, values)]
                rows.append(",".join(cells))
        with open(out, "w") as f:
            f.write("\n".join(rows) + ("\n" if rows else ""))
        s = client.stats
        print(
            f"Python live: {frames} frames (stats: received {s.frames_received}, dropped "
            f"{s.frames_dropped}, missing {s.frames_missing}, incompatible "
            f"{s.frames_incompatible}, malformed {s.frames_malformed})"
        )
    return 0 if frames else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
