#!/bin/sh
# The AIM-safety acceptance on two nets built with netconvert (harl_aim.scenario.examples):
# a T-junction and a 4-way junction with 3 incoming lanes per approach. The three reservation
# methods at 450 and 900 veh/lane/h, HV shares 0.2 and 0.8, SEEDS seeds (default 1) x 1 h.
# Run it with the venv active (`. .venv/bin/activate`).
set -e
OUT=${1:-results/aim-other-nets}
SEEDS=${2:-1}
mkdir -p "$OUT/nets"
python -c "
import sys
from harl_aim.scenario.examples import four_way_three_lanes, t_junction
t_junction(sys.argv[1]); four_way_three_lanes(sys.argv[1])" "$OUT/nets"
for net in t-junction four-way-3; do
    for flow in 450 900; do
        harl-aim sweep --net "$OUT/nets/$net.net.xml" --flow "$flow" \
            --methods reservation,fcfs-vtl,fcfs-vtl-platoon --hv-shares 0.2,0.8 \
            --seeds "$SEEDS" --duration 3600 --no-progress --out "$OUT/$net/flow$flow"
    done
done
