"""``handbridge eval``: labeling accuracy and speed on recordings, every frame from scratch.

For each sampled frame the visible markers are shuffled, K random visible markers removed and
G ghost points added (seeded, bridge.labeling.corruption), and the frame is labeled without
any history. Markers missing in the file (NaN) count as not visible. Times are medians of the
``Labeler.label`` call on one thread.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..labeling.corruption import mirror_x, occlude, unlabeled_cloud
from ..labeling.labeler import METHODS, Labeler
from ..labeling.model import DEFAULT_MODELS
from ..markerset import default_markerset
from ..recordings import find_recordings, load_recording


@dataclass(frozen=True)
class EvalResult:
    """Result of one evaluation (the JSON that ``--json`` writes)."""

    method: str
    passes: int
    frames: int
    marker_accuracy: float
    frame_accuracy: float
    ghost_labeled_rate: float
    ms_per_frame: float
    ms_per_frame_p90: float
    stage_ms: dict
    fallback_rate: float
    settings: dict


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``handbridge eval``."""
    p.add_argument("--data", nargs="+", required=True, metavar="PATH",
                   help="recordings, or folders searched recursively for .trc/.csv/.c3d")
    p.add_argument("--method", required=True, choices=METHODS)
    p.add_argument("--passes", type=int, default=None,
                   help="projections per frame: Multi's n (default 20), RPA's random axes "
                        "(default 10); PCA and PalmP use 1")
    p.add_argument("--occlude", type=int, default=0, metavar="K", help="markers removed per frame")
    p.add_argument("--ghosts", type=int, default=0, metavar="G", help="ghost points per frame")
    p.add_argument("--max-frames", type=int, default=None, help="frames sampled evenly")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, metavar="OUT")
    p.add_argument("--scale", type=float, default=1.0,
                   help="scale every hand by this factor (test other hand sizes)")
    p.add_argument("--models", type=Path, default=DEFAULT_MODELS)
    p.add_argument("--multi-fusion", choices=("vote", "cost"), default="vote",
                   help="how Multi combines its views: a cost-weighted vote (default) or the "
                        "paper's single view of lowest cost")


def sample_frames(paths: list[str], max_frames: int | None) -> tuple[np.ndarray, list[str]]:
    """Frames (F, 19, 3) mm of all recordings as right hands, sampled evenly, and their files."""
    ms = default_markerset()
    frames, files = [], []
    for f in find_recordings(paths):
        rec = load_recording(f)
        x = rec.in_markerset(ms)
        frames.append(mirror_x(x) if rec.side == "left" else x)
        files += [str(f)] * len(x)
    if not frames:
        raise SystemExit(f"no recordings found in {paths}")
    allf = np.concatenate(frames)
    idx = np.arange(len(allf))
    if max_frames and max_frames < len(allf):
        idx = np.linspace(0, len(allf) - 1, max_frames).round().astype(int)
    return allf[idx], [files[i] for i in idx]


def evaluate(labeler: Labeler, frames: np.ndarray, method: str, occluded: int, ghosts: int,
             seed: int, scale: float = 1.0, progress: bool = True) -> dict:
    """Label every frame from scratch; returns the numbers of EvalResult (without settings)."""
    rng = np.random.default_rng(seed)
    right = visible = frames_ok = ghost_labeled = ghost_total = fallbacks = 0
    times, stages = [], np.zeros(4)
    t_start = time.perf_counter()
    for i, frame in enumerate(frames):
        frame = (frame - np.nanmean(frame, axis=0)) * scale
        points, truth = unlabeled_cloud(occlude(frame, occluded, rng), ghosts, rng)
        labeler.times.reset()
        t0 = time.perf_counter_ns()
        result = labeler.label(points, method=method, side="right")
        times.append(time.perf_counter_ns() - t0)
        t = labeler.times
        stages += [t.image_ns, t.inference_ns, t.matching_ns, t.triad_ns]
        real = truth >= 0
        hits = result.labels[real] == truth[real]
        right += hits.sum()
        visible += real.sum()
        frames_ok += hits.all()
        ghost_total += (~real).sum()
        ghost_labeled += (result.labels[~real] >= 0).sum()
        fallbacks += method == "palmp" and result.method == "multi"
        if progress and ((i + 1) % 500 == 0 or i + 1 == len(frames)):
            rate = (i + 1) / (time.perf_counter() - t_start)
            print(f"  {i + 1}/{len(frames)} frames, markers {right / visible:.4f}, "
                  f"frames {frames_ok / (i + 1):.4f}, {rate:.0f} frames/s", file=sys.stderr)
    n = len(frames)
    return {
        "frames": n,
        "marker_accuracy": float(right / max(visible, 1)),
        "frame_accuracy": float(frames_ok / max(n, 1)),
        "ghost_labeled_rate": float(ghost_labeled / ghost_total) if ghost_total else 0.0,
        "ms_per_frame": float(np.median(times) / 1e6),
        "ms_per_frame_p90": float(np.percentile(times, 90) / 1e6),
        "stage_ms": dict(zip(["image", "inference", "matching", "triad"],
                             (stages / max(n, 1) / 1e6).round(4).tolist())),
        "fallback_rate": float(fallbacks / max(n, 1)),
    }


def make_labeler(models: Path, method: str, passes: int | None, seed: int,
                 multi_fusion: str = "vote") -> tuple[Labeler, int]:
    """A one-thread labeler configured for the method's number of passes."""
    passes = passes or {"multi": 20, "rpa": 10}.get(method, 1)
    if passes < 1:
        raise SystemExit(f"--passes must be at least 1, got {passes}")
    kw = {"multi_views": passes} if method == "multi" else {}
    kw |= {"rpa_axes": passes} if method == "rpa" else {}
    return Labeler.from_models(models, threads=1, seed=seed, multi_fusion=multi_fusion,
                               **kw), passes


def run(args: argparse.Namespace) -> int:
    """Entry of ``handbridge eval``."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    frames, _ = sample_frames(args.data, args.max_frames)
    labeler, passes = make_labeler(args.models, args.method, args.passes, args.seed,
                                   args.multi_fusion)
    numbers = evaluate(labeler, frames, args.method, args.occlude, args.ghosts, args.seed,
                       args.scale)
    settings = {"data": args.data, "occlude": args.occlude, "ghosts": args.ghosts,
                "max_frames": args.max_frames, "seed": args.seed, "scale": args.scale,
                "models": str(args.models), "multi_fusion": args.multi_fusion}
    result = EvalResult(method=args.method, passes=passes, settings=settings, **numbers)
    print(f"{'method':>8} {'passes':>6} {'frames':>7} {'markers %':>9} {'frames %':>8} "
          f"{'ms/frame':>8}")
    print(f"{result.method:>8} {result.passes:>6} {result.frames:>7} "
          f"{100 * result.marker_accuracy:>9.2f} {100 * result.frame_accuracy:>8.2f} "
          f"{result.ms_per_frame:>8.3f}")
    print("stages (ms/frame): " + ", ".join(f"{k} {v:.3f}" for k, v in result.stage_ms.items()))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(asdict(result), indent=2) + "\n")
    return 0
