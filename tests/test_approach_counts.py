"""scripts/approach_counts.py: the vehicles each approach passed in a run's measured time."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = [sys.executable, str(ROOT / "scripts" / "approach_counts.py")]
HEADER = "vehicle,movement,movement_name,type,t_cross_s,measured\n"


def _run(folder: Path, rows: list[str]) -> Path:
    """A run folder whose vehicles.csv holds `rows` under HEADER."""
    folder.mkdir()
    (folder / "vehicles.csv").write_text(HEADER + "".join(rows))
    return folder


def test_counts_only_measured_vehicles_that_crossed_per_approach(tmp_path):
    run = _run(tmp_path / "run", [
        "v0,1,S2C_0->C2N_0 straight,hv,10.0,1\n",
        "v1,3,S2C_1->C2W_1 left,cav,20.0,1\n",
        "v2,9,N2C_0->C2S_0 straight,cav,6.0,1\n",
        "v3,9,N2C_0->C2S_0 straight,cav,,1\n",      # never left the window
        "v4,13,W2C_0->C2E_0 straight,hv,50.0,0\n",  # in the warm-up
    ])
    out = subprocess.run([*SCRIPT, str(run)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == f"{run}: 3 vehicles; N2C 1 (6.0 s), S2C 2 (15.0 s)"


def test_a_folder_without_vehicles_is_one_line_and_exit_2(tmp_path):
    out = subprocess.run([*SCRIPT, str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert "no vehicles.csv" in out.stderr


def test_a_broken_vehicles_file_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "vehicles.csv").write_text("vehicle,speed\nv0,abc\n")
    out = subprocess.run([*SCRIPT, str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert "is not a run's vehicles.csv" in out.stderr and not out.stdout


def test_pool_adds_a_line_per_run_over_all_runs(tmp_path):
    """Two runs, 3 and 1 vehicles: per run 1.5 of S2C at the mean of all three, 0.5 of N2C."""
    for name, rows in (("a", ["v0,1,S2C_0->C2N_0 straight,hv,10.0,1\n",
                              "v1,3,S2C_1->C2W_1 left,cav,20.0,1\n",
                              "v2,9,N2C_0->C2S_0 straight,cav,6.0,1\n"]),
                       ("b", ["v0,1,S2C_0->C2N_0 straight,hv,30.0,1\n"])):
        (tmp_path / name).mkdir()
        (tmp_path / name / "vehicles.csv").write_text(HEADER + "".join(rows))
    out = subprocess.run([*SCRIPT, "--pool", str(tmp_path / "*")], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert lines[1] == f"{tmp_path / 'b'}: 1 vehicles; S2C 1 (30.0 s)"
    assert lines[2] == "2 runs, per run: 2.0 vehicles; N2C 0.5 (6.0 s), S2C 1.5 (20.0 s)"


def test_the_table_has_a_row_per_method_and_a_column_per_approach_any_passed(tmp_path):
    """A method that passed none of an approach gets 0 there; `all` is over every approach.
    An edge id with underscores is kept whole."""
    from harl_aim.report.approaches import approach, write_approach_tables

    assert approach("my_edge_1->C2N_0 left") == "my_edge"
    runs = []
    for method, rows in (("a", ["v0,1,S2C_0->C2N_0 straight,hv,10.0,1\n",
                                "v1,13,W2C_0->C2E_0 straight,hv,50.0,1\n"]),
                         ("b", ["v0,1,S2C_0->C2N_0 straight,hv,4.0,1\n",
                                "v1,1,S2C_0->C2N_0 straight,hv,8.0,1\n"])):
        (tmp_path / method).mkdir()
        (tmp_path / method / "vehicles.csv").write_text(HEADER + "".join(rows))
        runs.append((method, 900.0, 1, tmp_path / method))
    [path] = write_approach_tables(tmp_path, runs, 1, 0.2)
    assert path.name == "approaches_flow900.md"
    lines = path.read_text().splitlines()
    assert lines[0].startswith("Who gets through: Flow 900 veh/lane/h, HV share 0.2")
    assert lines[2:] == ["| method | S2C | W2C | all |", "|---|---|---|---|",
                         "| a | 1 (10.0) | 1 (50.0) | 2 (30.0) |",
                         "| b | 2 (6.0) | 0 | 2 (6.0) |"]
    # over two runs a count is to a tenth; a method that passed nothing, and no approach at all
    (tmp_path / "none").mkdir()
    (tmp_path / "none" / "vehicles.csv").write_text(HEADER)
    [two] = write_approach_tables(tmp_path, [*runs, ("b", 900.0, 2, tmp_path / "none")], 2)
    assert two.read_text().splitlines()[-1] == "| b | 1.0 (6.0) | 0 | 1.0 (6.0) |"
    [empty] = write_approach_tables(tmp_path, [("c", 900.0, 1, tmp_path / "none")], 1)
    assert empty.read_text().splitlines()[2:] == ["| method | all |", "|---|---|", "| c | 0 |"]


def test_by_lane_and_by_movement_split_an_approach_by_its_entrance_lanes_and_turns(tmp_path):
    """S2C's two lanes apart: lane 1 carries a straight and a left turn, lane 0 a straight."""
    run = _run(tmp_path / "run", [
        "v0,1,S2C_0->C2N_0 straight,hv,4.0,1\n",
        "v1,2,S2C_1->C2N_1 straight,cav,20.0,1\n",
        "v2,3,S2C_1->C2W_1 left,cav,40.0,1\n",
        "v3,3,S2C_1->C2W_1 left,hv,60.0,1\n",
    ])
    lines = {}
    for by in ("lane", "movement"):
        out = subprocess.run([*SCRIPT, "--by", by, str(run)], capture_output=True, text=True,
                             timeout=60)
        assert out.returncode == 0, out.stderr
        lines[by] = out.stdout.strip()
    assert lines["lane"] == f"{run}: 4 vehicles; S2C_0 1 (4.0 s), S2C_1 3 (40.0 s)"
    assert lines["movement"] == (f"{run}: 4 vehicles; S2C_0->C2N_0 straight 1 (4.0 s), "
                                 "S2C_1->C2N_1 straight 1 (20.0 s), "
                                 "S2C_1->C2W_1 left 2 (50.0 s)")
