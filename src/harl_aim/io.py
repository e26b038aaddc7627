"""Atomic writes: a result file is either complete or absent, never half-written, and
readable as any file the user creates (mode 0666 less the umask, not mkstemp's 0600); a result
folder is written whole in a scratch folder beside it, then renamed into place."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


FILE_MODE = 0o666 & ~_umask()
"""The mode of the files we write, as open() would create them."""


def atomic_write_text(path: Path, text: str) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_json(path: Path, data: Any) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True, allow_nan=True) + "\n")


def atomic_write_with(path: Path, write: Callable[[Path], None]) -> None:
    """Call `write(tmp)` to write a temporary file beside `path`, then rename it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(Path(tmp))
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def written_whole(out: Path) -> Iterator[Path]:
    """A result folder written whole: the block writes into the scratch folder it is given
    (`.NAME.tmp-PID` beside `out`); when the block ends, the scratch folder is renamed to
    `out`, and only then does what `out` held before go. If the block raises (a fault,
    Ctrl-C), the scratch folder is removed and `out` stays as it was."""
    out = Path(out)
    scratch = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    shutil.rmtree(scratch, ignore_errors=True)
    try:
        yield scratch
        out.parent.mkdir(parents=True, exist_ok=True)
        if out.exists():
            old = out.with_name(f".{out.name}.old-{os.getpid()}")
            os.replace(out, old)
            os.replace(scratch, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(scratch, out)
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        raise


def leftovers(parent: Path, name: str = "*") -> list[Path]:
    """What `written_whole` leaves in `parent` for `name` when its process is killed midway:
    scratch folders, and old folders whose replacement was under way."""
    return [*Path(parent).glob(f".{name}.tmp-*"), *Path(parent).glob(f".{name}.old-*")]


def holds_files(folder: Path) -> bool:
    """`folder` exists and is not empty."""
    folder = Path(folder)
    return folder.is_dir() and any(folder.iterdir())
