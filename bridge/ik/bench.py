"""IK speed benchmark: ``python -m bridge.ik.bench [--frames N] [--data RECORDING] [--seed S]
[--backend auto|compiled|python]``.

Prints the median warm-start and cold-start time per hand per frame (microseconds, one
thread: wall time from ``time.perf_counter_ns`` and this thread's CPU time from
``time.thread_time_ns`` around ``IKSolver.solve``, which differ on a loaded machine) and the
iterations they took.
Without --data it solves a synthetic right hand (default calibration, 0.5 mm noise, 0-3
missing markers); with --data, a recording (calibrated on its first second).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def _frames(args: argparse.Namespace) -> tuple[object, np.ndarray]:
    from ..markerset import default_markerset
    from .calibration import Calibration
    from .hand_model import HandModel
    from .synthetic import synthetic_hand

    rng = np.random.default_rng(args.seed)
    if args.data:
        from ..recordings import load_recording

        rec = load_recording(args.data)
        x = rec.in_markerset(default_markerset())
        n_cal = min(int(rec.rate_hz), len(x) // 2)
        side = rec.side or "right"
        cal = Calibration.estimate(x[:n_cal], side=side)
        return HandModel.build(cal, side=side), x[n_cal:][: args.frames]
    seq = synthetic_hand(Calibration.default(), rng, args.frames, scale_range=(1.0, 1.0),
                         side="right")
    return seq.truth, seq.markers_mm


def bench(model, frames: np.ndarray, cold_every: int = 5,
          backend: str = "auto") -> dict[str, float]:
    """Median µs and iterations of warm solves over frames, cold solves on every cold_every;
    backend: ``IKConfig.backend`` (where the iterations run).
    """
    from .solver import IKConfig, IKSolver

    config = IKConfig(backend=backend)
    warm, cold = IKSolver(model, config), IKSolver(model, config)
    warm.solve(frames[0], warm=False)
    t_warm, t_cold, c_warm, c_cold, it_warm, it_cold = [], [], [], [], [], []
    clock, cpu = time.perf_counter_ns, time.thread_time_ns
    for i, x in enumerate(frames):
        t0, c0 = clock(), cpu()
        r = warm.solve(x, warm=True)
        t_warm.append(clock() - t0)
        c_warm.append(cpu() - c0)
        it_warm.append(r.iterations)
        if i % cold_every == 0:
            t0, c0 = clock(), cpu()
            r = cold.solve(x, warm=False)
            t_cold.append(clock() - t0)
            c_cold.append(cpu() - c0)
            it_cold.append(r.iterations)
    return {
        "us_per_frame_warm": float(np.median(t_warm)) / 1e3,
        "us_per_frame_warm_cpu": float(np.median(c_warm)) / 1e3,
        "us_per_frame_warm_p90": float(np.percentile(t_warm, 90)) / 1e3,
        "iterations_warm": float(np.median(it_warm)),
        "us_per_frame_cold": float(np.median(t_cold)) / 1e3,
        "us_per_frame_cold_cpu": float(np.median(c_cold)) / 1e3,
        "us_per_frame_cold_p90": float(np.percentile(t_cold, 90)) / 1e3,
        "iterations_cold": float(np.median(it_cold)),
    }


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its numbers."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2000, help="frames to solve (default 2000)")
    parser.add_argument("--data", help="a labeled recording instead of a synthetic hand")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--backend", choices=["auto", "compiled", "python"], default="auto",
                        help="where the iterations run (default: compiled when built)")
    args = parser.parse_args(argv)
    model, frames = _frames(args)
    from .solver import IKConfig, IKSolver

    res = bench(model, frames, backend=args.backend)
    used = IKSolver(model, IKConfig(backend=args.backend)).backend  # the solver's own choice
    print(f"frames: {len(frames)} ({'recording ' + args.data if args.data else 'synthetic'}), "
          f"backend {used}")
    for k, v in res.items():
        print(f"{k}: {v:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
