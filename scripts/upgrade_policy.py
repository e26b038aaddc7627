"""Rewrite a policy file or checkpoint of format 1 (before policies carried their decision
settings) as format 2, in place and atomically: its control zone from its training settings,
and the SUMO step and junction layout of the scenario it was trained on, rebuilt from the
scenario settings it carries. The actors, memories and log are kept as they are."""

from __future__ import annotations

import argparse
import hashlib
import sys
import tempfile
from pathlib import Path

from harl_aim.errors import UsageError
from harl_aim.rl import checkpoint
from harl_aim.scenario import ScenarioConfig, build_scenario


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("files", type=Path, nargs="+", help="policy files or checkpoints (.pt)")
    args = p.parse_args()
    try:
        for path in args.files:
            data = checkpoint.read(path)
            if not isinstance(data, dict) or data.get("format") != 1:
                raise UsageError(f"{path} is not a harl-aim checkpoint of format 1")
            before = hashlib.sha256(path.read_bytes()).hexdigest()
            with tempfile.TemporaryDirectory(prefix="upgrade-") as tmp:
                scenario = build_scenario(ScenarioConfig(**data["info"]["scenario"]), Path(tmp),
                                          end_time=1.0, seed=1)
                upgraded = checkpoint.upgrade_format_1(data, scenario)
            checkpoint.save(path, upgraded)
            after = hashlib.sha256(path.read_bytes()).hexdigest()
            print(f"{path}: format 1 (sha256 {before[:12]}) -> format {checkpoint.FORMAT} "
                  f"(sha256 {after[:12]}), control zone {upgraded['decision']['control_zone']:g}"
                  f" m, layout {upgraded['layout']['signature']}")
    except UsageError as exc:
        print(f"upgrade_policy: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
