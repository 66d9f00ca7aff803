"""CpuLatencyRequest: held on a writable device, refused (and said why) elsewhere."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from bridge.cpu_latency import CpuLatencyRequest, read_cpuidle_driver


def test_the_request_is_written_and_held_until_released(tmp_path: Path) -> None:
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    driver = tmp_path / "current_driver"
    driver.write_text("intel_idle\n")
    with CpuLatencyRequest(20, str(device), str(driver)) as req:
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


def test_the_cpuidle_driver_is_read_from_sysfs_and_none_when_unreadable(tmp_path: Path) -> None:
    path = tmp_path / "current_driver"
    path.write_text("haltpoll\n")
    assert read_cpuidle_driver(str(path)) == "haltpoll"
    assert read_cpuidle_driver(str(tmp_path / "missing")) is None


@pytest.mark.parametrize("driver, note", [("none\n", True), ("haltpoll\n", False), (None, False)])
def test_a_kernel_without_cpuidle_driver_holds_the_request_without_effect(tmp_path: Path, caplog,
                                                                         driver, note) -> None:
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    path = tmp_path / "current_driver"  # None: the file is missing, nothing is known
    if driver is not None:
        path.write_text(driver)
    with CpuLatencyRequest(0, str(device), str(path)) as req:
        assert req.held
        assert req.state == ("held 0 us (no effect: no cpuidle driver)" if note else "held 0 us")
        assert ("idle cores halt regardless" in caplog.text) == note


def test_the_flag_takes_microseconds_or_off():
    import argparse

    from bridge.cpu_latency import OFF, latency_arg

    assert latency_arg("0") == 0 and latency_arg("50") == 50 and latency_arg("off") == OFF
    for bad in ("-1", "2.5", "none", ""):
        with pytest.raises(argparse.ArgumentTypeError, match="microseconds"):
            latency_arg(bad)


def test_holding_again_after_a_release_keeps_the_state_and_logs_once(tmp_path: Path,
                                                                      caplog) -> None:
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    driver = tmp_path / "current_driver"
    driver.write_text("none\n")
    req = CpuLatencyRequest(0, str(device), str(driver))
    for _ in range(3):  # a stream, a pause, a stream ...
        assert req.hold() and req.state == "held 0 us (no effect: no cpuidle driver)"
        req.release()
        assert req.state == "released" and not req.held
    assert caplog.text.count("idle cores halt regardless") == 1
