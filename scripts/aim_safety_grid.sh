#!/bin/sh
# The AIM-safety acceptance grid: the three reservation methods at 450, 900 and 1200
# veh/lane/h, HV shares 0, 0.2, 0.5 and 0.8, SEEDS seeds (default 3) x 1 h each, one
# `harl-aim sweep` per flow into OUT/flowF. Completed runs are kept, so a rerun (with more
# seeds, or after an interruption) only runs what is missing. Run it with the venv active
# (`. .venv/bin/activate`).
set -e
OUT=${1:-results/aim-safety}
SEEDS=${2:-3}
for flow in 450 900 1200; do
    harl-aim sweep --flow "$flow" --methods reservation,fcfs-vtl,fcfs-vtl-platoon \
        --hv-shares 0,0.2,0.5,0.8 --seeds "$SEEDS" --duration 3600 --no-progress \
        --out "$OUT/flow$flow"
done
