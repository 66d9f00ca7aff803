"""``handbridge demo [--seconds N]``: publisher, bridge and a live view on loopback.

Replays the shipped two-hand recording (han2018 User 4, 120 Hz, looped, with occlusion bursts)
through a bridge (``handbridge serve`` as a child process) on a free 127.0.0.1 port with the
shipped models and each hand's IK calibration, and shows a terminal view
twice a second: rate, end-to-end and bridge latency, labeling accuracy against the replayed
ground truth, and each hand's state. ``--seconds N`` ends it after N seconds with a summary
(default 20; 0 runs until Ctrl-C). ``--ghosts G`` adds the publisher's ghost points (new every
frame, or lasting 1-N frames with ``--ghost-life N``). ``--view`` adds a live 3D view of the
poses in a window and ``--view-png FILE`` draws the last pose frame into a PNG at the end
(``bridge.viewer``, matplotlib: the ``plots`` extra). Nothing else needs to run, nothing
leaves the machine.
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from typing import IO

import zenoh

from .cpus import pin_this_thread, start_on_own_core
from .demo_data import calibration_flags, demo_calibrations, demo_recordings
from .errors import HandbridgeError
from .evaluation.monitor import MonitorSummary, PoseMonitor
from .evaluation.pipeline_bench import query_counters, wait_for_bridge
from .publisher import run_publisher
from .sources import ReplayConfig, ReplaySource
from .wire.convert import PoseFrame
from .zenoh_config import free_tcp_port, loopback_config

SOURCE_ID = "demo"
BRIDGE_ID = "demo"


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


def _start_bridge(endpoint: str, models_dir: str | None, log: IO[str],
                  settings: str | None = None) -> subprocess.Popen:
    """``handbridge serve`` for both hands on endpoint, as a child process (settings: its
    ``--settings`` file, under the demo's hands and calibrations).
    """
    cmd = [sys.executable, "-m", "bridge.cli", "serve", "--listen", endpoint, "--bridge-id",
           BRIDGE_ID, "--hands", "2", *calibration_flags(demo_calibrations())]
    if models_dir:
        cmd += ["--models", models_dir]
    if settings:
        cmd += ["--settings", settings]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, text=True)


def _stop_bridge(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def run_demo(seconds: float, rate: float = 120.0, models_dir: str | None = None,
             out: IO[str] = sys.stdout, view: bool = False,
             view_png: str | None = None, ghosts: int = 0,
             ghost_life: int = 1, settings: str | None = None) -> MonitorSummary:
    """Run the demo for `seconds` (0: until Ctrl-C); returns the final summary. view: a live
    3D window of the poses; view_png: the last pose frame drawn into this PNG file; ghosts,
    ghost_life: the publisher's ghost points a frame and how many frames each lasts at most;
    settings: the bridge's settings file (``handbridge serve --settings``).

    The bridge runs as a child process (``handbridge serve``), on a core of its own where
    there are two or more (``bridge.cpus``), so that its timing is not shared with the
    publisher and the scoring view, which run here on the other cores.
    """
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    source = ReplaySource.from_paths(demo_recordings(),
                                     ReplayConfig(loop=True, occlusion_bursts=True,
                                                  ghosts=ghosts, ghost_life_frames=ghost_life))
    stop = threading.Event()
    interactive = out.isatty()
    with tempfile.TemporaryFile("w+") as log:
        bridge, _, own_cores = start_on_own_core(lambda: _start_bridge(endpoint, models_dir,
                                                                      log, settings))
        try:
            with zenoh.open(loopback_config(connect=[endpoint])) as session:
                try:
                    wait_for_bridge(session, BRIDGE_ID, 120.0, bridge)
                except RuntimeError as exc:
                    log.seek(0)
                    last = (log.read().strip().splitlines() or [""])[-1]
                    raise HandbridgeError(f"{exc}: {last}") from None
                summary, elapsed, counters, last = _show(session, source, rate, seconds, stop,
                                                         out, interactive, endpoint, view)
        finally:
            stop.set()
            _stop_bridge(bridge)
            pin_this_thread(own_cores)
    if interactive:
        print(file=out)
    print(_summary_text(summary, elapsed, counters), file=out, flush=True)
    if view_png and last is not None:
        from .viewer import save_png

        print(f"  last pose frame  {save_png(last, view_png)}", file=out, flush=True)
    return summary


def _show(session: zenoh.Session, source: ReplaySource, rate: float, seconds: float,
          stop: threading.Event, out: IO[str], interactive: bool, endpoint: str,
          view: bool = False) -> tuple[MonitorSummary, float, dict, PoseFrame | None]:
    """Publish and show until the time is up (or Ctrl-C); the summary, the bridge counters and
    the last pose frame.
    """
    monitor = PoseMonitor(session, SOURCE_ID)
    wait = _window(monitor) if view else time.sleep
    pub = threading.Thread(
        target=run_publisher, name="demo-publisher", args=(session, source, SOURCE_ID, rate),
        kwargs={"truth": True, "stop": stop, "wait_for_subscriber_s": 5.0}, daemon=True,
    )
    g = source.config.ghosts
    ghosts = (f", {g} ghost(s) a frame" + (f" lasting 1-{source.config.ghost_life_frames} frames"
                                            if source.config.ghost_life_frames > 1 else "")
              if g else "")
    print(f"handbridge demo: {' + '.join(p.name for p in demo_recordings())} at {rate:g} Hz "
          f"with occlusion bursts{ghosts}, bridge on {endpoint}"
          + (f", {seconds:g} s" if seconds else ", Ctrl-C to stop"), file=out, flush=True)
    pub.start()
    t0 = time.monotonic()
    try:
        while not seconds or time.monotonic() - t0 < seconds:
            wait(0.5)
            line = _line(monitor.summary(), time.monotonic() - t0, _hands(monitor))
            print(("\r" + line + "\x1b[K") if interactive else line,
                  end="" if interactive else "\n", file=out, flush=True)
    except KeyboardInterrupt:
        pass
    stop.set()
    pub.join(timeout=5.0)
    time.sleep(0.2)
    summary, elapsed, last = monitor.summary(), time.monotonic() - t0, monitor.last
    monitor.close()
    return summary, elapsed, query_counters(session, BRIDGE_ID), last


def _window(monitor: PoseMonitor) -> Callable[[float], None]:
    """A live 3D window of the monitor's latest poses; returns the wait that keeps it drawn
    (about 10 redraws a second) in place of ``time.sleep``.
    """
    import matplotlib.pyplot as plt

    from .viewer import HandView

    plt.ion()
    view = HandView()

    def wait(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if monitor.last is not None:
                view.draw(monitor.last)
            plt.pause(0.1)

    return wait


def _summary_text(s: MonitorSummary, elapsed: float, counters: dict) -> str:
    states = ", ".join(f"{k} {v}" for k, v in sorted(s.states.items()))
    bridge = (f"bridge dropped {counters.get('skipped', 0)}, malformed "
              f"{counters.get('malformed', 0)}" if counters else "bridge counters unavailable")
    accuracy = (f"{s.frames_correct} / {s.frames_scored} frames "
                f"({100 * s.frame_label_accuracy:.2f} %)" if s.frames_scored else "-")
    return "\n".join([
        "summary",
        f"  pose frames      {s.frames_received} in {elapsed:.1f} s "
        f"({s.frames_received / max(elapsed, 1e-9):.1f} Hz), {bridge}",
        f"  labels right     {accuracy}",
        f"  end to end       p50 {s.e2e_ms_p50:.2f} ms, p99 {s.e2e_ms_p99:.2f} ms",
        f"  bridge per frame tracking p50 {s.bridge_ms_p50_tracking:.2f} ms, relabel p50 "
        f"{s.bridge_ms_p50_relabel:.2f} ms, all p99 {s.bridge_ms_p99:.2f} ms",
        f"  hand states      {states}"
        + (f"; CNN calls {counters['relabels']}" if "relabels" in counters else ""),
        f"  scheduling       {counters.get('realtime', 'unknown')} (the bridge's threads); "
        f"CPU latency request {counters.get('cpu_latency', 'unknown')}",
    ])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``handbridge demo``."""
    parser.add_argument("--seconds", type=float, default=20.0, metavar="N",
                        help="stop after N seconds with a summary (0: until Ctrl-C)")
    parser.add_argument("--rate", type=float, default=120.0, metavar="HZ", help="replay rate")
    parser.add_argument("--models", metavar="DIR",
                        help="models folder (default: the shipped models)")
    parser.add_argument("--ghosts", type=int, default=0, metavar="G",
                        help="ghost points a frame (the publisher's; default 0)")
    parser.add_argument("--ghost-life", type=int, default=1, metavar="N",
                        help="each ghost lasts 1-N frames (default 1: new every frame)")
    parser.add_argument("--settings", metavar="FILE",
                        help="the bridge's settings file (handbridge serve --settings), e.g. "
                        "docs/bench/low_latency.json")
    parser.add_argument("--view", action="store_true",
                        help="a live 3D view of the poses in a window (matplotlib)")
    parser.add_argument("--view-png", metavar="FILE",
                        help="draw the last pose frame into this PNG at the end (matplotlib)")


def run(args: argparse.Namespace) -> int:
    """``handbridge demo``."""
    if args.view or args.view_png:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            print("handbridge demo: --view and --view-png need matplotlib "
                  "(pip install 'handbridge[plots]')", file=sys.stderr)
            return 2
    try:
        run_demo(args.seconds, args.rate, args.models, view=args.view, view_png=args.view_png,
                 ghosts=args.ghosts, ghost_life=args.ghost_life, settings=args.settings)
    except HandbridgeError as exc:
        print(f"handbridge demo: {exc}", file=sys.stderr)
        return 2
    return 0
