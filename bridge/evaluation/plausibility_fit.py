"""Derive the temporal and alternative-labeling thresholds of ``bridge.ik.plausibility``.

``python -m bridge.evaluation.plausibility_fit DATA/User1 DATA/User2 DATA/User3 --every 3``

Only true labelings are used: each recording is calibrated on its first second (at most half of
it) and solved warm frame by frame, as ``handbridge eval-ik`` does; a frame counts when it and
its reference both pass the residual check. Every threshold is a quantile of a statistic of
these frames, so each test's false-flag budget is explicit:

- ``RESIDUAL_INCREASE_MM``: per marker, the 99th percentile of the one-frame rise of its
  residual;
- ``PLAUSIBLE_MAX_INCREASE``: the 99.9th percentile of the largest rise in those units (0.1 %:
  in the bridge each false flag costs a CNN call);
- ``INCREASE_PER_DOUBLING``: the smallest growth per doubling of the interval that keeps the
  flag rate at or below 0.1 % with the reference 2-12 frames back;
- ``JOINT_CHANGE_DEG``: per joint group, the 99.9th percentile of the largest one-frame joint
  change, times ``JOINT_MARGIN`` (users differ: the spread between users needs the margin);
- ``JOINT_CHANGE_EXPONENT``: the smallest exponent (limits grow as (dt/dt_ref) ** p) that keeps
  the flag rate at every interval at or below the one-frame rate;
- ``SWAP_GATE_SIGMA``: the 90th percentile of the largest fingertip sigma score of frames that
  pass the other tests (about one frame in ten tries alternatives);
- ``SWAP_MIN_GAIN``: the 99.9th percentile of the best alternative's drop of the sum of
  squared sigma scores over those frames (0.1 %), the alternatives solved from the previous
  frame's pose as ``check_labeling`` does with ``start_q``.

The structure (which statistics, the budgets, the 35 mm and two-alternative limits, the 1.5
margin) was chosen on Users 1-3 with the swap test; User 4 stays held out.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

INCREASE_QUANTILE = 99.0
MAX_INCREASE_RATE = 0.001
JOINT_QUANTILE = 99.9
JOINT_MARGIN = 1.5
GATE_QUANTILE = 90.0
GAIN_RATE = 0.001
LAGS = (2, 3, 4, 6, 8, 12)


def _solve_recording(path: Path) -> dict | None:
    """Calibrate and solve one recording; per frame: result, residual verdict, warm start."""
    from ..errors import HandbridgeError
    from ..ik import Calibration, HandModel, IKSolver, check_plausibility
    from ..markerset import default_markerset
    from ..recordings import load_recording
    from .ik_eval import CALIBRATION_SECONDS

    ms = default_markerset()
    try:
        rec = load_recording(path)
        x = rec.in_markerset(ms)
        side = rec.side or "right"
        n_cal = min(int(round(CALIBRATION_SECONDS * rec.rate_hz)), len(x) // 2)
        cal = Calibration.estimate(x[:n_cal], ms, side=side, source=str(path))
    except HandbridgeError as exc:
        print(f"skipped {path}: {exc}", file=sys.stderr)
        return None
    solver = IKSolver(HandModel.build(cal, side=side))
    results, passed, starts = [], [], []
    for f in range(n_cal, len(x)):
        starts.append(solver.q)
        res = solver.solve(x[f], warm=True)
        results.append(res)
        passed.append(bool(res.ok and check_plausibility(res).ok))
    return {"solver": solver, "x": x[n_cal:], "results": results, "passed": np.array(passed),
            "starts": starts, "dt": 1.0 / rec.rate_hz}


def _rises(recs: list[dict], lag: int) -> tuple[np.ndarray, np.ndarray]:
    """(F, M) residual rises (NaN: not seen in both) and (F, 21) |joint changes| at a lag."""
    from ..ik.plausibility import residual_increase_mm

    rises, changes = [], []
    for r in recs:
        res, ok = r["results"], r["passed"]
        for f in range(lag, len(res)):
            if ok[f] and ok[f - lag]:
                rises.append(residual_increase_mm(res[f], res[f - lag]))
                changes.append(np.abs(res[f].joint_angles_rad - res[f - lag].joint_angles_rad))
    return np.array(rises), np.degrees(np.array(changes))


def derive(paths: list[str], every: int = 1) -> dict:
    """Solve the recordings and return the thresholds and the rates they give (see module)."""
    from ..ik import JOINT_GROUPS
    from ..ik import plausibility as pl
    from ..recordings import find_recordings

    files = [f for p in paths for f in find_recordings([p])[::every]]
    recs = [r for r in (_solve_recording(f) for f in files) if r is not None]
    names = recs[0]["solver"].hand.markerset.names

    rise1, change1 = _rises(recs, 1)
    s_k = np.nanpercentile(rise1, INCREASE_QUANTILE, axis=0)
    z1 = np.nanmax(np.nan_to_num(rise1 / s_k, nan=-np.inf), axis=1)
    t1 = float(np.percentile(z1, 100 * (1 - MAX_INCREASE_RATE)))
    groups = list(JOINT_GROUPS)
    gmax1 = np.stack([change1[:, list(JOINT_GROUPS[g])].max(1) for g in groups], 1)
    limits = np.percentile(gmax1, JOINT_QUANTILE, axis=0) * JOINT_MARGIN
    joint_rate1 = float((gmax1 > limits).any(1).mean())
    slope, exponent = 0.0, 0.0
    for lag in LAGS:
        rise, change = _rises(recs, lag)
        z = np.nanmax(np.nan_to_num(rise / s_k, nan=-np.inf), axis=1)
        q = float(np.percentile(z, 100 * (1 - MAX_INCREASE_RATE)))
        slope = max(slope, (q - t1) / math.log2(lag))
        gmax = np.stack([change[:, list(JOINT_GROUPS[g])].max(1) for g in groups], 1)
        for p in np.arange(0.0, 1.51, 0.05):
            if (gmax > limits * lag ** p).any(1).mean() <= joint_rate1:
                exponent = max(exponent, float(p))
                break

    # frames passing the residual and the temporal tests (with the derived numbers)
    sig = pl.marker_sigma_mm(names)
    gate_scores, frames = [], []
    for r in recs:
        tips = pl.tip_indices(r["solver"])
        res, ok = r["results"], r["passed"]
        for f in range(1, len(res)):
            if not (ok[f] and ok[f - 1]):
                continue
            z = np.nanmax(np.nan_to_num(pl.residual_increase_mm(res[f], res[f - 1]) / s_k,
                                        nan=-np.inf))
            dq = np.degrees(np.abs(res[f].joint_angles_rad - res[f - 1].joint_angles_rad))
            if z > t1 or any(dq[list(JOINT_GROUPS[g])].max() > lim
                             for g, lim in zip(groups, limits)):
                continue
            vis = res[f].visible[tips]
            gate_scores.append(float(np.max(np.where(vis, res[f].marker_errors_mm[tips]
                                                      / sig[tips], 0.0))))
            frames.append((r, f))
    gate = float(np.percentile(gate_scores, GATE_QUANTILE))
    gains, n_alt = [], 0
    for r, f in frames:
        res = r["results"][f]
        pairs = pl.suspect_swaps(res, r["x"][f], pl.tip_indices(r["solver"]), gate_sigma=gate,
                                 thumb_pairs=pl.thumb_pip_pairs(r["solver"]))
        best = -np.inf
        if pairs:
            solver = r["solver"]
            saved = solver.q
            solver.seed(r["starts"][f])
            cost = pl.sigma_cost(res)
            for a, b in pairs:
                y = r["x"][f].copy()
                y[[a, b]] = y[[b, a]]
                alt = solver.solve(y, warm=True, commit=False)
                n_alt += 1
                if alt.ok:
                    best = max(best, cost - pl.sigma_cost(alt))
            solver.seed(saved)
        gains.append(best)
    gains = np.array(gains)
    min_gain = float(np.percentile(np.where(np.isfinite(gains), gains, -1e9),
                                   100 * (1 - GAIN_RATE)))
    return {
        "recordings": len(recs), "frames_lag1": int(len(z1)),
        "RESIDUAL_INCREASE_MM": {n: round(float(v), 2) for n, v in zip(names, s_k)},
        "PLAUSIBLE_MAX_INCREASE": round(t1, 2),
        "INCREASE_PER_DOUBLING": round(slope, 2),
        "JOINT_CHANGE_DEG": {g: round(float(v), 0) for g, v in zip(groups, limits)},
        "JOINT_CHANGE_EXPONENT": round(exponent, 2),
        "SWAP_GATE_SIGMA": round(gate, 2),
        "SWAP_MIN_GAIN": round(max(min_gain, 0.0), 1),
        "rates": {
            "residual_increase": float((z1 > t1).mean()),
            "joint_change": joint_rate1,
            "alternatives_tried": float(np.mean(np.isfinite(gains)) if len(gains) else 0.0),
            "alternative_solves_per_frame": n_alt / max(len(gains), 1),
            "alternatives_flag": float((gains > min_gain).mean()) if len(gains) else 0.0,
        },
    }


def main(argv: list[str] | None = None) -> int:
    """Print (and optionally write) the derived thresholds."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("paths", nargs="+", help="training recordings or folders (Users 1-3)")
    parser.add_argument("--every", type=int, default=3,
                        help="use every N-th recording (default 3; 1 = all)")
    parser.add_argument("--json", metavar="OUT", help="write the results as JSON")
    args = parser.parse_args(argv)
    out = derive(args.paths, args.every)
    text = json.dumps(out, indent=1)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
