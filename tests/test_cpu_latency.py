"""CpuLatencyRequest: held on a writable device, refused (and said why) elsewhere."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from bridge.cpu_latency import CpuLatencyRequest


def test_the_request_is_written_and_held_until_released(tmp_path: Path) -> None:
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    with CpuLatencyRequest(20, str(device)) as req:
        assert req.held and req.state == "held 20 us"
        assert req.hold()  # holding twice keeps the one request
        assert struct.unpack("=i", device.read_bytes()) == (20,)
    assert not req.held and req.state == "released"
    req.release()  # idempotent


def test_a_device_that_cannot_be_opened_is_refused_with_the_reason(tmp_path: Path,
                                                                    caplog) -> None:
    req = CpuLatencyRequest(0, str(tmp_path / "missing" / "cpu_dma_latency"))
    assert not req.hold() and not req.held
    assert req.state.startswith("refused: No such file or directory")
    assert "running without it" in caplog.text
    req.release()


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
def test_a_device_that_opens_but_takes_no_write_is_refused_and_closed() -> None:
    req = CpuLatencyRequest(0, "/dev/full")  # opens for writing, every write fails (ENOSPC)
    assert not req.hold() and not req.held
    assert req.state.startswith("refused: No space left on device")


@pytest.mark.parametrize("bad", [-1, 2**31, 1.5, "0", True])
def test_a_bad_value_is_refused(bad) -> None:
    with pytest.raises(ValueError, match="microseconds"):
        CpuLatencyRequest(bad)
