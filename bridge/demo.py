"""``handbridge demo [--seconds N]``: publisher, bridge and a live view on loopback, one process.

Replays the shipped two-hand recording (han2018 User 4, 120 Hz, looped, with occlusion bursts)
through a bridge on a free 127.0.0.1 port with the shipped models and that user's IK
calibration, and shows a terminal view
twice a second: rate, end-to-end and bridge latency, labeling accuracy against the replayed
ground truth, and each hand's state. ``--seconds N`` ends it after N seconds with a summary
(default 20; 0 runs until Ctrl-C). Nothing else needs to run, nothing leaves the machine.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from importlib import resources
from pathlib import Path

import zenoh

from .errors import HandbridgeError
from .evaluation.monitor import MonitorSummary, PoseMonitor
from .publisher import run_publisher
from .service import BridgeService, build_service
from .settings import BridgeSettings
from .sources import ReplayConfig, ReplaySource
from .zenoh_config import free_tcp_port, loopback_config

SOURCE_ID = "demo"


def demo_calibration() -> Path:
    """The shipped IK calibration of han2018 User 4 (the demo's user; see bridge/data)."""
    return Path(str(resources.files("bridge").joinpath("data/han2018_user4_ik_calibration.json")))


def demo_recordings() -> list[Path]:
    """The shipped recordings: left and right hand of han2018 User 4 (see bridge/data)."""
    return [Path(str(resources.files("bridge").joinpath(f"data/demo_{s}.trc")))
            for s in ("left", "right")]


def _line(s: MonitorSummary, elapsed: float, last: str) -> str:
    rate = s.frames_received / elapsed if elapsed > 0 else 0.0
    acc = f"{100 * s.frame_label_accuracy:6.2f} %" if s.frames_scored else "     - "
    return (f"{elapsed:6.1f} s  {rate:6.1f} Hz  e2e p50 {s.e2e_ms_p50:5.2f} ms "
            f"p99 {s.e2e_ms_p99:6.2f} ms  bridge p50 {s.bridge_ms_p50_tracking:5.2f} ms  "
            f"labels right {acc}  {last}")


def _hands(monitor: PoseMonitor) -> str:
    frame = monitor.last
    if frame is None:
        return "waiting for poses"
    return "  ".join(f"{h.side}: {h.state} ({int(h.marker_valid.sum())} markers)"
                     for h in frame.hands)


def run_demo(seconds: float, rate: float = 120.0, models_dir: str | None = None,
             out=sys.stdout) -> MonitorSummary:
    """Run the demo for `seconds` (0: until Ctrl-C); returns the final summary."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    settings = BridgeSettings(bridge_id="demo", sides=("left", "right"), models_dir=models_dir,
                              calibration=str(demo_calibration()))
    service: BridgeService = build_service(settings, loopback_config(listen=[endpoint]))
    source = ReplaySource.from_paths(demo_recordings(),
                                     ReplayConfig(loop=True, occlusion_bursts=True))
    stop = threading.Event()
    interactive = out.isatty()
    with service, zenoh.open(loopback_config(connect=[endpoint])) as session:
        monitor = PoseMonitor(session, SOURCE_ID)
        pub = threading.Thread(
            target=run_publisher, name="demo-publisher",
            args=(session, source, SOURCE_ID, rate),
            kwargs={"truth": True, "stop": stop, "wait_for_subscriber_s": 5.0}, daemon=True,
        )
        print(f"handbridge demo: {' + '.join(p.name for p in demo_recordings())} at {rate:g} Hz "
              f"with occlusion bursts, bridge on {endpoint}"
              + (f", {seconds:g} s" if seconds else ", Ctrl-C to stop"), file=out, flush=True)
        pub.start()
        t0 = time.monotonic()
        try:
            while not seconds or time.monotonic() - t0 < seconds:
                time.sleep(0.5)
                line = _line(monitor.summary(), time.monotonic() - t0, _hands(monitor))
                print(("\r" + line + "\x1b[K") if interactive else line, end="" if interactive
                      else "\n", file=out, flush=True)
        except KeyboardInterrupt:
            pass
        stop.set()
        pub.join(timeout=5.0)
        time.sleep(0.2)
        summary = monitor.summary()
        elapsed = time.monotonic() - t0
        monitor.close()
        counters = service.counters_dict()
    if interactive:
        print(file=out)
    print(_summary_text(summary, elapsed, counters), file=out, flush=True)
    return summary


def _summary_text(s: MonitorSummary, elapsed: float, counters: dict) -> str:
    states = ", ".join(f"{k} {v}" for k, v in sorted(s.states.items()))
    return "\n".join([
        "summary",
        f"  pose frames      {s.frames_received} in {elapsed:.1f} s "
        f"({s.frames_received / max(elapsed, 1e-9):.1f} Hz), bridge dropped "
        f"{counters.get('skipped', 0)}, malformed {counters.get('malformed', 0)}",
        f"  labels right     {s.frames_correct} / {s.frames_scored} frames "
        f"({100 * s.frame_label_accuracy:.2f} %)" if s.frames_scored else "  labels right     -",
        f"  end to end       p50 {s.e2e_ms_p50:.2f} ms, p99 {s.e2e_ms_p99:.2f} ms",
        f"  bridge per frame tracking p50 {s.bridge_ms_p50_tracking:.2f} ms, relabel p50 "
        f"{s.bridge_ms_p50_relabel:.2f} ms, all p99 {s.bridge_ms_p99:.2f} ms",
        f"  CNN calls        {counters.get('relabels', 0)}; hand states: {states}",
    ])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``handbridge demo``."""
    parser.add_argument("--seconds", type=float, default=20.0, metavar="N",
                        help="stop after N seconds with a summary (0: until Ctrl-C)")
    parser.add_argument("--rate", type=float, default=120.0, metavar="HZ", help="replay rate")
    parser.add_argument("--models", metavar="DIR", help="models folder (default: ./models)")


def run(args: argparse.Namespace) -> int:
    """``handbridge demo``."""
    try:
        run_demo(args.seconds, args.rate, args.models)
    except HandbridgeError as exc:
        print(f"handbridge demo: {exc}", file=sys.stderr)
        return 2
    return 0
