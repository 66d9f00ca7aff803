"""The commands as a user runs them: ``handbridge serve`` (signals, settings), ``demo``, ``bench``.

Tests that load the shipped ONNX models are skipped when models/ has none (a checkout before
the models are exported); CI has them.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import zenoh

from bridge.cpu_latency import read_cpuidle_driver
from bridge.cpus import cpu_split
from bridge.demo_data import demo_calibrations
from bridge.evaluation import soak
from bridge.evaluation.pipeline_bench import (
    default_data,
    query_counters,
    run_bench,
    wait_for_bridge,
)
from bridge.labeling.model import DEFAULT_MODELS
from bridge.realtime import process_policy
from bridge.zenoh_config import loopback_config

pytestmark = pytest.mark.zenoh
needs_models = pytest.mark.skipif(not (DEFAULT_MODELS / "palmp.onnx").exists(),
                                  reason="no exported models in models/")


def cli(*args):
    return [sys.executable, "-m", "bridge.cli", *args]


@needs_models
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_serve_shuts_down_cleanly_on_a_signal(free_port, sig):
    endpoint = f"tcp/127.0.0.1:{free_port}"
    proc = subprocess.Popen(cli("serve", "--listen", endpoint, "--bridge-id", "sig", "--no-ik"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with zenoh.open(loopback_config(connect=[endpoint])) as session:
            wait_for_bridge(session, "sig", 60.0, proc)
            realtime = query_counters(session, "sig")["realtime"]  # the default: SCHED_FIFO 1
            assert realtime == "SCHED_FIFO 1" or realtime.startswith("refused: "), realtime
            proc.send_signal(sig)
            _, err = proc.communicate(timeout=20)
            assert proc.returncode == 0, err
            assert "bridge stopped" in err
            time.sleep(0.5)
            gone = [r for r in session.liveliness().get("handtrack/v1/alive/bridge/sig",
                                                        timeout=1.0) if r.ok is not None]
            assert gone == []  # the liveliness token went with it
    finally:
        if proc.poll() is None:
            proc.kill()


@needs_models
def test_a_second_serve_on_a_taken_endpoint_exits_3(free_port, reference_labeler):
    from bridge.service import BridgeService
    from bridge.settings import BridgeSettings

    endpoint = f"tcp/127.0.0.1:{free_port}"
    with BridgeService(BridgeSettings(ik=False), loopback_config(listen=[endpoint]),
                       reference_labeler.label):
        proc = subprocess.run(cli("serve", "--listen", endpoint, "--no-ik", "--bridge-id", "b2"),
                              capture_output=True, text=True, timeout=60)
    assert proc.returncode == 3
    assert f"cannot open the Zenoh session (listen {endpoint})" in proc.stderr


def test_serve_rejects_bad_settings_before_loading_anything(tmp_path):
    bad = tmp_path / "bridge.json"
    bad.write_text(json.dumps({"queue_sise": 2}))
    proc = subprocess.run(cli("serve", "--settings", str(bad)), capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and "queue_sise" in proc.stderr


@needs_models
@pytest.mark.slow
def test_demo_runs_from_the_shipped_files_and_prints_a_summary(tmp_path):
    png = tmp_path / "last.png"
    proc = subprocess.run(cli("demo", "--seconds", "5", "--view-png", str(png)),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "summary" in out and "labels right" in out and "end to end" in out
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("labels right"))
    assert "-" not in line.split()[2:3], out
    right, scored = (int(x) for x in line.split()[2:5:2])
    assert scored > 100 and right / scored > 0.9
    assert png.read_bytes()[:4] == b"\x89PNG" and f"last pose frame  {png}" in out
    sched = next(ln for ln in out.splitlines() if ln.strip().startswith("scheduling"))
    assert "SCHED_FIFO 1" in sched or "refused: " in sched or "unsupported: " in sched, out
    # the bridge's default CPU latency request, held while the demo's frames flowed
    assert "CPU latency request held 0 us" in sched or "request refused: " in sched, out


@needs_models
def test_demo_hands_its_settings_file_to_the_bridge(tmp_path):
    bad = tmp_path / "bridge.json"
    bad.write_text('{"queue_size": 0}')
    proc = subprocess.run(cli("demo", "--seconds", "3", "--settings", str(bad)),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "queue_size" in proc.stderr, proc.stderr


@needs_models
@pytest.mark.slow
def test_demo_replays_ghosts_on_request():
    proc = subprocess.run(cli("demo", "--seconds", "3", "--ghosts", "2", "--ghost-life", "10"),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "2 ghost(s) a frame lasting 1-10 frames" in proc.stdout
    line = next(ln for ln in proc.stdout.splitlines() if ln.strip().startswith("labels right"))
    right, scored = (int(x) for x in line.split()[2:5:2])
    assert scored > 100 and right / scored > 0.5  # ghosts that last: about 85 % (docs/service.md)
    bad = subprocess.run(cli("demo", "--ghosts", "-1"), capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and "ghosts" in bad.stderr


@needs_models
@pytest.mark.slow
def test_bench_reports_the_documented_keys(tmp_path):
    settings = tmp_path / "bridge.json"
    settings.write_text('{"tracker": {"defer_confirmation": true}}')
    mine = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    report = run_bench(default_data(2), rate=120.0, hands=2, seconds=2.0, bursts=True,
                       sweep=False, progress=lambda *_: None,
                       calibrations=demo_calibrations(("left", "right")), per_frame=True,
                       resample=True, cpu_latency_us=50, settings=settings)
    assert report["resampled"] is True  # the publisher took --resample (a copy at 120 Hz)
    # the bridge took --cpu-latency-us (held as root, refused elsewhere) and --settings
    held = report["bridge_counters"]["cpu_latency"]
    assert held.startswith(("held 50 us", "refused: ")), held  # held: maybe without effect
    assert report["bridge_settings"] == str(settings)
    # the bridge and the publisher asked for SCHED_FIFO 1 (both got it, or neither); this
    # process keeps its own policy (run_bench asks nothing: handbridge bench does)
    assert report["realtime_priority"] == 1
    got = report["publisher_realtime"]
    assert report["bridge_counters"]["realtime"] == got
    assert got == "SCHED_FIFO 1" or got.startswith("refused: "), got
    assert report["subscriber_realtime"] == process_policy()
    counters = report["bridge_counters"]  # the fast pinky at frames 193-195: deferred relabels
    assert counters["deferred"] >= 3 or report["frames_sent"] < 197, counters
    assert 0 <= counters["deferred_overturned"] <= counters["deferred"]
    for key in ("frames_sent", "frames_received", "dropped", "frame_label_accuracy",
                "e2e_ms_p50", "e2e_ms_p99", "bridge_ms_p50_tracking", "bridge_ms_p50_relabel",
                "max_rate_hz_no_drops"):
        assert key in report, key
    assert report["frames_sent"] >= 150  # 240 due; a loaded machine restarts the schedule
    assert report["dropped"] == report["frames_sent"] - report["frames_received"]
    assert report["dropped"] >= 0 and report["marker_frames_seen"] <= report["frames_sent"]
    assert report["frame_label_accuracy"] > 0.85  # the acceptance number is the bench's
    assert 0 < report["e2e_ms_p50"] <= report["e2e_ms_p99"]
    frames = report["per_frame"]
    assert len(frames["e2e_ms"]) == len(frames["cnn"]) == report["frames_received"]
    assert abs(np.percentile(frames["e2e_ms"], 50) - report["e2e_ms_p50"]) < 1e-9
    parts = np.add(frames["wire_in_ms"], frames["bridge_ms"]) + frames["wire_out_ms"]
    np.testing.assert_allclose(parts, frames["e2e_ms"], rtol=0, atol=1e-9)  # the hops add up
    assert sum(frames["cnn"]) == report["frames_relabel"]
    stolen = report["machine"]["cpu_steal_fraction"]  # NaN (null in the JSON): not known
    assert 0.0 <= stolen <= 1.0 if os.path.exists("/proc/stat") else math.isnan(stolen)
    assert report["machine"]["cpuidle_driver"] == read_cpuidle_driver()
    split = cpu_split()
    if split is not None:  # the bridge had a core to itself; this thread got its own back
        assert report["cpu_affinity"] == {"bridge": sorted(split[0]),
                                          "publisher_and_subscriber": sorted(split[1])}
        assert os.sched_getaffinity(0) == mine



@needs_models
@pytest.mark.slow
def test_a_short_soak_samples_the_running_bridge(tmp_path):
    lines = []
    report = soak.soak(minutes=0.1, interval_s=2.0, rate=120.0, hands=2, realtime_priority=0,
                       progress=lines.append)
    samples = report["soak"]["samples"]
    assert 2 <= len(samples) <= 4, samples  # 6 s in intervals of 2 s (a stub of one is left)
    assert sum(s["frames_received"] for s in samples) <= report["frames_received"]
    assert sum(s["frames_received"] for s in samples) >= 0.8 * report["frames_received"]
    for s in samples:
        assert s["frames_received"] > 100 and s["bridge_published"] > 100
        assert s["bridge_malformed"] == 0 and 0 < s["e2e_ms_p50"] <= s["e2e_ms_p99"]
        if os.path.exists("/proc/self/status"):
            assert s["bridge_rss_mib"] > 50  # Python, numpy, ONNX Runtime, Pinocchio, Zenoh
            assert 0.01 < s["bridge_cpu_share"] < 2.0  # 120 frames a second, a core or two
    assert any("poses (bridge in" in ln for ln in lines)
    assert report["soak"]["interval_s"] == 2.0 and "rss_growth_mib_per_h" in report["soak"]
    out = tmp_path / "soak.json"
    assert soak.main(["--minutes", "0.05", "--interval-s", "1", "--rate", "120",
                      "--realtime-priority", "0", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["soak"]["samples"]  # strict JSON: NaN written as null


def test_bench_takes_exactly_the_documented_flags():
    from bridge.cli import build_parser

    argv = ["bench", "--data", "a.trc", "b.trc", "--rate", "240", "--hands", "2", "--seconds",
            "3", "--occlusion-bursts", "--json", "out.json"]
    args = build_parser(argv).parse_args(argv)
    assert (args.data, args.rate, args.hands, args.seconds, args.occlusion_bursts, args.json) == (
        ["a.trc", "b.trc"], 240.0, 2, 3.0, True, "out.json")
    assert (args.resample, args.cpu_latency_us, args.settings, args.realtime_priority) == (
        False, None, None, 1)  # the extras
    extra = build_parser(["bench"]).parse_args(["bench", "--resample", "--cpu-latency-us", "0",
                                                "--settings", "b.json",
                                                "--realtime-priority", "0"])
    assert (extra.resample, extra.cpu_latency_us, extra.settings, extra.realtime_priority) == (
        True, 0, "b.json", 0)
    with pytest.raises(SystemExit):
        build_parser(["bench", "--hands", "3"]).parse_args(["bench", "--hands", "3"])
