"""Figures drawn from saved records only (never from a live run): training curves from the
`train.csv` of `harl-aim train`."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from harl_aim.errors import UsageError
from harl_aim.io import atomic_write_with


def read_training_log(run: Path) -> tuple[str, list[dict[str, float]]]:
    """The method (from the agent columns) and the rows of a training run's train.csv."""
    path = Path(run) / "train.csv"
    if not path.is_file():
        raise UsageError(f"{path} does not exist (is {run} a `harl-aim train` folder?)")
    with path.open(newline="") as f:
        rows = [{k: float(v) if v not in ("", None) else math.nan for k, v in r.items()}
                for r in csv.DictReader(f)]
    if not rows or ("train/agent0/episode_reward" not in rows[0] and \
            "train/agent1/episode_reward" not in rows[0]):
        raise UsageError(f"{path} holds no training epochs")
    method = "sac" if "train/agent0/episode_reward" in rows[0] else "harl"
    return method, rows


def plot_training(runs: list[Path], out: Path) -> Path:
    """Per-agent return per CAV task (the paper's Figure 7), C and t_cross of the training
    episodes, against simulated hours trained; one line per run and agent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for run in runs:
        method, rows = read_training_log(run)
        hours = [r["sim_time_s"] / 3600 for r in rows]
        label = f"{method} ({Path(run).name})"
        agents = [0] if method == "sac" else [1, 2, 3, 4]
        for a in agents:
            axes[0].plot(hours, [r[f"train/agent{a}/episode_reward"] for r in rows],
                         marker=".", label=f"{label} agent {a}")
        axes[1].plot(hours, [r["sim/collisions_per_h"] for r in rows], marker=".", label=label)
        axes[2].plot(hours, [r["sim/t_cross_s"] for r in rows], marker=".", label=label)
    titles = ["return per CAV task", "collisions per hour (C)", "mean crossing time t_cross [s]"]
    for ax, title in zip(axes, titles):
        ax.set_title(title)
        ax.set_xlabel("simulated hours trained")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_yscale("symlog", linthresh=100)
    fig.tight_layout()
    out = Path(out)
    atomic_write_with(out, lambda tmp: fig.savefig(tmp, format=out.suffix.lstrip(".") or "png",
                                                   dpi=110))
    plt.close(fig)
    return out
