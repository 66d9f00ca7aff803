"""``handbridge figures``: the README's labeling tables and plots (needs the 'plots' extra).

Runs ``evaluate`` (the code behind ``handbridge eval``) for: the four methods (the paper's
Fig. 3), Multi-n for n = 1..40 (Fig. 5), 1-5 occluded markers, 1-3 ghosts, hand scales 0.8
and 1.2, and the time of each stage. Writes ``results.json``, ``tables.md`` and PNG plots.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

from ..labeling.model import DEFAULT_MODELS
from .labeling_eval import evaluate, make_labeler, sample_frames

METHODS = ("rpa", "pca", "palmp", "multi")
MULTI_N = (1, 2, 5, 10, 15, 20, 30, 40)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``handbridge figures``."""
    p.add_argument("--data", nargs="+", required=True, metavar="PATH")
    p.add_argument("--out", type=Path, default=Path("docs/figures"))
    p.add_argument("--max-frames", type=int, default=2000)
    p.add_argument("--sweep-frames", type=int, default=1000,
                   help="frames for the Multi-n, occlusion, ghost and scale sweeps")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--models", type=Path, default=DEFAULT_MODELS)
    p.add_argument("--replot", action="store_true",
                   help="redraw tables and plots from <out>/results.json without evaluating")


def _eval(models, frames, method, passes=None, occlude=0, ghosts=0, scale=1.0, seed=0) -> dict:
    labeler, passes = make_labeler(models, method, passes, seed)
    print(f"{method} passes={passes} occlude={occlude} ghosts={ghosts} scale={scale}",
          file=sys.stderr)
    r = evaluate(labeler, frames, method, occlude, ghosts, seed, scale, progress=False)
    return r | {"method": method, "passes": passes, "occlude": occlude, "ghosts": ghosts,
                "scale": scale}


def collect(args: argparse.Namespace) -> dict:
    """Every evaluation of the README, as one JSON-able dict."""
    frames, _ = sample_frames(args.data, args.max_frames)
    sweep = frames[:: max(1, len(frames) // args.sweep_frames)][: args.sweep_frames]
    ev = lambda f, m, **kw: _eval(args.models, f, m, seed=args.seed, **kw)  # noqa: E731
    out: dict = {"machine": f"{platform.processor() or platform.machine()}, "
                            f"{os.cpu_count()} cores, one thread", "frames": len(frames),
                 "sweep_frames": len(sweep)}
    out["methods"] = [ev(frames, m) for m in METHODS]
    out["multi_n"] = [ev(sweep, "multi", passes=n) for n in MULTI_N]
    out["occlusion"] = [ev(sweep, m, occlude=k) for k in range(1, 6) for m in METHODS]
    out["ghosts"] = [ev(sweep, m, ghosts=g) for g in range(1, 4) for m in METHODS]
    out["scale"] = [ev(sweep, m, scale=s) for s in (0.8, 1.2) for m in METHODS]
    return out


def tables(res: dict) -> str:
    """Markdown tables of the results."""
    pct = lambda x: f"{100 * x:.1f}"  # noqa: E731
    lines = [f"Machine: {res['machine']}; {res['frames']} frames of the validation user "
             f"({res['sweep_frames']} for the sweeps).", "",
             "| method | markers % | frames % | ms/frame (median) | image | inference | "
             "matching | triad | PalmP fell back to Multi |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in res["methods"]:
        s = r["stage_ms"]
        lines.append(f"| {r['method']}{'-' + str(r['passes']) if r['method'] == 'multi' else ''} "
                     f"| {pct(r['marker_accuracy'])} | {pct(r['frame_accuracy'])} | "
                     f"{r['ms_per_frame']:.2f} | {s['image']:.2f} | {s['inference']:.2f} | "
                     f"{s['matching']:.2f} | {s['triad']:.2f} | {pct(r['fallback_rate'])} |")
    lines += ["", "| Multi-n | markers % | frames % | ms/frame |", "|---|---|---|---|"]
    lines += [f"| {r['passes']} | {pct(r['marker_accuracy'])} | {pct(r['frame_accuracy'])} | "
              f"{r['ms_per_frame']:.2f} |" for r in res["multi_n"]]
    for key, col in (("occlusion", "occlude"), ("ghosts", "ghosts"), ("scale", "scale")):
        lines += ["", f"| {col} | " + " | ".join(f"{m} markers / frames %" for m in METHODS) + " |",
                  "|---|" + "---|" * len(METHODS)]
        for v in sorted({r[col] for r in res[key]}):
            rows = {r["method"]: r for r in res[key] if r[col] == v}
            lines.append(f"| {v} | " + " | ".join(
                f"{pct(rows[m]['marker_accuracy'])} / {pct(rows[m]['frame_accuracy'])}"
                for m in METHODS) + " |")
    return "\n".join(lines) + "\n"


def plots(res: dict, out: Path) -> None:
    """PNG plots: methods (Fig. 3), Multi-n (Fig. 5), occlusion and ghosts."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    names = [r["method"] for r in res["methods"]]
    x = range(len(names))
    ax.bar([i - 0.2 for i in x], [100 * r["marker_accuracy"] for r in res["methods"]], 0.4,
           label="markers correct")
    ax.bar([i + 0.2 for i in x], [100 * r["frame_accuracy"] for r in res["methods"]], 0.4,
           label="frames fully correct")
    ax.set_xticks(list(x), names)
    ax.set_ylabel("%")
    ax.set_ylim(0, 100)
    ax.legend(loc="lower right")
    ax.set_title("Labeling accuracy on the unseen user (cf. Rosskamp Fig. 3)")
    fig.tight_layout()
    fig.savefig(out / "methods.png", dpi=120)

    fig, ax = plt.subplots(figsize=(6, 3.5))
    n = [r["passes"] for r in res["multi_n"]]
    ax.plot(n, [100 * r["marker_accuracy"] for r in res["multi_n"]], "o-", label="markers")
    ax.plot(n, [100 * r["frame_accuracy"] for r in res["multi_n"]], "s-", label="frames")
    ax.set_xlabel("n (views)")
    ax.set_ylabel("% correct")
    ax2 = ax.twinx()
    ax2.plot(n, [r["ms_per_frame"] for r in res["multi_n"]], "k--", label="ms/frame")
    ax2.set_ylabel("ms per frame (one core)")
    ax.legend(loc="lower right")
    ax.set_title("Multi-n: accuracy and time (cf. Rosskamp Fig. 5)")
    fig.tight_layout()
    fig.savefig(out / "multi_n.png", dpi=120)

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5), sharey=True)
    for ax, key, col, label in ((axes[0], "occlusion", "occlude", "markers occluded"),
                                (axes[1], "ghosts", "ghosts", "ghost markers")):
        for m in METHODS:
            rows = sorted((r for r in res[key] if r["method"] == m), key=lambda r: r[col])
            ax.plot([r[col] for r in rows], [100 * r["marker_accuracy"] for r in rows], "o-",
                    label=m)
        ax.set_xlabel(label)
        ax.set_xticks(sorted({r[col] for r in res[key]}))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("% markers correct")
    axes[1].legend()
    fig.tight_layout()
    fig.savefig(out / "robustness.png", dpi=120)


def run(args: argparse.Namespace) -> int:
    """Entry of ``handbridge figures``."""
    import matplotlib  # noqa: F401  (the plots come last: fail before the evaluations)

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    args.out.mkdir(parents=True, exist_ok=True)
    if args.replot:
        res = json.loads((args.out / "results.json").read_text())
    else:
        res = collect(args)
        (args.out / "results.json").write_text(json.dumps(res, indent=1) + "\n")
    (args.out / "tables.md").write_text(tables(res))
    plots(res, args.out)
    print(tables(res))
    return 0
