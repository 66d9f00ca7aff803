"""The publisher over real Zenoh sessions on loopback.

Frames and truth arrive, decode, and match the recordings up to shuffling; pacing; the CLI.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from bridge import keys
from bridge.cli import main as cli_main
from bridge.errors import HandbridgeError
from bridge.markerset import default_markerset
from bridge.publisher import run_publisher
from bridge.recordings import load_recording
from bridge.sources import ReplayConfig, ReplaySource, SourceFrame
from bridge.wire.convert import decode_marker_frame, decode_truth
from bridge.zenoh_config import free_tcp_port, loopback_config

pytestmark = pytest.mark.zenoh
FIXTURES = Path(__file__).resolve().parent / "fixtures"
LEFT = FIXTURES / "han2018_user1_seq10_left_8frames.trc"
RIGHT = FIXTURES / "han2018_user1_seq10_right_8frames.trc"


class Collector:
    """A listening session that keeps every MarkerFrame and MarkerTruth it receives."""

    def __init__(self) -> None:
        self.endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
        self.session = zenoh.open(loopback_config(listen=[self.endpoint]))
        self.frames: dict[int, object] = {}
        self.truths: dict[int, object] = {}
        self.lock = threading.Lock()
        self.subs = [
            self.session.declare_subscriber(keys.markers_key("*"), self._frame),
            self.session.declare_subscriber(keys.truth_key("*"), self._truth),
        ]

    def _frame(self, sample: zenoh.Sample) -> None:
        f = decode_marker_frame(sample.payload.to_bytes())
        with self.lock:
            self.frames[f.frame_number] = (str(sample.key_expr), f)

    def _truth(self, sample: zenoh.Sample) -> None:
        t = decode_truth(sample.payload.to_bytes())
        with self.lock:
            self.truths[t.frame_number] = t

    def wait(self, n: int, timeout_s: float = 10.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if len(self.frames) >= n:
                    return
            time.sleep(0.01)

    def close(self) -> None:
        for s in self.subs:
            s.undeclare()
        self.session.close()


@pytest.fixture
def collector():
    c = Collector()
    yield c
    c.close()


def _rebuild(points: np.ndarray, labels: np.ndarray, hand: np.ndarray) -> np.ndarray:
    out = np.full((2, 19, 3), np.nan)
    real = labels >= 0
    out[hand[real], labels[real]] = points[real]
    return out


def test_frames_and_truth_match_the_recordings(collector: Collector) -> None:
    ms = default_markerset()
    left, right = (load_recording(p).in_markerset(ms) for p in (LEFT, RIGHT))
    source = ReplaySource.from_paths([LEFT, RIGHT], ReplayConfig(ghosts=1, seed=3))
    with zenoh.open(loopback_config(connect=[collector.endpoint])) as session:
        stats = run_publisher(session, source, "tracker1", rate_hz=400.0, truth=True,
                              wait_for_subscriber_s=5.0, block=True)  # fmt: skip
        collector.wait(8)
    assert stats.frames_sent == 8
    assert sorted(collector.frames) == list(range(8)) and sorted(collector.truths) == list(range(8))
    for n in range(8):
        key, f = collector.frames[n]
        t = collector.truths[n]
        assert key == "handtrack/v1/markers/tracker1" and f.source_id == "tracker1"
        assert t.hand_sides == ("left", "right") and len(t.labels) == len(f.points_mm) == 39
        both = _rebuild(f.points_mm, t.labels, t.hand_index)
        np.testing.assert_allclose(both[0], left[n], rtol=1e-6, atol=1e-4)  # float32 wire
        np.testing.assert_allclose(both[1], right[n], rtol=1e-6, atol=1e-4)
        # without the truth: the same cloud as the recordings plus one ghost, in another order
        real = np.concatenate([left[n], right[n]])
        sent = f.points_mm[t.labels >= 0]
        np.testing.assert_allclose(np.sort(sent, axis=0), np.sort(real, axis=0), atol=1e-4)
        assert f.tracker_timestamp_ns == round(n * 1e9 / 120)


def test_default_qos_drops_rather_than_blocks(collector: Collector) -> None:
    from bridge.publisher import _publisher

    with zenoh.open(loopback_config(connect=[collector.endpoint])) as session:
        pub = _publisher(session, keys.markers_key("q"), block=False)
        assert pub.congestion_control == zenoh.CongestionControl.DROP
        assert pub.priority == zenoh.Priority.REAL_TIME
        pub.undeclare()


def test_pacing_is_never_faster_than_the_rate(collector: Collector) -> None:
    source = ReplaySource.from_paths([RIGHT], ReplayConfig(loop=True))
    with zenoh.open(loopback_config(connect=[collector.endpoint])) as session:
        t0 = time.perf_counter()
        stats = run_publisher(session, source, "paced", rate_hz=200.0, max_frames=41)
        elapsed = time.perf_counter() - t0
    assert stats.frames_sent == 41
    assert elapsed >= 40 / 200 * 0.99  # frame k leaves at t0 + k / rate, never earlier
    assert stats.rate_hz <= 200.0 * 1.01


def test_stop_ends_a_looping_replay(collector: Collector) -> None:
    source = ReplaySource.from_paths([RIGHT], ReplayConfig(loop=True))
    stop = threading.Event()
    reports = []
    with zenoh.open(loopback_config(connect=[collector.endpoint])) as session:
        threading.Timer(0.5, stop.set).start()
        stats = run_publisher(session, source, "looped", rate_hz=100.0, stop=stop,
                              progress=reports.append, progress_interval_s=0.1)  # fmt: skip
    assert 10 <= stats.frames_sent <= 100 and reports
    assert reports[-1].frames_sent <= stats.frames_sent


class LiveFake:
    """A self-paced source without truth (as NatNet)."""

    rate_hz, self_paced, hand_sides = 120.0, True, ()

    def __iter__(self):
        for n in range(5):
            yield SourceFrame(np.full((2, 3), float(n)), n, n, marker_ids=np.array([7, 8]))

    def close(self) -> None:
        pass


def test_self_paced_source_and_truth_errors(collector: Collector) -> None:
    with zenoh.open(loopback_config(connect=[collector.endpoint])) as session:
        t0 = time.perf_counter()
        stats = run_publisher(session, LiveFake(), "live", rate_hz=1.0,
                              wait_for_subscriber_s=5.0, block=True)  # fmt: skip
        assert time.perf_counter() - t0 < 5.0 + 2.0  # not paced at 1 Hz
        collector.wait(5)
        with pytest.raises(HandbridgeError, match="needs a source with ground truth"):
            run_publisher(session, LiveFake(), "live", truth=True)
        with pytest.raises(HandbridgeError, match="source id"):
            run_publisher(session, LiveFake(), "a/b")
        for bad in (0.0, -5.0, float("nan")):
            with pytest.raises(HandbridgeError, match="publish rate must be positive"):
                run_publisher(session, LiveFake(), "live", rate_hz=bad)
    assert stats.frames_sent == 5
    _, f = collector.frames[4]
    assert f.marker_ids.tolist() == [7, 8] and (f.points_mm == 4.0).all()


def test_command_line_publishes(collector: Collector) -> None:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "bridge.cli", "publish", "--connect", collector.endpoint,
           "--source-id", "cli", "--rate", "240", "--truth", "--ghosts", "2",
           "--occlusion-bursts", "--wait-for-subscriber", "10", "--block",
           str(LEFT), str(RIGHT)]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0, out.stderr
    assert "publishing" in out.stdout and "done: sent 8 frames" in out.stdout
    collector.wait(8)
    assert sorted(collector.frames) == list(range(8))
    assert all(key == "handtrack/v1/markers/cli" for key, _ in collector.frames.values())
    assert (collector.truths[0].labels == -1).sum() == 2


def test_command_line_resamples_to_the_rate(collector: Collector) -> None:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "bridge.cli", "publish", "--connect", collector.endpoint,
           "--source-id", "cli", "--rate", "240", "--resample", "--wait-for-subscriber", "10",
           "--block", str(RIGHT)]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0, out.stderr
    assert "done: sent 15 frames" in out.stdout  # 8 frames at 120 Hz, interpolated to 240 Hz
    collector.wait(15)
    assert sorted(collector.frames) == list(range(15))


@pytest.mark.parametrize(
    "argv,match",
    [
        ([], "one or two recording files, got 0"),
        (["--natnet", "10.0.0.9", "x.trc"], "either --natnet SERVER or recording files"),
        (["nope.trc"], "nope.trc"),
        (["--mode", "router-ish", "x.trc"], "invalid choice"),
        (["--rate", "0", str(RIGHT)], "publish rate must be positive, got 0.0"),
        (["--resample", str(RIGHT)], "--resample needs --rate"),
        (["--ghosts", "-1", str(RIGHT)], "must be >= 0"),
        (["--ghosts", "2", "--ghost-life", "0", str(RIGHT)], "ghost_life_frames"),
    ],
)
def test_command_line_errors(argv: list[str], match: str, capsys) -> None:
    try:
        rc = cli_main(["publish", *argv])
    except SystemExit as exc:  # argparse rejects the flag itself
        rc = exc.code
    assert rc != 0 and match in capsys.readouterr().err
