#!/usr/bin/env bash
# `handbridge label` over every two-hand take of a folder (default: han2018 User 4 capture2,
# the validation user): with a calibration file for both hands, with each hand calibrated on
# the way, and twice (--two-pass: each hand calibrated from the first pass's labels for the
# second); the totals: frames, fully right, with a CNN call, ms a frame.
# Run from a checkout with its .venv:
#   bash docs/bench/label_1225/run.sh [FOLDER] [CALIBRATION]
set -eu
folder=${1:-../shared/data/han2018/User4/capture2}
calibration=${2:-bridge/data/han2018_user4_ik_calibration.json}
out=$(mktemp -d)
for mode in file auto two-pass; do
    flags=()
    [ "$mode" = file ] && flags=(--calibration "$calibration")
    [ "$mode" = two-pass ] && flags=(--two-pass)
    for left in "$folder"/*_left.*; do
        right=${left/_left./_right.}
        [ -e "$right" ] || continue
        take=$(basename "${left%_left.*}")
        .venv/bin/handbridge label "$left" "$right" "${flags[@]}" \
            --out "$out/$mode/$take" > /dev/null 2>> "$out/$mode.log"
    done
    .venv/bin/python - "$out/$mode" "$mode" <<'PY'
import json, sys
from pathlib import Path
runs = [json.loads(p.read_text()) for p in sorted(Path(sys.argv[1]).glob("*/summary.json"))]
frames = sum(r["frames_scored"] for r in runs)
right = sum(round(r["frames_right"] * r["frames_scored"]) for r in runs)
cnn = sum(r["cnn_frames"] for r in runs)
ms = sum(r["ms_per_frame"] * r["frames"] for r in runs) / sum(r["frames"] for r in runs)
print(f"{sys.argv[2]}: {len(runs)} takes, {frames} frames, {100 * right / frames:.2f} % fully "
      f"right ({frames - right} wrong), {cnn} with a CNN call, {ms:.2f} ms a frame")
PY
done
rm -r "$out"
