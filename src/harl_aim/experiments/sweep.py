"""`harl-aim sweep`: methods against the share of HVs at one flow. Each share's runs lie in
hv<share>/runs like a reproduction's (and are reused by one), its tables apart in
sweep/hv<share>/, and one plot holds every share."""

from __future__ import annotations

from pathlib import Path

from harl_aim.experiments.grid import GridConfig, Log, complete_runs, run_grid
from harl_aim.report.compare_tables import collect, write_tables
from harl_aim.report.plots import plot_sweep


def sweep(grid: GridConfig, out: Path, log: Log) -> tuple[int, list[tuple[float, Path]], Path]:
    """Run the grid (one flow, several HV shares); the exit code, each share's table and the
    plot."""
    (flow,) = grid.flows
    specs = grid.specs(out)
    rc = run_grid(grid, specs, grid.outs(out), log)
    by_share, tables = {}, []
    for h in grid.hv_shares:
        mine = [s for s in specs if s.scenario.hv_share == h]
        results = collect(complete_runs(mine))
        (table,) = write_tables(out / "sweep" / f"hv{h:g}", results, grid.seeds, grid.demand)
        tables.append((h, table))
        by_share[h] = results.get(flow, {})
    name = "demand" if grid.demand else f"flow{flow:g}"
    return rc, tables, plot_sweep(by_share, flow, out / f"sweep-{name}.png", grid.demand)
