"""The layering of docs/design.md ("Layers") holds: import-linter's contract in pyproject.toml
passes, and it keeps the order that matters (rl below env, scenario below sim)."""

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _layers() -> list[str]:
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"][
        "contracts"]
    (layers,) = [c["layers"] for c in contracts if c["type"] == "layers"]
    return layers


def _rank(package: str) -> int:
    return next(i for i, layer in enumerate(_layers())
                if package in [p.strip() for p in layer.split("|")])


def test_the_contract_orders_the_packages_as_designed():
    order = ["harl_aim.cli", "harl_aim.experiments", "harl_aim.evaluate", "harl_aim.env",
             "harl_aim.rl", "harl_aim.reservation", "harl_aim.sim", "harl_aim.scenario",
             "harl_aim.errors"]
    assert [_rank(p) for p in order] == sorted(_rank(p) for p in order)
    assert _rank("harl_aim.rl") > _rank("harl_aim.env") > _rank("harl_aim.cli")
    assert _rank("harl_aim.scenario") > _rank("harl_aim.sim")


@pytest.mark.skipif(shutil.which("lint-imports") is None and not
                    (Path(sys.executable).parent / "lint-imports").is_file(),
                    reason="import-linter is not installed (pip install -e '.[dev]')")
def test_import_linter_contract_is_kept():
    exe = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")
    proc = subprocess.run([exe, "--config", str(ROOT / "pyproject.toml")], capture_output=True,
                          text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stdout[-3000:]
    assert "1 kept, 0 broken" in proc.stdout
