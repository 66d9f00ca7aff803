#!/usr/bin/env bash
# `handbridge label` over a folder of takes (default: han2018 User 4 capture2, the validation
# user): with a calibration file for both hands, with each hand calibrated on the way, and
# twice (--two-pass: each hand calibrated from the first pass's labels for the second); the
# totals: takes, frames, fully right, with a CNN call. Run from a checkout with its .venv:
#   bash docs/bench/label_1225/run.sh [FOLDER] [CALIBRATION]
set -eu
folder=${1:-../shared/data/han2018/User4/capture2}
calibration=${2:-bridge/data/han2018_user4_ik_calibration.json}
out=$(mktemp -d)
for mode in file auto two-pass; do
    flags=()
    [ "$mode" = file ] && flags=(--calibration "$calibration")
    [ "$mode" = two-pass ] && flags=(--two-pass)
    .venv/bin/handbridge label "$folder" "${flags[@]}" --out "$out/$mode" \
        > /dev/null 2>> "$out/$mode.log"
    .venv/bin/python - "$out/$mode/summary.json" "$mode" <<'PY'
import json, sys
t = json.load(open(sys.argv[1]))
wrong = t["frames_scored"] - round(t["frames_right"] * t["frames_scored"])
print(f"{sys.argv[2]}: {t['takes']} takes, {t['frames_scored']} frames, "
      f"{100 * t['frames_right']:.2f} % fully right ({wrong} wrong), "
      f"{t['cnn_frames']} with a CNN call")
PY
done
rm -r "$out"
