"""Copy a trained policy into the package as the shipped one, with its training log and a
metadata file: scenario, flow, seed, training budget, commit, and the evaluation figures it
gave (read from a `harl-aim compare` folder that evaluated it).

    python scripts/ship_policy.py results/train/harl-900 harl --trained-at c27d2d1 \
        --compare results/reproduce/hv0.8

`--controller harl-shield` ships a `harl` policy as that controller's own (trained behind its
shield), into harl_aim/policies/harl-shield, with that controller's runs as its evaluation.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

from harl_aim.control.learned import shipped_policy
from harl_aim.errors import UsageError
from harl_aim.io import atomic_write_json
from harl_aim.rl import checkpoint
from harl_aim.rl.process import LEARNED_METHODS
from harl_aim.rl.trainer import trained_policy


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="folder written by `harl-aim train`")
    p.add_argument("method", choices=sorted(LEARNED_METHODS))
    p.add_argument("--compare", type=Path, help="`harl-aim compare` folder that evaluated it")
    p.add_argument("--trained-at", required=True, help="commit whose code trained the policy")
    p.add_argument("--controller", help="the controller it ships for, when not the method "
                   "itself (e.g. harl-shield)")
    p.add_argument("--last", action="store_true",
                   help="ship the last epoch's policy.pt, not the best epoch's best.pt")
    args = p.parse_args()
    name = args.controller or args.method
    source = args.run / "policy.pt" if args.last else trained_policy(args.run)
    data = checkpoint.load(source, args.method)
    info = data["info"]
    # the budget from the log, which a run folder keeps beside its policies: the resumable
    # checkpoint (GBs of replay memories) is not needed to ship, and a kept candidate has none
    with open(args.run / "train.csv", newline="") as f:
        log = list(csv.DictReader(f))
    if not log:
        p.error(f"{args.run / 'train.csv'} holds no epoch")
    # the policy's own budget: the epochs up to the one it is (a run may have gone on after)
    upto = [row for row in log if info.get("epoch") is None or int(row["epoch"]) <= info["epoch"]]
    if not upto:
        p.error(f"{args.run / 'train.csv'} holds no epoch up to the policy's ({info['epoch']})")
    wall = sum(float(row["wall_s"]) for row in upto)
    epochs, decisions = int(upto[-1]["epoch"]), int(float(upto[-1]["decisions"]))
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                            check=False).stdout.strip()
    evaluation = {}
    if args.compare:
        for metrics in sorted((args.compare / "runs" / name).glob("flow*/seed*/"
                                                                         "metrics.json")):
            config = json.loads((metrics.parent / "config.json").read_text())
            if config.get("policy", {}).get("sha256") is None:
                continue
            key = f"{metrics.parent.parent.name}/{metrics.parent.name}"
            evaluation[key] = {"metrics": json.loads(metrics.read_text()),
                               "policy_sha256": config["policy"]["sha256"]}
    target = shipped_policy(name)
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, target)
    shutil.copyfile(args.run / "train.csv", target.parent / "train.csv")
    atomic_write_json(target.parent / "meta.json", {
        "method": args.method, "controller": name, "source": str(source),
        "epoch": info.get("epoch"),
        "settings": info.get("train") and {k: info[k] for k in ("train", "scenario", "sac")},
        "training": {"epochs": epochs, "lower_steps": decisions,
                     "simulated_s": epochs * info["train"]["episode_length"],
                     "wall_s": round(wall, 1)},
        "trained_at_commit": args.trained_at, "shipped_at_commit": commit,
        "evaluation": evaluation})
    size = sum(f.stat().st_size for f in target.parent.iterdir()) / 1e6
    print(f"shipped {source} as {target} ({size:.1f} MB with its log and meta.json)")
    return 0


def run() -> int:
    """`main`, with a missing or broken run folder as one line and exit 2, before any copy."""
    try:
        return main()
    except (UsageError, OSError, KeyError, ValueError) as exc:
        print(f"ship_policy: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(run())
