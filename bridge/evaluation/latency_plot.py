"""The bench's latency as a picture: where the frames over the e2e target come from.

::

    python -m bridge.evaluation.latency_plot [--rate HZ] [--hands 1|2] [--seconds S]
                                             [--resample] [--cpu-latency-us US]
                                             [--settings FILE] [--realtime-priority N]
                                             [--out PNG] [--json OUT]

Runs ``handbridge bench``'s main run (``run_bench``, occlusion bursts, no rate sweep) on the
shipped demo recording and draws two panels (needs the 'plots' extra): the share of frames
slower than each end-to-end latency (log scale), for all frames, the frames where every hand
was tracked and those with a CNN call; and each frame's end-to-end latency in arrival order,
CNN frames marked. Both show the 2.5 ms target of issue 4. Latencies in ms: publisher send to
pose received, one machine, one clock. ``--json`` keeps the report with its per-frame values.
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path
from typing import Any

import numpy as np

from ..cpu_latency import latency_arg
from ..demo_data import demo_calibrations, demo_sides
from ..realtime import add_argument as add_realtime_argument
from ..realtime import request_realtime
from .pipeline_bench import default_data, run_bench

TARGET_MS = 2.5
"""Issue 4's end-to-end p99 target at 240 Hz with two hands."""


def draw(report: dict[str, Any], out: Path) -> None:
    """Both panels of a bench report with ``per_frame`` values, as a PNG at out."""
    from .plotting import pyplot, save

    plt = pyplot()
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator, ScalarFormatter

    e2e = np.asarray(report["per_frame"]["e2e_ms"], dtype=float)
    cnn = np.asarray(report["per_frame"]["cnn"], dtype=bool)
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.5))
    for sel, name, colour in ((np.ones_like(cnn), "all frames", "black"),
                              (~cnn, "every hand tracked", "tab:blue"),
                              (cnn, "a CNN call", "tab:red")):
        if not sel.any():
            continue
        x = np.sort(e2e[sel])
        slower = 1.0 - np.arange(len(x)) / len(x)
        left.step(x, slower, where="post", color=colour,
                  label=f"{name} ({int(sel.sum())}): p50 {np.percentile(x, 50):.2f}, "
                        f"p99 {np.percentile(x, 99):.2f} ms")
    left.axvline(TARGET_MS, color="grey", ls="--", lw=1)
    left.axhline(0.01, color="grey", ls=":", lw=1)
    left.set(xscale="log", yscale="log", xlabel="end-to-end latency (ms)",
             ylabel="share of frames slower", ylim=(0.5 / len(e2e), 1.05))
    left.legend(fontsize=8, loc="lower left")
    idx = np.arange(len(e2e))
    right.scatter(idx[~cnn], e2e[~cnn], s=2, color="tab:blue", label="every hand tracked")
    right.scatter(idx[cnn], e2e[cnn], s=8, color="tab:red", label="a CNN call")
    right.axhline(TARGET_MS, color="grey", ls="--", lw=1, label=f"{TARGET_MS} ms target")
    right.set(yscale="log", xlabel="pose frame (arrival order)",
              ylabel="end-to-end latency (ms)")
    right.legend(fontsize=8, loc="upper right")
    ticks = [t for t in (1, 1.5, 2, 2.5, 3, 4, 6, 10, 15, 25) if t <= max(e2e.max(), 3)]
    for axis in (left.xaxis, right.yaxis):  # plain ms on the log axes
        axis.set_major_locator(FixedLocator(ticks))
        axis.set_major_formatter(ScalarFormatter())
        axis.set_minor_locator(NullLocator())
        axis.set_minor_formatter(NullFormatter())
    affinity = report.get("cpu_affinity")
    policy = report.get("bridge_counters", {}).get("realtime")
    fig.suptitle(f"handbridge bench: {report['rate_hz']:g} Hz, {report['hands']} hand(s), "
                 f"occlusion bursts, {report['frames_received']} frames, "
                 f"{report['dropped']} dropped; {report['machine']['cpus']} cores"
                 + (", bridge on a core of its own" if affinity else "")
                 + (f"; bridge {policy}" if policy else ""), fontsize=10)
    save(fig, out)


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rate", type=float, default=240.0)
    p.add_argument("--hands", type=int, choices=[1, 2], default=2)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--resample", action="store_true",
                   help="the recording interpolated to --rate (handbridge bench --resample)")
    p.add_argument("--cpu-latency-us", type=latency_arg, metavar="US|off",
                   help="the bridge's CPU latency request (handbridge bench --cpu-latency-us)")
    p.add_argument("--settings", type=Path, metavar="FILE",
                   help="the bridge's settings file (handbridge bench --settings)")
    add_realtime_argument(p)
    p.add_argument("--out", type=Path, default=Path("docs/figures/bench_latency.png"))
    p.add_argument("--json", type=Path, help="write the report with its per-frame values")
    args = p.parse_args(argv)
    request_realtime(args.realtime_priority)  # before this process opens Zenoh
    report = run_bench(default_data(args.hands), args.rate, args.hands, args.seconds, True,
                       sweep=False, calibrations=demo_calibrations(demo_sides(args.hands)),
                       per_frame=True, resample=args.resample,
                       cpu_latency_us=args.cpu_latency_us, settings=args.settings,
                       realtime_priority=args.realtime_priority)
    report["machine"]["node"] = platform.node()
    if args.json:
        args.json.write_text(json.dumps(report, default=str) + "\n")
    draw(report, args.out)
    print(f"e2e p50 {report['e2e_ms_p50']:.2f} ms, p99 {report['e2e_ms_p99']:.2f} ms, "
          f"{report['dropped']} dropped; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
