#!/usr/bin/env bash
# The publisher beside a bridge that calibrates both hands itself (no --calibration: the
# bridge's auto-calibration, bridge/auto_calibration.py), each at its default real-time priority.
# Prints the publisher's line after 6 s (how late its frames went out, how many it sent) and
# the bridge's calibration lines. Run from a checkout with its .venv: bash docs/bench/autocal_1222/run.sh
set -u
log=$(mktemp -d)
.venv/bin/handbridge serve --hands 2 --listen tcp/127.0.0.1:7491 > "$log/serve.log" 2>&1 &
bridge=$!
sleep 5
timeout 7 .venv/bin/handbridge publish --connect tcp/127.0.0.1:7491 --loop \
    bridge/data/demo_left.trc bridge/data/demo_right.trc > "$log/publish.log" 2>&1
kill -INT "$bridge"; wait "$bridge"
echo "$(git rev-parse --short HEAD)$(git diff --quiet || echo +changes): $(grep -h 'sent .* in 6' "$log/publish.log")"
grep -h "calibrated from" "$log/serve.log" | sed 's/^.*INFO /  /'
rm -r "$log"
