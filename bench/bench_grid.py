"""Grid backend step cost: the one-machine model (sfr) against ANDES's cases (issue 17).

    .venv/bin/python bench/bench_grid.py [--repeats 3] [--duration 10] [--graph-repeats 1]

Per control step (0.1 s): the grid alone (Grid.integrate with the farm's power), the whole
farm in-process (FarmSim.step: three groups and the grid), and the graph (wall time between
consecutive /grid/state samples, local droop). The ratio is ANDES's time over sfr's measured
in the same run. Goal (issue 17): the graph with ANDES at least 5x real time on the 14-bus case.
"""
import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from sim_nodes.farm import FarmSim  # noqa: E402
from sim_nodes.grid_andes import make_grid  # noqa: E402
from wfc_ros.tools.graph import collect_run  # noqa: E402
from wfc_ros.tools.scenarios import load_scenario  # noqa: E402

CASES = {"sfr (paper case)": ROOT / "config" / "paper_case.yaml",
         "andes IEEE 14-bus": ROOT / "config" / "ieee14_andes.yaml",
         "andes Kundur two-area": ROOT / "config" / "kundur_andes.yaml"}
GOAL_CASE = "andes IEEE 14-bus"


def grid_alone(sc, duration, repeats):
    steps = []
    for _ in range(repeats):
        sim = FarmSim(sc)
        p = sim.grid.p_wind_mw
        g = make_grid(sc.grid).initialise(p)
        for _ in range(int(round(duration / sc.dt_s))):
            t = time.perf_counter()
            g.integrate(sc.dt_s, p)
            steps.append(time.perf_counter() - t)
    return np.array(steps)


def farm_in_process(sc, duration, repeats):
    steps = []
    for _ in range(repeats):
        sim = FarmSim(sc)
        for _ in range(int(round(duration / sim.dt))):
            t = time.perf_counter()
            sim.step()
            steps.append(time.perf_counter() - t)
    return np.array(steps)


def farm_graph(sc, repeats):
    steps = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as d:
            steps.extend(collect_run(sc, Path(d), timeout_s=600).step_wall_s)
    return np.array(steps)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--graph-repeats", type=int, default=1)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--cases", nargs="+", choices=list(CASES), default=list(CASES), metavar="CASE",
                    help=f"cases to measure (default: all; the first, sfr, is the ratio's base): {list(CASES)}")
    a = ap.parse_args()
    cases = {n: CASES[n] for n in CASES if n in a.cases or n == "sfr (paper case)"}
    res = {}
    for name, path in cases.items():
        sc = load_scenario(path, {"control_mode": "droop", "duration_s": a.duration})
        res[name] = {"grid alone": grid_alone(sc, a.duration, a.repeats),
                     "farm in-process": farm_in_process(sc, a.duration, a.repeats),
                     "farm through the graph": farm_graph(sc, a.graph_repeats)}
    base = "sfr (paper case)"
    print(f"\nGrid backends ({a.duration:g} s runs, dt = 0.1 s; {a.repeats} in-process and {a.graph_repeats} graph "
          f"repeats; {os.cpu_count()} cores)\n")
    print("| what | backend | step median (ms) | step p99 (ms) | x real time (median) | x real time (p99) | "
          "andes / sfr (median) |")
    print("|---|---|---|---|---|---|---|")
    for what in res[base]:
        for name in cases:
            s = res[name][what]
            ratio = np.median(s) / np.median(res[base][what])
            print(f"| {what} | {name} | {np.median(s) * 1e3:.3f} | {np.percentile(s, 99) * 1e3:.3f} | "
                  f"{0.1 / np.median(s):.0f} | {0.1 / np.percentile(s, 99):.0f} | {ratio:.1f}x |")
    for name in cases:
        if name != base:
            g = res[name]["farm through the graph"]
            goal = " (the goal: at least 5x)" if name == GOAL_CASE else ""
            print(f"\n{name}: the graph runs {0.1 / np.median(g):.1f}x real time in the median step, "
                  f"{0.1 / np.percentile(g, 99):.1f}x in the p99{goal}")


if __name__ == "__main__":
    main()
