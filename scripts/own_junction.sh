#!/bin/sh
# Issue 13's layout-free check: one `harl` policy with the local view (`--observation local`)
# trained on two nets, the generated junction and a 4-way with 3 incoming lanes per approach,
# then run on two nets it never saw, a T-junction and a 5-arm junction with angled arms (built
# with netconvert's defaults, turnarounds included), beside every rule-based method:
# `harl-aim sweep` per net at FLOW veh/lane/h, HV shares 0.2 and 0.8, SEEDS seeds x 1 h.
# Both steps resume: the training from its checkpoint, the sweeps from their complete runs.
# Run it with the venv active (`. .venv/bin/activate`):
#   scripts/own_junction.sh [OUT] [EPOCHS] [SEEDS] [FLOW]
set -e
OUT=${1:-results/own-junction}
EPOCHS=${2:-24}
SEEDS=${3:-1}
FLOW=${4:-450}
mkdir -p "$OUT/nets"
python -c "
import sys
from harl_aim.scenario.examples import five_arms, four_way_three_lanes, t_junction
for build in (t_junction, four_way_three_lanes, five_arms):
    build(sys.argv[1], turnarounds=True)" "$OUT/nets"
RESUME=""
[ -f "$OUT/train/checkpoints/last.pt" ] && RESUME=--resume
harl-aim train --method harl --observation local \
    --mix-nets "default,$OUT/nets/four-way-3.net.xml" --mix-flows 450,900 --hv-share 0.5 \
    --arrival window --reward-scale 0.01 --rewards safety --hold-rule 0 \
    --epochs "$EPOCHS" --checkpoint-every 4 --seed 1 --no-progress $RESUME --out "$OUT/train"
for net in t-junction five-arms; do
    harl-aim sweep --net "$OUT/nets/$net.net.xml" --flow "$FLOW" \
        --methods harl,fixed-time,lqf,fcfs-vtl,fcfs-vtl-platoon,reservation,sumo-priority \
        --checkpoint "harl=$OUT/train/policy.pt" --hv-shares 0.2,0.8 --seeds "$SEEDS" \
        --duration 3600 --no-progress --out "$OUT/$net"
done
