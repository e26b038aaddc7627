"""Figures drawn from saved records only (never from a live run): training curves from the
`train.csv` of `harl-aim train`, bars of a comparison and the HV-share sweep from each run's
metrics.json, and time-space diagrams and conflict-point occupancy from a run's trace.csv."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from harl_aim.errors import UsageError
from harl_aim.io import atomic_write_with
from harl_aim.rl.process import LEARNED_METHODS
from harl_aim.scenario.conflicts import ConflictPoints
from harl_aim.scenario.netfile import TURNS as TURN_NAMES
from harl_aim.scenario.netfile import NetFile


def read_training_log(run: Path) -> tuple[str, tuple[int, ...], list[dict[str, float]]]:
    """The method and its agents (from the agent columns) and the rows of a training run's
    train.csv."""
    path = Path(run) / "train.csv"
    if not path.is_file():
        raise UsageError(f"{path} does not exist (is {run} a `harl-aim train` folder?)")
    with path.open(newline="") as f:
        rows = [{k: float(v) if v not in ("", None) else math.nan for k, v in r.items()}
                for r in csv.DictReader(f)]
    agents = tuple(sorted(int(k.split("/")[1].removeprefix("agent")) for k in rows[0]
                          if k.startswith("train/agent") and k.endswith("/episode_reward"))) \
        if rows else ()
    if not agents:
        raise UsageError(f"{path} holds no training epochs")
    method = next((name for name, process in LEARNED_METHODS.items()
                   if process.agents == agents), "unknown method")
    return method, agents, rows


def plot_training(runs: list[Path], out: Path) -> Path:
    """Per-agent return per CAV task (the paper's Figure 7), C and t_cross of the training
    episodes, against simulated hours trained; one line per run and agent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for run in runs:
        method, agents, rows = read_training_log(run)
        hours = [r["sim_time_s"] / 3600 for r in rows]
        label = f"{method} ({Path(run).name})"
        for a in agents:
            axes[0].plot(hours, [r[f"train/agent{a}/episode_reward"] for r in rows],
                         marker=".", label=f"{label} agent {a}")
        axes[1].plot(hours, [r["sim/collisions_per_h"] for r in rows], marker=".", label=label)
        axes[2].plot(hours, [r["sim/t_cross_s"] for r in rows], marker=".", label=label)
    titles = [("return per CAV task", "return (log beyond ±100)"),
              ("collisions per hour (C)", "C [1/h]"),
              ("mean crossing time t_cross [s]", "t_cross [s]")]
    for ax, (title, ylabel) in zip(axes, titles):
        ax.set_title(title)
        ax.set_xlabel("simulated hours trained")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_yscale("symlog", linthresh=100)
    fig.suptitle("training episodes (stochastic policy), one point per epoch: "
                 + ", ".join(str(Path(run).name) for run in runs))
    fig.tight_layout()
    return _save(fig, out)


BAR_METRICS = (("collisions_per_hour", "C [1/h]"), ("t_cross_mean", "t_cross [s]"),
               ("fuel_ml_per_vehicle", "F [ml/veh]"))


SYMLOG_ABOVE = 50.0
"""A collision panel whose largest bar or mark is above this [1/h] gets a logarithmic axis
above 1."""


def plot_bars(results: dict[float, dict[str, list[dict]]], out: Path, title: str = "",
              paper: dict[float, dict[str, dict[str, float]]] | None = None) -> Path:
    """Bars of C, t_cross and F per method (colour) and flow (group), the mean over seeds;
    `results` as `compare_tables.collect` returns it. Error bars show the 95 % interval where
    there are two seeds or more, cut at 0 (none of these can be negative); `paper` (flow ->
    method -> metric -> value) draws the paper's figure as a black mark on the bar."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from harl_aim.report.stats import mean_ci

    flows = sorted(results)
    methods = list(dict.fromkeys(m for f in flows for m in results[f]))
    fig, axes = plt.subplots(1, len(BAR_METRICS), figsize=(15, 4.2))
    width = 0.8 / max(len(methods), 1)
    for ax, (attr, label) in zip(axes, BAR_METRICS):
        top = 0.0
        for i, method in enumerate(methods):
            x = np.arange(len(flows)) + (i - (len(methods) - 1) / 2) * width
            stats = [mean_ci([r[attr] for r in results[f].get(method, [])]) for f in flows]
            means = np.array([m for m, _ in stats])
            half = np.array([h for _, h in stats])
            shown = np.nan_to_num(means)
            low = np.where(np.isnan(half), 0.0, np.minimum(np.nan_to_num(half), shown))
            high = np.nan_to_num(half)
            ax.bar(x, shown, width, label=method)
            for xi, m in zip(x, means):  # a bar of height 0 is there: say so
                if m == 0:
                    ax.annotate("0", (xi, 0), ha="center", va="bottom", fontsize=7,
                                xytext=(0, 2), textcoords="offset points")
            if np.isfinite(half).any():
                ax.errorbar(x, shown, yerr=[low, high], fmt="none", ecolor="black", capsize=2,
                            elinewidth=0.8)
            top = max(top, float(np.max(shown + high)))
            marks = [(paper or {}).get(f, {}).get(method, {}).get(attr) for f in flows]
            if any(v is not None for v in marks):
                xs = [xi for xi, v in zip(x, marks) if v is not None]
                vs = [v for v in marks if v is not None]
                ax.scatter(xs, vs, marker="_", s=max(200.0, 900 * width), color="black",
                           linewidths=2, zorder=3, label="paper")
                top = max(top, max(vs))
        ax.set_ylim(0, top * 1.08 if top > 0 else 1.0)  # 0 at the bottom, even when all are 0
        if attr == "collisions_per_hour" and top > SYMLOG_ABOVE:
            # the paper's single-level SAC has 185-996 per hour: on a linear axis it flattens
            # every other bar; linear up to 1, logarithmic above, 0 still at the bottom
            ax.set_yscale("symlog", linthresh=1.0)
            ax.set_ylim(0, top * 1.5)
            label = f"{label}, log above 1"
        ax.set_xticks(np.arange(len(flows)), [f"{f:g}" for f in flows])
        ax.set_xlabel("flow [veh/lane/h]")
        ax.set_ylabel(label)
        ax.set_title(label)
        ax.grid(axis="y", alpha=0.3)
    legend: dict[str, object] = {}  # every panel's entries, once each
    for ax in axes:
        for handle, name in zip(*ax.get_legend_handles_labels()):
            legend.setdefault(name, handle)
    fig.legend(list(legend.values()), list(legend), loc="lower center",
               ncol=min(len(legend), 8), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.08, 1, 1))  # room for the legend below the panels
    return _save(fig, out)


def plot_sweep(results: dict[float, dict[str, list[dict]]], flow: float, out: Path,
               demand: Path | None = None) -> Path:
    """C, t_cross and F against the share of CAVs (1 - HV share), one line per method;
    `results` maps HV share -> method -> the metrics of each seed; `demand`: the runs' demand
    file (then `flow` set no arrivals)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from harl_aim.report.stats import mean_ci

    shares = sorted(results)
    methods = list(dict.fromkeys(m for h in shares for m in results[h]))
    fig, axes = plt.subplots(1, len(BAR_METRICS), figsize=(15, 4.2))
    for ax, (attr, label) in zip(axes, BAR_METRICS):
        for method in methods:
            xs = [1 - h for h in shares if method in results[h]]
            stats = [mean_ci([r[attr] for r in results[h][method]]) for h in shares
                     if method in results[h]]
            ax.errorbar(xs, [m for m, _ in stats], yerr=[0 if e != e else e for _, e in stats],
                        marker="o", capsize=2, label=method)
        ax.set_xlabel("share of CAVs")
        ax.set_title(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{f'demand {demand}' if demand else f'{flow:g} veh/lane/h'}, mean and 95 % "
                 "CI over seeds")
    fig.tight_layout()
    return _save(fig, out)


def _save(fig, out: Path) -> Path:
    import matplotlib.pyplot as plt

    out = Path(out)
    atomic_write_with(out, lambda tmp: fig.savefig(tmp, format=out.suffix.lstrip(".") or "png",
                                                   dpi=110))
    plt.close(fig)
    return out


def plot_time_space(trace: np.ndarray, net: NetFile, out: Path, title: str = "") -> Path:
    """Distance to the stop line against time of every vehicle that enters the junction from
    the first approach, one panel per incoming lane (so that no two lanes' trajectories cross),
    CAVs in colour, HVs grey; below 0 the vehicle is in the junction. `trace` is
    `metrics.trace.read_trace`'s array."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    approach = net.movements[0].from_edge
    lanes = sorted({m.from_lane for m in net.movements if m.from_edge == approach})
    fig, axes = plt.subplots(len(lanes), 1, figsize=(10, 2.6 * len(lanes) + 0.8), sharex=True,
                             squeeze=False)
    for ax, lane in zip(axes[:, 0], lanes):
        mine = [m for m in net.movements if m.from_lane == lane]
        rows = trace[np.isin(trace[:, 2], [m.index for m in mine])]
        for k in np.unique(rows[:, 1]):
            r = rows[rows[:, 1] == k]
            hv = bool(r[0, 5])
            ax.plot(r[:, 0], r[:, 3], lw=0.8, color="0.6" if hv else "tab:blue",
                    alpha=0.8 if hv else 1.0)
        ax.axhline(0.0, color="k", lw=0.8)
        turns = ", ".join(sorted({TURN_NAMES.get(m.direction, m.direction) for m in mine}))
        ax.set_title(f"approach {approach}, lane {lane} ({turns})", fontsize=9)
        ax.set_ylabel("to the stop line [m]")
        ax.set_ylim(-30, 160)
        ax.grid(alpha=0.3)
    axes[0, 0].plot([], [], color="tab:blue", label="CAV")
    axes[0, 0].plot([], [], color="0.6", label="HV")
    axes[0, 0].legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title or "time-space diagram", fontsize=10)
    fig.tight_layout()
    return _save(fig, out)


def conflict_occupancy(trace: np.ndarray, conflicts: ConflictPoints,
                       vehicle_length: float) -> tuple[np.ndarray, np.ndarray]:
    """Times (T,) and the number of vehicles (P, T) whose body covers each conflict point: a
    vehicle of movement m covers point p while its front is past p and its rear is not."""
    times = np.unique(trace[:, 0])
    t_col = np.searchsorted(times, trace[:, 0])
    past = -trace[:, 3]  # distance past the stop line along the path [m]
    count = np.zeros((conflicts.count, len(times)), dtype=np.int64)
    s = conflicts.distance[trace[:, 2].astype(int)]  # (rows, P)
    covers = (past[:, None] >= s) & (past[:, None] - vehicle_length <= s)
    rows, points = np.nonzero(covers)
    np.add.at(count, (points, t_col[rows]), 1)
    return times, count


def plot_conflict_occupancy(trace: np.ndarray, conflicts: ConflictPoints,
                            vehicle_length: float, out: Path, title: str = "",
                            net: NetFile | None = None) -> Path:
    """Which conflict points are covered over time: one row per point, white when free, blue
    when one vehicle covers it, red when two or more do (a conflict in space and time); with
    `net`, beside it a map of the junction's paths with every point at its place and number."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    times, count = conflict_occupancy(trace, conflicts, vehicle_length)
    if net is None:
        fig, ax = plt.subplots(figsize=(10, 5))
    else:
        fig, (where, ax) = plt.subplots(1, 2, figsize=(15, 6),
                                        gridspec_kw={"width_ratios": [1, 1.6]})
        for m in net.movements:
            path, _ = net.movement_path(m)
            where.plot(path[:, 0], path[:, 1], color="0.75", lw=0.8)
        where.scatter(conflicts.xy[:, 0], conflicts.xy[:, 1], s=12, color="tab:red")
        for i, (x, y) in enumerate(conflicts.xy):
            where.annotate(str(i), (x, y), fontsize=7, xytext=(2, 2), textcoords="offset points")
        where.set_aspect("equal")
        where.set_xlabel("x [m]")
        where.set_ylabel("y [m]")
        where.set_title("conflict points: number and place (grey: the movements' paths)",
                        fontsize=9)
    extent = (times[0], times[-1], conflicts.count - 0.5, -0.5) if len(times) else None
    ax.imshow(np.minimum(count, 2), aspect="auto", interpolation="nearest", extent=extent,
              cmap=ListedColormap(["white", "tab:blue", "tab:red"]), vmin=0, vmax=2)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("conflict point (number on the map)")
    shared = int((count >= 2).any(axis=0).sum())
    ax.set_title(f"{title or 'occupancy of the conflict points'}\n"
                 f"blue: one vehicle on the point; red: two (steps with red: {shared})",
                 fontsize=10)
    fig.tight_layout()
    return _save(fig, out)
