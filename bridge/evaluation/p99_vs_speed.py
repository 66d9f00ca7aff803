"""The bench's end-to-end p99 against how fast the machine was in the same run.

::

    python -m bridge.evaluation.p99_vs_speed REPORT [REPORT ...] [--rate HZ] [--hands 1|2]
                                             [--target-ms MS] [--out PNG] [--json OUT]

Each ``handbridge bench --json`` report (a folder: every ``*.json`` in it, recursively) is one
run: its ``e2e_ms_p99`` and its ``bridge_ms_p50_tracking``, the bridge's median time for a
frame in which every hand was tracked, receive to publish, which measures how fast the machine
was during that run (on a VM it drifts by the minute with the same code). Files that are not
bench reports, and reports of another rate or number of hands (default 240 Hz, two hands), are
left out. Prints how many runs met the target (default 2.5 ms, issue 4's) in steps of 0.05 ms
of that median, and below which median every run met it; ``--out`` draws the runs as a
scatter with the target (needs the 'plots' extra); ``--json`` keeps the numbers.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any, NamedTuple

TARGET_MS = 2.5
"""Issue 4's end-to-end p99 at 240 Hz with two hands, ms."""
STEP_MS = 0.05


class Run(NamedTuple):
    """One bench run: where its report is, its e2e p99 and its tracking-frame median, ms."""

    path: str
    e2e_ms_p99: float
    tracking_ms_p50: float


def load_runs(paths: list[str | Path], rate_hz: float = 240.0, hands: int = 2) -> list[Run]:
    """The bench runs among paths (files, or folders searched for ``*.json``) at that rate
    and hand count, in path order.
    """
    files: list[Path] = []
    for p in map(Path, paths):
        files += sorted(p.rglob("*.json")) if p.is_dir() else [p]
    runs = []
    for f in files:
        try:
            r = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        if not (isinstance(r, dict) and r.get("rate_hz") == rate_hz and r.get("hands") == hands):
            continue
        p99, median = r.get("e2e_ms_p99"), r.get("bridge_ms_p50_tracking")
        if isinstance(p99, (int, float)) and isinstance(median, (int, float)):
            runs.append(Run(str(f), float(p99), float(median)))
    return runs


def summarize(runs: list[Run], target_ms: float = TARGET_MS) -> dict[str, Any]:
    """How many runs met the target, overall and by tracking-frame median (bins of STEP_MS:
    ``[lo, lo + STEP_MS)`` ms), and ``all_met_below_ms``: the smallest median of a run that
    missed it (every faster run met it; None when none missed).
    """
    misses = [r.tracking_ms_p50 for r in runs if r.e2e_ms_p99 > target_ms]
    bins: dict[float, list[int]] = {}
    for r in runs:
        lo = round(math.floor(r.tracking_ms_p50 / STEP_MS + 1e-9) * STEP_MS, 2)
        met_total = bins.setdefault(lo, [0, 0])
        met_total[0] += r.e2e_ms_p99 <= target_ms
        met_total[1] += 1
    return {
        "target_ms": target_ms,
        "runs": len(runs),
        "met": sum(r.e2e_ms_p99 <= target_ms for r in runs),
        "all_met_below_ms": min(misses) if misses else None,
        "met_below": sum(r.tracking_ms_p50 < min(misses) for r in runs) if misses else len(runs),
        "by_median": [{"from_ms": lo, "to_ms": round(lo + STEP_MS, 2), "met": m, "runs": n}
                      for lo, (m, n) in sorted(bins.items())],
    }


def table(summary: dict[str, Any]) -> str:
    """The summary as lines of text."""
    lines = [f"bridge tracking median   runs within {summary['target_ms']:g} ms"]
    lines += [f"  {b['from_ms']:.2f}-{b['to_ms']:.2f} ms          {b['met']} of {b['runs']}"
              for b in summary["by_median"]]
    lines.append(f"all: {summary['met']} of {summary['runs']} runs")
    if summary["all_met_below_ms"] is not None:
        lines.append(f"every run with a tracking median under {summary['all_met_below_ms']:.2f} "
                     f"ms met it ({summary['met_below']} runs)")
    return "\n".join(lines)


def draw(runs: list[Run], target_ms: float, out: Path) -> None:
    """The runs as points (tracking-frame median, e2e p99) with the target as a line."""
    from .plotting import pyplot, save

    plt = pyplot()

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    met = [r for r in runs if r.e2e_ms_p99 <= target_ms]
    missed = [r for r in runs if r.e2e_ms_p99 > target_ms]
    for group, style, label in ((met, "o", "met"), (missed, "x", "missed")):
        if group:
            ax.plot([r.tracking_ms_p50 for r in group], [r.e2e_ms_p99 for r in group], style,
                    label=f"{label} ({len(group)})", alpha=0.8)
    ax.axhline(target_ms, color="k", lw=0.8, ls="--")
    ax.set_xlabel("bridge, tracking frame median in the run (ms)")
    ax.set_ylabel("end-to-end p99 (ms)")
    ax.set_title(f"{len(runs)} bench runs: p99 against the machine's speed")
    ax.legend(loc="upper left")
    save(fig, out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("paths", nargs="+", metavar="REPORT", help="bench JSON reports or folders")
    p.add_argument("--rate", type=float, default=240.0, help="runs at this rate (Hz)")
    p.add_argument("--hands", type=int, choices=[1, 2], default=2)
    p.add_argument("--target-ms", type=float, default=TARGET_MS)
    p.add_argument("--out", type=Path, help="draw the scatter into this PNG")
    p.add_argument("--json", type=Path, help="write the summary here")
    args = p.parse_args(argv)
    runs = load_runs(args.paths, args.rate, args.hands)
    if not runs:
        p.error(f"no bench reports at {args.rate:g} Hz with {args.hands} hand(s) among the paths")
    summary = summarize(runs, args.target_ms)
    print(table(summary))
    if args.json:
        args.json.write_text(json.dumps({**summary, "reports": [r._asdict() for r in runs]},
                                        indent=2) + "\n")
    if args.out:
        draw(runs, args.target_ms, args.out)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
