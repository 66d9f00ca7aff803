"""``handbridge bench``: publisher, bridge and subscriber as separate processes on loopback.

::

    handbridge bench [--data PATH ...] [--rate HZ] [--hands 1|2] [--seconds S]
                     [--occlusion-bursts] [--json OUT] [--resample] [--cpu-latency-us US]
                     [--settings FILE] [--realtime-priority N]

The bridge (``handbridge serve``) and the publisher (``handbridge publish --truth``) run as
subprocesses on a free 127.0.0.1 port; this process is the subscriber (``PoseMonitor``). The
replay runs S seconds at HZ (looped, with truth), then the rate is doubled for 2 s runs until
frames are dropped (up to 3840 Hz): the last rate without a drop is ``max_rate_hz_no_drops``
(0 when the main run dropped frames already). ``--resample`` (beyond the issue's interface)
interpolates the recordings to each run's rate (``handbridge publish --resample``): the hands
move at their recorded speed, as a tracker at that rate would see them; without it a 120 Hz
recording at 240 Hz is its frames at twice the speed. ``--cpu-latency-us US|off`` starts the
bridge with ``--cpu-latency-us US|off`` (``bridge.cpu_latency``; without it, the bridge's
default: 0 us while frames flow; the request holds for every core, the publisher's and this
process's too); ``--settings FILE`` starts it with that settings file
(``handbridge serve --settings``; the bench's hands and calibrations go on top).
``--realtime-priority N`` (default 1, 0: normal) is passed to the bridge and the publisher and
taken by this process before it opens Zenoh (``bridge.realtime``): each process on the path
wakes for its frame at once (docs/measurements.md, "Real-time priority"); the report names it
and what each process got (``realtime_priority``, ``publisher_realtime``,
``subscriber_realtime``: this process's threads when its session was open; the bridge's
``realtime`` counter). Default data: the shipped demo recording (han2018 User 4) with each
hand's shipped IK calibration (``bridge.demo_data``); with other data the bridge calibrates
each hand itself (``bridge.auto_calibration``).

On Linux with two or more cores the bridge gets the last core to itself and the publisher
and this process (its main thread and the Zenoh threads it starts) share the others
(``bridge.cpus``), as in a deployment where the tracker and the game engine are other machines
or other cores (``taskset -c N handbridge serve``): on the 2-core VM, three alternations of
240 Hz two-hand runs gave e2e p50 1.50-1.56 against 1.67-1.74 ms unpinned, and p99 3.9-4.1
against 4.2-8.5 ms.

JSON keys: ``frames_sent`` (marker frames the publisher put), ``marker_frames_seen`` (those
this process received: fewer when the publisher's Zenoh dropped some towards it),
``frames_received`` (pose frames),
``dropped`` (sent - received), ``frame_label_accuracy`` (fraction of scored frames in which
every visible marker of every hand is labeled right), ``e2e_ms_p50/p99`` (publish to pose
received), ``bridge_ms_p50_tracking`` / ``bridge_ms_p50_relabel`` (bridge time per frame, all
hands, receive to publish, for frames where every hand was tracked / some hand was not),
``max_rate_hz_no_drops``, ``max_rate_hz_capacity`` (1000 / mean bridge ms per frame: the rate
the worker could sustain if the machine gave it a core; an estimate, not a measurement),
``cpu_affinity`` (the cores of the bridge and of the others; null: not pinned), the bridge's
counters and the machine (``cpuidle_driver``: "none" where ``--cpu-latency-us`` cannot act;
``cpu_steal_fraction``: the share of all CPU time the hypervisor took during the main run,
``bridge.cpu_steal``; null where not known).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path
from typing import Any, NamedTuple

import zenoh

from ..cpu_latency import latency_arg, read_cpuidle_driver
from ..cpu_steal import read_cpu_times, steal_fraction
from ..cpus import pin_this_thread, start_on_own_core
from ..demo_data import calibration_flags, demo_calibrations, demo_recordings, demo_sides
from ..keys import alive_key, status_key
from ..realtime import DEFAULT_PRIORITY, process_policy, request_realtime
from ..realtime import add_argument as add_realtime_argument
from ..zenoh_config import free_tcp_port, loopback_config
from .monitor import PoseMonitor

SOURCE_ID = "bench"
BRIDGE_ID = "bench"
MAX_SWEEP_HZ = 3840.0
SWEEP_SECONDS = 2.0


def default_data(hands: int) -> list[Path]:
    """The shipped demo recording of each default side."""
    return demo_recordings(demo_sides(hands))


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "bridge.cli", *args]


def wait_for_bridge(session: zenoh.Session, bridge_id: str, timeout_s: float,
                    proc: subprocess.Popen | None = None) -> None:
    """Block until the bridge's liveliness token is up; raises RuntimeError on timeout/exit."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"the bridge exited with code {proc.returncode} before it was up")
        if any(r.ok is not None for r in session.liveliness().get(alive_key(bridge_id),
                                                                   timeout=0.5)):
            return
        time.sleep(0.1)
    raise RuntimeError(f"no bridge {bridge_id!r} after {timeout_s:.0f} s")


def query_counters(session: zenoh.Session, bridge_id: str) -> dict[str, Any]:
    """The bridge's full counters (the JSON attachment of its status reply); {} if none."""
    for reply in session.get(status_key(bridge_id), timeout=2.0):
        if reply.ok is not None and reply.ok.attachment is not None:
            return json.loads(reply.ok.attachment.to_bytes())
    return {}


class Watching(NamedTuple):
    """What a ``run_bench`` watcher sees while the main run's publisher runs."""

    monitor: PoseMonitor
    bridge_pid: int
    session: zenoh.Session
    done: Callable[[], bool]
    """Whether the publisher has finished (the watcher returns soon after)."""


class _Markers:
    """Counts the marker frames that reach this process."""

    def __init__(self, session: zenoh.Session) -> None:
        from ..keys import markers_key

        self.n = 0
        self._sub = session.declare_subscriber(markers_key(SOURCE_ID), self._on)

    def _on(self, _sample: zenoh.Sample) -> None:
        self.n += 1

    def close(self) -> None:
        self._sub.undeclare()


def publish(endpoints: list[str], data: list[Path], rate: float, seconds: float, bursts: bool,
            seed: int = 0, resample: bool = False,
            realtime_priority: int = DEFAULT_PRIORITY) -> tuple[int, str]:
    """Run ``handbridge publish`` to the end, connected to every endpoint (resample: the
    recordings interpolated to rate; realtime_priority: its ``--realtime-priority``); the
    frames it put (its last "sent N frames" line) and its scheduling (its "scheduling:"
    line), or RuntimeError when it fails.
    """
    frames = max(1, int(round(rate * seconds)))
    connect = [a for e in endpoints for a in ("--connect", e)]
    cmd = _cli("publish", *connect, "--source-id", SOURCE_ID, "--rate", f"{rate:g}",
               "--truth", "--loop", "--frames", str(frames), "--seed", str(seed),
               *(["--occlusion-bursts"] if bursts else []), *(["--resample"] if resample else []),
               "--realtime-priority", str(realtime_priority), *map(str, data))
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 60)
    counts = re.findall(r"sent (\d+) frames", done.stdout)
    if done.returncode != 0 or not counts:
        raise RuntimeError(f"handbridge publish failed ({done.returncode}): {done.stderr[-2000:]}")
    policy = re.search(r"^scheduling: (.*)$", done.stdout, re.MULTILINE)
    return int(counts[-1]), policy.group(1) if policy else "unknown"


def run_bench(data: list[Path], rate: float, hands: int, seconds: float, bursts: bool,
              sweep: bool = True, progress: Any = print,
              calibrations: dict[str, Path] | None = None,
              per_frame: bool = False, resample: bool = False,
              cpu_latency_us: int | str | None = None,
              settings: Path | None = None,
              realtime_priority: int = DEFAULT_PRIORITY,
              watch: Callable[[Watching], None] | None = None) -> dict[str, Any]:
    """The whole benchmark; returns the JSON report as a dict (resample: the recordings
    interpolated to each run's rate; cpu_latency_us: the bridge's ``--cpu-latency-us`` (None:
    its default);
    settings: its ``--settings`` file; realtime_priority: the ``--realtime-priority`` of the
    bridge and the publisher, 0: normal; this process keeps its policy, which ``handbridge
    bench`` sets before it opens Zenoh).

    watch: called in this thread while the main run's publisher runs in another, until it
    returns (``bridge.evaluation.soak`` samples the run with it); it should return once
    ``done()``.

    per_frame: also ``report["per_frame"]``, the main run's pose frames in arrival order:
    ``e2e_ms``, ``bridge_ms``, ``wire_in_ms``, ``wire_out_ms`` and ``cnn`` (some hand not
    tracked: a CNN call or another state), for ``bridge.evaluation.latency_plot``.
    """
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    # peers do not forward to each other: the publisher connects to the bridge and to us
    mine = f"tcp/127.0.0.1:{free_tcp_port()}"
    flags = calibration_flags(calibrations) if calibrations else []
    if cpu_latency_us is not None:
        flags += ["--cpu-latency-us", str(cpu_latency_us)]
    if settings is not None:
        flags += ["--settings", str(settings)]
    flags += ["--realtime-priority", str(realtime_priority)]
    # the bridge on a core of its own; this thread, its Zenoh session and the publishers it
    # starts on the others
    bridge, split, own_cores = start_on_own_core(lambda: subprocess.Popen(
        _cli("serve", "--listen", endpoint, "--bridge-id", BRIDGE_ID, "--hands", str(hands),
             *flags),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    ))
    try:
        with zenoh.open(loopback_config(listen=[mine], connect=[endpoint])) as session:
            subscriber_realtime = process_policy()  # handbridge bench asked before any Zenoh
            wait_for_bridge(session, BRIDGE_ID, 120.0, bridge)
            monitor, markers = PoseMonitor(session, SOURCE_ID), _Markers(session)
            time.sleep(0.3)
            progress(f"bench: {hands} hand(s) at {rate:g} Hz for {seconds:g} s"
                     + (" with occlusion bursts" if bursts else ""))
            before = read_cpu_times()
            def main_run() -> tuple[int, str]:
                return publish([endpoint, mine], data, rate, seconds, bursts,
                               resample=resample, realtime_priority=realtime_priority)

            if watch is None:  # this thread waits in the publisher's subprocess.run
                sent, publisher_realtime = main_run()
            else:
                with ThreadPoolExecutor(1) as pool:
                    job = pool.submit(main_run)
                    watch(Watching(monitor, bridge.pid, session, job.done))
                    sent, publisher_realtime = job.result()
            time.sleep(0.5)
            stolen = steal_fraction(before, read_cpu_times())
            main = monitor.summary()
            progress(f"  main run: sent {sent}, received {main.frames_received}"
                     + ("" if stolen is None else f", CPU time stolen by the host {stolen:.1%}"))
            frames = monitor.per_frame() if per_frame else None
            seen = markers.n
            counters = query_counters(session, BRIDGE_ID)
            max_rate = rate if sent - main.frames_received == 0 else 0.0
            sweep_log = []
            r = rate * 2
            while sweep and max_rate and r <= MAX_SWEEP_HZ:
                monitor.reset()
                time.sleep(SWEEP_SECONDS / 4)  # a silence: the bridge takes it as a restart
                swept, _ = publish([endpoint, mine], data, r, SWEEP_SECONDS, bursts, seed=1,
                                   resample=resample, realtime_priority=realtime_priority)
                time.sleep(0.3)
                got = monitor.summary().frames_received
                sweep_log.append({"rate_hz": r, "sent": swept, "received": got})
                progress(f"  sweep {r:g} Hz: sent {swept}, received {got}")
                if swept - got:
                    break
                max_rate, r = r, r * 2
            monitor.close()
            markers.close()
    finally:
        pin_this_thread(own_cores)
        bridge.send_signal(signal.SIGTERM)
        try:
            _, err = bridge.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            bridge.kill()
            _, err = bridge.communicate()
    if bridge.returncode not in (0, -signal.SIGTERM):
        raise RuntimeError(f"the bridge exited with {bridge.returncode}: {err[-2000:]}")
    report = {
        "frames_sent": sent,
        "marker_frames_seen": seen,
        "frames_received": main.frames_received,
        "dropped": sent - main.frames_received,
        **{k: v for k, v in asdict(main).items() if k not in ("frames_received",)},
        "max_rate_hz_no_drops": max_rate,
        "max_rate_hz_capacity": (1000.0 / main.bridge_ms_mean) if main.bridge_ms_mean > 0
        else float("nan"),
        "sweep": sweep_log,
        "cpu_affinity": ({"bridge": sorted(split[0]), "publisher_and_subscriber":
                          sorted(split[1])} if split else None),
        "rate_hz": rate,
        "hands": hands,
        "seconds": seconds,
        "occlusion_bursts": bursts,
        "resampled": resample,
        "cpu_latency_us": cpu_latency_us,
        "bridge_settings": None if settings is None else str(settings),
        "realtime_priority": realtime_priority,
        "publisher_realtime": publisher_realtime,
        "subscriber_realtime": subscriber_realtime,
        "data": [str(p) for p in data],
        "calibration": ({side: str(p) for side, p in calibrations.items()} if calibrations
                        else "auto"),
        "bridge_counters": counters,
        **({"per_frame": frames} if frames is not None else {}),
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "cpus": os.cpu_count(), "python": platform.python_version(),
                    "cpuidle_driver": read_cpuidle_driver(),
                    "cpu_steal_fraction": float("nan") if stolen is None else stolen},
    }
    return report


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``handbridge bench``: the issue's interface, and --resample, --cpu-latency-us,
    --settings and --realtime-priority.
    """
    parser.add_argument("--data", nargs="+", metavar="PATH",
                        help="recordings: one per hand (default: the shipped demo)")
    parser.add_argument("--rate", type=float, default=120.0, metavar="HZ",
                        help="replay rate (default 120)")
    parser.add_argument("--hands", type=int, choices=[1, 2], default=1,
                        help="hands per frame (default 1)")
    parser.add_argument("--seconds", type=float, default=10.0, metavar="S",
                        help="length of the main run (default 10)")
    parser.add_argument("--occlusion-bursts", action="store_true",
                        help="hide random markers for 5-60 frames, 3 bursts a second a hand")
    parser.add_argument("--json", metavar="OUT", help="write the report here")
    parser.add_argument("--resample", action="store_true",
                        help="interpolate the recordings to --rate (hands at their recorded "
                        "speed) instead of sending their frames at --rate")
    parser.add_argument("--cpu-latency-us", type=latency_arg, metavar="US|off",
                        help="the bridge's CPU latency request while frames flow: US "
                        "microseconds, or off (handbridge serve --cpu-latency-us; default: "
                        "its default, 0)")
    parser.add_argument("--settings", metavar="FILE",
                        help="the bridge's settings file (handbridge serve --settings)")
    add_realtime_argument(parser)


def run(args: argparse.Namespace) -> int:
    """``handbridge bench``: prints the report (and writes --json)."""
    data = [Path(p) for p in args.data] if args.data else default_data(args.hands)
    calibrations = None if args.data else demo_calibrations(demo_sides(args.hands))
    if len(data) != args.hands:
        print(f"handbridge bench: --hands {args.hands} needs {args.hands} recording(s), "
              f"got {len(data)}", file=sys.stderr)
        return 2
    if not (args.rate > 0 and args.seconds > 0):
        print("handbridge bench: --rate and --seconds must be positive", file=sys.stderr)
        return 2
    request_realtime(args.realtime_priority)  # this process: before its Zenoh threads start
    try:
        report = run_bench(data, args.rate, args.hands, args.seconds, args.occlusion_bursts,
                           calibrations=calibrations, resample=args.resample,
                           cpu_latency_us=args.cpu_latency_us,
                           settings=Path(args.settings) if args.settings else None,
                           realtime_priority=args.realtime_priority)
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        print(f"handbridge bench: {exc}", file=sys.stderr)
        return 1
    text = json.dumps(json_safe(report), indent=2, default=str)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0


def json_safe(value: Any) -> Any:
    """NaN (nothing measured) as null: strict JSON."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_safe(v) for v in value]
    return value
