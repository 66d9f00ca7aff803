"""NatNet without hardware: frame conversion, queueing, timeouts, the missing package."""

from __future__ import annotations

import sys
import threading
from types import SimpleNamespace

import numpy as np
import pytest

from bridge.errors import SourceError
from bridge.sources import MarkerSource
from bridge.sources.natnet import NatNetSource, source_frame_from_natnet

natnet = pytest.importorskip("natnet")


def _frame(number: int, markers: list, stamp: float = 1.5, unlabeled=None) -> SimpleNamespace:
    return SimpleNamespace(
        prefix=natnet.FramePrefix(number),
        labeled_markers=markers,
        unlabeled_marker_pos=unlabeled,
        suffix=SimpleNamespace(timestamp=stamp),
    )


def _marker(i: int, pos, param: int = 0x10) -> object:
    # the package's own class: NatNet >= 3 fields (id, pos, size, param, residual)
    return natnet.LabeledMarker(i, pos, 0.014, param, 0.0001)


def test_conversion_to_mm_skips_occluded_and_non_finite() -> None:
    f = _frame(
        41,
        [
            _marker(1, (0.1, 0.2, 0.3)),
            _marker(2, (1.0, 1.0, 1.0), param=0x01),
            _marker(3, (0.5, float("nan"), 0.0)),
            _marker(65537, (-0.25, 0.0, 2.0), 0x04),
        ],
    )
    sf = source_frame_from_natnet(f)
    np.testing.assert_allclose(sf.points_mm, [[100, 200, 300], [-250, 0, 2000]])
    assert sf.marker_ids.tolist() == [1, 65537]
    assert sf.frame_number == 41 and sf.timestamp_ns == 1_500_000_000
    assert sf.truth_labels is None and sf.truth_hand is None


def test_old_servers_point_cloud_and_empty_frames() -> None:
    sf = source_frame_from_natnet(_frame(1, None, unlabeled=[(1.0, 2.0, 3.0)]), unit_to_mm=1.0)
    np.testing.assert_array_equal(sf.points_mm, [[1, 2, 3]])
    assert sf.marker_ids is None
    empty = source_frame_from_natnet(_frame(2, []))
    assert empty.points_mm.shape == (0, 3)


class FakeClient:
    """Stands in for natnet.NatNetClient: the same event, connect, run_async, shutdown."""

    def __init__(self, fail: Exception | None = None) -> None:
        self.on_data_frame_received_event = natnet.Event()
        self.fail, self.running, self.shut = fail, False, False

    def connect(self, timeout: float) -> None:
        if self.fail:
            raise self.fail

    def run_async(self) -> None:
        self.running = True

    def shutdown(self) -> None:
        self.shut = True

    def deliver(self, frame) -> None:
        self.on_data_frame_received_event.call(frame)


def test_frames_flow_and_the_oldest_is_dropped_when_behind() -> None:
    client = FakeClient()
    src = NatNetSource("10.0.0.1", client=client, queue_frames=2)
    assert isinstance(src, MarkerSource) and src.self_paced and client.running
    for n in range(5):
        client.deliver(_frame(n, [_marker(1, (0.0, 0.0, 0.001 * n))]))
    it = iter(src)
    assert [next(it).frame_number for _ in range(2)] == [3, 4]
    assert src.dropped == 3
    threading.Timer(0.1, client.deliver, args=(_frame(9, []),)).start()
    assert next(it).frame_number == 9
    src.close()
    assert client.shut and list(it) == []


def test_stall_raises() -> None:
    src = NatNetSource("10.0.0.1", client=FakeClient(), stall_timeout_s=0.4)
    with pytest.raises(SourceError, match="no frame from NatNet server 10.0.0.1"):
        next(iter(src))


@pytest.mark.parametrize("fail,match", [(TimeoutError(), "did not answer within"),
                                        (OSError("no route"), "no route")])  # fmt: skip
def test_connection_failures(fail: Exception, match: str) -> None:
    client = FakeClient(fail)
    with pytest.raises(SourceError, match=match):
        NatNetSource("10.0.0.1", client=client)
    assert client.shut


def test_real_client_times_out_without_a_server() -> None:
    # unicast to a loopback port where nothing answers: the package's own timeout path
    with pytest.raises(SourceError, match="did not answer"):
        NatNetSource("127.0.0.1", multicast=False, connect_timeout_s=0.3)


def test_a_local_address_not_on_this_machine_is_named() -> None:
    # 192.0.2.0/24 is TEST-NET-1: never a local address
    with pytest.raises(SourceError, match="--natnet-local 192.0.2.7 is not an address of this"):
        NatNetSource("10.0.0.1", local_ip="192.0.2.7", client=FakeClient())


def test_missing_package(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "natnet", None)
    with pytest.raises(SourceError, match=r"pip install 'handbridge\[natnet\]'"):
        NatNetSource("10.0.0.1")
