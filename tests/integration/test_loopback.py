"""The bridge over real Zenoh sessions on 127.0.0.1 (free ports, no scouting).

The labeler is the test's ReferenceLabeler (labels from the replayed recording itself), so these
tests check the plumbing, the tracking and the failure modes, not the CNN.
"""

from __future__ import annotations

import contextlib
import json
import threading
import time

import numpy as np
import pytest
import zenoh

from bridge.errors import HandbridgeError
from bridge.evaluation.monitor import PoseMonitor
from bridge.keys import markers_key, poses_key, status_key
from bridge.publisher import run_publisher
from bridge.service import BridgeConflict, BridgeService
from bridge.settings import BridgeSettings
from bridge.sources import ReplayConfig, ReplaySource
from bridge.wire.convert import decode_pose_frame, decode_status, encode_marker_frame
from bridge.wire.handtrack.v1 import markers_pb2
from bridge.zenoh_config import loopback_config
from tests.conftest import demo_path

pytestmark = pytest.mark.zenoh
# a long queue and BLOCK: a loaded machine must not drop frames in tests that count them exactly
BOTH = BridgeSettings(sides=("left", "right"), ik=False, bridge_id="t1", queue_size=16,
                      block=True)


def wait_until(cond, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


@pytest.fixture
def endpoint(free_port):
    return f"tcp/127.0.0.1:{free_port}"


@pytest.fixture
def bridge(endpoint, reference_labeler):
    with BridgeService(BOTH, loopback_config(listen=[endpoint]), reference_labeler.label) as s:
        yield s


@pytest.fixture
def client(endpoint, bridge):
    with zenoh.open(loopback_config(connect=[endpoint])) as session:
        yield session


class Poses:
    """Collects decoded pose frames of one source."""

    def __init__(self, session, source="*"):
        self.frames = []
        self.sub = session.declare_subscriber(poses_key(source), self._on)

    def _on(self, sample):
        self.frames.append(decode_pose_frame(sample.payload.to_bytes()))


def send(pub, demo_frames, numbers, source="t", t_step=8_333_333):
    for f in numbers:
        pts = np.concatenate([demo_frames["left"][f % 300], demo_frames["right"][f % 300]])
        pub.put(encode_marker_frame(pts, source, f, f * t_step))
        time.sleep(0.002)


def markers_pub(session, source="t"):
    pub = session.declare_publisher(markers_key(source),
                                    congestion_control=zenoh.CongestionControl.BLOCK)
    assert wait_until(lambda: pub.matching_status.matching)
    return pub


def test_publisher_to_bridge_to_subscriber_labels_right(client, bridge):
    source = ReplaySource.from_paths([demo_path("left"), demo_path("right")],
                                     ReplayConfig(occlusion_bursts=True, seed=3))
    monitor = PoseMonitor(client, "replay")
    time.sleep(0.2)
    stats = run_publisher(client, source, "replay", 240.0, truth=True, wait_for_subscriber_s=2.0,
                          block=True)
    assert stats.frames_sent == 300
    # a shared 2-core machine may stall the bridge: it then drops stale frames (counted)
    done = wait_until(lambda: monitor.summary().frames_received + bridge.counters.skipped >= 300,
                      timeout=15.0)
    s = monitor.summary()
    assert done, (s, bridge.counters)
    assert s.frames_scored >= 250
    assert s.frame_label_accuracy >= 0.99
    assert s.e2e_ms_p50 < 50.0  # generous: a shared 2-core machine; bench measures it properly
    monitor.close()


def test_malformed_payloads_are_counted_and_the_bridge_keeps_running(client, bridge,
                                                                      demo_frames):
    pub = markers_pub(client)
    poses = Poses(client)
    pub.put(b"\xff\x00 garbage")
    pub.put(encode_marker_frame(np.zeros((500, 3)), "t", 1, 0))  # 500 points: too many
    msg = markers_pb2.MarkerFrame(schema_version=1, source_id="t", frame_number=2,
                                  points=[1.0, 2.0, 3.0])  # unit unspecified
    pub.put(msg.SerializeToString())
    send(pub, demo_frames, range(10, 15))
    assert wait_until(lambda: len(poses.frames) == 5)
    c = bridge.counters
    assert c.malformed == 3 and c.published == 5
    assert c.malformed_reasons == {"garbage": 1, "too_many_points": 1, "unit": 1}


def test_nan_points_are_dropped_and_counted(client, bridge, demo_frames):
    pub = markers_pub(client)
    poses = Poses(client)
    pts = np.concatenate([demo_frames["left"][0], demo_frames["right"][0]])
    msg = markers_pb2.MarkerFrame(schema_version=1, source_id="t", frame_number=0,
                                  unit=markers_pb2.LENGTH_UNIT_MILLIMETRE,
                                  points=pts.ravel().tolist() + [float("nan"), 0.0, 0.0])
    pub.put(msg.SerializeToString())
    assert wait_until(lambda: len(poses.frames) == 1)
    assert bridge.counters.dropped_points_non_finite == 1
    assert all(int(h.marker_valid.sum()) == 19 for h in poses.frames[0].hands)


def test_points_no_hand_labels_are_counted(client, bridge, demo_frames):
    pub = markers_pub(client)
    poses = Poses(client)
    pts = np.concatenate([demo_frames["left"][0], demo_frames["right"][0], [[5e3, 5e3, 5e3]]])
    msg = markers_pb2.MarkerFrame(schema_version=1, source_id="t", frame_number=0,
                                  unit=markers_pb2.LENGTH_UNIT_MILLIMETRE,
                                  points=pts.ravel().tolist())
    pub.put(msg.SerializeToString())
    assert wait_until(lambda: len(poses.frames) == 1)
    assert wait_until(lambda: bridge.counters.unlabeled_points == 1)  # the far reflection
    assert all(int(h.marker_valid.sum()) == 19 for h in poses.frames[0].hands)
    replies = list(client.get(status_key("t1"), timeout=2.0))  # and the status still answers
    assert json.loads(replies[0].ok.attachment.to_bytes())["unlabeled_points"] == 1


def test_out_of_order_and_duplicate_frames_are_dropped_and_counted(client, bridge, demo_frames):
    pub = markers_pub(client)
    poses = Poses(client)
    send(pub, demo_frames, [0, 1, 2, 3, 2, 3, 4, 1, 5])
    assert wait_until(lambda: bridge.counters.received == 9)
    assert wait_until(lambda: len(poses.frames) == 6)
    c = bridge.counters
    assert (c.out_of_order, c.duplicate, c.published) == (2, 1, 6)
    assert [p.frame_number for p in poses.frames] == [0, 1, 2, 3, 4, 5]


def test_timestamps_going_backwards_are_counted_and_published(client, bridge, demo_frames):
    pub = markers_pub(client)
    poses = Poses(client)
    send(pub, demo_frames, [0, 1, 2])
    send(pub, demo_frames, [3], t_step=1)  # tracker clock jumps back
    assert wait_until(lambda: len(poses.frames) == 4)
    assert bridge.counters.timestamps_backwards == 1


def test_a_restarted_publisher_is_a_new_stream(client, bridge, demo_frames):
    pub = markers_pub(client)
    poses = Poses(client)
    send(pub, demo_frames, range(0, 200))
    pub.undeclare()
    time.sleep(BOTH.restart_gap_s + 0.2)  # the publisher vanished mid-stream
    pub = markers_pub(client)
    send(pub, demo_frames, range(0, 20))
    assert wait_until(lambda: len(poses.frames) == 220)
    assert bridge.counters.restarts == 1 and bridge.counters.out_of_order == 0
    assert [p.frame_number for p in poses.frames[200:]] == list(range(20))


def test_a_restarted_bridge_serves_the_same_subscriber(endpoint, reference_labeler, demo_frames):
    conf = loopback_config(listen=[endpoint])
    first = BridgeService(BOTH, conf, reference_labeler.label)
    first.start()
    with zenoh.open(loopback_config(connect=[endpoint])) as session:
        poses = Poses(session)
        pub = markers_pub(session)
        send(pub, demo_frames, range(0, 5))
        assert wait_until(lambda: len(poses.frames) == 5)
        first.close()
        second = BridgeService(BOTH, loopback_config(listen=[endpoint]), reference_labeler.label)
        second.start()
        try:
            assert wait_until(lambda: pub.matching_status.matching, timeout=15.0)
            send(pub, demo_frames, range(5, 10))
            assert wait_until(lambda: len(poses.frames) == 10, timeout=5.0)
        finally:
            second.close()


def test_a_second_bridge_with_the_same_id_refuses_to_start(endpoint, bridge, reference_labeler):
    conf = loopback_config(connect=[endpoint])
    twin = BridgeService(BOTH, conf, reference_labeler.label)
    with pytest.raises(BridgeConflict, match="t1"):
        twin.start()
    assert issubclass(BridgeConflict, HandbridgeError)
    other = BridgeService(BridgeSettings(bridge_id="t2", ik=False), loopback_config(
        connect=[endpoint]), reference_labeler.label)
    other.start()  # another id may run beside it (it warns)
    other.close()


def test_status_query_reports_counters_and_latency(client, bridge, demo_frames):
    pub = markers_pub(client)
    poses = Poses(client)
    send(pub, demo_frames, range(0, 20))
    pub.put(b"junk")
    assert wait_until(lambda: len(poses.frames) == 20 and bridge.counters.malformed == 1)
    replies = list(client.get(status_key("t1"), timeout=2.0))
    assert len(replies) == 1
    status = decode_status(replies[0].ok.payload.to_bytes())
    assert status.frames_received == 21 and status.frames_published == 20
    assert status.frames_malformed == 1 and status.sides == ("left", "right")
    assert status.source_ids == ("t",) and len(status.marker_names) == 19
    assert 0 < status.latency_p50_ms <= status.latency_p99_ms
    extra = json.loads(replies[0].ok.attachment.to_bytes())
    assert extra["malformed_reasons"] == {"garbage": 1} and extra["dropped"] == 0
    assert extra["latency_ms_p99"] > 0 and extra["calibration"] == "auto"
    assert extra["ik_backend"] == "off"  # this bridge runs without IK
    anyone = list(client.get(status_key("*"), timeout=2.0))  # who answers a wildcard query
    assert [str(r.ok.key_expr) for r in anyone] == [status_key("t1")]


def test_a_slow_bridge_drops_stale_frames_instead_of_queueing(endpoint, reference_labeler,
                                                              demo_frames):
    release = threading.Event()

    def slow(points_mm, **kwargs):
        release.wait(2.0)
        return reference_labeler.label(points_mm, **kwargs)

    settings = BridgeSettings(sides=("left", "right"), ik=False, queue_size=1)
    with BridgeService(settings, loopback_config(listen=[endpoint]), slow, warm_up=False) as svc, \
            zenoh.open(loopback_config(connect=[endpoint])) as session:
        poses = Poses(session)
        pub = markers_pub(session)
        send(pub, demo_frames, range(0, 30))
        release.set()
        assert wait_until(lambda: svc.counters.received == 30)
        assert wait_until(lambda: svc.counters.published + svc.counters.skipped == 30)
        assert svc.counters.skipped >= 20  # the worker was stuck on frame 0
        assert poses.frames[-1].frame_number == 29  # the newest frame is never the one dropped


def _recording_process(svc, hold_frame, release):
    """Wrap svc.pipeline.process: record each frame's thread, whether it was behind, its
    number and how many ran at once, and hold frame hold_frame until release is set (2 s at
    most).
    """
    process = svc.pipeline.process
    seen = {"threads": [], "behind": [], "numbers": [], "running": 0, "most": 0}

    def recorded(raw, t_recv, behind=False):
        seen["running"] += 1
        seen["most"] = max(seen["most"], seen["running"])
        seen["threads"].append(threading.current_thread().name)
        seen["behind"].append(behind)
        seen["numbers"].append(raw.frame_number)
        try:
            if raw.frame_number == hold_frame:
                release.wait(2.0)
            return process(raw, t_recv, behind)
        finally:
            seen["running"] -= 1

    svc.pipeline.process = recorded
    return seen


@contextlib.contextmanager
def _bridge_holding_frame_1(endpoint, labeler, demo_frames):
    """A bridge (no IK) that has published frame 0 of source "t" and is idle, whose frame 1
    will be held until ``release`` is set; yields (service, seen, poses, publisher, release).
    """
    release = threading.Event()
    settings = BridgeSettings(sides=("left", "right"), ik=False, queue_size=16)
    with BridgeService(settings, loopback_config(listen=[endpoint]), labeler.label,
                       warm_up=False) as svc, \
            zenoh.open(loopback_config(connect=[endpoint])) as session:
        seen = _recording_process(svc, 1, release)
        poses = Poses(session)
        pub = markers_pub(session)
        send(pub, demo_frames, [0])  # a new source: its publisher is declared by the worker
        assert wait_until(lambda: svc.counters.published == 1)
        time.sleep(0.1)
        yield svc, seen, poses, pub, release


def test_an_idle_bridge_works_in_the_callback_and_a_backlog_goes_to_the_worker(
        endpoint, reference_labeler, demo_frames):
    with _bridge_holding_frame_1(endpoint, reference_labeler, demo_frames) as (
            svc, seen, poses, pub, release):
        send(pub, demo_frames, range(1, 13))  # frame 1 holds the bridge: a backlog builds
        time.sleep(0.2)
        release.set()
        assert wait_until(lambda: svc.counters.published == 13)
        time.sleep(0.1)  # idle again
        send(pub, demo_frames, [13])
        assert wait_until(lambda: svc.counters.published == 14)
        # the poses' publisher drops under congestion (CongestionControl.DROP): on a starved
        # host one of the backlog's 12 back-to-back poses may not reach the subscriber
        wait_until(lambda: len(poses.frames) == 14, timeout=2.0)
        received = [p.frame_number for p in poses.frames]
    threads = seen["threads"]
    assert threads[0] == "bridge-worker" and threads[1] != "bridge-worker"  # idle: callback
    assert "bridge-worker" in threads[2:13]  # frames that waited went through the queue
    assert threads[13] != "bridge-worker"  # idle again: in the callback
    assert seen["numbers"] == list(range(14)) and svc.counters.skipped == 0  # arrival order
    assert len(received) >= 13  # one of the backlog's may have been dropped
    assert all(a < b for a, b in zip(received, received[1:], strict=False))  # in order, once
    assert seen["most"] == 1  # one frame in work at a time
    # frames of the backlog with others waiting behind them shed their CNN retries; which
    # ones depends on how fast Zenoh hands over the frames that waited in the link
    behind = seen["behind"]
    assert behind[:2] == [False, False] and behind[12:] == [False, False] and any(behind[2:12])
    assert svc.counters.behind == sum(behind)


def test_close_waits_for_a_frame_in_work_in_the_callback(endpoint, reference_labeler,
                                                         demo_frames):
    with _bridge_holding_frame_1(endpoint, reference_labeler, demo_frames) as (
            svc, seen, poses, pub, release):
        send(pub, demo_frames, [1])
        assert wait_until(lambda: seen["running"] == 1)  # frame 1 is held in the callback
        threading.Timer(0.3, release.set).start()
        svc.close()  # waits for frame 1, which still publishes
        assert svc.counters.published == 2 and svc.counters.labeling_errors == 0
        assert wait_until(lambda: len(poses.frames) == 2)
    assert seen["threads"][1] != "bridge-worker"


def test_random_payloads_never_stop_the_bridge(client, bridge, demo_frames):
    pub = markers_pub(client)
    poses = Poses(client)
    rng = np.random.default_rng(5)
    for n in rng.integers(0, 400, size=200):
        pub.put(rng.bytes(int(n)))
    send(pub, demo_frames, [10_000])
    assert wait_until(lambda: bridge.counters.received == 201)
    assert wait_until(lambda: any(p.frame_number == 10_000 for p in poses.frames))
    c = bridge.counters
    assert c.malformed >= 150 and c.labeling_errors == 0  # no frame hit the bug guard


def test_sources_beyond_max_sources_are_refused_and_counted(endpoint, reference_labeler,
                                                            demo_frames):
    settings = BridgeSettings(sides=("left", "right"), ik=False, max_sources=2, block=True,
                              queue_size=16)
    with BridgeService(settings, loopback_config(listen=[endpoint]), reference_labeler.label) \
            as svc, zenoh.open(loopback_config(connect=[endpoint])) as session:
        poses = Poses(session)
        for source in ("a", "b", "c"):
            send(markers_pub(session, source), demo_frames, [0], source=source)
        assert wait_until(lambda: svc.counters.received == 3)
        assert wait_until(lambda: len(poses.frames) == 2)
        assert svc.counters.sources_refused == 1
        assert sorted(p.source_id for p in poses.frames) == ["a", "b"]
