"""Where SUMO's programs are: the `eclipse-sumo` wheel ships them, so no SUMO_HOME is needed."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from harl_aim.errors import UsageError


def sumo_home() -> Path:
    """SUMO's install folder: $SUMO_HOME if set, else the `eclipse-sumo` package's."""
    if os.environ.get("SUMO_HOME"):
        return Path(os.environ["SUMO_HOME"])
    try:
        import sumo  # the eclipse-sumo wheel; imported here, never at module import time
    except ImportError as exc:
        raise UsageError("SUMO is not installed: run `make test` or "
                         "`pip install eclipse-sumo==1.28.*`") from exc
    return Path(sumo.SUMO_HOME)


def binary(name: str) -> str:
    """Full path of a SUMO program such as `sumo`, `sumo-gui` or `netconvert`."""
    candidate = sumo_home() / "bin" / name
    if candidate.exists():
        return str(candidate)
    found = shutil.which(name)
    if found is None:
        raise UsageError(f"SUMO program {name!r} not found under {sumo_home()} or on PATH")
    return found


def netconvert(args: list[str]) -> None:
    """Run netconvert; a failure raises with netconvert's own message."""
    proc = subprocess.run([binary("netconvert"), *args], capture_output=True, text=True)
    if proc.returncode != 0:
        msg = (proc.stderr or proc.stdout).strip().splitlines()
        errors = [line for line in msg if "rror" in line] or msg
        raise UsageError(f"netconvert failed: {errors[0] if errors else proc.returncode}")
