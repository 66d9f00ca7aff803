#!/bin/bash
# A two-hand tracking frame in process, back to back and after a 3.8 ms pause (a 240 Hz
# frame's gap), asleep, in a busy loop, and asleep with a CPU latency request of 0 us (root):
# three alternating rounds. Run from the repository root: bash docs/bench/pace_1221/run.sh
set -e
fc() { python -m bridge.evaluation.frame_cost --hands 2 --occlusion-bursts --frames 2400 "$@"; }
cpu0() {
    python -c "
from bridge.cpu_latency import CpuLatencyRequest
from bridge.evaluation import frame_cost
with CpuLatencyRequest(0) as request:
    print('cpu latency request:', request.state)
    frame_cost.main('--hands 2 --occlusion-bursts --frames 2400 --pace-ms 3.8'.split())
"
}
for round in 1 2 3; do
    for variant in none sleep busy cpu0; do
        echo "== round $round, $variant, $(date -u +%H:%M:%S) UTC"
        case $variant in
            none) fc ;;
            sleep) fc --pace-ms 3.8 ;;
            busy) fc --pace-ms 3.8 --pace-busy ;;
            cpu0) cpu0 ;;
        esac 2>&1 | grep -E "^(tracking|with CNN|cpu latency)"
    done
done
