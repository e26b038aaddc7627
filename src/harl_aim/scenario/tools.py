"""Where SUMO's programs are, and netconvert run on them: the `eclipse-sumo` wheel ships them, so
no SUMO_HOME is needed. Here in `scenario` because building a scenario runs netconvert; `sim`
finds `sumo` through it too. Nothing of SUMO is imported at module import time."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from harl_aim.errors import UsageError


def _bin_folders() -> list[Path]:
    """Where SUMO's programs may be: the `eclipse-sumo` wheel first, then $SUMO_HOME/bin.

    The wheel comes first because importing libsumo points $SUMO_HOME at its data folder,
    which holds no programs.
    """
    folders = []
    try:
        import sumo  # the eclipse-sumo wheel; imported here, never at module import time
        folders.append(Path(sumo.SUMO_HOME) / "bin")
    except ImportError:
        pass
    if os.environ.get("SUMO_HOME"):
        folders.append(Path(os.environ["SUMO_HOME"]) / "bin")
    return folders


def binary(name: str) -> str:
    """Full path of a SUMO program such as `sumo`, `sumo-gui` or `netconvert`."""
    for folder in _bin_folders():
        if (folder / name).exists():
            return str(folder / name)
    found = shutil.which(name)
    if found is None:
        raise UsageError(f"SUMO program {name!r} not found: install SUMO with `make test` or "
                         "`pip install eclipse-sumo==1.28.*`")
    return found


def netconvert(args: list[str]) -> None:
    """Run netconvert; a failure raises with netconvert's own message."""
    proc = subprocess.run([binary("netconvert"), *args], capture_output=True, text=True)
    if proc.returncode != 0:
        msg = (proc.stderr or proc.stdout).strip().splitlines()
        errors = [line for line in msg if "rror" in line] or msg
        raise UsageError(f"netconvert failed: {errors[0] if errors else proc.returncode}")
