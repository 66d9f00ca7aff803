"""The tracker-side publisher: a MarkerSource out as MarkerFrames over Zenoh.

Library::

    stats = run_publisher(session, source, "replay", rate_hz=120.0, truth=True,
                          max_frames=None, stop=threading.Event(), progress=print)

publishes each SourceFrame on ``handtrack/v1/markers/<source_id>`` (and, with ``truth``, its
MarkerTruth on ``handtrack/v1/truth/<source_id>``, put *before* the frame so that a consumer
has the truth when the frame's poses arrive). QoS: express (no batching),
``CongestionControl.DROP`` (a slow network or a busy machine drops frames instead of stalling
the tracker; Zenoh drops a message its queue cannot take within ~1 ms), ``Priority.REAL_TIME``;
encoding ``application/protobuf``. ``block=True`` (``--block``) uses ``CongestionControl.BLOCK``
instead: nothing is dropped, the publisher waits (tests, offline evaluation).

Pacing: a self-paced (live) source is published as it delivers. Otherwise frame k is sent at
``t0 + k / rate_hz`` on ``time.perf_counter_ns`` (drift-free: no error accumulates). When the
publisher falls more than one period behind (a stalled machine), the schedule restarts from
now instead of sending the backlog in a burst; ``PublishStats.restarts`` counts those. The
command runs under ``SCHED_FIFO`` at ``--realtime-priority`` (1 by default, 0: normal;
``bridge.realtime``), so that a frame is not sent late because another thread held the core.

Command line::

    handbridge publish [zenoh flags] [--source-id ID] [--rate HZ [--resample]] [--loop]
                       [--occlusion-bursts] [--ghosts G] [--ghost-life N] [--seed S] [--truth]
                       [--frames N] [--block] [--wait-for-subscriber S]
                       [--realtime-priority N] FILE [FILE2]
    handbridge publish [zenoh flags] --natnet SERVER [--natnet-local IP] [--natnet-unicast]
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from . import keys
from .errors import HandbridgeError
from .realtime import add_argument as add_realtime_argument
from .realtime import request_realtime
from .sources import MarkerSource, ReplayConfig, ReplaySource, SourceFrame
from .wire.convert import MarkerTruthOut, encode_marker_frame, encode_truth

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PublishStats:
    """Progress of a publisher.

    frames_sent; elapsed_s since the first frame; rate_hz, their mean rate; restarts of the
    schedule (fell behind by more than a period); mean_late_ms / max_late_ms: how long after
    its due time each frame was handed to Zenoh (0 for a self-paced source).
    """

    frames_sent: int
    elapsed_s: float
    rate_hz: float
    restarts: int = 0
    mean_late_ms: float = 0.0
    max_late_ms: float = 0.0

    def __str__(self) -> str:
        return (
            f"sent {self.frames_sent} frames in {self.elapsed_s:.1f} s ({self.rate_hz:.1f} Hz; "
            f"late mean {self.mean_late_ms:.3f} ms, max {self.max_late_ms:.3f} ms; "
            f"{self.restarts} schedule restarts)"
        )


class _Schedule:
    """Due times t0 + k * period on perf_counter_ns; restarts from now when a period behind."""

    def __init__(self, rate_hz: float) -> None:
        self.period_ns = round(1e9 / rate_hz)
        self.t0 = self.first = 0  # set when the first frame is sent
        self.restarts = self.late_sum_ns = self.late_max_ns = 0

    def start(self) -> None:
        """Anchor the schedule (and the stats) at the first frame, once it is in hand."""
        if not self.first:
            self.t0 = self.first = time.perf_counter_ns()

    def wait(self, k: int, stop: threading.Event) -> bool:
        """Wait until frame k is due; False when stop was set meanwhile."""
        self.start()
        due = self.t0 + k * self.period_ns
        now = time.perf_counter_ns()
        if now - due > self.period_ns:  # fell behind: restart the schedule, no burst
            self.t0, self.restarts = now - k * self.period_ns, self.restarts + 1
            due = now
        elif due > now and stop.wait((due - now) / 1e9):
            return False
        late = max(0, time.perf_counter_ns() - due)
        self.late_sum_ns += late
        self.late_max_ns = max(self.late_max_ns, late)
        return True

    def stats(self, sent: int) -> PublishStats:
        elapsed = (time.perf_counter_ns() - self.first) / 1e9 if self.first else 0.0
        rate = (sent - 1) / elapsed if sent > 1 and elapsed > 0 else 0.0
        mean = self.late_sum_ns / sent / 1e6 if sent else 0.0
        return PublishStats(sent, elapsed, rate, self.restarts, mean, self.late_max_ns / 1e6)


def _publisher(session: zenoh.Session, key: str, block: bool) -> zenoh.Publisher:
    return session.declare_publisher(
        key,
        encoding=zenoh.Encoding.APPLICATION_PROTOBUF,
        congestion_control=zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP,
        priority=zenoh.Priority.REAL_TIME,
        express=True,
    )


def run_publisher(
    session: zenoh.Session,
    source: MarkerSource,
    source_id: str,
    rate_hz: float | None = None,
    *,
    truth: bool = False,
    max_frames: int | None = None,
    stop: threading.Event | None = None,
    progress: Callable[[PublishStats], None] | None = None,
    progress_interval_s: float = 1.0,
    wait_for_subscriber_s: float = 0.0,
    block: bool = False,
) -> PublishStats:
    """Publish the source's frames until it ends, max_frames, or stop is set.

    rate_hz: replay rate, default the source's own; ignored for a self-paced source.
    truth: also publish MarkerTruth (the source must yield truth). progress: called every
    progress_interval_s with the running PublishStats. wait_for_subscriber_s: first wait up
    to this long for a subscriber of the markers key (so a replay loses no first frames);
    publishing starts anyway when it expires. block: CongestionControl.BLOCK instead of
    DROP, so that no frame is lost (tests, offline evaluation) at the price of stalling.
    """
    keys.check_id(source_id, "source id")
    if source_id == keys.WILDCARD:
        raise HandbridgeError("the source id of a publisher cannot be the wildcard '*'")
    rate = float(source.rate_hz if rate_hz is None else rate_hz)
    if not (rate > 0 and rate != float("inf")):
        raise HandbridgeError(f"publish rate must be positive, got {rate_hz!r}")
    stop = stop or threading.Event()
    markers = _publisher(session, keys.markers_key(source_id), block)
    truths = _publisher(session, keys.truth_key(source_id), block) if truth else None
    _wait_for_subscriber(markers, wait_for_subscriber_s, stop)
    schedule = _Schedule(rate)
    sent = 0
    next_report = 0
    try:
        for frame in source:
            if stop.is_set() or (max_frames is not None and sent >= max_frames):
                break
            if source.self_paced:
                schedule.start()
            elif not schedule.wait(sent, stop):
                break
            if not next_report:
                next_report = schedule.first + int(progress_interval_s * 1e9)
            if truths is not None:
                truths.put(_truth_bytes(frame, source_id, source.hand_sides))
            markers.put(
                encode_marker_frame(
                    frame.points_mm,
                    source_id,
                    frame.frame_number,
                    frame.timestamp_ns,
                    marker_ids=frame.marker_ids,
                )
            )
            sent += 1
            if progress is not None and time.perf_counter_ns() >= next_report:
                progress(schedule.stats(sent))
                next_report = time.perf_counter_ns() + int(progress_interval_s * 1e9)
    finally:
        markers.undeclare()
        if truths is not None:
            truths.undeclare()
    return schedule.stats(sent)


def _wait_for_subscriber(pub: zenoh.Publisher, timeout_s: float, stop: threading.Event) -> None:
    deadline = time.monotonic() + timeout_s
    while not pub.matching_status.matching and time.monotonic() < deadline:
        if stop.wait(0.01):
            return
    if timeout_s > 0 and not pub.matching_status.matching:
        log.warning("no subscriber of %s after %.1f s; publishing anyway", pub.key_expr, timeout_s)


def _truth_bytes(frame: SourceFrame, source_id: str, sides: tuple[str, ...]) -> bytes:
    if frame.truth_labels is None or frame.truth_hand is None:
        raise HandbridgeError("--truth needs a source with ground truth (a replay), not live")
    return encode_truth(
        MarkerTruthOut(source_id, frame.frame_number, frame.truth_labels, frame.truth_hand, sides)
    )


# --------------------------------------------------------------------------- command line


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``handbridge publish``."""
    from .cli import add_zenoh_arguments

    add_zenoh_arguments(parser)
    parser.add_argument(
        "files",
        nargs="*",
        metavar="FILE",
        help="one or two recordings (.trc, Motive .csv, .c3d); two are merged",
    )
    parser.add_argument("--source-id", help="last chunk of the key (default: replay / natnet)")
    parser.add_argument("--rate", type=float, metavar="HZ", help="replay rate (default: file's)")
    parser.add_argument(
        "--resample", action="store_true",
        help="interpolate the recording to --rate, so the hands move at their recorded speed "
        "(a tracker at that rate); without it the recorded frames are sent at --rate",
    )
    parser.add_argument("--loop", action="store_true", help="replay forever")
    parser.add_argument(
        "--occlusion-bursts", action="store_true", help="hide random markers for 5-60 frames"
    )
    parser.add_argument(
        "--occlusion-rate",
        type=float,
        default=3.0,
        metavar="HZ",
        help="new bursts per second per hand (default 3)",
    )
    parser.add_argument("--ghosts", type=int, default=0, metavar="G", help="ghost points per frame")
    parser.add_argument(
        "--ghost-life",
        type=int,
        default=1,
        metavar="N",
        help="each ghost lasts 1-N frames, following its marker or in place (default 1: new "
        "every frame)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of shuffles, bursts, ghosts")
    parser.add_argument(
        "--truth",
        action="store_true",
        help="also publish MarkerTruth on handtrack/v1/truth/<source-id>",
    )
    parser.add_argument("--frames", type=int, metavar="N", help="stop after N frames")
    parser.add_argument("--natnet", metavar="SERVER", help="live OptiTrack Motive server address")
    parser.add_argument(
        "--natnet-local",
        default="127.0.0.1",
        metavar="IP",
        help="this machine's address on the tracker network",
    )
    parser.add_argument("--natnet-unicast", action="store_true", help="NatNet unicast")
    parser.add_argument(
        "--block", action="store_true", help="never drop frames (CongestionControl.BLOCK)"
    )
    parser.add_argument(
        "--wait-for-subscriber",
        type=float,
        default=0.0,
        metavar="S",
        help="wait up to S seconds for a subscriber (the bridge) before the first frame",
    )
    add_realtime_argument(parser)


def _source(args: argparse.Namespace) -> MarkerSource:
    if args.natnet:
        if args.files:
            raise HandbridgeError("give either --natnet SERVER or recording files, not both")
        from .sources.natnet import NatNetSource

        return NatNetSource(args.natnet, args.natnet_local, multicast=not args.natnet_unicast)
    if not 1 <= len(args.files) <= 2:
        raise HandbridgeError(f"give one or two recording files, got {len(args.files)}")
    if args.resample and args.rate is None:
        raise HandbridgeError("--resample needs --rate (the rate to interpolate the recording to)")
    config = ReplayConfig(
        loop=args.loop,
        resample_hz=args.rate if args.resample else None,
        occlusion_bursts=args.occlusion_bursts,
        occlusion_rate_hz=args.occlusion_rate,
        ghosts=args.ghosts,
        ghost_life_frames=args.ghost_life,
        seed=args.seed,
    )
    return ReplaySource.from_paths(args.files, config)


def run(args: argparse.Namespace) -> int:
    """``handbridge publish``: 0 when the source ended or Ctrl-C, 1 on a handbridge error."""
    from .zenoh_config import zenoh_config

    try:
        if args.rate is not None and not 0 < args.rate < float("inf"):
            raise HandbridgeError(f"publish rate must be positive, got {args.rate}")
        source = _source(args)
        source_id = args.source_id or ("natnet" if args.natnet else "replay")
        conf = zenoh_config(args, role="connect")
    except HandbridgeError as exc:
        print(f"handbridge publish: {exc}", file=sys.stderr)
        return 1
    rate = None if source.self_paced else (source.rate_hz if args.rate is None else args.rate)
    what = f"NatNet {args.natnet}" if args.natnet else " + ".join(args.files)
    print(f"publishing {what} on {keys.markers_key(source_id)}"
          + (f" at {rate:g} Hz" if rate else "") + (" with truth" if args.truth else ""),
          flush=True)  # fmt: skip
    # before Zenoh's threads start: they inherit it
    print(f"scheduling: {request_realtime(args.realtime_priority)}", flush=True)
    stop = threading.Event()
    try:
        with zenoh.open(conf) as session:
            stats = run_publisher(session, source, source_id, rate, truth=args.truth,
                                  max_frames=args.frames, stop=stop,
                                  progress=lambda s: print(s, flush=True),
                                  wait_for_subscriber_s=args.wait_for_subscriber,
                                  block=args.block)  # fmt: skip
    except KeyboardInterrupt:
        stop.set()
        return 0
    except (HandbridgeError, zenoh.ZError) as exc:
        print(f"handbridge publish: {exc}", file=sys.stderr)
        return 1
    finally:
        source.close()
    print(f"done: {stats}", flush=True)
    return 0
