"""``handbridge eval-ik``: IK accuracy and speed on synthetic hands or on labeled recordings.

Synthetic (``--synthetic N``): N frames of hands of random size (x0.8-1.2) and side, poses
within the limits (``bridge.ik.synthetic``), 0.5 mm marker noise and 0-3 missing markers per
frame. Each hand is calibrated on 120 frames of its own (the "first second"), then solved
warm frame by frame; every 10th frame is also solved cold. Reports joint-angle errors against
the truth (median, p95, per group, the DIP apart), residuals and timings, and the swap test
below (full check and residual-only; the frame interval is 1/120 s).

Data (``--data PATH ...``): each recording is calibrated on its first second (at most half of
it) and solved warm on the rest; reports the RMS marker residual, cold-start residuals on every
10th frame, and the swap test: in every frame two random fingertip labels are exchanged and
solved warm (from the true pose, ``commit=False``); the swapped labeling must be flagged, the
true one not. Three checks are scored on the same swaps (``bridge.ik.plausibility``):
``swap_detection_rate`` / ``false_flag_rate``: the full ``check_labeling`` (residual, temporal,
alternative labelings solved from the previous frame's pose); ``..._temporal``:
``check_plausibility`` with the previous pose; ``..._residual_only``: without it (the cold
case). The previous pose of a check is the last true frame that check accepted, as a tracker
keeps it, and dt_s the frames since then over the rate. ``cold_swap_detection_rate``: the swap
solved cold on every 10th frame, ``check_labeling`` without a previous pose.
``alternative_solves_per_frame`` and ``us_per_check_*`` give what the full check costs on true
frames (on top of the solve).

Timings are per hand per frame, one thread, medians of ``time.perf_counter_ns`` around
``IKSolver.solve``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from ..errors import CalibrationError, HandbridgeError  # noqa: E402
from ..markerset import default_markerset  # noqa: E402

CALIBRATION_SECONDS = 1.0
COLD_EVERY = 10
TIP_JOINTS = ("thumb_tip", "index_tip", "middle_tip", "ring_tip", "pinky_tip")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of ``handbridge eval-ik``."""
    parser.add_argument("--synthetic", type=int, metavar="N",
                        help="evaluate on N synthetic frames (default 2000 without --data)")
    parser.add_argument("--data", nargs="+", action="extend", default=[], metavar="PATH",
                        help="labeled recordings or folders (.trc/.csv/.c3d)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--json", metavar="OUT", help="write the results as JSON")


def _timed(solver, x: np.ndarray, warm: bool, commit: bool = True):
    t0 = time.perf_counter_ns()
    res = solver.solve(x, warm=warm, commit=commit)
    return res, (time.perf_counter_ns() - t0) / 1e3


def _swap_tips(x: np.ndarray, tips: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    a, b = rng.choice(tips, size=2, replace=False)
    y = x.copy()
    y[[a, b]] = y[[b, a]]
    return y


def _pct(v: list[float] | np.ndarray, q: float) -> float | None:
    v = np.asarray(v, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(np.percentile(v, q)) if len(v) else None


def _mean(v: list) -> float | None:
    return float(np.mean(v)) if len(v) else None


def _rms(values: list[np.ndarray]) -> float | None:
    v = np.concatenate(values) if values else np.empty(0)
    return float(np.sqrt(np.mean(v ** 2))) if len(v) else None


# -- synthetic --------------------------------------------------------------------------------
def evaluate_synthetic(n_frames: int, seed: int, frames_per_hand: int = 500) -> dict:
    """Joint-angle, residual and timing statistics on n_frames synthetic frames."""
    from ..ik import JOINT_GROUPS, Calibration, HandModel, IKSolver, check_labeling, is_plausible
    from ..ik.geometry import quat_xyzw_to_matrix
    from ..ik.synthetic import observe, synthetic_hand

    rng = np.random.default_rng(seed)
    base = Calibration.default()
    ms = default_markerset()
    tips = np.array([i for i, m in enumerate(ms.markers) if m.joint in TIP_JOINTS])
    errs, cold_errs, resid, warm_us, cold_us, iters = [], [], [], [], [], []
    wrist_mm, wrist_deg, swapped_flag, clean_flag, failed = [], [], [], [], 0
    swapped_flag_res, clean_flag_res = [], []
    done, hands = 0, 0
    while done < n_frames:
        n = min(frames_per_hand, n_frames - done)
        seq = synthetic_hand(base, rng, n)
        cal_q = synthetic_hand(base, rng, 120, side=seq.truth.side).q  # other poses, same hand
        cal_x = observe(seq.truth, cal_q, rng)
        cal = Calibration.estimate(cal_x, ms, side=seq.truth.side)
        solver = IKSolver(HandModel.build(cal, side=seq.truth.side))
        cold_solver = IKSolver(solver.hand)
        last = None  # (result, frame) of the last frame the full check accepted
        for f in range(n):
            start_q = solver.q if f else None
            res, us = _timed(solver, seq.markers_mm[f], warm=True)
            warm_us.append(us)
            iters.append(res.iterations)
            if not res.ok:
                failed += 1
                continue
            truth = seq.q[f]
            errs.append(np.degrees(np.abs(res.joint_angles_rad - truth[7:])))
            resid.append(res.marker_errors_mm[res.visible])
            wrist_p = truth[:3] * (np.array([-1.0, 1, 1]) if seq.truth.side == "left" else 1)
            wrist_mm.append(1e3 * np.linalg.norm(res.wrist_position_m - wrist_p))
            r_true = quat_xyzw_to_matrix(truth[3:7])
            if seq.truth.side == "left":
                r_true = np.diag([-1.0, 1, 1]) @ r_true @ np.diag([-1.0, 1, 1])
            r_est = quat_xyzw_to_matrix(res.wrist_orientation_xyzw)
            cos = np.clip((np.trace(r_true.T @ r_est) - 1) / 2, -1, 1)
            wrist_deg.append(np.degrees(np.arccos(cos)))
            prev, dt = (None, None) if last is None else (last[0], (f - last[1]) / 120.0)
            clean_flag_res.append(not is_plausible(res))
            ok = check_labeling(solver, seq.markers_mm[f], res, previous=prev, dt_s=dt,
                                start_q=start_q).ok
            clean_flag.append(not ok)
            swapped = _swap_tips(seq.markers_mm[f], tips, rng)
            sw = solver.solve(swapped, warm=True, commit=False)
            swapped_flag_res.append(not is_plausible(sw))
            swapped_flag.append(not check_labeling(solver, swapped, sw, previous=prev, dt_s=dt,
                                                   start_q=start_q).ok)
            if ok:
                last = (res, f)
            if f % COLD_EVERY == 0:
                cres, cus = _timed(cold_solver, seq.markers_mm[f], warm=False)
                cold_us.append(cus)
                if cres.ok:
                    cold_errs.append(np.degrees(np.abs(cres.joint_angles_rad - truth[7:])))
        done += n
        hands += 1
    e = np.array(errs)
    ce = np.array(cold_errs)
    non_dip = [i for i in range(e.shape[1]) if i not in JOINT_GROUPS["dip"]]
    groups = {g: {"median_deg": _pct(e[:, idx].ravel(), 50), "p95_deg": _pct(e[:, idx].ravel(), 95)}
              for g, idx in JOINT_GROUPS.items()}
    return {
        "frames": n_frames, "hands": hands, "failed_frames": failed,
        "median_joint_error_deg": _pct(e[:, non_dip].ravel(), 50),
        "p95_joint_error_deg": _pct(e[:, non_dip].ravel(), 95),
        "dip_median_joint_error_deg": groups["dip"]["median_deg"],
        "dip_p95_joint_error_deg": groups["dip"]["p95_deg"],
        "cold_median_joint_error_deg": _pct(ce[:, non_dip].ravel(), 50) if len(ce) else None,
        "cold_p95_joint_error_deg": _pct(ce[:, non_dip].ravel(), 95) if len(ce) else None,
        "joint_error_by_group": groups,
        "wrist_position_error_mm_median": _pct(wrist_mm, 50),
        "wrist_rotation_error_deg_median": _pct(wrist_deg, 50),
        "rms_residual_mm": _rms(resid),
        "iterations_warm_median": _pct(iters, 50),
        "us_per_frame_warm": _pct(warm_us, 50),
        "us_per_frame_cold": _pct(cold_us, 50),
        "swap_detection_rate": _mean(swapped_flag),
        "false_flag_rate": _mean(clean_flag),
        "swap_detection_rate_residual_only": _mean(swapped_flag_res),
        "false_flag_rate_residual_only": _mean(clean_flag_res),
    }


# -- recordings -------------------------------------------------------------------------------
def evaluate_recording(path: Path, seed: int) -> dict:
    """Calibrate on the first second of one recording, solve the rest; raw per-frame arrays."""
    from ..ik import Calibration, HandModel, IKSolver, check_labeling, check_plausibility
    from ..recordings import load_recording

    rng = np.random.default_rng(seed)
    rec = load_recording(path)
    ms = default_markerset()
    x = rec.in_markerset(ms)
    side = rec.side or "right"
    n_cal = min(int(round(CALIBRATION_SECONDS * rec.rate_hz)), len(x) // 2)
    cal = Calibration.estimate(x[:n_cal], ms, side=side, source=str(path))
    solver = IKSolver(HandModel.build(cal, side=side))
    cold_solver = IKSolver(solver.hand)
    tips = np.array([i for i, m in enumerate(ms.markers) if m.joint in TIP_JOINTS])
    out: dict[str, list] = {k: [] for k in (
        "resid", "rms", "max", "warm_us", "cold_us", "cold_rms", "iters", "clean_flag",
        "swap_flag", "swap_rms", "swap_max", "cold_swap_flag", "failed", "check_us", "alt_solves",
        "clean_flag_residual", "swap_flag_residual", "clean_flag_temporal", "swap_flag_temporal",
        "cold_swap_flag_residual")}
    # the previous pose of each check: the last true frame that check accepted, as a tracker
    # keeps it (None before the first); seconds are frame counts / rate
    last: dict[str, tuple[object, int] | None] = {"temporal": None, "full": None}
    dt_frame = 1.0 / rec.rate_hz

    def reference(mode: str, f: int) -> tuple[object, float | None]:
        ref = last[mode]
        return (None, None) if ref is None else (ref[0], (f - ref[1]) * dt_frame)

    for f in range(n_cal, len(x)):
        start_q = solver.q if f > n_cal else None
        res, us = _timed(solver, x[f], warm=True)
        out["warm_us"].append(us)
        out["iters"].append(res.iterations)
        out["failed"].append(not res.ok)
        if not res.ok:
            continue
        out["resid"].append(res.marker_errors_mm[res.visible])
        p = check_plausibility(res)
        out["rms"].append(p.rms_mm)
        out["max"].append(p.max_mm)
        out["clean_flag_residual"].append(not p.ok)
        prev_t, dt_t = reference("temporal", f)
        prev_f, dt_f = reference("full", f)
        pt = check_plausibility(res, previous=prev_t, dt_s=dt_t)
        out["clean_flag_temporal"].append(not pt.ok)
        t0 = time.perf_counter_ns()
        pf = check_labeling(solver, x[f], res, previous=prev_f, dt_s=dt_f, start_q=start_q)
        out["check_us"].append((time.perf_counter_ns() - t0) / 1e3)
        out["alt_solves"].append(pf.alternatives)
        out["clean_flag"].append(not pf.ok)
        swapped = _swap_tips(x[f], tips, rng)
        sw = solver.solve(swapped, warm=True, commit=False)
        sp = check_plausibility(sw)
        out["swap_flag_residual"].append(not sp.ok)
        out["swap_flag_temporal"].append(
            not check_plausibility(sw, previous=prev_t, dt_s=dt_t).ok)
        out["swap_flag"].append(not check_labeling(solver, swapped, sw, previous=prev_f,
                                                   dt_s=dt_f, start_q=start_q).ok)
        out["swap_rms"].append(sp.rms_mm)
        out["swap_max"].append(sp.max_mm)
        if pt.ok:
            last["temporal"] = (res, f)
        if pf.ok:
            last["full"] = (res, f)
        if f % COLD_EVERY == 0:
            cres, cus = _timed(cold_solver, x[f], warm=False)
            out["cold_us"].append(cus)
            out["cold_rms"].append(cres.residual_mm if cres.ok else np.nan)
            csw = cold_solver.solve(swapped, warm=False)
            out["cold_swap_flag_residual"].append(not check_plausibility(csw).ok)
            out["cold_swap_flag"].append(
                not check_labeling(cold_solver, swapped, csw, warm=False).ok)
    out["calibration_residual_mm"] = cal.info.get("residual_after_mm")
    return out


def evaluate_data(paths: list[str], seed: int) -> dict:
    """Pooled statistics over recordings (see module)."""
    from ..recordings import find_recordings

    files = find_recordings(paths)
    pooled: dict[str, list] = {}
    errors = []
    for i, path in enumerate(files):
        try:
            r = evaluate_recording(path, seed + i)
        except (CalibrationError, HandbridgeError) as exc:
            errors.append(f"{path}: {exc}")
            continue
        for k, v in r.items():
            if isinstance(v, list):
                pooled.setdefault(k, []).extend(v)
    if not pooled:
        raise CalibrationError("no recording could be evaluated: " + "; ".join(errors[:5]))
    flag = np.array(pooled["swap_flag"], dtype=bool)
    return {
        "recordings": len(files) - len(errors), "recordings_failed": errors,
        "frames": len(pooled["warm_us"]), "failed_frames": int(np.sum(pooled["failed"])),
        "rms_residual_mm": _rms(pooled["resid"]),
        "median_frame_residual_mm": _pct(pooled["rms"], 50),
        "p95_frame_residual_mm": _pct(pooled["rms"], 95),
        "p95_frame_max_marker_error_mm": _pct(pooled["max"], 95),
        "cold_rms_residual_mm": _rms([np.array(pooled["cold_rms"])]),
        "cold_p95_frame_residual_mm": _pct(pooled["cold_rms"], 95),
        "iterations_warm_median": _pct(pooled["iters"], 50),
        "us_per_frame_warm": _pct(pooled["warm_us"], 50),
        "us_per_frame_cold": _pct(pooled["cold_us"], 50),
        "swap_detection_rate": float(flag.mean()) if len(flag) else None,
        "false_flag_rate": _mean(pooled["clean_flag"]),
        "swap_detection_rate_temporal": _mean(pooled["swap_flag_temporal"]),
        "false_flag_rate_temporal": _mean(pooled["clean_flag_temporal"]),
        "swap_detection_rate_residual_only": _mean(pooled["swap_flag_residual"]),
        "false_flag_rate_residual_only": _mean(pooled["clean_flag_residual"]),
        "cold_swap_detection_rate": _mean(pooled.get("cold_swap_flag", [])),
        "cold_swap_detection_rate_residual_only": _mean(pooled.get("cold_swap_flag_residual",
                                                                   [])),
        "alternative_solves_per_frame": _mean(pooled["alt_solves"]),
        "us_per_check_mean": _mean(pooled["check_us"]),
        "us_per_check_p99": _pct(pooled["check_us"], 99),
        "swap_rms_median_mm": _pct(pooled["swap_rms"], 50),
        "swap_max_p5_mm": _pct(pooled["swap_max"], 5),
    }


def _fmt(v: object) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def run(args: argparse.Namespace) -> int:
    """Run the evaluation(s), print a summary, optionally write JSON."""
    results: dict = {}
    n_syn = args.synthetic if args.synthetic is not None else (0 if args.data else 2000)
    if n_syn < 0:
        print(f"handbridge eval-ik: --synthetic must be >= 0, got {n_syn}", file=sys.stderr)
        return 2
    try:
        if n_syn:
            results["synthetic"] = evaluate_synthetic(n_syn, args.seed)
        if args.data:
            results["data"] = evaluate_data(args.data, args.seed)
    except HandbridgeError as exc:
        print(f"handbridge eval-ik: {exc}", file=sys.stderr)
        return 1
    top = dict(results.get("synthetic", {}))
    for k, v in results.get("data", {}).items():
        if k in ("rms_residual_mm", "swap_detection_rate", "false_flag_rate",
                 "us_per_frame_warm", "us_per_frame_cold") or k not in top:
            top[k] = v
    summary = {k: top.get(k) for k in (
        "median_joint_error_deg", "p95_joint_error_deg", "rms_residual_mm",
        "us_per_frame_warm", "us_per_frame_cold", "swap_detection_rate", "false_flag_rate")}
    for section, r in results.items():
        print(f"== {section}")
        for k, v in r.items():
            if isinstance(v, dict):
                for g, gv in v.items():
                    print(f"  {k}.{g}: " + ", ".join(f"{a}={_fmt(b)}" for a, b in gv.items()))
            elif isinstance(v, list):
                print(f"  {k}: {len(v)}" + (f" (first: {v[0]})" if v else ""))
            else:
                print(f"  {k}: {_fmt(v)}")
    if args.json:
        Path(args.json).write_text(json.dumps({**summary, **results}, indent=1) + "\n")
    return 0
