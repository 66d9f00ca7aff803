"""The Python pose client against a stand-in bridge on loopback.

The stand-in is clients/testing/fake_bridge.py. Checked: every frame at 240 Hz with the
published values, and the bad-input states (no bridge, wrong or malformed endpoint, restart,
newer schema, garbage).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from bridge import keys
from bridge.client import ConnectionState, HandPoseClient
from bridge.errors import ClientError, IncompatibleSchema, InvalidKey, ZenohConfigError
from bridge.zenoh_config import loopback_config

pytestmark = pytest.mark.zenoh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "clients" / "testing"))
from fake_bridge import synthetic_frame  # noqa: E402


class FakeBridge:
    """clients/testing/fake_bridge.py as a subprocess; publishes once start() is called."""

    def __init__(self, tmp_path: Path, port: int, *extra: str) -> None:
        self.start_file = tmp_path / f"start-{port}-{time.monotonic_ns()}"
        self.proc = subprocess.Popen(
            [sys.executable, str(ROOT / "clients/testing/fake_bridge.py"),
             "--listen", f"tcp/127.0.0.1:{port}", "--start-file", str(self.start_file),
             "--linger-s", "30", *extra],
            stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        assert self.proc.stdout is not None
        assert self.proc.stdout.readline().startswith("serving"), "fake bridge did not start"

    def start(self) -> None:
        self.start_file.touch()

    def wait_published(self, timeout_s: float = 30.0) -> int:
        assert self.proc.stdout is not None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if line.startswith("published"):
                return int(line.split()[1])
        raise AssertionError("fake bridge did not finish publishing")

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=10)


@pytest.fixture
def bridges(tmp_path):
    started: list[FakeBridge] = []

    def start(port: int, *extra: str) -> FakeBridge:
        started.append(FakeBridge(tmp_path, port, *extra))
        return started[-1]

    yield start
    for b in started:
        if b.proc.poll() is None:
            b.stop()


def _wait_state(client: HandPoseClient, state: ConnectionState, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if client.state is state:
            return True
        time.sleep(0.02)
    return False


def test_every_frame_at_240_hz_with_the_published_values(bridges, free_port) -> None:
    bridge = bridges(free_port, "--frames", "240", "--rate", "240")
    with HandPoseClient(f"tcp/127.0.0.1:{free_port}", "synth") as client:
        assert client.wait_connected(5.0)
        assert client.state is ConnectionState.CONNECTED
        bridge.start()
        assert bridge.wait_published() == 240
        frames = list(client.frames(timeout_s=1.0))
        assert [f.frame_number for f in frames] == list(range(1, 241))
        assert client.latest() is frames[-1]
        assert client.stats.frames_received == 240 and client.stats.frames_missing == 0
        for f in frames[::37]:
            want = synthetic_frame(f.frame_number, "synth")
            for got, exp in zip(f.hands, want.hands, strict=True):
                assert got.side == exp.side
                np.testing.assert_array_equal(
                    got.joint_angles_rad, exp.joint_angles_rad.astype(np.float32)
                )
                np.testing.assert_array_equal(
                    got.openxr_orientations_xyzw, exp.openxr_orientations_xyzw.astype(np.float32)
                )
        (status,) = client.status(timeout_s=2.0)
        assert status.bridge_id == "fake" and status.frames_published == 240
        assert len(status.joint_names) == 21


def test_no_bridge_reads_disconnected_and_never_blocks(free_port) -> None:
    with HandPoseClient(f"tcp/127.0.0.1:{free_port}", "synth") as client:
        assert client.state is ConnectionState.DISCONNECTED
        assert client.latest() is None
        assert client.next(timeout_s=0.1) is None
        assert not client.wait_connected(0.2)
        with pytest.raises(ClientError, match="no bridge answered"):
            client.status(timeout_s=0.3)
    assert client.state is ConnectionState.CLOSED
    assert client.next(timeout_s=None) is None  # closed: returns at once


def test_bad_arguments_are_rejected_with_their_value() -> None:
    with pytest.raises(ZenohConfigError, match="not-an-endpoint"):
        HandPoseClient("not-an-endpoint", "synth")
    with pytest.raises(InvalidKey, match="a/b"):
        HandPoseClient("tcp/127.0.0.1:1", "a/b")
    with pytest.raises(ClientError, match="queue_size"):
        HandPoseClient("tcp/127.0.0.1:1", "synth", queue_size=0)
    with pytest.raises(ClientError, match="zenoh.Config or an endpoint"):
        HandPoseClient(7447, "synth")  # type: ignore[arg-type]


def test_bridge_restart_reads_reconnecting_then_connected(bridges, free_port) -> None:
    first = bridges(free_port, "--frames", "10")
    with HandPoseClient(f"tcp/127.0.0.1:{free_port}", "synth") as client:
        assert client.wait_connected(5.0)
        first.start()
        first.wait_published()
        first.stop()
        assert _wait_state(client, ConnectionState.RECONNECTING, 5.0)
        second = bridges(free_port, "--frames", "10", "--first-frame", "100")
        assert client.wait_connected(10.0), f"not reconnected, state {client.state}"
        second.start()
        second.wait_published()
        numbers = [f.frame_number for f in client.frames(timeout_s=1.0)]
        assert numbers == list(range(1, 11)) + list(range(100, 110))
        assert client.stats.frames_missing == 89  # the gap between the two runs


def test_newer_schema_reads_incompatible(bridges, free_port) -> None:
    bridge = bridges(free_port, "--frames", "5", "--schema-version", "2")
    with HandPoseClient(f"tcp/127.0.0.1:{free_port}", "synth") as client:
        assert client.wait_connected(5.0)
        bridge.start()
        bridge.wait_published()
        assert _wait_state(client, ConnectionState.INCOMPATIBLE, 2.0)
        deadline = time.monotonic() + 2.0  # the state turns at the first; the rest may trail
        while client.stats.frames_incompatible < 5 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert client.latest() is None
        assert client.stats.frames_incompatible == 5
        with pytest.raises(IncompatibleSchema, match="newer wire schema"):
            client.status(timeout_s=2.0)


def test_bridge_of_another_version_reads_incompatible(bridges, free_port) -> None:
    bridges(free_port, "--frames", "0", "--alive-version", "v2")
    with HandPoseClient(f"tcp/127.0.0.1:{free_port}", "synth") as client:
        assert _wait_state(client, ConnectionState.INCOMPATIBLE, 5.0)


def test_garbage_is_counted_not_raised(free_port) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port}"
    with zenoh.open(loopback_config(listen=[endpoint])) as session:
        with HandPoseClient(endpoint, "synth") as client:
            pub = session.declare_publisher(keys.poses_key("synth"))
            deadline = time.monotonic() + 5.0
            while client.stats.frames_malformed == 0 and time.monotonic() < deadline:
                pub.put(b"\xff\xff\xff not a frame")
                time.sleep(0.05)
            assert client.stats.frames_malformed >= 1
            assert client.latest() is None
            assert client.state is ConnectionState.DISCONNECTED  # no bridge token
