"""How well the tracker's motion model predicts the next frame: the choice of its velocity gain.

``python -m bridge.evaluation.prediction_error DATA/User1 DATA/User2 DATA/User3 [--out PNG]``

``HandTracker`` predicts every carried label one frame ahead as ``p + gain * v * dt``, with v the
label's velocity over the last frame, and matches the new points to those predictions. For
each gain this prints, over every labeled marker of the recordings (true labels, no tracker):

- the prediction error, mm (RMS, 99th and 99.9th percentiles);
- how often the prediction prefers a swap: of the pairs of markers closer than ``close_mm`` in
  the next frame, the fraction where the swapped assignment costs less (squared distances) than
  the true one, the case a gated assignment gets wrong unless the shape test catches it.

Gain 1 is the plain constant-velocity model. Optical marker data jitters by a millimetre or
more from frame to frame, which a full velocity step doubles; a damped step trades a little lag
for less of that noise. Units: millimetres, frames of the recording (the gain is the same at
any rate, as dt cancels).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..recordings import find_recordings, load_recording

DEFAULT_GAINS = (0.5, 0.6, 0.7, 0.8, 1.0)
CLOSE_MM = 15.0


@dataclass(frozen=True)
class PredictionStats:
    """One gain's prediction over some recordings (mm; pairs counted, not frames)."""

    gain: float
    rms_mm: float
    p99_mm: float
    p999_mm: float
    close_pairs: int
    swaps_preferred: int

    @property
    def swap_rate(self) -> float:
        """Fraction of the close pairs whose swap the prediction prefers."""
        return self.swaps_preferred / self.close_pairs if self.close_pairs else 0.0


def one_step_errors(frames: np.ndarray, gain: float, close_mm: float = CLOSE_MM
                    ) -> tuple[np.ndarray, int, int]:
    """For frames (F, M, 3) mm with NaN where missing: the errors (K,) mm of predicting frame
    t+1 from frames t-1 and t with ``x_t + gain * (x_t - x_{t-1})``, where all three are seen;
    the pairs of such markers closer than close_mm at t+1; and how many of those the
    prediction would swap.
    """
    if len(frames) < 3:
        return np.empty(0), 0, 0
    prev, now, nxt = frames[:-2], frames[1:-1], frames[2:]
    pred = now + gain * (now - prev)
    ok = np.isfinite(pred[..., 0]) & np.isfinite(nxt[..., 0])  # (T, M)
    errors = np.linalg.norm(pred - nxt, axis=2)[ok]
    # cost[t, i, j]: label i's prediction to marker j's next position, mm^2
    diff = pred[:, :, None, :] - nxt[:, None, :, :]
    cost = np.einsum("tijk,tijk->tij", diff, diff)
    gap = np.linalg.norm(nxt[:, :, None, :] - nxt[:, None, :, :], axis=3)
    m = frames.shape[1]
    upper = np.triu(np.ones((m, m), dtype=bool), 1)
    pairs = (gap < close_mm) & upper & ok[:, :, None] & ok[:, None, :]
    t, i, j = np.nonzero(pairs)
    swapped = cost[t, i, j] + cost[t, j, i] < cost[t, i, i] + cost[t, j, j]
    return errors, len(t), int(swapped.sum())


def measure(paths: Sequence[Path], gains: Sequence[float] = DEFAULT_GAINS,
            close_mm: float = CLOSE_MM, progress: bool = False) -> list[PredictionStats]:
    """PredictionStats of each gain over the recordings at paths (each loaded once)."""
    errors: dict[float, list[np.ndarray]] = {g: [] for g in gains}
    pairs = dict.fromkeys(gains, 0)
    swaps = dict.fromkeys(gains, 0)
    for k, path in enumerate(paths):
        frames = load_recording(path).frames
        for g in gains:
            e, n, s = one_step_errors(frames, g, close_mm)
            errors[g].append(e)
            pairs[g] += n
            swaps[g] += s
        if progress and ((k + 1) % 50 == 0 or k + 1 == len(paths)):
            print(f"{k + 1}/{len(paths)} recordings", file=sys.stderr, flush=True)
    out = []
    for g in gains:
        e = np.concatenate(errors[g]) if errors[g] else np.empty(0)
        if not len(e):
            raise ValueError("no marker is seen in three frames in a row: nothing to predict")
        out.append(PredictionStats(float(g), float(np.sqrt(np.mean(e * e))),
                                   float(np.percentile(e, 99)), float(np.percentile(e, 99.9)),
                                   pairs[g], swaps[g]))
    return out


def table(stats: Sequence[PredictionStats]) -> str:
    """The stats as a Markdown table."""
    lines = ["| gain | RMS error | p99 | p99.9 | close pairs | swap preferred |",
             "|---|---|---|---|---|---|"]
    for s in stats:
        lines.append(f"| {s.gain:g} | {s.rms_mm:.2f} mm | {s.p99_mm:.1f} mm | "
                     f"{s.p999_mm:.1f} mm | {s.close_pairs} | {1e3 * s.swap_rate:.1f} per 1000 |")
    return "\n".join(lines)


def draw(stats: Sequence[PredictionStats], out: Path, title: str = "") -> None:
    """The error and swap panels against the gain, as a PNG at out (the 'plots' extra)."""
    from .plotting import pyplot, save

    plt = pyplot()

    gains = [s.gain for s in stats]
    fig, (err, swap) = plt.subplots(1, 2, figsize=(9, 3.6))
    for values, style, label in (([s.rms_mm for s in stats], "o-", "RMS"),
                                 ([s.p99_mm for s in stats], "s--", "99th percentile")):
        err.plot(gains, values, style, label=label)
    err.set(xlabel="velocity gain", ylabel="one-frame prediction error, mm", ylim=(0, None))
    err.legend(fontsize=8)
    swap.plot(gains, [1e3 * s.swap_rate for s in stats], "o-", color="tab:red")
    swap.set(xlabel="velocity gain", ylim=(0, None),
             ylabel=f"swap preferred, per 1000 pairs < {CLOSE_MM:g} mm")
    fig.suptitle(title or "the tracker's one-frame prediction", fontsize=10)
    save(fig, out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("paths", nargs="+", help="recordings or folders")
    parser.add_argument("--gains", type=float, nargs="+", default=list(DEFAULT_GAINS))
    parser.add_argument("--close-mm", type=float, default=CLOSE_MM,
                        help="pairs of markers closer than this count for the swap rate")
    parser.add_argument("--json", metavar="OUT", help="write the results as JSON")
    parser.add_argument("--out", type=Path, help="draw the panels as a PNG (the 'plots' extra)")
    args = parser.parse_args(argv)
    if args.out:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            parser.error("--out needs matplotlib: pip install 'handbridge[plots]'")
    paths = find_recordings(args.paths)
    if not paths:
        parser.error(f"no recordings in {args.paths}")
    stats = measure(paths, args.gains, args.close_mm, progress=True)
    print(f"{len(paths)} recordings")
    print(table(stats))
    if args.json:
        rows = [asdict(s) | {"swap_rate": s.swap_rate} for s in stats]
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    if args.out:
        names = ", ".join(Path(p).name for p in args.paths)
        draw(stats, args.out, f"the tracker's one-frame prediction: {len(paths)} recordings "
                              f"({names})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
