"""Service helpers that need no Zenoh session (the service itself: tests/integration)."""

from __future__ import annotations

import configparser
import logging
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from bridge.service import BridgeService, _CnnShare
from bridge.settings import BridgeSettings


def test_the_cnn_share_is_reported_only_when_a_window_is_full_and_above_the_limit():
    share = _CnnShare(window=10, limit=0.2)
    assert [share.add(1) for _ in range(9)] == [None] * 9
    assert share.add(0) == (0.9, 0.0)  # 9 of 10 frames called the CNN
    calm = [share.add(1 if k < 2 else 0) for k in range(10)]
    assert calm == [None] * 10  # 2 of 10: at the limit, not above
    assert [share.add(3) for _ in range(10)][-1] == (1.0, 0.0)  # calls, not their number
    ghosts = [share.add(1, unlabeled_points=2 if k < 7 else 0) for k in range(10)]
    assert ghosts[-1] == (1.0, 0.7)  # and the frames with points no hand labeled
    assert [share.add(1) for _ in range(5)] == [None] * 5
    share.restart()  # those five are forgotten
    assert [share.add(0) for _ in range(10)] == [None] * 10


def test_frames_while_a_hand_calibrates_itself_do_not_count_towards_the_cnn_share(caplog):
    """The population default's high share (before the hand's own calibration) must not end
    up in a window that blames the calibration the hand has just got.
    """
    def never(*args, **kwargs):
        raise AssertionError("no labeling here")

    class Calibrating:
        now = True

        def calibrating(self):
            return self.now

    service = BridgeService(BridgeSettings(), zenoh.Config(), never, warm_up=False)
    service.pipeline, service._cnn_share = Calibrating(), _CnnShare(window=10, limit=0.2)
    with caplog.at_level(logging.WARNING, logger="bridge.service"):
        for _ in range(25):
            service._watch_cnn_share(1, 0)  # on the default: the CNN every frame
        service.pipeline.now = False
        for k in range(10):
            service._watch_cnn_share(1 if k < 2 else 0, 0)  # own calibration: 2 of 10
        assert not caplog.records
        for _ in range(10):
            service._watch_cnn_share(1, 0)  # and then the CNN every frame again
    assert len(caplog.records) == 1 and "100 % of the last 10 frames" in caplog.text


def test_a_high_cnn_share_is_put_down_to_ghosts_or_to_the_calibration(caplog):
    def never(*args, **kwargs):
        raise AssertionError("no labeling here")

    service = BridgeService(BridgeSettings(), zenoh.Config(), never, warm_up=False)
    with caplog.at_level(logging.WARNING, logger="bridge.service"):
        service._warn_cnn_share(0.4, 0.9)
        service._warn = type(service._warn)(0.0)  # a fresh rate limit for the second line
        service._warn_cnn_share(0.4, 0.1)
    ghosts, calibration = (r.getMessage() for r in caplog.records)
    assert "ghosts or reflections" in ghosts and "90 %" in ghosts
    assert "calibrate" in calibration and "ghosts" not in calibration


class _Sample:
    """What BridgeService._on_sample reads of a zenoh.Sample."""

    def __init__(self, payload: bytes) -> None:
        self.payload, self.key_expr, self._bytes = self, "handtrack/v1/markers/s", payload

    def to_bytes(self) -> bytes:
        return self._bytes


def test_the_cpu_latency_request_is_held_while_frames_flow(tmp_path, monkeypatch):
    import functools
    import struct
    import time

    import numpy as np

    from bridge import service as service_module
    from bridge.cpu_latency import CpuLatencyRequest
    from bridge.wire.convert import encode_marker_frame
    from bridge.zenoh_config import free_tcp_port, loopback_config

    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    driver = tmp_path / "current_driver"  # a kernel whose idle states obey the request
    driver.write_text("acpi_idle\n")
    monkeypatch.setattr(service_module, "CpuLatencyRequest",
                        functools.partial(CpuLatencyRequest, device=str(device),
                                          cpuidle_driver=str(driver)))
    monkeypatch.setattr(service_module, "IDLE_RELEASE_S", 0.3)
    assert BridgeService(BridgeSettings(cpu_latency_us=None), zenoh.Config(), print,
                         warm_up=False).counters_dict()["cpu_latency"] == "off"
    conf = loopback_config(listen=[f"tcp/127.0.0.1:{free_tcp_port()}"])
    service = BridgeService(BridgeSettings(), conf, print, warm_up=False)  # the default: 0 us

    def state() -> str:
        return service.counters_dict()["cpu_latency"]

    def frame(n: int) -> _Sample:  # no points: a frame that needs no labeler
        return _Sample(encode_marker_frame(np.zeros((0, 3)), "s", n, n * 4_000_000))

    with service:
        service._on_sample(_Sample(b"garbage"))
        assert state() == "not held"  # a malformed payload is no stream
        service._on_sample(frame(1))
        assert state() == "held 0 us" and struct.unpack("=i", device.read_bytes()) == (0,)
        deadline = time.monotonic() + 5.0
        while state() != "released" and time.monotonic() < deadline:
            time.sleep(0.05)
        assert state() == "released"  # 0.3 s without a frame
        service._on_sample(frame(2))
        assert state() == "held 0 us"
    assert state() == "released"
    assert service.counters.received == 3 and service.counters.malformed == 1


def test_a_refused_cpu_latency_request_is_not_asked_again(tmp_path, monkeypatch):
    import functools

    import numpy as np

    from bridge import service as service_module
    from bridge.cpu_latency import CpuLatencyRequest
    from bridge.wire.convert import encode_marker_frame

    opened = []
    monkeypatch.setattr(service_module, "CpuLatencyRequest",
                        functools.partial(CpuLatencyRequest, device=str(tmp_path / "none")))
    service = BridgeService(BridgeSettings(), zenoh.Config(), print, warm_up=False)
    real_hold = service.cpu_latency.hold
    monkeypatch.setattr(service.cpu_latency, "hold", lambda: opened.append(1) or real_hold())
    for n in (1, 2):  # not started: the frames only queue
        service._on_sample(_Sample(encode_marker_frame(np.zeros((0, 3)), "s", n, n)))
    assert len(opened) == 1 and service.counters_dict()["cpu_latency"].startswith("refused")


def test_the_status_says_where_the_shape_arithmetic_runs():
    from bridge.tracking.tracker import TrackerConfig, shape_backend

    default = BridgeService(BridgeSettings(), zenoh.Config(), print, warm_up=False)
    assert default.counters_dict()["shape_backend"] == shape_backend(TrackerConfig())
    python = BridgeService(BridgeSettings(tracker=TrackerConfig(backend="python")),
                           zenoh.Config(), print, warm_up=False)
    assert python.counters_dict()["shape_backend"] == "python"


def test_the_status_says_where_the_labelers_views_run(monkeypatch):
    from bridge.labeling import compiled

    service = BridgeService(BridgeSettings(), zenoh.Config(), print, warm_up=False)
    built = "python" if compiled.kernel is None else "compiled"
    assert service.counters_dict()["view_backend"] == built
    monkeypatch.setattr(compiled, "kernel", None)
    assert service.counters_dict()["view_backend"] == "python"


def test_serve_flags_override_the_settings_file(tmp_path):
    from bridge.cli import build_parser
    from bridge.service import settings_from_args

    path = tmp_path / "bridge.json"
    path.write_text('{"bridge_id": "lab", "method": "pca", "cpu_latency_us": 50, '
                    '"realtime_priority": 7}')
    argv = ["serve", "--settings", str(path), "--method", "multi", "--hands", "2",
            "--cpu-latency-us", "0"]
    s = settings_from_args(build_parser(argv).parse_args(argv))
    assert (s.bridge_id, s.method, s.sides, s.cpu_latency_us, s.realtime_priority) == (
        "lab", "multi", ("left", "right"), 0, 7)  # no --realtime-priority: the file's
    argv += ["--realtime-priority", "0"]
    assert settings_from_args(build_parser(argv).parse_args(argv)).realtime_priority == 0
    plain = settings_from_args(build_parser(["serve"]).parse_args(["serve"]))
    assert plain.cpu_latency_us == 0 and plain.sides == ("right",)
    off = ["serve", "--settings", str(path), "--cpu-latency-us", "off"]
    assert settings_from_args(build_parser(off).parse_args(off)).cpu_latency_us is None
    assert plain.realtime_priority == 1


def test_a_session_that_cannot_open_is_named_by_its_flags():
    import argparse

    from bridge.service import _endpoints_text

    args = argparse.Namespace(listen=[], connect=["tcp/10.0.0.2:7447"], config=None,
                              mode="client")
    assert _endpoints_text(args) == "connect tcp/10.0.0.2:7447; mode client"
    args = argparse.Namespace(listen=["tcp/0.0.0.0:7447"], connect=[], config="z.json5",
                              mode=None)
    assert _endpoints_text(args) == "listen tcp/0.0.0.0:7447; config z.json5"
    assert _endpoints_text(argparse.Namespace()) == "listen tcp/127.0.0.1:7447 (the default)"


UNIT = Path(__file__).resolve().parents[1] / "docs" / "deploy" / "handbridge.service"


def _unit_service_section() -> dict[str, str]:
    parser = configparser.ConfigParser(interpolation=None, strict=True)
    parser.optionxform = str  # systemd's keys are case-sensitive
    parser.read_string(UNIT.read_text())
    return dict(parser["Service"])


def test_the_shipped_systemd_unit_serves_with_flags_serve_accepts_and_real_time_rights():
    from bridge.cli import build_parser
    from bridge.service import settings_from_args

    service = _unit_service_section()
    argv = shlex.split(service["ExecStart"])
    assert Path(argv[0]).name == "handbridge" and argv[1] == "serve"
    args = build_parser(argv[1:]).parse_args(argv[1:])  # exits 2 on a flag serve lacks
    settings = settings_from_args(args)
    assert settings.sides == ("left", "right") and settings.realtime_priority >= 1
    assert service["User"] != "root"
    assert "CAP_SYS_NICE" in service["AmbientCapabilities"].split()  # SCHED_FIFO (realtime)
    assert service["KillSignal"] == "SIGTERM"  # the clean shutdown
    assert set(service["RestartPreventExitStatus"].split()) == {"2", "3"}  # serve's exit codes


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="no systemd-analyze")
def test_systemd_accepts_the_shipped_unit(tmp_path):
    handbridge = Path(sys.executable).with_name("handbridge")
    if not handbridge.exists():
        pytest.skip("no handbridge command beside this Python")
    unit = tmp_path / "handbridge.service"  # the ExecStart path must exist to verify
    unit.write_text(UNIT.read_text().replace("/opt/handbridge/.venv/bin/handbridge",
                                             str(handbridge)))
    done = subprocess.run(["systemd-analyze", "verify", str(unit)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0 and not done.stderr.strip(), done.stderr  # it warns, rc 0
