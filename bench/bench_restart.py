"""A supervised MPC's restart: time from `wfc up` restarting it (kill -9) to its next P_ref.

    python bench/bench_restart.py [--kills 3] [--every 6] [--runs 3]

Runs `wfc up config/paper_case.yaml` in real time, kills the MPC process every EVERY seconds
(KILLS times; --max-restarts KILLS), and prints the median and p99 of up_summary.json's
restart_to_first_command_s.mpc (the monitor's first /mpc/status after each restart: process
start, DDS discovery, the first step), pooled over RUNS runs. The peer, run alternately: the
same graph on Fast DDS's default discovery and heartbeat timing instead of config/fastdds.xml.
Goal (issue 16): under 2 s.
"""
import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent


# the peer's profile: one that changes nothing (not a default profile), so Fast DDS keeps its defaults
EMPTY_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>
<participant profile_name="unused"><rtps/></participant></profiles></dds>
"""


def one_run(tmp: Path, name: str, kills: int, every: float, profile: str | None) -> list:
    """`wfc up` in real time, the MPC killed ``kills`` times: its restart_to_first_command_s."""
    doc = yaml.safe_load((ROOT / "config" / "paper_case.yaml").read_text())
    doc["grid"]["ros__parameters"].update(duration_s=every * (kills + 1) + 2.0, real_time=True)
    sc = tmp / f"{name}.yaml"
    sc.write_text(yaml.safe_dump(doc))
    out = tmp / name
    env = {**os.environ, "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "77")}
    if profile is not None:
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = profile
    p = subprocess.Popen([sys.executable, "-m", "wfc_ros.tools.cli", "up", str(sc), "--out", str(out), "--no-bag",
                          "--max-restarts", str(kills)], stderr=subprocess.PIPE, text=True, env=env,
                         start_new_session=True)
    try:
        grid_log = out / "logs" / "grid.log"
        while not (grid_log.exists() and "start:" in grid_log.read_text()):
            time.sleep(0.1)
        for _ in range(kills):
            time.sleep(every)
            pids = subprocess.run(["pgrep", "-f", f"{out / 'params.yaml'}.*__node:=mpc"], capture_output=True,
                                  text=True).stdout.split()
            for pid in pids:
                os.kill(int(pid), signal.SIGKILL)
        p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    return json.loads((out / "up_summary.json").read_text())["restart_to_first_command_s"].get("mpc", [])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=3, help="kills per run (the back-off doubles: 0.5, 1, 2 s)")
    ap.add_argument("--every", type=float, default=6.0, help="seconds between kills (wall)")
    ap.add_argument("--runs", type=int, default=3, help="runs per configuration, alternated")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_restart_"))
    (tmp / "empty.xml").write_text(EMPTY_PROFILE)
    got = {"config/fastdds.xml": [], "Fast DDS defaults (peer)": []}
    for r in range(a.runs):
        got["config/fastdds.xml"] += one_run(tmp, f"profile_{r}", a.kills, a.every, None)
        got["Fast DDS defaults (peer)"] += one_run(tmp, f"default_{r}", a.kills, a.every, str(tmp / "empty.xml"))
    med = {k: float(np.median(v)) if v else float("nan") for k, v in got.items()}
    print("| MPC restart (kill -9), process start to first command | n | median (s) | p99 (s) | max (s) | "
          "peer median / this | goal (s) |")
    print("|---|---|---|---|---|---|---|")
    for k, v in got.items():
        t = np.array(v)
        ratio = med["Fast DDS defaults (peer)"] / med[k]
        print(f"| {k} | {t.size} | {np.median(t):.2f} | {np.percentile(t, 99):.2f} | {t.max():.2f} | "
              f"{ratio:.2f}x | 2 |")
    t = np.array(got["config/fastdds.xml"])
    print(f"\ngoal (p99 under 2 s with the project's profile): {'met' if t.size and np.percentile(t, 99) < 2.0 else 'NOT met'}")


if __name__ == "__main__":
    main()
