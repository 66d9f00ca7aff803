"""A long bench run: whether the bridge holds its latency, accuracy and memory for minutes.

::

    python -m bridge.evaluation.soak [--minutes M] [--interval-s S] [--rate HZ]
                                     [--hands 1|2] [--realtime-priority N]
                                     [--json OUT] [--out PNG]

``handbridge bench``'s main run (``run_bench``: publisher, bridge and subscriber as separate
processes on loopback, the shipped demo recording looped with occlusion bursts and each hand's
shipped calibration, no rate sweep) for M minutes (default 10). Every S seconds (default 30)
it prints that interval: pose frames received, the bridge's frames in, out and skipped (its
status counters), frames fully right, e2e p50 / p99 (ms, publisher send to pose received)
and the bridge's resident memory (RSS, MiB, ``/proc/<pid>/status``) and CPU time over the
interval's wall time (user and system, all its threads; 1.0 is one core busy;
``/proc/<pid>/stat``): Linux only, elsewhere none.

At the end: the RSS growth (MiB per hour, the least-squares line through the samples after
the first, which holds the warm-up), the mean CPU share, the range of the intervals' p99 and
accuracy, the whole run's bench report with the samples under ``soak`` (``--json``), and three
panels over time (``--out``; needs the 'plots' extra): the RSS, the e2e p50 and p99 with issue
4's 2.5 ms, and the share of frames fully right.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..demo_data import demo_calibrations, demo_sides
from ..realtime import add_argument as add_realtime_argument
from ..realtime import request_realtime
from .latency_plot import TARGET_MS
from .monitor import Mark
from .pipeline_bench import (
    BRIDGE_ID,
    Watching,
    default_data,
    json_safe,
    query_counters,
    run_bench,
)

POLL_S = 0.2
"""How often the watcher looks whether the publisher is done."""
BRIDGE_COUNTERS = ("received", "published", "skipped", "malformed")


def rss_mib(pid: int) -> float | None:
    """Resident memory of process pid in MiB (``VmRSS``); None where it cannot be read."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    for line in text.splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0  # kB
    return None


def cpu_seconds(pid: int) -> float | None:
    """CPU time process pid has used, user and system, in seconds (``/proc/<pid>/stat``);
    None where it cannot be read.
    """
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # after "pid (name) ": state is field 3
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def growth_mib_per_h(samples: list[dict[str, Any]]) -> float:
    """RSS slope (MiB per hour) through the samples after the first; NaN with fewer than two
    or without RSS.
    """
    pts = [(s["t_s"], s["bridge_rss_mib"]) for s in samples[1:]
           if s.get("bridge_rss_mib") is not None]
    if len(pts) < 2:
        return math.nan
    t, rss = np.array(pts, dtype=float).T
    return float(np.polyfit(t / 3600.0, rss, 1)[0])


class Sampler:
    """A ``run_bench`` watcher: one sample of the run every ``interval_s`` seconds (the last,
    when the run ends, only if it covers half an interval or more).
    """

    def __init__(self, interval_s: float, progress: Any = print) -> None:
        if not interval_s > 0:
            raise ValueError(f"interval_s must be positive, got {interval_s!r}")
        self.interval_s = interval_s
        self.progress = progress
        self.samples: list[dict[str, Any]] = []

    def __call__(self, run: Watching) -> None:
        t0 = time.monotonic()
        mark, counters = run.monitor.mark(), self._counters(run)
        cpu = (t0, cpu_seconds(run.bridge_pid))
        while not run.done():
            start = time.monotonic()
            while time.monotonic() < start + self.interval_s and not run.done():
                time.sleep(POLL_S)
            if time.monotonic() - start >= self.interval_s / 2:  # no stub of an interval
                mark, counters, cpu = self._sample(run, t0, mark, counters, cpu)

    @staticmethod
    def _counters(run: Watching) -> dict[str, int]:
        got = query_counters(run.session, BRIDGE_ID)
        return {k: int(got.get(k, 0)) for k in BRIDGE_COUNTERS}

    def _sample(self, run: Watching, t0: float, since: Mark, before: dict[str, int],
                cpu_before: tuple[float, float | None]
                ) -> tuple[Mark, dict[str, int], tuple[float, float | None]]:
        """One row: what changed since the last (its mark, counters and (time, CPU s))."""
        mark, counters = run.monitor.mark(), self._counters(run)
        cpu = (time.monotonic(), cpu_seconds(run.bridge_pid))
        part = run.monitor.summary(since=since, until=mark)
        row = {"t_s": round(cpu[0] - t0, 3), "frames_received": part.frames_received,
               **{f"bridge_{k}": counters[k] - before[k] for k in BRIDGE_COUNTERS},
               "frames_scored": part.frames_scored,
               "frame_label_accuracy": part.frame_label_accuracy,
               "e2e_ms_p50": part.e2e_ms_p50, "e2e_ms_p99": part.e2e_ms_p99,
               "bridge_ms_p50_tracking": part.bridge_ms_p50_tracking,
               "bridge_rss_mib": rss_mib(run.bridge_pid),
               "bridge_cpu_share": _share(cpu_before, cpu)}
        self.samples.append(row)
        self.progress(_line(row))
        return mark, counters, cpu


def _share(before: tuple[float, float | None], after: tuple[float, float | None]
           ) -> float | None:
    """CPU seconds per wall second between two (monotonic s, CPU s) readings."""
    wall = after[0] - before[0]
    if before[1] is None or after[1] is None or not wall > 0:
        return None
    return (after[1] - before[1]) / wall


def _line(row: dict[str, Any]) -> str:
    rss, cpu = row["bridge_rss_mib"], row["bridge_cpu_share"]
    return (f"  {row['t_s'] / 60:6.2f} min: {row['frames_received']} poses (bridge in "
            f"{row['bridge_received']}, out {row['bridge_published']}, skipped "
            f"{row['bridge_skipped']}, malformed {row['bridge_malformed']}), right "
            f"{100 * row['frame_label_accuracy']:.2f} %, e2e p50 {row['e2e_ms_p50']:.2f} / "
            f"p99 {row['e2e_ms_p99']:.2f} ms, bridge RSS {_mib(rss)} MiB, CPU {_cores(cpu)}")


def summarize(samples: list[dict[str, Any]]) -> dict[str, Any]:
    """The soak's verdict numbers over its samples."""
    p99 = [s["e2e_ms_p99"] for s in samples if s["frames_received"]]
    acc = [s["frame_label_accuracy"] for s in samples if s["frames_scored"]]
    rss = [s["bridge_rss_mib"] for s in samples if s["bridge_rss_mib"] is not None]
    cpu = [s["bridge_cpu_share"] for s in samples if s.get("bridge_cpu_share") is not None]
    return {"rss_growth_mib_per_h": growth_mib_per_h(samples),
            "bridge_cpu_share_mean": float(np.mean(cpu)) if cpu else None,
            "rss_first_mib": rss[0] if rss else None, "rss_last_mib": rss[-1] if rss else None,
            "e2e_ms_p99_range": [min(p99), max(p99)] if p99 else None,
            "intervals_p99_within_target": sum(p <= TARGET_MS for p in p99),
            "frame_label_accuracy_range": [min(acc), max(acc)] if acc else None}


def draw(report: dict[str, Any], out: Path) -> None:
    """The RSS, latency and accuracy panels of a soak report, as a PNG at out."""
    from .plotting import pyplot, save

    plt = pyplot()

    samples = report["soak"]["samples"]
    t = np.array([s["t_s"] for s in samples]) / 60.0
    fig, (mem, lat, acc) = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    rss = [np.nan if s["bridge_rss_mib"] is None else s["bridge_rss_mib"] for s in samples]
    growth = report["soak"]["rss_growth_mib_per_h"]
    mem.plot(t, rss, "o-", color="tab:purple",
             label=f"bridge RSS (growth {growth:+.1f} MiB/h after the first sample)")
    mem.set(ylabel="MiB")
    lat.plot(t, [s["e2e_ms_p50"] for s in samples], "o-", color="tab:blue", label="e2e p50")
    lat.plot(t, [s["e2e_ms_p99"] for s in samples], "o-", color="tab:red", label="e2e p99")
    lat.axhline(TARGET_MS, color="grey", ls="--", lw=1, label=f"{TARGET_MS} ms target")
    lat.set(ylabel="ms, per interval", ylim=(0, None))
    acc.plot(t, [100 * s["frame_label_accuracy"] for s in samples], "o-", color="tab:green",
             label="frames fully right")
    acc.axhline(99.0, color="grey", ls="--", lw=1, label="99 % target")
    acc.set(ylabel="%, per interval", xlabel="minutes")
    for ax in (mem, lat, acc):
        ax.legend(fontsize=8, loc="lower right")
    counters = report.get("bridge_counters", {})
    machine = [f"{report['machine']['cpus']} cores"]
    machine += [f"{what} {counters[key]}" for what, key in
                (("bridge", "realtime"), ("CPU latency", "cpu_latency")) if counters.get(key)]
    fig.suptitle(f"handbridge soak: {report['rate_hz']:g} Hz, {report['hands']} hand(s), "
                 f"{report['seconds'] / 60:g} min, {report['frames_sent']} frames sent, "
                 f"{report['dropped']} dropped\n" + "; ".join(machine), fontsize=10)
    save(fig, out)


def soak(minutes: float, interval_s: float, rate: float, hands: int,
         realtime_priority: int, progress: Any = print) -> dict[str, Any]:
    """The bench report of one soak, its samples and verdict under ``soak``."""
    sampler = Sampler(interval_s, progress)
    report = run_bench(default_data(hands), rate, hands, minutes * 60.0, True, sweep=False,
                       progress=progress, calibrations=demo_calibrations(demo_sides(hands)),
                       realtime_priority=realtime_priority, watch=sampler)
    report["soak"] = {"interval_s": interval_s, "samples": sampler.samples,
                      **summarize(sampler.samples)}
    return report


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=10.0)
    p.add_argument("--interval-s", type=float, default=30.0, metavar="S")
    p.add_argument("--rate", type=float, default=240.0)
    p.add_argument("--hands", type=int, choices=[1, 2], default=2)
    add_realtime_argument(p)
    p.add_argument("--json", type=Path, help="write the report with its samples")
    p.add_argument("--out", type=Path, help="draw the panels as a PNG (the 'plots' extra)")
    args = p.parse_args(argv)
    if not args.minutes > 0 or not args.interval_s > 0:
        p.error("--minutes and --interval-s must be positive")
    if args.out:  # fail before a long run, not after it
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            p.error("--out needs matplotlib: pip install 'handbridge[plots]'")
    request_realtime(args.realtime_priority)  # before this process opens Zenoh
    report = soak(args.minutes, args.interval_s, args.rate, args.hands, args.realtime_priority,
                  progress=functools.partial(print, flush=True))  # a log file sees each line
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(json_safe(report), default=str) + "\n")
    if args.out:
        draw(report, args.out)
    print(_verdict_line(report))
    return 0


def _verdict_line(report: dict[str, Any]) -> str:
    v = report["soak"]
    growth, cpu = v["rss_growth_mib_per_h"], v["bridge_cpu_share_mean"]
    return (f"soak: {report['frames_sent']} frames sent, {report['dropped']} dropped, "
            f"{100 * report['frame_label_accuracy']:.2f} % right, e2e p50 "
            f"{report['e2e_ms_p50']:.2f} / p99 {report['e2e_ms_p99']:.2f} ms over the run; "
            f"interval p99 {_range(v['e2e_ms_p99_range'], '{:.2f}')} ms "
            f"({v['intervals_p99_within_target']} of {len(v['samples'])} within {TARGET_MS} "
            f"ms); bridge RSS {_mib(v['rss_first_mib'])} -> {_mib(v['rss_last_mib'])} MiB, "
            "growth " + ("n/a (too few samples)" if math.isnan(growth) else f"{growth:+.1f} MiB/h")
            + f", CPU {_cores(cpu)}")


def _range(pair: list[float] | None, fmt: str) -> str:
    return "-" if pair is None else "-".join(fmt.format(v) for v in pair)


def _mib(value: float | None) -> str:
    return "?" if value is None else f"{value:.1f}"


def _cores(share: float | None) -> str:
    return "?" if share is None else f"{100 * share:.0f} % of a core"


if __name__ == "__main__":
    raise SystemExit(main())
