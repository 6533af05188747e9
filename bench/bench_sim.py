"""Simulator speed: simulated seconds per wall second, in-process and through the ROS graph,
for the 3 aggregated groups and for 150 individually modelled turbines.

    .venv/bin/python bench/bench_sim.py [--repeats 5] [--duration 10]

Per-step wall time is timed around each control step (in-process) or between consecutive
/grid/state samples seen by a subscriber (graph); start-up (wind synthesis, process launch,
discovery) is reported separately. Goal (issue 2): >= 100x real time in-process, 150 turbines.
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
from wfc_ros.tools.scenarios import load_scenario  # noqa: E402
from wfc_ros.tools.graph import collect_run  # noqa: E402

SCENARIO = ROOT / "config" / "paper_case.yaml"


def in_process(per_turbine, duration, repeats):
    steps, setup = [], []
    for r in range(repeats):
        sc = load_scenario(SCENARIO, {"control_mode": "droop", "per_turbine": per_turbine,
                                      "duration_s": duration, "seed": 1 + r})
        t0 = time.perf_counter()
        sim = FarmSim(sc)
        setup.append(time.perf_counter() - t0)
        for _ in range(int(round(duration / sim.dt))):
            t = time.perf_counter()
            sim.step()
            steps.append(time.perf_counter() - t)
    return np.array(steps), float(np.median(setup))


def graph(per_turbine, duration, repeats):
    steps, setup = [], []
    for r in range(repeats):
        sc = load_scenario(SCENARIO, {"control_mode": "droop", "per_turbine": per_turbine,
                                      "duration_s": duration, "seed": 1 + r})
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            log = collect_run(sc, Path(d), timeout_s=600)
            total = time.perf_counter() - t0
        steps.extend(log.step_wall_s)
        setup.append(total - float(np.sum(log.step_wall_s)))
    return np.array(steps), float(np.median(setup))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--graph-repeats", type=int, default=2)
    ap.add_argument("--duration", type=float, default=10.0)
    a = ap.parse_args()
    dt = 0.1
    rows = []
    for label, per in (("3 groups", False), ("150 turbines", True)):
        s_in, set_in = in_process(per, a.duration, a.repeats)
        s_gr, set_gr = graph(per, a.duration, a.graph_repeats)
        for path, s, st in (("in-process", s_in, set_in), ("ROS graph", s_gr, set_gr)):
            rows.append((label, path, np.median(s) * 1e3, np.percentile(s, 99) * 1e3,
                         dt / np.median(s), dt / np.percentile(s, 99), st))
        rows.append((label, "ratio graph/in-process (step time)", np.median(s_gr) / np.median(s_in),
                     np.percentile(s_gr, 99) / np.percentile(s_in, 99), None, None, None))
    print(f"\nSimulator speed ({a.duration:g} s runs, dt = {dt} s; {a.repeats} in-process and "
          f"{a.graph_repeats} graph repeats; {os.cpu_count()} cores)\n")
    print("| farm | path | step median (ms) | step p99 (ms) | x real time (median) | x real time (p99) | start-up (s) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        if r[4] is None:
            print(f"| {r[0]} | {r[1]} | {r[2]:.2f}x | {r[3]:.2f}x | | | |")
        else:
            print(f"| {r[0]} | {r[1]} | {r[2]:.3f} | {r[3]:.3f} | {r[4]:.0f} | {r[5]:.0f} | {r[6]:.2f} |")


if __name__ == "__main__":
    main()
