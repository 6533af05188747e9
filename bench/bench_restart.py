"""A supervised MPC's restart: time from `wfc up` restarting it (kill -9) to its next P_ref.

    python bench/bench_restart.py [--kills 3] [--every 5]

Runs `wfc up config/paper_case.yaml` in real time, kills the MPC process every EVERY seconds
(KILLS times; --max-restarts KILLS), and prints the median and p99 of up_summary.json's
restart_to_first_command_s.mpc (the monitor's first /mpc/status after each restart: process
start, DDS discovery, the models re-sent on match, the first step). Goal (issue 16): under 2 s.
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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=3)
    ap.add_argument("--every", type=float, default=5.0, help="seconds between kills (wall)")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_restart_"))
    doc = yaml.safe_load((ROOT / "config" / "paper_case.yaml").read_text())
    doc["grid"]["ros__parameters"].update(duration_s=a.every * (a.kills + 1) + 2.0, real_time=True)
    sc = tmp / "sc.yaml"
    sc.write_text(yaml.safe_dump(doc))
    out = tmp / "run"
    env = {**os.environ, "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "77")}
    p = subprocess.Popen([sys.executable, "-m", "wfc_ros.tools.cli", "up", str(sc), "--out", str(out), "--no-bag",
                          "--max-restarts", str(a.kills)], stderr=subprocess.PIPE, text=True, env=env,
                         start_new_session=True)
    try:
        grid_log = out / "logs" / "grid.log"
        while not (grid_log.exists() and "start:" in grid_log.read_text()):
            time.sleep(0.1)
        for _ in range(a.kills):
            time.sleep(a.every)
            pids = subprocess.run(["pgrep", "-f", f"{out / 'params.yaml'}.*__node:=mpc"], capture_output=True,
                                  text=True).stdout.split()
            for pid in pids:
                os.kill(int(pid), signal.SIGKILL)
        p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    s = json.loads((out / "up_summary.json").read_text())
    t = np.array(s["restart_to_first_command_s"].get("mpc", []))
    print("| MPC restart (kill -9) | n | median (s) | p99 (s) | max (s) | goal (s) |")
    print("|---|---|---|---|---|---|")
    print(f"| restart to first command | {t.size} | {np.median(t):.2f} | {np.percentile(t, 99):.2f} | "
          f"{t.max():.2f} | 2 |")
    print(f"\nrestarts {s['restarts']}, exit code {s['exit_code']}, grid samples {s['grid_samples_seen']}, "
          f"MPC steps {s['mpc_steps_seen']}; goal {'met' if t.size and np.percentile(t, 99) < 2.0 else 'NOT met'}")


if __name__ == "__main__":
    main()
